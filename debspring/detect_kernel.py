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

from . import contact_kernels, kernels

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


def _pairs_loop(q1s, q0s, pair_a, pair_b, la, lnode, lb, lseg, lweight, thickness,
                threshold, tolerance, covered_depth, touch, out_i, out_f):
    """:func:`debspring.coupling.detect` of every pair (pair_a[p] on pair_b[p], rows of the
    stacks ``q1s``, ``q0s`` (C, N, 2), m), in order, each against the contacts ``l*``
    (rows of the stacks, -1 for other cards) and those it found for the pair the other
    way round; the new contacts into ``out_i`` (a, node, b, segment) and ``out_f``
    (weight, normal x, normal y, side); their number."""
    n = q1s.shape[1]
    near, side, gap = np.zeros(n, np.bool_), np.zeros(n), np.zeros(n)
    segment, weight, normal = np.empty(n, np.int64), np.empty(n), np.zeros((n, 2))
    hit = np.zeros(n, np.bool_)
    found = 0
    for p in range(len(pair_a)):
        a, b = pair_a[p], pair_b[p]
        side[:], gap[:], normal[:] = 0.0, 0.0, 0.0
        contact_kernels._candidates_loop(q1s[a], q0s[a], q1s[b], q0s[b], thickness, near,
                                         segment, weight, side, normal, gap)
        deep = False
        for i in range(n):
            deep = deep or gap[i] < threshold
        if not deep:
            continue
        own = lnode[(la == a) & (lb == b)]
        back = np.flatnonzero((la == b) & (lb == a))
        mine = np.flatnonzero((out_i[:found, 0] == b) & (out_i[:found, 2] == a))
        back_node = np.concatenate((lnode[back], out_i[mine, 1]))
        back_segment = np.concatenate((lseg[back], out_i[mine, 3]))
        back_weight = np.concatenate((lweight[back], out_f[mine, 0]))
        hit[:] = False
        _rules_loop(near, segment, weight, gap, own, back_node, back_segment, back_weight,
                    threshold, tolerance, covered_depth, touch, hit)
        for i in range(n):
            if hit[i]:
                out_i[found, 0], out_i[found, 1], out_i[found, 2] = a, i, b
                out_i[found, 3] = segment[i]
                out_f[found, 0] = weight[i]
                out_f[found, 1], out_f[found, 2] = normal[i, 0], normal[i, 1]
                out_f[found, 3] = side[i]
                found += 1
    return found


if kernels.COMPILED:
    kernels.compile_all(globals(), ("_covered_loop", "_mirrored_one", "_rules_loop",
        "_box_pairs_loop", "_pairs_loop"))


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


def candidates(pairs: list[tuple[int, int]], q0: dict[int, Array], q1: dict[int, Array],
               thickness: float, existing, tolerance: float, covered_depth: float,
               touch: float):
    """:func:`debspring.coupling.detect` of every ordered pair of ``pairs`` in one call,
    each against the ``existing`` contacts and those found the other way round before it
    (the search of :meth:`debspring.spring.semismooth_contact._SemismoothPasses._candidates`):
    the new contacts, pair after pair (a CardContacts), or None where numba is absent or
    the cards differ in node count."""
    from .coupling import CardContacts
    if not kernels.COMPILED:
        return None
    ids = sorted({k for pair in pairs for k in pair})
    n = len(q1[ids[0]])
    if any(len(q1[k]) != n for k in ids):
        return None
    at = np.full(max(ids + [int(existing.a.max(initial=0)), int(existing.b.max(initial=0))]) + 1,
                 -1, np.int64)
    at[ids] = np.arange(len(ids))
    pa = np.array([at[a] for a, _ in pairs], np.int64)
    pb = np.array([at[b] for _, b in pairs], np.int64)
    out_i = np.empty((len(pairs) * n, 4), np.int64)
    out_f = np.empty((len(pairs) * n, 4))
    count = _pairs_loop(np.array([q1[k] for k in ids], dtype=float),
                        np.array([q0[k] for k in ids], dtype=float), pa, pb,
                        at[existing.a], existing.node, at[existing.b], existing.segment,
                        np.ascontiguousarray(existing.weight, dtype=float), float(thickness),
                        max(-covered_depth, -tolerance), float(tolerance), float(covered_depth),
                        float(touch), out_i, out_f)
    ids_arr = np.array(ids, np.int64)
    i, f = out_i[:count], out_f[:count]
    m = count
    return CardContacts(ids_arr[i[:, 0]], i[:, 1].copy(), ids_arr[i[:, 2]], i[:, 3].copy(),
                        f[:, 0].copy(), f[:, 1:3].copy(), f[:, 3].copy(), np.ones(m, bool),
                        np.ones(m), np.zeros(m), np.zeros(m), np.ones(m, bool),
                        np.zeros(m, np.int64))
