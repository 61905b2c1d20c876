"""Closed forms of reference_fem.analytic against published numbers and their own calculus."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from debspring.card import Card
from reference_fem import analytic as A


@pytest.fixture(scope="module")
def card():
    return Card.poker()


@pytest.mark.parametrize("alpha, deflection", [(1.0, 0.3017), (2.0, 0.4935)])
def test_cantilever_matches_bisshopp_drucker(alpha, deflection):
    tip = A.cantilever_tip(alpha)
    assert round(tip.deflection, 4) == deflection
    # The tip moves inward by an inextensible amount: x^2 + y^2 < 1.
    assert tip.x**2 + tip.deflection**2 < 1.0


def test_cantilever_small_load_is_linear():
    tip = A.cantilever_tip(1e-4)  # F L^3 / (3 EI) in units of L
    assert tip.deflection == pytest.approx(1e-4 / 3.0, rel=1e-6)


@pytest.mark.parametrize("support, tabulated", [
    ("free", [4.73004, 7.85320, 10.99561]),          # DESIGN.md sec 4, Blevins table 8-1
    ("clamped-free", [1.87510, 4.69409, 7.85476]),
    ("pinned", [math.pi, 2 * math.pi, 3 * math.pi]),
])
def test_beam_eigenvalues_match_tables(support, tabulated):
    assert A.beam_eigenvalues(support, 3) == pytest.approx(tabulated, abs=6e-6)


@pytest.mark.parametrize("support, sign", [("free", 1.0), ("clamped-free", -1.0)])
def test_beam_eigenvalues_any_count_solve_characteristic_equation(support, sign):
    roots = A.beam_eigenvalues(support, 25)
    assert np.all(np.diff(roots) > 2.8)
    assert np.cos(roots) - sign / np.cosh(roots) == pytest.approx(0.0, abs=1e-12)
    offset = 0.5 if support == "free" else -0.5  # asymptotes (n +/- 1/2) pi
    assert roots[-1] == pytest.approx((25 + offset) * math.pi, rel=1e-12)


def test_beam_frequency_of_poker_card(card):
    assert A.beam_frequencies(card, "free", 1)[0] == pytest.approx(76.0, rel=0.01)
    assert A.euler_buckling_load(card, "pinned") == pytest.approx(0.71, rel=0.01)
    assert A.euler_buckling_load(card, "clamped-free") == pytest.approx(
        A.euler_buckling_load(card, "pinned") / 4.0)


@pytest.mark.parametrize("end_ratio", [0.95, 0.8, 0.6, 0.4, 0.3])
def test_elastica_shape_is_consistent(card, end_ratio):
    solution = A.elastica_solution(end_ratio)
    assert solution.chord_ratio == pytest.approx(end_ratio, abs=1e-13)
    length = card.length
    s = np.linspace(0.0, length, 2001)
    xy = A.elastica_shape(card, end_ratio, s)
    assert xy[0] == pytest.approx([0.0, 0.0], abs=1e-15)
    assert xy[-1] == pytest.approx([end_ratio * length, 0.0], abs=1e-15)
    assert xy[1000, 1] == pytest.approx(solution.mid_deflection(card), rel=1e-13)
    assert np.all(xy[1:-1, 1] > 0.0)
    # Unit speed (inextensible): |d xy / ds| = 1, by central differences.
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(s)
    assert speed == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("end_ratio", [0.9, 0.6, 0.3])
def test_elastica_energy_derivative_is_the_load(card, end_ratio):
    # Virtual work: dU/dd = -P (the end load does the work that stores the energy).
    step = 1e-5
    energy = [A.elastica_solution(end_ratio + sign * step).bending_energy(card)
              for sign in (-1.0, 1.0)]
    load = -(energy[1] - energy[0]) / (2.0 * step * card.length)
    assert load == pytest.approx(A.elastica_solution(end_ratio).axial_force(card), rel=1e-7)


def test_elastica_small_bow_is_euler_load():
    solution = A.elastica_solution(1.0 - 1e-6)
    assert solution.load_ratio == pytest.approx(1.0, abs=1e-5)
    assert solution.end_rotation == pytest.approx(2.0 * math.sqrt(1e-6), rel=1e-5)


def test_elastica_reproduces_paper_shape():
    # DESIGN.md sec 3: end-to-end 123.73 mm on a 146.05 mm rod gives 34.57 mm.
    solution = A.elastica_solution(123.73 / 146.05)
    assert solution.mid_deflection_ratio * 146.05 == pytest.approx(34.57, abs=0.005)


def test_incomplete_ellipe_at_scipy_bad_point():
    phi, m = 2.153967131882394, 0.04968352528756078
    exact = quad(lambda t: math.sqrt(1.0 - m * math.sin(t) ** 2), 0.0, phi, epsabs=1e-15)[0]
    assert A.incomplete_ellipe(phi, m) == pytest.approx(exact, abs=1e-14)
    phis = np.linspace(-7.0, 7.0, 29)
    exact = [quad(lambda t: math.sqrt(1.0 - 0.7 * math.sin(t) ** 2), 0.0, p,
                  epsabs=1e-14, limit=200)[0] for p in phis]
    assert A.incomplete_ellipe(phis, 0.7) == pytest.approx(exact, abs=1e-12)


def test_navier_frequencies_sorted_with_orders(card):
    navier = A.plate_navier_frequencies(card, 6)
    assert np.all(np.diff(navier.frequencies) > 0.0)
    assert navier.orders[0].tolist() == [1, 1]
    m, n = navier.orders.T
    rate = math.pi * (m**2 / card.length**2 + n**2 / card.width**2) / 2.0
    expected = rate * math.sqrt(card.plate_rigidity / (card.density * card.thickness))
    assert navier.frequencies == pytest.approx(expected, rel=1e-14)


def test_plate_buckling_coefficient():
    assert A.plate_buckling_coefficient(1.0) == pytest.approx(4.0)
    assert A.plate_buckling_coefficient(1.4) == pytest.approx((1 / 1.4 + 1.4) ** 2)
    assert A.plate_buckling_coefficient(math.sqrt(2.0)) == pytest.approx(4.5)   # m = 1, 2 tie
    assert A.plate_buckling_coefficient(2.5) == pytest.approx((3 / 2.5 + 2.5 / 3) ** 2)  # m = 3
    assert A.plate_buckling_coefficient(1.4, 2) == pytest.approx((2 / 1.4 + 0.7) ** 2)


@pytest.mark.parametrize("call, match", [
    (lambda: A.elastica_solution(1.0), r"end_ratio.*\(0, 1\).*1\.0"),
    (lambda: A.elastica_solution(0.0), r"end_ratio.*\(0, 1\).*0\.0"),
    (lambda: A.elastica_shape(0.1, -0.2, [0.0]), r"end_ratio.*-0\.2"),
    (lambda: A.elastica_shape(0.1, 0.5, [0.2]), r"s must lie in \[0, L\]"),
    (lambda: A.beam_eigenvalues("fixed", 3), r"support.*'free'.*'fixed'"),
    (lambda: A.beam_eigenvalues("free", 0), r"count.*>= 1.*0"),
    (lambda: A.cantilever_tip(-1.0), r"load_parameter.*positive.*-1\.0"),
    (lambda: A.euler_buckling_load(Card.poker(), "free"), r"support.*'pinned'.*'free'"),
    (lambda: A.plate_buckling_coefficient(1.0, 0), r"m must be an integer >= 1, got 0"),
])
def test_bad_input_names_parameter_value_and_allowed(call, match):
    with pytest.raises(ValueError, match=match):
        call()
