"""Phase I ends only in the stable bent equilibrium at the target (issue 14): a sweep of the
bend against the elastica (Timoshenko & Gere 1961, sec. 2.7), and a card that never
buckles fails loudly instead of being released straight."""

import math

import pytest

from debspring import card_spring, load_scene
from debspring.spring import CardSpring, SpringError, World
from debspring.spring.bending import Bending
from reference_fem.analytic import elastica_solution


def _phase_one(**hand):
    scene = load_scene("quick").replace(hand=hand, deck={"n_cards": 1})
    sim = CardSpring(scene)
    return sim.world, Bending(sim.world, sim.flying, sim.books, {"steps": 0}).phase_one()


@pytest.mark.parametrize("ratio", [0.80, 0.82, 0.85, 0.90])
def test_the_bend_ends_at_its_target_on_the_elastica(ratio):
    """Before, 0.80 and 0.82 ended at 0.03 s on the straight card (error 25 %) and the card
    dropped out of the hand. Measured at 15 nodes: end-to-end error 0.45 %, mid-deflection
    0.23 % and end load 0.7 % from the elastica at the chord reached (gravity, the hand's
    feed-forward of half the weight and dl^2 make the difference)."""
    world, (state, budget, p1) = _phase_one(end_to_end_ratio=ratio)
    L = world.card.length
    assert p1.settle_time is not None and p1.settle_time > 0.1
    assert p1.error <= world.scene.hand.target_tolerance
    el = elastica_solution(p1.distance[-1] / L)
    assert p1.mid_deflection == pytest.approx(el.mid_deflection_ratio * L, rel=1e-2)
    euler = math.pi ** 2 * world.card.EI / L ** 2
    assert p1.end_load == pytest.approx(el.load_ratio * euler, rel=2e-2)


def test_a_card_that_never_buckles_fails_loudly():
    with pytest.raises(SpringError, match="did not buckle"):
        _phase_one(perturbation_force=0.0, max_time=0.3)


def test_a_run_of_a_deeper_bend_springs_out_of_the_hand():
    """The quick scene at 0.80 used to report "ok" on a card that fell out of the hand at
    0.009 m/s; it now springs like the others (about 2.5 m/s at 0.84 and above)."""
    scene = load_scene("quick").replace(hand={"end_to_end_ratio": 0.80}, deck={"n_cards": 1})
    res = card_spring(scene)
    assert res.status == "ok"
    assert res.cards[0].ejection_speed > 2.0


def test_the_deck_spacing_follows_from_the_bend():
    """deck.spacing = 0 (the default): the smallest spacing at which the next card clears
    the bent card, with a margin; a deeper bend needs more. An explicit spacing is kept
    and checked as before."""
    scene = load_scene("default")
    spacing = {r: World(scene.replace(hand={"end_to_end_ratio": r})).spacing for r in (0.75, 0.80, 0.85)}
    assert spacing[0.75] > spacing[0.80] > spacing[0.85] >= 5e-4
    for r, s in spacing.items():
        world = World(scene.replace(hand={"end_to_end_ratio": r}))
        card, stack = world.clearances(s)
        assert card > 0 and stack > 0
        if s > 5e-4:             # not at the floor: 1/1.15 of it is the smallest clear spacing
            assert min(world.clearances(s / 1.15)) == pytest.approx(0.0, abs=1e-8)
    with pytest.raises(ValueError, match="deck.spacing"):
        World(scene.replace(hand={"end_to_end_ratio": 0.80}, deck={"spacing": 5e-4})).check()


def test_a_scene_file_with_the_old_rest_keys_names_the_new_ones():
    """flight.rest_speed / rest_time (a bound on the fastest node) became sleep_speed /
    sleep_time (a bound on the kinetic energy): an old file gets an error naming both."""
    from debspring.scene import SceneError, parse_scene
    with pytest.raises(SceneError, match=r"flight.rest_speed was renamed: use flight.sleep_speed.*line 3"):
        parse_scene('name = "old"\n[flight]\nrest_speed = 1e-3\n', "old.toml")
    with pytest.raises(SceneError, match="flight.sleep_time"):
        load_scene("default").replace(flight={"rest_time": 0.05})
