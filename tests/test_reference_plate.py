"""Kirchhoff plate (reference_fem.plate): Navier, convergence brackets and orders, buckling."""

import math

import numpy as np
import pytest

from debspring.card import Card
from reference_fem import analytic as A
from reference_fem import plate as P
from reference_fem.beam import EigenSolveError
from reference_fem.vtk import save_plate_buckling, save_plate_modes


@pytest.fixture(scope="module")
def card():
    return Card.poker()


def _fitted_order(n_cells, errors):
    """Least-squares slope of log(error) against log(h), h = 1 / n_cells."""
    return np.polyfit(np.log(1.0 / np.asarray(n_cells)), np.log(np.abs(errors)), 1)[0]


def test_simply_supported_matches_navier(card):
    navier = A.plate_navier_frequencies(card, 4)
    modes = P.plate_frequencies(card, 28, "simply-supported", 4)
    assert modes.frequencies == pytest.approx(navier.frequencies, rel=1e-5)
    # (1, 2) has one half-wave along the length, two across: width bending dominates.
    assert navier.orders[2].tolist() == [1, 2] and modes.labels[2] == "bending-width"
    assert navier.orders[3].tolist() == [3, 1] and modes.labels[3] == "bending-length"


@pytest.fixture(scope="module")
def free_card_sequences(card):
    conforming = {n: P.plate_frequencies(card, n, "free", 3).frequencies for n in (4, 8, 16, 32)}
    morley = {n: P.plate_frequencies(card, n, "free", 3, "morley").frequencies
              for n in (16, 32, 64)}
    return conforming, morley


def test_free_card_brackets_and_orders(free_card_sequences):
    conforming, morley = free_card_sequences
    # Converged value: Richardson on the two finest BFS meshes (O(h^4)).
    converged = conforming[32] + (conforming[32] - conforming[16]) / 15.0
    bfs = np.array([conforming[n] for n in (4, 8, 16, 32)])
    mor = np.array([morley[n] for n in (16, 32, 64)])
    assert np.all(np.diff(bfs, axis=0) < 0.0)      # BFS decreases
    assert np.all(np.diff(mor, axis=0) > 0.0)      # Morley increases
    assert np.all(mor[-1] < converged) and np.all(converged < bfs[-1])
    bfs_order = [_fitted_order((4, 8, 16), bfs[:3, k] - converged[k]) for k in range(3)]
    morley_order = [_fitted_order((16, 32, 64), mor[:, k] - converged[k]) for k in range(3)]
    assert all(3.3 < p < 4.5 for p in bfs_order), bfs_order          # measured 3.46-3.82
    assert all(1.8 < p < 2.3 for p in morley_order), morley_order    # measured 1.99-2.01


def test_free_card_mode_labels(card):
    modes = P.plate_frequencies(card, 8, "free", 3)
    assert modes.labels == ("twisting", "bending-length", "bending-width")
    assert modes.curvature_fractions.sum(axis=1) == pytest.approx(1.0)


def test_clamped_free_card_brackets_and_lies_between_beam_models(card):
    bfs = [P.plate_frequencies(card, n, "clamped-free", 3) for n in (8, 16)]
    mor = [P.plate_frequencies(card, n, "clamped-free", 1, "morley").frequencies[0]
           for n in (16, 32)]
    assert bfs[1].frequencies[0] < bfs[0].frequencies[0]
    assert mor[0] < mor[1] < bfs[1].frequencies[0]
    assert bfs[1].labels == ("bending-length", "twisting", "bending-length")
    # The wide cantilever lies between the beam (EI) and cylindrical bending (EI/(1-nu^2)).
    beam = A.beam_frequencies(card, "clamped-free", 1)[0]
    assert beam < mor[1] < bfs[1].frequencies[0] < beam / math.sqrt(1 - card.poisson_ratio**2)


def test_square_cantilever_against_leissa():
    square = Card.poker(width=88.9e-3)
    modes = P.plate_frequencies(square, 16, "clamped-free", 3)
    lam = (2 * math.pi * modes.frequencies * square.length**2
           * math.sqrt(square.density * square.thickness / square.plate_rigidity))
    leissa = np.array([3.492, 8.525, 21.43])  # Leissa 1969 (nu = 0.3), as quoted in DESIGN.md
    # Leissa's Ritz values are upper bounds about 0.6 % above the converged BFS result.
    assert np.all(lam < leissa) and lam == pytest.approx(leissa, rel=0.01)


