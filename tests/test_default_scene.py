"""The default scene (four poker cards, 25 nodes) end to end, as the issue states it:
every card leaves the hand, lands and rests; no node penetrates the floor or another card
by more than 1e-5 m; the energy budget closes; card-card contact creates no energy; a
second run rests every card at the same place. About 15 s a run: the runs CI makes of the
production scene."""

import numpy as np
import pytest

from debspring import card_spring, load_scene


def _default():
    return card_spring(load_scene("default").replace(output={"render": False, "progress": False}))


@pytest.fixture(scope="module")
def run():
    return _default()


def test_every_card_leaves_lands_and_rests(run):
    assert run.status == "ok" and len(run.cards) == 4
    for c in run.cards:
        assert c.release_time is not None and c.leave_time > c.release_time
        assert c.first_ground_time is not None and c.first_ground_time > c.leave_time
        assert c.rest_time is not None and c.rest_speed < run.scene.flight.sleep_speed
        assert c.ejection_speed > 0.5 and -60.0 < c.ejection_angle < 60.0
    # the cards are released one after another, at least release_interval apart
    releases = np.array([c.release_time for c in run.cards])
    assert np.all(np.diff(releases) >= run.scene.deck.release_interval - 1e-9)


def test_no_penetration_of_floor_or_cards(run):
    assert run.max_ground_penetration <= 1e-5
    assert run.max_card_penetration <= 1e-5
    floor = run.scene.flight.ground_height + 0.5 * run.scene.card.thickness
    assert np.min(run.positions[..., 1]) >= floor - 1e-5


def test_no_two_cards_cross_in_any_frame(run):
    """Node-to-segment depth sees nodes only; the mid-lines of two cards must not cross
    between nodes either (a segment-segment test, independent of the contact rows)."""
    from debspring.coupling import crossing
    n = run.positions.shape[1]
    for frame in run.positions:
        for i in range(n):
            for j in range(i + 1, n):
                assert not crossing(frame[i], frame[j])


def test_energy_closes_and_contact_only_dissipates(run):
    assert run.energy_closure <= 1e-6  # the engine closes the budget to ~4e-8 (issue 14: 1e-6)
    for c in run.simulated:           # the cards and the reserve behind the last one
        b = c.budget
        for k in ("damping", "drag", "friction", "contact"):
            assert getattr(b, k) >= -1e-6 * b.hand, (c.index, k)
        assert b.numerical >= -5e-3 * b.hand
    assert abs(sum(c.budget.exchange for c in run.simulated)) <= 1e-9 * run.input_work


def test_pd_hand_reaches_its_target_faster_than_a_constant_push(run):
    p1 = run.phase_one
    assert p1.error < 0.01
    assert p1.uncontrolled_settle_time is None or p1.uncontrolled_settle_time > p1.settle_time


def test_same_scene_same_rest_positions(run):
    again = _default()
    assert [c.rest_center for c in again.cards] == [c.rest_center for c in run.cards]
    assert [c.rest_time for c in again.cards] == [c.rest_time for c in run.cards]
