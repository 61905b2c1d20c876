"""Cost of the scene's solves (issue 13): every Newton solve of a lone card and every
semismooth solve of the default scene, each taken both ways in one process: compiled
(:mod:`debspring.newton_kernel`, :mod:`debspring.semismooth_kernel`) and by the Python
iterations they replace.

The scene runs once; each solve is called with the compiled path and then with the
Python one, alternating call by call, so that the machine's drift falls on both alike,
and the scene goes on with the Python one's result. Per kind of solve: how many, their
total and median time both ways, the ratio, and whether the two agreed (the Newton solve
to the bit; the semismooth one in its outcome, iterations and active set, its iterates to
round-off: ``tests/test_semismooth_kernel.py``).

Run: ``python -m benchmarks.solve_cost [--scene NAME] [--out DIR]`` (about 30 s on the
default scene), or ``python -m benchmarks --only solves``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from debspring import newton_kernel, semismooth, semismooth_kernel, step_problem
from debspring.scene import load_scene
from debspring.spring import card_spring, semismooth_contact


def _timed(record: list, fn):
    t0 = time.perf_counter()
    out = fn()
    record.append(time.perf_counter() - t0)
    return out


def measure(scene_name: str = "default") -> dict:
    """Run the scene with every solve timed both ways; {kind: {"compiled": [s], "python":
    [s], "agree": bool}}."""
    times = {kind: {"compiled": [], "python": [], "agree": True}
             for kind in ("newton", "semismooth")}
    lone = step_problem.StepProblem.solve
    joint = semismooth.semismooth_solve

    def newton_both(self, options, start=None):
        rec = times["newton"]
        compiled, _ = _timed(rec["compiled"], lambda: lone(self, options, start))
        newton_kernel.ENABLED = False
        try:
            step, residual = _timed(rec["python"], lambda: lone(self, options, start))
        finally:
            newton_kernel.ENABLED = True
        if (compiled is None) != (step is None) or (step is not None and not np.array_equal(
                compiled.state.velocities, step.state.velocities)):
            rec["agree"] = False
        return step, residual

    def semismooth_both(problems, contacts, *args, **kwargs):
        rec = times["semismooth"]
        compiled = _timed(rec["compiled"], lambda: joint(problems, contacts, *args, **kwargs))
        semismooth_kernel.ENABLED = False
        try:
            python = _timed(rec["python"], lambda: joint(problems, contacts, *args, **kwargs))
        finally:
            semismooth_kernel.ENABLED = True
        if (compiled is None) != (python is None) or (python is not None and (
                compiled.iterations != python.iterations
                or not np.array_equal(compiled.active, python.active))):
            rec["agree"] = False
        return python

    step_problem.StepProblem.solve = newton_both
    semismooth_contact.semismooth_solve = semismooth_both
    try:
        card_spring(load_scene(scene_name).replace(output={"render": False, "progress": False}))
    finally:
        step_problem.StepProblem.solve = lone
        semismooth_contact.semismooth_solve = joint
    return times


def report(out: Path | None = None, scene_name: str = "default") -> dict:
    """Print the section (and write ``solve_cost.csv`` to ``out``)."""
    print(f"\n## The scene's solves, compiled against the Python iterations ({scene_name} scene)\n")
    if not (newton_kernel.available() and semismooth_kernel.available()):
        print("numba is not installed (or DEBSPRING_KERNELS=numpy): nothing is compiled")
        return {}
    times = measure(scene_name)
    print("| solve | calls | Python total | compiled total | median Python | median compiled "
          "| ratio of totals | agree |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for kind, rec in times.items():
        py, co = np.array(rec["python"]), np.array(rec["compiled"])
        if not len(py):
            continue
        ratio = py.sum() / co.sum()
        print(f"| {kind} | {len(py)} | {py.sum():.3f} s | {co.sum():.3f} s | "
              f"{1e6 * np.median(py):.0f} us | {1e6 * np.median(co):.0f} us | {ratio:.2f}x | "
              f"{'yes' if rec['agree'] else 'NO'} |")
        rows.append((kind, len(py), py.sum(), co.sum(), np.median(py), np.median(co), rec["agree"]))
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        with open(Path(out) / "solve_cost.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["solve", "calls", "python_total_s", "compiled_total_s", "python_median_s",
                        "compiled_median_s", "agree"])
            w.writerows(rows)
    return {"rows": rows}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.solve_cost", description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="default", help="scene name (default: default)")
    p.add_argument("--out", default=None, help="folder for solve_cost.csv")
    args = p.parse_args(argv)
    rows = report(args.out, args.scene).get("rows", [])
    return 0 if all(r[-1] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
