"""The contact solver's shortcuts against the plain computations they stand for: each
returns what the longer path returns (bit for bit where it is the same arithmetic), or
only skips work whose result it proves (the floor's clearance test, the books' remembered
energies)."""

import numpy as np
import pytest

from debspring import Card, kernels
from debspring.beam import DiscreteBeam
from debspring.contact import ContactSet
from debspring.coupling import (CardContacts, _crossing_numpy, _relative, _row_matrix, crossing,
                                make_rows, relative_velocity, store_forces)
from debspring.friction import CoulombFriction
from debspring.hand import PDHand
from debspring.obstacles import CLEAR_SLACK, HalfPlane, Polyline, PolynomialCurve

RNG = np.random.default_rng(7)


def _chain(n=13, origin=(0.0, 0.0), angle=0.0, wiggle=0.0):
    s = np.linspace(0.0, 0.09, n)
    d = np.array([np.cos(angle), np.sin(angle)])
    q = np.asarray(origin) + s[:, None] * d
    return q + wiggle * RNG.standard_normal(q.shape)


def _contacts(m=7, cards=(0, 1, 2), n=13):
    """Random contacts between the cards (every a != b), with sticking and slipping ones."""
    a = RNG.choice(cards, m)
    b = np.array([RNG.choice([k for k in cards if k != x]) for x in a])
    normal = RNG.standard_normal((m, 2))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return CardContacts(a, RNG.integers(0, n, m), b, RNG.integers(0, n - 1, m), RNG.random(m),
                        normal, np.sign(RNG.standard_normal(m)), RNG.random(m) < 0.5,
                        np.sign(RNG.standard_normal(m)), RNG.random(m), RNG.standard_normal(m),
                        np.zeros(m, bool), np.zeros(m, np.int64))


def test_crossing_compiled_matches_the_numpy_reference():
    """Random pairs of wiggly chains, half of them laid across each other: the compiled
    test and the NumPy one agree on every pair, and both see crossings and clear pairs."""
    if not kernels.COMPILED:
        pytest.skip("numba not installed")
    seen = set()
    for i in range(200):
        p = _chain(wiggle=2e-3)
        q = _chain(origin=(0.045, -0.03 if i % 2 else 0.004), angle=np.pi / 3 if i % 2 else 0.0,
                   wiggle=2e-3)
        ref = _crossing_numpy(p, q)
        assert crossing(p, q) == ref
        seen.add(ref)
    assert seen == {True, False}


def _relative_loop(contacts, rows, fields):
    """The row values by a loop over rows (the definition in coupling._relative)."""
    out = []
    for r, c in enumerate(rows.contact):
        a, b = contacts.a[c], contacts.b[c]
        xa = fields[a][contacts.node[c]] if a in fields else np.zeros(2)
        t, j = contacts.weight[c], contacts.segment[c]
        xb = (1.0 - t) * fields[b][j] + t * fields[b][j + 1] if b in fields else np.zeros(2)
        out.append(rows.e[r] @ (xa - xb))
    return np.array(out)


def test_relative_values_match_a_loop_over_rows():
    """One gather over every card's field (an absent card counts as zero) gives what a row
    by row loop gives, to round-off (a 2-term dot product in another order)."""
    links = _contacts(m=9)
    rows = make_rows(links, 0.3)
    fields = {k: RNG.standard_normal((13, 2)) for k in (0, 1, 2)}
    assert np.allclose(_relative(links, rows, fields), _relative_loop(links, rows, fields),
                       rtol=0, atol=1e-14)
    del fields[2]
    assert np.allclose(_relative(links, rows, fields), _relative_loop(links, rows, fields),
                       rtol=0, atol=1e-14)
    n, t = relative_velocity(links, fields)
    tau = np.stack([-links.normal[:, 1], links.normal[:, 0]], axis=1)
    plain = make_rows(links, 0.0)
    assert np.array_equal(n, _relative(links, plain, fields))
    assert np.allclose(t, _relative_loop(links, plain.__class__(plain.contact, plain.tangential,
                                                                tau, tau), fields), atol=1e-14)


