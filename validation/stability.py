"""Where methods fail: the largest stable step of each integrator, and where Newton gives up.

* Explicit Verlet: the largest stable step, found by bisection on dt (log scale) at each
  node count, for the card released from its buckled shape. It is compared with
  2 / omega_max of the straight chain: the axial limit dl sqrt(rho / E) (omega = 2 c / dl,
  c = sqrt(E / rho)) and the bending limit dl^2 sqrt(12 rho / E) / (2 h) (omega =
  4 sqrt(EI / rho A) / dl^2), whichever is smaller; bending takes over once dl < h / sqrt(3).
* Implicit schemes: a ladder of steps at each node count, with debspring's default Newton
  (line search, up to 6 step halvings) and with those safeguards removed. A run
  fails when Newton fails (ConvergenceError) or its energy grows past 5% of the stored
  energy (nothing adds energy to the free card). The largest stable step is the largest
  ladder step at and below which every run worked. Newton runs in four configurations:
  default, without line search, without halving, and bare (neither).
"""

from __future__ import annotations

import time

import numpy as np

from debspring import Card, ConvergenceError, NewtonOptions, State, System, buckle, make_integrator, simulate

from . import executor, plotting
from .energy import explicit_limit
from .results import Section
from .tolerances import Tolerances

IMPLICIT = ("implicit-euler", "invariant-euler", "implicit-midpoint", "energy-midpoint", "bdf2")
#: Newton configurations: debspring's default, each safeguard alone, and neither.
NEWTON = {"default": dict(options=None, max_halvings=6),
          "no-line-search": dict(options=NewtonOptions(line_search=False), max_halvings=6),
          "no-halving": dict(options=None, max_halvings=0),
          "bare": dict(options=NewtonOptions(line_search=False), max_halvings=0)}
#: Relative energy growth that marks a run unstable (a stable scheme keeps or loses energy).
ENERGY_GROWTH = 0.05
#: End ratio of the released card: the most bent card of the shape comparison, whose
#: release is the hardest nonlinear solve.
END_RATIO = 0.4

SETTINGS = {
    "quick": dict(verlet_nodes=(11, 21, 41, 81), verlet_steps=1500, bisections=8,
                  implicit_nodes=(21, 81), ladder=(2e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4),
                  duration=2e-2),
    "full": dict(verlet_nodes=(11, 21, 41, 81, 161, 321, 641), verlet_steps=3000, bisections=10,
                 implicit_nodes=(11, 21, 41, 81, 161),
                 ladder=(5e-2, 2e-2, 1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5),
                 duration=2.6e-2),
}


def bending_limit(card: Card, n_nodes: int) -> float:
    """dl^2 sqrt(12 rho / E) / (2 h), s: Verlet's limit from the stiffest bending mode."""
    dl = card.length / (n_nodes - 1)
    return dl**2 * np.sqrt(12.0 * card.density / card.youngs_modulus) / (2.0 * card.thickness)


def _released(card: Card, n_nodes: int):
    eq = buckle(card, n_nodes, END_RATIO)
    return eq, System(eq.beam), State(0.0, eq.positions.copy(), np.zeros_like(eq.positions))


def _stable(system: System, state: State, e0: float, integrator, dt: float, duration: float,
            beam) -> tuple[bool, str, float]:
    """Run and judge: (stable, outcome text, mean Newton iterations per step)."""
    peak = [0.0]

    def watch(s: State) -> None:
        e = system.kinetic_energy(s.velocities) + beam.energy(s.positions)
        peak[0] = max(peak[0], e)
        if e > (1.0 + ENERGY_GROWTH) * e0 or not np.isfinite(e):
            raise _Unstable(f"energy grew {e / e0 - 1:.2g} at t = {s.t:.3g} s")
    try:
        tr = simulate(system, state, duration, dt, integrator, save_every=10**9, callback=watch)
    except ConvergenceError as err:
        return False, f"Newton failed at t = {err.time:.3g} s", np.nan
    except _Unstable as err:
        return False, str(err), np.nan
    steps = max(1, int(round(duration / dt)))
    return True, "ok", float(np.sum(tr.newton_iterations)) / steps


class _Unstable(RuntimeError):
    """The run's energy grew: the step is past the scheme's stability limit."""


def verlet_limit(card: Card, n_nodes: int, steps: int, bisections: int) -> tuple[float, float]:
    """Largest stable Verlet step by log bisection, s; returns (stable, unstable) bracket."""
    eq, system, state = _released(card, n_nodes)
    scheme = make_integrator("verlet")
    guess = min(explicit_limit(card, n_nodes), bending_limit(card, n_nodes))

    def ok(dt: float) -> bool:
        return _stable(system, state, eq.elastic_energy, scheme, dt, steps * dt, eq.beam)[0]
    lo, hi = 0.25 * guess, 4.0 * guess
    if not ok(lo):
        return np.nan, lo
    if ok(hi):
        return hi, np.nan
    for _ in range(bisections):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo, hi


