"""Plane contacts of the plate's nodes in 3-D: the thumb and the floor, by mass
modification with an active set, plastic impacts and exact Coulomb stick and slip.

The rules are the beam's (:mod:`debspring.contact`; paper Algorithm 1, corrected) with
3x3 projectors:

* a node joins a plane when its end-of-step position penetrates it; it is then held along
  the plane's normal n with the normal velocity that ends the step exactly on the plane
  (q1 = q_end_base + beta_end h v1 along n), after the approaching part of its start
  velocity is removed (a perfectly plastic impact, Moreau 1988; the kinetic energy it
  takes is booked as contact dissipation); it leaves when its reaction along n turns
  tensile, or the node leaves the plane's extent (the thumb's tip);
* on a plane with friction mu (the floor) a node that lands sticks (held in all three
  directions); it slips once its tangential reaction exceeds mu R_n (1 + CONE_TOLERANCE),
  and then feels mu R_n along a fixed unit direction f of the step, the friction force
  C R = mu f n^T R of its own normal reaction (:meth:`debspring.constraints.Constraints.
  slide_with_friction`); f follows the slip, -v_t / |v_t|, from pass to pass, and the node
  sticks again once it moves along f (its slip reversed within the step)
  (Wriggers 2006, "Computational Contact Mechanics", sec. 5.2, the return map in 3-D).

The passes of a step repeat it until the set, the modes and the slip directions settle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import checks
from ..constraints import Constraints

Array = NDArray[np.float64]

FREE, SLIDE, STICK = 0, 1, 2
#: Slack of the Coulomb cone before a sticking node slips (as debspring.contact's).
CONE_TOLERANCE = 1e-3
#: A free node joins a plane once it is deeper than this, m (round-off of a node that
#: has just left it).
JOIN_DEPTH = 1e-10
#: A slip direction that turns by less than this (1 - cos) between passes has settled.
DIRECTION_TOLERANCE = 1e-8


@dataclass(eq=False)
class Plane:
    """The half-space (x - origin) . normal >= offset, optionally only where
    (x - origin) . along <= extent and no deeper than ``depth`` (the thumb ends at its
    tip and is a finger, not a half-space). Lengths in m, ``friction`` mu (-)."""

    key: str
    origin: ArrayLike
    normal: ArrayLike
    offset: float = 0.0
    friction: float = 0.0
    along: ArrayLike | None = None
    extent: float = np.inf
    depth: float = np.inf

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, float)
        n = np.asarray(self.normal, float)
        self.normal = n / np.linalg.norm(n)
        checks.nonnegative(f"{self.key} offset", self.offset)
        checks.nonnegative(f"{self.key} friction", self.friction)

    def gap(self, points: Array) -> Array:
        """Signed distance (M,) of ``points`` (M, 3) from the contact surface, m."""
        return (points - self.origin) @ self.normal - self.offset

    def inside(self, points: Array) -> NDArray[np.bool_]:
        """Whether the plane applies to each point at all (extent and depth)."""
        rel = points - self.origin
        ok = rel @ self.normal - self.offset > -self.depth
        if self.along is not None:
            ok &= rel @ np.asarray(self.along, float) <= self.extent
        return ok


class PlaneContacts:
    """The active set of one card's ``n_nodes`` nodes on some planes (module docstring).

    Attributes
    ----------
    planes : dict of key -> Plane
    mode : dict of key -> (N,) int array of FREE, SLIDE or STICK
    direction : dict of key -> (N, 3) unit friction direction f of slipping nodes (-)
    """

    def __init__(self, n_nodes: int, planes: dict[str, Plane]) -> None:
        self.n_nodes = n_nodes
        self.planes = dict(planes)
        self.mode = {k: np.zeros(n_nodes, np.int64) for k in self.planes}
        self.direction = {k: np.zeros((n_nodes, 3)) for k in self.planes}
        self.joined = {k: np.zeros(n_nodes, bool) for k in self.planes}

    def begin_step(self) -> None:
        """Forget which nodes joined during the last step."""
        for v in self.joined.values():
            v[:] = False

    def copy(self) -> "PlaneContacts":
        out = PlaneContacts(self.n_nodes, self.planes)
        out.mode = {k: v.copy() for k, v in self.mode.items()}
        out.direction = {k: v.copy() for k, v in self.direction.items()}
        out.joined = {k: v.copy() for k, v in self.joined.items()}
        return out

    def drop(self, key: str) -> None:
        """Forget the plane ``key`` (the thumb once the card has flown)."""
        for table in (self.planes, self.mode, self.direction, self.joined):
            table.pop(key, None)

    def active(self, key: str) -> NDArray[np.bool_]:
        """Nodes in contact with plane ``key``."""
        return self.mode[key] != FREE if key in self.mode else np.zeros(self.n_nodes, bool)

    def start_velocity(self, v0: Array, masses: Array) -> tuple[Array, float]:
        """The start velocity (N, 3), m/s, with the approaching normal velocity of every
        node in contact removed (the plastic impact), and the kinetic energy that takes, J."""
        v = v0.copy()
        lost = 0.0
        for key, plane in self.planes.items():
            act = self.active(key)
            vn = v[act] @ plane.normal
            hit = vn < 0.0
            idx = np.flatnonzero(act)[hit]
            v[idx] -= vn[hit, None] * plane.normal
            lost += 0.5 * float(masses[idx] @ vn[hit] ** 2)
        return v, lost

    def constraints(self, base: Constraints, q0: Array, v_start: Array, dt: float,
                    midpoint: bool) -> Constraints:
        """``base`` plus the rows of the active nodes: normal velocity ending the step on
        the plane, sticking nodes held, slipping ones with their Coulomb blocks."""
        out = base.copy()
        for key, plane in self.planes.items():
            mode = self.mode[key]
            act = np.flatnonzero(mode != FREE)
            if not len(act):
                continue
            gap0 = plane.gap(q0[act])
            if midpoint:   # q1 = q0 + h (v0 + v1) / 2
                vn = -2.0 * gap0 / dt - v_start[act] @ plane.normal
            else:          # q1 = q0 + h v1
                vn = -gap0 / dt
            stick = mode[act] == STICK
            if stick.any():
                out.fix(act[stick], vn[stick, None] * plane.normal)
            slide = act[~stick]
            if len(slide):
                out.slide(slide, plane.normal, vn[~stick])
                if plane.friction > 0.0:
                    normals = np.broadcast_to(plane.normal, (len(slide), 3))
                    out.slide_with_friction(slide, normals,
                                            plane.friction * self.direction[key][slide])
        return out

    def update(self, q1: Array, v1: Array, reaction: Array, settle: bool = False) -> bool:
        """The rules of the module docstring after a trial step; whether anything changed.
        ``settle``: late passes of a step that has not settled keep the Coulomb modes and
        directions and let nodes join only, so the step ends without penetration."""
        changed = False
        for key, plane in self.planes.items():
            mode = self.mode[key]
            inside = plane.inside(q1)
            rn = reaction @ plane.normal
            # a node that joined within this step stays (its tensile reaction then is the
            # price of no penetration: the passes otherwise cycle between join and leave)
            leave = (mode != FREE) & (((rn < 0.0) & ~self.joined[key]) | ~inside)
            join = (mode == FREE) & inside & (plane.gap(q1) < -JOIN_DEPTH)
            self.joined[key] |= join
            if settle:
                leave &= ~inside
            elif plane.friction > 0.0:
                changed |= self._stick_slip(key, plane, v1, reaction, rn, leave)
            mode[leave] = FREE
            mode[join] = STICK if plane.friction > 0.0 else SLIDE
            changed |= bool(leave.any() or join.any())
        return changed

    def _stick_slip(self, key: str, plane: Plane, v1: Array, reaction: Array, rn: Array,
                    leave: NDArray[np.bool_]) -> bool:
        """Coulomb switches of the nodes that stay; whether any mode or direction changed."""
        mode, direction, n, mu = self.mode[key], self.direction[key], plane.normal, plane.friction
        rt = reaction - rn[:, None] * n
        rt_norm = np.linalg.norm(rt, axis=1)
        slips = (mode == STICK) & ~leave & (rt_norm > mu * rn * (1.0 + CONE_TOLERANCE))
        direction[slips] = rt[slips] / rt_norm[slips, None]
        vt = v1 - (v1 @ n)[:, None] * n
        sliding = (mode == SLIDE) & ~leave
        reversed_ = sliding & (np.einsum("na,na->n", vt, direction) >= 0.0)
        turn = sliding & ~reversed_
        speed = np.linalg.norm(vt, axis=1)
        new = -vt[turn] / np.where(speed[turn] > 0, speed[turn], 1.0)[:, None]
        moved = 1.0 - np.einsum("na,na->n", new, direction[turn]) > DIRECTION_TOLERANCE
        idx = np.flatnonzero(turn)[moved]
        direction[idx] = new[moved]
        mode[slips] = SLIDE
        mode[reversed_] = STICK
        return bool(slips.any() or reversed_.any() or len(idx))

    def split_work(self, reaction: Array, v: Array, dt: float) -> tuple[float, float, Array]:
        """Work (J) of the planes' normal reactions and of their friction over a step at
        the quadrature velocity ``v`` (N, 3), and the mask of the nodes in contact."""
        normal = tangential = 0.0
        held = np.zeros(self.n_nodes, bool)
        for key, plane in self.planes.items():
            act = self.active(key)
            held |= act
            r, u = reaction[act], v[act]
            rn, vn = r @ plane.normal, u @ plane.normal
            normal += dt * float(rn @ vn)
            tangential += dt * float(np.einsum("na,na->", r, u) - rn @ vn)
        return normal, tangential, held
