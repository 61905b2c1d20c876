"""Plate energies: gradients and Hessians against central differences, the discrete
gradient's exactness, rigid-motion invariance, and the bending patch test (the exact
Kirchhoff energy of a constant-curvature deflection)."""

import numpy as np
import pytest

from debspring.card import Card
from debspring.plate import hinge
from debspring.plate.model import PlateModel


def _deformed(model, seed=0):
    """A large-rotation state: the card rolled into a quarter turn and twisted, with
    small random strains, then turned rigidly."""
    rng = np.random.default_rng(seed)
    q0 = model.flat()
    x, y = q0[:, 0] - model.card.length / 2, q0[:, 1] - model.card.width / 2
    radius = model.card.length / (np.pi / 2)
    phi = x / radius
    twist = 3.0 * y * x / model.card.length
    q = np.column_stack([radius * np.sin(phi), y * np.cos(twist), radius * (1 - np.cos(phi))
                         + y * np.sin(twist)])
    q += 1e-4 * model.card.length * rng.standard_normal(q.shape)
    a = 0.7
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return q @ rot.T


@pytest.fixture(scope="module")
def model():
    return PlateModel(Card.poker(), 5, 4)


def _fd_gradient(f, q, h):
    g = np.zeros(q.size)
    for k in range(q.size):
        d = np.zeros(q.size)
        d[k] = h
        g[k] = (f((q.ravel() + d).reshape(q.shape)) - f((q.ravel() - d).reshape(q.shape))) / (2 * h)
    return g


def _fd_jacobian(f, q, h):
    """Columns d f / d q_k of a vector function by central differences."""
    cols = []
    for k in range(q.size):
        d = np.zeros(q.size)
        d[k] = h
        cols.append((f((q.ravel() + d).reshape(q.shape)) - f((q.ravel() - d).reshape(q.shape)))
                    / (2 * h))
    return np.column_stack(cols)


def test_hinge_derivatives_match_central_differences():
    rng = np.random.default_rng(1)
    x = np.array([[0, 0, 0], [1, 0, 0], [0.3, 1, 0.1], [0.6, -1, 0.4]], float) \
        + 0.1 * rng.standard_normal((4, 4, 3))
    theta, grad, hess = hinge.hessian(x)
    h = 1e-6
    for k in range(12):
        d = np.zeros(12)
        d[k] = h
        d = d.reshape(4, 3)
        fd = (hinge.angles(x + d) - hinge.angles(x - d)) / (2 * h)
        assert grad.reshape(-1, 12)[:, k] == pytest.approx(fd, abs=1e-8)
        fd2 = (hinge.gradient(x + d)[1] - hinge.gradient(x - d)[1]).reshape(-1, 12) / (2 * h)
        assert hess[:, :, k] == pytest.approx(fd2, abs=1e-7)   # measured 3e-10
    assert np.abs(hess - hess.transpose(0, 2, 1)).max() < 1e-12


def test_gradient_and_hessian_match_central_differences(model):
    q = _deformed(model)
    state = model.evaluate(q, True)
    h = 1e-7 * model.card.length
    fd = _fd_gradient(model.energy, q, h)
    scale = np.abs(state.gradient).max()
    assert np.abs(state.gradient - fd).max() < 1e-9 * scale          # measured 1.3e-10
    hess = state.hessian.toarray()
    fd_h = _fd_jacobian(lambda p: model.evaluate(p, False).gradient, q, h)
    assert np.abs(hess - fd_h).max() < 1e-9 * np.abs(hess).max()     # measured 8e-11
    assert np.abs(hess - hess.T).max() < 1e-14 * np.abs(hess).max()  # measured 1.3e-16


def test_bending_parts_match_central_differences(model):
    """The bending energy alone is 1e-8 of the membrane's: checked on its own."""
    q = _deformed(model, 2)
    eb, gb, hb = model.bending.evaluate(q, True)
    h = 1e-7 * model.card.length
    fd = _fd_gradient(model.bending.energy, q, h)
    assert np.abs(gb - fd).max() < 1e-8 * np.abs(gb).max()             # measured 9e-10
    fd_h = _fd_jacobian(lambda p: model.bending.evaluate(p, False)[1], q, h)
    assert np.abs(hb.toarray() - fd_h).max() < 1e-9 * np.abs(fd_h).max()  # measured 5e-11


def test_rigid_motion_costs_nothing(model):
    q = model.flat()
    a = 1.1
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rot = rot @ np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    state = model.evaluate(q @ rot.T + [0.1, -0.2, 0.3], False)
    # round-off: energy ~1e-27 J, forces ~5e-11 N (E h L eps ~ 2e-11 N)
    assert abs(state.energy) < 1e-24
    assert np.abs(state.gradient).max() < 5e-10


def test_discrete_gradient_is_exact(model):
    q0 = _deformed(model, 3)
    q1 = _deformed(model, 4) + 0.01 * model.card.length
    g = model.discrete_gradient(q0)(q1, False).gradient
    du = model.energy(q1) - model.energy(q0)
    assert g @ (q1 - q0).ravel() == pytest.approx(du, rel=1e-10, abs=1e-18)


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_constant_curvature_patch(nu):
    """w = (a x^2 + 2 b x y + c y^2) / 2 on the interior: the discrete bending energy of
    every triangle with no boundary edge equals D/2 [(1-nu) |H|^2 + nu tr(H)^2] A."""
    card = Card.poker(poisson_ratio=nu)
    model = PlateModel(card, 7, 6)
    a, b, c = 1.0, 0.7, -0.4      # 1/m, small enough for the linear limit
    q = model.flat()
    x, y = q[:, 0], q[:, 1]
    eps = 1e-4
    q[:, 2] = eps * 0.5 * (a * x**2 + 2 * b * x * y + c * y**2)
    mesh = model.mesh
    m = model.bending.measures(q)
    interior = (mesh.edge_hinge[mesh.triangle_edges] >= 0).all(axis=1)
    g = mesh.gradients
    w = np.stack([g[..., 0] ** 2, g[..., 1] ** 2, np.sqrt(2) * g[..., 0] * g[..., 1]], -1)
    w /= np.linalg.norm(g, axis=2)[..., None]
    ii = -np.einsum("ti,tia->ta", m[mesh.edge_hinge[mesh.triangle_edges]], w)[interior]
    expected = eps * np.array([a, c, np.sqrt(2) * b])
    assert ii == pytest.approx(np.broadcast_to(expected, ii.shape), rel=1e-6)  # O(eps^2)
