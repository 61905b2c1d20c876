"""``debspring sweep SCENE --vary KEY=SPEC ... --out DIR``: the command line of a sweep.

Exit status: 0 when every point has a final row (ok, stopped, failed or invalid: a failed
scene is a result), 1 when some point was lost (its worker kept dying, or an unexpected
error), 2 for bad input (named before any task starts), 130 when stopped by Ctrl-C (the
points done are kept; the same command resumes).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter


def add_parser(sub: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand on the ``debspring`` parser."""
    sp = sub.add_parser(
        "sweep", help="run a parameter sweep of a scene on dask.distributed",
        description="Run a parameter sweep of a card spring scene, every point one task on "
                    "dask.distributed; write DIR/results.parquet, results.csv, charts and "
                    "index.html. A rerun into the same DIR runs only the points not done.",
        epilog="example: debspring sweep default --vary hand.end_to_end_ratio=0.80:0.95:8 "
               "--vary card.youngs_modulus=3e9,5e9 --out sweep --workers 2")
    sp.add_argument("scene", help="scene TOML file or built-in name (default, quick, paper)")
    sp.add_argument("--vary", action="append", required=True, metavar="KEY=SPEC",
                    help="a scene key section.key and its values: a list a,b,c; a range "
                         "LO:HI:N; a log range LO:HI:N:log (repeat for a grid)")
    sp.add_argument("--zip", action="store_true", help="pair the keys' values instead of a grid")
    sp.add_argument("--out", required=True, metavar="DIR", help="output directory")
    sp.add_argument("--workers", type=int, default=None, metavar="N",
                    help="LocalCluster worker processes (default: one a CPU, at most one a point)")
    sp.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="use the running dask cluster at ADDRESS, e.g. tcp://host:8786")
    sp.add_argument("--keep-runs", action="store_true",
                    help="keep each point's full output in DIR/runs/<hash>/")
    sp.add_argument("--wall-limit", type=float, default=None, metavar="S",
                    help="stop a point's run after S wall-clock seconds (status 'stopped')")
    sp.add_argument("--cards", type=int, default=None, help="override deck.n_cards")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    return sp


def main(args: argparse.Namespace) -> int:
    """Run the parsed ``sweep`` subcommand; returns the exit status."""
    from ..scene import SceneError, load_scene
    from .run import plan, sweep
    try:
        scene = load_scene(args.scene)
        if args.cards is not None:
            scene = scene.replace(deck={"n_cards": args.cards})
        plan(scene, args.vary, args.zip)          # every check before anything starts
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if args.wall_limit is not None and not args.wall_limit > 0:
            raise ValueError(f"--wall-limit must be > 0 s, got {args.wall_limit}")
    except (SceneError, FileNotFoundError, ValueError) as exc:
        print(f"debspring sweep: error: {exc}", file=sys.stderr)
        return 2
    try:
        result = sweep(scene, args.vary, args.out, zipped=args.zip, workers=args.workers,
                       scheduler=args.scheduler, keep_runs=args.keep_runs,
                       wall_limit=args.wall_limit, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"debspring sweep: stopped; the points done are in {args.out}/points and "
              f"{args.out}/results.csv; the same command runs the rest", file=sys.stderr)
        return 130
    counts = Counter(r["status"] for r in result.rows)
    print(f"{len(result.rows)} points ({result.ran} run, {result.skipped} done before): "
          + ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
          + f"; table {result.files.get('csv')}, page {result.files.get('index')}")
    lost = counts.get("worker-died", 0) + counts.get("error", 0)
    return 1 if lost else 0
