"""The compiled element kernels reproduce the NumPy reference energies to round-off."""

import numpy as np
import pytest

from debspring import Card, DiscreteBeam, kernels
from debspring.energies import CURVATURE_MEASURES, bend, stretch

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba not installed")


@pytest.mark.parametrize("measure", CURVATURE_MEASURES)
@pytest.mark.parametrize("scale", [1e-6, 1e-4, 3e-3])
def test_kernels_match_numpy_reference(measure, scale):
    beam = DiscreteBeam.uniform(Card.poker(), 23, natural_curvature=4.0, curvature_measure=measure)
    q = beam.straight() + np.random.default_rng(7).normal(scale=scale, size=(23, 2))
    edges = q[1:] - q[:-1]
    lv = 0.5 * (beam.rest_lengths[:-1] + beam.rest_lengths[1:])
    for got, ref in [
        (kernels.stretch(edges, beam.rest_lengths, beam.card.EA), stretch(edges, beam.rest_lengths, beam.card.EA)),
        (kernels.bend(edges, lv, beam.card.EI, beam.natural_curvature, measure),
         bend(edges[:-1], edges[1:], lv, beam.card.EI, beam.natural_curvature, measure)),
    ]:
        for a, b in zip(got, ref):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))


def test_kernels_without_hessian_return_none():
    beam = DiscreteBeam.uniform(Card.poker(), 5)
    edges = np.diff(beam.straight(), axis=0)
    assert kernels.stretch(edges, beam.rest_lengths, 1.0, hessian=False)[2] is None
    assert kernels.bend(edges, beam.rest_lengths[1:], 1.0, np.zeros(3), "angle", hessian=False)[2] is None


def test_compiled_discrete_gradient_matches_numpy_reference():
    from debspring.discrete_gradient import _element_numpy
    rng = np.random.default_rng(11)
    for k in (2, 3):
        m = 2 * k
        u0, u1 = rng.random(9), rng.random(9)
        gm, g1, d = rng.normal(size=(9, m)), rng.normal(size=(9, m)), rng.normal(size=(9, m))
        hm = rng.normal(size=(9, m, m))
        d[0] = 0.0  # an element that did not move: no correction
        got = kernels.element_discrete_gradient(u0, u1, gm, g1, hm, d, k)
        ref = _element_numpy(u0, u1, gm, g1, hm, d, k)
        for a, b in zip(got, ref):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_fused_midpoint_discrete_gradient_matches_the_numpy_path(monkeypatch):
    from debspring import discrete_gradient
    beam = DiscreteBeam.uniform(Card.poker(), 17, natural_curvature=2.0)
    rng = np.random.default_rng(5)
    q0 = beam.straight() + rng.normal(scale=1e-3, size=(17, 2))
    q1 = q0 + rng.normal(scale=1e-4, size=q0.shape)
    t0 = beam.elements(q0, False)
    u0 = (t0.stretch_energy, t0.bend_energy)
    fused = discrete_gradient.midpoint_forces(beam, q0, q1, u0, True)
    monkeypatch.setattr(kernels, "COMPILED", False)
    reference = discrete_gradient.midpoint_forces(beam, q0, q1, u0, True)
    assert fused.energy == pytest.approx(reference.energy, rel=1e-13)
    assert np.allclose(fused.gradient, reference.gradient, rtol=1e-12, atol=1e-12 * np.abs(reference.gradient).max())
    for a, b in ((fused.stretch_hess, reference.stretch_hess), (fused.bend_hess, reference.bend_hess)):
        assert np.allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())


def test_compiled_drag_matches_numpy_form_and_finite_differences():
    # the compiled drag against QuadraticDrag's NumPy form, a node at rest included
    # (its Jacobian is -c |v| I = 0 there); and the Jacobian against central differences
    from debspring.spring import QuadraticDrag
    rng = np.random.default_rng(3)
    drag = QuadraticDrag(rng.uniform(1e-5, 1e-4, 9))
    v = rng.normal(scale=2.0, size=(9, 2))
    v[4] = 0.0
    got, ref = drag.evaluate(0.0, v, v, np.ones(9)), drag.reference(v)
    assert np.allclose(got.force, ref.force, rtol=1e-14, atol=0.0)
    assert np.allclose(got.d_velocity, ref.d_velocity, rtol=1e-14, atol=0.0)
    h = 1e-6
    for a in range(2):
        dv = np.zeros_like(v)
        dv[:, a] = h
        fd = (drag.reference(v + dv).force - drag.reference(v - dv).force) / (2 * h)
        keep = np.arange(9) != 4          # |v| is not differentiable at rest
        assert np.allclose(got.d_velocity[keep, :, a], fd[keep], rtol=1e-7, atol=0.0)
