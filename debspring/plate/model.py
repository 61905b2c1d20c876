"""The plate model: a card as a 3-D triangle mesh behind the beam's integrators.

:class:`PlateModel` offers what :class:`debspring.system.System` and the implicit
schemes of :mod:`debspring.integrators` ask of a model (the beam offers the same):
``dim``, ``n_nodes``, lumped ``masses``, ``evaluate(q, hessian)`` (energies, gradient,
Hessian), ``energy(q)``, ``discrete_gradient(q0)`` for the energy-conserving scheme,
``round_off_force`` and a ``layout`` whose ``step_matrix`` assembles the Newton Jacobian
M + gh S (beta h K - dF) of a step. The beam's layout keeps LAPACK band storage; the
plate's is a ``scipy.sparse`` matrix, with the mass-modification projectors S_i as 3x3
node blocks (Baraff & Witkin 1998, sec. 5), solved by sparse LU in
:func:`debspring.newton.solve`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..card import Card
from .bending import Bending
from .membrane import Membrane
from .mesh import PlateMesh

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlateState:
    """Energies (J), gradient (3N,) in N and sparse Hessian (3N, 3N) in N/m or None.

    ``stretch_energy`` is the membrane energy, named as the beam's."""

    stretch_energy: float
    bend_energy: float
    gradient: Array
    hessian: sp.csr_matrix | None

    @property
    def energy(self) -> float:
        """Total elastic energy, J."""
        return self.stretch_energy + self.bend_energy


def block_diagonal(blocks: Array, nodes: NDArray[np.int64], n_nodes: int) -> sp.csr_matrix:
    """Sparse (3N, 3N) matrix with the 3x3 ``blocks`` (K, 3, 3) on the given nodes."""
    dim = blocks.shape[1]
    rows = (dim * nodes[:, None, None] + np.arange(dim)[None, :, None]).repeat(dim, 2)
    cols = (dim * nodes[:, None, None] + np.arange(dim)[None, None, :]).repeat(dim, 1)
    return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())),
                         shape=(dim * n_nodes,) * 2)


class SparseLayout:
    """Assembly of the step Jacobians of a model with sparse Hessians."""

    def __init__(self, n_nodes: int, dim: int = 3) -> None:
        self.n_nodes, self.dim, self.n_dofs = n_nodes, dim, dim * n_nodes

    def step_matrix(self, c: float, elastic: PlateState, blocks: Array | None,
                    held: NDArray[np.int64], s_held: Array, dof_masses: Array,
                    coulomb: NDArray[np.int64], c_blocks: Array) -> sp.csc_matrix:
        """M + S (c K + blocks) - C M on Coulomb nodes: the Jacobian of
        :class:`debspring.integrators.StepProblem` in sparse form.

        Parameters
        ----------
        c : float
            gh beta h, s^2 (the weight of the elastic Hessian).
        elastic : PlateState
            With its Hessian, N/m.
        blocks : (N, 3, 3) array or None
            -gh (beta h dF/dq + theta dF/dv) of the external forces, kg.
        held, s_held : (K,) int and (K, 3, 3)
            Constrained nodes and their projectors (S - C on Coulomb nodes).
        dof_masses : (3N,) array
            kg.
        coulomb, c_blocks : (J,) int and (J, 3, 3)
            Nodes that slide with Coulomb friction and their C m blocks, kg.
        """
        n = self.n_nodes
        jac = c * elastic.hessian
        if blocks is not None:
            jac = jac + block_diagonal(np.asarray(np.broadcast_to(blocks, (n, 3, 3))),
                                       np.arange(n), n)
        if len(held):
            keep = np.ones(n, bool)
            keep[held] = False
            free = np.flatnonzero(keep)
            eye = np.broadcast_to(np.eye(self.dim), (len(free), self.dim, self.dim))
            proj = block_diagonal(np.concatenate([eye, s_held]), np.concatenate([free, held]), n)
            jac = proj @ jac
        jac = jac + sp.diags(dof_masses)
        if len(coulomb):
            jac = jac - block_diagonal(c_blocks, coulomb, n)
        return jac.tocsc()


