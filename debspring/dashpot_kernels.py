"""Compiled Kelvin-Voigt dashpot kernels: the edge (axial) and bending dashpots of
:mod:`debspring.damping`, their forces and their velocity and position Jacobians, one loop
over elements, compiled by numba when it is installed.

The NumPy forms in :mod:`debspring.damping` are the references the tests compare them
against (Chopra 2012, sec. 11.4 for the stiffness-proportional dashpot); the card's fused
step (:mod:`debspring.step_kernel`) calls the loops inside its own compiled evaluation.
They share the switch of the element kernels: :data:`debspring.kernels.COMPILED`, read at
every call, and their helpers (the 2x2 block scatter and the curvature measure).
"""

from __future__ import annotations

import numpy as np

from . import kernels

try:
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None


def _dashpot_loop(q, v, rest, beta_EA, jacobians, grad, damp, stiff):
    """Edge dashpots f = -c (t . dv) t, c = beta_R EA / l0 (Chopra 2012, sec. 11.4), and
    their Jacobians; the NumPy reference with the formulas is
    :func:`debspring.damping._axial_dashpots_numpy`."""
    for e in range(q.shape[0] - 1):
        x, y = q[e + 1, 0] - q[e, 0], q[e + 1, 1] - q[e, 1]
        length = np.sqrt(x * x + y * y)
        tx, ty = x / length, y / length
        c = beta_EA / rest[e]
        dvx, dvy = v[e + 1, 0] - v[e, 0], v[e + 1, 1] - v[e, 1]
        rate = tx * dvx + ty * dvy
        f = c * rate
        grad[e, 0] = -f * tx
        grad[e, 1] = -f * ty
        grad[e, 2] = f * tx
        grad[e, 3] = f * ty
        if jacobians:
            # d/dv: c t t^T; d/dq: (c / l) (t (P dv)^T + rate P), P = I - t t^T the
            # derivative l dt/de of the edge direction
            pxx, pxy, pyy = 1.0 - tx * tx, -tx * ty, 1.0 - ty * ty
            wx, wy = pxx * dvx + pxy * dvy, pxy * dvx + pyy * dvy
            cl = c / length
            dxx, dxy, dyy = c * tx * tx, c * tx * ty, c * ty * ty
            sxx, sxy = cl * (tx * wx + rate * pxx), cl * (tx * wy + rate * pxy)
            syx, syy = cl * (ty * wx + rate * pxy), cl * (ty * wy + rate * pyy)
            kernels._edge_block(damp, e, dxx, dxy, dxy, dyy)
            kernels._edge_block(stiff, e, sxx, sxy, syx, syy)


