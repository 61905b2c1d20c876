"""Compiled active-set rules of a card's contacts with its obstacles: the split of the
trial's reaction among the obstacles, the join / leave / stick-slip rules of
:meth:`debspring.contact.ContactSet.update` with the ground's, the thumb's and another
card's closest points, and the refresh of :meth:`~debspring.contact.ContactSet.prepare`,
one call a card, compiled by numba when it is installed.

A card's contact set calls these at every pass of the active set on arrays of 25 nodes,
where NumPy's microsecond a call costs far more than the arithmetic. The loops do the
same arithmetic as the NumPy reference (:mod:`debspring.contact_rules` with the formulas
and their sources, :mod:`debspring.obstacles` for the queries), node by node, which the
tests compare them against (tests/test_contact_set_kernel.py). The obstacles they know
are those with a compiled description (:meth:`debspring.obstacles.Obstacle.description`:
half-planes and polylines); the others (the frozen stack, whose closest point finds the
roots of a polynomial) keep the Python path. The switch is
:data:`debspring.kernels.COMPILED` and this module's :data:`ENABLED`.

The state of the set is kept in four arrays, one row an obstacle (the bank of
:class:`~debspring.contact.ContactSet`): ``mode`` (K, N) int8, ``fb`` (K, N, 9) float:
normal (2), target, speed, normal force, surface velocity (2), weight, slip (the ``F_``
columns); ``ib`` (K, N) int64: segment; ``bb`` (K, N, 4) uint8: joined, let go
(0 / 1) and switches, the per-step memory of the rules, and implicit (0 / 1), the nodes
whose friction the solve carries.
"""

from __future__ import annotations

import numpy as np

from . import contact_kernels, kernels
from .obstacles import (CLEAR_SLACK, D_ALONG, D_DEPTH, D_EXTENT, D_FRICTION, D_HAS_ALONG,
                        D_KIND, D_LENGTH, D_NORMAL, D_OFFSET, D_ORIGIN, D_START, D_STICK_SLIP,
                        KIND_HALF_PLANE, KIND_POLYLINE)

#: Whether the contact sets use the compiled rules (False: the NumPy reference, which
#: tests/test_contact_set_kernel.py compares them against).
ENABLED = True

#: Columns of the float bank ``fb``.
F_NORMAL, F_TARGET, F_SPEED, F_FORCE, F_SURFACE, F_WEIGHT, F_SLIP = 0, 2, 3, 4, 5, 7, 8
F_SIZE = 9
#: Columns of the byte bank ``bb``.
B_JOINED, B_LET_GO, B_SWITCHES, B_IMPLICIT, B_SIZE = 0, 1, 2, 3, 4
#: The operations of :func:`_rules`.
OP_SPLIT, OP_UPDATE, OP_RULES, OP_PREPARE = 0, 1, 2, 3
# modes (debspring.contact_rules) and its Coulomb cone's slack and switch limit
_FREE, _CONTACT, _STICK = 0, 1, 2
_MAX_SWITCHES = 2
_CONE = 1e-3


def available() -> bool:
    """Whether the compiled rules are in use (numba, :data:`debspring.kernels.COMPILED`
    and :data:`ENABLED`)."""
    return ENABLED and kernels.COMPILED


def _split(mode, fb, reaction, parts):
    """parts[r, 0 / 1] = the reaction's components along n / t of obstacle r at the nodes
    it alone holds (ContactSet.split_reaction); the count of nodes held by several, whose
    least-squares share the caller adds."""
    k, n = mode.shape
    parts[:] = 0.0
    multi = 0
    for i in range(n):
        count = 0
        for r in range(k):
            if mode[r, i] != _FREE:
                count += 1
        if count > 1:
            multi += 1
        if count != 1:
            continue
        for r in range(k):
            if mode[r, i] != _FREE:
                nx, ny = fb[r, i, 0], fb[r, i, 1]
                parts[r, 0, i] = reaction[i, 0] * nx + reaction[i, 1] * ny
                parts[r, 1, i] = reaction[i, 0] * (-ny) + reaction[i, 1] * nx
    return multi


def _half_gap(d, x, y):
    """The gap of HalfPlane.clear_of at (x, y), m (its operations in its order)."""
    return (x - d[D_ORIGIN]) * d[D_NORMAL] + (y - d[D_ORIGIN + 1]) * d[D_NORMAL + 1] - d[D_OFFSET]


def _clear(d, q, nodes, m, depth):
    """Obstacle.clear_of of the nodes ``nodes[:m]`` of q for ``depth`` (m): a half-plane's
    smallest gap above the slack (polylines: never clear)."""
    if d[D_KIND] != KIND_HALF_PLANE:
        return False
    low = np.inf
    for k in range(m):
        low = min(low, _half_gap(d, q[nodes[k], 0], q[nodes[k], 1]))
    return low > CLEAR_SLACK - depth


