"""The plastic impact of card-card contacts at the start of a step.

Before a joint step, every card-card contact that approaches gets equal and opposite
impulses that cancel its approach (Moreau 1988): the step's rows then only close the gap
that is left, and the impact's kinetic energy is booked as contact dissipation. It is a
small velocity-level problem of its own, an active set over the rows' impulses (only
compressive ones act), kept apart from the rows' detection and rules in
:mod:`debspring.coupling`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from . import card_impact_kernel
from .contact_rows import COMPLIANCE, Rows, _difference, _relative, _row_matrix, make_rows

if TYPE_CHECKING:
    from .coupling import CardContacts

Array = NDArray[np.float64]
Index = NDArray[np.int64]


def closing_share(dt: float, closing: float | None) -> float:
    """The share (-) of a contact's start depth that a step of ``dt`` (s) closes: all of
    it, or ``dt / closing`` in a sub-step of a halved step whose whole is ``closing`` s.
    A depth closed within the sub-step would leave at depth / dt, ever faster the finer
    the step: at the smallest step (1/64 of 1 ms) 5 um gave a card 1e-2 J."""
    if closing is None or dt >= closing:
        return 1.0
    return dt / closing


def plastic_reset(velocities: dict[int, Array], weights: dict[int, Array],
                  contacts: CardContacts, positions: dict[int, Array], thickness: float,
                  dt: float, fixed=(), impulse: Array | None = None,
                  closing: float | None = None) -> dict[int, Array]:
    """Start-of-step velocities with the approach of every contact cancelled by equal and
    opposite impulses: the relative normal velocity becomes -gap/dt (the step then closes
    the gap exactly), a perfectly plastic impact (Moreau 1988). Only compressive impulses
    are applied. ``weights`` are each card's modified inverse masses W = S/m (N, 2, 2) in
    1/kg, so a node the hand or the ground holds is not moved along its constraint.
    ``fixed`` are cards at rest (deck indices, in ``positions``): still, of infinite mass.
    ``impulse`` (m,), when given, receives each contact's normal impulse, N s.
    ``closing`` (s): a contact that starts deep closes :func:`closing_share` of its depth."""
    out = {k: v.copy() for k, v in velocities.items()}
    if impulse is not None:
        impulse[:] = 0.0
    if not len(contacts):
        return out
    share = closing_share(dt, closing)
    compiled = card_impact_kernel.reset(velocities, weights, contacts, positions, thickness, dt,
                                        fixed, share, COMPLIANCE)
    if compiled is not None:
        reset, p = compiled
        if impulse is not None:
            impulse[:] = p
        return reset
    rows = make_rows(contacts, 0.0)
    gap = _relative(contacts, rows, positions) - thickness
    if share < 1.0:
        gap = np.where(gap < 0.0, share * gap, gap)
    target = -gap / dt
    cards = sorted(velocities)
    velocities = {**velocities, **{k: np.zeros_like(positions[k]) for k in fixed}}
    # what every pass below reads, once: the relative velocity of each row's points, and
    # each card's own rows (a pile has many rows, each on two cards) with their matrix
    approach = np.einsum("ra,ra->r", rows.e, _difference(contacts, rows.contact, velocities))
    full = _rows_by_card(contacts, rows, cards, velocities)
    found = _impulses(full, weights, velocities, cards, target, approach)
    if found is None:
        return out
    idx, mats, p = found
    for k in cards:
        own, WDt = mats[k]
        out[k] = velocities[k] + (WDt @ p[own]).reshape(-1, 2)
    if impulse is not None:
        impulse[rows.contact[idx]] = p
    return out


def _rows_by_card(contacts: CardContacts, rows: Rows, cards: list[int],
                  velocities: dict[int, Array]) -> dict[int, tuple[Index, Array]]:
    """Each card's own rows (indices among ``rows``) and their matrix on its node
    velocities: a pile has many rows, each on two cards, and every active-set pass of
    :func:`_impulses` takes its rows from these instead of building them again."""
    ca, cb = contacts.a[rows.contact], contacts.b[rows.contact]
    full = {}
    for k in cards:
        own = np.flatnonzero((ca == k) | (cb == k))
        full[k] = (own, _row_matrix(contacts, rows.take(own), rows.e[own], k, len(velocities[k])))
    return full


def _impulses(full: dict[int, tuple[Index, Array]], weights: dict[int, Array],
              velocities: dict[int, Array], cards: list[int], target: Array, approach: Array
              ) -> tuple[Index, dict, Array] | None:
    """The compressive impulses that bring each row's ``approach`` velocity to its
    ``target``, by an active set: a row whose impulse comes out tensile, or that neither
    card can move along, leaves and the rest are solved again (at most four passes).
    Returns the active rows, each card's (own rows among them, W D^T) and the impulses
    (N s); None where no row is left or the passes run out."""
    active = np.ones(len(target), bool)
    for _ in range(4):
        idx = np.flatnonzero(active)
        if not idx.size:
            return None
        mats, H = _impulse_matrix(full, weights, velocities, cards, active, idx)
        p = _solve_active(H, target[active] - approach[active], active, idx)
        if p is None:
            continue
        if (p >= 0.0).all():
            return idx, mats, p
        active[idx[p < 0.0]] = False
    return None


def _impulse_matrix(full: dict[int, tuple[Index, Array]], weights: dict[int, Array],
                    velocities: dict[int, Array], cards: list[int], active: NDArray[np.bool_],
                    idx: Index) -> tuple[dict, Array]:
    """The Delassus matrix H = sum_k A_k W_k A_k^T of the ``active`` rows (``idx``) and each
    card's (own rows among them, W D^T): built card by card, each on its own rows only."""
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
    return mats, H


def _solve_active(H: Array, rhs: Array, active: NDArray[np.bool_], idx: Index) -> Array | None:
    """The impulses H p = ``rhs`` (H regularised by COMPLIANCE of its largest diagonal
    entry, in place); None, with the rows dropped from ``active``, where a row's diagonal
    entry vanishes: neither side can move along it (the hand or the ground holds both),
    and the system would be singular."""
    diag = H.diagonal().copy()
    biggest = float(diag.max())
    stuck = diag <= 1e-12 * max(biggest, 0.0)
    if stuck.any():
        active[idx[stuck]] = False
        return None
    H.flat[::len(rhs) + 1] += COMPLIANCE * biggest
    return np.linalg.solve(H, rhs)
