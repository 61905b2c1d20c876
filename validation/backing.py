"""What stands behind a card when it springs: card 1's ejection against each backing, by
node count and by release step.

``python -m validation backing [SCENE] --out DIR [--level quick|full]`` (:func:`study`)
and section 10 of the report (:func:`run`) run card 1 of the scene alone
(``deck.n_cards = 1``, to ``MAX_TIME`` s after its release) against

* ``reserve``: the rest of the deck's front card, held in the hand and pushed back
  (``deck.last_stack = "card"``, the default; card-card contact), what every card of a
  deck has behind it but the last;
* ``still``: the same card kept still (card-card contact with a card of infinite mass):
  whether the backing's give matters;
* ``frozen``: the rest of the deck as a rigid fitted curve (``last_stack = "frozen"``,
  the paper's; obstacle contact);
* ``one-way``: the still card with card-card contact one way only (the front card's nodes
  on the backing's segments, not the backing's nodes on the front card's): what the
  obstacle contact, one-way by construction, leaves out;
* ``polyline``: the reserve's shape as a still polyline through the obstacle contact: the
  obstacle path on the card-card path's geometry;
* ``none``: nothing behind it, the thumb alone;

on the node ladder N = (N0 - 1) 2^k + 1 at the scene's steps and on the step ladder
release.dt / 2^j at N0 (flight.dt is left: the ejection is measured at the release). It
writes ``backing.csv`` (a row a run), ``backing.json`` and ``backing.png``, and prints the
table; ``docs/deck/README.md`` (tenth session) reads the full study.

``still``, ``one-way`` and ``polyline`` are not scene options: they are made here, for the
length of a run, by standing in for :meth:`debspring.spring.sleeping.Sleeping.asleep_near`
(the reserve becomes a still contact partner and is never woken), for
:func:`debspring.coupling.detect` and :func:`debspring.detect_kernel.candidates` (no new
contact of the reserve's nodes) and for
:meth:`debspring.spring.world.World.frozen_stack` (a :class:`debspring.obstacles.Polyline`
of the shifted shape in place of the fitted curve).
"""

from __future__ import annotations

import csv
import json
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from debspring import Scene, card_spring, load_scene
from debspring import coupling, detect_kernel
from debspring.contact import Polyline
from debspring.spring import sleeping as sleeping_module
from debspring.spring import world as world_module

from .results import Section
from .tolerances import Tolerances

#: The backings, in the order of the table.
BACKINGS = ("reserve", "still", "one-way", "frozen", "polyline", "none")
#: The deck's last_stack each backing runs with.
LAST_STACK = {"reserve": "card", "still": "card", "one-way": "card", "frozen": "frozen",
              "polyline": "frozen", "none": "none"}
#: Simulated time after the release, s: the card has left the hand well before (about 11 ms).
MAX_TIME = 0.02
#: Ladder levels (k of the node ladder, j of the step ladder) by level of the study.
LEVELS = {"quick": dict(nodes=(0, 1), steps=(0, 1)), "full": dict(nodes=(0, 1, 2), steps=(0, 1, 2, 3))}
COLUMNS = ("backing", "n_nodes", "release_dt_s", "ejection_speed_m_s", "ejection_angle_deg",
           "leave_time_s", "max_card_penetration_m", "status", "wall_s")


def _check(name: str) -> None:
    """ValueError unless ``name`` is one of :data:`BACKINGS`."""
    if name not in BACKINGS:
        raise ValueError(f"backing = {name!r}: allowed: {', '.join(map(repr, BACKINGS))}")


@contextmanager
def backing(name: str) -> Iterator[None]:
    """Make the backing ``name`` for the runs inside (the stand-ins of the module
    docstring for ``still``, ``one-way`` and ``polyline``; nothing for the others), and
    put back what they replaced."""
    _check(name)
    saved: list[tuple[Any, str, Any]] = []
    try:
        if name in ("still", "one-way"):
            saved += _still()
        if name == "one-way":
            saved += _one_way()
        if name == "polyline":
            saved += _polyline()
        yield
    finally:
        for cls, key, value in reversed(saved):
            setattr(cls, key, value)


def _still() -> list[tuple[Any, str, Any]]:
    """The reserve a still contact partner, never woken; what was replaced."""
    cls = sleeping_module.Sleeping
    saved = [(cls, k, cls.__dict__[k]) for k in ("asleep_near", "wake_held", "wake_touched")]
    near = cls.asleep_near

    def asleep_near(self, moving, dt):
        out = near(self, moving, dt)
        if self.deck.reserve is not None:
            out[self.deck.reserve.index] = self.deck.reserve.state.positions
        return out
    cls.asleep_near = asleep_near
    cls.wake_held = lambda self, dt: set()
    cls.wake_touched = lambda self, trials: set()
    return saved


