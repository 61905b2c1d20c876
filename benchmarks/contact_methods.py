"""The paper's contact and a barrier contact side by side on a pile of the deck.

``python -m benchmarks.contact_methods [SNAPSHOT] [--cards 52 --at 1.40] [--steps N] [--out DIR]``

SNAPSHOT is a step-<t>.pkl that ``python -m benchmarks.deck_cost --snapshot-window T0 T1``
wrote (the deck's machinery after a world step); without one, the deck of ``--cards`` is
run to ``--at`` s (about 100 s for the 52-card deck to 1.40 s) and snapshot there. The
cards that have landed and still move form the pile; both methods step those cards, from the same states, by the scene's
flight step for ``--steps`` steps, with the sleeping cards and the floor as still
partners:

* ``mass-modification``: the scene's own cluster step (the paper's obstacles by mass
  modification, card-card rows with active-set passes, its acceptance checks and
  halvings; :mod:`debspring.spring.step`). A sleeping card it loads beyond what friction
  holds wakes and joins, as in the deck.
* ``barrier``: one Newton solve a step with the IPC barrier and lagged friction
  (:mod:`debspring.barrier_contact`); the floor and the sleeping cards are still
  polylines, the contact band the scene's: mid-lines at most 10 um closer than a card
  thickness, never closer (no penetration check is needed: the barrier forbids it).

It prints, and writes to ``DIR/contact_methods.json`` and ``.png``: wall time, Newton
linearisations of a card, failed (halved) steps, the deepest card-card contact, the cards'
kinetic energy at the end, and how far the methods' cards end apart (the cards lying on
the pile at the start, and all: a card landing during the run bounces off the paper's
plastic impact and off the barrier differently). Needs the ``ipc``
extra (ipctk).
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

from debspring.barrier_contact import CONTACT_BAND as BAND
from validation.contact_methods import Linearisations


def _load(path: str):
    with open(path, "rb") as f:
        return pickle.load(f)


def pile_of(deck) -> list[int]:
    """The cards that have landed and still move."""
    return [c.index for c in deck.cards if c.moving and c.landed]


def run_mass_modification(path: str, steps: int) -> dict:
    """The scene's cluster step on the pile of the snapshot at ``path``."""
    scheduler, _ = _load(path)
    deck = scheduler.deck
    members = set(pile_of(deck))
    dt = scheduler.world.scene.flight.dt
    walls, failed = [], 0
    with Linearisations() as count:
        for _ in range(steps):
            tic = time.perf_counter()
            before = sum(deck.stats.get("halvings", {}).values())
            t0 = max(deck.cards[k].state.t for k in members)
            scheduler._advance(members, dt, 0)
            for k in members:
                deck.cards[k].at(t0 + dt)
            failed += sum(deck.stats.get("halvings", {}).values()) - before
            walls.append(time.perf_counter() - tic)
    from debspring import coupling
    q = {c.index: c.state.positions for c in deck.cards}
    depth = coupling.depth(deck.links, q, scheduler.world.contact_thickness) if len(deck.links) else 0.0
    return _summary("mass-modification", deck, sorted(members), walls, count.n, failed, depth)


def run_barrier(path: str, steps: int) -> dict:
    """The barrier contact on the pile of the snapshot at ``path``."""
    from debspring.barrier_contact import BarrierSettings, BarrierStats, BarrierStep, floor_line
    from debspring.spring.deck import REST
    from debspring.spring.world import boxes, near
    from debspring.system import State, System
    scheduler, _ = _load(path)
    deck, world = scheduler.deck, scheduler.world
    members = pile_of(deck)
    sc = world.scene
    h_c = world.contact_thickness
    dmin = h_c - BAND
    # the floor: a node on it sits at ground + h/2, the scene's contact height
    floor = floor_line(sc.flight.ground_height + 0.5 * world.thickness, dmin)
    cards = [deck.cards[k] for k in members]
    lo, hi = boxes([c.state.positions for c in cards])
    still = [o.state.positions for o in deck.cards
             if o.phase == REST and near(lo, hi, o.state.positions, 1e-3).any()]
    systems = [System(world.beam, world.forces(None, c.damping)) for c in cards]
    integ = scheduler.stepper.solver.settling.integrator
    step = BarrierStep(integ, systems, [floor] + still, dmin,
                       BarrierSettings(friction=sc.deck.card_friction),
                       gravity=(0.0, -sc.flight.gravity), drag=world.drag.coefficients,
                       still_friction=[sc.flight.ground_friction] + [sc.deck.card_friction] * len(still))
    states = [c.state for c in cards]
    dt = sc.flight.dt
    stats = BarrierStats()
    walls, failed = [], 0
    with Linearisations() as count:
        for _ in range(steps):
            tic = time.perf_counter()
            states, f = _halving(step, states, dt, stats, 0)
            failed += f
            walls.append(time.perf_counter() - tic)
    for c, s in zip(cards, states):
        c.state = State(s.t, s.positions, s.velocities)
    # min_gap is measured from the band's inner edge, the thickness less BAND
    gap = stats.min_gap if np.isfinite(stats.min_gap) else BAND
    out = _summary("barrier", deck, members, walls, count.n, failed, BAND - gap)
    out["newton_iterations"] = stats.iterations
    out["line_search_cuts"] = stats.cuts
    out["beyond_band_m"] = max(0.0, -gap)      # 0 unless the barrier was breached
    return out


def _halving(step, states, dt: float, stats, depth: int):
    """One step of ``dt``, halved (up to six times) while Newton fails."""
    try:
        return step.step(states, dt, stats), 0
    except RuntimeError:
        if depth >= 6:
            raise
        mid, f1 = _halving(step, states, 0.5 * dt, stats, depth + 1)
        end, f2 = _halving(step, mid, 0.5 * dt, stats, depth + 1)
        return end, 1 + f1 + f2


