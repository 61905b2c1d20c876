"""The plate card in the hand, in 3-D: its placement, the thumb's PD push on the bottom
edge, the twist the thumb's edge turns the card by, the pulse that picks the bow, and the
air's drag.

Frame: x toward the front of the deck, y up (the beam scene's plane, :mod:`debspring.scene`),
z across the card's width. The card axis ``a`` runs from the thumb (the plate's edge
x = 0 of :mod:`debspring.plate.mesh`, the bottom row of nodes) to the fingers (its edge
x = L, the top row), tilted by ``hand.tilt`` from vertical toward the front; the card's
width lies along z, centred on z = 0.

The thumb pushes every bottom node i along ``a`` with its share w_i of the PD law of the
beam's hand (:mod:`debspring.hand`; paper sec. 2.2a; Franklin, Powell & Emami-Naeini 2015,
sec. 4.3) on that node's own distance d_i = (fingers - q_i) . a from the fingers' plane:

    F_i = s(t) w_i [F_ff + F_I + K_p (d_i - d*) + K_d d_i'] a,

w_i the node's tributary share of the width (a trapezoid rule, sum 1), so the edge's
total is the PD law on the weighted mean distance and each force is node-local (3x3
Jacobian blocks -s w_i K_p a a^T, -s w_i K_d a a^T): it is integrated implicitly. The
integral action F_I = K_p / T_I int (d - d*) dt of the mean distance is updated after
each step (explicit, constant within a step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..forces import NodeForce
from ..hand import elastica_load
from ..scene import Scene
from .mesh import PlateMesh

Array = NDArray[np.float64]

#: Time over which the thumb's edge turns by ``hand.twist``, s: slow beside the card's
#: twisting period (15 ms) so the twist does not ring it.
TWIST_TIME = 0.1
#: Integral time of the plate hand's PI-D push, s: the twisted card needs more load than
#: the elastica's feed-forward, which the proportional gain alone would leave short.
INTEGRAL_TIME = 0.05


def smoothstep(t: float, duration: float) -> tuple[float, float]:
    """The ramp 3 s^2 - 2 s^3, s = t / duration clipped to [0, 1], and its time
    derivative (1/s); (1, 0) for duration 0 (a step)."""
    if duration <= 0.0:
        return 1.0, 0.0
    s = min(max(t / duration, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / duration


def edge_weights(mesh: PlateMesh) -> Array:
    """Tributary shares (ny,) of the nodes of an edge x = const across the width: the
    trapezoid rule's dy (1/2 at the corners) over W, summing to 1 (-)."""
    w = np.ones(mesh.ny)
    w[[0, -1]] = 0.5
    return w / w.sum()


class PlateFrame:
    """Where the plate card is in the hand.

    Parameters
    ----------
    scene : Scene
        Its ``hand`` (tilt, end_to_end_ratio, twist) and ``card`` sections.
    mesh : PlateMesh
    """

    def __init__(self, scene: Scene, mesh: PlateMesh) -> None:
        tilt = math.radians(scene.hand.tilt)
        self.axis = np.array([math.sin(tilt), math.cos(tilt), 0.0])      # bottom -> top
        self.front = np.array([math.cos(tilt), -math.sin(tilt), 0.0])    # the bow's side
        self.across = np.array([0.0, 0.0, 1.0])
        self.length, self.width = mesh.length, mesh.width
        self.target = scene.hand.end_to_end_ratio * mesh.length
        self.fingers = self.target * self.axis           # centre of the top edge, m
        self.twist = math.radians(scene.hand.twist)
        self.mesh = mesh
        self.bottom = mesh.nodes_where("x0")
        self.top = mesh.nodes_where("x1")

    def straight(self) -> Array:
        """The flat card in the hand at the start of phase I, (N, 3) m: its top edge on
        the fingers, its bottom edge the card length below along the axis."""
        s, w = self.mesh.rest[:, 0], self.mesh.rest[:, 1]
        return (self.fingers + (s - self.length)[:, None] * self.axis
                + (w - 0.5 * self.width)[:, None] * self.across)

    def twist_rate(self, t: float, start: float | None) -> float:
        """Angular speed (rad/s) of the thumb's edge about the axis at time ``t`` (s): it
        turns by ``hand.twist`` with a smoothstep over TWIST_TIME from ``start`` (s), the
        moment the push has taken the card half-way to the target (None: not yet). The
        card buckles untwisted and is twisted as it bends: twisted first, the membrane
        tension of the helicoid's edges, about E h (r theta / L)^2 / 2, keeps it from
        buckling; turned over the snap of the buckle, the twist rings its twisting mode."""
        if start is None:
            return 0.0
        return self.twist * smoothstep(t - start, TWIST_TIME)[1]

    def twist_velocity(self, positions: Array, rate: float) -> Array:
        """Velocities (K, 3), m/s, of the bottom nodes turning at ``rate`` (rad/s) about
        the card axis through the fingers: omega a x (q - fingers)."""
        rel = positions[self.bottom] - self.fingers
        return rate * np.cross(self.axis, rel)


