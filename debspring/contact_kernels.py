"""Compiled contact kernels: the closest points of nodes on another card's node chain, the
card-card contact candidates and whether two cards cross, compiled by numba when it is
installed.

They are the inner loops of contact detection (:mod:`debspring.obstacles`,
:mod:`debspring.coupling`, whose NumPy forms are the references the tests compare them
against), run at every pass of the active sets of a pile of cards, and stand apart from
the element kernels of :mod:`debspring.kernels`, which serve the beam's forces. They
share its switch: :data:`debspring.kernels.COMPILED` (numba installed and
``DEBSPRING_KERNELS`` not ``numpy``), read at every call, turns both on and off.
"""

from __future__ import annotations

import numpy as np

from . import kernels


def _candidates_loop(pts1, q0a, chain1, chain0, thickness, near, segment, weight, side,
                     normal, gap):
    """Card-card contact candidates, node by node: the arithmetic of
    :func:`debspring.coupling._candidates_numpy` (the reference, with the formulas)."""
    m, k = pts1.shape[0], chain1.shape[0]
    dist = np.empty(m)
    point = np.empty((m, 2))
    _closest_loop(pts1, chain1, dist, point, segment, weight)
    sweep = 0.0
    for i in range(k):
        dx, dy = chain1[i, 0] - chain0[i, 0], chain1[i, 1] - chain0[i, 1]
        sweep = max(sweep, np.sqrt(dx * dx + dy * dy))
    for i in range(m):
        mx, my = pts1[i, 0] - q0a[i, 0], pts1[i, 1] - q0a[i, 1]
        near[i] = dist[i] < thickness * 4.0 + np.sqrt(mx * mx + my * my) + sweep
        if not near[i]:
            continue
        j, t = segment[i], weight[i]
        # the side of b's face the node started on, by b's start configuration
        sx, sy = chain0[j + 1, 0] - chain0[j, 0], chain0[j + 1, 1] - chain0[j, 1]
        ln = np.sqrt(sx * sx + sy * sy)
        px = (1.0 - t) * chain0[j, 0] + t * chain0[j + 1, 0]
        py = (1.0 - t) * chain0[j, 1] + t * chain0[j + 1, 1]
        s = (q0a[i, 0] - px) * (-sy / ln) + (q0a[i, 1] - py) * (sx / ln)
        side[i] = -1.0 if s < 0.0 else 1.0
        # the normal at the end: the segment's, past an end of b the direction from it
        ex, ey = chain1[j + 1, 0] - chain1[j, 0], chain1[j + 1, 1] - chain1[j, 1]
        le = np.sqrt(ex * ex + ey * ey)
        nx, ny = side[i] * (-ey / le), side[i] * (ex / le)
        # the closest point as (1 - t) a + t b, the reference's rounding
        cx = (1.0 - t) * chain1[j, 0] + t * chain1[j + 1, 0]
        cy = (1.0 - t) * chain1[j, 1] + t * chain1[j + 1, 1]
        rx, ry = pts1[i, 0] - cx, pts1[i, 1] - cy
        past = False
        if j == 0:
            past = (pts1[i, 0] - chain1[0, 0]) * (chain1[1, 0] - chain1[0, 0]) + \
                (pts1[i, 1] - chain1[0, 1]) * (chain1[1, 1] - chain1[0, 1]) < 0.0
        if j == k - 2 and not past:
            past = (pts1[i, 0] - chain1[k - 1, 0]) * (chain1[k - 1, 0] - chain1[k - 2, 0]) + \
                (pts1[i, 1] - chain1[k - 1, 1]) * (chain1[k - 1, 1] - chain1[k - 2, 1]) > 0.0
        if past:
            d = np.sqrt(rx * rx + ry * ry)
            if d > 1e-12:
                nx, ny = rx / d, ry / d
        normal[i, 0], normal[i, 1] = nx, ny
        gap[i] = rx * nx + ry * ny - thickness


def _deep_pairs_loop(q1, q0, pair_a, pair_b, thickness, threshold, flags):
    """For each pair p of cards (rows pair_a[p], pair_b[p] of the stacks q1, q0 (C, N, 2)):
    whether a node of the first lies deeper than ``threshold`` (m, < 0) in the second, by
    the gaps of :func:`_candidates_loop` (the same arithmetic, so the same answer as
    :func:`debspring.coupling.detect`'s first test)."""
    m = q1.shape[1]
    near = np.zeros(m, np.bool_)
    side, gap = np.zeros(m), np.zeros(m)
    segment, weight, normal = np.empty(m, np.int64), np.empty(m), np.zeros((m, 2))
    for p in range(pair_a.shape[0]):
        a, b = pair_a[p], pair_b[p]
        gap[:] = 0.0
        _candidates_loop(q1[a], q0[a], q1[b], q0[b], thickness, near, segment, weight, side,
                         normal, gap)
        flags[p] = False
        for i in range(m):
            if gap[i] < threshold:
                flags[p] = True
                break


def _closest_loop(points, chain, dist, point, segment, param):
    # the arithmetic of obstacles.closest_on_polyline, point by point; the first of equal
    # distances wins, as with argmin
    for m in range(points.shape[0]):
        px, py = points[m, 0], points[m, 1]
        best = np.inf
        for k in range(chain.shape[0] - 1):
            ax, ay = chain[k, 0], chain[k, 1]
            dx, dy = chain[k + 1, 0] - ax, chain[k + 1, 1] - ay
            rx, ry = px - ax, py - ay
            dd = dx * dx + dy * dy
            t = (rx * dx + ry * dy) / (dd if dd > 0.0 else 1.0)
            t = min(max(t, 0.0), 1.0)
            ex, ey = rx - t * dx, ry - t * dy
            d2 = ex * ex + ey * ey
            if d2 < best:
                best = d2
                segment[m] = k
                param[m] = t
                point[m, 0] = ax + t * dx
                point[m, 1] = ay + t * dy
        dist[m] = np.sqrt(best)


