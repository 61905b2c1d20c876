"""The rows of card-card contacts and the forces of their multipliers (the model is in
:mod:`debspring.coupling`'s docstring: a normal row per contact, along n, or along
n + mu s tau while it slips; a tangential row per sticking contact; the multiplier lambda
of a row with force direction d pushes node i of card a with lambda d and the nodes j, j+1
of card b with -(1 - t) lambda d and -t lambda d; Wriggers 2006, "Computational Contact
Mechanics", sec. 4.3, 5.2 and 9.3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .contact import tangent_of

if TYPE_CHECKING:
    from .coupling import CardContacts

Array = NDArray[np.float64]
Index = NDArray[np.int64]

#: Relative regularisation of the Schur diagonal for rows without compliance.
COMPLIANCE = 1e-9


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
