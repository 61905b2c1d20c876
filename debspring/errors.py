"""Errors raised by the solvers."""

from __future__ import annotations


class ConvergenceError(RuntimeError):
    """A nonlinear solve did not converge, even after the step was halved.

    Attributes
    ----------
    time : float
        Simulated time at the start of the failed step, s (nan for a static solve).
    dt : float
        The smallest step tried, s (nan for a static solve).
    residual : float
        Infinity norm of the last residual (m/s for dynamics, N for statics).
    """

    def __init__(self, message: str, *, time: float = float("nan"), dt: float = float("nan"),
                 residual: float = float("nan")) -> None:
        super().__init__(f"{message} (time={time:.6g} s, dt={dt:.3g} s, residual={residual:.3g})")
        self.time = time
        self.dt = dt
        self.residual = residual
