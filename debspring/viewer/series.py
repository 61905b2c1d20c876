"""The viewer for a ParaView collection of the validation report (buckled shapes, modes, the
release): the same page as a run's, with a slider over the collection's steps.

A collection (``validation/vtk_output.py``) lists datasets with a ``timestep`` (a case
index, a mode number or a time, s) and a ``part`` (0 debspring, 1 FEM, 2 closed form).
Each step shows the datasets of its timestep: chains of VTK lines as curves, meshes as
surfaces (triangles). A dataset with point data ``mode_K`` (the reference mode files hold
every mode) is drawn at step K as its shape displaced by 5 % of its length, as the
debspring mode polylines are written (out of the plane for a plate, in it for a beam).
Curves, planar in (x, y), are drawn in the vertical plane (x, 0, y), z up, so that a beam
mode and the plate's deflection (along z) are seen side by side.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import meshio
import numpy as np

from .page import b64, write_page
from .rundata import ViewerError, read_pvd

#: Mode shapes (peak 1) are drawn displaced by this fraction of the dataset's length.
MODE_SCALE = 0.05


def _read_entries(pvd: Path) -> list[tuple[float, int, str, str]]:
    import xml.etree.ElementTree as ET
    root = ET.parse(pvd).getroot()
    return [(float(d.get("timestep")), int(d.get("part", 0)), d.get("name") or d.get("file"),
             d.get("file")) for d in root.iter("DataSet")]


def _geometry(mesh: meshio.Mesh, step: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (M, 3) in m and triangles (K, 3) (None for a curve) of one dataset at a step."""
    pts = np.asarray(mesh.points, float).copy()
    key = f"mode_{int(round(step))}"
    if key in mesh.point_data:
        length = float(np.ptp(pts[:, 0])) or 1.0
        shape = MODE_SCALE * length * np.asarray(mesh.point_data[key], float).reshape(len(pts))
        planar = not any(b.type == "line" for b in mesh.cells)
        pts[:, 2 if planar else 1] += shape
    tris = []
    for block in mesh.cells:
        c = np.asarray(block.data)
        if block.type == "line":
            order = np.concatenate([c[:, 0], c[-1:, 1]])
            return pts[order][:, [0, 2, 1]], None
        if block.type == "triangle":
            tris.append(c)
        elif block.type == "quad":
            tris += [c[:, [0, 1, 2]], c[:, [0, 2, 3]]]
    return pts, np.concatenate(tris) if tris else None


def series_payload(pvd: str | Path, title: str) -> dict[str, Any]:
    """The page's JSON for the collection ``pvd``: steps, items (one a dataset and step)."""
    pvd = Path(pvd)
    entries = _read_entries(pvd) if pvd.is_file() else []
    if not entries:
        raise ViewerError(f"no datasets in {str(pvd)!r}: expected a ParaView collection (.pvd)")
    steps = sorted({t for t, *_ in entries})
    # datasets with mode_K arrays are listed at every mode step; read each file once
    meshes = {f: meshio.read(pvd.parent / f) for f in {e[3] for e in entries}}
    items, lo, hi = [], np.full(3, np.inf), np.full(3, -np.inf)
    for t, part, name, f in entries:
        pts, tris = _geometry(meshes[f], t)
        lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
        item = {"step": steps.index(t), "part": part, "name": name, "points": b64(pts, "<f8")}
        if tris is not None:
            item["cells"] = b64(tris, "<i4")
        items.append(item)
    first = {}
    for t, part, name, _ in sorted(entries, key=lambda e: e[1]):
        first.setdefault(t, name)
    labels = [f"step {i + 1} (time step {t:g}): {first[t]}" for i, t in enumerate(steps)]
    centre, span = 0.5 * (lo + hi), float(np.max(hi - lo)) or 1.0
    view = np.array([0.25, -0.9, 0.35])
    eye = centre + 2.0 * span * view / np.linalg.norm(view)
    rows = [[steps.index(t) + 1, part, name, f] for t, part, name, f in entries]
    return {"kind": "series", "title": title, "notes": [], "steps": labels, "items": items,
            "camera": {"position": eye.tolist(), "target": centre.tolist(), "up": [0.0, 0.0, 1.0],
                       "fov": 30.0},
            "chart": None,
            "table": {"columns": ["step", "part", "dataset", "file"], "rows": rows}}


def build_series_viewer(pvd: str | Path, path: str | Path | None = None,
                        title: str | None = None) -> Path:
    """Write the viewer page of a collection (default: beside it, ``NAME.html``)."""
    pvd = Path(pvd)
    payload = series_payload(pvd, title or f"debspring validation: {pvd.stem}")
    return write_page(payload, path or pvd.with_suffix(".html"))


__all__ = ["build_series_viewer", "series_payload", "read_pvd"]
