"""Nonlinear pinned-pinned elastica on scikit-fem, independent of the elliptic closed form.

Angle formulation (Euler 1744; Antman 2005, *Nonlinear Problems of Elasticity*, ch. 4): the
inextensible card of length L is described by its slope theta(s), x' = cos theta,
y' = sin theta.  Pinned ends carry no moment, so theta' = 0 there (natural conditions), and
the end positions (0, 0) and (d, 0), d = end_ratio L, become the constraints

    int cos(theta) ds = d,    int sin(theta) ds = 0,

whose Lagrange multipliers are the end forces: the compressive axial force P and a
transverse force Q (zero by symmetry, kept so that the rigid rotation is fixed).  The
stationarity of  EI/2 int theta'^2 + P (int cos theta - d) + Q int sin theta  gives

    int EI theta' v' - P sin(theta) v + Q cos(theta) v ds = 0   for all v,

discretised with ElementLineP2 on s/L in [0, 1] (EI = 1 there; P = p EI/L^2, U = u EI/L) and
solved by Newton's method with continuation in end_ratio from 0.999 down to the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, ElementLineP2, Functional, LinearForm, MeshLine

from . import _checks as checks
from .strip import Strip, as_strip



class ConvergenceError(RuntimeError):
    """The elastica's Newton continuation failed (reference_fem's own: it imports nothing of
    debspring). ``residual``: infinity norm of the last residual (dimensionless)."""

    def __init__(self, message: str, *, residual: float = math.nan) -> None:
        super().__init__(f"{message} (residual={residual:.3g})")
        self.residual = residual


_START_RATIO = 0.999
_FIRST_STEP = 0.05
_MIN_STEP = 1e-4


@dataclass(frozen=True)
class ElasticaResult:
    """Equilibrium of the pinned-pinned elastica.

    Attributes
    ----------
    positions : numpy.ndarray
        Node positions, shape (n_elements + 1, 2), m; node 0 at the origin, the far end at
        (end_ratio L, 0), bowing towards +y.
    arclength : numpy.ndarray
        Arclength of the nodes, m.
    angle : numpy.ndarray
        Slope theta at the nodes, rad.
    axial_force : float
        Compressive end force P, N.
    transverse_force : float
        Transverse end force Q, N (zero for the symmetric elastica up to solver precision).
    bending_energy : float
        EI/2 int theta'^2 ds, J.
    mid_deflection : float
        y at s = L/2, m.
    end_rotation : float
        theta(0), rad.
    """

    positions: np.ndarray
    arclength: np.ndarray
    angle: np.ndarray
    axial_force: float
    transverse_force: float
    bending_energy: float
    mid_deflection: float
    end_rotation: float


# --------------------------------------------------------------------------- forms

@BilinearForm
def _tangent(u, v, w):
    th = w["th"]
    return (u.grad[0] * v.grad[0]
            - (w["p"] * np.cos(th) + w["q"] * np.sin(th)) * u * v)


@LinearForm
def _residual(v, w):
    th = w["th"]
    return th.grad[0] * v.grad[0] - w["p"] * np.sin(th) * v + w["q"] * np.cos(th) * v


@LinearForm
def _sin_v(v, w):
    return np.sin(w["th"]) * v


@LinearForm
def _cos_v(v, w):
    return np.cos(w["th"]) * v


@Functional
def _energy(w):
    return 0.5 * w["th"].grad[0] ** 2


# --------------------------------------------------------------------------- Newton

def _newton(basis: Basis, state: np.ndarray, ratio: float, max_iterations: int,
            tolerance: float) -> tuple[np.ndarray, float]:
    """Newton's method on (theta, p, q); returns the state and the final residual norm."""
    n = basis.N
    residual_norm = math.inf
    for _ in range(max_iterations):
        theta, p, q = state[:n], state[n], state[n + 1]
        fields = dict(th=basis.interpolate(theta), p=p, q=q)
        sin_v, cos_v = _sin_v.assemble(basis, **fields), _cos_v.assemble(basis, **fields)
        residual = np.concatenate([_residual.assemble(basis, **fields),
                                   [cos_v.sum() - ratio, sin_v.sum()]])
        jacobian = sp.bmat([[_tangent.assemble(basis, **fields), -sin_v[:, None],
                             cos_v[:, None]],
                            [-sin_v[None, :], None, None],
                            [cos_v[None, :], None, None]], format="csc")
        step = spla.spsolve(jacobian, -residual)
        if not np.all(np.isfinite(step)):
            break
        state = state + step
        residual_norm = float(np.max(np.abs(residual)))
        if np.max(np.abs(step)) < tolerance and residual_norm < 1e3 * tolerance:
            return state, residual_norm
    raise ConvergenceError(f"elastica Newton did not converge at end_ratio={ratio:.6g} in "
                           f"{max_iterations} iterations", residual=residual_norm)


