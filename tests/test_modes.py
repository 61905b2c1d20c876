"""In-plane bending frequencies against the closed forms (Blevins 1979, table 8-1)."""

import numpy as np
import pytest

from debspring import SUPPORTS, Card, frequencies, mode_shapes
from reference_fem.analytic import beam_frequencies

CARD = Card.poker()


@pytest.mark.parametrize("support", SUPPORTS)
def test_frequencies_at_51_nodes(support):
    f = frequencies(CARD, 51, support, 3)
    exact = beam_frequencies(CARD, support, 3)
    err = np.abs(f / exact - 1.0)
    assert err[0] <= 3e-3
    assert np.all(err[1:] <= 1e-2)


@pytest.mark.parametrize("support", SUPPORTS)
def test_frequency_error_is_second_order(support):
    nodes = np.array([21, 41, 81])
    err = [abs(frequencies(CARD, n, support, 1)[0] / beam_frequencies(CARD, support, 1)[0] - 1)
           for n in nodes]
    order = -np.polyfit(np.log(nodes), np.log(err), 1)[0]
    assert 1.8 <= order <= 2.3


def test_free_card_first_frequency_is_about_76_hz():
    # DESIGN.md section 3: free-free first bending frequency ~ 76 Hz for the poker card
    assert frequencies(CARD, 101, "free", 1)[0] == pytest.approx(75.7, abs=0.5)


def test_mode_shapes_have_the_expected_nodal_points():
    _, s, shapes = mode_shapes(CARD, 81, "pinned", 3)
    for n, shape in enumerate(shapes, start=1):
        sign_changes = np.count_nonzero(np.diff(np.sign(shape[1:-1])) != 0)
        assert sign_changes == n - 1
        assert np.max(np.abs(shape)) == pytest.approx(1.0)