@dataclass(frozen=True)
class PlateHand:
    """The thumb's push on the bottom edge (module docstring).

    Parameters
    ----------
    nodes : (K,) int array
        The bottom edge's nodes.
    weights : (K,) array
        Their shares of the push (-), summing to 1.
    fingers, axis : (3,) arrays
        A point of the fingers' plane (m) and the unit card axis (-).
    target : float
        d*, m.
    feed_forward, kp, kd, ramp_time : float
        N, N/m, N s/m, s, as :class:`debspring.hand.PDHand`.
    bias : float
        The integral action K_p / T_I int (d - d*) dt, N, held constant over a step
        (T_I = INTEGRAL_TIME; a PI-D law, Franklin, Powell & Emami-Naeini 2015, sec. 4.3).
    """

    nodes: NDArray[np.int64]
    weights: Array
    fingers: Array
    axis: Array
    target: float
    feed_forward: float
    kp: float
    kd: float
    ramp_time: float
    bias: float = 0.0

    def distances(self, positions: Array) -> Array:
        """d_i = (fingers - q_i) . a of the bottom nodes, m."""
        return (self.fingers - positions[self.nodes]) @ self.axis

    def distance(self, positions: Array) -> float:
        """The weighted mean end-to-end distance sum w_i d_i, m."""
        return float(self.weights @ self.distances(positions))

    def push(self, positions: Array, velocities: Array) -> float:
        """The edge's total push along the axis before the ramp, N."""
        rate = -(velocities[self.nodes] @ self.axis)
        d = self.distances(positions)
        return float(self.weights @ (self.feed_forward + self.bias
                                     + self.kp * (d - self.target) + self.kd * rate))

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        """Forces (N, 3), N, with their 3x3 blocks (N/m, N s/m) on the bottom nodes."""
        n = len(positions)
        s = smoothstep(t, self.ramp_time)[0]
        a = self.axis
        d = self.distances(positions)
        rate = -(velocities[self.nodes] @ a)
        per = s * self.weights * (self.feed_forward + self.bias + self.kp * (d - self.target)
                                  + self.kd * rate)
        force = np.zeros((n, 3))
        force[self.nodes] = per[:, None] * a
        aa = np.outer(a, a)
        dq = np.zeros((n, 3, 3))
        dv = np.zeros((n, 3, 3))
        dq[self.nodes] = -(s * self.kp * self.weights)[:, None, None] * aa
        dv[self.nodes] = -(s * self.kd * self.weights)[:, None, None] * aa
        return NodeForce(force, dq, dv)


def plate_feed_forward(scene: Scene, rigidity: float, mass: float, axis: Array,
                       target: float) -> float:
    """The feed-forward push, N: ``hand.feed_forward``, or the pinned-pinned elastica's
    load at chord d* with the plate's cylindrical stiffness D b = EI / (1 - nu^2)
    (Timoshenko & Gere 1961, sec. 2.7; ``rigidity`` D b in N m^2) plus half the card's
    weight along the axis (the fingers carry the other half), as the beam's world does."""
    if scene.hand.feed_forward:
        return scene.hand.feed_forward
    weight = mass * scene.flight.gravity * float(axis[1])
    return elastica_load(rigidity, scene.card.length, target) + 0.5 * weight


@dataclass(frozen=True)
class RowPulse:
    """A sin^2 pulse of peak ``force`` (3,) N in total, shared over one row of nodes across
    the width by ``weights``, lasting ``duration`` s: picks the bow, as the beam's."""

    nodes: NDArray[np.int64]
    weights: Array
    force: Array
    duration: float

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        f = np.zeros_like(positions)
        if self.duration > 0.0 and 0.0 <= t < self.duration:
            f[self.nodes] = self.weights[:, None] * self.force \
                * math.sin(math.pi * t / self.duration) ** 2
        return NodeForce(f)


class Drag3D:
    """Node-local quadratic air drag F_i = -c_i |v_i| v_i in 3-D, c_i = 1/2 rho C_d A_i
    (kg/m) with A_i the node's share of the card face, m^2; Jacobian
    -c_i (|v| I + v v^T / |v|), N s/m (Hoerner 1965, flat-plate drag; the beam's
    :class:`debspring.spring.world.QuadraticDrag` in the plane)."""

    def __init__(self, coefficients: Array) -> None:
        self.coefficients = np.asarray(coefficients, float)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        speed = np.linalg.norm(velocities, axis=1)
        c = self.coefficients
        force = -(c * speed)[:, None] * velocities
        safe = np.where(speed > 0, speed, 1.0)
        outer = velocities[:, :, None] * velocities[:, None, :] / safe[:, None, None]
        dv = -c[:, None, None] * (speed[:, None, None] * np.eye(3) + outer)
        return NodeForce(force, None, dv)
