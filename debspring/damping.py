"""Kelvin-Voigt (stiffness-proportional) damping of the card's stretching.

Mass-proportional damping slows the card's flight as much as its vibration, and the
energy-conserving midpoint scheme leaves the stiff axial modes of a card (omega h >> 1)
undamped: they alternate sign from step to step, so any force evaluated at the midpoint
velocity does almost no work on them, and every plastic node impact rings them. A viscous
dashpot on each edge, parallel to its spring, damps exactly these: the edge force

    f = -c (t . (v_j - v_i)) t,     c = beta_R EA / l0,   t the unit edge vector,

is Rayleigh stiffness-proportional damping of the axial modes with damping ratio
zeta = beta_R omega / 2 (Chopra 2012, "Dynamics of Structures", sec. 11.4); it does no work
on rigid motions or on inextensible bending.

The dashpot force is taken at the scheme's own point (q_eval, v_eval), the midpoint for
the midpoint rule, so its work h f . v_eval = -h c (t . dv_eval)^2 is never positive and
the energy budget books it exactly. (Taken at the end velocity v1 it would cut the
alternating modes faster but can do positive work: it is not dissipative with the
midpoint's position update.) For omega h >> 1 the midpoint rule with this damping shrinks an
axial mode by about 2 beta_R / h per step. The dashpot enters through the core implicit
schemes' ``elastic_forces`` extension point (Jacobian theta C / (beta h) + dF/dq in the
position-Hessian slot, so the Newton matrix gets gamma h W (theta C + beta h dF/dq)),
integrated implicitly with the beam, keeping the band.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import checks, kernels
from .beam import DiscreteBeam, ElasticState
from .integrators import EnergyMidpoint, ImplicitEuler, Integrator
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

    Compiled by :mod:`debspring.kernels` where numba is available (a few dozen NumPy
    operations cost more than the arithmetic at card sizes: ~38 us against ~2 us at 25
    nodes); :func:`_axial_dashpots_numpy` is the reference.
    """
    compiled = kernels.axial_dashpots(positions, velocities, beam.rest_lengths,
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


def dashpot_force(beam: DiscreteBeam, positions: Array, velocities: Array, beta: float) -> Array:
    """Force (N, 2) in N of the edge dashpots at a state (for the energy budget)."""
    grad, _, _ = axial_dashpots(beam, positions, velocities, beta, jacobians=False)
    zeros = np.zeros((beam.n_nodes - 2, 6))
    return -beam.layout.gradient(grad, zeros).reshape(-1, 2)


class _Dashpots:
    """Mixin: the scheme's elastic forces plus the edge dashpots."""

    beta_r: float = 0.0

    def elastic_forces(self, beam, state, st, dt):
        inner = super().elastic_forces(beam, state, st, dt)  # type: ignore[misc]
        if self.beta_r == 0.0:
            return inner
        zeros = np.zeros((beam.n_nodes - 2, 6))
        scale = st.theta / (st.beta * dt)

        def at(q_eval: Array, v1: Array, hessian: bool) -> ElasticState:
            el = inner(q_eval, v1, hessian)
            v = st.v_base + st.theta * v1
            grad, damp, stiff = axial_dashpots(beam, q_eval, v, self.beta_r, hessian)
            g = el.gradient + beam.layout.gradient(grad, zeros)
            sh = None if el.stretch_hess is None else el.stretch_hess + scale * damp + stiff
            return ElasticState(el.stretch_energy, el.bend_energy, g, sh, el.bend_hess)

        return at


class DampedEnergyMidpoint(_Dashpots, EnergyMidpoint):
    """Energy-conserving midpoint with edge dashpots (the dissipation is their work only)."""


class DampedImplicitEuler(_Dashpots, ImplicitEuler):
    """Implicit Euler with edge dashpots."""


def make_damped_integrator(name: str, beta_r: float, newton_options: NewtonOptions | None = None,
                           max_halvings: int = 6) -> Integrator:
    """``"energy-midpoint"`` or ``"implicit-euler"`` with edge dashpots of ``beta_r`` (s)."""
    checks.choice("integrator", name, ("energy-midpoint", "implicit-euler"))
    beta_r = checks.nonnegative("axial_damping", beta_r)
    cls = DampedEnergyMidpoint if name == "energy-midpoint" else DampedImplicitEuler
    integ = cls(newton_options, max_halvings)
    integ.beta_r = beta_r
    return integ
