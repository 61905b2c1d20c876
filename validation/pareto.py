"""Accuracy against speed: the released cantilever's tip path against wall time.

The benchmark of the performance issue (DESIGN.md sec. 6): the poker card clamped at one
end, bent by a static tip load to a 1% L tip deflection and released; its tip path over
``duration`` is compared with linear Euler-Bernoulli modal superposition,

    w_tip(t) = sum_n a_n phi_n(L) cos(omega_n t),  a_n = int w0 phi_n dx / int phi_n^2 dx,

with w0(x) = F x^2 (3L - x) / (6 EI) the static shape and phi_n the clamped-free modes
(Blevins 1979, table 8-1). At 1% deflection the geometric nonlinearity is ~1e-4 of the
amplitude, below every error charted. Error = max over time of |y_tip - w_tip| / w_tip(0).
Every integrator runs at every node count and time step; the Pareto front (no other run
both faster and more accurate) is marked.
"""

from __future__ import annotations

import time

import numpy as np

from debspring import Card, Constraints, ConvergenceError, State, System, cantilever, make_integrator, simulate
from reference_fem import analytic

from . import executor, plotting
from .energy import explicit_limit
from .results import Section
from .tolerances import Tolerances

#: Initial tip deflection over L.
AMPLITUDE = 0.01
#: Modes in the reference sum: the static shape's coefficients fall like (beta_n L)^-4, so
#: 12 modes leave < 1e-6 of the amplitude.
REFERENCE_MODES = 12
IMPLICIT = ("implicit-euler", "invariant-euler", "implicit-midpoint", "energy-midpoint", "bdf2")

SETTINGS = {
    "quick": dict(duration=0.1, nodes=(11, 21, 41), dts=(5e-4, 2e-4, 1e-4),
                  verlet_nodes=(11, 21), verlet_fractions=(0.8,)),
    "full": dict(duration=0.1, nodes=(11, 21, 41, 81), dts=(1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5),
                 verlet_nodes=(11, 21, 41), verlet_fractions=(0.9, 0.5)),
}
#: The configuration held to ``pareto.max_tip_path_error``.
CHECKED = dict(integrator="energy-midpoint", nodes=21, dt=1e-4)


def clamped_free_mode(beta_l: float, xi: np.ndarray) -> np.ndarray:
    """Clamped-free mode phi(x) = cosh z - cos z - sigma (sinh z - sin z), z = beta_n x, at
    xi = x / L, written with exp(-z) terms so large beta_n L loses no digits."""
    b = beta_l
    one_minus_sigma = (np.sin(b) - np.cos(b) - np.exp(-b)) / (np.sinh(b) + np.sin(b))
    sigma = 1.0 - one_minus_sigma
    z = b * xi
    # cosh z - sigma sinh z = ((1 - sigma) e^z + (1 + sigma) e^-z) / 2
    return 0.5 * (one_minus_sigma * np.exp(z) + (1.0 + sigma) * np.exp(-z)) - np.cos(z) \
        + sigma * np.sin(z)


def reference_tip(card: Card, times: np.ndarray, amplitude: float = AMPLITUDE) -> np.ndarray:
    """Linear modal superposition of the released cantilever's tip deflection, m."""
    beta = analytic.beam_eigenvalues("clamped-free", REFERENCE_MODES)
    omega = 2.0 * np.pi * analytic.beam_frequencies(card, "clamped-free", REFERENCE_MODES)
    x, w = np.polynomial.legendre.leggauss(400)
    xi, w = 0.5 * (x + 1.0), 0.5 * w
    w0 = amplitude * card.length * xi**2 * (3.0 - xi) / 2.0  # static shape, tip = amplitude L
    tip = np.zeros_like(times, dtype=float)
    for b, om in zip(beta, omega):
        phi = clamped_free_mode(b, xi)
        a = np.sum(w * w0 * phi) / np.sum(w * phi**2)
        tip += a * clamped_free_mode(b, np.array([1.0]))[0] * np.cos(om * times)
    return tip


def tip_run(card: Card, n_nodes: int, integrator: str, dt: float, duration: float) -> dict:
    """Release the cantilever and time it; the error is against :func:`reference_tip`."""
    force = 3.0 * card.EI * AMPLITUDE / card.length**2  # F L^3 / (3 EI) = AMPLITUDE L
    eq = cantilever(card, n_nodes, (0.0, force))
    system = System(eq.beam)
    constraints = Constraints(n_nodes).fix([0, 1])
    state = State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))
    scheme = make_integrator(integrator)
    times, tips = [0.0], [eq.positions[-1, 1]]
    iterations = [0]

    def record(s: State) -> None:
        times.append(s.t)
        tips.append(s.positions[-1, 1])
    t0 = time.perf_counter()
    failed = None
    try:
        tr = simulate(system, state, duration, dt, scheme, constraints,
                      save_every=max(1, int(round(duration / dt))), callback=record)
        iterations = tr.newton_iterations
    except ConvergenceError as err:
        failed = str(err)
    wall = time.perf_counter() - t0
    t, y = np.array(times), np.array(tips)
    ref = reference_tip(card, t)
    err = float(np.max(np.abs(y - ref))) / (AMPLITUDE * card.length) if failed is None else np.inf
    steps = len(t) - 1
    return dict(integrator=integrator, nodes=n_nodes, dt=dt, wall=wall, error=err, steps=steps,
                newton_per_step=float(np.sum(iterations)) / max(steps, 1), failed=failed,
                times=t, tip=y, reference=ref)


