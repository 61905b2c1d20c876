"""The deck benchmark's snapshots replay the run they came from exactly.

``benchmarks.deck_cost --snapshot-window`` pickles the stepping machinery after each world
step in a window; ``benchmarks.replay_step`` replays one. A slow or wrong world step of a
long deck run is only worth replaying if the replay is the run: stepped from the snapshot
after world step k, the deck must reach the snapshot after step k + 1 to the bit.
"""

from __future__ import annotations

import io
import pickle

import numpy as np

from benchmarks import deck_cost, replay_step


def test_a_snapshot_replays_to_the_next_one_to_the_bit(tmp_path):
    # one card in flight from 0.20 s to 0.21 s: a world step every 1 ms
    deck_cost.run(n_cards=1, snapshots=tmp_path, window=(0.20, 0.21))
    files = sorted(tmp_path.glob("step-*.pkl"))
    assert len(files) >= 2
    log = io.StringIO()
    records, deck = replay_step.replay(str(files[0]), steps=1, out=log)
    assert records and all(r["outcome"] == "accepted" for r in records)
    assert log.getvalue().count("world step") == 1
    with open(files[1], "rb") as f:
        recorded = pickle.load(f)[0].deck
    assert deck.time == recorded.time
    for mine, theirs in zip(deck.cards, recorded.cards, strict=True):
        assert np.array_equal(mine.state.positions, theirs.state.positions)
        assert np.array_equal(mine.state.velocities, theirs.state.velocities)


def test_cluster_times_count_what_the_scheduler_counts():
    # two cards to 0.7 s: releases, flight and a landing, with halved steps (two, on the
    # floor). The timing wrapper sees every try; its failed tries are the scheduler's
    # halvings, counted apart
    timed = deck_cost.run(n_cards=2, max_time=0.7)["figures"]
    steps = timed["cluster_steps"]
    failed = sum(v["tries"] for k, v in steps["by_kind"].items() if k.endswith("failed"))
    assert failed == sum(timed["halvings"].values()) > 0
    assert {k.split()[0] for k in steps["by_kind"]} <= {"release", "air", "landing", "pile"}
    assert abs(sum(steps["share"].values()) - 1.0) < 1e-12
    assert sum(v["wall_s"] for v in steps["by_kind"].values()) <= timed["wall_time_s"]
