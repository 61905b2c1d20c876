"""Card spring scenes: every parameter, in SI units, with its default, in one place.

A scene is a TOML file whose tables mirror the dataclasses below ([card], [model], [hand],
[deck], [release], [flight], [output]); a missing key takes the default documented here,
an unknown key or a bad value is a :class:`SceneError` naming the key, the file and the
line. ``debspring/scenes/default.toml`` (a poker deck) and ``paper.toml`` (the paper
code's round rod, DESIGN.md sec. 3) ship with the package; :func:`load_scene` accepts a
path or one of those names. The TOML reading is in :mod:`debspring.scene_file`.

Frame: x horizontal toward the front of the deck (where the cards spring to), y up. The
card axis is vertical, tilted by ``hand.tilt`` toward the front; the front card's bottom
node rests on the thumb at the origin when phase I ends; node 0 is the bottom (thumb)
end, node N-1 the top (fingers) end.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

from . import checks
from .card import STIFFNESS_MODELS, Card
from .energies import CURVATURE_MEASURES, DEFAULT_CURVATURE

#: Integrators a scene may use: the energy budget needs their exact work expressions.
SCENE_INTEGRATORS = ("energy-midpoint", "implicit-euler", "invariant-euler")
#: Contact solvers of the scene (debspring.spring.run.CONTACT_SOLVERS).
CONTACT_SOLVERS = ("mass-modification", "semismooth")
#: Suits and ranks of card faces, e.g. "AS" ace of spades, "10H" ten of hearts.
RANKS = ("A", "2", "3", "4", "5", "6", "7", "8", "9", "10", "J", "Q", "K")
SUITS = ("S", "H", "D", "C")
#: Card models of ``model.kind``; the plate mesh's smallest node counts (as
#: debspring.plate.mesh.MIN_NODES: two cells each way) and the largest ``hand.twist``, deg.
MODEL_KINDS = ("beam", "plate")
PLATE_MIN_NODES = 3
MAX_TWIST = 45.0


class SceneError(ValueError):
    """A scene file or value is wrong; the message names the key, the file and the line."""


@dataclass(frozen=True)
class CardConfig:
    """[card] The card's geometry and material.

    length (m, 88.9e-3), width (m, 63.5e-3), thickness (m, 0.30e-3): a poker card.
    youngs_modulus (Pa, 4e9), poisson_ratio (-, 0.3), density (kg/m^3, 1063).
    stiffness_model ("beam"): EI = E b h^3/12; "plate-strip": EI/(1 - nu^2).
    section ("rectangle"): "round" is the paper code's rod of ``radius`` (m), mapped to
    the rectangle with the same area and second moment (h = sqrt(3) r, b = pi r / sqrt(3)).
    """

    length: float = 88.9e-3
    width: float = 63.5e-3
    thickness: float = 0.30e-3
    youngs_modulus: float = 4.0e9
    poisson_ratio: float = 0.3
    density: float = 1063.0
    stiffness_model: str = "beam"
    section: str = "rectangle"
    radius: float = 0.0

    def validate(self) -> None:
        checks.choice("card.section", self.section, ("rectangle", "round"))
        checks.choice("card.stiffness_model", self.stiffness_model, STIFFNESS_MODELS)
        if self.section == "round":
            checks.positive("card.radius", self.radius)
        else:
            checks.positive("card.width", self.width)
            checks.positive("card.thickness", self.thickness)
        for name in ("length", "youngs_modulus", "density"):
            checks.positive(f"card.{name}", getattr(self, name))
        checks.in_open_interval("card.poisson_ratio", self.poisson_ratio, -1.0, 0.5)

    def card(self) -> Card:
        """The :class:`~debspring.card.Card` (a round rod as its equivalent rectangle)."""
        width, thickness = self.width, self.thickness
        if self.section == "round":
            thickness = math.sqrt(3.0) * self.radius
            width = math.pi * self.radius / math.sqrt(3.0)
        return Card(self.length, width, thickness, self.youngs_modulus, self.poisson_ratio,
                    self.density, self.stiffness_model)

    @property
    def contact_thickness(self) -> float:
        """Thickness a card occupies in contact, m (a rod's diameter)."""
        return 2.0 * self.radius if self.section == "round" else self.thickness


@dataclass(frozen=True)
class ModelConfig:
    """[model] Discretisation and material damping. n_nodes (25); integrator
    ("energy-midpoint": the energy budget closes exactly; "implicit-euler", the paper's,
    dissipates numerically); curvature_measure ("angle"); axial_damping (s, 3e-5):
    Kelvin-Voigt dashpots on the edges, Rayleigh beta_R (damping ratio beta_R omega / 2:
    about 1 for the first axial mode of a poker card, 0 for rigid motion and bending);
    landing_integrator ("invariant-euler"): the scheme of a card that touches the floor or
    another card (and of a held card). The midpoint rule is not L-stable, and the stiff
    friction and plastic node impacts of a card sliding on the floor leave it with
    velocities that alternate in sign from step to step. "implicit-euler" (the paper's)
    damps them, but its straight-line update makes energy where a compressed card turns
    far in a step, and such steps are halved (2/3 of the 52-card deck's halvings);
    "invariant-euler" takes the stretching force in the edge invariant |e|^2 so that no
    step makes energy that way (:mod:`debspring.invariant_euler`). Either's own
    dissipation is booked as "numerical".
    contact ("semismooth"): the contact solver. Both take the obstacles (floor, thumb,
    stack) by mass modification; "semismooth" resolves card-card contact and Coulomb
    friction inside each joint Newton solve, over the candidate contacts of a step
    (:mod:`debspring.spring.semismooth_contact`); "mass-modification", the paper's, holds
    the contacts of each active-set pass as fixed rows of the joint solve and iterates
    the passes (:mod:`debspring.spring.contact_solver`). On the 52-card deck the
    semismooth solver takes 0.89 of the time (docs/deck).
    kind ("beam"): the card model, the planar beam or "plate", the 3-D plate of
    :mod:`debspring.plate` (one card; :func:`debspring.plate.spring.plate_spring`) on a
    mesh of nx (13) nodes along the length by ny (9) across the width, each >= 3."""

    n_nodes: int = 25
    integrator: str = "energy-midpoint"
    curvature_measure: str = DEFAULT_CURVATURE
    axial_damping: float = 3e-5
    bending_damping: float = 3e-5
    landing_integrator: str = "invariant-euler"
    contact: str = "semismooth"
    kind: str = "beam"
    nx: int = 13
    ny: int = 9

    def validate(self) -> None:
        checks.integer_at_least("model.n_nodes", self.n_nodes, 5)
        checks.choice("model.kind", self.kind, MODEL_KINDS)
        checks.integer_at_least("model.nx", self.nx, PLATE_MIN_NODES)
        checks.integer_at_least("model.ny", self.ny, PLATE_MIN_NODES)
        checks.choice("model.integrator", self.integrator, SCENE_INTEGRATORS)
        checks.choice("model.curvature_measure", self.curvature_measure, CURVATURE_MEASURES)
        checks.nonnegative("model.axial_damping", self.axial_damping)
        checks.nonnegative("model.bending_damping", self.bending_damping)
        checks.choice("model.landing_integrator", self.landing_integrator, SCENE_INTEGRATORS)
        checks.choice("model.contact", self.contact, CONTACT_SOLVERS)


@dataclass(frozen=True)
class HandConfig:
    """[hand] Phase I: bending by the fingers (top, pinned) and the thumb (bottom roller).

    end_to_end_ratio (-, 0.85): target end-to-end distance d* over the card length.
    feed_forward (N, 0.0 = the elastica load at d*, Timoshenko & Gere 1961 sec. 2.7).
    kp (N/m, 5.0), kd (N s/m, 0.2): PD gains; 0 and 0 give the paper's constant push.
    ramp_time (s, 0.03): smoothstep rise of the push.
    tilt (deg, 0.0): card axis from vertical, toward the front.
    damping (1/s, 5.0): mass-proportional damping of cards held in the hand.
    perturbation_force (N, 1e-3) toward the front on the node at perturbation_position
    (fraction of the length from the bottom, 0.5) during perturbation_time (s, 0.01,
    a sin^2 pulse): picks the bow.
    dt (s, 1e-3); max_time (s, 2.0): phase I fails unless it ends in the bent equilibrium
    by then, its end-to-end distance within target_tolerance (-, 0.01) of the target.
    equilibrium_speed (m/s, 1e-3) and equilibrium_force (N, 2e-3): phase I ends when every
    node is slower and every free force component smaller (the out-of-balance force).
    thumb_tip (m, 0.01): the thumb surface ends this far in front of the front card.
    thumb_friction (-, 0.0): the paper's phase II slides without friction.
    twist (deg, 0.0): the thumb's edge turns about the card axis by this much as it pushes
    (with the push's ramp), so the card leaves bent and twisted; needs model.kind "plate".
    """

    end_to_end_ratio: float = 0.85
    feed_forward: float = 0.0
    kp: float = 5.0
    kd: float = 0.2
    ramp_time: float = 0.03
    tilt: float = 0.0
    damping: float = 5.0
    perturbation_force: float = 1e-3
    perturbation_position: float = 0.5
    perturbation_time: float = 0.01
    dt: float = 1e-3
    max_time: float = 2.0
    target_tolerance: float = 0.01
    equilibrium_speed: float = 1e-3
    equilibrium_force: float = 2e-3
    thumb_tip: float = 0.01
    thumb_friction: float = 0.0
    twist: float = 0.0

    def validate(self) -> None:
        checks.in_open_interval("hand.twist", self.twist, -MAX_TWIST, MAX_TWIST)
        checks.in_open_interval("hand.end_to_end_ratio", self.end_to_end_ratio, 0.0, 1.0)
        checks.nonnegative("hand.feed_forward", self.feed_forward)
        for name in ("kp", "kd", "ramp_time", "damping", "thumb_friction", "perturbation_time"):
            checks.nonnegative(f"hand.{name}", getattr(self, name))
        checks.in_open_interval("hand.tilt", self.tilt, -80.0, 80.0)
        checks.finite("hand.perturbation_force", self.perturbation_force)
        checks.in_open_interval("hand.perturbation_position", self.perturbation_position, 0.0, 1.0)
        for name in ("dt", "max_time", "target_tolerance", "equilibrium_speed", "equilibrium_force",
                     "thumb_tip"):
            checks.positive(f"hand.{name}", getattr(self, name))


@dataclass(frozen=True)
class DeckConfig:
    """[deck] The cards and how they are released.

    n_cards (4); faces (["AS", "2D", "3C", "4H"], repeated through a full deck when more
    cards are asked for): rank and suit of each card from the front.
    spacing (m, 0.0 = it follows from the bend and the thickness: 1.15 times the smallest
    spacing at which the next card and the frozen stack clear the bent card, at least
    5e-4): the cards in the hand are copies of the bent front card shifted back by this
    much (their normal gap must exceed the contact thickness).
    release_interval (s, 0.05): a card leaves at the earliest this long after the one in
    front of it, once that one has left the hand and it is itself in equilibrium.
    stack ("card"): what is behind a card, the next card of the deck simulated with
    card-card contact. The card behind the last one is the rest of the deck, held in the
    hand: last_stack ("card") makes it that deck's front card, held for good (simulated,
    pushed by the last card as every card is by the one in front of it, so that the last
    card springs as the others do) with the frozen curve behind it; "frozen" is that deck
    as the frozen curve alone, the last card's phase-I shape shifted by ``spacing`` and
    fitted by a polynomial of stack_degree (6) in the hand frame (the paper fits a
    quadratic, degree 2): rigid, it ejects the last card at another angle; "none" leaves
    nothing behind.
    stack "frozen" makes every card's stack such a frozen curve (the paper's model).
    contact_thickness (m, 0.0 = the card thickness): distance kept between the mid-lines
    of two cards in contact; stack_offset (m, 0.0 = contact_thickness) for frozen stacks.
    card_friction (-, 0.3): Coulomb coefficient between cards (and frozen stacks).
    """

    n_cards: int = 4
    faces: tuple[str, ...] = ("AS", "2D", "3C", "4H")
    spacing: float = 0.0
    release_interval: float = 0.05
    stack: str = "card"
    last_stack: str = "card"
    stack_degree: int = 6
    contact_thickness: float = 0.0
    stack_offset: float = 0.0
    card_friction: float = 0.3

    def validate(self) -> None:
        checks.integer_at_least("deck.n_cards", self.n_cards, 1)
        if not self.faces:
            raise ValueError("deck.faces must name at least one card face, got []")
        for face in self.faces:
            if not isinstance(face, str) or face[:-1] not in RANKS or face[-1:] not in SUITS:
                raise ValueError(f"deck.faces entries must be a rank {RANKS} followed by a suit "
                                 f"{SUITS}, e.g. 'AS', got {face!r}")
        checks.nonnegative("deck.spacing", self.spacing)
        checks.nonnegative("deck.release_interval", self.release_interval)
        checks.choice("deck.stack", self.stack, ("card", "frozen"))
        checks.choice("deck.last_stack", self.last_stack, ("card", "frozen", "none"))
        checks.integer_at_least("deck.stack_degree", self.stack_degree, 1)
        checks.nonnegative("deck.contact_thickness", self.contact_thickness)
        checks.nonnegative("deck.stack_offset", self.stack_offset)
        checks.nonnegative("deck.card_friction", self.card_friction)

    def face(self, i: int) -> str:
        """Face of card ``i`` from the front: the listed faces, then the rest of a deck."""
        if i < len(self.faces):
            return self.faces[i]
        rest = [r + s for s in SUITS for r in RANKS if r + s not in self.faces]
        return rest[(i - len(self.faces)) % len(rest)] if rest else self.faces[i % len(self.faces)]


@dataclass(frozen=True)
class ReleaseConfig:
    """[release] Phase II, from the hand letting go until the card leaves thumb and stack.

    dt (s, 1e-4); damping (1/s, 0.0); leave_time (s, 1e-3): the card has left once no
    node touched the thumb or its stack for this long.
    """

    dt: float = 1e-4
    damping: float = 0.0
    leave_time: float = 1e-3

    def validate(self) -> None:
        checks.positive("release.dt", self.dt)
        checks.nonnegative("release.damping", self.damping)
        checks.positive("release.leave_time", self.leave_time)


@dataclass(frozen=True)
class FlightConfig:
    """[flight] Phase III: flight, landing, sliding, rest.

    dt (s, 1e-3): the step in flight; a cluster's step that fails one of its checks is
    halved, up to 6 times (:mod:`debspring.spring.step`).
    gravity (m/s^2, 9.81); air_density (kg/m^3, 1.2); drag_coefficient (-, 1.0):
    node-local quadratic drag -1/2 rho C_d A_i |v| v with A_i the node's share of the
    card face (an orientation-averaged flat plate, C_d ~1.2 broadside, ~0 edgewise).
    damping (1/s, 0.0): mass-proportional damping of released cards.
    ground_height (m, -0.3): floor level (the thumb is at 0).
    ground_friction (-, 0.5): Coulomb coefficient of the paper's wooden floor.
    sleep_speed (m/s, 5e-3) for sleep_time (s, 0.01): a card touching the floor or a card
    whose kinetic energy stays below 1/2 M sleep_speed^2 (M its mass: its nodes' mass-weighted
    RMS speed below sleep_speed) that long falls asleep (rests): a still contact partner
    that costs nothing until a load its support cannot hold wakes it
    (:mod:`debspring.spring.sleeping`). They replace rest_speed and rest_time, a bound on
    the fastest node.
    max_time (s, 6.0): the run stops there even if cards still move.
    """

    dt: float = 1e-3
    gravity: float = 9.81
    air_density: float = 1.2
    drag_coefficient: float = 1.0
    damping: float = 0.0
    ground_height: float = -0.3
    ground_friction: float = 0.5
    sleep_speed: float = 5e-3
    sleep_time: float = 0.01
    max_time: float = 6.0

    def validate(self) -> None:
        for name in ("dt", "sleep_speed", "sleep_time", "max_time"):
            checks.positive(f"flight.{name}", getattr(self, name))
        for name in ("gravity", "air_density", "drag_coefficient", "damping", "ground_friction"):
            checks.nonnegative(f"flight.{name}", getattr(self, name))
        checks.finite("flight.ground_height", self.ground_height)


@dataclass(frozen=True)
class OutputConfig:
    """[output] frame_interval (s, 1/60): time between VTK frames;
    render (true): write the animation; video ("gif" or "mp4", which needs the 'video'
    extra); fps (30); slow_motion (-, 4.0): the animation plays the run this many times
    slower than real time (fps * slow_motion frames a simulated second, interpolated
    between the saved frames); window ([800, 500] pixels); progress (true): a progress bar."""

    frame_interval: float = 1.0 / 60.0
    render: bool = True
    video: str = "gif"
    fps: int = 30
    slow_motion: float = 4.0
    window: tuple[int, int] = (800, 500)
    progress: bool = True

    def validate(self) -> None:
        checks.positive("output.frame_interval", self.frame_interval)
        checks.choice("output.video", self.video, ("gif", "mp4"))
        checks.integer_at_least("output.fps", self.fps, 1)
        checks.positive("output.slow_motion", self.slow_motion)
        if len(self.window) != 2:
            raise ValueError(f"output.window must be [width, height] in pixels, got {self.window!r}")
        for w in self.window:
            checks.integer_at_least("output.window", w, 16)


_SECTIONS = {"card": CardConfig, "model": ModelConfig, "hand": HandConfig, "deck": DeckConfig,
             "release": ReleaseConfig, "flight": FlightConfig, "output": OutputConfig}


@dataclass(frozen=True)
class Scene:
    """A card spring scene. Build with :func:`load_scene` or ``Scene()`` (the default) and
    change with :meth:`replace`, e.g. ``scene.replace(deck={"n_cards": 52})``."""

    name: str = "default"
    card: CardConfig = field(default_factory=CardConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    deck: DeckConfig = field(default_factory=DeckConfig)
    release: ReleaseConfig = field(default_factory=ReleaseConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    source: str = "<defaults>"

    def __post_init__(self) -> None:
        for section in _SECTIONS:
            getattr(self, section).validate()
        if self.hand.twist != 0.0 and self.model.kind != "plate":
            raise ValueError(f"hand.twist = {self.hand.twist:g} deg needs model.kind = 'plate', "
                             f"got model.kind = {self.model.kind!r}: the planar beam cannot twist")

    def replace(self, **sections: dict[str, Any]) -> "Scene":
        """A copy with some values of some sections changed (unknown keys are errors)."""
        changes: dict[str, Any] = {}
        for section, values in sections.items():
            if section == "name":
                changes["name"] = values
                continue
            if section not in _SECTIONS:
                raise SceneError(f"unknown scene section {section!r}; allowed: {', '.join(_SECTIONS)}")
            cls = _SECTIONS[section]
            known = {f.name for f in fields(cls)}
            for key in values:
                _renamed(section, key, "")
                if key not in known:
                    raise SceneError(f"unknown key {section}.{key}; allowed: {', '.join(sorted(known))}")
            changes[section] = dataclasses.replace(getattr(self, section), **values)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Every parameter, by section (what the run used, for the summary)."""
        out: dict[str, Any] = {"name": self.name}
        for section in _SECTIONS:
            out[section] = {k: (list(v) if isinstance(v, tuple) else v)
                            for k, v in dataclasses.asdict(getattr(self, section)).items()}
        return out


#: Keys that changed, with what replaces them.
RENAMED = {
    "flight.rest_speed": "flight.sleep_speed (m/s, a bound on the card's kinetic energy, "
                         "1/2 M v^2, not on its fastest node)",
    "flight.rest_time": "flight.sleep_time (s)",
}


def _renamed(section: str, key: str, where: str) -> None:
    """A :class:`SceneError` for a renamed key, naming what replaces it: here, with the
    classes, because :meth:`Scene.replace` checks its keys as the TOML reader does."""
    name = f"{section}.{key}"
    if name in RENAMED:
        raise SceneError(f"{name} was renamed: use {RENAMED[name]}{where}")


# the TOML reading, where the callers of this module have always found it (last: it needs
# the classes above)
from .scene_file import (_KEY, _TABLE, _build, _coerce, _key_lines,  # noqa: E402,F401
                         _named_key, builtin_scenes, load_scene, parse_scene)
