"""Release of the buckled card: energy behaviour of each integrator, momentum, constraints."""

import numpy as np
import pytest

from debspring import (Card, Constraints, DiscreteBeam, Gravity, State, System, buckle,
                       frequencies, make_integrator, release, simulate)
from reference_fem.analytic import beam_frequencies

CARD = Card.poker()
PERIOD = 1.0 / frequencies(CARD, 51, "free", 1)[0]


@pytest.fixture(scope="module")
def bow():
    return buckle(CARD, 51, 0.9)


def test_energy_midpoint_conserves_energy_over_ten_periods(bow):
    tr = release(bow, 10 * PERIOD, PERIOD / 50, "energy-midpoint")
    drift = np.max(np.abs(tr.total_energy / bow.elastic_energy - 1.0))
    # exact up to the Newton tolerance: measured 1.5e-8 after 500 steps
    assert drift <= 1e-7
    # the stored energy really goes into motion: most of it is kinetic at some instant
    assert np.max(tr.kinetic_energy) >= 0.5 * bow.elastic_energy
    # and linear momentum stays zero (the card was at rest)
    p = np.einsum("n,tna->ta", bow.beam.masses, tr.velocities)
    assert np.max(np.abs(p)) <= 1e-9 * np.sqrt(2 * CARD.mass * bow.elastic_energy)


def test_implicit_euler_loses_energy_at_the_stated_rate(bow):
    # at dt = T/50 backward Euler damps the first mode by (1 + (omega dt)^2)^(-1/2) a step:
    # energy ratio per period (1 + (2 pi/50)^2)^-50 = 0.46; the measured loss per period
    # lies near it (the bow also holds higher, faster-damped modes)
    tr = release(bow, 4 * PERIOD, PERIOD / 50, "implicit-euler", save_every=50)
    per_period = (tr.total_energy[-1] / tr.total_energy[1]) ** (1 / 3)
    linear = (1 + (2 * np.pi / 50) ** 2) ** -50
    assert np.all(np.diff(tr.total_energy) < 0)
    assert 0.35 <= per_period <= 0.55
    assert per_period == pytest.approx(linear, abs=0.1)


def test_bdf2_damps_much_less_than_implicit_euler(bow):
    e = {name: release(bow, 2 * PERIOD, PERIOD / 50, name).total_energy[-1] / bow.elastic_energy
         for name in ("bdf2", "implicit-euler")}
    assert e["implicit-euler"] < 0.5
    assert 0.8 < e["bdf2"] < 1.0


def test_verlet_below_its_stability_limit_conserves_energy(bow):
    dt = 0.2 * bow.beam.rest_lengths[0] * np.sqrt(CARD.density / CARD.youngs_modulus)
    tr = release(bow, 2000 * dt, dt, "verlet", save_every=100)
    # symplectic: a bounded O((omega dt)^2) error, measured 2.2e-8 at 0.2 of the limit
    assert np.max(np.abs(tr.total_energy / bow.elastic_energy - 1.0)) <= 2e-7


def test_free_vibration_period_matches_closed_form():
    # a small first-mode release oscillates at the free-free frequency (Blevins 1979)
    n = 41
    beam = DiscreteBeam.uniform(CARD, n)
    from debspring import mode_shapes
    _, _, shapes = mode_shapes(CARD, n, "free", 1)
    q0 = beam.straight()
    q0[:, 1] += 1e-4 * shapes[0]
    f_exact = beam_frequencies(CARD, "free", 1)[0]
    dt = 1 / f_exact / 200
    tr = simulate(System(beam), State(0.0, q0, np.zeros_like(q0)), 3 / f_exact, dt,
                  make_integrator("energy-midpoint"))
    y_mid = tr.positions[:, n // 2, 1]
    crossings = tr.times[1:][np.diff(np.sign(y_mid - y_mid.mean())) != 0]
    period = 2 * np.mean(np.diff(crossings))
    assert 1 / period == pytest.approx(f_exact, rel=5e-3)


def test_fixed_and_sliding_constraints_hold_exactly():
    # a card hanging from node 0 under gravity, its last node on a frictionless slope
    beam = DiscreteBeam.uniform(CARD, 21)
    q0 = beam.straight()
    normal = np.array([1.0, 1.0]) / np.sqrt(2)
    cons = Constraints(21).fix(0).slide(20, normal)
    system = System(beam, (Gravity(),))
    state = State(0.0, q0, np.zeros_like(q0))
    integ = make_integrator("implicit-euler")
    for _ in range(50):
        step = integ.advance(system, state, 1e-3, cons)
        state = step.state
    assert np.allclose(state.positions[0], q0[0], atol=1e-15)
    assert abs((state.positions[20] - q0[20]) @ normal) <= 1e-12
    # the reactions carry the weight in the constrained directions only
    free = np.ones(21, bool)
    free[[0, 20]] = False
    assert np.max(np.abs(step.reaction[free])) <= 1e-6 * CARD.mass * 9.81
    assert abs(step.reaction[20] @ (np.array([1.0, -1.0]) / np.sqrt(2))) <= 1e-6 * CARD.mass * 9.81
