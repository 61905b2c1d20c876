"""Tables on stdout, CSV files, charts and the machine description of a benchmark run.

Everything printed is also written to ``summary.txt`` in the output folder, next to one
CSV per measurement, ``machine.json`` and the PNG charts.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .timing import fmt_time


class Report:
    """Collects the sections of one run.

    Parameters
    ----------
    out : Path
        Output folder (exists).
    machine : dict
        :func:`benchmarks.machine.describe`'s result.
    quick : bool
        Whether this is a ``--quick`` run (said in the header: its numbers are rougher).
    """

    def __init__(self, out: Path, machine: dict, quick: bool = False) -> None:
        self.out, self.machine, self.quick = out, machine, quick
        self.lines: list[str] = []
        self.verdicts: list[str] = []

    def say(self, line: str = "") -> None:
        print(line, flush=True)
        self.lines.append(line)

    def _csv(self, name: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
        with open(self.out / name, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)

    def header(self) -> None:
        from .machine import summary_lines
        self.say("debspring performance benchmarks (issue 6)" + ("  [--quick: rough numbers]" if self.quick else ""))
        self.say("BLAS pinned to one thread: OPENBLAS_NUM_THREADS=OMP_NUM_THREADS=MKL_NUM_THREADS=1 "
                 "set before numpy is imported")
        for line in summary_lines(self.machine):
            self.say("  " + line)
        (self.out / "machine.json").write_text(json.dumps(self.machine, indent=2), encoding="utf-8")
        self.say("All times are medians of repeated runs; ratios are measured in this run.")

    # ------------------------------------------------------------ items 1-2
    def scaling(self, rows) -> None:
        from .scaling import BUDGET_51, DT, SUPERLINEAR_LIMIT, fit_exponent, superlinear_factor
        self.say()
        self.say(f"[1-2] Scaling: released cantilever (1% L tip deflection), dt = {DT:g} s, "
                 "per iteration = advance() time / summed Newton iterations;")
        self.say("      assembly, solve = one residual+Jacobian assembly and one banded solve, timed "
                 "inside the integrator")
        self.say(f"  {'integrator':17s} {'nodes':>6s} {'per step':>10s} {'per iter':>10s} "
                 f"{'iter/step':>9s} {'assembly':>10s} {'solve':>10s} {'asm+solve':>10s} {'spread':>7s}")
        for r in rows:
            spread = (r.per_iteration.maximum - r.per_iteration.minimum) / r.per_iteration.median
            self.say(f"  {r.integrator:17s} {r.n_nodes:6d} {fmt_time(r.per_step.median):>10s} "
                     f"{fmt_time(r.per_iteration.median):>10s} {r.iterations_per_step:9.2f} "
                     f"{fmt_time(r.assembly):>10s} {fmt_time(r.solve):>10s} "
                     f"{fmt_time(r.kernel):>10s} {100 * spread:6.0f}%")
        self._csv("scaling.csv", ["integrator", "n_nodes", "per_step_s", "per_step_min_s",
                                  "per_step_max_s", "per_iteration_s", "per_iteration_min_s",
                                  "per_iteration_max_s", "iterations_per_step", "assembly_s",
                                  "solve_s", "assembly_plus_solve_s", "steps_per_block", "repeats"],
                  [[r.integrator, r.n_nodes, r.per_step.median, r.per_step.minimum,
                    r.per_step.maximum, r.per_iteration.median, r.per_iteration.minimum,
                    r.per_iteration.maximum, r.iterations_per_step, r.assembly, r.solve,
                    r.kernel, r.steps_timed, r.per_step.repeats] for r in rows])
        for name in dict.fromkeys(r.integrator for r in rows):
            sub = [r for r in rows if r.integrator == name]
            big = [r for r in sub if r.n_nodes >= 201]
            if len(big) >= 2:
                p_it = fit_exponent([r.n_nodes for r in big], [r.per_iteration.median for r in big])
                p_st = fit_exponent([r.n_nodes for r in big], [r.per_step.median for r in big])
                kern = [r for r in big if math.isfinite(r.kernel)]
                p_k = fit_exponent([r.n_nodes for r in kern], [r.kernel for r in kern]) \
                    if len(kern) >= 2 else float("nan")
                g = superlinear_factor(sub)
                ok = "PASS" if g <= SUPERLINEAR_LIMIT else "FAIL"
                self.say(f"  {name}: fitted exponent t ~ N^p over N >= 201: p = {p_it:.2f} per "
                         f"iteration, {p_st:.2f} per step, {p_k:.2f} assembly+solve")
                if math.isfinite(g):
                    self.say(f"  {name}: growth 201 -> 5001 nodes = {g:.2f} x linear "
                             f"(limit {SUPERLINEAR_LIMIT:g}x): {ok}")
                    self.verdicts.append(f"item 1 scaling ({name}): {g:.2f}x linear, {ok}")
            r51 = [r for r in sub if r.n_nodes == 51]
            if r51:
                r = r51[0]
                ok_k = "PASS" if r.kernel <= BUDGET_51 else "FAIL"
                ok_i = "PASS" if r.per_iteration.median <= BUDGET_51 else "FAIL"
                self.say(f"  {name}: at 51 nodes assembly+solve = {fmt_time(r.kernel)} ({ok_k}), "
                         f"whole step per iteration = {fmt_time(r.per_iteration.median)} ({ok_i}); "
                         f"budget {fmt_time(BUDGET_51)}")
                self.verdicts.append(f"item 2 per-iteration at 51 nodes ({name}): assembly+solve "
                                     f"{fmt_time(r.kernel)} {ok_k}; per iteration in use "
                                     f"{fmt_time(r.per_iteration.median)} {ok_i}")
        self._scaling_chart(rows)

    def _scaling_chart(self, rows) -> None:
        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for name in dict.fromkeys(r.integrator for r in rows):
            sub = [r for r in rows if r.integrator == name]
            n = np.array([r.n_nodes for r in sub])
            ax.loglog(n, [r.per_step.median for r in sub], "o-", label=f"{name}: per step")
            ax.loglog(n, [r.per_iteration.median for r in sub], "s--", label=f"{name}: per iteration")
            k = np.array([r.kernel for r in sub])
            if np.all(np.isfinite(k)):
                ax.loglog(n, k, "^:", label=f"{name}: assembly+solve")
        n_all = np.array(sorted({r.n_nodes for r in rows}), float)
        t0 = min(r.per_iteration.median for r in rows if r.n_nodes == n_all[-1])
        ax.loglog(n_all, t0 * n_all / n_all[-1], "k-", lw=0.8, alpha=0.5, label="O(N)")
        ax.set_xlabel("nodes N")
        ax.set_ylabel("wall time (s)")
        ax.set_title("debspring cost per step and per Newton iteration")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(self.out / "scaling.png", dpi=120)
        plt.close(fig)

    # ------------------------------------------------------------ item 4
    def dense(self, rows) -> None:
        from .dense_vs_banded import PY_DISMECH_51
        self.say()
        self.say("[4] Dense vs banded: the same debspring implicit-Euler step, Newton's linear solve "
                 "banded (LAPACK gbsv) or dense (numpy.linalg.solve), BLAS 1 thread")
        self.say(f"  {'nodes':>6s} {'banded/step':>12s} {'dense/step':>12s} {'ratio':>7s} "
                 f"{'banded/iter':>12s} {'dense/iter':>12s} {'ratio':>7s}")
        for r in rows:
            self.say(f"  {r.n_nodes:6d} {fmt_time(r.banded.per_step.median):>12s} "
                     f"{fmt_time(r.dense.per_step.median):>12s} {r.ratio_step:6.1f}x "
                     f"{fmt_time(r.banded.per_iteration.median):>12s} "
                     f"{fmt_time(r.dense.per_iteration.median):>12s} {r.ratio_iteration:6.1f}x")
            self.verdicts.append(f"item 4 dense/banded at {r.n_nodes} nodes: {r.ratio_step:.1f}x per step")
        r51 = [r for r in rows if r.n_nodes == 51]
        if r51:
            self.say(f"  py-dismech anchor (DESIGN.md sec. 6, not run here): {fmt_time(PY_DISMECH_51)} "
                     f"a step at 51 nodes = {PY_DISMECH_51 / r51[0].banded.per_step.median:.1f}x "
                     "debspring's banded step")
        self._csv("dense_vs_banded.csv",
                  ["n_nodes", "banded_per_step_s", "dense_per_step_s", "ratio_per_step",
                   "banded_per_iteration_s", "dense_per_iteration_s", "ratio_per_iteration",
                   "banded_iterations_per_step", "dense_iterations_per_step"],
                  [[r.n_nodes, r.banded.per_step.median, r.dense.per_step.median, r.ratio_step,
                    r.banded.per_iteration.median, r.dense.per_iteration.median,
                    r.ratio_iteration, r.banded.iterations_per_step,
                    r.dense.iterations_per_step] for r in rows])

    # ------------------------------------------------------------ item 3
    def pyelastica(self, comparisons, screened, available: bool) -> None:
        from .pyelastica_cantilever import DURATION
        self.say()
        self.say(f"[3] PyElastica side by side: poker-card cantilever released from a 1% L tip "
                 f"deflection, {DURATION:g} s simulated;")
        self.say("    error = max_t |tip_y - modal EB reference| / initial tip deflection, paths "
                 "Hermite-interpolated on a 10 us grid; wall = time-stepping loop only")
        if not available:
            self.say("  PyElastica is not installed (pip install '.[bench]'): debspring side only")
        self.say(f"  screened candidates ({len(screened)} runs, one each): error (wall)")
        for code, setting in dict.fromkeys((r.code, r.setting) for r in screened):
            sub = [r for r in screened if (r.code, r.setting) == (code, setting)]
            dts = sorted({r.dt for r in sub}, reverse=True)
            unit = "nodes" if code == "debspring" else "elem."
            prefix = f"    {code} {setting}, {unit} \\ dt:"
            self.say(prefix + "".join(f"{dt:>17.3g}" for dt in dts))
            for res in sorted({r.resolution for r in sub}):
                cells = []
                for dt in dts:
                    hit = [r for r in sub if r.resolution == res and r.dt == dt]
                    if not hit:
                        cells.append(f"{'':>17s}")
                        continue
                    r = hit[0]
                    err = f"{100 * r.error:.2f}%" if r.stable else "diverged"
                    cells.append(f"{err + ' (' + fmt_time(r.wall.median) + ')':>17s}")
                self.say(f"      {res:5d}".ljust(len(prefix)) + "".join(cells))
        self._csv("pyelastica_screening.csv",
                  ["code", "setting", "resolution", "dt_s", "steps", "error", "wall_s"],
                  [[r.code, r.setting, r.resolution, r.dt, r.steps, r.error, r.wall.median]
                   for r in screened])
        self.say("  PyElastica 'rotary inertia x0.5': the round section's rotary inertia halved (still "
                 "~100x the card's); at x1 it is a Rayleigh beam and its error stalls near 1.1%")
        self.say("  fastest within each tolerance, re-timed (res = nodes for debspring, elements "
                 "for PyElastica; at 2% PyElastica keeps the unmodified round section):")
        self.say(f"    {'tol':>4s} {'code':10s} {'setting':26s} {'res':>4s} {'dt (s)':>9s} "
                 f"{'steps':>7s} {'error':>8s} {'wall':>9s} {'runs':>4s}")
        rows = []
        for c in comparisons:
            for r in (c.debspring, c.pyelastica):
                if r is None:
                    continue
                self.say(f"    {100 * c.tolerance:3.0f}% {r.code:10s} {r.setting:26s} "
                         f"{r.resolution:4d} {r.dt:9.3g} {r.steps:7d} {100 * r.error:7.3f}% "
                         f"{fmt_time(r.wall.median):>9s} {r.wall.repeats:4d}")
                rows.append([c.tolerance, r.code, r.setting, r.resolution, r.dt, r.steps, r.error,
                             r.wall.median, r.wall.minimum, r.wall.maximum, r.wall.repeats])
            if math.isfinite(c.ratio):
                ok = "PASS" if c.ratio >= 10.0 else "FAIL"
                self.say(f"    {100 * c.tolerance:3.0f}%: PyElastica {fmt_time(c.pyelastica.wall.median)}"
                         f" / debspring {fmt_time(c.debspring.wall.median)} = {c.ratio:.1f}x "
                         f"(target >= 10x): {ok}")
                which = c.pyelastica.setting
                self.verdicts.append(f"item 3 PyElastica/debspring at {100 * c.tolerance:.0f}% "
                                     f"(PyElastica {which}): {c.ratio:.1f}x, {ok}")
            else:
                missing = [n for n, r in (("debspring", c.debspring), ("PyElastica", c.pyelastica))
                           if r is None]
                self.say(f"    {100 * c.tolerance:3.0f}%: no candidate of {', '.join(missing)} "
                         "within tolerance")
        self._csv("pyelastica_comparison.csv",
                  ["tolerance", "code", "setting", "resolution", "dt_s", "steps", "error",
                   "wall_s", "wall_min_s", "wall_max_s", "repeats"], rows)
        self._tip_chart(comparisons)

    def _tip_chart(self, comparisons) -> None:
        from .pyelastica_cantilever import DURATION, reference
        ref = reference()
        grid = np.linspace(0.0, DURATION, 2001)
        plt = _pyplot()
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True)
        w0 = ref.tip_deflection
        ax.plot(grid, ref.tip(grid) / w0, "k-", lw=1.2, label="modal EB reference")
        seen, table = set(), {"t_s": grid, "reference_m": ref.tip(grid)}
        for c in comparisons:
            for r in (c.debspring, c.pyelastica):
                if r is None or (r.code, r.setting, r.resolution, r.dt) in seen:
                    continue
                seen.add((r.code, r.setting, r.resolution, r.dt))
                label = f"{r.code} {r.setting}, {r.resolution}, dt {r.dt:.3g} s"
                path = np.interp(grid, r.times, r.tip)
                ax.plot(grid, path / w0, lw=0.9, label=label)
                ax2.plot(grid, 100 * (path - ref.tip(grid)) / w0, lw=0.8, label=label)
                table[f"{r.code}_{r.setting}_{r.resolution}_{r.dt:.3g}_m".replace(" ", "-")] = path
        ax.set_ylabel("tip y / w0")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        ax2.set_ylabel("error (% of w0)")
        ax2.set_xlabel("t (s)")
        ax2.grid(alpha=0.3)
        ax.set_title("released cantilever: tip paths")
        fig.tight_layout()
        fig.savefig(self.out / "tip_paths.png", dpi=120)
        plt.close(fig)
        self._csv("tip_paths.csv", list(table), np.column_stack(list(table.values())).tolist())

    # ------------------------------------------------------------ item 5
    def scenes(self, rows) -> None:
        from .scenes import TARGETS
        self.say()
        self.say("[5] Scenes: wall time with rendering off")
        for r in rows:
            if r.wall is None:
                self.say(f"  {r.name:20s} {r.note}")
                continue
            line = f"  {r.name:20s} {fmt_time(r.wall.median):>9s} (median of {r.wall.repeats})"
            verdicts = []
            for target, issue, inclusive in TARGETS.get(r.n_cards, ()):
                met = r.wall.median <= target if inclusive else r.wall.median < target
                verdicts.append(f"{issue} {'<=' if inclusive else '<'} {target:g} s: "
                                f"{'PASS' if met else 'FAIL'}")
            if verdicts:
                line += "  target " + ", ".join(verdicts)
                self.verdicts.append(f"item 5 {r.name}: {r.wall.median:.1f} s "
                                     + ", ".join(verdicts))
            self.say(line + (f"  {r.note}" if r.note else ""))
        self._csv("scenes.csv", ["scene", "n_cards", "wall_s", "repeats", "note"],
                  [[r.name, r.n_cards, "" if r.wall is None else r.wall.median,
                    0 if r.wall is None else r.wall.repeats, r.note] for r in rows])

    def finish(self) -> None:
        if self.verdicts:
            self.say()
            self.say("Summary against the issue's targets:")
            for v in self.verdicts:
                self.say("  " + v)
        self.say()
        self.say(f"CSV, PNG and machine.json written to {self.out}/")
        (self.out / "summary.txt").write_text("\n".join(self.lines) + "\n", encoding="utf-8")


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
