"""Cost of one card's implicit step (issue 13): the compiled step of
:mod:`debspring.step_kernel` against the NumPy path it replaced, in the same process.

One poker card of 25 nodes (the default scene's), bent to 85 % of its length and moving
at about 2 m/s, under gravity and a node-local viscous force (a velocity Jacobian, like
the air drag), with the default scene's Kelvin-Voigt dashpots (3e-5 s on stretching and
bending). Two schemes (energy-midpoint in the air, implicit-Euler on the floor), two
constraint sets (free; three nodes on a floor, two of them sliding with Coulomb friction).
Timed per call: building the step's Newton problem (``Integrator.problem``), one
``linearise`` (residual and band Jacobian) and one ``residual``. The two paths alternate
block by block (:func:`measure`), each figure is the median of the blocks.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np

from debspring import Card, Constraints, DiscreteBeam, Gravity, State, System, buckle, step_kernel
from debspring.damping import make_damped_integrator
from debspring.forces import ViscousDamping

from .timing import Timing, fmt_time

#: The default scene's node count, step (release phase) and Kelvin-Voigt coefficient (s).
N_NODES, DT, BETA = 25, 1e-4, 3e-5
CASES = [(scheme, floor) for scheme in ("energy-midpoint", "implicit-euler") for floor in (False, True)]
CALLS = ("problem", "linearise", "residual")


def setup(scheme: str, floor: bool, n_nodes: int = N_NODES, fused: bool = True):
    """(integrator, system, state, constraints, problem, x) of one case; ``fused`` False
    for the NumPy path."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, n_nodes)
    q = buckle(card, n_nodes, 0.85).positions
    rng = np.random.default_rng(1)
    v = np.array([0.5, 2.0]) + 0.05 * rng.standard_normal(q.shape)
    system = System(beam, [Gravity(), ViscousDamping(5.0)])
    state = State(0.0, q, v)
    cons = Constraints(n_nodes)
    if floor:
        cons.slide([0, 1, 2], (0.0, 1.0))
        cons.slide_with_friction(np.array([1, 2]), np.array([[0.0, 1.0]] * 2),
                                 np.array([[0.3, 0.0]] * 2))
    integ = make_damped_integrator(scheme, BETA, beta_bend=BETA)
    integ.fused = fused
    problem = integ.problem(system, state, DT, cons)
    x = problem.x0 + 1e-3 * rng.standard_normal(problem.x0.shape)
    return integ, system, state, cons, problem, x


def _callable(call: str, integ, system, state, cons, problem, x):
    if call == "problem":
        return lambda: integ.problem(system, state, DT, cons)
    method = getattr(problem, call)
    return lambda: method(x)


def measure(scheme: str, floor: bool, blocks: int = 7, calls: int = 1000,
            n_nodes: int = N_NODES) -> dict[str, tuple[Timing, Timing]]:
    """Per-call time (s) of each of :data:`CALLS`, (NumPy path, compiled path), the two
    alternating block by block of ``calls`` calls."""
    paths = [setup(scheme, floor, n_nodes, fused) for fused in (False, True)]
    out = {}
    for call in CALLS:
        fns = [_callable(call, *p) for p in paths]
        samples: list[list[float]] = [[], []]
        for f in fns:
            f()   # compiled and warm
        for _ in range(blocks):
            for k, f in enumerate(fns):
                t0 = time.perf_counter()
                for _ in range(calls):
                    f()
                samples[k].append((time.perf_counter() - t0) / calls)
        out[call] = (Timing.of(samples[0]), Timing.of(samples[1]))
    return out


def report(out: Path, quick: bool = False) -> dict:
    """Print the section and write ``step_cost.csv`` to ``out``."""
    print("\n## One card's implicit step: compiled (debspring.step_kernel) against NumPy\n")
    if not step_kernel.available():
        print("numba is not installed (or DEBSPRING_KERNELS=numpy): only the NumPy path runs")
        return {}
    print(f"{N_NODES} nodes, dt = {DT:g} s, dashpots {BETA:g} s; per call, median of blocks "
          "of 1000 calls, the two paths alternating\n")
    print("| scheme | constraints | call | NumPy | compiled | ratio |")
    print("| --- | --- | --- | --- | --- | --- |")
    rows = []
    for scheme, floor in CASES:
        figures = measure(scheme, floor, blocks=3 if quick else 7, calls=200 if quick else 1000)
        for call, (old, new) in figures.items():
            where = "floor + Coulomb" if floor else "free"
            print(f"| {scheme} | {where} | {call} | {fmt_time(old.median)} | "
                  f"{fmt_time(new.median)} | {old.median / new.median:.2f}x |")
            rows.append((scheme, where, call, old.median, new.median))
    with open(Path(out) / "step_cost.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scheme", "constraints", "call", "numpy_s", "compiled_s"])
        w.writerows(rows)
    return {"rows": rows}
