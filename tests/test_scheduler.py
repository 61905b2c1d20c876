"""The world-step scheduler (debspring.spring.scheduler) through its interfaces, with a
stepper that records its calls: which cards each cluster step moves, and from when.

A card woken while a lagging cluster is brought level must be stepped with that cluster
for the rest of the world step. The 52-card deck showed the failure this guards against:
at 0.9834 s cluster [4..8], levelled from 0.9825 s, woke cards 0 and 1, then stepped on
without them, and passed through them (a node 1.13e-4 m deep).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from debspring.spring.deck import FLIGHT, REST, Deck
from debspring.spring.scheduler import Scheduler
from debspring.system import State

FLIGHT_DT = 1e-3  # s


class _Card:
    """The part of a CardState the scheduler reads: phase, clock, positions, box, speed."""

    def __init__(self, index: int, t: float, x: float, phase: str = FLIGHT) -> None:
        self.index, self.phase, self.awake = index, phase, False
        q = np.column_stack([np.linspace(x, x + 0.05, 5), np.zeros(5)])
        self.state = State(t, q, np.zeros_like(q))

    @property
    def moving(self) -> bool:
        return self.phase == FLIGHT

    def at(self, t: float) -> None:
        self.state = State(t, self.state.positions, self.state.velocities)

    def top_speed(self) -> float:
        return 0.0

    def box(self) -> np.ndarray:
        q = self.state.positions
        return np.stack([q.min(axis=0), q.max(axis=0)])


class _Stepper:
    """Records (members, t0, dt) of each cluster step; the first step from ``wake_at``
    wakes card ``wakes`` (adds it to the members, as ClusterStep.take does)."""

    def __init__(self, deck: Deck, wakes: int, wake_at: float) -> None:
        self.deck, self.wakes, self.wake_at, self.calls = deck, wakes, wake_at, []

    def take(self, members: set[int], dt: float, depth: int) -> None:
        t0 = min(self.deck.cards[k].state.t for k in members)
        self.calls.append((sorted(members), t0, dt))
        if abs(t0 - self.wake_at) < 1e-12 and self.wakes not in members:
            self.deck.cards[self.wakes].phase = FLIGHT
            self.deck.cards[self.wakes].at(t0)
            members.add(self.wakes)
        for k in members:
            self.deck.cards[k].at(t0 + dt)


def _scheduler(cards: list[_Card], linked: tuple[int, int], wakes: int, wake_at: float):
    deck = Deck(cards)
    deck.links = SimpleNamespace(a=np.array([linked[0]]), b=np.array([linked[1]]))
    deck.time = max(c.state.t for c in cards)
    scene = SimpleNamespace(flight=SimpleNamespace(dt=FLIGHT_DT),
                            release=SimpleNamespace(dt=1e-4), hand=SimpleNamespace(dt=1e-3))
    world = SimpleNamespace(scene=scene, contact_thickness=3e-4)
    stepper = _Stepper(deck, wakes, wake_at)
    sleeping = SimpleNamespace(wake_held=lambda dt: set())
    return Scheduler(world, deck, sleeping, stepper), stepper


def test_a_card_woken_while_levelling_steps_with_the_cluster():
    # card 0 lags a flight step behind card 1 (they touch); levelling card 0 wakes card 2
    cards = [_Card(0, 0.0, 0.0), _Card(1, FLIGHT_DT, 0.01), _Card(2, FLIGHT_DT, 0.5, REST)]
    sched, stepper = _scheduler(cards, (0, 1), wakes=2, wake_at=0.0)
    sched.advance(FLIGHT_DT)
    assert stepper.calls[0] == ([0], 0.0, pytest.approx(FLIGHT_DT))
    members, t0, dt = stepper.calls[-1]
    assert members == [0, 1, 2]
    assert t0 == pytest.approx(FLIGHT_DT) and dt == pytest.approx(FLIGHT_DT)
    assert all(c.state.t == pytest.approx(2 * FLIGHT_DT) for c in cards)


def test_a_cluster_already_level_is_stepped_once():
    cards = [_Card(0, 0.0, 0.0), _Card(1, 0.0, 0.01), _Card(2, 0.0, 0.5, REST)]
    sched, stepper = _scheduler(cards, (0, 1), wakes=2, wake_at=-1.0)
    sched.advance(FLIGHT_DT)
    assert stepper.calls == [([0, 1], 0.0, pytest.approx(FLIGHT_DT))]
    assert cards[2].state.t == pytest.approx(FLIGHT_DT)      # a still card keeps the world's time


def test_clusters_join_the_cards_whose_boxes_come_within_their_reach():
    """Scheduler.clusters (every pair of boxes at once) against the pair-by-pair rule:
    boxes within twice the contact thickness plus what both cards may cover in the step
    (world.boxes_meet), and cards joined by a contact; twelve cards at random places and
    speeds."""
    from debspring.spring.deck import groups
    from debspring.spring.world import boxes_meet
    rng = np.random.default_rng(3)
    cards = [_Card(k, 0.0, float(x)) for k, x in enumerate(rng.uniform(0.0, 0.4, 12))]
    for c in cards:
        c.state = State(0.0, c.state.positions + [0.0, rng.uniform(0.0, 3e-3)],
                        c.state.velocities)
        speed = float(rng.uniform(0.0, 3.0))
        c.top_speed = lambda s=speed: s
    sched, _ = _scheduler(cards, (0, 11), wakes=-1, wake_at=-1.0)
    dt, h2 = FLIGHT_DT, 2.0 * 3e-4
    pairs = [(0, 11)] + [(a.index, b.index) for i, a in enumerate(cards) for b in cards[i + 1:]
                         if boxes_meet(a.state.positions, b.state.positions,
                                       h2 + 2.0 * dt * a.top_speed() + 2.0 * dt * b.top_speed())]
    expected = groups(list(range(12)), pairs)
    got = sched.clusters(cards, dt)
    assert sorted(map(sorted, got)) == sorted(map(sorted, expected))
    assert 1 < len(got) < 12                       # some cards joined, not all


def test_the_compiled_cluster_pairs_are_the_numpy_reference():
    """bookkeeping_kernel.near_pairs against scheduler.near_pairs (the boxes' test of
    every pair at once, the margin summed row first), to the bit: random boxes of one
    to twelve cards, on a 1 cm grid, so that many edges coincide."""
    import numpy as np
    import pytest

    from debspring import kernels
    from debspring.spring import bookkeeping_kernel
    from debspring.spring.scheduler import near_pairs
    if not kernels.COMPILED:
        pytest.skip("numba is absent: the clusters take the NumPy form")
    rng = np.random.default_rng(5)
    found = 0
    for trial in range(300):
        n = 1 + trial % 12
        lo = rng.uniform(-0.1, 0.1, (n, 2)).round(2)
        hi = lo + rng.uniform(0.0, 0.05, (n, 2)).round(2)
        reach = rng.uniform(0.0, 0.02, n).round(2) * (trial % 3 > 0)
        both = np.concatenate([lo, hi], axis=1).reshape(-1, 2, 2)     # card_boxes' views
        got = bookkeeping_kernel.near_pairs(both[:, 0], both[:, 1], reach, 2e-3)
        want = near_pairs(both[:, 0], both[:, 1], reach, 2e-3)
        assert got == want
        found += len(want)
    assert found > 0
