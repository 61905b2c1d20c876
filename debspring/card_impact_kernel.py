"""The plastic impact of card-card contacts (:func:`debspring.card_impact.plastic_reset`)
in one compiled call.

The NumPy form builds each card's row matrix on its 2N velocities, the Delassus matrix
H = sum_k A_k W_k A_k^T of the active rows and the impulses' velocity change, some sixty
array operations a call on a few rows and 25 nodes: about 0.3 ms, at every active-set
pass of touching cards (a tenth of a release step). A row touches at most three nodes
(node i of card a; nodes j, j + 1 of card b), so the loops here visit those nodes only:
the same sums, in another order (round-off apart, the same impulses; the tests compare
them with the NumPy form). Shares the switch of :mod:`debspring.kernels`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kernels

Array = NDArray[np.float64]

#: Active-set passes over the rows' impulses (:func:`debspring.card_impact._impulses`).
PASSES = 4


def _terms(la, node, lb, seg, t, r):
    """The (card, node, coefficient) of row ``r``'s three node terms: +1 at node i of card
    a, -(1 - t) and -t at nodes j, j + 1 of card b (the row of
    :func:`debspring.contact_rows._row_matrix`)."""
    return ((la[r], node[r], 1.0), (lb[r], seg[r], -(1.0 - t[r])), (lb[r], seg[r] + 1, -t[r]))


def _relative(field, la, node, lb, seg, t, normal, r):
    """n_r . (x_a[i] - (1 - t) x_b[j] - t x_b[j + 1]) of the stacked field (C, N, 2)."""
    a, i, b, j, w = la[r], node[r], lb[r], seg[r], t[r]
    dx = field[a, i, 0] - ((1.0 - w) * field[b, j, 0] + w * field[b, j + 1, 0])
    dy = field[a, i, 1] - ((1.0 - w) * field[b, j, 1] + w * field[b, j + 1, 1])
    return normal[r, 0] * dx + normal[r, 1] * dy


def _delassus(W, n_moving, la, node, lb, seg, t, normal, idx):
    """H = sum_k A_k W_k A_k^T of the rows ``idx``: only the moving cards (the first
    ``n_moving`` of the stacks) move; a still card has infinite mass."""
    k = len(idx)
    H = np.zeros((k, k))
    for p in range(k):
        for q in range(p, k):
            s = 0.0
            for cp, ip, fp in _terms(la, node, lb, seg, t, idx[p]):
                if cp >= n_moving:
                    continue
                for cq, iq, fq in _terms(la, node, lb, seg, t, idx[q]):
                    if cq != cp or iq != ip:
                        continue
                    w = W[cp, ip]
                    ep, eq = normal[idx[p]], normal[idx[q]]
                    s += fp * fq * (ep[0] * (w[0, 0] * eq[0] + w[0, 1] * eq[1])
                                    + ep[1] * (w[1, 0] * eq[0] + w[1, 1] * eq[1]))
            H[p, q] = s
            H[q, p] = s
    return H


def _reset_loop(X, V, W, n_moving, la, node, lb, seg, t, normal, thickness, dt, share,
                compliance, out, impulse):
    """The impulses of :func:`debspring.card_impact._impulses` and the reset velocities of
    the moving cards into ``out`` (n_moving, N, 2) and ``impulse`` (m,); False where no
    row is left or the passes run out (``out`` then holds the start velocities)."""
    m = len(la)
    target, approach = np.empty(m), np.empty(m)
    for r in range(m):
        gap = _relative(X, la, node, lb, seg, t, normal, r) - thickness
        if share < 1.0 and gap < 0.0:
            gap = share * gap
        target[r] = -gap / dt
        approach[r] = _relative(V, la, node, lb, seg, t, normal, r)
    active = np.ones(m, np.bool_)
    for _ in range(PASSES):
        idx = np.flatnonzero(active)
        if not len(idx):
            return False
        H = _delassus(W, n_moving, la, node, lb, seg, t, normal, idx)
        biggest = H[0, 0]
        for p in range(len(idx)):
            biggest = max(biggest, H[p, p])
        stuck = False
        for p in range(len(idx)):
            if H[p, p] <= 1e-12 * max(biggest, 0.0):
                active[idx[p]] = False      # neither side can move along it
                stuck = True
        if stuck:
            continue
        for p in range(len(idx)):
            H[p, p] += compliance * biggest
        # loops, not target[idx] - approach[idx], np.all(p_all >= 0) and impulse[idx] =
        # p_all: numba compiles array expressions and fancy indexing to long code
        # (broadcasting, its error text) that is loaded at the first call
        rhs = np.empty(len(idx))
        for p in range(len(idx)):
            rhs[p] = target[idx[p]] - approach[idx[p]]
        p_all = np.linalg.solve(H, rhs)
        positive = True
        for p in range(len(idx)):
            positive = positive and p_all[p] >= 0.0
        if positive:
            _apply(W, n_moving, la, node, lb, seg, t, normal, idx, p_all, out)
            for p in range(len(idx)):
                impulse[idx[p]] = p_all[p]
            return True
        for p in range(len(idx)):
            if p_all[p] < 0.0:
                active[idx[p]] = False
    return False


def _apply(W, n_moving, la, node, lb, seg, t, normal, idx, p_all, out):
    """out += W A^T p on the moving cards' nodes (out holds their start velocities)."""
    push = np.zeros((n_moving, out.shape[1], 2))
    for p in range(len(idx)):
        r = idx[p]
        for c, i, f in _terms(la, node, lb, seg, t, r):
            if c < n_moving:
                push[c, i, 0] += f * normal[r, 0] * p_all[p]
                push[c, i, 1] += f * normal[r, 1] * p_all[p]
    for c in range(n_moving):
        for i in range(out.shape[1]):
            w = W[c, i]
            out[c, i, 0] += w[0, 0] * push[c, i, 0] + w[0, 1] * push[c, i, 1]
            out[c, i, 1] += w[1, 0] * push[c, i, 0] + w[1, 1] * push[c, i, 1]


