"""Time integrators behind one interface, with constraints by mass modification.

Implicit schemes solve for the end-of-step velocity v1 with Newton's method. Written
for a node with modified inverse mass W = S/m (Baraff & Witkin 1998, sec. 5) and
constrained velocity z, each scheme is

    r(v1) = v1 - [S v_pred + (I - S) z] - gamma h W F(q_eval(v1), v_eval(v1), t_eval) = 0,

with q_eval = q_base + beta h v1 and v_eval = v_base + theta v1:

* implicit Euler (the paper's scheme; Hairer & Wanner 1996, IV.3):
  v_pred = v0, gamma = 1, q_eval = q1 = q0 + h v1;
* invariant Euler: implicit Euler with each edge's tension at the step's end taken along
  the mid edge (:mod:`debspring.invariant_euler`), so that stretching never makes energy;
* implicit midpoint (symplectic, conserves quadratic invariants; Hairer, Lubich & Wanner
  2006, ch. VI.3): force at q0 + h(v0 + v1)/4 and (v0 + v1)/2, then q1 = q0 + h(v0 + v1)/2;
  its energy drifts, even blows up, with the stiff nonlinear axial springs of a card;
* energy-conserving midpoint: the same with element-wise discrete-gradient forces
  (Gonzalez 1996), exact energy and linear-momentum conservation;
* BDF2 (Hairer & Wanner 1996, III.1): q1 = (4 q0 - q_-1)/3 + (2h/3) v1,
  v_pred = (4 v0 - v_-1)/3, gamma = 2/3, started (and restarted after a step change)
  with implicit Euler;
* explicit velocity Verlet (symplectic, stable only for h < 2/omega_max; Hairer, Lubich
  & Wanner 2006, I.1.4), kept to show where explicit integration fails.

The Jacobian I + gamma h W (beta h K - theta dF/dv) is assembled by the model's layout:
in band storage for the beam, so a Newton iteration costs O(N), and as a sparse matrix
for the plate (:mod:`debspring.plate`), whose nodes have 3 DOFs; the schemes are the
same for both.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from . import checks, invariant_euler, problem_kernel, step_kernel
from .beam import DiscreteBeam
from .constraints import Constraints
from .errors import ConvergenceError
from .newton import NewtonOptions
from .step_kernel import CardForces
from .step_problem import Stencil, StepProblem, StepResult
from .system import State, System

Array = NDArray[np.float64]

#: Names accepted by :func:`make_integrator`.
INTEGRATORS = ("implicit-euler", "invariant-euler", "implicit-midpoint", "energy-midpoint",
               "bdf2", "verlet")


class Integrator(ABC):
    """One time step of a :class:`~debspring.system.System` under constraints.

    Parameters
    ----------
    newton_options : NewtonOptions, optional
        Tolerance, iteration cap, line search and linear solver of implicit schemes.
    max_halvings : int
        How many times a failed step is split in two before :class:`ConvergenceError`.
    """

    name: str = ""

    def __init__(self, newton_options: NewtonOptions | None = None, max_halvings: int = 6) -> None:
        self.newton_options = newton_options or NewtonOptions()
        self.max_halvings = checks.integer_at_least("max_halvings", max_halvings, 0)

    def advance(self, system: System, state: State, dt: float,
                constraints: Constraints | None = None) -> StepResult:
        """Advance ``state`` by ``dt`` (s), halving the step where Newton fails.

        Raises
        ------
        ConvergenceError
            When even ``dt / 2**max_halvings`` does not converge; it names the time,
            the step and the residual.
        """
        dt = checks.positive("dt", dt)
        if constraints is None:
            constraints = self._free(system.beam.n_nodes, system.beam.dim)
        return self._advance(system, state, dt, constraints, 0)

    def _free(self, n_nodes: int, dim: int) -> Constraints:
        """An unconstrained set for ``n_nodes`` (cached: it is read, never written, here)."""
        cached = getattr(self, "_free_constraints", None)
        if cached is None or cached.n_nodes != n_nodes or cached.dim != dim:
            cached = Constraints(n_nodes, dim)
            self._free_constraints = cached
        return cached

    def _advance(self, system: System, state: State, dt: float, constraints: Constraints,
                 depth: int) -> StepResult:
        result, residual = self.step(system, state, dt, constraints)
        if result is not None:
            return result
        if depth >= self.max_halvings:
            raise ConvergenceError(f"{self.name} step failed after {depth} halvings",
                                   time=state.t, dt=dt, residual=residual)
        first = self._advance(system, state, 0.5 * dt, constraints, depth + 1)
        second = self._advance(system, first.state, 0.5 * dt, constraints, depth + 1)
        end = second.state
        # the step size seen from outside is dt again: a multistep history of dt/2 is stale
        state_out = State(end.t, end.positions, end.velocities, None)
        return StepResult(state_out, second.reaction,
                          first.newton_iterations + second.newton_iterations)

    @abstractmethod
    def step(self, system: System, state: State, dt: float,
             constraints: Constraints) -> tuple[StepResult | None, float]:
        """One attempt at a step of ``dt``; (None, residual) when it fails."""


@functools.cache
def _knows_its_forces(cls: type) -> bool:
    """Whether the class that defines the ``elastic_forces`` of ``cls`` (the first in its
    method resolution order) also defines its ``card_forces``."""
    def owner(name: str) -> type | None:
        return next((k for k in cls.__mro__ if name in vars(k)), None)
    return owner("elastic_forces") is owner("card_forces")


class _Implicit(Integrator):
    """Newton on the end-of-step velocity for any one-force-evaluation scheme.

    ``fused`` (default True): evaluate a beam's residual and Newton matrix in one compiled
    call (:mod:`debspring.step_kernel`) where numba is installed; False keeps the NumPy
    path, the reference the compiled one is tested against.
    """

    fused: bool = True

    @abstractmethod
    def stencil(self, state: State, dt: float) -> Stencil:
        """The scheme's coefficients for a step of ``dt`` from ``state``."""

    def step(self, system: System, state: State, dt: float,
             constraints: Constraints) -> tuple[StepResult | None, float]:
        return self.problem(system, state, dt, constraints).solve(self.newton_options)

    def problem(self, system: System, state: State, dt: float,
                constraints: Constraints) -> StepProblem:
        """The Newton problem of one step, for :meth:`step` or for a joint solve of
        several cards (:mod:`debspring.coupling`)."""
        st = self.stencil(state, dt)
        return StepProblem(system, state, dt, constraints, st, self.elastic_forces,
                           self._round_off_floor, self.newton_options.rtol,
                           self._compiled_forces(system, state, st, dt))

    def elastic_forces(self, beam, state: State, st: Stencil, dt: float):
        """A function (q_eval, v1, hessian) -> ElasticState: the internal forces the scheme
        uses for a step, with their element Jacobians in the position-Hessian slots.

        This is the extension point for element-level forces that are not node-local (the
        Kelvin-Voigt edge dashpots of :mod:`debspring.damping`): a subclass wraps the
        returned function and adds its element gradients and Jacobians, and the band is
        kept."""
        return lambda q, v1, hessian: beam.evaluate(q, hessian)

    def card_forces(self, beam, state: State, st: Stencil, dt: float) -> CardForces | None:
        """The compiled counterpart of :meth:`elastic_forces` for a
        :class:`~debspring.beam.DiscreteBeam` (:mod:`debspring.step_kernel`), or None. A
        subclass that overrides ``elastic_forces`` overrides this too, else its steps take
        the NumPy path (see :meth:`_compiled_forces`)."""
        return CardForces(beam, state.positions, step_kernel.EVALUATE)

    def _compiled_forces(self, system: System, state: State, st: Stencil,
                         dt: float) -> CardForces | None:
        """:meth:`card_forces` where it applies: ``fused`` on, numba there, a beam model,
        and ``card_forces`` defined by the same class as the ``elastic_forces`` in use
        (a scheme that adds forces of its own keeps them)."""
        if not (self.fused and step_kernel.available() and isinstance(system.beam, DiscreteBeam)):
            return None
        if not _knows_its_forces(type(self)):
            return None
        return self.card_forces(system.beam, state, st, dt)

    @staticmethod
    def _round_off_floor(system: System, gh: float) -> float:
        """The velocity residual that round-off alone leaves, m/s: 64 eps EA L / l_min, the
        error of the stiff axial force, over the lightest node's mass, times gh."""
        return gh * system.axial_round_off / system.lightest_mass


