"""Static equilibria of the discrete beam: the buckled card and the loaded cantilever.

Equilibrium solves S (grad U - F) = 0 on the free directions with the constrained
positions held, by Newton with a line search on the residual norm. The residual norm,
not the energy, is the merit function, so the saddle-type equilibria of a buckled
column are found as readily as minima (Nocedal & Wright 2006, sec. 11.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from . import checks, energies
from .banded import DIAGONAL_ROW, HALF_BANDWIDTH
from .beam import DiscreteBeam
from .card import Card
from .constraints import Constraints
from .errors import ConvergenceError
from .newton import NewtonOptions

Array = NDArray[np.float64]
EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A static equilibrium.

    Attributes
    ----------
    beam : DiscreteBeam
        The discretisation it belongs to.
    positions : (N, 2) array
        Node positions, m.
    axial_force : float
        Compressive end load, N (positive in compression).
    bending_energy, stretching_energy : float
        Elastic energies, J.
    reaction : (N, 2) array
        Forces the supports exert on the nodes, N.
    """

    beam: DiscreteBeam
    positions: Array
    axial_force: float
    bending_energy: float
    stretching_energy: float
    reaction: Array

    @property
    def elastic_energy(self) -> float:
        """Bending plus stretching energy, J."""
        return self.bending_energy + self.stretching_energy


def solve_static(beam: DiscreteBeam, guess: Array, constraints: Constraints,
                 load: Array | None = None, options: NewtonOptions | None = None) -> Array:
    """Equilibrium positions (N, 2) in m: the local minimum of the potential energy
    U(q) - F.q reached from ``guess``.

    Constrained nodes stay where ``guess`` puts them (only ``constraints.projector``
    is used); ``load`` is a dead load (N, 2) in N. Newton's direction comes from the
    projected Hessian S H S, shifted until its banded Cholesky factorisation exists
    (modified Newton, Nocedal & Wright 2006, sec. 3.4), with an Armijo line search on
    the potential, so the solve descends to a stable equilibrium instead of the saddle
    of the straight column.

    Raises
    ------
    ConvergenceError
        When Newton does not reach the force tolerance.
    """
    options = options or NewtonOptions(rtol=1e-10, max_iterations=100)
    s = constraints.projector
    q = np.array(guess, float)
    f_ext = np.zeros_like(q) if load is None else np.asarray(load, float)
    p_diag = np.einsum("naa->na", np.eye(2) - s).ravel()  # 1 on held DOFs (fix constraints)
    scale = max(beam.card.EI / beam.length**2, float(np.max(np.abs(f_ext))))
    floor = 16.0 * EPS * beam.card.EA * beam.length / beam.rest_lengths.min()
    tol = options.rtol * scale + floor
    norm = np.inf
    for _ in range(options.max_iterations):
        el = beam.evaluate(q)
        g = np.einsum("nab,nb->na", s, el.gradient.reshape(-1, 2) - f_ext).ravel()
        norm = float(np.max(np.abs(g)))
        if not np.isfinite(norm):
            break
        if norm <= tol:
            return q
        dq = _descent_direction(beam, el, s, p_diag, g)
        q, moved = _armijo(beam, q, dq.reshape(-1, 2), g, f_ext, el.energy)
        if np.max(np.abs(dq)) <= 1e-13 * beam.length and norm <= 100.0 * tol:
            return q
    raise ConvergenceError("static equilibrium did not converge", residual=norm)


def _descent_direction(beam: DiscreteBeam, el, s: Array, p_diag: Array, g: Array) -> Array:
    """-(S H S + P + mu I)^-1 g with the smallest shift mu that makes it positive definite."""
    layout = beam.layout
    hs, hb = layout.row_weight(el.stretch_hess, el.bend_hess, s)
    hs, hb = layout.row_weight(hs.transpose(0, 2, 1), hb.transpose(0, 2, 1), s)
    ab = layout.hessian(hs, hb)
    k_ref = float(np.max(np.abs(ab[DIAGONAL_ROW])))
    ab[DIAGONAL_ROW] += p_diag * k_ref  # held DOFs: a decoupled stiff identity
    upper = ab[DIAGONAL_ROW - HALF_BANDWIDTH: DIAGONAL_ROW + 1]  # solveh_banded's upper form
    mu = 0.0
    for _ in range(60):
        try:
            shifted = upper.copy()
            shifted[HALF_BANDWIDTH] += mu
            return -scipy.linalg.solveh_banded(shifted, g, check_finite=False)
        except np.linalg.LinAlgError:
            mu = max(2.0 * mu, 1e-8 * k_ref)
    raise ConvergenceError("no positive definite shift of the Hessian found")


def _armijo(beam: DiscreteBeam, q: Array, dq: Array, g: Array, f_ext: Array,
            energy: float) -> tuple[Array, bool]:
    """Backtrack until the potential falls by the Armijo amount, allowing round-off."""
    pi0 = energy - float(np.sum(f_ext * q))
    slope = float(g @ dq.ravel())
    slack = 64.0 * EPS * (abs(energy) + abs(float(np.sum(f_ext * q))))
    alpha = 1.0
    for _ in range(30):
        trial = q + alpha * dq
        pi = beam.energy(trial) - float(np.sum(f_ext * trial))
        if pi <= pi0 + 1e-4 * alpha * slope + slack:
            return trial, True
        alpha *= 0.5
    return q, False


