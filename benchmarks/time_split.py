"""Where a scene's wall time goes (issue 13): numba's loading of the compiled kernels, the
time inside them, and the Python around them, by kind of cluster step.

The scene runs once, in this process, with every call of a compiled kernel from Python
timed (numba's ``Dispatcher.__call__``; a kernel's calls of other kernels are inside its
own time) and the first calls' loading (``Dispatcher._compile_for_args``: numba's start
and each kernel's cache load, or its compilation where the cache is cold) counted apart.
The cluster steps (``ClusterStep.take``) are timed by the phases of their cards
("held+release": the released card and the held card it pushes), and phase I (the
bend) by itself. What is left of the wall time when loading and kernels are taken away
is the glue: NumPy calls on a card's 25 nodes, the contact sets, the books, the
bookkeeping of the passes. The loading plus the kernels is what an engine compiled
whole would still pay: the floor under the scene's wall time on this machine.

The pieces of a cluster step (:data:`PIECES`: the obstacles' contact sets, the semismooth
solve, the card-card candidates, the plastic reset, the books and checks) are timed the
same way, each with the kernel time inside it, as shares of the cluster steps. Pieces may
hold one another (``ClusterStep._accept`` holds ``Books.obstacle_work``).

Run: ``python -m benchmarks.time_split [--scene NAME] [--out DIR]`` in a fresh process
(about 10 s on the default scene; the loading is that of a first run), or
``python -m benchmarks --only split``.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from contextlib import contextmanager
from pathlib import Path

from debspring.scene import load_scene

#: The pieces of a cluster step timed apart: (label, module, owner or None, attribute), the
#: attribute patched where the engine looks it up.
PIECES = (
    ("contact sets: constraints", "debspring.contact", "ContactSet", "constraints"),
    ("contact sets: rules (update)", "debspring.contact_rules", "ActiveSetRules", "update"),
    ("contact sets: prepare", "debspring.contact", "ContactSet", "prepare"),
    ("contact sets: copy", "debspring.contact", "ContactSet", "copy"),
    ("contact sets: impact reset", "debspring.spring.passes", None, "impact_reset"),
    ("contact sets: obstacle work", "debspring.spring.budget", "Books", "obstacle_work"),
    ("semismooth solve", "debspring.spring.semismooth_contact", None, "semismooth_solve"),
    ("card-card candidates", "debspring.spring.semismooth_contact", "_SemismoothPasses", "_candidates"),
    ("card-card plastic reset", "debspring.coupling", None, "plastic_reset"),
    ("books: account", "debspring.spring.budget", "Books", "account"),
    ("checks: accept", "debspring.spring.step", "ClusterStep", "_accept"),
)


class _Clock:
    """Running totals (s): kernels, loading, and the kernels' and loading's share of each
    cluster kind."""

    def __init__(self) -> None:
        self.kernels = 0.0
        self.loading = 0.0
        self.loads = 0
        self.calls = 0
        self.kinds: dict[str, list[float]] = {}      # kind -> [steps, wall, kernels, loading]
        self.bend = 0.0
        self.pieces: dict[str, list[float]] = {}   # label -> [calls, wall, kernels]
        self.in_steps = 0          # > 0 inside a cluster step: the pieces count only there


@contextmanager
def _timed(clock: _Clock):
    """Patch numba's dispatcher, ClusterStep.take and Bending.phase_one to feed ``clock``;
    everything is put back on exit."""
    from numba import _dispatcher
    from numba.core import dispatcher
    from numba.core.registry import CPUDispatcher

    from debspring.spring.bending import Bending
    from debspring.spring.step import ClusterStep
    base_call = _dispatcher.Dispatcher.__call__     # the C type's: no Python class has one
    load = dispatcher.Dispatcher._compile_for_args
    take, bend = ClusterStep.take, Bending.phase_one

    def call(self, *args, **kwargs):
        before, tic = clock.loading, time.perf_counter()
        try:
            return base_call(self, *args, **kwargs)
        finally:
            clock.kernels += time.perf_counter() - tic - (clock.loading - before)
            clock.calls += 1

    def loading(self, *args, **kwargs):
        tic = time.perf_counter()
        try:
            return load(self, *args, **kwargs)
        finally:
            clock.loading += time.perf_counter() - tic
            clock.loads += 1

    def timed_take(self, members, dt, depth):
        kind = "+".join(sorted(self.deck.cards[k].phase for k in members))
        k0, l0, tic = clock.kernels, clock.loading, time.perf_counter()
        clock.in_steps += 1
        try:
            return take(self, members, dt, depth)
        finally:
            clock.in_steps -= 1
            row = clock.kinds.setdefault(kind, [0, 0.0, 0.0, 0.0])
            row[0] += 1
            row[1] += time.perf_counter() - tic
            row[2] += clock.kernels - k0
            row[3] += clock.loading - l0

    def timed_bend(self):
        tic = time.perf_counter()
        try:
            return bend(self)
        finally:
            clock.bend += time.perf_counter() - tic

    CPUDispatcher.__call__ = call
    dispatcher.Dispatcher._compile_for_args = loading
    ClusterStep.take, Bending.phase_one = timed_take, timed_bend
    undo = [_patch_piece(clock, *piece) for piece in PIECES]
    try:
        yield clock
    finally:
        for restore in reversed(undo):
            restore()
        del CPUDispatcher.__call__
        dispatcher.Dispatcher._compile_for_args = load
        ClusterStep.take, Bending.phase_one = take, bend


def _patch_piece(clock: _Clock, label: str, module: str, owner: str | None, name: str):
    """Time ``module.owner.name`` (or ``module.name``) into ``clock.pieces[label]``; return
    the function that puts it back."""
    import importlib
    holder = importlib.import_module(module)
    if owner is not None:
        holder = getattr(holder, owner)
    raw = holder.__dict__[name] if owner is not None else getattr(holder, name)
    func = raw.__func__ if isinstance(raw, staticmethod) else raw

    def timed(*args, **kwargs):
        if not clock.in_steps:     # phase I books its steps too: not a cluster step's piece
            return func(*args, **kwargs)
        k0, tic = clock.kernels, time.perf_counter()
        try:
            return func(*args, **kwargs)
        finally:
            row = clock.pieces.setdefault(label, [0, 0.0, 0.0])
            row[0] += 1
            row[1] += time.perf_counter() - tic
            row[2] += clock.kernels - k0

    setattr(holder, name, staticmethod(timed) if isinstance(raw, staticmethod) else timed)
    return lambda: setattr(holder, name, raw)


def measure(scene_name: str = "default") -> dict:
    """Run the scene with the clocks on; the figures (s) and the run's summary."""
    from debspring.spring import card_spring
    scene = load_scene(scene_name).replace(output={"render": False, "progress": False})
    with _timed(_Clock()) as clock:
        result = card_spring(scene)
    wall = float(result.wall_time)
    kinds = {k: {"steps": int(r[0]), "wall_s": r[1], "kernels_s": r[2], "loading_s": r[3],
                 "glue_s": r[1] - r[2] - r[3], "glue_per_step_ms": 1e3 * (r[1] - r[2] - r[3]) / r[0]}
             for k, r in sorted(clock.kinds.items(), key=lambda kv: -kv[1][1])}
    return {"scene": scene_name, "status": result.status, "wall_s": wall,
            "loading_s": clock.loading, "loads": clock.loads, "kernels_s": clock.kernels,
            "kernel_calls": clock.calls, "glue_s": wall - clock.loading - clock.kernels,
            "floor_s": clock.loading + clock.kernels, "phase_one_s": clock.bend,
            "cluster_steps_s": sum(r["wall_s"] for r in kinds.values()), "kinds": kinds,
            "pieces": {label: {"calls": int(r[0]), "wall_s": r[1], "kernels_s": r[2]}
                       for label, r in ((p[0], clock.pieces[p[0]]) for p in PIECES
                                        if p[0] in clock.pieces)},
            "summary": result.summary()}