def _relative_loop(field, la, node, lb, seg, t, normal, out):
    """:func:`_relative` of every contact into ``out`` (m,)."""
    for r in range(len(la)):
        out[r] = _relative(field, la, node, lb, seg, t, normal, r)


if kernels.COMPILED:
    _terms = kernels.numba.njit(cache=True, inline="always")(_terms)
    kernels.compile_all(globals(), ("_relative", "_delassus", "_apply", "_reset_loop",
        "_relative_loop"))


def reset(velocities: dict[int, Array], weights: dict[int, Array], contacts,
          positions: dict[int, Array], thickness: float, dt: float, fixed, share: float,
          compliance: float) -> tuple[dict[int, Array], Array] | None:
    """:func:`debspring.card_impact.plastic_reset`'s impulses and reset velocities
    compiled: (velocities (N, 2) in m/s by card, impulses (m,) in N s), the start
    velocities and zero impulses where no compressive set is found; None where numba is
    absent or the cards differ in node count (the NumPy form then runs)."""
    if not kernels.COMPILED:
        return None
    cards = sorted(velocities)
    named = set(contacts.a.tolist()) | set(contacts.b.tolist())
    others = sorted((named | set(fixed)) - set(cards))
    ids = cards + others
    n = len(velocities[cards[0]])
    if any(len(positions[k]) != n for k in ids if k in positions):
        return None
    zero = np.zeros((n, 2))
    # a card with no velocity field counts as still, one without positions at x = 0
    # (debspring.contact_rows._difference's convention)
    X = np.array([positions[k] if k in positions else zero for k in ids])
    V = np.array([velocities[k] if k in velocities else zero for k in ids])
    W = np.ascontiguousarray(np.array([weights[k] for k in cards]))
    at = np.zeros(max(ids) + 1, np.int64)
    at[ids] = np.arange(len(ids))
    out = np.array(V[:len(cards)])
    impulse = np.zeros(len(contacts))
    _reset_loop(X, V, W, len(cards), at[contacts.a], contacts.node, at[contacts.b],
                contacts.segment, np.ascontiguousarray(contacts.weight, dtype=float),
                np.ascontiguousarray(contacts.normal, dtype=float), float(thickness), float(dt),
                float(share), float(compliance), out, impulse)
    return {k: out[i] for i, k in enumerate(cards)}, impulse


def normal_relative(contacts, fields: dict[int, Array]) -> Array | None:
    """n . (x_a[i] - (1 - t) x_b[j] - t x_b[j + 1]) of each contact (m,) for the per-node
    ``fields`` (N, 2) by card (positions: the gaps plus the thickness, m; velocities: the
    approach, m/s), a card without a field counting as x = 0: the normal rows'
    :func:`debspring.contact_rows._relative`, compiled; None where numba is absent or the
    fields differ in node count."""
    if not kernels.COMPILED:
        return None
    named = sorted((set(contacts.a.tolist()) | set(contacts.b.tolist())) & set(fields))
    if not named or len({len(fields[k]) for k in named}) != 1:
        return None
    n = len(fields[named[0]])
    # two zero rows past the cards for a card without a field (_difference's convention)
    stack = np.zeros((len(named) + 1, n, 2))
    stack[:len(named)] = [fields[k] for k in named]
    at = np.full(max(int(contacts.a.max()), int(contacts.b.max())) + 1, len(named), np.int64)
    at[named] = np.arange(len(named))
    out = np.empty(len(contacts))
    _relative_loop(stack, at[contacts.a], contacts.node, at[contacts.b], contacts.segment,
                   np.ascontiguousarray(contacts.weight, dtype=float),
                   np.ascontiguousarray(contacts.normal, dtype=float), out)
    return out
