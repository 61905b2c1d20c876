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

The rows and the forces of the multipliers are in :mod:`debspring.contact_rows`, the
joint Newton solve of the cards they couple in :mod:`debspring.joint_solve`, the plastic
impact of the contacts at a step's start in :mod:`debspring.card_impact`, the leave and
stick/slip rules after a solve in :mod:`debspring.card_rules`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from . import contact_geometry_kernel, contact_kernels, detect_kernel
# the rows and the joint solve, where the callers of this module have always found them
from .contact_rows import (COMPLIANCE, Rows, _difference, _relative, _row_matrix,  # noqa: F401
                           card_forces, make_rows, store_forces)
from .joint_solve import MAX_ITERATIONS, JointSolution, joint_solve  # noqa: F401
from .card_impact import plastic_reset  # noqa: F401
# the card-card rules, where the callers of this module have always found them
from .card_rules import apply_rules, relative_velocity, switch_friction  # noqa: F401
from .obstacles import closest_on_polyline

Array = NDArray[np.float64]
Index = NDArray[np.int64]

#: Depth (m) a covered node (see _covered) may reach before it gets a row of its own:
#: where its card bends toward the other between the covering nodes.
COVERED_DEPTH = 2e-6
#: How close (fraction of a segment) a closest point must be to a node for a contact to
#: count as a node-to-node touch (see _mirrored).
NODE_TOUCH = 0.1
#: Depth (m) a node must reach inside another card to join it as a contact. Two faces
#: lying flat on each other rest at the contact distance to round-off, and at a depth of
#: 1e-12 m their free nodes flickered in and out from pass to pass (new contacts, pulled
#: at once, let go); 1e-7 m is 1/50 of the depth a step may end with (CONTACT_TOLERANCE
#: in :mod:`debspring.spring`) and 1/100 of what the scene allows.
JOIN_DEPTH = 1e-7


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
        return CardContacts.concat([self, other])

    @staticmethod
    def concat(parts: list[CardContacts]) -> CardContacts:
        """The contacts of ``parts`` (at least one), one after the other, in one copy."""
        full = [p for p in parts if len(p)]
        if len(full) <= 1:
            # most joins of a step have one side empty (a card in the air has no
            # contacts): a copy of that side costs a fifth of thirteen concatenations
            d = (full or parts)[0].__dict__
            return CardContacts(*[d[name].copy() for name in _CONTACT_FIELDS])
        return CardContacts(*[np.concatenate([p.__dict__[name] for p in full])
                              for name in _CONTACT_FIELDS])

    def involving(self, cards) -> NDArray[np.bool_]:
        """Contacts whose both cards are in ``cards``."""
        c = np.fromiter(cards, np.int64)
        if not len(self) or not len(c):
            return np.zeros(len(self), bool)
        # a table by deck index: np.isin sorts both sides, twice a call
        inside = np.zeros(max(int(self.a.max()), int(self.b.max()), int(c.max())) + 1, bool)
        inside[c] = True
        return inside[self.a] & inside[self.b]


