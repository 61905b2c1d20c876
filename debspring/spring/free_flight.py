"""The step of a card with nothing to touch: alone in its cluster, no still card in reach,
no card-card contact and no node held by an obstacle.

For such a card every stage of the contact solver's passes
(:class:`debspring.spring.passes.Passes`) is empty: no rows join the mass
modification, the plastic resets copy the start velocities, no candidate or detection
pair exists, and the one pass ends resolved unless a node reaches an obstacle. This lane
takes those stages as what they come to, with the same arithmetic in the same order, and
hands the step back to the passes (returns None) when the trial is not clear of every
obstacle: the passes then take it from the start. On the 52-card deck about 10,000 world
steps are such a card's (a card in the air between the hand and the pile), and the
passes' bookkeeping cost more than the card's Newton solve.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .. import coupling
from ..errors import ConvergenceError
from ..system import State
from .deck import CardState, Trial

if TYPE_CHECKING:        # the solvers import this module
    from ..contact import ContactSet
    from .contact_solver import StepOutcome
    from .mass_modification import MassModificationContact

Array = NDArray[np.float64]

#: Whether the contact solvers take such steps by this lane (False: by their passes, the
#: reference the lane is tested against, tests/test_free_flight.py).
ENABLED = True


def applies(moving: list[CardState], links: coupling.CardContacts, fixed: dict) -> bool:
    """Whether the step of ``moving`` is one card's with nothing to touch (module
    docstring): one card, no still partner, no card-card contact, no node held."""
    return ENABLED and len(moving) == 1 and not fixed and not len(links) and \
        not moving[0].contacts.any_active()


def step(solver: MassModificationContact, card: CardState, dt: float,
         links: coupling.CardContacts) -> StepOutcome | None:
    """The step of ``card`` by ``dt`` (s) for the contact solver ``solver`` (a
    :class:`~debspring.spring.mass_modification.MassModificationContact`): its
    :class:`~debspring.spring.contact_solver.StepOutcome`, or None where a node of the
    trial may reach an obstacle (the passes then take the step). Raises ConvergenceError
    (the step is halved) where the Newton solve fails, as the passes do."""
    from .contact_solver import StepOutcome
    stats = solver.deck.stats
    obs = solver.obstacles.for_card(card)
    contacts = _own_contacts(card, obs)
    v0 = card.state.velocities
    starts = np.array(v0, float)          # the obstacles' impact reset: nothing held
    v_reset = starts.copy()               # the card-card plastic reset: no contact
    scheme = solver.scheme(card)
    system = solver.system(card, {})      # no node held: no friction
    start = State(card.state.t, card.state.positions, v_reset, card.state.previous)
    problem = scheme.integrator.problem(system, start, dt, card.base)
    problem.extra = None
    end, residual = problem.solve(solver.flying.integrator.newton_options, None)
    _count(stats)
    if end is None:
        raise ConvergenceError("a card's step did not converge", time=problem.state.t,
                               dt=problem.dt, residual=residual)
    s1 = end.state
    if not all(o.clear_of(s1.positions, contacts.join_tolerance) for o in obs.values()):
        _uncount(stats)
        return None
    used = contacts if contacts is card.contacts else contacts.copy()
    for key in obs:                       # the obstacles' rules make each one's state
        contacts.state(key)
    masses = solver.masses
    zero = np.zeros(s1.positions.shape, s1.positions.dtype)   # np.zeros_like: five times the cost
    impulse = masses[:, None] * (starts - v0) / dt
    # card_reset stays Trial's 0.0: with no card-card contact the reset changed nothing
    trial = Trial(s1, used, end.reaction, v_reset, 0.0, {}, {}, (zero, zero), True, impulse,
                  scheme, next_contacts=contacts)
    return StepOutcome({card.index: trial}, {card.index: system}, links, {})


def _own_contacts(card: CardState, obs: dict) -> ContactSet:
    """The contact set the step of ``card`` starts from and hands on, with the states of
    the obstacles ``obs`` (a dict by key) alone. Where the card's set has the states of
    ``obs`` and no other, it is the card's set itself, not a copy: the step holds no node
    and writes nothing into it (the obstacles' states are there already), and a set once
    committed to a card is never written in place (the passes and this lane take copies
    of it to write), so the trial's set and the next step's are the same numbers as
    copies would be. A copy costs more than the card's step set-up."""
    contacts = card.contacts
    if contacts.states.keys() == obs.keys():
        return contacts
    contacts = contacts.copy()
    contacts.drop([key for key in contacts.states if key not in obs])
    return contacts


def _count(stats: dict, sign: int = 1) -> None:
    """The passes' counters (:meth:`debspring.spring.passes.Passes.solve`): one solve of one card in one pass."""
    for key in ("solves", "card_solves", "passes", "card_passes"):
        stats[key] = stats.get(key, 0) + sign


def _uncount(stats: dict) -> None:
    """Take back :func:`_count` for a step the passes take again."""
    _count(stats, -1)
