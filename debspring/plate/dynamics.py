"""The released plate: the beam's stepping loop and integrators on the plate model."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..dynamics import Trajectory, simulate
from ..integrators import make_integrator
from ..system import State, System
from .statics import PlateEquilibrium


def release(equilibrium: PlateEquilibrium, duration: float, dt: float,
            integrator: str = "energy-midpoint", save_every: int = 1,
            velocities: ArrayLike | None = None) -> Trajectory:
    """Let the squeezed plate go: every node free, no gravity, no damping.

    Parameters
    ----------
    equilibrium : PlateEquilibrium
        Starting shape (from :func:`debspring.plate.buckle`).
    duration, dt : float
        Simulated time and step, s.
    integrator : str
        One of :data:`debspring.integrators.INTEGRATORS` (the implicit ones; explicit
        Verlet is stable only below the membrane's period).
    save_every : int
        Save every this many steps.
    velocities : (N, 3) array, optional
        Initial node velocities, m/s (default at rest).

    Returns
    -------
    Trajectory
        Positions and velocities (T, N, 3), energies (J) and Newton iterations.
    """
    scheme = make_integrator(integrator)
    system = System(equilibrium.model)
    q0 = equilibrium.positions.copy()
    v0 = np.zeros_like(q0) if velocities is None else np.array(velocities, float)
    if v0.shape != q0.shape:
        raise ValueError(f"velocities must have shape {q0.shape}, got {v0.shape}")
    return simulate(system, State(0.0, q0, v0), duration, dt, scheme, save_every=save_every)
