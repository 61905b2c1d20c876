"""A model (the beam, or the plate of :mod:`debspring.plate`) with its external forces:
what an integrator advances."""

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
    """Positions (N, d) in m and velocities (N, d) in m/s at time ``t`` (s), d = 2 for
    the beam, 3 for the plate.

    ``previous`` holds (positions, velocities, dt) of the step before, for multistep
    schemes (BDF2); None at a start or after the step size changed.
    """

    t: float
    positions: Array
    velocities: Array
    previous: tuple[Array, Array, float] | None = None


@dataclass(frozen=True, eq=False)
class System:
    """A model plus external node forces (gravity, damping, loads, contact).

    ``beam`` is the model: a :class:`~debspring.beam.DiscreteBeam` or anything with its
    ``dim``, ``masses``, ``round_off_force``, ``evaluate``, ``energy``,
    ``discrete_gradient`` and a ``layout.step_matrix`` (:class:`debspring.plate.PlateModel`).
    """

    beam: DiscreteBeam
    forces: Sequence[Force] = field(default_factory=tuple)

    @property
    def masses(self) -> Array:
        """Lumped node masses, kg."""
        return self._masses

    @property
    def dof_masses(self) -> Array:
        """Node masses repeated per DOF (dN,), kg."""
        return self._dof_masses

    @property
    def inverse_dof_masses(self) -> Array:
        """1 / :attr:`dof_masses` (dN,), 1/kg."""
        return self._inverse_dof_masses

    @property
    def lightest_mass(self) -> float:
        """The smallest node mass, kg."""
        return self._lightest_mass

    @property
    def axial_round_off(self) -> float:
        """Round-off floor of the stiff axial force, N: the model's ``round_off_force``
        (64 eps EA L / l_min for the beam)."""
        return self._axial_round_off

    def __post_init__(self) -> None:
        masses = self.beam.masses
        object.__setattr__(self, "_masses", masses)
        object.__setattr__(self, "_dof_masses", np.repeat(masses, self.beam.dim))
        inverse = 1.0 / self._dof_masses
        inverse.setflags(write=False)   # shared by every step's problem
        object.__setattr__(self, "_inverse_dof_masses", inverse)
        object.__setattr__(self, "_lightest_mass", float(masses.min()))
        object.__setattr__(self, "_axial_round_off", self.beam.round_off_force)

    def external(self, t: float, q: Array, v: Array) -> NodeForce:
        """Sum of the external forces and their Jacobian blocks at (t, q, v)."""
        if not self.forces:
            return NodeForce(np.zeros(q.shape))
        force = dq = dv = None
        for f in self.forces:
            nf = f.evaluate(t, q, v, self._masses)
            force = nf.force if force is None else force + nf.force
            if nf.d_position is not None:
                dq = nf.d_position if dq is None else dq + nf.d_position
            if nf.d_velocity is not None:
                dv = nf.d_velocity if dv is None else dv + nf.d_velocity
        if len(self.forces) == 1:   # the sum is the caller's own array, not the force's
            force = np.array(force, dtype=float)
        return NodeForce(force, dq, dv)

    def kinetic_energy(self, v: Array) -> float:
        """1/2 sum m_i |v_i|^2, J."""
        return 0.5 * float(np.einsum("n,na,na->", self._masses, v, v))
