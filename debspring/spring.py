"""The card spring: bending in the hand, release against the stack, flight and landing.

Phases (paper sec. 2.2), for a deck of ``deck.n_cards`` identical cards:

I.   Bending. The fingers pin the top node, the thumb holds the bottom node on a roller
     along the card axis and pushes with a PD law on the end-to-end distance
     (:mod:`debspring.hand`); a short transverse pulse picks the bow. The phase ends when
     every node is slower than ``hand.equilibrium_speed`` and the out-of-balance force is
     below ``hand.equilibrium_force``. The deck is bent as one: every card takes the front
     card's equilibrium, shifted back by ``deck.spacing``.
II.  Release. The hand lets go of the front card; it straightens against the card behind
     it (simulated, with card-card contact; the card behind the last one is the rest of the
     deck, frozen) and slides along the thumb until it has touched neither for
     ``release.leave_time``.
III. Flight and landing: gravity, quadratic air drag, the floor with Coulomb friction,
     other cards; a card rests once every node stays slower than ``flight.rest_speed``.
     The next card is released when the one in front has left the hand, it is itself in
     equilibrium again and ``deck.release_interval`` has passed.

Cards interact two ways (:mod:`debspring.coupling`): cards that move and touch are
stepped together, their node-to-segment contacts rows of one joint Newton solve with
Lagrange multipliers, equal and opposite forces and exact Coulomb stick/slip. Two kinds
of still card are obstacles instead, held by mass modification like the ground: the card
behind a held card, which the hand and the rest of the deck hold still (so a push does
not run down the deck; the card directly behind the released one is simulated and pushed
back), and a card at rest on the floor (or on resting cards) until the load of the moving
cards on it is more than Coulomb friction under it can hold (:meth:`CardSpring._wake_loaded`),
which wakes it. A step is halved where a card-card contact ends deeper than
CONTACT_TOLERANCE (or, where it started deeper, deeper than at its start: halving does
not change a depth that other rows squeeze in) and where the mid-lines of two cards
end crossed (:func:`debspring.coupling.crossing`).

Energy budget. Per card and step the work of every force is summed with the scheme's own
quadrature (midpoint: h F(q_mid, v_mid) . v_mid, which is exact for the discrete-gradient
integrator), and compared with the state energies: kinetic + elastic + gravitational =
initial + hand work + exchange - (damping + drag + friction + contact + numerical)
dissipation, where ``exchange`` is the energy other cards passed on through contact (the
work of the card-card forces on the card, less its share of what they dissipated); it
sums to zero over the deck.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import coupling, kernels
from .beam import DiscreteBeam
from .constraints import Constraints
from .contact import (
    ContactSet,
    HalfPlane,
    Obstacle,
    Polyline,
    PolynomialCurve,
    closest_on_polyline,
    impact_reset,
    tangent_of,
)
from .damping import dashpot_force, make_damped_integrator
from .errors import ConvergenceError
from .forces import Gravity, NodeForce, PointForce, ViscousDamping
from .hand import PDHand, elastica_load
from .scene import Scene, load_scene
from .statics import buckle
from .system import State, System

Array = NDArray[np.float64]

#: Phases of a card.
HELD, RELEASE, FLIGHT, REST = "held", "release", "flight", "rest"
PHASE_NUMBER = {HELD: 1, RELEASE: 2, FLIGHT: 3, REST: 3}
#: How often a step that Newton cannot solve is split in two.
MAX_HALVINGS = 6
#: Depth of the thumb's contact surface, m: a node further below it has passed the thumb.
THUMB_DEPTH = 5e-3
#: Compliance of card-card contact, m/N: a contact pressed with 1 N ends 1 um deep.
CONTACT_COMPLIANCE = 1e-7
#: Largest depth (m) a card-card contact may end a step with before it is halved.
CONTACT_TOLERANCE = 5e-6
#: How much deeper (m) than at its start a card-card contact may end a step that started
#: deeper than CONTACT_TOLERANCE before the step is halved.
DEEPER = 1e-6
#: Energy (J) an implicit Euler step may create through the curvature of the elastic
#: energy along it (:meth:`CardSpring._curvature_term`) before it is halved: 1e-3 of a
#: card's spring energy (~10 mJ).
IE_ENERGY_SLACK = 1e-5
#: Work (J) card-card contacts may do on the cards of a step before it is halved: plastic
#: impacts and friction only take energy, and what the gap-closing rows put back is of
#: order 1e-9 J; two cards that meet edge on in the air at 1e-3 s steps can cross deep
#: into each other within a step, and rows that pull them apart then did +0.37 J.
CONTACT_ENERGY_SLACK = 1e-6
#: Passes of the active sets (obstacles and cards) within one step.
ACTIVE_SET_ITERATIONS = 16


def _boxes_meet(p: Array, q: Array, margin: float) -> bool:
    """Whether the bounding boxes of two node chains (N, 2) come within ``margin`` (m)."""
    return bool(np.all(p.min(axis=0) <= q.max(axis=0) + margin)
                and np.all(q.min(axis=0) <= p.max(axis=0) + margin))


def _groups(cards: list[int], pairs) -> list[list[int]]:
    """The cards (deck indices) in sets joined by ``pairs`` (a, b) (union-find; pairs
    with a card not in ``cards`` are ignored)."""
    parent = {k: k for k in cards}

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    for a, b in pairs:
        if a in parent and b in parent:
            parent[root(a)] = root(b)
    groups: dict[int, list[int]] = {}
    for k in cards:
        groups.setdefault(root(k), []).append(k)
    return list(groups.values())


def _components(cards: list[int], links: coupling.CardContacts) -> list[list[int]]:
    """The cards (deck indices) in sets joined by card-card contacts."""
    return _groups(cards, zip(links.a.tolist(), links.b.tolist()))


class SpringError(RuntimeError):
    """The run failed mid-way: ``time`` (s) and ``phase`` say where; what was computed up to
    there is in ``partial`` (a :class:`SpringResult`)."""

    def __init__(self, message: str, time: float, phase: str, partial: "SpringResult | None" = None):
        super().__init__(f"{message} (at t = {time:.6g} s, {phase})")
        self.time = time
        self.phase = phase
        self.partial = partial


# ----------------------------------------------------------------------------------------
# forces


@dataclass(frozen=True)
class QuadraticDrag:
    """Node-local air drag F_i = -c_i |v_i| v_i with c_i = 1/2 rho C_d A_i (kg/m), A_i the
    node's share of the card face (m^2); Jacobian -c_i (|v| I + v v^T / |v|) (N s/m)."""

    coefficients: Array

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        compiled = kernels.quadratic_drag(velocities, self.coefficients)
        if compiled is not None:
            return NodeForce(compiled[0], None, compiled[1])
        return self.reference(velocities)

    def reference(self, velocities: Array) -> NodeForce:
        """The NumPy form (the compiled kernel is tested against it)."""
        speed = np.linalg.norm(velocities, axis=1)
        c = self.coefficients
        force = -(c * speed)[:, None] * velocities
        safe = np.where(speed > 0, speed, 1.0)
        outer = velocities[:, :, None] * velocities[:, None, :] / safe[:, None, None]
        dv = -c[:, None, None] * (speed[:, None, None] * np.eye(2) + outer)
        return NodeForce(force, None, dv)


def _pulse(force: Array, duration: float):
    """A sin^2 pulse of peak ``force`` (N) lasting ``duration`` (s): smooth, so it does not
    ring the axial modes."""
    def value(t: float) -> Array:
        if duration <= 0.0 or not 0.0 <= t < duration:
            return np.zeros(2)
        return force * math.sin(math.pi * t / duration) ** 2
    return value


# ----------------------------------------------------------------------------------------
# energy budget


@dataclass
class Budget:
    """Energy budget of one card, J. ``hand`` is the work the hand did on the card (the
    input); the dissipation entries are energy removed (positive) by each mechanism;
    ``numerical`` is what implicit Euler itself removes after the card has landed;
    ``exchange`` is the energy other cards passed to this one through contact (their
    work on it, less its share of what their contact dissipated): it sums to zero over
    the deck."""

    initial: float = 0.0
    hand: float = 0.0
    damping: float = 0.0
    drag: float = 0.0
    friction: float = 0.0
    contact: float = 0.0
    numerical: float = 0.0
    exchange: float = 0.0
    kinetic: float = 0.0
    elastic: float = 0.0
    gravitational: float = 0.0

    @property
    def total(self) -> float:
        """Kinetic + elastic + gravitational energy now, J."""
        return self.kinetic + self.elastic + self.gravitational

    @property
    def dissipated(self) -> float:
        return self.damping + self.drag + self.friction + self.contact + self.numerical

    @property
    def residual(self) -> float:
        """total - initial - hand - exchange + dissipated, J: zero for a closed budget."""
        return self.total - self.initial - self.hand - self.exchange + self.dissipated

    def as_dict(self) -> dict[str, float]:
        return {"initial": self.initial, "hand_work": self.hand, "kinetic": self.kinetic,
                "elastic": self.elastic, "gravitational": self.gravitational,
                "damping": self.damping, "drag": self.drag, "friction": self.friction,
                "contact": self.contact, "numerical": self.numerical, "exchange": self.exchange,
                "residual": self.residual}

    def copy(self) -> "Budget":
        return Budget(**{k: getattr(self, k) for k in self.__dataclass_fields__})


