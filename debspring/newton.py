"""Newton's method with a backtracking line search on banded Jacobians."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from . import banded, checks

Array = NDArray[np.float64]

#: Full Newton steps allowed in a row without beating the best merit before backtracking.
WATCHDOG = 10
#: A residual within 100 tol that falls by less than this factor in an iteration has
#: reached its round-off floor (the discrete gradient of a card at rest divides energy
#: differences of round-off size by displacements of 1e-11 m): accept it.
STAGNATION = 0.5


@dataclass(frozen=True)
class NewtonOptions:
    """Settings of the Newton solver.

    Parameters
    ----------
    rtol : float
        Residual tolerance relative to the problem's own scale (a velocity for dynamics,
        a force for statics), so one setting fits any card and step.
    max_iterations : int
        Iteration cap; past it the solve fails (and a dynamic step is halved).
    line_search : bool
        Safeguard full Newton steps with a watchdog and an Armijo backtracking search on
        1/2 |r|^2 (Nocedal & Wright 2006, sec. 3.1, 11.2, 15.6). Off: full steps only.
    linear_solver : {"banded", "dense"}
        How a Jacobian in band storage is solved; ``"dense"`` is the O(N^3) approach
        kept for benchmarks. A ``scipy.sparse`` Jacobian (the plate's) is always solved
        by sparse LU.
    """

    rtol: float = 1e-9
    max_iterations: int = 30
    line_search: bool = True
    linear_solver: str = "banded"

    def __post_init__(self) -> None:
        checks.positive("rtol", self.rtol)
        checks.integer_at_least("max_iterations", self.max_iterations, 1)
        checks.choice("linear_solver", self.linear_solver, ("banded", "dense"))


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of one Newton solve: solution ``x``, ``iterations``, final ``residual``
    (infinity norm) and whether it ``converged``."""

    x: Array
    iterations: int
    residual: float
    converged: bool


def solve(system: Callable[[Array], tuple[Array, Array]], residual: Callable[[Array], Array],
          x0: Array, tol: float | Callable[[float], float], options: NewtonOptions,
          step_tol: float = 0.0, scale: Array | float = 1.0) -> NewtonResult:
    """Find x with |scale * r(x)|_inf <= tol.

    Parameters
    ----------
    system : callable
        x -> (r, J) with J in gbsv storage (see :mod:`debspring.banded`), which may be
        factorised in place, or a ``scipy.sparse`` matrix.
    residual : callable
        x -> r, cheaper (no Jacobian); used only when the line search backtracks.
    x0 : array
        Initial guess.
    tol : float or callable
        Absolute tolerance on the scaled residual, or a function of the initial scaled
        residual norm that returns it (a tolerance relative to the step's own size).
    step_tol : float
        Also converged when the residual is within 100 tol and either the Newton update's
        infinity norm falls below this or the residual stagnates (it fell by less than
        ``STAGNATION``): the round-off floor of a stiff residual.
    scale : array or float
        Weights that put r in the units the tolerance is stated in.

    Notes
    -----
    Each iteration evaluates the residual and Jacobian at the full Newton step first. With
    the line search on, a full step that raises the merit 1/2 |scale r|^2 is still taken up
    to ``WATCHDOG`` times in a row: with the stiff axial springs of a card the full step
    often overshoots the merit once and then converges quadratically, where a monotone
    Armijo search crawls (Chamberlain et al. 1982, "The watchdog technique"; Nocedal &
    Wright 2006, sec. 15.6). If the merit has not fallen below the best point by then, or a
    full step reaches a point whose Newton step is not finite (a singular Jacobian), the
    solve returns to that point and backtracks along its Newton direction.
    """
    x = np.array(x0, float)
    r, jac = system(x)
    merit = _merit(r, scale)
    norm = _norm(r * scale)
    if callable(tol):
        tol = tol(norm)
    best = None  # (x, merit, Newton direction) of the lowest merit seen
    stalled = 0
    for it in range(1, options.max_iterations + 1):
        if not np.isfinite(norm):
            return NewtonResult(x, it - 1, norm, False)
        if norm <= tol:
            return NewtonResult(x, it - 1, norm, True)
        dx = linear_solve(jac, -r, options.linear_solver)
        if not np.isfinite(dx).all():
            if not (options.line_search and stalled):
                return NewtonResult(x, it, float("nan"), False)
            # the watchdog's full steps ran into a singular Jacobian: back to the best point
            x, r, jac, merit = _from_best(system, residual, best, scale)
            norm, stalled = _norm(r * scale), 0
            continue
        if best is None or merit < best[1]:
            best, stalled = (x, merit, dx), 0
        x, r, jac, merit, stalled = _watchdog_step(system, residual, x, dx, best, stalled,
                                                   scale, options.line_search)
        previous, norm = norm, _norm(r * scale)
        if norm <= 100.0 * tol and (_norm(dx) <= step_tol or norm > STAGNATION * previous):
            return NewtonResult(x, it, norm, True)
    return NewtonResult(x, options.max_iterations, norm, norm <= tol)


def _watchdog_step(system: Callable[[Array], tuple[Array, Array]],
                   residual: Callable[[Array], Array], x: Array, dx: Array,
                   best: tuple[Array, float, Array], stalled: int, scale: Array | float,
                   line_search: bool) -> tuple[Array, Array, object, float, int]:
    """The point one iteration of :func:`solve` moves to, with its residual, Jacobian,
    merit and the new count of full steps in a row that did not beat the ``best`` merit:
    the full Newton step ``x + dx``, or, with the ``line_search`` on, once ``stalled``
    reaches ``WATCHDOG`` or the full step's merit is not finite, the backtracked step
    from the best point (see the Notes of :func:`solve`)."""
    trial = x + dx
    r_trial, jac_trial = system(trial)
    merit_trial = _merit(r_trial, scale)
    if line_search and not merit_trial <= (1.0 - 1e-4) * best[1]:
        if stalled < WATCHDOG and np.isfinite(merit_trial):
            stalled += 1
        else:
            trial, r_trial, jac_trial, merit_trial = _from_best(system, residual, best, scale)
            stalled = 0
    return trial, r_trial, jac_trial, merit_trial, stalled


def _from_best(system: Callable[[Array], tuple[Array, Array]],
               residual: Callable[[Array], Array], best: tuple[Array, float, Array],
               scale: Array | float) -> tuple[Array, Array, object, float]:
    """Back to the ``best`` point (x, merit, Newton direction) and along its direction by
    Armijo backtracking: where the watchdog's full steps led nowhere, the point reached,
    with its residual, Jacobian and merit."""
    x = _backtrack(residual, best[0], best[2], best[1], scale)
    r, jac = system(x)
    return x, r, jac, _merit(r, scale)


def linear_solve(jac, rhs: Array, method: str = "banded") -> Array:
    """J x = rhs for J in gbsv storage (:func:`debspring.banded.solve`) or a
    ``scipy.sparse`` matrix (SuperLU with a COLAMD ordering; Li 2005, ACM TOMS 31);
    a singular sparse J gives NaNs, which the solver reports."""
    if not sp.issparse(jac):
        return banded.solve(jac, rhs, method)
    try:
        return spla.splu(sp.csc_matrix(jac)).solve(rhs)
    except RuntimeError:  # "Factor is exactly singular"
        return np.full_like(rhs, np.nan)


def _norm(r: Array) -> float:
    return float(np.abs(r).max()) if r.size else 0.0


def _merit(r: Array, scale: Array | float) -> float:
    rs = r * scale
    m = float(rs @ rs)
    return m if np.isfinite(m) else np.inf


def _backtrack(residual: Callable[[Array], Array], x: Array, dx: Array, merit: float,
               scale: Array | float) -> Array:
    """Halve the step from 1/2 until the Armijo condition holds (Nocedal & Wright 2006,
    sec. 3.1); keep the best trial if none does."""
    best, best_merit = x + dx, np.inf
    alpha = 0.5
    for _ in range(11):
        trial = x + alpha * dx
        m = _merit(residual(trial), scale)
        if m <= (1.0 - 1e-4 * alpha) * merit:
            return trial
        if m < best_merit:
            best, best_merit = trial, m
        alpha *= 0.5
    return best
