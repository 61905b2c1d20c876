"""Cost of a Newton iteration and of a time step against the node count (issue 6, items 1-2).

Two measurements per node count N, both medians of several repeats:

* ``per step`` and ``per iteration``: wall time of ``Integrator.advance`` over a block of
  steps, divided by the steps and by the Newton iterations they summed. The per-iteration
  figure so includes everything a step costs (predictor, tolerance, final residual check,
  reaction), spread over its iterations: the honest cost of an iteration in use.
* ``assembly+solve``: the two parts of one Newton iteration timed where they happen, inside
  the real integrator, by wrapping the Jacobian callback ``newton.solve`` receives (residual
  plus banded Jacobian assembly) and ``banded.solve`` (LAPACK gbsv). This is the kernel the
  issue's 0.1 ms budget at 51 nodes applies to. When the core's structure changes so that the
  wrap points are gone, the kernel is reported as n/a and the other figures stand.

A step is O(N) when time per iteration grows linearly with N; the report fits the exponent
p of t ~ N^p from 201 nodes up and checks the issue's criterion: from 201 to 5001 nodes the
time grows no more than 1.5x faster than N does.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from debspring import NewtonOptions, make_integrator

from .problem import released_cantilever
from .timing import Timing

#: Node counts of the issue.
NODE_COUNTS = (51, 201, 1001, 5001)
#: Step of the scaling runs, s: about 1/800 of the first period, a typical scene step.
DT = 1e-4
#: Per-iteration budget at 51 nodes, s (issue 6, item 2).
BUDGET_51 = 1e-4
#: Allowed growth beyond linear from 201 to 5001 nodes (issue 6, item 1).
SUPERLINEAR_LIMIT = 1.5


@dataclass(frozen=True)
class ScalingRow:
    """Timings at one node count; times in s."""

    integrator: str
    n_nodes: int
    per_step: Timing
    per_iteration: Timing
    iterations_per_step: float
    assembly: float
    solve: float
    steps_timed: int

    @property
    def kernel(self) -> float:
        """Assembly plus solve of one Newton iteration, s (NaN when not instrumented)."""
        return self.assembly + self.solve


class _KernelClock:
    """Accumulates time spent in Jacobian assembly and in the linear solve."""

    def __init__(self) -> None:
        self.assembly = self.solve = 0.0
        self.n_assembly = self.n_solve = 0

    def per_call(self) -> tuple[float, float]:
        a = self.assembly / self.n_assembly if self.n_assembly else float("nan")
        s = self.solve / self.n_solve if self.n_solve else float("nan")
        return a, s


@contextlib.contextmanager
def instrumented() -> Iterator[_KernelClock | None]:
    """Wrap ``debspring.newton.solve``'s Jacobian callback and ``debspring.banded.solve``
    with timers for the duration of the block; yields None when the core no longer has
    those entry points (then nothing is wrapped). The block takes the Python iterations
    of ``newton.solve``: the compiled solve (``debspring.newton_kernel``, the same
    iterates) has no pieces to time."""
    try:
        from debspring import banded, newton
        newton_solve, banded_solve = newton.solve, banded.solve
    except (ImportError, AttributeError):
        yield None
        return
    try:
        from debspring import newton_kernel
    except ImportError:
        newton_kernel = None
    compiled = getattr(newton_kernel, "ENABLED", None)
    clock = _KernelClock()
    perf = time.perf_counter

    def timed_banded_solve(*args, **kwargs):
        t0 = perf()
        out = banded_solve(*args, **kwargs)
        clock.solve += perf() - t0
        clock.n_solve += 1
        return out

    def timed_newton_solve(system, *args, **kwargs):
        def timed_system(x):
            t0 = perf()
            out = system(x)
            clock.assembly += perf() - t0
            clock.n_assembly += 1
            return out
        return newton_solve(timed_system, *args, **kwargs)

    newton.solve, banded.solve = timed_newton_solve, timed_banded_solve
    if compiled is not None:
        newton_kernel.ENABLED = False
    try:
        yield clock
    finally:
        newton.solve, banded.solve = newton_solve, banded_solve
        if compiled is not None:
            newton_kernel.ENABLED = compiled


def measure(n_nodes: int, integrator: str = "energy-midpoint", dt: float = DT,
            repeats: int = 5, min_block: float = 0.25, linear_solver: str = "banded",
            instrument: bool = True) -> ScalingRow:
    """Time ``integrator`` on the released cantilever of ``n_nodes`` nodes.

    Parameters
    ----------
    n_nodes : int
        Node count.
    integrator : str
        A name of :data:`debspring.INTEGRATORS`.
    dt : float
        Time step, s.
    repeats : int
        Timed blocks; the report gives their median.
    min_block : float
        Each block runs at least this long, s (and at least 3 steps), so the timer's
        resolution and one-off hiccups do not matter.
    linear_solver : {"banded", "dense"}
        Newton's linear solver.
    instrument : bool
        Also time assembly and solve separately, in up to 3 further blocks (median), so
        the wraps cannot perturb the main figures.
    """
    problem = released_cantilever(n_nodes)
    integ = make_integrator(integrator, NewtonOptions(linear_solver=linear_solver))
    state = problem.state

    def block(n_steps: int):
        nonlocal state
        iterations = 0
        t0 = time.perf_counter()
        for _ in range(n_steps):
            step = integ.advance(problem.system, state, dt, problem.constraints)
            state = step.state
            iterations += step.newton_iterations
        return time.perf_counter() - t0, iterations

    # warm-up, and size the block from it; the first steps (a multistep start, caches) are
    # not what a long run costs
    elapsed, _ = block(3)
    n_steps = max(3, int(np.ceil(min_block / max(elapsed / 3, 1e-9))))
    per_step, per_iter, its = [], [], []
    for _ in range(repeats):
        elapsed, iterations = block(n_steps)
        per_step.append(elapsed / n_steps)
        per_iter.append(elapsed / max(iterations, 1))
        its.append(iterations / n_steps)
    assembly = solve = float("nan")
    if instrument:
        per_call = []
        for _ in range(max(1, min(repeats, 3))):  # median of up to 3 instrumented blocks
            with instrumented() as clock:
                if clock is None:
                    break
                block(n_steps)
                per_call.append(clock.per_call())
        if per_call:
            assembly = float(np.median([a for a, _ in per_call]))
            solve = float(np.median([s for _, s in per_call]))
    return ScalingRow(integrator, n_nodes, Timing.of(per_step), Timing.of(per_iter),
                      float(np.median(its)), assembly, solve, n_steps)


def fit_exponent(n_nodes: Sequence[int], times: Sequence[float]) -> float:
    """Least-squares p of t = c N^p (log-log fit), -."""
    p, _ = np.polyfit(np.log(np.asarray(n_nodes, float)), np.log(np.asarray(times, float)), 1)
    return float(p)


def superlinear_factor(rows: Sequence[ScalingRow], lo: int = 201, hi: int = 5001) -> float:
    """(t(hi) / t(lo)) / (hi / lo) for the per-iteration time: 1 is exactly linear."""
    by_n = {r.n_nodes: r.per_iteration.median for r in rows}
    if lo not in by_n or hi not in by_n:
        return float("nan")
    return (by_n[hi] / by_n[lo]) / (hi / lo)


def run(node_counts: Sequence[int] = NODE_COUNTS,
        integrators: Sequence[str] = ("energy-midpoint", "bdf2"),
        repeats: int = 5, min_block: float = 0.25) -> list[ScalingRow]:
    """The scaling table: every integrator at every node count."""
    return [measure(n, name, repeats=repeats, min_block=min_block)
            for name in integrators for n in node_counts]
