"""Euler-Bernoulli beam reference on scikit-fem's cubic Hermite element.

The card is a beam of length L along x with bending stiffness ``card.EI`` and mass per length
``card.linear_density``.  Every problem is solved on the scaled interval [-1/2, 1/2]
(xi = x / L - 1/2) because scikit-fem's ``ElementGlobal`` inverts monomial Vandermonde
matrices, which stay well conditioned only for centred order-one coordinates; eigenvalues and
displacements are scaled back:  K = EI/L^3 K~,  M = rho A L M~,  K_G = K_G~ / L.

Supports: ``"free"`` (free-free), ``"clamped-free"`` (clamped at x = 0, free at x = L) and
``"pinned"`` (pinned-pinned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, ElementLineHermite, MeshLine

from . import _checks as checks
from .strip import Strip, as_strip

#: Supports understood by the beam functions.
SUPPORTS = ("free", "clamped-free", "pinned")
#: Largest system solved densely; above it ARPACK shift-invert is used.
_DENSE_LIMIT = 600


class EigenSolveError(RuntimeError):
    """An eigenproblem gave fewer modes than asked, or rigid modes where none belong."""


@dataclass(frozen=True)
class BeamModes:
    """Natural modes of the Hermite beam.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Hz, shape (count,), increasing.
    x : numpy.ndarray
        Node positions along the card, m, shape (n_elements + 1,).
    shapes : numpy.ndarray
        Transverse deflection at the nodes, shape (count, n_elements + 1), each scaled to a
        maximum absolute value of 1 (dimensionless).
    support : str
        The support the modes belong to.
    """

    frequencies: np.ndarray
    x: np.ndarray
    shapes: np.ndarray
    support: str


@dataclass(frozen=True)
class BeamDeflection:
    """Static deflection of the Hermite beam under a transverse point force.

    Attributes
    ----------
    x : numpy.ndarray
        Node positions, m.
    deflection : numpy.ndarray
        Deflection at the nodes in the direction of the force, m.
    rotation : numpy.ndarray
        Slope dw/dx at the nodes, rad.
    load_point_deflection : float
        Deflection under the force, m.
    """

    x: np.ndarray
    deflection: np.ndarray
    rotation: np.ndarray
    load_point_deflection: float


# --------------------------------------------------------------------------- forms

@BilinearForm
def _bending(u, v, _):
    return u.hess[0, 0] * v.hess[0, 0]


@BilinearForm
def _mass(u, v, _):
    return u * v


@BilinearForm
def _geometric(u, v, _):
    return u.grad[0] * v.grad[0]


# --------------------------------------------------------------------------- helpers

def _basis(nodes: np.ndarray, quadrature: tuple | None = None) -> Basis:
    mesh = MeshLine(nodes)
    if quadrature is None:
        return Basis(mesh, ElementLineHermite(), intorder=6)
    return Basis(mesh, ElementLineHermite(), quadrature=quadrature)


def _uniform_nodes(n_elements: int) -> np.ndarray:
    return np.linspace(-0.5, 0.5, n_elements + 1)


def _fixed_dofs(basis: Basis, support: str) -> np.ndarray:
    left = basis.get_dofs(lambda x: np.isclose(x[0], -0.5))
    right = basis.get_dofs(lambda x: np.isclose(x[0], 0.5))
    if support == "free":
        return np.array([], dtype=int)
    if support == "clamped-free":
        return left.all()
    return np.concatenate([left.nodal["u"], right.nodal["u"]])


def lowest_modes(stiffness: sp.spmatrix, mass: sp.spmatrix, count: int,
                 n_rigid: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``count`` non-rigid eigenpairs of K x = lambda M x (symmetric, M > 0).

    Parameters
    ----------
    stiffness, mass : scipy.sparse matrix
        Condensed K and M, scaled so that the lowest elastic eigenvalue is of order 1-1e4.
    count : int
        Elastic modes wanted.
    n_rigid : int
        Zero-energy modes to drop first (2 for a free beam, 3 for a free plate).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Eigenvalues (count,) and M-orthonormal eigenvectors (n, count).

    Raises
    ------
    EigenSolveError
        If the problem has fewer than ``count + n_rigid`` modes, the solver returns fewer,
        or the number of near-zero eigenvalues differs from ``n_rigid``.
    """
    n = stiffness.shape[0]
    wanted = count + n_rigid
    if wanted > n - 1:
        raise EigenSolveError(f"asked for {count} modes (+{n_rigid} rigid) but the "
                              f"discretisation has only {n} degrees of freedom; refine the mesh")
    if n <= _DENSE_LIMIT:
        values, vectors = scipy.linalg.eigh(stiffness.toarray(), mass.toarray(),
                                            subset_by_index=[0, wanted])
    else:
        # A small negative shift keeps K - sigma M regular when free supports make K singular.
        values, vectors = spla.eigsh(stiffness.tocsc(), k=wanted + 1, M=mass.tocsc(),
                                     sigma=-1e-2, which="LM")
        order = np.argsort(values)
        values, vectors = values[order], vectors[:, order]
    if values.size < wanted + 1:
        raise EigenSolveError(f"eigen-solve returned {values.size} modes, {wanted} asked")
    # Rigid modes come out as roundoff, which grows with the conditioning of K and M; compare
    # them with the first elastic eigenvalue rather than with an absolute zero.
    zero = np.abs(values) < 1e-4 * abs(values[n_rigid])
    if np.count_nonzero(zero) != n_rigid or not np.all(zero[:n_rigid]):
        raise EigenSolveError(f"expected {n_rigid} rigid modes, got eigenvalues "
                              f"{values[:n_rigid + 1]}")
    return values[n_rigid:wanted], vectors[:, n_rigid:wanted]