def verlet_row(card: Card, n: int, steps: int, bisections: int) -> list:
    """One row of the Verlet table (a job of the executor): nodes, dl, the bracket, the two
    estimates, the ratios and the wall time, s."""
    t0 = time.perf_counter()
    lo, hi = verlet_limit(card, n, steps, bisections)
    axial, bend = explicit_limit(card, n), bending_limit(card, n)
    return [n, card.length / (n - 1), lo, hi, axial, bend, lo / axial, lo / min(axial, bend),
            time.perf_counter() - t0]


def ladder_rows(card: Card, name: str, mode: str, n: int, ladder: tuple[float, ...],
                duration: float) -> list[list]:
    """The ladder of steps of one integrator, Newton configuration and node count (a job of
    the executor): [name, mode, n, dt, stable, outcome, Newton per step, wall s] per step."""
    eq, system, state = _released(card, n)
    spec = NEWTON[mode]
    rows = []
    for dt in ladder:
        scheme = make_integrator(name, spec["options"], spec["max_halvings"])
        t0 = time.perf_counter()
        stable, what, newton = _stable(system, state, eq.elastic_energy, scheme, dt, duration,
                                       eq.beam)
        rows.append([name, mode, n, dt, stable, what, newton, time.perf_counter() - t0])
    return rows


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with the stability maps at ``level``."""
    card = card or Card.poker()
    cfg = SETTINGS[level]
    rows = executor.map_jobs(verlet_row, [(card, n, cfg["verlet_steps"], cfg["bisections"])
                                          for n in cfg["verlet_nodes"]], "verlet limit",
                             cost=[float(n) for n in cfg["verlet_nodes"]])
    section.add_table(
        "verlet_limit", "Largest stable Verlet step (bisection) against dl sqrt(rho/E)",
        ["nodes", "dl_m", "dt_stable_s", "dt_unstable_s", "dl_sqrt_rho_over_E_s",
         "bending_limit_s", "stable_over_axial_limit", "stable_over_min_limit", "wall_s"], rows)
    ratios = [(r[7], r[0]) for r in rows]
    low, high = min(ratios), max(ratios)
    section.checks.append(tolerances.check(
        "stability.min_verlet_limit_ratio",
        f"measured limit / min(axial, bending) estimate, lowest at {low[1]} nodes", low[0]))
    section.checks.append(tolerances.check(
        "stability.max_verlet_limit_ratio",
        f"measured limit / min(axial, bending) estimate, highest at {high[1]} nodes", high[0]))
    verlet_at = {r[0]: r[2] for r in rows}

    jobs = [(name, mode, n) for name in IMPLICIT for mode in NEWTON for n in cfg["implicit_nodes"]]
    ladders = executor.map_jobs(ladder_rows, [(card, name, mode, n, tuple(cfg["ladder"]),
                                               cfg["duration"]) for name, mode, n in jobs],
                                "implicit ladder", cost=[float(n) for _, _, n in jobs])
    grid = [r for rows_of_job in ladders for r in rows_of_job]
    largest = {}
    for job, rows_of_job in zip(jobs, ladders):
        good = np.nan
        for dt, stable in sorted((r[3], r[4]) for r in rows_of_job):  # stop at the first failure
            if not stable:
                break
            good = dt
        largest[job] = good
    section.add_table("implicit_stability", "Implicit schemes over a ladder of steps "
                      f"({cfg['duration'] * 1e3:g} ms after release from end_ratio {END_RATIO})",
                      ["integrator", "newton", "nodes", "dt_s", "stable", "outcome",
                       "newton_per_step", "wall_s"], grid)
    summary = [[name, mode, n, largest[(name, mode, n)], verlet_at.get(n, np.nan),
                largest[(name, mode, n)] / explicit_limit(card, n)]
               for name, mode, n in jobs]
    section.add_table("largest_stable_dt", "Largest stable step (every smaller ladder step "
                      "also worked)", ["integrator", "newton", "nodes", "largest_stable_dt_s",
                                       "verlet_limit_s", "over_dl_sqrt_rho_over_E"], summary)
    robust = [(r[5], f"{r[0]} ({r[2]} nodes)") for r in summary
              if r[1] == "default" and r[0] in ("implicit-euler", "energy-midpoint", "bdf2")]
    worst = min(robust, key=lambda t: t[0] if np.isfinite(t[0]) else -np.inf)
    section.checks.append(tolerances.check(
        "stability.min_implicit_dt_over_explicit_limit",
        f"default Newton, worst of implicit-euler, energy-midpoint, bdf2: {worst[1]}",
        worst[0] if np.isfinite(worst[0]) else 0.0))
    section.text.append(
        f"Verlet: bisection ({cfg['bisections']} halvings of the log bracket) on runs of "
        f"{cfg['verlet_steps']} steps from the buckled card (end_ratio {END_RATIO}); unstable "
        f"when the energy grows by {ENERGY_GROWTH:.0%} or the step diverges. Implicit: "
        f"ladder {', '.join(f'{d:g}' for d in cfg['ladder'])} s over {cfg['duration'] * 1e3:g} "
        "ms; Newton default (line search, 6 halvings), without line search, without halving, "
        "and bare (full steps, no halving).")
    _figure(section, card, rows, summary, grid, cfg)


def _figure(section: Section, card: Card, verlet_rows: list, summary: list, grid: list,
            cfg: dict) -> None:
    fig, axes = plotting.new_figure(2, 1, width=7.0, height=5.2)
    ax = axes[0, 0]
    nodes = np.array([r[0] for r in verlet_rows])
    n_fine = np.geomspace(min(nodes.min(), min(cfg["implicit_nodes"])),
                          max(nodes.max(), max(cfg["implicit_nodes"])), 100)
    ax.loglog(n_fine, [explicit_limit(card, int(round(n))) for n in n_fine], color="0.6", lw=3,
              label="dl sqrt(rho/E)")
    ax.loglog(n_fine, [bending_limit(card, int(round(n))) for n in n_fine], "k-.", lw=0.9,
              label="bending limit dl^2 sqrt(12 rho/E)/(2h)")
    ax.loglog(nodes, [r[2] for r in verlet_rows], "ko-", ms=4, label="verlet (bisection)")
    colors = {"implicit-euler": "C0", "implicit-midpoint": "C1", "energy-midpoint": "C2",
              "bdf2": "C3", "invariant-euler": "C5"}
    styles = {"default": ("s", "-"), "no-line-search": ("^", "--"), "no-halving": ("v", "-."),
              "bare": ("o", ":")}
    k = 0
    for name, c in colors.items():
        for mode, (marker, style) in styles.items():
            pts = [(r[2], r[3]) for r in summary if r[0] == name and r[1] == mode]
            a = np.array(pts, float)
            # lines that coincide are drawn 4% apart, or most would hide behind one another
            ax.loglog(a[:, 0], a[:, 1] * 1.04**(k - 8), marker + style, color=c, ms=4, lw=0.9,
                      mfc="none", label=f"{name}, {mode}")
            k += 1
    ax.axhline(max(cfg["ladder"]), color="gray", lw=0.6)
    ax.set_xlabel("nodes")
    ax.set_ylabel("largest stable dt, s")
    ax.set_title("largest stable step (implicit: offset 4% apart to stay visible)", fontsize=9)
    ax.legend(fontsize=5.5, ncol=2, loc="upper left", bbox_to_anchor=(0.0, -0.14))
    ax = axes[0, 1]
    labels = []
    ladder = sorted(cfg["ladder"])
    rows_keys = sorted({(r[0], r[1], r[2]) for r in grid}, key=lambda k: (k[0], k[1], k[2]))
    img = np.full((len(rows_keys), len(ladder)), np.nan)
    for r in grid:
        i = rows_keys.index((r[0], r[1], r[2]))
        j = ladder.index(r[3])
        img[i, j] = 1.0 if r[4] else (0.0 if "Newton" in r[5] else 0.5)
    for key in rows_keys:
        labels.append(f"{key[0]} {key[1]} N={key[2]}")
    from matplotlib.colors import ListedColormap
    ax.imshow(img, cmap=ListedColormap(["#d62728", "#ff7f0e", "#2ca02c"]), vmin=0, vmax=1,
              aspect="auto")
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels, fontsize=5.5)
    ax.set_xticks(range(len(ladder)))
    ax.set_xticklabels([f"{d:g}" for d in ladder], rotation=60, fontsize=6)
    ax.set_xlabel("dt, s")
    ax.set_title("green: ok, orange: energy blow-up, red: Newton failed", fontsize=8)
    path = plotting.save(fig, section.out_dir / "stability.png")
    section.add_figure(path, "Where methods fail: largest stable step against node count "
                             "(Verlet against dl sqrt(rho/E)) and the outcome of every "
                             "implicit run.")
