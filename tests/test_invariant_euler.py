"""Invariant Euler (debspring.invariant_euler): implicit Euler whose stretching force is the
end tension along the mid edge, so that no step makes energy through stretching."""

import numpy as np
import pytest

from debspring import Card, Constraints, DiscreteBeam, State, System, buckle, make_integrator
from debspring.energies import stretch
from debspring.invariant_euler import stretch_at_end, stretch_loss

CARD = Card.poker()
EA = CARD.EA


def _edge(length, angle):
    return np.array([[length * np.cos(angle), length * np.sin(angle)]])


@pytest.mark.parametrize("strain", [-1e-3, 1e-3])
def test_a_stressed_edge_turning_rigidly(strain):
    """An edge held at a strain and turned rigidly by phi: its energy does not change.
    Implicit Euler's stretching term grad U(e1) . (e1 - e0) is then T L (1 - cos phi) in
    closed form, negative for a compressed edge (the step makes energy); the invariant
    form's is U'(s1) (s1 - s0) = 0."""
    l0, phi = 3.6e-3, 0.2
    length = l0 * (1.0 + strain)
    e0, e1 = _edge(length, 0.0), _edge(length, phi)
    rest = np.array([l0])
    tension = EA * strain
    _, g_ie, _ = stretch(e1, rest, EA, False)
    ie_term = float(g_ie[0, 2:] @ (e1 - e0)[0])
    assert ie_term == pytest.approx(tension * length * (1.0 - np.cos(phi)), rel=1e-12)
    _, g_inv, _ = stretch_at_end(e0, e1, rest, EA, False)
    assert abs(float(g_inv[0, 2:] @ (e1 - e0)[0])) <= 1e-15 * abs(ie_term)


def test_the_stretching_loss_is_that_of_a_convex_function_of_the_invariant():
    """For random edges and steps, large turns and strains of either sign: the scheme's
    force times the step is U'(s1) (s1 - s0) with U' = T / (2 |e|) (the derivative of
    energies.stretch in s = |e|^2, independent of the scheme's code), and the loss is
    never negative, where implicit Euler's is for some of the same steps."""
    rng = np.random.default_rng(4)
    n = 2000
    rest = rng.uniform(2e-3, 5e-3, n)
    e0 = rest[:, None] * (1.0 + rng.uniform(-0.01, 0.01, (n, 1))) * _unit(rng, n)
    e1 = rest[:, None] * (1.0 + rng.uniform(-0.01, 0.01, (n, 1))) * _unit(rng, n)
    u0, _, _ = stretch(e0, rest, EA, False)
    u1, g_ie, _ = stretch(e1, rest, EA, False)
    len1 = np.linalg.norm(e1, axis=1)
    du_ds = EA * (len1 / rest - 1.0) / (2.0 * len1)
    s0, s1 = (e0**2).sum(1), (e1**2).sum(1)
    _, g, _ = stretch_at_end(e0, e1, rest, EA, False)
    work = np.einsum("ea,ea->e", g[:, 2:], e1 - e0)
    np.testing.assert_allclose(work, du_ds * (s1 - s0), rtol=1e-10, atol=1e-12 * np.abs(work).max())
    loss = work - (u1 - u0)
    assert loss.min() >= -1e-12 * np.abs(u1).max()
    ie_loss = np.einsum("ea,ea->e", g_ie[:, 2:], e1 - e0) - (u1 - u0)
    assert ie_loss.min() < -1e-3 * np.abs(u1).max()


