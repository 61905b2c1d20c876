"""VTK output of the reference solutions and mode shapes (through meshio), SI units.

Every writer takes a result object of this package and a path whose suffix picks the format
(``.vtu`` recommended; pyvista reads it).  Points are always 3-D (z = 0 for planar data).
Mode shapes are point data ``mode_1``, ``mode_2``, ... (dimensionless, peak +1); scalars such
as frequencies or loads go into field data.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Union

import meshio
import numpy as np
from skfem.io.meshio import to_meshio

from . import _checks as checks
from .strip import Strip, as_strip

from .analytic import elastica_shape
from .beam import BeamModes
from .elastica import ElasticaResult
from .plate import MODE_LABELS, PlateBuckling, PlateModes

PathType = Union[str, PathLike]


def _points3(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    return np.column_stack([points, np.zeros((points.shape[0], 3 - points.shape[1]))])


def _chain(n_points: int) -> list:
    index = np.arange(n_points - 1)
    return [("line", np.column_stack([index, index + 1]))]


def _write(path: PathType, mesh: meshio.Mesh, field_data: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, mesh)
    if field_data:
        # meshio's VTU writer drops field data, so pyvista adds it to the file meshio wrote.
        import pyvista

        grid = pyvista.read(path)
        for name, value in field_data.items():
            grid.field_data[name] = np.atleast_1d(value)
        grid.save(path)
    return path


def _mode_data(shapes: np.ndarray) -> dict:
    return {f"mode_{i + 1}": np.ascontiguousarray(shape) for i, shape in enumerate(shapes)}


def save_beam_modes(path: PathType, modes: BeamModes) -> Path:
    """Write Hermite beam modes: a polyline along x with point data ``mode_i``.

    Field data ``frequencies`` holds the frequencies in Hz.

    Parameters
    ----------
    path : str or path-like
        Output file.
    modes : BeamModes
        From :func:`reference_fem.beam.beam_modes`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    points = _points3(modes.x[:, None])
    mesh = meshio.Mesh(points, _chain(points.shape[0]), point_data=_mode_data(modes.shapes))
    return _write(path, mesh, {"frequencies": modes.frequencies})


def save_plate_modes(path: PathType, modes: PlateModes) -> Path:
    """Write plate modes on the plate mesh (quads for BFS, triangles for Morley).

    Point data ``mode_i`` is the deflection at the vertices; field data ``frequencies`` (Hz)
    and ``label_index`` (index into :data:`reference_fem.plate.MODE_LABELS`).

    Parameters
    ----------
    path : str or path-like
        Output file.
    modes : PlateModes
        From :func:`reference_fem.plate.plate_frequencies`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    mesh = to_meshio(modes.mesh, point_data=_mode_data(modes.shapes))
    mesh.points = _points3(mesh.points)
    return _write(path, mesh, {"frequencies": modes.frequencies,
                               "label_index": [MODE_LABELS.index(x) for x in modes.labels]})


def save_plate_buckling(path: PathType, buckling: PlateBuckling) -> Path:
    """Write the plate buckling mode as point data ``mode``; field data ``load`` (N).

    Parameters
    ----------
    path : str or path-like
        Output file.
    buckling : PlateBuckling
        From :func:`reference_fem.plate.plate_buckling`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    mesh = to_meshio(buckling.mesh, point_data={"mode": np.asarray(buckling.shape)})
    mesh.points = _points3(mesh.points)
    return _write(path, mesh, {"load": buckling.load,
                               "load_per_width": buckling.load_per_width})


def save_elastica(path: PathType, result: ElasticaResult) -> Path:
    """Write the FEM elastica as a polyline in the x-y plane.

    Point data ``arclength`` (m) and ``angle`` (rad); field data ``axial_force`` (N) and
    ``bending_energy`` (J).

    Parameters
    ----------
    path : str or path-like
        Output file.
    result : ElasticaResult
        From :func:`reference_fem.elastica.elastica`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    points = _points3(result.positions)
    mesh = meshio.Mesh(points, _chain(points.shape[0]),
                       point_data={"arclength": result.arclength, "angle": result.angle})
    return _write(path, mesh, {"axial_force": result.axial_force,
                               "bending_energy": result.bending_energy})


def save_elastica_shape(path: PathType, card: Strip, end_ratio: float,
                        n_points: int = 201) -> Path:
    """Write the closed-form elastica (Timoshenko & Gere 1961) as a polyline.

    Parameters
    ----------
    path : str or path-like
        Output file.
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card.
    end_ratio : float
        Chord over length, in (0, 1).
    n_points : int
        Points along the curve, >= 2.

    Returns
    -------
    pathlib.Path
        The file written, with point data ``arclength`` (m).
    """
    card = as_strip(card)
    s = np.linspace(0.0, card.length, checks.integer_at_least("n_points", n_points, 2))
    points = _points3(elastica_shape(card, end_ratio, s))
    mesh = meshio.Mesh(points, _chain(points.shape[0]), point_data={"arclength": s})
    return _write(path, mesh)