def _applies(d, x, y):
    """HalfPlane.applies at (x, y) (polylines: always)."""
    if d[D_KIND] != KIND_HALF_PLANE:
        return True
    rx, ry = x - d[D_ORIGIN], y - d[D_ORIGIN + 1]
    inside = rx * d[D_NORMAL] + ry * d[D_NORMAL + 1] - d[D_OFFSET] > -d[D_DEPTH]
    if d[D_HAS_ALONG] != 0.0:
        inside = inside and rx * d[D_ALONG] + ry * d[D_ALONG + 1] <= d[D_EXTENT]
    return inside


def _query(d, chains, pts, gap, normal, point, inside, sv, segment, weight):
    """Obstacle.query of the points ``pts`` (M, 2): HalfPlane's or Polyline's arithmetic."""
    m = pts.shape[0]
    if d[D_KIND] == KIND_HALF_PLANE:
        nx, ny = d[D_NORMAL], d[D_NORMAL + 1]
        for i in range(m):
            rx, ry = pts[i, 0] - d[D_ORIGIN], pts[i, 1] - d[D_ORIGIN + 1]
            dist = rx * nx + ry * ny
            gap[i] = dist - d[D_OFFSET]
            inside[i] = _applies(d, pts[i, 0], pts[i, 1])
            normal[i, 0], normal[i, 1] = nx, ny
            point[i, 0], point[i, 1] = pts[i, 0] - dist * nx, pts[i, 1] - dist * ny
            sv[i, 0], sv[i, 1] = 0.0, 0.0
        return
    s, length = int(d[D_START]), int(d[D_LENGTH])
    pos, vel = chains[0, s:s + length], chains[1, s:s + length]
    dist = np.empty(m)
    contact_kernels._closest_loop(pts, pos, dist, point, segment, weight)
    for i in range(m):
        j, t = segment[i], weight[i]
        if dist[i] > 1e-12:
            normal[i, 0] = (pts[i, 0] - point[i, 0]) / dist[i]
            normal[i, 1] = (pts[i, 1] - point[i, 1]) / dist[i]
        else:      # on the mid-line: the segment's left normal
            lx, ly = -(pos[j + 1, 1] - pos[j, 1]), pos[j + 1, 0] - pos[j, 0]
            ln = np.sqrt(lx * lx + ly * ly)
            normal[i, 0], normal[i, 1] = lx / ln, ly / ln
        sv[i, 0] = (1.0 - t) * vel[j, 0] + t * vel[j + 1, 0]
        sv[i, 1] = (1.0 - t) * vel[j, 1] + t * vel[j + 1, 1]
        gap[i] = dist[i] - d[D_OFFSET]
        inside[i] = True


def _pos(x):
    """numpy.maximum(x, 0.0) of a scalar."""
    return x if (x >= 0.0 or x != x) else 0.0


def _larger(a, b):
    """Python's max(a, b) of two floats."""
    return b if b > a else a


def _tangent_speed(fb, r, i, vx, vy):
    """(v - v_s) . t at node i of obstacle r, t = (-n_y, n_x) its tangent, m/s."""
    return (vx - fb[r, i, F_SURFACE]) * (-fb[r, i, 1]) + \
        (vy - fb[r, i, F_SURFACE + 1]) * fb[r, i, 0]


def _load_change(fb, r, parts, nodes, change):
    """The largest relative change (-) of the loads R_n of ``nodes`` (bool (N,)), scaled
    by the largest new one, against ``change``: ActiveSetRules' measure."""
    scale, step = 0.0, 0.0
    first = True
    for i in range(nodes.shape[0]):
        if nodes[i]:
            new = _pos(parts[r, 0, i])
            scale = new if first else _larger(scale, new)
            jump = abs(new - fb[r, i, F_FORCE])
            step = jump if first else _larger(step, jump)
            first = False
    scale = _larger(scale, 1e-12)
    return _larger(change, step / scale), scale