def _initial_state(basis: Basis, ratio: float) -> np.ndarray:
    # Small-amplitude first mode theta = a cos(pi s): its shortening int theta^2/2 = a^2/4
    # fixes a; the load starts at the Euler value.
    s = basis.doflocs[0]
    amplitude = 2.0 * math.sqrt(1.0 - ratio)
    return np.concatenate([amplitude * np.cos(math.pi * s), [math.pi**2, 0.0]])


def _continuation(basis: Basis, target: float, max_iterations: int,
                  tolerance: float) -> np.ndarray:
    ratio = max(target, _START_RATIO)
    state = _newton(basis, _initial_state(basis, ratio), ratio, max_iterations, tolerance)[0]
    step = _FIRST_STEP
    while ratio > target:
        trial = max(target, ratio - step)
        try:
            state = _newton(basis, state, trial, max_iterations, tolerance)[0]
        except ConvergenceError as error:
            step /= 2.0
            if step < _MIN_STEP:
                raise ConvergenceError(f"elastica continuation stalled at end_ratio="
                                       f"{ratio:.6g} on the way to {target:.6g}",
                                       residual=error.residual) from error
            continue
        ratio = trial
    return state


# --------------------------------------------------------------------------- geometry

def _element_integrals(basis: Basis, theta: np.ndarray) -> np.ndarray:
    """int cos, int sin of theta over each element, ordered along s; shape (n_elements, 2)."""
    th = np.asarray(basis.interpolate(theta))
    parts = np.column_stack([(np.cos(th) * basis.dx).sum(axis=1),
                             (np.sin(th) * basis.dx).sum(axis=1)])
    return parts[np.argsort(basis.mesh.p[0, basis.mesh.t[0]])]


def _height_at(basis: Basis, theta: np.ndarray, s: float, nodes: np.ndarray,
               heights: np.ndarray) -> float:
    """y at scaled arclength s: nodal height plus a 5-point Gauss integral to s."""
    k = int(np.searchsorted(nodes, s, side="right") - 1)
    k = min(k, nodes.size - 2)
    if math.isclose(nodes[k], s, abs_tol=1e-14):
        return float(heights[k])
    points, weights = np.polynomial.legendre.leggauss(5)
    a, b = nodes[k], s
    sample = 0.5 * (b - a) * points + 0.5 * (a + b)
    th = basis.interpolator(theta)(sample[None, :])
    return float(heights[k] + 0.5 * (b - a) * np.dot(weights, np.sin(th)))


# --------------------------------------------------------------------------- public API

def elastica(card: Strip, end_ratio: float, n_elements: int = 64, *, max_iterations: int = 25,
             tolerance: float = 1e-12) -> ElasticaResult:
    """Pinned-pinned elastica of the card with chord ``end_ratio * L``.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (``EI``, ``length``).
    end_ratio : float
        Chord over length, in (0, 1).
    n_elements : int
        Uniform ElementLineP2 elements, >= 2.
    max_iterations : int
        Newton iterations per continuation step, >= 1.
    tolerance : float
        Newton step tolerance on the scaled unknowns (theta in rad, p = P L^2/EI).

    Returns
    -------
    ElasticaResult
        Shape, axial force (N), bending energy (J) and more.

    Raises
    ------
    reference_fem.elastica.ConvergenceError
        If Newton fails even with the smallest continuation step, or the solution left the
        first (+y) mode.
    """
    card = as_strip(card)
    ratio = checks.in_open_interval("end_ratio", end_ratio, 0.0, 1.0)
    n_elements = checks.integer_at_least("n_elements", n_elements, 2)
    max_iterations = checks.integer_at_least("max_iterations", max_iterations, 1)
    tolerance = checks.positive("tolerance", tolerance)
    nodes = np.linspace(0.0, 1.0, n_elements + 1)
    basis = Basis(MeshLine(nodes), ElementLineP2(), intorder=8)
    state = _continuation(basis, ratio, max_iterations, tolerance)
    theta, p, q = state[:basis.N], state[basis.N], state[basis.N + 1]
    nodal_theta = theta[basis.nodal_dofs[0]]
    if nodal_theta[0] <= 0.0 or np.any(np.diff(nodal_theta) > 1e-9):
        raise ConvergenceError(f"elastica left the first mode at end_ratio={ratio:.6g}")
    positions = np.vstack([[0.0, 0.0], np.cumsum(_element_integrals(basis, theta), axis=0)])
    length = card.length
    scale = card.EI / length**2
    return ElasticaResult(
        positions=positions * length, arclength=nodes * length, angle=nodal_theta,
        axial_force=float(p * scale), transverse_force=float(q * scale),
        bending_energy=float(_energy.assemble(basis, th=basis.interpolate(theta))
                             * card.EI / length),
        mid_deflection=_height_at(basis, theta, 0.5, nodes, positions[:, 1]) * length,
        end_rotation=float(nodal_theta[0]))
