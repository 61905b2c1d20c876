"""The compiled set-up of the semismooth solve (debspring.semismooth_setup_kernel) against
the Python set-up it replaces (semismooth._Rates, joint_solve._row_targets and
_row_softness, StepProblem.cold_tolerance): the same rows, targets, softness and cold
tolerances to the bit, on the solves of a real scene; and the whole compiled solve
against the Python one (set-up and iterations) on the same solves."""

import numpy as np
import pytest

from debspring import semismooth, semismooth_kernel, semismooth_setup_kernel as ssk
from debspring.card_impact import closing_share
from debspring.scene import load_scene
from debspring.spring import card_spring, semismooth_contact

from test_semismooth import COMPLIANCE, THICK, _bent_onto_rest
from test_semismooth_kernel import _assert_same

pytestmark = pytest.mark.skipif(not semismooth_kernel.available(), reason="numba not installed")


def _setup(problems, contacts, thickness, compliance, start=None, fixed=None, closing=None):
    """The compiled set-up of a solve: (wheres, A, D, offsets, c, soft, tolerances)."""
    cards = sorted(problems)
    per_card, beam = semismooth_kernel._stack([problems[k] for k in cards])
    n = per_card[1].shape[2]
    fixed_ids, fixed_q = ssk._fixed(contacts, problems, fixed or {}, n)
    ids = np.array(cards, np.int64)
    beta = np.array([problems[k].stencil.beta_end for k in cards])
    co, h = contacts, problems[cards[0]].dt
    e, D, A, offsets, wheres = ssk._card_rows(co.a, co.node, co.b, co.segment, co.weight,
                                              co.normal, ids, n, beta)
    c = ssk._targets(e, co.a, co.node, co.b, co.segment, co.weight, ids, fixed_ids,
                     per_card[1][:, 0], per_card[1][:, 1], fixed_q, thickness,
                     closing_share(h, closing), h)
    soft = ssk._softness(co.a, co.b, ids, beta, compliance, h)
    start = start or {}
    extras = np.zeros((len(cards), n, 2))
    has = np.zeros(len(cards), bool)
    for i, k in enumerate(cards):
        if k in start and problems[k].extra is not None:
            extras[i], has[i] = problems[k].extra, True
    tols = ssk._cold_tolerances(per_card, beam, np.stack([problems[k].scale for k in cards]),
                                np.array([problems[k].tolerance_terms for k in cards]),
                                np.array([k in start for k in cards]), extras, has)
    return wheres, A, D, offsets, c, soft, tols


def _assert_same_setup(problems, contacts, thickness, compliance, start=None, fixed=None,
                       closing=None):
    """The compiled set-up is the Python one to the bit (the same operations in the same
    order: measured identical on every solve of the quick and the default scene)."""
    cards = sorted(problems)
    rates = semismooth._Rates(problems, contacts, thickness, fixed or {}, closing, compliance)
    wheres, A, D, offsets, c, soft, tols = _setup(problems, contacts, thickness, compliance,
                                                  start, fixed, closing)
    np.testing.assert_array_equal(c, rates.c)
    np.testing.assert_array_equal(soft, rates.soft)
    for i, k in enumerate(cards):
        _, at, A_k, D_k = rates.cards[k]
        np.testing.assert_array_equal(wheres[i], at)
        np.testing.assert_array_equal(A[offsets[i]:offsets[i + 1]], A_k)
        np.testing.assert_array_equal(D[offsets[i]:offsets[i + 1]], D_k)
        if start and k in start:
            assert tols[i] == problems[k].cold_tolerance()


@pytest.mark.parametrize("closing", [None, 4e-3])
def test_the_rows_of_a_card_falling_onto_a_resting_one(closing):
    beam, q, problem, cands = _bent_onto_rest(0.3)
    _assert_same_setup({0: problem}, cands, THICK, COMPLIANCE, fixed={1: q[1]},
                       closing=closing)
    # a start from the predicted velocities: its cold tolerance, under an extra force
    problem.extra = np.full((beam.n_nodes, 2), 1e-3)
    _assert_same_setup({0: problem}, cands, THICK, COMPLIANCE, start={0: problem.x0 * 0.9},
                       fixed={1: q[1]})


def test_every_solve_of_the_quick_scene(monkeypatch):
    """Each semismooth solve of the quick scene: its set-up to the bit, and the compiled
    solve against the Python one, and the compiled stacking of the cards' terms against
    the Python stacking (to the bit: the same arrays). Measured over its 246 solves (and
    the default scene's 811): end velocities within 2.6e-14 (1.9e-13) of their scale,
    contact forces within 5.3e-13 (6.3e-16) of the largest, never an iteration count or
    an active set; the bounds of test_semismooth_kernel (1e-12 and 4e-10) are about 10x
    those figures and more."""
    seen = []

    def both(problems, contacts, *args, **kwargs):
        friction, thickness, compliance, active = args
        _assert_same_setup(problems, contacts, thickness, compliance, kwargs.get("start"),
                           kwargs.get("fixed"), kwargs.get("closing"))
        saved = {k: p.extra for k, p in problems.items()}

        def solve_with(module, flag: str, value: bool):
            """The solve from the same extra forces, with ``module.flag`` set to ``value``."""
            for k, p in problems.items():
                p.extra = saved[k]
            setattr(module, flag, value)
            try:
                return semismooth.semismooth_solve(problems, contacts, *args, **kwargs)
            finally:
                setattr(module, flag, True)

        compiled = solve_with(semismooth_kernel, "ENABLED", True)
        python = solve_with(semismooth_kernel, "ENABLED", False)
        _assert_same(compiled, python)
        # the cards' terms stacked in Python: the same
        _assert_identical(solve_with(ssk, "PAIRS", False), compiled)
        seen.append(len(problems))
        return python

    monkeypatch.setattr(semismooth_contact, "semismooth_solve", both)
    result = card_spring(load_scene("quick").replace(output={"render": False,
                                                             "progress": False}))
    assert result.status == "ok"
    assert 2 in seen and len(seen) > 50


def _assert_identical(a, b):
    assert (a is None) == (b is None)
    if a is not None:
        assert a.iterations == b.iterations
        for name in ("active", "stick", "slip", "force_n", "force_t"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for k in a.x:
            np.testing.assert_array_equal(a.x[k], b.x[k])
            np.testing.assert_array_equal(a.normal[k], b.normal[k])
            np.testing.assert_array_equal(a.tangential[k], b.tangential[k])


def test_it_leaves_cards_at_rest_of_another_beam_to_python():
    beam, q, problem, cands = _bent_onto_rest(0.3)
    assert ssk._fixed(cands, {0: problem}, {1: q[1][:-1]}, beam.n_nodes) is None
    sol = semismooth.semismooth_solve({0: problem}, cands, 0.0, THICK, COMPLIANCE,
                                      np.zeros(len(cands), bool), fixed={1: q[1]})
    assert sol is not None
