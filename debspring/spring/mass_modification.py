"""The paper's contact solver: obstacles by mass modification (Baraff & Witkin 1998, sec.
5; paper Algorithm 1), card-card contact as node-to-segment rows of one joint Newton solve
with Lagrange multipliers and exact Coulomb stick/slip (:mod:`debspring.coupling`), the
active sets of both iterated to consistency within the step (Wriggers 2006, ch. 6) by
:class:`~debspring.spring.passes.Passes`. The scene's ``model.contact =
"mass-modification"`` (the ``paper`` scene's).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import coupling
from ..system import System
from . import free_flight
from .budget import Scheme
from .contact_solver import StepOutcome, Watch
from .deck import FLIGHT, HELD, CardState, Deck
from .obstacles import Obstacles
from .passes import Passes
from .world import World

Array = NDArray[np.float64]


class MassModificationContact:
    """The paper's contact: mass modification for obstacles, joint rows between cards.

    Parameters
    ----------
    world, deck, obstacles : the run's
    flying, settling : schemes of a card in the air and of one touching the floor or a card
    """

    def __init__(self, world: World, deck: Deck, obstacles: Obstacles, flying: Scheme,
                 settling: Scheme) -> None:
        self.world, self.deck, self.obstacles = world, deck, obstacles
        self.flying, self.settling = flying, settling
        self.mu = world.scene.deck.card_friction
        self.h_c = world.contact_thickness
        self.masses = world.beam.masses        # a property that computes them: once
        self._systems: dict[int, tuple] = {}

    def system(self, c: CardState, friction: dict) -> System:
        """The System of card ``c`` for a pass: the world's forces on it (its hand and
        damping), then the ``friction`` forces of its obstacles. Without friction it is
        the card's last one while its hand and damping stay (forces are stateless)."""
        hit = self._systems.get(c.index)
        if hit is None or hit[0] is not c.hand or hit[1] != c.damping:
            forces = self.world.forces(c.hand, c.damping)
            hit = (c.hand, c.damping, forces, System(self.world.beam, forces))
            self._systems[c.index] = hit
        if not friction:
            return hit[3]
        return System(self.world.beam, hit[2] + list(friction.values()))

    def scheme(self, c: CardState) -> Scheme:
        """Out of the hand, a card touching the floor or another card settles its plastic
        contacts under the settling scheme (``model.landing_integrator``: implicit Euler,
        by default with its stretching in edge invariants; the midpoint rule turns a held
        node's velocity into +-v from step to step), and a held card pushed by the
        released one too (the midpoint leaves the stiff modes the push excites ringing)."""
        touching_now = c.contacts.any_active() or self.deck.touches(c.index)
        settling = touching_now and (c.landed or c.phase == FLIGHT)
        if self.flying.midpoint and not settling and c.phase != HELD:
            return self.flying
        return self.settling

    def step(self, moving: list[CardState], dt: float, links: coupling.CardContacts,
             fixed: dict[int, Array], may_halve: bool = True,
             watch: Watch | None = None, closing: float | None = None) -> StepOutcome:
        """One step of the moving cards (``fixed``: cards asleep in reach, by deck index,
        their positions; still partners of infinite mass). A pass re-solves only the cards
        whose contacts changed in the pass before, with every card they touch, each warm
        started from its last trial. ``may_halve``: whether the step may still be halved,
        so that a pass that gives the cards energy stops the passes
        (:mod:`debspring.spring.energy_guard`); ``watch`` (:data:`Watch`) sees the trial
        of every pass that another follows; ``closing`` (s): the whole step of which this
        is a sub-step, over which a card-card contact's start depth closes
        (:func:`debspring.card_impact.closing_share`)."""
        if free_flight.applies(moving, links, fixed):
            out = free_flight.step(self, moving[0], dt, links)
            if out is not None:
                return out
        return Passes(self, moving, dt, links, fixed, may_halve, watch, closing).solve()
