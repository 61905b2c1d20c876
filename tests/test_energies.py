"""Analytic gradients and Hessians against central finite differences."""

import numpy as np
import pytest

from debspring import Card, DiscreteBeam
from debspring.banded import solve, to_dense
from debspring.discrete_gradient import midpoint_forces
from debspring.energies import CURVATURE_MEASURES

N = 9


def _configurations():
    rng = np.random.default_rng(42)
    beam = DiscreteBeam.uniform(Card.poker(), N)
    s = beam.arclength
    near_straight = beam.straight() + rng.normal(scale=1e-5, size=(N, 2))
    angle = 2.5 * np.sin(np.pi * s / beam.length)  # turning close to +-60 deg per node
    steps = np.stack([np.cos(angle[:-1]), np.sin(angle[:-1])], 1) * beam.rest_lengths[:, None] * 1.01
    strongly_bent = np.vstack([[0, 0], np.cumsum(steps, 0)]) + rng.normal(scale=1e-4, size=(N, 2))
    random = beam.straight() + rng.normal(scale=4e-3, size=(N, 2))
    return {"near-straight": near_straight, "strongly-bent": strongly_bent, "random": random}


def _fd_check(beam, q, h):
    state = beam.evaluate(q)
    hess = to_dense(beam.layout.hessian(state.stretch_hess, state.bend_hess))
    g_fd = np.zeros(2 * N)
    h_fd = np.zeros((2 * N, 2 * N))
    for k in range(2 * N):
        dq = np.zeros(2 * N)
        dq[k] = h
        plus, minus = beam.evaluate(q + dq.reshape(-1, 2)), beam.evaluate(q - dq.reshape(-1, 2))
        g_fd[k] = (plus.energy - minus.energy) / (2 * h)
        h_fd[:, k] = (plus.gradient - minus.gradient) / (2 * h)
    return state.gradient, g_fd, hess, h_fd


@pytest.mark.parametrize("measure", CURVATURE_MEASURES)
@pytest.mark.parametrize("name", ["near-straight", "strongly-bent", "random"])
def test_gradient_and_hessian_match_finite_differences(name, measure):
    beam = DiscreteBeam.uniform(Card.poker(), N, natural_curvature=3.0, curvature_measure=measure)
    q = _configurations()[name]
    g, g_fd, hess, h_fd = _fd_check(beam, q, h=1e-8 * beam.length)
    assert np.max(np.abs(g - g_fd)) <= 1e-6 * np.max(np.abs(g))
    assert np.max(np.abs(hess - h_fd)) <= 1e-6 * np.max(np.abs(hess))
    assert np.allclose(hess, hess.T, rtol=0, atol=1e-12 * np.max(np.abs(hess)))


def test_bending_energy_of_a_circular_arc():
    # a regular polygon of turning angle phi: U = 1/2 EI kappa(phi)^2 / l per interior node
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, N, curvature_measure="tangent")
    phi = 0.2
    theta = phi * np.arange(N - 1)
    steps = np.stack([np.cos(theta), np.sin(theta)], 1) * beam.rest_lengths[:, None]
    q = np.vstack([[0, 0], np.cumsum(steps, 0)])
    expected = (N - 2) * 0.5 * card.EI * (2 * np.tan(phi / 2)) ** 2 / beam.rest_lengths[0]
    state = beam.evaluate(q)
    assert state.bend_energy == pytest.approx(expected, rel=1e-12)
    assert state.stretch_energy == pytest.approx(0.0, abs=1e-20)


def test_banded_solve_matches_dense():
    beam = DiscreteBeam.uniform(Card.poker(), 30)
    rng = np.random.default_rng(1)
    q = beam.straight() + rng.normal(scale=1e-3, size=(30, 2))
    st = beam.evaluate(q)
    ab = beam.layout.hessian(st.stretch_hess, st.bend_hess, diagonal=1e3)
    a = to_dense(ab)
    rhs = rng.normal(size=60)
    x = solve(ab.copy(), rhs, "banded")
    assert np.allclose(a @ x, rhs, rtol=0, atol=1e-10 * np.abs(rhs).max())
    assert np.allclose(x, solve(ab.copy(), rhs, "dense"), rtol=1e-9)


