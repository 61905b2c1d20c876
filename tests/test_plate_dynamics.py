"""The released plate on the beam's integrators: the energy-conserving scheme holds the
total energy over 10 periods of the twisting mode; implicit Euler dissipates it."""

import numpy as np
import pytest

from debspring.card import Card
from debspring.plate import buckle, frequencies, release


@pytest.fixture(scope="module")
def squeezed():
    card = Card.poker()
    # the twisting mode of this mesh (the discrete model's own, 61.5 Hz at 7 x 5 nodes)
    twist = frequencies(card, 7, 5, "free", 1)
    assert twist.labels[0] == "twisting"
    return buckle(card, 7, 5, 0.9), 1.0 / twist.frequencies[0]


def _twist_velocity(eq):
    q = eq.positions
    card = eq.model.card
    v = np.zeros_like(q)
    v[:, 2] = 2.0 * (q[:, 0] - card.length / 2) * (q[:, 1] - card.width / 2) / card.length**2
    return v


@pytest.mark.slow
def test_energy_midpoint_conserves_energy_over_ten_twist_periods(squeezed):
    eq, period = squeezed
    trajectory = release(eq, 10 * period, period / 50, "energy-midpoint",
                         velocities=_twist_velocity(eq))
    e = trajectory.total_energy
    assert trajectory.positions.shape == (501, 35, 3)
    # exact up to the Newton tolerance: measured 1.7e-7 (the bound is 1e-6)
    assert np.abs(e / e[0] - 1.0).max() < 1e-6
    # linear momentum: the discrete gradient's forces sum to zero
    p = np.einsum("n,tna->ta", eq.model.masses, trajectory.velocities)
    assert np.abs(p - p[0]).max() < 1e-9 * np.abs(eq.model.masses).sum()


def test_implicit_euler_dissipates(squeezed):
    eq, period = squeezed
    trajectory = release(eq, 10 * period, period / 10, "implicit-euler")
    e = trajectory.total_energy
    assert np.all(np.diff(e) < 1e-12 * e[0])     # never gains
    assert e[-1] < 1e-6 * e[0]                    # measured 2.3e-8 left at h = T/10
