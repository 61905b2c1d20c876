"""Command line: ``debspring spring [SCENE.toml] --out DIR``.

Runs a card spring scene (a TOML file or a built-in name: default, paper) and writes
summary.json, the VTK series cards.pvd, CSV tables, figure1.png and the animation into
DIR. Exit status: 0 on success, 2 for a bad scene (the message names the key, the file and
the line) or an output directory that cannot be written, 1 when the run fails mid-way (the
message gives the time and the phase; what was written stays), 130 when it is interrupted
(Ctrl-C or SIGTERM: summary.json says "interrupted", with the time and phase it reached).
``python -m debspring ...`` is the same command.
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

    return spring(args)


def spring(args: argparse.Namespace) -> int:
    """``debspring spring``: exit 0, 2 (bad scene or unwritable output directory, before
    any work), 1 (the run failed; partial output kept) or 130 (interrupted by Ctrl-C or
    SIGTERM; summary.json says where it stopped)."""
    from .scene import SceneError, load_scene
    from .spring import Interrupted, SpringError, card_spring
    from .spring.output import check_writable
    try:
        check_writable(args.out)
        scene = load_scene(args.scene)
        if args.cards is not None:
            scene = scene.replace(deck={"n_cards": args.cards})
    except (SceneError, FileNotFoundError, ValueError) as exc:
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    previous = _terminate_as_interrupt()
    try:
        result = card_spring(scene, out=args.out, progress=not args.no_progress and None,
                             render=False if args.no_render else None,
                             tolerance=args.tolerance, estimate_error=args.estimate_error)
    except ValueError as exc:           # an impossible scene, caught before anything ran
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as exc:
        print(f"debspring: {exc.partial.message if exc.partial else exc}; output so far kept in "
              f"{args.out}", file=sys.stderr)
        return 130
    except SpringError as exc:
        print(f"debspring: run failed: {exc}; partial output kept in {args.out}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:           # outside the run's steps: setting up, writing, rendering
        print(f"debspring: interrupted outside the simulation's steps (setting up or writing "
              f"the output); what was written is in {args.out}", file=sys.stderr)
        return 130
    finally:
        _restore(previous)
    choice = result.extras.get("resolution")
    if choice:
        print(f"debspring: --tolerance {args.tolerance:g}: n_nodes = {choice.get('n_nodes')}, "
              f"release.dt = {choice.get('release_dt_s')} s, flight.dt = {choice.get('flight_dt_s')} s: "
              f"{choice.get('why')}")
    rest = sum(c.rest_time is not None for c in result.cards)
    print(f"{len(result.cards)} cards, {rest} at rest, simulated {result.times[-1]:.3f} s in "
          f"{time.perf_counter() - start:.1f} s; energy closure {result.energy_closure:.3g}; "
          f"{result.slept_card_steps} of {result.card_steps} card-steps slept; output in {args.out}")
    return 0


def _terminate_as_interrupt():
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does, so the command stops the same way
    while it sets up or writes (the run itself notes both signals and stops where a step
    ends: :mod:`debspring.spring.stops`); returns the handler it replaced (None off the
    main thread)."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise KeyboardInterrupt
    return signal.signal(signal.SIGTERM, handler)


def _restore(previous) -> None:
    if previous is not None:
        import signal
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
