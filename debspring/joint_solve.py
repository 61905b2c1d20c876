"""The joint Newton solve of cards coupled by contact rows (:mod:`debspring.contact_rows`):
one implicit step of every card that touches another.

Joint Newton. With F_k(x_k, lambda) = r_k(x_k) - gh S_k D_k^T lambda the mass-modified
residual of card k (:class:`~debspring.integrators.StepProblem`) and G(x) = A x - c the
rows, each iteration solves

    J_k dx_k - gh S_k D_k^T dlambda = -F_k,      sum_k A_k dx_k = -G

by the Schur complement on the multipliers (Nocedal & Wright 2006, sec. 16.2): one banded
LU of each J_k with the right-hand sides [-F_k, gh S_k D_k^T], then the small dense system
(sum_k A_k J_k^-1 gh S_k D_k^T + C) dlambda = -G - sum_k A_k J_k^-1 (-F_k). The band of
every card is kept; the coupling costs one back-substitution per row.

Compliance. C holds a contact compliance c (m/N, :data:`debspring.spring.CONTACT_COMPLIANCE`,
1e-7: a contact pressed with 1 N ends 0.1 um deep): a stiff spring in series with each row
(Wriggers 2006, sec. 6.3, the perturbed Lagrangian). Both passes, a's nodes on b's face and
b's on a's, are needed (either card's interior nodes and corners can meet the other's
face), and where two faces lie flat on each other they repeat one another; where faces
fold around each other they nearly contradict. Exact rows make the Schur system singular
there and the multipliers run to 1e6 N; with c they share the load. A node whose part of
the other card's face is already held by its own nodes ("covered",
:func:`debspring.coupling._covered`) gets a row only once it pokes through by more than
``coupling.COVERED_DEPTH``: otherwise the rows of the two passes, each linearised on its
own trial, fight with multipliers of opposite sign and put energy into a pile of cards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from . import newton
from .banded import HALF_BANDWIDTH
from .card_impact import closing_share
from .contact_rows import COMPLIANCE, Rows, _RowPattern, _relative, make_rows
from .integrators import StepProblem

if TYPE_CHECKING:
    from .coupling import CardContacts

Array = NDArray[np.float64]

_GBSV = scipy.linalg.get_lapack_funcs("gbsv", dtype=np.float64)
#: Joint Newton iteration cap; past it the step fails and the scene halves it.
MAX_ITERATIONS = 30


@dataclass
class JointSolution:
    """A converged joint step: the solution ``x`` of each card's problem (by deck index),
    the row multipliers ``force`` (R,) in N, the contact force on each card's nodes
    (N, 2) split into its ``normal`` and ``tangential`` (friction) parts, and the number of
    ``iterations``."""

    x: dict[int, Array]
    force: Array
    normal: dict[int, Array]
    tangential: dict[int, Array]
    iterations: int


def _project_columns(problem: StepProblem, columns: Array) -> Array:
    """S applied to each column (2N, R) of node forces."""
    if not len(problem.held) or not columns.size:
        return columns
    cols = columns.reshape(-1, 2, columns.shape[1]).copy()
    cols[problem.held] = np.einsum("nab,nbr->nar", problem.s_held, cols[problem.held])
    return cols.reshape(columns.shape)


def joint_solve(problems: dict[int, StepProblem], contacts: CardContacts, friction: float,
                thickness: float, max_iterations: int = MAX_ITERATIONS,
                compliance: float = 0.0, start: dict[int, Array] | None = None,
                fixed: dict[int, Array] | None = None,
                closing: float | None = None) -> JointSolution | None:
    """Newton on the end-of-step velocities of the cards in ``problems`` (by deck index)
    together with the multipliers of their contact rows; None when it does not converge
    (the caller halves the step). ``compliance`` (m/N) lets a contact end lambda *
    compliance deep: a stiff spring in series with each row, which keeps the multipliers
    bounded where rows nearly contradict each other (faces folded around each other).
    ``start`` (by deck index) replaces a card's first guess x0 (a warm start from the last
    active-set pass); its tolerance stays the one a cold start would set (see
    :meth:`~debspring.integrators.StepProblem.cold_tolerance`). ``fixed`` maps cards at
    rest (deck indices) to their positions (N, 2), m: partners of infinite mass, whose
    nodes and faces are rows on the moving cards alone. ``closing`` (s): a contact that
    starts deep closes :func:`~debspring.card_impact.closing_share` of its depth."""
    rows = make_rows(contacts, friction)
    cards = sorted(problems)
    mats = {k: _CardRows(problems[k], contacts, rows, k) for k in cards}
    c = _row_targets(problems, contacts, rows, cards, thickness, fixed or {}, closing)
    start = start or {}
    x = {k: np.array(start[k] if k in start else problems[k].x0, float) for k in cards}
    soft = _row_softness(problems, contacts, rows, cards, compliance)
    lam = _first_multipliers(contacts, rows)
    tol: dict[int, float] = {}
    for k in start:
        problems[k].extra = mats[k].force(lam)
        tol[k] = problems[k].cold_tolerance()
    solved = _iterate(problems, mats, cards, x, lam, tol, c, soft, max_iterations)
    if solved is None:
        return None
    lam, it = solved
    normal, tangential = _split_forces(problems, mats, contacts, rows, lam)
    return JointSolution(x, lam, normal, tangential, it)


def _row_targets(problems: dict[int, StepProblem], contacts: CardContacts, rows: Rows,
                 cards: list[int], thickness: float, fixed: dict[int, Array],
                 closing: float | None = None) -> Array:
    """The rows' right-hand sides c (R,), m/s, in A x = c: what the end-of-step velocities
    must give for the gap to close at ``thickness`` along n and for a sticking node to keep
    its start's relative position along tau. Cards at rest (``fixed``) enter with their
    positions at both ends of the step: they do not move."""
    q0 = {**fixed, **{k: problems[k].state.positions for k in cards}}
    qeb = {**fixed, **{k: problems[k].stencil.q_end_base for k in cards}}
    h = problems[cards[0]].dt
    # row values: thickness along n, the start's relative position along tau (stick)
    start = _relative(contacts, rows, q0)
    share = closing_share(h, closing)
    gap = thickness if share >= 1.0 else np.minimum(thickness, start + share * (thickness - start))
    value = np.where(rows.tangential, start, gap)
    return (value - _relative(contacts, rows, qeb)) / h


def _row_softness(problems: dict[int, StepProblem], contacts: CardContacts, rows: Rows,
                  cards: list[int], compliance: float) -> Array:
    """The contact ``compliance`` (m/N) of each row in the rows' velocity units (gap error
    = compliance * lambda), by the scheme of the row's moving side: a's, or b's where a is
    at rest (a card at rest has no scheme of its own)."""
    h = problems[cards[0]].dt
    last_card = max(int(contacts.a.max(initial=0)), int(contacts.b.max(initial=0)), cards[-1])
    beta_of = np.zeros(last_card + 1)
    moving = np.zeros(last_card + 1, bool)
    for k in cards:
        beta_of[k], moving[k] = problems[k].stencil.beta_end, True
    mover = np.where(moving[contacts.a], contacts.a, contacts.b)[rows.contact]
    return compliance / (beta_of[mover] * h)


def _first_multipliers(contacts: CardContacts, rows: Rows) -> Array:
    """The multipliers (R,), N, the iterations start from: the contacts' last ones (a
    tensile normal one as 0), a warm start near the answer where the contacts persist."""
    lam = np.zeros(len(rows.contact))
    c_idx = rows.contact
    lam[~rows.tangential] = np.maximum(contacts.force_n, 0.0)
    lam[rows.tangential] = contacts.force_t[c_idx[rows.tangential]]
    return lam


def _iterate(problems: dict[int, StepProblem], mats: dict, cards: list[int],
             x: dict[int, Array], lam: Array, tol: dict[int, float], c: Array, soft: Array,
             max_iterations: int) -> tuple[Array, int] | None:
    """The joint Newton iterations from ``x`` (updated in place) and ``lam``: the converged
    multipliers and the iteration count, or None where a residual is not finite, a card's
    Jacobian is singular or the cap ``max_iterations`` is reached. Converged: every card
    within its tolerance (``tol``, by card, filled in from each card's first residual where
    missing) or at its round-off floor, and the rows' residual G at round-off of the
    velocities."""
    last: dict[int, float] = {}
    for it in range(max_iterations + 1):
        linearised = _linearise(problems, mats, cards, x, lam, tol)
        if linearised is None:
            return None
        lin, ratio, done = linearised
        g = soft * lam - c
        for k in cards:
            g[mats[k].own] += mats[k].A @ x[k]
        v_scale = max(float(np.abs(x[k]).max()) for k in cards)
        # within 100 tol and no longer falling: the round-off floor (see newton.STAGNATION)
        stalled = it >= 2 and all(ratio[k] <= 100.0 and ratio[k] > newton.STAGNATION * last[k]
                                  for k in cards)
        last = ratio
        if (done or stalled) and float(np.abs(g).max(initial=0.0)) <= 1e-9 * max(v_scale, 1e-6):
            return lam, it
        if it == max_iterations:
            return None
        dlam = _newton_step(mats, cards, lin, g, soft, x)
        if dlam is None:
            return None
        lam = lam + dlam
    return None


def _linearise(problems: dict[int, StepProblem], mats: dict, cards: list[int],
               x: dict[int, Array], lam: Array, tol: dict[int, float]
               ) -> tuple[dict, dict[int, float], bool] | None:
    """Every card's residual and band Jacobian at ``x`` under the contact forces of
    ``lam`` (each problem keeps them as its extra force), with each card's residual over
    its tolerance and whether all are within it; None where a residual is not finite. A
    card missing from ``tol`` gets the tolerance its first residual sets."""
    lin, ratio = {}, {}
    done = True
    for k in cards:
        p = problems[k]
        p.extra = mats[k].force(lam)
        r, ab = p.linearise(x[k])
        norm = float(np.abs(r * p.scale).max())
        if not np.isfinite(norm):
            return None
        if k not in tol:
            tol[k] = p.tolerance(norm)
        done &= norm <= tol[k]
        lin[k] = (r, ab)
        ratio[k] = norm / tol[k]
    return lin, ratio, done


def _newton_step(mats: dict, cards: list[int], lin: dict, g: Array, soft: Array,
                 x: dict[int, Array], diagonal: list | None = None) -> Array | None:
    """One joint Newton step: each card's velocity update by back-substitution through
    its band Jacobian, the multipliers' from their Schur complement H = sum_k A_k J_k^-1
    gh P_k D_k^T + soft (Wriggers 2006, sec. 6.3), regularised by COMPLIANCE of its largest
    diagonal entry. Updates ``x`` in place; returns the multipliers' update, or None where
    a card's Jacobian is singular. ``diagonal``, where given, receives H's diagonal (R,),
    (m/s)/N: how far each row moves per newton of its multiplier."""
    n_rows = len(g)
    H = np.zeros((n_rows, n_rows))
    rhs = -g.copy()
    sol = {}
    for k in cards:
        m = mats[k]
        s = m.back_substitute(*lin[k])
        if s is None:
            return None
        sol[k] = s
        H[m.block] += m.A @ s[:, 1:]
        rhs[m.own] -= m.A @ s[:, 0]
    diag = np.abs(H.diagonal())
    if diagonal is not None:
        diagonal[:] = [diag]
    H.flat[::n_rows + 1] += soft + COMPLIANCE * max(float(diag.max(initial=0.0)), 1e-300)
    dlam = np.linalg.solve(H, rhs) if n_rows else rhs
    for k in cards:
        x[k] = x[k] + sol[k][:, 0] + sol[k][:, 1:] @ dlam[mats[k].own]
    return dlam


def _split_forces(problems: dict[int, StepProblem], mats: dict, contacts: CardContacts,
                  rows: Rows, lam: Array) -> tuple[dict[int, Array], dict[int, Array]]:
    """The contact force (N, 2), N, of the multipliers ``lam`` on each card, split into
    its normal and tangential parts; each card's problem keeps the whole as its extra
    force."""
    n_rows = len(rows.contact)
    dn = np.where(rows.tangential[:, None], 0.0,
                  contacts.normal[rows.contact] if n_rows else rows.d)
    normal, tangential = {}, {}
    for k, m in mats.items():
        on = m.own
        full = m.force(lam)
        nf = (m.pattern.matrix(dn[on]).T @ lam[on]).reshape(-1, 2)
        normal[k], tangential[k] = nf, full - nf
        problems[k].extra = full
    return normal, tangential


class _CardRows:
    """One card's part of a joint solve (:func:`joint_solve`): its own rows ``own`` (a
    pile of cards has many rows, each on two cards: the row matrices, back-substitutions
    and Schur blocks stay the size of one card's rows), the row matrix ``A`` on its
    end-of-step velocities, the force directions ``D`` and the right-hand sides
    gh S D^T of its multipliers, all fixed over the Newton iterations."""

    def __init__(self, p: StepProblem, contacts: CardContacts, rows: Rows, k: int) -> None:
        n = p.system.beam.n_nodes
        self.own = own = np.flatnonzero((contacts.a[rows.contact] == k)
                                        | (contacts.b[rows.contact] == k))
        mine = rows.take(own)
        self.pattern = _RowPattern(contacts, mine, k, n)
        self.A = self.pattern.matrix(mine.e, p.stencil.beta_end)
        self.D = self.pattern.matrix(mine.d)
        # the card's block of the Schur matrix (the whole of it where every row is its own)
        self.block = slice(None) if len(own) == len(rows.contact) else np.ix_(own, own)
        # [-r | gh S D^T] in LAPACK's column order: column 0 is set at each iteration
        self._rhs = np.zeros((2 * n, len(own) + 1), order="F")
        self._rhs[:, 1:] = _project_columns(p, p.gh * self.D.T)

    def force(self, lam: Array) -> Array:
        """The contact force (N, 2), N, of the multipliers ``lam`` (all rows) on the card."""
        return (self.D.T @ lam[self.own]).reshape(-1, 2)

    def back_substitute(self, r: Array, ab: Array) -> Array | None:
        """J^-1 [-r | gh S D^T] (2N, 1 + R_k) from the banded Jacobian ``ab`` (gbsv
        storage, overwritten) and the residual ``r``; None where the LU fails."""
        b = self._rhs.copy(order="F")
        b[:, 0] = -r
        _, _, s, info = _GBSV(HALF_BANDWIDTH, HALF_BANDWIDTH, ab, b, overwrite_ab=1,
                              overwrite_b=1)
        if info != 0 or not np.isfinite(s).all():
            return None
        return s
