"""The free-flight lane of the contact solvers (debspring.spring.free_flight): the step of
a lone card with nothing to touch is the passes' step to the bit, with both solvers, and
a trial that reaches the floor goes back to the passes, which land it."""

import numpy as np
import pytest

from debspring import coupling, load_scene
from debspring.constraints import Constraints
from debspring.contact import ContactSet
from debspring.spring import FLIGHT, CardSpring, CardState, CardSummary, Deck
from debspring.spring import free_flight
from debspring.system import State


def _card(height: float, velocity, solver: str):
    """The contact solver of a one-card deck and its card, flat at ``height`` (m) above
    the floor's contact level, moving at ``velocity`` (m/s), spinning a little."""
    scene = load_scene("default").replace(
        deck={"n_cards": 1}, model={"n_nodes": 13, "contact": solver},
        output={"render": False, "progress": False})
    sim = CardSpring(scene)
    w = sim.world
    floor = w.scene.flight.ground_height + 0.5 * w.thickness
    x = w.beam.arclength - 0.5 * w.card.length
    q = np.column_stack([x, np.full(len(x), floor + height) + 1e-3 * np.sin(20 * x)])
    v = np.tile(velocity, (len(x), 1)) + np.column_stack([np.zeros(len(x)), 2.0 * x])
    c = CardState(0, w.beam, State(0.1, q, v), FLIGHT, Constraints(w.beam.n_nodes), None,
                  0.0, ContactSet(w.beam.n_nodes), CardSummary(0, "AS"), None)
    deck = Deck([c])
    scheduler, _ = sim.engine(deck, {})
    return scheduler.stepper.solver, c, deck


def _step(solver, card, dt, enabled, monkeypatch):
    monkeypatch.setattr(free_flight, "ENABLED", enabled)
    return solver.step([card], dt, coupling.CardContacts.empty(), {}, True, None)


def _same(a, b) -> None:
    ta, tb = a.trials[0], b.trials[0]
    for name in ("positions", "velocities"):
        np.testing.assert_array_equal(getattr(ta.state, name), getattr(tb.state, name))
    assert ta.state.t == tb.state.t
    for name in ("reaction", "v_start", "impulse"):
        np.testing.assert_array_equal(getattr(ta, name), getattr(tb, name))
    assert (ta.reset_normal, ta.card_reset, ta.resolved) == (tb.reset_normal, tb.card_reset, tb.resolved)
    assert ta.scheme is tb.scheme
    assert list(ta.contacts.states) == list(tb.contacts.states)
    assert list(ta.next_contacts.states) == list(tb.next_contacts.states)
    for sa, sb in zip(ta.next_contacts.states.values(), tb.next_contacts.states.values()):
        np.testing.assert_array_equal(sa.mode, sb.mode)
    assert ta.friction == tb.friction == {} and ta.friction_force == tb.friction_force == {}
    assert len(a.links) == len(b.links) == 0 and a.impact == b.impact == {}


@pytest.mark.parametrize("solver", ["semismooth", "mass-modification"])
def test_a_card_in_the_air_steps_as_the_passes_step_it(solver, monkeypatch):
    s, card, deck = _card(0.1, (1.5, 0.8), solver)
    before = dict(deck.stats)
    lane = _step(s, card, 1e-3, True, monkeypatch)
    counted = {k: deck.stats[k] - before.get(k, 0) for k in ("solves", "passes")}
    mid = dict(deck.stats)
    passes = _step(s, card, 1e-3, False, monkeypatch)
    assert counted == {k: deck.stats[k] - mid.get(k, 0) for k in ("solves", "passes")} == \
        {"solves": 1, "passes": 1}
    _same(lane, passes)
    # it moved: a step, not a copy of the start
    assert np.abs(lane.trials[0].state.positions - card.state.positions).max() > 1e-3


@pytest.mark.parametrize("solver", ["semismooth", "mass-modification"])
def test_a_card_that_reaches_the_floor_goes_to_the_passes(solver, monkeypatch):
    # 0.5 mm above the floor at 2 m/s down: within a step of 1 ms it reaches it
    s, card, deck = _card(5e-4, (0.0, -2.0), solver)
    monkeypatch.setattr(free_flight, "ENABLED", True)
    assert free_flight.applies([card], coupling.CardContacts.empty(), {})
    assert free_flight.step(s, card, 1e-3, coupling.CardContacts.empty()) is None
    lane = _step(s, card, 1e-3, True, monkeypatch)
    passes = _step(s, card, 1e-3, False, monkeypatch)
    _same(lane, passes)
    assert lane.trials[0].next_contacts.any_active()        # it landed


def test_a_card_near_another_or_touching_is_not_the_lanes(monkeypatch):
    s, card, _ = _card(0.1, (1.5, 0.8), "semismooth")
    monkeypatch.setattr(free_flight, "ENABLED", True)
    empty = coupling.CardContacts.empty()
    assert free_flight.applies([card], empty, {})
    assert not free_flight.applies([card], empty, {1: card.state.positions})
    assert not free_flight.applies([card, card], empty, {})
    card.contacts.state("ground").mode[0] = 1
    assert not free_flight.applies([card], empty, {})
