"""The card spring scene end to end on a small deck: contact, rest, energy, bad input."""

import json

import numpy as np
import pytest

from debspring import card_spring
from debspring.errors import ConvergenceError
from debspring.scene import Scene
from debspring.spring import CONTACT_SOLVERS, CardSpring, SpringError
from debspring.spring.bending import Bending

SMALL = dict(model={"n_nodes": 15}, output={"render": False, "progress": False})


@pytest.fixture(scope="module")
def deck():
    """Two cards: the front one springs against the second, which springs against the
    frozen rest of the deck; both land on the floor, the second near the first."""
    return card_spring(Scene().replace(deck={"n_cards": 2}, **SMALL))


def test_no_node_penetrates_ground_or_card(deck):
    assert deck.status == "ok"
    assert deck.max_ground_penetration <= 1e-5
    assert deck.max_card_penetration <= 1e-5
    # and independently from the saved frames: every node above the floor surface
    floor = deck.scene.flight.ground_height + 0.5 * deck.scene.card.thickness
    assert np.min(deck.positions[..., 1]) >= floor - 1e-5


def test_every_card_leaves_the_hand_lands_and_rests(deck):
    for c in deck.cards:
        assert c.release_time is not None and c.leave_time > c.release_time
        assert c.first_ground_time is not None and c.first_ground_time > c.leave_time
        assert c.rest_time is not None and c.rest_speed < deck.scene.flight.sleep_speed
        # it springs forward, out of the hand
        assert c.ejection_speed > 0.5 and -60.0 < c.ejection_angle < 60.0
        assert c.rest_center[0] > deck.scene.hand.thumb_tip
    # at rest on the floor: the last frame is the rest state, all nodes slow
    last = deck.positions[-1]
    assert np.all(last[..., 1] < deck.scene.flight.ground_height + 0.01)


def test_energy_budget_closes_to_one_percent(deck):
    assert deck.energy_closure <= 1e-6  # the engine closes the budget to ~4e-8 (issue 14: 1e-6)
    assert deck.reserve is not None     # the rest of the deck's front card has books too
    for c in deck.simulated:
        b = c.budget
        assert abs(b.residual) <= 1e-6 * b.hand
        # every mechanism removes energy, none adds much
        for k in ("damping", "drag", "friction", "contact"):
            assert getattr(b, k) >= -1e-6 * b.hand, k
        # implicit Euler's own loss, 1/2 m |dv|^2 + (grad U(q1) . dq - dU), is >= 0 only
        # where U is convex along the step; a compressed edge's stretching energy is not,
        # so a card sliding and turning on the floor may book a little below zero
        assert b.numerical >= -5e-3 * b.hand
    # card-card contact moves energy between cards (the front card pushes the one behind
    # it back) and creates none: the exchange entries cancel over the deck
    exchange = [c.budget.exchange for c in deck.simulated]
    assert max(abs(x) for x in exchange) > 1e-3 * deck.input_work
    assert abs(sum(exchange)) <= 1e-9 * deck.input_work
    # the deck's time series: stored energy + dissipated = initial + input, every saved step
    e = dict(zip(deck.ENERGY_COLUMNS, deck.energy.T))
    lhs = e["kinetic"] + e["elastic"] + e["gravitational"] + e["damping"] + e["drag"] + \
        e["friction"] + e["contact"] + e["numerical"]
    np.testing.assert_allclose(lhs, e["initial"] + e["hand"], atol=1e-6 * deck.input_work)


def test_same_scene_same_rest_positions():
    scene = Scene().replace(deck={"n_cards": 1}, **SMALL)
    a, b = card_spring(scene), card_spring(scene)
    assert a.cards[0].rest_center == b.cards[0].rest_center
    assert a.cards[0].rest_time == b.cards[0].rest_time


def test_pd_settles_before_release(deck):
    p1 = deck.phase_one
    assert p1.error < 0.01
    assert p1.uncontrolled_settle_time is None or p1.uncontrolled_settle_time > p1.settle_time


@pytest.mark.parametrize("change, match", [
    (dict(card={"thickness": -3e-4}), "card.thickness"),
    (dict(deck={"spacing": 1e-4, "n_cards": 2}), "deck.spacing"),
    (dict(flight={"ground_height": -0.01}), "flight.ground_height"),
])
def test_impossible_scenes_fail_before_anything_runs(change, match, monkeypatch):
    ran = []
    monkeypatch.setattr(Bending, "phase_one", lambda *a, **k: ran.append(1))
    with pytest.raises(ValueError, match=match):
        card_spring(Scene().replace(**SMALL).replace(**change))
    assert not ran


