"""Replay world steps of a deck from a snapshot, with a line for every cluster step: its
halving level, step, cards, outcome (accepted, or why it was halved) and wall time.

``python -m benchmarks.replay_step FILE [--steps N]``, FILE a snapshot that
``python -m benchmarks.deck_cost --snapshot-window T0 T1`` wrote. A world step that costs
seconds shows here as the failed trial steps it pays for (each a full set of active-set
passes of its cluster) and the halves that then pass.
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time


def replay(path: str, steps: int = 1, out=sys.stdout) -> tuple[list[dict], object]:
    """Replay ``steps`` world steps from the snapshot at ``path``; print one line per
    cluster step and return their records (depth, dt s, members, outcome, wall s) and the
    deck where the replay ends."""
    with open(path, "rb") as f:
        scheduler, events = pickle.load(f)
    deck = scheduler.deck
    stepper = scheduler.stepper
    take = stepper.take
    log: list[dict] = []

    def traced(members: set[int], dt: float, depth: int) -> None:
        tic = time.perf_counter()
        record = {"depth": depth, "dt": dt, "members": sorted(members), "outcome": "accepted"}
        try:
            take(members, dt, depth)
        except Exception as exc:
            record["outcome"] = str(exc).split(" (time=")[0]
            raise
        finally:
            record["members"] = sorted(members)       # with the cards the step woke
            record["wall"] = time.perf_counter() - tic
            log.append(record)
            print(f"  level {depth}  dt {dt:.3g} s  cards {record['members']}  "
                  f"{record['outcome']}  {record['wall']:.3f} s", file=out)

    stepper.take = traced
    for _ in range(steps):
        t0, tic = deck.time, time.perf_counter()
        scheduler.advance(scheduler.dt())
        events.update(deck.time)
        print(f"world step {t0:.5f} -> {deck.time:.5f} s: {time.perf_counter() - tic:.3f} s wall, "
              f"{sum(c.moving for c in deck.cards)} cards awake", file=out)
    return log, deck


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.replay_step",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("snapshot", help="a step-<t>.pkl written by benchmarks.deck_cost")
    ap.add_argument("--steps", type=int, default=1, help="world steps to replay (default 1)")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps = {args.steps}: must be at least 1")
    replay(args.snapshot, args.steps)
    return 0


if __name__ == "__main__":
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    sys.exit(main())
