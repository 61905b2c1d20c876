"""Why landed cards stay awake: each world step of an awake card that has landed, split by
its kinetic energy into a rigid part (its centre of mass and its rotation about it) and
the rest (its vibration), each against the sleep threshold 1/2 M v_s^2 (v_s =
``flight.sleep_speed``). It tells the issue's item 3 (a pile card stepped as a rigid body,
which does not ring) what it would gain: only the steps held awake by vibration alone
would sleep sooner.

``python -m benchmarks.awake_split [--cards 52] [--release-interval S] [--out DIR]``
prints the shares and writes ``awake_split.json``. The 52-card deck takes about two
minutes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: The classes of an awake landed card's world step.
CLASSES = ("quiet", "rigid motion", "vibration only")


def kinetic_split(masses: Array, q: Array, v: Array) -> tuple[float, float, float]:
    """(total, rigid, vibration) kinetic energy, J, of nodes of ``masses`` (N,) kg at
    positions ``q`` and velocities ``v`` (N, 2), m, m/s. The rigid part is that of the
    centre of mass velocity and of the angular velocity omega = L / I about the centre of
    mass (the best rigid fit in the mass norm; the rest is orthogonal to it, so the parts
    add up: Goldstein, Poole & Safko 2002, "Classical Mechanics", sec. 5.1)."""
    total_mass = float(masses.sum())
    center = masses @ q / total_mass
    v_center = masses @ v / total_mass
    r, u = q - center, v - v_center
    inertia = float(masses @ np.einsum("na,na->n", r, r))
    omega = float(masses @ (r[:, 0] * u[:, 1] - r[:, 1] * u[:, 0])) / inertia
    total = 0.5 * float(np.einsum("n,na,na->", masses, v, v))
    rigid = 0.5 * total_mass * float(v_center @ v_center) + 0.5 * inertia * omega * omega
    return total, rigid, total - rigid


def classify(rigid: float, vibration: float, threshold: float) -> str:
    """The class (:data:`CLASSES`) of an awake landed card's step."""
    if rigid >= threshold:
        return "rigid motion"
    return "vibration only" if vibration >= threshold else "quiet"


def run(n_cards: int = 52, release_interval: float | None = None) -> dict:
    """The default scene with ``n_cards`` cards: the count of each class over the run,
    and how many times a card fell asleep."""
    from debspring import load_scene
    from debspring.spring import CardSpring
    from debspring.spring.deck import FLIGHT, REST

    deck = {"n_cards": n_cards}
    if release_interval is not None:
        deck["release_interval"] = release_interval
    scene = load_scene("default").replace(deck=deck, output={"render": False, "progress": False})
    spring = CardSpring(scene)
    counts: Counter = Counter()
    phases: dict[int, str] = {}
    fit: dict = {}

    def on_step(d, wall: float) -> None:
        if not fit:
            masses = spring.world.beam.masses
            fit.update(masses=masses, threshold=0.5 * float(masses.sum()) * scene.flight.sleep_speed ** 2)
        for c in d.cards:
            if c.moving and c.landed and c.phase == FLIGHT:
                _, rigid, vibration = kinetic_split(fit["masses"], c.state.positions, c.state.velocities)
                counts[classify(rigid, vibration, fit["threshold"])] += 1
            if phases.get(c.index) not in (None, REST) and c.phase == REST:
                counts["fell asleep"] += 1
            phases[c.index] = c.phase

    spring.step_callback = on_step
    t0 = time.perf_counter()
    result = spring.run()
    steps = sum(counts[k] for k in CLASSES)
    return {"cards": n_cards, "release_interval_s": scene.deck.release_interval,
            "status": result.status, "wall_time_s": time.perf_counter() - t0,
            "awake_landed_steps": steps, "fell_asleep": counts["fell asleep"],
            "shares": {k: counts[k] / max(steps, 1) for k in CLASSES}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.awake_split",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--cards", type=int, default=52)
    p.add_argument("--release-interval", type=float, default=None)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    fig = run(args.cards, args.release_interval)
    print(f"{fig['awake_landed_steps']} world steps of awake landed cards, "
          f"{fig['fell_asleep']} times a card fell asleep ({fig['wall_time_s']:.0f} s wall):")
    for k, share in fig["shares"].items():
        print(f"  {k:15s} {100 * share:5.1f} %")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "awake_split.json").write_text(json.dumps(fig, indent=2), encoding="utf-8")
    return 0 if fig["status"] == "ok" else 1


if __name__ == "__main__":
    try:  # BLAS on one thread, as the other benchmarks (its pools are sized by now)
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
    except ImportError:
        pass
    sys.exit(main())
