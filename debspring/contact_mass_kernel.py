"""Compiled mass modification of a card's obstacle contacts: the rows of
:meth:`debspring.contact.ContactSet.constraints` combined with the hand's constraints
node by node (Baraff & Witkin 1998, sec. 5), the sliding nodes that carry their Coulomb
friction in the solve, and the plastic reset of :func:`debspring.contact.impact_reset`,
one call a card, compiled by numba when it is installed.

The NumPy reference (:mod:`debspring.contact`) takes a 2x2 eigen-decomposition per
touched node with ``numpy.linalg.eigh``; here it is the closed form of LAPACK's DLAEV2
(Anderson et al. 1999, LAPACK Users' Guide; the 2x2 step of the QL iteration that
``eigh`` runs), which agrees with it to round-off; the projector and the velocity do not
depend on the eigenvectors' signs. It reads the bank of the set (:mod:`debspring.
contact_set_kernel`, its ``F_`` and ``B_`` columns) and the obstacles' descriptions
(:meth:`debspring.obstacles.Obstacle.description`); the switch is
:func:`debspring.contact_set_kernel.available`.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .contact_set_kernel import B_IMPLICIT, F_SLIP, F_SURFACE, F_TARGET
from .obstacles import D_FRICTION, D_KIND, D_STICK_SLIP, KIND_NONE

#: The operations of :func:`_mass`.
OP_CONSTRAINTS, OP_IMPACT = 0, 1
_FREE, _CONTACT, _STICK = 0, 1, 2
#: The hand's constraints sit apart from a contact's: a node they hold slides without the
#: implicit friction (ContactSet._coulomb_rows); what slide_with_friction lets pass as held.
_HELD_TOLERANCE = 1e-9


def _eig2(a, b, c):
    """Eigenvalues rt1 (larger in modulus), rt2 and the unit eigenvector (cs1, sn1) of
    rt1 of the symmetric [[a, b], [b, c]]: LAPACK's DLAEV2, step by step."""
    sm, df, tb = a + c, a - c, b + b
    adf, ab = abs(df), abs(tb)
    acmx, acmn = (a, c) if abs(a) > abs(c) else (c, a)
    if adf > ab:
        rt = adf * np.sqrt(1.0 + (ab / adf) ** 2)
    elif adf < ab:
        rt = ab * np.sqrt(1.0 + (adf / ab) ** 2)
    else:
        rt = ab * np.sqrt(2.0)
    if sm < 0.0:
        rt1, sgn1 = 0.5 * (sm - rt), -1
        rt2 = (acmx / rt1) * acmn - (b / rt1) * b
    elif sm > 0.0:
        rt1, sgn1 = 0.5 * (sm + rt), 1
        rt2 = (acmx / rt1) * acmn - (b / rt1) * b
    else:
        rt1, rt2, sgn1 = 0.5 * rt, -0.5 * rt, 1
    cs, sgn2 = (df + rt, 1) if df >= 0.0 else (df - rt, -1)
    if abs(cs) > ab:
        ct = -tb / cs
        sn1 = 1.0 / np.sqrt(1.0 + ct * ct)
        cs1 = ct * sn1
    elif ab == 0.0:
        cs1, sn1 = 1.0, 0.0
    else:
        tn = -cs / tb
        cs1 = 1.0 / np.sqrt(1.0 + tn * tn)
        sn1 = tn * cs1
    if sgn1 == sgn2:
        cs1, sn1 = -sn1, cs1
    return rt1, rt2, cs1, sn1


def _add_row(a, b, i, dx, dy, val):
    """a_i += d d^T, b_i += d val: one row d . v = val of node i."""
    a[i, 0, 0] += dx * dx
    a[i, 0, 1] += dx * dy
    a[i, 1, 0] += dy * dx
    a[i, 1, 1] += dy * dy
    b[i, 0] += dx * val
    b[i, 1] += dy * val


def _solve_node(a, b, i, out_proj, out_vel):
    """The projector onto the unconstrained subspace of node i and its prescribed
    velocity, the least-squares solution of its rows (ContactSet.constraints)."""
    hi, lo, c, s = _eig2(a[i, 0, 0], a[i, 1, 0], a[i, 1, 1])
    # eigh's order: ascending eigenvalues, eigenvectors as columns k
    lam = (lo, hi)
    vec = ((-s, c), (c, s))          # vec[k] = (x, y) of column k
    threshold = 1e-6 * max(max(lo, hi), 1.0)
    coeff = [0.0, 0.0]
    proj = np.zeros((2, 2))
    for k in range(2):
        keep = 1.0 if lam[k] > threshold else 0.0
        for p in range(2):
            for q in range(2):
                proj[p, q] += vec[k][p] * vec[k][q] * keep
        coeff[k] = (vec[k][0] * b[i, 0] + vec[k][1] * b[i, 1]) / (lam[k] if keep else 1.0) * keep
    for p in range(2):
        for q in range(2):
            out_proj[i, p, q] = (1.0 if p == q else 0.0) - proj[p, q]
        out_vel[i, p] = vec[0][p] * coeff[0] + vec[1][p] * coeff[1]


