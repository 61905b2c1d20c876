"""Exact Coulomb friction on the floor (obstacles.HalfPlane with stick_slip) against the
closed form of a flat card pushed along the floor: it sticks below mu g, and above it
slides with the acceleration a - mu g."""

import numpy as np
import pytest

from debspring import Card
from debspring.beam import DiscreteBeam
from debspring.constraints import Constraints
from debspring.contact import STICK, ContactSet, impact_reset
from debspring.forces import Gravity, NodeForce
from debspring.integrators import make_integrator
from debspring.obstacles import HalfPlane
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


def slide(push: float, implicit: bool = True, passes: list | None = None
          ) -> tuple[np.ndarray, ContactSet]:
    """Step a flat card lying on the floor for T_END under gravity and ``push``; returns
    the x-velocities of its nodes and its contacts (the scene's active-set passes).
    ``implicit``: sliding nodes carry mu R_n in the solve (else lagged one pass);
    ``passes`` collects the passes each step took."""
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
        for done in range(1, 13):
            cons = cs.constraints(base, obstacles if implicit else None)
            v0, _ = impact_reset(state.velocities, cs, beam.masses, obstacles)
            system = System(beam, [Gravity((0.0, -G)), Push(push)] + list(cs.friction(obstacles).values()))
            step = integ.advance(system, State(state.t, state.positions, v0), DT, cons)
            impulse = beam.masses[:, None] * (v0 - state.velocities) / DT
            upd = cs.update(obstacles, state.positions, v0, step.state.positions, step.state.velocities,
                            step.reaction + impulse, DT)
            if not upd.changed and upd.friction_change < 1e-6:
                break
        if passes is not None:
            passes.append(done)
        state, contacts = step.state, cs
    return state.velocities[:, 0], contacts


@pytest.mark.parametrize("ratio", [0.5, 0.9])
def test_below_the_cone_the_card_sticks(ratio):
    vx, contacts = slide(ratio * MU * G)
    assert np.all(contacts.states["ground"].mode == STICK)
    assert np.max(np.abs(vx)) < 1e-12


@pytest.mark.parametrize("implicit", [True, False], ids=["implicit", "lagged"])
@pytest.mark.parametrize("ratio", [1.5, 3.0])
def test_above_the_cone_it_slides_with_a_minus_mu_g(ratio, implicit):
    passes = []
    vx, contacts = slide(ratio * MU * G, implicit, passes)
    expected = (ratio - 1.0) * MU * G * T_END
    assert np.all(contacts.states["ground"].active)
    assert np.all(contacts.states["ground"].mode != STICK)
    # implicit: mu R_n of the solve itself; lagged: one pass behind, the passes run until
    # it settles; both exact to round-off
    np.testing.assert_allclose(vx, expected, rtol=1e-9)
    if implicit:
        # once sliding, one pass a step: nothing waits for the load of a pass before
        assert max(passes[2:]) == 1


def test_implicit_sliding_friction_is_mu_times_the_reaction_of_the_same_solve():
    # one step of a card sliding on the floor, the normal load not known beforehand (a
    # push down of 3 m g on half the card): the tangential reaction of every node is
    # -mu times its normal reaction, from the one solve
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    h = card.thickness
    floor = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 0.5 * h, MU, stick_slip=True)
    q = np.stack([beam.arclength, np.full(beam.n_nodes, 0.5 * h)], axis=1)
    v = np.zeros_like(q)
    v[:, 0] = 0.4
    cs = ContactSet(beam.n_nodes)
    cs.prepare({"ground": floor}, q, DT)
    cs.begin_step()
    st = cs.state("ground")
    st.mode[:] = 1                              # CONTACT: sliding
    st.normal[:] = (0.0, 1.0)
    st.slip[:] = 1.0                            # along the tangent (-1, 0) of the normal
    cons = cs.constraints(Constraints(beam.n_nodes), {"ground": floor})
    assert len(cons.coulomb_nodes) == beam.n_nodes

    class Press:
        def evaluate(self, t, positions, velocities, masses):
            f = np.zeros_like(positions)
            f[: beam.n_nodes // 2, 1] = -3.0 * masses[: beam.n_nodes // 2] * G
            return NodeForce(f)

    system = System(beam, [Gravity((0.0, -G)), Press()])
    step = make_integrator("implicit-euler").advance(system, State(0.0, q, v), DT, cons)
    rn, rt = step.reaction[:, 1], step.reaction[:, 0]
    assert np.all(rn > 0.0)
    # tangent_of((0, 1)) = (-1, 0): slip +1 pushes along -x; to the Newton tolerance
    # (a lagged load would be off by all of it in the first pass: the loads start at 0)
    np.testing.assert_allclose(rt, -MU * rn, rtol=1e-6, atol=1e-9 * np.abs(rn).max())
    # and the card slowed by mu sum R_n / m
    decel = -np.sum(beam.masses * (step.state.velocities[:, 0] - 0.4)) / DT
    assert decel == pytest.approx(MU * np.sum(rn), rel=1e-6)


def test_friction_needs_a_node_held_along_its_normal():
    cons = Constraints(5).slide([1, 2], (0.0, 1.0))
    with pytest.raises(ValueError, match="held along their normals"):
        cons.slide_with_friction(np.array([3]), [[0.0, 1.0]], [[0.5, 0.0]])
    with pytest.raises(ValueError, match=r"must be \(2, 2\)"):
        cons.slide_with_friction(np.array([1, 2]), [[0.0, 1.0]], [[0.5, 0.0]])
    cons.slide_with_friction(np.array([1, 2]), [[0.0, 1.0]] * 2, [[0.5, 0.0]] * 2)
    assert cons.copy().coulomb_blocks.shape == (2, 2, 2)
