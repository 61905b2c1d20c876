"""The cost of a world step against the cards awake (issue 13): a deck of the default scene
run once in this process, every world step timed.

``python -m benchmarks.deck_cost [--cards 52] [--out DIR]`` writes ``deck_cost.csv`` (per
world step: time s, wall s, cards awake, asleep, landed), ``deck_cost.png`` (the step's
wall time against time with the cards landed, and against the cards awake) and
``deck_cost.json`` (the run's figures: wall time, slept card-steps, unresolved steps,
active-set passes per step attempt (of the step, and of each card in it),
penetrations, energy closure, the fitted cost per awake card, the halved steps by why, and
``cluster_steps``: the wall time of the cluster steps by what their cards do and how the
try ended, from :class:`ClusterTimes`). With sleeping, a step costs what its moving cards
cost: flat in the cards landed, growing with the cards awake.

``--snapshot-window T0 T1`` also pickles the run's stepping machinery after every world
step that ends between T0 and T1 s (``DIR/snapshots/step-<t>.pkl``), so that a slow or
wrong world step can be replayed alone: ``python -m benchmarks.replay_step FILE``.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np


def cluster_kind(cards) -> str:
    """What a cluster's cards do: ``release`` (a card in the release or the hand), ``air``
    (none has landed), ``pile`` (all have landed) or ``landing`` (some have)."""
    from debspring.spring.deck import HELD, RELEASE
    if any(c.phase in (RELEASE, HELD) for c in cards):
        return "release"
    landed = [c.landed for c in cards]
    return "pile" if all(landed) else "landing" if any(landed) else "air"


class ClusterTimes:
    """Times every try of a cluster step (the scheduler's ``stepper.take``) by the
    cluster's kind (:func:`cluster_kind`), its size, and how the try ended: ``first``
    (a world step's first try went through), ``halved`` (a sub-step of a halved step went
    through) or ``failed`` (the try was halved, its time lost). Picklable, so that
    snapshots of the machinery keep working."""

    def __init__(self, stepper) -> None:
        self.take_step, self.deck = stepper.take, stepper.deck
        self.table: dict[str, list] = {}

    def __call__(self, members: set[int], dt: float, depth: int) -> None:
        n = len(members)
        size = "1" if n == 1 else "2-4" if n <= 4 else "5-9" if n <= 9 else "10+"
        kind = cluster_kind([self.deck.cards[k] for k in members])
        end = "failed"          # unless the try goes through (a ConvergenceError: halved)
        tic = time.perf_counter()
        try:
            self.take_step(members, dt, depth)
            end = "first" if depth == 0 else "halved"
        finally:
            row = self.table.setdefault(f"{kind} {size} {end}", [0, 0.0])
            row[0] += 1
            row[1] += time.perf_counter() - tic

    def figures(self) -> dict:
        """``{"kind size end": {"tries": n, "wall_s": s}}``, the most costly first, and the
        share of the timed wall in failed tries and in halved sub-steps."""
        rows = sorted(self.table.items(), key=lambda kv: -kv[1][1])
        total = sum(v[1] for _, v in rows) or 1.0
        share = {end: sum(v[1] for k, v in rows if k.endswith(end)) / total
                 for end in ("first", "halved", "failed")}
        return {"share": share, "by_kind": {k: {"tries": v[0], "wall_s": v[1]} for k, v in rows}}


def run(n_cards: int = 13, wall_limit: float | None = None, snapshots: Path | None = None,
        window: tuple[float, float] = (0.0, 0.0), max_time: float | None = None,
        contact: str | None = None, release_interval: float | None = None) -> dict:
    """Run the default scene with ``n_cards`` cards; its per-step table and figures.
    ``snapshots``: a folder for the pickled machinery after each world step ending within
    ``window`` (s); ``max_time``: the scene's flight.max_time (s after the first release),
    to stop early; ``contact``: the contact solver (model.contact; None: the scene's);
    ``release_interval``: deck.release_interval, s (None: the scene's)."""
    from debspring import load_scene
    flight = {} if max_time is None else {"max_time": max_time}
    model = {} if contact is None else {"contact": contact}
    deck = {"n_cards": n_cards}
    if release_interval is not None:
        deck["release_interval"] = release_interval
    scene = load_scene("default").replace(deck=deck, flight=flight, model=model,
                                          output={"render": False, "progress": False})
    rows: list[tuple[float, float, int, int, int]] = []
    spring = _Snapshots(scene, snapshots, window, progress=False, wall_limit=wall_limit)

    def on_step(deck, wall: float) -> None:
        awake = sum(c.moving for c in deck.cards)
        landed = sum(c.summary.first_ground_time is not None for c in deck.cards)
        rows.append((deck.time, wall, awake, len(deck.cards) - awake, landed))
        spring.save(deck.time)

    spring.step_callback = on_step
    spring.timing = True
    t0 = time.perf_counter()
    res = spring.run()
    wall = time.perf_counter() - t0
    table = np.array(rows)
    fit = np.polyfit(table[:, 2], table[:, 1], 1) if len(table) > 2 else (np.nan, np.nan)
    s = res.summary()
    figures = {
        "cards": n_cards, "contact": scene.model.contact,
        "release_interval_s": scene.deck.release_interval, "status": res.status, "message": res.message, "wall_time_s": wall,
        "simulated_s": float(res.times[-1] - res.times[0]), "world_steps": res.steps,
        "released": sum(c["release_time"] is not None for c in s["cards"]),
        "landed": sum(c["first_ground_time"] is not None for c in s["cards"]),
        "at_rest": sum(c["rest_time"] is not None for c in s["cards"]),
        "card_steps": res.card_steps, "slept_card_steps": res.slept_card_steps,
        "unresolved_steps": res.unresolved_steps, "deep_contact_steps": res.deep_contact_steps,
        "forced_steps": res.forced_steps,
        "max_card_penetration_m": res.max_card_penetration,
        "max_ground_penetration_m": res.max_ground_penetration,
        "energy_closure": res.energy_closure,
        "min_dissipation_entry_J": min(min(c["energy"][k] for k in ("damping", "drag", "friction",
                                                                    "contact")) for c in s["cards"]),
        "step_cost_per_awake_card_s": float(fit[0]), "step_cost_base_s": float(fit[1]),
        "passes_per_solve": spring.stats.get("passes", 0) / max(spring.stats.get("solves", 0), 1),
        "passes_per_card_solve": spring.stats.get("card_passes", 0) / max(
            spring.stats.get("card_solves", 0), 1),
        "halvings": dict(sorted(spring.stats.get("halvings", {}).items(), key=lambda kv: -kv[1])),
        "cluster_steps": spring.times.figures() if spring.times is not None else {},
    }
    return {"figures": figures, "table": table}


def _snapshots_class():
    from debspring.spring import CardSpring

    class Snapshots(CardSpring):
        """A CardSpring that keeps its scheduler and events, to pickle them."""

        def __init__(self, scene, folder: Path | None, window: tuple[float, float], **kw) -> None:
            super().__init__(scene, **kw)
            self.folder, self.window, self.machinery = folder, window, None
            self.timing, self.times = False, None
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)

        def engine(self, deck, frozen):
            self.machinery = super().engine(deck, frozen)
            if self.timing:
                stepper = self.machinery[0].stepper
                self.times = stepper.take = ClusterTimes(stepper)
            return self.machinery

        def save(self, t: float) -> None:
            if self.folder is not None and self.window[0] <= t <= self.window[1]:
                with open(self.folder / f"step-{t:.5f}.pkl", "wb") as f:
                    pickle.dump(self.machinery, f)

    return Snapshots


def _Snapshots(scene, folder, window, **kw):
    return _snapshots_class()(scene, folder, window, **kw)


def write(out: Path, data: dict) -> None:
    """deck_cost.csv, .json and .png into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    table, fig = data["table"], data["figures"]
    np.savetxt(out / "deck_cost.csv", table, delimiter=",", comments="",
               header="time_s,wall_s,awake,asleep,landed")
    (out / "deck_cost.json").write_text(json.dumps(fig, indent=2), encoding="utf-8")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    f, (a, b) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    a.semilogy(table[:, 0], 1e3 * np.maximum(table[:, 1], 1e-6), ",", alpha=0.5)
    a.set_xlabel("simulated time (s)")
    a.set_ylabel("wall time of a world step (ms)")
    a2 = a.twinx()
    a2.plot(table[:, 0], table[:, 4], "C1", label="cards landed")
    a2.plot(table[:, 0], table[:, 3], "C2", label="cards still (asleep, or held in the hand)")
    a2.set_ylabel("cards")
    a2.legend(loc="upper left")
    a.set_title(f"{fig['cards']} cards: {fig['wall_time_s']:.0f} s wall, "
                f"{fig['slept_card_steps'] / max(fig['card_steps'], 1):.0%} of card-steps asleep")
    awake = table[:, 2]
    mean = [table[awake == k, 1].mean() for k in np.unique(awake)]
    b.plot(awake, 1e3 * table[:, 1], ",", alpha=0.3)
    b.plot(np.unique(awake), 1e3 * np.array(mean), "o-", label="mean")
    b.set_xlabel("cards awake")
    b.set_ylabel("wall time of a world step (ms)")
    b.set_yscale("log")
    b.legend()
    f.tight_layout()
    f.savefig(out / "deck_cost.png")
    plt.close(f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.deck_cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cards", type=int, default=13, help="cards in the deck (default 13; 52: the deck)")
    ap.add_argument("--out", default="benchmark-results", help="output folder")
    ap.add_argument("--wall-limit", type=float, default=None, help="stop after this many wall seconds")
    ap.add_argument("--snapshot-window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                    help="pickle the stepping machinery after each world step ending between T0 "
                         "and T1 s into OUT/snapshots (replay: python -m benchmarks.replay_step)")
    ap.add_argument("--contact", default=None, help="the contact solver (model.contact; default: the scene's)")
    args = ap.parse_args(argv)
    snaps = Path(args.out) / "snapshots" if args.snapshot_window else None
    data = run(args.cards, args.wall_limit, snaps, tuple(args.snapshot_window or (0.0, 0.0)),
               contact=args.contact)
    write(Path(args.out), data)
    print(json.dumps(data["figures"], indent=2))
    return 0


if __name__ == "__main__":
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    sys.exit(main())
