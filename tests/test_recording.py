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


def test_the_gaps_of_many_pairs_in_one_call_are_those_pair_by_pair():
    """contact_kernels.smallest_gaps against the smallest of closest_on_polyline's
    distances, pair by pair, to the bit: five random bent chains of 25 nodes, every
    ordered pair."""
    from debspring import contact_kernels, kernels
    from debspring.obstacles import closest_on_polyline
    if not kernels.COMPILED:
        import pytest
        pytest.skip("numba is absent: the records measure pair by pair")
    rng = np.random.default_rng(3)
    x = np.linspace(-0.045, 0.045, 25)
    q = np.array([np.stack([x + rng.normal(0, 1e-3), 2e-3 * k + 1e-3 * np.sin(40 * x + k)
                            + rng.normal(0, 2e-4, 25)], axis=1) for k in range(5)])
    pairs = [(a, b) for a in range(5) for b in range(5) if a != b]
    got = contact_kernels.smallest_gaps(q, [a for a, _ in pairs], [b for _, b in pairs])
    want = [float(np.min(closest_on_polyline(q[a], q[b])[0])) for a, b in pairs]
    assert got.tolist() == want
