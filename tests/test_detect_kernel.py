"""The compiled card-card detection rules and box pairs (debspring.detect_kernel) against
their NumPy forms, on the calls of a real scene: the quick deck, released, landed, at rest."""

import numpy as np
import pytest

from debspring import card_spring, coupling, detect_kernel, kernels
from debspring.scene import load_scene
from debspring.spring import contact_solver

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba absent: no compiled path")


@pytest.fixture(scope="module")
def calls():
    """The arguments of every detection and box-pair query of the quick scene, its steps'
    candidate searches made pair by pair."""
    seen = {"detect": [], "boxes": []}
    # the engine imports box_pairs by name; its compiled form is looked up on the module
    detect, boxes = coupling.detect, detect_kernel.box_pairs

    def spy_detect(*args):
        seen["detect"].append(_copied(args))
        return detect(*args)

    def spy_boxes(*args):
        seen["boxes"].append(_copied(args))
        return boxes(*args)

    # the step's candidate search pair by pair: through coupling.detect, as the passes'
    candidates = detect_kernel.candidates
    coupling.detect, detect_kernel.box_pairs = spy_detect, spy_boxes
    detect_kernel.candidates = lambda *args: None
    try:
        card_spring(load_scene("quick"))
    finally:
        coupling.detect, detect_kernel.box_pairs = detect, boxes
        detect_kernel.candidates = candidates
    return seen


def _copied(args):
    """The call's arguments as they were (the engine goes on changing its dicts)."""
    return tuple(dict(a) if isinstance(a, dict) else a for a in args)


def numpy_form(module, name: str, fn, *args, off=None):
    """``fn(*args)`` with the compiled ``module.name`` returning ``off`` (what it returns
    where numba is absent): the NumPy form."""
    saved = getattr(module, name)
    setattr(module, name, lambda *a: off)
    try:
        return fn(*args)
    finally:
        setattr(module, name, saved)


def _numpy(fn, name, *args):
    return numpy_form(detect_kernel, name, fn, *args)


def test_detection_finds_the_numpy_forms_contacts(calls):
    """Every field of every new contact the same, bit for bit (measured on the quick
    and default scenes: 3356 calls, 1552 new contacts, none apart): the rules compare
    the same numbers the NumPy form compares."""
    found = against_existing = 0
    for args in calls["detect"]:
        got = coupling.detect(*args)
        ref = _numpy(coupling.detect, "join_rules", *args)
        for name in coupling._CONTACT_FIELDS:
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name
        found += len(ref)
        a, b, existing = args[0], args[1], args[5]
        against_existing += bool(len(ref)) and bool(((existing.a == b) & (existing.b == a)).any())
    assert len(calls["detect"]) > 100 and found > 20
    assert against_existing > 0      # the covered and mirrored rules had contacts to read


def test_box_pairs_are_the_numpy_forms(calls):
    """The same pairs in the same order (the passes and the candidates walk them in it)."""
    pairs = 0
    for args in calls["boxes"]:
        got = contact_solver.box_pairs(*args)
        assert got == _numpy(contact_solver.box_pairs, "box_pairs", *args)
        pairs += len(got)
    assert len(calls["boxes"]) > 100 and pairs > 0


def test_the_steps_candidate_search_is_the_numpy_forms():
    """A step's candidate contacts searched in one compiled call (every pair of cards
    whose boxes meet) against the search pair by pair through coupling.detect, on every
    step of the quick scene that has a pair: the same contacts in the same order, bit for
    bit (measured on the quick and default scenes: 1921 searches, 1540 candidates)."""
    from debspring.spring import semismooth_contact

    search = semismooth_contact._SemismoothPasses._candidates
    compiled = detect_kernel.candidates
    seen = {"searches": 0, "candidates": 0}

    def both(passes):
        got = search(passes)
        ref = _numpy(search, "candidates", passes)
        for name in coupling._CONTACT_FIELDS:
            x, y = getattr(got, name), getattr(ref, name)
            assert x.dtype == y.dtype and np.array_equal(x, y), name
        seen["searches"] += 1
        seen["candidates"] += len(ref)
        return got

    semismooth_contact._SemismoothPasses._candidates = both
    try:
        card_spring(load_scene("quick"))
    finally:
        semismooth_contact._SemismoothPasses._candidates = search
    assert detect_kernel.candidates is compiled
    assert seen["searches"] > 100 and seen["candidates"] > 20
