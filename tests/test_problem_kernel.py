"""The compiled set-up and finish of a step's problem (debspring.problem_kernel) against
the NumPy path of debspring.step_problem and debspring.integrators, to the bit."""

import numpy as np
import pytest

from debspring import problem_kernel
from debspring.constraints import Constraints

pytestmark = pytest.mark.skipif(not problem_kernel.available(), reason="numba absent")


def _same(a, b):
    """Equal to the bit, the sign of zeros included."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    assert a.tobytes() == b.tobytes()


def _reference(cons, v_pred, masses):
    """StepProblem._held_terms without a problem."""
    from debspring.step_problem import StepProblem
    p = StepProblem.__new__(StepProblem)
    v_hat, v_scale = p._held_terms(cons, v_pred, masses)
    return p.held, p.s_held, v_hat, p.c_blocks, v_scale


def _constraints(rng, n):
    """Fixed, sliding and Coulomb-sliding nodes, with signed zeros in a fixed velocity."""
    cons = Constraints(n)
    cons.fix([0, 3], (0.1, -0.0))
    normal = rng.normal(size=2)
    normal /= np.linalg.norm(normal)
    cons.slide([5, 7, n - 1], normal, -0.02)
    cons.slide_with_friction([7, n - 1], np.tile(normal, (2, 1)), rng.normal(size=(2, 2)) * 0.3)
    return cons


@pytest.mark.parametrize("seed", range(5))
def test_setup_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    n = 25
    cons = _constraints(rng, n)
    v_pred = rng.normal(size=(n, 2))
    v_pred[3] = -0.0                       # signed zeros on a fixed node
    masses = rng.uniform(1e-5, 2e-5, n)
    got = problem_kernel.setup(cons, v_pred, masses)
    want = _reference(cons, v_pred, masses)
    for g, w in zip(got[:4], want[:4]):
        _same(g, w)
    assert got[4] == want[4] and got[5]


def test_setup_free_and_unheld_coulomb():
    cons = Constraints(6)
    got = problem_kernel.setup(cons, np.ones((6, 2)), np.ones(6))
    assert got[0].shape == (0,) and got[4] == 1.0
    cons.coulomb_nodes = np.array([2])
    cons.coulomb_blocks = np.zeros((1, 2, 2))
    with pytest.raises(ValueError):
        problem_kernel.setup(cons, np.ones((6, 2)), np.ones(6))


def test_finish_and_stencils_match_numpy():
    rng = np.random.default_rng(7)
    q0, v0, qm, vm, f = (rng.normal(size=(25, 2)) for _ in range(5))
    masses, gh, dt = rng.uniform(1, 2, 25), 3e-5, 2e-5
    reaction, q1 = problem_kernel.finish(masses, v0, vm, gh, f, q0, 0.5 * dt)
    _same(reaction, masses[:, None] * (v0 - vm) / gh - f)
    _same(q1, q0 + 0.5 * dt * v0)
    q_base, v_base, q_end = problem_kernel.midpoint_stencil(q0, v0, dt)
    _same(q_base, q0 + 0.25 * dt * v0)
    _same(v_base, 0.5 * v0)
    _same(q_end, q0 + 0.5 * dt * v0)
    q_base, v_pred = problem_kernel.bdf2_stencil(q0, v0, qm, vm)
    _same(q_base, (4.0 * q0 - qm) / 3.0)
    _same(v_pred, (4.0 * v0 - vm) / 3.0)
    assert problem_kernel.bdf2_stencil(q0, v0, qm[:, :1], vm) is None


def test_bend_energies_match_kernels():
    from debspring import kernels, step_kernel
    from debspring.beam import DiscreteBeam
    from debspring.card import Card
    beam = DiscreteBeam.uniform(Card.poker(), 25, natural_curvature=3.0)
    q = beam.straight() + np.random.default_rng(3).normal(scale=1e-3, size=(25, 2))
    constants = step_kernel._constants(beam)
    want = kernels.bend(q[1:] - q[:-1], constants[1], constants[3], constants[4],
                        beam.curvature_measure, False)[0]
    _same(problem_kernel.bend_energies(q, constants), want)


def test_force_terms_kept_per_system_and_taken_again_in_time():
    from debspring import force_terms
    from debspring.beam import DiscreteBeam
    from debspring.card import Card
    from debspring.forces import Gravity, PointForce
    from debspring.system import System
    beam = DiscreteBeam.uniform(Card.poker(), 5)
    still = System(beam, [Gravity()])
    assert force_terms.external_terms(still, 0.0)[2] is force_terms.external_terms(still, 1.0)[2]
    timed = System(beam, [Gravity(), PointForce(2, lambda t: (t, 2.0 * t))])
    one = force_terms.external_terms(timed, 1.0)
    two = force_terms.external_terms(timed, 2.0)
    assert one[2][1, 2, :, 0].tolist() == [1.0, 2.0]      # not overwritten by t = 2
    assert two[2][1, 2, :, 0].tolist() == [2.0, 4.0]
    assert force_terms.external_terms(timed, 2.0) is two
    timed.forces.append(object())                          # a force it does not know
    assert force_terms.external_terms(timed, 2.0) is None
