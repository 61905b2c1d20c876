"""Claims checked against closed forms: ViscousDamping's decay rate, the plain implicit
midpoint's energy blow-up (README, "Integrators"), and the convergence of the "sine"
curvature measure (README, "Energies")."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipj, ellipk

from debspring import (Card, DiscreteBeam, State, System, ViscousDamping, buckle,
                       make_integrator, mode_shapes, simulate)
from reference_fem.analytic import elastica_shape, elastica_solution

CARD = Card.poker()
L = CARD.length


# ----------------------------------------------------------------- ViscousDamping

@pytest.mark.parametrize("n_nodes", [21, 41])
def test_viscous_damping_decays_a_sliding_card_as_exp_minus_2_gamma_t(n_nodes):
    # F_i = -gamma m_i v_i on a straight card in uniform translation: no elastic force,
    # m dv/dt = -gamma m v, so v = v0 exp(-gamma t) and KE = KE0 exp(-2 gamma t) for any
    # node count. The midpoint's factor (1 - gamma h/2) / (1 + gamma h/2) a step puts
    # ln KE off by -gamma^3 h^2 t / 6: 8.5e-6 after 0.02 s at gamma 40/s, h 2e-4 s
    gamma, dt, duration = 40.0, 2e-4, 0.02
    beam = DiscreteBeam.uniform(CARD, n_nodes)
    q0 = beam.straight()
    v0 = np.tile([0.3, -0.2], (n_nodes, 1))
    tr = simulate(System(beam, (ViscousDamping(gamma),)), State(0.0, q0, v0), duration, dt,
                  make_integrator("energy-midpoint"))
    exact = tr.kinetic_energy[0] * np.exp(-2.0 * gamma * tr.times)
    assert tr.kinetic_energy[-1] < 0.25 * tr.kinetic_energy[0]
    assert np.max(np.abs(tr.kinetic_energy / exact - 1.0)) <= 5e-5


def _modal_peaks(times, amplitude, dt):
    """Times (s) and heights of the local maxima of |amplitude|, refined by a parabola
    through each peak sample and its two neighbours."""
    y = np.abs(amplitude)
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    curvature = y[i - 1] - 2.0 * y[i] + y[i + 1]
    shift = 0.5 * (y[i - 1] - y[i + 1]) / curvature
    return times[i] + shift * dt, y[i] - 0.25 * (y[i - 1] - y[i + 1]) * shift


def test_viscous_damping_decays_a_bending_mode_at_half_the_rate():
    # Mass-proportional damping keeps the modes of the free card uncoupled: each obeys
    # a'' + gamma a' + omega^2 a = 0, so a = A exp(-gamma t/2)(cos w_d t + ...) with
    # w_d = sqrt(omega^2 - gamma^2/4) (e.g. Meirovitch 1986, sec. 1.6), its peaks pi/w_d
    # apart on the envelope exp(-gamma t/2), whatever the discretisation (omega is the
    # chain's own first free frequency). The midpoint rule at h = T/200 adds (omega h)^2/4
    # = 2.5e-4 to the rate and (omega h)^2/12 = 8e-5 to the frequency: measured 2.4e-4 and
    # -8e-5; the damping lowers the frequency by 5.6e-3
    n, gamma = 41, 100.0
    beam = DiscreteBeam.uniform(CARD, n)
    f, _, shapes = mode_shapes(CARD, n, "free", 1)
    omega, phi, m = 2.0 * np.pi * f[0], shapes[0], beam.masses
    q0 = beam.straight()
    q0[:, 1] += 1e-5 * L * phi  # small: the linear regime
    dt = 1.0 / f[0] / 200
    tr = simulate(System(beam, (ViscousDamping(gamma),)), State(0.0, q0, np.zeros_like(q0)),
                  4.0 / f[0], dt, make_integrator("energy-midpoint"))
    amplitude = tr.positions[:, :, 1] @ (m * phi) / ((m * phi) @ phi)
    t_peak, a_peak = _modal_peaks(tr.times, amplitude, dt)
    assert len(t_peak) >= 6
    rate = -np.polyfit(t_peak, np.log(a_peak), 1)[0]
    assert rate == pytest.approx(0.5 * gamma, rel=1e-3)
    damped = np.pi / np.mean(np.diff(t_peak))
    assert damped == pytest.approx(np.sqrt(omega**2 - 0.25 * gamma**2), rel=3e-4)


# ----------------------------------------------------------------- plain implicit midpoint

def _energy_history(eq, name, dt, duration, blow_up):
    """Total energy over stored energy after each step of the released card, stopped once
    it passes ``blow_up``."""
    system = System(eq.beam)
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    scheme = make_integrator(name)
    times, ratios = [], []
    while state.t < duration - 0.5 * dt:
        state = scheme.advance(system, state, dt).state
        e = system.kinetic_energy(state.velocities) + eq.beam.energy(state.positions)
        times.append(state.t)
        ratios.append(e / eq.elastic_energy)
        if ratios[-1] > blow_up:
            break
    return np.array(times), np.array(ratios)


def test_plain_implicit_midpoint_energy_blows_up_where_the_discrete_gradient_keeps_it():
    # README: the plain implicit midpoint's energy "blows up with the stiff nonlinear axial
    # springs of a card". The card released from chord 0.8 L (51 nodes, free, no damping)
    # keeps its stored energy exactly; the stored energy is the elastica's closed form
    # 8 EI K (E - (1 - m) K) / L (Timoshenko & Gere 1961, sec. 2.7), measured -3.5e-4.
    eq = buckle(CARD, 51, 0.8)
    exact = elastica_solution(0.8).bending_energy(CARD)
    assert eq.elastic_energy == pytest.approx(exact, rel=1e-3)
    # at dt = 1e-4 s (T/130) the plain midpoint never loses energy, gains 1 % by 0.02 s
    # (1.5 periods) and passes 100x the stored energy at 0.046 s (0.0455 s with the NumPy
    # kernels): growth, not the bounded error of a symplectic scheme
    t, e = _energy_history(eq, "implicit-midpoint", 1e-4, 0.06, 100.0)
    assert np.min(e) >= 1.0
    assert 1e-3 <= e[np.searchsorted(t, 0.02 - 1e-9)] - 1.0 <= 0.1
    assert e[-1] > 100.0
    assert 0.03 <= t[-1] <= 0.05
    # the energy-conserving midpoint over the same time: measured 6.5e-9
    _, e_dg = _energy_history(eq, "energy-midpoint", 1e-4, t[-1], 100.0)
    assert np.max(np.abs(e_dg - 1.0)) <= 5e-8


# ----------------------------------------------------------------- the "sine" measure

def _elastica_errors(n_nodes, end_ratio, measure):
    eq = buckle(CARD, n_nodes, end_ratio, curvature_measure=measure)
    exact = elastica_solution(end_ratio)
    shape = elastica_shape(CARD, end_ratio, eq.beam.arclength)
    return (np.max(np.linalg.norm(eq.positions - shape, axis=1)) / L,
            eq.axial_force / exact.axial_force(CARD) - 1.0,
            eq.bending_energy / exact.bending_energy(CARD) - 1.0)


def test_sine_curvature_converges_to_the_elastica_at_second_order():
    # chord 0.5 L, 11-81 nodes: fitted orders, shape 2.05, end load 2.00, bending energy
    # 1.98 (at 161 nodes and at chord 0.9 L the card's axial strain P/EA ~ 1e-5 sets a
    # floor of ~1e-4 on the energy error, the elastica being inextensible)
    nodes = np.array([11, 21, 41, 81])
    errors = np.array([_elastica_errors(n, 0.5, "sine") for n in nodes])
    for k in range(3):
        order = -np.polyfit(np.log(nodes - 1), np.log(np.abs(errors[:, k])), 1)[0]
        assert 1.8 <= order <= 2.2
    # 2 sin(phi/2) softens large bends: the end load is low, -0.25 % at 41 nodes
    assert -5e-3 <= errors[2, 1] <= -1e-3


def _elastica_curvature_integral(end_ratio):
    """Integral of kappa^4 ds over the pinned elastica, 1/m^3: kappa = (4 k K / L)
    cn(2 K s / L + K | m) (from sin(theta/2) = k sn(u | m); Love 1927, ch. XIX)."""
    m = elastica_solution(end_ratio).m
    k, kk = np.sqrt(m), ellipk(m)

    def kappa4(s):
        return (4.0 * k * kk / L * ellipj(2.0 * kk * s / L + kk, m)[1]) ** 4

    return quad(kappa4, 0.0, L, limit=200)[0]


@pytest.mark.parametrize("measure, c", [("sine", -1.0 / 24.0), ("tangent", 1.0 / 12.0)])
@pytest.mark.parametrize("end_ratio", [0.5, 0.9])
def test_curvature_measure_shifts_the_energy_by_its_closed_form(measure, c, end_ratio):
    # kappa(phi) = phi (1 + c phi^2) + O(phi^5): 2 sin(phi/2) has c = -1/24, 2 tan(phi/2)
    # c = 1/12. Against the turning angle, each node's energy EI kappa^2 / (2 dl) changes
    # by EI c phi^4 / dl, and at an equilibrium (stationary in the shape, chord fixed) the
    # first-order change of the energy is that change on the unchanged shape:
    # Delta U = EI c dl^2 int kappa^4 ds with phi = kappa dl. Measured at 41 nodes:
    # 0.9991 / 0.9987 (sine, chord 0.5 / 0.9) and 0.9998 / 0.9988 (tangent) of it
    n = 41
    dl = L / (n - 1)
    angle = buckle(CARD, n, end_ratio, curvature_measure="angle").bending_energy
    other = buckle(CARD, n, end_ratio, curvature_measure=measure).bending_energy
    predicted = c * CARD.EI * dl**2 * _elastica_curvature_integral(end_ratio)
    assert other - angle == pytest.approx(predicted, rel=5e-3)
