"""Element-wise discrete gradients: the forces of the energy-conserving midpoint scheme.

Plain implicit midpoint conserves quadratic energies only; with the stiff, nonlinear
axial springs of a nearly inextensible card its energy drifts and can blow up. A
discrete gradient F(q0, q1) with F . (q1 - q0) = U(q1) - U(q0) makes the midpoint
scheme conserve energy exactly for any U (Gonzalez 1996, "Time integration and discrete
Hamiltonian systems", J. Nonlinear Sci. 6; McLachlan, Quispel & Robidoux 1999).

Stretching, U_e = 1/2 EA l0 (lambda - 1)^2 with lambda = |e| / l0, depends on the edge
through the quadratic invariant |e|^2 only, so its discrete gradient is taken in that
invariant (Simo & Tarnow 1992, ZAMP 43; Gonzalez 1996, sec. 4): the tension is the
divided difference of U in |e|^2 and acts along the mid edge,

    g_e = 2 dU/d|e|^2 e_mid,   2 dU/d|e|^2 = EA (lambda0 + lambda1 - 2) / (l0 (lambda0 + lambda1)),

in closed form, with no cancellation. g_e . (e1 - e0) = U(e1) - U(e0) exactly; the force
is central, so angular momentum is conserved by the stretching too, and a rigid rotation
over the step leaves it zero. (A midpoint gradient corrected along the displacement, the
form used for bending below, sees the chord of a turning edge, shorter than either end by
(omega h)^2 / 8: a card tumbling at 50 rad/s gets spurious axial forces of tens of newtons
that Newton has to work off.)

Bending is corrected element by element along its own deformation w = A d (d the
element's displacement over the step, A removing the element's mean translation):

    F_e = grad U_e(q_mid) + c_e A d,   c_e = (U_e(q1) - U_e(q0) - grad U_e(q_mid) . d) / (d . A d).

Summed over elements F . d = U(q1) - U(q0); every correction sums to zero over its
nodes, so linear momentum is conserved too; being element-local, the Jacobian keeps
the band. c_e = O(|d|) is set to zero when its numerator is at round-off level.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kernels
from .beam import DiscreteBeam, ElasticState

Array = NDArray[np.float64]
EPS = np.finfo(float).eps


def _centering(k: int) -> Array:
    """A = I - (1/k) 1 1^T (x) I2: removes an element's mean translation, (2k, 2k)."""
    return np.eye(2 * k) - np.kron(np.full((k, k), 1.0 / k), np.eye(2))


_A = {2: _centering(2), 3: _centering(3)}


def _element(u0: Array, u1: Array, gm: Array, g1: Array, hm: Array | None, d: Array,
             k: int) -> tuple[Array, Array | None]:
    """Discrete gradient (E, 2k) and, if ``hm`` is given, its Jacobian d/dq1 (E, 2k, 2k)."""
    compiled = kernels.element_discrete_gradient(u0, u1, gm, g1, hm, d, k)
    if compiled is not None:
        return compiled
    return _element_numpy(u0, u1, gm, g1, hm, d, k)


def _element_numpy(u0: Array, u1: Array, gm: Array, g1: Array, hm: Array | None, d: Array,
                   k: int) -> tuple[Array, Array | None]:
    """NumPy reference of :func:`_element`."""
    ad = (d.reshape(len(d), k, 2) - d.reshape(len(d), k, 2).mean(axis=1, keepdims=True)).reshape(d.shape)
    dad = np.einsum("ei,ei->e", d, ad)
    num = u1 - u0 - np.einsum("ei,ei->e", gm, d)
    active = (np.abs(num) > 64.0 * EPS * (np.abs(u0) + np.abs(u1))) & (dad > 0.0)
    c = np.where(active, num / np.where(active, dad, 1.0), 0.0)
    force = gm + c[:, None] * ad
    if hm is None:
        return force, None
    hd = np.einsum("eij,ej->ei", hm, d)
    dc = (g1 - gm - 0.5 * hd - 2.0 * c[:, None] * ad) / np.where(active, dad, 1.0)[:, None]
    dc[~active] = 0.0
    jac = 0.5 * hm + c[:, None, None] * _A[k] + ad[:, :, None] * dc[:, None, :]
    return force, jac


def stretch_discrete_gradient(beam: DiscreteBeam, q0: Array, q1: Array, hessian: bool
                              ) -> tuple[Array, Array | None]:
    """The stretching discrete gradient in the invariant |e|^2 (module docstring): element
    gradients (N-1, 4) in N, minus the forces on each edge's two nodes, and with
    ``hessian`` their Jacobian d/dq1 (N-1, 4, 4) in N/m,

        d g_e / d e1 = 1/2 k I + 2 EA / (l0^2 (lambda0 + lambda1)^2 |e1|) e_mid e1^T,

    k = 2 dU/d|e|^2 (not symmetric: the mid edge depends on q1 by half)."""
    e0, e1 = q0[1:] - q0[:-1], q1[1:] - q1[:-1]
    l0 = beam.rest_lengths
    len1 = np.linalg.norm(e1, axis=1)
    total = (np.linalg.norm(e0, axis=1) + len1) / l0
    k = beam.card.EA * (total - 2.0) / (l0 * total)
    g = k[:, None] * 0.5 * (e0 + e1)
    force = np.concatenate([-g, g], axis=1)
    if not hessian:
        return force, None
    w = 2.0 * beam.card.EA / (l0**2 * total**2 * len1)
    m = 0.5 * k[:, None, None] * np.eye(2) + w[:, None, None] * (0.5 * (e0 + e1))[:, :, None] * e1[:, None, :]
    jac = np.empty((len(m), 4, 4))
    jac[:, :2, :2] = m
    jac[:, 2:, 2:] = m
    jac[:, :2, 2:] = -m
    jac[:, 2:, :2] = -m
    return force, jac


def midpoint_forces(beam: DiscreteBeam, q0: Array, q1: Array, u0: tuple[Array, Array],
                    hessian: bool) -> ElasticState:
    """Discrete gradient of the elastic energy between ``q0`` and ``q1`` (N, 2), m.

    ``u0`` is (stretch, bend) element energies at q0. The returned state holds the total
    energy at q1, the discrete gradient (N) and, with ``hessian``, twice its Jacobian with
    respect to q1 (so that, like a midpoint Hessian, it enters with the factor h/4).
    """
    compiled = kernels.midpoint_discrete_gradient(beam, q0, q1, u0, hessian)
    if compiled is not None:
        fs, js, fb, jb, us1, ub1 = compiled
        return ElasticState(float(us1), float(ub1), beam.layout.gradient(fs, fb),
                            None if js is None else 2.0 * js, None if jb is None else 2.0 * jb)
    mid = beam.elements(0.5 * (q0 + q1), hessian)
    end = beam.elements(q1, False)
    d = (q1 - q0).reshape(-1, 2)
    layout = beam.layout
    db = d[layout.bend_nodes].reshape(-1, 6)
    fs, js = stretch_discrete_gradient(beam, q0, q1, hessian)
    fb, jb = _element(u0[1], end.bend_energy, mid.bend_grad, end.bend_grad, mid.bend_hess, db, 3)
    grad = layout.gradient(fs, fb)
    return ElasticState(float(end.stretch_energy.sum()), float(end.bend_energy.sum()), grad,
                        None if js is None else 2.0 * js, None if jb is None else 2.0 * jb)