# ----------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class PhaseOne:
    """Phase I of the front card: end-to-end distance d(t) of the PD hand and of the
    uncontrolled (constant push) hand, m; the times they settle, s (None: not within the
    simulated time); the target d*, m; the final relative error of d."""

    times: Array
    distance: Array
    settle_time: float
    error: float
    target: float
    feed_forward: float
    uncontrolled_times: Array | None = None
    uncontrolled_distance: Array | None = None
    uncontrolled_settle_time: float | None = None


@dataclass
class CardSummary:
    """What happened to one card (SI units; None where it did not happen)."""

    index: int
    face: str
    release_time: float | None = None
    leave_time: float | None = None
    ejection_speed: float | None = None
    ejection_angle: float | None = None        # degrees from +x, counter-clockwise
    first_ground_time: float | None = None     # first landing: on the floor or the pile
    first_ground_x: float | None = None
    landed_on: str | None = None               # "floor" or "card k"
    rest_time: float | None = None
    rest_center: tuple[float, float] | None = None
    rest_angle: float | None = None            # chord angle, degrees
    rest_speed: float | None = None
    budget: Budget = field(default_factory=Budget)

    def as_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in (
            "index", "face", "release_time", "leave_time", "ejection_speed", "ejection_angle",
            "first_ground_time", "first_ground_x", "landed_on", "rest_time", "rest_center", "rest_angle",
            "rest_speed")}
        out["energy"] = self.budget.as_dict()
        return out


@dataclass
class SpringResult:
    """Everything a card spring run produced.

    Attributes
    ----------
    scene : the Scene that ran.
    times : (T,) frame times, s; positions : (T, C, N, 2) node positions of the C cards, m;
    phases : (T, C) phase numbers 1-3 (0: at rest).
    cards : per-card :class:`CardSummary`.
    phase_one : the bending phase (figure 1 data).
    energy_times, energy : (E,) s and (E, 9) J per saved step of the deck's totals: kinetic,
        elastic, gravitational, initial, hand, damping, drag, friction, contact.
    max_ground_penetration, max_card_penetration : over all saved steps, m (>= 0).
    status : "ok", "failed" or "stopped" (at the wall-clock limit); message: why it failed
        or where it stopped; wall_time: s.
    unresolved_steps : steps that ended at the cap of active-set passes.
    deep_contact_steps : steps whose card contact ended deeper than CONTACT_TOLERANCE even
        at the smallest step (kept; their depth is in max_card_penetration).
    """

    scene: Scene
    times: Array
    positions: Array
    phases: Array
    cards: list[CardSummary]
    phase_one: PhaseOne
    energy_times: Array
    energy: Array
    max_ground_penetration: float
    max_card_penetration: float
    steps: int = 0
    status: str = "ok"
    message: str = ""
    wall_time: float = 0.0
    unresolved_steps: int = 0
    deep_contact_steps: int = 0

    ENERGY_COLUMNS = ("kinetic", "elastic", "gravitational", "initial", "hand", "damping",
                      "drag", "friction", "contact", "numerical", "exchange")

    @property
    def input_work(self) -> float:
        """Total work of the hand on the deck, J."""
        return float(sum(c.budget.hand for c in self.cards))

    @property
    def energy_closure(self) -> float:
        """|sum of budget residuals| / input work (-)."""
        res = sum(c.budget.residual for c in self.cards)
        return abs(res) / max(self.input_work, 1e-300)

    def summary(self) -> dict[str, Any]:
        """The JSON summary (per card and for the run)."""
        return {
            "scene": self.scene.name, "source": self.scene.source, "status": self.status,
            "message": self.message, "wall_time_s": self.wall_time, "steps": self.steps,
            "simulated_time_s": float(self.times[-1]) if len(self.times) else 0.0,
            "max_ground_penetration_m": self.max_ground_penetration,
            "max_card_penetration_m": self.max_card_penetration,
            "unresolved_steps": self.unresolved_steps,
            "deep_contact_steps": self.deep_contact_steps,
            "input_work_J": self.input_work, "energy_closure": self.energy_closure,
            "phase_one": {
                "target_end_to_end_m": self.phase_one.target,
                "feed_forward_N": self.phase_one.feed_forward,
                "settle_time_s": self.phase_one.settle_time,
                "end_to_end_error": self.phase_one.error,
                "uncontrolled_settle_time_s": self.phase_one.uncontrolled_settle_time,
            },
            "cards": [c.as_dict() for c in self.cards],
            "parameters": self.scene.to_dict(),
        }


# ----------------------------------------------------------------------------------------
# one card in the simulation


@dataclass
class _Card:
    index: int
    beam: DiscreteBeam
    state: State
    phase: str
    base: Constraints
    hand: PDHand | None
    damping: float
    contacts: ContactSet
    summary: CardSummary
    stack_key: str | None
    awake: bool = False
    landed: bool = False
    quiet_since: float | None = None      # release: no hand contact since; flight: slow since
    unbalanced: float = np.inf            # N, largest m |dv| / dt of the last step


@dataclass
class _Trial:
    state: State
    contacts: ContactSet
    reaction: Array
    v_start: Array
    reset_normal: float
    friction: dict[str, Any]
    friction_force: dict[str, Array]
    extra: tuple[Array, Array]
    resolved: bool
    impulse: Array
    midpoint: bool = True
    card_reset: float = 0.0    # J, kinetic energy change of the card-card impact reset
    next_contacts: ContactSet | None = None


