"""Where the validation's expensive studies run: here, one job after another, or on dask.

``python -m validation report --level full --workers N [--scheduler ADDRESS]`` runs the
convergence ladders (:mod:`~validation.convergence`), the accuracy-against-speed grid
(:mod:`~validation.pareto`) and the stability bisections and ladders
(:mod:`~validation.stability`) as independent tasks on the executor of
:mod:`debspring.sweep.executor` (a LocalCluster of N one-thread workers with BLAS pinned to
one thread, or the cluster at ADDRESS, whose workers must import this checkout's
``debspring``, ``validation`` and ``reference_fem``). Each job computes exactly what the
serial loop computed, in a process of its own, so the results are the same to round-off.

Timings: the accuracy-against-speed chart plots wall times, so its runs are timed in a pass
of their own (the sections run one after another: no other section's task is in flight)
with at most one run per CPU core (:func:`timing_slots`). The other studies' wall-time
columns are informative only.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from debspring.sweep.executor import Executor

_ACTIVE: list[Executor] = []


@contextmanager
def using(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    """Run the studies inside the block on this executor (serial without either)."""
    with Executor(workers, scheduler) as executor:
        _ACTIVE.append(executor)
        try:
            yield executor
        finally:
            _ACTIVE.pop()


def active() -> Executor:
    """The executor of the enclosing :func:`using` block, else a serial one."""
    return _ACTIVE[-1] if _ACTIVE else Executor()


def timing_slots(executor: Executor | None = None) -> int:
    """How many timed runs may be in flight at once: one per core the workers have.

    Serial: 1. LocalCluster: its workers, at most this machine's CPU count. A cluster given
    by address: its workers (each a core of its own, which the cluster's set-up must
    ensure: one thread per worker).
    """
    executor = executor or active()
    if executor.serial:
        return 1
    if executor.local:
        return max(1, min(executor.workers, os.cpu_count() or 1))
    return max(1, executor.n_workers())


def timing_note(executor: Executor | None = None) -> str:
    """A sentence for the report: how the timed runs shared the machine."""
    executor = executor or active()
    if executor.serial:
        return "Timed serially in one process (BLAS threads as set)."
    return (f"Run on {executor.describe()}; timed in a pass of their own (no other section's "
            f"task in flight) with at most {timing_slots(executor)} runs at once, one per "
            "core, so no two of these runs shared a core (other programs on the machine "
            "still may).")


def map_jobs(fn: Callable[..., Any], jobs: Sequence[tuple], desc: str | None = None,
             cost: Sequence[float] | None = None, timed: bool = False) -> list[Any]:
    """``[fn(*job) for job in jobs]`` on the active executor, in order.

    ``cost`` (an estimate per job, higher first) lets long jobs start first; ``timed``
    caps the runs in flight at :func:`timing_slots`.
    """
    executor = active()
    return executor.map(fn, jobs, priority=None if executor.serial else cost,
                        max_in_flight=timing_slots(executor) if timed else None,
                        progress=desc)
