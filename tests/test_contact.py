"""Contact geometry against brute force, and the active-set rules on small cases."""

import numpy as np
import pytest

from debspring.constraints import Constraints
from debspring.contact import CONTACT, ContactSet, impact_reset
from debspring.friction import CoulombFriction
from debspring.obstacles import HalfPlane, Polyline, PolynomialCurve, closest_on_polyline


def _brute_polyline(p, chain, samples=20001):
    t = np.linspace(0, 1, samples)
    pts = np.concatenate([a + t[:, None] * (b - a) for a, b in zip(chain[:-1], chain[1:])])
    return np.min(np.linalg.norm(pts - p, axis=1))


def test_closest_point_on_polyline_matches_dense_sampling():
    rng = np.random.default_rng(3)
    chain = np.cumsum(rng.normal(size=(7, 2)), axis=0)
    pts = rng.normal(scale=2.0, size=(25, 2))
    dist, point, j, t = closest_on_polyline(pts, chain)
    for p, d in zip(pts, dist):
        assert d == pytest.approx(_brute_polyline(p, chain), abs=1e-3)
    # the closest point lies on its segment
    seg = chain[j] + t[:, None] * (chain[j + 1] - chain[j])
    np.testing.assert_allclose(point, seg, atol=1e-14)


@pytest.mark.parametrize("degree", [2, 4])
def test_polynomial_stack_closest_point_is_exact(degree):
    """The exact closest point on u = p(w) against a dense sampling of the curve (the
    paper's code solved a wrong cubic here)."""
    axis, front = np.array([0.0, 1.0]), np.array([1.0, 0.0])
    w = np.linspace(0.0, 0.08, 30)
    chain = np.stack([0.02 * np.sin(np.pi * w / 0.08), w], axis=1)
    curve = PolynomialCurve.fit("stack", chain, np.zeros(2), axis, front, degree)
    rng = np.random.default_rng(5)
    pts = np.stack([rng.uniform(-0.01, 0.04, 40), rng.uniform(0.0, 0.08, 40)], axis=1)
    prox = curve.query(pts)
    ws = np.linspace(0.0, 0.08, 400001)
    dense = curve.curve(ws)
    for p, g, c in zip(pts, prox.gap, prox.point):
        d = np.linalg.norm(dense - p, axis=1)
        assert np.linalg.norm(p - c) == pytest.approx(d.min(), abs=1e-9)
        if 0.0 < (c[1]) < 0.08:      # interior closest point: the gap is that distance
            assert abs(g) == pytest.approx(d.min(), abs=1e-9)
    # the normal is perpendicular to the curve and points to the front
    assert np.all(prox.normal[:, 0] > 0)


def test_half_plane_thumb_extent_and_depth():
    thumb = HalfPlane("thumb", (0.0, 0.0), (0.0, 1.0), 0.0, 0.0, (1.0, 0.0), 0.01, 5e-3)
    prox = thumb.query(np.array([[0.005, -1e-4], [0.02, -1e-4], [0.0, -0.1]]))
    assert prox.inside.tolist() == [True, False, False]
    assert prox.gap[0] == pytest.approx(-1e-4)


def test_node_joins_penetrating_and_ends_on_the_surface():
    """A node moving into the ground joins; the prescribed normal velocity puts it exactly
    on the contact surface with implicit Euler, q1 = q0 + h v1."""
    ground = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 1e-4, 0.5)
    cs = ContactSet(3)
    q0 = np.array([[0.0, 5e-4], [1.0, 1.0], [2.0, 1.0]])
    v0 = np.array([[0.0, -1.0], [0.0, 0.0], [0.0, 0.0]])
    h = 1e-3
    q1 = q0 + h * v0
    upd = cs.update({"ground": ground}, q0, v0, q1, v0, np.zeros((3, 2)), h)
    assert upd.joined == 1 and cs.states["ground"].mode[0] == CONTACT
    cons = cs.constraints(Constraints(3))
    v1n = cons.velocity[0] @ np.array([0.0, 1.0])
    assert q0[0, 1] + h * v1n == pytest.approx(1e-4, abs=1e-15)   # on the offset surface
    # approach velocity cancelled: no rebound
    assert v1n == pytest.approx(-(5e-4 - 1e-4) / h)
    v, de = impact_reset(v0, cs, np.ones(3), {"ground": ground})
    assert v[0, 1] == pytest.approx(v1n) and de < 0


