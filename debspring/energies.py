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


def _kron_patterns(pattern: Array, blocks: list[Array]) -> Array:
    """Rows kron(pattern, block).ravel() for each 2x2 block: turns per-element scalar
    coefficients into element matrices with one matrix product."""
    return np.array([np.kron(pattern, blk).ravel() for blk in blocks])


# stretching: he = kron([[1, -1], [-1, 1]], [[hxx, hxy], [hxy, hyy]])
_STRETCH_BASIS = _kron_patterns(np.array([[1.0, -1.0], [-1.0, 1.0]]),
                                [np.array([[1.0, 0.0], [0.0, 0.0]]),
                                 np.array([[0.0, 1.0], [1.0, 0.0]]),
                                 np.array([[0.0, 0.0], [0.0, 1.0]])])
_STRETCH_GRAD = np.array([[-1.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])


def stretch(edges: Array, rest_lengths: Array, EA: float,
            hessian: bool = True) -> tuple[Array, Array, Array | None]:
    """Stretching energy 1/2 EA (|e|/l0 - 1)^2 l0 of each edge.

    Parameters
    ----------
    edges : (E, 2) array
        Edge vectors x_{j+1} - x_j, m.
    rest_lengths : (E,) array
        Undeformed edge lengths l0, m.
    EA : float
        Axial stiffness, N.
    hessian : bool
        Also return the Hessians.

    Returns
    -------
    energy : (E,) J; gradient : (E, 4) N; hessian : (E, 4, 4) N/m or None
    """
    length = np.sqrt(np.einsum("ea,ea->e", edges, edges))
    strain = length / rest_lengths - 1.0
    energy = 0.5 * EA * rest_lengths * strain**2
    t = edges / length[:, None]
    grad = ((EA * strain)[:, None] * t) @ _STRETCH_GRAD  # dU/de = tension * t, at both nodes
    if not hessian:
        return energy, grad, None
    # d2U/de2 = EA/l0 t t^T + (tension / |e|)(I - t t^T): material plus geometric stiffness
    c_geo = EA * strain / length
    c_tt = EA / rest_lengths - c_geo
    coeff = np.empty((len(edges), 3))
    coeff[:, 0] = c_tt * t[:, 0] ** 2 + c_geo
    coeff[:, 1] = c_tt * t[:, 0] * t[:, 1]
    coeff[:, 2] = c_tt * t[:, 1] ** 2 + c_geo
    return energy, grad, (coeff @ _STRETCH_BASIS).reshape(-1, 4, 4)


def turning_angle(e1: Array, e2: Array) -> Array:
    """Signed turning angle phi in (-pi, pi] from edge e1 to edge e2, rad (counter-clockwise +)."""
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    dot = np.einsum("ea,ea->e", e1, e2)
    return np.arctan2(cross, dot)


#: Discrete curvature measures kappa(phi) of the turning angle phi.
CURVATURE_MEASURES = ("tangent", "angle", "sine")

#: The default measure. The turning angle itself (the Hencky chain) has no stiffening of
#: large bends, so at 51 nodes the buckled card's end load is off by 0.03 % at chord 0.5 L;
#: the discrete-elastic-rods 2 tan(phi/2) stiffens bends by (1 + phi^2/3) and is off by
#: 0.2 %. Both converge as dl^2; "tangent" stays available for comparison.
DEFAULT_CURVATURE = "angle"


def curvature_of_angle(phi: Array, measure: str = DEFAULT_CURVATURE
                       ) -> tuple[Array, Array | float, Array | float]:
    """kappa(phi) and its first two derivatives for a curvature ``measure`` (the
    derivatives may be scalars where they are constant).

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
        return phi, 1.0, 0.0
    if measure == "sine":
        return 2.0 * np.sin(0.5 * phi), np.cos(0.5 * phi), -0.5 * np.sin(0.5 * phi)
    raise ValueError(f"curvature measure must be one of {CURVATURE_MEASURES}, got {measure!r}")


def curvature(e1: Array, e2: Array, measure: str = DEFAULT_CURVATURE) -> Array:
    """Integrated discrete curvature kappa(phi) at the node between e1 and e2 (-)."""
    return curvature_of_angle(turning_angle(e1, e2), measure)[0]


# d2phi/dx2 = kron(P2, H(e2)) - kron(P1, H(e1)), P_k = c_k c_k^T with c1 = (-1, 1, 0) and
# c2 = (0, -1, 1) (e1 = D1 x, e2 = D2 x); the Hessian of atan2 is [[a, b], [b, -a]].
_P1 = np.outer([-1.0, 1.0, 0.0], [-1.0, 1.0, 0.0])
_P2 = np.outer([0.0, -1.0, 1.0], [0.0, -1.0, 1.0])
_PA = np.array([[1.0, 0.0], [0.0, -1.0]])
_PB = np.array([[0.0, 1.0], [1.0, 0.0]])
_BEND_BASIS = np.vstack([_kron_patterns(_P1, [_PA, _PB]), _kron_patterns(_P2, [_PA, _PB])])


def bend(e1: Array, e2: Array, voronoi_lengths: Array, EI: float,
         natural: Array | float = 0.0, measure: str = DEFAULT_CURVATURE,
         hessian: bool = True) -> tuple[Array, Array, Array | None]:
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
    hessian : bool
        Also return the Hessians.

    Returns
    -------
    energy : (E,) J; gradient : (E, 6) N; hessian : (E, 6, 6) N/m or None

    Notes
    -----
    phi = theta(e2) - theta(e1), so its derivatives split into those of two edge angles,
    with gradient e_perp/|e|^2 and the Hessian of atan2, 2xy/r^4 and (y^2 - x^2)/r^4
    (Jawed, Novelia & O'Reilly 2018, ch. 5, in the plane); the chain rule through
    kappa(phi) gives the rest.
    """
    x1, y1, x2, y2 = e1[:, 0], e1[:, 1], e2[:, 0], e2[:, 1]
    r1, r2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
    phi = np.arctan2(x1 * y2 - y1 * x2, x1 * x2 + y1 * y2)
    kappa, dk, ddk = curvature_of_angle(phi, measure)
    k = EI / voronoi_lengths
    mismatch = kappa - natural
    energy = 0.5 * k * mismatch**2
    dE = k * mismatch * dk  # dU/dphi
    # dphi/dx for the nodes (i-1, i, i+1): (grad theta1, -grad theta1 - grad theta2, grad theta2)
    dphi = np.empty((len(x1), 6))
    dphi[:, 0] = -y1 / r1
    dphi[:, 1] = x1 / r1
    dphi[:, 4] = -y2 / r2
    dphi[:, 5] = x2 / r2
    np.negative(dphi[:, 0:2] + dphi[:, 4:6], out=dphi[:, 2:4])
    grad = dE[:, None] * dphi
    if not hessian:
        return energy, grad, None
    ddE = k * (dk * dk + mismatch * ddk)  # d2U/dphi2
    q1, q2 = dE / (r1 * r1), dE / (r2 * r2)
    coeff = np.empty((len(x1), 4))
    coeff[:, 0] = -2.0 * x1 * y1 * q1
    coeff[:, 1] = (x1 * x1 - y1 * y1) * q1
    coeff[:, 2] = 2.0 * x2 * y2 * q2
    coeff[:, 3] = (y2 * y2 - x2 * x2) * q2
    hess = (coeff @ _BEND_BASIS).reshape(-1, 6, 6)
    hess += (ddE[:, None] * dphi)[:, :, None] * dphi[:, None, :]
    return energy, grad, hess
