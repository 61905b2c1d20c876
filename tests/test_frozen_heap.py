"""The objects alive when a run starts are set aside from the garbage collector for the
run and given back after it (debspring.spring.frozen_heap)."""

from __future__ import annotations

import gc

import pytest

import debspring.spring.output as output
from debspring import card_spring
from debspring.spring.frozen_heap import frozen_heap


@pytest.fixture(autouse=True)
def _unfrozen():
    gc.unfreeze()
    yield
    gc.unfreeze()


def test_freezes_for_the_block_and_gives_back():
    keep = [object() for _ in range(10)]
    with frozen_heap():
        inside = gc.get_freeze_count()
    assert inside >= len(keep)          # the objects alive at the start, ours among them
    assert gc.get_freeze_count() == 0


def test_gives_back_when_the_block_raises():
    with pytest.raises(RuntimeError):
        with frozen_heap():
            raise RuntimeError("a failed run")
    assert gc.get_freeze_count() == 0


# (a frozen object that its last reference leaves is freed all the same, so the frozen
# count may drop by a few between two reads: the tests ask whether objects are frozen)
def test_nested_blocks_unfreeze_at_the_outermost_end():
    with frozen_heap():
        with frozen_heap():
            pass
        assert gc.get_freeze_count() > 0      # the inner block left the freeze
    assert gc.get_freeze_count() == 0


def test_a_callers_own_freeze_stays():
    gc.freeze()
    with frozen_heap():
        pass
    assert gc.get_freeze_count() > 0          # not unfrozen: the caller's freeze


def test_card_spring_runs_frozen_and_gives_back(monkeypatch):
    seen = []

    def run_with_output(*args):
        seen.append(gc.get_freeze_count())
        return "result"

    monkeypatch.setattr(output, "run_with_output", run_with_output)
    assert card_spring("quick") == "result"
    assert seen and seen[0] > 0
    assert gc.get_freeze_count() == 0
