"""Elastic energies of a planar node chain, with analytic gradients and Hessians.

Everything is vectorised over elements. Each function returns per-element values:
the energy (E,), the gradient with respect to the element's nodes (E, 2k) and the
Hessian (E, 2k, 2k), k = 2 nodes for stretching and 3 for bending, in the node order
(x_a, y_a, x_b, y_b, ...). Units: positions m, energies J, forces N, stiffnesses N/m.

The discretisation is that of discrete elastic rods without twist (Bergou et al. 2008,
"Discrete elastic rods", SIGGRAPH; Jawed, Novelia & O'Reilly 2018, "A primer on the
kinematics of discrete elastic rods", ch. 5): stretching per edge, bending per interior
node with an integrated curvature kappa(phi) of the turning angle phi: 2 tan(phi / 2)
of discrete elastic rods, or phi itself (the default, see DEFAULT_CURVATURE).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
_I2 = np.eye(2)


def stretch(edges: Array, rest_lengths: Array, EA: float) -> tuple[Array, Array, Array]:
    """Stretching energy 1/2 EA (|e|/l0 - 1)^2 l0 of each edge.

    Parameters
    ----------
    edges : (E, 2) array
        Edge vectors x_{j+1} - x_j, m.
    rest_lengths : (E,) array
        Undeformed edge lengths l0, m.
    EA : float
        Axial stiffness, N.

    Returns
    -------
    energy : (E,) J; gradient : (E, 4) N; hessian : (E, 4, 4) N/m
    """
    length = np.sqrt(np.einsum("ea,ea->e", edges, edges))
    strain = length / rest_lengths - 1.0
    energy = 0.5 * EA * rest_lengths * strain**2
    t = edges / length[:, None]
    g = (EA * strain)[:, None] * t  # dU/de: the axial force along the edge
    tt = t[:, :, None] * t[:, None, :]
    # d2U/de2 = EA/l0 t t^T + (tension / |e|)(I - t t^T)  (geometric stiffness)
    he = (EA / rest_lengths)[:, None, None] * tt + (EA * strain / length)[:, None, None] * (_I2 - tt)
    grad = np.concatenate([-g, g], axis=1)
    hess = np.empty((len(edges), 4, 4))
    hess[:, :2, :2] = he
    hess[:, 2:, 2:] = he
    hess[:, :2, 2:] = -he
    hess[:, 2:, :2] = -he
    return energy, grad, hess


def turning_angle(e1: Array, e2: Array) -> Array:
    """Signed turning angle phi in (-pi, pi] from edge e1 to edge e2, rad (counter-clockwise +)."""
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    dot = np.einsum("ea,ea->e", e1, e2)
    return np.arctan2(cross, dot)


def _angle_derivatives(e: Array) -> tuple[Array, Array]:
    """Gradient (E, 2) and Hessian (E, 2, 2) of the edge direction theta = atan2(e_y, e_x)."""
    x, y = e[:, 0], e[:, 1]
    r2 = x * x + y * y
    grad = np.stack([-y, x], axis=1) / r2[:, None]
    r4 = r2 * r2
    hxx = 2.0 * x * y / r4
    hxy = (y * y - x * x) / r4
    hess = np.empty((len(e), 2, 2))
    hess[:, 0, 0] = hxx
    hess[:, 1, 1] = -hxx
    hess[:, 0, 1] = hxy
    hess[:, 1, 0] = hxy
    return grad, hess


#: Discrete curvature measures kappa(phi) of the turning angle phi.
CURVATURE_MEASURES = ("tangent", "angle", "sine")

#: The default measure. The turning angle itself (the Hencky chain) has no stiffening of
#: large bends, so at 51 nodes the buckled card's end load is off by 0.03 % at chord 0.5 L;
#: the discrete-elastic-rods 2 tan(phi/2) stiffens bends by (1 + phi^2/3) and is off by
#: 0.2 %. Both converge as dl^2; "tangent" stays available for comparison.
DEFAULT_CURVATURE = "angle"


def curvature_of_angle(phi: Array, measure: str = DEFAULT_CURVATURE) -> tuple[Array, Array, Array]:
    """kappa(phi) and its first two derivatives for a curvature ``measure``.

    ``"tangent"``: 2 tan(phi/2), the curvature binormal of discrete elastic rods
    (Bergou et al. 2008, eq. 1); ``"angle"``: phi itself, the Hencky bar chain
    (Hencky 1921; Wang, Zhang & Challamel 2015); ``"sine"``: 2 sin(phi/2).
    All agree to O(phi^3); they differ in how fast large bends stiffen.
    """
    if measure == "tangent":
        kappa = 2.0 * np.tan(0.5 * phi)
        dk = 1.0 + 0.25 * kappa**2
        return kappa, dk, 0.5 * kappa * dk
    if measure == "angle":
        return phi, np.ones_like(phi), np.zeros_like(phi)
    if measure == "sine":
        return 2.0 * np.sin(0.5 * phi), np.cos(0.5 * phi), -0.5 * np.sin(0.5 * phi)
    raise ValueError(f"curvature measure must be one of {CURVATURE_MEASURES}, got {measure!r}")


def curvature(e1: Array, e2: Array, measure: str = DEFAULT_CURVATURE) -> Array:
    """Integrated discrete curvature kappa(phi) at the node between e1 and e2 (-)."""
    return curvature_of_angle(turning_angle(e1, e2), measure)[0]


def bend(e1: Array, e2: Array, voronoi_lengths: Array, EI: float,
         natural: Array | float = 0.0, measure: str = DEFAULT_CURVATURE) -> tuple[Array, Array, Array]:
    """Bending energy 1/2 EI (kappa - kappa0)^2 / l_v at each interior node.

    Parameters
    ----------
    e1, e2 : (E, 2) arrays
        Incoming edge x_i - x_{i-1} and outgoing edge x_{i+1} - x_i, m.
    voronoi_lengths : (E,) array
        Undeformed Voronoi length (|e1_0| + |e2_0|)/2 of the node, m.
    EI : float
        Bending stiffness, N m^2.
    natural : float or (E,) array
        Natural integrated curvature kappa0 = kappa(phi0) (-), zero for a flat card.
    measure : {"tangent", "angle", "sine"}
        Discrete curvature measure, see :func:`curvature_of_angle`.

    Returns
    -------
    energy : (E,) J; gradient : (E, 6) N; hessian : (E, 6, 6) N/m

    Notes
    -----
    phi = theta(e2) - theta(e1), so its derivatives split into those of two edge angles,
    each with the closed-form gradient e_perp/|e|^2 and Hessian of atan2; the chain
    rule through kappa(phi) gives the rest.
    """
    phi = turning_angle(e1, e2)
    kappa, dk, ddk = curvature_of_angle(phi, measure)
    k = EI / voronoi_lengths
    mismatch = kappa - natural
    energy = 0.5 * k * mismatch**2
    dE = k * mismatch * dk  # dU/dphi
    ddE = k * (dk * dk + mismatch * ddk)  # d2U/dphi2

    g1, h1 = _angle_derivatives(e1)
    g2, h2 = _angle_derivatives(e2)
    # dphi/dx for the nodes (i-1, i, i+1): e1 = x_i - x_{i-1}, e2 = x_{i+1} - x_i
    dphi = np.concatenate([g1, -g1 - g2, g2], axis=1)
    # d2phi/dx2 = D2^T H(e2) D2 - D1^T H(e1) D1 with D1 = [-I, I, 0], D2 = [0, -I, I]
    d2phi = np.zeros((len(e1), 6, 6))
    d2phi[:, 0:2, 0:2] -= h1
    d2phi[:, 0:2, 2:4] += h1
    d2phi[:, 2:4, 0:2] += h1
    d2phi[:, 2:4, 2:4] -= h1
    d2phi[:, 2:4, 2:4] += h2
    d2phi[:, 2:4, 4:6] -= h2
    d2phi[:, 4:6, 2:4] -= h2
    d2phi[:, 4:6, 4:6] += h2
    grad = dE[:, None] * dphi
    hess = ddE[:, None, None] * dphi[:, :, None] * dphi[:, None, :] + dE[:, None, None] * d2phi
    return energy, grad, hess
