"""The poker card's absolute numbers, computed here from its raw dimensions only.

Every other comparison is a ratio in which an error of ``Card.EI``, the linear density or
the plate rigidity would cancel; these pin them (and reference_fem's own, computed in
:class:`reference_fem.Strip` from the same raw numbers) within 1e-6 relative. Raw numbers:
L = 88.9 mm, b = 63.5 mm, h = 0.30 mm, E = 4 GPa, nu = 0.3, rho = 1063 kg/m^3.
"""

from __future__ import annotations

import math

import pytest
import scipy.optimize

from debspring import Card, frequencies
from reference_fem import Strip, analytic

L, B, H, E, NU, RHO = 88.9e-3, 63.5e-3, 0.30e-3, 4.0e9, 0.3, 1063.0
EI = E * B * H**3 / 12.0                       # 5.715e-4 N m^2
MU = RHO * B * H                               # kg/m
# first free-free root of cos x cosh x = 1 (Blevins 1979, table 8-1: 4.73004074)
BETA1 = scipy.optimize.brentq(lambda x: math.cos(x) * math.cosh(x) - 1.0, 4.0, 5.0, xtol=1e-15)
F1 = BETA1**2 / (2.0 * math.pi) * math.sqrt(EI / (MU * L**4))   # Hz
P_EULER = math.pi**2 * EI / L**2               # N, pinned-pinned (Timoshenko & Gere 1961)
REL = 1e-6


def test_the_raw_numbers_themselves():
    # by hand: 4e9 * 0.0635 * 2.7e-11 / 12 = 5.715e-4; the rest to 7 digits
    assert EI == pytest.approx(5.715e-4, rel=1e-12)
    assert BETA1 == pytest.approx(4.730040745, rel=1e-9)
    assert F1 == pytest.approx(75.69032, rel=REL)
    assert P_EULER == pytest.approx(0.7136947, rel=REL)


@pytest.mark.parametrize("card", [Card.poker(), Strip(L, B, H, E, NU, RHO)],
                         ids=["debspring.Card", "reference_fem.Strip"])
def test_stiffness_density_and_rigidity(card):
    assert card.EI == pytest.approx(EI, rel=REL)
    assert card.linear_density == pytest.approx(MU, rel=REL)
    assert card.plate_rigidity == pytest.approx(E * H**3 / (12.0 * (1.0 - NU**2)), rel=REL)


def test_reference_frequency_and_euler_load_in_si():
    card = Card.poker()
    assert analytic.beam_frequencies(card, "free", 1)[0] == pytest.approx(F1, rel=REL)
    assert analytic.euler_buckling_load(card, "pinned") == pytest.approx(P_EULER, rel=REL)


def test_reference_reads_only_the_raw_numbers():
    class Wrong(Card):            # a Card whose derived EI is wrong by 1.5x
        @property
        def EI(self) -> float:
            return 1.5 * super().EI
    wrong = Wrong(L, B, H, E, NU, RHO)
    assert analytic.euler_buckling_load(wrong, "pinned") == pytest.approx(P_EULER, rel=REL)


def test_debspring_first_free_frequency_in_hz():
    # the 201-node chain's O(dl^2) error is ~1e-4 (0.17 % at 51 nodes / 16): the absolute
    # Hz value, not a ratio, within 2e-4 of the closed form from the raw numbers
    assert frequencies(Card.poker(), 201, "free", 1)[0] == pytest.approx(F1, rel=2e-4)
