"""Kirchhoff plate reference of the whole card on scikit-fem.

The card is the rectangle 0 <= x <= L (its length, the bending direction of the beam) by
0 <= y <= W (its width), thickness h, rigidity D = ``card.plate_rigidity``, mass rho h per
area.  Two discretisations bracket the truth:

* ``"conforming"``: the Bogner-Fox-Schmit bicubic (C1 on rectangles, ``ElementQuadBFS``),
  a Rayleigh-Ritz method, so frequencies converge from above (O(h^4) on smooth modes);
* ``"morley"``: the nonconforming Morley triangle (``ElementTriMorley``), whose frequencies
  converge from below, O(h^2) (Rannacher 1979; Hu, Huang & Lin 2014).

All problems are solved on the scaled, centred rectangle [-1/2, 1/2] x [-W/2L, W/2L]
(xi = x / L, shifted): scikit-fem's ``ElementGlobal`` inverts monomial Vandermonde matrices
per element, which is accurate only for order-one coordinates near the origin.  With D = 1
and rho h = 1 there, omega^2 = lambda~ D / (rho h L^4) and N_cr = mu~ D / L^2.

Boundary conditions (edge x = const; swap x and y for y = const edges):

* simply supported: w = 0, hence w_y = 0 along the edge (BFS: ``u``, ``u_y``; Morley: ``u``);
  w_x and the corner twist w_xy stay free (the SS corner carries a twist);
* clamped: w = w_x = 0, hence w_y = w_xy = 0 (BFS: all four; Morley: ``u`` and ``u_n``);
* free: nothing (natural conditions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import (Basis, BilinearForm, ElementQuadBFS, ElementTriMorley, Functional, Mesh,
                   MeshQuad, MeshTri)
from skfem.helpers import ddot, trace

from . import _checks as checks
from .strip import Strip, as_strip

from .beam import EigenSolveError, lowest_modes

#: Supports of the vibration problem.
SUPPORTS = ("free", "clamped-free", "pinned", "simply-supported")
#: Discretisations.
ELEMENTS = ("conforming", "morley")
#: Conditions of the loaded (short) edges and of the sides (long edges) in buckling.
LOADED_EDGES = ("simply-supported", "clamped")
SIDES = ("free", "simply-supported")
#: Mode labels, see :func:`classify_mode`.
MODE_LABELS = ("bending-length", "twisting", "bending-width", "mixed")
#: Share of the curvature norm a component needs for its label (else "mixed").
LABEL_THRESHOLD = 0.6
_DENSE_LIMIT = 600


@dataclass(frozen=True)
class PlateModes:
    """Natural modes of the Kirchhoff plate.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Hz, shape (count,), increasing.
    labels : tuple of str
        One of :data:`MODE_LABELS` per mode (rule in :func:`classify_mode`).
    curvature_fractions : numpy.ndarray
        Shares of int |grad grad w|^2 from w_xx^2, 2 w_xy^2, w_yy^2, shape (count, 3).
    mesh : skfem.Mesh
        The mesh in physical coordinates, m (x along the length, y across the width).
    shapes : numpy.ndarray
        Deflection at the mesh vertices, shape (count, n_vertices), scaled so that the value
        of largest magnitude is +1 (dimensionless).
    support, element : str
        The problem solved.
    """

    frequencies: np.ndarray
    labels: tuple
    curvature_fractions: np.ndarray
    mesh: Mesh
    shapes: np.ndarray
    support: str
    element: str


@dataclass(frozen=True)
class PlateBuckling:
    """Critical uniform compression of the plate on its short edges.

    Attributes
    ----------
    load : float
        Total critical load N_cr W, N.
    load_per_width : float
        Critical membrane force N_cr, N/m.
    mesh : skfem.Mesh
        The mesh in physical coordinates, m.
    shape : numpy.ndarray
        Buckling mode at the vertices, largest value +1.
    """

    load: float
    load_per_width: float
    mesh: Mesh
    shape: np.ndarray


# --------------------------------------------------------------------------- forms

def _bending_form(nu: float) -> BilinearForm:
    # Kirchhoff bending energy density / D (Timoshenko & Woinowsky-Krieger 1959, eq. 118).
    @BilinearForm
    def bending(u, v, _):
        return (1.0 - nu) * ddot(u.hess, v.hess) + nu * trace(u.hess) * trace(v.hess)
    return bending


@BilinearForm
def _mass(u, v, _):
    return u * v


@BilinearForm
def _geometric_x(u, v, _):
    # Work of a uniform compression N along x: N int w_x v_x (Timoshenko & Gere 1961, 9.1).
    return u.grad[0] * v.grad[0]


@Functional
def _curvature_parts(w):
    return w["w"].hess[0, 0] ** 2


@Functional
def _twist_part(w):
    return 2.0 * w["w"].hess[0, 1] ** 2


@Functional
def _width_part(w):
    return w["w"].hess[1, 1] ** 2


# --------------------------------------------------------------------------- helpers

def _check_common(card: Strip, n_cells: int, element: str) -> tuple[int, str]:
    as_strip(card)
    n_cells = checks.integer_at_least("n_cells", n_cells, 2)
    return n_cells, checks.choice("element", element, ELEMENTS)


def _basis(card: Strip, n_cells: int, element: str) -> Basis:
    """Basis on the scaled centred rectangle, n_cells along the length."""
    card = as_strip(card)
    half_width = 0.5 * card.width / card.length
    n_y = max(1, round(n_cells * card.width / card.length))
    x = np.linspace(-0.5, 0.5, n_cells + 1)
    y = np.linspace(-half_width, half_width, n_y + 1)
    if element == "conforming":
        return Basis(MeshQuad.init_tensor(x, y), ElementQuadBFS(), intorder=8)
    return Basis(MeshTri.init_tensor(x, y), ElementTriMorley(), intorder=4)


def _edge_dofs(basis: Basis, axis: int, where: str, condition: str) -> np.ndarray:
    """DOFs fixed by ``condition`` on the edges normal to ``axis`` ('low', 'high', 'both')."""
    if condition == "free":
        return np.array([], dtype=int)
    bound = np.max(np.abs(basis.mesh.p[axis]))
    targets = {"low": (-bound,), "high": (bound,), "both": (-bound, bound)}[where]
    morley = isinstance(basis.elem, ElementTriMorley)
    if condition == "clamped":
        names = ["u", "u_n"] if morley else ["u", "u_x", "u_y", "u_xy"]
    else:  # simply supported: w = 0 and its tangential derivative
        names = ["u"] if morley else ["u", ("u_y", "u_x")[axis]]
    dofs = [basis.get_dofs(lambda p, t=t: np.isclose(p[axis], t)).all(names) for t in targets]
    return np.concatenate(dofs)


def _fixed_dofs(basis: Basis, x_edges: tuple[str, str], y_edges: str) -> np.ndarray:
    low, high = x_edges
    fixed = [_edge_dofs(basis, 0, "low", low), _edge_dofs(basis, 0, "high", high),
             _edge_dofs(basis, 1, "both", y_edges)]
    return np.unique(np.concatenate(fixed)).astype(int)


def _physical_mesh(basis: Basis, card: Strip) -> Mesh:
    card = as_strip(card)
    half_width = 0.5 * card.width / card.length
    return basis.mesh.translated((0.5, half_width)).scaled(card.length)


def _vertex_values(basis: Basis, vectors: np.ndarray) -> np.ndarray:
    values = vectors[basis.nodal_dofs[0]].T
    peak = values[np.arange(values.shape[0]), np.argmax(np.abs(values), axis=1)]
    return values / peak[:, None]


def classify_mode(fractions: np.ndarray) -> str:
    """Label a plate mode from its curvature shares.

    Rule: with the shares (e_xx, e_xy, e_yy) of int (w_xx^2 + 2 w_xy^2 + w_yy^2) dA, the mode
    is "bending-length" if e_xx >= 0.6 (curvature along the card's length), "twisting" if
    e_xy >= 0.6, "bending-width" if e_yy >= 0.6, otherwise "mixed".  A length-bending mode
    keeps about 1/(1 + nu^2) of the norm in e_xx (anticlastic curl), a pure twist w = x y all
    in e_xy.

    Parameters
    ----------
    fractions : array_like
        (e_xx, e_xy, e_yy), summing to 1.

    Returns
    -------
    str
        One of :data:`MODE_LABELS`.
    """
    fractions = np.asarray(fractions, dtype=float)
    best = int(np.argmax(fractions))
    return MODE_LABELS[best] if fractions[best] >= LABEL_THRESHOLD else MODE_LABELS[3]


def _curvature_fractions(basis: Basis, vectors: np.ndarray) -> np.ndarray:
    parts = []
    for vector in vectors.T:
        field = basis.interpolate(vector)
        parts.append([f.assemble(basis, w=field) for f in (_curvature_parts, _twist_part,
                                                            _width_part)])
    parts = np.array(parts)
    return parts / parts.sum(axis=1, keepdims=True)


def _largest_eigenpair(a: sp.spmatrix, b: sp.spmatrix) -> tuple[float, np.ndarray]:
    """Largest mu of a x = mu b x (b positive definite) and its x."""
    n = a.shape[0]
    if n <= _DENSE_LIMIT:
        values, vectors = scipy.linalg.eigh(a.toarray(), b.toarray(),
                                            subset_by_index=[n - 1, n - 1])
    else:
        values, vectors = spla.eigsh(a.tocsc(), k=1, M=b.tocsc(), which="LA")
    if values.size < 1:
        raise EigenSolveError("buckling eigen-solve returned no mode")
    return float(values[0]), vectors[:, 0]


# --------------------------------------------------------------------------- public API

def plate_frequencies(card: Strip, n_cells: int, support: str, count: int,
                      element: str = "conforming") -> PlateModes:
    """Natural frequencies and labelled modes of the card as a Kirchhoff plate.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (``length``, ``width``, ``thickness``, ``density``, ``poisson_ratio``,
        ``plate_rigidity``).
    n_cells : int
        Cells along the length, >= 2; the width gets round(n_cells W / L) (square cells).
        Morley splits each cell into two triangles.
    support : {"free", "clamped-free", "pinned", "simply-supported"}
        Free plate; clamped on the short edge x = 0 (length W) with the rest free; simply
        supported on both short edges with the long sides free (the plate counterpart of
        the pinned-pinned beam); or all four edges simply supported.
    count : int
        Elastic modes wanted (the 3 rigid modes of the free plate are dropped).
    element : {"conforming", "morley"}
        BFS (upper bounds) or Morley (lower bounds).

    Returns
    -------
    PlateModes
        Frequencies (Hz), labels and mode shapes.

    Raises
    ------
    EigenSolveError
        If the mesh cannot supply ``count`` modes.
    """
    card = as_strip(card)
    n_cells, element = _check_common(card, n_cells, element)
    support = checks.choice("support", support, SUPPORTS)
    count = checks.integer_at_least("count", count, 1)
    basis = _basis(card, n_cells, element)
    edges = {"free": (("free", "free"), "free"),
             "clamped-free": (("clamped", "free"), "free"),
             "pinned": (("simply-supported",) * 2, "free"),
             "simply-supported": (("simply-supported",) * 2, "simply-supported")}[support]
    free = basis.complement_dofs(_fixed_dofs(basis, *edges))
    stiffness = _bending_form(card.poisson_ratio).assemble(basis)[free][:, free]
    mass = _mass.assemble(basis)[free][:, free]
    values, vectors = lowest_modes(stiffness, mass, count, 3 if support == "free" else 0)
    full = np.zeros((basis.N, count))
    full[free] = vectors
    fractions = _curvature_fractions(basis, full)
    rate = card.plate_rigidity / (card.density * card.thickness * card.length**4)
    return PlateModes(frequencies=np.sqrt(values * rate) / (2.0 * math.pi),
                      labels=tuple(classify_mode(f) for f in fractions),
                      curvature_fractions=fractions, mesh=_physical_mesh(basis, card),
                      shapes=_vertex_values(basis, full), support=support, element=element)


def plate_buckling(card: Strip, n_cells: int, loaded_edges: str = "simply-supported",
                   sides: str = "free", element: str = "conforming") -> PlateBuckling:
    """Linear buckling of the card compressed uniformly on its short edges x = 0, L.

    Solves K x = N K_G x with K_G = int w_x v_x dA as the largest mu of K_G x = mu K x,
    N_cr = 1 / mu (per unit width of the loaded edge).  With free sides and simply supported
    loaded edges N_cr L^2 / (pi^2 D) lies between 1 - nu^2 (a beam of stiffness E I) and 1
    (cylindrical bending); it is about 0.940 for the poker card.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card.
    n_cells : int
        Cells along the length, >= 2.
    loaded_edges : {"simply-supported", "clamped"}
        Condition of the two short edges.
    sides : {"free", "simply-supported"}
        Condition of the two long edges y = 0, W.
    element : {"conforming", "morley"}
        Discretisation.

    Returns
    -------
    PlateBuckling
        Total critical load (N), load per width (N/m) and mode.
    """
    card = as_strip(card)
    n_cells, element = _check_common(card, n_cells, element)
    loaded_edges = checks.choice("loaded_edges", loaded_edges, LOADED_EDGES)
    sides = checks.choice("sides", sides, SIDES)
    basis = _basis(card, n_cells, element)
    free = basis.complement_dofs(_fixed_dofs(basis, (loaded_edges,) * 2, sides))
    stiffness = _bending_form(card.poisson_ratio).assemble(basis)[free][:, free]
    geometric = _geometric_x.assemble(basis)[free][:, free]
    mu, vector = _largest_eigenpair(geometric, stiffness)
    if mu <= 0.0:
        raise EigenSolveError("geometric stiffness has no positive eigenvalue")
    per_width = card.plate_rigidity / card.length**2 / mu
    full = np.zeros(basis.N)
    full[free] = vector
    return PlateBuckling(load=per_width * card.width, load_per_width=per_width,
                         mesh=_physical_mesh(basis, card),
                         shape=_vertex_values(basis, full[:, None])[0])


def plate_buckling_load(card: Strip, n_cells: int, loaded_edges: str = "simply-supported",
                        sides: str = "free", element: str = "conforming") -> float:
    """Total critical compressive load N_cr W of the plate, N.

    See :func:`plate_buckling` for the parameters.
    """
    card = as_strip(card)
    return plate_buckling(card, n_cells, loaded_edges, sides, element).load