def test_row_matrix_is_the_row_by_row_definition():
    """+e at node i where the card is a, -(1 - t) e and -t e at j, j + 1 where it is b."""
    links = _contacts(m=8)
    rows = make_rows(links, 0.3)
    for card in (0, 1, 2):
        A = _row_matrix(links, rows, rows.e, card, 13, 0.5).reshape(len(rows.contact), 13, 2)
        ref = np.zeros_like(A)
        for r, c in enumerate(rows.contact):
            if links.a[c] == card:
                ref[r, links.node[c]] += 0.5 * rows.e[r]
            if links.b[c] == card:
                t, j = links.weight[c], links.segment[c]
                ref[r, j] -= 0.5 * (1.0 - t) * rows.e[r]
                ref[r, j + 1] -= 0.5 * t * rows.e[r]
        assert np.array_equal(A, ref)


def test_store_forces_puts_each_multiplier_on_its_row():
    """Normal multipliers on every contact, tangential ones on the sticking contacts, in
    make_rows' order; no tangential force without friction."""
    links = _contacts(m=6)
    rows = make_rows(links, 0.4)
    lam = RNG.standard_normal(len(rows.contact))
    store_forces(links, 0.4, lam)
    assert np.array_equal(links.force_n, lam[~rows.tangential])
    expect = np.zeros(len(links))
    expect[rows.contact[rows.tangential]] = lam[rows.tangential]
    assert np.array_equal(links.force_t, expect)
    store_forces(links, 0.0, lam[: len(links)])
    assert not links.force_t.any()


@pytest.mark.parametrize("obstacle", [
    HalfPlane("ground", (0.0, -0.01), (0.0, 1.0), 1.5e-4, 0.3, stick_slip=True),
    HalfPlane("thumb", (0.0, 0.0), (0.6, 0.8), 0.0, 0.2, along=(0.8, -0.6), extent=0.004,
              depth=5e-3),
])
def test_half_plane_shortcuts_agree_with_query(obstacle):
    """clear_of is True only where query finds no node deeper than the depth asked (it may
    say False for a node within the 1e-9 m slack), and applies is query's inside."""
    for _ in range(50):
        pts = RNG.uniform(-0.012, 0.012, (25, 2))
        prox = obstacle.query(pts)
        assert np.array_equal(obstacle.applies(pts), prox.inside)
        if obstacle.clear_of(pts, 1e-12):
            assert np.all(prox.gap >= CLEAR_SLACK - 1e-12)
        else:
            assert np.min(prox.gap) < CLEAR_SLACK - 1e-12
    above = np.column_stack([np.linspace(-0.01, 0.01, 5), np.full(5, 0.05)])
    assert obstacle.key != "ground" or obstacle.clear_of(above, 1e-12)


def test_card_and_stack_apply_everywhere():
    q = _chain()
    card = Polyline("card1", 1, q, np.zeros_like(q), 3e-4)
    stack = PolynomialCurve.fit("stack", q + [0.0, -0.002], np.zeros(2), np.array([1.0, 0.0]),
                                np.array([0.0, 1.0]), 2, 1.5e-4)
    pts = RNG.uniform(-0.01, 0.1, (9, 2))
    for obs in (card, stack):
        assert obs.clear_of(pts, 1e-12) is False
        assert np.array_equal(obs.applies(pts), obs.query(pts).inside)


def test_update_of_a_card_in_the_air_changes_nothing():
    """A card clear of the floor: no join, no leave, its contact state untouched, and a
    card that dips below the floor joins as before."""
    ground = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 1.5e-4, 0.3, stick_slip=True)
    cs = ContactSet(13)
    q0 = _chain(origin=(0.0, 0.02))
    v = np.tile([0.0, -1.0], (13, 1))
    q1 = q0 + 1e-3 * v
    cs.begin_step()
    up = cs.update({"ground": ground}, q0, v, q1, v, np.zeros((13, 2)), 1e-3)
    assert not up.changed and up.friction_change == 0.0
    assert not cs.state("ground").active.any()
    low = q1 - [0.0, 0.0195]
    up = cs.update({"ground": ground}, q0, v, low, v, np.zeros((13, 2)), 1e-3)
    assert up.joined == int(np.sum(low[:, 1] < 1.5e-4))


