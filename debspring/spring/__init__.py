"""The card spring scene (paper sec. 2.2): a deck bent in the hand, released card by card
against the stack and the thumb, flying, landing on the floor or the pile, and sleeping.

Rooms of the package, one concept each:

========================  ==============================================================
``world``                 the card, the hand frame, floor, thumb, frozen stack, checks
``deck``                  each card's state and phase; the run's shared state
``bending``               phase I, the PD hand (paper figure 1)
``obstacles``             what holds each card by mass modification
``contact_solver``        the contact-solver interface: a step's outcome, the pass watch
``mass_modification``     the paper's contact solver (obstacles and card-card rows)
``passes``                its active sets iterated within a step
``semismooth_contact``    the default one: card-card active set inside the Newton solve
``free_flight``           a lone card with nothing to touch, stepped without the passes
``energy_guard``          a pass that gives the cards energy stops the passes
``stops``                 Ctrl-C and SIGTERM taken where a step ends
``step``                  one accepted step of a cluster and its acceptance checks
``scheduler``             world steps: clusters (islands), multi-rate steps, halving
``sleeping``              when a card sleeps, and what wakes it
``events``                release, leaving the hand, landing, the next release
``budget``                the energy books, each scheme with its own quadrature
``recording``             frames, energy series, penetrations, the result
``results``               Budget, CardSummary, PhaseOne, SpringResult, SpringError
``run``, ``output``       the main loop, ``card_spring`` and its output directory
========================  ==============================================================
"""

from .budget import Books, Scheme
from .contact_solver import CONTACT_COMPLIANCE, ContactSolver
from .mass_modification import MassModificationContact
from .semismooth_contact import SemismoothContact
from .deck import FLIGHT, HELD, PHASE_NUMBER, RELEASE, REST, CardState, Deck
from .results import Budget, CardSummary, PhaseOne, SpringError, SpringResult
from .run import CONTACT_SOLVERS, CardSpring, Interrupted, card_spring
from .world import QuadraticDrag, World

__all__ = [
    "card_spring", "SpringResult", "SpringError", "Interrupted", "CardSummary", "PhaseOne",
    "Budget", "CardSpring", "World", "Deck", "CardState", "Books", "Scheme", "ContactSolver",
    "MassModificationContact", "SemismoothContact", "CONTACT_SOLVERS", "CONTACT_COMPLIANCE", "QuadraticDrag",
    "HELD", "RELEASE", "FLIGHT", "REST", "PHASE_NUMBER",
]