def _stick_slip(r, d, mode, fb, ib, bb, parts, vm, keep, counts):
    """ActiveSetRules._stick_slip on the kept nodes of obstacle r (Wriggers 2006, sec.
    5.2): Coulomb's cone switches stick to slip, a reversed slip sticks; the lagged loads'
    change goes to counts[4]."""
    n = mode.shape[1]
    mu = d[D_FRICTION]
    lagged = np.zeros(n, np.bool_)
    for i in range(n):
        if not keep[i]:
            continue
        rt = parts[r, 1, i]
        may = bb[r, i, B_SWITCHES] < _MAX_SWITCHES
        limit = mu * _pos(parts[r, 0, i]) * (1.0 + _CONE)
        to_slip = may and mode[r, i] == _STICK and abs(rt) > limit
        vt = _tangent_speed(fb, r, i, vm[i, 0], vm[i, 1])
        to_stick = may and mode[r, i] == _CONTACT and fb[r, i, F_SLIP] * vt > 0.0
        if to_slip:
            fb[r, i, F_SLIP] = np.sign(rt)
            mode[r, i] = _CONTACT
            counts[3] += 1.0
        if to_stick:
            mode[r, i] = _STICK
            counts[2] += 1.0
        if to_slip or to_stick:
            bb[r, i, B_SWITCHES] += 1
        lagged[i] = mode[r, i] == _CONTACT and bb[r, i, B_IMPLICIT] == 0
    if lagged.any():
        counts[4] = _load_change(fb, r, parts, lagged, counts[4])[0]


def _regularised(r, mode, fb, parts, vm, keep, eps, counts):
    """The loads and slip speeds of the regularised law on the kept nodes of obstacle r
    (ActiveSetRules._leave), their largest relative change to counts[4]."""
    change, scale = _load_change(fb, r, parts, keep, counts[4])
    step = 0.0
    first = True
    for i in range(keep.shape[0]):
        if keep[i]:
            vt = _tangent_speed(fb, r, i, vm[i, 0], vm[i, 1])
            s_new = np.sqrt(vt * vt + eps**2)
            w = _pos(parts[r, 0, i]) / scale
            x = w * abs(s_new - fb[r, i, F_SPEED]) / s_new
            step = x if first else _larger(step, x)
            first = False
            fb[r, i, F_SPEED] = s_new
    counts[4] = _larger(change, step)


def _leave(r, d, mode, fb, ib, bb, parts, vm, eps, counts, leave):
    """ActiveSetRules._leave on obstacle r: the held nodes whose reaction along n turned
    tensile leave (paper Alg. 1, second loop; once in a step for a node that joined in
    it), the friction loads of the others; ``leave`` (N,) bool is set."""
    n = mode.shape[1]
    keep = np.zeros(n, np.bool_)
    for i in range(n):
        leave[i] = False
        if mode[r, i] == _FREE:
            continue
        joined = bb[r, i, B_JOINED] != 0
        leave[i] = parts[r, 0, i] < 0.0 and (not joined or bb[r, i, B_LET_GO] == 0)
        if leave[i] and joined:
            bb[r, i, B_LET_GO] = 1
        keep[i] = not leave[i]
    if d[D_STICK_SLIP] != 0.0 and d[D_FRICTION] > 0.0:
        _stick_slip(r, d, mode, fb, ib, bb, parts, vm, keep, counts)
    elif keep.any() and d[D_FRICTION] > 0.0:
        _regularised(r, mode, fb, parts, vm, keep, eps, counts)
    for i in range(n):
        if mode[r, i] != _FREE:
            fb[r, i, F_FORCE] = _pos(parts[r, 0, i])
        if leave[i]:
            mode[r, i] = _FREE
            counts[1] += 1.0


def _join(r, d, chains, mode, fb, ib, bb, q0, v0, q1, free, dt, eps, tol, counts):
    """The join rule on obstacle r (ActiveSetRules._join): a free node whose end position
    penetrates is held along the normal of its exact closest point (paper sec. 3.4),
    with the normal velocity that ends the step on the contact curve."""
    idx = np.flatnonzero(free)
    m = idx.shape[0]
    if m == 0 or _clear(d, q1, idx, m, tol):
        return
    pts = np.empty((m, 2))
    for k in range(m):
        pts[k, 0], pts[k, 1] = q1[idx[k], 0], q1[idx[k], 1]
    gap, inside, seg, wt = np.empty(m), np.empty(m, np.bool_), np.zeros(m, np.int64), np.zeros(m)
    normal, point, sv = np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2))
    _query(d, chains, pts, gap, normal, point, inside, sv, seg, wt)
    held = _STICK if (d[D_STICK_SLIP] != 0.0 and d[D_FRICTION] > 0.0) else _CONTACT
    for k in range(m):
        if not (inside[k] and gap[k] < -tol):
            continue
        i = idx[k]
        nx, ny = normal[k, 0], normal[k, 1]
        fb[r, i, 0], fb[r, i, 1] = nx, ny
        fb[r, i, F_SURFACE], fb[r, i, F_SURFACE + 1] = sv[k, 0], sv[k, 1]
        g0 = (q0[i, 0] - point[k, 0]) * nx + (q0[i, 1] - point[k, 1]) * ny - d[D_OFFSET]
        fb[r, i, F_TARGET] = -g0 / dt
        if d[D_KIND] == KIND_POLYLINE:
            ib[r, i] = seg[k]
            fb[r, i, F_WEIGHT] = wt[k]
        mode[r, i] = held
        fb[r, i, F_SLIP] = 0.0
        fb[r, i, F_FORCE] = 0.0
        vt = _tangent_speed(fb, r, i, v0[i, 0], v0[i, 1])
        fb[r, i, F_SPEED] = np.sqrt(vt * vt + eps**2)
        bb[r, i, B_JOINED] = 1
        counts[0] += 1.0


