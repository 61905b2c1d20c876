"""Contact of card nodes with the ground, the thumb, the stack and other cards.

Geometry. Every obstacle answers, for a set of node positions, the exact closest point on
its contact curve, the outward unit normal there and the gap (distance minus the contact
offset, negative when a node penetrates):

* :class:`HalfPlane`: the ground (offset h/2, the card's half thickness) and the thumb (a
  half-plane whose edge ends at the thumb tip);
* :class:`Polyline`: another card, the capsule of radius ``offset`` (the card thickness:
  two half thicknesses) around its node chain; the closest point on each segment is
  the clipped orthogonal projection, so it is exact for the piecewise-linear card;
* :class:`PolynomialCurve`: the frozen stack of the paper, u = p(w) in the hand frame;
  its closest point solves d/dw |(w, p(w)) - x|^2 = 0 exactly (all roots of the degree
  2n-1 polynomial, by companion-matrix eigenvalues), where the paper's code used a wrong
  cubic for its quadratic.

Active set (paper Algorithm 1, corrected). A node joins an obstacle when the unconstrained
end-of-step position penetrates it; it is then held along the normal n at the closest
point of that predicted position, with normal velocity prescribed so that it ends exactly
on the contact curve (q1 = q0 + h v_n n along n), which cancels the approach velocity
(a perfectly plastic contact, no velocity kick). It leaves when the reaction along n turns
tensile. :meth:`ContactSet.update` applies these rules after a trial step and the scene
repeats the step until nothing changes, so the active set is consistent at the end of
every step (Baraff & Witkin 1998 sec. 5 for the mass modification, Moreau 1988 / Jean 1999
for plastic impacts).

Coulomb friction (coefficient mu). On the floor (obstacles with ``stick_slip``) it is
exact: a node that lands sticks (a second row holds it to the surface along the
tangent); it slips once its tangential reaction exceeds mu R_n, and then feels mu R_n
against its slip, constant over the step with R_n from the previous pass; it sticks again
once it moves along that force (its slip reversed within the step). The passes of the
active set go on until modes and R_n settle (Wriggers 2006, sec. 5.2; a flat card pushed
along the floor sticks below mu g and slides at a - mu g to round-off,
tests/test_stick_slip.py). Landed cards step with implicit Euler, for which the switch
is stable.

On the thumb and the frozen stack, where the card moves under the midpoint rule, friction
is the regularised law

    f = -mu R_n v_t / sqrt(|v_t|^2 + eps^2),      v_t = (I - n n^T)(v - v_surface),

(:class:`CoulombFriction`): it slips with |f| = mu R_n, and sticks, creeping no faster
than eps |f| / sqrt((mu R_n)^2 - |f|^2), under any tangential load below mu R_n (Oden &
Martins 1985, with eps = ``stick_speed``, 1e-4 m/s). Within a step it is applied as
f = -(mu R_n / s) v_t, linear and implicit in v with the Jacobian -(mu R_n / s)(I - n n^T),
while s and R_n are iterated to consistency with the step's own velocity (a Kacanov fixed
point; Newton on the regularised sign itself cycles). Evaluated at the scheme's velocity
its work is never positive. (A set-valued stick/slip switch with the midpoint rule
alternates from step to step with the stiff axial modes of a card.)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import checks, kernels
from .constraints import Constraints

Array = NDArray[np.float64]

#: Modes of a node with respect to one obstacle: free, in contact (sliding, or with the
#: regularised friction law), sticking (exact Coulomb, obstacles with ``stick_slip``).
FREE, CONTACT, STICK = 0, 1, 2
#: Stick/slip switches a node may make within one step (the passes then end).
MAX_SWITCHES = 2
#: Relative slack of the Coulomb cone for a sticking contact: it slips once |R_t| exceeds
#: mu R_n (1 + CONE_TOLERANCE). A node held exactly on the cone (a sliding node brought to
#: a stop within the step) otherwise flips between stick and slip on round-off, a pass of
#: the active set each time; 1e-3 of the friction force is far below what the tests see.
CONE_TOLERANCE = 1e-3
#: Margin (m) by which :meth:`Obstacle.clear_of` keeps a node clear before it skips the
#: exact query: far above the round-off of a gap (1e-17 m), far below any contact depth.
CLEAR_SLACK = 1e-9


@dataclass(frozen=True)
class Proximity:
    """Closest points of M nodes on one obstacle.

    Attributes
    ----------
    gap : (M,) signed distance to the contact surface, m (< 0: penetration).
    normal : (M, 2) outward unit normal at the closest point (-).
    point : (M, 2) closest point on the contact curve, m.
    inside : (M,) whether the obstacle applies to the node at all (thumb extent).
    surface_velocity : (M, 2) velocity of the obstacle at the closest point, m/s.
    segment, weight : (M,) for polylines: segment index j and parameter t of the closest
        point (1 - t) x_j + t x_{j+1}; None for other obstacles.
    """

    gap: Array
    normal: Array
    point: Array
    inside: NDArray[np.bool_]
    surface_velocity: Array
    segment: NDArray[np.int64] | None = None
    weight: Array | None = None


class Obstacle(ABC):
    """A contact curve with a contact offset (m) and a Coulomb friction coefficient (-).
    ``stick_slip``: exact Coulomb friction (a sticking node is held, a sliding one feels
    mu R_n against its slip) instead of the regularised law."""

    key: str
    friction: float
    offset: float
    stick_slip: bool = False

    @abstractmethod
    def query(self, points: Array) -> Proximity:
        """Closest points of ``points`` (M, 2) in m."""

    def bounds(self) -> tuple[Array, Array] | None:
        """Axis-aligned box (lo, hi) of the obstacle, m; None when unbounded."""
        return None

    def clear_of(self, points: Array, depth: float) -> bool:
        """True only where no node of ``points`` (M, 2) can be deeper than ``depth`` (m)
        in the obstacle: a cheap test that lets :meth:`ContactSet.update` skip
        :meth:`query` (False: unknown, query)."""
        return False

    def applies(self, points: Array) -> NDArray[np.bool_]:
        """``query(points).inside``: whether the obstacle applies to each node."""
        return self.query(points).inside


@dataclass(eq=False)
class HalfPlane(Obstacle):
    """The half-plane (x - origin) . normal >= offset, optionally only where
    (x - origin) . along <= extent (the thumb ends at its tip).

    Parameters
    ----------
    key : name used in the active set and the reports.
    origin : (2,) a point of the boundary line, m.
    normal : (2,) outward unit normal (-).
    offset : contact offset, m (h/2 for the ground: the card's half thickness).
    friction : Coulomb coefficient mu (-).
    along, extent : optional direction (-) and extent (m) beyond which the plane ends.
    depth : a node further than this (m) below the surface is past the obstacle, not in
        it (the thumb is a finger, not a half-space).
    stick_slip : exact Coulomb stick and slip (the floor) instead of the regularised law.
    """

    key: str
    origin: Array
    normal: Array
    offset: float = 0.0
    friction: float = 0.0
    along: Array | None = None
    extent: float = np.inf
    depth: float = np.inf
    stick_slip: bool = False

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, float)
        n = np.asarray(self.normal, float)
        self.normal = n / np.linalg.norm(n)
        checks.nonnegative(f"{self.key} offset", self.offset)
        checks.nonnegative(f"{self.key} friction", self.friction)

    def query(self, points: Array) -> Proximity:
        rel = points - self.origin
        dist = rel @ self.normal
        inside = dist - self.offset > -self.depth
        if self.along is not None:
            inside &= rel @ np.asarray(self.along) <= self.extent
        normal = np.broadcast_to(self.normal, points.shape).copy()
        return Proximity(dist - self.offset, normal, points - dist[:, None] * self.normal,
                         inside, np.zeros_like(points))

    def clear_of(self, points: Array, depth: float) -> bool:
        # the gaps to well above round-off (1e-9 m of slack): query's own are not needed
        gap = (points[:, 0] - self.origin[0]) * self.normal[0] + \
            (points[:, 1] - self.origin[1]) * self.normal[1] - self.offset
        return bool(gap.min() > CLEAR_SLACK - depth)

    def applies(self, points: Array) -> NDArray[np.bool_]:
        rel = points - self.origin
        inside = rel @ self.normal - self.offset > -self.depth
        if self.along is not None:
            inside &= rel @ np.asarray(self.along) <= self.extent
        return inside


def closest_on_polyline(points: Array, chain: Array) -> tuple[Array, Array, NDArray[np.int64], Array]:
    """Exact closest points of ``points`` (M, 2) on the polyline ``chain`` (K, 2), m.

    Returns (distance (M,), closest point (M, 2), segment index (M,), parameter t (M,)).
    Compiled by :mod:`debspring.kernels` where numba is available; this is the reference.
    """
    if len(chain) > 1:
        compiled = kernels.closest_on_polyline(points, chain)
        if compiled is not None:
            return compiled
    return _closest_numpy(points, chain)


def _closest_numpy(points: Array, chain: Array) -> tuple[Array, Array, NDArray[np.int64], Array]:
    """NumPy reference of :func:`closest_on_polyline`."""
    a = chain[:-1]
    d = chain[1:] - a
    rel = points[:, None, :] - a[None]
    dd = np.einsum("ka,ka->k", d, d)
    t = np.clip(np.einsum("mka,ka->mk", rel, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    diff = rel - t[..., None] * d[None]
    dist2 = np.einsum("mka,mka->mk", diff, diff)
    j = np.argmin(dist2, axis=1)
    m = np.arange(len(points))
    tj = t[m, j]
    point = a[j] + tj[:, None] * d[j]
    return np.sqrt(dist2[m, j]), point, j, tj


@dataclass(eq=False)
class Polyline(Obstacle):
    """Another card: the capsule of radius ``offset`` (m) around its node chain.

    ``positions`` (K, 2) m and ``velocities`` (K, 2) m/s are the card's current state;
    ``owner`` is the card's index in the deck.
    """

    key: str
    owner: int
    positions: Array
    velocities: Array
    offset: float
    friction: float = 0.0

    def __post_init__(self) -> None:
        checks.positive(f"{self.key} offset (card contact thickness)", self.offset)

    def bounds(self) -> tuple[Array, Array]:
        return self.positions.min(axis=0) - self.offset, self.positions.max(axis=0) + self.offset

    def query(self, points: Array) -> Proximity:
        dist, point, j, t = closest_on_polyline(points, self.positions)
        rel = points - point
        safe = np.where(dist > 0, dist, 1.0)
        normal = rel / safe[:, None]
        # a node exactly on the mid-line has no normal: take the segment's left normal
        seg = self.positions[j + 1] - self.positions[j]
        left = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
        left /= np.linalg.norm(left, axis=1, keepdims=True)
        normal = np.where((dist > 1e-12)[:, None], normal, left)
        vs = (1.0 - t)[:, None] * self.velocities[j] + t[:, None] * self.velocities[j + 1]
        return Proximity(dist - self.offset, normal, point, np.ones(len(points), bool), vs, j, t)

    def applies(self, points: Array) -> NDArray[np.bool_]:
        return np.ones(len(points), bool)


@dataclass(eq=False)
class PolynomialCurve(Obstacle):
    """The frozen stack: u = p(w) for w in [w_lo, w_hi] in the hand frame.

    w = (x - origin) . axis is the coordinate along the card axis and u = (x - origin) .
    front the coordinate toward the front of the deck; nodes must stay at u - p(w) >=
    ``offset`` measured along the curve normal. ``coefficients`` are those of p in the
    scaled variable s = (w - w_mid) / w_half (numpy.polynomial order, lowest first); they
    and ``w_range`` are fixed at construction (what :meth:`query` needs of them is
    computed once).
    """

    key: str
    origin: Array
    axis: Array
    front: Array
    coefficients: Array
    w_range: tuple[float, float]
    offset: float = 0.0
    friction: float = 0.0

    @classmethod
    def fit(cls, key: str, chain: Array, origin: Array, axis: Array, front: Array, degree: int,
            offset: float = 0.0, friction: float = 0.0) -> "PolynomialCurve":
        """Least-squares fit u = p(w) of degree ``degree`` to the node chain (K, 2) in m
        (the paper fits a quadratic to the shifted phase-I shape)."""
        degree = checks.integer_at_least("stack polynomial degree", degree, 1)
        rel = np.asarray(chain, float) - origin
        w, u = rel @ axis, rel @ front
        lo, hi = float(w.min()), float(w.max())
        s = (w - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
        coef = np.polynomial.polynomial.polyfit(s, u, degree)
        return cls(key, np.asarray(origin, float), np.asarray(axis, float), np.asarray(front, float),
                   coef, (lo, hi), offset, friction)

    def __post_init__(self) -> None:
        checks.nonnegative(f"{self.key} offset", self.offset)
        lo, hi = self.w_range
        if not hi > lo:
            raise ValueError(f"{self.key}: w_range must be increasing, got {self.w_range!r}")
        P = np.polynomial.polynomial
        c = np.asarray(self.coefficients, float)
        dc = P.polyder(c)
        wh = 0.5 * (hi - lo)
        # the curve's own polynomials, once (numpy.polynomial's bookkeeping costs more than
        # the root finding for a few nodes): p' and (p p')(s) + wh^2 s
        self._derivative = dc
        self._stationary = P.polyadd(P.polymul(c, dc), np.array([0.0, wh * wh]))
        # s_max >= |du/dw| over w_range, for the prefilter of query(far=...): the max over
        # 2001 samples in s plus what |p'| can gain between samples (at most max|p''| times
        # half the spacing, with max|p''| <= sum |c''_k| for |s| <= 1), 1% margin on top
        samples = np.linspace(-1.0, 1.0, 2001)
        between = 0.5 * (samples[1] - samples[0]) * float(np.sum(np.abs(P.polyder(dc))))
        slope = float(np.max(np.abs(P.polyval(samples, dc)))) + between
        self._slope_bound = 1.01 * slope / wh

    def curve(self, w: Array) -> Array:
        """Points (M, 2) of the curve at axial coordinates ``w`` (M,), m."""
        lo, hi = self.w_range
        s = (w - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
        u = np.polynomial.polynomial.polyval(s, self.coefficients)
        return self.origin + w[:, None] * self.axis + u[:, None] * self.front

    def applies(self, points: Array) -> NDArray[np.bool_]:
        return np.ones(len(points), bool)

    def query(self, points: Array, far: float | None = None) -> Proximity:
        """Closest points of ``points`` (M, 2) in m on the curve.

        Parameters
        ----------
        points : (M, 2) node positions, m.
        far : optional gap, m. A node whose gap certainly exceeds ``far`` skips the exact
            closest point (the root finding): its gap is a lower bound of the exact one
            (still > ``far``), its normal and point those of the curve at its own w.
            None (the default): every node exact.

        Notes
        -----
        The prefilter: for a node with w in ``w_range`` above the curve, d_v = u - p(w) > 0,
        every curve point (w', p(w')) has |u - p(w')| >= d_v - s_max |w - w'| with s_max >=
        |p'| on w_range, so its distance is at least min over x of sqrt(x^2 + (d_v -
        s_max x)^2) = d_v / sqrt(1 + s_max^2). The exact gap is that distance when the
        closest point is interior; when it is an end point, c = (w_e, p(w_e)), the gap
        is the distance to the tangent line there, (d_v + p(w) - p(w_e) - p'(w_e)(w -
        w_e)) / sqrt(1 + p'(w_e)^2), which the end-point optimality and |p'| <= s_max
        bound below by d_v (1 + q^2) / (1 + s_max q) / sqrt(1 + q^2), q = |p'(w_e)|, and
        so (Cauchy-Schwarz) by d_v / sqrt(1 + s_max^2) too. Nodes outside the w range
        or below the curve always take the exact path.
        """
        if far is None:
            return self._exact(points)
        P = np.polynomial.polynomial
        lo, hi = self.w_range
        wm, wh = 0.5 * (lo + hi), 0.5 * (hi - lo)
        rel = points - self.origin
        pw = (rel @ self.axis - wm) / wh
        within = np.abs(pw) <= 1.0
        s = np.clip(pw, -1.0, 1.0)
        c = self.coefficients
        dv = rel @ self.front - P.polyval(s, c)
        lower = dv / np.sqrt(1.0 + self._slope_bound**2) - self.offset
        skip = within & (dv > 0.0) & (lower > far)
        if not skip.any():
            return self._exact(points)
        gap = np.empty(len(points))
        normal = np.empty_like(points, dtype=float)
        point = np.empty_like(points, dtype=float)
        near = ~skip
        if near.any():
            exact = self._exact(points[near])
            gap[near], normal[near], point[near] = exact.gap, exact.normal, exact.point
        sk = s[skip]
        slope = P.polyval(sk, self._derivative)   # du/ds, as in the exact path
        nrm = np.hypot(wh, slope)
        normal[skip] = (-slope / nrm)[:, None] * self.axis + (wh / nrm)[:, None] * self.front
        point[skip] = (self.origin + (wm + wh * sk)[:, None] * self.axis
                       + P.polyval(sk, c)[:, None] * self.front)
        gap[skip] = lower[skip]
        return Proximity(gap, normal, point, np.ones(len(points), bool), np.zeros_like(points))

    def _exact(self, points: Array) -> Proximity:
        """The exact closest points of ``points`` (M, 2) in m (all roots, see the module)."""
        P = np.polynomial.polynomial
        lo, hi = self.w_range
        wm, wh = 0.5 * (lo + hi), 0.5 * (hi - lo)
        rel = points - self.origin
        pw = (rel @ self.axis - wm) / wh   # scaled axial coordinate of the node
        pu = rel @ self.front
        c = self.coefficients
        dc = self._derivative
        # 1/2 dD/ds = (p(s) - pu) p'(s) + wh^2 (s - pw): a polynomial of degree 2n - 1 in s
        base = self._stationary
        k = len(base)
        coef = np.zeros((len(points), k))
        coef[:] = base
        coef[:, : len(dc)] -= pu[:, None] * dc
        coef[:, 0] -= wh * wh * pw
        roots = _polynomial_roots(coef)
        cand = np.concatenate([np.real(roots), np.full((len(points), 2), [-1.0, 1.0])], axis=1)
        real = np.concatenate([np.abs(np.imag(roots)) <= 1e-9 * (1 + np.abs(roots)),
                               np.ones((len(points), 2), bool)], axis=1)
        cand = np.clip(cand, -1.0, 1.0)
        du = P.polyval(cand, c) - pu[:, None]
        dw = wh * (cand - pw[:, None])
        dist2 = np.where(real, du * du + dw * dw, np.inf)
        best = np.argmin(dist2, axis=1)
        s = cand[np.arange(len(points)), best]
        slope = P.polyval(s, dc)   # du/ds
        # tangent (wh, slope) in (axis, front) components; normal toward the front
        nrm = np.hypot(wh, slope)
        n_a, n_f = -slope / nrm, wh / nrm
        normal = n_a[:, None] * self.axis + n_f[:, None] * self.front
        point = self.origin + (wm + wh * s)[:, None] * self.axis + P.polyval(s, c)[:, None] * self.front
        # signed distance along the curve normal at the closest point (beyond the ends of
        # the curve: the normal of the end point, so the stack continues straight)
        signed = np.einsum("ma,ma->m", points - point, normal)
        return Proximity(signed - self.offset, normal, point, np.ones(len(points), bool),
                         np.zeros_like(points))


def _polynomial_roots(coef: Array) -> NDArray[np.complex128]:
    """Roots of many polynomials at once (rows of ``coef``, lowest order first) as the
    eigenvalues of their companion matrices (Golub & Van Loan 2013, sec. 7.4.6)."""
    lead = coef[:, -1:]
    monic = coef[:, :-1] / lead
    k = monic.shape[1]
    comp = np.zeros((len(coef), k, k))
    comp[:, 1:, :-1] = np.eye(k - 1)
    comp[:, :, -1] = -monic
    return np.linalg.eigvals(comp)


@dataclass
class NodeContacts:
    """Per-node state of one card against one obstacle.

    ``mode`` (N,) FREE / CONTACT; ``normal`` (N, 2) the held normal; ``target`` (N,)
    prescribed normal velocity m/s; ``speed`` (N,) the regularised slip speed
    s = sqrt(|v_t|^2 + eps^2) of the friction law, m/s;
    ``normal_force`` (N,) the last normal reaction R_n in N (the friction load);
    ``surface_velocity`` (N, 2) m/s; ``segment`` and ``weight`` (N,) the closest point on
    a polyline obstacle; ``slip`` (N,) +-1, the direction along the tangent of the
    friction force on a sliding node (exact Coulomb law).
    """

    mode: NDArray[np.int8]
    normal: Array
    target: Array
    speed: Array
    normal_force: Array
    surface_velocity: Array
    segment: NDArray[np.int64]
    weight: Array
    slip: Array

    @classmethod
    def empty(cls, n: int) -> "NodeContacts":
        return cls(np.zeros(n, np.int8), np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.zeros(n),
                   np.zeros((n, 2)), np.zeros(n, np.int64), np.zeros(n), np.zeros(n))

    @property
    def active(self) -> NDArray[np.bool_]:
        return self.mode != FREE

    def copy(self) -> "NodeContacts":
        return NodeContacts(self.mode.copy(), self.normal.copy(), self.target.copy(),
                            self.speed.copy(), self.normal_force.copy(),
                            self.surface_velocity.copy(), self.segment.copy(),
                            self.weight.copy(), self.slip.copy())


def tangent_of(normal: Array) -> Array:
    """The tangent t = (-n_y, n_x) of unit normals (M, 2)."""
    t = np.empty_like(normal)
    t[:, 0] = -normal[:, 1]
    t[:, 1] = normal[:, 0]
    return t


@dataclass(frozen=True)
class Update:
    """What :meth:`ContactSet.update` changed: ``joined``, ``left``, ``stuck``, ``slipped``
    node counts and the largest relative change of a slipping node's friction load."""

    joined: int = 0
    left: int = 0
    stuck: int = 0
    slipped: int = 0
    friction_change: float = 0.0

    @property
    def changed(self) -> bool:
        return bool(self.joined or self.left or self.stuck or self.slipped)


@dataclass
class ContactSet:
    """The active contacts of one card (N nodes) with every obstacle, by obstacle key.

    Parameters
    ----------
    n_nodes : int
    stick_speed : float
        Regularisation speed eps of the Coulomb law, m/s: a sticking node creeps at most
        about this fast.
    join_tolerance : float
        Penetration (m) beyond which a free node joins; round-off level.
    """

    n_nodes: int
    stick_speed: float = 1e-4
    join_tolerance: float = 1e-12
    states: dict[str, NodeContacts] = field(default_factory=dict)
    #: per obstacle key, the sliding nodes whose friction the solve carries (set by
    #: :meth:`constraints`, read by :meth:`friction` and :meth:`_stick_slip`)
    _implicit: dict[str, NDArray[np.bool_]] = field(default_factory=dict, init=False, repr=False)

    def copy(self) -> "ContactSet":
        """An independent copy (without the iteration memory of :meth:`begin_step`)."""
        return ContactSet(self.n_nodes, self.stick_speed, self.join_tolerance,
                          {k: v.copy() for k, v in self.states.items()})

    def state(self, key: str) -> NodeContacts:
        if key not in self.states:
            self.states[key] = NodeContacts.empty(self.n_nodes)
        return self.states[key]

    def any_active(self, keys=None) -> bool:
        return any(s.active.any() for k, s in self.states.items() if keys is None or k in keys)

    def drop(self, keys) -> None:
        """Forget the contacts with obstacles no longer present."""
        for k in list(self.states):
            if k in keys:
                del self.states[k]

    # -- the step's constraints --------------------------------------------------------
    def prepare(self, obstacles: dict[str, Obstacle], q0: Array, dt: float) -> None:
        """Refresh normals and prescribed normal velocities of active nodes for a step of
        ``dt`` (s) from ``q0`` (N, 2): end exactly on the contact curve of the obstacle as
        it is now (its closest point from q0), v_n = -gap(q0) / dt."""
        for key, st in self.states.items():
            act = st.active
            if not act.any() or key not in obstacles:
                continue
            prox = obstacles[key].query(q0[act])
            st.normal[act] = prox.normal
            st.target[act] = -prox.gap / dt
            st.surface_velocity[act] = prox.surface_velocity
            if prox.segment is not None:
                st.segment[act] = prox.segment
                st.weight[act] = prox.weight

    def rows(self) -> tuple[NDArray[np.int64], Array, Array, NDArray[np.int64]]:
        """Velocity constraint rows n . v1 = value of all active contacts: node indices,
        unit directions, values (m/s) and the kind of row (0: normal, 1: the tangent of a
        sticking node)."""
        nodes, dirs, vals, kinds = [], [], [], []
        for st in self.states.values():
            act = np.flatnonzero(st.active)
            if not act.size:
                continue
            n = st.normal[act]
            vs = st.surface_velocity[act]
            nodes.append(act)
            dirs.append(n)
            vals.append(st.target[act] + np.einsum("ma,ma->m", vs, n))
            kinds.append(np.zeros(len(act), np.int64))
            stuck = np.flatnonzero(st.mode == STICK)
            if stuck.size:     # a sticking node moves with the surface along the tangent too
                t = tangent_of(st.normal[stuck])
                nodes.append(stuck)
                dirs.append(t)
                vals.append(np.einsum("ma,ma->m", st.surface_velocity[stuck], t))
                kinds.append(np.ones(len(stuck), np.int64))
        if not nodes:
            return (np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64))
        return np.concatenate(nodes), np.concatenate(dirs), np.concatenate(vals), np.concatenate(kinds)

    def constraints(self, base: Constraints, obstacles: dict[str, Obstacle] | None = None
                    ) -> Constraints:
        """``base`` (the hand) combined with the contact rows into one mass modification:
        per node the constrained subspace is the span of its rows, z their least-squares
        solution (rows of the base enter as (I - S) z = (I - S) z_base).

        With ``obstacles``, a node sliding on an obstacle with exact Coulomb friction, held
        by that one row only, carries its friction mu R_n implicitly, R_n the reaction of
        the solve itself (:meth:`Constraints.slide_with_friction`); :meth:`friction` then
        leaves it out, and its load is not lagged by a pass. Without active contacts the
        result is ``base`` itself (read, never written, by the step)."""
        nodes, dirs, vals, _ = self.rows()
        self._implicit = {}
        if not nodes.size:
            return base
        out = base.copy()
        a = np.eye(2) - base.projector            # constrained subspace of the base
        b = np.einsum("nab,nb->na", a, base.velocity)
        np.add.at(a, nodes, dirs[:, :, None] * dirs[:, None, :])
        np.add.at(b, nodes, dirs * vals[:, None])
        touched = np.unique(nodes)
        lam, vec = np.linalg.eigh(a[touched])
        keep = lam > 1e-6 * np.maximum(lam.max(axis=1, keepdims=True), 1.0)
        proj = np.einsum("mak,mbk,mk->mab", vec, vec, keep.astype(float))
        coeff = np.einsum("mak,ma->mk", vec, b[touched]) / np.where(keep, lam, 1.0) * keep
        out.projector[touched] = np.eye(2) - proj
        out.velocity[touched] = np.einsum("mak,mk->ma", vec, coeff)
        if obstacles is not None:
            self._coulomb_rows(out, obstacles, np.bincount(nodes, minlength=self.n_nodes),
                               base.constrained_nodes)
        return out

    def _coulomb_rows(self, out: Constraints, obstacles: dict[str, Obstacle], rows: Array,
                      base_held: NDArray[np.int64]) -> None:
        """Mark the sliding nodes of exact-Coulomb obstacles that one row holds, and give
        them their friction in ``out``."""
        alone = rows == 1
        alone[base_held] = False
        for key, st in self.states.items():
            obs = obstacles.get(key)
            if obs is None or not obs.stick_slip or obs.friction <= 0.0:
                continue
            mask = (st.mode == CONTACT) & alone
            if not mask.any():
                continue
            idx = np.flatnonzero(mask)
            n = st.normal[idx]
            out.slide_with_friction(idx, n, obs.friction * st.slip[idx, None] * tangent_of(n))
            self._implicit[key] = mask

    def friction(self, obstacles: dict[str, Obstacle],
                 start: Array | None = None) -> dict:
        """The friction force of every obstacle with friction and nodes in contact
        (``start``: the step's start velocities, for the midpoint rule)."""
        out = {}
        for key, st in self.states.items():
            obs = obstacles.get(key)
            if obs is None or obs.friction <= 0.0 or not st.active.any():
                continue
            if obs.stick_slip:
                # sliding nodes: mu R_n along their slip direction (sticking ones are rows;
                # those that carry it in the solve, see constraints, are left out)
                sliding = st.mode == CONTACT
                implicit = self._implicit.get(key)
                if implicit is not None:
                    sliding = sliding & ~implicit
                load = np.where(sliding, obs.friction * np.maximum(st.normal_force, 0.0), 0.0)
                if sliding.any():
                    out[key] = SlipFriction((load * st.slip)[:, None] * tangent_of(st.normal))
                continue
            load = np.where(st.active, obs.friction * np.maximum(st.normal_force, 0.0), 0.0)
            speed = np.maximum(st.speed, self.stick_speed)
            out[key] = CoulombFriction(st.normal.copy(), load / speed, st.surface_velocity.copy(),
                                       start)
        return out

    # -- after a trial step --------------------------------------------------------------
    def split_reaction(self, reaction: Array) -> dict[str, tuple[Array, Array]]:
        """The reaction (N, 2) of the trial step shared among the active contacts of each
        node: per obstacle key the normal and tangential components (N,) along n and t."""
        out = {k: (np.zeros(self.n_nodes), np.zeros(self.n_nodes)) for k in self.states}
        active = {k: st.active for k, st in self.states.items()}
        active = {k: act for k, act in active.items() if act.any()}
        if not active:              # a card in the air: nothing to share
            return out
        count = np.zeros(self.n_nodes)
        for act in active.values():
            count += act
        single = count == 1
        for key, act in active.items():
            one = act & single
            n = self.states[key].normal[one]
            out[key][0][one] = np.einsum("ma,ma->m", reaction[one], n)
            out[key][1][one] = np.einsum("ma,ma->m", reaction[one], tangent_of(n))
        for i in np.flatnonzero(count > 1):     # squeezed between two surfaces: rare
            keys = [k for k, act in active.items() if act[i]]
            normals = np.array([self.states[k].normal[i] for k in keys])
            coef, *_ = np.linalg.lstsq(normals.T, reaction[i], rcond=None)
            for k, c in zip(keys, coef):
                out[k][0][i] = c
        return out

    def begin_step(self) -> None:
        """Start a step's active-set iterations: within one step a node that joined may not
        leave again, so the iterations end in at most a few passes."""
        self._joined = {k: np.zeros(self.n_nodes, bool) for k in self.states}
        self._let_go = {k: np.zeros(self.n_nodes, bool) for k in self.states}
        self._switches = {k: np.zeros(self.n_nodes, np.int64) for k in self.states}

    def update(self, obstacles: dict[str, Obstacle], q0: Array, v0: Array, q1: Array,
               v1: Array, reaction: Array, dt: float, v_mean: Array | None = None) -> Update:
        """Apply the join / leave rules after a trial step from (q0, v0) to (q1, v1);
        ``reaction`` (N, 2) in N is the whole constraint force over the step, the impact
        impulse of the start-of-step velocity reset included (divided by dt). Also
        refreshes the friction loads R_n and slip speeds s from ``v_mean`` (the scheme's
        velocity over the step, default v1) and reports their largest relative change."""
        v_mean = v1 if v_mean is None else v_mean
        joined = left = 0
        counts = [0, 0, 0.0]         # stuck, slipped, largest friction change
        parts = self.split_reaction(reaction)
        if not hasattr(self, "_joined"):
            self.begin_step()
        for key, obs in obstacles.items():
            st = self.state(key)
            was_joined = _memory(self._joined, key, self.n_nodes, bool)
            act = st.active
            if act.any():
                leave = self._leave(key, st, obs, act, was_joined, parts, v_mean, counts)
                left += int(leave.sum())
                free = np.flatnonzero(~st.active & ~leave)
            else:                    # nothing held, nothing to leave
                if obs.clear_of(q1, self.join_tolerance):
                    continue         # and nothing to join
                free = np.arange(self.n_nodes)
            # join: a free node whose end-of-step position penetrates
            if free.size and not obs.clear_of(q1[free], self.join_tolerance):
                # only penetration matters here: the stack may skip nodes surely clear of it
                prox = obs.query(q1[free], far=0.0) if isinstance(obs, PolynomialCurve) \
                    else obs.query(q1[free])
                pen = prox.inside & (prox.gap < -self.join_tolerance)
                idx = free[pen]
                if idx.size:
                    self._join(st, obs, idx, q0, v0, prox, pen, dt)
                    was_joined[idx] = True
                    joined += int(idx.size)
            # an active node that left the obstacle's extent (slid off the thumb tip)
            actn = np.flatnonzero(st.active)
            if actn.size:
                off = actn[~obs.applies(q1[actn])]
                st.mode[off] = FREE
                left += int(off.size)
        return Update(joined, left, counts[0], counts[1], counts[2])

    def _leave(self, key: str, st: NodeContacts, obs: Obstacle, act, was_joined, parts,
               v_mean: Array, counts: list) -> NDArray[np.bool_]:
        """The leave rule and the friction loads of the active nodes ``act`` of one
        obstacle (:meth:`update`); returns the nodes that leave. ``counts`` (stuck,
        slipped, largest relative friction change) are added to in place."""
        rn = parts.get(key, (np.zeros(self.n_nodes), None))[0]
        # leave: the reaction along n turned tensile (paper Alg. 1, second loop)
        # a node that joined in this step and is pulled (its neighbours stopped it short
        # of the surface) leaves once; if it penetrates again it stays for the step
        let_go = _memory(self._let_go, key, self.n_nodes, bool)
        leave = act & (rn < 0.0) & (~was_joined | ~let_go)
        let_go |= leave & was_joined
        keep = act & ~leave
        change = counts[2]
        if obs.stick_slip and obs.friction > 0.0:
            rt = parts.get(key, (None, np.zeros(self.n_nodes)))[1]
            stuck, slipped, change = self._stick_slip(key, st, obs, keep, rn, rt, v_mean, change)
            counts[0] += stuck
            counts[1] += slipped
        elif keep.any() and obs.friction > 0.0:
            old = st.normal_force[keep]
            new = np.maximum(rn[keep], 0.0)
            scale = max(float(np.max(new)), 1e-12)
            change = max(change, float(np.max(np.abs(new - old))) / scale)
            vt = np.einsum("na,na->n", v_mean[keep] - st.surface_velocity[keep],
                           tangent_of(st.normal[keep]))
            s_new = np.sqrt(vt * vt + self.stick_speed**2)
            weight = new / scale     # nodes that carry load decide
            change = max(change, float(np.max(weight * np.abs(s_new - st.speed[keep]) / s_new)))
            st.speed[keep] = s_new
        counts[2] = change
        st.normal_force[act] = np.maximum(rn[act], 0.0)
        st.mode[leave] = FREE
        return leave

    def _stick_slip(self, key: str, st: NodeContacts, obs: Obstacle, keep, rn: Array, rt: Array,
                    v_mean: Array, change: float) -> tuple[int, int, float]:
        """Coulomb's law, exactly (Wriggers 2006, sec. 5.2, the return map of the active
        set): a sticking node slips once its tangential reaction |R_t| exceeds mu R_n, along
        R_t; a sliding node sticks once it moves along its friction force (its slip has
        reversed within the step). Where a sliding node's load mu R_n is not in the solve
        (see :meth:`constraints`) it is lagged by one pass, and the passes go on until it
        settles."""
        mu = obs.friction
        switches = _memory(self._switches, key, self.n_nodes, np.int64)
        may = keep & (switches < MAX_SWITCHES)
        limit = mu * np.maximum(rn, 0.0) * (1.0 + CONE_TOLERANCE)
        to_slip = may & (st.mode == STICK) & (np.abs(rt) > limit)
        vt = np.einsum("na,na->n", v_mean - st.surface_velocity, tangent_of(st.normal))
        to_stick = may & (st.mode == CONTACT) & (st.slip * vt > 0.0)
        st.slip[to_slip] = np.sign(rt[to_slip])
        st.mode[to_slip] = CONTACT
        st.mode[to_stick] = STICK
        switches[to_slip | to_stick] += 1
        sliding = keep & (st.mode == CONTACT)
        implicit = self._implicit.get(key)
        lagged = sliding if implicit is None else sliding & ~implicit
        if lagged.any():
            old, new = st.normal_force[lagged], np.maximum(rn[lagged], 0.0)
            scale = max(float(np.max(new)), 1e-12)
            change = max(change, float(np.max(np.abs(new - old))) / scale)
        return int(to_stick.sum()), int(to_slip.sum()), change

    def _join(self, st: NodeContacts, obs: Obstacle, idx, q0, v0, prox: Proximity, pen, dt) -> None:
        # the normal of the exact closest point of the predicted position (paper sec. 3.4)
        n = prox.normal[pen]
        st.normal[idx] = n
        vs = prox.surface_velocity[pen]
        st.surface_velocity[idx] = vs
        # gap of q0 measured along that normal from the closest point of q1
        g0 = np.einsum("ma,ma->m", q0[idx] - prox.point[pen], n) - obs.offset
        st.target[idx] = -g0 / dt
        if prox.segment is not None:
            st.segment[idx] = prox.segment[pen]
            st.weight[idx] = prox.weight[pen]
        # with exact Coulomb friction a landing node sticks first; the pass after tells
        # whether its tangential impulse fits mu times the normal one
        st.mode[idx] = STICK if (obs.stick_slip and obs.friction > 0.0) else CONTACT
        st.slip[idx] = 0.0
        st.normal_force[idx] = 0.0
        vt = np.einsum("ma,ma->m", v0[idx] - vs, tangent_of(n))
        st.speed[idx] = np.sqrt(vt * vt + self.stick_speed**2)


