"""The viewer page: one self-contained HTML file with three.js embedded, for file://.

The page holds the run as JSON in a ``<script type="application/json">`` element: the
node positions of every frame as little-endian float64 in base64 (the values of the VTK
series, bit for bit), the phases, the hand capsules of :mod:`debspring.viewer.geometry`,
the frozen stack, the floor, a default camera, the energy budget and the summary table.
``viewer.js`` draws it with three.js (r160, from npm, MIT licence, vendored in
``vendor/``); the page needs no network and no server.

A run whose frames would make the page larger than :data:`PAGE_BUDGET` (a 52-card deck)
keeps every k-th frame (and the last), and the page says so.
"""

from __future__ import annotations

import base64
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from . import geometry
from .rundata import RunData

#: Largest page the frames may make, bytes: the page stays under 50 MB with its script.
PAGE_BUDGET = 45_000_000
#: Energy rows kept for the chart (every k-th saved step and the last).
ENERGY_POINTS = 1500
#: The three.js build embedded in every page.
THREE_FILE = "three-0.160.1.cjs"
#: Energy columns of energy.csv drawn in the chart, with their labels (J).
ENERGY_SERIES = (("elastic_J", "elastic"), ("kinetic_J", "kinetic"),
                 ("gravitational_J", "gravitational (y = 0 at the thumb)"),
                 ("hand_J", "hand work"), ("damping_J", "damping (dissipated)"),
                 ("drag_J", "air drag (dissipated)"), ("friction_J", "friction (dissipated)"),
                 ("contact_J", "contact (dissipated)"), ("numerical_J", "numerical (dissipated)"))


def b64(a: np.ndarray, dtype: str) -> str:
    """Base64 of an array as little-endian ``dtype`` ("<f8", "<i1", ...), C order."""
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def frame_bytes(n_cards: int, n_nodes: int) -> int:
    """Bytes one frame adds to the page: positions, phases, hand capsules, time."""
    raw = 8 * n_cards * n_nodes * 2 + n_cards + 8 * 4 * 7
    return math.ceil(raw * 4 / 3) + 20


def decimation(n_frames: int, n_cards: int, n_nodes: int, budget: int = PAGE_BUDGET) -> int:
    """Keep every k-th frame so that the frames take at most ``budget`` bytes; returns k."""
    if n_frames < 1:
        raise ValueError(f"n_frames = {n_frames!r}: a page needs at least one frame")
    return max(1, math.ceil(n_frames * frame_bytes(n_cards, n_nodes) / budget))


def picks(n_frames: int, stride: int) -> np.ndarray:
    """Indices of the frames kept: every ``stride``-th and the last."""
    keep = np.arange(0, n_frames, stride)
    return keep if keep[-1] == n_frames - 1 else np.append(keep, n_frames - 1)


def _energy(run: RunData) -> dict[str, Any]:
    if not len(run.energy) or "time_s" not in run.energy_header:
        return {"times": [], "series": []}
    col = {name: i for i, name in enumerate(run.energy_header)}
    rows = run.energy[picks(len(run.energy), max(1, math.ceil(len(run.energy) / ENERGY_POINTS)))]
    series = [{"name": label, "values": rows[:, col[key]].tolist()}
              for key, label in ENERGY_SERIES if key in col]
    return {"times": rows[:, col["time_s"]].tolist(), "series": series}


def _table(run: RunData) -> dict[str, Any]:
    """The summary table: one row a card (s, m/s, deg, m)."""
    cols = ["card", "release (s)", "ejection speed (m/s)", "ejection angle (deg)",
            "first ground (s)", "at x (m)", "landed on", "rest (s)", "rest at x, y (m)"]
    rows = []
    for c in run.summary.get("cards") or []:
        centre = c.get("rest_center")
        rows.append([c.get("face"), c.get("release_time"), c.get("ejection_speed"),
                     c.get("ejection_angle"), c.get("first_ground_time"), c.get("first_ground_x"),
                     c.get("landed_on"), c.get("rest_time"),
                     ", ".join(f"{v:.4g}" for v in centre) if centre else None])
    return {"columns": cols, "rows": rows}


def run_payload(run: RunData, budget: int = PAGE_BUDGET) -> dict[str, Any]:
    """The JSON the page carries for a run (see the module docstring)."""
    t, c, n, _ = run.positions.shape
    stride = decimation(t, c, n, budget)
    keep = picks(t, stride)
    q, ph = run.positions[keep], run.phases[keep]
    notes = list(run.notes)
    if stride > 1:
        notes.append(f"Decimated in time: the page shows every {stride}th of the run's {t} "
                     f"frames ({len(keep)} kept) to stay under {budget / 1e6:.0f} MB; the VTK "
                     "series cards.pvd has them all.")
    p = run.params
    ground, xmin, xmax = geometry.floor_extent(q, p)
    return {
        "kind": "run",
        "title": f"debspring card spring: scene {run.summary.get('scene', p.get('name', '?'))}",
        "notes": notes,
        "stride": stride, "frames_run": t,
        "card": {k: float(p["card"][k]) for k in ("length", "width", "thickness")},
        "faces": run.faces, "n_cards": c, "n_nodes": n, "n_frames": len(keep),
        "times": run.times[keep].tolist(),
        "positions": b64(q, "<f8"), "phases": b64(ph, "<i1"),
        "hand": b64(geometry.hand_capsules(q, ph, p), "<f8"),
        "stack": geometry.stack_curves(run.positions[0], p).tolist(),
        "floor": {"z": ground, "xmin": xmin, "xmax": xmax},
        "camera": geometry.camera(run.positions, p),
        "energy": _energy(run), "table": _table(run),
    }


def _asset(name: str) -> str:
    return resources.files("debspring.viewer").joinpath(name).read_text(encoding="utf-8")


def render_page(payload: dict[str, Any]) -> str:
    """The HTML page for a payload (a run's or a series'), three.js and viewer.js inline."""
    data = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    three = _asset(f"vendor/{THREE_FILE}")
    page = _asset("template.html")
    for marker, text in (("/*@TITLE@*/", _escape(payload["title"])),
                         ("/*@DATA@*/", data),
                         ("/*@THREE@*/", "(function(){var exports={};\n" + three
                          + "\nwindow.THREE=exports;})();"),
                         ("/*@VIEWER@*/", _asset("viewer.js"))):
        page = page.replace(marker, text, 1)
    return page


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def write_page(payload: dict[str, Any], path: str | Path) -> Path:
    """Write the page for ``payload`` to ``path``; returns the path."""
    path = Path(path)
    path.write_text(render_page(payload), encoding="utf-8")
    return path
