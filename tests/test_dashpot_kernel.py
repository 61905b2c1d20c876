"""The compiled edge dashpots reproduce the NumPy reference, and their Jacobians are the
derivatives of the force."""

import numpy as np
import pytest

from debspring import Card, DiscreteBeam, damping, kernels

BETA = 2e-5   # s, of the order of the card spring scene's axial damping


def _configurations(n):
    """(name, beam, positions m, velocities m/s): random, bent into an arch, rolled into
    most of a circle (edges in every direction)."""
    beam = DiscreteBeam.uniform(Card.poker(), n)
    rng = np.random.default_rng(n)
    straight = beam.straight()
    s = beam.arclength
    L = beam.length
    arch = np.stack([s, 0.02 * np.sin(np.pi * s / L)], axis=1)
    theta = 1.8 * np.pi * s / L
    radius = L / (1.8 * np.pi)
    roll = radius * np.stack([np.sin(theta), 1.0 - np.cos(theta)], axis=1)
    out = []
    for name, q in [("random", straight + rng.normal(scale=1e-3, size=(n, 2))),
                    ("arch", arch), ("roll", roll)]:
        v = rng.normal(scale=0.5, size=(n, 2))
        out.append((name, beam, q, v))
    return out


CASES = [c for n in (5, 25, 51) for c in _configurations(n)]
IDS = [f"{c[0]}-{len(c[2])}" for c in CASES]


def _compiled(beam, q, v, jacobians=True):
    pytest.importorskip("numba")
    if not kernels.COMPILED:
        pytest.skip("compiled kernels disabled (DEBSPRING_KERNELS=numpy)")
    return kernels.axial_dashpots(q, v, beam.rest_lengths, BETA * beam.card.EA, jacobians)


def _numpy(beam, q, v, jacobians=True):
    return damping._axial_dashpots_numpy(beam, q, v, BETA, jacobians)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_compiled_dashpots_match_numpy_reference(case):
    _, beam, q, v = case
    got = _compiled(beam, q, v)
    ref = _numpy(beam, q, v)
    for a, b in zip(got, ref):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))
    # the public function dispatches to the compiled loop
    for a, b in zip(damping.axial_dashpots(beam, q, v, BETA), got):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("case", CASES[:3], ids=IDS[:3])
def test_compiled_dashpots_without_jacobians(case):
    _, beam, q, v = case
    grad, damp, stiff = _compiled(beam, q, v, jacobians=False)
    assert damp is None and stiff is None
    np.testing.assert_allclose(grad, _numpy(beam, q, v, False)[0], rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(grad)))


def test_numpy_path_when_kernels_disabled(monkeypatch):
    _, beam, q, v = CASES[4]
    monkeypatch.setattr(kernels, "COMPILED", False)
    assert kernels.axial_dashpots(q, v, beam.rest_lengths, 1.0) is None
    for a, b in zip(damping.axial_dashpots(beam, q, v, BETA), _numpy(beam, q, v)):
        np.testing.assert_array_equal(a, b)


def _element_jacobian_fd(fun, x, step, k=2):
    """Central differences d grad[e] / d (element dofs of e) (E, 2k, 2k) of fun(x) (E, 2k),
    x (N, 2); element e's dofs are nodes e ... e + k - 1."""
    ne = len(x) - k + 1
    jac = np.zeros((ne, 2 * k, 2 * k))
    for node in range(len(x)):
        for a in range(2):
            xp, xm = x.copy(), x.copy()
            xp[node, a] += step
            xm[node, a] -= step
            d = (fun(xp) - fun(xm)) / (2.0 * step)
            # the node is dof (2 slot + a) of element node - slot
            for slot in range(k):
                e = node - slot
                if 0 <= e < ne:
                    jac[e, :, 2 * slot + a] = d[e]
    return jac


@pytest.mark.parametrize("impl", ["compiled", "numpy"])
@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_dashpot_jacobians_match_finite_differences(case, impl):
    _, beam, q, v = case
    fn = _compiled if impl == "compiled" else _numpy
    _, damp, stiff = fn(beam, q, v)
    # steps ~1e-5 of an edge: truncation (step / l)^2 and round-off eps l / step both far
    # below the 1e-6 asked
    l0 = float(beam.rest_lengths.min())
    fd_v = _element_jacobian_fd(lambda x: fn(beam, q, x, False)[0], v, 1e-3)
    fd_q = _element_jacobian_fd(lambda x: fn(beam, x, v, False)[0], q, 1e-5 * l0)
    np.testing.assert_allclose(damp, fd_v, rtol=1e-6, atol=1e-6 * np.max(np.abs(damp)))
    np.testing.assert_allclose(stiff, fd_q, rtol=1e-6, atol=1e-6 * np.max(np.abs(stiff)))


