"""The deck's cost as a spread, not one number: the default deck and its neighbours whose
releases are a millisecond or two closer or further apart (issue 13).

A deck is chaotic: a change that moves one card by a micrometre gives another pile, and
the wall time follows the piles (one big pile that rings or slides for a second costs a
minute). One deck's wall time is then one sample, and two engines compared on one deck
can rank either way. This benchmark runs ``deck.release_interval`` at several values
around the default 0.05 s, each deck in its own process (``--workers`` at once, one a
core), and reports the median with the spread, beside every deck's physics: all cards
released, landed and at rest, no step unresolved, or kept at the smallest step deep or
making energy, the penetrations, the energy closure and the smallest dissipation entry.

``python -m benchmarks.deck_spread [--cards 52] [--intervals 0.048 0.049 0.05 0.051 0.052]
[--workers 2] [--contact NAME] [--out DIR]`` writes ``deck_spread.csv`` (a row a deck),
``deck_spread.json`` (every deck's figures of :func:`benchmarks.deck_cost.run` and the
summary) and ``deck_spread.png`` (each deck's wall time split by what its clusters did).
Decks run two at once take about 12 % longer than one alone (the machine's memory is
shared): the JSON records how many ran at once. It exits 1 if any deck's physics fails.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from benchmarks.scenes import DECK_TARGET

#: deck.release_interval values (s) of the spread: the default deck and four neighbours.
INTERVALS = (0.048, 0.049, 0.050, 0.051, 0.052)
#: The issue's target for the 52-card deck's wall time (s).
TARGET_S = DECK_TARGET
#: What each deck must show (issue 13): m, m, and the closure's share of the hand's work.
MAX_CARD_PENETRATION = 1e-5
MAX_GROUND_PENETRATION = 1e-6
MAX_CLOSURE = 1e-6
KINDS = ("pile", "release", "air", "landing")


def _one(args: tuple[int, float, str | None]) -> dict:
    """One deck (in a worker process): its figures, without the per-step table."""
    n_cards, interval, contact = args
    from benchmarks import deck_cost
    return deck_cost.run(n_cards, contact=contact, release_interval=interval)["figures"]


def _failed(job: tuple[int, float, str | None], exc: BaseException) -> dict:
    """The figures of a deck whose run raised: its status and message, no numbers."""
    n_cards, interval, contact = job
    return {"cards": n_cards, "release_interval_s": interval, "contact": contact,
            "status": "error", "message": f"{type(exc).__name__}: {exc}",
            **{key: float("nan") for key in _COLUMNS if key != "release_interval_s"},
            "slept_card_steps": 0, "card_steps": 0}


def physics_failures(fig: dict) -> list[str]:
    """What one deck's figures break of the issue's physics (empty: nothing)."""
    if fig["status"] == "error":
        return [f"error: {fig['message']}"]
    n = fig["cards"]
    bad = []
    if fig["status"] != "ok":
        bad.append(f"status {fig['status']}")
    for key in ("released", "landed", "at_rest"):
        if fig[key] != n:
            bad.append(f"{key} {fig[key]} of {n}")
    # the "unresolved or capped steps": also those kept at the smallest step
    # although left too deep, or making energy (deep and forced)
    for key, what in (("unresolved_steps", "unresolved"), ("deep_contact_steps", "deep"),
                      ("forced_steps", "forced")):
        if fig[key]:
            bad.append(f"{fig[key]} {what} step{'s' if fig[key] > 1 else ''}")
    if fig["max_card_penetration_m"] > MAX_CARD_PENETRATION:
        bad.append(f"card penetration {fig['max_card_penetration_m']:.3g} m")
    if fig["max_ground_penetration_m"] > MAX_GROUND_PENETRATION:
        bad.append(f"floor penetration {fig['max_ground_penetration_m']:.3g} m")
    if not fig["energy_closure"] <= MAX_CLOSURE:
        bad.append(f"energy closure {fig['energy_closure']:.3g}")
    if not fig["min_dissipation_entry_J"] >= 0.0:
        bad.append(f"dissipation entry {fig['min_dissipation_entry_J']:.3g} J")
    return bad


def wall_by_kind(fig: dict) -> dict[str, float]:
    """Wall time (s) of the deck's cluster tries by what their cards did (deck_cost's
    ``cluster_steps``), every size and ending summed."""
    rows = fig.get("cluster_steps", {}).get("by_kind", {})
    return {kind: sum(v["wall_s"] for k, v in rows.items() if k.split()[0] == kind)
            for kind in KINDS}


def _done(fig: dict, n: int, total: int, progress: bool) -> dict:
    """A finished deck's figures, with its physics verdict; a progress line on stderr."""
    fig["physics_failures"] = physics_failures(fig)
    fig["wall_by_kind_s"] = wall_by_kind(fig)
    if progress:
        print(f"deck_spread: deck {n + 1} of {total} (release_interval "
              f"{fig['release_interval_s']:.3f} s) done in {fig['wall_time_s']:.0f} s, physics "
              f"{'; '.join(fig['physics_failures']) or 'ok'}", file=sys.stderr, flush=True)
    return fig


