"""The released plate on the beam's integrators: the energy-conserving scheme holds the
total energy over 10 periods of the twisting mode; implicit Euler dissipates it.

The card is the coarsest mesh that has a twisting mode, 5 x 3 nodes (two cells across the
width; at 3 x 3 the lowest free mode is the length bending): the schemes and the plate's
discrete gradient are the same at any mesh, and the 5 x 3 card's steps take fewer and
cheaper Newton iterations than the 7 x 5 card's (8 a step against 12, 2.7 ms against
4.5 ms: 9 s against 22 s for the 500 steps on one core)."""

import numpy as np
import pytest

from debspring.card import Card
from debspring.plate import buckle, frequencies, release


@pytest.fixture(scope="module")
def squeezed():
    card = Card.poker()
    # the twisting mode of this mesh (the discrete model's own, 51.9 Hz at 5 x 3 nodes)
    twist = frequencies(card, 5, 3, "free", 1)
    assert twist.labels[0] == "twisting"
    return buckle(card, 5, 3, 0.9), 1.0 / twist.frequencies[0]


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
    assert trajectory.positions.shape == (501, 15, 3)
    # exact up to the Newton tolerance: measured 6.6e-8 (1.7e-7 at 7 x 5; the issue's
    # bound is 1e-6), held at 5e-7
    assert np.abs(e / e[0] - 1.0).max() < 5e-7
    # linear momentum: the discrete gradient's forces sum to zero; measured 1.4e-14 m/s
    # (momentum over mass, round-off against twist velocities up to 0.4 m/s), held at 2e-13
    p = np.einsum("n,tna->ta", eq.model.masses, trajectory.velocities)
    assert np.abs(p - p[0]).max() < 2e-13 * np.abs(eq.model.masses).sum()


def test_implicit_euler_dissipates(squeezed):
    eq, period = squeezed
    trajectory = release(eq, 10 * period, period / 10, "implicit-euler")
    e = trajectory.total_energy
    assert np.all(np.diff(e) < 1e-12 * e[0])     # never gains
    assert e[-1] < 1e-6 * e[0]                    # measured 1.3e-7 left at h = T/10
