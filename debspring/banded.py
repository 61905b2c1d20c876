"""Banded storage and O(N) assembly of node-chain Jacobians.

A chain of nodes with 2 DOFs each and 3-node bending stencils couples DOF 2i only to
DOFs 2i-4 ... 2i+5, so every Jacobian of the beam, including the mass-modified one
(whose 2x2 node blocks mix the two rows of a node), fits LAPACK band storage with
5 sub- and 5 super-diagonals (Golub & Van Loan 2013, sec. 4.3). Assembly scatters
element matrices with one ``numpy.bincount`` over precomputed indices straight into
the (16, n) array that LAPACK's gbsv factorises in place (rows 0-4 are its fill-in
workspace, A[i, j] sits at ``ab[10 + i - j, j]``): O(N) work, no dense matrix, no copy.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Sub- and super-diagonals of every chain Jacobian.
HALF_BANDWIDTH = 5
#: Row of the main diagonal in gbsv storage (kl + ku); A[i, j] is at ab[DIAGONAL_ROW + i - j, j].
DIAGONAL_ROW = 2 * HALF_BANDWIDTH
#: Rows of gbsv storage: fill-in workspace plus the band.
STORAGE_ROWS = 3 * HALF_BANDWIDTH + 1


def _flat_band_index(rows: NDArray[np.int64], cols: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """Index into the flattened gbsv storage of entry (row, col): ab[10 + r - c, c]."""
    return (DIAGONAL_ROW + rows - cols) * n + cols


class ChainLayout:
    """Scatter plan of a chain of ``n_nodes`` nodes into band storage.

    Parameters
    ----------
    n_nodes : int
        Number of nodes; the chain has ``n_nodes - 1`` stretching elements (edges) and
        ``n_nodes - 2`` bending elements (interior nodes).
    """

    def __init__(self, n_nodes: int) -> None:
        self.n_nodes = n_nodes
        self.n_dofs = n = 2 * n_nodes
        self.shape = (STORAGE_ROWS, n)
        self.stretch_nodes = np.stack([np.arange(n_nodes - 1), np.arange(1, n_nodes)], axis=1)
        self.bend_nodes = np.stack(
            [np.arange(n_nodes - 2), np.arange(1, n_nodes - 1), np.arange(2, n_nodes)], axis=1)
        self.stretch_dofs = self._dofs(self.stretch_nodes)
        self.bend_dofs = self._dofs(self.bend_nodes)
        self._stretch_band = self._element_index(self.stretch_dofs)
        self._bend_band = self._element_index(self.bend_dofs)
        node_dofs = self._dofs(np.arange(n_nodes)[:, None])
        self._node_band = self._element_index(node_dofs)
        self._diagonal = _flat_band_index(np.arange(n), np.arange(n), n)
        self._element_band = np.concatenate([self._stretch_band, self._bend_band])
        self._all_band = np.concatenate([self._element_band, self._node_band])
        self._grad_index = np.concatenate([self.stretch_dofs.ravel(), self.bend_dofs.ravel()])
        self._size = self.shape[0] * self.shape[1]
        self._row_cache: dict[bytes, tuple] = {}

    @staticmethod
    def _dofs(nodes: NDArray[np.int64]) -> NDArray[np.int64]:
        return (2 * nodes[:, :, None] + np.arange(2)).reshape(len(nodes), -1)

    def _element_index(self, dofs: NDArray[np.int64]) -> NDArray[np.int64]:
        rows = np.broadcast_to(dofs[:, :, None], dofs.shape + (dofs.shape[1],))
        cols = np.broadcast_to(dofs[:, None, :], rows.shape)
        return _flat_band_index(rows, cols, self.n_dofs).ravel()

    def gradient(self, stretch_grad: Array, bend_grad: Array) -> Array:
        """Assemble element gradients (E, 4) and (E, 6) into a (2N,) vector."""
        vals = np.concatenate([stretch_grad.ravel(), bend_grad.ravel()])
        return np.bincount(self._grad_index, vals, minlength=self.n_dofs)

    def hessian(self, stretch_hess: Array, bend_hess: Array, node_blocks: Array | None = None,
                diagonal: Array | float | None = None) -> Array:
        """Assemble element matrices into band storage.

        Parameters
        ----------
        stretch_hess, bend_hess : (E, 4, 4) and (E, 6, 6) arrays
            Element matrices (already row-weighted if a mass modification applies).
        node_blocks : (N, 2, 2) array, optional
            Node-local 2x2 blocks added on the block diagonal.
        diagonal : (2N,) array or float, optional
            Added to the main diagonal.

        Returns
        -------
        (16, 2N) array in gbsv storage, ``ab[10 + i - j, j] = A[i, j]``.
        """
        vals = [stretch_hess.ravel(), bend_hess.ravel()]
        idx = self._element_band
        if node_blocks is not None:
            idx = self._all_band
            if np.shape(node_blocks) != (self.n_nodes, 2, 2):
                node_blocks = np.broadcast_to(node_blocks, (self.n_nodes, 2, 2))
            vals.append(np.ravel(node_blocks))
        ab = np.bincount(idx, np.concatenate(vals), minlength=self._size)
        if diagonal is not None:
            ab[self._diagonal] += diagonal
        return ab.reshape(self.shape)

    def step_matrix(self, c: float, elastic, blocks: Array | None, held: NDArray[np.int64],
                    s_held: Array, dof_masses: Array, coulomb: NDArray[np.int64],
                    c_blocks: Array) -> Array:
        """The Jacobian M + S (c K + blocks) - C M of an implicit step in gbsv storage
        (:class:`debspring.integrators.StepProblem`): ``c`` = gh beta h (s^2) weights the
        element Hessians of ``elastic``, ``blocks`` (N, 2, 2) are the external forces'
        -gh (beta h dF/dq + theta dF/dv) (kg), ``s_held`` the projectors of the ``held``
        nodes, ``c_blocks`` the C m blocks (kg) of nodes sliding with Coulomb friction."""
        ab = self.hessian(c * elastic.stretch_hess, c * elastic.bend_hess, blocks)
        self.project_rows(ab, held, s_held)
        ab[DIAGONAL_ROW] += dof_masses
        if len(coulomb):
            # d/dv1 of -C m (v1 - v_pred): the node's own 2x2 block, ab[D + i - j, j]
            i = 2 * coulomb
            ab[DIAGONAL_ROW, i] -= c_blocks[:, 0, 0]
            ab[DIAGONAL_ROW - 1, i + 1] -= c_blocks[:, 0, 1]
            ab[DIAGONAL_ROW + 1, i] -= c_blocks[:, 1, 0]
            ab[DIAGONAL_ROW, i + 1] -= c_blocks[:, 1, 1]
        return ab

    def project_rows(self, ab: Array, nodes: NDArray[np.int64], blocks: Array) -> None:
        """Replace the two rows of each node in ``nodes`` by ``blocks[k] @ rows`` in place.

        ``blocks`` (K, 2, 2) are the mass-modification projectors S_i of constrained nodes;
        the mixed rows keep their band because both rows of a node reach the same columns
        2i-4 ... 2i+5. Work is O(K), nothing for free nodes.
        """
        if len(nodes) == 0:
            return
        flat0, flat1, valid = self._row_index(nodes)
        ab_flat = ab.reshape(-1)
        rows0 = ab_flat[flat0] * valid
        rows1 = ab_flat[flat1] * valid
        new0 = blocks[:, 0, 0, None] * rows0 + blocks[:, 0, 1, None] * rows1
        new1 = blocks[:, 1, 0, None] * rows0 + blocks[:, 1, 1, None] * rows1
        ab_flat[flat0] = np.where(valid, new0, ab_flat[flat0])
        ab_flat[flat1] = np.where(valid, new1, ab_flat[flat1])

    def _row_index(self, nodes: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64], Array]:
        """Flat storage indices of the two rows of each node over columns 2i-4 ... 2i+5, and
        a 0/1 mask of the columns inside the matrix; cached per node set (contact sets
        change rarely between steps)."""
        key = nodes.tobytes()
        hit = self._row_cache.get(key)
        if hit is not None:
            return hit
        n = self.n_dofs
        cols = 2 * nodes[:, None] - 4 + np.arange(10)
        inside = (cols >= 0) & (cols < n)
        cols = np.where(inside, cols, 0)
        r0 = np.where(inside, DIAGONAL_ROW + 2 * nodes[:, None] - cols, 0)
        hit = (r0 * n + cols, np.where(inside, (r0 + 1) * n + cols, 0), inside.astype(float))
        if len(self._row_cache) > 256:
            self._row_cache.clear()
        self._row_cache[key] = hit
        return hit

    def row_weight(self, stretch_hess: Array, bend_hess: Array, weights: Array) -> tuple[Array, Array]:
        """Left-multiply each node's rows by its 2x2 ``weights`` block (N, 2, 2).

        This is how the block-diagonal mass modification W = M^-1 S enters the Jacobian
        without leaving band storage.
        """
        return (_weight(stretch_hess, weights[self.stretch_nodes]),
                _weight(bend_hess, weights[self.bend_nodes]))


def _weight(hess: Array, w: Array) -> Array:
    n_el, k = w.shape[:2]
    rows = hess.reshape(n_el, k, 2, 2 * k)
    return np.einsum("ekab,ekbj->ekaj", w, rows).reshape(hess.shape)


def to_dense(ab: Array) -> Array:
    """Dense (n, n) matrix of a gbsv-storage array (for tests and the dense benchmark)."""
    u = HALF_BANDWIDTH
    n = ab.shape[1]
    a = np.zeros((n, n))
    for k in range(-u, u + 1):  # loop over the 11 diagonals, not over nodes
        d = ab[DIAGONAL_ROW - k, max(k, 0): n + min(k, 0)]
        a += np.diag(d, k)
    return a


_GBSV = scipy.linalg.get_lapack_funcs("gbsv", dtype=np.float64)


def solve(ab: Array, rhs: Array, method: str = "banded") -> Array:
    """Solve A x = rhs for A in gbsv storage; ``ab`` is overwritten by its LU factors.

    ``method="banded"`` is LAPACK gbsv (O(N)); ``"dense"`` expands A and calls
    ``numpy.linalg.solve`` (O(N^3)), the approach of py-dismech, kept for benchmarks.
    A singular matrix gives non-finite entries, which the Newton solver reports.
    """
    if method == "banded":
        _, _, x, info = _GBSV(HALF_BANDWIDTH, HALF_BANDWIDTH, ab, rhs, overwrite_ab=1)
        if info > 0:
            return np.full_like(rhs, np.nan)
        return x
    if method == "dense":
        return np.linalg.solve(to_dense(ab), rhs)
    raise ValueError(f"linear solver method must be 'banded' or 'dense', got {method!r}")


def block_band_pattern(sizes: list[int]) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                                    NDArray[np.int64]]:
    """Rows, columns and the flat index into the concatenated gbsv arrays (A[i, j] at
    ab[DIAGONAL_ROW + i - j, j]) of every band entry of block-diagonal band matrices of
    the given sizes: the sparse assembly of several chains' Jacobians coupled by terms
    that are not banded (:mod:`debspring.barrier_contact`), one gather a Newton step."""
    rows, cols, take = [], [], []
    start, flat = 0, 0
    k = HALF_BANDWIDTH
    for n in sizes:
        i, o = np.meshgrid(np.arange(n), np.arange(-k, k + 1), indexing="ij")
        j = i + o
        ok = (j >= 0) & (j < n)
        i, j = i[ok], j[ok]
        rows.append(start + i)
        cols.append(start + j)
        take.append(flat + (DIAGONAL_ROW + i - j) * n + j)
        start += n
        flat += STORAGE_ROWS * n
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(take)
