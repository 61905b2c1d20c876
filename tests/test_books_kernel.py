"""The compiled books (debspring.spring.books_kernel) against the NumPy path of
debspring.spring.budget, their reference: on every booked step of the quick scene to its
cards' landing, and on a node squeezed between two obstacles (the least-squares split).

Measured with every call of the default, paper and quick scenes made both ways: a step's
budget increments agree to 2.3e-15 of their value; the hand's and the damping's to 4.4e-16
of the sum of the magnitudes of their terms (the reaction's work on the free nodes is a
Newton residual, a sum that cancels to 1e-7 of its terms; a dashpot's work sums element
terms where the reference sums node forces); the curvature term to 7e-16 of the largest
of the energies and of sum |grad_j dq_j| it is the difference of (the term itself is
often round-off: 0.36 of it); the obstacles' work to 1.7e-14 of its value, their gain to
3.4e-16, the held nodes the same. The tolerances are about ten times these.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from debspring import card_spring, kernels, load_scene
from debspring.beam import DiscreteBeam
from debspring.card import Card
from debspring.contact import CONTACT, ContactSet
from debspring.damping import axial_dashpots, bending_dashpots
from debspring.forces import ViscousDamping
from debspring.spring import books_calls, books_kernel
from debspring.spring.budget import Books
from debspring.spring.results import Budget

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba absent or switched off")

ENTRY = 3e-14        # of an entry's value
SUMMED = 5e-15       # of the sum of the magnitudes of a summed entry's terms
CURVATURE = 1e-14    # of the energies and products the curvature term is the difference of
OBSTACLE = 2e-13


def _both(monkeypatch, call):
    """``call()`` by the reference path, then by the compiled one."""
    monkeypatch.setattr(books_kernel, "ENABLED", False)
    ref = call()
    monkeypatch.setattr(books_kernel, "ENABLED", True)
    return ref, call()


def _close(a: float, b: float, scale: float, tol: float) -> bool:
    return abs(a - b) <= tol * max(abs(a), abs(b), scale)


def _scales(books, system, s0, s1, v_start, reaction, dt, scheme, hand_forces, trial):
    """The sums of the magnitudes of the hand's and the damping's terms of a step, J."""
    t, q, v = scheme.point(s0, s1, v_start)
    m = system.masses
    held = trial.obstacle_work[2] if trial is not None else np.zeros(len(v), bool)
    hand = dt * np.abs(np.where(held[:, None], 0.0, reaction) * v).sum()
    hand += sum(dt * np.abs(f.evaluate(t, q, v, m).force * v).sum() for f in hand_forces)
    damp = sum(dt * np.abs(f.evaluate(t, q, v, m).force * v).sum()
               for f in system.forces if isinstance(f, ViscousDamping))
    model, beam = books.model, books.beam
    g = axial_dashpots(beam, q, v, model.axial_damping, False)[0]
    damp += dt * np.abs(g * np.concatenate([v[:-1], v[1:]], axis=1)).sum()
    if model.bending_damping > 0.0:
        g = bending_dashpots(beam, q, v, model.bending_damping, False)[0]
        damp += dt * np.abs(g * np.concatenate([v[:-2], v[1:-1], v[2:]], axis=1)).sum()
    return {"hand": hand, "damping": damp}


@pytest.fixture(scope="module")
def quick_steps():
    """The quick scene to its cards' landing with every call of the books made both ways:
    the worst differences, by what was compared, and the calls' count."""
    mp = pytest.MonkeyPatch()
    worst: dict[str, float] = {}
    counts: dict[str, int] = {}

    def note(key: str, ok: bool) -> None:
        counts[key] = counts.get(key, 0) + 1
        worst[key] = worst.get(key, 0) + (not ok)

    account, step_terms = Books.account, Books.step_terms

    def checked_account(self, budget, system, s0, s1, v_start, reaction, dt, scheme,
                        hand_forces=(), trial=None, curvature=None):
        args = (system, s0, s1, v_start, reaction, dt, scheme, hand_forces, trial, curvature)
        ref, new = _both(mp, lambda: _booked(account, self, args))
        scales = _scales(self, *args[:-1])
        for name, a in ref.items():
            b = new[name]
            note(name, _close(a, b, scales.get(name, 0.0), SUMMED if name in scales else ENTRY))
        account(self, budget, *args)

    def checked_terms(self, card, trial, dt, system, hand_forces=()):
        before = _entries(card.summary.budget)
        ref, new = _both(mp, lambda: (*step_terms(self, card, trial, dt, system, hand_forces),
                                      trial.obstacle_work))
        # the checks' call computes the books (trial.books) and books nothing: a rejected
        # step leaves the budget as it was
        note("books nothing", _entries(card.summary.budget) == before)
        note("books computed", trial.books is not None)
        if ref[0] is not None:
            q0, q1 = card.state.positions, trial.state.positions
            el = self.beam.elements(q1, False)
            dq = q1 - q0
            products = np.abs(el.stretch_grad * np.concatenate([dq[:-1], dq[1:]], axis=1)).sum() \
                + np.abs(el.bend_grad * np.concatenate([dq[:-2], dq[1:-1], dq[2:]], axis=1)).sum()
            scale = max(self.beam.energy(q0), self.beam.energy(q1), products)
            note("curvature", _close(ref[0], new[0], scale, CURVATURE))
        note("gain", _close(ref[1], new[1], 0.0, OBSTACLE))
        for k in (0, 1):
            note(f"obstacle work {k}", _close(ref[2][k], new[2][k], 0.0, OBSTACLE))
        note("held", np.array_equal(ref[2][2], new[2][2]))
        counts["steps with held nodes"] = counts.get("steps with held nodes", 0) + ref[2][2].any()
        note("node work", np.allclose(ref[2][3], new[2][3], rtol=OBSTACLE, atol=0.0))
        return new[:2]

    mp.setattr(Books, "account", checked_account)
    mp.setattr(Books, "step_terms", checked_terms)
    try:
        result = card_spring(load_scene("quick").replace(
            flight={"max_time": 0.5}, output={"render": False, "progress": False}))
    finally:
        mp.undo()
    return result, worst, counts


