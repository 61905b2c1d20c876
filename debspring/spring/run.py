"""The card spring run: bend, deal, then step by step release what is ready, advance,
update the phases and record.

Phases (paper sec. 2.2), for a deck of ``deck.n_cards`` identical cards: I, the card bends
in the hand (:mod:`.bending`); the deck is bent as one, every card a copy of the front
card's equilibrium shifted back by the deck spacing. II, the hand lets go of the front
card, which straightens against the card behind it (simulated; behind the last card the
rest of the deck: its front card held for good, the reserve, with a frozen curve behind
it) and slides off the thumb. III, flight with gravity
and air drag, landing on the floor or the pile with Coulomb friction, sleep.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..contact import ContactSet, PolynomialCurve
from ..errors import ConvergenceError
from ..hand import PDHand
from ..scene import Scene, load_scene
from ..system import State
from .bending import Bending
from .budget import Books, make_scheme
from .mass_modification import MassModificationContact
from .deck import FLIGHT, HELD, PHASE_NUMBER, RELEASE, REST, CardState, Deck
from .events import Events
from .frozen_heap import frozen_heap
from .obstacles import Obstacles
from .recording import Recorder
from .results import Budget, CardSummary, PhaseOne, SpringError, SpringResult
from .scheduler import Scheduler
from .semismooth_contact import SemismoothContact
from .sleeping import Sleeping
from .step import ClusterStep
from .stops import Stops
from .world import World

#: Seconds between two redraws of the progress bar into a pipe or a file.
PIPE_INTERVAL = 5.0
#: Contact solvers by the name of ``model.contact``.
CONTACT_SOLVERS = {"mass-modification": MassModificationContact, "semismooth": SemismoothContact}


class Interrupted(SpringError):
    """The run was interrupted (Ctrl-C, SIGTERM); ``partial`` holds what it had."""


class CardSpring:
    """A card spring run of ``scene``; :meth:`run` returns the :class:`SpringResult`.

    Parameters
    ----------
    scene : Scene
    progress : show a tqdm progress bar (None: the scene's ``output.progress``)
    frame_callback : called with (time s, positions (C, N, 2) m, phases, faces) per frame
    wall_limit : wall-clock seconds after which the run stops where it is and returns what
        it has (status "stopped")
    step_callback : called after each world step with (deck, wall seconds of the step):
        the cost of a step against the cards awake (the deck-cost benchmark)
    """

    def __init__(self, scene: Scene, progress: bool | None = None, frame_callback=None,
                 wall_limit: float | None = None, step_callback=None) -> None:
        if wall_limit is not None and not wall_limit > 0.0:
            raise ValueError(f"wall_limit = {wall_limit!r} s: must be positive (or None, no limit)")
        self.scene, self.wall_limit, self.frame_callback = scene, wall_limit, frame_callback
        self.step_callback = step_callback
        self.progress = scene.output.progress if progress is None else progress
        self.world = World(scene)
        if scene.deck.spacing == 0.0:
            # the spacing that follows from the bend, in the result's parameters, so that
            # they give the same run again
            scene = scene.replace(deck={"spacing": self.world.spacing})
            self.scene = self.world.scene = scene
        self.books = Books(self.world)
        self.flying = make_scheme(scene.model.integrator, scene.model)
        self.settling = make_scheme(scene.model.landing_integrator, scene.model)
        self.stats: dict = {}
        self.phase = "phase I (bending)"

    def run(self) -> SpringResult:
        """Run the scene; raises :class:`SpringError` (with the partial result) on failure
        and :class:`Interrupted` on Ctrl-C or SIGTERM, taken where a step ends
        (:mod:`.stops`)."""
        with Stops() as stops, frozen_heap():
            return self._run(stops)

    def _run(self, stops: Stops) -> SpringResult:
        """:meth:`run` with the signals noted by ``stops``."""
        wall0 = time.perf_counter()
        self.world.check()
        deck = Deck([])
        self.stats = deck.stats
        bending = Bending(self.world, self.flying, self.books, deck.stats)
        bending.check = stops.check
        empty = PhaseOne(np.zeros(0), np.zeros(0), None, float("nan"), self.world.target,
                         self.world.feed_forward)
        try:
            shape, budget, phase_one = bending.phase_one()
        except KeyboardInterrupt:
            times, dist = bending.partial
            t = float(times[-1]) if len(times) else 0.0
            raise Interrupted("interrupted", t, self.phase,
                              Recorder(self.world, deck).result(empty, "interrupted",
                                                                 f"interrupted in {self.phase} at t = {t:.4g} s",
                                                                 self.phase)) from None
        frozen = self._deal(deck, shape, budget)
        result = self._flight(deck, frozen, phase_one, wall0, stops)
        result.wall_time = time.perf_counter() - wall0
        return result

    def _deal(self, deck: Deck, state1: State, budget1: Budget) -> dict[int, PolynomialCurve]:
        """Every card of the deck in the hand, a copy of the front card's phase-I shape."""
        w, sc = self.world, self.scene
        h = sc.hand
        shape, t0 = state1.positions, state1.t
        # the thumb surface passes through the bottom node where phase I left it
        w.place_thumb(shape[0])
        frozen: dict[int, PolynomialCurve] = {}
        size = w.deck_size
        g = sc.flight.gravity * w.beam.masses
        for k in range(size):
            q = shape + w.shift(k)
            b = budget1.copy()
            b.gravitational += float(g @ q[:, 1]) - float(g @ shape[:, 1])
            b.initial += b.gravitational - budget1.gravitational
            stack_key = f"card{k + 1}"
            if sc.deck.stack == "frozen" or (k == size - 1 and sc.deck.last_stack != "none"):
                frozen[k] = w.frozen_stack(shape, k)
                stack_key = "stack"
            elif k == size - 1:
                stack_key = None
            # the hands of the held cards keep pushing with the full (ramped-up) load
            hand: PDHand = w.hand(h.kp, h.kd, k, ramp=0.0)
            deck.cards.append(CardState(k, w.beam, State(t0, q.copy(), np.zeros_like(q)), HELD,
                                        w.hand_constraints(), hand, h.damping,
                                        ContactSet(w.beam.n_nodes),
                                        CardSummary(k, sc.deck.face(k), budget=b), stack_key,
                                        reserve=k >= sc.deck.n_cards))
        deck.time = t0
        return frozen

    def engine(self, deck: Deck, frozen) -> tuple[Scheduler, Events]:
        """The stepping machinery of ``deck`` (``frozen``: deck index -> frozen stack)."""
        w = self.world
        sleeping = Sleeping(w, deck, self.books)
        solver = CONTACT_SOLVERS[self.scene.model.contact](
            w, deck, Obstacles(w, deck, frozen), self.flying, self.settling)
        stepper = ClusterStep(w, deck, self.books, sleeping, solver)
        return Scheduler(w, deck, sleeping, stepper), Events(w, deck, sleeping)

    def _flight(self, deck: Deck, frozen, phase_one: PhaseOne, wall0: float,
                stops: Stops) -> SpringResult:
        """Phases II and III of the deck: the main loop."""
        sc = self.scene
        scheduler, events = self.engine(deck, frozen)
        recorder = Recorder(self.world, deck, self.frame_callback)
        t0 = deck.time
        t_end = t0 + sc.flight.max_time
        events.release(deck.cards[0], t0)
        recorder.record(force=True)
        bar = self._bar()
        stopped = ""
        try:
            while deck.time < t_end - 1e-12 and not all(c.phase == REST for c in deck.dealt()):
                if self.wall_limit is not None and time.perf_counter() - wall0 > self.wall_limit:
                    stopped = self._stop_message(deck, deck.time - t0)
                    break
                tic = time.perf_counter()
                scheduler.advance(scheduler.dt())
                events.update(deck.time)
                recorder.record()
                stops.check()                 # a stop asked for, with the step recorded
                if self.step_callback is not None:
                    self.step_callback(deck, time.perf_counter() - tic)
                if bar is not None:       # drawn at most every mininterval (see _bar)
                    bar.update(round(deck.time - t0, 3) - bar.n)
        except (ConvergenceError, FloatingPointError, np.linalg.LinAlgError) as exc:
            phase = self._where(deck)
            raise SpringError(f"the run failed: {exc}", deck.time, phase,
                              recorder.result(phase_one, "failed", str(exc), phase)) from exc
        except KeyboardInterrupt:
            phase = self._where(deck)
            recorder.finish()
            msg = f"interrupted at t = {deck.time:.6g} s, {phase}"
            raise Interrupted("interrupted", deck.time, phase,
                              recorder.result(phase_one, "interrupted", msg, phase)) from None
        finally:
            if bar is not None:
                bar.close()
        recorder.finish()
        status = "stopped" if stopped else "ok"
        return recorder.result(phase_one, status, stopped, self._where(deck))

    @staticmethod
    def _where(deck: Deck) -> str:
        """The phase of the front-most moving card, as the messages give it."""
        moving = [c for c in deck.dealt() if c.phase in (RELEASE, FLIGHT)] or deck.dealt()
        if not moving:
            return "phase I (bending)"
        c = moving[0]
        if c.phase == REST:
            return "every card at rest"
        return f"phase {PHASE_NUMBER[c.phase]} of card {c.index}"

    def _bar(self):
        """The progress bar of phases II and III in simulated seconds, or None. Redrawn at
        most ten times a second on a terminal and every PIPE_INTERVAL s into a pipe or a
        file (a log gets a line every few seconds, not one every world step)."""
        if not self.progress:
            return None
        from tqdm import tqdm
        total = round(self.scene.flight.max_time, 3)
        tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
        return tqdm(total=total, unit="s sim", desc="card spring",
                    mininterval=0.1 if tty else PIPE_INTERVAL, miniters=1,
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")

    def _stop_message(self, deck: Deck, simulated: float) -> str:
        s = [c.summary for c in deck.dealt()]
        return (f"stopped at the wall-clock limit of {self.wall_limit:g} s after {simulated:.4g} s "
                f"simulated: {sum(x.release_time is not None for x in s)} of {len(s)} cards released, "
                f"{sum(x.first_ground_time is not None for x in s)} landed, "
                f"{sum(x.rest_time is not None for x in s)} at rest")


def card_spring(scene: Scene | str | Path = "default", out: str | Path | None = None,
                progress: bool | None = None, render: bool | None = None,
                wall_limit: float | None = None, tolerance: float | None = None,
                estimate_error: bool = False) -> SpringResult:
    """Run a card spring scene.

    Parameters
    ----------
    scene : Scene, or a TOML path or built-in scene name ("default", "paper", "quick")
    out : directory for summary.json, the VTK series cards.pvd, CSVs, figure 1, the
        animation and viewer.html (None: write nothing)
    progress : show a progress bar (None: the scene's output.progress)
    render : write the animation (None: the scene's output.render); needs ``out``
    wall_limit : wall-clock seconds after which the run stops and returns what it has
        (status "stopped"; None: no limit)
    tolerance : run at the coarsest node count and steps whose estimated error on card 1's
        ejection speed and angle is at most this (relative; :mod:`debspring.resolution`)
    estimate_error : run an error study when none is cached, so summary.json carries the
        estimated discretisation error of each card-1 observable

    Returns
    -------
    SpringResult

    Raises
    ------
    ValueError
        For an impossible scene or an output directory that cannot be written, before
        anything runs.
    SpringError
        When the run fails mid-way (:class:`Interrupted` when it is interrupted); what
        was written stays, summary.json says where.
    """
    from .output import run_with_output
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if scene.model.kind == "plate":
        from ..plate.spring import plate_spring
        return plate_spring(scene, out, progress, render, wall_limit)
    with frozen_heap():         # the set-up's full collections too, not the run's only
        return run_with_output(scene, out, progress, render, wall_limit, tolerance,
                               estimate_error)
