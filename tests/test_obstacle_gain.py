"""The energy the obstacles give a card in a step (the check that halves a step,
:func:`debspring.spring.budget.Books.obstacle_gain`), against the work-energy balance of
one node: its kinetic energy change over the step less the work of the other forces on it.

The case is the one the 52-card deck of ``deck.release_interval`` 0.049 s met at 0.6775 s:
a node 20 um above the floor, falling at 2.24 m/s, joins it; the plastic reset at the
step's start sets its normal velocity to the one that closes the gap in the step (1.28
m/s), slower than the step would have slowed it, and the reaction then pulls it down to
close the gap (0.54 N while the card's bending lifts it). The reaction alone did 1.1e-5
J of work on it, above the 1e-5 J the check allows, at every step size down to the
smallest, so the step was kept forced; with the reset the floor took 1.1e-4 J.
"""

from __future__ import annotations

import numpy as np
import pytest

from debspring.contact import CONTACT, ContactSet
from debspring.spring import budget
from debspring.spring.deck import Trial
from debspring.system import State

MASS = 7.5e-5       # kg, an inner node of the default card (1.8 g, 24 edges of 25 nodes)
DT = 1.5625e-5      # s, the deck's smallest step


def _trial(v0, v_reset, v1, lift):
    """A one-node card held by the floor (normal +y) over a step of the midpoint rule:
    reset from v0 to v_reset, ended at v1, with a force ``lift`` (N, 2) of the rest of the
    card on it; the reaction is what the constraint adds (m dv / dt - lift)."""
    cs = ContactSet(1)
    st = cs.state("ground")
    st.mode[0] = CONTACT
    st.normal[0] = (0.0, 1.0)
    v0, v_reset, v1 = (np.array([v], float) for v in (v0, v_reset, v1))
    reaction = MASS * (v1 - v_reset) / DT - lift
    impulse = MASS * (v_reset - v0) / DT
    state = State(DT, np.zeros((1, 2)), v1)
    tr = Trial(state, cs, reaction, v_reset, 0.0, {}, {}, (np.zeros((1, 2)),) * 2, True, impulse)
    v = 0.5 * (v_reset + v1)                # the scheme's velocity over the step
    tr.obstacle_work = budget.Books.obstacle_work(tr, reaction, DT, v)
    return tr, v0, v1, v


def _balance(v0, v1, lift, v):
    """What the floor gave the node: its kinetic energy change less the lift's work, J."""
    ke = lambda w: 0.5 * MASS * float(np.sum(w * w))
    return ke(v1) - ke(v0) - DT * float(np.sum(lift * v))


def test_a_node_the_reset_slowed_and_the_floor_pulls_takes_energy():
    lift = np.array([[0.0, 0.54]])            # N, the bending lifts the node
    tr, v0, v1, v = _trial((0.0268, -2.2426), (0.0268, -1.2769), (0.0268, -1.2769), lift)
    # the reaction alone gives: the old check's figure, over its 1e-5 J
    assert tr.obstacle_work[0] == pytest.approx(DT * 0.54 * 1.2769, rel=1e-12)
    assert tr.obstacle_work[0] > 1e-5
    taken = _balance(v0, v1, lift, v)
    # the floor took energy: the reset's 1/2 m (2.2426^2 - 1.2769^2) less the pull's work
    assert taken == pytest.approx(-0.5 * MASS * (2.2426**2 - 1.2769**2) + DT * 0.54 * 1.2769,
                                  rel=1e-9)
    assert taken < -1e-4
    assert budget.Books.obstacle_gain(tr, v0, DT, np.array([MASS])) == 0.0


def test_a_reset_that_speeds_a_node_up_gives_energy():
    # a node above its gap's closing speed is sped up by the reset: the floor gives
    tr, v0, v1, v = _trial((0.0, -0.5), (0.0, -1.28), (0.0, -1.28), np.zeros((1, 2)))
    given = budget.Books.obstacle_gain(tr, v0, DT, np.array([MASS]))
    assert given == pytest.approx(_balance(v0, v1, np.zeros((1, 2)), v), rel=1e-12)
    assert given == pytest.approx(0.5 * MASS * (1.28**2 - 0.5**2), rel=1e-12)


def test_a_pulled_node_the_reset_did_not_slow_gives_its_reactions_work():
    # no reset (it was already at the closing speed): the pulled node's gain is the work
    lift = np.array([[0.0, 0.54]])
    tr, v0, v1, v = _trial((0.0, -1.28), (0.0, -1.28), (0.0, -1.28), lift)
    given = budget.Books.obstacle_gain(tr, v0, DT, np.array([MASS]))
    assert given == pytest.approx(_balance(v0, v1, lift, v), rel=1e-9)
    assert given == pytest.approx(DT * 0.54 * 1.28, rel=1e-12)