def _rules_row(r, desc, chains, mode, fb, ib, bb, parts, q0, v0, q1, vm, dt, eps, tol, counts):
    """ActiveSetRules.update for obstacle r: leave, join, and the held nodes past the
    obstacle's extent let go."""
    d = desc[r]
    n = mode.shape[1]
    free = np.ones(n, np.bool_)
    if (mode[r] != _FREE).any():
        leave = np.empty(n, np.bool_)
        _leave(r, d, mode, fb, ib, bb, parts, vm, eps, counts, leave)
        for i in range(n):
            free[i] = mode[r, i] == _FREE and not leave[i]
    elif _clear(d, q1, np.arange(n), n, tol):
        return                   # nothing held, nothing to join
    _join(r, d, chains, mode, fb, ib, bb, q0, v0, q1, free, dt, eps, tol, counts)
    for i in range(n):           # slid off the thumb's tip
        if mode[r, i] != _FREE and not _applies(d, q1[i, 0], q1[i, 1]):
            mode[r, i] = _FREE
            counts[1] += 1.0


def _prepare(desc, chains, mode, fb, ib, q0, dt):
    """ContactSet.prepare for the known obstacles: the held nodes' normals, surface
    velocities and prescribed normal velocities v_n = -gap(q0) / dt."""
    for r in range(mode.shape[0]):
        d = desc[r]
        if d[D_KIND] != KIND_HALF_PLANE and d[D_KIND] != KIND_POLYLINE:
            continue
        idx = np.flatnonzero(mode[r] != _FREE)
        m = idx.shape[0]
        if m == 0:
            continue
        pts = np.empty((m, 2))
        for k in range(m):
            pts[k, 0], pts[k, 1] = q0[idx[k], 0], q0[idx[k], 1]
        gap, inside = np.empty(m), np.empty(m, np.bool_)
        seg, wt = np.zeros(m, np.int64), np.zeros(m)
        normal, point, sv = np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2))
        _query(d, chains, pts, gap, normal, point, inside, sv, seg, wt)
        for k in range(m):
            i = idx[k]
            fb[r, i, 0], fb[r, i, 1] = normal[k, 0], normal[k, 1]
            fb[r, i, F_TARGET] = -gap[k] / dt
            fb[r, i, F_SURFACE], fb[r, i, F_SURFACE + 1] = sv[k, 0], sv[k, 1]
            if d[D_KIND] == KIND_POLYLINE:
                ib[r, i] = seg[k]
                fb[r, i, F_WEIGHT] = wt[k]


def _rules(op, desc, chains, mode, fb, ib, bb, parts, q0, v0, q1, vm, reaction, dt, eps, tol,
           counts):
    """The one entry point: OP_SPLIT the reaction's split into ``parts`` (returns the
    count of nodes several obstacles hold, left to the caller); OP_UPDATE the split, then,
    where no node is held twice, the rules of every known obstacle; OP_RULES the rules
    with ``parts`` given; OP_PREPARE the step's refresh from q0. ``counts`` (5,): joined,
    left, stuck, slipped, largest friction change."""
    if op == OP_PREPARE:
        _prepare(desc, chains, mode, fb, ib, q0, dt)
        return 0
    if op != OP_RULES:
        multi = _split(mode, fb, reaction, parts)
        if op == OP_SPLIT or multi:
            return multi
    counts[:] = 0.0
    for r in range(mode.shape[0]):
        if desc[r, D_KIND] == KIND_HALF_PLANE or desc[r, D_KIND] == KIND_POLYLINE:
            _rules_row(r, desc, chains, mode, fb, ib, bb, parts, q0, v0, q1, vm, dt, eps, tol,
                       counts)
    return 0


if kernels.COMPILED:
    kernels.compile_all(globals(), ("_split", "_half_gap", "_clear", "_applies", "_query",
        "_pos", "_larger", "_tangent_speed", "_load_change", "_stick_slip", "_regularised",
        "_leave", "_join", "_rules_row", "_prepare", "_rules"))
