"""Convergence by node count: debspring's error against closed forms as the card is refined.

Each quantity maps a node count to one or more relative errors (series). The fitted order
is the least-squares slope of log(error) against log(dl), dl = L / (N - 1), over the
asymptotic range: from the coarsest mesh up to the first refinement whose local order
log(e_i / e_{i+1}) / log(dl_i / dl_{i+1}) falls below :data:`ASYMPTOTIC_LOCAL_ORDER`.
Points past it sit on a floor that is not discretisation error: debspring's card stretches
(axial strain P / EA ~ 1e-5) while the closed-form elastica is inextensible, and the
eigen-solves of fine chains lose digits to the condition number ~ N^4. Those points are
still tabulated and drawn (hollow), only not fitted; a first-order method cannot pass,
since its very first local order is ~1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from debspring import Card, buckle, cantilever, frequencies
from reference_fem import analytic

from . import executor, plotting
from .results import Section, write_csv
from .tolerances import Tolerances

#: A refinement step counts as asymptotic while its local order stays at least this: three
#: quarters of the nominal second order of debspring's discrete curvature.
ASYMPTOTIC_LOCAL_ORDER = 1.5
#: End ratio of the buckling quantities: a strongly bent card (end slope ~ 72 deg).
BUCKLE_END_RATIO = 0.6
#: Cantilever load parameter F L^2 / EI (Bisshopp & Drucker 1945: tip deflection 0.3017 L).
CANTILEVER_LOAD = 1.0

SETTINGS = {
    "quick": dict(nodes=(11, 21, 41, 81)),
    "full": dict(nodes=(11, 21, 41, 81, 161, 321, 641)),
}


def _buckle(card: Card, n: int) -> dict[str, float]:
    eq = buckle(card, n, BUCKLE_END_RATIO)
    sol = analytic.elastica_solution(BUCKLE_END_RATIO)
    shape = analytic.elastica_shape(card, BUCKLE_END_RATIO, eq.beam.arclength)
    return {"shape": float(np.max(np.linalg.norm(eq.positions - shape, axis=1))) / card.length,
            "force": abs(eq.axial_force / sol.axial_force(card) - 1.0),
            "energy": abs(eq.bending_energy / sol.bending_energy(card) - 1.0)}


def _frequency(support: str) -> Callable[[Card, int], dict[str, float]]:
    def errors(card: Card, n: int) -> dict[str, float]:
        f = frequencies(card, n, support, 3)
        ref = analytic.beam_frequencies(card, support, 3)
        return {f"mode {k + 1}": abs(f[k] / ref[k] - 1.0) for k in range(3)}
    return errors


def _cantilever(card: Card, n: int) -> dict[str, float]:
    force = CANTILEVER_LOAD * card.EI / card.length**2
    eq = cantilever(card, n, (0.0, -force))
    tip = analytic.cantilever_tip(CANTILEVER_LOAD)
    return {"tip deflection": abs(-eq.positions[-1, 1] / card.length / tip.deflection - 1.0)}


@dataclass(frozen=True)
class Quantity:
    """A convergence quantity: its errors at a node count, and what they are measured against."""

    name: str
    reference: str
    errors: Callable[[Card, int], dict[str, float]]
    series: tuple[str, ...] | None = None  # which series of a shared evaluation


QUANTITIES: dict[str, Quantity] = {
    "buckle-shape": Quantity("buckle-shape", f"max node distance / L to the closed-form "
                             f"elastica, end_ratio {BUCKLE_END_RATIO}", _buckle, ("shape",)),
    "buckle-force": Quantity("buckle-force", "relative end-load error, (2K/pi)^2 pi^2 EI/L^2",
                             _buckle, ("force",)),
    "buckle-energy": Quantity("buckle-energy", "relative bending-energy error, "
                              "8 EI K (E - (1-m) K) / L", _buckle, ("energy",)),
    "frequency-free": Quantity("frequency-free", "relative error of modes 1-3, free-free "
                               "beam closed form", _frequency("free")),
    "frequency-clamped-free": Quantity("frequency-clamped-free", "relative error of modes 1-3, "
                                       "clamped-free closed form", _frequency("clamped-free")),
    "frequency-pinned": Quantity("frequency-pinned", "relative error of modes 1-3, "
                                 "pinned-pinned closed form", _frequency("pinned")),
    "cantilever-tip": Quantity("cantilever-tip", f"relative tip-deflection error, dead load "
                               f"F L^2/EI = {CANTILEVER_LOAD:g} (Bisshopp & Drucker 1945)",
                               _cantilever),
}


def fit_order(dl: np.ndarray, err: np.ndarray) -> tuple[float, np.ndarray]:
    """Fitted order and the mask of points used (the asymptotic range, see module doc).

    Returns NaN when fewer than three points are in the range.
    """
    dl, err = np.asarray(dl, float), np.asarray(err, float)
    used = np.zeros(len(dl), bool)
    if len(dl) == 0 or not np.isfinite(err[0]) or err[0] <= 0:
        return float("nan"), used
    used[0] = True
    for i in range(1, len(dl)):
        if not (np.isfinite(err[i]) and err[i] > 0):
            break
        local = np.log(err[i - 1] / err[i]) / np.log(dl[i - 1] / dl[i])
        if local < ASYMPTOTIC_LOCAL_ORDER:
            break
        used[i] = True
    if used.sum() < 3:
        return float("nan"), used
    slope = np.polyfit(np.log(dl[used]), np.log(err[used]), 1)[0]
    return float(slope), used


@dataclass
class Study:
    """Errors of one quantity over node counts, with fitted orders per series."""

    quantity: Quantity
    nodes: list[int]
    dl: np.ndarray
    errors: dict[str, np.ndarray]
    wall_time: np.ndarray
    orders: dict[str, float] = field(default_factory=dict)
    used: dict[str, np.ndarray] = field(default_factory=dict)

    def rows(self) -> list[list]:
        """Table rows: nodes, dl, one error column per series, wall time."""
        return [[n, float(self.dl[i])] + [float(self.errors[s][i]) for s in self.errors]
                + [float(self.wall_time[i])] for i, n in enumerate(self.nodes)]

    def columns(self) -> list[str]:
        """Column names matching :meth:`rows`."""
        return ["nodes", "dl_m"] + [f"err_{s.replace(' ', '_')}" for s in self.errors] + \
            ["wall_s"]


def evaluate(name: str, card: Card, n: int) -> tuple[dict[str, float], float]:
    """One node count of quantity ``name``: its errors by series, and the wall time, s.

    A job of its own: the studies run these on the active executor
    (:mod:`validation.executor`).
    """
    q = QUANTITIES[name]
    t0 = time.perf_counter()
    e = q.errors(card, n)
    wall = time.perf_counter() - t0
    return {k: v for k, v in e.items() if q.series is None or k in q.series}, wall


def run_studies(names: list[str], nodes: list[int], card: Card | None = None,
                progress: bool = False) -> list[Study]:
    """:func:`run_study` of several quantities, every (quantity, node count) one job of the
    active executor (the finest first)."""
    for name in names:
        if name not in QUANTITIES:
            raise ValueError(f"quantity must be one of {', '.join(QUANTITIES)}, got {name!r}")
    nodes = [int(n) for n in nodes]
    if len(nodes) < 2 or any(n < 5 for n in nodes):
        raise ValueError(f"nodes must be at least two node counts >= 5, got {nodes}")
    nodes = sorted(set(nodes))
    card = card or Card.poker()
    jobs = [(name, card, n) for name in names for n in nodes]
    done = executor.map_jobs(evaluate, jobs, "convergence" if progress else None,
                             cost=[float(n) for _, _, n in jobs])
    studies = []
    for k, name in enumerate(names):
        per_node = [e for e, _ in done[k * len(nodes):(k + 1) * len(nodes)]]
        times = [w for _, w in done[k * len(nodes):(k + 1) * len(nodes)]]
        series = list(per_node[0])
        dl = np.array([card.length / (n - 1) for n in nodes])
        study = Study(QUANTITIES[name], nodes, dl,
                      {s: np.array([e[s] for e in per_node]) for s in series}, np.array(times))
        for s, err in study.errors.items():
            study.orders[s], study.used[s] = fit_order(dl, err)
        studies.append(study)
    return studies


def run_study(name: str, nodes: list[int], card: Card | None = None,
              progress: bool = False) -> Study:
    """Evaluate quantity ``name`` (one of :data:`QUANTITIES`) at each node count.

    Raises
    ------
    ValueError
        For an unknown quantity or a node count below 5.
    """
    return run_studies([name], nodes, card, progress)[0]


def write_study(study: Study, out_dir: Path) -> tuple[Path, Path]:
    """CSV table and log-log PNG of a study; returns their paths."""
    out_dir = Path(out_dir)
    stem = f"convergence_{study.quantity.name}"
    csv_path = out_dir / f"{stem}.csv"
    write_csv(csv_path, study.columns(), study.rows())
    fig, axes = plotting.new_figure(1, 1)
    plot_study(axes[0, 0], study)
    png = plotting.save(fig, out_dir / f"{stem}.png")
    return csv_path, png


def plot_study(ax, study: Study) -> None:
    """Draw errors against dl on log-log axes, fitted lines, unfitted points hollow."""
    for k, (s, err) in enumerate(study.errors.items()):
        color = f"C{k}"
        used = study.used[s]
        pos = err > 0
        ax.loglog(study.dl[used & pos], err[used & pos], "o", color=color,
                  label=f"{s}: order {study.orders[s]:.2f}")
        ax.loglog(study.dl[~used & pos], err[~used & pos], "o", mfc="none", color=color)
        ax.loglog(study.dl[pos], err[pos], "-", color=color, lw=0.6)
        if np.isfinite(study.orders[s]):
            x = study.dl[used]
            c = np.polyfit(np.log(x), np.log(err[used]), 1)
            ax.loglog(x, np.exp(np.polyval(c, np.log(x))), "--", color=color, lw=0.8)
    from matplotlib.ticker import NullFormatter
    ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels of a short decade overlap
    ax.set_xlabel("dl = L / (N - 1), m")
    ax.set_ylabel("error")
    ax.set_title(f"{study.quantity.name}\n{study.quantity.reference}", fontsize=8)
    ax.legend(fontsize=7)


def format_table(study: Study) -> str:
    """Plain-text table of a study for the terminal."""
    cols = study.columns()
    lines = ["  ".join(f"{c:>16s}" for c in cols)]
    for row in study.rows():
        lines.append("  ".join(f"{v:>16d}" if isinstance(v, int) else f"{v:>16.6e}" for v in row))
    for s, p in study.orders.items():
        n_used = int(study.used[s].sum())
        lines.append(f"fitted order ({s}): {p:.3f} over the {n_used} coarsest node counts")
    return "\n".join(lines)


def run(section: Section, level: str, tolerances: Tolerances, card: Card | None = None) -> None:
    """Fill ``section`` with every quantity's convergence study at ``level``."""
    nodes = list(SETTINGS[level]["nodes"])
    section.text.append(
        f"Node counts {', '.join(map(str, nodes))} on the poker card. The fitted order is the "
        "least-squares slope on log-log axes over the asymptotic range (local order >= "
        f"{ASYMPTOTIC_LOCAL_ORDER}); hollow points lie on a floor that is not discretisation "
        "error (the card's axial strain P/EA ~ 1e-5 against the inextensible closed form, or "
        "round-off of eigen-solves with condition ~ N^4) and are not fitted.")
    summary = []
    studies = run_studies(list(QUANTITIES), nodes, card, progress=True)
    fig, axes = plotting.new_figure(4, 2, width=4.6, height=4.0)
    for ax, study in zip(axes.ravel(), studies):
        csv_path, png = write_study(study, section.out_dir)
        section.add_table(f"convergence_{study.quantity.name}",
                          f"{study.quantity.name}: {study.quantity.reference}",
                          study.columns(), study.rows())
        plot_study(ax, study)
        for s, p in study.orders.items():
            summary.append([study.quantity.name, s, p, int(study.used[s].sum()),
                            float(study.errors[s][0]), float(study.errors[s][-1])])
            section.checks.append(tolerances.check(
                "convergence.min_fitted_order", f"{study.quantity.name} {s}, nodes "
                f"{nodes[0]}..{nodes[-1]} ({int(study.used[s].sum())} fitted)", p))
    for ax in axes.ravel()[len(studies):]:
        ax.set_visible(False)
    path = plotting.save(fig, section.out_dir / "convergence_all.png")
    section.add_figure(path, "Convergence by node count, every quantity (log-log; dashed: fit).")
    section.add_table("convergence_orders", "Fitted orders",
                      ["quantity", "series", "fitted_order", "points_fitted",
                       f"err_at_{nodes[0]}_nodes", f"err_at_{nodes[-1]}_nodes"], summary)
