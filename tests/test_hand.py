"""The PD hand: elastica feed-forward, Jacobians, and phase I settling (paper fig. 1)."""

import numpy as np
import pytest
import scipy.special

from debspring.hand import PDHand, elastica_load
from debspring.scene import Scene
from debspring.spring import CardSpring
from debspring.spring.bending import Bending


def test_elastica_load_closed_form():
    """Timoshenko & Gere 2.7: for alpha = 60 deg, chord/L = 2E/K - 1, P/Pcr = (2K/pi)^2."""
    m = np.sin(np.radians(30.0)) ** 2
    K, E = scipy.special.ellipk(m), scipy.special.ellipe(m)
    EI, L = 5.7e-4, 0.0889
    chord = (2 * E / K - 1) * L
    assert elastica_load(EI, L, chord) == pytest.approx((2 * K / np.pi) ** 2 * np.pi**2 * EI / L**2,
                                                         rel=1e-10)
    # small deflection: the Euler load
    assert elastica_load(EI, L, 0.999999 * L) == pytest.approx(np.pi**2 * EI / L**2, rel=1e-5)


def test_pd_force_jacobian():
    hand = PDHand(0, (0.0, 0.1), (0.0, 1.0), 0.08, 0.7, 5.0, 0.2, 0.03)
    q = np.array([[0.001, 0.015], [0.0, 0.1]])
    v = np.array([[0.01, -0.2], [0.0, 0.0]])
    nf = hand.evaluate(0.01, q, v, np.ones(2))
    eps = 1e-8
    for a in range(2):
        d = np.zeros_like(q)
        d[0, a] = eps
        num_q = (hand.evaluate(0.01, q + d, v, None).force - hand.evaluate(0.01, q - d, v, None).force)[0] / (2 * eps)
        num_v = (hand.evaluate(0.01, q, v + d, None).force - hand.evaluate(0.01, q, v - d, None).force)[0] / (2 * eps)
        np.testing.assert_allclose(num_q, nf.d_position[0, :, a], atol=1e-6)
        np.testing.assert_allclose(num_v, nf.d_velocity[0, :, a], atol=1e-6)


@pytest.fixture(scope="module")
def bending():
    sim = CardSpring(Scene().replace(model={"n_nodes": 15}))
    bending = Bending(sim.world, sim.flying, sim.books, {"steps": 0})
    h = sim.scene.hand

    def run(*a, **k):
        b = bending.bend(*a, **k)
        return b.state, b.times, b.distance, b.settle, b.budget
    return sim.world, run(h.kp, h.kd), run(0.0, 0.0, duration=1.0, stop_when_settled=False)


def test_pd_hand_reaches_target_within_one_percent(bending):
    sim, (state, t, d, settle, budget), _ = bending
    assert settle is not None
    assert abs(d[-1] - sim.target) / sim.target < 0.01
    # in equilibrium by the stated tolerances
    assert np.max(np.linalg.norm(state.velocities, axis=1)) <= sim.scene.hand.equilibrium_speed


def test_pd_hand_settles_faster_than_constant_push(bending):
    sim, (_, _, _, settle, _), (_, t, d, settle_const, _) = bending
    # the constant push is still swinging by more than 1 % long after the PD hand settled
    late = t > 2 * settle
    assert settle_const is None or settle_const > 2 * settle
    assert np.max(np.abs(d[late] - sim.target)) / sim.target > 0.01


def test_phase_one_energy_budget_closes(bending):
    _, (_, _, _, _, budget), _ = bending
    assert abs(budget.residual) < 1e-6 * budget.hand
