"""The compiled step (debspring.step_kernel) against the NumPy path it replaces and against
finite differences of its own residual."""

import numpy as np
import pytest

from debspring import Card, Constraints, DiscreteBeam, Gravity, State, System, buckle, step_kernel
from debspring.banded import to_dense
from debspring.damping import make_damped_integrator
from debspring.forces import ViscousDamping
from debspring.integrators import ImplicitEuler, make_integrator

pytestmark = pytest.mark.skipif(not step_kernel.available(), reason="numba not installed")

N = 25
DT = 1e-4
BETA = 3e-5   # s, the default scene's Kelvin-Voigt coefficients
EPS = np.finfo(float).eps
SCHEMES = [("energy-midpoint", True), ("implicit-euler", True), ("invariant-euler", True),
           ("energy-midpoint", False), ("implicit-euler", False), ("invariant-euler", False),
           ("implicit-midpoint", False), ("bdf2", False)]
SCENE_SCHEMES = SCHEMES[:3]    # those of the scene, with its dashpots


def _integrator(name, damped):
    return make_damped_integrator(name, BETA, beta_bend=BETA) if damped else make_integrator(name)


def _setup(constrained, rng):
    """A bent card in flight (gravity, viscous damping), free or with three nodes on a
    floor, two of them sliding with Coulomb friction, and a contact force from outside."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, N, natural_curvature=3.0)
    q = buckle(card, N, 0.85).positions
    v = np.array([0.5, 2.0]) + 0.05 * rng.standard_normal(q.shape)
    system = System(beam, [Gravity(), ViscousDamping(5.0)])
    cons = Constraints(N)
    if constrained:
        cons.slide([0, 1, 2], (0.0, 1.0))
        cons.slide_with_friction(np.array([1, 2]), np.array([[0.0, 1.0]] * 2),
                                 np.array([[0.3, 0.0]] * 2))
    state = State(0.0, q, v, (q - DT * v, v, DT))
    return system, state, cons


def _problems(name, damped, constrained, seed=3):
    rng = np.random.default_rng(seed)
    system, state, cons = _setup(constrained, rng)
    integ = _integrator(name, damped)
    fused = integ.problem(system, state, DT, cons)
    integ.fused = False
    numpy_path = integ.problem(system, state, DT, cons)
    extra = 1e-3 * rng.standard_normal((N, 2))
    fused.extra, numpy_path.extra = extra, extra.copy()
    x = fused.x0 + 1e-3 * rng.standard_normal(fused.x0.shape)
    return fused, numpy_path, x


@pytest.mark.parametrize("constrained", [False, True], ids=["free", "floor"])
@pytest.mark.parametrize("name,damped", SCHEMES)
def test_compiled_step_reproduces_the_numpy_path(name, damped, constrained):
    fused, numpy_path, x = _problems(name, damped, constrained)
    assert fused.compiled is not None and numpy_path.compiled is None
    r, ab = fused.linearise(x)
    r_ref, ab_ref = numpy_path.linearise(x)
    # the kernel adds every term in the NumPy path's order: measured bitwise equal on this
    # machine. The tolerance allows a few ulps for NumPy ufuncs that use fused multiply-adds
    # on other CPUs (numba does not contract a*b + c without fastmath).
    for got, ref in [(r, r_ref), (ab, ab_ref), (fused.residual(x), numpy_path.residual(x))]:
        np.testing.assert_allclose(got, ref, rtol=0, atol=8 * EPS * np.abs(ref).max())
    np.testing.assert_allclose(fused._last["f"], numpy_path._last["f"], rtol=0,
                               atol=8 * EPS * np.abs(numpy_path._last["f"]).max())


@pytest.mark.parametrize("name,damped", SCENE_SCHEMES)
def test_compiled_jacobian_is_the_derivative_of_the_compiled_residual(name, damped):
    fused, _, x = _problems(name, damped, True)
    jac = to_dense(fused.linearise(x)[1])
    rng = np.random.default_rng(8)
    h = 1e-4   # m/s, against velocities of ~2 m/s: the smallest error of h = 1e-2 ... 1e-8
    for _ in range(3):
        d = rng.standard_normal(x.shape)
        fd = (fused.residual(x + h * d) - fused.residual(x - h * d)) / (2 * h)
        # measured relative errors 1.5e-10 (implicit Euler) and 1.8e-10 (energy midpoint)
        assert np.abs(jac @ d - fd).max() <= 2e-9 * np.abs(jac @ d).max()


@pytest.mark.parametrize("name,damped", SCENE_SCHEMES)
def test_steps_with_the_compiled_kernel_match_the_numpy_path(name, damped):
    rng = np.random.default_rng(5)
    system, state, cons = _setup(True, rng)
    fused, plain = _integrator(name, damped), _integrator(name, damped)
    plain.fused = False
    a = b = state
    for _ in range(5):
        a = fused.advance(system, a, DT, cons).state
        b = plain.advance(system, b, DT, cons).state
    scale = np.abs(b.velocities).max()
    np.testing.assert_allclose(a.velocities, b.velocities, rtol=0, atol=8 * EPS * scale)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=8 * EPS)


class _Pushed(ImplicitEuler):
    """A scheme with a force of its own: the compiled step does not know it."""

    def elastic_forces(self, beam, state, st, dt):
        inner = super().elastic_forces(beam, state, st, dt)

        def at(q, v1, hessian):
            el = inner(q, v1, hessian)
            return type(el)(el.stretch_energy, el.bend_energy, el.gradient + 1e-3,
                            el.stretch_hess, el.bend_hess)
        return at


def test_a_scheme_with_forces_of_its_own_keeps_the_numpy_path():
    system, state, cons = _setup(False, np.random.default_rng(2))
    pushed = _Pushed().problem(system, state, DT, cons)
    plain = ImplicitEuler().problem(system, state, DT, cons)
    assert pushed.compiled is None and plain.compiled is not None
    # its force is there: 1e-3 N on every DOF, times gh
    diff = pushed.residual(pushed.x0) - plain.residual(plain.x0)
    np.testing.assert_allclose(diff, DT * 1e-3, rtol=1e-6)


def test_card_forces_rejects_an_unknown_mode():
    beam = DiscreteBeam.uniform(Card.poker(), 5)
    with pytest.raises(ValueError, match="mode"):
        step_kernel.CardForces(beam, beam.straight(), 7)
