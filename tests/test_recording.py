"""The run's deepest card-card penetration (debspring.spring.recording) against a brute
force over every pair of cards at every world step."""

import numpy as np

from debspring import load_scene
from debspring.spring import CardSpring
from debspring.spring.world import gap


def test_the_deepest_penetration_is_that_of_every_pair_at_every_step():
    """The recorder measures only the pairs with a card that stepped since it last
    measured them (a cluster lagging the world, multi-rate, keeps its gaps); over a run
    with three releases and landings its deepest penetration is the brute force's over
    every pair with a moving card, at every world step, to the bit."""
    scene = load_scene("default").replace(deck={"n_cards": 3}, flight={"max_time": 0.6},
                                          output={"render": False, "progress": False})
    spring = CardSpring(scene)
    h = spring.world.contact_thickness
    worst = [0.0]
    lagging = [0]

    def brute(deck, wall):
        cards = deck.cards
        lagging[0] += any(c.moving and c.state.t < deck.time - 1e-12 for c in cards)
        for c in cards:
            if c.moving:
                for o in cards:
                    if o.index != c.index:
                        worst[0] = max(worst[0], -gap(c.state.positions, o.state.positions, h))

    spring.step_callback = brute
    res = spring.run()
    assert res.max_card_penetration > 0.0          # the cards do touch
    assert res.max_card_penetration == worst[0]
    assert lagging[0] > 0                          # and some steps had a cluster lagging
