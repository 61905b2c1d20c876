"""What a card spring run produces: the per-card energy budget, the per-card summary, the
phase I record and the run's result (SI units throughout)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..scene import Scene

Array = NDArray[np.float64]


class SpringError(RuntimeError):
    """The run failed mid-way: ``time`` (s) and ``phase`` say where; what was computed up to
    there is in ``partial`` (a :class:`SpringResult`)."""

    def __init__(self, message: str, time: float, phase: str, partial: "SpringResult | None" = None):
        super().__init__(f"{message} (at t = {time:.6g} s, {phase})")
        self.time = time
        self.phase = phase
        self.partial = partial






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
    end_load: float | None = None          # N, the thumb's push along the axis at the end
    mid_deflection: float | None = None    # m, the largest distance of a node from the chord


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
    rest_speed: float | None = None           # m/s, RMS node speed when it fell asleep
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
    status : "ok", "failed", "stopped" (at the wall-clock limit) or "interrupted" (Ctrl-C,
        SIGTERM); message: why it failed or where it stopped; wall_time: s; phase: the
        phase the run was in when it ended.
    unresolved_steps : steps that ended at the cap of active-set passes.
    deep_contact_steps : steps whose card contact ended deeper than CONTACT_TOLERANCE even
        at the smallest step (kept; their depth is in max_card_penetration).
    forced_steps : steps kept at the smallest step although implicit Euler or the card
        contacts made energy in them beyond the checks' slack (the energy is in the books).
    card_steps, slept_card_steps : card-steps of the world steps after the first release,
        all and those of sleeping cards (which cost nothing); the reserve's among them.
    extras : further sections of the summary (error estimates, the chosen resolution).
    reserve : the :class:`CardSummary` of the reserve behind the last card (the rest of
        the deck's front card, held for good; ``deck.last_stack = "card"``), or None: not in
        ``cards`` nor the frames, but its books are in ``input_work`` and ``energy_closure``.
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
    forced_steps: int = 0
    card_steps: int = 0
    slept_card_steps: int = 0
    phase: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    reserve: CardSummary | None = None

    ENERGY_COLUMNS = ("kinetic", "elastic", "gravitational", "initial", "hand", "damping",
                      "drag", "friction", "contact", "numerical", "exchange")

    @property
    def input_work(self) -> float:
        """Total work of the hand on the deck (the reserve's included), J."""
        return float(sum(c.budget.hand for c in self.simulated))

    @property
    def energy_closure(self) -> float:
        """|sum of budget residuals| / input work (-), the reserve's included."""
        res = sum(c.budget.residual for c in self.simulated)
        return abs(res) / max(self.input_work, 1e-300)

    @property
    def simulated(self) -> list[CardSummary]:
        """Every card the run simulated, the cards and the reserve: the books the energy
        closure sums."""
        return self.cards if self.reserve is None else [*self.cards, self.reserve]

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
            "forced_steps": self.forced_steps,
            "card_steps": self.card_steps, "slept_card_steps": self.slept_card_steps,
            "phase": self.phase,
            "input_work_J": self.input_work, "energy_closure": self.energy_closure,
            "phase_one": {
                "target_end_to_end_m": self.phase_one.target,
                "feed_forward_N": self.phase_one.feed_forward,
                "settle_time_s": self.phase_one.settle_time,
                "end_to_end_error": self.phase_one.error,
                "uncontrolled_settle_time_s": self.phase_one.uncontrolled_settle_time,
                "end_load_N": self.phase_one.end_load,
                "mid_deflection_m": self.phase_one.mid_deflection,
            },
            "cards": [c.as_dict() for c in self.cards],
            **({} if self.reserve is None else {"reserve": self.reserve.as_dict()}),
            **self.extras,
            "parameters": self.scene.to_dict(),
        }
