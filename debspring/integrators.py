"""Time integrators behind one interface, with constraints by mass modification.

Implicit schemes solve for the end-of-step velocity v1 with Newton's method. Written
for a node with modified inverse mass W = S/m (Baraff & Witkin 1998, sec. 5) and
constrained velocity z, each scheme is

    r(v1) = v1 - [S v_pred + (I - S) z] - gamma h W F(q_eval(v1), v_eval(v1), t_eval) = 0,

with q_eval = q_base + beta h v1 and v_eval = v_base + theta v1:

* implicit Euler (the paper's scheme; Hairer & Wanner 1996, IV.3):
  v_pred = v0, gamma = 1, q_eval = q1 = q0 + h v1;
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

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import checks, newton
from .constraints import Constraints
from .errors import ConvergenceError
from .newton import NewtonOptions
from .system import State, System

Array = NDArray[np.float64]
EPS = np.finfo(float).eps

#: Names accepted by :func:`make_integrator`.
INTEGRATORS = ("implicit-euler", "implicit-midpoint", "energy-midpoint", "bdf2", "verlet")


@dataclass(frozen=True)
class StepResult:
    """A completed step: the new ``state``, the constraint ``reaction`` on each node (N, d)
    in N (what the constraints push with; zero on free nodes up to the Newton tolerance),
    and the ``newton_iterations`` it took (summed over halved sub-steps)."""

    state: State
    reaction: Array
    newton_iterations: int


@dataclass(frozen=True)
class Stencil:
    """Coefficients of one implicit scheme for one step (see the module docstring):
    q_eval = q_base + beta h v1, v_eval = v_base + theta v1, force at t_eval, and
    q1 = q_end_base + beta_end h v1."""

    v_pred: Array
    gamma: float
    q_base: Array
    beta: float
    v_base: Array
    theta: float
    t_eval: float
    q_end_base: Array
    beta_end: float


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


class _Implicit(Integrator):
    """Newton on the end-of-step velocity for any one-force-evaluation scheme."""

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
        return StepProblem(system, state, dt, constraints, self.stencil(state, dt),
                           self.elastic_forces, self._round_off_floor, self.newton_options.rtol)

    def elastic_forces(self, beam, state: State, st: Stencil, dt: float):
        """A function (q_eval, v1, hessian) -> ElasticState: the internal forces the scheme
        uses for a step, with their element Jacobians in the position-Hessian slots.

        This is the extension point for element-level forces that are not node-local (the
        Kelvin-Voigt edge dashpots of :mod:`debspring.damping`): a subclass wraps the
        returned function and adds its element gradients and Jacobians, and the band is
        kept."""
        return lambda q, v1, hessian: beam.evaluate(q, hessian)

    @staticmethod
    def _round_off_floor(system: System, gh: float) -> float:
        """The velocity residual that round-off alone leaves, m/s: 64 eps EA L / l_min, the
        error of the stiff axial force, over the lightest node's mass, times gh."""
        return gh * system.axial_round_off / system.masses.min()


