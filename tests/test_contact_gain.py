"""The card-card energy check of a step (debspring.spring.step._contact_gain): the plastic
impulse (normal forces with the plastic reset) and friction each only take energy, and
neither may pass for the other."""

import pytest

from debspring.spring.step import CONTACT_ENERGY_SLACK, _contact_gain


def test_a_plastic_impact_with_friction_takes_energy():
    # normal forces -1e-4 J, friction -1e-5 J, the reset -2e-5 J, on two cards
    work = {3: (-6e-5, -4e-6, -1e-5), 4: (-4e-5, -6e-6, -1e-5)}
    assert _contact_gain(work) == pytest.approx(-1e-5)
    assert _contact_gain(work) <= CONTACT_ENERGY_SLACK


def test_the_reset_and_the_normal_forces_are_one_impulse():
    # the reset slowed the nodes more than the step does; the normal forces give part back
    work = {3: (1e-4, -1e-6, -3e-4), 4: (0.0, 0.0, 0.0)}
    assert _contact_gain(work) < 0.0


def test_friction_may_not_pay_for_normal_forces_that_make_energy():
    # the step of the default deck at 2.1494 s: cards 29 and 30 collide in the air; normal
    # forces and reset give 4.668e-3 J, friction takes 4.701e-3 J, 3.3e-5 J net lost
    work = {29: (2.5e-3, -2.307e-3, 0.0), 30: (2.168e-3, -2.394e-3, 0.0)}
    assert sum(sum(w) for w in work.values()) < 0.0            # the old check passed it
    assert _contact_gain(work) == pytest.approx(4.668e-3)
    assert _contact_gain(work) > CONTACT_ENERGY_SLACK


def test_normal_forces_may_not_pay_for_friction_that_makes_energy():
    work = {1: (-1e-3, 2e-6, 0.0)}
    assert _contact_gain(work) == pytest.approx(2e-6)
    assert _contact_gain({}) == 0.0
