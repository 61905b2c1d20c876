"""The obstacles a card node can meet, as contact curves: the ground, the thumb, the frozen
stack and the other cards.

An obstacle is geometry only: for a set of node positions it answers the closest point,
the normal there and the gap, and nothing about which nodes are held. It stands apart
from the active set (:mod:`debspring.contact`) because more than the active set asks it:
the card-card detection of :mod:`debspring.coupling`, the scene's world and the viewer
want the same closest points without the join and leave rules.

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
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import checks, contact_kernels

Array = NDArray[np.float64]

#: Margin (m) by which :meth:`Obstacle.clear_of` keeps a node clear before it skips the
#: exact query: far above the round-off of a gap (1e-17 m), far below any contact depth.
CLEAR_SLACK = 1e-9

#: The compiled description of an obstacle (:meth:`Obstacle.description`), what the
#: compiled contact rules (:mod:`debspring.contact_set_kernel`) read of it: its kind
#: (0: none, 1: a half-plane, 2: a polyline, 3: another, whose queries stay in Python),
#: offset (m), friction (-), stick_slip (0 / 1); a half-plane's origin (2, m), normal (2),
#: whether it has an ``along`` (0 / 1), along (2), extent (m) and depth (m); a polyline's
#: first row and row count in the chains (positions and velocities) passed beside.
D_KIND, D_OFFSET, D_FRICTION, D_STICK_SLIP = 0, 1, 2, 3
D_ORIGIN, D_NORMAL, D_HAS_ALONG, D_ALONG, D_EXTENT, D_DEPTH = 4, 6, 8, 9, 11, 12
D_START, D_LENGTH = 4, 5
D_SIZE = 13
KIND_NONE, KIND_HALF_PLANE, KIND_POLYLINE, KIND_OTHER = 0, 1, 2, 3


def tangent_of(normal: Array) -> Array:
    """The tangent t = (-n_y, n_x) of unit normals (M, 2)."""
    t = np.empty_like(normal)
    t[:, 0] = -normal[:, 1]
    t[:, 1] = normal[:, 0]
    return t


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
        in the obstacle: a cheap test that lets
        :meth:`debspring.contact.ContactSet.update` skip :meth:`query` (False: unknown,
        query)."""
        return False

    def applies(self, points: Array) -> NDArray[np.bool_]:
        """``query(points).inside``: whether the obstacle applies to each node."""
        return self.query(points).inside

    def description(self) -> Array:
        """The compiled description (D_SIZE,) of the obstacle (the ``D_`` layout above):
        here of a kind whose queries the compiled rules leave to Python."""
        d = np.zeros(D_SIZE)
        d[D_KIND], d[D_OFFSET], d[D_FRICTION] = KIND_OTHER, self.offset, self.friction
        d[D_STICK_SLIP] = float(bool(self.stick_slip))
        return d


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

    def __setattr__(self, name: str, value) -> None:
        # a changed field makes a new description
        self.__dict__.pop("_description", None)
        object.__setattr__(self, name, value)

    def description(self) -> Array:
        """The compiled description (module's ``D_`` layout), made once (a subclass's is
        that of an obstacle the compiled rules do not know)."""
        d = self.__dict__.get("_description")
        if d is None and type(self) is not HalfPlane:
            return Obstacle.description(self)
        if d is None:
            d = Obstacle.description(self)
            d[D_KIND] = KIND_HALF_PLANE
            d[D_ORIGIN:D_ORIGIN + 2], d[D_NORMAL:D_NORMAL + 2] = self.origin, self.normal
            if self.along is not None:
                d[D_HAS_ALONG], d[D_ALONG:D_ALONG + 2] = 1.0, np.asarray(self.along, float)
            d[D_EXTENT], d[D_DEPTH] = self.extent, self.depth
            self.__dict__["_description"] = d
        return d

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
    Compiled by :mod:`debspring.contact_kernels` where numba is available; this is the
    reference.
    """
    if len(chain) > 1:
        compiled = contact_kernels.closest_on_polyline(points, chain)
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

    def description(self) -> Array:
        """The compiled description (module's ``D_`` layout) without its chain rows, which
        the caller sets where it puts the chain (:meth:`chain`); a subclass's, or a
        chain's of one node, is that of an obstacle the compiled rules do not know."""
        d = Obstacle.description(self)
        if type(self) is Polyline and len(self.positions) > 1:
            d[D_KIND] = KIND_POLYLINE
        return d

    def chain(self) -> Array:
        """The node chain's positions and velocities, (2, K, 2) in m and m/s."""
        return np.stack([self.positions, self.velocities])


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
