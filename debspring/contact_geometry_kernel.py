"""The geometry of persisting card-card contacts, compiled: their closest points, sides and
normals at a step's start (:func:`debspring.coupling.refresh`) and how deep each node lies
inside the other card (:func:`debspring.coupling.depths`).

Both are asked at every cluster step of touching cards (and the depths at every pass's
checks), a few NumPy operations per pair of cards on a handful of contacts: some 0.1 ms a
call where the arithmetic is a microsecond. Here one loop over the contacts does the
arithmetic of the NumPy forms (the references, with the formulas), with the closest point
of :func:`debspring.contact_kernels._closest_loop`; ``tests/test_contact_geometry_kernel.py``
compares them bit for bit. Shares the switch of :mod:`debspring.kernels`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import contact_kernels, kernels

Array = NDArray[np.float64]


def _left_normal(chain, j):
    """The unit left normal (x, y) of segment j of ``chain`` (coupling._left_normals)."""
    lx, ly = -(chain[j + 1, 1] - chain[j, 1]), chain[j + 1, 0] - chain[j, 0]
    length = np.sqrt(lx * lx + ly * ly)
    return lx / length, ly / length


def _inside(chain, px, py, j):
    """Whether (px, py) projects onto ``chain`` and not past an end (coupling._inside)."""
    n = chain.shape[0]
    if j == 0 and (px - chain[0, 0]) * (chain[1, 0] - chain[0, 0]) + \
            (py - chain[0, 1]) * (chain[1, 1] - chain[0, 1]) < 0.0:
        return False
    if j == n - 2 and (px - chain[n - 1, 0]) * (chain[n - 1, 0] - chain[n - 2, 0]) + \
            (py - chain[n - 1, 1]) * (chain[n - 1, 1] - chain[n - 2, 1]) > 0.0:
        return False
    return True


def _refresh_loop(q, la, node, lb, thickness, keep_sides, segment, weight, side, normal):
    """Closest segment, weight, side and normal of each contact (node ``node[r]`` of stack
    row ``la[r]`` on the chain of row ``lb[r]`` of ``q`` (C, N, 2), m), in place; the
    sides kept where ``keep_sides`` (coupling.refresh with thickness None)."""
    dist, point = np.empty(1), np.empty((1, 2))
    seg, param = np.empty(1, np.int64), np.empty(1)
    for r in range(len(la)):
        chain = q[lb[r]]
        pts = q[la[r], node[r]:node[r] + 1]
        contact_kernels._closest_loop(pts, chain, dist, point, seg, param)
        j = seg[0]
        px, py = pts[0, 0], pts[0, 1]
        segment[r], weight[r] = j, param[0]
        lx, ly = _left_normal(chain, j)
        inside = _inside(chain, px, py, j)
        if not keep_sides and dist[0] > 0.5 * thickness and inside:
            now = np.sign((px - point[0, 0]) * lx + (py - point[0, 1]) * ly)
            if now != 0.0:
                side[r] = now
        nx, ny = side[r] * lx, side[r] * ly
        if not inside:      # past an end: the direction from it, the capsule's edge
            rx, ry = px - point[0, 0], py - point[0, 1]
            d = np.sqrt(rx * rx + ry * ry)
            if d > 1e-12:
                nx, ny = rx / d, ry / d
        normal[r, 0], normal[r, 1] = nx, ny


def _depths_loop(q, la, node, lb, thickness, out):
    """thickness - the distance (m) of each contact's node from the other card's chain;
    0 where a card has no positions (row -1)."""
    dist, point = np.empty(1), np.empty((1, 2))
    seg, param = np.empty(1, np.int64), np.empty(1)
    for r in range(len(la)):
        if la[r] < 0 or lb[r] < 0:
            out[r] = 0.0
            continue
        contact_kernels._closest_loop(q[la[r], node[r]:node[r] + 1], q[lb[r]], dist, point,
                                      seg, param)
        out[r] = thickness - dist[0]


if kernels.COMPILED:
    kernels.compile_all(globals(), ("_left_normal", "_inside", "_refresh_loop", "_depths_loop"))


def _stacked(contacts, positions: dict[int, Array]):
    """The positions of the cards ``contacts`` name (C, N, 2) and each contact's rows
    there (-1 for a card without positions); None where they differ in node count."""
    cards = set(contacts.a.tolist()) | set(contacts.b.tolist())
    named = sorted(cards & set(positions))
    if not named or len({len(positions[k]) for k in named}) != 1:
        return None
    at = np.full(max(cards) + 1, -1, np.int64)
    at[named] = np.arange(len(named))
    return np.array([positions[k] for k in named], dtype=float), at[contacts.a], at[contacts.b]


def refresh(out, positions: dict[int, Array], thickness: float | None) -> bool:
    """:func:`debspring.coupling.refresh`'s geometry on the copy ``out`` in place; False
    where numba is absent or the cards differ in node count (the NumPy form then runs)."""
    if not kernels.COMPILED:
        return False
    stacked = _stacked(out, positions)
    if stacked is None:
        return False
    q, la, lb = stacked
    if (la < 0).any() or (lb < 0).any():
        return False        # the NumPy form raises on a card without positions: let it
    _refresh_loop(q, la, out.node, lb, 0.0 if thickness is None else float(thickness),
                  thickness is None, out.segment, out.weight, out.side, out.normal)
    return True


def depths(contacts, positions: dict[int, Array], thickness: float) -> Array | None:
    """:func:`debspring.coupling.depths` compiled (m,), m; None where numba is absent or
    the cards differ in node count."""
    if not kernels.COMPILED:
        return None
    out = np.zeros(len(contacts))
    stacked = _stacked(contacts, positions)
    if stacked is None:
        return None if len(contacts) else out
    q, la, lb = stacked
    _depths_loop(q, la, contacts.node, lb, float(thickness), out)
    return out
