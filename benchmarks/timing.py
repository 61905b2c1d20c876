"""Timing helpers: medians of repeats of a block long enough to dwarf the timer.

The machines are shared and noisy, so every number is the median of several repeats and
ratios are measured within one run, interleaving the two sides where possible.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Timing:
    """Median and spread of repeated measurements of one quantity, s."""

    median: float
    minimum: float
    maximum: float
    repeats: int

    @classmethod
    def of(cls, samples: list[float]) -> "Timing":
        """Summarise ``samples`` (s)."""
        return cls(statistics.median(samples), min(samples), max(samples), len(samples))


def repeat(fn: Callable[[], object], repeats: int) -> tuple[Timing, list[object]]:
    """Call ``fn`` ``repeats`` times; the wall time of each call and what it returned."""
    samples, results = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        results.append(fn())
        samples.append(time.perf_counter() - t0)
    return Timing.of(samples), results


def fmt_time(seconds: float) -> str:
    """A duration with a unit that keeps three significant figures (us, ms or s)."""
    if seconds != seconds:  # NaN
        return "n/a"
    if seconds < 1e-3:
        return f"{seconds * 1e6:.3g} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds:.3g} s"
