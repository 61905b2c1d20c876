"""Two-way card-card contact (debspring.coupling) against the momentum balance of a plastic
impact: two equal free cards, one falling flat onto the other."""

import numpy as np
import pytest

from debspring import Card
from debspring.beam import DiscreteBeam
from debspring.constraints import Constraints
from debspring.coupling import (CardContacts, card_forces, depth, detect, joint_solve, plastic_reset,
                                store_forces)
from debspring.integrators import make_integrator
from debspring.system import State, System

THICK = 3e-4
GAP = 2e-4      # m between the faces at the start
SPEED = 1.0     # m/s, card 0 toward card 1
DT = 1e-3       # s: card 0 would pass 1 mm, through card 1
COMPLIANCE = 1e-7   # m/N, as in the scene


@pytest.fixture(scope="module", params=["energy-midpoint", "implicit-euler"])
def impact(request):
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    x = beam.arclength - 0.5 * card.length
    q = {0: np.stack([x, np.full_like(x, THICK + GAP)], axis=1),
         1: np.stack([x + 0.3 * (x[1] - x[0]), np.zeros_like(x)], axis=1)}
    v = {0: np.tile([0.0, -SPEED], (len(x), 1)), 1: np.zeros((len(x), 2))}
    integ = make_integrator(request.param)
    system = System(beam)
    free = Constraints(beam.n_nodes)
    # the trial step without contact, then the contacts it reveals
    q1 = {k: integ.advance(system, State(0.0, q[k], v[k]), DT).state.positions for k in q}
    links = detect(0, 1, q, q1, THICK, CardContacts.empty())
    links = links.join(detect(1, 0, q, q1, THICK, links))
    w = {k: free.weights(beam.masses) for k in q}
    v0 = plastic_reset(v, w, links, q, THICK, DT)
    problems = {k: integ.problem(system, State(0.0, q[k], v0[k]), DT, free) for k in q}
    sol = joint_solve(problems, links, 0.0, THICK, compliance=COMPLIANCE)
    assert sol is not None
    end = {k: problems[k].finish(sol.x[k], sol.iterations).state for k in q}
    return beam, q, v, v0, links, sol, end


def test_contacts_found_on_the_face_only(impact):
    """Both passes: card 0's nodes 1-10 over card 1's face and card 1's nodes under card
    0's face (card 0's node 0 is past card 1's end), each with the normal toward its own
    card's side."""
    _, _, _, _, links, _, _ = impact
    on_1 = sorted(links.node[links.a == 0].tolist())
    on_0 = sorted(links.node[links.a == 1].tolist())
    assert on_1 == list(range(1, 11)) and on_0[:10] == list(range(10))
    assert np.allclose(links.normal * np.where(links.a == 0, 1, -1)[:, None], [0.0, 1.0], atol=1e-6)


def test_joint_step_conserves_momentum_and_ends_on_the_face(impact):
    beam, q, v, v0, links, sol, end = impact
    m = beam.masses
    p_before = sum(m @ v[k] for k in q)
    p_after = sum(m @ end[k].velocities for k in q)
    assert np.allclose(p_after, p_before, rtol=0, atol=1e-12 * np.abs(p_before).max())
    # the rows hold the gap along a normal fixed for the step, up to the compliance: the
    # cards bending in the impact leave a second-order depth (the scene halves steps
    # above 5 um)
    pos = {k: end[k].positions for k in q}
    assert depth(links, pos, THICK) <= COMPLIANCE * float(sol.force.max()) + 2e-8
    assert sol.force.sum() > 0.0      # the cards push each other apart overall


def test_plastic_impact_shares_the_velocity(impact):
    """Equal cards, perfectly plastic: the momentum m v is shared, and the cards close
    the remaining gap within the step (relative speed GAP / DT), no bounce."""
    beam, q, v, v0, links, sol, end = impact
    m = beam.masses
    vy = [float(m @ end[k].velocities[:, 1]) / m.sum() for k in (0, 1)]
    assert 0.5 * (vy[0] + vy[1]) == pytest.approx(-0.5 * SPEED, rel=1e-9)
    assert vy[0] - vy[1] == pytest.approx(-GAP / DT, rel=3e-2)
    ke = lambda u: 0.5 * sum(float(m @ (u[k] ** 2).sum(axis=1)) for k in u)
    assert ke(v0) < ke(v)      # the reset dissipates