def _entries(budget: Budget) -> dict[str, float]:
    return {k: getattr(budget, k) for k in Budget.__dataclass_fields__}


def _booked(account, books, args) -> dict[str, float]:
    """The entries one step adds to a zeroed budget."""
    b = Budget()
    account(books, b, *args)
    return _entries(b)


def test_compiled_books_are_the_reference_books_on_a_scene(quick_steps):
    result, failed, counts = quick_steps
    assert result.status == "ok"
    assert counts["hand"] > 500 and counts["curvature"] > 100 and counts["node work"] > 500
    assert counts["steps with held nodes"] > 100 and counts["books computed"] > 500
    assert not any(failed.values()), {k: (v, counts[k]) for k, v in failed.items() if v}
    assert result.energy_closure < 1e-7


def test_the_scene_books_with_the_compiled_path():
    assert books_kernel.available()


def test_a_node_squeezed_between_two_obstacles_shares_its_reaction_by_least_squares(monkeypatch):
    beam = DiscreteBeam.uniform(Card.poker(), 5)
    rng = np.random.default_rng(3)
    n = beam.n_nodes
    q0 = beam.straight()
    q1 = q0 + 1e-4 * rng.standard_normal((n, 2))
    v = rng.standard_normal((n, 2))
    reaction = rng.standard_normal((n, 2))
    contacts = ContactSet(n)
    for key, nodes, angle in (("floor", [0, 1, 2], 0.3), ("wall", [2, 4], 1.9)):
        st = contacts.state(key)
        st.mode[nodes] = CONTACT
        st.normal[nodes] = (np.cos(angle), np.sin(angle))
    contacts.state("thumb")                     # an obstacle that holds nothing
    impulse = np.zeros((n, 2))
    impulse[1] = (0.0, 2.0)
    trial = SimpleNamespace(contacts=contacts, impulse=impulse, obstacle_work=None)
    dt = 1e-3
    ref = Books.obstacle_work(trial, reaction, dt, v)
    trial.obstacle_work = ref
    gain = Books.obstacle_gain(trial, v, dt, beam.masses)
    consts = books_kernel.pack(beam)
    curv, work, given, books = books_calls.step(consts, q0, q1, v, v, v, impulse, reaction, dt,
                                                False, False, contacts, None)
    assert books is None
    assert work[:2] == pytest.approx(ref[:2], rel=1e-14)
    np.testing.assert_array_equal(work[2], ref[2])
    np.testing.assert_allclose(work[3], ref[3], rtol=1e-14, atol=0.0)
    assert given == pytest.approx(gain, rel=1e-14) and given > 0.0
    books = Books(SimpleNamespace(beam=beam, scene=SimpleNamespace(model=None)))
    scale = max(beam.energy(q0), beam.energy(q1))
    for invariant in (False, True):
        ref_curv, new_curv = _both(monkeypatch, lambda: books.curvature_term(q0, q1, invariant))
        assert _close(ref_curv, new_curv, scale, CURVATURE)
        if not invariant:
            assert new_curv == curv
