"""Scene convergence: card 1 of a scene by node count and by step, with error bars.

``python -m validation scene-convergence [SCENE] --out DIR`` and section 7 of the report.
Card 1 runs alone (``deck.n_cards = 1``) on the node ladder N = 13, 25, 49, 97 (dl halved
per level, at the scene's steps) and on the step ladder dt0, dt0/2, dt0/4 (release.dt and
flight.dt together, at the scene's node count); :mod:`debspring.resolution` runs them and
:mod:`debspring.richardson` fits the orders, the Richardson limits and the error at each
level. The same scene is then run from perturbed starts (the hand's sideways pulse
``hand.perturbation_force`` scaled by a few percent, ``hand.tilt`` moved by 0.01 deg): the
spread of each observable over those starts is what no resolution can remove. An order is
claimed only where the ladder shows one and its last change is more than twice that spread.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from debspring import Scene, load_scene
from debspring import resolution as res
from debspring.richardson import Extrapolation

from . import plotting
from .results import Section, write_csv
from .tolerances import Tolerances

#: Ladders (levels of debspring.resolution) and perturbed starts of each level: the quick
#: level (CI) drops the 97-node run; full is the issue's ladder.
SETTINGS = {
    "quick": dict(node_levels=(-1, 0, 1), dt_levels=(0, 1, 2), forces=(0.98, 1.02), tilts=()),
    "full": dict(node_levels=(-1, 0, 1, 2), dt_levels=(0, 1, 2),
                 forces=(0.98, 0.99, 1.01, 1.02), tilts=(-0.01, 0.01)),
}
#: Units of each observable for the tables.
UNITS = {"phase1_end_load_N": "N", "phase1_mid_deflection_m": "m", "release_time_s": "s",
         "ejection_speed_m_s": "m/s", "ejection_angle_deg": "deg", "first_ground_time_s": "s",
         "first_ground_x_m": "m", "rest_x_m": "m"}
#: A ladder's last change must exceed this many times the perturbed-start spread for an
#: order to be claimed: below it the changes are the start's noise, not discretisation.
SPREAD_FACTOR = 2.0


@dataclass
class SceneConvergence:
    """A study with the spread of each observable over perturbed starts."""

    study: res.Study
    spread: dict[str, float]           # max - min over the base and perturbed starts
    perturbed: list[tuple[str, dict[str, float]]]
    wall_time: float

    def claimed(self, ext: Extrapolation, name: str) -> float:
        """The ladder's order if it is claimed (see module doc), else NaN."""
        last = abs(ext.values[-1] - ext.values[-2])
        if not ext.has_order or not math.isfinite(ext.order):
            return math.nan
        return ext.order if last > SPREAD_FACTOR * self.spread[name] else math.nan


def run_scene_convergence(scene: Scene, level: str = "full", progress: bool = False) -> SceneConvergence:
    """The study of ``scene`` at ``level`` (see :data:`SETTINGS`) with its perturbed starts."""
    if level not in SETTINGS:
        raise ValueError(f"level must be one of {', '.join(SETTINGS)}, got {level!r}")
    cfg = SETTINGS[level]
    t0 = time.perf_counter()
    study = res.run_study(scene, cfg["node_levels"], cfg["dt_levels"], progress=progress)
    one = scene.replace(deck={"n_cards": 1}, output={"render": False, "progress": False})
    h = scene.hand
    starts = [(f"perturbation_force x {f:g}", one.replace(hand={"perturbation_force": f * h.perturbation_force}))
              for f in cfg["forces"]]
    starts += [(f"tilt {h.tilt + d:+g} deg", one.replace(hand={"tilt": h.tilt + d})) for d in cfg["tilts"]]
    perturbed = []
    for label, sc in starts:
        values, wall = res._one_run(sc)
        perturbed.append((label, values))
        if progress:
            print(f"[study] {label}: {wall:.1f} s", flush=True)
    i0 = study.nodes.index(study.base_nodes)
    spread = {}
    for o in res.OBSERVABLES:
        vals = np.array([study.node_values[o][i0]] + [v[o] for _, v in perturbed])
        spread[o] = float(np.ptp(vals)) if np.all(np.isfinite(vals)) else math.nan
    return SceneConvergence(study, spread, perturbed, time.perf_counter() - t0)


