"""Card-card contact resolved inside the joint Newton solve: a semismooth Newton on the
normal and Coulomb complementarity conditions of every candidate contact.

The joint solve of :mod:`debspring.joint_solve` holds a fixed set of rows: a contact that
turns tensile, a stick that leaves Coulomb's cone or a node that comes through the other
card is only seen after it, and the step is solved again (an active-set pass). Here the
rows of every contact that may close within the step (the candidates: the contacts kept
from the last step and the nodes that come near) are all in the solve, and each Newton
iteration takes the active set that the complementarity functions of Alart & Curnier
(1991) give at the current iterate,

    normal:      lambda_n - max(0, sigma_n) = 0,   sigma_n = lambda_n - rho g_n
    tangential:  lambda_t - proj_[-mu sigma_n+, mu sigma_n+](sigma_t) = 0,
                 sigma_t = lambda_t - rho g_t,

with g the rows' residuals in velocity units (gap rate against the row's target, plus the
contact compliance times lambda) and rho a row's own stiffness 1 / H_rr (H the Schur
matrix of :func:`debspring.joint_solve._newton_step`). A contact with sigma_n <= 0 is
inactive (lambda = 0, no row); an active one sticks (a tangential row) where |sigma_t|
lies within the cone and slips (its normal multiplier acts along n + mu s tau, s the sign
of sigma_t) outside it. Newton's method on these piecewise-smooth equations is the
primal-dual active-set method (Hintermueller, Ito & Kunisch 2002, "The primal-dual active
set strategy as a semismooth Newton method", SIAM J. Optim. 13): on each piece it is the
joint Newton step of :mod:`debspring.joint_solve`, and it has converged once the active
set no longer changes and the pieces' residuals are at their tolerances. A contact that
switched MAX_SWITCHES times keeps its last state (the passes of the active-set solver
cap switches the same way), so the iterations end.

Where numba is present the whole solve, its set-up included, runs in one compiled call
(:mod:`debspring.semismooth_setup_kernel`, with the iterations of
:mod:`debspring.semismooth_kernel`); the Python set-up and iterations here are the
reference (``semismooth_kernel.ENABLED = False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from . import newton, semismooth_kernel, semismooth_setup_kernel
from .card_impact import closing_share
from .contact import CONE_TOLERANCE, tangent_of
from .contact_rows import Rows, _RowPattern
from .integrators import StepProblem
from .joint_solve import (COMPLIANCE, _CardRows, _linearise, _newton_step, _project_columns,
                          _row_softness, _row_targets)

if TYPE_CHECKING:
    from .coupling import CardContacts

Array = NDArray[np.float64]

#: Iteration cap of the semismooth Newton (a few active-set changes, each followed by the
#: joint solve's quadratic convergence); past it the step fails and the scene halves it.
MAX_ITERATIONS = 40
#: Active/inactive or stick/slip switches a contact may make within one solve; then it
#: keeps its state (the solve ends on a consistent piece, or the step is halved).
MAX_SWITCHES = 3


@dataclass
class SemismoothSolution:
    """A converged semismooth step: the solution ``x`` of each card's problem (by deck
    index); per contact (m,) whether it is ``active``, whether it sticks, the direction
    ``slip`` (+-1 along tau) of the friction force on a while it slips, and its normal and
    tangential multipliers ``force_n``, ``force_t`` (N; 0 where inactive, the tangential
    0 where it slips: the friction then rides on the normal row); the contact force on
    each card (N, 2), N, split into ``normal`` and ``tangential`` parts; ``iterations``."""

    x: dict[int, Array]
    active: NDArray[np.bool_]
    stick: NDArray[np.bool_]
    slip: Array
    force_n: Array
    force_t: Array
    normal: dict[int, Array]
    tangential: dict[int, Array]
    iterations: int


@dataclass
class _Piece:
    """The rows of one active set: the active contacts ``idx`` (among all), the rows
    ``at`` (among the candidate rows of :class:`_Rates`: a normal row per active contact,
    then a tangential row per sticking one), each card's part (:class:`_PieceRows`) and
    the rows' targets ``c`` and softness ``soft``."""

    m: int
    idx: NDArray[np.int64]
    at: NDArray[np.int64]
    mats: dict
    c: Array
    soft: Array

    @property
    def tangential(self) -> NDArray[np.bool_]:
        """Which rows are tangential (R,)."""
        return self.at >= self.m

    @property
    def contact(self) -> NDArray[np.int64]:
        """The contact of each row (R,), among all."""
        return np.where(self.at >= self.m, self.at - self.m, self.at)

    def forces(self, lam: Array) -> tuple[dict[int, Array], dict[int, Array]]:
        """The contact force (N, 2), N, of the multipliers ``lam`` on each card, split into
        its normal and tangential (friction) parts."""
        normal, tangential = {}, {}
        for k, rows in self.mats.items():
            full = rows.force(lam)
            normal[k] = (rows.normal_D.T @ lam[rows.own]).reshape(-1, 2)
            tangential[k] = full - normal[k]
        return normal, tangential


