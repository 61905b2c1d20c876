"""Section 9: the paper's contact, the semismooth contact and the barrier contact side by
side on one scene.

The scene: a poker card (25 nodes) lying on the floor, and a second one dropped flat onto
it from 5 mm, in still air. The methods start from the same states and step at the
scene's flight step until both cards are at rest:

* ``mass-modification``: the deck engine (:mod:`debspring.spring`), the paper's obstacles
  by mass modification and card-card rows with active-set passes; the lower card sleeps
  and is a still partner of infinite mass, waking only if its support cannot hold the
  load (it holds: the card lands flat).
* ``semismooth``: the deck engine with the scene's default contact solver, the same
  obstacles and the card-card active set inside each Newton solve
  (:mod:`debspring.spring.semismooth_contact`).
* ``barrier``: :class:`debspring.barrier_contact.BarrierStep`, IPC's barrier and lagged
  friction in one Newton solve a step, both cards moving, the floor a still polyline, the
  contact band that of ``benchmarks/contact_methods.py`` (mid-lines at most 10 um closer
  than a card thickness).

Independent of either, the closed form: at rest the dropped card lies a contact thickness
h above the lower one, and that one on the floor (its mid-line h/2 above it). The section
checks each method against it and against the issue's penetration bound; it reports
their Newton linearisations and wall times beside (speed is a benchmark's business, not
a check's). Without ipctk (the ``ipc`` extra) the barrier half is skipped, and says so.
"""

from __future__ import annotations

import time

import numpy as np

from .results import Section
from .tolerances import Tolerances

#: Drop height of the upper card's mid-line above its resting place, m.
DROP = 5e-3
#: Steps at most (flight dt 1 ms): the card falls 5 mm in 32 ms and rests within 0.1 s.
MAX_STEPS = 600


def _scene():
    from debspring import load_scene
    return load_scene("default").replace(
        deck={"n_cards": 1}, flight={"air_density": 0.0},
        output={"render": False, "progress": False})


class Linearisations:
    """Counts StepProblem.linearise calls while active (``n``): the Newton work of either
    contact method, which both spend through the cards' own step problems."""

    def __enter__(self):
        from debspring import step_problem
        self.cls, self.n = step_problem.StepProblem, 0
        self.orig = self.cls.linearise
        counter = self

        def linearise(problem, x):
            counter.n += 1
            return counter.orig(problem, x)
        self.cls.linearise = linearise
        return self

    def __exit__(self, *exc) -> None:
        self.cls.linearise = self.orig


def _cards(world):
    """Positions (N, 2), m, of the lower card on the floor and the upper one above it."""
    h = world.contact_thickness
    floor = world.scene.flight.ground_height + 0.5 * world.thickness
    x = world.beam.arclength - 0.5 * world.card.length
    lower = np.column_stack([x, np.full(len(x), floor)])
    upper = np.column_stack([x, np.full(len(x), floor + h + DROP)])
    return lower, upper, floor, h


def drop_mass_modification(contact: str = "mass-modification") -> dict:
    """The drop through the deck engine with the ``contact`` solver (model.contact): the
    dropped card's deepest approach into the thickness (m), its rest gap above the lower
    card less h (m), the lower card's rest height error (m), steps, linearisations and
    wall time (s)."""
    from debspring.constraints import Constraints
    from debspring.contact import ContactSet
    from debspring.spring import FLIGHT, REST, CardSpring, CardState, CardSummary, Deck
    from debspring.system import State
    sim = CardSpring(_scene().replace(model={"contact": contact}))
    w = sim.world
    lower, upper, floor, h = _cards(w)
    n = w.beam.n_nodes

    def card(k, q, phase):
        c = CardState(k, w.beam, State(0.0, q, np.zeros_like(q)), phase, Constraints(n), None,
                      0.0, ContactSet(n), CardSummary(k, "AS"), None)
        c.landed = phase == REST
        return c
    falling, below = card(0, upper, FLIGHT), card(1, lower, REST)
    deck = Deck([falling, below])
    scheduler, events = sim.engine(deck, {})
    deepest, steps = 0.0, 0
    tic = time.perf_counter()
    with Linearisations() as count:
        while falling.phase != REST and steps < MAX_STEPS:
            scheduler.advance(scheduler.dt())
            events.update(deck.time)
            steps += 1
            gap = falling.state.positions[:, 1] - below.state.positions[:, 1] - h
            deepest = max(deepest, -float(gap.min()))
    wall = time.perf_counter() - tic
    rest_gap = float(np.mean(falling.state.positions[:, 1] - below.state.positions[:, 1])) - h
    return {"method": contact, "at_rest": falling.phase == REST, "steps": steps,
            "deepest_m": deepest, "rest_gap_m": rest_gap,
            "lower_rest_error_m": float(np.max(np.abs(below.state.positions[:, 1] - floor))),
            "linearisations": count.n, "wall_s": wall}