class CardSpring:
    """A card spring run of ``scene``; :meth:`run` returns the :class:`SpringResult`.

    Parameters
    ----------
    scene : Scene
    progress : bool or None
        Show a tqdm progress bar (None: the scene's ``output.progress``).
    frame_callback : callable, optional
        Called with (time, positions (C, N, 2), phases) at every frame (VTK writing).
    wall_limit : float, optional
        Wall-clock seconds after which the run stops where it is and returns what it has
        (status "stopped", the message says the simulated time reached): for benchmarks
        of scenes too long to finish.
    """

    def __init__(self, scene: Scene, progress: bool | None = None, frame_callback=None,
                 wall_limit: float | None = None) -> None:
        if wall_limit is not None and not wall_limit > 0.0:
            raise ValueError(f"wall_limit = {wall_limit!r} s: must be positive (or None, no limit)")
        self.wall_limit = wall_limit
        self.scene = scene
        self.card = scene.card.card()
        self.thickness = scene.card.contact_thickness
        self.contact_thickness = scene.deck.contact_thickness or self.thickness
        self.stack_offset = scene.deck.stack_offset or self.contact_thickness
        # no halving inside the integrator: the scene halves whole steps itself, so that the
        # energy budget sees every (sub)step it takes
        model = scene.model
        self.integrator = make_damped_integrator(model.integrator, model.axial_damping,
                                                 max_halvings=0, beta_bend=model.bending_damping)
        self.midpoint = scene.model.integrator == "energy-midpoint"
        # on the ground: implicit Euler (L-stable, see the module docstring)
        self.landing_integrator = make_damped_integrator(
            model.landing_integrator, model.axial_damping, max_halvings=0,
            beta_bend=model.bending_damping)
        self.progress = scene.output.progress if progress is None else progress
        self.frame_callback = frame_callback
        n = scene.model.n_nodes
        self.beam = DiscreteBeam.uniform(self.card, n, curvature_measure=scene.model.curvature_measure)
        tilt = math.radians(scene.hand.tilt)
        self.axis = np.array([math.sin(tilt), math.cos(tilt)])     # bottom -> top
        self.front = np.array([math.cos(tilt), -math.sin(tilt)])   # toward the front
        self.target = scene.hand.end_to_end_ratio * self.card.length
        self.fingers = self.target * self.axis                     # front card's top node
        self.gravity = Gravity((0.0, -scene.flight.gravity))
        ld = self.beam.voronoi_lengths * self.card.width
        self.drag = QuadraticDrag(0.5 * scene.flight.air_density * scene.flight.drag_coefficient * ld)
        # the floor: exact Coulomb stick and slip (landed cards step with implicit Euler)
        self.ground = HalfPlane("ground", (0.0, scene.flight.ground_height), (0.0, 1.0),
                                0.5 * self.thickness, scene.flight.ground_friction,
                                stick_slip=True)
        self.thumb = HalfPlane("thumb", (0.0, 0.0), self.axis, 0.0, scene.hand.thumb_friction,
                               self.front, scene.hand.thumb_tip, THUMB_DEPTH)
        # feed-forward: the elastica load plus half the card's weight along the axis (the
        # fingers carry the other half), so the P term only corrects the discretisation
        weight = self.card.mass * scene.flight.gravity * float(self.axis[1])
        ff = scene.hand.feed_forward or (
            elastica_load(self.card.EI, self.card.length, self.target) + 0.5 * weight)
        self.feed_forward = ff
        self.stats = {"steps": 0, "unresolved": 0, "deep": 0, "pen_ground": 0.0, "pen_card": 0.0}

    # -- set-up checks ------------------------------------------------------------------
    def shift(self, k: int) -> Array:
        """Offset of card k's hand position from the front card's, m."""
        return -k * self.scene.deck.spacing * self.front

    def bent_guess(self) -> Array:
        """The static equilibrium at the target (statics.buckle) placed in the hand: used to
        check a scene before anything runs."""
        eq = buckle(self.card, self.scene.model.n_nodes, self.scene.hand.end_to_end_ratio,
                    curvature_measure=self.scene.model.curvature_measure)
        local = eq.positions     # node 0 at the origin, chord along +x, bow toward +y
        return local[:, 0:1] * self.axis + local[:, 1:2] * self.front

    def check(self) -> None:
        """Reject impossible scenes before anything runs (ValueError naming the parameter)."""
        sc = self.scene
        straight = self.fingers + (self.beam.arclength - self.card.length)[:, None] * self.axis
        bent = self.bent_guess()
        floor = sc.flight.ground_height + 0.5 * self.thickness
        for k in (0, sc.deck.n_cards - 1):
            for shape, what in ((straight, "the straight card at the start of phase I"),
                                (bent, "the bent card at the end of phase I")):
                low = float(np.min((shape + self.shift(k))[:, 1]))
                if low <= floor:
                    raise ValueError(
                        f"flight.ground_height = {sc.flight.ground_height:g} m: {what} (card {k}) "
                        f"reaches down to y = {low:.4g} m, into the ground; the ground must lie below "
                        f"{low - 0.5 * self.thickness:.4g} m")
        if sc.deck.n_cards > 1 and sc.deck.stack == "card":
            gap = self._gap(bent, bent + self.shift(1) - self.shift(0), self.contact_thickness)
            if gap < 0:
                raise ValueError(
                    f"deck.spacing = {sc.deck.spacing:g} m: the stack (the next card) intersects the "
                    f"card at the start (gap {gap:.3g} m with contact thickness "
                    f"{self.contact_thickness:g} m); use a spacing of at least "
                    f"{sc.deck.spacing - gap / 0.5:.3g} m")
        if self._frozen_needed():
            k = sc.deck.n_cards - 1 if sc.deck.stack == "card" else 0
            stack = self._frozen_stack(bent, k)
            g = float(np.min(stack.query(bent + self.shift(k)).gap))
            if g < 0:
                raise ValueError(
                    f"deck.spacing = {sc.deck.spacing:g} m: the frozen stack intersects the card at the "
                    f"start (gap {g:.3g} m); increase deck.spacing or deck.stack_degree, or lower "
                    f"deck.stack_offset")

    @staticmethod
    def _gap(a: Array, b: Array, thickness: float) -> float:
        return float(np.min(closest_on_polyline(a, b)[0])) - thickness

    def _frozen_needed(self) -> bool:
        d = self.scene.deck
        return d.stack == "frozen" or d.last_stack == "frozen"

    def _frozen_stack(self, shape: Array, k: int) -> PolynomialCurve:
        """The frozen stack behind card k: the card's shape shifted back by one spacing,
        fitted by a polynomial in the hand frame (the paper's stack, with exact closest
        points)."""
        d = self.scene.deck
        behind = shape + self.shift(k + 1)
        return PolynomialCurve.fit("stack", behind, self.shift(k + 1), self.axis, self.front,
                                   d.stack_degree, self.stack_offset, d.card_friction)

    # -- phase I --------------------------------------------------------------------------
    def _hand(self, kp: float, kd: float, k: int = 0) -> PDHand:
        h = self.scene.hand
        return PDHand(0, tuple(self.fingers + self.shift(k)), tuple(self.axis), self.target,
                      self.feed_forward, kp, kd, h.ramp_time)

    def _hand_constraints(self) -> Constraints:
        n = self.beam.n_nodes
        return Constraints(n).fix(n - 1).slide(0, self.front)

    def _held_forces(self, hand: PDHand | None, damping: float, extra=()) -> list:
        # no damping term at zero rate: it would add zeros at every Newton residual
        forces = [self.gravity, self.drag] + ([ViscousDamping(damping)] if damping > 0.0 else [])
        if hand is not None:
            forces.append(hand)
        return forces + list(extra)

    def bend(self, kp: float, kd: float, duration: float | None = None,
             stop_when_settled: bool = True, require_target: bool = True
             ) -> tuple[State, Array, Array, float | None, Budget]:
        """Phase I of the front card with gains (kp, kd): returns the final state, d(t) (times
        and distances), the settle time (None if not settled: in equilibrium by the hand's
        tolerances and, with ``require_target``, within 1 % of the target) and the budget."""
        h = self.scene.hand
        n = self.beam.n_nodes
        hand = self._hand(kp, kd)
        node = int(round(h.perturbation_position * (n - 1)))
        pert = PointForce(node, _pulse(h.perturbation_force * self.front, h.perturbation_time))
        forces = self._held_forces(hand, h.damping, [pert])
        system = System(self.beam, forces)
        cons = self._hand_constraints()
        q = self.fingers + (self.beam.arclength - self.card.length)[:, None] * self.axis
        state = State(0.0, q, np.zeros_like(q))
        budget = Budget()
        self._energies(budget, state)
        budget.initial = budget.total
        times, dist = [0.0], [hand.distance(q)]
        settle = None
        limit = h.max_time if duration is None else duration
        steps = int(math.ceil(limit / h.dt - 1e-9))
        settle_start = max(h.perturbation_time, h.ramp_time)
        self._partial_bend = (np.array(times), np.array(dist))
        for _ in range(steps):
            state = self._held_step(system, state, h.dt, cons, budget, (hand, pert))
            times.append(state.t)
            dist.append(hand.distance(state.positions))
            self._partial_bend = (np.array(times), np.array(dist))
            near = not require_target or abs(dist[-1] - self.target) <= 0.01 * self.target
            ok = state.t >= settle_start and near and self._in_equilibrium(system, state, cons)
            if ok and settle is None:
                settle = state.t
                if stop_when_settled:
                    break
            elif not ok:
                settle = None
        return state, np.array(times), np.array(dist), settle, budget

    def _held_step(self, system: System, state: State, dt: float, cons: Constraints,
                   budget: Budget, hand_forces, depth: int = 0) -> State:
        """One accounted step of a card in the hand, halved where Newton fails."""
        try:
            step = self.integrator.advance(system, state, dt, cons)
        except ConvergenceError:
            if depth >= MAX_HALVINGS:
                raise
            mid = self._held_step(system, state, 0.5 * dt, cons, budget, hand_forces, depth + 1)
            return self._held_step(system, mid, 0.5 * dt, cons, budget, hand_forces, depth + 1)
        self._account(budget, system, state, step.state, state.velocities, step.reaction, dt,
                      hand_forces=hand_forces)
        self.stats["steps"] += 1
        return step.state

    def _in_equilibrium(self, system: System, state: State, cons: Constraints) -> bool:
        h = self.scene.hand
        if float(np.max(np.linalg.norm(state.velocities, axis=1))) > h.equilibrium_speed:
            return False
        ext = system.external(state.t, state.positions, state.velocities).force
        f = ext - self.beam.evaluate(state.positions, False).gradient.reshape(-1, 2)
        free = np.einsum("nab,nb->na", cons.projector, f)
        return float(np.max(np.abs(free))) <= h.equilibrium_force

    # -- energy accounting -------------------------------------------------------------------
    def _energies(self, budget: Budget, state: State) -> None:
        m = self.beam.masses
        budget.kinetic = 0.5 * float(np.einsum("n,na,na->", m, state.velocities, state.velocities))
        budget.elastic = self.beam.energy(state.positions)
        budget.gravitational = self.scene.flight.gravity * float(
            m @ (state.positions[:, 1] - self.scene.flight.ground_height))

    def _eval_point(self, s0: State, s1: State, v_start: Array,
                    midpoint: bool | None = None) -> tuple[float, Array, Array]:
        if self.midpoint if midpoint is None else midpoint:
            return (0.5 * (s0.t + s1.t), 0.5 * (s0.positions + s1.positions),
                    0.5 * (v_start + s1.velocities))
        return s1.t, s1.positions, s1.velocities

    def _account(self, budget: Budget, system: System, s0: State, s1: State, v_start: Array,
                 reaction: Array, dt: float, hand_forces=(), trial=None,
                 midpoint: bool | None = None, curvature: float | None = None) -> None:
        """Add the step's work of every force to ``budget`` and refresh its energies
        (``curvature``: the step's :meth:`_curvature_term`, where already computed)."""
        midpoint = self.midpoint if midpoint is None else midpoint
        t, q, v = self._eval_point(s0, s1, v_start, midpoint)
        m = system.masses
        if not midpoint:
            # implicit Euler's own dissipation, from its discrete energy identity:
            # dKE + dU = h F(q1, v1) . v1 - 1/2 m |v1 - v0|^2 - (grad U(q1) . dq - dU)
            dv = s1.velocities - v_start
            if curvature is None:
                curvature = self._curvature_term(s0.positions, s1.positions)
            budget.numerical += 0.5 * float(np.einsum("n,na,na->", m, dv, dv)) + curvature

        def work(force: Array) -> float:
            return dt * float(np.einsum("na,na->", force, v))

        for f in hand_forces:
            budget.hand += work(f.evaluate(t, q, v, m).force)
        budget.drag -= work(self.drag.evaluate(t, q, v, m).force)
        for f in system.forces:
            if isinstance(f, ViscousDamping):
                budget.damping -= work(f.evaluate(t, q, v, m).force)
        model = self.scene.model
        if model.axial_damping > 0.0 or model.bending_damping > 0.0:
            budget.damping -= work(dashpot_force(self.beam, q, v, model.axial_damping,
                                                 model.bending_damping))
        if trial is None:
            budget.hand += work(reaction)      # the fingers and the roller (no work when held)
        else:
            self._account_contacts(budget, trial, reaction, dt, v, work)
        self._energies(budget, s1)

    def _curvature_term(self, q0: Array, q1: Array) -> float:
        """grad U(q1) . (q1 - q0) - (U(q1) - U(q0)), J: the part of implicit Euler's energy
        loss that the elastic energy's curvature along the step makes. Non-negative where U
        is convex along the step; a card turning far in one step (a hard landing) makes
        it negative, and the step is then too long (see IE_ENERGY_SLACK)."""
        grad = self.beam.evaluate(q1, False).gradient
        du = self.beam.energy(q1) - self.beam.energy(q0)
        return float(grad @ (q1 - q0).ravel()) - du

    def _account_contacts(self, budget: Budget, trial: _Trial, reaction: Array, dt: float,
                          v: Array, work) -> None:
        parts = trial.contacts.split_reaction(reaction)
        held = np.zeros(len(v), bool)
        for key, st in trial.contacts.states.items():
            act = st.active
            held |= act
            n = st.normal
            t = tangent_of(n)
            rn, rt = parts[key]
            budget.contact -= dt * float(np.sum(rn[act] * np.einsum("na,na->n", n, v)[act]))
            budget.friction -= dt * float(np.sum(rt[act] * np.einsum("na,na->n", t, v)[act]))
        for f in trial.friction_force.values():
            budget.friction -= work(f)
        # card-card forces (trial.extra) are booked by _exchange
        # base constraints (fingers and roller of a held card): their reaction on nodes
        # without contacts; the hand does no work through them
        budget.hand += work(np.where(held[:, None], 0.0, reaction))
        budget.contact -= trial.reset_normal

    # -- phases II and III ---------------------------------------------------------------------
    def _obstacles(self, c: _Card, frozen: dict[int, PolynomialCurve]) -> dict[str, Obstacle]:
        """What holds card ``c`` by mass modification: the ground; in the hand and in the
        release the thumb and, behind the last card, the frozen stack (a card in flight
        has left both for good); and behind a held card the next card if it is held
        still. Moving cards and cards at rest are coupled instead (:mod:`debspring.coupling`;
        a card at rest is a still partner of infinite mass, :meth:`_resting_near`)."""
        obs: dict[str, Obstacle] = {"ground": self.ground}
        if c.phase in (HELD, RELEASE):
            obs["thumb"] = self.thumb
            if c.index in frozen:
                obs["stack"] = frozen[c.index]
        behind = self._cards[c.index + 1] if c.index + 1 < len(self._cards) else None
        if c.phase == HELD and behind is not None and behind.phase == HELD and not behind.awake:
            # the card behind a held card is held still by the hand and the deck: an
            # obstacle (its reaction goes to the hand), so a push does not run down the deck
            q = behind.state.positions
            obs[f"card{behind.index}"] = Polyline(f"card{behind.index}", behind.index, q,
                                                  np.zeros_like(q), self.contact_thickness,
                                                  self.scene.deck.card_friction)
        return obs

    def _resting_near(self, moving: list[_Card], cards: list[_Card], dt: float) -> dict[int, Array]:
        """The cards at rest that a moving card may reach in a step of ``dt`` (s), by deck
        index: their positions (N, 2), m. They take part in the card-card contact as still
        partners (both passes: a moving card's nodes on their face and their nodes, the
        corners of a card lying on the floor, on its face) until the load on them wakes
        them (:meth:`_wake_loaded`)."""
        out = {}
        for c in moving:
            q = c.state.positions
            reach = self.contact_thickness + 2.0 * dt * float(
                np.max(np.linalg.norm(c.state.velocities, axis=1)))
            for o in cards:
                if o.phase == REST and o.index not in out and _boxes_meet(o.state.positions, q, reach):
                    out[o.index] = o.state.positions
        return out

    def _forces(self, c: _Card) -> list:
        return self._held_forces(c.hand, c.damping)

    def _step_group(self, moving: list[_Card], frozen, dt: float, links: coupling.CardContacts,
                    fixed: dict[int, Array]) -> tuple[dict[int, _Trial], dict[int, System],
                                                      coupling.CardContacts, dict]:
        """One step of the moving cards: each against its obstacles by mass modification,
        cards that touch jointly (:func:`debspring.coupling.joint_solve`), the active sets
        of both iterated to consistency within the step.

        A pass re-solves only the cards whose contacts changed in the pass before, with
        every card they touch (the others' trial steps stand), each from its last trial
        (a warm start: it is near, so Newton takes a step or two instead of four to six).

        ``fixed``: cards at rest in reach (deck index -> positions), still contact partners.
        Returns the trials, the systems, the contacts and the load of the step's impact
        impulses on the fixed cards (N, over dt, by (fixed card, moving card))."""
        masses = self.beam.masses
        mu = self.scene.deck.card_friction
        h_c = self.contact_thickness
        cards = {c.index: c for c in moving}
        q0 = {**fixed, **{k: c.state.positions for k, c in cards.items()}}
        still_v = {k: np.zeros_like(p) for k, p in fixed.items()}
        still_w = {k: np.zeros((len(p), 2, 2)) for k, p in fixed.items()}
        impact: dict[tuple[int, int], Array] = {}
        obstacles = {k: self._obstacles(c, frozen) for k, c in cards.items()}
        sets = {}
        for k, c in cards.items():
            cs = c.contacts.copy()
            cs.drop([key for key in cs.states if key not in obstacles[k]])
            cs.prepare(obstacles[k], q0[k], dt)
            cs.begin_step()
            sets[k] = cs
        info, starts, v_reset, systems, steps = {}, {}, {}, {}, {}
        used, v_eval = {}, {}
        joint: dict[str, dict[int, Array]] = {"normal": {}, "tangential": {}}
        warm: dict[int, Array] = {}
        let_go: set = set()
        dirty = set(cards)
        resolved = False
        for _ in range(ACTIVE_SET_ITERATIONS):
            weights = {}
            for k in dirty:
                c, cs = cards[k], sets[k]
                cons = cs.constraints(c.base, obstacles[k])
                v_start, de_n = impact_reset(c.state.velocities, cs, masses, obstacles[k])
                starts[k] = v_start
                weights[k] = cons.weights(masses)
                # a held card pushed by the released one settles under implicit Euler: the
                # midpoint rule leaves the stiff modes the push excites ringing
                # once out of the hand, a card touching the floor or another card settles
                # its plastic contacts under implicit Euler (the midpoint rule turns a
                # held node's velocity into +-v from step to step); a card that bounces
                # back into the air flies with the midpoint rule again
                touching = c.contacts.any_active() or self._touches(k)
                settling = touching and (c.landed or c.phase == FLIGHT)
                midpoint = self.midpoint and not settling and c.phase != HELD
                friction = cs.friction(obstacles[k], v_start if midpoint else None)
                info[k] = (cons, de_n, midpoint, friction)
            own = links.take(self._touching(links, dirty)) if len(links) else links
            kicks = np.zeros(len(own))
            reset = coupling.plastic_reset({k: starts[k] for k in dirty}, {**weights, **still_w},
                                           own, q0, h_c, dt, fixed, kicks)
            v_reset.update({k: reset[k] for k in dirty})
            self._impact_on_fixed(own, kicks, fixed, dirty, dt, impact)
            problems = {}
            for k in dirty:
                c = cards[k]
                cons, de_n, midpoint, friction = info[k]
                integ = self.integrator if midpoint else self.landing_integrator
                systems[k] = System(self.beam, self._forces(c) + list(friction.values()))
                start = State(c.state.t, q0[k], v_reset[k], c.state.previous)
                problems[k] = integ.problem(systems[k], start, dt, cons)
            self._solve_components(problems, links, mu, h_c, steps, joint, warm, fixed)
            # obstacles: join / leave / friction loads, per card
            changed: set[int] = set()
            for k in dirty:
                cons, de_n, midpoint, friction = info[k]
                s1 = steps[k].state
                impulse = masses[:, None] * (starts[k] - cards[k].state.velocities) / dt
                v_mean = 0.5 * (v_reset[k] + s1.velocities) if midpoint else s1.velocities
                v_eval[k] = v_mean
                used[k] = sets[k].copy()
                upd = sets[k].update(obstacles[k], q0[k], starts[k], s1.positions, s1.velocities,
                                     steps[k].reaction + impulse, dt, v_mean)
                if upd.changed or upd.friction_change >= 5e-2:
                    changed.add(k)
            # cards: the multipliers' signs and Coulomb's cone, then new penetrations
            if len(links):
                _, slip = coupling.relative_velocity(links, {**still_v, **v_eval})
                before = links
                links, moved = coupling.apply_rules(links, mu, slip, let_go)
                changed.update(before.a[moved].tolist() + before.b[moved].tolist())
            q1 = {**fixed, **{k: s.state.positions for k, s in steps.items()}}
            for a, b in self._pairs(moving, q1, fixed):
                if a not in dirty and b not in dirty:
                    continue   # neither moved since the last pass: nothing new between them
                new = coupling.detect(a, b, q0, q1, h_c, links)
                if len(new):
                    links = links.join(new)
                    changed.update((a, b))
                    if a in sets:
                        self._lift_off_ground(sets[a], new)
            if not changed:
                resolved = True
                break
            dirty = set().union(*(g for g in _components(sorted(cards), links) if changed & set(g)))
        trials = {}
        for k, c in cards.items():
            cons, de_n, midpoint, friction = info[k]
            s1 = steps[k].state
            t, q, v = self._eval_point(c.state, s1, v_reset[k], midpoint)
            ff = {key: f.evaluate(t, q, v, masses).force for key, f in friction.items()}
            zero = np.zeros_like(q)
            extra = (joint["normal"].get(k, zero), joint["tangential"].get(k, zero))
            impulse = masses[:, None] * (starts[k] - c.state.velocities) / dt
            # the books use the contacts the step was solved with; the next step starts
            # from the updated ones
            trials[k] = _Trial(s1, used[k], steps[k].reaction, v_reset[k], de_n, friction, ff,
                               extra, resolved, impulse, midpoint, next_contacts=sets[k])
            trials[k].card_reset = 0.5 * float(np.einsum("n,na,na->", masses, v_reset[k], v_reset[k])
                                               - np.einsum("n,na,na->", masses, starts[k], starts[k]))
        return trials, systems, links, impact

    @staticmethod
    def _touching(links: coupling.CardContacts, group) -> NDArray[np.bool_]:
        """Contacts with a card of ``group`` on either side."""
        members = list(group)
        if not len(links) or not members:
            return np.zeros(len(links), bool)
        inside = np.zeros(max(int(links.a.max()), int(links.b.max()), max(members)) + 1, bool)
        inside[members] = True
        return inside[links.a] | inside[links.b]

    @staticmethod
    def _impact_on_fixed(links: coupling.CardContacts, kicks: Array, fixed: dict[int, Array],
                         dirty, dt: float, impact: dict[tuple[int, int], Array]) -> None:
        """Record the force (N, 2) that the impact impulses ``kicks`` of a pass (N s, one
        per contact of ``links``, along its normal) put on each fixed card, over dt, by
        (fixed card, moving card): the moving cards of ``dirty`` have new ones."""
        for key in [key for key in impact if key[1] in dirty]:
            del impact[key]
        for k in fixed:
            for side, other in ((links.a, links.b), (links.b, links.a)):
                mine = side == k
                sign = 1.0 if side is links.a else -1.0
                for m in set(other[mine].tolist()):
                    sel = mine & (other == m)
                    f = sign * (kicks[sel][:, None] * links.normal[sel]).sum(axis=0) / dt
                    impact[(k, m)] = impact.get((k, m), np.zeros(2)) + f

    def _lift_off_ground(self, contacts: ContactSet, new: coupling.CardContacts) -> None:
        """A node that lands on another card is held by that card, not by the ground under
        it: the ground contact it joined in the same trial (through the card) is dropped."""
        g = contacts.states.get("ground")
        if g is None:
            return
        up = new.normal @ self.ground.normal > 0.7
        g.mode[new.node[up]] = 0

    def _solve_components(self, problems: dict, links: coupling.CardContacts, mu: float,
                          thickness: float, steps: dict, joint: dict, warm: dict,
                          fixed: dict[int, Array]) -> None:
        """Solve the cards of ``problems`` (by deck index; whole components of ``links``),
        every set joined by contacts together (with the ``fixed`` cards at rest they
        touch), lone cards alone, each from its ``warm``
        start where there is one; write the steps into ``steps``, the contact forces on
        each card into ``joint`` and the multipliers onto ``links``; the solutions become
        the next warm starts. Raise ConvergenceError (the world step is halved) when a
        solve fails."""
        options = self.integrator.newton_options
        for group in _components(sorted(problems), links):
            mask = self._touching(links, group) if len(links) else np.zeros(0, bool)
            if len(group) == 1 and not mask.any():
                k = group[0]
                p = problems[k]
                p.extra = None
                step, residual = p.solve(options, warm.get(k))
                if step is None:
                    raise ConvergenceError("a card's step did not converge", time=p.state.t,
                                           dt=p.dt, residual=residual)
                steps[k] = step
                warm[k] = step.state.velocities.ravel()
                joint["normal"].pop(k, None)
                joint["tangential"].pop(k, None)
                continue
            sub = links.take(mask)
            sol = coupling.joint_solve({k: problems[k] for k in group}, sub, mu, thickness,
                                       compliance=CONTACT_COMPLIANCE,
                                       start={k: warm[k] for k in group if k in warm},
                                       fixed=fixed)
            if sol is None:
                p = problems[group[0]]
                raise ConvergenceError(f"the joint step of cards {group} did not converge",
                                       time=p.state.t, dt=p.dt, residual=float("inf"))
            for k in group:
                steps[k] = problems[k].finish(sol.x[k], sol.iterations)
                warm[k] = sol.x[k]
                joint["normal"][k] = sol.normal[k]
                joint["tangential"][k] = sol.tangential[k]
            coupling.store_forces(sub, mu, sol.force)
            links.force_n[mask] = sub.force_n
            links.force_t[mask] = sub.force_t

    def _pairs(self, moving: list[_Card], positions: dict[int, Array],
               fixed=()) -> list[tuple[int, int]]:
        """Ordered pairs (a, b) of moving cards, and of a moving card with a ``fixed`` card
        at rest, whose boxes overlap within two contact thicknesses: the nodes of a are
        checked against the face of b, and the other way."""
        idx = [c.index for c in moving]
        others = idx + [k for k in fixed if k not in idx]
        if len(others) < 2:
            return []
        # every pair's boxes at once (a Python loop of box tests cost 19 us a pair)
        q = [positions[k] for k in others]
        lo = np.array([p.min(axis=0) for p in q])
        hi = np.array([p.max(axis=0) for p in q])
        margin = 2.0 * self.contact_thickness
        meet = np.all((lo[:, None] <= hi[None, :] + margin) & (lo[None, :] <= hi[:, None] + margin),
                      axis=2)
        meet[len(idx):] = False                       # pairs start with a moving card
        rows, cols = np.nonzero(np.triu(meet, 1))
        out = []
        for x, y in zip(rows.tolist(), cols.tolist()):
            out += [(others[x], others[y]), (others[y], others[x])]
        return out

    def run(self) -> SpringResult:
        """Run the scene; raises :class:`SpringError` (with the partial result) on failure."""
        start_wall = self._wall0 = time.perf_counter()
        self.check()
        sc = self.scene
        self.dt_max = max(sc.hand.dt, sc.release.dt, sc.flight.dt)
        h = sc.hand
        # phase I, the PD hand and, for figure 1, the constant-push hand
        # phase I ends in equilibrium (the error to the target is reported, not required)
        state1, t1, d1, settle, budget1 = self.bend(h.kp, h.kd, require_target=False)
        if settle is None:
            raise SpringError(f"phase I did not reach equilibrium within hand.max_time = {h.max_time:g} s "
                              f"(end-to-end {d1[-1]:.6g} m, target {self.target:.6g} m)",
                              float(t1[-1]), "phase I (bending)")
        un_t = un_d = None
        un_settle = None
        if h.kp > 0 or h.kd > 0:
            window = min(h.max_time, max(3.0 * settle, 0.5))
            try:
                _, un_t, un_d, un_settle, _ = self.bend(0.0, 0.0, duration=window,
                                                        require_target=False)
            except ConvergenceError:   # the constant push can fold the card: it never settles
                un_t, un_d = self._partial_bend
                un_settle = None
        phase_one = PhaseOne(t1, d1, settle, abs(d1[-1] - self.target) / self.target, self.target,
                             self.feed_forward, un_t, un_d, un_settle)
        shape = state1.positions
        t0 = state1.t
        # the thumb surface passes through the bottom node where phase I left it
        self.thumb = HalfPlane("thumb", shape[0], self.axis, 0.0, h.thumb_friction,
                               self.front, h.thumb_tip, THUMB_DEPTH)
        cards = []
        frozen: dict[int, PolynomialCurve] = {}
        n_cards = sc.deck.n_cards
        for k in range(n_cards):
            q = shape + self.shift(k)
            st = State(t0, q.copy(), np.zeros_like(q))
            b = budget1.copy()
            b.gravitational += sc.flight.gravity * float(self.beam.masses @ q[:, 1]) - \
                sc.flight.gravity * float(self.beam.masses @ shape[:, 1])
            b.initial += b.gravitational - budget1.gravitational
            summ = CardSummary(k, sc.deck.face(k), budget=b)
            stack_key = f"card{k + 1}"
            if sc.deck.stack == "frozen" or (k == n_cards - 1 and sc.deck.last_stack == "frozen"):
                frozen[k] = self._frozen_stack(shape, k)
                stack_key = "stack"
            elif k == n_cards - 1:
                stack_key = None
            cards.append(_Card(k, self.beam, st, HELD, self._hand_constraints(), self._hand(h.kp, h.kd, k),
                               h.damping, ContactSet(self.beam.n_nodes), summ, stack_key))
        # the hands of the held cards keep pushing with the full (ramped-up) load
        for c in cards:
            c.hand = PDHand(c.hand.node, c.hand.top, c.hand.axis, c.hand.target, c.hand.feed_forward,
                            c.hand.kp, c.hand.kd, 0.0)
        self.links = coupling.CardContacts.empty()
        self._cards = cards
        self._time = t0
        result = self._loop(cards, frozen, phase_one, t0)
        result.wall_time = time.perf_counter() - start_wall
        return result

    def _release(self, c: _Card, t: float) -> None:
        c.phase = RELEASE
        c.base = Constraints(self.beam.n_nodes)
        c.hand = None
        c.damping = self.scene.release.damping
        c.summary.release_time = t
        c.quiet_since = None
        c.awake = True

    def _loop(self, cards: list[_Card], frozen, phase_one: PhaseOne, t0: float) -> SpringResult:
        sc = self.scene
        frames_t, frames_q, frames_p = [], [], []
        energy_t, energy = [], []
        next_frame = t0
        t = t0
        t_end = t0 + sc.flight.max_time
        self._release(cards[0], t)
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=round(sc.flight.max_time, 3), unit="s sim", desc="card spring",
                       bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")

        def record(force: bool = False) -> None:
            nonlocal next_frame
            energy_t.append(t)
            energy.append(self._deck_energy(cards))
            self._penetration(cards)
            if t + 1e-12 >= next_frame or force:
                q = np.array([c.state.positions for c in cards])
                ph = np.array([0 if c.phase == REST else PHASE_NUMBER[c.phase] for c in cards])
                frames_t.append(t)
                frames_q.append(q)
                frames_p.append(ph)
                if self.frame_callback is not None:
                    self.frame_callback(t, q, ph, [c.summary.face for c in cards])
                next_frame += sc.output.frame_interval

        def partial(status: str, message: str) -> SpringResult:
            return SpringResult(sc, np.array(frames_t), np.array(frames_q), np.array(frames_p),
                                [c.summary for c in cards], phase_one, np.array(energy_t),
                                np.array(energy), self.stats["pen_ground"], self.stats["pen_card"],
                                self.stats["steps"], status, message,
                                unresolved_steps=self.stats["unresolved"],
                                deep_contact_steps=self.stats["deep"])

        record(force=True)
        stopped = ""
        try:
            while t < t_end - 1e-12:
                if all(c.phase == REST for c in cards):
                    break
                if self.wall_limit is not None and time.perf_counter() - self._wall0 > self.wall_limit:
                    stopped = self._stop_message(cards, t - t0)
                    break
                dt = self._dt(cards)
                self._advance_world(cards, frozen, dt)
                t = self._time
                for c in cards:     # the still cards keep the world's time
                    if not (c.phase in (RELEASE, FLIGHT) or c.awake):
                        c.state = State(t, c.state.positions, c.state.velocities, c.state.previous)
                self._events(cards, t)
                record()
                if bar is not None:
                    bar.n = round(t - t0, 3)
                    bar.refresh()
        except (ConvergenceError, FloatingPointError, np.linalg.LinAlgError) as exc:
            moving = [c for c in cards if c.phase in (RELEASE, FLIGHT)] or cards
            phase = f"phase {PHASE_NUMBER[moving[0].phase]} of card {moving[0].index}"
            res = partial("failed", str(exc))
            raise SpringError(f"the run failed: {exc}", t, phase, res) from exc
        finally:
            if bar is not None:
                bar.close()
        if not frames_t or frames_t[-1] < t:
            record(force=True)
        return partial("stopped", stopped) if stopped else partial("ok", "")

    def _stop_message(self, cards: list[_Card], simulated: float) -> str:
        s = [c.summary for c in cards]
        return (f"stopped at the wall-clock limit of {self.wall_limit:g} s after {simulated:.4g} s "
                f"simulated: {sum(x.release_time is not None for x in s)} of {len(s)} cards released, "
                f"{sum(x.first_ground_time is not None for x in s)} landed, "
                f"{sum(x.rest_time is not None for x in s)} at rest")

    def _dt(self, cards: list[_Card]) -> float:
        sc = self.scene
        if any(c.phase == RELEASE for c in cards):
            return sc.release.dt
        dt = sc.flight.dt
        if any(c.phase == HELD and c.awake for c in cards):
            dt = min(dt, sc.hand.dt)
        return dt

    def _advance_world(self, cards: list[_Card], frozen, dt: float) -> None:
        """A world step of ``dt`` (s), from ``self._time``.

        Every cluster of moving cards that may touch within a flight step
        (:meth:`_clusters`) is stepped on its own, and split in halves on its own while
        its Newton fails or its contact ends too deep, so one hard impact does not make
        every card of the deck take tiny steps. Multi-rate: while a card is released
        the world steps at ``release.dt``, but a cluster with no card in the release or
        pushed in the hand keeps ``flight.dt``: it lags the world by less than one flight
        step and steps once the world has gone a flight step past it. Cards that come
        together at different times are brought level first (the lagging ones step on
        their own up to the others' time)."""
        self._wake(cards, dt)
        start, end = self._time, self._time + dt
        slow = self.scene.flight.dt
        moving = [c for c in cards if c.phase in (RELEASE, FLIGHT) or c.awake]
        for cluster in self._clusters(moving, max(dt, slow)):
            members = [cards[k] for k in cluster]
            fast = any(c.phase == RELEASE or (c.phase == HELD and c.awake) for c in members)
            t_c = max(c.state.t for c in members)
            self._level(members, cards, frozen, t_c)
            if (fast or end - t_c > slow + 1e-12) and t_c < start - 1e-12:
                self._level(members, cards, frozen, start)
                t_c = start
            if fast or end - t_c >= slow - 1e-12:
                self._advance_to(set(cluster), cards, frozen, t_c, end)
        self._time = end
        self.stats["steps"] += 1

    def _level(self, members: list[_Card], cards: list[_Card], frozen, t: float) -> None:
        """Step the members of a cluster that lag behind time ``t`` (s) up to it, each set
        of equal time on its own."""
        behind: dict[float, set[int]] = {}
        for c in members:
            if c.state.t < t - 1e-12:
                behind.setdefault(c.state.t, set()).add(c.index)
        for t0, group in behind.items():
            self._advance_to(group, cards, frozen, t0, t)

    def _advance_to(self, members: set[int], cards: list[_Card], frozen, t0: float,
                    t1: float) -> None:
        """Step the cluster ``members`` from its time t0 to t1 (s); its cards (with any the
        step woke) then carry t1 exactly, so clocks summed step by step do not drift."""
        self._advance_cluster(members, cards, frozen, t1 - t0, 0)
        for k in members:
            c = cards[k]
            c.state = State(t1, c.state.positions, c.state.velocities, c.state.previous)

    def _advance_cluster(self, members: set[int], cards: list[_Card], frozen, dt: float,
                         depth: int) -> None:
        try:
            self._cluster_step(members, cards, frozen, dt, depth)
        except ConvergenceError:
            if depth >= MAX_HALVINGS:
                raise
            for _ in range(2):
                self._advance_cluster(members, cards, frozen, 0.5 * dt, depth + 1)
                for k in members:
                    c = cards[k]
                    c.state = State(c.state.t, c.state.positions, c.state.velocities)

    def _clusters(self, moving: list[_Card], dt: float) -> list[list[int]]:
        """The moving cards (deck indices) in sets that may touch within a step of ``dt``
        (s): joined by a contact, or with boxes closer than the distance both may cover
        (their contact thickness plus twice their top speed times dt)."""
        pairs = list(zip(self.links.a.tolist(), self.links.b.tolist()))
        reach = {c.index: 2.0 * dt * float(np.max(np.linalg.norm(c.state.velocities, axis=1)))
                 for c in moving}
        for x, c in enumerate(moving):
            for o in moving[x + 1:]:
                if _boxes_meet(c.state.positions, o.state.positions,
                               2.0 * self.contact_thickness + reach[c.index] + reach[o.index]):
                    pairs.append((c.index, o.index))
        return _groups([c.index for c in moving], pairs)

    def _can_wake(self, c: _Card, o: _Card) -> bool:
        """Whether moving card ``o`` may wake the still card ``c`` by coming near it: a
        held card is pushed by the released card in front of it only (behind a held card
        it is that card's obstacle). A card at rest is woken by the load on it instead
        (:meth:`_wake_loaded`)."""
        return c.phase == HELD and o.index == c.index - 1 and o.phase in (RELEASE, FLIGHT)

    def _wake(self, cards: list[_Card], dt: float) -> None:
        """Wake a card held still in the hand when the released card comes within reach
        of it in this step (it is then simulated and pushed back)."""
        moving = [c for c in cards if c.phase in (RELEASE, FLIGHT) or c.awake]
        self._wake_near(cards, {o.index: (o.state.positions, self.contact_thickness + 2.0 * dt *
                                          float(np.max(np.linalg.norm(o.state.velocities, axis=1))))
                                for o in moving})

    def _wake_loaded(self, cards: list[_Card], links: coupling.CardContacts,
                     impact: dict[tuple[int, int], Array]) -> set[int]:
        """Wake each card at rest whose load from the moving cards in a trial step its
        support may not hold.

        A card at rest lies on the floor or on other resting cards. The moving cards
        press on it with F (N: the contact multipliers of the step, ``links``, and the
        impact impulses over dt, ``impact``). Coulomb's law at its support holds it while
        F does not lift it, F_y < W, and |F_x| <= mu (W - F_y), with W its weight and mu
        the smaller of the floor's and the cards' friction coefficients (the weakest
        contact under it; the cards further down carry more weight with the same load,
        so they hold if this one does). A card sliding on top of it presses with at most
        mu_card times its normal force, so it never moves a resting card under it
        (mu_card <= mu): a push on its edge, a lift or a slope can."""
        weight = self.card.mass * self.scene.flight.gravity
        mu = min(self.scene.flight.ground_friction, self.scene.deck.card_friction)
        n = self.beam.n_nodes
        woke: set[int] = set()
        for c in cards:
            if c.phase != REST or not len(links) or not self._touching(links, [c.index]).any():
                continue
            f = coupling.card_forces(links, self.scene.deck.card_friction, c.index, n).sum(axis=0)
            f = f + sum((v for (k, _), v in impact.items() if k == c.index), np.zeros(2))
            if f[1] >= weight or abs(f[0]) > mu * (weight - f[1]):
                c.phase, c.quiet_since, c.awake = FLIGHT, None, True
                woke.add(c.index)
        return woke

    def _wake_touched(self, cards: list[_Card], trials: dict[int, _Trial]) -> set[int]:
        """Wake the still cards that a trial step's end positions penetrate."""
        return self._wake_near(cards, {k: (tr.state.positions, self.contact_thickness)
                                       for k, tr in trials.items()})

    def _wake_near(self, cards: list[_Card], movers: dict[int, tuple[Array, float]]) -> set[int]:
        """Wake each still card (not in ``movers``) that a mover may wake (_can_wake) and
        comes closer to than its reach: ``movers`` maps a deck index to (positions (N, 2)
        in m, reach in m); the reach counts from the card's mid-line, so a reach of one
        contact thickness means touching. Returns the cards that woke."""
        woke: set[int] = set()
        h = self.contact_thickness
        for c in cards:
            if c.index in movers:
                continue
            q = c.state.positions
            for k, (p, reach) in movers.items():
                if not self._can_wake(c, self._cards[k]) or not _boxes_meet(p, q, reach):
                    continue
                if min(self._gap(p, q, h), self._gap(q, p, h)) < reach - h:
                    c.awake = True
                    woke.add(c.index)
                    break
        return woke

    def _cluster_step(self, members: set[int], cards: list[_Card], frozen, dt: float,
                      depth: int) -> None:
        """Step the moving cards ``members`` (deck indices) once, the cards that touch each
        other jointly; the still cards the step runs into, or loads more than their
        support holds, join them and the step is taken again."""
        for _ in range(len(cards)):
            moving = [cards[k] for k in sorted(members)]
            fixed = self._resting_near(moving, cards, dt)
            idx = set(members)
            q0 = {**fixed, **{c.index: c.state.positions for c in moving}}
            links = self.links
            if len(links):
                links = links.take(links.involving(idx | set(fixed)) & self._touching(links, idx))
            links = coupling.refresh(links, q0, self.contact_thickness)
            start_depth = coupling.depth(links, q0, self.contact_thickness)
            trials, systems, links, impact = self._step_group(moving, frozen, dt, links, fixed)
            woke = self._wake_touched(cards, trials) | self._wake_loaded(cards, links, impact)
            if not woke:
                break
            members |= woke
        q1 = {**fixed, **{k: tr.state.positions for k, tr in trials.items()}}
        self._check_crossing(moving, q0, q1, fixed, dt, depth)
        # the rows hold the gap to first order in the step; a deeper end (cards turning
        # fast at an impact) halves the step. A contact already that deep at the start
        # (rows squeezed between others: the depth is the compliance's) ends as deep
        # after any halving: only a step that deepens it is halved.
        deepest = coupling.depth(links, q1, self.contact_thickness)
        # implicit Euler's energy identity: a step along which the elastic energy is far
        # from convex (a card turned far in one step) creates energy; halve it
        curvature = {c.index: self._curvature_term(c.state.positions, trials[c.index].state.positions)
                     for c in moving if not trials[c.index].midpoint}
        for k, term in curvature.items():
            if term < -IE_ENERGY_SLACK and depth < MAX_HALVINGS:
                raise ConvergenceError(f"implicit Euler step makes {-term:.3g} J of energy",
                                       time=cards[k].state.t, dt=dt, residual=-term)
        work = self._contact_work(moving, trials, dt)
        made = sum(sum(w) for w in work.values())
        if made > CONTACT_ENERGY_SLACK and depth < MAX_HALVINGS:
            raise ConvergenceError(f"card contacts make {made:.3g} J of energy in a step",
                                   time=moving[0].state.t, dt=dt, residual=made)
        if deepest > max(CONTACT_TOLERANCE, start_depth + DEEPER):
            if depth < MAX_HALVINGS:
                raise ConvergenceError(f"card contact {deepest:.3g} m deep at the end of the step",
                                       time=moving[0].state.t, dt=dt, residual=deepest)
            # at the smallest step the run goes on: the depth is in the saved penetration
            # (max_card_penetration) and the step is counted (deep_contact_steps)
            self.stats["deep"] += 1
        for c in moving:
            trial = trials[c.index]
            hand_forces = (c.hand,) if c.hand is not None else ()
            self._account(c.summary.budget, systems[c.index], c.state, trial.state, trial.v_start,
                          trial.reaction, dt, hand_forces=hand_forces, trial=trial,
                          midpoint=trial.midpoint, curvature=curvature.get(c.index))
        self._exchange(moving, work)
        for c in moving:
            trial = trials[c.index]
            dv = trial.state.velocities - c.state.velocities
            c.unbalanced = float(np.max(np.linalg.norm(self.beam.masses[:, None] * dv, axis=1))) / dt
            c.state = trial.state
            c.contacts = trial.next_contacts if trial.next_contacts is not None else trial.contacts
            if not trial.resolved:
                self.stats["unresolved"] += 1
        # this cluster's contacts replace its old ones; the other clusters' stay
        kept = self.links.take(~self._touching(self.links, members)) if len(self.links) else self.links
        self.links = kept.join(links)

    def _check_crossing(self, moving: list[_Card], q0: dict[int, Array], q1: dict[int, Array],
                        fixed: dict[int, Array], dt: float, depth: int) -> None:
        """Halve a step at whose end the mid-lines of two cards cross and did not at its
        start (:func:`debspring.coupling.crossing`): a segment passed through the other
        card between its nodes, where no contact row could see it. At the smallest step
        the run goes on and the step counts as a deep contact."""
        for a, b in self._pairs(moving, q1, fixed):
            if a < b and coupling.crossing(q1[a], q1[b]) and not coupling.crossing(q0[a], q0[b]):
                if depth < MAX_HALVINGS:
                    raise ConvergenceError(f"cards {a} and {b} cross", time=self._cards[a].state.t,
                                           dt=dt, residual=float("inf"))
                self.stats["deep"] += 1
                return

    @staticmethod
    def _exchange(moving: list[_Card], work: dict[int, tuple[float, float, float]]) -> None:
        """Book the card-card contact forces (their ``work`` on each card, from
        :meth:`_contact_work`): what they do on each card is energy moved between cards
        (``exchange``), less an equal share of what they dissipate overall (``contact``:
        the plastic normal impacts; ``friction``)."""
        pool = list(work)
        budgets = {c.index: c.summary.budget for c in moving}
        for part, name in ((0, "contact"), (1, "friction"), (2, "contact")):
            lost = -sum(w[part] for w in work.values())
            for k in pool:
                b = budgets[k]
                b.exchange += work[k][part] + lost / len(pool)
                setattr(b, name, getattr(b, name) + lost / len(pool))

    def _contact_work(self, moving: list[_Card], trials: dict[int, _Trial],
                      dt: float) -> dict[int, tuple[float, float, float]]:
        """The work (J) of the card-card forces of a step on each card they acted on: of
        the normal forces, of friction, and of the plastic reset of its start velocity."""
        start = {c.index: c.state for c in moving}
        # every card that card-card forces acted on in the last solve (the contacts may
        # have changed since, so not by the final components)
        pool = [k for k, tr in trials.items() if np.any(tr.extra[0]) or np.any(tr.extra[1])
                or tr.card_reset != 0.0]
        work = {}
        for k in pool:
            tr = trials[k]
            _, _, v = self._eval_point(start[k], tr.state, tr.v_start, tr.midpoint)
            en, et = tr.extra
            work[k] = (dt * float(np.einsum("na,na->", en, v)),
                       dt * float(np.einsum("na,na->", et, v)), tr.card_reset)
        return work

    def _worst_card_gap(self, cards: list[_Card], latest: dict[int, State], moving) -> float:
        worst = np.inf
        for i in moving:
            q = latest[i].positions
            for o in cards:
                if o.index == i:
                    continue
                p = latest[o.index].positions
                if _boxes_meet(p, q, self.contact_thickness):
                    worst = min(worst, self._gap(q, p, self.contact_thickness))
        return worst

    def _penetration(self, cards: list[_Card]) -> None:
        floor = self.scene.flight.ground_height + 0.5 * self.thickness
        for c in cards:
            pen = floor - float(np.min(c.state.positions[:, 1]))
            self.stats["pen_ground"] = max(self.stats["pen_ground"], pen, 0.0)
        latest = {c.index: c.state for c in cards}
        gap = self._worst_card_gap(cards, latest, [c.index for c in cards if c.phase != HELD or c.awake])
        if np.isfinite(gap):
            self.stats["pen_card"] = max(self.stats["pen_card"], -gap, 0.0)

    def _deck_energy(self, cards: list[_Card]) -> list[float]:
        b = [c.summary.budget for c in cards]
        return [sum(getattr(x, k) for x in b) for k in SpringResult.ENERGY_COLUMNS]

    def _events(self, cards: list[_Card], t: float) -> None:
        sc = self.scene
        for c in cards:
            s = c.summary
            speed = np.linalg.norm(c.state.velocities, axis=1)
            if c.phase == RELEASE:
                behind = c.stack_key == "stack" and c.contacts.any_active({"stack"})
                if c.contacts.any_active({"thumb"}) or behind or self._touches(c.index, c.index + 1):
                    c.quiet_since = None
                elif c.quiet_since is None:
                    c.quiet_since = t
                    vc = self.beam.masses @ c.state.velocities / self.beam.masses.sum()
                    s.ejection_speed = float(np.linalg.norm(vc))
                    s.ejection_angle = float(np.degrees(np.arctan2(vc[1], vc[0])))
                    s.leave_time = t
                elif t - c.quiet_since >= sc.release.leave_time - 1e-12:
                    c.phase = FLIGHT
                    c.damping = sc.flight.damping
                    c.quiet_since = None
            if c.phase in (RELEASE, FLIGHT) and s.first_ground_time is None:
                self._landing(c, cards, t)
            if c.phase == FLIGHT:
                touching = c.contacts.any_active() or self._touches(c.index)
                if touching and float(speed.max()) < sc.flight.rest_speed:
                    if c.quiet_since is None:
                        c.quiet_since = t
                    elif t - c.quiet_since >= sc.flight.rest_time - 1e-12:
                        self._rest(c, t)
                else:
                    c.quiet_since = None
            elif c.phase == HELD and c.awake:
                # pressed against the card behind, the forces of the hand alone do not
                # balance: the out-of-balance force is the step's m dv/dt
                h = self.scene.hand
                slow = float(np.max(np.linalg.norm(c.state.velocities, axis=1))) <= h.equilibrium_speed
                if slow and c.unbalanced <= h.equilibrium_force:
                    c.awake = False
                    c.state = State(c.state.t, c.state.positions, np.zeros_like(c.state.velocities))
                    self._settle_energy(c, "damping")
        # the next card goes once the one in front has left, it is in equilibrium and the
        # release interval has passed
        for k in range(1, len(cards)):
            c, prev = cards[k], cards[k - 1]
            if c.phase == HELD and prev.phase in (FLIGHT, REST) and not c.awake and \
                    t >= prev.summary.release_time + sc.deck.release_interval - 1e-12:
                self._release(c, t)
                break

    def _landing(self, c: _Card, cards: list[_Card], t: float) -> None:
        """Record where card ``c`` first lands: on the floor, or, out of the hand, on a
        card that has landed (the pile)."""
        g = c.contacts.states.get("ground")
        if g is not None and g.active.any():
            c.landed = True
            c.summary.first_ground_time, c.summary.landed_on = t, "floor"
            c.summary.first_ground_x = float(np.mean(c.state.positions[g.active, 0]))
            return
        if c.phase != FLIGHT:
            return
        down = [o for o in cards if o.landed and o.index != c.index]
        for o in down:
            st = c.contacts.states.get(f"card{o.index}")
            nodes = np.flatnonzero(st.active) if st is not None else np.zeros(0, np.int64)
            mine = self.links.node[(self.links.a == c.index) & (self.links.b == o.index)]
            theirs = self.links.segment[(self.links.a == o.index) & (self.links.b == c.index)]
            nodes = np.concatenate([nodes, mine, theirs])
            if nodes.size:
                c.landed = True
                c.summary.first_ground_time, c.summary.landed_on = t, f"card {o.index}"
                c.summary.first_ground_x = float(np.mean(c.state.positions[nodes, 0]))
                return

    def _touches(self, i: int, j: int | None = None) -> bool:
        """Whether card i is in contact with card j (None: with any card)."""
        a, b = self.links.a, self.links.b
        if j is None:
            return bool(np.any((a == i) | (b == i)))
        return bool(np.any(((a == i) & (b == j)) | ((a == j) & (b == i))))

    def _rest(self, c: _Card, t: float) -> None:
        s = c.summary
        c.phase = REST
        c.awake = False
        q = c.state.positions
        s.rest_time = t
        s.rest_speed = float(np.max(np.linalg.norm(c.state.velocities, axis=1)))
        center = self.beam.masses @ q / self.beam.masses.sum()
        s.rest_center = (float(center[0]), float(center[1]))
        chord = q[-1] - q[0]
        s.rest_angle = float(np.degrees(np.arctan2(chord[1], chord[0])))
        c.state = State(c.state.t, q, np.zeros_like(q))
        self._settle_energy(c, "contact")

    def _settle_energy(self, c: _Card, mechanism: str) -> None:
        """A card put to rest loses its last (tiny) kinetic energy to ``mechanism``."""
        b = c.summary.budget
        before = b.kinetic
        self._energies(b, c.state)
        setattr(b, mechanism, getattr(b, mechanism) + before - b.kinetic)