def _equilibrium(beam: DiscreteBeam, q: Array, constraints: Constraints, load: Array | None,
                 axial_node: int) -> Equilibrium:
    el = beam.evaluate(q, hessian=False)
    g = el.gradient.reshape(-1, 2) - (0.0 if load is None else load)
    reaction = g - np.einsum("nab,nb->na", constraints.projector, g)
    # the support at `axial_node` pushes the beam toward -x when it is compressed
    return Equilibrium(beam, q, float(-reaction[axial_node, 0]), el.bend_energy,
                       el.stretch_energy, reaction)


def buckle(card: Card, n_nodes: int, end_ratio: float, natural_curvature: float = 0.0,
           curvature_measure: str = energies.DEFAULT_CURVATURE) -> Equilibrium:
    """The pinned-pinned card compressed to chord ``end_ratio * card.length``.

    Node 0 is held at the origin and node N-1 at (end_ratio L, 0), both free to rotate;
    the first buckling mode bows toward +y.

    Parameters
    ----------
    card : Card
    n_nodes : int
        Number of nodes, >= 3.
    end_ratio : float
        Chord over length, in (0, 1).
    natural_curvature : float
        Natural curvature of a pre-bent card, 1/m.
    curvature_measure : {"tangent", "angle", "sine"}
        Discrete curvature, see :class:`~debspring.beam.DiscreteBeam`.

    Returns
    -------
    Equilibrium
    """
    n_nodes = checks.integer_at_least("n_nodes", n_nodes, 3)
    end_ratio = checks.in_open_interval("end_ratio", end_ratio, 0.0, 1.0)
    beam = DiscreteBeam.uniform(card, n_nodes, natural_curvature=natural_curvature,
                                curvature_measure=curvature_measure)
    constraints = Constraints(n_nodes).fix([0, n_nodes - 1])
    q = solve_static(beam, _first_mode_guess(beam, end_ratio), constraints)
    return _equilibrium(beam, q, constraints, None, n_nodes - 1)


def _first_mode_guess(beam: DiscreteBeam, end_ratio: float) -> Array:
    """An inextensible bow with the first-mode tangent angle theta0 cos(pi s / L), theta0
    chosen so the chord is end_ratio * L: close to the elastica, bowing toward +y."""
    s_mid = 0.5 * (beam.arclength[1:] + beam.arclength[:-1])
    dl = beam.rest_lengths

    def chord(theta0: float) -> float:
        return float(np.sum(dl * np.cos(theta0 * np.cos(np.pi * s_mid / beam.length))))

    theta0 = scipy.optimize.brentq(lambda a: chord(a) - end_ratio * beam.length, 0.0, 2.4)
    theta = theta0 * np.cos(np.pi * s_mid / beam.length)
    steps = dl[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    q = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
    q[-1] = (end_ratio * beam.length, 0.0)  # exact support position (round-off only)
    return q


def cantilever(card: Card, n_nodes: int, tip_force: ArrayLike, load_steps: int = 8) -> Equilibrium:
    """A cantilever clamped at the origin along +x under a dead tip load.

    The clamp holds nodes 0 and 1, placed at -dl/2 and +dl/2 so the clamp section lies at
    the origin, mid-edge, and the free length from it to the last node is ``card.length``
    (dl = L / (N - 1.5)); this puts the clamp where the discrete bending energy starts
    and keeps the error O(dl^2).

    Parameters
    ----------
    card : Card
    n_nodes : int
        Number of nodes, >= 3.
    tip_force : (fx, fy)
        Dead load on the last node, N.
    load_steps : int
        Load continuation steps for large deflections.
    """
    n_nodes = checks.integer_at_least("n_nodes", n_nodes, 3)
    force = np.asarray(tip_force, float)
    if force.shape != (2,) or not np.all(np.isfinite(force)):
        raise ValueError(f"tip_force must be a finite pair (fx, fy) in N, got {tip_force!r}")
    load_steps = checks.integer_at_least("load_steps", load_steps, 1)
    beam = clamped_beam(card, n_nodes)
    constraints = Constraints(n_nodes).fix([0, 1])
    q = beam.straight(origin=(-0.5 * beam.rest_lengths[0], 0.0))
    load = np.zeros((n_nodes, 2))
    for lam in np.linspace(0.0, 1.0, load_steps + 1)[1:]:
        load[-1] = lam * force
        q = solve_static(beam, q, constraints, load)
    return _equilibrium(beam, q, constraints, load, 0)


def clamped_beam(card: Card, n_nodes: int) -> DiscreteBeam:
    """The discretisation of a clamped-free card: free length L beyond the mid-point of
    the first (clamped) edge."""
    return DiscreteBeam.uniform(card, n_nodes, length=card.length * (n_nodes - 1) / (n_nodes - 1.5))