def test_node_leaves_when_reaction_turns_tensile():
    ground = HalfPlane("ground", (0.0, 0.0), (0.0, 1.0), 0.0, 0.0)
    cs = ContactSet(1)
    st = cs.state("ground")
    st.mode[0] = CONTACT
    st.normal[0] = (0.0, 1.0)
    cs.begin_step()
    q = np.zeros((1, 2))
    upd = cs.update({"ground": ground}, q, q, q, q, np.array([[0.0, -1e-3]]), 1e-3)
    assert upd.left == 1 and not cs.states["ground"].active[0]
    # compressive: stays
    st.mode[0] = CONTACT
    cs.begin_step()
    upd = cs.update({"ground": ground}, q, q, q, q, np.array([[0.0, 1e-3]]), 1e-3)
    assert upd.left == 0 and cs.states["ground"].active[0]


def test_coulomb_friction_force_and_jacobian():
    """f = -c (I - n n^T)(v - v_s); its Jacobian against central differences; it never
    does positive work."""
    rng = np.random.default_rng(2)
    n = rng.normal(size=(4, 2))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    fr = CoulombFriction(n, rng.uniform(0.1, 2.0, 4), rng.normal(size=(4, 2)))
    v = rng.normal(size=(4, 2))
    nf = fr.evaluate(0.0, v, v, np.ones(4))
    eps = 1e-7
    for a in range(2):
        dv = np.zeros_like(v)
        dv[:, a] = eps
        num = (fr.evaluate(0, v, v + dv, None).force - fr.evaluate(0, v, v - dv, None).force) / (2 * eps)
        np.testing.assert_allclose(num, nf.d_velocity[:, :, a], atol=1e-7)
    assert np.all(np.einsum("na,na->n", nf.force, v - fr.surface_velocity) <= 1e-15)


def test_polyline_obstacle_capsule_gap():
    chain = np.array([[0.0, 0.0], [1.0, 0.0]])
    card = Polyline("card1", 1, chain, np.zeros_like(chain), 0.3e-3)
    prox = card.query(np.array([[0.5, 0.5e-3], [0.5, 0.1e-3]]))
    np.testing.assert_allclose(prox.gap, [0.2e-3, -0.2e-3], atol=1e-15)
    np.testing.assert_allclose(prox.normal, [[0, 1], [0, 1]], atol=1e-12)


def test_compiled_closest_points_match_the_numpy_reference():
    # the compiled loop of closest_on_polyline against its NumPy reference, including a
    # zero-length segment and points past both ends of the chain
    from debspring.obstacles import _closest_numpy
    rng = np.random.default_rng(3)
    for trial in range(50):
        chain = np.cumsum(rng.standard_normal((12, 2)), axis=0)
        if trial % 2:
            chain[4] = chain[3]
        pts = 3.0 * rng.standard_normal((9, 2))
        got, ref = closest_on_polyline(pts, chain), _closest_numpy(pts, chain)
        np.testing.assert_array_equal(got[2], ref[2])
        for x, y in zip(got, ref):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-14)


def test_the_moved_names_are_still_found_where_they_were():
    # the obstacles and friction forces left contact, the contact kernels left kernels:
    # their old importers find the same objects there
    from debspring import contact, contact_kernels, friction, kernels, obstacles
    for name in ("Proximity", "Obstacle", "HalfPlane", "Polyline", "PolynomialCurve",
                 "closest_on_polyline", "_closest_numpy", "CLEAR_SLACK"):
        assert getattr(contact, name) is getattr(obstacles, name)
    for name in ("CoulombFriction", "SlipFriction"):
        assert getattr(contact, name) is getattr(friction, name)
    for name in ("contact_candidates", "deep_pairs", "closest_on_polyline", "crossing"):
        assert getattr(kernels, name) is getattr(contact_kernels, name)
    with pytest.raises(AttributeError):
        kernels.no_such_kernel
