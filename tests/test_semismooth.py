"""The semismooth contact solver (debspring.semismooth, model.contact = "semismooth")
against the joint solve of its final active set, the complementarity conditions it
solves, and Coulomb's closed form for a card lying on a tilted card."""

import math

import numpy as np
import pytest

from debspring import Card, load_scene
from debspring.beam import DiscreteBeam
from debspring.constraints import Constraints
from debspring.contact import ContactSet
from debspring.contact_rows import _relative, make_rows
from debspring.coupling import CardContacts, detect, joint_solve
from debspring.forces import Gravity
from debspring.integrators import make_integrator
from debspring.semismooth import semismooth_solve
from debspring.spring import FLIGHT, REST, CardSpring, CardState, CardSummary, Deck
from debspring.system import State, System

THICK = 3e-4
COMPLIANCE = 1e-7
DT = 1e-3
G = 9.81


def _bent_onto_rest(speed: float):
    """Card 0, bowed down at its middle by 0.4 mm, falls at ``speed`` (m/s) onto card 1
    lying flat (a still partner): its middle nodes meet card 1 within the step, its ends
    not. Every node within 1 mm of card 1 at the predicted end is a candidate."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    x = beam.arclength - 0.5 * card.length
    bow = 4e-4 * (1.0 - (2.0 * x / card.length) ** 2)
    q = {0: np.stack([x, THICK + 6e-4 - bow], axis=1), 1: np.stack([x, np.zeros_like(x)], axis=1)}
    v0 = np.tile([0.0, -speed], (len(x), 1))
    integ = make_integrator("implicit-euler")
    problem = integ.problem(System(beam), State(0.0, q[0], v0), DT, Constraints(beam.n_nodes))
    pred = {0: q[0] + DT * v0, 1: q[1]}
    cands = detect(0, 1, q, pred, THICK, CardContacts.empty(), tolerance=-1e-3)
    return beam, q, problem, cands


@pytest.mark.parametrize("speed", [0.3, 0.5])
def test_the_solve_is_the_joint_solve_of_the_active_set_it_ends_with(speed):
    """The semismooth Newton ends on an active set; the joint Newton of :mod:`joint_solve`
    with just those rows gives the same step (both converge to the same equations)."""
    beam, q, problem, cands = _bent_onto_rest(speed)
    none = np.zeros(len(cands), bool)
    sol = semismooth_solve({0: problem}, cands, 0.0, THICK, COMPLIANCE, none, fixed={1: q[1]})
    assert sol is not None
    assert 0 < sol.active.sum() < len(cands)            # some nodes touch, the ends do not
    active = cands.take(sol.active)
    ref = joint_solve({0: problem}, active, 0.0, THICK, compliance=COMPLIANCE, fixed={1: q[1]})
    scale = np.abs(ref.x[0]).max()
    assert np.abs(sol.x[0] - ref.x[0]).max() <= 1e-9 * scale
    assert np.allclose(sol.force_n[sol.active], ref.force, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("speed", [0.3, 0.5])
def test_the_step_meets_the_complementarity_conditions(speed):
    """Active contacts push (lambda_n >= 0) and end on the face (to the compliance);
    inactive candidates carry nothing and end clear of it."""
    beam, q, problem, cands = _bent_onto_rest(speed)
    sol = semismooth_solve({0: problem}, cands, 0.0, THICK, COMPLIANCE,
                           np.zeros(len(cands), bool), fixed={1: q[1]})
    end = problem.finish(sol.x[0], sol.iterations).state.positions
    gap = _relative(cands, make_rows(cands, 0.0), {0: end, 1: q[1]}) - THICK
    lam = sol.force_n
    assert np.all(lam[sol.active] >= 0.0)
    assert np.all(lam[~sol.active] == 0.0)
    assert np.all(gap[~sol.active] >= -1e-12)
    assert np.allclose(gap[sol.active], -COMPLIANCE * lam[sol.active], atol=1e-12)


def _on_a_tilted_card(theta_deg: float, mu: float, contact: str, steps: int = 150):
    """Card 0 lies on card 1, which rests on the floor; gravity is tilted by theta along
    them (the floor's friction, 0.9, holds card 1 still). The centre-of-mass velocity of
    card 0 along the cards (m/s) after each step."""
    scene = load_scene("default").replace(
        deck={"n_cards": 1, "card_friction": mu}, model={"n_nodes": 13, "contact": contact},
        flight={"air_density": 0.0, "ground_friction": 0.9},
        output={"render": False, "progress": False})
    sim = CardSpring(scene)
    w = sim.world
    th = math.radians(theta_deg)
    w.gravity = Gravity((G * math.sin(th), -G * math.cos(th)))
    floor = w.scene.flight.ground_height + 0.5 * w.thickness

    def card(k: int, y: float, phase: str) -> CardState:
        p = np.column_stack([w.beam.arclength - 0.5 * w.card.length, np.full(w.beam.n_nodes, y)])
        c = CardState(k, w.beam, State(0.0, p, np.zeros_like(p)), phase, Constraints(w.beam.n_nodes),
                      None, 0.0, ContactSet(w.beam.n_nodes), CardSummary(k, "AS"), None)
        c.landed = True
        return c

    deck = Deck([card(0, floor + w.contact_thickness, FLIGHT), card(1, floor, REST)])
    scheduler, _ = sim.engine(deck, {})
    m = w.beam.masses
    v = []
    for _ in range(steps):
        scheduler.advance(1e-3)
        v.append(float(m @ deck.cards[0].state.velocities[:, 0] / m.sum()))
    return np.array(v), deck


@pytest.mark.parametrize("contact", ["semismooth", "mass-modification"])
def test_a_card_sticks_on_a_card_tilted_below_the_friction_angle(contact):
    """tan(theta) < mu: static friction holds the card, but for the creep that the contact
    compliance lets a sticking row make each step, c lambda_t / dt with lambda_t the
    weight's share of a node along the cards: 2.4e-8 m/s here (measured 2.4e-8 m/s with
    the semismooth solver, 1.3e-8 with the mass-modification one, whose rows of the two
    faces share the load); a sliding card gains 0.1 m/s over these steps."""
    v, deck = _on_a_tilted_card(10.0, 0.3, contact)
    m_card = Card.poker().mass
    creep = COMPLIANCE * m_card * G * math.sin(math.radians(10.0)) / 13 / 1e-3
    assert np.max(np.abs(v[1:])) <= 2.0 * creep
    assert deck.cards[1].phase == REST                    # its support held it


@pytest.mark.parametrize("contact", ["semismooth", "mass-modification"])
@pytest.mark.parametrize("theta, mu", [(25.0, 0.3), (35.0, 0.5)])
def test_a_card_slides_on_a_card_with_the_coulomb_acceleration(theta, mu, contact):
    """tan(theta) > mu: a = g (sin theta - mu cos theta), within the issue's 1e-3 (measured
    1.3e-4 to 2.2e-4 with either solver: the card bends a little over the contact rows)."""
    v, _ = _on_a_tilted_card(theta, mu, contact)
    th = math.radians(theta)
    expected = G * (math.sin(th) - mu * math.cos(th))
    a = (v[-1] - v[49]) / (100 * 1e-3)
    assert a == pytest.approx(expected, rel=1e-3)