def run(n_cards: int = 52, intervals=INTERVALS, workers: int = 2,
        contact: str | None = None, progress: bool = True) -> dict:
    """Every deck of the spread (deck.release_interval = each of ``intervals``, s),
    ``workers`` at once; ``{"decks": [figures], "summary": {...}}``. ``progress``: a line
    on stderr as each deck ends."""
    jobs = [(n_cards, float(t), contact) for t in intervals]
    decks: list[dict | None] = [None] * len(jobs)
    if workers <= 1:
        for i, job in enumerate(jobs):
            try:
                fig = _one(job)
            except Exception as exc:
                fig = _failed(job, exc)
            decks[i] = _done(fig, i, len(jobs), progress)
    else:
        # spawned workers start clean (no inherited BLAS pools) and read the pinned
        # thread counts from the environment
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_one, job): i for i, job in enumerate(jobs)}
            for n, fut in enumerate(as_completed(futures)):
                job = jobs[futures[fut]]
                try:
                    fig = fut.result()
                except Exception as exc:     # one deck that breaks loses none of the others
                    fig = _failed(job, exc)
                decks[futures[fut]] = _done(fig, n, len(jobs), progress)
    walls = np.array([d["wall_time_s"] for d in decks], float)
    ran = walls[np.isfinite(walls)] if len(walls) else walls    # the decks that ended
    stat = (lambda f: float(f(ran))) if ran.size else (lambda f: float("nan"))
    summary = {
        "cards": n_cards, "decks": len(decks), "at_once": max(1, min(workers, len(decks))),
        "contact": decks[0]["contact"] if decks else contact,
        "median_wall_s": stat(np.median), "min_wall_s": stat(np.min), "max_wall_s": stat(np.max),
        # the target is the 52-card deck's
        "decks_within_target": int(np.sum(walls <= TARGET_S)) if n_cards == 52 else None,
        "target_s": TARGET_S if n_cards == 52 else None,
        "physics_ok": all(not d["physics_failures"] for d in decks),
    }
    return {"decks": decks, "summary": summary}


_COLUMNS = ("release_interval_s", "wall_time_s", "simulated_s", "world_steps", "unresolved_steps",
            "deep_contact_steps", "forced_steps", "max_card_penetration_m",
            "max_ground_penetration_m", "energy_closure", "min_dissipation_entry_J")


