"""Command line: ``debspring spring [SCENE.toml] --out DIR``.

Runs a card spring scene (a TOML file or a built-in name: default, paper) and writes
summary.json, the VTK series cards.pvd, CSV tables, figure1.png and the animation into
DIR. Exit status: 0 on success, 2 for a bad scene (the message names the key, the file and
the line), 1 when the run fails mid-way (the message gives the time and the phase; what
was written stays).
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``debspring`` console script."""
    parser = argparse.ArgumentParser(prog="debspring", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("spring", help="run a card spring scene")
    sp.add_argument("scene", nargs="?", default="default",
                    help="scene TOML file or built-in name (default, paper); default: default")
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--cards", type=int, default=None, help="override deck.n_cards")
    sp.add_argument("--no-render", action="store_true", help="skip the animation")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.add_argument("--tolerance", type=float, default=None, metavar="TOL",
                    help="run at the coarsest node count and steps whose estimated error on card "
                         "1's ejection speed (relative) and angle (rad) is at most TOL")
    sp.add_argument("--estimate-error", action="store_true",
                    help="run the resolution study if none is cached: summary.json gives each "
                         "card-1 observable its estimated discretisation error")
    from .viewer import cli as view_cli
    view_cli.add_parser(sub)
    from .sweep import cli as sweep_cli
    sweep_cli.add_parser(sub)
    args = parser.parse_args(argv)
    if args.command == "view":
        return view_cli.main(args)
    if args.command == "sweep":
        return sweep_cli.main(args)

    from .scene import SceneError, load_scene
    from .spring import SpringError, card_spring
    try:
        scene = load_scene(args.scene)
        if args.cards is not None:
            scene = scene.replace(deck={"n_cards": args.cards})
    except (SceneError, FileNotFoundError, ValueError) as exc:
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        result = _run_spring(card_spring, scene, args)
    except ValueError as exc:           # an impossible scene, caught before anything ran
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    except SpringError as exc:
        print(f"debspring: run failed: {exc}; partial output kept in {args.out}", file=sys.stderr)
        return 1
    rest = sum(c.rest_time is not None for c in result.cards)
    print(f"{len(result.cards)} cards, {rest} at rest, simulated {result.times[-1]:.3f} s in "
          f"{time.perf_counter() - start:.1f} s; energy closure {100 * result.energy_closure:.3g} %; "
          f"output in {args.out}")
    return 0


def _run_spring(card_spring, scene, args: argparse.Namespace):
    """card_spring with --tolerance and --estimate-error: passed on where card_spring takes
    them, else chosen here with :mod:`debspring.resolution` and added to summary.json."""
    import inspect
    kwargs = dict(out=args.out, progress=not args.no_progress and None,
                  render=False if args.no_render else None)
    wanted = dict(tolerance=args.tolerance, estimate_error=args.estimate_error)
    if set(wanted) <= set(inspect.signature(card_spring).parameters):
        return card_spring(scene, **kwargs, **wanted)
    from . import resolution
    choice = None
    if args.tolerance is not None:
        scene, choice = resolution.choose_resolution(scene, args.tolerance, progress=True)
        print(f"debspring: --tolerance {args.tolerance:g}: n_nodes = {choice['n_nodes']}, "
              f"release.dt = {choice['release_dt_s']:g} s, flight.dt = {choice['flight_dt_s']:g} s: "
              f"{choice['why']}")
    result = card_spring(scene, **kwargs)
    fields = resolution.summary_fields(choice, resolution.error_estimate(scene, run=args.estimate_error))
    if fields:
        import json
        from pathlib import Path
        path = Path(args.out) / "summary.json"
        summary = json.loads(path.read_text(encoding="utf-8"))
        summary.update(fields)
        path.write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return result


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
