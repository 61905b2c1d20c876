"""Plate bending with both curvature invariants: a mid-edge shape operator.

Each triangle T gets a constant second fundamental form from the normals at its three
edge midpoints (Grinspun, Gingold, Reisman & Zorin 2006, "Computing discrete shape
operators on general meshes", Eurographics; the "average" mid-edge normal of Chen, Yang
et al. 2018):

    II_T = -sum_i (m_i / h_i) nu_i nu_i^T,    m_i = 2 tan(theta_i / 2),

with theta_i the dihedral angle across the edge opposite vertex i (the mid-edge normal
halves it), h_i the rest height of that vertex over the edge and nu_i the edge's rest
outward normal. For a small deflection w, m_i is the jump of the normal slope across the
edge, and on this mesh (:mod:`debspring.plate.mesh`) II_T equals the Hessian of w for
every quadratic w. The energy is the Kirchhoff plate's, with both invariants,

    U_T = D A_T / 2 [(1 - nu) II : II + nu (tr II)^2]

(Timoshenko & Woinowsky-Krieger 1959, eq. 118), so the twist carries (1 - nu), unlike a
sum of squared hinge angles (Grinspun et al. 2003), whose nu is set by the mesh.

Boundary edges have no second triangle. On a free or simply supported edge the mid-edge
normal is free to turn about the edge, so U_T is minimised over that edge's slope: a
static condensation of the constitutive matrix, C' = C - C B (B^T C B)^-1 B^T C over the
edge directions B. In the linear limit this is the Morley element (Morley 1968; the
rotation-free form of Sabourin & Brunet 2006) with the interior edge slopes averaged.
On a clamped edge the mid-edge normal is the clamp's (+z at rest), and the measure is
linear: m = -2 (x_i - x_mid) . z / h_i, the full slope of the triangle at the edge.

Summed over triangles, U = 1/2 m^T K m with one sparse symmetric K (measures x measures)
set at rest; the gradient is J^T K m and the Hessian J^T K J + sum_e (K m)_e d2 m_e,
J = dm/dx, all sparse (scipy.sparse) and linear in the node count.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from . import hinge
from .mesh import PlateMesh

Array = NDArray[np.float64]
EPS = np.finfo(float).eps
_ROOT2 = np.sqrt(2.0)


def _voigt(g: Array) -> Array:
    """Voigt vectors (a11, a22, sqrt2 a12) of g g^T for g (..., 2)."""
    return np.stack([g[..., 0] ** 2, g[..., 1] ** 2, _ROOT2 * g[..., 0] * g[..., 1]], -1)


def _condensed(constitutive: Array, directions: Array, free: Array) -> Array:
    """C' (T, 3, 3) of each triangle: C minimised over its free edges' curvatures.

    ``directions`` (T, 3, 3) are the Voigt vectors of nu_i nu_i^T (rows), ``free``
    (T, 3) marks the edges whose slope is free. Triangles are grouped by pattern."""
    out = np.broadcast_to(constitutive, (len(free), 3, 3)).copy()
    patterns = free @ np.array([1, 2, 4])
    for pattern in np.unique(patterns[patterns > 0]):   # at most 7 patterns, not triangles
        sel = np.flatnonzero(patterns == pattern)
        cols = np.flatnonzero(free[sel[0]])
        b = directions[sel][:, cols].transpose(0, 2, 1)   # (t, 3, k)
        cb = constitutive @ b
        g = np.einsum("tak,tal->tkl", b, cb)
        out[sel] -= cb @ np.linalg.solve(g, cb.transpose(0, 2, 1))
    return out


class Bending:
    """Bending energy of a plate mesh.

    Parameters
    ----------
    mesh : PlateMesh
    rigidity : float
        D = E h^3 / (12 (1 - nu^2)), N m.
    poisson_ratio : float
        nu (-).
    clamped_edges : array of int, optional
        Boundary edges held by a clamp (their mid-edge normal stays +z); every other
        boundary edge is free to turn (free or simply supported).
    """

    def __init__(self, mesh: PlateMesh, rigidity: float, poisson_ratio: float,
                 clamped_edges: NDArray[np.int64] | None = None) -> None:
        self.mesh = mesh
        n_hinges = len(mesh.hinges)
        clamped = np.unique(np.zeros(0, np.int64) if clamped_edges is None
                            else np.asarray(clamped_edges, np.int64))
        if np.any(mesh.edge_hinge[clamped] >= 0):
            raise ValueError("clamped_edges must be boundary edges of the mesh")
        measure_of_edge = mesh.edge_hinge.copy()
        measure_of_edge[clamped] = n_hinges + np.arange(len(clamped))
        self.n_hinges, self.n_measures = n_hinges, n_hinges + len(clamped)
        local = measure_of_edge[mesh.triangle_edges]          # (T, 3), -1 where free
        g = mesh.gradients
        norm = np.linalg.norm(g, axis=2)                      # 1 / h_i
        nu = poisson_ratio
        c = (1.0 - nu) * np.eye(3) + nu * np.outer([1, 1, 0], [1, 1, 0])
        cc = _condensed(c, _voigt(g / norm[..., None]), local < 0)
        w = _voigt(g) / norm[..., None]                       # nu nu^T / h, (T, 3, 3)
        blocks = rigidity * mesh.areas[:, None, None] * np.einsum("tia,tab,tjb->tij", w, cc, w)
        used = local >= 0
        blocks *= (used[:, :, None] & used[:, None, :])
        rows = np.broadcast_to(np.where(used, local, 0)[:, :, None], blocks.shape)
        cols = np.broadcast_to(np.where(used, local, 0)[:, None, :], blocks.shape)
        self.coupling = sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())),
                                      shape=(self.n_measures,) * 2)
        self._hinge_dofs = (3 * mesh.hinges[:, :, None] + np.arange(3)).reshape(-1, 12)
        self._clamp_rows(mesh, clamped)

    def _clamp_rows(self, mesh: PlateMesh, clamped: NDArray[np.int64]) -> None:
        """The constant gradients of the clamped measures m = -2 (z_i - z_mid) / h_i."""
        tri, k = np.nonzero(np.isin(mesh.triangle_edges, clamped))
        order = np.argsort(mesh.triangle_edges[tri, k])   # the order of ``clamped`` (sorted)
        tri, k = tri[order], k[order]
        inv_h = np.linalg.norm(mesh.gradients[tri, k], axis=1)
        verts = mesh.triangles[tri]
        opposite = verts[np.arange(len(tri)), k]
        ends = verts[np.arange(len(tri))[:, None], (k[:, None] + np.array([1, 2])) % 3]
        self._clamp_nodes = np.column_stack([opposite, ends])
        self._clamp_grad = np.column_stack([-2.0 * inv_h, inv_h, inv_h])   # on z, 1

    def measures(self, q: Array) -> Array:
        """Edge measures m (M,) at positions q (N, 3): 2 tan(theta/2), then the clamps."""
        theta = hinge.angles(q[self.mesh.hinges])
        return np.concatenate([2.0 * np.tan(0.5 * theta), self._clamp_values(q)])

    def _clamp_values(self, q: Array) -> Array:
        z = q[self._clamp_nodes, 2]
        return np.einsum("ck,ck->c", self._clamp_grad, z)

    def jacobian(self, q: Array, second: bool) -> tuple[Array, sp.csr_matrix, Array | None, Array | None]:
        """(m (M,), J = dm/dq (M, 3N) sparse, d2 m of the hinges (H, 12, 12) or None,
        and dm/dtheta-weighted hinge gradients (H, 12))."""
        x = q[self.mesh.hinges]
        if second:
            theta, grad, hess = hinge.hessian(x)
        else:
            (theta, grad), hess = hinge.gradient(x), None
        t = np.tan(0.5 * theta)
        d1 = 1.0 + t * t                                       # d m / d theta
        grad = d1[:, None] * grad.reshape(-1, 12)
        if second:
            hess = d1[:, None, None] * hess + (t * d1)[:, None, None] * \
                np.einsum("hi,hj->hij", grad / d1[:, None], grad / d1[:, None])
        m = np.concatenate([2.0 * t, self._clamp_values(q)])
        jac = self._assemble_jacobian(grad, q.size)
        return m, jac, hess, grad

    def _assemble_jacobian(self, grad: Array, n_dofs: int) -> sp.csr_matrix:
        rows = np.concatenate([np.repeat(np.arange(self.n_hinges), 12),
                               np.repeat(np.arange(self.n_hinges, self.n_measures), 3)])
        cols = np.concatenate([self._hinge_dofs.ravel(), (3 * self._clamp_nodes + 2).ravel()])
        vals = np.concatenate([grad.ravel(), self._clamp_grad.ravel()])
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.n_measures, n_dofs))

    def energy(self, q: Array) -> float:
        """Bending energy 1/2 m^T K m, J."""
        m = self.measures(q)
        return 0.5 * float(m @ (self.coupling @ m))

    def evaluate(self, q: Array, hessian: bool) -> tuple[float, Array, sp.csr_matrix | None]:
        """(energy J, gradient (3N,) N, Hessian (3N, 3N) N/m sparse or None)."""
        m, jac, d2, _ = self.jacobian(q, hessian)
        km = self.coupling @ m
        energy = 0.5 * float(m @ km)
        grad = jac.T @ km
        if not hessian:
            return energy, grad, None
        return energy, grad, self._hessian(jac, km, d2, q.size)

    def _hessian(self, jac: sp.csr_matrix, km: Array, d2: Array, n_dofs: int) -> sp.csr_matrix:
        gauss = (jac.T @ self.coupling @ jac).tocsr()
        vals = km[: self.n_hinges, None, None] * d2
        dofs = self._hinge_dofs
        rows = np.broadcast_to(dofs[:, :, None], vals.shape).ravel()
        cols = np.broadcast_to(dofs[:, None, :], vals.shape).ravel()
        return gauss + sp.csr_matrix((vals.ravel(), (rows, cols)), shape=(n_dofs, n_dofs))

    def discrete_gradient(self, q0: Array, q1: Array, m0: Array, hessian: bool
                          ) -> tuple[float, Array, sp.csr_matrix | None]:
        """Exact discrete gradient of 1/2 m^T K m between q0 and q1 (N, 3).

        U(q1) - U(q0) = (m1 - m0) . K (m0 + m1) / 2 exactly, and each hinge's m1 - m0 is
        written as g_e . d by Gonzalez's correction of its midpoint gradient along the
        hinge's own displacement d_e less its mean translation (Gonzalez 1996, eq. 4.5).
        Returns (energy at q1 J, discrete gradient (3N,) N, and with ``hessian`` the
        midpoint Hessian, which stands for twice the Jacobian d/dq1 (N/m)).
        """
        qm = 0.5 * (q0 + q1)
        m_mid, jac, d2, grad = self.jacobian(qm, hessian)
        m1 = self.measures(q1)
        d = (q1 - q0)[self.mesh.hinges]                        # (H, 4, 3)
        ad = (d - d.mean(axis=1, keepdims=True)).reshape(-1, 12)
        d = d.reshape(-1, 12)
        dad = np.einsum("hi,hi->h", d, ad)
        n_h = self.n_hinges
        num = m1[:n_h] - m0[:n_h] - np.einsum("hi,hi->h", grad, d)
        active = (dad > 0.0) & (np.abs(num) > 64.0 * EPS * (np.abs(m0[:n_h]) + np.abs(m1[:n_h])))
        corr = np.where(active, num / np.where(active, dad, 1.0), 0.0)
        jbar = self._assemble_jacobian(grad + corr[:, None] * ad, q1.size)
        km = self.coupling @ (0.5 * (m0 + m1))
        energy = 0.5 * float(m1 @ (self.coupling @ m1))
        force = jbar.T @ km
        if not hessian:
            return energy, force, None
        return energy, force, self._hessian(jac, self.coupling @ m_mid, d2, q1.size)