def report(out: Path | None = None, scene_name: str = "default") -> dict:
    """Print the split, write ``time_split.{json,csv,png}`` to ``out``; the figures."""
    f = measure(scene_name)
    print(f"where the {scene_name} scene's {f['wall_s']:.2f} s go ({f['status']}): numba's "
          f"loading {f['loading_s']:.2f} s ({f['loads']} first calls), the compiled kernels "
          f"{f['kernels_s']:.2f} s ({f['kernel_calls']} calls), the Python around them "
          f"{f['glue_s']:.2f} s; phase I {f['phase_one_s']:.2f} s, cluster steps "
          f"{f['cluster_steps_s']:.2f} s; loading + kernels {f['floor_s']:.2f} s: the floor "
          f"of an engine compiled whole")
    print(f"  {'cluster kind':<34} {'steps':>6} {'wall s':>8} {'kernels s':>10} {'glue ms/step':>13}")
    for kind, r in f["kinds"].items():
        print(f"  {kind:<34} {r['steps']:>6} {r['wall_s']:>8.3f} {r['kernels_s']:>10.3f} "
              f"{r['glue_per_step_ms']:>13.2f}")
    steps = f["cluster_steps_s"]
    print(f"  {'piece of a cluster step':<34} {'calls':>6} {'wall s':>8} {'kernels s':>10} {'share':>7}")
    for label, r in f["pieces"].items():
        print(f"  {label:<34} {r['calls']:>6} {r['wall_s']:>8.3f} {r['kernels_s']:>10.3f} "
              f"{r['wall_s'] / steps:>7.1%}")
    if out is not None:
        _write(Path(out), f)
    return f