def _one_way() -> list[tuple[Any, str, Any]]:
    """No new card-card contact of the reserve's nodes (card 1: :func:`run_one` deals one
    card); what was replaced."""
    detect, search = coupling.detect, detect_kernel.candidates

    def one_way(a, b, *args, **kwargs):
        return coupling.CardContacts.empty() if a == 1 else detect(a, b, *args, **kwargs)

    def one_way_search(pairs, *args):
        # the compiled search of the steps' candidates and the passes' new contacts
        mine = [(a, b) for a, b in pairs if a != 1]
        return search(mine, *args) if mine else coupling.CardContacts.empty()
    saved = [(coupling, "detect", detect), (detect_kernel, "candidates", search)]
    coupling.detect, detect_kernel.candidates = one_way, one_way_search
    return saved


def _polyline() -> list[tuple[Any, str, Any]]:
    """The frozen stack a still polyline of the shifted shape; what was replaced."""
    cls = world_module.World
    saved = [(cls, "frozen_stack", cls.__dict__["frozen_stack"])]

    def frozen_stack(self, shape, k, spacing=None):
        s = self.spacing if spacing is None else spacing
        q = shape - (k + 1) * s * self.front
        return Polyline("stack", -1, q, np.zeros_like(q), self.stack_offset,
                        self.scene.deck.card_friction)
    cls.frozen_stack = frozen_stack
    return saved


def run_one(scene: Scene, name: str, n_nodes: int, release_dt: float) -> dict[str, Any]:
    """Card 1 of ``scene`` alone against backing ``name`` at ``n_nodes`` and ``release_dt``
    (s): a row of :data:`COLUMNS` (SI units, the angle in degrees)."""
    _check(name)
    one = scene.replace(deck={"n_cards": 1, "last_stack": LAST_STACK[name]},
                        model={"n_nodes": n_nodes}, release={"dt": release_dt},
                        flight={"max_time": MAX_TIME}, output={"render": False, "progress": False})
    tic = time.perf_counter()
    with backing(name):
        r = card_spring(one)
    c = r.cards[0]
    return {"backing": name, "n_nodes": n_nodes, "release_dt_s": release_dt,
            "ejection_speed_m_s": c.ejection_speed, "ejection_angle_deg": c.ejection_angle,
            "leave_time_s": c.leave_time, "max_card_penetration_m": r.max_card_penetration,
            "status": r.status, "wall_s": time.perf_counter() - tic}


def study(scene: Scene | str = "default", level: str = "full",
          backings: tuple[str, ...] = BACKINGS, progress: bool = True) -> list[dict[str, Any]]:
    """Every backing on both ladders (:data:`LEVELS`); the rows of :func:`run_one`."""
    if level not in LEVELS:
        raise ValueError(f"level = {level!r}: allowed: {', '.join(map(repr, LEVELS))}")
    scene = load_scene(scene) if isinstance(scene, str) else scene
    n0, dt0 = scene.model.n_nodes, scene.release.dt
    lv = LEVELS[level]
    points = [((n0 - 1) * 2 ** k + 1, dt0) for k in lv["nodes"]]
    points += [(n0, dt0 / 2 ** j) for j in lv["steps"] if j > 0]
    rows = []
    for name in backings:
        for n, dt in points:
            rows.append(run_one(scene, name, n, dt))
            if progress:
                r = rows[-1]
                print(f"backing {name:8s} N = {n:3d} release.dt = {dt:.3g} s: "
                      f"{r['ejection_speed_m_s']:.5f} m/s {r['ejection_angle_deg']:.3f} deg "
                      f"({r['wall_s']:.1f} s)", flush=True)
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a fixed-width table."""
    out = [f"{'backing':9s} {'N':>4s} {'release.dt s':>12s} {'speed m/s':>10s} {'angle deg':>10s} "
           f"{'pen m':>9s}"]
    for r in rows:
        out.append(f"{r['backing']:9s} {r['n_nodes']:4d} {r['release_dt_s']:12.3g} "
                   f"{r['ejection_speed_m_s']:10.5f} {r['ejection_angle_deg']:10.3f} "
                   f"{r['max_card_penetration_m']:9.2e}")
    return "\n".join(out)


def write(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """backing.csv, backing.json and backing.png in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "backing.csv", out / "backing.json", out / "backing.png"]
    with paths[0].open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    paths[1].write_text(json.dumps({"max_time_s": MAX_TIME, "rows": rows}, indent=1))
    _chart(rows, paths[2])
    return paths


