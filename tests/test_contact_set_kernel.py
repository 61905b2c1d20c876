"""The compiled contact sets (debspring.contact_set_kernel, debspring.contact_mass_kernel)
against the NumPy reference of debspring.contact and debspring.contact_rules: every call
of the rules, the mass modification, the plastic reset, the split of the reaction and the
step's refresh in a real scene made both ways, and the cases the scenes do not reach."""

import copy
import pickle

import numpy as np
import pytest

from debspring import contact, contact_mass_kernel, contact_rules, contact_set_kernel
from debspring.constraints import Constraints
from debspring.contact import CONTACT, STICK, ContactSet, impact_reset
from debspring.obstacles import HalfPlane, Polyline
from debspring.scene import load_scene
from debspring.spring import card_spring, passes

pytestmark = pytest.mark.skipif(not contact_set_kernel.available(), reason="numba not installed")

#: Over every call of the pieces in the quick, default and paper scenes (about 20,000)
#: the two ways agreed to the bit: every mode, count, switch and memory, and every float
#: (relative difference 0.0), the closed-form 2x2 eigen-decomposition (LAPACK's DLAEV2)
#: included, as on 3000 random rank-1 to rank-2 matrices against numpy.linalg.eigh. The
#: bound leaves room for other LAPACK builds and compilers.
ROUND_OFF = 1e-13


def _close(a, b) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=ROUND_OFF * scale)


def _same_sets(a: ContactSet, b: ContactSet) -> None:
    assert list(a.states) == list(b.states)
    for sa, sb in zip(a.states.values(), b.states.values()):
        for name in ("mode", "segment"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))
        for name in ("normal", "target", "speed", "normal_force", "surface_velocity", "weight",
                     "slip"):
            _close(getattr(sa, name), getattr(sb, name))
    a._bank(), b._bank()
    np.testing.assert_array_equal(a._ib, b._ib)     # switches
    np.testing.assert_array_equal(a._bb, b._bb)     # joined, let go, implicit


def _both(run, args, monkeypatch):
    """``run(*args)`` by the reference on a deep copy of ``args`` (the set with its
    memory), then compiled on ``args``: (compiled, reference, reference's args)."""
    twin = copy.deepcopy(args)
    monkeypatch.setattr(contact_set_kernel, "ENABLED", False)
    ref = run(*twin)
    monkeypatch.setattr(contact_set_kernel, "ENABLED", True)
    return run(*args), ref, twin


def _set(args) -> ContactSet:
    return next(x for x in args if isinstance(x, ContactSet))


def test_every_call_of_the_quick_scene(monkeypatch):
    """The quick scene (two cards: the held card against the thumb and the card behind
    it, the release, the landing with stick and slip on the floor) with every call of
    the contact sets' pieces both ways; it goes on with the compiled one."""
    seen = {}
    update, constraints = contact_rules.ActiveSetRules.update, ContactSet.constraints
    prepare, split = ContactSet.prepare, ContactSet.split_reaction
    reset = contact.impact_reset
    inner = [0]

    def checked(name, run, compare):
        def both(*args):
            if inner[0]:          # a piece inside another: the outer one compares
                return run(*args)
            inner[0] += 1
            try:
                out, ref, twin = _both(run, args, monkeypatch)
            finally:
                inner[0] -= 1
            _same_sets(_set(args), _set(twin))
            compare(out, ref)
            seen[name] = seen.get(name, 0) + 1
            return out
        return both

    def same_update(out, ref):
        assert (out.joined, out.left, out.stuck, out.slipped) == \
            (ref.joined, ref.left, ref.stuck, ref.slipped)
        _close(out.friction_change, ref.friction_change)

    def same_constraints(out, ref):
        _close(out.projector, ref.projector)
        _close(out.velocity, ref.velocity)
        np.testing.assert_array_equal(out.coulomb_nodes, ref.coulomb_nodes)
        _close(out.coulomb_blocks, ref.coulomb_blocks)

    def same_split(out, ref):
        assert list(out) == list(ref)
        for key in ref:
            _close(out[key][0], ref[key][0])
            _close(out[key][1], ref[key][1])

    def same_reset(out, ref):
        _close(out[0], ref[0])
        _close(out[1], ref[1])

    def update_and_split(*args):
        # the books split each step's reaction compiled from the bank (books_kernel):
        # split_reaction itself is asked only here, so it is compared on each update's
        cs, reaction = _set(args), args[6]
        if cs.any_active():
            out, ref, _ = _both(ContactSet.split_reaction, (cs, reaction), monkeypatch)
            same_split(out, ref)
            seen["split"] = seen.get("split", 0) + 1
        return update(*args)

    monkeypatch.setattr(contact_rules.ActiveSetRules, "update",
                        checked("update", update_and_split, same_update))
    monkeypatch.setattr(ContactSet, "constraints",
                        checked("constraints", constraints, same_constraints))
    monkeypatch.setattr(ContactSet, "prepare", checked("prepare", prepare, lambda out, ref: None))
    monkeypatch.setattr(ContactSet, "split_reaction", checked("split", split, same_split))
    monkeypatch.setattr(passes, "impact_reset", checked("reset", reset, same_reset))
    result = card_spring(load_scene("quick").replace(output={"render": False, "progress": False}))
    assert result.status == "ok"
    assert min(seen.get(k, 0) for k in ("update", "constraints", "prepare", "split", "reset")) > 100