def card_spring(scene: Scene | str | Path = "default", out: str | Path | None = None,
                progress: bool | None = None, render: bool | None = None,
                wall_limit: float | None = None) -> SpringResult:
    """Run a card spring scene.

    Parameters
    ----------
    scene : Scene, or a TOML path or built-in scene name ("default", "paper")
    out : directory for summary.json, the VTK series cards.pvd, CSVs, figure 1 and the
        animation (None: write nothing)
    progress : show a progress bar (None: the scene's output.progress)
    render : write the animation (None: the scene's output.render); needs ``out``
    wall_limit : wall-clock seconds after which the run stops and returns what it has
        (status "stopped"; None: no limit)

    Returns
    -------
    SpringResult

    Raises
    ------
    ValueError
        For an impossible scene, before anything runs.
    SpringError
        When the run fails mid-way; what was written stays, summary.json says where.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if out is None:
        return CardSpring(scene, progress, wall_limit=wall_limit).run()
    from . import io
    writer = io.FrameWriter(Path(out), scene)
    sim = CardSpring(scene, progress, writer.write, wall_limit=wall_limit)
    try:
        result = sim.run()
    except SpringError as exc:
        writer.close()
        if exc.partial is not None:
            exc.partial.message = str(exc)
            io.write_outputs(exc.partial, Path(out))
        raise
    writer.close()
    io.write_outputs(result, Path(out))
    if render if render is not None else scene.output.render:
        from .render import render_animation
        render_animation(result, Path(out))
    return result


def _bench(argv: list[str] | None = None) -> int:
    """``python -m debspring.spring --bench [--cards 52] [--wall-limit S]``: time a deck
    without output; with a wall-clock limit, say how far it got."""
    ap = argparse.ArgumentParser(prog="python -m debspring.spring")
    ap.add_argument("--bench", action="store_true", help="time the scene without writing files")
    ap.add_argument("--cards", type=int, default=52, help="number of cards (default 52)")
    ap.add_argument("--wall-limit", type=float, default=None,
                    help="stop after this many wall-clock seconds and report how far it got")
    ap.add_argument("scene", nargs="?", default="default")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).replace(deck={"n_cards": args.cards}, output={"render": False})
    res = card_spring(scene, progress=True, wall_limit=args.wall_limit)
    rest = sum(c.rest_time is not None for c in res.cards)
    simulated = float(res.times[-1] - res.times[0]) if len(res.times) else 0.0
    print(json.dumps({"cards": args.cards, "status": res.status, "message": res.message,
                      "wall_time_s": res.wall_time, "simulated_s": simulated, "steps": res.steps,
                      "at_rest": rest, "energy_closure": res.energy_closure,
                      "max_ground_penetration_m": res.max_ground_penetration,
                      "max_card_penetration_m": res.max_card_penetration}, indent=2))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_bench())