def _all_rows(contacts: CardContacts) -> Rows:
    """A normal row (along n) and a tangential row (along tau) of every contact: the rates
    that the complementarity functions read, whatever the active set."""
    m = len(contacts)
    n = contacts.normal
    tau = tangent_of(n) if m else np.zeros((0, 2))
    e = np.concatenate([n, tau])
    return Rows(np.concatenate([np.arange(m), np.arange(m)]),
                np.concatenate([np.zeros(m, bool), np.ones(m, bool)]), e, e)


class _Rates:
    """Every candidate row (a normal row per contact, then a tangential row per contact)
    on each card, built once per solve: its rows ``own`` among them, their matrix ``A`` on
    the card's end-of-step velocities and their force directions ``D`` (N: per unit
    multiplier) on its nodes; the rows' targets ``c`` and softness ``soft`` (2m,). Called
    with an iterate, the rows' rates g = sum_k A_k x_k - c (2m,), m/s, the compliance term
    apart."""

    def __init__(self, problems: dict[int, StepProblem], contacts: CardContacts,
                 thickness: float, fixed: dict[int, Array], closing: float | None,
                 compliance: float) -> None:
        cards = sorted(problems)
        rows = _all_rows(contacts)
        self.m = len(contacts)
        self.cards = {}
        ca, cb = contacts.a[rows.contact], contacts.b[rows.contact]
        for k in cards:
            # each card's own rows only: a pile has many rows, each on two cards
            own = np.flatnonzero((ca == k) | (cb == k))
            at = np.full(2 * self.m, -1)
            at[own] = np.arange(len(own))
            D = _RowPattern(contacts, rows.take(own), k, problems[k].system.beam.n_nodes).matrix(rows.e[own])
            self.cards[k] = (own, at, problems[k].stencil.beta_end * D, D)
        self.c = _row_targets(problems, contacts, rows, cards, thickness, fixed, closing)
        self.soft = _row_softness(problems, contacts, rows, cards, compliance)

    def __call__(self, x: dict[int, Array]) -> Array:
        g = -self.c.copy()
        for k, (own, _, A, _) in self.cards.items():
            g[own] += A @ x[k]
        return g


class _PieceRows(_CardRows):
    """One card's part of a piece (:class:`debspring.joint_solve._CardRows`' interface),
    sliced from the card's candidate rows (:class:`_Rates`) instead of built: the active
    set changes a few times within a solve. ``at`` (R,) are the piece's rows among the
    candidate rows, ``friction_of`` (R,) the friction coefficient times the slip sign that
    a slipping normal row carries along its contact's tangent (0 elsewhere), and
    ``partner`` (R,) that tangent's candidate row."""

    def __init__(self, p: StepProblem, card: tuple, at: NDArray[np.int64], friction_of: Array,
                 partner: NDArray[np.int64], before: _PieceRows | None = None) -> None:
        _, where, A, D = card
        sel = where[at]
        self.own = own = np.flatnonzero(sel >= 0)
        self.block = slice(None) if len(own) == len(at) else np.ix_(own, own)
        # the card's rows as they were (a pile's active set changes on a few cards): only
        # their places among the piece's rows moved
        self.key = (at[own], friction_of[own])
        if before is not None and np.array_equal(before.key[0], self.key[0]) and \
                np.array_equal(before.key[1], self.key[1]):
            self.A, self.D, self.normal_D, self._rhs = before.A, before.D, before.normal_D, before._rhs
            return
        rows = sel[own]
        normal = partner[own] >= 0
        self.A = A[rows]
        # the normal part of the force: along n (tangential rows have none)
        self.normal_D = np.where(normal[:, None], D[rows], 0.0)
        tangent = D[where[np.where(normal, partner[own], at[own])]]
        self.D = D[rows] + friction_of[own][:, None] * tangent
        n = p.system.beam.n_nodes
        self._rhs = np.zeros((2 * n, len(own) + 1), order="F")
        self._rhs[:, 1:] = _project_columns(p, p.gh * self.D.T)


