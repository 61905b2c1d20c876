"""The discrete elastic beam: a card as a planar chain of nodes.

Positions are (N, 2) arrays in m; the flat DOF vector is (x0, y0, x1, y1, ...).
Masses are lumped on the nodes by Voronoi length (half an edge at each end), as in
discrete elastic rods (Bergou et al. 2008, sec. 4).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import checks, energies, kernels
from .banded import ChainLayout
from .card import Card

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ElasticState:
    """Elastic energies, forces and element Hessians of one configuration.

    ``stretch_energy`` and ``bend_energy`` in J; ``gradient`` (2N,) in N;
    ``stretch_hess`` (N-1, 4, 4) and ``bend_hess`` (N-2, 6, 6) in N/m.
    """

    stretch_energy: float
    bend_energy: float
    gradient: Array
    stretch_hess: Array | None
    bend_hess: Array | None

    @property
    def energy(self) -> float:
        """Total elastic energy, J."""
        return self.stretch_energy + self.bend_energy


@dataclass(frozen=True)
class ElementTerms:
    """Per-element energies (J), gradients (N) and Hessians (N/m) of stretching (edges,
    4 DOFs) and bending (interior nodes, 6 DOFs); Hessians may be None."""

    stretch_energy: Array
    stretch_grad: Array
    stretch_hess: Array | None
    bend_energy: Array
    bend_grad: Array
    bend_hess: Array | None


@dataclass(frozen=True, eq=False)
class DiscreteBeam:
    """A card discretised into a chain of nodes.

    Parameters
    ----------
    card : Card
        Geometry and material.
    rest_lengths : (N-1,) array
        Undeformed edge lengths, m.
    natural_curvature : (N-2,) array
        Natural integrated curvature kappa(phi0) of each interior node (-); zero for a
        flat card. Use :meth:`uniform` with ``natural_curvature`` in 1/m to build one.
    curvature_measure : {"tangent", "angle", "sine"}
        Discrete curvature of a turning angle phi: 2 tan(phi/2) of discrete elastic rods
        (default), phi itself (the Hencky chain) or 2 sin(phi/2); see
        :func:`debspring.energies.curvature_of_angle`.
    """

    card: Card
    rest_lengths: Array
    natural_curvature: Array
    curvature_measure: str = energies.DEFAULT_CURVATURE
    layout: ChainLayout = field(init=False, repr=False)
    #: DOFs per node (the plate model has 3).
    dim: ClassVar[int] = 2

    def __post_init__(self) -> None:
        n = len(self.rest_lengths) + 1
        checks.integer_at_least("n_nodes", n, 3)
        checks.choice("curvature_measure", self.curvature_measure, energies.CURVATURE_MEASURES)
        object.__setattr__(self, "layout", ChainLayout(n))
        object.__setattr__(self, "_voronoi_interior",
                           0.5 * (self.rest_lengths[:-1] + self.rest_lengths[1:]))

    @classmethod
    def uniform(cls, card: Card, n_nodes: int, length: float | None = None,
                natural_curvature: float | ArrayLike = 0.0,
                curvature_measure: str = energies.DEFAULT_CURVATURE) -> "DiscreteBeam":
        """Equal edges spanning ``length`` (default ``card.length``), m.

        ``natural_curvature`` is a curvature in 1/m (scalar or one per interior node);
        for edges of length l it becomes a turning angle phi0 = kappa l, the exact angle
        between the chords of a circular arc of that curvature.
        """
        n_nodes = checks.integer_at_least("n_nodes", n_nodes, 3)
        length = card.length if length is None else checks.positive("length", length)
        dl = length / (n_nodes - 1)
        rest = np.full(n_nodes - 1, dl)
        kappa = np.broadcast_to(np.asarray(natural_curvature, float), (n_nodes - 2,))
        if not np.all(np.isfinite(kappa)) or np.any(np.abs(kappa * dl) >= np.pi):
            raise ValueError("natural_curvature must be finite with |kappa| * dl < pi, "
                             f"got max |kappa| = {np.max(np.abs(kappa)):g} 1/m at dl = {dl:g} m")
        checks.choice("curvature_measure", curvature_measure, energies.CURVATURE_MEASURES)
        natural = energies.curvature_of_angle(kappa * dl, curvature_measure)[0]
        return cls(card, rest, natural, curvature_measure)

    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return len(self.rest_lengths) + 1

    @property
    def length(self) -> float:
        """Undeformed arclength, m."""
        return float(self.rest_lengths.sum())

    @property
    def arclength(self) -> Array:
        """Undeformed arclength of each node from node 0, m."""
        return np.concatenate([[0.0], np.cumsum(self.rest_lengths)])

    @property
    def voronoi_lengths(self) -> Array:
        """Undeformed Voronoi length of each node (half of each adjacent edge), m."""
        v = np.zeros(self.n_nodes)
        v[:-1] += 0.5 * self.rest_lengths
        v[1:] += 0.5 * self.rest_lengths
        return v

    @property
    def masses(self) -> Array:
        """Lumped node masses rho A l_voronoi, kg."""
        return self.card.linear_density * self.voronoi_lengths

    @property
    def round_off_force(self) -> float:
        """Round-off floor of the stiff axial force, N: 64 eps EA L / l_min."""
        return 64.0 * np.finfo(float).eps * self.card.EA * self.length / self.rest_lengths.min()

    def discrete_gradient(self, q0: Array) -> Callable[[Array, bool], ElasticState]:
        """The energy-conserving forces from ``q0`` (N, 2): a function (q1, hessian) ->
        ElasticState (:func:`debspring.discrete_gradient.midpoint_forces`)."""
        from .discrete_gradient import midpoint_forces  # that module builds on this one
        terms0 = self.elements(q0, False)
        u0 = (terms0.stretch_energy, terms0.bend_energy)
        return lambda q1, hessian: midpoint_forces(self, q0, q1, u0, hessian)

    def straight(self, origin: ArrayLike = (0.0, 0.0), angle: float = 0.0) -> Array:
        """Node positions (N, 2) of the straight card from ``origin`` at ``angle`` (rad), m."""
        s = self.arclength
        direction = np.array([np.cos(angle), np.sin(angle)])
        return np.asarray(origin, float) + s[:, None] * direction

    def elements(self, positions: Array, hessian: bool = True) -> ElementTerms:
        """Per-element energies, gradients and (optionally) Hessians at ``positions`` (N, 2)."""
        q = np.asarray(positions, float).reshape(-1, 2)
        edges = q[1:] - q[:-1]
        es, gs, hs = kernels.stretch(edges, self.rest_lengths, self.card.EA, hessian)
        eb, gb, hb = kernels.bend(edges, self._voronoi_interior, self.card.EI,
                                  self.natural_curvature, self.curvature_measure, hessian)
        return ElementTerms(es, gs, hs, eb, gb, hb)

    def evaluate(self, positions: Array, hessian: bool = True) -> ElasticState:
        """Energies, gradient and (optionally) element Hessians at ``positions`` (N, 2), m."""
        return self.assemble(self.elements(positions, hessian))

    def assemble(self, terms: ElementTerms) -> ElasticState:
        """Sum element terms into the beam's energies and global gradient."""
        grad = self.layout.gradient(terms.stretch_grad, terms.bend_grad)
        return ElasticState(float(terms.stretch_energy.sum()), float(terms.bend_energy.sum()),
                            grad, terms.stretch_hess, terms.bend_hess)

    def energy(self, positions: Array) -> float:
        """Total elastic energy at ``positions`` (N, 2), J."""
        return self.evaluate(positions, hessian=False).energy

    def curvature(self, positions: Array) -> Array:
        """Pointwise curvature kappa / l_voronoi of each interior node, 1/m."""
        q = np.asarray(positions, float)
        e = q[1:] - q[:-1]
        lv = 0.5 * (self.rest_lengths[:-1] + self.rest_lengths[1:])
        return energies.curvature(e[:-1], e[1:], self.curvature_measure) / lv
