"""The Newton problem of one implicit step: residual, Jacobian and solution.

The schemes of :mod:`debspring.integrators` differ only in their :class:`Stencil`; each
solves for the end-of-step velocity v1 the Baraff-Witkin residual, multiplied through by
M (Baraff & Witkin 1998, sec. 5),

    r(v1) = M (v1 - v_hat) - gamma h S F(q_eval(v1), v_eval(v1), t_eval),

with Newton's method (:mod:`debspring.newton`). For a beam the residual and the band
Jacobian are one compiled call (:mod:`debspring.step_kernel`); the NumPy path here is the
reference and serves the plate model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import newton, newton_kernel, problem_kernel
from .constraints import Constraints
from .newton import NewtonOptions
from .step_kernel import CardForces
from .system import State, System

Array = NDArray[np.float64]
EPS = np.finfo(float).eps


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
    """Coefficients of one implicit scheme for one step (see :mod:`debspring.integrators`):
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


class StepProblem:
    """Newton's problem for the end-of-step velocity v1 of one model (the residual of the
    module docstring, the schemes of :mod:`debspring.integrators`).

    The Baraff-Witkin residual v1 - v_hat - gh W F with W = S M^-1 is multiplied through by
    M: the same roots and Newton steps, but the mass modification touches only the rows of
    constrained nodes, and the Jacobian M + gh S (beta h K - dF) is assembled without
    weighting every element. ``extra`` (N, d), N, is a force added to F that does not depend
    on v1 (the contact forces of a joint solve, :mod:`debspring.coupling`).
    """

    def __init__(self, system: System, state: State, dt: float, constraints: Constraints,
                 st: Stencil, elastic_forces, round_off_floor, rtol: float,
                 compiled: CardForces | None = None) -> None:
        self.system, self.state, self.dt, self.stencil = system, state, dt, st
        self.dim = st.v_pred.shape[1]
        self.constraints = constraints
        # the held nodes, S on them, v_hat, the Coulomb nodes' C m and max |v_hat|, m/s
        if compiled is not None and self.dim == 2 and problem_kernel.available():
            (self.held, self.s_held, v_hat, self.c_blocks, v_scale,
             _) = problem_kernel.setup(constraints, st.v_pred, system.masses)
            self.coulomb = constraints.coulomb_nodes
        else:
            v_hat, v_scale = self._held_terms(constraints, st.v_pred, system.masses)
        self.v_hat = v_hat
        self.gh = st.gamma * dt
        self.dof_masses = system.dof_masses
        self.scale = system.inverse_dof_masses
        self.x0 = v_hat.ravel()
        self._elastic_forces = elastic_forces
        # the NumPy path's forces; with the compiled path built by forces() if ever asked
        self._elastic_at = None if compiled is not None else \
            elastic_forces(system.beam, state, st, dt)
        floor = round_off_floor(system, self.gh)
        self.tolerance = lambda kick: rtol * max(v_scale, kick) + floor
        self.tolerance_terms = (float(rtol), v_scale, float(floor))
        self.step_tol = 1e3 * EPS * (v_scale + floor)
        self.extra: Array | None = None
        self._last: dict = {}
        #: (x, jacobian) -> (r, f, J or None) in one compiled call (:mod:`debspring.step_kernel`),
        #: the same numbers as :meth:`forces` and the NumPy :meth:`linearise`; or None
        self.compiled = None if compiled is None else newton_kernel.bind(compiled, self)

    def _held_terms(self, constraints: Constraints, v_pred: Array, masses: Array
                    ) -> tuple[Array, float]:
        """The NumPy set-up (the reference of :func:`debspring.problem_kernel.setup`): sets
        ``held``, ``s_held``, ``coulomb`` and ``c_blocks``; returns (v_hat (N, d) m/s,
        max |v_hat| m/s)."""
        self.held = held = constraints.constrained_nodes
        self.s_held = constraints.projector[held]
        v_hat = v_pred.copy()
        if len(held):
            v_hat[held] = np.einsum("nab,nb->na", self.s_held, v_pred[held])
        v_hat += constraints.constrained_velocity
        # Coulomb friction C R on sliding nodes, R = m (v1 - v_pred) / gh - f their reaction:
        # S (f + C R) = (S - C) f + C m (v1 - v_pred) / gh, so the rows of those nodes take
        # S - C in place of S, and the residual the term -C m (v1 - v_pred)
        self.coulomb = constraints.coulomb_nodes
        self.c_blocks = constraints.coulomb_blocks * masses[self.coulomb, None, None]
        if len(self.coulomb):
            at = np.searchsorted(held, self.coulomb)
            if not np.array_equal(held[np.minimum(at, len(held) - 1)], self.coulomb):
                raise ValueError("nodes with Coulomb friction must be constrained nodes")
            self.s_held = self.s_held.copy()
            self.s_held[at] -= constraints.coulomb_blocks
        return v_hat, float(np.abs(v_hat).max())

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
        if self._elastic_at is None:
            self._elastic_at = self._elastic_forces(self.system.beam, self.state, st, dt)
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
        if self.compiled is not None:
            r, self._last["f"], _ = self.compiled(x, False)
            self._last["x"] = x
            return r
        return self.forces(x, False)[0]

    def linearise(self, x: Array) -> tuple[Array, Array]:
        """(r, J) at x, J in the model layout's form (gbsv storage for the beam)."""
        if self.compiled is not None:
            r, self._last["f"], ab = self.compiled(x, True)
            self._last["x"] = x
            return r, ab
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
        whole = newton_kernel.solve(self, options, start)
        if whole is not None:   # the same iterations in one compiled call
            x, iterations, residual, converged, self._last["f"] = whole
            self._last["x"] = x
            return (self.finish(x, iterations) if converged else None), residual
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
            self.residual(x)
        s = self.state
        if self.compiled is not None and self.dim == 2 and problem_kernel.available():
            reaction, q1 = problem_kernel.finish(self.system.masses, v1, st.v_pred, self.gh,
                                                 self._last["f"], st.q_end_base,
                                                 st.beta_end * self.dt)
        else:
            reaction = self.system.masses[:, None] * (v1 - st.v_pred) / self.gh - self._last["f"]
            q1 = self.end_positions(v1)
        new = State(s.t + self.dt, q1, v1, (s.positions, s.velocities, self.dt))
        return StepResult(new, reaction, iterations)