def pareto_front(wall: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Mask of runs no other run beats in both wall time and error."""
    wall, error = np.asarray(wall, float), np.asarray(error, float)
    front = np.zeros(len(wall), bool)
    for i in range(len(wall)):
        if not np.isfinite(error[i]):
            continue
        dominated = (wall <= wall[i]) & (error <= error[i]) & ((wall < wall[i]) | (error < error[i]))
        front[i] = not np.any(dominated)
    return front


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with the accuracy-speed study at ``level``."""
    card = card or Card.poker()
    cfg = SETTINGS[level]
    jobs = [(name, n, dt) for name in IMPLICIT for n in cfg["nodes"] for dt in cfg["dts"]]
    jobs += [("verlet", n, f * explicit_limit(card, n)) for n in cfg["verlet_nodes"]
             for f in cfg["verlet_fractions"]]
    # timed: a pass of its own with one run per core at most (validation.executor)
    runs = executor.map_jobs(tip_run, [(card, n, name, dt, cfg["duration"])
                                       for name, n, dt in jobs], "accuracy-speed",
                             cost=[n * cfg["duration"] / dt for _, n, dt in jobs], timed=True)
    wall = np.array([r["wall"] for r in runs])
    error = np.array([r["error"] for r in runs])
    front = pareto_front(wall, error)
    section.text.append(
        f"The clamped poker card released from a {AMPLITUDE * 100:g}% L tip deflection, tip "
        f"path over {cfg['duration']:g} s against linear modal superposition "
        f"({REFERENCE_MODES} clamped-free modes). Error = max |y_tip - w_tip| / w_tip(0). "
        "Implicit schemes at every node count and step; Verlet at fractions "
        f"{', '.join(f'{f:g}' for f in cfg['verlet_fractions'])} of dl sqrt(rho/E). Wall "
        "time of the stepping loop on this machine. " + executor.timing_note())
    rows = [[r["integrator"], r["nodes"], r["dt"], r["steps"], r["wall"], r["error"],
             r["newton_per_step"], bool(f), r["failed"] or ""] for r, f in zip(runs, front)]
    section.add_table("accuracy_speed", "Tip-path error against wall time (Pareto front marked)",
                      ["integrator", "nodes", "dt_s", "steps", "wall_s", "max_tip_error_rel",
                       "newton_per_step", "pareto_front", "failure"], rows)
    checked = [r for r in runs if r["integrator"] == CHECKED["integrator"] and
               r["nodes"] == CHECKED["nodes"] and np.isclose(r["dt"], CHECKED["dt"])]
    if checked:
        r = checked[0]
        section.checks.append(tolerances.check(
            "pareto.max_tip_path_error",
            f"{r['integrator']}, {r['nodes']} nodes, dt {r['dt']:g} s, {cfg['duration']:g} s",
            r["error"]))
    _figures(section, runs, front)


def _figures(section: Section, runs: list[dict], front: np.ndarray) -> None:
    colors = {"implicit-euler": "C0", "implicit-midpoint": "C1", "energy-midpoint": "C2",
              "bdf2": "C3", "verlet": "C4", "invariant-euler": "C5"}
    markers = ["o", "s", "^", "D", "v", "P"]
    nodes = sorted({r["nodes"] for r in runs})
    fig, axes = plotting.new_figure(2, 1, width=6.0, height=4.8)
    ax = axes[0, 0]
    for r in runs:
        if not np.isfinite(r["error"]):
            continue
        ax.loglog(r["wall"], r["error"], markers[nodes.index(r["nodes"]) % len(markers)],
                  color=colors[r["integrator"]], ms=5, mfc="none")
    pts = sorted((r["wall"], r["error"]) for r, f in zip(runs, front) if f)
    if pts:
        a = np.array(pts)
        ax.loglog(a[:, 0], a[:, 1], "k-", lw=1.2, label="Pareto front")
        ax.loglog(a[:, 0], a[:, 1], "k.", ms=6)
    for name, c in colors.items():
        ax.plot([], [], "o", color=c, mfc="none", label=name)
    for k, n in enumerate(nodes):
        ax.plot([], [], markers[k % len(markers)], color="gray", label=f"{n} nodes")
    ax.set_xlabel("wall time, s")
    ax.set_ylabel("max tip error / amplitude")
    ax.set_title("accuracy against speed")
    ax.legend(fontsize=6, ncol=2)
    ax = axes[0, 1]
    best = min((r for r in runs if np.isfinite(r["error"])), key=lambda r: r["error"])
    ax.plot(best["times"], best["reference"] * 1e3, "k-", lw=1.0, label="modal superposition")
    for name in ("implicit-euler", "bdf2", "energy-midpoint"):
        cand = [r for r in runs if r["integrator"] == name and r["nodes"] == best["nodes"]
                and np.isfinite(r["error"])]
        if cand:
            r = max(cand, key=lambda r: r["dt"])
            ax.plot(r["times"], r["tip"] * 1e3, "--", color=colors[name], lw=0.9,
                    label=f"{name}, dt {r['dt']:g}")
    ax.set_xlabel("t, s")
    ax.set_ylabel("tip deflection, mm")
    ax.set_title(f"tip path, {best['nodes']} nodes")
    ax.legend(fontsize=7)
    path = plotting.save(fig, section.out_dir / "accuracy_speed.png")
    section.add_figure(path, "Error against wall time for every integrator, node count and "
                             "step (Pareto front in black); tip paths at the largest step.")
