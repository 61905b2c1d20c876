"""Newton's method with a backtracking line search on banded Jacobians."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import banded, checks

Array = NDArray[np.float64]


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
        Backtrack along the Newton direction until the residual norm falls (Armijo test
        on 1/2 |r|^2, Nocedal & Wright 2006, sec. 3.1 and 11.2). Off: full steps only.
    linear_solver : {"banded", "dense"}
        ``"dense"`` is the O(N^3) approach kept for benchmarks.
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
        x -> (r, J) with J in gbsv storage (see :mod:`debspring.banded`); J may be
        factorised in place.
    residual : callable
        x -> r, cheaper (no Jacobian); used only when the line search backtracks.
    x0 : array
        Initial guess.
    tol : float or callable
        Absolute tolerance on the scaled residual, or a function of the initial scaled
        residual norm that returns it (a tolerance relative to the step's own size).
    step_tol : float
        Also converged when the Newton update's infinity norm falls below this and the
        residual is within 100 tol: the round-off floor of a stiff residual.
    scale : array or float
        Weights that put r in the units the tolerance is stated in.

    Notes
    -----
    Each iteration evaluates the residual and Jacobian at the full Newton step first;
    only if that fails the Armijo test on 1/2 |scale r|^2 does it backtrack, so an
    iteration that needs no line search costs one evaluation.
    """
    x = np.array(x0, float)
    r, jac = system(x)
    norm = _norm(r * scale)
    if callable(tol):
        tol = tol(norm)
    for it in range(1, options.max_iterations + 1):
        if not np.isfinite(norm):
            return NewtonResult(x, it - 1, norm, False)
        if norm <= tol:
            return NewtonResult(x, it - 1, norm, True)
        dx = banded.solve(jac, -r, options.linear_solver)
        if not np.all(np.isfinite(dx)):
            return NewtonResult(x, it, float("nan"), False)
        trial = x + dx
        r_trial, jac_trial = system(trial)
        merit, merit_trial = _merit(r, scale), _merit(r_trial, scale)
        if options.line_search and not merit_trial <= (1.0 - 1e-4) * merit:
            trial = _backtrack(residual, x, dx, merit, scale)
            r_trial, jac_trial = system(trial)
        x, r, jac = trial, r_trial, jac_trial
        norm = _norm(r * scale)
        if _norm(dx) <= step_tol and norm <= 100.0 * tol:
            return NewtonResult(x, it, norm, True)
    return NewtonResult(x, options.max_iterations, norm, norm <= tol)


def _norm(r: Array) -> float:
    return float(np.max(np.abs(r))) if r.size else 0.0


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