def _unit(rng, n):
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def test_a_step_loses_what_its_energy_identity_says():
    """One step of a free bent card, turning and vibrating: the energy lost is
    1/2 m |v1 - v0|^2 plus the books' curvature term with the invariant stretching
    (debspring.spring.budget.Books.curvature_term), to the Newton tolerance; and the
    curvature term is implicit Euler's but for the stretching (stretch_loss)."""
    from debspring.spring.budget import Books

    beam = DiscreteBeam.uniform(CARD, 25)
    q0 = buckle(CARD, 25, 0.95).positions
    rng = np.random.default_rng(1)
    centre = q0.mean(axis=0)
    v0 = 30.0 * np.stack([-(q0 - centre)[:, 1], (q0 - centre)[:, 0]], 1) \
        + 0.01 * rng.standard_normal(q0.shape)

    class World:
        class scene:
            model = None
    World.beam = beam
    books = Books(World)
    m = beam.masses
    integ = make_integrator("invariant-euler")
    step, _ = integ.problem(System(beam), State(0.0, q0, v0), 1e-3, Constraints(25)).solve(
        integ.newton_options)             # one step, not halved
    s1 = step.state
    q1, v1 = s1.positions, s1.velocities

    def energy(q, v):
        return 0.5 * float(np.einsum("n,na,na->", m, v, v)) + beam.energy(q)

    dv = v1 - v0
    term = books.curvature_term(q0, q1, invariant=True)
    lost = energy(q0, v0) - energy(q1, v1)
    assert lost == pytest.approx(0.5 * float(np.einsum("n,na,na->", m, dv, dv)) + term,
                                 rel=1e-9)
    ie_term = books.curvature_term(q0, q1)
    terms0, terms1 = beam.elements(q0, False), beam.elements(q1, False)
    ie_stretch = float(beam.layout.gradient(terms1.stretch_grad, 0 * terms1.bend_grad)
                       @ (q1 - q0).ravel()) - float(terms1.stretch_energy.sum()
                                                    - terms0.stretch_energy.sum())
    assert term == pytest.approx(ie_term - ie_stretch + stretch_loss(beam, q0, q1), rel=1e-9)
    assert stretch_loss(beam, q0, q1) >= 0.0


def test_it_damps_the_bow_as_implicit_euler_does():
    """Released from a bow at dt = T/50 it damps the first mode at implicit Euler's rate,
    (1 + (omega dt)^2)^(-50) a period (the bending it leaves as implicit Euler's, the
    stretching L-stable like it): energy ratio per period within 0.02 of implicit Euler's."""
    from debspring import frequencies, release
    bow = buckle(CARD, 51, 0.9)
    period = 1.0 / frequencies(CARD, 51, "free", 1)[0]
    ratio = {}
    for name in ("implicit-euler", "invariant-euler"):
        tr = release(bow, 4 * period, period / 50, name, save_every=50)
        assert np.all(np.diff(tr.total_energy) < 0)
        ratio[name] = (tr.total_energy[-1] / tr.total_energy[1]) ** (1 / 3)
    assert ratio["invariant-euler"] == pytest.approx(ratio["implicit-euler"], abs=0.02)
    assert ratio["invariant-euler"] == pytest.approx((1 + (2 * np.pi / 50) ** 2) ** -50, abs=0.1)


def test_it_converges_at_first_order_like_implicit_euler():
    """Half a period of the released bow: the end positions against the energy midpoint at
    T/6400 (second order: its own error is below 1e-7 m here) converge at first order.
    Measured from T/100 to T/200 to T/400: orders 0.82 and 0.83 (pre-asymptotic, as
    implicit Euler's 0.82 and 0.84), errors 0.92 of implicit Euler's."""
    from debspring import frequencies, release
    bow = buckle(CARD, 25, 0.9)
    period = 1.0 / frequencies(CARD, 25, "free", 1)[0]
    end = 0.5 * period
    ref = release(bow, end, period / 6400, "energy-midpoint").positions[-1]
    err = {name: np.array([np.abs(release(bow, end, period / n, name).positions[-1] - ref).max()
                           for n in (100, 200, 400)])
           for name in ("implicit-euler", "invariant-euler")}
    order = np.log2(err["invariant-euler"][:-1] / err["invariant-euler"][1:])
    assert np.all((order > 0.75) & (order < 1.1))
    np.testing.assert_allclose(err["invariant-euler"], err["implicit-euler"], rtol=0.15)
