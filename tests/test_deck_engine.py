"""The deck engine against closed forms and on a deck (issue 13): Coulomb friction on a
tilted floor, a card dropped onto a sleeping card, and a 13-card deck (one suit) that runs
to rest with no penetration, no crossing and a closed energy budget."""

import math

import numpy as np
import pytest

from debspring import card_spring, load_scene
from debspring.constraints import Constraints
from debspring.contact import ContactSet
from debspring.coupling import crossing
from debspring.forces import Gravity
from debspring.spring import FLIGHT, REST, CardSpring, CardState, CardSummary, Deck
from debspring.system import State

G = 9.81


def _engine(n_nodes: int = 13, **flight):
    """A one-or-two-card world without hand or air, and its card builder."""
    scene = load_scene("default").replace(
        deck={"n_cards": 1}, model={"n_nodes": n_nodes},
        flight={"air_density": 0.0, **flight}, output={"render": False, "progress": False})
    sim = CardSpring(scene)
    w = sim.world

    def card(k: int, y: float, phase: str = FLIGHT) -> CardState:
        q = np.column_stack([w.beam.arclength - 0.5 * w.card.length, np.full(w.beam.n_nodes, y)])
        c = CardState(k, w.beam, State(0.0, q, np.zeros_like(q)), phase, Constraints(w.beam.n_nodes),
                      None, 0.0, ContactSet(w.beam.n_nodes), CardSummary(k, "AS"), None)
        c.landed = True
        return c
    return sim, card


def _slide(theta_deg: float, mu: float, steps: int = 150, dt: float = 1e-3):
    """A card lying on the floor under gravity tilted by theta: the centre-of-mass
    velocity along the floor (m/s) after each step."""
    sim, card = _engine(ground_friction=mu, dt=dt)
    w = sim.world
    th = math.radians(theta_deg)
    w.gravity = Gravity((G * math.sin(th), -G * math.cos(th)))
    floor = w.scene.flight.ground_height + 0.5 * w.thickness
    deck = Deck([card(0, floor)])
    scheduler, _ = sim.engine(deck, {})
    m = w.beam.masses
    v = []
    for _ in range(steps):
        scheduler.advance(dt)
        v.append(float(m @ deck.cards[0].state.velocities[:, 0] / m.sum()))
    return np.array(v), deck


@pytest.mark.parametrize("theta, mu", [(10.0, 0.3), (16.0, 0.3)])
def test_a_card_sticks_on_a_floor_tilted_below_the_friction_angle(theta, mu):
    """tan(theta) < mu: static friction holds the card (exact stick rows: measured 0 to
    3e-20 m/s)."""
    v, deck = _slide(theta, mu)
    assert math.tan(math.radians(theta)) < mu
    assert np.max(np.abs(v)) < 1e-15


@pytest.mark.parametrize("theta, mu", [(20.0, 0.3), (30.0, 0.5), (35.0, 0.2)])
def test_a_card_slides_with_the_coulomb_acceleration(theta, mu):
    """tan(theta) > mu: a = g (sin theta - mu cos theta) (Coulomb's law on an incline).
    The issue asks 1e-3; implicit Euler integrates a constant acceleration exactly and the
    sliding rows carry mu R_n of the same solve, so it is 1.1e-11 off (round-off of the
    velocity differences): 1e-9 is asserted."""
    v, _ = _slide(theta, mu)
    th = math.radians(theta)
    expected = G * (math.sin(th) - mu * math.cos(th))
    a = (v[-1] - v[49]) / (100 * 1e-3)          # past the first steps of contact
    assert a == pytest.approx(expected, rel=1e-9)


def test_a_card_dropped_flat_onto_a_sleeping_card_comes_to_rest_on_it():
    sim, card = _engine()
    w = sim.world
    h = w.contact_thickness
    floor = w.scene.flight.ground_height + 0.5 * w.thickness
    below = card(1, floor, REST)
    falling = card(0, floor + h + 5e-3)
    falling.landed = False
    deck = Deck([falling, below])
    scheduler, events = sim.engine(deck, {})
    deepest = 0.0
    for _ in range(600):
        scheduler.advance(scheduler.dt())
        events.update(deck.time)
        gap = falling.state.positions[:, 1] - below.state.positions[:, 1] - h
        deepest = max(deepest, -float(gap.min()))
        if falling.phase == REST:
            break
    assert falling.phase == REST and falling.summary.first_ground_time is not None
    assert falling.summary.landed_on == "card 1"
    assert deepest <= 1e-5                       # never into the card below
    y = falling.state.positions[:, 1]
    assert np.allclose(y, floor + h, atol=1e-5)  # lying on it, a contact thickness up
    assert below.phase == REST                   # its support held: it never woke


@pytest.fixture(scope="module")
def suit():
    scene = load_scene("default").replace(
        deck={"n_cards": 13, "faces": ["AS", "2S", "3S", "4S", "5S", "6S", "7S", "8S", "9S",
                                       "10S", "JS", "QS", "KS"]},
        output={"render": False, "progress": False})
    return card_spring(scene)


def test_a_suit_of_thirteen_cards_runs_to_rest(suit):
    assert suit.status == "ok", suit.message
    for c in suit.cards:
        assert c.release_time is not None and c.ejection_speed > 2.0
        assert c.first_ground_time is not None and c.rest_time is not None
    assert suit.unresolved_steps == 0
    # no step kept at the smallest step while it made energy (3 before sub-steps closed a
    # start depth at the whole step's rate, landing steps became those of a card that
    # touches, and those steps took invariant Euler: docs/deck/README.md)
    assert suit.summary()["forced_steps"] == suit.forced_steps == 0
    assert suit.slept_card_steps > 0.3 * suit.card_steps     # most card-steps cost nothing


def test_a_suit_neither_penetrates_nor_crosses(suit):
    assert suit.max_card_penetration <= 1e-5
    assert suit.max_ground_penetration <= 1e-6
    n = suit.positions.shape[1]
    for frame in suit.positions:
        for i in range(n):
            for j in range(i + 1, n):
                assert not crossing(frame[i], frame[j])


def test_a_suit_closes_its_energy_budget(suit):
    assert suit.energy_closure <= 1e-6
    for c in suit.simulated:
        for k in ("damping", "drag", "friction", "contact"):
            assert getattr(c.budget, k) >= -1e-6 * c.budget.hand, (c.index, k)
    assert abs(sum(c.budget.exchange for c in suit.simulated)) <= 1e-9 * suit.input_work
