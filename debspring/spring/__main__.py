"""``python -m debspring.spring --bench [--cards 52] [--wall-limit S] [SCENE]``: time a deck
without output; with a wall-clock limit, say how far it got."""

from __future__ import annotations

import argparse
import json
import sys

from ..scene import load_scene
from .run import card_spring


def bench(argv: list[str] | None = None) -> int:
    """Run the deck and print its figures as JSON."""
    ap = argparse.ArgumentParser(prog="python -m debspring.spring")
    ap.add_argument("--bench", action="store_true", help="time the scene without writing files")
    ap.add_argument("--cards", type=int, default=52, help="number of cards (default 52)")
    ap.add_argument("--wall-limit", type=float, default=None,
                    help="stop after this many wall-clock seconds and report how far it got")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("scene", nargs="?", default="default")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).replace(deck={"n_cards": args.cards}, output={"render": False})
    res = card_spring(scene, progress=not args.no_progress, wall_limit=args.wall_limit)
    s = res.summary()
    cards = s["cards"]
    print(json.dumps({
        "cards": args.cards, "status": res.status, "message": res.message,
        "wall_time_s": res.wall_time, "simulated_s": s["simulated_time_s"] - float(res.times[0]),
        "steps": res.steps, "released": sum(c["release_time"] is not None for c in cards),
        "landed": sum(c["first_ground_time"] is not None for c in cards),
        "at_rest": sum(c["rest_time"] is not None for c in cards),
        "unresolved_steps": res.unresolved_steps, "deep_contact_steps": res.deep_contact_steps,
        "forced_steps": res.forced_steps,
        "card_steps": res.card_steps, "slept_card_steps": res.slept_card_steps,
        "energy_closure": res.energy_closure,
        "max_ground_penetration_m": res.max_ground_penetration,
        "max_card_penetration_m": res.max_card_penetration}, indent=2))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(bench())
