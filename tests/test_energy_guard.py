"""The energy guard of the active-set passes (debspring.spring.energy_guard) against closed
forms: out of the hand, a trial may gain no more kinetic and gravitational energy than the
elastic energy at the step's start, by SLACK."""

import math

import numpy as np
import pytest

from debspring import load_scene
from debspring.spring.energy_guard import SLACK, EnergyGuard
from debspring.spring.world import World

G = 9.81


@pytest.fixture(scope="module")
def world():
    return World(load_scene("default"))


def _flat(world, y: float = 0.0):
    b = world.beam
    return np.column_stack([b.arclength, np.full(b.n_nodes, y)])


def _arc(world, kappa: float):
    """Nodes on a circular arc of curvature ``kappa`` (1/m), equal chords of the rest
    length: turning angles kappa l, the angle measure's exact arc."""
    b = world.beam
    l = b.rest_lengths[0]
    phi = kappa * l
    heading = phi * (np.arange(b.n_nodes - 1) - 0.5 * (b.n_nodes - 2))
    q = np.zeros((b.n_nodes, 2))
    q[1:] = np.cumsum(l * np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)
    return q


def test_a_trial_that_gains_kinetic_energy_from_nothing_is_refused_past_the_slack(world):
    q = _flat(world)
    rest = np.zeros_like(q)
    mass = float(world.beam.masses.sum())
    v_edge = math.sqrt(2.0 * SLACK / mass)             # 1/2 M v^2 = SLACK
    for factor, refused in ((0.99, False), (1.01, True)):
        guard = EnergyGuard(world.beam, G, {0: (q, rest)})
        v = np.tile([factor * v_edge, 0.0], (len(q), 1))
        made = guard.gain({0: (q, v)})
        assert made == pytest.approx(0.5 * mass * (factor * v_edge) ** 2, rel=1e-12)
        assert (guard.broken({0: (q, v)}) is not None) == refused


def test_free_fall_gains_nothing(world):
    """Falling h with v = sqrt(2 g h): K + V_gravity unchanged, whatever h (measured
    3e-16 of M g h, round-off; 1e-14 asserted)."""
    q0 = _flat(world)
    guard = EnergyGuard(world.beam, G, {0: (q0, np.zeros_like(q0))})
    for h in (1e-3, 0.1, 10.0):
        v = np.tile([0.0, -math.sqrt(2.0 * G * h)], (len(q0), 1))
        assert abs(guard.gain({0: (q0 - [0.0, h], v)})) <= 1e-14 * float(world.beam.masses.sum()) * G * h
        assert guard.broken({0: (q0 - [0.0, h], v)}) is None


def test_a_bent_card_may_spring_with_its_elastic_energy_and_no_more(world):
    """The start's elastic energy bounds the gain: U of the arc against 1/2 EI kappa^2
    over the interior nodes' Voronoi lengths (L - l), then a trial with K = U passes and
    one with K = U + 2 SLACK is refused."""
    kappa = 20.0                                       # 1/m, a card bent in the hand
    q = _arc(world, kappa)
    guard = EnergyGuard(world.beam, G, {0: (q, np.zeros_like(q))})
    b, card = world.beam, world.card
    u = guard.elastic(q)
    assert u == pytest.approx(0.5 * card.EI * kappa ** 2 * (card.length - b.rest_lengths[0]),
                              rel=1e-9)
    mass = float(b.masses.sum())
    for k, refused in ((u, False), (u + 2.0 * SLACK, True)):
        v = np.tile([math.sqrt(2.0 * k / mass), 0.0], (len(q), 1))
        assert (guard.broken({0: (q, v)}) is not None) == refused


def test_the_gain_sums_over_the_cards_and_keeps_their_last_trials(world):
    q = _flat(world)
    rest = np.zeros_like(q)
    mass = float(world.beam.masses.sum())
    guard = EnergyGuard(world.beam, G, {0: (q, rest), 1: (q + [0.0, 0.01], rest)})
    v = np.tile([0.1, 0.0], (len(q), 1))
    assert guard.gain({0: (q, v)}) == pytest.approx(0.5 * mass * 0.01, rel=1e-12)
    # card 1 re-solved alone: card 0 keeps its trial
    assert guard.gain({1: (q + [0.0, 0.01], v)}) == pytest.approx(mass * 0.01, rel=1e-12)
