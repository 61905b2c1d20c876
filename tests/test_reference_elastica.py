"""Nonlinear FEM elastica (reference_fem.elastica) against the elliptic closed form."""

import numpy as np
import pytest

from debspring.card import Card
from reference_fem.elastica import ConvergenceError
from reference_fem import analytic as A
from reference_fem.elastica import elastica
from reference_fem.vtk import save_elastica, save_elastica_shape


@pytest.fixture(scope="module")
def card():
    return Card.poker()


@pytest.mark.parametrize("end_ratio", [0.95, 0.8, 0.6, 0.4, 0.3])
def test_matches_elliptic_solution(card, end_ratio):
    result = elastica(card, end_ratio, 32)
    exact = A.elastica_solution(end_ratio)
    assert result.positions[0] == pytest.approx([0.0, 0.0], abs=1e-15)
    assert result.positions[-1, 0] == pytest.approx(exact.chord(card), rel=1e-5)
    assert abs(result.positions[-1, 1]) < 1e-12 * card.length
    assert result.mid_deflection == pytest.approx(exact.mid_deflection(card), rel=1e-5)
    assert result.positions[16, 1] == pytest.approx(exact.mid_deflection(card), rel=1e-5)
    assert result.axial_force == pytest.approx(exact.axial_force(card), rel=1e-5)
    assert result.bending_energy == pytest.approx(exact.bending_energy(card), rel=1e-5)
    assert result.end_rotation == pytest.approx(exact.end_rotation, rel=1e-5)
    shape = A.elastica_shape(card, end_ratio, result.arclength)
    assert np.max(np.abs(result.positions - shape)) < 1e-5 * card.length
    assert np.all(result.positions[1:-1, 1] > 0.0)


def test_converges_at_fourth_order(card):
    exact = A.elastica_solution(0.5)
    errors = [abs(elastica(card, 0.5, n).axial_force / exact.axial_force(card) - 1)
              for n in (8, 16)]
    assert 14.0 < errors[0] / errors[1] < 18.0      # P2 angles: functionals O(h^4)


def test_odd_mesh_mid_deflection(card):
    result = elastica(card, 0.5, 33)  # s = L/2 falls inside an element
    assert result.mid_deflection == pytest.approx(
        A.elastica_solution(0.5).mid_deflection(card), rel=1e-5)


def test_non_convergence_raises(card):
    with pytest.raises(ConvergenceError, match="did not converge|stalled"):
        elastica(card, 0.5, 16, max_iterations=1)
    assert issubclass(ConvergenceError, RuntimeError)


def test_writes_vtk(card, tmp_path):
    pyvista = pytest.importorskip("pyvista")
    result = elastica(card, 0.6, 16)
    grid = pyvista.read(save_elastica(tmp_path / "elastica.vtu", result))
    assert np.asarray(grid.points)[:, :2] == pytest.approx(result.positions)
    assert np.asarray(grid.point_data["angle"]) == pytest.approx(result.angle)
    assert np.asarray(grid.field_data["axial_force"])[0] == pytest.approx(result.axial_force)
    grid = pyvista.read(save_elastica_shape(tmp_path / "closed_form.vtu", card, 0.6, 51))
    assert grid.n_points == 51 and "arclength" in grid.point_data


@pytest.mark.parametrize("kwargs, match", [
    (dict(end_ratio=1.0), r"end_ratio.*\(0, 1\).*1\.0"),
    (dict(end_ratio=0.0), r"end_ratio.*\(0, 1\).*0\.0"),
    (dict(end_ratio=1.5), r"end_ratio.*\(0, 1\).*1\.5"),
    (dict(end_ratio=0.5, n_elements=1), r"n_elements.*>= 2.*got 1"),
    (dict(end_ratio=0.5, max_iterations=0), r"max_iterations.*>= 1.*got 0"),
])
def test_bad_input_names_parameter_value_and_allowed(card, kwargs, match):
    with pytest.raises(ValueError, match=match):
        elastica(card, **kwargs)
