"""Static equilibria of the plate: linear buckling and the large-deflection squeeze.

The card spring's squeeze: the short edges x = 0 and x = L are pinned (each node of them
held in x and z, free to slide across the width so the sides curl freely) and pushed
together to ``end_ratio * L``; the long sides are free. The equilibrium is found by
Newton on the gradient of the free DOFs (:func:`debspring.newton.solve`, sparse LU),
started from the planar beam's buckled shape extruded across the width, so the bowed
branch is reached directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .. import checks
from ..card import Card
from ..errors import ConvergenceError
from ..newton import NewtonOptions, solve
from ..statics import buckle as beam_buckle
from .model import PlateModel

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlateEquilibrium:
    """A static equilibrium of the plate.

    Attributes
    ----------
    model : PlateModel
    positions : (N, 3) array
        Node positions, m.
    axial_force : float
        Compressive load on the pinned edge, N (positive in compression).
    bending_energy, stretching_energy : float
        J (stretching is the membrane energy).
    reaction : (N, 3) array
        Forces of the supports on the nodes, N.
    """

    model: PlateModel
    positions: Array
    axial_force: float
    bending_energy: float
    stretching_energy: float
    reaction: Array

    @property
    def elastic_energy(self) -> float:
        """Bending plus stretching energy, J."""
        return self.bending_energy + self.stretching_energy

    @property
    def mid_deflection(self) -> float:
        """Largest height of the card's mid-line above the pinned edges, m."""
        mid = self.model.mesh.rest[:, 1] == self.model.mesh.rest[self.model.mesh.ny // 2
                                                                 * self.model.mesh.nx, 1]
        return float(np.abs(self.positions[mid, 2]).max())


def pinned_dofs(model: PlateModel) -> NDArray[np.int64]:
    """DOFs held in the squeeze: x and z of both short edges, y of one node of the first."""
    mesh = model.mesh
    ends = np.concatenate([mesh.nodes_where("x0"), mesh.nodes_where("x1")])
    anchor = mesh.nodes_where("x0")[mesh.ny // 2]
    return np.unique(np.concatenate([3 * ends, 3 * ends + 2, [3 * anchor + 1]]))


def buckling_load(card: Card, nx: int, ny: int) -> float:
    """Linear buckling load of the plate under uniform compression of its short edges,
    N (total over the width): short edges simply supported, long sides free.

    K_zz phi = N K_G phi with K_G the z-z block of the membrane's geometric stiffness
    under a unit compressive membrane force per width (the delta_ac g_j . S g_k term of
    :meth:`~debspring.plate.membrane.Membrane.tangent`; Timoshenko & Gere 1961, 9.1)."""
    model = PlateModel(card, nx, ny)
    mesh = model.mesh
    held = np.concatenate([mesh.nodes_where("x0"), mesh.nodes_where("x1")])
    free = np.setdiff1d(np.arange(model.n_nodes), held)
    z = 3 * free + 2
    flat = model.flat()
    k = model.evaluate(flat, True).hessian[z][:, z]
    stress = np.zeros((len(mesh.triangles), 2, 2))
    stress[:, 0, 0] = -1.0 / card.thickness          # N_xx = -1 N/m
    f = model.membrane.deformation(flat)
    geo = sp.csr_matrix(_scatter(model, model.membrane.tangent(f, stress)))[z][:, z]
    # largest mu of -K_G phi = mu K phi gives N_cr = 1 / mu
    mu = spla.eigsh((-geo).tocsc(), k=1, M=k.tocsc(), sigma=1e3 * card.length**2
                    / card.plate_rigidity, which="LM", return_eigenvectors=False)
    per_width = 1.0 / float(np.max(mu))
    return per_width * card.width


def _scatter(model: PlateModel, hess: Array) -> sp.csr_matrix:
    dofs = model.membrane.dofs
    rows = np.broadcast_to(dofs[:, :, None], hess.shape).ravel()
    cols = np.broadcast_to(dofs[:, None, :], hess.shape).ravel()
    n = 3 * model.n_nodes
    return sp.csr_matrix((hess.ravel(), (rows, cols)), shape=(n, n))


def _guess(model: PlateModel, end_ratio: float) -> Array:
    """The beam's buckled shape at the same chord, extruded across the width."""
    bow = beam_buckle(model.card, model.mesh.nx, end_ratio).positions    # (nx, 2)
    q = model.flat()
    column = np.tile(np.arange(model.mesh.nx), model.mesh.ny)
    q[:, 0] = bow[column, 0]
    q[:, 2] = bow[column, 1]
    return q


def buckle(card: Card, nx: int, ny: int, end_ratio: float,
           options: NewtonOptions | None = None) -> PlateEquilibrium:
    """The card squeezed to ``end_ratio * L`` between pinned short edges, sides free.

    Parameters
    ----------
    card : Card
    nx, ny : int
        Nodes along the length and across the width, each >= 3.
    end_ratio : float
        Distance of the pinned edges over the card length, in (0, 1).
    options : NewtonOptions, optional
        Tolerance (relative to the Euler load) and iteration cap.

    Returns
    -------
    PlateEquilibrium
        Positions (nx*ny, 3) in m, bowing toward +z, the axial force (N) and energies (J).

    Raises
    ------
    ConvergenceError
        When Newton does not reach the tolerance.
    """
    end_ratio = checks.in_open_interval("end_ratio", end_ratio, 0.0, 1.0)
    model = PlateModel(card, nx, ny)
    options = options or NewtonOptions(rtol=1e-10, max_iterations=50)
    q = _guess(model, end_ratio)
    held = pinned_dofs(model)
    free = np.setdiff1d(np.arange(q.size), held)
    euler = np.pi**2 * card.plate_rigidity * card.width / card.length**2

    def at(x: Array, hessian: bool):
        p = q.ravel().copy()
        p[free] = x
        state = model.evaluate(p, hessian)
        r = state.gradient[free]
        return r, (state.hessian[free][:, free] if hessian else None)

    tol = options.rtol * euler + model.round_off_force
    res = solve(lambda x: at(x, True), lambda x: at(x, False)[0], q.ravel()[free], tol,
                options, step_tol=1e3 * np.finfo(float).eps * card.length)
    if not res.converged:
        raise ConvergenceError("plate buckle did not converge", time=0.0, dt=0.0,
                               residual=res.residual)
    p = q.ravel().copy()
    p[free] = res.x
    state = model.evaluate(p, False)
    reaction = -state.gradient.reshape(-1, 3)
    reaction.reshape(-1)[free] = 0.0
    far = model.mesh.nodes_where("x1")
    return PlateEquilibrium(model, p.reshape(-1, 3), float(reaction[far, 0].sum()),
                            state.bend_energy, state.stretch_energy, reaction)