def test_flat_faces_in_contact_get_one_pass_only():
    """Two flat cards pressed 1 um into each other: card 0's nodes take rows on card 1's
    face; card 1's nodes under them are covered (their rows would repeat those). Only
    card 1's node 0 takes a row of its own: it lies over card 0's first segment, whose
    left node (past card 1's end) holds nothing."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    x = beam.arclength
    dl = x[1] - x[0]
    q = {0: np.stack([x, np.full_like(x, THICK - 1e-6)], axis=1),
         1: np.stack([x + 0.3 * dl, np.zeros_like(x)], axis=1)}
    links = detect(0, 1, q, q, THICK, CardContacts.empty())
    assert sorted(links.node.tolist()) == list(range(1, 11))
    back = detect(1, 0, q, q, THICK, links)
    assert back.node.tolist() == [0]


@pytest.fixture(scope="module", params=["energy-midpoint", "implicit-euler"])
def landing_on_rest(request):
    """Card 0 falls flat onto card 1 at rest (a still partner of infinite mass, as the
    scene treats a card lying on the floor)."""
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    x = beam.arclength - 0.5 * card.length
    q = {0: np.stack([x, np.full_like(x, THICK + GAP)], axis=1),
         1: np.stack([x + 0.3 * (x[1] - x[0]), np.zeros_like(x)], axis=1)}
    v0 = np.tile([0.0, -SPEED], (len(x), 1))
    integ = make_integrator(request.param)
    system = System(beam)
    free = Constraints(beam.n_nodes)
    q1 = {0: integ.advance(system, State(0.0, q[0], v0), DT).state.positions, 1: q[1]}
    links = detect(0, 1, q, q1, THICK, CardContacts.empty())
    links = links.join(detect(1, 0, q, q1, THICK, links))
    kicks = np.zeros(len(links))
    v = plastic_reset({0: v0}, {0: free.weights(beam.masses)}, links, q, THICK, DT,
                      fixed=(1,), impulse=kicks)
    problem = integ.problem(system, State(0.0, q[0], v[0]), DT, free)
    sol = joint_solve({0: problem}, links, 0.0, THICK, compliance=COMPLIANCE, fixed={1: q[1]})
    assert sol is not None
    end = problem.finish(sol.x[0], sol.iterations).state
    store_forces(links, 0.0, sol.force)
    return beam, q, v0, v[0], kicks, links, sol, end


def test_a_card_lands_on_a_card_at_rest_plastically(landing_on_rest):
    """The reset takes all of the card's momentum m v (the partner does not move): the
    impulses on the rows sum to m v, and the card closes the remaining gap in the step."""
    beam, q, v0, v, kicks, links, sol, end = landing_on_rest
    m = beam.masses
    assert kicks.sum() == pytest.approx(m.sum() * (SPEED - GAP / DT), rel=1e-6)
    vy = float(m @ end.velocities[:, 1]) / m.sum()
    assert vy == pytest.approx(-GAP / DT, rel=3e-2)
    assert depth(links, {0: end.positions, 1: q[1]}, THICK) <= \
        COMPLIANCE * float(sol.force.max()) + 2e-8


def test_forces_on_the_card_at_rest_are_equal_and_opposite(landing_on_rest):
    beam, q, v0, v, kicks, links, sol, end = landing_on_rest
    on_rest = card_forces(links, 0.0, 1, beam.n_nodes).sum(axis=0)
    on_mover = (sol.normal[0] + sol.tangential[0]).sum(axis=0)
    assert np.allclose(on_rest, -on_mover, rtol=0, atol=1e-12 * np.abs(on_mover).max())
    assert on_rest[1] < 0.0     # pressed down onto its support


def _corner_to_corner(depth):
    """Two cards meeting end to end, card 1's end node ``depth`` (m) into card 0's end
    node's capsule, card 1 tilted away so they touch there only."""
    n = 6
    x = np.linspace(0.0, 0.05, n)
    a = np.stack([x, np.zeros(n)], axis=1)
    b = np.stack([x + 0.05, np.full(n, THICK - depth)], axis=1)
    b[:, 1] += 0.02 * (b[:, 0] - b[0, 0])
    return {0: a, 1: b}, n


@pytest.mark.parametrize("deep", [False, True])
def test_a_node_to_node_touch_takes_one_row(deep):
    """Corner on corner: the first pass holds card 0's end node on card 1's end; the
    second pass adds no mirror row for card 1's end node on card 0's (two rows of one
    touch, along two different segment normals, fight), unless that node pokes deeper
    than COVERED_DEPTH, where the first row does not hold it."""
    from debspring.coupling import COVERED_DEPTH
    q, n = _corner_to_corner(5.0 * COVERED_DEPTH if deep else 0.5 * COVERED_DEPTH)
    first = detect(0, 1, q, q, THICK, CardContacts.empty())
    assert first.node.tolist() == [n - 1]
    second = detect(1, 0, q, q, THICK, first)
    assert second.node.tolist() == ([0] if deep else [])
    # without the first pass's row the second pass finds the touch at any depth
    assert detect(1, 0, q, q, THICK, CardContacts.empty()).node.tolist() == [0]


