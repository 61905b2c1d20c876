"""The reserve behind the last card (``deck.last_stack = "card"``, the default): the rest
of the deck's front card, held in the hand for good, so that the last card springs against
what every other card springs against, a held card (against the rigid frozen stack alone
it ejects some 18 deg lower)."""

import pytest

from debspring import Scene, card_spring, load_scene

DISSIPATION = ("damping", "drag", "friction", "contact")


@pytest.fixture(scope="module")
def three():
    """The quick scene (15 nodes) with three cards, run to rest (about 5 s)."""
    return card_spring(load_scene("quick").replace(deck={"n_cards": 3}))


def test_the_last_card_springs_as_the_card_before_it(three):
    assert three.status == "ok", three.message
    last, before = three.cards[-1], three.cards[-2]
    # both eject against a held card with the hand's stack behind it; they differ by
    # where their neighbour settled after the push before (measured: 2.0e-6 of the speed,
    # 3.6e-4 deg). With the frozen stack behind the last card instead: 2.547 m/s, 8.56 deg
    # against 2.426 m/s, 26.88 deg
    assert last.ejection_speed == pytest.approx(before.ejection_speed, rel=2e-5)
    assert abs(last.ejection_angle - before.ejection_angle) <= 4e-3


def test_the_reserve_is_pushed_never_released_and_in_the_books(three):
    r = three.reserve
    assert r is not None and r.index == 3
    assert r.release_time is None and r.rest_time is None          # it stays in the hand
    assert len(three.cards) == 3 and three.positions.shape[1] == 3   # not a card of the frames
    assert three.summary()["reserve"]["index"] == 3
    b = r.budget
    # the last card's release pushes it back: card-card contact hands it energy (measured
    # 6.1e-4 J, 6 % of its hand's work), which its hand's damping and the contacts take
    assert b.exchange > 0.01 * b.hand
    assert abs(b.residual) <= 1e-6 * b.hand
    for k in DISSIPATION:
        assert getattr(b, k) >= -1e-6 * b.hand, k
    # its books are the run's too: the closure sums them, and the exchanges cancel
    assert three.energy_closure <= 1e-6
    assert abs(sum(c.budget.exchange for c in three.simulated)) <= 1e-9 * three.input_work
    assert three.max_card_penetration <= 1e-5


def test_last_stack_names_its_choices():
    with pytest.raises(ValueError, match=r"deck\.last_stack must be one of 'card', 'frozen', "
                                         r"'none', got 'deck'"):
        Scene().replace(deck={"last_stack": "deck"})