def test_buckling_free_sides_between_beam_and_cylindrical_bending(card):
    conforming = P.plate_buckling(card, 16, "simply-supported", "free")
    ratio = conforming.load_per_width * card.length**2 / (math.pi**2 * card.plate_rigidity)
    assert 1.0 - card.poisson_ratio**2 < ratio < 1.0
    assert ratio == pytest.approx(0.940, abs=1e-3)       # DESIGN.md sec 3
    assert conforming.load == pytest.approx(conforming.load_per_width * card.width)
    morley = P.plate_buckling_load(card, 32, "simply-supported", "free", "morley")
    assert morley < conforming.load


def test_buckling_simply_supported_matches_bryan(card):
    load = P.plate_buckling(card, 16, "simply-supported", "simply-supported").load_per_width
    k = A.plate_buckling_coefficient(card.length / card.width)
    assert load == pytest.approx(k * math.pi**2 * card.plate_rigidity / card.width**2, rel=1e-4)


def test_buckling_clamped_loaded_edges(card):
    load = P.plate_buckling(card, 16, "clamped", "free").load_per_width
    ratio = load * card.length**2 / (4 * math.pi**2 * card.plate_rigidity)  # vs clamped Euler
    assert 1.0 - card.poisson_ratio**2 < ratio < 1.0


@pytest.mark.parametrize("element, cell_type", [("conforming", 9), ("morley", 5)])
def test_modes_write_vtk(card, tmp_path, element, cell_type):
    pyvista = pytest.importorskip("pyvista")
    modes = P.plate_frequencies(card, 6, "free", 2, element)
    grid = pyvista.read(save_plate_modes(tmp_path / "plate.vtu", modes))
    assert grid.n_points == modes.mesh.p.shape[1] and set(grid.celltypes) == {cell_type}
    assert np.asarray(grid.point_data["mode_2"]) == pytest.approx(modes.shapes[1])
    assert np.asarray(grid.field_data["frequencies"]) == pytest.approx(modes.frequencies)
    labels = [P.MODE_LABELS[i] for i in np.asarray(grid.field_data["label_index"])]
    assert tuple(labels) == modes.labels
    assert grid.bounds[1] == pytest.approx(card.length) and grid.bounds[3] == pytest.approx(
        card.width)
    buckling = P.plate_buckling(card, 6, element=element)
    grid = pyvista.read(save_plate_buckling(tmp_path / "buckling.vtu", buckling))
    assert np.max(np.asarray(grid.point_data["mode"])) == pytest.approx(1.0)
    assert np.asarray(grid.field_data["load"])[0] == pytest.approx(buckling.load)


@pytest.mark.parametrize("call, match", [
    (lambda c: P.plate_frequencies(c, 8, "clamped", 3), r"support.*'free'.*'clamped'"),
    (lambda c: P.plate_frequencies(c, 8, "free", 3, "argyris"), r"element.*'morley'.*'argyris'"),
    (lambda c: P.plate_frequencies(c, 1, "free", 3), r"n_cells.*>= 2.*got 1"),
    (lambda c: P.plate_buckling_load(c, 8, "free", "free"), r"loaded_edges.*'clamped'.*'free'"),
    (lambda c: P.plate_buckling_load(c, 8, "clamped", "clamped"), r"sides.*'free'.*'clamped'"),
    (lambda c: P.plate_frequencies("card", 8, "free", 3), r"card must be a reference_fem.Strip"),
])
def test_bad_input_names_parameter_value_and_allowed(card, call, match):
    with pytest.raises(ValueError, match=match):
        call(card)


def test_too_many_modes_raise(card):
    with pytest.raises(EigenSolveError, match="asked for 200 modes"):
        P.plate_frequencies(card, 2, "free", 200)


def test_pinned_card_lies_between_the_beam_models(card):
    # short edges simply supported, long sides free: the plate's first mode bends along the
    # length at a frequency between the EI beam and the cylindrical-bending D b beam
    modes = P.plate_frequencies(card, 16, "pinned", 2)
    beam_ei = A.beam_frequencies(card, "pinned", 1)[0]
    beam_db = beam_ei / np.sqrt(1.0 - card.poisson_ratio**2)
    assert modes.labels[0] == "bending-length"
    assert beam_ei < modes.frequencies[0] < beam_db
