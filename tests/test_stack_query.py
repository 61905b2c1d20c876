"""The far-node prefilter of PolynomialCurve.query: exact where it matters, conservative
where it skips the root finding."""

import numpy as np
import pytest

from debspring.obstacles import PolynomialCurve

AXIS, FRONT = np.array([0.0, 1.0]), np.array([1.0, 0.0])
LENGTH = 0.088   # m, a poker card


def _stack(rise=0.01, degree=6, offset=3e-4, tilt=0.0):
    """A frozen stack fitted to a sine arch of 25 nodes (u up to ``rise`` m, plus a linear
    ``tilt`` so the curve has a slope at its ends)."""
    w = np.linspace(0.0, LENGTH, 25)
    u = rise * np.sin(np.pi * w / LENGTH) + tilt * w
    chain = np.stack([u, w], axis=1)
    return PolynomialCurve.fit("stack", chain, np.zeros(2), AXIS, FRONT, degree, offset=offset)


def _points(rng, n=400):
    """Nodes in front of, behind, inside and beyond the ends of the stack, near and far."""
    w = rng.uniform(-0.2 * LENGTH, 1.2 * LENGTH, n)
    u = np.concatenate([rng.uniform(-0.002, 0.002, n // 2), rng.uniform(-0.01, 0.05, n - n // 2)])
    return np.stack([u + 0.01 * np.sin(np.pi * np.clip(w / LENGTH, 0, 1)), w], axis=1)


CURVES = [_stack(), _stack(rise=0.02, tilt=0.3), _stack(rise=0.005, degree=2, offset=0.0),
          _stack(rise=0.03, tilt=-1.0, degree=4)]


@pytest.mark.parametrize("far", [0.0, 1e-3, 5e-3])
@pytest.mark.parametrize("curve", CURVES)
def test_prefilter_is_exact_near_and_conservative_far(curve, far):
    pts = _points(np.random.default_rng(1))
    exact = curve.query(pts)
    fast = curve.query(pts, far=far)
    near = exact.gap <= far
    beyond = fast.gap > far
    assert near.any() and beyond.any()
    # every node within `far` goes through the exact path, bit for bit
    assert not np.any(beyond & near)
    for name in ("gap", "normal", "point", "inside", "surface_velocity"):
        np.testing.assert_array_equal(getattr(fast, name)[near], getattr(exact, name)[near])
    # the nodes reported beyond `far` truly are, with a gap that is a lower bound
    assert np.all(exact.gap[beyond] >= far)
    assert np.all(fast.gap[beyond] <= exact.gap[beyond])
    # those that skipped the root finding (the others are exact): the curve's normal and
    # point at the node's own w, a unit normal to the front
    pre = beyond & (fast.gap != exact.gap)
    assert pre.any()
    np.testing.assert_array_equal(fast.normal[~pre], exact.normal[~pre])
    np.testing.assert_array_equal(fast.point[~pre], exact.point[~pre])
    np.testing.assert_allclose(np.linalg.norm(fast.normal, axis=1), 1.0, rtol=1e-14)
    assert np.all(fast.normal[:, 0] > 0)
    w = pts[pre] @ AXIS
    np.testing.assert_allclose(fast.point[pre], curve.curve(w), rtol=0, atol=1e-15)
    assert np.all(fast.inside)


def test_prefilter_skips_nothing_outside_the_range_or_behind():
    curve = _stack()
    w = np.array([-0.01, 1.1 * LENGTH, 0.5 * LENGTH, 0.5 * LENGTH])
    u = np.array([0.5, 0.5, -0.5, 0.5]) + 0.01
    pts = np.stack([u, w], axis=1)
    fast, exact = curve.query(pts, far=0.0), curve.query(pts)
    # beyond the ends and behind the stack: exact; far in front inside the range: skipped,
    # with a lower bound of the gap
    np.testing.assert_array_equal(fast.gap[:3], exact.gap[:3])
    assert 0.0 < fast.gap[3] < exact.gap[3]


def test_end_point_closest_still_bounded():
    """A node above the steep end of the curve, whose closest point is the end point: the
    exact gap (to the end point's tangent line) is still above the prefilter's bound."""
    w = np.linspace(0.0, LENGTH, 25)
    chain = np.stack([2.0 * w + 20.0 * w * w, w], axis=1)   # steep, convex toward the end
    curve = PolynomialCurve.fit("stack", chain, np.zeros(2), AXIS, FRONT, 2)
    u_end = float(curve.curve(np.array([LENGTH]))[0] @ FRONT)
    pts = np.stack([np.full(50, u_end) + np.linspace(0.001, 0.5, 50),
                    np.full(50, 0.95 * LENGTH)], axis=1)
    exact = curve.query(pts)
    at_end = np.isclose(exact.point @ AXIS, LENGTH, rtol=0, atol=1e-15)
    assert at_end.any()
    fast = curve.query(pts, far=0.0)
    skipped = fast.gap != exact.gap
    assert np.any(skipped & at_end)
    assert np.all(fast.gap[skipped] <= exact.gap[skipped])


def test_default_is_unchanged_and_bound_covers_the_slope():
    curve = _stack(rise=0.02, tilt=0.3)
    pts = _points(np.random.default_rng(2), 60)
    a, b = curve.query(pts), curve.query(pts, far=None)
    for name in ("gap", "normal", "point"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    ws = np.linspace(0.0, LENGTH, 200001)
    u = curve.curve(ws) @ FRONT
    assert np.max(np.abs(np.gradient(u, ws))) <= curve._slope_bound
