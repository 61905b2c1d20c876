"""New card-card contacts (:func:`debspring.coupling.detect`) and the pairs of cards whose
boxes meet (:func:`debspring.spring.contact_solver.box_pairs`), each in one compiled call.

:func:`debspring.coupling.detect` runs its candidates' geometry compiled already
(:func:`debspring.contact_kernels.contact_candidates`); what it costs besides, some 0.2
ms a pair of cards at every pass and every step's candidate search, is NumPy around
25 nodes: the existing contacts of the pair, the covered and the mirrored nodes. Here
those rules run node by node after the geometry, with the same comparisons (the NumPy
forms stay the references; ``tests/test_detect_kernel.py`` compares them). Shares the
switch of :mod:`debspring.kernels`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kernels

Array = NDArray[np.float64]


def _covered_loop(segment, back_node, back_segment, out):
    """Nodes i of a whose closest segment (j, j + 1) of b has both its nodes in contact
    with a on segments next to i (:func:`debspring.coupling._covered`)."""
    for i in range(len(segment)):
        j = segment[i]
        lo = hi = False
        for r in range(len(back_node)):
            next_to_i = back_segment[r] == i or back_segment[r] + 1 == i
            if next_to_i and back_node[r] == j:
                lo = True
            if next_to_i and back_node[r] == j + 1:
                hi = True
        out[i] = lo and hi


def _mirrored_one(i, segment, weight, back_node, back_segment, back_weight, touch):
    """Whether candidate node i of a (closest point at ``weight`` on b's segment
    ``segment``) meets b next to a node of b that is in contact with a next to i, both
    within ``touch`` of a node (:func:`debspring.coupling._mirrored`)."""
    near = segment + np.rint(weight)
    if not np.abs(weight - np.rint(weight)) <= touch:
        return False
    for r in range(len(back_node)):
        w = back_weight[r]
        if np.abs(w - np.rint(w)) <= touch and back_node[r] == near and \
                back_segment[r] + np.rint(w) == i:
            return True
    return False


def _rules_loop(near, segment, weight, gap, own_nodes, back_node, back_segment, back_weight,
                threshold, tolerance, covered_depth, touch, hit):
    """The join rules of :func:`debspring.coupling.detect` after its candidates' geometry:
    ``hit`` (M,) the nodes that join (deeper than ``tolerance``, m, or than
    ``covered_depth`` where covered or mirrored), none unless a node not yet in contact is
    deeper than ``threshold`` (m, < 0); their number."""
    m = len(near)
    for r in range(len(own_nodes)):
        near[own_nodes[r]] = False          # in contact with b already
    deep = False
    for i in range(m):
        if near[i] and gap[i] < threshold:
            deep = True
    if not deep:
        return 0
    covered = np.zeros(m, np.bool_)
    _covered_loop(segment, back_node, back_segment, covered)
    count = 0
    for i in range(m):
        if not near[i]:
            continue
        held = covered[i] or _mirrored_one(i, segment[i], weight[i], back_node, back_segment,
                                           back_weight, touch)
        hit[i] = gap[i] < (-covered_depth if held else -tolerance)
        count += hit[i]
    return count


def _box_pairs_loop(stack, n_moving, margin, out):
    """Pairs (x, y), x < y, x < ``n_moving``, of cards of ``stack`` (C, N, 2) whose boxes
    overlap within ``margin`` (m), in row-major order, into ``out`` (C * C, 2); their
    number."""
    c, n = stack.shape[0], stack.shape[1]
    lo, hi = np.empty((c, 2)), np.empty((c, 2))
    for k in range(c):
        for d in range(2):
            lo[k, d], hi[k, d] = stack[k, 0, d], stack[k, 0, d]
            for i in range(1, n):
                lo[k, d] = min(lo[k, d], stack[k, i, d])
                hi[k, d] = max(hi[k, d], stack[k, i, d])
    count = 0
    for x in range(min(n_moving, c)):
        for y in range(x + 1, c):
            if lo[x, 0] <= hi[y, 0] + margin and lo[y, 0] <= hi[x, 0] + margin and \
                    lo[x, 1] <= hi[y, 1] + margin and lo[y, 1] <= hi[x, 1] + margin:
                out[count, 0], out[count, 1] = x, y
                count += 1
    return count


if kernels.COMPILED:
    _covered_loop = kernels.numba.njit(cache=True)(_covered_loop)
    _mirrored_one = kernels.numba.njit(cache=True)(_mirrored_one)
    _rules_loop = kernels.numba.njit(cache=True)(_rules_loop)
    _box_pairs_loop = kernels.numba.njit(cache=True)(_box_pairs_loop)


def join_rules(near, segment, weight, gap, existing, a: int, b: int, threshold: float,
               tolerance: float, covered_depth: float, touch: float) -> NDArray[np.bool_] | None:
    """The nodes (M,) of card a that join card b by :func:`debspring.coupling.detect`'s
    rules, from its candidates' geometry (``near``, ``segment``, ``weight``, ``gap``; a
    ``near`` is changed) and the ``existing`` contacts; None where numba is absent."""
    if not kernels.COMPILED:
        return None
    own = (existing.a == a) & (existing.b == b)
    back = (existing.a == b) & (existing.b == a)
    hit = np.zeros(len(near), np.bool_)
    _rules_loop(near, segment, weight, gap, existing.node[own], existing.node[back],
                existing.segment[back], np.ascontiguousarray(existing.weight[back], dtype=float),
                float(threshold), float(tolerance), float(covered_depth), float(touch), hit)
    return hit


def box_pairs(moving: list[int], positions: dict[int, Array], margin: float,
              fixed=()) -> list[tuple[int, int]] | None:
    """:func:`debspring.spring.contact_solver.box_pairs` compiled (its list, in its
    order), or None where numba is absent or the cards differ in node count."""
    if not kernels.COMPILED:
        return None
    others = list(moving) + [k for k in fixed if k not in moving]
    q = [positions[k] for k in others]
    if len({len(p) for p in q}) != 1:
        return None
    pairs = np.empty((len(q) * len(q), 2), np.int64)
    count = _box_pairs_loop(np.array(q, dtype=float), len(moving), float(margin), pairs)
    out = []
    for x, y in pairs[:count].tolist():
        out += [(others[x], others[y]), (others[y], others[x])]
    return out
