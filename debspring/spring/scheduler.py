"""World steps: islands of cards stepped apart, at their own rate, each halved on its own.

Every cluster of moving cards that may touch within a flight step (joined by a contact,
or with boxes closer than both may cover) is stepped on its own, and split in halves on
its own while its step is rejected, so one hard impact does not make every card of the
deck take tiny steps. Multi-rate: while a card is released the world steps at
``release.dt``, but a cluster with no card in the release or pushed in the hand keeps
``flight.dt``: it lags the world by less than one flight step and steps once the world has
gone a flight step past it. Cards that come together at different times are brought level
first. Sleeping cards are in no cluster: they cost nothing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import ConvergenceError
from ..system import State
from . import bookkeeping_kernel
from .deck import HELD, RELEASE, CardState, Deck, card_boxes, groups
from .sleeping import Sleeping
from .step import MAX_HALVINGS, ClusterStep
from .world import World

Array = NDArray[np.float64]


def _reason(exc: ConvergenceError) -> str:
    """Why a step was halved, without its numbers: "card contacts make J of energy"."""
    words = str(exc).split(" (time=")[0].split()
    return " ".join(w for w in words if not any(ch.isdigit() for ch in w))


class Scheduler:
    """Advances the world by steps.

    Parameters
    ----------
    world, deck, sleeping : the run's
    stepper : the ClusterStep
    """

    def __init__(self, world: World, deck: Deck, sleeping: Sleeping, stepper: ClusterStep) -> None:
        self.world, self.deck, self.sleeping, self.stepper = world, deck, sleeping, stepper

    def dt(self) -> float:
        """The world's step now, s: release.dt while a card is released, hand.dt while a
        held card is pushed, else flight.dt."""
        sc = self.world.scene
        cards = self.deck.cards
        if any(c.phase == RELEASE for c in cards):
            return sc.release.dt
        dt = sc.flight.dt
        if any(c.phase == HELD and c.awake for c in cards):
            dt = min(dt, sc.hand.dt)
        return dt

    def advance(self, dt: float) -> None:
        """A world step of ``dt`` (s) from the deck's time."""
        deck = self.deck
        self.sleeping.wake_held(dt)
        start, end = deck.time, deck.time + dt
        slow = self.world.scene.flight.dt
        for cluster in self.clusters(deck.moving(), max(dt, slow)):
            members = [deck.cards[k] for k in cluster]
            fast = any(c.phase == RELEASE or (c.phase == HELD and c.awake) for c in members)
            if min(c.state.t for c in members) >= end - 1e-12:
                continue          # stepped already, with a cluster whose step woke its neighbour
            t_c = max(c.state.t for c in members)
            # the cards that levelling wakes stay in the cluster for the rest of the step:
            # left out, they would be moving cards that no cluster of this step can see
            stepped = set(cluster) | self._level(members, t_c)
            if (fast or end - t_c > slow + 1e-12) and t_c < start - 1e-12:
                stepped |= self._level([deck.cards[k] for k in sorted(stepped)], start)
                t_c = start
            if fast or end - t_c >= slow - 1e-12:
                self._advance_to(stepped, t_c, end)
        deck.time = end
        deck.stats["steps"] += 1
        still = [c for c in deck.cards if not c.moving]
        deck.stats["card_steps"] += len(deck.cards)
        deck.stats["slept"] += len(still)
        for c in still:          # the still cards keep the world's time
            c.at(end)

    def _level(self, members: list[CardState], t: float) -> set[int]:
        """Step the members of a cluster that lag behind time ``t`` (s) up to it, each set
        of equal time on its own; return the cards stepped, with those their steps woke."""
        behind: dict[float, set[int]] = {}
        for c in members:
            if c.state.t < t - 1e-12:
                behind.setdefault(c.state.t, set()).add(c.index)
        stepped: set[int] = set()
        for t0, group in behind.items():
            self._advance_to(group, t0, t)        # take() adds the cards it wakes to group
            stepped |= group
        return stepped

    def _advance_to(self, members: set[int], t0: float, t1: float) -> None:
        """Step the cluster ``members`` from t0 to t1 (s); its cards then carry t1 exactly,
        so clocks summed step by step do not drift."""
        self._advance(members, t1 - t0, 0)
        for k in members:
            self.deck.cards[k].at(t1)

    def _advance(self, members: set[int], dt: float, depth: int) -> None:
        try:
            self.stepper.take(members, dt, depth)
        except ConvergenceError as exc:
            if depth >= MAX_HALVINGS:
                raise
            halvings = self.deck.stats.setdefault("halvings", {})
            why = _reason(exc)
            halvings[why] = halvings.get(why, 0) + 1
            for _ in range(2):
                self._advance(members, 0.5 * dt, depth + 1)
                for k in members:
                    c = self.deck.cards[k]
                    c.state = State(c.state.t, c.state.positions, c.state.velocities)

    def clusters(self, moving: list[CardState], dt: float) -> list[list[int]]:
        """The moving cards (deck indices) in sets that may touch within a step of ``dt``
        (s): joined by a contact, or with boxes closer than the distance both may cover
        (their contact thickness plus twice their top speed times dt)."""
        # each pair of cards in contact once: the sets do not depend on the pairs' order
        # or repeats (groups), and a contact a node repeats a pair many times
        pairs = list(self.deck.linked()[1])
        if len(moving) > 1:
            lo, hi = card_boxes(moving)
            reach = np.array([2.0 * dt * c.top_speed() for c in moving])
            h2 = 2.0 * self.world.contact_thickness
            near = bookkeeping_kernel.near_pairs(lo, hi, reach, h2)
            if near is None:
                near = near_pairs(lo, hi, reach, h2)
            index = [c.index for c in moving]
            pairs += [(index[x], index[o]) for x, o in near]
        return groups([c.index for c in moving], pairs)


def near_pairs(lo: Array, hi: Array, reach: Array, h2: float) -> list[tuple[int, int]]:
    """The pairs (x, o), x < o, row-major, of boxes (lo, hi) (C, 2) m that come within
    ``h2 + reach[x] + reach[o]`` (m) of each other on both axes: boxes_meet's test, every
    pair at once (the reference of :func:`.bookkeeping_kernel.near_pairs`)."""
    margin = (h2 + reach[:, None] + reach[None, :])[..., None]
    meet = np.all(lo[:, None] <= hi[None, :] + margin, axis=2) & \
        np.all(lo[None, :] <= hi[:, None] + margin, axis=2)
    # the pairs above the diagonal (margin is not symmetric to the bit: a pair's test is
    # the one of its row x < column o)
    rows, cols = np.nonzero(meet)
    return [(x, o) for x, o in zip(rows.tolist(), cols.tolist()) if x < o]
