"""The Python side of the compiled books (:mod:`.books_kernel`): a card's step's arrays as
its one kernel, :func:`~debspring.spring.books_kernel._step`, takes them, and its figures
as :class:`~debspring.spring.budget.Books` books them.

A cluster step's card makes one call (``Books.step_terms`` in ``ClusterStep._accept``):
its acceptance checks' terms and its books, which ``ClusterStep._commit`` books only once
the step is accepted; a step of phase I one (``Books.account``), and the watch's
curvature term one without the books.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .. import step_kernel
from ..contact import ContactSet
from ..hand import PDHand
from . import books_kernel

Array = NDArray[np.float64]

_NO_FORCES = np.zeros((0, 0, 2))
_NO_MODES = np.zeros((0, 0), np.int8)
_NO_NORMALS = np.zeros((0, 0, 2))
_NO_HANDS = np.zeros((0, 10))


class Forces(NamedTuple):
    """The forces of a step's books as the kernel takes them: the PD hands' rows
    ``hands`` (H, 10) and the other hand forces ``others`` (M, N, 2), N
    (:func:`hand_terms`), the viscous damping's ``rate``, 1/s, and the obstacles'
    ``friction`` forces (M, N, 2), N."""

    hands: Array
    others: Array
    rate: float
    friction: Array


#: No forces: a call for the checks' terms alone.
NO_FORCES = Forces(_NO_HANDS, _NO_FORCES, 0.0, _NO_FORCES)


def _writable(a: Array) -> Array:
    """:func:`debspring.step_kernel._writable` with the flags read once: a third of a
    call's glue was these checks."""
    flags = a.flags
    if flags.c_contiguous and flags.writeable and a.dtype.type is np.float64:
        return a
    return step_kernel._writable(a)


def contact_arrays(contacts: ContactSet) -> tuple[NDArray[np.int8], Array]:
    """The obstacles' modes (K, N) and held normals (K, N, >= 2) of ``contacts`` in the
    order of its states (its bank, :mod:`debspring.contact_bank`), or empty arrays where
    no node is held (a card in the air)."""
    if not contacts.any_active():       # it brings the bank up to date
        return _NO_MODES, _NO_NORMALS
    return contacts._mode, contacts._fb      # the bank's rows: normals in columns 0, 1


def hand_terms(hand_forces, t: float, point, rows: dict) -> tuple[Array, Array]:
    """The hand forces as the kernel takes them: the PD hands' rows (H, 10) at time ``t``
    (s) (their constants kept in ``rows`` by force), and the other forces evaluated
    (M, N, 2), N, at ``point()``: (t, q, v, masses)."""
    if not hand_forces:
        return _NO_HANDS, _NO_FORCES
    hands, others = [], []
    for f in hand_forces:
        if type(f) is PDHand:
            row = rows.get(id(f))
            if row is None or row[0] is not f:
                row = rows[id(f)] = (f, np.array([[f.node, *f._top, *f._axis, f.target,
                                                   f.feed_forward, f.kp, f.kd, 1.0]]))
            row[1][0, 9] = f.ramp(t)
            hands.append(row[1])
        else:
            others.append(f.evaluate(*point()).force)
    # one hand (the cluster steps'): its row as it is
    hands = _NO_HANDS if not hands else hands[0] if len(hands) == 1 else np.concatenate(hands)
    return hands, (np.array(others, float) if others else _NO_FORCES)


def friction_array(friction_forces) -> Array:
    """The obstacles' friction forces, a list of (N, 2) arrays (N), as one (M, N, 2)."""
    return np.array(friction_forces, float) if friction_forces else _NO_FORCES


def step(consts: Array, q0: Array, q1: Array, v0: Array, v_start: Array, v1: Array,
         impulse: Array, reaction: Array, dt: float, midpoint: bool, invariant: bool,
         contacts: ContactSet | None, forces: Forces | None
         ) -> tuple[float, tuple, float, tuple[float, ...] | None]:
    """:func:`~debspring.spring.books_kernel._step` of a card's step from ``q0`` to ``q1``
    (N, 2), m (``v0`` the card's start velocities, ``v_start`` and ``v1`` the step's, m/s;
    ``impulse`` the start reset's and ``reaction`` the constraints', N; ``dt`` s):
    (the curvature term J, NaN for the midpoint; the obstacle work as
    :meth:`~debspring.spring.budget.Books.obstacle_work` returns it; what the obstacles
    give the card, J; the books: numerical, hand, drag, damping, friction forces' work,
    kinetic, elastic, gravitational, J). ``contacts`` None: no obstacles (zero work, no
    node held); ``forces`` None: no books (None)."""
    w = _writable
    modes, normals = (_NO_MODES, _NO_NORMALS) if contacts is None else contact_arrays(contacts)
    n = len(q1)
    # the outputs made here: an array the kernel returned would be boxed through numba's
    # unpickling of its dtype, a few microseconds
    held, node_normal = np.zeros(n, bool), np.zeros(n)
    book = forces is not None
    f = forces if book else NO_FORCES
    terms = books_kernel._step(
        w(q0), w(q1), w(v0), w(v_start), w(v1), w(impulse), w(reaction), float(dt),
        bool(midpoint), bool(invariant), contacts is not None, modes, normals, book,
        f.hands, f.others, float(f.rate), f.friction, consts, held, node_normal)
    return (terms[0], (terms[1], terms[2], held, node_normal), terms[3],
            terms[4:] if book else None)


def curvature(consts: Array, q0: Array, q1: Array, invariant: bool) -> float:
    """The curvature term (J) of a step from ``q0`` to ``q1`` (N, 2), m
    (:func:`~debspring.spring.books_kernel._curvature`)."""
    q1 = _writable(q1)
    return step(consts, q0, q1, q1, q1, q1, q1, q1, 0.0, False, invariant, None, None)[0]