def _check(support: str, n_elements: int, allowed: tuple = SUPPORTS) -> tuple[str, int]:
    support = checks.choice("support", support, allowed)
    return support, checks.integer_at_least("n_elements", n_elements, 2)


# --------------------------------------------------------------------------- public API

def beam_modes(card: Strip, n_elements: int, support: str, count: int) -> BeamModes:
    """Natural modes of the card as an Euler-Bernoulli beam (cubic Hermite FEM).

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (``EI``, ``linear_density``, ``length``).
    n_elements : int
        Uniform elements, >= 2.
    support : {"free", "clamped-free", "pinned"}
        Boundary conditions.
    count : int
        Elastic modes wanted (rigid modes of the free beam are dropped).

    Returns
    -------
    BeamModes
        Frequencies (Hz) and nodal mode shapes.
    """
    card = as_strip(card)
    support, n_elements = _check(support, n_elements)
    count = checks.integer_at_least("count", count, 1)
    nodes = _uniform_nodes(n_elements)
    basis = _basis(nodes)
    stiffness, mass_matrix = _bending.assemble(basis), _mass.assemble(basis)
    free = basis.complement_dofs(_fixed_dofs(basis, support))
    values, vectors = lowest_modes(stiffness[free][:, free], mass_matrix[free][:, free], count,
                                   2 if support == "free" else 0)
    full = np.zeros((basis.N, count))
    full[free] = vectors
    shapes = full[basis.nodal_dofs[0]].T
    shapes /= np.max(np.abs(shapes), axis=1, keepdims=True)
    omega = np.sqrt(values * card.EI / (card.linear_density * card.length**4))
    return BeamModes(frequencies=omega / (2.0 * math.pi), x=(nodes + 0.5) * card.length,
                     shapes=shapes, support=support)


def beam_frequencies(card: Strip, n_elements: int, support: str, count: int) -> np.ndarray:
    """Natural frequencies of the card as an Euler-Bernoulli beam, Hz.

    See :func:`beam_modes` for the parameters.

    Returns
    -------
    numpy.ndarray
        Frequencies, Hz, shape (count,).
    """
    card = as_strip(card)
    return beam_modes(card, n_elements, support, count).frequencies


def beam_buckling_load(card: Strip, n_elements: int, support: str) -> float:
    """Linear (Euler) buckling load of the card as a beam, N.

    Solves K x = P K_G x with K_G = int w' v' dx (consistent geometric stiffness) as the
    largest eigenvalue mu of K_G x = mu K x, P = 1 / mu.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (``EI``, ``length``).
    n_elements : int
        Uniform elements, >= 2.
    support : {"pinned", "clamped-free"}
        Pinned-pinned, or a cantilever loaded at its free tip.

    Returns
    -------
    float
        Critical compressive end load, N.
    """
    card = as_strip(card)
    support, n_elements = _check(support, n_elements, ("pinned", "clamped-free"))
    basis = _basis(_uniform_nodes(n_elements))
    free = basis.complement_dofs(_fixed_dofs(basis, support))
    stiffness = _bending.assemble(basis)[free][:, free]
    geometric = _geometric.assemble(basis)[free][:, free]
    # K is positive definite once supported; K_G is only semi-definite, so it goes left.
    mu = scipy.linalg.eigh(geometric.toarray(), stiffness.toarray(), eigvals_only=True,
                           subset_by_index=[free.size - 1, free.size - 1])[0]
    if mu <= 0.0:
        raise EigenSolveError("geometric stiffness has no positive eigenvalue")
    return float(card.EI / card.length**2 / mu)


def beam_point_load_deflection(card: Strip, n_elements: int, support: str, position: float,
                               force: float) -> BeamDeflection:
    """Static deflection of the card as a beam under a transverse point force.

    A node is placed at the load point, so the Hermite solution is nodally exact (the exact
    deflection is piecewise cubic).

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (``EI``, ``length``).
    n_elements : int
        Elements, >= 2 (one more node is added at ``position`` if it is not a node).
    support : {"pinned", "clamped-free"}
        Pinned-pinned, or clamped at x = 0.
    position : float
        Load point along the card, m, in (0, L].
    force : float
        Transverse force, N (deflection is positive along it).

    Returns
    -------
    BeamDeflection
        Nodal deflections, slopes and the deflection under the force.
    """
    card = as_strip(card)
    support, n_elements = _check(support, n_elements, ("pinned", "clamped-free"))
    length = card.length
    position = checks.finite("position", position)
    if not 0.0 < position <= length:
        raise ValueError(f"position must lie in (0, L] = (0, {length:g}] m, got {position!r}")
    force = checks.finite("force", force)
    xi_load = position / length - 0.5
    nodes = _uniform_nodes(n_elements)
    if np.min(np.abs(nodes - xi_load)) > 1e-12:
        nodes = np.sort(np.append(nodes, xi_load))
    load_node = int(np.argmin(np.abs(nodes - xi_load)))
    nodes[load_node] = xi_load
    basis = _basis(nodes)
    stiffness = _bending.assemble(basis)
    load = np.zeros(basis.N)
    load[basis.nodal_dofs[0, load_node]] = force * length**3 / card.EI  # K = EI/L^3 K~
    free = basis.complement_dofs(_fixed_dofs(basis, support))
    solution = np.zeros(basis.N)
    solution[free] = spla.spsolve(stiffness[free][:, free].tocsc(), load[free])
    deflection = solution[basis.nodal_dofs[0]]
    return BeamDeflection(x=(nodes + 0.5) * length, deflection=deflection,
                          rotation=solution[basis.nodal_dofs[1]] / length,
                          load_point_deflection=float(deflection[load_node]))
