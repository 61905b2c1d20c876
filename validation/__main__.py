"""Command line: ``python -m validation report|converge|scene-convergence|backing``.

    python -m validation report --out report --level quick
    python -m validation report --out report --level full --workers 2   # on dask
    python -m validation converge --quantity buckle-shape --nodes 11 21 41 81
    python -m validation scene-convergence default --out scene-conv
    python -m validation backing default --out backing   # what stands behind a card

BLAS is pinned to one thread unless the environment says otherwise: the matrices are small
and banded, where threads only add overhead (and noise to the timings of section 5).
"""

from __future__ import annotations

import argparse
import os
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _parser() -> argparse.ArgumentParser:
    from .convergence import QUANTITIES
    from .report import COMPARISONS
    from .results import LEVELS
    parser = argparse.ArgumentParser(prog="python -m validation",
                                     description="Validate debspring against reference_fem "
                                                 "and closed forms.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("report", help="run every comparison and write DIR/index.html and "
                                        "DIR/report.md")
    rep.add_argument("--out", required=True, metavar="DIR", help="output directory")
    rep.add_argument("--level", default="quick", choices=LEVELS,
                     help="quick: a few minutes, for CI; full: the convergence study")
    rep.add_argument("--only", nargs="+", metavar="SECTION", choices=[c.key for c in COMPARISONS],
                     help="run only these comparisons")
    rep.add_argument("--workers", type=int, default=None, metavar="N",
                     help="run the convergence, accuracy-speed and stability jobs on a dask "
                          "LocalCluster of N one-thread workers (default: serially here)")
    rep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="run those jobs on the running dask cluster at ADDRESS instead")
    conv = sub.add_parser("converge", help="convergence study of one quantity by node count")
    conv.add_argument("--quantity", required=True, choices=list(QUANTITIES))
    conv.add_argument("--nodes", required=True, nargs="+", type=int, metavar="N")
    conv.add_argument("--out", default="convergence", metavar="DIR",
                      help="directory for the CSV and PNG (default: ./convergence)")
    scn = _scene_study(sub, "scene-convergence", "a card spring scene's card 1 by node count and "
                       "step: orders, Richardson limits, error bars",
                       "full: nodes 13-97, steps halved twice, 6 perturbed starts (~1 min for the "
                       "default scene); quick: nodes 13-49, 2 starts")
    scn.add_argument("--no-cache", action="store_true",
                     help="do not store the study in the error-estimate cache")
    _scene_study(sub, "backing", "card 1's ejection against each backing (the reserve, a still "
                 "card, the frozen stack, ...) by node count and step",
                 "full: N0, 2 N0 - 1, 4 N0 - 3 nodes and release.dt halved three times (about "
                 "1.5 min for the default scene); quick: one of each")
    return parser


def _scene_study(sub, name: str, what: str, levels: str) -> argparse.ArgumentParser:
    """A subcommand that studies a scene: SCENE, --out DIR and --level quick|full."""
    p = sub.add_parser(name, help=what)
    p.add_argument("scene", nargs="?", default="default",
                   help="scene TOML file or built-in name (default: default)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--level", default="full", choices=("quick", "full"), help=levels)
    return p


def _backing(args: argparse.Namespace) -> int:
    from debspring import load_scene
    from .backing import study, table, write
    from .report import prepare_output
    scene = load_scene(args.scene)
    out = prepare_output(args.out)
    rows = study(scene, args.level)
    print(table(rows))
    for path in write(rows, out):
        print(f"wrote {path}")
    return 0


def _scene_convergence(args: argparse.Namespace) -> int:
    from debspring import load_scene
    from debspring.resolution import save_study
    from .report import prepare_output
    from .scene_convergence import format_table, run_scene_convergence, write
    scene = load_scene(args.scene)
    out = prepare_output(args.out)
    sc = run_scene_convergence(scene, args.level, progress=True)
    print(format_table(sc))
    for path in write(sc, out):
        print(f"wrote {path}")
    if not args.no_cache:
        print(f"study cached in {save_study(sc.study)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 checks failed, 2 bad input)."""
    args = _parser().parse_args(argv)
    from .report import OutputDirectoryError, build_report, prepare_output
    try:
        if args.command == "report":
            sections = build_report(args.out, args.level, only=args.only,
                                    workers=args.workers, scheduler=args.scheduler)
            n_checks = sum(len(s.checks) for s in sections)
            n_failed = sum(not c.passed for s in sections for c in s.checks)
            errors = [s.title for s in sections if s.error]
            print(f"[validation] report written to {os.path.join(args.out, 'index.html')} and "
                  f"report.md: {n_checks - n_failed}/{n_checks} checks pass"
                  + (f"; failed to compute: {', '.join(errors)}" if errors else ""))
            return 0 if n_failed == 0 and not errors else 1
        if args.command == "scene-convergence":
            return _scene_convergence(args)
        if args.command == "backing":
            return _backing(args)
        from .convergence import format_table, run_study, write_study
        out = prepare_output(args.out)
        study = run_study(args.quantity, args.nodes, progress=True)
        print(f"{study.quantity.name}: {study.quantity.reference}")
        print(format_table(study))
        csv_path, png = write_study(study, out)
        print(f"wrote {csv_path} and {png}")
        return 0
    except (OutputDirectoryError, ValueError, FileNotFoundError) as err:
        print(f"python -m validation: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
