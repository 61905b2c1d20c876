"""The barrier contact (IPC through ipctk) against closed forms and finite differences:
a card at rest on the floor carries its weight, Coulomb's law on a tilted floor (stick
below tan theta = mu, slide with g (sin theta - mu cos theta) above), a card dropped onto
a resting card stops on it without coming within the contact thickness, and the
assembled Jacobian is the residual's derivative."""

import numpy as np
import pytest

pytest.importorskip("ipctk")

from debspring.barrier_contact import BarrierSettings, BarrierStats, BarrierStep, barrier_stiffness  # noqa: E402
from debspring.beam import DiscreteBeam  # noqa: E402
from debspring.card import Card  # noqa: E402
from debspring.forces import Gravity  # noqa: E402
from debspring.integrators import ImplicitEuler  # noqa: E402
from debspring.system import State, System  # noqa: E402

G = 9.81
THICKNESS = 3e-4
N = 13


def _beam() -> DiscreteBeam:
    card = Card(length=0.0889, width=0.0635, thickness=THICKNESS, youngs_modulus=4e9,
                poisson_ratio=0.3, density=1063.0)
    return DiscreteBeam.uniform(card, N)


def _floor() -> np.ndarray:
    return np.array([[-1.0, -THICKNESS], [1.0, -THICKNESS]])   # a node rests at y = 0


def _flat(beam, y: float, x0: float = 0.0) -> np.ndarray:
    return np.stack([x0 + beam.arclength, np.full(beam.n_nodes, y)], axis=1)


def _stepper(beam, gravity, n_cards=1, **kw) -> BarrierStep:
    system = System(beam, [Gravity(tuple(gravity))])
    return BarrierStep(ImplicitEuler(), [system] * n_cards, [_floor()], THICKNESS,
                       BarrierSettings(**kw), gravity=gravity)


def _run(step, states, dt, n, stats=None):
    for _ in range(n):
        states = step.step(states, dt, stats)
    return states


def test_stiffness_gives_the_asked_force_at_half_dhat():
    """The IPC barrier on squared distances offset by the thickness (ipctk's with dmin):
    b(s) = -(s - s_hat)^2 ln(s / s_hat), s = d^2 - dmin^2, s_hat = (dmin + dhat)^2 -
    dmin^2 (Li et al. 2020, eq. 6 with the toolkit's minimum distance); its push at
    d = dmin + dhat / 2 is kappa |b'(s)| 2 d, which the calibration must set to the force
    asked for."""
    dhat, force = 1e-5, 1e-2
    kappa = barrier_stiffness(dhat, THICKNESS, force)
    d = THICKNESS + 0.5 * dhat
    s = d * d - THICKNESS ** 2
    s_hat = (THICKNESS + dhat) ** 2 - THICKNESS ** 2
    db = -2.0 * (s - s_hat) * np.log(s / s_hat) - (s - s_hat) ** 2 / s
    assert kappa * abs(db) * 2.0 * d == pytest.approx(force, rel=1e-9)


@pytest.mark.parametrize("field, value", [("dhat", 0.0), ("dhat", -1e-5), ("weight", 0.0),
                                          ("friction", -0.1), ("eps_v", 0.0),
                                          ("max_iterations", 0), ("stiffness", -1.0)])
def test_bad_settings_name_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        BarrierSettings(**{field: value})


def test_card_at_rest_on_the_floor_carries_its_weight():
    beam = _beam()
    step = _stepper(beam, (0.0, -G))
    states = [State(0.0, _flat(beam, 5e-6), np.zeros((N, 2)))]
    stats = BarrierStats()
    states = _run(step, states, 1e-3, 200, stats)
    q, v = states[0].positions, states[0].velocities
    assert np.abs(v).max() < 1e-10                        # at rest (measured 9e-13 m/s)
    gap = q[:, 1]                                          # above the floor's contact height
    assert 0.0 < gap.min() and gap.max() < 1e-5            # within dhat, never below
    # the floor's push on every node balances its weight: the residual without gravity
    # is the barrier alone, so the summed barrier force is M g (measured to 3e-15 rel.)
    force = step.contact_forces([states[0].positions])
    assert force[:, 1].sum() == pytest.approx(beam.masses.sum() * G, rel=1e-12)
    assert abs(force[:, 0].sum()) < 1e-15


