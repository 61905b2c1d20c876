"""The semismooth solve's active set and the rows of its pieces, compiled: the
complementarity functions of Alart & Curnier (1991) that decide, at each iterate, which
candidate contacts are active and which of them stick (:func:`_decide`, as
:meth:`debspring.semismooth._State.decide`), and each card's rows of the piece that set
gives (:func:`_piece`, :func:`_piece_rows`, as :func:`debspring.semismooth._piece` and
:class:`debspring.semismooth._PieceRows`). The loop that calls them is
:mod:`debspring.semismooth_kernel`.
"""

from __future__ import annotations

import numpy as np

from . import kernels


def _decide(g, soft, rho, have_rho, friction, pinned, active, stick, slip, lam_n, lam_t,
            switches, max_switches, cone_tolerance):
    """:meth:`debspring.semismooth._State.decide`, on the state arrays in place."""
    m = active.shape[0]
    if m == 0:
        return False
    # loops, not array expressions (numba compiles those to long broadcasting code)
    g_n, may = np.empty(m), np.empty(m, np.bool_)
    for i in range(m):
        g_n[i] = g[i] + soft[i] * lam_n[i]
        may[i] = switches[i] < max_switches
    if not have_rho:
        changed = False
        for i in range(m):
            if not active[i] and g_n[i] < 0.0 and may[i]:
                active[i] = True
                if friction > 0.0:
                    stick[i] = True
                switches[i] += 1
                changed = True
        return changed
    sigma_n = np.empty(m)
    for i in range(m):
        sigma_n[i] = lam_n[i] - rho[i] * g_n[i]
    new_active = np.empty(m, np.bool_)
    new_stick, new_slip = stick.copy(), slip.copy()
    for i in range(m):
        new_active[i] = (sigma_n[i] > 0.0 if may[i] else active[i]) or pinned[i]
    if friction > 0.0:
        for i in range(m):
            t = lam_t[i] if stick[i] else friction * slip[i] * lam_n[i]
            g_t = g[m + i] + (soft[m + i] * lam_t[i] if stick[i] else 0.0)
            sigma_t = t - rho[i] * g_t
            radius = friction * max(sigma_n[i], 0.0) * (1.0 + cone_tolerance)
            inside = abs(sigma_t) <= radius
            new_stick[i] = inside if may[i] else stick[i]
            if may[i] and not inside and sigma_t != 0.0:
                new_slip[i] = np.sign(sigma_t)
            if new_active[i] and not active[i] and may[i]:
                new_stick[i] = inside or sigma_t == 0.0
    changed = False
    for i in range(m):
        st = new_stick[i] and new_active[i]
        switched = st != stick[i] or (not st and new_slip[i] != slip[i])
        ch = new_active[i] != active[i] or (new_active[i] and switched)
        was_slip = active[i] and not stick[i]
        if new_active[i] and st:
            if was_slip:
                lam_t[i] = friction * slip[i] * lam_n[i]
        else:
            lam_t[i] = 0.0
        if not new_active[i]:
            lam_n[i] = 0.0
        active[i], stick[i], slip[i] = new_active[i], st, new_slip[i]
        if ch:
            switches[i] += 1
            changed = True
    return changed


def _piece(active, stick, slip, friction, m):
    """:func:`debspring.semismooth._piece`'s rows: (at, partner, friction_of)."""
    idx = np.flatnonzero(active)
    if friction > 0.0:
        ts = idx[stick[idx]]
    else:
        ts = idx[:0]
    at = np.concatenate((idx, m + ts))
    partner = np.concatenate((m + idx, np.full(len(ts), -1, np.int64)))
    friction_of = np.zeros(len(at))
    for j in range(len(idx)):
        slipping = 1.0 if (not stick[idx[j]] and friction > 0.0) else 0.0
        friction_of[j] = friction * slip[idx[j]] * slipping
    return at, partner, friction_of


def _piece_rows(where, A_all, D_all, at, partner, friction_of, gh, held, s_held):
    """One card's part of a piece (:class:`debspring.semismooth._PieceRows`): its rows
    ``own`` among the piece's, A, D, the normal part of D, and the columns
    [0 | gh S D^T] (R_k + 1, 2N), the band solve's right-hand sides transposed."""
    sel = where[at]
    own = np.flatnonzero(sel >= 0)
    rk, ndof = len(own), A_all.shape[1]
    A = np.empty((rk, ndof))
    D = np.empty((rk, ndof))
    normal_D = np.empty((rk, ndof))
    for j in range(rk):
        row = sel[own[j]]
        normal = partner[own[j]] >= 0
        t_row = where[partner[own[j]]] if normal else where[at[own[j]]]
        fo = friction_of[own[j]]
        for i in range(ndof):
            A[j, i] = A_all[row, i]
            normal_D[j, i] = D_all[row, i] if normal else 0.0
            D[j, i] = D_all[row, i] + fo * D_all[t_row, i]
    cols = np.zeros((rk + 1, ndof))
    for j in range(rk):
        for i in range(ndof):
            cols[j + 1, i] = gh * D[j, i]
    for h in range(held.shape[0]):       # joint_solve._project_columns: S on each column
        i2 = 2 * held[h]
        for j in range(1, rk + 1):
            c0, c1 = cols[j, i2], cols[j, i2 + 1]
            cols[j, i2] = s_held[h, 0, 0] * c0 + s_held[h, 0, 1] * c1
            cols[j, i2 + 1] = s_held[h, 1, 0] * c0 + s_held[h, 1, 1] * c1
    return own, A, D, normal_D, cols


if kernels.COMPILED:
    _nb = kernels.numba
    _decide = _nb.njit(cache=True)(_decide)
    _piece = _nb.njit(cache=True)(_piece)
    _piece_rows = _nb.njit(cache=True)(_piece_rows)
