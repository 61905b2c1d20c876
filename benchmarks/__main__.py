"""``python -m benchmarks [--quick] [--only scaling,dense,pyelastica,scenes,plate,deck,spread,step,contacts,solvers,solves,lane,split] [--out DIR]
[--deck-timeout S]``

Prints the benchmark table and writes CSV files, charts and the machine description to
``--out`` (default ``benchmark-results``).

BLAS is pinned to one thread: OPENBLAS_NUM_THREADS, OMP_NUM_THREADS, MKL_NUM_THREADS (and
NUMBA_NUM_THREADS for PyElastica) are set to 1 here, before numpy is imported, because
thread pools are sized when the BLAS library loads; unpinned, a dense solve on these
2-core machines runs up to 50x slower (DESIGN.md sec. 6) and the figures mean nothing.
"""

import os
import sys

_PINNED = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
if __name__ == "__main__":  # run as a program, not imported (by the tests)
    for _var in _PINNED:
        os.environ[_var] = "1"
    if "numpy" in sys.modules:  # loaded before us with its pools sized: start afresh
        os.execv(sys.executable, [sys.executable, "-m", "benchmarks", *sys.argv[1:]])

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

SECTIONS = ("scaling", "dense", "pyelastica", "scenes", "plate", "deck", "spread", "step", "contacts",
            "solvers", "solves", "lane", "split")


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n\n")[1])
    p.add_argument("--quick", action="store_true",
                   help="fewer sizes, repeats and candidates (a smoke run, ~1 min)")
    p.add_argument("--only", default=",".join(SECTIONS),
                   help=f"comma-separated subset of {','.join(SECTIONS)}")
    p.add_argument("--out", default="benchmark-results", help="folder for CSV, PNG and JSON")
    p.add_argument("--deck-timeout", type=float, default=None,
                   help="wall-clock seconds the 52-card deck may run (default "
                        "benchmarks.scenes.TIMEOUT_DECK, 1200; it stops at a limit 120 s "
                        "before and says how far it got)")
    args = p.parse_args(argv)
    args.only = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in args.only if s not in SECTIONS]
    if bad:
        p.error(f"unknown section(s) {', '.join(bad)}; choose from {', '.join(SECTIONS)}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    try:  # belt and braces: also cap pools that ignore the environment
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:
        pass
    from . import machine, report

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rep = report.Report(out, machine.describe(), quick=args.quick)
    rep.header()
    failed = False      # a benchmark whose physics fails makes the run exit 1
    if "scaling" in args.only:
        from . import scaling
        nodes = (51, 201, 1001) if args.quick else scaling.NODE_COUNTS
        integrators = ("energy-midpoint",) if args.quick else ("energy-midpoint", "bdf2")
        rep.scaling(scaling.run(nodes, integrators, repeats=3 if args.quick else 7,
                                min_block=0.1 if args.quick else 0.3))
    if "dense" in args.only:
        from . import dense_vs_banded
        rep.dense(dense_vs_banded.run(rounds=1 if args.quick else 3,
                                      min_block=0.1 if args.quick else 0.25))
    if "pyelastica" in args.only:
        from . import pyelastica_cantilever
        rep.pyelastica(*pyelastica_cantilever.run(quick=args.quick, repeats=3 if args.quick else 5),
                       pyelastica_cantilever.pyelastica_available())
    if "scenes" in args.only:
        from . import scenes
        rep.scenes(scenes.run(quick=args.quick,
                              deck_timeout=args.deck_timeout or scenes.TIMEOUT_DECK))
    if "plate" in args.only:
        from . import plate
        plate.report(out, quick=args.quick)
    if "deck" in args.only:
        # the cost of a world step against the cards awake: 13 cards (quick) or the deck
        from . import deck_cost
        data = deck_cost.run(13 if args.quick else 52)
        deck_cost.write(out, data)
        print("deck cost:", ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                      for k, v in data["figures"].items()))
    if "spread" in args.only:
        # the deck and its neighbours (releases 1-2 ms apart), two at once: a chaotic
        # run's wall time as a median and a spread (13 cards, three decks: --quick)
        from . import deck_spread
        data = deck_spread.run(13, deck_spread.INTERVALS[1:4]) if args.quick else deck_spread.run()
        deck_spread.write(out, data)
        print(deck_spread.table(data))
        failed |= not data["summary"]["physics_ok"]
    if "step" in args.only:
        # one card's Newton iteration: the compiled step against the NumPy path
        from . import step_cost
        step_cost.report(out, quick=args.quick)
    if "contacts" in args.only:
        # the paper's contact beside the barrier contact on a pile of the deck
        from . import contact_methods
        contact_methods.report(out, quick=args.quick)
    if "solvers" in args.only:
        # the scene's two contact solvers on the default scene (and the suit)
        from . import contact_solvers
        contact_solvers.report(out, quick=args.quick)
    if "solves" in args.only:
        # every solve of the default scene, compiled and by the Python iterations
        from . import solve_cost
        rows = solve_cost.report(out, "quick" if args.quick else "default").get("rows", [])
        failed |= not all(r[-1] for r in rows)
    if "lane" in args.only:
        # a lone card's step in the air: the free-flight lane against the contact passes
        from . import free_flight
        failed |= not free_flight.report(out, "quick" if args.quick else "default")["agree"]
    if "split" in args.only:
        # where the default scene's wall time goes: loading, kernels, the Python around them;
        # in a fresh process, so that the loading is that of a first run
        import subprocess
        scene = "quick" if args.quick else "default"
        failed |= subprocess.run([sys.executable, "-m", "benchmarks.time_split", "--scene", scene,
                                  "--out", str(out)]).returncode != 0
    rep.finish()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