def _memory(book: dict, key: str, n: int, dtype) -> NDArray:
    """``book[key]``, made zeros (n,) of ``dtype`` on first use (the per-step iteration
    memory of :class:`ContactSet`)."""
    out = book.get(key)
    if out is None:
        out = book[key] = np.zeros(n, dtype)
    return out


def impact_reset(v0: Array, contacts: ContactSet, masses: Array,
                 obstacles: dict[str, Obstacle]) -> tuple[Array, float]:
    """Start-of-step velocities of the nodes in contact with their normal components set to
    the prescribed ones: the plastic impact.

    The midpoint scheme moves a node by h (v0 + v1)/2, so without the reset v0 would carry
    the approach velocity into the step and bounce the node back. The tangential velocity
    is left to friction, whose load R_n includes this impulse (Coulomb's law for impacts).

    Returns (velocities (N, 2), kinetic energy change J).
    """
    v = np.array(v0, float)
    if not contacts.any_active(obstacles):
        return v, 0.0
    ke = lambda w: 0.5 * float(np.einsum("n,na,na->", masses, w, w))
    e0 = ke(v)
    for key, st in contacts.states.items():
        act = np.flatnonzero(st.active)
        if not act.size or key not in obstacles:
            continue
        n = st.normal[act]
        vn_target = st.target[act] + np.einsum("ma,ma->m", st.surface_velocity[act], n)
        vn = np.einsum("ma,ma->m", v[act], n)
        v[act] += (vn_target - vn)[:, None] * n
    return v, ke(v) - e0