def semismooth_solve(problems: dict[int, StepProblem], contacts: CardContacts, friction: float,
                     thickness: float, compliance: float, active: NDArray[np.bool_],
                     start: dict[int, Array] | None = None,
                     fixed: dict[int, Array] | None = None, closing: float | None = None,
                     pinned: NDArray[np.bool_] | None = None) -> SemismoothSolution | None:
    """The joint step of the cards in ``problems`` (by deck index) with the candidate
    ``contacts``, their active set found within the Newton iterations; None where it does
    not converge (the caller halves the step). ``active`` (m,): the contacts active at the
    start (the others are candidates with no force); ``pinned`` (m,): contacts that stay
    active whatever their multiplier (a node pushed through the other card once already
    within the step). The other arguments are those of
    :func:`debspring.joint_solve.joint_solve`."""
    fixed = fixed or {}
    m = len(contacts)
    cards = sorted(problems)
    pinned = np.zeros(m, bool) if pinned is None else pinned
    start = start or {}
    x = {k: start[k] if k in start else problems[k].x0 for k in cards}
    compiled = semismooth_setup_kernel.solve(
        problems, contacts, friction, thickness, compliance, active, x, start, fixed,
        closing_share(problems[cards[0]].dt, closing), pinned,
        (MAX_ITERATIONS, MAX_SWITCHES, CONE_TOLERANCE, COMPLIANCE))
    if compiled is not None:     # set-up and iterations compiled, the Python solve's steps
        if not compiled[0]:
            return None
        iterations, *state, normal, tangential = compiled[1:]
        return SemismoothSolution(x, *state, normal, tangential, iterations)
    rates = _Rates(problems, contacts, thickness, fixed, closing, compliance)
    state = _State(active | pinned, contacts.stick & active & (friction > 0.0), contacts.slip.copy(),
                   np.where(active, np.maximum(contacts.force_n, 0.0), 0.0),
                   np.where(active & contacts.stick, contacts.force_t, 0.0))
    x = {k: np.array(x[k], float) for k in cards}
    tol = {k: problems[k].cold_tolerance() for k in start}
    compiled = semismooth_kernel.iterate(problems, cards, rates, state, x, tol, friction, pinned,
                                         MAX_ITERATIONS, MAX_SWITCHES, CONE_TOLERANCE,
                                         COMPLIANCE)
    if compiled is None:         # no compiled residual: the iterations in Python
        return _iterate_python(problems, contacts, friction, rates, state, x, tol, pinned)
    converged, iterations, normal, tangential = compiled   # _iterate_python's, step for step
    if not converged:
        return None
    for k in cards:
        problems[k].extra = normal[k] + tangential[k]
    return state.solution(x, normal, tangential, iterations)


def _iterate_python(problems: dict[int, StepProblem], contacts: CardContacts, friction: float,
                    rates: _Rates, state: _State, x: dict[int, Array], tol: dict[int, float],
                    pinned: NDArray[np.bool_]) -> SemismoothSolution | None:
    """The semismooth Newton iterations of :func:`semismooth_solve` from ``x`` (updated in
    place) and ``state``: decide the active set on the rows' rates, solve the joint Newton
    step of that piece, until the set stays and the residuals are at their tolerances
    (the compiled :func:`debspring.semismooth_kernel.iterate` runs the same steps)."""
    cards = sorted(problems)
    m = len(contacts)
    rho: Array | None = None
    piece: _Piece | None = None
    last: dict[int, float] = {}
    for it in range(MAX_ITERATIONS + 1):
        g = rates(x)
        moved = state.decide(g, rates.soft, rho, friction, pinned)
        if piece is None or moved:
            piece = _piece(problems, contacts, state, friction, rates, cards, piece)
        lam = state.multipliers(piece)
        linearised = _linearise(problems, piece.mats, cards, x, lam, tol)
        if linearised is None:
            return None
        lin, ratio, done = linearised
        r = piece.soft * lam - piece.c
        for k in cards:
            r[piece.mats[k].own] += piece.mats[k].A @ x[k]
        v_scale = max(float(np.abs(x[k]).max()) for k in cards)
        stalled = it >= 2 and all(ratio[k] <= 100.0 and ratio[k] > newton.STAGNATION * last[k]
                                  for k in cards)
        last = ratio
        if not moved and (done or stalled) and float(np.abs(r).max(initial=0.0)) <= 1e-9 * max(v_scale, 1e-6):
            normal, tangential = piece.forces(lam)
            for k in cards:
                problems[k].extra = normal[k] + tangential[k]
            return state.solution(x, normal, tangential, it)
        if it == MAX_ITERATIONS:
            return None
        diagonal: list = []
        dlam = _newton_step(piece.mats, cards, lin, r, piece.soft, x, diagonal)
        if dlam is None:
            return None
        state.take(piece, lam + dlam)
        rho = _stiffness(piece, diagonal[0] if diagonal else np.zeros(0), m, rho)
    return None


