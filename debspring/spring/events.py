"""The events of a card's life (paper sec. 2.2): it is released, leaves the hand, lands,
falls asleep; and the next card is released.

* Released: the hand lets go; the card straightens against the card behind it and slides
  along the thumb (phase II).
* Leaves the hand: it has touched neither the thumb nor the stack for
  ``release.leave_time``; its ejection speed and angle are those of its centre of mass when
  it last let go of them.
* Lands: its first contact with the floor, or out of the hand with a card that has landed
  (the pile).
* Falls asleep: :mod:`.sleeping`.
* The next card goes once the one in front has left, it is itself in equilibrium and
  ``deck.release_interval`` has passed; the reserve behind the last card never goes.
"""

from __future__ import annotations

import numpy as np

from ..constraints import Constraints
from .deck import FLIGHT, HELD, RELEASE, REST, CardState, Deck
from .sleeping import Sleeping
from .world import World


class Events:
    """Updates the cards' phases after each world step.

    Parameters
    ----------
    world, deck, sleeping : the run's
    """

    def __init__(self, world: World, deck: Deck, sleeping: Sleeping) -> None:
        self.world, self.deck, self.sleeping = world, deck, sleeping

    def release(self, c: CardState, t: float) -> None:
        """The hand lets go of card ``c`` at time ``t`` (s)."""
        c.phase = RELEASE
        c.base = Constraints(self.world.beam.n_nodes)
        c.hand = None
        c.damping = self.world.scene.release.damping
        c.summary.release_time = t
        c.quiet_since = None
        c.awake = True

    def release_next(self, t: float) -> bool:
        """Release the next card if it is ready; whether one was released."""
        cards = self.deck.cards
        interval = self.world.scene.deck.release_interval
        for k in range(1, len(cards)):
            c, prev = cards[k], cards[k - 1]
            if c.phase == HELD and not c.reserve and not c.awake and \
                    prev.phase in (FLIGHT, REST) and t >= prev.summary.release_time + interval - 1e-12:
                self.release(c, t)
                return True
        return False

    def update(self, t: float) -> None:
        """Phase changes of every card at time ``t`` (s), then the next release."""
        for c in self.deck.cards:
            if c.phase == RELEASE:
                self._leaving(c, t)
            if c.phase in (RELEASE, FLIGHT) and c.summary.first_ground_time is None:
                self._landing(c, t)
            if c.phase == FLIGHT:
                self.sleeping.update(c, t)
            elif c.phase == HELD and c.awake:
                self.sleeping.settle_in_hand(c)
        self.release_next(t)

    def _leaving(self, c: CardState, t: float) -> None:
        s = c.summary
        sc = self.world.scene
        behind = c.stack_key == "stack" and c.contacts.any_active({"stack"})
        if c.contacts.any_active({"thumb"}) or behind or self.deck.touches(c.index, c.index + 1):
            c.quiet_since = None
        elif c.quiet_since is None:
            c.quiet_since = t
            m = self.world.beam.masses
            vc = m @ c.state.velocities / m.sum()
            s.ejection_speed = float(np.linalg.norm(vc))
            s.ejection_angle = float(np.degrees(np.arctan2(vc[1], vc[0])))
            s.leave_time = t
        elif t - c.quiet_since >= sc.release.leave_time - 1e-12:
            c.phase = FLIGHT
            c.damping = sc.flight.damping
            c.quiet_since = None

    def _landing(self, c: CardState, t: float) -> None:
        """Record where card ``c`` first lands: on the floor, or, out of the hand, on a
        card that has landed (the pile)."""
        g = c.contacts.states.get("ground")
        # a node in contact has a mode other than FREE (0): the active mask's any() (as
        # ContactSet.any_active takes it), one NumPy call less a flying card and step;
        # count_nonzero is one C call where any() goes through NumPy's Python reductions
        if g is not None and np.count_nonzero(g.mode):
            c.landed = True
            c.summary.first_ground_time, c.summary.landed_on = t, "floor"
            c.summary.first_ground_x = float(np.mean(c.state.positions[g.active, 0]))
            return
        if c.phase != FLIGHT:
            return
        linked, pairs = self.deck.linked()
        if c.index not in linked and not c.contacts.any_active():
            return          # in the air: it touches nothing
        # the cards it touches: as a still obstacle, by its nodes on them, by theirs on it
        touched = {int(key[4:]) for key, st in c.contacts.states.items()
                   if key[:4] == "card" and key[4:].isdigit() and np.count_nonzero(st.mode)}
        if c.index in linked:       # the deck's pairs name the cards its contacts do
            touched.update(b for a, b in pairs if a == c.index)
            touched.update(a for a, b in pairs if b == c.index)
        cards = self.deck.cards
        on = sorted(k for k in touched if k != c.index and cards[k].landed)
        if not on:
            return
        o = on[0]                                  # the lowest deck index, as ever
        links = self.deck.links
        mine, theirs = links.a == c.index, links.b == c.index
        st = c.contacts.states.get(f"card{o}")
        nodes = np.concatenate([np.flatnonzero(st.active) if st is not None else np.zeros(0, np.int64),
                                links.node[mine & (links.b == o)],
                                links.segment[theirs & (links.a == o)]])
        c.landed = True
        c.summary.first_ground_time, c.summary.landed_on = t, f"card {o}"
        c.summary.first_ground_x = float(np.mean(c.state.positions[nodes, 0]))
