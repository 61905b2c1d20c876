"""The active-set rules of card-card contacts after a solve (:mod:`debspring.coupling`
has the rows they act on): a contact whose normal force turned tensile leaves, a stick
that needs more than mu lambda_n slips, a slip whose friction would drive the slip
sticks (the active-set form of Coulomb's law; Alart & Curnier 1991, Wriggers 2006,
"Computational Contact Mechanics", sec. 5.2). The obstacles' rules are in
:mod:`debspring.contact_rules`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .contact import CONE_TOLERANCE, tangent_of
from .contact_rows import _difference

if TYPE_CHECKING:
    from .coupling import CardContacts

Array = NDArray[np.float64]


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
    changed = leave | switch_friction(contacts, friction, rel_slip, ~leave)
    return contacts.take(~leave), changed


def switch_friction(contacts: CardContacts, friction: float, rel_slip: Array,
                    may: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """Coulomb's rules on the ``contacts`` (where ``may``), in place: sticks that need more
    than mu lambda_n slip, slips whose friction would drive the slip (relative tangential
    velocity ``rel_slip`` (m,), m/s) stick, at most two switches a contact a step.
    Returns which switched."""
    if friction <= 0.0 or not len(contacts):
        return np.zeros(len(contacts), bool)
    may = (contacts.switches < 2) if may is None else may & (contacts.switches < 2)
    limit = friction * np.maximum(contacts.force_n, 0.0) * (1.0 + CONE_TOLERANCE)
    to_slip = contacts.stick & (np.abs(contacts.force_t) > limit) & may
    contacts.slip[to_slip] = np.sign(contacts.force_t[to_slip])
    to_stick = ~contacts.stick & (contacts.slip * rel_slip > 0.0) & may
    contacts.stick[to_slip] = False
    contacts.stick[to_stick] = True
    contacts.switches[to_slip | to_stick] += 1
    return to_slip | to_stick


def relative_velocity(contacts: CardContacts, velocities: dict[int, Array]) -> tuple[Array, Array]:
    """Relative normal and tangential velocity n . (v_a - v_b), tau . (v_a - v_b) of each
    contact (m,), m/s, for a per-node velocity field of every card."""
    m = len(contacts)
    if not m:
        return np.zeros(0), np.zeros(0)
    n = contacts.normal
    dv = _difference(contacts, np.arange(m), velocities)
    return np.einsum("ra,ra->r", n, dv), np.einsum("ra,ra->r", tangent_of(n), dv)