def drop_barrier() -> dict:
    """The same drop through the barrier contact (the figures of
    :func:`drop_mass_modification`)."""
    from debspring.barrier_contact import (CONTACT_BAND, BarrierSettings, BarrierStats,
                                           BarrierStep, floor_line)
    from debspring.spring.budget import make_scheme
    from debspring.spring.world import World
    from debspring.system import State, System
    scene = _scene()
    w = World(scene)
    lower, upper, floor, h = _cards(w)
    dmin = h - CONTACT_BAND
    ground = floor_line(floor, dmin)
    system = System(w.beam, w.forces(None, 0.0))
    step = BarrierStep(make_scheme(scene.model.landing_integrator, scene.model).integrator,
                       [system, system], [ground], dmin,
                       BarrierSettings(friction=scene.deck.card_friction),
                       gravity=(0.0, -scene.flight.gravity),
                       still_friction=[scene.flight.ground_friction])
    states = [State(0.0, lower, np.zeros_like(lower)), State(0.0, upper, np.zeros_like(upper))]
    dt, still_for, steps = scene.flight.dt, 0.0, 0
    stats = BarrierStats()
    tic = time.perf_counter()
    with Linearisations() as count:
        while steps < MAX_STEPS and still_for < scene.flight.sleep_time - 1e-12:
            states = step.step(states, dt, stats)
            steps += 1
            ke = max(0.5 * float(np.einsum("n,na,na->", w.beam.masses, s.velocities,
                                           s.velocities)) for s in states)
            quiet = ke < 0.5 * w.card.mass * scene.flight.sleep_speed ** 2 and \
                states[1].positions[:, 1].max() < floor + h + 1e-3
            still_for = still_for + dt if quiet else 0.0
    wall = time.perf_counter() - tic
    q_low, q_up = states[0].positions, states[1].positions
    return {"method": "barrier", "at_rest": still_for >= scene.flight.sleep_time - 1e-12,
            "steps": steps, "deepest_m": -stats.min_gap + CONTACT_BAND,
            "rest_gap_m": float(np.mean(q_up[:, 1] - q_low[:, 1])) - h,
            "lower_rest_error_m": float(np.max(np.abs(q_low[:, 1] - floor))),
            "linearisations": count.n, "wall_s": wall}


def run(section: Section, level: str, tolerances: Tolerances) -> None:
    section.text.append(
        "A poker card (25 nodes) lies on the floor; a second one is dropped flat onto it "
        f"from {DROP * 1e3:.0f} mm in still air. The paper's contact (mass modification, "
        "card-card rows, active-set passes; the lower card asleep, a still partner), the "
        "semismooth contact (the scene's default: the card-card active set inside each "
        "Newton solve) and the barrier contact (IPC through ipctk: one Newton solve a step, no passes; both cards "
        "moving; a contact band of 10 um) start from the same states and step "
        "at the scene's flight step until the dropped card is at rest. The closed form: at "
        "rest it lies one contact thickness h above the lower card, and that one on the "
        "floor. Linearisations and wall times are shown, not checked (speed is the "
        "benchmarks' business: `python -m benchmarks.contact_methods` lays the paper's "
        "contact and the barrier side by side on a pile of the deck, and "
        "`python -m benchmarks.deck_cost --contact NAME` runs the deck with either scene "
        "solver; docs/deck/README.md has their figures).")
    results = [drop_mass_modification("mass-modification"), drop_mass_modification("semismooth")]
    try:
        results.append(drop_barrier())
    except ImportError as exc:
        section.skipped += [k for k in tolerances.keys()
                            if k.startswith("contact_methods.") and k.endswith("_barrier")]
        section.text.append(f"The barrier half is skipped: {exc}.")
    rows = [[r["method"], r["at_rest"], r["steps"], r["deepest_m"], r["rest_gap_m"],
             r["lower_rest_error_m"], r["linearisations"], r["wall_s"]] for r in results]
    section.add_table("contact_methods", "A card dropped flat onto a resting card, by method",
                      ["method", "at rest", "steps", "deepest into h, m", "rest gap - h, m",
                       "lower card's height error, m", "linearisations", "wall, s"], rows)
    for r in results:
        name = {"mass-modification": "paper"}.get(r["method"], r["method"])
        if not r["at_rest"]:
            section.error = f"the {r['method']} drop did not come to rest in {r['steps']} steps"
            continue
        for key, value in (("max_depth", r["deepest_m"]),
                           ("max_rest_gap_error", abs(r["rest_gap_m"])),
                           ("max_floor_error", r["lower_rest_error_m"])):
            section.checks.append(tolerances.check(f"contact_methods.{key}_{name}", r["method"],
                                                   value))