def test_discrete_gradient_conserves_energy_and_matches_its_jacobian():
    beam = DiscreteBeam.uniform(Card.poker(), N)
    rng = np.random.default_rng(3)
    q0 = _configurations()["random"]
    q1 = q0 + rng.normal(scale=2e-4, size=q0.shape)
    t0 = beam.elements(q0, False)
    u0 = (t0.stretch_energy, t0.bend_energy)
    st = midpoint_forces(beam, q0, q1, u0, True)
    # F . (q1 - q0) = U(q1) - U(q0): the defining property (Gonzalez 1996)
    assert st.gradient @ (q1 - q0).ravel() == pytest.approx(beam.energy(q1) - beam.energy(q0), rel=1e-9)
    # linear momentum: the discrete forces sum to zero
    assert np.max(np.abs(st.gradient.reshape(-1, 2).sum(0))) <= 1e-9 * np.max(np.abs(st.gradient))
    jac = to_dense(beam.layout.hessian(st.stretch_hess, st.bend_hess)) / 2.0
    h = 1e-9
    fd = np.zeros_like(jac)
    for k in range(2 * N):
        dq = np.zeros(2 * N)
        dq[k] = h
        fp = midpoint_forces(beam, q0, q1 + dq.reshape(-1, 2), u0, False).gradient
        fm = midpoint_forces(beam, q0, q1 - dq.reshape(-1, 2), u0, False).gradient
        fd[:, k] = (fp - fm) / (2 * h)
    assert np.max(np.abs(jac - fd)) <= 1e-5 * np.max(np.abs(jac))


@pytest.mark.parametrize("kernels_env", ["compiled", "numpy"])
def test_stretching_discrete_gradient_is_central_and_blind_to_rigid_turns(kernels_env, monkeypatch):
    # the invariant form (Simo & Tarnow 1992): forces along the mid edges, so they exert
    # no torque about any point at the midpoint (angular momentum), and a card turned
    # rigidly over the step gets no stretching force at all, where the chord of its mid
    # configuration is shorter than the card by (omega h)^2 / 8
    from debspring import kernels
    from debspring.discrete_gradient import stretch_discrete_gradient
    if kernels_env == "numpy":
        monkeypatch.setattr(kernels, "COMPILED", False)
    beam = DiscreteBeam.uniform(Card.poker(), N)
    q0 = _configurations()["random"]
    q0 = q0 * (beam.length / np.sum(np.linalg.norm(np.diff(q0, axis=0), axis=1)))
    turn = 0.05
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    rng = np.random.default_rng(8)
    q1 = q0 @ rot.T + rng.normal(scale=1e-5, size=q0.shape)
    t0 = beam.elements(q0, False)
    st = midpoint_forces(beam, q0, q1, (t0.stretch_energy, t0.bend_energy), False)
    fs, _ = stretch_discrete_gradient(beam, q0, q1, False)
    g = beam.layout.gradient(fs, np.zeros((N - 2, 6))).reshape(-1, 2)
    mid = 0.5 * (q0 + q1)
    torque = np.sum(mid[:, 0] * g[:, 1] - mid[:, 1] * g[:, 0])
    assert abs(torque) <= 1e-12 * np.abs(g).max() * beam.length
    assert st.gradient @ (q1 - q0).ravel() == pytest.approx(beam.energy(q1) - beam.energy(q0), rel=1e-9)
    # a rigid turn of a card at its rest lengths
    flat = beam.straight()
    fs_rigid, _ = stretch_discrete_gradient(beam, flat, flat @ rot.T, False)
    assert np.abs(fs_rigid).max() <= 1e-9 * beam.card.EA * turn**2 / 8