def _chart(rows: list[dict[str, Any]], path: Path) -> None:
    """How card 1's ejection angle (deg) and speed (relative) move from each backing's run at
    the scene's resolution, against N (at the scene's step) and against release.dt (at the
    scene's N), a line a backing; the legend gives the values at the scene's resolution."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col", sharey="row")
    dt0 = max(r["release_dt_s"] for r in rows)
    n0 = min(r["n_nodes"] for r in rows)
    for name in dict.fromkeys(r["backing"] for r in rows):
        mine = [r for r in rows if r["backing"] == name]
        base = next(r for r in mine if r["n_nodes"] == n0 and r["release_dt_s"] == dt0)
        label = f"{name}: {base['ejection_speed_m_s']:.4f} m/s, {base['ejection_angle_deg']:.2f} deg"
        ladders = ([r for r in mine if r["release_dt_s"] == dt0], "n_nodes"), \
            ([r for r in mine if r["n_nodes"] == n0], "release_dt_s")
        for col, (ladder, key) in enumerate(ladders):
            ladder = sorted(ladder, key=lambda r: r[key])
            x = [r[key] for r in ladder]
            axes[0, col].plot(x, [r["ejection_angle_deg"] - base["ejection_angle_deg"] for r in ladder],
                              "o-", label=label)
            axes[1, col].plot(x, [r["ejection_speed_m_s"] / base["ejection_speed_m_s"] - 1.0
                                  for r in ladder], "o-")
    for ax in axes.ravel():
        ax.set_xscale("log", base=2)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("ejection angle change, deg")
    axes[1, 0].set_ylabel("ejection speed change, relative")
    axes[1, 0].set_xlabel("nodes N")
    axes[1, 1].set_xlabel("release.dt, s")
    axes[0, 0].set_title(f"by node count (release.dt = {dt0:g} s)")
    axes[0, 1].set_title(f"by release step (N = {n0})")
    axes[0, 1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(section: Section, level: str, tolerances: Tolerances) -> None:
    """Section 10 of the report: the default scene's card 1 against each backing (quick: at
    the scene's resolution; full: :func:`study`'s ladders, with the chart)."""
    scene = load_scene("default")
    n0, dt0 = scene.model.n_nodes, scene.release.dt
    rows = study(scene, level, progress=False) if level == "full" else \
        [run_one(scene, name, n0, dt0) for name in BACKINGS]
    at = {r["backing"]: r for r in rows if r["n_nodes"] == n0 and r["release_dt_s"] == dt0}
    angle = {k: r["ejection_angle_deg"] for k, r in at.items()}
    section.text.append(
        "Card 1 of the default scene alone, to 20 ms after its release, against what stands "
        "behind it: the reserve (the rest of the deck's front card, held and pushed back: "
        "what every card of a deck has behind it), the same card kept still, the same card "
        "with card-card contact one way only (its nodes left out), the rigid frozen stack "
        "(the paper's; obstacle contact), the reserve's shape as a still polyline through "
        f"the obstacle contact, and nothing (the thumb alone). At {n0} nodes a held card and a "
        f"still one give ejection angles {abs(angle['still'] - angle['reserve']):.3f} deg "
        "apart: the backing's give does not matter. One-way card-card contact gives what the "
        f"obstacle contact gives on the same shape ({abs(angle['one-way'] - angle['polyline']):.2f} "
        "deg apart): the backing's end nodes pressing on the front card, which only two-way "
        f"contact holds off, decide {angle['still'] - angle['one-way']:.1f} deg, and the frozen "
        f"stack, one-way and rigid, ejects the card {angle['reserve'] - angle['frozen']:.1f} deg "
        "lower than the reserve (docs/deck/README.md, tenth session).")
    section.add_table("backing", "Card 1's ejection against each backing",
                      ["backing", "nodes", "release.dt, s", "ejection speed, m/s",
                       "ejection angle, deg", "card penetration, m"],
                      [[r["backing"], r["n_nodes"], r["release_dt_s"], r["ejection_speed_m_s"],
                        r["ejection_angle_deg"], r["max_card_penetration_m"]] for r in rows])
    if level == "full":
        path = section.out_dir / "backing.png"
        _chart(rows, path)
        section.add_figure(path, "Card 1's ejection angle and speed against N and release.dt, "
                                 "each backing from its run at the scene's resolution.")
    case = f"{n0} nodes"
    section.checks.append(tolerances.check("backing.max_still_against_held_deg", case,
                                           abs(angle["still"] - angle["reserve"])))
    section.checks.append(tolerances.check("backing.max_one_way_against_obstacle_deg", case,
                                           abs(angle["one-way"] - angle["polyline"])))
