"""Constraints by mass modification (Baraff & Witkin 1998, "Large steps in cloth
simulation", sec. 5).

Each node carries a d x d projector S_i (d = 2 for the beam, 3 for the plate) onto the directions it may accelerate in: I for a
free node, I - n n^T for a node held along the unit normal n, 0 for a fixed node. The
modified inverse mass is W_i = S_i / m_i and the constrained velocity components are
prescribed: (I - S_i) v_i = (I - S_i) z_i. Solving with W in place of M^-1 satisfies
the constraint exactly inside the Newton solve instead of by a penalty.

A node held along n that slides on a surface with Coulomb friction carries the friction
force F = C R of its own constraint reaction R, C = mu sigma t n^T (sigma = +-1 the side
of the tangent t the friction pushes to): the friction is mu times the normal reaction
the solve itself finds, implicit in the step (Wriggers 2006, "Computational Contact
Mechanics", sec. 5.2: the slip branch of the return map). The integrators fold C into the
mass modification (:class:`debspring.integrators.StepProblem`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import checks

Array = NDArray[np.float64]


class Constraints:
    """Per-node velocity constraints of ``n_nodes`` nodes with ``dim`` DOFs each.

    Attributes
    ----------
    projector : (N, d, d) array
        S_i, the allowed directions of each node (-).
    velocity : (N, d) array
        Prescribed velocity z_i, m/s; only its constrained part (I - S_i) z_i is used.
    coulomb_nodes, coulomb_blocks : (K,) int and (K, d, d) arrays
        Nodes that slide with Coulomb friction on their one constraint, and C_i = mu sigma
        t n^T of each (-): the friction force on the node is C_i R_i, R_i its constraint
        reaction (module docstring). Empty by default.
    """

    def __init__(self, n_nodes: int, dim: int = 2) -> None:
        self.n_nodes = checks.integer_at_least("n_nodes", n_nodes, 1)
        self.dim = d = checks.choice("dim", dim, (2, 3))
        self.projector = np.broadcast_to(np.eye(d), (n_nodes, d, d)).copy()
        self.velocity = np.zeros((n_nodes, d))
        self.coulomb_nodes = np.zeros(0, np.int64)
        self.coulomb_blocks = np.zeros((0, d, d))
        self._identity = np.eye(d).ravel()

    def copy(self) -> "Constraints":
        """An independent copy (of a valid set: no checks, no identity to fill first)."""
        c = Constraints.__new__(Constraints)
        c.n_nodes, c.dim, c._identity = self.n_nodes, self.dim, self._identity
        c.projector = self.projector.copy()
        c.velocity = self.velocity.copy()
        c.coulomb_nodes = self.coulomb_nodes.copy()
        c.coulomb_blocks = self.coulomb_blocks.copy()
        return c

    def slide_with_friction(self, nodes: NDArray[np.int64], normals: Array,
                            friction: Array) -> "Constraints":
        """Let ``nodes``, each held along its unit outward ``normals`` (K, d) already
        (:meth:`slide`), carry Coulomb friction: ``friction`` (K, d) is mu sigma t of each
        node, the friction force per newton of normal reaction (-). Returns self."""
        idx = self._nodes(nodes)
        normals, friction = np.asarray(normals, float), np.asarray(friction, float)
        if normals.shape != (len(idx), self.dim) or friction.shape != (len(idx), self.dim):
            raise ValueError(f"normals and friction must be ({len(idx)}, {self.dim}), got "
                             f"{normals.shape} and {friction.shape}")
        held = np.einsum("kab,kb->ka", self.projector[idx], normals)
        if np.abs(held).max(initial=0.0) > 1e-9:
            raise ValueError("nodes must be held along their normals to slide with friction")
        self.coulomb_nodes = np.concatenate([self.coulomb_nodes, idx])
        self.coulomb_blocks = np.concatenate(
            [self.coulomb_blocks, friction[:, :, None] * normals[:, None, :]])
        return self

    def _nodes(self, nodes: int | Iterable[int]) -> NDArray[np.int64]:
        idx = np.atleast_1d(np.asarray(nodes, dtype=int))
        if idx.size and (idx.min() < -self.n_nodes or idx.max() >= self.n_nodes):
            raise ValueError(f"nodes must index 0..{self.n_nodes - 1}, got {nodes!r}")
        return idx % self.n_nodes

    def fix(self, nodes: int | Iterable[int], velocity: ArrayLike = 0.0) -> "Constraints":
        """Prescribe the whole velocity of ``nodes`` (m/s); returns self for chaining."""
        idx = self._nodes(nodes)
        self.projector[idx] = 0.0
        self.velocity[idx] = np.asarray(velocity, float)
        return self

    def slide(self, nodes: int | Iterable[int], normal: ArrayLike,
              normal_velocity: float | ArrayLike = 0.0) -> "Constraints":
        """Prescribe the velocity of ``nodes`` along the unit ``normal`` (m/s); free along
        the tangent plane (along the line for d = 3 with :meth:`slide_along`).
        ``normal`` is one d-vector or one per node."""
        idx = self._nodes(nodes)
        n = np.broadcast_to(np.asarray(normal, float), (len(idx), self.dim))
        norm = np.linalg.norm(n, axis=1)
        if np.any(norm <= 0) or not np.all(np.isfinite(norm)):
            raise ValueError(f"normal must be a nonzero finite {self.dim}-vector, got {normal!r}")
        n = n / norm[:, None]
        self.projector[idx] = np.eye(self.dim) - n[:, :, None] * n[:, None, :]
        vn = np.broadcast_to(np.asarray(normal_velocity, float), (len(idx),))
        self.velocity[idx] = vn[:, None] * n
        return self

    def slide_along(self, nodes: int | Iterable[int], direction: ArrayLike) -> "Constraints":
        """Hold ``nodes`` (d = 3) at rest except along the unit ``direction``: S_i = t t^T,
        sliding on a line. ``direction`` is one 3-vector or one per node; returns self."""
        idx = self._nodes(nodes)
        t = np.broadcast_to(np.asarray(direction, float), (len(idx), self.dim))
        norm = np.linalg.norm(t, axis=1)
        if np.any(norm <= 0) or not np.all(np.isfinite(norm)):
            raise ValueError(f"direction must be a nonzero finite {self.dim}-vector, "
                             f"got {direction!r}")
        t = t / norm[:, None]
        self.projector[idx] = t[:, :, None] * t[:, None, :]
        self.velocity[idx] = 0.0
        return self

    def release(self, nodes: int | Iterable[int]) -> "Constraints":
        """Free ``nodes`` again; returns self."""
        idx = self._nodes(nodes)
        self.projector[idx] = np.eye(self.dim)
        self.velocity[idx] = 0.0
        return self

    @property
    def constrained_velocity(self) -> Array:
        """(I - S_i) z_i for every node, m/s."""
        return self.velocity - np.einsum("nab,nb->na", self.projector, self.velocity)

    @property
    def constrained_nodes(self) -> NDArray[np.int64]:
        """Indices of the nodes whose projector is not the identity."""
        return np.flatnonzero((self.projector.reshape(-1, self.dim**2) != self._identity)
                              .any(axis=1))

    def weights(self, masses: Array) -> Array:
        """Modified inverse masses W_i = S_i / m_i, (N, d, d) in 1/kg."""
        return self.projector / masses[:, None, None]