@pytest.mark.parametrize("theta, mu", [(10.0, 0.3), (25.0, 0.3)])
def test_coulomb_on_a_tilted_floor(theta, mu):
    """Gravity tilted by theta: tan 10 deg = 0.18 < 0.3 sticks (the smoothed law creeps
    below eps_v), tan 25 deg = 0.47 > 0.3 slides with g (sin - mu cos) (IPC's lagged
    friction is exact in the slip regime, |v| >> eps_v)."""
    beam = _beam()
    t = np.radians(theta)
    gravity = (G * np.sin(t), -G * np.cos(t))
    step = _stepper(beam, gravity, friction=mu)
    # settle first with friction holding, then measure the centre's acceleration
    states = [State(0.0, _flat(beam, 5e-6), np.zeros((N, 2)))]
    dt = 1e-3
    states = _run(step, states, dt, 20)
    m = beam.masses / beam.masses.sum()
    v_a = float(m @ states[0].velocities[:, 0])
    states = _run(step, states, dt, 50)
    v_b = float(m @ states[0].velocities[:, 0])
    a = (v_b - v_a) / (50 * dt)
    expected = G * (np.sin(t) - mu * np.cos(t))
    if expected < 0:
        # the smoothed stick creeps below eps_v = 1e-3 m/s (measured 3.6e-4 m/s)
        assert 0.0 <= v_b < 1e-3
    else:
        assert a == pytest.approx(expected, rel=2e-5)      # measured 2.5e-6


def test_card_dropped_onto_a_resting_card_stops_on_it():
    beam = _beam()
    step = _stepper(beam, (0.0, -G), n_cards=2)
    lower = State(0.0, _flat(beam, 5e-6), np.zeros((N, 2)))
    upper = State(0.0, _flat(beam, THICKNESS + 2e-3, 0.01), np.tile([0.2, -1.0], (N, 1)))
    stats = BarrierStats()
    states = _run(step, [lower, upper], 1e-3, 150, stats)
    assert stats.min_gap > 0.0                   # never within the thickness (2.2e-7 m)
    for s in states:
        assert np.abs(s.velocities).max() < 1e-6          # both at rest (8e-8 m/s)
    gap = states[1].positions[:, 1].min() - states[0].positions[:, 1].max() - THICKNESS
    assert 0.0 < gap < 1e-5                                # lying on it, within dhat (2.5e-6)
    assert states[0].positions[:, 1].min() > 0.0           # the lower card on the floor


def test_jacobian_is_the_residuals_derivative():
    """Central differences of the residual along random directions (the barrier and the
    friction terms with their PSD-projected Hessians, which are exact where the
    projection clips nothing: a flat card pressed onto a flat one)."""
    beam = _beam()
    step = _stepper(beam, (0.0, -G), n_cards=2)
    states = [State(0.0, _flat(beam, 4e-6), np.zeros((N, 2))),
              State(0.0, _flat(beam, THICKNESS + 9e-6, 0.01), np.tile([0.03, -0.002], (N, 1)))]
    setup = step.setup(states, 1e-3)
    x = np.zeros(4 * N)
    r, jac, collisions = step.evaluate(setup, x)
    assert len(collisions) > 0 and len(setup.tangential) > 0
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(3):
        d = rng.standard_normal(4 * N) * 1e-4
        eps = 1e-3
        fd = (step.evaluate(setup, x + eps * d, jacobian=False)[0]
              - step.evaluate(setup, x - eps * d, jacobian=False)[0]) / (2 * eps)
        worst = max(worst, np.abs(fd - jac @ d).max() / np.abs(fd).max())
    assert worst <= 2e-6                                   # measured 1.7e-7


def test_contact_methods_benchmark_steps_the_same_pile_both_ways(tmp_path):
    """benchmarks.contact_methods on the default 4-card scene at 0.75 s (three cards on
    the floor, sliding): both methods step the same cards from the same states, and five
    flight steps later the cards' centres agree to 1.4e-4 m and their kinetic energy to
    1.3 % (the paper's plastic impacts and the barrier are different contact models:
    measured, not equal; 9.2e-5 m and 0.25 % on the pile the frozen stack behind the last
    card made, before the reserve card; 8e-6 m and 0.07 % with the landing steps under
    plain implicit Euler); the barrier keeps every contact within its 10 um band. (At 0.70 s, with the
    landing steps under plain implicit Euler, the barrier's Newton did not converge in 60
    iterations on this scene: a limit of the peer, in docs/deck/README.md.)"""
    from benchmarks import contact_methods as cm
    path = cm.make_snapshot(4, 0.75, tmp_path)
    data = cm.compare(path, 5)
    mm, ipc = data["methods"]
    assert mm["cards"] == ipc["cards"] == [0, 2, 3]
    assert mm["steps"] == ipc["steps"] == 5
    assert mm["linearisations"] > 0 and ipc["linearisations"] > 0
    assert data["largest_centre_difference_m"] < 3e-4
    assert ipc["kinetic_energy_J"] == pytest.approx(mm["kinetic_energy_J"], rel=0.03)
    assert 0.0 <= ipc["deepest_contact_m"] <= cm.BAND
