"""The objects alive when a run starts, set aside from Python's cyclic garbage collector
for the run.

A fresh process that imports debspring holds some 130,000 objects that live as long as it
does (NumPy's, SciPy's and numba's modules, types and registries). Each full collection of
the garbage collector traverses all of them, and the default scene's run triggers two: about
0.09 s of its 3 s, measured with ``gc.callbacks``. ``gc.freeze`` moves them to a generation
the collector never scans; the run's own objects are collected as ever (its young
collections are unchanged), and ``gc.unfreeze`` hands the old ones back when the run ends,
so that garbage which already existed before the run (a cycle left by the caller) is
collected after it, not never.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Freeze the objects alive now for the ``with`` block (module docstring). Nested
    blocks unfreeze at the outermost's end only."""
    outer = gc.get_freeze_count() == 0
    if outer:
        gc.freeze()
    try:
        yield
    finally:
        if outer:
            gc.unfreeze()
