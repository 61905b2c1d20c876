"""The world a card spring happens in: the card and its beam, the hand frame, the floor, the
thumb, the frozen rest of the deck, the forces of the air, and the checks that refuse an
impossible scene before anything runs (SI units).

The hand frame (paper sec. 2.2): ``axis`` runs along the card from the thumb (bottom node)
to the fingers (top node), tilted by ``hand.tilt`` from vertical; ``front`` points out of
the hand, where the card bows. Card k of the deck sits ``k * spacing`` behind the front
card, a copy of its bent shape.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .. import kernels
from ..beam import DiscreteBeam
from ..constraints import Constraints
from ..contact import HalfPlane, PolynomialCurve, closest_on_polyline
from ..forces import Gravity, NodeForce, ViscousDamping
from ..hand import PDHand, elastica_load
from ..scene import Scene
from ..statics import buckle
from . import bookkeeping_kernel

Array = NDArray[np.float64]

#: Depth of the thumb's contact surface, m: a node further below it has passed the thumb.
THUMB_DEPTH = 5e-3
#: Smallest automatic deck spacing, m (the spacing of a poker deck held loosely), and the
#: margin on the smallest spacing at which the next card clears the bent card.
SPACING_FLOOR = 5e-4
SPACING_MARGIN = 1.15


class QuadraticDrag:
    """Node-local air drag F_i = -c_i |v_i| v_i with c_i = 1/2 rho C_d A_i (kg/m), A_i the
    node's share of the card face (m^2); Jacobian -c_i (|v| I + v v^T / |v|) (N s/m)
    (Hoerner 1965, flat plate drag)."""

    def __init__(self, coefficients: Array) -> None:
        self.coefficients = coefficients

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


def gap(a: Array, b: Array, thickness: float) -> float:
    """Smallest distance (m) of the nodes of chain ``a`` from chain ``b``, less ``thickness``."""
    return float(np.min(closest_on_polyline(a, b)[0])) - thickness


def boxes_meet(p: Array, q: Array, margin: float) -> bool:
    """Whether the bounding boxes of two node chains (N, 2) come within ``margin`` (m)."""
    return bool(np.all(p.min(axis=0) <= q.max(axis=0) + margin)
                and np.all(q.min(axis=0) <= p.max(axis=0) + margin))


def boxes(chains: list[Array]) -> tuple[Array, Array]:
    """Lower and upper corners (C, 2) of the bounding boxes of node chains, m."""
    if chains and all(q.shape == chains[0].shape for q in chains):
        # the cards of a deck: one reduction over all of them (the deck's 52 every step)
        stacked = np.stack(chains)
        return stacked.min(axis=1), stacked.max(axis=1)
    return (np.array([q.min(axis=0) for q in chains]).reshape(-1, 2),
            np.array([q.max(axis=0) for q in chains]).reshape(-1, 2))


def near(lo: Array, hi: Array, p: Array, margin: float | Array) -> NDArray[np.bool_]:
    """Which boxes (lo, hi) come within ``margin`` (m, scalar or per box) of chain ``p``'s."""
    hit = bookkeeping_kernel.near(lo, hi, p, margin)
    if hit is not None:         # a call a few us, where this NumPy form costs ~25 (per
        return hit              # moving card and cluster step, the deck's boxes)
    m = np.reshape(margin, (-1, 1))
    return np.all((lo <= p.max(axis=0) + m) & (p.min(axis=0) <= hi + m), axis=1)


