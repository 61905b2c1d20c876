"""The card's structured triangle mesh: nodes, triangles, hinges and rest geometry.

The card is the rectangle 0 <= x <= L (its length) by 0 <= y <= W (its width) in the
plane z = 0, sampled by ``nx`` by ``ny`` nodes; node (i, j) has index ``j * nx + i``.
Every cell is split by its diagonal from (i, j) to (i + 1, j + 1), all the same way, so
the two triangles on either side of any interior edge form a parallelogram, symmetric
about the edge's midpoint. That symmetry makes the averaged mid-edge slopes of
:mod:`debspring.plate.bending` exact for every quadratic deflection (a patch test).
Positions are (N, 3) arrays in m; the flat DOF vector is (x0, y0, z0, x1, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .. import checks

Array = NDArray[np.float64]
Index = NDArray[np.int64]

#: Smallest node counts along the length and across the width: two cells each way, so
#: that every triangle has at least one interior edge.
MIN_NODES = 3


@dataclass(frozen=True, eq=False)
class PlateMesh:
    """A structured mesh of an L x W rectangle.

    Parameters
    ----------
    length, width : float
        Side lengths along x and y, m.
    nx, ny : int
        Nodes along the length and across the width, each >= :data:`MIN_NODES`.

    Attributes
    ----------
    rest : (N, 2) array
        Undeformed in-plane node coordinates, m.
    triangles : (T, 3) int array
        Counter-clockwise node triples (normals +z at rest).
    gradients : (T, 3, 2) array
        Gradients of the barycentric coordinates of each triangle at rest, 1/m.
    areas : (T,) array
        Rest areas, m^2.
    triangle_edges : (T, 3) int array
        Edge index opposite each vertex of each triangle.
    edge_nodes : (E, 2) int array
        End nodes of each edge.
    hinges : (H, 4) int array
        Interior edges as (x0, x1, x2, x3): the edge x0 -> x1 of triangle (x0, x1, x2)
        and the flap x3 of the triangle (x1, x0, x3) across it.
    hinge_edges : (H,) int array
        Edge index of each hinge; ``edge_hinge`` maps edges back (-1 on the boundary).
    """

    length: float
    width: float
    nx: int
    ny: int
    rest: Array = field(init=False, repr=False)
    triangles: Index = field(init=False, repr=False)
    gradients: Array = field(init=False, repr=False)
    areas: Array = field(init=False, repr=False)
    triangle_edges: Index = field(init=False, repr=False)
    edge_nodes: Index = field(init=False, repr=False)
    hinges: Index = field(init=False, repr=False)
    hinge_edges: Index = field(init=False, repr=False)
    edge_hinge: Index = field(init=False, repr=False)

    def __post_init__(self) -> None:
        checks.positive("length", self.length)
        checks.positive("width", self.width)
        for name in ("nx", "ny"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < MIN_NODES:
                raise ValueError(f"{name} must be an integer >= {MIN_NODES} (nodes of the "
                                 f"plate mesh), got {value!r}")
        nx, ny = int(self.nx), int(self.ny)
        x, y = np.meshgrid(np.linspace(0.0, self.length, nx), np.linspace(0.0, self.width, ny))
        rest = np.column_stack([x.ravel(), y.ravel()])
        i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
        a = (j * nx + i).ravel()
        b, c, d = a + 1, a + nx + 1, a + nx
        triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
        p = rest[triangles]                                  # (T, 3, 2)
        dm = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)   # columns e1, e2
        inv = np.linalg.inv(dm)                              # rows: grad lambda_1, _2
        grads = np.stack([-inv[:, 0] - inv[:, 1], inv[:, 0], inv[:, 1]], axis=1)
        areas = 0.5 * np.abs(np.linalg.det(dm))
        self._set(rest=rest, triangles=triangles, gradients=grads, areas=areas)
        self._edges(triangles)

    def _set(self, **values) -> None:
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def _edges(self, triangles: Index) -> None:
        """Edges, their triangles and the hinges of the interior edges."""
        n_tri = len(triangles)
        # directed edge opposite vertex k: (v[k+1], v[k+2])
        tail = triangles[:, [1, 2, 0]].ravel()
        head = triangles[:, [2, 0, 1]].ravel()
        opposite = triangles.ravel()
        key = np.minimum(tail, head) * self.n_nodes + np.maximum(tail, head)
        unique, inverse = np.unique(key, return_inverse=True)
        edge_nodes = np.column_stack([unique // self.n_nodes, unique % self.n_nodes])
        counts = np.bincount(inverse, minlength=len(unique))
        order = np.argsort(inverse, kind="stable")
        first = order[np.searchsorted(inverse[order], np.arange(len(unique)))]
        interior = np.flatnonzero(counts == 2)
        second = order[np.searchsorted(inverse[order], interior) + 1]
        first_i = first[interior]
        hinges = np.column_stack([tail[first_i], head[first_i], opposite[first_i],
                                  opposite[second]])
        edge_hinge = np.full(len(unique), -1)
        edge_hinge[interior] = np.arange(len(interior))
        self._set(triangle_edges=inverse.reshape(n_tri, 3), edge_nodes=edge_nodes,
                  hinges=hinges, hinge_edges=interior, edge_hinge=edge_hinge)

    @property
    def n_nodes(self) -> int:
        """Number of nodes N = nx ny."""
        return int(self.nx) * int(self.ny)

    @property
    def spacing(self) -> tuple[float, float]:
        """Node spacings (dx, dy), m."""
        return self.length / (self.nx - 1), self.width / (self.ny - 1)

    def flat(self, z: float = 0.0) -> Array:
        """Positions (N, 3) of the flat card at height ``z``, m."""
        return np.column_stack([self.rest, np.full(self.n_nodes, float(z))])

    def lumped_areas(self) -> Array:
        """A third of each adjacent triangle's area at every node, m^2."""
        return np.bincount(self.triangles.ravel(), np.repeat(self.areas / 3.0, 3),
                           minlength=self.n_nodes)

    def nodes_where(self, side: str) -> Index:
        """Nodes on one side: "x0" (x = 0), "x1" (x = L), "y0" (y = 0) or "y1" (y = W)."""
        checks.choice("side", side, ("x0", "x1", "y0", "y1"))
        grid = np.arange(self.n_nodes).reshape(self.ny, self.nx)
        return {"x0": grid[:, 0], "x1": grid[:, -1], "y0": grid[0], "y1": grid[-1]}[side].copy()

    def boundary_edges(self, side: str) -> Index:
        """Edges lying on one side (see :meth:`nodes_where`)."""
        on = np.zeros(self.n_nodes, bool)
        on[self.nodes_where(side)] = True
        return np.flatnonzero(on[self.edge_nodes].all(axis=1))
