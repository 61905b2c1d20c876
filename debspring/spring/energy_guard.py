"""The energy guard of the active-set passes: a pass whose trial gives the cards more
kinetic energy than anything on them could stops the passes, and the step is halved.

Out of the hand, no force on a card makes energy: plastic contacts, friction, damping and
drag take it, gravity and the elastic energy are potentials. Over a step, then,

    dK + dV_gravity <= U(start) - U(end) <= U(start),

with K the kinetic, V the gravitational and U the elastic energy (J). A trial that breaks
this by more than SLACK has had nodes kicked through other cards: nodes at 7-38 m/s in
cards that came at 2 m/s, on the 52-card deck and the default scene. The passes after such
a trial re-solve the hundreds of contacts it made (45 grew to 810 on the deck at 1.3527 s,
8 s of wall time) and seldom settle; half the step passes in a few passes. The trial's
own elastic energy is left out of the bound on purpose: a pass's conflicting constraints
can leave a stretch (up to 0.3 J measured in a trial) that the next pass relaxes, gone at
the step's end.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..beam import DiscreteBeam

Array = NDArray[np.float64]

#: Energy (J) a trial may gain beyond the bound before the passes stop: ten times what an
#: accepted step may make (the implicit Euler guard, debspring.spring.step.IE_ENERGY_SLACK).
SLACK = 1e-4


class EnergyGuard:
    """Holds the trials of one step's passes to the bound of the module docstring.

    Parameters
    ----------
    beam : the cards' DiscreteBeam (masses in kg, the elastic energy)
    gravity : m/s^2, along -y
    start : deck index -> (positions (N, 2) m, velocities (N, 2) m/s) at the step's start
    """

    def __init__(self, beam: DiscreteBeam, gravity: float,
                 start: dict[int, tuple[Array, Array]]) -> None:
        self.beam, self.gravity = beam, gravity
        self.masses = beam.masses
        self.energy = {k: self.moving_energy(q, v) for k, (q, v) in start.items()}
        self.start = sum(self.energy.values())
        self.allowed = SLACK + sum(self.elastic(q) for q, _ in start.values())

    def moving_energy(self, q: Array, v: Array) -> float:
        """K + V_gravity (J) of a card at positions ``q`` (N, 2), m, with velocities ``v``
        (N, 2), m/s."""
        return (0.5 * float(np.einsum("n,na,na->", self.masses, v, v))
                + self.gravity * float(self.masses @ q[:, 1]))

    def elastic(self, q: Array) -> float:
        """U (J) of a card at positions ``q`` (N, 2), m."""
        terms = self.beam.elements(q, False)
        return float(terms.stretch_energy.sum()) + float(terms.bend_energy.sum())

    def gain(self, trials: dict[int, tuple[Array, Array]]) -> float:
        """K + V_gravity (J) that the cards have gained over the step's start, with the
        cards in ``trials`` (deck index -> positions, velocities) at their new trial and
        the others at their last."""
        for k, (q, v) in trials.items():
            self.energy[k] = self.moving_energy(q, v)
        return sum(self.energy.values()) - self.start

    def broken(self, trials: dict[int, tuple[Array, Array]]) -> float | None:
        """The gain (J) where ``trials`` break the bound by more than SLACK, else None."""
        made = self.gain(trials)
        return made if made > self.allowed else None
