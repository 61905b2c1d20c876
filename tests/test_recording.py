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


def test_the_compiled_penetration_is_the_numpy_reference_at_every_step():
    """bookkeeping_kernel.penetration (the boxes, the lowest node and the smallest gap of a
    world step in one call) against Recorder._penetration_numpy and card_boxes, at every
    world step of a run with releases and landings, to the bit (the same comparisons
    and the same gap kernel), with some cards marked unmoved."""
    from debspring import kernels
    from debspring.spring import bookkeeping_kernel
    from debspring.spring.deck import card_boxes
    from debspring.spring.recording import Recorder

    if not kernels.COMPILED:
        import pytest
        pytest.skip("numba is absent: the records take the NumPy form")
    scene = load_scene("default").replace(deck={"n_cards": 3}, flight={"max_time": 0.6},
                                          output={"render": False, "progress": False})
    spring = CardSpring(scene)
    h = spring.world.contact_thickness
    checked = [0, 0]

    def compare(deck, wall):
        cards = deck.cards
        reference = Recorder(spring.world, deck)
        q = np.array([c.state.positions for c in cards])
        moving = [c.moving for c in cards]
        for moved in ([True] * len(cards), [k % 2 == 0 for k in range(len(cards))]):
            low, worst, boxes = bookkeeping_kernel.penetration(q, moving, moved, h)
            for c in cards:      # the boxes the records kept: the reference finds its own
                c.__dict__.pop("_box", None)
            assert (low, worst) == reference._penetration_numpy(moved, h)
            lo, hi = card_boxes(cards)
            assert np.array_equal(boxes[:, 0], lo) and np.array_equal(boxes[:, 1], hi)
            checked[0] += 1
            checked[1] += bool(np.isfinite(worst))

    spring.step_callback = compare
    spring.run()
    assert checked[1] > 0 and checked[0] > checked[1]   # steps with and without pairs
