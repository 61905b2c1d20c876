"""The compiled Newton solve (debspring.newton_kernel) against the Python iterations of
debspring.newton.solve that it replaces: the same iterates, iteration counts and net
forces, on the cards and forces of the scene, and the Python path where it does not
apply."""

import numpy as np
import pytest

from debspring import Card, Constraints, DiscreteBeam, Gravity, State, System, buckle, newton_kernel
from debspring.damping import make_damped_integrator
from debspring.forces import PointForce, ViscousDamping
from debspring.friction import CoulombFriction, SlipFriction
from debspring.hand import PDHand
from debspring.integrators import make_integrator
from debspring.newton import NewtonOptions
from debspring.spring import QuadraticDrag
from debspring.spring.world import pulse

pytestmark = pytest.mark.skipif(not newton_kernel.available(), reason="numba not installed")

N = 25
BETA = 3e-5   # s, the default scene's Kelvin-Voigt coefficients
OPTIONS = NewtonOptions()


def _problem(name, forces, dt, constrained=False, seed=5):
    """A bent card thrown at 2 m/s and spinning, its step from the straight-ish bow, with
    the default scene's dashpots; three nodes on a floor where ``constrained``."""
    rng = np.random.default_rng(seed)
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, N)
    q = buckle(card, N, 0.85).positions
    spin = 40.0 * np.stack([-q[:, 1], q[:, 0]], axis=1)     # rad/s about the origin
    v = np.array([0.5, 2.0]) + spin + 0.05 * rng.standard_normal(q.shape)
    cons = Constraints(N)
    if constrained:
        cons.slide([0, 1, 2], (0.0, 1.0))
    integ = make_damped_integrator(name, BETA, beta_bend=BETA)
    # 4 ms: the hand's push mid-ramp and the pulse near its peak (both 0 at t = 0)
    state = State(0.004, q, v, (q - dt * v, v, dt))
    return integ.problem(System(beam, forces(beam)), state, dt, cons)


def _air(beam):
    return [Gravity(), QuadraticDrag(np.full(beam.n_nodes, 2e-4))]


def _damped(beam):
    return [Gravity(), QuadraticDrag(np.full(beam.n_nodes, 2e-4)), ViscousDamping(5.0)]


def _held(beam):
    """Phase I's forces: the PD hand on the bottom node, mid-ramp, and the sin^2 pulse."""
    hand = PDHand(0, (0.0, 0.08), (0.0, 1.0), 0.075, 0.05, kp=5.0, kd=0.2, ramp_time=0.03)
    return _damped(beam) + [hand, PointForce(12, pulse(np.array([1e-3, 0.0]), 0.01))]


def _sliding(beam):
    """Friction of a landing: regularised Coulomb on three nodes (the midpoint's form,
    from the start velocities) and an exact-Coulomb slip load on two."""
    n = beam.n_nodes
    rng = np.random.default_rng(4)
    normal = np.tile([0.0, 1.0], (n, 1))
    coefficient = np.zeros(n)
    coefficient[:3] = 0.4
    slip = np.zeros((n, 2))
    slip[3:5, 0] = -2e-3
    return _air(beam) + [CoulombFriction(normal, coefficient, 0.01 * rng.standard_normal((n, 2)),
                                         start=rng.standard_normal((n, 2))),
                         SlipFriction(slip)]


def _solve_both(make, start=None):
    """The compiled solve of the problem ``make()`` builds, and the Python iterations on
    the same problem built with the compiled solve off (its external forces then the
    Python objects' own)."""
    newton_kernel.ENABLED = True
    whole = newton_kernel.solve(make(), OPTIONS, start)
    newton_kernel.ENABLED = False
    try:
        reference = make()
        step, residual = reference.solve(OPTIONS, start)
    finally:
        newton_kernel.ENABLED = True
    return whole, step, residual, reference


FORCES = [_air, _damped, _held, _sliding]
FORCE_IDS = ["air", "damped", "hand", "friction"]


@pytest.mark.parametrize("forces", FORCES, ids=FORCE_IDS)
@pytest.mark.parametrize("name", ["energy-midpoint", "invariant-euler", "implicit-euler"])
@pytest.mark.parametrize("dt", [1e-4, 1e-3, 8e-3])
def test_compiled_solve_takes_the_python_iterations(name, forces, dt):
    whole, step, residual, problem = _solve_both(lambda: _problem(name, forces, dt))
    assert whole is not None
    x, iterations, norm, converged, f = whole
    # every operation in the Python loop's order, the same LAPACK routine: bit for bit,
    # where the solve converges and where it fails (8e-3 s is eight times the scene's
    # flight step: the watchdog and the backtracking search run; the invariant Euler
    # step at 1e-3 and 8e-3 s fails after 30 iterations, its residual the same)
    assert norm == residual
    assert converged == (step is not None)
    if step is not None:
        assert iterations == step.newton_iterations
        np.testing.assert_array_equal(x.reshape(-1, 2), step.state.velocities)
        reaction = problem.system.masses[:, None] * (x.reshape(-1, 2) - problem.stencil.v_pred) \
            / problem.gh - f
        np.testing.assert_array_equal(reaction, step.reaction)