def order_rows(sc: SceneConvergence) -> list[list]:
    """Per observable: ladder orders (claimed or NaN), limits, errors at the scene's
    resolution, the perturbed-start spread."""
    st = sc.study
    i0 = st.nodes.index(st.base_nodes)
    rows = []
    for o in res.OBSERVABLES:
        en, ed = st.node_extrapolation(o), st.dt_extrapolation(o)
        notes = [f"{name}: " + (e.note if not (e.has_order and math.isnan(sc.claimed(e, o)))
                                else "the last change is within the start's spread: no order claimed")
                 for name, e in (("nodes", en), ("steps", ed))]
        rows.append([o, UNITS[o], en.values[i0], sc.claimed(en, o), en.limit, en.errors[i0],
                     sc.claimed(ed, o), ed.limit, ed.errors[0], en.errors[i0] + ed.errors[0],
                     sc.spread[o], "; ".join(notes)])
    return rows


ORDER_COLUMNS = ["observable", "unit", "value", "order_nodes", "limit_nodes", "error_nodes",
                 "order_steps", "limit_steps", "error_steps", "error_at_scene_resolution",
                 "spread_perturbed_starts", "notes"]


def ladder_rows(sc: SceneConvergence, which: str) -> tuple[list[str], list[list]]:
    """Columns and rows of one ladder: resolution, each value, its error estimate, wall."""
    st = sc.study
    if which == "nodes":
        cols = ["nodes", "dl_m"]
        res_cols = [[n, st.parameters["card"]["length"] / (n - 1)] for n in st.nodes]
        values, walls, ext = st.node_values, st.node_wall, st.node_extrapolation
    else:
        cols = ["dt_factor", "release_dt_s", "flight_dt_s"]
        res_cols = [[f, f * st.base_release_dt, f * st.base_flight_dt] for f in st.dt_factors]
        values, walls, ext = st.dt_values, st.dt_wall, st.dt_extrapolation
    cols += [c for o in res.OBSERVABLES for c in (o, f"err_{o}")] + ["wall_s"]
    rows = []
    for i, r in enumerate(res_cols):
        row = list(r)
        for o in res.OBSERVABLES:
            row += [values[o][i], ext(o).errors[i]]
        rows.append(row + [walls[i]])
    return cols, rows


def plot(sc: SceneConvergence, path: Path) -> Path:
    """Log-log chart per observable: the change over each refinement, relative to the value,
    against the finer level's dl/dl0 or dt/dt0; dashed: the perturbed-start spread."""
    st = sc.study
    fig, axes = plotting.new_figure(4, 2, width=3.6, height=3.0)
    i0 = st.nodes.index(st.base_nodes)
    h_nodes = np.array([(st.base_nodes - 1) / (n - 1) for n in st.nodes])
    h_steps = np.array(st.dt_factors)
    for ax, o in zip(axes.ravel(), res.OBSERVABLES):
        scale = abs(st.node_values[o][i0]) or 1.0
        for label, h, vals, ext, color in (
                ("nodes", h_nodes, st.node_values[o], st.node_extrapolation(o), "C0"),
                ("steps", h_steps, st.dt_values[o], st.dt_extrapolation(o), "C1")):
            change = np.abs(np.diff(np.asarray(vals, float))) / scale
            keep = change > 0
            p = sc.claimed(ext, o)
            tag = f"{label}: order {p:.2f}" if math.isfinite(p) else f"{label}: no order"
            if keep.any():
                ax.loglog(h[1:][keep], change[keep], "o-", color=color, label=tag)
            else:
                ax.plot([], [], "o-", color=color, label=f"{label}: no change")
        if sc.spread[o] > 0:
            ax.axhline(sc.spread[o] / scale, color="0.4", ls="--", lw=0.8, label="start spread")
        from matplotlib.ticker import NullFormatter
        ax.xaxis.set_minor_formatter(NullFormatter())   # minor labels of a short decade overlap
        ax.set_title(o, fontsize=8)
        ax.set_xlabel("dl/dl0 or dt/dt0 (finer level)", fontsize=7)
        ax.set_ylabel("|change| / value", fontsize=7)
        ax.legend(fontsize=6)
    return plotting.save(fig, path)


