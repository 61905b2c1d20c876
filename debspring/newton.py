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
          x0: Array, tol: float, options: NewtonOptions, step_tol: float = 0.0) -> NewtonResult:
    """Find x with |r(x)|_inf <= tol.

    Parameters
    ----------
    system : callable
        x -> (r, J) with J in band storage (see :mod:`debspring.banded`).
    residual : callable
        x -> r, cheaper (no Jacobian); used by the line search.
    x0 : array
        Initial guess.
    tol : float
        Absolute residual tolerance (units of r).
    step_tol : float
        Also converged when the Newton update's infinity norm falls below this and the
        residual is within 100 tol: the round-off floor of a stiff residual.
    """
    x = np.array(x0, float)
    r, jac = system(x)
    norm = _norm(r)
    for it in range(1, options.max_iterations + 1):
        if not np.isfinite(norm):
            return NewtonResult(x, it - 1, norm, False)
        if norm <= tol:
            return NewtonResult(x, it - 1, norm, True)
        dx = banded.solve(jac, -r, options.linear_solver)
        if not np.all(np.isfinite(dx)):
            return NewtonResult(x, it, float("nan"), False)
        x, r, norm = _line_search(residual, x, dx, r, norm, options.line_search)
        if _norm(dx) <= step_tol and norm <= 100.0 * tol:
            return NewtonResult(x, it, norm, True)
        r, jac = system(x)
        norm = _norm(r)
    return NewtonResult(x, options.max_iterations, norm, norm <= tol)


def _norm(r: Array) -> float:
    return float(np.max(np.abs(r))) if r.size else 0.0


def _line_search(residual: Callable[[Array], Array], x: Array, dx: Array, r: Array, norm: float,
                 enabled: bool) -> tuple[Array, Array, float]:
    """Backtrack on the Armijo condition for 1/2 |r|^2; keep the best trial if none passes."""
    merit = float(r @ r)
    best = None
    alpha = 1.0
    for _ in range(12 if enabled else 1):
        trial = x + alpha * dx
        rt = residual(trial)
        mt = float(rt @ rt)
        if np.isfinite(mt) and mt <= (1.0 - 1e-4 * alpha) * merit:
            return trial, rt, _norm(rt)
        if np.isfinite(mt) and (best is None or mt < best[2]):
            best = (trial, rt, mt)
        alpha *= 0.5
    if not enabled or best is None:
        trial = x + dx
        rt = residual(trial)
        return trial, rt, _norm(rt)
    return best[0], best[1], _norm(best[1])
