"""Membrane stretching of the plate: constant-strain triangles, St. Venant-Kirchhoff.

Each triangle maps its rest coordinates X (2-D) to positions x (3-D) with the constant
deformation gradient F = sum_j x_j g_j^T (3 x 2, g_j the rest gradients of its
barycentric coordinates). Its energy is that of plane stress in the Green strain
eps = (F^T F - I) / 2, exact under any rigid motion (large rotation, small strain):

    U_T = h A_T (lambda (tr eps)^2 / 2 + mu eps : eps),
    lambda = E nu / (1 - nu^2), mu = E / (2 (1 + nu)),

(Bonet & Wood 2008, "Nonlinear Continuum Mechanics for Finite Element Analysis", sec.
6.4.1, with the plane-stress lambda). The force on node j is -h A_T P g_j with P = F S,
S = lambda tr(eps) I + 2 mu eps, and the tangent dP/dF is

    dP_aB/dF_cD = delta_ac S_DB + lambda F_aB F_cD + mu F_aD F_cB + mu (F F^T)_ac delta_BD.

The energy-conserving scheme uses the exact discrete gradient of this energy, quadratic
in eps with eps quadratic in x: h A_T Fm Sm g_j with Fm = (F0 + F1) / 2 and
Sm = (S(F0) + S(F1)) / 2 (Simo & Tarnow 1992, ZAMP 43, sec. 3; Gonzalez 1996).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .mesh import PlateMesh

Array = NDArray[np.float64]


class Membrane:
    """Membrane energy of a plate mesh.

    Parameters
    ----------
    mesh : PlateMesh
    youngs_modulus : float
        E, Pa.
    poisson_ratio : float
        nu (-).
    thickness : float
        h, m.
    """

    def __init__(self, mesh: PlateMesh, youngs_modulus: float, poisson_ratio: float,
                 thickness: float) -> None:
        self.mesh = mesh
        e, nu = youngs_modulus, poisson_ratio
        self.lam = e * nu / (1.0 - nu**2)
        self.mu = e / (2.0 * (1.0 + nu))
        self.weight = thickness * mesh.areas                  # h A_T, m^3
        self.g = mesh.gradients                               # (T, 3, 2)
        self.dofs = (3 * mesh.triangles[:, :, None] + np.arange(3)).reshape(-1, 9)

    def deformation(self, q: Array) -> Array:
        """F (T, 3, 2) of positions q (N, 3)."""
        return np.einsum("tja,tjB->taB", q[self.mesh.triangles], self.g)

    def stress(self, f: Array) -> tuple[Array, Array]:
        """(Green strain, second Piola-Kirchhoff stress S), each (T, 2, 2); S in Pa."""
        eps = 0.5 * (np.einsum("taB,taC->tBC", f, f) - np.eye(2))
        tr = eps[:, 0, 0] + eps[:, 1, 1]
        return eps, self.lam * tr[:, None, None] * np.eye(2) + 2.0 * self.mu * eps

    def energies(self, q: Array) -> Array:
        """Energy of each triangle (T,), J."""
        eps, s = self.stress(self.deformation(q))
        return 0.5 * self.weight * np.einsum("tab,tab->t", eps, s)

    def forces_of(self, p: Array) -> Array:
        """Element gradients (T, 9), N, of first Piola-Kirchhoff stresses P (T, 3, 2)."""
        return (self.weight[:, None, None] * np.einsum("taB,tjB->tja", p, self.g)).reshape(-1, 9)

    def tangent(self, f: Array, s: Array, f_right: Array | None = None) -> Array:
        """Element matrices (T, 9, 9), N/m: sum_BD g_jB dP_aB/dF_cD g_kD at (F, S).

        With ``f_right`` = F1 and (F, S) = (Fm, Sm) it is twice the Jacobian d/dx1 of the
        discrete gradient h A Fm Sm g_j: F stands for Fm where it multiplies the stress
        and for F1 where it comes from the strain change."""
        fr = f if f_right is None else f_right
        g = self.g
        gl = np.einsum("taB,tjB->tja", f, g)                  # (F g_j)_a
        gr = np.einsum("taB,tjB->tja", fr, g)                 # (F_right g_j)_a
        gsg = np.einsum("tjB,tBD,tkD->tjk", g, s, g)
        gg = np.einsum("tjB,tkB->tjk", g, g)
        ff = np.einsum("taB,tcB->tac", f, fr)
        h = gsg[:, :, None, :, None] * np.eye(3)[None, None, :, None, :]
        h = h + self.lam * np.einsum("tja,tkc->tjakc", gl, gr)
        h = h + self.mu * np.einsum("tka,tjc->tjakc", gl, gr)
        h = h + self.mu * gg[:, :, None, :, None] * ff[:, None, :, None, :]
        return self.weight[:, None, None] * h.reshape(-1, 9, 9)

    def evaluate(self, q: Array, hessian: bool) -> tuple[float, Array, Array | None]:
        """(energy J, element gradients (T, 9) N, element Hessians (T, 9, 9) N/m or None)."""
        f = self.deformation(q)
        eps, s = self.stress(f)
        energy = 0.5 * float(np.einsum("t,tab,tab->", self.weight, eps, s))
        grads = self.forces_of(np.einsum("taB,tBC->taC", f, s))
        return energy, grads, self.tangent(f, s) if hessian else None

    def discrete_gradient(self, q0: Array, q1: Array, hessian: bool
                          ) -> tuple[float, Array, Array | None]:
        """(energy at q1 J, exact discrete gradient (T, 9) N, its Jacobian d/dq1 (T, 9, 9))."""
        f0, f1 = self.deformation(q0), self.deformation(q1)
        s0 = self.stress(f0)[1]
        eps1, s1 = self.stress(f1)
        fm, sm = 0.5 * (f0 + f1), 0.5 * (s0 + s1)
        energy = 0.5 * float(np.einsum("t,tab,tab->", self.weight, eps1, s1))
        grads = self.forces_of(np.einsum("taB,tBC->taC", fm, sm))
        if not hessian:
            return energy, grads, None
        return energy, grads, 0.5 * self.tangent(fm, sm, f1)
