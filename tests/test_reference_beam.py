"""Hermite Euler-Bernoulli beam (reference_fem.beam) against closed forms."""

import numpy as np
import pytest

from debspring.card import Card
from reference_fem import analytic as A
from reference_fem import beam as B
from reference_fem.vtk import save_beam_modes


@pytest.fixture(scope="module")
def card():
    return Card.poker()


@pytest.mark.parametrize("support", ["free", "clamped-free", "pinned"])
def test_frequencies_match_closed_forms(card, support):
    exact = A.beam_frequencies(card, support, 3)
    beta_h = A.beam_eigenvalues(support, 3) / 40
    error = B.beam_frequencies(card, 40, support, 3) / exact - 1.0
    # Consistent-mass Hermite cubics: omega_h / omega - 1 = (beta h)^4 / 1440 + O(h^6), from
    # above (Rayleigh-Ritz); the 1e-7 slack covers the eigen-solver's roundoff.
    assert np.all(error > -1e-7)
    assert np.all(error < 1.05 * beta_h**4 / 1440 + 1e-7)
    assert abs(error[0]) < 1e-6
    # 80 elements keep all three within 1e-6.
    assert B.beam_frequencies(card, 80, support, 3) == pytest.approx(exact, rel=1e-6)


def test_free_beam_drops_two_rigid_modes(card):
    modes = B.beam_modes(card, 20, "free", 2)
    assert modes.frequencies[0] == pytest.approx(A.beam_frequencies(card, "free", 1)[0],
                                                 rel=1e-5)
    # Mode 1 is symmetric with two nodes, mode 2 antisymmetric with three.
    assert np.count_nonzero(np.diff(np.sign(modes.shapes[0])) != 0) == 2
    assert np.count_nonzero(np.diff(np.sign(modes.shapes[1])) != 0) == 3
    assert modes.x[0] == 0.0 and modes.x[-1] == pytest.approx(card.length)


@pytest.mark.parametrize("support", ["pinned", "clamped-free"])
def test_buckling_matches_euler(card, support):
    load = B.beam_buckling_load(card, 40, support)
    assert load == pytest.approx(A.euler_buckling_load(card, support), rel=1e-6)


def test_point_load_deflections_are_nodally_exact(card):
    length, ei = card.length, card.EI
    tip = B.beam_point_load_deflection(card, 7, "clamped-free", length, 0.01)
    assert tip.load_point_deflection == pytest.approx(0.01 * length**3 / (3 * ei), rel=1e-10)
    assert tip.rotation[-1] == pytest.approx(0.01 * length**2 / (2 * ei), rel=1e-10)
    a = 0.3 * length  # off the uniform nodes: a node is inserted under the load
    off = B.beam_point_load_deflection(card, 7, "pinned", a, 0.01)
    b = length - a
    assert off.load_point_deflection == pytest.approx(0.01 * a**2 * b**2 / (3 * ei * length),
                                                      rel=1e-10)
    assert off.x.size == 9 and off.deflection[0] == 0.0 and off.deflection[-1] == 0.0


def test_modes_write_vtk(card, tmp_path):
    pyvista = pytest.importorskip("pyvista")
    modes = B.beam_modes(card, 20, "clamped-free", 3)
    grid = pyvista.read(save_beam_modes(tmp_path / "beam.vtu", modes))
    assert grid.n_points == 21
    assert sorted(grid.point_data.keys()) == ["mode_1", "mode_2", "mode_3"]
    assert np.asarray(grid.point_data["mode_2"]) == pytest.approx(modes.shapes[1])
    assert np.asarray(grid.field_data["frequencies"]) == pytest.approx(modes.frequencies)


@pytest.mark.parametrize("call, match", [
    (lambda c: B.beam_frequencies(c, 40, "fixed", 3), r"support.*'free'.*'pinned'.*'fixed'"),
    (lambda c: B.beam_frequencies(c, 1, "free", 3), r"n_elements.*>= 2.*got 1"),
    (lambda c: B.beam_frequencies(c, 10, "free", 0), r"count.*>= 1.*got 0"),
    (lambda c: B.beam_buckling_load(c, 10, "free"), r"support.*'pinned'.*'free'"),
    (lambda c: B.beam_point_load_deflection(c, 10, "pinned", -0.01, 1.0),
     r"position.*\(0, L\].*-0\.01"),
    (lambda c: B.beam_point_load_deflection(c, 10, "free", 0.01, 1.0), r"support.*'free'"),
])
def test_bad_input_names_parameter_value_and_allowed(card, call, match):
    with pytest.raises(ValueError, match=match):
        call(card)


def test_too_many_modes_raise(card):
    with pytest.raises(B.EigenSolveError, match="asked for 30 modes"):
        B.beam_frequencies(card, 4, "free", 30)
    assert issubclass(B.EigenSolveError, RuntimeError)
