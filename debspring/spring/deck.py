"""The deck: each card's state and phase, and the shared state of the run (the card-card
contacts, the world's time, the counters).

A card's phases (paper sec. 2.2): ``held`` in the hand (phase I; a held card is still, or
``awake`` when the released card in front pushes it), ``release`` (phase II, against the
thumb and the stack), ``flight`` (phase III, in the air and sliding on the floor or the
pile) and ``rest``: asleep, a still contact partner of infinite mass that costs nothing
per step until a load on it or an impact wakes it (:mod:`.sleeping`).

Behind the last card of the deck (``deck.last_stack = "card"``) the rest of the deck is
its front card, the *reserve*: simulated like every held card (still until the released
card in front pushes it), never released, and left out of the frames and the summary's
cards (its books are in the run's energy closure; :attr:`Deck.reserve`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import coupling
from ..beam import DiscreteBeam
from ..constraints import Constraints
from ..contact import ContactSet
from ..hand import PDHand
from ..system import State
from .results import CardSummary

Array = NDArray[np.float64]

#: Phases of a card.
HELD, RELEASE, FLIGHT, REST = "held", "release", "flight", "rest"
#: Phase numbers of the frames and the summary (0: at rest).
PHASE_NUMBER = {HELD: 1, RELEASE: 2, FLIGHT: 3, REST: 3}


@dataclass
class CardState:
    """One card of the deck: its beam, state (positions m, velocities m/s), phase and the
    constraints, hand and contacts that act on it."""

    index: int
    beam: DiscreteBeam
    state: State
    phase: str
    base: Constraints
    hand: PDHand | None
    damping: float
    contacts: ContactSet
    summary: CardSummary
    stack_key: str | None
    awake: bool = False
    landed: bool = False
    quiet_since: float | None = None      # release: no hand contact since; flight: slow since
    unbalanced: float = np.inf            # N, largest m |dv| / dt of the last step
    reserve: bool = False                 # the rest of the deck's front card: never released

    @property
    def moving(self) -> bool:
        """Whether the card is stepped (released, in flight, or a held card pushed)."""
        return self.phase in (RELEASE, FLIGHT) or self.awake

    def at(self, t: float) -> None:
        """Carry time ``t`` (s) without moving (a still card keeps the world's time)."""
        self.state = State(t, self.state.positions, self.state.velocities, self.state.previous)

    def top_speed(self) -> float:
        """Speed of the card's fastest node, m/s (kept with the velocities it was found
        from: the scheduler and the cluster steps ask for it of every moving card)."""
        v = self.state.velocities
        hit = self.__dict__.get("_top_speed")
        if hit is None or hit[0] is not v:
            # the square root of the largest |v_i|^2: the largest of the norms, to the bit
            # (a rounded square root keeps the order), in three NumPy calls, not eight
            hit = (v, math.sqrt(float((v * v).sum(axis=1).max())))
            self.__dict__["_top_speed"] = hit
        return hit[1]

    def box(self) -> Array:
        """The bounding box of the card's nodes, [[x_min, y_min], [x_max, y_max]] (2, 2), m
        (kept with the positions it was found from: a still card's box is asked for at
        every step, by the sleep rules, the clusters and the records)."""
        q = self.state.positions
        hit = self.__dict__.get("_box")
        if hit is None or hit[0] is not q:
            box = np.empty((2, 2))
            q.min(axis=0, out=box[0])        # the numbers of np.stack of the two, in place
            q.max(axis=0, out=box[1])
            hit = self.__dict__["_box"] = (q, box)
        return hit[1]

    def keep_box(self, box: Array) -> None:
        """Keep ``box`` (2, 2) m, found elsewhere from the card's positions now, as
        :meth:`box` would find it (do not change it)."""
        self.__dict__["_box"] = (self.state.positions, box)

    def kinetic_energy(self) -> float:
        """1/2 sum m_i |v_i|^2, J."""
        v = self.state.velocities
        # the beam's masses, a property that computes them, kept with the beam they are of:
        # the sleep rules ask every moving card at every world step
        hit = self.__dict__.get("_masses")
        if hit is None or hit[0] is not self.beam:
            hit = self.__dict__["_masses"] = (self.beam, self.beam.masses)
        return 0.5 * float(np.einsum("n,na,na->", hit[1], v, v))


@dataclass
class Trial:
    """A trial step of one card: its end state and what the books need of it."""

    state: State
    contacts: ContactSet
    reaction: Array
    v_start: Array
    reset_normal: float
    friction: dict[str, Any]
    friction_force: dict[str, Array]
    extra: tuple[Array, Array]
    resolved: bool
    impulse: Array
    scheme: Any = None         # the budget.Scheme it was stepped with
    card_reset: float = 0.0    # J, kinetic energy change of the card-card impact reset
    next_contacts: ContactSet | None = None
    obstacle_work: tuple | None = None   # Books.obstacle_work of the step, once computed
    books: tuple | None = None   # its compiled books (Books.step_terms), booked if accepted


@dataclass
class Deck:
    """The shared state of a run: the cards, their card-card contacts, the world's time (s),
    and the counters of the summary."""

    cards: list[CardState]
    links: coupling.CardContacts = field(default_factory=coupling.CardContacts.empty)
    time: float = 0.0
    stats: dict[str, float] = field(default_factory=lambda: {
        "steps": 0, "unresolved": 0, "deep": 0, "forced": 0, "pen_ground": 0.0, "pen_card": 0.0,
        "card_steps": 0, "slept": 0, "solves": 0, "card_solves": 0,
        "passes": 0, "card_passes": 0})

    def moving(self) -> list[CardState]:
        return [c for c in self.cards if c.moving]

    def dealt(self) -> list[CardState]:
        """The cards the hand springs: every card but the reserve."""
        return [c for c in self.cards if not c.reserve]

    @property
    def reserve(self) -> CardState | None:
        """The reserve behind the last card (the rest of the deck's front card), if any."""
        return self.cards[-1] if self.cards and self.cards[-1].reserve else None

    def touches(self, i: int, j: int | None = None) -> bool:
        """Whether card i is in contact with card j (None: with any card)."""
        cards, pairs = self.linked()
        if j is None:
            return i in cards
        return (i, j) in pairs or (j, i) in pairs

    def linked(self) -> tuple[set[int], dict[tuple[int, int], None]]:
        """The cards in a card-card contact, and the pairs (a, b) of cards in contact, each
        once, in the order of their first contact (keys of a dict; do not change them).

        Kept with the contact arrays they are of (a step replaces ``links``, it never
        writes into its arrays): the sleep rules, the events and the clusters ask for them
        card by card at every world step."""
        a, b = self.links.a, self.links.b
        hit = self.__dict__.get("_linked")
        if hit is None or hit[0] is not a or hit[1] is not b:
            al, bl = a.tolist(), b.tolist()
            hit = (a, b, set(al).union(bl), dict.fromkeys(zip(al, bl)))
            self.__dict__["_linked"] = hit
        return hit[2], hit[3]


def card_boxes(cards: list[CardState]) -> tuple[Array, Array]:
    """Lower and upper corners (C, 2) of the cards' bounding boxes, m: each card's own
    (:meth:`CardState.box`), the same numbers as :func:`debspring.spring.world.boxes` of
    their positions."""
    if not cards:
        return np.zeros((0, 2)), np.zeros((0, 2))
    # one concatenation of the (2, 2) boxes: np.array of the list takes twice as long, and
    # the records, the clusters and the sleep rules ask for the deck's boxes each step
    both = np.concatenate([c.box() for c in cards]).reshape(-1, 2, 2)
    return both[:, 0], both[:, 1]


def touching(links: coupling.CardContacts, group) -> NDArray[np.bool_]:
    """Contacts with a card of ``group`` on either side."""
    members = list(group)
    if not len(links) or not members:
        return np.zeros(len(links), bool)
    if len(members) <= 2:
        # a card or a pair (most clusters): its comparisons cost less than the table's two
        # reductions for its size
        hit = (links.a == members[0]) | (links.b == members[0])
        if len(members) == 2:
            hit |= (links.a == members[1]) | (links.b == members[1])
        return hit
    inside = np.zeros(max(int(links.a.max()), int(links.b.max()), max(members)) + 1, bool)
    inside[members] = True
    return inside[links.a] | inside[links.b]


def selected(links: coupling.CardContacts, mask: NDArray[np.bool_]) -> coupling.CardContacts:
    """``links.take(mask)`` for a caller that writes into neither: ``links`` itself where
    ``mask`` selects every contact, no contacts where it selects none. A pass of the
    contact solver splits and joins its contacts some ten times, most of them to all or
    nothing, and a take copies thirteen arrays (a step replaces its contacts, it never
    writes into their arrays: :meth:`Deck.linked`)."""
    n = np.count_nonzero(mask)      # one call, where any() and all() are two each
    if not n:
        return _NO_LINKS
    return links if n == len(mask) else links.take(mask)


def gathered(parts: list[coupling.CardContacts]) -> coupling.CardContacts:
    """:meth:`CardContacts.concat` of ``parts`` for a caller that writes into none of them
    nor into the result: a lone part with contacts is itself (no copy), none gives no
    contacts."""
    full = [p for p in parts if len(p)]
    if len(full) == 1:
        return full[0]
    return coupling.CardContacts.concat(full) if full else _NO_LINKS


#: No card-card contacts: one shared instance (zero-length arrays, nothing to write).
_NO_LINKS = coupling.CardContacts.empty()


def groups(cards: list[int], pairs) -> list[list[int]]:
    """The cards (deck indices) in sets joined by ``pairs`` (a, b) (union-find; pairs
    with a card not in ``cards`` are ignored)."""
    parent = {k: k for k in cards}

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    for a, b in pairs:
        if a in parent and b in parent:
            parent[root(a)] = root(b)
    out: dict[int, list[int]] = {}
    for k in cards:
        out.setdefault(root(k), []).append(k)
    return list(out.values())


def components(cards: list[int], links: coupling.CardContacts) -> list[list[int]]:
    """The cards (deck indices) in islands joined by card-card contacts."""
    return groups(cards, zip(links.a.tolist(), links.b.tolist()))
