"""A beam with its external forces: what an integrator advances."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .beam import DiscreteBeam
from .forces import Force, NodeForce

Array = NDArray[np.float64]


@dataclass(frozen=True)
class State:
    """Positions (N, 2) in m and velocities (N, 2) in m/s at time ``t`` (s).

    ``previous`` holds (positions, velocities, dt) of the step before, for multistep
    schemes (BDF2); None at a start or after the step size changed.
    """

    t: float
    positions: Array
    velocities: Array
    previous: tuple[Array, Array, float] | None = None


@dataclass(frozen=True, eq=False)
class System:
    """The discrete beam plus external node forces (gravity, damping, loads, contact)."""

    beam: DiscreteBeam
    forces: Sequence[Force] = field(default_factory=tuple)

    @property
    def masses(self) -> Array:
        """Lumped node masses, kg."""
        return self._masses

    @property
    def dof_masses(self) -> Array:
        """Node masses repeated per DOF (2N,), kg."""
        return self._dof_masses

    @property
    def axial_round_off(self) -> float:
        """Round-off floor of the stiff axial force, N: 64 eps EA L / l_min."""
        return self._axial_round_off

    def __post_init__(self) -> None:
        masses = self.beam.masses
        object.__setattr__(self, "_masses", masses)
        object.__setattr__(self, "_dof_masses", np.repeat(masses, 2))
        object.__setattr__(self, "_axial_round_off", 64.0 * np.finfo(float).eps * self.beam.card.EA
                           * self.beam.length / self.beam.rest_lengths.min())

    def external(self, t: float, q: Array, v: Array) -> NodeForce:
        """Sum of the external forces and their Jacobian blocks at (t, q, v)."""
        n = len(q)
        if not self.forces:
            return NodeForce(np.zeros((n, 2)))
        force = np.zeros((n, 2))
        dq = dv = None
        for f in self.forces:
            nf = f.evaluate(t, q, v, self._masses)
            force += nf.force
            if nf.d_position is not None:
                dq = nf.d_position if dq is None else dq + nf.d_position
            if nf.d_velocity is not None:
                dv = nf.d_velocity if dv is None else dv + nf.d_velocity
        return NodeForce(force, dq, dv)

    def kinetic_energy(self, v: Array) -> float:
        """1/2 sum m_i |v_i|^2, J."""
        return 0.5 * float(np.einsum("n,na,na->", self._masses, v, v))