def _gaps_loop(q, pair_a, pair_b, out):
    # per pair (a, b): the smallest distance of a node of card a from b's polyline, the
    # minimum of _closest_loop's distances (its scratch arrays reused pair after pair)
    n = q.shape[1]
    dist, point = np.empty(n), np.empty((n, 2))
    segment, param = np.empty(n, np.int64), np.empty(n)
    for p in range(pair_a.shape[0]):
        _closest_loop(q[pair_a[p]], q[pair_b[p]], dist, point, segment, param)
        out[p] = dist.min()


def _crossing_loop(p, q):
    # the orientation tests of coupling.crossing, the same products segment pair by
    # segment pair, to the first proper crossing
    for i in range(p.shape[0] - 1):
        a0x, a0y, a1x, a1y = p[i, 0], p[i, 1], p[i + 1, 0], p[i + 1, 1]
        eax, eay = a1x - a0x, a1y - a0y
        for j in range(q.shape[0] - 1):
            b0x, b0y, b1x, b1y = q[j, 0], q[j, 1], q[j + 1, 0], q[j + 1, 1]
            s = (eax * (b0y - a0y) - eay * (b0x - a0x)) * (eax * (b1y - a0y) - eay * (b1x - a0x))
            if s < 0.0:
                ebx, eby = b1x - b0x, b1y - b0y
                t = (ebx * (a0y - b0y) - eby * (a0x - b0x)) * (ebx * (a1y - b0y) - eby * (a1x - b0x))
                if t < 0.0:
                    return True
    return False


if kernels.COMPILED:
    # the closest points first: the candidates loop resolves them as a compiled function
    _closest_loop = kernels.numba.njit(cache=True)(_closest_loop)
    _candidates_loop = kernels.numba.njit(cache=True)(_candidates_loop)
    _deep_pairs_loop = kernels.numba.njit(cache=True)(_deep_pairs_loop)
    _crossing_loop = kernels.numba.njit(cache=True)(_crossing_loop)
    _gaps_loop = kernels.numba.njit(cache=True)(_gaps_loop)


def contact_candidates(pts1, q0a, chain1, chain0, thickness):
    """:func:`debspring.coupling._candidates_numpy` compiled: (near (M,) bool, segment
    (M,), weight (M,), side (M,), normal (M, 2), gap (M,) in m), the last three set where
    near only; None where numba is absent (the NumPy form costs ~150 us a pair of cards, at
    every pass of a pile of a dozen cards)."""
    if not kernels.COMPILED:
        return None
    m = len(pts1)
    near, side, gap = np.zeros(m, np.bool_), np.zeros(m), np.zeros(m)
    segment, weight, normal = np.empty(m, np.int64), np.empty(m), np.zeros((m, 2))
    _candidates_loop(*(np.ascontiguousarray(x, dtype=float) for x in (pts1, q0a, chain1, chain0)),
                     float(thickness), near, segment, weight, side, normal, gap)
    return near, segment, weight, side, normal, gap


def deep_pairs(q1, q0, pair_a, pair_b, thickness, threshold):
    """Which pairs of cards (indices ``pair_a``, ``pair_b`` (P,) into the stacks ``q1``,
    ``q0`` (C, N, 2) of end and start positions, m) have a node of the first deeper than
    ``threshold`` (m, < 0) in the second (P,) bool: the pairs where
    :func:`debspring.coupling.detect` can find a contact, all in one call; None where
    numba is absent."""
    if not kernels.COMPILED:
        return None
    flags = np.zeros(len(pair_a), np.bool_)
    _deep_pairs_loop(np.ascontiguousarray(q1, dtype=float), np.ascontiguousarray(q0, dtype=float),
                     np.asarray(pair_a, np.int64), np.asarray(pair_b, np.int64), float(thickness),
                     float(threshold), flags)
    return flags


def closest_on_polyline(points, chain):
    """:func:`debspring.obstacles.closest_on_polyline`, compiled; None where numba is absent
    (a few NumPy operations on (M, K) arrays cost ~60 us at card sizes, the loop ~2 us)."""
    if not kernels.COMPILED:
        return None
    m = len(points)
    dist, point = np.empty(m), np.empty((m, 2))
    segment, param = np.empty(m, np.int64), np.empty(m)
    _closest_loop(np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(chain, dtype=float),
                  dist, point, segment, param)
    return dist, point, segment, param


def smallest_gaps(q, pair_a, pair_b):
    """The smallest distance (P,) in m of a node of card ``pair_a[p]`` from the polyline
    of card ``pair_b[p]`` (indices into the stack ``q`` (C, N, 2) of positions, m): the
    minimum of :func:`closest_on_polyline`'s distances, every pair in one call; None
    where numba is absent (a call a pair cost ~16 us, mostly the call, where a deck's
    records measure twenty pairs a step)."""
    if not kernels.COMPILED:
        return None
    out = np.empty(len(pair_a))
    _gaps_loop(np.ascontiguousarray(q, dtype=float), np.asarray(pair_a, np.int64),
               np.asarray(pair_b, np.int64), out)
    return out


def crossing(p, q):
    """:func:`debspring.coupling.crossing` compiled: whether the node chains ``p`` and
    ``q`` (N, 2) in m cross; None where numba is absent (the NumPy form builds every pair
    of segments, ~40 us a pair of cards, at every accepted step of touching cards)."""
    if not kernels.COMPILED:
        return None
    return bool(_crossing_loop(np.ascontiguousarray(p, dtype=float),
                               np.ascontiguousarray(q, dtype=float)))
