"""Cost of a lone card's step in the air (issue 13): by the free-flight lane
(:mod:`debspring.spring.free_flight`) and by the contact passes it stands in for.

The scene runs once; every step the lane applies to is taken both ways from the same
state, the order alternating call by call so that the machine's drift falls on both
alike, and the scene goes on with the lane's step. Printed: how many such steps (the
first left out: it loads what its way first calls), the total and median time of each
way, their ratio, those the lane handed back to the passes (a landing: the lane's try
and the passes both on its side) and the totals without them, and whether the two ways
agreed to the bit (end positions and velocities, reaction, start velocities).

Run: ``python -m benchmarks.free_flight [--scene NAME] [--out DIR]`` (about 15 s on the
default scene), or ``python -m benchmarks --only lane``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from debspring.scene import load_scene
from debspring.spring import card_spring, free_flight
from debspring.spring.mass_modification import MassModificationContact
from debspring.spring.semismooth_contact import SemismoothContact

#: The deck's counters a step of the passes adds to (taken back for the second way).
_COUNTERS = ("solves", "card_solves", "passes", "card_passes")


def _same(a, b) -> bool:
    """Whether two outcomes of one card's step agree to the bit."""
    ta, tb = a.trials[next(iter(a.trials))], b.trials[next(iter(b.trials))]
    return all(np.array_equal(x, y) for x, y in (
        (ta.state.positions, tb.state.positions), (ta.state.velocities, tb.state.velocities),
        (ta.reaction, tb.reaction), (ta.v_start, tb.v_start)))


def measure(scene_name: str = "default") -> dict:
    """Run the scene with every lone free-flight step timed both ways: {"lane": [s],
    "passes": [s], "agree": bool}."""
    times: dict = {"lane": [], "passes": [], "agree": True, "handed_back": []}
    originals = {cls: cls.step for cls in (MassModificationContact, SemismoothContact)}
    lane_step = free_flight.step

    def watched(*args):
        out = lane_step(*args)
        if out is None:                   # a landing: the passes take the step
            times["handed_back"].append(len(times["lane"]))
        return out

    def timed(cls):
        step = originals[cls]

        def both(self, moving, dt, links, fixed, *rest, **kw):
            if not free_flight.applies(moving, links, fixed):
                return step(self, moving, dt, links, fixed, *rest, **kw)
            stats = self.deck.stats
            before = {k: stats.get(k, 0) for k in _COUNTERS}
            out = {}
            order = ("lane", "passes") if len(times["lane"]) % 2 == 0 else ("passes", "lane")
            for way in order:
                free_flight.ENABLED = way == "lane"
                try:
                    t0 = time.perf_counter()
                    out[way] = step(self, moving, dt, links, fixed, *rest, **kw)
                    times[way].append(time.perf_counter() - t0)
                finally:
                    free_flight.ENABLED = True
                if way == order[0]:
                    counted = {k: stats.get(k, 0) for k in _COUNTERS}
                    stats.update(before)
            stats.update(counted)         # one step's counts, as the run without the timing
            times["agree"] &= _same(out["lane"], out["passes"])
            return out["lane"]
        return both

    try:
        free_flight.step = watched
        for cls in originals:
            cls.step = timed(cls)
        card_spring(load_scene(scene_name).replace(output={"render": False, "progress": False}))
    finally:
        free_flight.step = lane_step
        for cls, step in originals.items():
            cls.step = step
    return times


def report(out: Path | None = None, scene_name: str = "default") -> dict:
    """Print the comparison and write ``free_flight.json`` to ``out``; the figures."""
    t = measure(scene_name)
    # the first such step is left out: it loads what its way calls first (46 ms once)
    lane, passes = np.array(t["lane"][1:]), np.array(t["passes"][1:])
    back = np.zeros(len(lane), bool)
    back[[i - 1 for i in t["handed_back"] if 0 < i <= len(lane)]] = True
    figures = {"scene": scene_name, "steps": int(len(lane)), "handed_back": int(back.sum()),
               "lane_kept_total_s": float(lane[~back].sum()),
               "passes_on_those_total_s": float(passes[~back].sum()),
               "lane_total_s": float(lane.sum()), "passes_total_s": float(passes.sum()),
               "lane_median_ms": float(np.median(lane) * 1e3) if len(lane) else float("nan"),
               "passes_median_ms": float(np.median(passes) * 1e3) if len(lane) else float("nan"),
               "ratio": float(lane.sum() / passes.sum()) if len(lane) else float("nan"),
               "agree": bool(t["agree"])}
    print(f"free-flight lane, {scene_name} scene: {figures['steps']} lone steps in the air; "
          f"lane {figures['lane_total_s']:.3f} s (median {figures['lane_median_ms']:.3f} ms), "
          f"passes {figures['passes_total_s']:.3f} s (median {figures['passes_median_ms']:.3f} ms), "
          f"ratio {figures['ratio']:.2f}; {figures['handed_back']} handed back to the passes "
          f"(landings: both ways' cost on the lane); on the steps the lane kept "
          f"{figures['lane_kept_total_s']:.3f} s against {figures['passes_on_those_total_s']:.3f} s; "
          f"{'the same steps to the bit' if figures['agree'] else 'the steps DIFFER'}")
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "free_flight.json").write_text(json.dumps(figures, indent=2))
    return figures


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.free_flight",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="default", help="built-in scene name (default: default)")
    p.add_argument("--out", default=None, help="folder for free_flight.json")
    args = p.parse_args()
    report(args.out, args.scene)


if __name__ == "__main__":
    main()
