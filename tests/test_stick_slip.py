"""Exact Coulomb friction on the floor (contact.HalfPlane with stick_slip) against the
closed form of a flat card pushed along the floor: it sticks below mu g, and above it
slides with the acceleration a - mu g."""

import numpy as np
import pytest

from debspring import Card
from debspring.beam import DiscreteBeam
from debspring.constraints import Constraints
from debspring.contact import STICK, ContactSet, HalfPlane, impact_reset
from debspring.forces import Gravity, NodeForce
from debspring.integrators import make_integrator
from debspring.system import State, System

G, MU, DT, T_END = 9.81, 0.5, 1e-3, 0.05


class Push:
    """A horizontal acceleration ``a`` (m/s^2) on every node: F_i = m_i a."""

    def __init__(self, a: float) -> None:
        self.a = a

    def evaluate(self, t, positions, velocities, masses):
        f = np.zeros_like(positions)
        f[:, 0] = masses * self.a
        return NodeForce(f)


def slide(push: float) -> tuple[np.ndarray, ContactSet]:
    """Step a flat card lying on the floor for T_END under gravity and ``push``; returns
    the x-velocities of its nodes and its contacts (the scene's active-set passes)."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    h = card.thickness
    floor = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 0.5 * h, MU, stick_slip=True)
    obstacles = {"ground": floor}
    q = np.stack([beam.arclength, np.full(beam.n_nodes, 0.5 * h)], axis=1)
    state = State(0.0, q, np.zeros_like(q))
    contacts = ContactSet(beam.n_nodes)
    integ = make_integrator("implicit-euler")
    base = Constraints(beam.n_nodes)
    for _ in range(round(T_END / DT)):
        cs = contacts.copy()
        cs.prepare(obstacles, state.positions, DT)
        cs.begin_step()
        for _ in range(12):
            cons = cs.constraints(base)
            v0, _ = impact_reset(state.velocities, cs, beam.masses, obstacles)
            system = System(beam, [Gravity((0.0, -G)), Push(push)] + list(cs.friction(obstacles).values()))
            step = integ.advance(system, State(state.t, state.positions, v0), DT, cons)
            impulse = beam.masses[:, None] * (v0 - state.velocities) / DT
            upd = cs.update(obstacles, state.positions, v0, step.state.positions, step.state.velocities,
                            step.reaction + impulse, DT)
            if not upd.changed and upd.friction_change < 1e-6:
                break
        state, contacts = step.state, cs
    return state.velocities[:, 0], contacts


@pytest.mark.parametrize("ratio", [0.5, 0.9])
def test_below_the_cone_the_card_sticks(ratio):
    vx, contacts = slide(ratio * MU * G)
    assert np.all(contacts.states["ground"].mode == STICK)
    assert np.max(np.abs(vx)) < 1e-12


@pytest.mark.parametrize("ratio", [1.5, 3.0])
def test_above_the_cone_it_slides_with_a_minus_mu_g(ratio):
    vx, contacts = slide(ratio * MU * G)
    expected = (ratio - 1.0) * MU * G * T_END
    assert np.all(contacts.states["ground"].active)
    assert np.all(contacts.states["ground"].mode != STICK)
    # mu R_n is lagged one pass and the passes run until it settles: exact to round-off
    np.testing.assert_allclose(vx, expected, rtol=1e-9)
