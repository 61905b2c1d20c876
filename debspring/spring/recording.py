"""What a run keeps: the frames (every ``output.frame_interval``), the deck's energy totals
at every world step, the deepest penetrations, and the result built from them. The
reserve behind the last card is in the energy totals and the penetrations, not in the
frames (the viewers draw it as the front of the stack)."""

from __future__ import annotations

import numpy as np

from .. import contact_kernels
from . import bookkeeping_kernel
from .budget import Books
from .deck import PHASE_NUMBER, REST, Deck, card_boxes
from .results import PhaseOne, SpringResult
from .world import World, gap


class Recorder:
    """Keeps frames and energies of the deck; ``frame_callback`` (time s, positions
    (C, N, 2) m, phases (C,), faces) is called at every frame (the VTK writer).

    Parameters
    ----------
    world, deck : the run's
    frame_callback : callable or None
    """

    def __init__(self, world: World, deck: Deck, frame_callback=None) -> None:
        self.world, self.deck, self.callback = world, deck, frame_callback
        self.frames_t: list[float] = []
        self.frames_q: list[np.ndarray] = []
        self.frames_p: list[np.ndarray] = []
        self.energy_t: list[float] = []
        self.energy: list[list[float]] = []
        self.next_frame = deck.time
        # each card's positions (the array) when its gaps were last measured
        self._measured: dict[int, np.ndarray] = {}

    def record(self, force: bool = False) -> None:
        """The step's energies and penetrations; a frame when one is due (or ``force``)."""
        t = self.deck.time
        cards = self.deck.cards
        self.energy_t.append(t)
        self.energy.append(Books.deck_totals(cards, SpringResult.ENERGY_COLUMNS))
        self._penetration()
        if t + 1e-12 >= self.next_frame or force:
            shown = self.deck.dealt()         # the reserve is drawn as the stack's front
            q = np.array([c.state.positions for c in shown])
            ph = np.array([0 if c.phase == REST else PHASE_NUMBER[c.phase] for c in shown])
            self.frames_t.append(t)
            self.frames_q.append(q)
            self.frames_p.append(ph)
            if self.callback is not None:
                self.callback(t, q, ph, [c.summary.face for c in shown])
            self.next_frame += self.world.scene.output.frame_interval

    def finish(self) -> None:
        """A last frame at the deck's time, if the last one is older."""
        if not self.frames_t or self.frames_t[-1] < self.deck.time:
            self.record(force=True)

    def _penetration(self) -> None:
        stats = self.deck.stats
        cards = self.deck.cards
        floor = self.world.scene.flight.ground_height + 0.5 * self.world.thickness
        h = self.world.contact_thickness
        # the gaps of two cards neither of which stepped since they were last measured are
        # those measured (a cluster that lags the world, or a still card): the deepest
        # stays the same, and a deck's release steps do not re-measure its pile ten times
        measured = self.__dict__.get("_measured", {})      # old snapshots lack it
        moved = [measured.get(c.index) is not c.state.positions for c in cards]
        found = None
        if cards and len({c.state.positions.shape for c in cards}) == 1:
            found = bookkeeping_kernel.penetration(np.array([c.state.positions for c in cards]),
                                               [c.moving for c in cards], moved, h)
        if found is None:
            low, worst = self._penetration_numpy(moved, h)
        else:
            low, worst, boxes = found
            for c, box in zip(cards, boxes):    # the clusters and sleep rules ask for them
                c.keep_box(box)
        stats["pen_ground"] = max(stats["pen_ground"], floor - low, 0.0)
        if np.isfinite(worst):
            stats["pen_card"] = max(stats["pen_card"], -worst, 0.0)
        self._measured = {c.index: c.state.positions for c in cards}

    def _penetration_numpy(self, moved: list[bool], h: float) -> tuple[float, float]:
        """The lowest node's y (m) and the smallest gap (m, less the contact thickness
        ``h``; inf for none) of a moving card's node from a card whose box comes within h
        of its own, where one of the two ``moved`` (a bool a card): the reference of
        :func:`.bookkeeping_kernel.penetration`."""
        cards = self.deck.cards
        lo, hi = card_boxes(cards)
        # a still card's gaps to other still cards do not change: moving cards only, each
        # against every box near its own (near's test, all moving cards at once)
        mine = [c.index for c in cards if c.moving]
        pairs = []
        if any(moved) and mine:
            meet = np.all((lo[None] <= hi[mine, None] + h) & (lo[mine, None] <= hi[None] + h),
                          axis=2)
            rows, cols = np.nonzero(meet)
            pairs = [(mine[i], k) for i, k in zip(rows.tolist(), cols.tolist())
                     if k != mine[i] and (moved[mine[i]] or moved[k])]
        return float(lo[:, 1].min()), self._smallest_gap(pairs, h)

    def _smallest_gap(self, pairs: list[tuple[int, int]], h: float) -> float:
        """The smallest gap (m, less the contact thickness ``h``) of a node of card a
        from card b over ``pairs`` (a, b), :func:`debspring.spring.world.gap`'s numbers;
        inf for none."""
        if not pairs:
            return np.inf
        cards = self.deck.cards
        used = sorted({k for pair in pairs for k in pair})
        at = {k: i for i, k in enumerate(used)}
        if len({cards[k].state.positions.shape for k in used}) == 1:
            d = contact_kernels.smallest_gaps(np.array([cards[k].state.positions for k in used]),
                                              [at[a] for a, _ in pairs], [at[b] for _, b in pairs])
            if d is not None:
                return min(float(x) - h for x in d.tolist())
        return min(gap(cards[a].state.positions, cards[b].state.positions, h) for a, b in pairs)

    def result(self, phase_one: PhaseOne, status: str, message: str, phase: str = "") -> SpringResult:
        """The run's :class:`SpringResult` as it stands."""
        s = self.deck.stats
        return SpringResult(self.world.scene, np.array(self.frames_t), np.array(self.frames_q),
                            np.array(self.frames_p), [c.summary for c in self.deck.dealt()],
                            phase_one, np.array(self.energy_t), np.array(self.energy),
                            s["pen_ground"], s["pen_card"], int(s["steps"]), status, message,
                            unresolved_steps=int(s["unresolved"]), deep_contact_steps=int(s["deep"]),
                            forced_steps=int(s.get("forced", 0)),  # old snapshots lack it
                            card_steps=int(s["card_steps"]), slept_card_steps=int(s["slept"]),
                            phase=phase,
                            reserve=None if self.deck.reserve is None else self.deck.reserve.summary)
