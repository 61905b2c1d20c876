"""Static equilibria against the closed-form elastica (Timoshenko & Gere 1961, sec. 2.7)
and the large-deflection cantilever (Bisshopp & Drucker 1945)."""

import numpy as np
import pytest

from debspring import Card, buckle, cantilever
from reference_fem.analytic import cantilever_tip, elastica_shape, elastica_solution

CARD = Card.poker()
L = CARD.length


def _errors(n_nodes, end_ratio, measure="angle"):
    eq = buckle(CARD, n_nodes, end_ratio, curvature_measure=measure)
    exact = elastica_solution(end_ratio)
    shape = elastica_shape(CARD, end_ratio, eq.beam.arclength)
    node = np.max(np.linalg.norm(eq.positions - shape, axis=1)) / L
    force = eq.axial_force / exact.axial_force(CARD) - 1.0
    energy = eq.bending_energy / exact.bending_energy(CARD) - 1.0
    return node, force, energy


@pytest.mark.parametrize("end_ratio", [0.9, 0.5])
def test_buckled_card_matches_elastica_at_51_nodes(end_ratio):
    node, force, energy = _errors(51, end_ratio)
    assert node <= 1e-3
    assert abs(force) <= 2e-3
    assert abs(energy) <= 2e-3


def test_buckled_card_bows_toward_positive_y_with_supports_in_place():
    eq = buckle(CARD, 41, 0.8)
    assert np.all(eq.positions[1:-1, 1] > 0)
    assert np.allclose(eq.positions[0], 0.0, atol=1e-15)
    assert np.allclose(eq.positions[-1], (0.8 * L, 0.0), atol=1e-15)
    assert eq.stretching_energy < 1e-4 * eq.bending_energy  # nearly inextensible


@pytest.mark.parametrize("measure", ["angle", "tangent"])
@pytest.mark.parametrize("end_ratio", [0.9, 0.5])
def test_shape_error_falls_as_n_to_the_minus_two(end_ratio, measure):
    nodes = np.array([11, 21, 41, 81, 161])
    errors = np.array([_errors(n, end_ratio, measure)[0] for n in nodes])
    order = -np.polyfit(np.log(nodes - 1), np.log(errors), 1)[0]
    assert order >= 1.8


def test_tangent_curvature_force_error_is_second_order():
    # 2 tan(phi/2) stiffens large bends by (1 + phi^2/3): an O(dl^2) force error with a larger
    # constant than the turning angle, 0.21 % at 51 nodes and chord 0.5 L
    nodes = np.array([21, 41, 81])
    forces = np.array([_errors(n, 0.5, "tangent")[1] for n in nodes])
    order = -np.polyfit(np.log(nodes - 1), np.log(np.abs(forces)), 1)[0]
    assert 1.8 <= order <= 2.2
    assert 1e-3 < forces[1] * (40 / 50) ** 2 < 3e-3


@pytest.mark.parametrize("load", [1.0, 2.0])
def test_cantilever_tip_matches_bisshopp_drucker(load):
    eq = cantilever(CARD, 51, (0.0, -load * CARD.EI / L**2))
    exact = cantilever_tip(load)
    tip = eq.positions[-1]
    # measured 3.3e-5 / 6.2e-5 (deflection) and 8.7e-7 / 4.9e-6 (x) of L at loads 1 / 2:
    # the O(dl^2) error at 51 nodes; limits ~5x the worst
    assert abs(-tip[1] / L - exact.deflection) <= 3e-4
    assert abs(tip[0] / L - exact.x) <= 3e-5


def test_cantilever_reaction_balances_the_load():
    force = np.array([0.05, -0.2])
    eq = cantilever(CARD, 31, force)
    # the clamp pushes back with the opposite of the load
    assert np.allclose(eq.reaction.sum(axis=0), -force, rtol=1e-8, atol=1e-10)
