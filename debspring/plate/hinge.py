"""Signed dihedral angles of mesh hinges with their exact gradients and Hessians.

A hinge is the edge x0 -> x1 shared by triangle A = (x0, x1, x2) and triangle
B = (x1, x0, x3), both counter-clockwise. With e = x1 - x0 and the area vectors
N_A = e x (x2 - x0), N_B = (x3 - x0) x e (both +z on a flat card), the angle is

    theta = atan2((n_A x n_B) . e / |e|, n_A . n_B),

zero when flat, positive when the surface bends away from its normal (Bridson, Marino &
Fedkiw 2003, "Simulation of clothing with folds and wrinkles", sec. 4). Its gradient is

    d theta / d x2 = -|e| u_A,          d theta / d x3 = -|e| u_B,
    d theta / d x0 = (|e| - p_A) u_A + (|e| - p_B) u_B,
    d theta / d x1 = p_A u_A + p_B u_B,

with u_f = N_f / |N_f|^2 and p_f = (flap_f - x0) . e / |e| the flap's projection on the
edge: a flap turns the angle by 1 / height per metre along its face normal
(Tamstorf & Grinspun 2013, "Discrete bending forces and their Jacobians", sec. 3). The
Hessian here is the exact derivative of that gradient by the product rule, d u_f =
(I - 2 n_f n_f^T) dN_f / |N_f|^2 with dN_f from cross products, checked against central
differences in the tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _skew(v: Array) -> Array:
    """[v]_x with [v]_x w = v x w, for v (..., 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def _frame(x: Array) -> dict:
    x0, x1, x2, x3 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    e = x1 - x0
    length = np.linalg.norm(e, axis=1)
    na = np.cross(e, x2 - x0)
    nb = np.cross(x3 - x0, e)
    return dict(x0=x0, x1=x1, x2=x2, x3=x3, e=e, length=length, hat=e / length[:, None],
                na=na, nb=nb, sa=np.einsum("hi,hi->h", na, na), sb=np.einsum("hi,hi->h", nb, nb))


def angles(x: Array) -> Array:
    """Signed dihedral angles (H,) in rad of hinges x (H, 4, 3), m."""
    f = _frame(x)
    ua = f["na"] / np.sqrt(f["sa"])[:, None]
    ub = f["nb"] / np.sqrt(f["sb"])[:, None]
    sin = np.einsum("hi,hi->h", np.cross(ua, ub), f["hat"])
    cos = np.einsum("hi,hi->h", ua, ub)
    return np.arctan2(sin, cos)


def _coefficients(f: dict) -> tuple[Array, Array]:
    """Scalar weights a (H, 4) of u_A and b (H, 4) of u_B in the gradient of each node."""
    hat, length = f["hat"], f["length"]
    pa = np.einsum("hi,hi->h", f["x2"] - f["x0"], hat)   # projection of the flaps on e
    pb = np.einsum("hi,hi->h", f["x3"] - f["x0"], hat)
    zero = np.zeros_like(length)
    a = np.stack([length - pa, pa, -length, zero], axis=1)
    b = np.stack([length - pb, pb, zero, -length], axis=1)
    return a, b


def gradient(x: Array) -> tuple[Array, Array]:
    """(theta (H,), d theta / dx (H, 4, 3) in rad/m) of hinges x (H, 4, 3)."""
    f = _frame(x)
    ua, ub = f["na"] / f["sa"][:, None], f["nb"] / f["sb"][:, None]
    a, b = _coefficients(f)
    grad = a[:, :, None] * ua[:, None, :] + b[:, :, None] * ub[:, None, :]
    return angles(x), grad


def _normal_derivatives(f: dict) -> tuple[Array, Array]:
    """d N_A / d x_k and d N_B / d x_k, each (H, 4, 3, 3) (k the node, then N, x)."""
    x0, x1, x2, x3 = f["x0"], f["x1"], f["x2"], f["x3"]
    z = np.zeros(x0.shape + (3,))
    dna = np.stack([_skew(x2 - x1), -_skew(x2 - x0), _skew(x1 - x0), z], axis=1)
    dnb = np.stack([_skew(x1 - x3), _skew(x3 - x0), z, -_skew(x1 - x0)], axis=1)
    return dna, dnb


def _unit_derivative(n: Array, s: Array, dn: Array) -> Array:
    """d (N / |N|^2) / d x_k = (I - 2 n n^T) dN/dx_k / |N|^2, (H, 4, 3, 3)."""
    unit = n / np.sqrt(s)[:, None]
    proj = np.eye(3) - 2.0 * unit[:, :, None] * unit[:, None, :]
    return np.einsum("hij,hkjl->hkil", proj, dn) / s[:, None, None, None]


def _coefficient_derivatives(f: dict, flap: Array) -> Array:
    """d a_k / d x_m (H, 4, 4, 3) for the weights a = (L - p, p, ...) of one flap."""
    hat, length = f["hat"], f["length"]
    d = flap - f["x0"]
    perp = (d - np.einsum("hi,hi->h", d, hat)[:, None] * hat) / length[:, None]
    # p = d . hat: dp/dx_flap = hat, dp/dx1 = perp, dp/dx0 = -hat - perp; dL/dx1 = hat = -dL/dx0
    dp = np.zeros(flap.shape[:1] + (4, 3))
    dlen = np.zeros_like(dp)
    dp[:, 0] = -hat - perp
    dp[:, 1] = perp
    dlen[:, 0], dlen[:, 1] = -hat, hat
    return dp, dlen


def hessian(x: Array) -> tuple[Array, Array, Array]:
    """(theta (H,), gradient (H, 4, 3), Hessian (H, 12, 12) in rad/m^2) of hinges x."""
    f = _frame(x)
    theta, grad = gradient(x)
    ua, ub = f["na"] / f["sa"][:, None], f["nb"] / f["sb"][:, None]
    a, b = _coefficients(f)
    dna, dnb = _normal_derivatives(f)
    dua = _unit_derivative(f["na"], f["sa"], dna)        # (H, m, 3, 3)
    dub = _unit_derivative(f["nb"], f["sb"], dnb)
    hess = np.einsum("hk,hmij->hkimj", a, dua) + np.einsum("hk,hmij->hkimj", b, dub)
    for flap, weights, u, node in ((f["x2"], 0, ua, 2), (f["x3"], 1, ub, 3)):
        dp, dlen = _coefficient_derivatives(f, flap)
        dp = dp.copy()
        dp[:, node] += f["hat"]
        # weights (L - p, p, -L on the flap's own node)
        da = np.zeros((len(theta), 4, 4, 3))
        da[:, 0] = dlen - dp
        da[:, 1] = dp
        da[:, node] = -dlen
        hess += np.einsum("hkmj,hi->hkimj", da, u)
    return theta, grad, hess.reshape(len(theta), 12, 12)