def test_failure_mid_run_keeps_output_and_says_where(tmp_path, monkeypatch):
    """A Newton failure in flight: SpringError with the time and the phase, files kept."""
    solver = CONTACT_SOLVERS[Scene().model.contact]       # the default scene's
    orig = solver.step

    def failing(self, moving, dt, links, fixed, *options, **named):
        c = moving[0]
        if c.state.t > c.summary.release_time + 0.05:
            raise ConvergenceError("forced failure", time=c.state.t, dt=dt, residual=1.0)
        return orig(self, moving, dt, links, fixed, *options, **named)

    # the contact solver is the interface every step goes through
    monkeypatch.setattr(solver, "step", failing)
    with pytest.raises(SpringError) as e:
        card_spring(Scene().replace(deck={"n_cards": 1}, **SMALL), out=tmp_path)
    assert "phase 3" in str(e.value) and e.value.time > 0.2
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "forced failure" in summary["message"]
    assert (tmp_path / "cards.pvd").exists() and any((tmp_path / "frames").iterdir())


@pytest.mark.parametrize("normal, factor, wakes", [
    ((0.0, 1.0), 100.0, False),    # a card on top pressing down, however hard: held
    ((-1.0, 0.0), 0.99, False),    # a push on its edge below mu W: static friction holds
    ((-1.0, 0.0), 1.01, True),     # just above mu W: it slides
    ((0.0, -1.0), 0.99, False),    # a lift from below lighter than its weight
    ((0.0, -1.0), 1.01, True),     # heavier: it is lifted
])
def test_a_card_at_rest_wakes_only_when_its_support_cannot_hold(normal, factor, wakes):
    """Coulomb's law at the support of a sleeping card (Sleeping.wake_loaded): held
    while the load F of the moving cards keeps F_y < W and |F_x| <= mu (W - F_y), mu
    the smaller of the floor's and the cards' coefficients (0.3 here), W its weight."""
    from types import SimpleNamespace

    from debspring.coupling import CardContacts
    from debspring.spring import REST, Books, Deck, World
    from debspring.spring.sleeping import Sleeping
    world = World(Scene().replace(**SMALL))
    weight = world.card.mass * world.scene.flight.gravity
    mu = min(world.scene.flight.ground_friction, world.scene.deck.card_friction)
    horizontal = normal[0] != 0.0
    lam = factor * (mu * weight if horizontal else weight)
    # one contact: node 5 of moving card 0 on the face of card 1 (asleep), slipping
    # without friction along the face, so its multiplier acts along the normal alone
    i = np.array([0])
    links = CardContacts(i, i + 5, i + 1, i + 5, np.array([0.5]), np.array([normal]), np.ones(1),
                         np.zeros(1, bool), np.zeros(1), np.array([lam]), np.zeros(1),
                         np.zeros(1, bool), np.zeros(1, np.int64))
    q = world.straight()
    cards = [SimpleNamespace(index=0, phase="flight", quiet_since=None, awake=True,
                             state=SimpleNamespace(positions=q + 0.01)),
             SimpleNamespace(index=1, phase=REST, quiet_since=0.0, awake=False,
                             state=SimpleNamespace(positions=q))]
    sleeping = Sleeping(world, Deck(cards), Books(world))
    assert (sleeping.wake_loaded(links, {}, 1e-3) == {1}) is wakes
    assert (cards[1].phase != REST) is wakes


def test_a_wall_clock_limit_stops_the_run_and_keeps_what_it_has(tmp_path):
    """wall_limit (for benchmarks of decks too long to finish): the run stops at the first
    world step past the limit, returns status "stopped" with where it got to, and the
    output folder holds the summary and frames of what ran."""
    res = card_spring(Scene().replace(deck={"n_cards": 2}, **SMALL), out=tmp_path, wall_limit=1e-3)
    assert res.status == "stopped" and "wall-clock limit" in res.message
    assert "1 of 2 cards released" in res.message
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "stopped" and summary["message"] == res.message
    assert (tmp_path / "cards.pvd").exists()
    with pytest.raises(ValueError, match="wall_limit"):
        CardSpring(Scene(), wall_limit=0.0)