class StepProblem:
    """Newton's problem for the end-of-step velocity v1 of one model (module docstring).

    The Baraff-Witkin residual v1 - v_hat - gh W F with W = S M^-1 is multiplied through by
    M: the same roots and Newton steps, but the mass modification touches only the rows of
    constrained nodes, and the Jacobian M + gh S (beta h K - dF) is assembled without
    weighting every element. ``extra`` (N, d), N, is a force added to F that does not depend
    on v1 (the contact forces of a joint solve, :mod:`debspring.coupling`).
    """

    def __init__(self, system: System, state: State, dt: float, constraints: Constraints,
                 st: Stencil, elastic_forces, round_off_floor, rtol: float) -> None:
        self.system, self.state, self.dt, self.stencil = system, state, dt, st
        self.dim = st.v_pred.shape[1]
        self.constraints = constraints
        self.held = held = constraints.constrained_nodes
        self.s_held = constraints.projector[held]
        v_hat = st.v_pred.copy()
        v_hat[held] = np.einsum("nab,nb->na", self.s_held, st.v_pred[held])
        v_hat += constraints.constrained_velocity
        self.v_hat = v_hat
        # Coulomb friction C R on sliding nodes, R = m (v1 - v_pred) / gh - f their reaction:
        # S (f + C R) = (S - C) f + C m (v1 - v_pred) / gh, so the rows of those nodes take
        # S - C in place of S, and the residual the term -C m (v1 - v_pred)
        self.coulomb = constraints.coulomb_nodes
        self.c_blocks = constraints.coulomb_blocks * system.masses[self.coulomb, None, None]
        if len(self.coulomb):
            at = np.searchsorted(held, self.coulomb)
            if not np.array_equal(held[np.minimum(at, len(held) - 1)], self.coulomb):
                raise ValueError("nodes with Coulomb friction must be constrained nodes")
            self.s_held = self.s_held.copy()
            self.s_held[at] -= constraints.coulomb_blocks
        self.gh = st.gamma * dt
        self.dof_masses = system.dof_masses
        self.scale = 1.0 / self.dof_masses
        self.x0 = v_hat.ravel()
        self._elastic_at = elastic_forces(system.beam, state, st, dt)
        v_scale = float(np.max(np.abs(v_hat)))
        floor = round_off_floor(system, self.gh)
        self.tolerance = lambda kick: rtol * max(v_scale, kick) + floor
        self.step_tol = 1e3 * EPS * (v_scale + floor)
        self.extra: Array | None = None
        self._last: dict = {}

    def project(self, f: Array) -> Array:
        """S f: a force (N, d) with its constrained components removed (with (S - C) f on
        nodes that slide with Coulomb friction: see __init__)."""
        if not len(self.held):
            return f
        sf = f.copy()
        sf[self.held] = np.einsum("nab,nb->na", self.s_held, f[self.held])
        return sf

    def forces(self, x: Array, hessian: bool):
        """(r, elastic state, external force) at x = v1.ravel()."""
        st, dt = self.stencil, self.dt
        v1 = x.reshape(-1, self.dim)
        q = st.q_base + st.beta * dt * v1
        elastic = self._elastic_at(q, v1, hessian)
        ext = self.system.external(st.t_eval, q, st.v_base + st.theta * v1)
        f = ext.force - elastic.gradient.reshape(-1, self.dim)
        if self.extra is not None:
            f = f + self.extra
        r = self.system.masses[:, None] * (v1 - self.v_hat) - self.gh * self.project(f)
        if len(self.coulomb):
            c = self.coulomb
            r[c] -= np.einsum("kab,kb->ka", self.c_blocks, v1[c] - st.v_pred[c])
        self._last["x"], self._last["f"] = x, f
        return r.ravel(), elastic, ext

    def cold_tolerance(self) -> float:
        """The tolerance a solve from x0 sets itself (relative to its first residual): a
        warm start begins with a small residual, and a tolerance relative to that would
        ask for more than round-off allows."""
        return self.tolerance(float(np.abs(self.residual(self.x0) * self.scale).max()))

    def residual(self, x: Array) -> Array:
        """r(x), without the Jacobian."""
        return self.forces(x, False)[0]

    def linearise(self, x: Array) -> tuple[Array, Array]:
        """(r, J) at x, J in the model layout's form (gbsv storage for the beam)."""
        st, dt = self.stencil, self.dt
        r, elastic, ext = self.forces(x, True)
        c = self.gh * st.beta * dt
        blocks = None
        if ext.d_position is not None or ext.d_velocity is not None:
            dfx = 0.0 if ext.d_position is None else st.beta * dt * ext.d_position
            dfv = 0.0 if ext.d_velocity is None else st.theta * ext.d_velocity
            blocks = -self.gh * (dfx + dfv)
        ab = self.system.beam.layout.step_matrix(c, elastic, blocks, self.held, self.s_held,
                                                 self.dof_masses, self.coulomb, self.c_blocks)
        return r, ab

    def solve(self, options: NewtonOptions, start: Array | None = None
              ) -> tuple[StepResult | None, float]:
        """Newton on this problem alone: (the step, residual), or (None, residual) when it
        does not converge. ``start`` is a first guess other than x0 (a warm start from a
        nearby solution); the tolerance stays the cold solve's (:meth:`cold_tolerance`)."""
        tol, x = self.tolerance, self.x0
        if start is not None:
            tol, x = self.cold_tolerance(), start
        res = newton.solve(self.linearise, self.residual, x, tol, options,
                           step_tol=self.step_tol, scale=self.scale)
        if not res.converged:
            return None, res.residual
        return self.finish(res.x, res.iterations), res.residual

    def end_positions(self, v1: Array) -> Array:
        """q1 (N, d), m, of an end-of-step velocity v1 (N, d), m/s."""
        return self.stencil.q_end_base + self.stencil.beta_end * self.dt * v1

    def finish(self, x: Array, iterations: int) -> StepResult:
        """The step at the solution x. ``reaction`` is the force of the mass modification
        alone; ``extra`` is not part of it."""
        st = self.stencil
        v1 = x.reshape(-1, self.dim)
        if self._last.get("x") is not x:  # the forces at the solution, unless just computed
            self.forces(x, False)
        reaction = self.system.masses[:, None] * (v1 - st.v_pred) / self.gh - self._last["f"]
        s = self.state
        new = State(s.t + self.dt, self.end_positions(v1), v1, (s.positions, s.velocities, self.dt))
        return StepResult(new, reaction, iterations)


class ImplicitEuler(_Implicit):
    """Backward Euler: first order, damps high frequencies (and energy) strongly."""

    name = "implicit-euler"

    def stencil(self, state: State, dt: float) -> Stencil:
        q0, v0 = state.positions, state.velocities
        return Stencil(v0, 1.0, q0, 1.0, np.zeros_like(v0), 1.0, state.t + dt, q0, 1.0)


class ImplicitMidpoint(_Implicit):
    """Implicit midpoint: second order, symplectic, no numerical damping."""

    name = "implicit-midpoint"

    def stencil(self, state: State, dt: float) -> Stencil:
        q0, v0 = state.positions, state.velocities
        return Stencil(v0, 1.0, q0 + 0.25 * dt * v0, 0.25, 0.5 * v0, 0.5, state.t + 0.5 * dt,
                        q0 + 0.5 * dt * v0, 0.5)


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


class BDF2(_Implicit):
    """Second-order backward differentiation: L-stable, mild damping of high modes."""

    name = "bdf2"

    def stencil(self, state: State, dt: float) -> Stencil:
        prev = state.previous
        if prev is None or abs(prev[2] - dt) > 1e-12 * dt:
            return ImplicitEuler.stencil(self, state, dt)  # type: ignore[arg-type]
        q0, v0 = state.positions, state.velocities
        qm, vm, _ = prev
        q_base = (4.0 * q0 - qm) / 3.0
        return Stencil((4.0 * v0 - vm) / 3.0, 2.0 / 3.0, q_base, 2.0 / 3.0, np.zeros_like(v0),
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


_SCHEMES = {cls.name: cls for cls in (ImplicitEuler, ImplicitMidpoint, EnergyMidpoint, BDF2, Verlet)}


def make_integrator(name: str, newton_options: NewtonOptions | None = None,
                    max_halvings: int = 6) -> Integrator:
    """The integrator called ``name``, one of :data:`INTEGRATORS`."""
    checks.choice("integrator", name, INTEGRATORS)
    return _SCHEMES[name](newton_options, max_halvings)