def _summary(name: str, deck, members: list[int], walls: list[float], linearisations: int,
             failed: int, depth: float) -> dict:
    m = deck.cards[members[0]].beam.masses
    ke = {k: 0.5 * float(np.einsum("n,na,na->", m, deck.cards[k].state.velocities,
                                   deck.cards[k].state.velocities)) for k in members}
    centres = {k: (m @ deck.cards[k].state.positions / m.sum()).tolist() for k in members}
    return {"method": name, "cards": members, "steps": len(walls), "wall_s": float(sum(walls)),
            "step_walls_s": walls, "linearisations": linearisations, "failed_steps": failed,
            "deepest_contact_m": float(depth), "kinetic_energy_J": float(sum(ke.values())),
            "centres_m": centres}


def make_snapshot(n_cards: int, at: float, folder: Path) -> str:
    """Run the default scene's deck of ``n_cards`` to ``at`` s, with the paper's contact
    solver (mass-modification: the method this benchmark lays beside the barrier), and
    return the path of the snapshot of its first world step ending there."""
    from . import deck_cost
    snaps = folder / "snapshots"
    deck_cost.run(n_cards, snapshots=snaps, window=(at, at + 2e-3), max_time=at,
                  contact="mass-modification")
    found = sorted(snaps.glob("step-*.pkl"))
    if not found:
        raise RuntimeError(f"the deck of {n_cards} cards wrote no snapshot at {at} s "
                           "(it ended before: choose a smaller --at)")
    return str(found[0])


#: Top node speed (m/s) under which a card of the pile counts as lying on it at the start.
LYING = 0.3


def compare(path: str, steps: int) -> dict:
    """Both methods on the snapshot at ``path``; their figures and how far apart their
    cards end (centre distance, m, by card; the largest among the cards lying on the pile
    at the start and among all: a card that lands during the run bounces differently off
    a plastic impact, the paper's, and off a barrier, which implicit Euler damps)."""
    scheduler, _ = _load(path)
    lying = {c.index for c in scheduler.deck.cards if c.top_speed() < LYING}
    mm = run_mass_modification(path, steps)
    ipc = run_barrier(path, steps)
    apart = {k: float(np.hypot(*np.subtract(mm["centres_m"][k], ipc["centres_m"][k])))
             for k in ipc["cards"] if k in mm["centres_m"]}
    return {"snapshot": str(path), "steps": steps, "methods": [mm, ipc],
            "centre_difference_m": apart,
            "largest_centre_difference_m": max(apart.values()),
            "largest_centre_difference_lying_m": max((v for k, v in apart.items() if k in lying),
                                                     default=0.0)}


def write(out: Path, data: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "contact_methods.json").write_text(json.dumps(data, indent=2))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    for m in data["methods"]:
        ax.semilogy(np.arange(1, m["steps"] + 1), 1e3 * np.array(m["step_walls_s"]),
                    label=f"{m['method']}: {m['wall_s']:.2f} s, {m['linearisations']} linearisations")
    ax.set_xlabel("step of the pile (flight dt)")
    ax.set_ylabel("wall per step, ms")
    ax.set_title(f"pile of {len(data['methods'][0]['cards'])} cards")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "contact_methods.png", dpi=110)
    plt.close(fig)


def _print(data: dict) -> None:
    for m in data["methods"]:
        print(f"{m['method']:>18}: {m['wall_s']:7.2f} s wall, {m['linearisations']:6d} "
              f"linearisations, {m['failed_steps']:3d} failed steps, deepest contact "
              f"{m['deepest_contact_m']:.2e} m, kinetic energy {m['kinetic_energy_J']:.2e} J")
    print(f"cards {data['methods'][1]['cards']}; largest centre difference "
          f"{data['largest_centre_difference_lying_m']:.2e} m among those lying on the pile at "
          f"the start, {data['largest_centre_difference_m']:.2e} m among all")


def report(out: Path, quick: bool = False) -> dict | None:
    """The ``contacts`` section of ``python -m benchmarks``: the 13-card suit's pile at
    1.02 s for 50 steps (``quick``, about 30 s) or the 52-card deck's at 1.40 s for 300
    (about 3 min); None, with a line saying so, where ipctk is not installed."""
    try:
        import ipctk  # noqa: F401
    except ImportError:
        print("contact methods: skipped, the barrier contact needs the ipc extra "
              "(pip install -e '.[ipc]')")
        return None
    folder = Path(out) / "contact-methods"
    cards, at, steps = (13, 1.02, 50) if quick else (52, 1.40, 300)
    data = compare(make_snapshot(cards, at, folder), steps)
    print(f"contact methods, the pile of the {cards}-card deck at {at} s, {steps} flight steps:")
    _print(data)
    write(folder, data)
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.contact_methods",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("snapshot", nargs="?", default=None,
                    help="a step-<t>.pkl written by benchmarks.deck_cost (default: make one)")
    ap.add_argument("--cards", type=int, default=52, help="deck to snapshot (default 52)")
    ap.add_argument("--at", type=float, default=1.40, help="time to snapshot it at, s (default 1.40)")
    ap.add_argument("--steps", type=int, default=50, help="flight steps of the pile (default 50)")
    ap.add_argument("--out", default="contact-methods", help="folder for the JSON and the chart")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps = {args.steps}: must be at least 1")
    out = Path(args.out)
    path = args.snapshot or make_snapshot(args.cards, args.at, out)
    data = compare(path, args.steps)
    _print(data)
    write(out, data)
    return 0


if __name__ == "__main__":
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    sys.exit(main())
