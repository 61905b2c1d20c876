"""Newton's Armijo line search and the integrators' step halving, each shown to rescue a
solve that fails without it, and the rescued result checked against a closed form.

The card cases drive the end of a buckled card toward its pinned other end, as a thumb
does in phase I, in one large step (:func:`_pushed`): node 0 held, node N-1 moved at a
prescribed velocity (-V, 0), the rest free, no gravity.
"""

import math

import numpy as np
import pytest
import scipy.sparse as sp

from debspring import (Card, Constraints, ConvergenceError, NewtonOptions, State, System,
                       buckle, make_integrator)
from debspring import newton
from reference_fem.analytic import elastica_shape, elastica_solution

CARD = Card.poker()
L = CARD.length


# ----------------------------------------------------------------- the arctan root

def _arctan_system(x):
    # r(x) = atan(x), r'(x) = 1 / (1 + x^2); a 1x1 sparse Jacobian (newton.linear_solve).
    # Diverging full steps overflow x^2 (then the Jacobian is singular): no warnings
    with np.errstate(over="ignore"):
        return np.arctan(x), sp.csc_matrix([[1.0 / (1.0 + x[0] ** 2)]])


#: Full Newton on atan(x) = 0 converges for |x0| < X_CRIT and diverges beyond it, where
#: x_c solves 2 x = (1 + x^2) atan(x): the Newton map x -> x - (1 + x^2) atan(x) sends x_c
#: to -x_c, a 2-cycle (the textbook example of a diverging Newton iteration; Dennis &
#: Schnabel 1983, ch. 6).
X_CRIT = 1.3917452002707350


def test_arctan_critical_start_is_a_two_cycle_of_full_newton():
    assert 2.0 * X_CRIT == pytest.approx((1.0 + X_CRIT**2) * math.atan(X_CRIT), rel=1e-14)


@pytest.mark.parametrize("x0, max_iterations", [(1.39, 30), (1.3918, 30), (1.6, 30),
                                                (3.0, 30), (10.0, 60)])
def test_line_search_rescues_newton_on_arctan(x0, max_iterations):
    tol = 1e-12
    bare = newton.solve(_arctan_system, np.arctan, np.array([x0]), tol,
                        NewtonOptions(line_search=False, max_iterations=max_iterations))
    safe = newton.solve(_arctan_system, np.arctan, np.array([x0]), tol,
                        NewtonOptions(line_search=True, max_iterations=max_iterations))
    # full steps converge exactly when the start lies inside the 2-cycle (x0 = 1.3917
    # converges, 1.3918 does not), and otherwise run off to |x| > 1e100
    assert bare.converged == (abs(x0) < X_CRIT)
    if not bare.converged:
        assert abs(bare.x[0]) > 1e100
    # the watchdog and Armijo backtracking reach the root x = 0 from every start (|x| is
    # the residual there); from 10, each backtrack is followed by 10 full steps that run
    # off again, so it takes 44 iterations, more than the default 30
    assert safe.converged
    assert abs(safe.x[0]) <= tol


# ----------------------------------------------------------------- the pushed card

def _pushed(n_nodes: int, end_ratio: float, speed: float):
    """The buckled card at rest, node 0 held and node N-1 driven at (-speed, 0) m/s."""
    eq = buckle(CARD, n_nodes, end_ratio)
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    constraints = Constraints(n_nodes).fix(0).fix(n_nodes - 1, (-speed, 0.0))
    return eq, System(eq.beam), state, constraints


