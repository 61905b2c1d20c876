"""Sleeping and waking (the islands-and-sleeping scheme of rigid-body engines: Box2D,
Bullet, PhysX; Catto 2005).

A card out of the hand that touches the floor or another card falls asleep once its
kinetic energy has stayed below 1/2 M v_s^2 (M its mass, v_s = ``flight.sleep_speed``)
for ``flight.sleep_time``. Asleep (phase ``rest``) it is a still contact partner of
infinite mass and costs nothing per step. It wakes when the load of the moving cards on
it is more than Coulomb friction at its support holds, or lifts it: with F the load the
contacts can pass on (compressive normal forces, tangential ones inside Coulomb's cone,
impact impulses over the step bounded by the momentum the mover brings), W the weight its
support carries (its own and that of the sleeping cards lying on it) and mu the smaller
of the floor's and the cards' coefficients, it stays asleep while F_y < W and
|F_x| <= mu (W - F_y). A card held still in the hand wakes when the released card in front
of it comes within reach, and goes back to sleep in the hand once it is in equilibrium.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .. import contact_kernels, coupling
from ..system import State
from . import bookkeeping_kernel
from .budget import Books
from .deck import FLIGHT, HELD, RELEASE, REST, CardState, Deck, Trial, card_boxes
from .world import World, boxes_meet, gap

Array = NDArray[np.float64]


class Sleeping:
    """The sleep and wake rules of the deck.

    Parameters
    ----------
    world : World
    deck : Deck
    books : Books (a card put to sleep books its last kinetic energy)
    """

    def __init__(self, world: World, deck: Deck, books: Books) -> None:
        self.world, self.deck, self.books = world, deck, books
        fl = world.scene.flight
        self.threshold = 0.5 * world.card.mass * fl.sleep_speed ** 2     # J
        self.weight = world.card.mass * fl.gravity                        # N
        self.mu = min(fl.ground_friction, world.scene.deck.card_friction)

    # -- falling asleep -------------------------------------------------------------------
    def quiet(self, c: CardState) -> bool:
        """Whether card ``c`` is supported and slower than the sleep threshold."""
        # the deck's contact set first: a set lookup, where the obstacles' is a bank refresh
        supported = self.deck.touches(c.index) or c.contacts.any_active()
        return supported and c.kinetic_energy() < self.threshold

    def update(self, c: CardState, t: float) -> None:
        """Put card ``c`` (in flight) to sleep once it has been quiet for sleep_time."""
        if not self.quiet(c):
            c.quiet_since = None
        elif c.quiet_since is None:
            c.quiet_since = t
        elif t - c.quiet_since >= self.world.scene.flight.sleep_time - 1e-12:
            self.sleep(c, t)

    def sleep(self, c: CardState, t: float) -> None:
        s = c.summary
        q = c.state.positions
        s.rest_time = t            # the last time it fell asleep
        s.rest_speed = math.sqrt(2.0 * c.kinetic_energy() / self.world.card.mass)   # RMS, m/s
        center = self.world.beam.masses @ q / self.world.beam.masses.sum()
        s.rest_center = (float(center[0]), float(center[1]))
        chord = q[-1] - q[0]
        s.rest_angle = float(np.degrees(np.arctan2(chord[1], chord[0])))
        c.phase, c.awake = REST, False
        c.state = State(c.state.t, q, np.zeros_like(q))
        self.books.settle(c, "contact")

    def settle_in_hand(self, c: CardState) -> None:
        """A pushed held card back in equilibrium is held still by the hand again: pressed
        against the card behind, the out-of-balance force is the step's m dv/dt."""
        h = self.world.scene.hand
        if c.top_speed() <= h.equilibrium_speed and c.unbalanced <= h.equilibrium_force:
            c.awake = False
            c.state = State(c.state.t, c.state.positions, np.zeros_like(c.state.velocities))
            self.books.settle(c, "damping")

    # -- waking -----------------------------------------------------------------------------
    def asleep_near(self, moving: list[CardState], dt: float) -> dict[int, Array]:
        """The sleeping cards that a moving card may reach in a step of ``dt`` (s), by deck
        index: their positions (N, 2), m."""
        asleep = [o for o in self.deck.cards if o.phase == REST]
        if not asleep:
            return {}
        lo, hi = card_boxes(asleep)
        # near's test of each moving card's box (m_lo, m_hi) against every sleeping card's,
        # all moving cards at once
        m_lo, m_hi = card_boxes(moving)
        reach = np.array([self.world.contact_thickness + 2.0 * dt * c.top_speed()
                          for c in moving])
        hit = bookkeeping_kernel.near_any(lo, hi, m_lo, m_hi, reach)
        if hit is None:
            r = reach[:, None, None]
            hit = np.all((lo[None] <= m_hi[:, None] + r) & (m_lo[:, None] <= hi[None] + r),
                         axis=2).any(axis=0)
        return {asleep[i].index: asleep[i].state.positions for i in np.flatnonzero(hit).tolist()}

    def wake_held(self, dt: float) -> set[int]:
        """Wake a card held still in the hand when the released card comes within reach of
        it in this step (it is then simulated and pushed back)."""
        h = self.world.contact_thickness
        movers = {o.index: o for o in self.deck.moving()}
        # the reach of a mover that has a held card behind it only: the others keep their
        # top speed unasked
        return self._wake_near({i: (o.state.positions, h + 2.0 * dt * o.top_speed())
                                for i, o in movers.items() if self._may_wake(i, movers)})

    def wake_touched(self, trials: dict[int, Trial]) -> set[int]:
        """Wake the still cards that a trial step's end positions reach."""
        h = self.world.contact_thickness
        return self._wake_near({k: (tr.state.positions, h) for k, tr in trials.items()
                                if self._may_wake(k, trials)})

    def _wake_near(self, chains: dict[int, tuple[Array, float]]) -> set[int]:
        """Wake each held still card that the mover in front of it (in ``chains``, deck
        index -> (positions (N, 2) m, reach m from its mid-line), each a mover with a
        held card behind it: :meth:`_may_wake`) comes closer to than its reach."""
        woke: set[int] = set()
        h = self.world.contact_thickness
        cards = self.deck.cards
        # only the card behind each mover can be woken: those, in deck order, not every
        # card of the deck at every step
        for i in sorted(chains):
            c = cards[i + 1]
            p, reach = chains[i]
            if _boxes_meet(p, cards[i], c, reach) and _closest(p, c.state.positions, h) < reach - h:
                c.awake = True
                woke.add(c.index)
        return woke

    def _may_wake(self, i: int, movers) -> bool:
        """Whether mover ``i`` (released or in flight) has a held card behind it that is no
        mover itself."""
        cards = self.deck.cards
        k = i + 1
        return not (k >= len(cards) or k in movers or cards[k].phase != HELD or
                    cards[i].phase not in (RELEASE, FLIGHT))

    def wake_loaded(self, links: coupling.CardContacts, impact: dict[tuple[int, int], Array],
                    dt: float) -> set[int]:
        """Wake each sleeping card whose load from the moving cards in a trial step its
        support may not hold (the module docstring gives the rule)."""
        n = self.world.beam.n_nodes
        woke: set[int] = set()
        if not len(links):
            return woke
        # the cards the contacts name, once: a test of every card of the deck against
        # every contact cost more than the rule, after every cluster's step
        named = set(links.a.tolist()).union(links.b.tolist())
        for c in self.deck.cards:
            if c.phase != REST or c.index not in named:
                continue
            weight = self.carried_weight(c)
            f = coupling.card_forces(links, self.world.scene.deck.card_friction, c.index, n,
                                     transmissible=True).sum(axis=0)
            for (k, m), v in impact.items():
                if k == c.index:
                    f = f + self.bounded_impact(v, self.deck.cards[m], dt)
            if f[1] >= weight or abs(f[0]) > self.mu * (weight - f[1]):
                c.phase, c.quiet_since, c.awake = FLIGHT, None, True
                woke.add(c.index)
        return woke

    def carried_weight(self, c: CardState) -> float:
        """Weight (N) that the support of sleeping card ``c`` carries: its own and that of
        every sleeping card lying over it (its centre higher, its x-range overlapping), an
        upper bound of what a lift or a push must overcome."""
        q = c.state.positions
        lo, hi, y = float(q[:, 0].min()), float(q[:, 0].max()), float(q[:, 1].mean())
        above = 0
        for o in self.deck.cards:
            p = o.state.positions
            if o.phase == REST and o.index != c.index and float(p[:, 1].mean()) > y \
                    and float(p[:, 0].max()) >= lo and float(p[:, 0].min()) <= hi:
                above += 1
        return (1 + above) * self.weight

    def bounded_impact(self, force: Array, mover: CardState, dt: float) -> Array:
        """An impact load (N, 2) of ``mover`` on a still card, at most what stopping the
        mover's fastest node's momentum within the step takes: a plastic impact passes on no
        more momentum than the mover brings (Moreau 1988)."""
        cap = self.world.card.mass * mover.top_speed() / dt
        size = float(np.linalg.norm(force))
        return force if size <= cap or not math.isfinite(size) else force * (cap / size)


def _boxes_meet(p: Array, mover: CardState, held: CardState, margin: float) -> bool:
    """:func:`.world.boxes_meet` of chain ``p`` and the ``held`` card's positions, with the
    cards' kept boxes where ``p`` is the ``mover``'s own positions (the world step's test,
    not a trial step's)."""
    if p is not mover.state.positions:
        return boxes_meet(p, held.state.positions, margin)
    (p_lo, p_hi), (q_lo, q_hi) = mover.box().tolist(), held.box().tolist()
    return all(a <= b + margin for a, b in zip(p_lo + q_lo, q_hi + p_hi))


def _closest(p: Array, q: Array, h: float) -> float:
    """min(gap(p, q, h), gap(q, p, h)) (m), both ways in one compiled call where it can
    (contact_kernels.smallest_gaps: gap's numbers to the bit)."""
    if p.shape == q.shape:
        d = contact_kernels.smallest_gaps(np.array([p, q]), [0, 1], [1, 0])
        if d is not None:
            return min(float(x) - h for x in d.tolist())
    return min(gap(p, q, h), gap(q, p, h))