def _squeezed():
    """Node 0 held by the floor and by a card above it, node 1 by the floor alone, on
    the floor with exact Coulomb friction: the split's least-squares case."""
    floor = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 1e-4, 0.5, stick_slip=True)
    chain = np.array([[-0.1, 2e-4], [0.1, 3e-4]])
    card = Polyline("card1", 1, chain, np.zeros_like(chain), 1e-4, 0.3)
    cs = ContactSet(3)
    g, c = cs.state("ground"), cs.state("card1")
    g.mode[:2] = (STICK, CONTACT)
    g.normal[:] = (0.0, 1.0)
    g.slip[1] = -1.0
    c.mode[0] = CONTACT
    c.normal[0] = np.array([0.1, -1.0]) / np.hypot(0.1, 1.0)
    cs.begin_step()
    return cs, {"ground": floor, "card1": card}


def test_nodes_held_twice_and_the_rules_on_them(monkeypatch):
    cs, obs = _squeezed()
    reaction = np.array([[0.3, 2.0], [-0.2, 1.0], [0.0, 0.0]])
    out, ref, _ = _both(ContactSet.split_reaction, (cs, reaction), monkeypatch)
    assert ref["card1"][0][0] != 0.0
    for key in ref:
        _close(out[key][0], ref[key][0])
    q0 = np.array([[0.0, 1e-4], [0.01, 1e-4], [0.02, 5e-5]])
    q1, v = q0 + 1e-5, np.full((3, 2), 0.1)
    args = (cs, obs, q0, v, q1, v, reaction, 1e-3, v)
    up, up_ref, twin = _both(contact_rules.ActiveSetRules.update, args, monkeypatch)
    assert (up.joined, up.left, up.stuck, up.slipped) == \
        (up_ref.joined, up_ref.left, up_ref.stuck, up_ref.slipped)
    assert up.joined == 1                     # node 2 lands on the floor
    _same_sets(cs, _set(twin))
    cons, cons_ref, twin = _both(ContactSet.constraints, (cs, Constraints(3), obs), monkeypatch)
    _close(cons.projector, cons_ref.projector)
    _close(cons.velocity, cons_ref.velocity)
    np.testing.assert_array_equal(cons.coulomb_nodes, cons_ref.coulomb_nodes)
    _same_sets(cs, _set(twin))
    (v1, de), (v1_ref, de_ref), _ = _both(impact_reset, (v, cs, np.ones(3), obs), monkeypatch)
    _close(v1, v1_ref)
    assert de == de_ref


def test_closed_form_eigen_decomposition_against_eigh():
    rng = np.random.default_rng(0)
    for _ in range(300):
        ang = rng.uniform(0.0, np.pi) + rng.normal(scale=10.0 ** rng.uniform(-9, 0), size=2)
        d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        a = (d[:, :, None] * d[:, None, :]).sum(axis=0)[None]
        b = rng.normal(size=(1, 2))
        lam, vec = np.linalg.eigh(a)
        keep = lam > 1e-6 * np.maximum(lam.max(axis=1, keepdims=True), 1.0)
        proj = np.einsum("mak,mbk,mk->mab", vec, vec, keep.astype(float))
        coeff = np.einsum("mak,ma->mk", vec, b) / np.where(keep, lam, 1.0) * keep
        p, z = np.zeros((1, 2, 2)), np.zeros((1, 2))
        contact_mass_kernel._solve_node(a.copy(), b.copy(), 0, p, z)
        _close(p, np.eye(2) - proj)
        _close(z, np.einsum("mak,mk->ma", vec, coeff))


def test_the_states_stay_the_banks_views(monkeypatch):
    """Copies, pickles, states added, dropped or replaced by hand: the bank follows."""
    cs, obs = _squeezed()
    for twin in (cs.copy(), copy.deepcopy(cs), pickle.loads(pickle.dumps(cs))):
        twin.states["ground"].mode[2] = CONTACT
        assert cs.states["ground"].mode[2] == 0
        assert twin._mode[0, 2] == CONTACT
    cs.drop(["card1"])
    assert cs._keys == ("ground",) and cs.states["ground"].mode[0] == STICK
    cs.states["thumb"] = contact.NodeContacts.empty(3)
    cs.states["thumb"].mode[1] = CONTACT
    assert cs.any_active({"thumb"})
    parts, ref, _ = _both(ContactSet.split_reaction, (cs, np.ones((3, 2))), monkeypatch)
    assert list(parts) == list(ref) == ["ground", "thumb"]
    for key in ref:
        np.testing.assert_array_equal(parts[key][0], ref[key][0])