def test_compiled_contact_candidates_match_the_numpy_reference():
    # two cards crossing at an angle, one end past the other's end (the capsule normal),
    # nodes on both sides: every output of the compiled loop equals the reference
    from debspring import contact_kernels, kernels
    from debspring.coupling import _candidates_numpy
    if not kernels.COMPILED:
        pytest.skip("compiled kernels disabled")
    rng = np.random.default_rng(4)
    x = np.linspace(0.0, 0.09, 25)
    b0 = np.stack([x, 1e-4 * np.sin(40 * x)], axis=1)
    b1 = b0 + rng.normal(scale=2e-5, size=b0.shape)
    xa = np.linspace(0.045, 0.0915, 25)           # the last node 1.5 mm past b's end
    a0 = np.stack([xa, 0.08 * (xa - 0.088) + 4e-4], axis=1)
    a1 = a0 + np.array([0.0, -4e-4]) + rng.normal(scale=2e-5, size=a0.shape)
    got = contact_kernels.contact_candidates(a1, a0, b1, b0, THICK)
    ref = _candidates_numpy(a1, a0, b1, b0, THICK)
    assert got[0].any() and not got[0].all()          # some nodes near, some far
    np.testing.assert_array_equal(got[0], ref[0])
    np.testing.assert_array_equal(got[1], ref[1])
    near = ref[0]
    for g, r in zip(got[2:], ref[2:]):
        np.testing.assert_allclose(g[near], r[near], rtol=1e-12, atol=1e-15)
    # past b's end: the normal of the rounded edge, not the segment's
    past = near & (a1[:, 0] > b1[-1, 0])
    assert past.any()


def test_crossing_mid_lines_are_found_between_the_nodes():
    """Two coarse cards in an X: their segments cross between nodes that all lie further
    than a thickness from the other card, so node-to-segment detection finds nothing;
    the segment test does. Cards side by side, or meeting at an end point only, do not
    cross."""
    from debspring.coupling import crossing
    x = np.linspace(0.0, 0.04, 5)                  # 10 mm segments
    a = np.stack([x, np.zeros(5)], axis=1)
    b = np.stack([x + 0.005, 0.5 * (x - 0.0175)], axis=1)   # through a at 26.6 deg, between nodes
    assert not len(detect(0, 1, {0: a, 1: b}, {0: a, 1: b}, THICK, CardContacts.empty()))
    assert not len(detect(1, 0, {0: a, 1: b}, {0: a, 1: b}, THICK, CardContacts.empty()))
    assert crossing(a, b) and crossing(b, a)
    assert not crossing(a, a + [0.0, THICK])
    end_to_end = np.stack([x + 0.04, 0.5 * x], axis=1)    # starts at a's last node
    assert not crossing(a, end_to_end)


def _face_contact(side: float, height: float):
    """Card 0's node 2 at ``height`` (m) over the middle of card 1's face, its contact
    entry remembering ``side``."""
    x = np.linspace(0.0, 0.04, 5)
    q = {0: np.stack([x + 0.001, np.full(5, height)], axis=1),
         1: np.stack([x, np.zeros(5)], axis=1)}
    one = np.ones(1, np.int64)
    links = CardContacts(0 * one, 2 * one, one, one, np.full(1, 0.5), np.array([[0.0, side]]),
                         np.full(1, side), np.ones(1, bool), np.ones(1), np.zeros(1), np.zeros(1),
                         np.zeros(1, bool), np.zeros(1, np.int64))
    return q, links


@pytest.mark.parametrize("remembered", [1.0, -1.0])
def test_refresh_takes_the_side_a_node_clear_of_the_face_is_on(remembered):
    """A contact that began past the end of a card (the side of the end segment's line
    means nothing there) and slid over its face: clear of the mid-line by more than half
    a thickness, the node's side is where it is, and the normal points to it; pushed
    within half a thickness of the mid-line (maybe through it) the remembered side
    stands; without a thickness every side is kept."""
    from debspring.coupling import refresh
    q, links = _face_contact(remembered, THICK)
    out = refresh(links, q, THICK)
    assert out.side.tolist() == [1.0]
    np.testing.assert_allclose(out.normal, [[0.0, 1.0]], atol=1e-12)
    assert refresh(links, q).side.tolist() == [remembered]
    q, links = _face_contact(remembered, 0.4 * THICK)
    assert refresh(links, q, THICK).side.tolist() == [remembered]


