"""The benchmark problem shared by the scaling and dense-solve measurements: the poker card
clamped at one end and released from rest out of a static tip deflection of 1% of its length.

A released cantilever exercises every part of a Newton iteration (stretch and bend
Hessians, the mass-modified clamp, the banded solve) and its iteration count per step is
steady, so times per iteration do not depend on where in the motion they are taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from debspring import Card, Constraints, State, System, cantilever

#: Initial tip deflection as a fraction of the card length (-).
TIP_FRACTION = 0.01


@dataclass(frozen=True)
class Released:
    """A clamped card at rest in its tip-loaded shape: what an integrator advances."""

    system: System
    state: State
    constraints: Constraints
    tip_load: float


def released_cantilever(n_nodes: int, card: Card | None = None,
                        tip_fraction: float = TIP_FRACTION) -> Released:
    """The clamped card with ``n_nodes`` nodes, at rest under the tip load P = 3 EI w / L^3
    that deflects a linear Euler-Bernoulli cantilever by w = ``tip_fraction`` L, then unloaded.

    Parameters
    ----------
    n_nodes : int
        Nodes of the discrete beam (the first two are the clamp).
    card : Card, optional
        Default :meth:`Card.poker`.
    tip_fraction : float
        Tip deflection over length (-).
    """
    card = card or Card.poker()
    load = 3.0 * card.EI * tip_fraction * card.length / card.length**3
    eq = cantilever(card, n_nodes, tip_force=(0.0, load))
    positions = eq.positions.copy()
    state = State(0.0, positions, np.zeros_like(positions))
    return Released(System(eq.beam), state, Constraints(n_nodes).fix([0, 1]), load)