def _bend_dashpot_loop(q, v, lv, beta_EI, measure, jacobians, grad, damp, stiff):
    """Bending dashpots: grad = c kappa_dot grad(kappa), c = beta_R EI / l_v, with
    d/dv = c grad(kappa) grad(kappa)^T and d/dq = c (grad(kappa) (H v)^T + kappa_dot H),
    H the Hessian of kappa; the NumPy reference with the formulas is
    :func:`debspring.damping._bending_dashpots_numpy`."""
    c1 = (-1.0, 1.0, 0.0)
    c2 = (0.0, -1.0, 1.0)
    dk_dq = np.empty(6)
    hk = np.empty((6, 6))
    for e in range(q.shape[0] - 2):
        x1, y1 = q[e + 1, 0] - q[e, 0], q[e + 1, 1] - q[e, 1]
        x2, y2 = q[e + 2, 0] - q[e + 1, 0], q[e + 2, 1] - q[e + 1, 1]
        r1, r2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
        phi = np.arctan2(x1 * y2 - y1 * x2, x1 * x2 + y1 * y2)
        _, dk, ddk = kernels._measure(phi, measure)
        dk_dq[0], dk_dq[1] = -y1 / r1, x1 / r1
        dk_dq[4], dk_dq[5] = -y2 / r2, x2 / r2
        dk_dq[2], dk_dq[3] = -dk_dq[0] - dk_dq[4], -dk_dq[1] - dk_dq[5]   # grad phi
        rate_phi = 0.0
        for i in range(6):
            rate_phi += dk_dq[i] * v[e + i // 2, i % 2]
        c = beta_EI / lv[e]
        rate = dk * rate_phi                                            # kappa_dot
        for i in range(6):
            grad[e, i] = c * rate * dk * dk_dq[i]
        if jacobians:
            # H = dk H_phi + ddk grad(phi) grad(phi)^T, H_phi = kron(P1, -A(e1)) + kron(P2, A(e2))
            a1, b1 = -2.0 * x1 * y1 / (r1 * r1), (x1 * x1 - y1 * y1) / (r1 * r1)
            a2, b2 = 2.0 * x2 * y2 / (r2 * r2), (y2 * y2 - x2 * x2) / (r2 * r2)
            for i in range(3):
                for j in range(3):
                    p1, p2 = c1[i] * c1[j], c2[i] * c2[j]
                    a = p1 * a1 + p2 * a2
                    b = p1 * b1 + p2 * b2
                    hk[2 * i, 2 * j] = dk * a + ddk * dk_dq[2 * i] * dk_dq[2 * j]
                    hk[2 * i, 2 * j + 1] = dk * b + ddk * dk_dq[2 * i] * dk_dq[2 * j + 1]
                    hk[2 * i + 1, 2 * j] = dk * b + ddk * dk_dq[2 * i + 1] * dk_dq[2 * j]
                    hk[2 * i + 1, 2 * j + 1] = -dk * a + ddk * dk_dq[2 * i + 1] * dk_dq[2 * j + 1]
            for j in range(6):
                hv = 0.0
                for i in range(6):
                    hv += hk[i, j] * v[e + i // 2, i % 2]
                for i in range(6):
                    gi = dk * dk_dq[i]
                    damp[e, i, j] = c * gi * dk * dk_dq[j]
                    stiff[e, i, j] = c * (gi * hv + rate * hk[i, j])


if kernels.COMPILED:
    _dashpot_loop = numba.njit(cache=True)(_dashpot_loop)
    _bend_dashpot_loop = numba.njit(cache=True)(_bend_dashpot_loop)


def axial_dashpots(positions, velocities, rest_lengths, beta_EA, jacobians=True):
    """The edge dashpots of :func:`debspring.damping.axial_dashpots`, compiled; None where
    numba is absent.

    Parameters
    ----------
    positions, velocities : (N, 2) node positions in m and velocities in m/s.
    rest_lengths : (N-1,) edge rest lengths l0, m.
    beta_EA : beta_R EA, N s (the dashpot constant c = beta_EA / l0 in N s/m).
    jacobians : whether to return d/dv and d/dq.

    Returns
    -------
    (grad (N-1, 4) in N, damp (N-1, 4, 4) in N s/m or None, stiff (N-1, 4, 4) in N/m or None)
    """
    if not kernels.COMPILED:
        return None
    grad, damp, stiff = _element_buffers(len(positions) - 1, 4, jacobians)
    _dashpot_loop(np.ascontiguousarray(positions, dtype=float),
                  np.ascontiguousarray(velocities, dtype=float), rest_lengths, float(beta_EA),
                  jacobians, grad, damp, stiff)
    return (grad, damp, stiff) if jacobians else (grad, None, None)


def _element_buffers(n_elements: int, size: int, jacobians: bool
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Outputs a compiled element loop fills: gradients (n, size) and, with ``jacobians``,
    d/dv and d/dq blocks (n, size, size) (empty otherwise)."""
    nj = n_elements if jacobians else 0
    return np.empty((n_elements, size)), np.empty((nj, size, size)), np.empty((nj, size, size))


def bending_dashpots(positions, velocities, voronoi_lengths, beta_EI, measure, jacobians=True):
    """The bending dashpots of :func:`debspring.damping.bending_dashpots`, compiled; None
    where numba is absent. ``beta_EI`` is beta_R EI in N m^2 s; returns (grad (N-2, 6) in
    N, damp (N-2, 6, 6) in N s/m or None, stiff (N-2, 6, 6) in N/m or None)."""
    if not kernels.COMPILED:
        return None
    grad, damp, stiff = _element_buffers(len(positions) - 2, 6, jacobians)
    _bend_dashpot_loop(np.ascontiguousarray(positions, dtype=float),
                       np.ascontiguousarray(velocities, dtype=float), voronoi_lengths,
                       float(beta_EI), kernels._MEASURE_CODES[measure], jacobians, grad, damp, stiff)
    return (grad, damp, stiff) if jacobians else (grad, None, None)