def test_line_search_rescues_a_large_implicit_euler_step_of_the_pushed_card():
    # 51 nodes, chord 0.6 L pushed at 0.1 m/s for dt = 0.3 s: the chord falls to 0.2625 L
    # in one step. Full Newton steps diverge (residual ~1e8 m/s after 30 iterations); the
    # line search converges in 24. No halving, so the line search alone decides. (Not
    # every such step is rescued: at dt 0.1 s or 1 s both fail, and halving saves them.)
    n, ratio, new_ratio, dt = 51, 0.6, 0.2625, 0.3
    speed = (ratio - new_ratio) * L / dt
    eq, system, state, cons = _pushed(n, ratio, speed)
    with pytest.raises(ConvergenceError):
        make_integrator("implicit-euler", NewtonOptions(line_search=False), 0).advance(
            system, state, dt, cons)
    step = make_integrator("implicit-euler", NewtonOptions(line_search=True), 0).advance(
        system, state, dt, cons)
    q1, v1 = step.state.positions, step.state.velocities
    # the constraints hold: q_N-1 = q0 + dt v1 moved by -V dt, node 0 did not move
    assert np.allclose(q1[-1], (new_ratio * L, 0.0), rtol=0, atol=1e-15)
    assert np.allclose(q1[0], eq.positions[0], rtol=0, atol=1e-15)
    # the implicit Euler equations on the free nodes, m (v1 - v0) / dt = -grad U(q1),
    # from the raw energy gradient: measured 1.8e-4 of the end load (the Newton tolerance
    # is relative to the step's first residual, which the end's 30 mm jump makes large)
    grad = eq.beam.evaluate(q1, False).gradient.reshape(-1, 2)
    balance = eq.beam.masses[1:-1, None] * v1[1:-1] / dt + grad[1:-1]
    end_load = -step.reaction[-1, 0]
    assert np.max(np.abs(balance)) <= 1e-3 * end_load
    # inertia m v / dt is ~1e-5 of the load: the step lands on the elastica of the new
    # chord (Timoshenko & Gere 1961, sec. 2.7); measured node distance 2.3e-4 L, end load
    # -5.8e-4 (51 nodes at rest: 1.3e-4 L and -5.4e-4)
    shape = elastica_shape(CARD, new_ratio, eq.beam.arclength)
    assert np.max(np.linalg.norm(q1 - shape, axis=1)) <= 1e-3 * L
    exact = elastica_solution(new_ratio)
    assert end_load == pytest.approx(exact.axial_force(CARD), rel=3e-3)


def test_step_halving_rescues_an_energy_midpoint_step_of_the_pushed_card():
    # 21 nodes, chord 0.9 L pushed at 3 m/s for dt = 0.01 s: the energy-conserving midpoint
    # fails at dt (with the line search), each half of it converges (26 iterations)
    n, ratio, speed, dt = 21, 0.9, 3.0, 0.01
    eq, system, state, cons = _pushed(n, ratio, speed)
    with pytest.raises(ConvergenceError):
        make_integrator("energy-midpoint", None, 0).advance(system, state, dt, cons)
    halved = make_integrator("energy-midpoint", None, 6).advance(system, state, dt, cons)
    # the rescued step is two half steps, each its own converged solve
    plain = make_integrator("energy-midpoint", None, 0)
    first = plain.advance(system, state, 0.5 * dt, cons)
    second = plain.advance(system, first.state, 0.5 * dt, cons)
    assert halved.state.t == pytest.approx(dt, rel=1e-15)
    assert np.array_equal(halved.state.positions, second.state.positions)
    assert np.array_equal(halved.state.velocities, second.state.velocities)
    assert halved.newton_iterations == first.newton_iterations + second.newton_iterations
    # the midpoint moves the driven end by h (v0 + v1) / 2 a step: from rest, -V h / 2
    # and then -V h (h = dt / 2)
    moves = [first.state.positions[-1] - eq.positions[-1],
             second.state.positions[-1] - first.state.positions[-1]]
    assert np.allclose(moves, [(-0.25 * speed * dt, 0.0), (-0.5 * speed * dt, 0.0)],
                       rtol=0, atol=1e-15)
    # the scheme's discrete energy balance (Gonzalez 1996): the card's energy rises by the
    # work of the driven end, R . (q1 - q0) per half step, the free nodes' reactions being
    # zero at convergence: they do 5e-9 J of the 0.022 J, so the balance holds to 2.3e-7
    energy = [system.kinetic_energy(s.velocities) + eq.beam.energy(s.positions)
              for s in (state, first.state, second.state)]
    work = first.reaction[-1] @ moves[0] + second.reaction[-1] @ moves[1]
    assert work > 0.0
    assert energy[2] - energy[0] == pytest.approx(work, rel=2e-6)
