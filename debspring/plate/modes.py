"""Small transverse vibrations of the flat plate: frequencies with mode labels.

About the flat card the Hessian splits exactly into in-plane (membrane) and transverse
(bending) blocks, so only the z-z block K_zz is solved, K_zz phi = omega^2 M phi with
lumped masses, by shift-invert Lanczos on the sparse matrices (ARPACK through
``scipy.sparse.linalg.eigsh``; Ericsson & Ruhe 1980). Supports and labels follow
``reference_fem.plate`` so the two can be laid side by side:

* "free": nothing held; the three rigid modes (lift, two tilts) are dropped;
* "clamped-free": the short edge x = 0 clamped (z held, edge slopes held by the clamp);
* "pinned": both short edges simply supported, the long sides free;
* "simply-supported": all four edges simply supported (Navier's plate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .. import checks
from ..card import Card
from .model import PlateModel

Array = NDArray[np.float64]

#: Supports accepted by :func:`frequencies`.
SUPPORTS = ("free", "clamped-free", "pinned", "simply-supported")
#: Mode labels (the rule of ``reference_fem.plate.classify_mode``).
MODE_LABELS = ("bending-length", "twisting", "bending-width", "mixed")
#: Share of the curvature norm a component needs for its label.
LABEL_THRESHOLD = 0.6
_HELD_SIDES = {"free": (), "clamped-free": ("x0",), "pinned": ("x0", "x1"),
               "simply-supported": ("x0", "x1", "y0", "y1")}


@dataclass(frozen=True)
class PlateModes:
    """Natural modes of the discrete plate.

    Attributes
    ----------
    frequencies : (count,) array
        Hz, increasing.
    labels : tuple of str
        One of :data:`MODE_LABELS` per mode.
    curvature_fractions : (count, 3) array
        Shares of sum_T A_T |II_T|^2 from II_xx^2, 2 II_xy^2, II_yy^2 (-).
    shapes : (count, N) array
        Deflection of each node, largest magnitude +1 (-).
    model : PlateModel
        The discretisation (its ``mesh`` has the node coordinates).
    support : str
    """

    frequencies: Array
    labels: tuple
    curvature_fractions: Array
    shapes: Array
    model: PlateModel
    support: str


def plate_model(card: Card, nx: int, ny: int, support: str = "free") -> PlateModel:
    """The plate of ``nx`` by ``ny`` nodes with the clamp of ``support`` in its bending."""
    support = checks.choice("support", support, SUPPORTS)
    model = PlateModel(card, nx, ny)
    if support == "clamped-free":
        model = PlateModel(card, nx, ny, clamped_edges=model.mesh.boundary_edges("x0"))
    return model


def held_nodes(model: PlateModel, support: str) -> NDArray[np.int64]:
    """Nodes whose deflection the support holds."""
    sides = [model.mesh.nodes_where(s) for s in _HELD_SIDES[support]]
    return np.unique(np.concatenate(sides)) if sides else np.zeros(0, np.int64)


def classify(fractions: Array) -> str:
    """Label of a mode from its curvature shares (e_xx, e_xy, e_yy): the largest share
    names it if it is at least 0.6, else "mixed" (rule of reference_fem.plate)."""
    best = int(np.argmax(fractions))
    return MODE_LABELS[best] if fractions[best] >= LABEL_THRESHOLD else MODE_LABELS[3]


def _fractions(model: PlateModel, shapes: Array) -> Array:
    """Curvature shares of each mode shape (count, N): II_T = -sum_i m_i nu_i nu_i^T / h_i
    with the linearised edge measures m = J w (:mod:`debspring.plate.bending`)."""
    mesh, bending = model.mesh, model.bending
    _, jac, _, _ = bending.jacobian(model.flat(), False)
    jz = jac[:, 2::3]
    local = np.full(mesh.triangle_edges.shape, -1)
    hinge_of = mesh.edge_hinge[mesh.triangle_edges]
    local[hinge_of >= 0] = hinge_of[hinge_of >= 0]
    g = mesh.gradients
    w = np.stack([g[..., 0] ** 2, g[..., 1] ** 2, np.sqrt(2.0) * g[..., 0] * g[..., 1]], -1)
    w /= np.linalg.norm(g, axis=2)[..., None]
    w = np.where((local >= 0)[..., None], w, 0.0)
    out = []
    for shape in shapes:                       # a handful of modes, not nodes
        m = np.concatenate([jz @ shape, [0.0]])[local]       # -1 picks the 0
        ii = -np.einsum("ti,tia->ta", m, w)
        parts = np.einsum("t,ta->a", mesh.areas, ii**2)[[0, 2, 1]]
        out.append(parts / parts.sum())
    return np.array(out)


def frequencies(card: Card, nx: int, ny: int, support: str, count: int = 6) -> PlateModes:
    """Lowest transverse frequencies of the flat card as a plate, Hz, with labels.

    Parameters
    ----------
    card : Card
    nx, ny : int
        Nodes along the length and across the width, each >= 3.
    support : {"free", "clamped-free", "pinned", "simply-supported"}
        See the module docstring.
    count : int
        Elastic modes wanted, >= 1.

    Returns
    -------
    PlateModes
        Frequencies (Hz), labels, curvature shares and mode shapes.
    """
    model = plate_model(card, nx, ny, support)
    count = checks.integer_at_least("count", count, 1)
    held = held_nodes(model, support)
    free = np.setdiff1d(np.arange(model.n_nodes), held)
    rigid = 3 if support == "free" else 0
    if count + rigid > len(free) - 1:
        raise ValueError(f"count must be at most {len(free) - 1 - rigid} for a {nx} x {ny} "
                         f"mesh with support {support!r}, got {count}")
    k = model.evaluate(model.flat(), True).hessian[3 * free + 2][:, 3 * free + 2]
    m = sp.diags(model.masses[free])
    # shift below zero: the rigid modes sit at omega^2 = 0 up to round-off
    shift = -1e-3 * float(k.diagonal().max() / model.masses.max())
    # a fixed start vector: ARPACK's own is random, and repeated modes (or their signs)
    # would then differ from run to run
    v0 = np.random.default_rng(0).standard_normal(len(free))
    vals, vecs = spla.eigsh(k.tocsc(), k=count + rigid, M=m.tocsc(), sigma=shift, which="LM",
                            v0=v0)
    order = np.argsort(vals)[rigid:]
    shapes = np.zeros((count, model.n_nodes))
    shapes[:, free] = vecs[:, order].T
    peak = shapes[np.arange(count), np.argmax(np.abs(shapes), axis=1)]
    shapes /= peak[:, None]
    fractions = _fractions(model, shapes)
    return PlateModes(np.sqrt(np.maximum(vals[order], 0.0)) / (2.0 * np.pi),
                      tuple(classify(f) for f in fractions), fractions, shapes, model, support)