def write(out: Path, data: dict) -> None:
    """deck_spread.csv, .json and .png into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    decks = data["decks"]
    with open(out / "deck_spread.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([*_COLUMNS, "slept_share", *(f"{k}_s" for k in KINDS), "physics"])
        for d in decks:
            w.writerow([d[c] for c in _COLUMNS]
                       + [d["slept_card_steps"] / max(d["card_steps"], 1)]
                       + [d["wall_by_kind_s"][k] for k in KINDS]
                       + ["; ".join(d["physics_failures"]) or "ok"])
    (out / "deck_spread.json").write_text(json.dumps(data, indent=2), encoding="utf-8")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = data["summary"]
    f, a = plt.subplots(figsize=(9, 4), dpi=110)
    x = np.arange(len(decks))
    bottom = np.zeros(len(decks))
    for kind in KINDS:
        h = np.array([d["wall_by_kind_s"][kind] for d in decks])
        a.bar(x, h, bottom=bottom, label=kind)
        bottom += h
    rest = np.array([d["wall_time_s"] for d in decks]) - bottom
    a.bar(x, np.maximum(rest, 0.0), bottom=bottom, color="0.8", label="outside the cluster steps")
    a.axhline(s["median_wall_s"], color="k", lw=1, label=f"median {s['median_wall_s']:.0f} s")
    if s["target_s"] is not None:
        a.axhline(s["target_s"], color="C3", ls="--", lw=1, label=f"target {s['target_s']:.0f} s")
    a.set_xticks(x, [f"{1e3 * d['release_interval_s']:.0f} ms" for d in decks])
    a.set_xlabel("deck.release_interval")
    a.set_ylabel("wall time (s)")
    a.set_title(f"{s['cards']} cards, {s['contact']}: {s['decks']} decks, {s['at_once']} at once")
    a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    f.tight_layout()
    f.savefig(out / "deck_spread.png")
    plt.close(f)


def table(data: dict) -> str:
    """The spread as printed lines."""
    lines = [f"{'interval':>9} {'wall s':>7} {'sim s':>6} {'pile s':>7} {'release s':>9} "
             f"{'air s':>6} {'pen m':>8}  physics"]
    for d in data["decks"]:
        k = d["wall_by_kind_s"]
        lines.append(f"{d['release_interval_s']:9.3f} {d['wall_time_s']:7.1f} {d['simulated_s']:6.2f} "
                     f"{k['pile']:7.1f} {k['release']:9.1f} {k['air']:6.1f} "
                     f"{d['max_card_penetration_m']:8.2e}  {'; '.join(d['physics_failures']) or 'ok'}")
    s = data["summary"]
    within = "" if s["target_s"] is None else \
        f"{s['decks_within_target']} of {s['decks']} decks within {s['target_s']:.0f} s; "
    lines.append(f"median {s['median_wall_s']:.1f} s (min {s['min_wall_s']:.1f}, max "
                 f"{s['max_wall_s']:.1f}); {within}{s['at_once']} at once; physics "
                 f"{'ok' if s['physics_ok'] else 'FAILED'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.deck_spread",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--cards", type=int, default=52, help="cards in each deck (default 52)")
    ap.add_argument("--intervals", type=float, nargs="+", default=list(INTERVALS),
                    help="deck.release_interval values, s (default: 0.048 to 0.052 by 0.001)")
    ap.add_argument("--workers", type=int, default=2, help="decks at once (default 2, one a core)")
    ap.add_argument("--contact", default=None, help="the contact solver (model.contact; default: the scene's)")
    ap.add_argument("--out", default="benchmark-results", help="output folder")
    args = ap.parse_args(argv)
    if args.cards < 1:
        ap.error(f"--cards must be at least 1, got {args.cards}")
    if args.workers < 1:
        ap.error(f"--workers must be at least 1, got {args.workers}")
    if any(not t > 0.0 for t in args.intervals):
        ap.error(f"--intervals must all be > 0 s, got {args.intervals}")
    data = run(args.cards, args.intervals, args.workers, args.contact)
    write(Path(args.out), data)
    print(table(data))
    return 0 if data["summary"]["physics_ok"] else 1


if __name__ == "__main__":
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    sys.exit(main())
