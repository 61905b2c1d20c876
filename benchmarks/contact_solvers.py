"""The scene's two contact solvers side by side on the same scenes (issue 13, item 1).

``python -m benchmarks --only solvers [--quick]`` runs the default scene (four cards) and,
without ``--quick``, the 13-card suit, with ``model.contact = "semismooth"`` (the
default) and ``"mass-modification"`` (the paper's), the two alternating in this process
so that a machine's drift falls on both. It prints and writes to ``contact_solvers.csv``
per run: wall time, simulated time, card 1's ejection, the halved, unresolved, deep and
forced steps, active-set passes per step attempt, card penetration and the smallest
dissipation entry; and the ratio of the medians of wall time. The 52-card deck is
``python -m benchmarks.deck_cost --cards 52 --contact NAME`` (minutes a run;
docs/deck/README.md has three decks under both).
"""

from __future__ import annotations

import csv
import statistics
import time
from pathlib import Path

SOLVERS = ("semismooth", "mass-modification")
SUIT = ["AS", "2S", "3S", "4S", "5S", "6S", "7S", "8S", "9S", "10S", "JS", "QS", "KS"]
COLUMNS = ["scene", "contact", "wall_s", "simulated_s", "ejection_speed_m_s", "ejection_angle_deg",
           "halvings", "unresolved", "deep", "forced", "passes_per_solve",
           "max_card_penetration_m", "min_dissipation_entry_J"]


def _scene(name: str, contact: str, flight: dict | None = None):
    from debspring import load_scene
    scene = load_scene("default").replace(model={"contact": contact},
                                          output={"render": False, "progress": False},
                                          flight=flight or {})
    if name == "suit":
        scene = scene.replace(deck={"n_cards": 13, "faces": SUIT})
    return scene


def measure(name: str, contact: str, flight: dict | None = None) -> dict:
    """One run of scene ``name`` ("default" or "suit") with the ``contact`` solver: the
    figures of :data:`COLUMNS`."""
    from debspring.spring import CardSpring
    spring = CardSpring(_scene(name, contact, flight))
    tic = time.perf_counter()
    res = spring.run()
    wall = time.perf_counter() - tic
    s = res.summary()
    first = s["cards"][0]
    stats = spring.stats
    return dict(zip(COLUMNS, [
        name, contact, wall, s["simulated_time_s"], first["ejection_speed"], first["ejection_angle"],
        sum(stats.get("halvings", {}).values()), res.unresolved_steps, res.deep_contact_steps,
        res.forced_steps, stats.get("passes", 0) / max(stats.get("solves", 0), 1),
        res.max_card_penetration,
        min(min(c["energy"][k] for k in ("damping", "drag", "friction", "contact"))
            for c in s["cards"])]))


def run(quick: bool = False, repeats: int | None = None, flight: dict | None = None) -> list[dict]:
    """Every scene and solver, ``repeats`` times (2, 1 with ``quick``), the solvers
    alternating; a warm-up run first compiles the kernels."""
    measure("default", SOLVERS[0], {"max_time": 0.02})
    repeats = repeats or (1 if quick else 2)
    rows = []
    for name in ("default",) if quick else ("default", "suit"):
        for _ in range(repeats):
            for contact in SOLVERS:
                rows.append(measure(name, contact, flight))
    return rows


def report(out: Path, quick: bool = False) -> list[dict]:
    """Print the section and write ``contact_solvers.csv`` to ``out``."""
    print("\n## The scene's contact solvers side by side (model.contact)\n")
    rows = run(quick)
    print("| scene | solver | wall | simulated | card 1 ejects | halvings | unresolved/deep/forced "
          "| passes a step | penetration | smallest entry |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['scene']} | {r['contact']} | {r['wall_s']:.2f} s | {r['simulated_s']:.3f} s | "
              f"{r['ejection_speed_m_s']:.6f} m/s {r['ejection_angle_deg']:.4f} deg | {r['halvings']} | "
              f"{r['unresolved']}/{r['deep']}/{r['forced']} | {r['passes_per_solve']:.2f} | "
              f"{r['max_card_penetration_m']:.2e} m | {r['min_dissipation_entry_J']:+.2e} J |")
    for name in sorted({r["scene"] for r in rows}):
        wall = {c: statistics.median(r["wall_s"] for r in rows if r["scene"] == name and r["contact"] == c)
                for c in SOLVERS}
        print(f"\n{name}: semismooth / mass-modification wall = "
              f"{wall['semismooth'] / wall['mass-modification']:.2f}")
    with open(Path(out) / "contact_solvers.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    return rows
