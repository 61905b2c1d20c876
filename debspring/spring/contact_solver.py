"""The contact solver's interface: one step of a set of moving cards against their
obstacles and each other, with every contact (floor, thumb, stack, card-card) consistent
at its end.

:class:`ContactSolver` is what the scene steps through (:mod:`debspring.spring.step`).
Its implementations: the paper's, :class:`~debspring.spring.mass_modification.MassModificationContact`
(obstacles by mass modification, card-card contact as rows of one joint Newton solve, the
active sets iterated by :mod:`debspring.spring.passes`), and
:class:`~debspring.spring.semismooth_contact.SemismoothContact` (card-card contact inside
the Newton solve), the default. Here too: the step's outcome, the pass watch, and the
pieces both share (the card-card reset's energy, the pairs of boxes in reach).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np
from numpy.typing import NDArray

from .. import coupling, detect_kernel
from ..system import System
from .budget import Scheme
from .deck import CardState, Trial

Array = NDArray[np.float64]

#: Compliance of card-card contact, m/N: a contact pressed with 1 N ends 1 um deep.
CONTACT_COMPLIANCE = 1e-7
#: Passes of the active sets (obstacles and cards) within one step.
ACTIVE_SET_ITERATIONS = 16


@dataclass
class StepOutcome:
    """A solved step: the trials and systems by deck index, the card-card contacts at its
    end, and the impact loads (N) on still cards by (still card, moving card)."""

    trials: dict[int, Trial]
    systems: dict[int, System]
    links: coupling.CardContacts
    impact: dict[tuple[int, int], Array]


#: Called where another pass follows with the end positions (N, 2), m, and the scheme of
#: the implicit Euler cards (deck index) that the pass re-solved; raises ConvergenceError
#: to stop the passes (the step is halved) where the trial already fails a check that the
#: passes that follow do not change.
Watch = Callable[[dict[int, tuple[Array, Scheme]]], None]


class ContactSolver(Protocol):
    """Steps moving cards with their contacts; raises ConvergenceError to have the step
    halved."""

    def step(self, moving: list[CardState], dt: float, links: coupling.CardContacts,
             fixed: dict[int, Array], may_halve: bool = True,
             watch: Watch | None = None, closing: float | None = None) -> StepOutcome: ...


def reset_energy(masses: Array, v_reset: Array, starts: Array, copied: bool = False) -> float:
    """The kinetic energy change (J) of the card-card plastic reset that took a card's
    start velocities ``starts`` (N, 2), m/s, to ``v_reset`` (masses (N,), kg).
    ``copied``: ``v_reset`` is a copy of ``starts`` (no contact to reset), whose energy is
    then the same sum of the same numbers, taken once."""
    after = np.einsum("n,na,na->", masses, v_reset, v_reset)
    before = after if copied else np.einsum("n,na,na->", masses, starts, starts)
    return 0.5 * float(after - before)


def box_pairs(moving: list[int], positions: dict[int, Array], margin: float,
              fixed=()) -> list[tuple[int, int]]:
    """Ordered pairs (a, b) of moving cards, and of a moving card with a ``fixed`` card,
    whose boxes overlap within ``margin`` (m), every pair at once."""
    others = list(moving) + [k for k in fixed if k not in moving]
    if len(others) < 2:
        return []
    compiled = detect_kernel.box_pairs(moving, positions, margin, fixed)
    if compiled is not None:
        return compiled
    q = [positions[k] for k in others]
    if len({len(p) for p in q}) == 1:        # cards of one node count: one reduction
        stack = np.array(q)
        lo, hi = stack.min(axis=1), stack.max(axis=1)
    else:
        lo = np.array([p.min(axis=0) for p in q])
        hi = np.array([p.max(axis=0) for p in q])
    meet = np.all((lo[:, None] <= hi[None, :] + margin) & (lo[None, :] <= hi[:, None] + margin),
                  axis=2)
    meet[len(moving):] = False                       # pairs start with a moving card
    rows, cols = np.nonzero(np.triu(meet, 1))
    out = []
    for x, y in zip(rows.tolist(), cols.tolist()):
        out += [(others[x], others[y]), (others[y], others[x])]
    return out
