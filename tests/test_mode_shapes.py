"""Transverse mode shapes of the straight card against the Euler-Bernoulli beam's closed
forms (Blevins 1979, *Formulas for natural frequency and mode shape*, table 8-1)."""

import numpy as np
import pytest

from debspring import Card, mode_shapes
from reference_fem.analytic import beam_eigenvalues

CARD = Card.poker()
L = CARD.length


def exact_shape(support: str, mode: int, x: np.ndarray) -> np.ndarray:
    """Mode ``mode`` (1-based) at distance x (m) from the left end, or from the clamp,
    scaled to unit maximum |displacement| over the span (Blevins 1979, table 8-1, with
    lambda = beta L the root of the characteristic equation)."""
    lam = beam_eigenvalues(support, mode)[-1]
    span = np.linspace(0.0, L, 20001)

    def shape(u):
        z = lam * u / L
        if support == "pinned":
            return np.sin(z)
        if support == "free":
            sigma = (np.cosh(lam) - np.cos(lam)) / (np.sinh(lam) - np.sin(lam))
            return np.cosh(z) + np.cos(z) - sigma * (np.sinh(z) + np.sin(z))
        sigma = (np.sinh(lam) - np.sin(lam)) / (np.cosh(lam) + np.cos(lam))
        return np.cosh(z) - np.cos(z) - sigma * (np.sinh(z) - np.sin(z))

    return shape(x) / np.max(np.abs(shape(span)))


def shape_errors(support: str, n_nodes: int, count: int = 3) -> np.ndarray:
    """Largest node error of each of the lowest ``count`` modes, in units of the mode's
    amplitude: the discrete shape is scaled by least squares onto the closed form (the
    sign and normalisation of an eigenvector are arbitrary)."""
    _, s, shapes = mode_shapes(CARD, n_nodes, support, count)
    # clamped-free: the clamp lies mid-way between the two held nodes (statics.clamped_beam)
    x = s - 0.5 * (s[1] - s[0]) if support == "clamped-free" else s
    errors = []
    for mode, h in enumerate(shapes, start=1):
        phi = exact_shape(support, mode, x)
        scale = (h @ phi) / (h @ h)
        errors.append(np.max(np.abs(scale * h - phi)))
    return np.array(errors)


@pytest.mark.parametrize("support", ["free", "clamped-free"])
def test_mode_shapes_at_51_nodes(support):
    # measured, modes 1-3: free 3.3e-4, 1.6e-3, 3.9e-3; clamped-free 1.8e-4, 1.1e-3,
    # 3.2e-3. The error of a mode grows as (beta_n dl)^2, so the first mode is held to
    # 1e-3 of its amplitude and mode n to 1e-3 (beta_n / beta_1)^2
    lam = beam_eigenvalues(support, 3)
    err = shape_errors(support, 51)
    assert np.all(err <= 1e-3 * (lam / lam[0]) ** 2)
    assert err[0] <= 1e-3


@pytest.mark.parametrize("support", ["free", "clamped-free"])
def test_mode_shape_error_is_second_order(support):
    # fitted orders over 26, 51, 101 nodes: free 2.01, 1.95, 1.93; clamped-free 2.03,
    # 2.04, 2.05
    nodes = np.array([26, 51, 101])
    err = np.array([shape_errors(support, n) for n in nodes])
    for k in range(3):
        order = -np.polyfit(np.log(nodes - 1), np.log(err[:, k]), 1)[0]
        assert 1.8 <= order <= 2.2


@pytest.mark.parametrize("n_nodes", [21, 51, 101])
def test_pinned_mode_shapes_are_sampled_sines(n_nodes):
    # pinned-pinned, the discrete chain's modes are sin(n pi s / L) at the nodes exactly
    # (the eigenvectors of the second-difference operator, whose square the bending
    # stiffness is there), so only the eigensolver's round-off is left: measured
    # 6e-12 at 21 and 51 nodes, 7e-11 at 101 (it grows with the condition number, ~N^4)
    assert np.max(shape_errors("pinned", n_nodes)) <= 5e-10
