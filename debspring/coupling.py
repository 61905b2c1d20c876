"""Two-way card-card contact: one implicit step of every card that touches another.

A card's own constraints (fingers, thumb roller, ground, thumb, frozen stack) are obstacles
with a prescribed motion, enforced by mass modification inside its own banded Newton solve
(:mod:`debspring.constraints`). Two cards pushing on each other cannot be written that
way: each moves the other. Their contact is a constraint between the unknowns of both, so
the touching cards are stepped together, with Lagrange multipliers.

Rows. A contact holds node i of card a against the segment (j, j+1) of card b at the
parameter t of the closest point, along the unit normal n of that segment on the side the
node came from (the side is kept from the contact's first step, so a node that went
through the card in one step is pushed back, not out of the far face). With each card's
own scheme, q1 = q_end_base + beta_end h v1, the end-of-step gap is linear in the
end-of-step velocities, and the row

    n . (q1_a[i] - (1 - t) q1_b[j] - t q1_b[j+1]) = thickness

puts the node exactly on the other card's face at the end of the step (node-to-segment
contact, Wriggers 2006, "Computational Contact Mechanics", sec. 4.3 and 9.3).

Friction (Coulomb, coefficient mu), exact stick and slip: a sticking contact has a second
row along the tangent tau, tau . (relative displacement over the step) = 0 (the node keeps
its material point on b); a slipping one has no tangential row and its normal multiplier
acts along n + mu s tau, the friction force mu lambda_n opposing the slip s. After each
solve a stick turns to slip where |lambda_t| > mu lambda_n, and a slip to stick where
the force it assumed would drive the slip instead of resisting it (the active-set form of
Coulomb's law; Alart & Curnier 1991, Wriggers 2006 sec. 5.2).

Forces. The multiplier lambda (N) of a row with force direction d pushes node i of a with
lambda d and the nodes j, j+1 of b with -(1 - t) lambda d and -t lambda d: equal and
opposite, so the joint step conserves linear momentum.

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
the other card's face is already held by its own nodes ("covered", :func:`_covered`)
gets a row only once it pokes through by more than COVERED_DEPTH: otherwise the rows of
the two passes, each linearised on its own trial, fight with multipliers of opposite
sign and put energy into a pile of cards.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from . import kernels, newton
from .banded import HALF_BANDWIDTH
from .contact import CONE_TOLERANCE, closest_on_polyline, tangent_of
from .integrators import StepProblem

Array = NDArray[np.float64]
Index = NDArray[np.int64]

_GBSV = scipy.linalg.get_lapack_funcs("gbsv", dtype=np.float64)
#: Depth (m) a covered node (see _covered) may reach before it gets a row of its own:
#: where its card bends toward the other between the covering nodes.
COVERED_DEPTH = 2e-6
#: How close (fraction of a segment) a closest point must be to a node for a contact to
#: count as a node-to-node touch (see _mirrored).
NODE_TOUCH = 0.1
#: Relative regularisation of the Schur diagonal for rows without compliance.
COMPLIANCE = 1e-9
#: Depth (m) a node must reach inside another card to join it as a contact. Two faces
#: lying flat on each other rest at the contact distance to round-off, and at a depth of
#: 1e-12 m their free nodes flickered in and out from pass to pass (new contacts, pulled
#: at once, let go); 1e-7 m is 1/50 of the depth a step may end with (CONTACT_TOLERANCE
#: in :mod:`debspring.spring`) and 1/100 of what the scene allows.
JOIN_DEPTH = 1e-7
#: Joint Newton iteration cap; past it the step fails and the scene halves it.
MAX_ITERATIONS = 30


@dataclass
class CardContacts:
    """Active card-card contacts, one entry per (node i of card a, card b).

    ``a``, ``b``: deck indices of the cards; ``node``: i; ``segment``, ``weight``: j and t
    of the closest point on b; ``normal`` (m, 2) on the node's side; ``side`` (m,) +-1 the
    node's side of b's segment left normal; ``stick`` (m,) bool; ``slip`` (m,) +-1 the
    direction along tau of the friction force on a when slipping; ``force_n``,
    ``force_t`` (m,) the last multipliers, N; ``fresh`` (m,) joined in this step;
    ``switches`` (m,) stick/slip changes in this step.
    """

    a: Index
    node: Index
    b: Index
    segment: Index
    weight: Array
    normal: Array
    side: Array
    stick: NDArray[np.bool_]
    slip: Array
    force_n: Array
    force_t: Array
    fresh: NDArray[np.bool_]
    switches: Index

    @classmethod
    def empty(cls) -> CardContacts:
        i, f = np.zeros(0, np.int64), np.zeros(0)
        return cls(i, i, i, i, f, np.zeros((0, 2)), f, np.zeros(0, bool), f, f, f,
                   np.zeros(0, bool), i)

    def __len__(self) -> int:
        return len(self.a)

    def take(self, mask) -> CardContacts:
        """The contacts where ``mask`` (bool or index array) selects (copies)."""
        mask = np.asarray(mask)
        d = self.__dict__
        return CardContacts(*[d[name][mask] for name in _CONTACT_FIELDS])

    def join(self, other: CardContacts) -> CardContacts:
        """These contacts followed by ``other``."""
        d, e = self.__dict__, other.__dict__
        return CardContacts(*[np.concatenate([d[name], e[name]]) for name in _CONTACT_FIELDS])

    def involving(self, cards) -> NDArray[np.bool_]:
        """Contacts whose both cards are in ``cards``."""
        c = np.asarray(sorted(cards))
        return np.isin(self.a, c) & np.isin(self.b, c)


#: The fields of CardContacts, in order (dataclasses.fields costs more than a take).
_CONTACT_FIELDS = tuple(f.name for f in fields(CardContacts))


def _left_normals(chain: Array, segment: Index) -> Array:
    seg = chain[segment + 1] - chain[segment]
    left = np.empty_like(seg)
    left[:, 0], left[:, 1] = -seg[:, 1], seg[:, 0]
    return left / np.sqrt(np.einsum("ma,ma->m", left, left))[:, None]


def _normals(chain: Array, points: Array, closest: Array, segment: Index, side: Array) -> Array:
    """Contact normals: over the face, the segment's normal on the node's ``side``; past
    an end of the card, the direction from the end (the rounded edge of the capsule)."""
    normal = side[:, None] * _left_normals(chain, segment)
    cap = ~_inside(chain, points, segment)
    if cap.any():
        rel = points[cap] - closest[cap]
        dist = np.linalg.norm(rel, axis=1, keepdims=True)
        normal[cap] = np.where(dist > 1e-12, rel / np.where(dist > 0, dist, 1.0), normal[cap])
    return normal


def _inside(chain: Array, points: Array, segment: Index) -> NDArray[np.bool_]:
    """Whether each point projects onto the chain and not past one of its two ends (a
    node beyond the end of a card is not over its face)."""
    n = len(chain)
    d0 = chain[1] - chain[0]
    d1 = chain[-1] - chain[-2]
    past_start = (segment == 0) & (np.einsum("ma,a->m", points - chain[0], d0) < 0.0)
    past_end = (segment == n - 2) & (np.einsum("ma,a->m", points - chain[-1], d1) > 0.0)
    return ~(past_start | past_end)


def refresh(contacts: CardContacts, positions: dict[int, Array],
            thickness: float | None = None) -> CardContacts:
    """Closest points and normals of the persisting contacts at the start of a step
    (positions by deck index, (N, 2) in m). Multipliers and stick/slip are kept.

    The side is kept where the node is within half the ``thickness`` (m) of the other
    card's mid-line, or past its end: there a node pushed through may sit on the far
    side. Over the face and further out the node is where the last step's rows put it,
    on its own side, and the side is taken from where it is: a contact that began at
    the rounded end of a card (where the side of the end segment's line says nothing)
    and slid onto its face would otherwise hold the node against the far face, and the
    rows of the two cards then fight with growing multipliers until the cards cross.
    None keeps every side."""
    if not len(contacts):
        return contacts
    out = contacts.take(np.arange(len(contacts)))
    for a, b in set(zip(out.a.tolist(), out.b.tolist())):
        m = np.flatnonzero((out.a == a) & (out.b == b))
        pts = positions[a][out.node[m]]
        chain = positions[b]
        dist, closest, j, t = closest_on_polyline(pts, chain)
        out.segment[m], out.weight[m] = j, t
        if thickness is not None:
            clear = (dist > 0.5 * thickness) & _inside(chain, pts, j)
            now = np.sign(np.einsum("ma,ma->m", pts - closest, _left_normals(chain, j)))
            out.side[m] = np.where(clear & (now != 0.0), now, out.side[m])
        out.normal[m] = _normals(chain, pts, closest, j, out.side[m])
    out.fresh[:] = False
    out.switches[:] = 0
    return out


def _covered(a: int, b: int, segment: Index, n_nodes: int, existing: CardContacts) -> NDArray[np.bool_]:
    """Nodes i of a whose closest segment (k, k+1) of b has both its nodes in contact with
    a on segments next to i: b's face there is already held against a's, and a row of i
    on b would repeat those rows (a full two-pass node-to-segment contact of two flat
    faces over-constrains them, Wriggers 2006 sec. 9.3). Where the faces cross at an angle
    the node at the crossing is not covered."""
    back = (existing.a == b) & (existing.b == a)
    out = np.zeros(len(segment), bool)
    if not back.any():
        return out
    held = np.zeros((int(existing.node[back].max()) + 2, n_nodes + 1), bool)
    s = existing.segment[back]
    held[existing.node[back], s] = True          # b's node on a, next to a's nodes s, s+1
    held[existing.node[back], s + 1] = True
    ok = segment + 1 < held.shape[0]
    i = np.arange(len(segment))
    out[ok] = held[segment[ok], i[ok]] & held[segment[ok] + 1, i[ok]]
    return out


def _mirrored(a: int, b: int, nodes: Index, segment: Index, weight: Array,
              existing: CardContacts) -> NDArray[np.bool_]:
    """Candidates (node i of a, closest point at t on b's segment j) that meet b next to
    its node m = j + round(t), where b's node m is already in contact with a next to i:
    one node-to-node touch (two corners, or a corner on a node) that the other pass holds.
    Two rows for it, each along the other card's segment normal, disagree in direction,
    and their multipliers grow large and opposite (energy out of nothing) instead of
    sharing the load; such a node gets its own row only once it pokes through by more
    than COVERED_DEPTH, where the other row does not hold it (cards meeting at an angle)."""
    back = (existing.a == b) & (existing.b == a)
    if not back.any():
        return np.zeros(len(nodes), bool)
    w_back = existing.weight[back]
    at_node = np.abs(w_back - np.rint(w_back)) <= NODE_TOUCH
    theirs = set(zip(existing.node[back][at_node].tolist(),
                     (existing.segment[back] + np.rint(w_back).astype(np.int64))[at_node].tolist()))
    near = segment + np.rint(weight).astype(np.int64)
    close = np.abs(weight - np.rint(weight)) <= NODE_TOUCH
    return close & np.array([(m, i) in theirs for i, m in zip(nodes.tolist(), near.tolist())], bool)


def _candidates_numpy(pts1: Array, q0a: Array, chain1: Array, chain0: Array, thickness: float
                      ) -> tuple[NDArray[np.bool_], Index, Array, Array, Array, Array]:
    """The nodes of card a that may touch card b in a step, and their contact geometry:
    ``pts1``, ``q0a`` a's nodes at the end and start of the step, ``chain1``, ``chain0``
    b's (N, 2), m. Near: closer to b's face at the end than 4 thicknesses plus the node's
    and b's motion over the step. For those, the closest segment j and parameter t, the
    side of b the node started on (+-1, by b's start configuration), the normal on that
    side (past an end of b, the direction from the end: the capsule's rounded edge) and
    the gap (m) to b's face less ``thickness``; elsewhere side, normal and gap are 0.
    Compiled in :func:`debspring.kernels.contact_candidates`; this is the reference."""
    dist, _, j, t = closest_on_polyline(pts1, chain1)
    near = dist < thickness * 4.0 + np.linalg.norm(pts1 - q0a, axis=1) + \
        np.max(np.linalg.norm(chain1 - chain0, axis=1))
    m = len(pts1)
    side, normal, gap = np.zeros(m), np.zeros((m, 2)), np.zeros(m)
    idx = np.flatnonzero(near)
    if idx.size:
        ji, ti = j[idx], t[idx]
        p0 = (1.0 - ti)[:, None] * chain0[ji] + ti[:, None] * chain0[ji + 1]
        s = np.sign(np.einsum("ma,ma->m", q0a[idx] - p0, _left_normals(chain0, ji)))
        s[s == 0.0] = 1.0
        p1 = (1.0 - ti)[:, None] * chain1[ji] + ti[:, None] * chain1[ji + 1]
        side[idx] = s
        normal[idx] = _normals(chain1, pts1[idx], p1, ji, s)
        gap[idx] = np.einsum("ma,ma->m", pts1[idx] - p1, normal[idx]) - thickness
    return near, j, t, side, normal, gap


def detect(a: int, b: int, q0: dict[int, Array], q1: dict[int, Array], thickness: float,
           existing: CardContacts, tolerance: float = JOIN_DEPTH) -> CardContacts:
    """New contacts of the nodes of card a with card b: the nodes whose end-of-step
    position q1 lies closer than ``thickness`` (m) to b's face on the side of b where the
    node was at the start (q0), or beyond it, and which are not in contact yet. Both
    passes (a on b, b on a) are made: a card's interior nodes as well as its corners can
    meet the other's face; the rows this repeats where two faces lie flat on each other
    are shared through the contact compliance (:func:`joint_solve`)."""
    cand = kernels.contact_candidates(q1[a], q0[a], q1[b], q0[b], thickness)
    if cand is None:
        cand = _candidates_numpy(q1[a], q0[a], q1[b], q0[b], thickness)
    near, j, t, side, normal, gap = cand
    if not near.any():                 # most pairs of a pile: boxes meet, faces do not
        return CardContacts.empty()
    near[existing.node[(existing.a == a) & (existing.b == b)]] = False
    idx = np.flatnonzero(near)
    if not idx.size:
        return CardContacts.empty()
    # none deep enough to join, covered or not: the covering tests are not needed
    if not np.any(gap[idx] < max(-COVERED_DEPTH, -tolerance)):
        return CardContacts.empty()
    covered = _covered(a, b, j, len(near), existing)
    j, t, side, normal, gap = j[idx], t[idx], side[idx], normal[idx], gap[idx]
    # a covered node joins only where it pokes through between the covering nodes, a
    # mirrored one only where the other pass's row does not hold it
    held = covered[idx] | _mirrored(a, b, idx, j, t, existing)
    hit = gap < np.where(held, -COVERED_DEPTH, -tolerance)
    m = int(hit.sum())
    if not m:
        return CardContacts.empty()
    ones = np.ones(m, np.int64)
    return CardContacts(a * ones, idx[hit], b * ones, j[hit], t[hit], normal[hit], side[hit],
                        np.ones(m, bool), np.ones(m), np.zeros(m), np.zeros(m),
                        np.ones(m, bool), np.zeros(m, np.int64))


@dataclass(frozen=True)
class Rows:
    """Constraint rows of a set of contacts: ``contact`` index of each row, ``tangential``
    (bool), coefficient direction ``e`` (R, 2) and force direction ``d`` (R, 2)."""

    contact: Index
    tangential: NDArray[np.bool_]
    e: Array
    d: Array

    def take(self, select) -> Rows:
        """The rows that ``select`` (bool or index array) picks."""
        return Rows(self.contact[select], self.tangential[select], self.e[select], self.d[select])


def make_rows(contacts: CardContacts, friction: float) -> Rows:
    """A normal row per contact (force along n, or n + mu s tau when slipping) and a
    tangential row per sticking contact (only with friction > 0)."""
    m = len(contacts)
    n = contacts.normal
    tau = tangent_of(n) if m else np.zeros((0, 2))
    stick = contacts.stick & (friction > 0.0)
    slipping = ~stick & (friction > 0.0)
    d_normal = n + (friction * contacts.slip * slipping)[:, None] * tau
    ts = np.flatnonzero(stick)
    return Rows(np.concatenate([np.arange(m), ts]),
                np.concatenate([np.zeros(m, bool), np.ones(len(ts), bool)]),
                np.concatenate([n, tau[ts]]), np.concatenate([d_normal, tau[ts]]))


def _row_matrix(contacts: CardContacts, rows: Rows, direction: Array, card: int, n_nodes: int,
                scale: float = 1.0) -> Array:
    """(R, 2N) matrix of ``direction`` rows on the DOFs of ``card``: +direction at node i
    where the card is a, -(1 - t) and -t times it at j, j + 1 where it is b."""
    return _RowPattern(contacts, rows, card, n_nodes).matrix(direction, scale)


class _RowPattern:
    """Where the rows of ``rows`` act on the DOFs of ``card`` (N nodes), gathered once for
    every row matrix of that card (:func:`_row_matrix`)."""

    def __init__(self, contacts: CardContacts, rows: Rows, card: int, n_nodes: int) -> None:
        c = rows.contact
        self.n_rows, self.n_nodes = len(c), n_nodes
        r = np.arange(len(c))
        self.on_a = contacts.a[c] == card
        self.on_b = on_b = contacts.b[c] == card
        self.ra, self.node = r[self.on_a], contacts.node[c[self.on_a]]
        self.rb, cb = r[on_b], c[on_b]
        self.w = contacts.weight[cb][:, None]
        self.j = contacts.segment[cb]

    def matrix(self, direction: Array, scale: float = 1.0) -> Array:
        """The (R, 2N) matrix of the rows along ``direction`` (R, 2), times ``scale``."""
        out = np.zeros((self.n_rows, self.n_nodes, 2))
        out[self.ra, self.node] += scale * direction[self.on_a]
        # one (row, node) pair per row and side: plain indexing adds without collisions
        d_b, w = direction[self.on_b], self.w
        out[self.rb, self.j] -= scale * (1.0 - w) * d_b
        out[self.rb, self.j + 1] -= scale * w * d_b
        return out.reshape(self.n_rows, 2 * self.n_nodes)


def _relative(contacts: CardContacts, rows: Rows, fields_by_card: dict[int, Array]) -> Array:
    """e_r . (x_a[i] - (1 - t) x_b[j] - t x_b[j + 1]) of a per-node field x of each card
    (by deck index), one value per row (R,); a card without a field counts as x = 0."""
    return np.einsum("ra,ra->r", rows.e, _difference(contacts, rows.contact, fields_by_card))


def _difference(contacts: CardContacts, c: Index, fields_by_card: dict[int, Array]) -> Array:
    """x_a[i] - (1 - t) x_b[j] - t x_b[j + 1] (R, 2) of the contacts ``c`` (see
    :func:`_relative`)."""
    a, b = contacts.a[c], contacts.b[c]
    # the fields of the cards the rows name, end to end, and where each card starts there
    named = [k for k in set(a.tolist()).union(b.tolist()) if k in fields_by_card]
    at = np.empty(max(int(a.max(initial=0)), int(b.max(initial=0))) + 1, np.int64)
    at.fill(-1)
    chunks, n = [], 0
    for k in named:
        at[k], n = n, n + len(fields_by_card[k])
        chunks.append(fields_by_card[k])
    x = np.concatenate(chunks + [np.zeros((2, 2))])     # two zero rows for absent cards
    t = contacts.weight[c][:, None]
    ia = np.where(at[a] >= 0, at[a] + contacts.node[c], n)
    jb = np.where(at[b] >= 0, at[b] + contacts.segment[c], n)
    xa = x[ia]
    xb = (1.0 - t) * x[jb] + t * x[jb + 1]
    return xa - xb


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
                fixed: dict[int, Array] | None = None) -> JointSolution | None:
    """Newton on the end-of-step velocities of the cards in ``problems`` (by deck index)
    together with the multipliers of their contact rows; None when it does not converge
    (the caller halves the step). ``compliance`` (m/N) lets a contact end lambda *
    compliance deep: a stiff spring in series with each row, which keeps the multipliers
    bounded where rows nearly contradict each other (faces folded around each other).
    ``start`` (by deck index) replaces a card's first guess x0 (a warm start from the last
    active-set pass); its tolerance stays the one a cold start would set (see
    :meth:`~debspring.integrators.StepProblem.cold_tolerance`). ``fixed`` maps cards at
    rest (deck indices) to their positions (N, 2), m: partners of infinite mass, whose
    nodes and faces are rows on the moving cards alone."""
    rows = make_rows(contacts, friction)
    n_rows = len(rows.contact)
    cards = sorted(problems)
    fixed = fixed or {}
    q0 = {**fixed, **{k: problems[k].state.positions for k in cards}}
    qeb = {**fixed, **{k: problems[k].stencil.q_end_base for k in cards}}
    mats = {k: _CardRows(problems[k], contacts, rows, k) for k in cards}
    h = problems[cards[0]].dt
    # row values: thickness along n, the start's relative position along tau (stick)
    value = np.where(rows.tangential, _relative(contacts, rows, q0), thickness)
    c = (value - _relative(contacts, rows, qeb)) / h
    start = start or {}
    x = {k: np.array(start[k] if k in start else problems[k].x0, float) for k in cards}
    # the contact compliance, in the rows' velocity units: gap error = compliance * lambda
    # the moving side's scheme (a's, or b's where a is at rest)
    last_card = max(int(contacts.a.max(initial=0)), int(contacts.b.max(initial=0)), cards[-1])
    beta_of = np.zeros(last_card + 1)
    moving = np.zeros(last_card + 1, bool)
    for k in cards:
        beta_of[k], moving[k] = problems[k].stencil.beta_end, True
    mover = np.where(moving[contacts.a], contacts.a, contacts.b)[rows.contact]
    soft = compliance / (beta_of[mover] * h)
    lam = np.zeros(n_rows)
    c_idx = rows.contact
    lam[~rows.tangential] = np.maximum(contacts.force_n, 0.0)
    lam[rows.tangential] = contacts.force_t[c_idx[rows.tangential]]
    tol: dict[int, float] = {}
    for k in start:
        problems[k].extra = mats[k].force(lam)
        tol[k] = problems[k].cold_tolerance()
    last: dict[int, float] = {}
    for it in range(max_iterations + 1):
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
        g = soft * lam - c
        for k in cards:
            g[mats[k].own] += mats[k].A @ x[k]
        v_scale = max(float(np.abs(x[k]).max()) for k in cards)
        # within 100 tol and no longer falling: the round-off floor (see newton.STAGNATION)
        stalled = it >= 2 and all(ratio[k] <= 100.0 and ratio[k] > newton.STAGNATION * last[k]
                                  for k in cards)
        last = ratio
        if (done or stalled) and float(np.abs(g).max(initial=0.0)) <= 1e-9 * max(v_scale, 1e-6):
            break
        if it == max_iterations:
            return None
        dlam = _newton_step(mats, cards, lin, g, soft, x)
        if dlam is None:
            return None
        lam = lam + dlam
    normal, tangential = _split_forces(problems, mats, contacts, rows, lam)
    return JointSolution(x, lam, normal, tangential, it)


def _newton_step(mats: dict, cards: list[int], lin: dict, g: Array, soft: Array,
                 x: dict[int, Array]) -> Array | None:
    """One joint Newton step: each card's velocity update by back-substitution through
    its band Jacobian, the multipliers' from their Schur complement H = sum_k A_k J_k^-1
    gh P_k D_k^T + soft (Wriggers 2006, sec. 6.3), regularised by COMPLIANCE of its largest
    diagonal entry. Updates ``x`` in place; returns the multipliers' update, or None where
    a card's Jacobian is singular."""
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


def card_forces(contacts: CardContacts, friction: float, card: int, n_nodes: int,
                transmissible: bool = False) -> Array:
    """The contact force (N, 2), N, on each node of ``card`` from the multipliers kept on
    the contacts (:func:`store_forces`).

    ``transmissible``: each contact's force as far as Coulomb's law lets a contact carry
    it, compressive normal force f_n >= 0 and |f_t| <= mu f_n (Coulomb 1785). A sticking
    row whose multiplier lies outside the cone belongs to an active set that is not yet
    consistent (it would slip); the load it shows is not one the contact can pass on.
    """
    rows = make_rows(contacts, friction)
    fn, ft = contacts.force_n, contacts.force_t
    if transmissible:
        fn = np.maximum(fn, 0.0)
        ft = np.clip(ft, -friction * fn, friction * fn)
    lam = np.where(rows.tangential, ft[rows.contact], fn[rows.contact])
    return (_row_matrix(contacts, rows, rows.d, card, n_nodes).T @ lam).reshape(-1, 2)


def store_forces(contacts: CardContacts, friction: float, lam: Array) -> None:
    """Keep the multipliers of a solve on the contacts (normal, and tangential of the
    sticking ones)."""
    # the rows of make_rows: a normal row per contact, then a tangential row per sticking
    # contact (with friction), in contact order
    m = len(contacts)
    contacts.force_n[:] = lam[:m]
    contacts.force_t[:] = 0.0
    if friction > 0.0:
        contacts.force_t[np.flatnonzero(contacts.stick)] = lam[m:]


def plastic_reset(velocities: dict[int, Array], weights: dict[int, Array],
                  contacts: CardContacts, positions: dict[int, Array], thickness: float,
                  dt: float, fixed=(), impulse: Array | None = None) -> dict[int, Array]:
    """Start-of-step velocities with the approach of every contact cancelled by equal and
    opposite impulses: the relative normal velocity becomes -gap/dt (the step then closes
    the gap exactly), a perfectly plastic impact (Moreau 1988). Only compressive impulses
    are applied. ``weights`` are each card's modified inverse masses W = S/m (N, 2, 2) in
    1/kg, so a node the hand or the ground holds is not moved along its constraint.
    ``fixed`` are cards at rest (deck indices, in ``positions``): still, of infinite mass.
    ``impulse`` (m,), when given, receives each contact's normal impulse, N s."""
    out = {k: v.copy() for k, v in velocities.items()}
    if impulse is not None:
        impulse[:] = 0.0
    if not len(contacts):
        return out
    rows = make_rows(contacts, 0.0)
    gap = _relative(contacts, rows, positions) - thickness
    target = -gap / dt
    active = np.ones(len(rows.contact), bool)
    cards = sorted(velocities)
    velocities = {**velocities, **{k: np.zeros_like(positions[k]) for k in fixed}}
    # what every pass below reads, once: the relative velocity of each row's points, and
    # each card's own rows (a pile has many rows, each on two cards) with their matrix
    approach = np.einsum("ra,ra->r", rows.e, _difference(contacts, rows.contact, velocities))
    ca, cb = contacts.a[rows.contact], contacts.b[rows.contact]
    full = {}
    for k in cards:
        own = np.flatnonzero((ca == k) | (cb == k))
        full[k] = (own, _row_matrix(contacts, rows.take(own), rows.e[own], k, len(velocities[k])))
    for _ in range(4):
        idx = np.flatnonzero(active)
        if not idx.size:
            return out
        at = np.full(len(active), -1)
        at[idx] = np.arange(len(idx))       # where each active row sits among them
        mats = {}
        H = np.zeros((len(idx),) * 2)
        for k in cards:
            rows_k, A_k = full[k]
            mine = active[rows_k]
            own, Ak = at[rows_k[mine]], A_k[mine]
            n = len(velocities[k])
            WDt = np.einsum("nab,nbr->nar", weights[k], Ak.T.reshape(n, 2, -1)).reshape(2 * n, -1)
            mats[k] = (own, WDt)
            H[slice(None) if len(own) == len(H) else np.ix_(own, own)] += Ak @ WDt
        diag = H.diagonal().copy()
        biggest = float(diag.max())
        stuck = diag <= 1e-12 * max(biggest, 0.0)
        if stuck.any():
            # neither side can move along this row (the hand or the ground holds both)
            active[idx[stuck]] = False
            continue
        rhs = target[active] - approach[active]
        H.flat[::len(rhs) + 1] += COMPLIANCE * biggest
        p = np.linalg.solve(H, rhs)
        if (p >= 0.0).all():
            for k in cards:
                own, WDt = mats[k]
                out[k] = velocities[k] + (WDt @ p[own]).reshape(-1, 2)
            if impulse is not None:
                impulse[rows.contact[idx]] = p
            return out
        active[idx[p < 0.0]] = False
    return out


def apply_rules(contacts: CardContacts, friction: float, rel_slip: Array,
                let_go: set | None = None) -> tuple[CardContacts, NDArray[np.bool_]]:
    """The active-set rules after a solve: contacts whose normal force turned tensile leave
    (unless they joined in this step), sticks that need more than mu lambda_n slip, slips
    whose friction would drive the slip stick (at most two switches a step). ``rel_slip`` (m,) is the
    relative tangential velocity tau . (v_a - v_b) of each contact over the step, m/s.
    Returns the new contacts and which of the given ones changed (left or switched)."""
    # a contact that joined in this step and is pulled leaves once (its card was stopped
    # short of the other by its own neighbours); joined again, it stays for the step, so
    # the passes end. ``let_go`` keeps (a, node, b) of those that left over the step.
    tensile = contacts.force_n < 0.0
    leave = tensile & ~contacts.fresh
    if let_go is not None and np.any(contacts.fresh & tensile):
        keys = list(zip(contacts.a.tolist(), contacts.node.tolist(), contacts.b.tolist()))
        once = np.array([f and t and key not in let_go
                         for f, t, key in zip(contacts.fresh.tolist(), tensile.tolist(), keys)], bool)
        let_go.update(key for key, o in zip(keys, once.tolist()) if o)
        leave |= once
    changed = leave.copy()
    if friction > 0.0:
        may = contacts.switches < 2
        limit = friction * np.maximum(contacts.force_n, 0.0) * (1.0 + CONE_TOLERANCE)
        to_slip = contacts.stick & (np.abs(contacts.force_t) > limit) & may & ~leave
        contacts.slip[to_slip] = np.sign(contacts.force_t[to_slip])
        to_stick = ~contacts.stick & (contacts.slip * rel_slip > 0.0) & may & ~leave
        contacts.stick[to_slip] = False
        contacts.stick[to_stick] = True
        contacts.switches[to_slip | to_stick] += 1
        changed |= to_slip | to_stick
    return contacts.take(~leave), changed


def relative_velocity(contacts: CardContacts, velocities: dict[int, Array]) -> tuple[Array, Array]:
    """Relative normal and tangential velocity n . (v_a - v_b), tau . (v_a - v_b) of each
    contact (m,), m/s, for a per-node velocity field of every card."""
    m = len(contacts)
    if not m:
        return np.zeros(0), np.zeros(0)
    n = contacts.normal
    dv = _difference(contacts, np.arange(m), velocities)
    return np.einsum("ra,ra->r", n, dv), np.einsum("ra,ra->r", tangent_of(n), dv)


def crossing(p: Array, q: Array) -> bool:
    """Whether the mid-lines of two cards, node chains ``p`` and ``q`` (N, 2) in m, cross:
    a segment of one properly intersects a segment of the other (the signs of the two
    orientation tests differ on both; de Berg et al. 2008, "Computational Geometry",
    sec. 2.1). Node-to-segment contact sees nodes only: two segments that pass through
    each other between their nodes within one step leave every node outside the other
    card, and the rows that later meet the crossed faces contradict each other.
    Compiled by :func:`debspring.kernels.crossing` where numba is available; the NumPy
    form (:func:`_crossing_numpy`) is the reference."""
    compiled = kernels.crossing(p, q)
    if compiled is not None:
        return compiled
    return _crossing_numpy(p, q)


def _crossing_numpy(p: Array, q: Array) -> bool:
    """NumPy reference of :func:`crossing`."""
    a0, a1 = p[:-1, None, :], p[1:, None, :]
    b0, b1 = q[None, :-1, :], q[None, 1:, :]

    def cross(u: Array, v: Array) -> Array:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    ea, eb = a1 - a0, b1 - b0
    s = cross(ea, b0 - a0) * cross(ea, b1 - a0)
    t = cross(eb, a0 - b0) * cross(eb, a1 - b0)
    return bool(np.any((s < 0.0) & (t < 0.0)))


def depth(contacts: CardContacts, positions: dict[int, Array], thickness: float) -> float:
    """Largest depth (m, >= 0) by which a node in contact lies inside the other card: its
    exact distance to the other card's node chain against ``thickness``."""
    worst = 0.0
    for a, b in set(zip(contacts.a.tolist(), contacts.b.tolist())):
        if a not in positions or b not in positions:
            continue
        nodes = contacts.node[(contacts.a == a) & (contacts.b == b)]
        dist = closest_on_polyline(positions[a][nodes], positions[b])[0]
        worst = max(worst, float(np.max(thickness - dist)))
    return worst
