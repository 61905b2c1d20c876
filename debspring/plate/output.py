"""Files of a plate card spring run: the VTK series of the card's surface (its real
triangulated mid-surface, the plate mesh's nodes where the run put them, x front, y up,
z across, m), summary.json, energy.csv, phase_one.csv and figure 1, as
:mod:`debspring.io` writes them for the beam.

One unstructured grid (.vtu through meshio) per frame, with point data ``uv`` (texture
coordinates along and across the card), ``speed`` (m/s, from the previous frame) and
``card``, cell data ``phase``; ``cards.pvd`` lists the frames with their times (s). The
animation (cards.gif) is :mod:`debspring.plate.render`'s.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
from numpy.typing import NDArray

from .. import io
from .mesh import PlateMesh

Array = NDArray[np.float64]


class PlateFrameWriter:
    """Writes ``DIR/frames/cards_#####.vtu`` per frame and ``DIR/cards.pvd``.

    Parameters
    ----------
    out : Path
        Output directory (created).
    mesh : PlateMesh
        The card's mesh (triangles and rest coordinates).
    """

    def __init__(self, out: Path, mesh: PlateMesh) -> None:
        self.out = Path(out)
        (self.out / "frames").mkdir(parents=True, exist_ok=True)
        self.mesh = mesh
        self.uv = mesh.rest / np.array([mesh.length, mesh.width])
        self.entries: list[tuple[float, str]] = []
        self.previous: tuple[float, Array] | None = None

    def write(self, t: float, positions: Array, phases, faces) -> None:
        """One frame: positions (C, N, 3) in m at time ``t`` (s), C = 1 card."""
        c, n, _ = positions.shape
        speed = np.zeros((c, n))
        if self.previous is not None and t > self.previous[0]:
            speed = np.linalg.norm(positions - self.previous[1], axis=2) / (t - self.previous[0])
        tri = (self.mesh.triangles[None] + n * np.arange(c)[:, None, None]).reshape(-1, 3)
        mesh = meshio.Mesh(positions.reshape(-1, 3), [("triangle", tri)],
                           point_data={"uv": np.tile(self.uv, (c, 1)), "speed": speed.ravel(),
                                       "card": np.repeat(np.arange(c), n).astype(np.int32)},
                           cell_data={"phase": [np.repeat(np.asarray(phases, np.int32),
                                                          len(self.mesh.triangles))]})
        name = f"frames/cards_{len(self.entries):05d}.vtu"
        meshio.write(self.out / name, mesh, binary=True)
        self.entries.append((t, name))
        self.previous = (t, positions.copy())
        if len(self.entries) % 10 == 1:
            io.write_pvd(self.out / "cards.pvd", self.entries)

    def close(self) -> None:
        """Write the final collection file."""
        io.write_pvd(self.out / "cards.pvd", self.entries)


def write_plate_outputs(result, out: Path) -> None:
    """summary.json, energy.csv, phase_one.csv and figure1.png into ``out`` (the beam's
    viewer.html draws planar cards and is not written)."""
    out = Path(out)
    io.write_summary(result, out / "summary.json")
    if len(result.energy):
        io.write_csv(out / "energy.csv", ["time_s"] + [f"{c}_J" for c in result.ENERGY_COLUMNS],
                     np.column_stack([result.energy_times, result.energy]).tolist())
    p1 = result.phase_one
    io.write_csv(out / "phase_one.csv", ["controller", "time_s", "end_to_end_m"],
                 [["pd", t, d] for t, d in zip(p1.times, p1.distance)])
    io.plot_phase_one(p1, out / "figure1.png")