class ImplicitEuler(_Implicit):
    """Backward Euler: first order, damps high frequencies (and energy) strongly."""

    name = "implicit-euler"

    def stencil(self, state: State, dt: float) -> Stencil:
        q0, v0 = state.positions, state.velocities
        # np.zeros of the shape: the same array as np.zeros_like at a sixth of its cost
        return Stencil(v0, 1.0, q0, 1.0, np.zeros(v0.shape, v0.dtype), 1.0, state.t + dt, q0, 1.0)


class InvariantEuler(ImplicitEuler):
    """Implicit Euler with the stretching force in the edge invariant |e|^2: first order,
    L-stable, and no step makes energy through stretching, however far a card turns in it
    (:mod:`debspring.invariant_euler`)."""

    name = "invariant-euler"

    def elastic_forces(self, beam, state: State, st: Stencil, dt: float):
        at_end = invariant_euler.end_forces(beam, state.positions)
        return lambda q_eval, v1, hessian: at_end(q_eval, hessian)

    def card_forces(self, beam, state: State, st: Stencil, dt: float) -> CardForces | None:
        return CardForces(beam, state.positions, step_kernel.END_INVARIANT)


class ImplicitMidpoint(_Implicit):
    """Implicit midpoint: second order, symplectic, no numerical damping."""

    name = "implicit-midpoint"

    def stencil(self, state: State, dt: float) -> Stencil:
        q0, v0 = state.positions, state.velocities
        terms = problem_kernel.midpoint_stencil(q0, v0, dt)   # the same bits in one call
        if terms is None:
            terms = (q0 + 0.25 * dt * v0, 0.5 * v0, q0 + 0.5 * dt * v0)
        q_base, v_base, q_end_base = terms
        return Stencil(v0, 1.0, q_base, 0.25, v_base, 0.5, state.t + 0.5 * dt, q_end_base, 0.5)


