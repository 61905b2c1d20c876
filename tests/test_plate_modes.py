"""Plate frequencies and mode labels against the scikit-fem Kirchhoff plate
(reference_fem.plate, BFS) and Navier's closed form."""

import time

import numpy as np
import pytest

from debspring.card import Card
from debspring.plate import frequencies
from reference_fem import analytic as A
from reference_fem import plate as P


@pytest.fixture(scope="module")
def card():
    return Card.poker()


@pytest.fixture(scope="module")
def free_reference(card):
    # BFS at 16 cells is converged to ~1e-6 in these modes (0.7 s at 32 cells agrees)
    return P.plate_frequencies(card, 16, "free", 6)


def test_free_card_six_modes_within_one_percent(card, free_reference):
    start = time.perf_counter()
    modes = frequencies(card, 41, 29, "free", 6)
    elapsed = time.perf_counter() - start
    errors = modes.frequencies / free_reference.frequencies - 1.0
    assert np.all(np.abs(errors) < 1e-2), errors          # measured -0.15 % ... -0.52 %
    assert np.all(errors < 0.0)                           # Morley-like: from below
    assert modes.labels == free_reference.labels          # twisting, bending-length, ...
    assert modes.labels[0] == "twisting"
    assert modes.frequencies[0] == pytest.approx(66.6, rel=3e-3)   # 66.52 Hz measured
    assert elapsed < 2.0                                  # the budget; ~0.1 s here


def test_free_card_converges_at_second_order(card, free_reference):
    meshes = ((11, 8), (21, 15), (41, 29))
    errors = np.array([frequencies(card, nx, ny, "free", 6).frequencies
                       / free_reference.frequencies - 1.0 for nx, ny in meshes])
    h = 1.0 / np.array([nx - 1 for nx, _ in meshes])
    orders = [np.polyfit(np.log(h), np.log(np.abs(errors[:, k])), 1)[0] for k in range(6)]
    assert all(1.8 < p < 2.3 for p in orders), orders    # measured 1.93-2.03


def test_simply_supported_matches_navier(card):
    navier = A.plate_navier_frequencies(card, 4)
    modes = frequencies(card, 61, 43, "simply-supported", 4)
    errors = modes.frequencies / navier.frequencies - 1.0
    assert np.all(np.abs(errors) < 5e-3), errors         # measured -0.07 % ... -0.25 %
    assert modes.labels[2:] == ("bending-width", "bending-length")   # (1, 2) and (3, 1)


def test_clamped_free_matches_reference(card):
    reference = P.plate_frequencies(card, 16, "clamped-free", 3)
    modes = frequencies(card, 41, 29, "clamped-free", 3)
    errors = modes.frequencies / reference.frequencies - 1.0
    assert np.all(np.abs(errors) < 1e-2), errors         # measured -0.08 % ... -0.27 %
    assert modes.labels == reference.labels


def test_pinned_matches_reference(card):
    """Short edges simply supported, sides free (the pinned beam's plate counterpart)."""
    modes = frequencies(card, 41, 29, "pinned", 2)
    reference = P.plate_frequencies(card, 16, "pinned", 2)
    assert modes.labels[0] == reference.labels[0] == "bending-length"
    assert modes.frequencies == pytest.approx(reference.frequencies, rel=2e-3)  # 0.04, 0.13 %


@pytest.mark.parametrize("kwargs, name", [
    (dict(nx=2, ny=5), "nx"), (dict(nx=5, ny=1), "ny"), (dict(nx=5.5, ny=5), "nx")])
def test_small_mesh_is_refused(card, kwargs, name):
    with pytest.raises(ValueError, match=rf"{name} must be an integer >= 3"):
        frequencies(card, support="free", count=2, **kwargs)


def test_unknown_support_is_refused(card):
    with pytest.raises(ValueError, match=r"support must be one of .*'simply-supported'.*got 'glued'"):
        frequencies(card, 5, 5, "glued", 2)
