"""Time histories: the released card, and the stepping loop shared by scenes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import checks
from .constraints import Constraints
from .integrators import Integrator, make_integrator
from .statics import Equilibrium
from .system import State, System

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """Saved states of a run.

    Attributes
    ----------
    times : (T,) s; positions, velocities : (T, N, 2) m and m/s;
    kinetic_energy, elastic_energy : (T,) J; newton_iterations : (T,) per saved step.
    """

    times: Array
    positions: Array
    velocities: Array
    kinetic_energy: Array
    elastic_energy: Array
    newton_iterations: Array

    @property
    def total_energy(self) -> Array:
        """Kinetic plus elastic energy, J."""
        return self.kinetic_energy + self.elastic_energy


def simulate(system: System, state: State, duration: float, dt: float,
             integrator: Integrator, constraints: Constraints | None = None,
             save_every: int = 1, callback: Callable[[State], None] | None = None) -> Trajectory:
    """Advance ``state`` for ``duration`` seconds in steps of ``dt`` (s), saving every
    ``save_every``-th step (and the first and last states)."""
    duration = checks.positive("duration", duration)
    dt = checks.positive("dt", dt)
    save_every = checks.integer_at_least("save_every", save_every, 1)
    n_steps = max(1, int(round(duration / dt)))
    saved = [(state, 0)]
    iterations = 0
    for k in range(1, n_steps + 1):
        step = integrator.advance(system, state, dt, constraints)
        state = step.state
        iterations += step.newton_iterations
        if callback is not None:
            callback(state)
        if k % save_every == 0 or k == n_steps:
            saved.append((state, iterations))
            iterations = 0
    return _trajectory(system, saved)


def _trajectory(system: System, saved: list[tuple[State, int]]) -> Trajectory:
    q = np.array([s.positions for s, _ in saved])
    v = np.array([s.velocities for s, _ in saved])
    ke = np.array([system.kinetic_energy(s.velocities) for s, _ in saved])
    ee = np.array([system.beam.energy(s.positions) for s, _ in saved])
    return Trajectory(np.array([s.t for s, _ in saved]), q, v, ke, ee,
                      np.array([n for _, n in saved]))


def release(equilibrium: Equilibrium, duration: float, dt: float,
            integrator: str = "energy-midpoint", save_every: int = 1) -> Trajectory:
    """Let the equilibrium go: both ends free, no gravity, no damping.

    Parameters
    ----------
    equilibrium : Equilibrium
        Starting shape, at rest.
    duration, dt : float
        Simulated time and step, s.
    integrator : str
        One of :data:`debspring.integrators.INTEGRATORS`.
    save_every : int
        Save every this many steps.
    """
    scheme = make_integrator(integrator)
    system = System(equilibrium.beam)
    state = State(0.0, equilibrium.positions.copy(), np.zeros_like(equilibrium.positions))
    return simulate(system, state, duration, dt, scheme, save_every=save_every)