class World:
    """The scene's fixed geometry and forces.

    Parameters
    ----------
    scene : Scene
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.card = scene.card.card()
        self.thickness = scene.card.contact_thickness
        self.contact_thickness = scene.deck.contact_thickness or self.thickness
        self.stack_offset = scene.deck.stack_offset or self.contact_thickness
        self.beam = DiscreteBeam.uniform(self.card, scene.model.n_nodes,
                                         curvature_measure=scene.model.curvature_measure)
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
        self.place_thumb(np.zeros(2))
        # feed-forward: the elastica load plus half the card's weight along the axis (the
        # fingers carry the other half), so the P term only corrects the discretisation
        weight = self.card.mass * scene.flight.gravity * float(self.axis[1])
        self.feed_forward = scene.hand.feed_forward or (
            elastica_load(self.card.EI, self.card.length, self.target) + 0.5 * weight)
        self._bent: Array | None = None
        self.spacing = scene.deck.spacing or self.automatic_spacing()

    # -- the hand ---------------------------------------------------------------------------
    def place_thumb(self, bottom: Array) -> None:
        """The thumb's surface through ``bottom`` (m), normal to the card axis."""
        h = self.scene.hand
        self.thumb = HalfPlane("thumb", tuple(bottom), self.axis, 0.0, h.thumb_friction,
                               self.front, h.thumb_tip, THUMB_DEPTH)

    def shift(self, k: int) -> Array:
        """Offset of card k's hand position from the front card's, m."""
        return -k * self.spacing * self.front

    def hand(self, kp: float, kd: float, k: int = 0, ramp: float | None = None) -> PDHand:
        """The PD hand of card k with gains kp (N/m), kd (N s/m)."""
        h = self.scene.hand
        return PDHand(0, tuple(self.fingers + self.shift(k)), tuple(self.axis), self.target,
                      self.feed_forward, kp, kd, h.ramp_time if ramp is None else ramp)

    def hand_constraints(self) -> Constraints:
        """Fingers pin the top node; the thumb holds the bottom node on a roller."""
        n = self.beam.n_nodes
        return Constraints(n).fix(n - 1).slide(0, self.front)

    def forces(self, hand: PDHand | None, damping: float, extra=()) -> list:
        """Gravity, drag, mass-proportional damping (1/s) and the hand, if any."""
        # no damping term at zero rate: it would add zeros at every Newton residual
        out = [self.gravity, self.drag] + ([ViscousDamping(damping)] if damping > 0.0 else [])
        if hand is not None:
            out.append(hand)
        return out + list(extra)

    def straight(self) -> Array:
        """The straight card in the hand at the start of phase I, (N, 2) m."""
        return self.fingers + (self.beam.arclength - self.card.length)[:, None] * self.axis

    def bent_guess(self) -> Array:
        """The static equilibrium at the target (statics.buckle) placed in the hand: used to
        check a scene before anything runs."""
        if self._bent is None:
            eq = buckle(self.card, self.scene.model.n_nodes, self.scene.hand.end_to_end_ratio,
                        curvature_measure=self.scene.model.curvature_measure)
            local = eq.positions     # node 0 at the origin, chord along +x, bow toward +y
            self._bent = local[:, 0:1] * self.axis + local[:, 1:2] * self.front
        return self._bent

    # -- the deck behind a card ---------------------------------------------------------------
    def frozen_needed(self) -> bool:
        d = self.scene.deck
        return d.stack == "frozen" or d.last_stack != "none"

    @property
    def reserve(self) -> bool:
        """Whether the deck has a reserve behind its last card (the rest of the deck's front
        card, held for good: ``deck.last_stack = "card"``; a deck of frozen stacks has none)."""
        d = self.scene.deck
        return d.last_stack == "card" and d.stack == "card"

    @property
    def deck_size(self) -> int:
        """The cards simulated: ``deck.n_cards``, and the reserve."""
        return self.scene.deck.n_cards + int(self.reserve)

    def frozen_stack(self, shape: Array, k: int, spacing: float | None = None) -> PolynomialCurve:
        """The frozen stack behind card k: the card's shape shifted back by one spacing,
        fitted by a polynomial in the hand frame (the paper's stack, with exact closest
        points)."""
        d = self.scene.deck
        s = self.spacing if spacing is None else spacing
        back = -(k + 1) * s * self.front
        return PolynomialCurve.fit("stack", shape + back, back, self.axis, self.front,
                                   d.stack_degree, self.stack_offset, d.card_friction)

    def clearances(self, spacing: float) -> tuple[float, float]:
        """Gaps (m) of the bent card from the next card and from a frozen stack behind it
        at a deck ``spacing`` (m); +inf where the scene has no such neighbour."""
        bent = self.bent_guess()
        d = self.scene.deck
        card = np.inf
        if self.deck_size > 1 and d.stack == "card":
            card = gap(bent, bent - spacing * self.front, self.contact_thickness)
        stack = np.inf
        if self.frozen_needed():
            s = self.frozen_stack(bent, 0, spacing)
            stack = float(np.min(s.query(bent).gap))
        return card, stack

    def automatic_spacing(self) -> float:
        """The deck spacing that follows from the bend and the thickness (``deck.spacing =
        0``): SPACING_MARGIN times the smallest spacing at which neither the next card nor
        the frozen stack meets the bent card, and at least SPACING_FLOOR, m."""
        lo, hi = 0.0, 4.0 * self.contact_thickness + SPACING_FLOOR
        while min(self.clearances(hi)) < 0.0 and hi < self.card.length:
            lo, hi = hi, 2.0 * hi
        for _ in range(40):                       # bisection on the clearance's sign
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if min(self.clearances(mid)) < 0.0 else (lo, mid)
        return max(SPACING_FLOOR, SPACING_MARGIN * hi)

    # -- checks ----------------------------------------------------------------------------
    def check(self) -> None:
        """Reject impossible scenes before anything runs (ValueError naming the parameter)."""
        sc = self.scene
        bent = self.bent_guess()
        floor = sc.flight.ground_height + 0.5 * self.thickness
        for k in (0, self.deck_size - 1):
            for shape, what in ((self.straight(), "the straight card at the start of phase I"),
                                (bent, "the bent card at the end of phase I")):
                low = float(np.min((shape + self.shift(k))[:, 1]))
                if low <= floor:
                    raise ValueError(
                        f"flight.ground_height = {sc.flight.ground_height:g} m: {what} (card {k}) "
                        f"reaches down to y = {low:.4g} m, into the ground; the ground must lie below "
                        f"{low - 0.5 * self.thickness:.4g} m")
        card, stack = self.clearances(self.spacing)
        if card < 0:
            raise ValueError(
                f"deck.spacing = {sc.deck.spacing:g} m: the stack (the next card) intersects the "
                f"card at the start (gap {card:.3g} m with contact thickness "
                f"{self.contact_thickness:g} m); use a spacing of at least "
                f"{sc.deck.spacing - card / 0.5:.3g} m, or 0 to have it follow from the bend")
        if stack < 0:
            raise ValueError(
                f"deck.spacing = {sc.deck.spacing:g} m: the frozen stack intersects the card at the "
                f"start (gap {stack:.3g} m); increase deck.spacing (0: it follows from the bend) "
                f"or deck.stack_degree, or lower deck.stack_offset")


def pulse(force: Array, duration: float):
    """A sin^2 pulse of peak ``force`` (N) lasting ``duration`` (s): smooth, so it does not
    ring the axial modes."""
    def value(t: float) -> Array:
        if duration <= 0.0 or not 0.0 <= t < duration:
            return np.zeros(2)
        return force * math.sin(math.pi * t / duration) ** 2
    return value