def _piece(problems, contacts: CardContacts, state: _State, friction: float, rates: _Rates,
           cards: list[int], before: _Piece | None = None) -> _Piece:
    """The rows of the active set of ``state``, in make_rows' order (a normal row per
    active contact, then a tangential row per sticking one); a card whose rows are those
    of the piece ``before`` keeps their matrices."""
    m = len(contacts)
    idx = np.flatnonzero(state.active)
    ts = idx[state.stick[idx]] if friction > 0.0 else idx[:0]
    at = np.concatenate([idx, m + ts])           # among the candidate rows
    partner = np.concatenate([m + idx, np.full(len(ts), -1)])
    slipping = ~state.stick[idx] & (friction > 0.0)
    friction_of = np.concatenate([friction * state.slip[idx] * slipping, np.zeros(len(ts))])
    mats = {k: _PieceRows(problems[k], rates.cards[k], at, friction_of, partner,
                          None if before is None else before.mats[k]) for k in cards}
    return _Piece(m, idx, at, mats, rates.c[at], rates.soft[at])


def _stiffness(piece: _Piece, diagonal: Array, m: int, before: Array | None) -> Array:
    """rho of every contact (m,), N/(m/s): 1 / H_rr of its normal row where it has one,
    else the mean of those (or what it was)."""
    normal = ~piece.tangential
    out = np.empty(m)
    if diagonal.size and normal.any():
        inv = 1.0 / np.maximum(diagonal[normal], 1e-300)
        out[:] = inv.mean()
        out[piece.at[normal]] = inv
        return out
    return before


class _State:
    """The active set and the multipliers of every candidate contact over the
    iterations: ``active``, ``stick``, ``slip`` (m,), normal and tangential multipliers
    ``lam_n``, ``lam_t`` (m,), N, and each contact's switch count."""

    def __init__(self, active, stick, slip, lam_n, lam_t) -> None:
        self.active, self.stick, self.slip = active, stick, slip
        self.lam_n, self.lam_t = lam_n, lam_t
        self.switches = np.zeros(len(active), np.int64)

    def decide(self, g: Array, soft: Array, rho: Array | None, friction: float,
               pinned: NDArray[np.bool_]) -> bool:
        """The active set the complementarity functions give at the rows' rates ``g``
        (2m,); whether it changed. Before the first Newton step (``rho`` None) only
        candidates that the iterate pushes through the other card join (their
        multiplier is 0, so the sign of g decides whatever rho is)."""
        m = len(self.active)
        if not m:
            return False
        g_n = g[:m] + soft[:m] * self.lam_n
        may = self.switches < MAX_SWITCHES
        if rho is None:
            join = ~self.active & (g_n < 0.0) & may
            self.active, self.stick = self.active | join, self.stick | (join & (friction > 0.0))
            self.switches += join
            return bool(join.any())
        sigma_n = self.lam_n - rho * g_n
        active = np.where(may, sigma_n > 0.0, self.active) | pinned
        stick, slip = self.stick.copy(), self.slip.copy()
        if friction > 0.0:
            t = np.where(self.stick, self.lam_t, friction * self.slip * self.lam_n)
            g_t = g[m:] + np.where(self.stick, soft[m:] * self.lam_t, 0.0)
            sigma_t = t - rho * g_t
            radius = friction * np.maximum(sigma_n, 0.0) * (1.0 + CONE_TOLERANCE)
            inside = np.abs(sigma_t) <= radius
            stick = np.where(may, inside, self.stick)
            slip = np.where(may & ~inside & (sigma_t != 0.0), np.sign(sigma_t), self.slip)
            joined = active & ~self.active
            stick = np.where(joined & may, inside | (sigma_t == 0.0), stick)
        stick &= active
        changed = (active != self.active) | (active & ((stick != self.stick)
                                                       | (~stick & (slip != self.slip))))
        # a slip that sticks starts from the friction force it carried
        was_slip = self.active & ~self.stick
        self.lam_t = np.where(active & stick, np.where(was_slip, friction * self.slip * self.lam_n,
                                                       self.lam_t), 0.0)
        self.lam_n = np.where(active, self.lam_n, 0.0)
        self.active, self.stick, self.slip = active, stick, slip
        self.switches += changed
        return bool(changed.any())

    def multipliers(self, piece: _Piece) -> Array:
        """The multipliers of the piece's rows."""
        c = piece.contact
        return np.where(piece.tangential, self.lam_t[c], self.lam_n[c])

    def take(self, piece: _Piece, lam: Array) -> None:
        """Keep the piece's multipliers ``lam`` after a Newton step."""
        c = piece.contact
        t = piece.tangential
        self.lam_n[c[~t]] = lam[~t]
        self.lam_t[c[t]] = lam[t]

    def solution(self, x, normal, tangential, iterations: int) -> SemismoothSolution:
        """The converged solve, with the solution ``x`` and the forces on each card."""
        return SemismoothSolution(x, self.active.copy(), self.stick.copy(), self.slip.copy(),
                                  np.where(self.active, self.lam_n, 0.0),
                                  np.where(self.active & self.stick, self.lam_t, 0.0),
                                  normal, tangential, iterations)
