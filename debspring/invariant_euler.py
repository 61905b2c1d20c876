"""Implicit Euler whose stretching force never makes energy: the edge tension at the end
of the step, along the mid edge.

Implicit Euler loses energy by its discrete energy identity (Hairer, Lubich & Wanner 2006,
ch. VII),

    dE = -1/2 m |v1 - v0|^2 - (grad U(q1) . (q1 - q0) - (U(q1) - U(q0))),

and the second term is a loss only where U is convex along the straight line from q0 to
q1. The stretching energy of an edge is not: the chord of a turning edge is shorter than
either end. For a compressed edge, grad U(q1) . (q1 - q0) then falls short of U(q1) - U(q0),
and a card that tumbles in one step gains energy. In the 13-card deck to 0.8 s every
implicit Euler step that gained more than 1e-5 J gained it through stretching (the bending
term of the same steps was positive: 2e-5 J median), each halved until it did not.

U_e = 1/2 EA l0 (|e|/l0 - 1)^2 is a convex function of the invariant s = |e|^2
(d^2U/ds^2 = EA / (4 s^(3/2)) > 0). Taking the stretching force in that invariant, as the
discrete gradient of :mod:`debspring.discrete_gradient` does (Simo & Tarnow 1992, ZAMP 43;
Gonzalez 1996), but with the derivative at the step's end in place of the divided
difference,

    g_e = 2 U'(s1) e_mid = (T1 / |e1|) (e0 + e1) / 2,   T1 = EA (|e1|/l0 - 1),

gives g_e . (e1 - e0) = U'(s1) (s1 - s0), so the step's stretching loss is

    U'(s1) (s1 - s0) - (U(s1) - U(s0)) >= 0

for any q0, q1: the convexity of U in s, not along the chord. The force is central (along
e_mid), so it conserves angular momentum like the discrete gradient, and it damps the stiff
axial modes as implicit Euler does: linearised, the loss is 1/2 U''(s1) (s1 - s0)^2.
Bending keeps implicit Euler's gradient at q1. The step's Jacobian d g_e / d e1,

    J_e = (EA / |e1|^3) e_mid e1^T + (T1 / (2 |e1|)) I,

is not symmetric (the mid edge depends on q1 by half), which the band solve does not mind.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .beam import DiscreteBeam, ElasticState

Array = NDArray[np.float64]


def stretch_at_end(e0: Array, e1: Array, rest_lengths: Array, EA: float, hessian: bool
                   ) -> tuple[Array, Array, Array | None]:
    """The stretching forces of the scheme (module docstring) of edges going from ``e0``
    to ``e1`` (E, 2), m, with rest lengths (E,) m and axial stiffness ``EA``, N.

    Returns the energies at e1 (E,) J, the element gradients (E, 4) N (minus the forces on
    each edge's two nodes) and, with ``hessian``, their Jacobians d/dq1 (E, 4, 4) N/m."""
    # in the compiled loop's order (kernels._stretch_end_loop), so both give the same bits
    len1 = np.sqrt(e1[:, 0] * e1[:, 0] + e1[:, 1] * e1[:, 1])
    strain = len1 / rest_lengths - 1.0
    energy = 0.5 * EA * rest_lengths * strain**2
    ratio = EA * strain / len1                       # T1 / |e1| = 2 dU/ds at s1, N/m
    mid = 0.5 * (e0 + e1)
    g = ratio[:, None] * mid
    grad = np.concatenate([-g, g], axis=1)
    if not hessian:
        return energy, grad, None
    w = EA / (len1 * len1 * len1)
    m = (0.5 * ratio)[:, None, None] * np.eye(2) \
        + w[:, None, None] * mid[:, :, None] * e1[:, None, :]
    jac = np.empty((len(m), 4, 4))
    jac[:, :2, :2] = m
    jac[:, 2:, 2:] = m
    jac[:, :2, 2:] = -m
    jac[:, 2:, :2] = -m
    return energy, grad, jac


def stretch_work(beam: DiscreteBeam, q0: Array, q1: Array) -> float:
    """sum g_e . (e1 - e0) = sum U'(s1) (s1 - s0) over the edges from ``q0`` to ``q1``
    (N, 2), m: the work of the scheme's stretching forces over a step, J."""
    e0, e1 = np.diff(q0, axis=0), np.diff(q1, axis=0)
    _, grad, _ = stretch_at_end(e0, e1, beam.rest_lengths, beam.card.EA, False)
    return float(np.einsum("ea,ea->", grad[:, 2:], e1 - e0))


def stretch_loss(beam: DiscreteBeam, q0: Array, q1: Array) -> float:
    """sum U'(s1) (s1 - s0) - (U(s1) - U(s0)) over the edges from ``q0`` to ``q1`` (N, 2),
    m: the scheme's stretching loss in a step, J, non-negative."""
    du = beam.elements(q1, False).stretch_energy.sum() - beam.elements(q0, False).stretch_energy.sum()
    return stretch_work(beam, q0, q1) - float(du)


def end_forces(beam: DiscreteBeam, q0: Array):
    """The scheme's elastic forces from ``q0`` (N, 2), m: a function (q1, hessian) ->
    :class:`~debspring.beam.ElasticState`, bending at q1 and stretching as
    :func:`stretch_at_end` (the NumPy path; :mod:`debspring.step_kernel` compiles it)."""
    e0 = np.diff(np.asarray(q0, float).reshape(-1, 2), axis=0)

    def at(q1: Array, hessian: bool) -> ElasticState:
        q = np.asarray(q1, float).reshape(-1, 2)
        terms = beam.elements(q, hessian)
        us, gs, hs = stretch_at_end(e0, np.diff(q, axis=0), beam.rest_lengths, beam.card.EA,
                                    hessian)
        grad = beam.layout.gradient(gs, terms.bend_grad)
        return ElasticState(float(us.sum()), float(terms.bend_energy.sum()), grad, hs,
                            terms.bend_hess)

    return at