def write(sc: SceneConvergence, out: Path) -> list[Path]:
    """The CSV tables and the chart of a scene convergence study; returns their paths."""
    out = Path(out)
    paths = []
    for which in ("nodes", "steps"):
        cols, rows = ladder_rows(sc, which)
        paths.append(out / f"scene_convergence_{which}.csv")
        write_csv(paths[-1], cols, rows)
    paths.append(out / "scene_convergence_orders.csv")
    write_csv(paths[-1], ORDER_COLUMNS, order_rows(sc))
    paths.append(out / "scene_convergence_starts.csv")
    write_csv(paths[-1], ["start"] + list(res.OBSERVABLES),
              [[label] + [v[o] for o in res.OBSERVABLES] for label, v in sc.perturbed])
    paths.append(plot(sc, out / "scene_convergence.png"))
    return paths


def format_table(sc: SceneConvergence) -> str:
    """Plain-text summary for the terminal: value, orders, errors, spread per observable."""
    lines = [f"{'observable':26s} {'value':>12s} {'p_N':>6s} {'err_N':>9s} {'p_dt':>6s} "
             f"{'err_dt':>9s} {'spread':>9s}"]
    for r in order_rows(sc):
        p_n = f"{r[3]:.2f}" if math.isfinite(r[3]) else "-"
        p_t = f"{r[6]:.2f}" if math.isfinite(r[6]) else "-"
        lines.append(f"{r[0]:26s} {r[2]:12.6g} {p_n:>6s} {r[5]:9.2g} {p_t:>6s} {r[8]:9.2g} {r[10]:9.2g}")
    return "\n".join(lines)


def ejection_errors(sc: SceneConvergence) -> tuple[float, float]:
    """(relative speed error, angle error in rad) of card 1 at the scene's own resolution."""
    st = sc.study
    return res._ejection_errors(st, st.nodes.index(st.base_nodes), 0)


def run(section: Section, level: str, tolerances: Tolerances, scene: Scene | None = None) -> None:
    """Fill ``section`` with the default scene's convergence study at ``level``."""
    scene = scene or load_scene("default")
    sc = run_scene_convergence(scene, level)
    st = sc.study
    section.text.append(
        f"Card 1 of the {scene.name!r} scene alone, {st.base_nodes} nodes and release/flight "
        f"steps {st.base_release_dt:g}/{st.base_flight_dt:g} s, on the node ladder "
        f"{', '.join(map(str, st.nodes))} and the step ladder x {', '.join(f'{f:g}' for f in st.dt_factors)}, "
        f"and from {len(sc.perturbed)} perturbed starts ({sc.wall_time:.0f} s). Orders are "
        "Richardson's observed orders, claimed only where the differences keep their sign, "
        f"shrink and exceed {SPREAD_FACTOR:g}x the spread over the perturbed starts. Events "
        "(release, leaving the thumb, touching the floor) happen on whole steps, so the "
        "observables read at them carry an error of about one step's change, which does not "
        "shrink with the node count: those ladders stop at that floor and no order is claimed.")
    section.add_table("scene_convergence_orders", "Per observable: value at the scene's resolution, "
                      "orders, Richardson limits and errors by ladder, spread over perturbed starts",
                      ORDER_COLUMNS, order_rows(sc))
    for which in ("nodes", "steps"):
        cols, rows = ladder_rows(sc, which)
        section.add_table(f"scene_convergence_{which}", f"The {which} ladder", cols, rows)
    section.add_figure(plot(sc, section.out_dir / "scene_convergence.png"),
                       "Change of each observable over each refinement (log-log), by nodes and by steps.")
    speed, angle = ejection_errors(sc)
    case = f"{scene.name}, {st.base_nodes} nodes, dt {st.base_release_dt:g}/{st.base_flight_dt:g} s"
    section.checks.append(tolerances.check("scene_convergence.max_ejection_speed_rel_error", case, speed))
    section.checks.append(tolerances.check("scene_convergence.max_ejection_angle_error_rad", case, angle))
    mid = st.node_extrapolation("phase1_mid_deflection_m")
    section.checks.append(tolerances.check("scene_convergence.min_phase1_order_nodes",
                                           f"{case}: phase I mid-deflection", mid.order))