def test_the_cases_above_converge_and_fail():
    """The comparison above meets both outcomes (a change of the card must keep them)."""
    outcomes = {(name, dt): newton_kernel.solve(_problem(name, _air, dt), OPTIONS)[3]
                for name in ("energy-midpoint", "invariant-euler") for dt in (1e-4, 1e-3)}
    assert outcomes == {("energy-midpoint", 1e-4): True, ("energy-midpoint", 1e-3): True,
                        ("invariant-euler", 1e-4): True, ("invariant-euler", 1e-3): False}


def test_a_held_card_and_a_warm_start_take_the_python_iterations():
    make = lambda: _problem("invariant-euler", _damped, 1e-3, constrained=True)  # noqa: E731
    cold, step, _, _ = _solve_both(make)
    np.testing.assert_array_equal(cold[0].reshape(-1, 2), step.state.velocities)
    # a warm start near the solution keeps the cold solve's tolerance
    start = cold[0] + 1e-6
    warm, step, _, _ = _solve_both(make, start)
    assert warm[1] == step.newton_iterations
    np.testing.assert_array_equal(warm[0].reshape(-1, 2), step.state.velocities)
    # the compiled call takes that tolerance from x0's residual itself, without the
    # problem's Python residual (and its own load of the compiled residual)
    problem = make()
    problem.cold_tolerance = lambda: pytest.fail("cold_tolerance called")
    again = newton_kernel.solve(problem, OPTIONS, start)
    assert again[1] == warm[1]
    np.testing.assert_array_equal(again[0], warm[0])


def test_the_solve_a_scheme_takes_is_the_compiled_one():
    problem = _problem("energy-midpoint", _air, 1e-3)
    newton_kernel.ENABLED = True
    step, _ = problem.solve(OPTIONS)
    whole = newton_kernel.solve(problem, OPTIONS)
    np.testing.assert_array_equal(step.state.velocities, whole[0].reshape(-1, 2))


class _Spring:
    """A force the compiled residual does not know: a linear spring of node 3 to the
    origin, 1 N/m."""

    def evaluate(self, t, positions, velocities, masses):
        from debspring.forces import NodeForce
        f = np.zeros_like(positions)
        f[3] = -positions[3]
        return NodeForce(f)


@pytest.mark.parametrize("case", ["unknown force", "contact force", "dense solver", "numpy step"])
def test_it_leaves_what_it_does_not_know_to_python(case):
    forces = (lambda beam: [Gravity(), _Spring()]) if case == "unknown force" else _air
    problem = _problem("energy-midpoint", forces, 1e-3)
    options = OPTIONS
    if case == "contact force":
        problem.extra = np.zeros((N, 2))
    if case == "dense solver":
        options = NewtonOptions(linear_solver="dense")
    if case == "numpy step":
        integ = make_integrator("energy-midpoint")
        integ.fused = False
        problem = integ.problem(problem.system, problem.state, problem.dt, problem.constraints)
    assert newton_kernel.solve(problem, options) is None
    step, _ = problem.solve(options)      # and the Python iterations solve it
    assert step is not None


@pytest.mark.parametrize("forces", FORCES, ids=FORCE_IDS)
def test_the_residual_with_compiled_forces_is_the_python_one(forces):
    """The residual a joint solve evaluates (with contact forces in ``extra``): its
    external forces in the compiled call against the forces' own evaluate."""
    rng = np.random.default_rng(2)
    extra = 1e-3 * rng.standard_normal((N, 2))
    made = []
    for enabled in (True, False):
        newton_kernel.ENABLED = enabled
        try:
            p = _problem("invariant-euler", forces, 1e-3, constrained=True)
        finally:
            newton_kernel.ENABLED = True
        p.extra = extra.copy()
        made.append(p)
    x = made[0].x0 + 1e-2 * rng.standard_normal(made[0].x0.shape)
    (r, ab), (r_ref, ab_ref) = made[0].linearise(x), made[1].linearise(x)
    np.testing.assert_array_equal(r, r_ref)
    np.testing.assert_array_equal(ab, ab_ref)
    np.testing.assert_array_equal(made[0]._last["f"], made[1]._last["f"])
    np.testing.assert_array_equal(made[0].residual(x), made[1].residual(x))
