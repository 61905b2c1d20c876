"""The compiled semismooth iterations (debspring.semismooth_kernel) against the Python
iterations of debspring.semismooth that they replace: the same outcomes, iteration
counts and active sets, and the same iterates to the round-off of the BLAS builds."""

import numpy as np
import pytest

from debspring import dense_kernels, newton_kernel, semismooth, semismooth_kernel
from debspring.scene import load_scene
from debspring.spring import card_spring, semismooth_contact

from test_semismooth import COMPLIANCE, THICK, _bent_onto_rest

pytestmark = pytest.mark.skipif(not semismooth_kernel.available(), reason="numba not installed")

#: The Python loop multiplies with NumPy's OpenBLAS, the compiled one with SciPy's (0.3.31
#: and 0.3.30 here), whose matrix-vector kernels differ in the last bit of about one sum
#: in fifty. The iterations carry such a bit on: over every solve of the quick and the
#: default scene (896) the end velocities differed by at most 3.1e-14 and 1.2e-13 of
#: their scale, and the contact forces, multipliers of nearly redundant rows, by 3.9e-13
#: and 3.8e-11 of the largest; never an iteration count or an active set. The bounds are
#: about 10x the largest of these.
ROUND_OFF = 1e-12
FORCE_ROUND_OFF = 4e-10


def _both(problems, contacts, *args, **kwargs):
    """The compiled solve and the Python one of the same step."""
    semismooth_kernel.ENABLED = True
    compiled = semismooth.semismooth_solve(problems, contacts, *args, **kwargs)
    semismooth_kernel.ENABLED = False
    try:
        python = semismooth.semismooth_solve(problems, contacts, *args, **kwargs)
    finally:
        semismooth_kernel.ENABLED = True
    return compiled, python


def _assert_same(compiled, python):
    assert (compiled is None) == (python is None)
    if python is None:
        return
    assert compiled.iterations == python.iterations
    for name in ("active", "stick", "slip"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(python, name))
    for k in python.x:
        scale = np.abs(python.x[k]).max()
        np.testing.assert_allclose(compiled.x[k], python.x[k], rtol=0, atol=ROUND_OFF * scale)
        force = max(np.abs(python.normal[k]).max(), 1e-12)
        np.testing.assert_allclose(compiled.normal[k], python.normal[k], rtol=0,
                                   atol=FORCE_ROUND_OFF * force)


@pytest.mark.parametrize("friction", [0.0, 0.3])
@pytest.mark.parametrize("speed", [0.3, 0.5])
def test_a_card_falling_onto_a_resting_one(speed, friction):
    beam, q, problem, cands = _bent_onto_rest(speed)
    compiled, python = _both({0: problem}, cands, friction, THICK, COMPLIANCE,
                             np.zeros(len(cands), bool), fixed={1: q[1]})
    assert python is not None and 0 < python.active.sum() < len(cands)
    _assert_same(compiled, python)


def test_every_solve_of_the_quick_scene(monkeypatch):
    """Each semismooth solve of the quick scene (two cards: the release against the card
    behind, the landing on the floor and on each other) both ways; the scene goes on with
    the Python one."""
    seen = []

    def both(problems, contacts, *args, **kwargs):
        compiled, python = _both(problems, contacts, *args, **kwargs)
        _assert_same(compiled, python)
        seen.append((len(problems), len(contacts), args[0]))
        return python

    monkeypatch.setattr(semismooth_contact, "semismooth_solve", both)
    result = card_spring(load_scene("quick").replace(output={"render": False,
                                                             "progress": False}))
    assert result.status == "ok"
    # the release of card 1 against card 2 (two moving cards, with friction) is among them
    assert any(n == 2 and friction > 0.0 for n, _, friction in seen)
    assert len(seen) > 50


def test_pairwise_sum_is_numpys():
    rng = np.random.default_rng(1)
    for n in list(range(0, 140)) + [255, 256, 257, 1000, 4099]:
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-6, 6, n)
        assert dense_kernels._pairwise_sum(a) == (np.add.reduce(a) if n else 0.0)


def test_it_leaves_a_card_without_compiled_terms_to_python():
    beam, q, problem, cands = _bent_onto_rest(0.3)
    del problem._kernel_terms
    assert semismooth_kernel._stack([problem]) is None
    assert newton_kernel.available()