def test_coulomb_friction_against_its_formula():
    """f = -c (I - n n^T)(v - v_s), Jacobian -c (I - n n^T) (doubled for the midpoint's
    v1 = 2 v - v0); the shared Jacobian is read-only."""
    n = RNG.standard_normal((5, 2))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    c, vs, v, v0 = RNG.random(5), RNG.standard_normal((5, 2)), RNG.standard_normal((5, 2)), \
        RNG.standard_normal((5, 2))
    p = np.eye(2)[None] - n[:, :, None] * n[:, None, :]
    for start, v_end, factor in ((None, v, 1.0), (v0, 2.0 * v - v0, 2.0)):
        nf = CoulombFriction(n, c, vs, start).evaluate(0.0, None, v, None)
        assert np.allclose(nf.force, -c[:, None] * np.einsum("nab,nb->na", p, v_end - vs),
                           rtol=1e-14, atol=1e-15)
        assert np.allclose(nf.d_velocity, -factor * c[:, None, None] * p, rtol=1e-14)
        assert not nf.d_velocity.flags.writeable


def test_hand_force_against_the_pd_law():
    """F = s(t) (F_ff + K_p (d - d*) + K_d d') a on the bottom node, d = (top - q0) . a."""
    a = np.array([0.6, 0.8])
    hand = PDHand(0, (0.05, 0.08), tuple(a), 0.08, 0.3, kp=40.0, kd=0.5, ramp_time=0.1)
    q, v = RNG.standard_normal((4, 2)) * 0.01, RNG.standard_normal((4, 2))
    t = 0.04
    s = (t / 0.1) ** 2 * (3.0 - 2.0 * t / 0.1)
    d = (np.array([0.05, 0.08]) - q[0]) @ a
    push = 0.3 + 40.0 * (d - 0.08) + 0.5 * -(v[0] @ a)
    nf = hand.evaluate(t, q, v, np.ones(4))
    assert np.allclose(nf.force[0], s * push * a, rtol=1e-13)
    assert not nf.force[1:].any()
    assert np.allclose(nf.d_position[0], -s * 40.0 * np.outer(a, a), rtol=1e-13)
    assert np.allclose(nf.d_velocity[0], -s * 0.5 * np.outer(a, a), rtol=1e-13)
    assert hand == PDHand(0, (0.05, 0.08), tuple(a), 0.08, 0.3, kp=40.0, kd=0.5, ramp_time=0.1)


def test_books_remember_energies_only_of_unchanged_configurations():
    """The remembered elastic energy is the beam's own, and a configuration changed in place
    is evaluated again."""
    from debspring.spring.budget import Books

    class World:
        beam = DiscreteBeam.uniform(Card.poker(), 13)

        class scene:
            model = None

    books = Books(World)
    q = _chain(wiggle=1e-4)
    assert books._elastic(q) == World.beam.energy(q)
    assert books._elastic(q) == World.beam.energy(q)
    q[3] += 1e-4
    assert books._elastic(q) == World.beam.energy(q)
    q0 = _chain(wiggle=1e-4)
    ref = World.beam.evaluate(q).gradient @ (q - q0).ravel() - \
        (World.beam.energy(q) - World.beam.energy(q0))
    assert books.curvature_term(q0, q) == pytest.approx(ref, rel=1e-12, abs=1e-18)


def test_top_speed_follows_the_state():
    """A card's remembered top speed is the plain one of its velocities now."""
    from debspring.constraints import Constraints
    from debspring.spring import FLIGHT, CardState, CardSummary
    from debspring.system import State
    beam = DiscreteBeam.uniform(Card.poker(), 13)
    q = _chain()
    v = RNG.standard_normal(q.shape)
    c = CardState(0, beam, State(0.0, q, v), FLIGHT, Constraints(13), None, 0.0,
                  ContactSet(13), CardSummary(0, "AS"), None)
    assert c.top_speed() == float(np.max(np.linalg.norm(v, axis=1)))
    c.at(1e-3)                                   # the same velocities, a new state
    assert c.top_speed() == float(np.max(np.linalg.norm(v, axis=1)))
    w = 2.0 * v
    c.state = State(2e-3, q, w)
    assert c.top_speed() == float(np.max(np.linalg.norm(w, axis=1)))