def _constraints(mode, fb, proj, vel, out_proj, out_vel, rows):
    """The mass modification of the hand's (proj, vel) and every obstacle's rows, into
    (out_proj, out_vel) at the nodes with rows; ``rows`` (N,) counts them."""
    k, n = mode.shape
    a, b = np.empty((n, 2, 2)), np.empty((n, 2))
    for i in range(n):            # the base's constrained subspace I - S and (I - S) z
        for p in range(2):
            for q in range(2):
                a[i, p, q] = (1.0 if p == q else 0.0) - proj[i, p, q]
        for p in range(2):
            b[i, p] = a[i, p, 0] * vel[i, 0] + a[i, p, 1] * vel[i, 1]
    for r in range(k):            # ContactSet.rows' order: an obstacle's normals, then tangents
        for i in range(n):
            if mode[r, i] != _FREE:
                nx, ny = fb[r, i, 0], fb[r, i, 1]
                val = fb[r, i, F_TARGET] + (fb[r, i, F_SURFACE] * nx + fb[r, i, F_SURFACE + 1] * ny)
                _add_row(a, b, i, nx, ny, val)
                rows[i] += 1
        for i in range(n):
            if mode[r, i] == _STICK:
                tx, ty = -fb[r, i, 1], fb[r, i, 0]
                _add_row(a, b, i, tx, ty, fb[r, i, F_SURFACE] * tx + fb[r, i, F_SURFACE + 1] * ty)
                rows[i] += 1
    for i in range(n):
        if rows[i]:
            _solve_node(a, b, i, out_proj, out_vel)


def _coulomb(desc, mode, fb, bb, proj, out_proj, rows, cnodes, cblocks):
    """ContactSet._coulomb_rows: the sliding nodes of exact-Coulomb obstacles that one row
    holds (not the hand) carry mu R_n in the solve (cnodes, cblocks: C = mu sigma t n^T);
    their count, -1 where one is not held along its normal."""
    k, n = mode.shape
    count = 0
    for r in range(k):
        d = desc[r]
        if d[D_KIND] == KIND_NONE or d[D_STICK_SLIP] == 0.0 or not d[D_FRICTION] > 0.0:
            continue
        for i in range(n):
            if mode[r, i] != _CONTACT or rows[i] != 1:
                continue
            if (proj[i, 0, 0] != 1.0 or proj[i, 0, 1] != 0.0 or proj[i, 1, 0] != 0.0
                    or proj[i, 1, 1] != 1.0):
                continue              # the hand holds it
            nx, ny = fb[r, i, 0], fb[r, i, 1]
            for p in range(2):
                if abs(out_proj[i, p, 0] * nx + out_proj[i, p, 1] * ny) > _HELD_TOLERANCE:
                    return -1
            f = d[D_FRICTION] * fb[r, i, F_SLIP]
            fx, fy = f * -ny, f * nx
            cnodes[count] = i
            cblocks[count, 0, 0], cblocks[count, 0, 1] = fx * nx, fx * ny
            cblocks[count, 1, 0], cblocks[count, 1, 1] = fy * nx, fy * ny
            bb[r, i, B_IMPLICIT] = 1
            count += 1
    return count


def _impact(desc, mode, fb, v):
    """impact_reset's velocities: the held nodes' normal components set to the prescribed
    ones, obstacle after obstacle (v in place); whether any node is held."""
    held = False
    for r in range(mode.shape[0]):
        if desc[r, D_KIND] == KIND_NONE:
            continue
        for i in range(mode.shape[1]):
            if mode[r, i] == _FREE:
                continue
            held = True
            nx, ny = fb[r, i, 0], fb[r, i, 1]
            target = fb[r, i, F_TARGET] + (fb[r, i, F_SURFACE] * nx + fb[r, i, F_SURFACE + 1] * ny)
            dv = target - (v[i, 0] * nx + v[i, 1] * ny)
            v[i, 0] += dv * nx
            v[i, 1] += dv * ny
    return held


def _mass(op, desc, mode, fb, bb, proj, vel, out_proj, out_vel, cnodes, cblocks, coulomb):
    """The one entry point. OP_CONSTRAINTS: the mass modification into (out_proj,
    out_vel), the implicit friction's nodes into (cnodes, cblocks) where ``coulomb``;
    returns their count (-1: a node not held along its normal). OP_IMPACT: the plastic
    reset of the velocities ``out_vel`` in place; returns 1 where a node is held."""
    if op == OP_IMPACT:
        return 1 if _impact(desc, mode, fb, out_vel) else 0
    rows = np.zeros(mode.shape[1], np.int64)
    _constraints(mode, fb, proj, vel, out_proj, out_vel, rows)
    bb[:, :, B_IMPLICIT] = 0
    if not coulomb:
        return 0
    return _coulomb(desc, mode, fb, bb, proj, out_proj, rows, cnodes, cblocks)


if kernels.COMPILED:
    kernels.compile_all(globals(), ("_eig2", "_add_row", "_solve_node", "_constraints",
        "_coulomb", "_impact", "_mass"))