class EnergyMidpoint(ImplicitMidpoint):
    """Midpoint with element-wise discrete-gradient forces: conserves energy and linear
    momentum exactly (see :mod:`debspring.discrete_gradient`), second order."""

    name = "energy-midpoint"

    def elastic_forces(self, beam, state: State, st: Stencil, dt: float):
        discrete_gradient = beam.discrete_gradient(state.positions)

        def at(q_eval: Array, v1: Array, hessian: bool):
            q1 = st.q_end_base + st.beta_end * dt * v1
            return discrete_gradient(q1, hessian)

        return at

    def card_forces(self, beam, state: State, st: Stencil, dt: float) -> CardForces | None:
        return CardForces(beam, state.positions, step_kernel.DISCRETE_GRADIENT)


class BDF2(_Implicit):
    """Second-order backward differentiation: L-stable, mild damping of high modes."""

    name = "bdf2"

    def stencil(self, state: State, dt: float) -> Stencil:
        prev = state.previous
        if prev is None or abs(prev[2] - dt) > 1e-12 * dt:
            return ImplicitEuler.stencil(self, state, dt)  # type: ignore[arg-type]
        q0, v0 = state.positions, state.velocities
        qm, vm, _ = prev
        terms = problem_kernel.bdf2_stencil(q0, v0, qm, vm)   # the same bits in one call
        if terms is None:
            terms = ((4.0 * q0 - qm) / 3.0, (4.0 * v0 - vm) / 3.0)
        q_base, v_pred = terms
        return Stencil(v_pred, 2.0 / 3.0, q_base, 2.0 / 3.0, np.zeros(v0.shape, v0.dtype),
                        1.0, state.t + dt, q_base, 2.0 / 3.0)


class Verlet(Integrator):
    """Explicit velocity Verlet (kick-drift-kick) with mass-modified kicks.

    Stable only while h < 2 / omega_max; for the stiff axial modes of a card that is
    about dl sqrt(rho / E). A blow-up is reported as :class:`ConvergenceError`, never NaN.
    """

    name = "verlet"

    def step(self, system: System, state: State, dt: float,
             constraints: Constraints) -> tuple[StepResult | None, float]:
        masses = system.masses
        w = constraints.weights(masses)
        z = constraints.constrained_velocity
        s = constraints.projector
        q0, v0 = state.positions, state.velocities

        def force(t: float, q: Array, v: Array) -> Array:
            ext = system.external(t, q, v)
            return ext.force - system.beam.evaluate(q, False).gradient.reshape(q.shape)

        f0 = force(state.t, q0, v0)
        v_half = np.einsum("nab,nb->na", s, v0 + 0.5 * dt * np.einsum("nab,nb->na", w, f0)) + z
        q1 = q0 + dt * v_half
        f1 = force(state.t + dt, q1, v_half)
        v1 = np.einsum("nab,nb->na", s, v_half + 0.5 * dt * np.einsum("nab,nb->na", w, f1)) + z
        if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(v1))) or \
                np.max(np.abs(q1 - q0)) > system.beam.length:
            raise ConvergenceError("explicit Verlet diverged (step above its stability limit)",
                                   time=state.t, dt=dt, residual=float("inf"))
        reaction = masses[:, None] * (v1 - v0) / dt - 0.5 * (f0 + f1)
        return StepResult(State(state.t + dt, q1, v1, None), reaction, 0), 0.0


_SCHEMES = {cls.name: cls for cls in (ImplicitEuler, InvariantEuler, ImplicitMidpoint, EnergyMidpoint,
                                      BDF2, Verlet)}


def make_integrator(name: str, newton_options: NewtonOptions | None = None,
                    max_halvings: int = 6) -> Integrator:
    """The integrator called ``name``, one of :data:`INTEGRATORS`."""
    checks.choice("integrator", name, INTEGRATORS)
    return _SCHEMES[name](newton_options, max_halvings)