class PlateModel:
    """The card as a plate of ``nx`` by ``ny`` nodes: membrane plus bending.

    Parameters
    ----------
    card : Card
        Geometry and material (E, nu, rho, h; D = ``card.plate_rigidity``).
    nx, ny : int
        Nodes along the length and across the width, each >= 3.
    clamped_edges : array of int, optional
        Boundary edges held by a clamp (see :class:`~debspring.plate.bending.Bending`).
    """

    dim = 3

    def __init__(self, card: Card, nx: int, ny: int,
                 clamped_edges: NDArray[np.int64] | None = None) -> None:
        if not isinstance(card, Card):
            raise ValueError(f"card must be a debspring.Card, got {card!r}")
        self.card = card
        self.mesh = PlateMesh(card.length, card.width, nx, ny)
        self.membrane = Membrane(self.mesh, card.youngs_modulus, card.poisson_ratio,
                                 card.thickness)
        self.bending = Bending(self.mesh, card.plate_rigidity, card.poisson_ratio, clamped_edges)
        self.n_nodes = self.mesh.n_nodes
        self.masses = card.density * card.thickness * self.mesh.lumped_areas()
        self.layout = SparseLayout(self.n_nodes, self.dim)
        self.length = card.length
        dx, dy = self.mesh.spacing
        # 64 eps times the membrane force of a node row, E h max(L, W), and the ratio of
        # positions to edge lengths through which round-off enters the strain
        self.round_off_force = (64.0 * np.finfo(float).eps * card.youngs_modulus
                                * card.thickness * max(card.length, card.width)
                                * max(dx, dy) / min(dx, dy))
        self._membrane_dofs = self.membrane.dofs

    def _sum_membrane(self, grads: Array, hess: Array | None
                      ) -> tuple[Array, sp.csr_matrix | None]:
        dofs = self._membrane_dofs
        n = 3 * self.n_nodes
        g = np.bincount(dofs.ravel(), grads.ravel(), minlength=n)
        if hess is None:
            return g, None
        rows = np.broadcast_to(dofs[:, :, None], hess.shape).ravel()
        cols = np.broadcast_to(dofs[:, None, :], hess.shape).ravel()
        return g, sp.csr_matrix((hess.ravel(), (rows, cols)), shape=(n, n))

    def evaluate(self, positions: Array, hessian: bool = True) -> PlateState:
        """Energies, gradient and (optionally) Hessian at ``positions`` (N, 3), m."""
        q = np.asarray(positions, float).reshape(-1, 3)
        em, gm, hm = self.membrane.evaluate(q, hessian)
        eb, gb, hb = self.bending.evaluate(q, hessian)
        g, h = self._sum_membrane(gm, hm)
        return PlateState(em, eb, g + gb, None if h is None else (h + hb).tocsr())

    def energy(self, positions: Array) -> float:
        """Total elastic energy at ``positions`` (N, 3), J."""
        q = np.asarray(positions, float).reshape(-1, 3)
        return float(self.membrane.energies(q).sum()) + self.bending.energy(q)

    def discrete_gradient(self, q0: Array) -> Callable[[Array, bool], PlateState]:
        """The energy-conserving forces from ``q0`` (N, 3): a function (q1, hessian) ->
        PlateState whose gradient G satisfies G . (q1 - q0) = U(q1) - U(q0) exactly
        (:meth:`Membrane.discrete_gradient`, :meth:`Bending.discrete_gradient`); its
        Hessian stands for twice the Jacobian d G / d q1, as the beam's does."""
        q0 = np.asarray(q0, float).reshape(-1, 3)
        m0 = self.bending.measures(q0)

        def at(q1: Array, hessian: bool) -> PlateState:
            q1 = np.asarray(q1, float).reshape(-1, 3)
            em, gm, jm = self.membrane.discrete_gradient(q0, q1, hessian)
            eb, gb, hb = self.bending.discrete_gradient(q0, q1, m0, hessian)
            g, h = self._sum_membrane(gm, None if jm is None else 2.0 * jm)
            return PlateState(em, eb, g + gb, None if h is None else (h + hb).tocsr())

        return at

    def flat(self, z: float = 0.0) -> Array:
        """Node positions (N, 3) of the flat card at height ``z``, m."""
        return self.mesh.flat(z)
