"""The contact solver's pass watch (debspring.spring.contact_solver.Watch) through the solver
interface: it sees the trial of every pass that another pass follows, and what it raises
stops the passes (the cluster step's implicit Euler check raises ConvergenceError). A card dropped fast and tilted onto a sleeping card needs several passes
(its nodes meet the card one after another) with the paper's solver (mass-modification:
the semismooth solver resolves the card-card contacts within one pass)."""

import numpy as np
import pytest

from debspring import coupling
from debspring.constraints import Constraints
from debspring.contact import ContactSet
from debspring.spring import FLIGHT, REST, CardSpring, CardState, CardSummary, Deck
from debspring import load_scene
from debspring.system import State


class _Stop(Exception):
    pass


def _drop():
    scene = load_scene("default").replace(
        deck={"n_cards": 1}, model={"n_nodes": 13, "contact": "mass-modification"},
        flight={"air_density": 0.0},
        output={"render": False, "progress": False})
    sim = CardSpring(scene)
    w = sim.world
    h = w.contact_thickness
    floor = w.scene.flight.ground_height + 0.5 * w.thickness
    x = w.beam.arclength - 0.5 * w.card.length

    def card(k, y, phase, v=(0.0, 0.0)):
        q = np.column_stack([x, y])
        c = CardState(k, w.beam, State(0.0, q, np.tile(v, (len(x), 1))), phase,
                      Constraints(w.beam.n_nodes), None, 0.0, ContactSet(w.beam.n_nodes),
                      CardSummary(k, "AS"), None)
        c.landed = True
        return c
    below = card(1, np.full(len(x), floor), REST)
    # tilted by 1 mm over the card, its low end 0.2 mm above the card below, at 1 m/s
    falling = card(0, floor + h + 2e-4 + np.linspace(0.0, 1e-3, len(x)), FLIGHT, (0.0, -1.0))
    deck = Deck([falling, below])
    scheduler, _ = sim.engine(deck, {})
    return scheduler.stepper.solver, falling, below


def test_the_watch_sees_each_trial_that_another_pass_follows():
    solver, falling, below = _drop()
    seen = []

    def watch(ends):
        seen.append(dict(ends))

    out = solver.step([falling], 1e-3, coupling.CardContacts.empty(),
                      {1: below.state.positions}, True, watch)
    assert len(seen) >= 1                               # more than one pass
    # the card flew into the contact with the midpoint rule; once it touches, its step is
    # one of a card that touches (implicit Euler), so the watch sees its ends from the
    # pass after the contact, and it ends on the card below
    assert seen[0] == {}
    assert any(0 in ends for ends in seen[1:]) or len(seen) == 1
    assert not out.trials[0].scheme.midpoint
    assert len(out.links) > 0


def test_what_the_watch_raises_stops_the_passes():
    solver, falling, below = _drop()
    calls = []

    def watch(ends):
        calls.append(1)
        raise _Stop

    with pytest.raises(_Stop):
        solver.step([falling], 1e-3, coupling.CardContacts.empty(),
                    {1: below.state.positions}, True, watch)
    assert len(calls) == 1


def test_the_energy_guard_is_built_from_the_step_start(monkeypatch):
    """The guard is built at the first pass that another follows (most steps take one),
    still from the cards' start-of-step states."""
    from debspring.spring import passes
    solver, falling, below = _drop()
    q0, v0 = falling.state.positions.copy(), falling.state.velocities.copy()
    built = []

    class Recording(passes.EnergyGuard):
        def __init__(self, beam, gravity, start):
            built.append({k: (q.copy(), v.copy()) for k, (q, v) in start.items()})
            super().__init__(beam, gravity, start)

    monkeypatch.setattr(passes, "EnergyGuard", Recording)
    solver.step([falling], 1e-3, coupling.CardContacts.empty(), {1: below.state.positions}, True)
    assert len(built) == 1                      # several passes, one guard
    assert set(built[0]) == {0}
    assert np.array_equal(built[0][0][0], q0) and np.array_equal(built[0][0][1], v0)


def test_the_deck_counts_the_passes_the_watch_sees():
    """The passes counted in the deck's stats are the watched ones plus the last."""
    solver, falling, below = _drop()
    seen = []
    stats = solver.deck.stats
    before = {k: stats[k] for k in ("solves", "card_solves", "passes", "card_passes")}
    solver.step([falling], 1e-3, coupling.CardContacts.empty(), {1: below.state.positions},
                True, lambda ends: seen.append(1))
    assert stats["solves"] - before["solves"] == 1
    assert stats["card_solves"] - before["card_solves"] == 1
    assert stats["passes"] - before["passes"] == len(seen) + 1
    assert stats["card_passes"] - before["card_passes"] == len(seen) + 1   # one card each pass