def _write(out: Path, f: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "time_split.json").write_text(json.dumps({k: v for k, v in f.items() if k != "summary"},
                                                    indent=2))
    with open(out / "time_split.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["kind", "steps", "wall_s", "kernels_s", "loading_s", "glue_s"])
        for kind, r in f["kinds"].items():
            w.writerow([kind, r["steps"], f"{r['wall_s']:.6f}", f"{r['kernels_s']:.6f}",
                        f"{r['loading_s']:.6f}", f"{r['glue_s']:.6f}"])
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    kinds = list(f["kinds"].items())
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 2.2 + 0.32 * len(kinds)),
                                 gridspec_kw={"height_ratios": [1, max(len(kinds), 1) / 2]})
    colors = {"loading": "#999999", "kernels": "#1f77b4", "glue": "#ff7f0e"}
    names = {"loading": "numba's loading", "kernels": "compiled kernels", "glue": "Python around them"}
    left = 0.0
    for part in ("loading", "kernels", "glue"):
        width = f[f"{part}_s"]
        ax.barh([0], [width], left=left, color=colors[part], label=f"{names[part]} {width:.2f} s")
        left += width
    ax.axvline(3.0, color="k", ls="--", lw=1)
    ax.text(3.0, -0.3, " issue 13: 3 s", fontsize=8, va="center", color="k",
            bbox={"facecolor": "white", "edgecolor": "none", "pad": 1})
    ax.set_yticks([])
    ax.set_title(f"{f['scene']} scene, {f['wall_s']:.2f} s wall: where it goes", fontsize=10)
    for i, (kind, r) in enumerate(kinds):
        left = 0.0
        for part in ("loading", "kernels", "glue"):
            bx.barh([i], [r[f"{part}_s"]], left=left, color=colors[part])
            left += r[f"{part}_s"]
        bx.text(left, i, f" {r['steps']} steps, {r['glue_per_step_ms']:.1f} ms glue each",
                va="center", fontsize=7)
    bx.set_yticks(range(len(kinds)), [k for k, _ in kinds], fontsize=7)
    bx.invert_yaxis()
    bx.set_xlim(0, 1.45 * max((r["wall_s"] for _, r in kinds), default=1.0))
    bx.set_xlabel("wall time, s (cluster steps by the phases of their cards)")
    bx.legend(*ax.get_legend_handles_labels(), loc="lower right", fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out / "time_split.png", dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.time_split",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="default", help="a built-in scene or TOML path")
    ap.add_argument("--out", default=None, help="folder for time_split.{json,csv,png}")
    args = ap.parse_args(argv)
    f = report(Path(args.out) if args.out else None, args.scene)
    return 0 if f["status"] == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
