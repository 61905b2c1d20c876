"""Speed of the plate model (issue 15): the cost of a Newton iteration and of a step, and
how it grows with the node count from 10x7 to 40x28 against linear.

A Newton iteration is what :func:`debspring.newton.solve` does once: the elastic forces
and sparse Hessian at a trial velocity, the step Jacobian M + gh S (beta h K - dF)
(:class:`debspring.plate.model.SparseLayout`) and its sparse LU solve. Each figure is the
median of repeats (:mod:`benchmarks.timing`); the slope is the least-squares exponent p
of time ~ N^p (1 is linear).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from debspring.card import Card
from debspring.integrators import make_integrator
from debspring.newton import linear_solve
from debspring.plate import buckle
from debspring.system import State, System

from .timing import fmt_time, repeat

#: Meshes of the growth study (nodes along the length x across the width).
MESHES = ((10, 7), (20, 14), (28, 20), (40, 28))
#: The mesh of the accuracy targets (six free modes within 1 %).
USED_MESH = (41, 29)


def _problem(nx: int, ny: int, integrator: str, dt: float):
    card = Card.poker()
    eq = buckle(card, nx, ny, 0.9)
    system = System(eq.model)
    scheme = make_integrator(integrator)
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    return scheme, system, state, scheme.problem(system, state, dt, scheme._free(
        system.beam.n_nodes, 3))


def iteration_time(nx: int, ny: int, repeats: int, integrator: str = "implicit-euler") -> float:
    """Median wall time (s) of one Newton iteration of a step from the squeezed card."""
    _, _, _, problem = _problem(nx, ny, integrator, 1e-4)
    x = problem.x0

    def once():
        r, jac = problem.linearise(x)
        return linear_solve(jac, -r)

    timing, _ = repeat(once, repeats)
    return timing.median


def step_time(nx: int, ny: int, integrator: str, steps: int) -> tuple[float, float]:
    """(median wall time a step in s, Newton iterations a step) of the released card."""
    scheme, system, state, _ = _problem(nx, ny, integrator, 1e-4)

    def once():
        nonlocal state
        result = scheme.advance(system, state, 1e-4)
        state = result.state
        return result.newton_iterations

    timing, its = repeat(once, steps)
    return timing.median, float(np.mean(its))


def run(quick: bool = False) -> dict:
    """All figures of the section: growth rows, the fitted exponent and the step costs."""
    repeats = 3 if quick else 7
    meshes = MESHES[::3] if quick else MESHES
    rows = []
    for nx, ny in meshes:
        rows.append((nx, ny, nx * ny, iteration_time(nx, ny, repeats)))
    n = np.array([r[2] for r in rows], float)
    t = np.array([r[3] for r in rows])
    slope = float(np.polyfit(np.log(n), np.log(t), 1)[0])
    steps = {name: step_time(*USED_MESH, name, 3 if quick else 8)
             for name in ("implicit-euler", "energy-midpoint")}
    return dict(rows=rows, slope=slope, used=USED_MESH,
                used_iteration=iteration_time(*USED_MESH, repeats), steps=steps)


def report(out: Path, quick: bool = False) -> dict:
    """Print the section and write ``plate.csv`` to ``out``."""
    figures = run(quick)
    print("\n## Plate model: cost of a Newton iteration (squeezed poker card, sparse LU)\n")
    print("| mesh | nodes | time / iteration | per node |")
    print("| --- | --- | --- | --- |")
    for nx, ny, nodes, sec in figures["rows"]:
        print(f"| {nx}x{ny} | {nodes} | {fmt_time(sec)} | {fmt_time(sec / nodes)} |")
    print(f"\ngrowth from {figures['rows'][0][0]}x{figures['rows'][0][1]} to "
          f"{figures['rows'][-1][0]}x{figures['rows'][-1][1]}: time ~ N^{figures['slope']:.2f} "
          "(linear: N^1)")
    nx, ny = figures["used"]
    print(f"\nat the mesh used ({nx}x{ny}): {fmt_time(figures['used_iteration'])} an iteration")
    for name, (sec, its) in figures["steps"].items():
        print(f"  {name}: {fmt_time(sec)} a step of 1e-4 s, {its:.1f} Newton iterations")
    scenes = scene_times(quick)
    print("\n## Twisted plate scene against the planar one-card beam scene (wall time)\n")
    print("| scene | wall time | simulated | ejection speed |")
    print("| --- | --- | --- | --- |")
    for name, (wall, sim, v) in scenes.items():
        print(f"| {name} | {wall:.2f} s | {sim:.3f} s | {v:.4f} m/s |")
    figures["scenes"] = scenes
    with open(Path(out) / "plate.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["nx", "ny", "nodes", "seconds_per_newton_iteration"])
        w.writerows(figures["rows"])
    return figures


def scene_times(quick: bool = False) -> dict[str, tuple[float, float, float]]:
    """Wall time (s), simulated time (s) and ejection speed (m/s) of the twisted plate scene
    (debspring/scenes/twist.toml) and of the planar one-card beam scene (the default scene
    with one card and no frozen stack), both run to rest (quick: to 8 ms after release,
    the plate on a 7x5 mesh)."""
    import time

    from debspring import card_spring, load_scene
    one = {"n_cards": 1, "last_stack": "none"}
    quiet = {"render": False, "progress": False}
    flight = {"max_time": 0.008} if quick else {}
    twist = load_scene("twist").replace(flight=flight, output=quiet,
                                        model={"nx": 7, "ny": 5} if quick else {})
    beam = load_scene("default").replace(deck=one, flight=flight, output=quiet)
    out = {}
    for name, scene in (("twisted plate", twist), ("planar beam, one card", beam)):
        t0 = time.perf_counter()
        r = card_spring(scene)
        out[name] = (time.perf_counter() - t0, float(r.times[-1]),
                     float(r.cards[0].ejection_speed or float("nan")))
    return out