def test_the_pairs_that_may_meet_are_those_with_a_node_deep_enough():
    """coupling.may_detect (one compiled call over all pairs) keeps exactly the pairs that
    have a node deeper than the join depth in the other card by the NumPy reference's gaps,
    and detect finds new contacts only there: a pile of five cards, each lowered a little
    into the one below at some nodes."""
    from debspring import kernels
    from debspring.coupling import COVERED_DEPTH, JOIN_DEPTH, _candidates_numpy, may_detect
    if not kernels.COMPILED:
        pytest.skip("compiled kernels disabled")
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 0.09, 25)
    q0, q1 = {}, {}
    for k in range(5):
        q0[k] = np.stack([x + 0.01 * k, np.full_like(x, k * THICK)], axis=1)
        # a node or two of every other card pushed 0-3 um into the card below
        q1[k] = q0[k] + rng.normal(scale=2e-7, size=q0[k].shape)
        if k % 2:
            q1[k][rng.integers(0, 25, 2), 1] -= rng.uniform(0.0, 3e-6, 2)
    pairs = [(a, b) for a in range(5) for b in range(5) if a != b]
    kept = may_detect(pairs, q0, q1, THICK)
    threshold = max(-COVERED_DEPTH, -JOIN_DEPTH)
    expected = [(a, b) for a, b in pairs
                if np.any(_candidates_numpy(q1[a], q0[a], q1[b], q0[b], THICK)[5] < threshold)]
    assert kept == expected and 0 < len(kept) < len(pairs)
    for a, b in pairs:
        if (a, b) not in kept:
            assert len(detect(a, b, q0, q1, THICK, CardContacts.empty())) == 0
    assert any(len(detect(a, b, q0, q1, THICK, CardContacts.empty())) for a, b in kept)


@pytest.mark.parametrize("closing", [None, DT])
def test_a_sub_step_closes_its_share_of_a_start_depth(closing):
    """A card lying DEPTH inside a still card's thickness: the plastic reset of a step
    closes the depth over the step (leaving at DEPTH / dt), but in a quarter sub-step of a
    halved step of DT it closes a quarter (leaving at DEPTH / DT, not four times faster),
    and the joint step ends DEPTH (1 - 1/4) deep: the depth is closed at the whole step's
    rate however fine the sub-steps (debspring.card_impact.closing_share)."""
    depth_0, dt = 4e-6, DT / 4
    card = Card.poker()
    beam = DiscreteBeam.uniform(card, 11)
    x = beam.arclength - 0.5 * card.length
    q = {0: np.stack([x, np.full_like(x, THICK - depth_0)], axis=1),
         1: np.stack([x + 0.3 * (x[1] - x[0]), np.zeros_like(x)], axis=1)}
    links = detect(0, 1, q, q, THICK, CardContacts.empty())
    links = links.join(detect(1, 0, q, q, THICK, links))
    free = Constraints(beam.n_nodes)
    w = {0: free.weights(beam.masses), 1: np.zeros((beam.n_nodes, 2, 2))}
    v0 = plastic_reset({0: np.zeros((beam.n_nodes, 2))}, w, links, q, THICK, dt,
                       fixed={1: q[1]}, closing=closing)
    closed = depth_0 if closing is None else depth_0 * dt / closing
    on_face = links.node[links.a == 0]
    # to 1e-8: the reset's impulses solve their rows to about 1e-9 (measured)
    assert np.allclose(v0[0][on_face, 1], closed / dt, rtol=1e-8, atol=0)
    system = System(beam)              # no gravity: only the rows act
    integ = make_integrator("implicit-euler")
    problem = integ.problem(system, State(0.0, q[0], v0[0]), dt, free)
    sol = joint_solve({0: problem}, links, 0.0, THICK, compliance=COMPLIANCE,
                      fixed={1: q[1]}, closing=closing)
    end = problem.finish(sol.x[0], sol.iterations).state
    left = depth(links, {0: end.positions, 1: q[1]}, THICK)
    # nothing loads the rows, so their compliance leaves no depth of its own: 3e-19 m
    assert abs(left - (depth_0 - closed)) < 1e-12


def test_joining_contacts_copies_them_whatever_side_is_empty(impact):
    """concat keeps its parts' order and copies: a contact set joined with nothing (the
    common case, taken by a shortcut) may be changed without changing the original."""
    links = impact[4]
    none = CardContacts.empty()
    for joined in (links.join(none), none.join(links), CardContacts.concat([none, links, none])):
        assert len(joined) == len(links)
        assert np.array_equal(joined.node, links.node) and np.array_equal(joined.normal, links.normal)
        joined.force_n[:] = 7.0
        assert not np.any(links.force_n == 7.0)
    both = links.join(links)
    assert np.array_equal(both.node, np.concatenate([links.node, links.node]))
    assert len(none.join(none)) == 0