# -- bending dashpots ---------------------------------------------------------------------

BEND_CASES = [(name, DiscreteBeam.uniform(Card.poker(), len(q), curvature_measure=m), q, v)
              for m in ("tangent", "angle", "sine") for name, _, q, v in _configurations(25)]
BEND_IDS = [f"{c[1].curvature_measure}-{c[0]}" for c in BEND_CASES]


def _bend_compiled(beam, q, v, jacobians=True):
    pytest.importorskip("numba")
    if not kernels.COMPILED:
        pytest.skip("compiled kernels disabled (DEBSPRING_KERNELS=numpy)")
    return kernels.bending_dashpots(q, v, beam._voronoi_interior, BETA * beam.card.EI,
                                    beam.curvature_measure, jacobians)


def _bend_numpy(beam, q, v, jacobians=True):
    return damping._bending_dashpots_numpy(beam, q, v, BETA, jacobians)


@pytest.mark.parametrize("case", BEND_CASES, ids=BEND_IDS)
def test_bending_dashpots_force_is_the_curvature_rate_times_its_gradient(case):
    # independent of both implementations: kappa_dot and grad(kappa) by central
    # differences of energies.curvature
    from debspring.energies import curvature
    _, beam, q, v = case
    grad, _, _ = _bend_numpy(beam, q, v, False)

    def kappa(x):
        e = x[1:] - x[:-1]
        return curvature(e[:-1], e[1:], beam.curvature_measure)

    h = 1e-7
    rate = (kappa(q + h * v) - kappa(q - h * v)) / (2 * h)
    c = BETA * beam.card.EI / beam._voronoi_interior
    # grad(kappa) for every element at once: perturb all nodes' a-coordinate of slot s
    for slot in range(3):
        for a in range(2):
            fd = np.empty(len(rate))
            for e in range(len(rate)):
                xp, xm = q.copy(), q.copy()
                xp[e + slot, a] += 1e-9
                xm[e + slot, a] -= 1e-9
                fd[e] = (kappa(xp)[e] - kappa(xm)[e]) / 2e-9
            np.testing.assert_allclose(grad[:, 2 * slot + a], c * rate * fd, rtol=1e-5,
                                       atol=1e-6 * np.abs(grad).max())


@pytest.mark.parametrize("case", BEND_CASES, ids=BEND_IDS)
def test_compiled_bending_dashpots_match_numpy_reference(case):
    _, beam, q, v = case
    got, ref = _bend_compiled(beam, q, v), _bend_numpy(beam, q, v)
    for a, b in zip(got, ref):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-12 * np.max(np.abs(b)))
    for a, b in zip(damping.bending_dashpots(beam, q, v, BETA), got):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("impl", ["compiled", "numpy"])
@pytest.mark.parametrize("case", BEND_CASES, ids=BEND_IDS)
def test_bending_dashpot_jacobians_match_finite_differences(case, impl):
    _, beam, q, v = case
    fn = _bend_compiled if impl == "compiled" else _bend_numpy
    _, damp, stiff = fn(beam, q, v)
    l0 = float(beam.rest_lengths.min())
    fd_v = _element_jacobian_fd(lambda x: fn(beam, q, x, False)[0], v, 1e-3, k=3)
    fd_q = _element_jacobian_fd(lambda x: fn(beam, x, v, False)[0], q, 1e-5 * l0, k=3)
    np.testing.assert_allclose(damp, fd_v, rtol=1e-6, atol=1e-6 * np.max(np.abs(damp)))
    np.testing.assert_allclose(stiff, fd_q, rtol=1e-6, atol=1e-6 * np.max(np.abs(stiff)))


def test_bending_dashpots_dissipate_and_leave_rigid_motion_alone():
    _, beam, q, v = BEND_CASES[5]
    f = damping.dashpot_force(beam, q, v, 0.0, BETA)
    assert float(np.sum(f * v)) < 0.0
    # a rigid rotation about a point plus a translation: no curvature rate, no force
    omega, centre = 37.0, q.mean(axis=0)
    rigid = np.array([0.3, -1.2]) + omega * np.stack([-(q[:, 1] - centre[1]), q[:, 0] - centre[0]], axis=1)
    scale = np.abs(damping.dashpot_force(beam, q, v, 0.0, BETA)).max()
    assert np.abs(damping.dashpot_force(beam, q, rigid, 0.0, BETA)).max() < 1e-10 * scale