@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction of the nodes in contact with one obstacle, linearised for a step.

    ``normal`` (N, 2) contact normals, ``coefficient`` (N,) mu R_n / s in N s/m (0 on free
    nodes), ``surface_velocity`` (N, 2) m/s: f = -coefficient (I - n n^T)(v1 - v_s), with
    the node-local Jacobian -coefficient (I - n n^T).

    The force acts with the end-of-step velocity v1 (backward Euler), not the scheme's
    mean velocity: near sticking mu R_n / s is a stiff viscosity (c h / m ~ 50), which the
    trapezoidal (midpoint) rule would turn into a velocity alternating in sign from step to
    step instead of stopping it. With ``start`` the step's start velocities v0 and
    ``midpoint`` set, the velocity the integrator passes, (v0 + v1)/2, is turned back into
    v1 = 2 v - v0 (and the Jacobian doubled accordingly).
    """

    normal: Array
    coefficient: Array
    surface_velocity: Array
    start: Array | None = None

    def __post_init__(self) -> None:
        # the projectors and the Jacobian do not depend on the state: built once, shared
        # read-only by every evaluation (a cache, not fields)
        n = self.normal
        p = np.eye(2) - n[:, :, None] * n[:, None, :]
        factor = 1.0 if self.start is None else 2.0
        jacobian = -factor * self.coefficient[:, None, None] * p
        p.setflags(write=False)
        jacobian.setflags(write=False)
        object.__setattr__(self, "_projector", p)
        object.__setattr__(self, "_jacobian", jacobian)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array):
        from .forces import NodeForce
        v = velocities
        if self.start is not None:
            v = 2.0 * velocities - self.start
        vt = np.einsum("nab,nb->na", self._projector, v - self.surface_velocity)
        force = -self.coefficient[:, None] * vt
        return NodeForce(force, None, self._jacobian)


@dataclass(frozen=True)
class SlipFriction:
    """The friction force (N, 2) in N on the sliding nodes of an obstacle with exact
    Coulomb friction: mu R_n along the friction direction, constant over a step (R_n of
    the previous pass of the active set; no velocity dependence, so no Jacobian)."""

    force: Array

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array):
        from .forces import NodeForce
        return NodeForce(self.force)
