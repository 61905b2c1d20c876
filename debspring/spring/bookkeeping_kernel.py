"""The world step's bookkeeping compiled, outside the cluster steps: the records'
penetrations (the cards' boxes, the lowest node and the smallest card-card gap of a world
step in one call, :meth:`.recording.Recorder._penetration`) and the pairs of the
scheduler's clusters (:meth:`.scheduler.Scheduler.clusters`); their NumPy forms stay the
references and are compared in the tests.

At every world step the records measure the boxes of every card of the deck, the moving
cards' box pairs and their gaps, and the scheduler every pair of moving cards' boxes: a
dozen NumPy calls on arrays of a few cards, ~130 us a step where the loop over the cards
costs a few. The boxes are np.min's and np.max's numbers (positions without NaN).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import kernels
from ..contact_kernels import _gaps_loop

Array = NDArray[np.float64]


def _penetration_loop(q, moving, moved, h, boxes, pair_a, pair_b, gaps):
    # the boxes (C, 2, 2) of the stack q (C, N, 2); then each moving card a against every
    # other card b whose box comes within h of its own (the mask's test, row a, column b,
    # in that order), where a or b moved; the lowest node's y and the number of pairs out
    n_cards, n = q.shape[0], q.shape[1]
    low = np.inf
    for k in range(n_cards):
        for d in range(2):
            lo = hi = q[k, 0, d]
            for i in range(1, n):
                v = q[k, i, d]
                if v < lo:
                    lo = v
                if v > hi:
                    hi = v
            boxes[k, 0, d], boxes[k, 1, d] = lo, hi
        if boxes[k, 0, 1] < low:
            low = boxes[k, 0, 1]
    m = 0
    for a in range(n_cards):
        if not moving[a]:
            continue
        for b in range(n_cards):
            if b == a or not (moved[a] or moved[b]):
                continue
            meet = True
            for d in range(2):
                if not (boxes[b, 0, d] <= boxes[a, 1, d] + h
                        and boxes[a, 0, d] <= boxes[b, 1, d] + h):
                    meet = False
            if meet:
                pair_a[m], pair_b[m] = a, b
                m += 1
    _gaps_loop(q, pair_a[:m], pair_b[:m], gaps[:m])
    return low, m


def _near_pairs_loop(lo, hi, reach, h2, rows, cols):
    # each pair x < o of boxes (lo, hi) (C, 2) that come within h2 + reach[x] + reach[o]
    # of each other (summed in that order, as the reference's margin matrix), row-major
    n, m = lo.shape[0], 0
    for x in range(n):
        for o in range(x + 1, n):
            margin = h2 + reach[x] + reach[o]
            meet = True
            for d in range(2):
                if not (lo[x, d] <= hi[o, d] + margin and lo[o, d] <= hi[x, d] + margin):
                    meet = False
            if meet:
                rows[m], cols[m] = x, o
                m += 1
    return m


def _near_loop(lo, hi, p_lo, p_hi, margin, per_box, out):
    # out[k]: whether box k (lo, hi) comes within the margin (one entry: every pair's; else
    # box k's where per_box, box j's where not) of any box j of (p_lo, p_hi) (J, 2) on
    # both axes: world.near's sums and comparisons
    for k in range(lo.shape[0]):
        hit = False
        for j in range(p_lo.shape[0]):
            m = margin[0] if margin.shape[0] == 1 else (margin[k] if per_box else margin[j])
            meet = True
            for d in range(2):
                if not (lo[k, d] <= p_hi[j, d] + m and p_lo[j, d] <= hi[k, d] + m):
                    meet = False
            hit = hit or meet
        out[k] = hit


if kernels.COMPILED:
    kernels.compile_all(globals(), ("_penetration_loop", "_near_pairs_loop", "_near_loop"))


def penetration(q: Array, moving: list[bool], moved: list[bool], h: float
                ) -> tuple[float, float, Array] | None:
    """The lowest node's y (m), the smallest gap less ``h`` (m; inf for no pair) of a
    moving card's node from another card whose box comes within ``h`` of its own (where
    one of the two ``moved``), and the cards' boxes (C, 2, 2) m, [[x_min, y_min], [x_max,
    y_max]] a card, of the deck's positions ``q`` (C, N, 2) m; None where numba is
    absent."""
    if not kernels.COMPILED:
        return None
    c = q.shape[0]
    boxes = np.empty((c, 2, 2))
    pair_a, pair_b = np.empty(c * c, np.int64), np.empty(c * c, np.int64)
    gaps = np.empty(c * c)
    low, m = _penetration_loop(q, np.array(moving), np.array(moved), h, boxes,
                               pair_a, pair_b, gaps)
    # each gap less h, the smallest first found (min of the Python floats, as the
    # reference takes it)
    worst = min((float(x) - h for x in gaps[:m].tolist()), default=np.inf)
    return low, worst, boxes


def near_pairs(lo: Array, hi: Array, reach: Array, h2: float) -> list[tuple[int, int]] | None:
    """The pairs (x, o), x < o, row-major, of boxes (lo, hi) (C, 2) m that come within
    ``h2 + reach[x] + reach[o]`` (m) of each other on both axes; None where numba is
    absent."""
    if not kernels.COMPILED:
        return None
    n = lo.shape[0]
    rows, cols = np.empty(n * n, np.int64), np.empty(n * n, np.int64)
    m = _near_pairs_loop(lo, hi, reach, h2, rows, cols)
    return list(zip(rows[:m].tolist(), cols[:m].tolist()))


def near(lo: Array, hi: Array, p: Array, margin) -> NDArray[np.bool_] | None:
    """:func:`.world.near` compiled: which boxes (lo, hi) (C, 2) m come within ``margin``
    (m, scalar or per box) of chain ``p``'s (N, 2) m; None where numba is absent."""
    if not kernels.COMPILED:
        return None
    out = np.empty(lo.shape[0], np.bool_)
    box = np.empty((2, 2))
    p.min(axis=0, out=box[0])
    p.max(axis=0, out=box[1])
    # C-ordered boxes (views are copied): _near_loop is compiled, and loaded, for one layout
    _near_loop(np.ascontiguousarray(lo), np.ascontiguousarray(hi), box[:1], box[1:],
               np.asarray(margin, np.float64).reshape(-1), True, out)
    return out


def near_any(lo: Array, hi: Array, m_lo: Array, m_hi: Array, reach: Array
             ) -> NDArray[np.bool_] | None:
    """Which boxes (lo, hi) (C, 2) m come within reach[j] (m) of any box j of (m_lo,
    m_hi) (J, 2) m on both axes; None where numba is absent."""
    if not kernels.COMPILED:
        return None
    out = np.empty(lo.shape[0], np.bool_)
    # C-ordered as near's (one compiled layout)
    _near_loop(np.ascontiguousarray(lo), np.ascontiguousarray(hi), np.ascontiguousarray(m_lo),
               np.ascontiguousarray(m_hi), np.ascontiguousarray(reach, np.float64), False, out)
    return out
