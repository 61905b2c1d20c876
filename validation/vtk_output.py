"""VTK files for ParaView: debspring polylines and ``.pvd`` collections.

Each comparison gets one ``.pvd`` whose datasets are the solutions compared (``part`` 0, 1,
2...: debspring, FEM, closed form) at "time steps" that index the cases (end ratios, mode
numbers), so ParaView shows them side by side and the time slider walks through the cases.
Points are 3-D with z = 0, in m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class PvdEntry:
    """One dataset of a collection: a file (relative to the .pvd), a case index and a part."""

    file: Path
    timestep: float
    part: int
    name: str


def write_polyline(path: Path, positions: ArrayLike,
                   point_data: dict[str, ArrayLike] | None = None) -> Path:
    """Write node positions (N, 2) or (N, 3), m, as a chain of VTK lines (``.vtu``).

    ``point_data`` values are arrays of N numbers (or (N, k)), written as point data.
    """
    q = np.asarray(positions, float)
    points = np.column_stack([q, np.zeros((len(q), 3 - q.shape[1]))]) if q.shape[1] < 3 else q
    index = np.arange(len(points) - 1)
    cells = [("line", np.column_stack([index, index + 1]))]
    data = {k: np.ascontiguousarray(np.asarray(v, float)) for k, v in (point_data or {}).items()}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, meshio.Mesh(points, cells, point_data=data))
    return path


def write_pvd(path: Path, entries: list[PvdEntry]) -> Path:
    """Write a ParaView collection listing ``entries`` (files relative to the .pvd)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for e in entries:
        rel = Path(e.file).resolve().relative_to(path.parent.resolve()).as_posix()
        lines.append(f'    <DataSet timestep="{e.timestep:.10g}" group="" part="{e.part}" '
                     f'name={quoteattr(e.name)} file={quoteattr(rel)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))
    return path