#: The fields of CardContacts, in order (dataclasses.fields costs more than a take).
_CONTACT_FIELDS = tuple(f.name for f in fields(CardContacts))
#: No contacts, what :func:`detect` finds for most pairs: one shared instance (zero-length
#: arrays, nothing to change in them).
_NONE = CardContacts.empty()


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
    out = CardContacts.concat([contacts])       # a copy
    if contact_geometry_kernel.refresh(out, positions, thickness):
        out.fresh[:] = False
        out.switches[:] = 0
        return out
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
    Compiled in :func:`debspring.contact_kernels.contact_candidates`; this is the
    reference."""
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


def may_detect(pairs: list[tuple[int, int]], q0: dict[int, Array], q1: dict[int, Array],
               thickness: float, tolerance: float = JOIN_DEPTH) -> list[tuple[int, int]]:
    """The ordered pairs (a, b) where :func:`detect` may find a new contact: a node of a
    deeper than it lets join in b (the same test as its first, all pairs in one compiled
    call; every pair where numba is absent or the cards differ in node count)."""
    if len(pairs) < 2:
        return pairs
    cards = sorted({k for pair in pairs for k in pair})
    if len({len(q1[k]) for k in cards}) != 1:
        return pairs
    at = {k: i for i, k in enumerate(cards)}
    flags = contact_kernels.deep_pairs(np.array([q1[k] for k in cards]),
                                       np.array([q0[k] for k in cards]),
                                       [at[a] for a, _ in pairs], [at[b] for _, b in pairs],
                                       thickness, max(-COVERED_DEPTH, -tolerance))
    if flags is None:
        return pairs
    return [pair for pair, f in zip(pairs, flags.tolist()) if f]


def detect(a: int, b: int, q0: dict[int, Array], q1: dict[int, Array], thickness: float,
           existing: CardContacts, tolerance: float = JOIN_DEPTH) -> CardContacts:
    """New contacts of the nodes of card a with card b: the nodes whose end-of-step
    position q1 lies closer than ``thickness`` (m) to b's face on the side of b where the
    node was at the start (q0), or beyond it, and which are not in contact yet. Both
    passes (a on b, b on a) are made: a card's interior nodes as well as its corners can
    meet the other's face; the rows this repeats where two faces lie flat on each other
    are shared through the contact compliance (:func:`joint_solve`)."""
    cand = contact_kernels.contact_candidates(q1[a], q0[a], q1[b], q0[b], thickness)
    if cand is None:
        cand = _candidates_numpy(q1[a], q0[a], q1[b], q0[b], thickness)
    near, j, t, side, normal, gap = cand
    # no node deep enough to join, covered or not (gap is 0 where not near): most pairs of
    # a pile, whose boxes meet and faces do not, end here, before the existing contacts
    # are looked up (90 pairs a pass of a pile of twenty cards)
    if not np.any(gap < max(-COVERED_DEPTH, -tolerance)):
        return _NONE
    hit = detect_kernel.join_rules(near, j, t, gap, existing, a, b, max(-COVERED_DEPTH, -tolerance),
                                   tolerance, COVERED_DEPTH, NODE_TOUCH)
    if hit is not None:
        idx = np.flatnonzero(hit)
        return _joining(a, b, idx, j[idx], t[idx], normal[idx], side[idx]) if idx.size else _NONE
    near[existing.node[(existing.a == a) & (existing.b == b)]] = False
    idx = np.flatnonzero(near)
    if not idx.size:
        return _NONE
    if not np.any(gap[idx] < max(-COVERED_DEPTH, -tolerance)):
        return _NONE
    covered = _covered(a, b, j, len(near), existing)
    j, t, side, normal, gap = j[idx], t[idx], side[idx], normal[idx], gap[idx]
    # a covered node joins only where it pokes through between the covering nodes, a
    # mirrored one only where the other pass's row does not hold it
    held = covered[idx] | _mirrored(a, b, idx, j, t, existing)
    hit = gap < np.where(held, -COVERED_DEPTH, -tolerance)
    if not hit.any():
        return _NONE
    return _joining(a, b, idx[hit], j[hit], t[hit], normal[hit], side[hit])


def _joining(a: int, b: int, nodes: Index, segment: Index, weight: Array, normal: Array,
             side: Array) -> CardContacts:
    """New contacts of a's ``nodes`` with b: sticking, fresh, without force yet."""
    m = len(nodes)
    ones = np.ones(m, np.int64)
    return CardContacts(a * ones, nodes, b * ones, segment, weight, normal, side,
                        np.ones(m, bool), np.ones(m), np.zeros(m), np.zeros(m),
                        np.ones(m, bool), np.zeros(m, np.int64))


def crossing(p: Array, q: Array) -> bool:
    """Whether the mid-lines of two cards, node chains ``p`` and ``q`` (N, 2) in m, cross:
    a segment of one properly intersects a segment of the other (the signs of the two
    orientation tests differ on both; de Berg et al. 2008, "Computational Geometry",
    sec. 2.1). Node-to-segment contact sees nodes only: two segments that pass through
    each other between their nodes within one step leave every node outside the other
    card, and the rows that later meet the crossed faces contradict each other.
    Compiled by :func:`debspring.contact_kernels.crossing` where numba is available; the
    NumPy form (:func:`_crossing_numpy`) is the reference."""
    compiled = contact_kernels.crossing(p, q)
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


def depths(contacts: CardContacts, positions: dict[int, Array], thickness: float) -> Array:
    """The depth (m) by which each contact's node lies inside the other card (m,): its
    exact distance to the other card's node chain against ``thickness`` (negative: clear
    of it; 0 where a card has no positions)."""
    compiled = contact_geometry_kernel.depths(contacts, positions, thickness)
    if compiled is not None:
        return compiled
    out = np.zeros(len(contacts))
    for a, b in set(zip(contacts.a.tolist(), contacts.b.tolist())):
        if a not in positions or b not in positions:
            continue
        m = np.flatnonzero((contacts.a == a) & (contacts.b == b))
        out[m] = thickness - closest_on_polyline(positions[a][contacts.node[m]], positions[b])[0]
    return out


def depth(contacts: CardContacts, positions: dict[int, Array], thickness: float) -> float:
    """Largest depth (m, >= 0) by which a node in contact lies inside the other card
    (:func:`depths`)."""
    return max(0.0, float(depths(contacts, positions, thickness).max(initial=0.0)))
