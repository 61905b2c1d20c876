"""The world step's compiled bookkeeping (debspring.spring.bookkeeping_kernel) against
its NumPy forms, to the bit: world.near and the sleep rules' boxes near the movers (the
records' penetrations: tests/test_recording.py; the clusters' pairs:
tests/test_scheduler.py)."""

import numpy as np
import pytest

from debspring import kernels
from debspring.spring import bookkeeping_kernel, world

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba is absent")


def _boxes(rng, n):
    """n boxes on a 1 cm grid (many edges coincide), as card_boxes' views."""
    lo = rng.uniform(-0.1, 0.1, (n, 2)).round(2)
    both = np.concatenate([lo, lo + rng.uniform(0.0, 0.05, (n, 2)).round(2)], axis=1)
    both = both.reshape(-1, 2, 2)
    return both[:, 0], both[:, 1]


def test_near_compiled_is_its_numpy_form(monkeypatch):
    """world.near, the kernel's and the NumPy form's, with a margin for all boxes and one
    a box: random chains of 25 nodes against one to fourteen boxes."""
    rng = np.random.default_rng(7)
    cases, hits = [], 0
    for trial in range(300):
        lo, hi = _boxes(rng, 1 + trial % 14)
        p = rng.uniform(-0.1, 0.1, (1, 2)).round(2) + rng.uniform(0.0, 0.05, (25, 2)).round(2)
        margin = 0.01 * (trial % 3) if trial % 2 else rng.uniform(0.0, 0.02, len(lo)).round(2)
        cases.append((lo, hi, p, margin, world.near(lo, hi, p, margin)))
    monkeypatch.setattr(kernels, "COMPILED", False)
    for lo, hi, p, margin, got in cases:
        want = world.near(lo, hi, p, margin)
        assert got.dtype == want.dtype and np.array_equal(got, want)
        hits += int(want.sum())
    assert 0 < hits


def test_boxes_near_any_mover_compiled_are_the_numpy_form():
    """near_any against Sleeping.asleep_near's NumPy form: one to five movers' boxes,
    each with its reach, against one to fourteen sleeping cards' boxes."""
    rng = np.random.default_rng(11)
    hits = 0
    for trial in range(300):
        lo, hi = _boxes(rng, 1 + trial % 14)
        m_lo, m_hi = _boxes(rng, 1 + trial % 5)
        reach = rng.uniform(0.0, 0.02, len(m_lo)).round(2)
        got = bookkeeping_kernel.near_any(lo, hi, m_lo, m_hi, reach)
        r = reach[:, None, None]
        want = np.all((lo[None] <= m_hi[:, None] + r) & (m_lo[:, None] <= hi[None] + r),
                      axis=2).any(axis=0)
        assert np.array_equal(got, want)
        hits += int(want.sum())
    assert 0 < hits
