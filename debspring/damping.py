"""Kelvin-Voigt (stiffness-proportional) damping of the card's stretching and bending.

Mass-proportional damping slows the card's flight as much as its vibration, and the
energy-conserving midpoint scheme leaves the stiff modes of a card (omega h >> 1)
undamped: they alternate sign from step to step, so any force evaluated at the midpoint
velocity does almost no work on them, and every plastic node impact rings them. A
Kelvin-Voigt material, sigma = E (eps + beta_R d eps/dt), puts a dashpot parallel to each
spring of the discrete card:

* on each edge, f = -c (t . (v_j - v_i)) t with c = beta_R EA / l0, t the unit edge vector;
* at each interior node, the bending dashpot of the dissipation function
  D = 1/2 c_b kappa_dot^2, c_b = beta_R EI / l_v: the force -c_b kappa_dot grad(kappa).

Both are Rayleigh stiffness-proportional damping, damping ratio zeta = beta_R omega / 2
(Chopra 2012, "Dynamics of Structures", sec. 11.4): with beta_R = 3e-5 s the first
bending mode of a free poker card (476 rad/s) gets zeta = 0.7 % (paperboard: about 1 %),
the shortest bending and axial waves of the mesh (omega h of 100 to 1000) are
overdamped. Neither does work on rigid motions. Without the bending dashpots the
bending waves that the release and the hand excite ring through the whole flight,
velocity changes of 0.5 m/s a step that cost Newton nine iterations a step.

The dashpot forces are taken at the scheme's own point (q_eval, v_eval), the midpoint for
the midpoint rule, so their work h f . v_eval = -h c (rate)^2 is never positive and
the energy budget books it exactly. (Taken at the end velocity v1 they would cut the
alternating modes faster but can do positive work: they are not dissipative with the
midpoint's position update.) For omega h >> 1 the midpoint rule with this damping shrinks
a mode by about 2 beta_R / h per step. The dashpots enter through the core implicit
schemes' ``elastic_forces`` extension point (Jacobian theta C / (beta h) + dF/dq in the
position-Hessian slots, so the Newton matrix gets gamma h W (theta C + beta h dF/dq)),
integrated implicitly with the beam, keeping the band.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import checks, dashpot_kernels, energies
from .beam import DiscreteBeam, ElasticState
from .integrators import EnergyMidpoint, ImplicitEuler, Integrator, InvariantEuler
from .newton import NewtonOptions

Array = NDArray[np.float64]


def _pair(m: Array) -> Array:
    """The element matrix [[M, -M], [-M, M]] (E, 4, 4) of per-edge 2x2 blocks M."""
    out = np.empty((len(m), 4, 4))
    out[:, :2, :2] = m
    out[:, 2:, 2:] = m
    out[:, :2, 2:] = -m
    out[:, 2:, :2] = -m
    return out


def axial_dashpots(beam: DiscreteBeam, positions: Array, velocities: Array,
                   beta: float, jacobians: bool = True) -> tuple[Array, Array | None, Array | None]:
    """Edge dashpot forces and their Jacobians.

    Parameters
    ----------
    beam : the discrete beam (rest lengths l0 in m, EA in N).
    positions, velocities : (N, 2) in m and m/s.
    beta : Rayleigh stiffness-proportional coefficient beta_R, s.
    jacobians : whether to return d/dv and d/dq (else None, None).

    Returns
    -------
    grad : (N-1, 4) element "gradients" in N, minus the forces on the edge's nodes (i, j).
    damp : (N-1, 4, 4) d grad / dv in N s/m, or None.
    stiff : (N-1, 4, 4) d grad / dq in N/m, from the turning of the edge direction,
        dt/de = (I - t t^T) / l, or None.

    Compiled by :mod:`debspring.dashpot_kernels` where numba is available (a few dozen NumPy
    operations cost more than the arithmetic at card sizes: ~38 us against ~2 us at 25
    nodes); :func:`_axial_dashpots_numpy` is the reference.
    """
    compiled = dashpot_kernels.axial_dashpots(positions, velocities, beam.rest_lengths,
                                              beta * beam.card.EA, bool(jacobians))
    if compiled is not None:
        return compiled
    return _axial_dashpots_numpy(beam, positions, velocities, beta, jacobians)


def _axial_dashpots_numpy(beam: DiscreteBeam, positions: Array, velocities: Array,
                          beta: float, jacobians: bool = True
                          ) -> tuple[Array, Array | None, Array | None]:
    """NumPy reference of :func:`axial_dashpots` (same arguments and returns)."""
    e = positions[1:] - positions[:-1]
    length = np.linalg.norm(e, axis=1)
    t = e / length[:, None]
    c = beta * beam.card.EA / beam.rest_lengths
    dv = velocities[1:] - velocities[:-1]
    rate = np.einsum("ea,ea->e", t, dv)
    grad = np.concatenate([-(c * rate)[:, None] * t, (c * rate)[:, None] * t], axis=1)
    if not jacobians:
        return grad, None, None
    tt = t[:, :, None] * t[:, None, :]
    damp = _pair(c[:, None, None] * tt)
    proj = np.eye(2) - tt
    m = (c / length)[:, None, None] * (t[:, :, None] * np.einsum("ea,eab->eb", dv, proj)[:, None, :]
                                       + rate[:, None, None] * proj)
    return grad, damp, _pair(m)


def bending_dashpots(beam: DiscreteBeam, positions: Array, velocities: Array,
                     beta: float, jacobians: bool = True
                     ) -> tuple[Array, Array | None, Array | None]:
    """Bending dashpot forces at the interior nodes and their Jacobians.

    Parameters
    ----------
    beam : the discrete beam (Voronoi lengths l_v in m, EI in N m^2, curvature measure).
    positions, velocities : (N, 2) in m and m/s.
    beta : Rayleigh stiffness-proportional coefficient beta_R, s.
    jacobians : whether to return d/dv and d/dq (else None, None).

    Returns
    -------
    grad : (N-2, 6) element "gradients" c kappa_dot grad(kappa) in N, minus the forces on
        the nodes (i-1, i, i+1); c = beta EI / l_v.
    damp : (N-2, 6, 6) d grad / dv = c grad(kappa) grad(kappa)^T in N s/m, or None.
    stiff : (N-2, 6, 6) d grad / dq = c (grad(kappa) (H v)^T + kappa_dot H) in N/m, H the
        Hessian of kappa, or None.

    Compiled by :mod:`debspring.dashpot_kernels` where numba is available;
    :func:`_bending_dashpots_numpy` is the reference.
    """
    compiled = dashpot_kernels.bending_dashpots(positions, velocities, beam._voronoi_interior,
                                                beta * beam.card.EI, beam.curvature_measure,
                                                bool(jacobians))
    if compiled is not None:
        return compiled
    return _bending_dashpots_numpy(beam, positions, velocities, beta, jacobians)


def _bending_dashpots_numpy(beam: DiscreteBeam, positions: Array, velocities: Array,
                            beta: float, jacobians: bool = True
                            ) -> tuple[Array, Array | None, Array | None]:
    """NumPy reference of :func:`bending_dashpots` (same arguments and returns).

    grad(kappa) = kappa'(phi) grad(phi), H = kappa'' grad(phi) grad(phi)^T + kappa' H_phi,
    with grad(phi) and H_phi of the turning angle as in :func:`debspring.energies.bend`
    (Jawed, Novelia & O'Reilly 2018, ch. 5)."""
    e = positions[1:] - positions[:-1]
    e1, e2 = e[:-1], e[1:]
    phi = energies.turning_angle(e1, e2)
    _, dk, ddk = energies.curvature_of_angle(phi, beam.curvature_measure)
    dk, ddk = np.broadcast_to(dk, phi.shape), np.broadcast_to(ddk, phi.shape)
    r1, r2 = np.einsum("ea,ea->e", e1, e1), np.einsum("ea,ea->e", e2, e2)
    dphi = np.zeros((len(phi), 6))
    dphi[:, 0], dphi[:, 1] = -e1[:, 1] / r1, e1[:, 0] / r1
    dphi[:, 4], dphi[:, 5] = -e2[:, 1] / r2, e2[:, 0] / r2
    dphi[:, 2:4] = -(dphi[:, 0:2] + dphi[:, 4:6])
    v6 = np.concatenate([velocities[:-2], velocities[1:-1], velocities[2:]], axis=1)
    gk = dk[:, None] * dphi
    rate = np.einsum("ei,ei->e", gk, v6)
    c = beta * beam.card.EI / beam._voronoi_interior
    grad = (c * rate)[:, None] * gk
    if not jacobians:
        return grad, None, None
    # H_phi: the atan2 Hessians of the two edges on energies' basis of node patterns
    coeff = np.stack([-2.0 * e1[:, 0] * e1[:, 1] / r1**2, (e1[:, 0]**2 - e1[:, 1]**2) / r1**2,
                      2.0 * e2[:, 0] * e2[:, 1] / r2**2, (e2[:, 1]**2 - e2[:, 0]**2) / r2**2], axis=1)
    h_phi = (coeff @ energies._BEND_BASIS).reshape(-1, 6, 6)
    hk = dk[:, None, None] * h_phi + ddk[:, None, None] * dphi[:, :, None] * dphi[:, None, :]
    damp = c[:, None, None] * gk[:, :, None] * gk[:, None, :]
    hv = np.einsum("eij,ei->ej", hk, v6)
    stiff = c[:, None, None] * (gk[:, :, None] * hv[:, None, :] + rate[:, None, None] * hk)
    return grad, damp, stiff


def dashpot_force(beam: DiscreteBeam, positions: Array, velocities: Array, beta: float,
                  beta_bend: float = 0.0) -> Array:
    """Force (N, 2) in N of the edge dashpots (``beta``, s) and the bending dashpots
    (``beta_bend``, s) at a state (for the energy budget)."""
    grad, _, _ = axial_dashpots(beam, positions, velocities, beta, jacobians=False)
    bend = np.zeros((beam.n_nodes - 2, 6))
    if beta_bend > 0.0:
        bend = bending_dashpots(beam, positions, velocities, beta_bend, jacobians=False)[0]
    return -beam.layout.gradient(grad, bend).reshape(-1, 2)


class _Dashpots:
    """Mixin: the scheme's elastic forces plus the edge and bending dashpots."""

    beta_r: float = 0.0
    beta_b: float = 0.0

    def elastic_forces(self, beam, state, st, dt):
        inner = super().elastic_forces(beam, state, st, dt)  # type: ignore[misc]
        if self.beta_r == 0.0 and self.beta_b == 0.0:
            return inner
        zeros = np.zeros((beam.n_nodes - 2, 6))
        scale = st.theta / (st.beta * dt)

        def at(q_eval: Array, v1: Array, hessian: bool) -> ElasticState:
            el = inner(q_eval, v1, hessian)
            v = st.v_base + st.theta * v1
            grad, damp, stiff = axial_dashpots(beam, q_eval, v, self.beta_r, hessian)
            sh, bh = el.stretch_hess, el.bend_hess
            if sh is not None:
                sh = sh + scale * damp + stiff
            bgrad = zeros
            if self.beta_b > 0.0:
                bgrad, bdamp, bstiff = bending_dashpots(beam, q_eval, v, self.beta_b, hessian)
                if bh is not None:
                    bh = bh + scale * bdamp + bstiff
            g = el.gradient + beam.layout.gradient(grad, bgrad)
            return ElasticState(el.stretch_energy, el.bend_energy, g, sh, bh)

        return at

    def card_forces(self, beam, state, st, dt):
        """The compiled form of :meth:`elastic_forces` (:mod:`debspring.step_kernel`)."""
        inner = super().card_forces(beam, state, st, dt)  # type: ignore[misc]
        if inner is None or (self.beta_r == 0.0 and self.beta_b == 0.0):
            return inner
        return inner.with_dashpots(self.beta_r, self.beta_b)


class DampedEnergyMidpoint(_Dashpots, EnergyMidpoint):
    """Energy-conserving midpoint with dashpots (the dissipation is their work only)."""


class DampedImplicitEuler(_Dashpots, ImplicitEuler):
    """Implicit Euler with dashpots."""


class DampedInvariantEuler(_Dashpots, InvariantEuler):
    """Invariant Euler (:mod:`debspring.invariant_euler`) with dashpots."""


_DAMPED = {"energy-midpoint": DampedEnergyMidpoint, "implicit-euler": DampedImplicitEuler,
           "invariant-euler": DampedInvariantEuler}


def make_damped_integrator(name: str, beta_r: float, newton_options: NewtonOptions | None = None,
                           max_halvings: int = 6, beta_bend: float = 0.0) -> Integrator:
    """``"energy-midpoint"``, ``"implicit-euler"`` or ``"invariant-euler"`` with edge
    dashpots of ``beta_r`` (s) and bending dashpots of ``beta_bend`` (s)."""
    checks.choice("integrator", name, tuple(_DAMPED))
    beta_r = checks.nonnegative("axial_damping", beta_r)
    beta_bend = checks.nonnegative("bending_damping", beta_bend)
    integ = _DAMPED[name](newton_options, max_halvings)
    integ.beta_r = beta_r
    integ.beta_b = beta_bend
    return integ
