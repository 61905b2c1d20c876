"""What holds each card by mass modification (Baraff & Witkin 1998, sec. 5): the obstacles
registered per card.

Every card has the floor. A card in the hand or in the release has the thumb and, behind
the last card, the frozen rest of the deck (a card in flight has left both for good). A held
card whose neighbour behind is held still has that card as an obstacle: the hand and the
deck hold it, so a push does not run down the deck. Moving cards and cards asleep are
coupled two ways instead (:mod:`debspring.coupling`).
"""

from __future__ import annotations

import numpy as np

from ..contact import Obstacle, Polyline, PolynomialCurve
from .deck import HELD, RELEASE, CardState, Deck
from .world import World


class Obstacles:
    """The registry of obstacles of the deck's cards.

    Parameters
    ----------
    world : World
    deck : Deck
    frozen : deck index -> the frozen stack behind that card
    """

    def __init__(self, world: World, deck: Deck, frozen: dict[int, PolynomialCurve]) -> None:
        self.world, self.deck, self.frozen = world, deck, frozen

    def for_card(self, c: CardState) -> dict[str, Obstacle]:
        """The obstacles of card ``c`` now, by contact key."""
        obs: dict[str, Obstacle] = {"ground": self.world.ground}
        if c.phase in (HELD, RELEASE):
            obs["thumb"] = self.world.thumb
            if c.index in self.frozen:
                obs["stack"] = self.frozen[c.index]
        cards = self.deck.cards
        behind = cards[c.index + 1] if c.index + 1 < len(cards) else None
        if c.phase == HELD and behind is not None and behind.phase == HELD and not behind.awake:
            q = behind.state.positions
            key = f"card{behind.index}"
            obs[key] = Polyline(key, behind.index, q, np.zeros_like(q),
                                self.world.contact_thickness, self.world.scene.deck.card_friction)
        return obs
