"""Plate buckling against reference_fem's Kirchhoff plate, and the large-deflection
squeeze at nu = 0 against the closed-form elastica."""

import numpy as np
import pytest

from debspring.card import Card
from debspring.plate import buckle, buckling_load
from reference_fem import analytic as A
from reference_fem import plate as P


def test_linear_buckling_matches_reference():
    card = Card.poker()
    reference = P.plate_buckling_load(card, 16)          # 0.9403 pi^2 D b / L^2
    assert reference / (np.pi**2 * card.plate_rigidity * card.width / card.length**2) \
        == pytest.approx(0.940, abs=1e-3)
    load = buckling_load(card, 21, 15)
    assert load / reference - 1.0 == pytest.approx(0.0, abs=5e-3)   # issue: 1 %; measured -0.085 %
    assert abs(buckling_load(card, 41, 29) / reference - 1.0) < 1e-3  # measured -0.019 %


def test_squeeze_at_zero_poisson_is_the_elastica():
    """With nu = 0 the plate strip bends cylindrically (D b = EI): the pinned-pinned
    elastica of Timoshenko & Gere (1961, 2.7) is its closed form."""
    card = Card.poker(poisson_ratio=0.0)
    exact = A.elastica_solution(0.5)
    eq = buckle(card, 81, 5, 0.5)
    assert abs(eq.mid_deflection - exact.mid_deflection(card)) < 1e-4 * card.length  # 1e-5 L
    assert eq.axial_force / exact.axial_force(card) - 1.0 == pytest.approx(0.0, abs=3e-3)
    # measured +0.084 % (61 nodes: +0.15 %, 41: +0.34 %: second order in dx)
    assert eq.bending_energy / exact.bending_energy(card) - 1.0 == pytest.approx(0.0, abs=2e-3)
    assert eq.stretching_energy < 1e-5 * eq.bending_energy
    # the pinned edges hold the chord
    x = eq.positions[:, 0]
    assert x.max() - x.min() == pytest.approx(0.5 * card.length, rel=1e-12)


def test_squeezed_poker_card_curls_across_the_width():
    card = Card.poker()
    eq = buckle(card, 21, 15, 0.8)
    assert eq.positions.shape == (21 * 15, 3)
    # between the EI beam's elastica load and the D b strip's (anticlastic curl held in part)
    beam = A.elastica_solution(0.8).axial_force(card)
    assert beam < eq.axial_force < beam / (1.0 - card.poisson_ratio**2)


def test_end_ratio_out_of_range_is_refused():
    with pytest.raises(ValueError, match="end_ratio"):
        buckle(Card.poker(), 5, 5, 1.2)
