"""Files of a card spring run: the VTK time series, summary.json, CSV tables, figure 1.

Every card is written as a surface of its real width: its node chain (x, y) in the bending
plane becomes the quad strip (x, +-b/2, y) in 3-D, z up, so ParaView and pyvista show
the cards as they are. One unstructured grid (.vtu, through meshio) per frame holds all
cards, with point data ``uv`` (texture coordinates along and across the card), ``speed``
(m/s) and ``card``; the collection ``cards.pvd`` lists the frames with their times (s).
Frames are written as the run goes and ``cards.pvd`` is rewritten every few frames, so a
run that stops keeps what it computed.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def card_surface(chains: Array, width: float) -> tuple[Array, NDArray[np.int64], Array]:
    """Quad-strip surfaces of C cards.

    Parameters
    ----------
    chains : (C, N, 2) node positions in the bending plane, m.
    width : card width b, m.

    Returns
    -------
    points (2 C N, 3) m, quads (C (N - 1), 4), uv (2 C N, 2) texture coordinates in [0, 1].
    """
    c, n, _ = chains.shape
    pts = np.empty((c, n, 2, 3))
    pts[..., 0] = chains[..., 0, None]
    pts[..., 1] = np.array([-0.5 * width, 0.5 * width])
    pts[..., 2] = chains[..., 1, None]
    seg = np.linalg.norm(np.diff(chains, axis=1), axis=2)
    s = np.concatenate([np.zeros((c, 1)), np.cumsum(seg, axis=1)], axis=1)
    u = s / np.where(s[:, -1:] > 0, s[:, -1:], 1.0)
    uv = np.empty((c, n, 2, 2))
    uv[..., 0] = u[..., None]
    uv[..., 1] = np.array([0.0, 1.0])
    base = (np.arange(c)[:, None] * n + np.arange(n - 1)[None]) * 2
    quads = np.stack([base, base + 2, base + 3, base + 1], axis=-1).reshape(-1, 4)
    return pts.reshape(-1, 3), quads, uv.reshape(-1, 2)


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    """A ParaView collection of (time in s, file name relative to ``path``)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path.with_suffix(".pvd.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    tmp.replace(path)


class FrameWriter:
    """Writes ``DIR/frames/cards_#####.vtu`` per frame and ``DIR/cards.pvd``.

    Parameters
    ----------
    out : output directory (created).
    scene : the Scene (for the card width).
    """

    def __init__(self, out: Path, scene) -> None:
        self.out = Path(out)
        (self.out / "frames").mkdir(parents=True, exist_ok=True)
        self.width = scene.card.card().width
        self.entries: list[tuple[float, str]] = []
        self.previous: Array | None = None
        self.previous_t: float | None = None

    def write(self, t: float, positions: Array, phases, faces) -> None:
        """Write one frame: positions (C, N, 2) in m at time ``t`` (s)."""
        pts, quads, uv = card_surface(positions, self.width)
        c, n, _ = positions.shape
        speed = np.zeros((c, n))
        if self.previous is not None and self.previous.shape == positions.shape and t > self.previous_t:
            speed = np.linalg.norm(positions - self.previous, axis=2) / (t - self.previous_t)
        card = np.repeat(np.arange(c), 2 * n).astype(np.int32)
        mesh = meshio.Mesh(pts, [("quad", quads)],
                           point_data={"uv": uv, "speed": np.repeat(speed.ravel(), 2),
                                       "card": card},
                           cell_data={"phase": [np.repeat(np.asarray(phases, np.int32), n - 1)]})
        name = f"frames/cards_{len(self.entries):05d}.vtu"
        meshio.write(self.out / name, mesh, binary=True)
        self.entries.append((t, name))
        self.previous, self.previous_t = positions.copy(), t
        if len(self.entries) % 10 == 1:
            write_pvd(self.out / "cards.pvd", self.entries)

    def close(self) -> None:
        """Write the final collection file."""
        write_pvd(self.out / "cards.pvd", self.entries)


def _clean(x):
    """JSON-safe values: numpy scalars to Python, non-finite to None."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def write_summary(result, path: Path) -> None:
    """summary.json: per card release time, ejection speed and angle, first ground contact,
    rest position and energy budget; the run's status, penetrations, energy closure."""
    path.write_text(json.dumps(_clean(result.summary()), indent=2), encoding="utf-8")


def write_csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def write_outputs(result, out: Path) -> None:
    """summary.json, energy.csv, cards.csv, phase_one.csv, figure1.png and, when ``out``
    holds the run's frames (cards.pvd), the interactive viewer.html into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_summary(result, out / "summary.json")
    if len(result.energy):
        write_csv(out / "energy.csv", ["time_s"] + [f"{c}_J" for c in result.ENERGY_COLUMNS],
                  np.column_stack([result.energy_times, result.energy]).tolist())
    rows = []
    for c in result.cards:
        d = c.as_dict()
        e = d.pop("energy")
        center = d.pop("rest_center") or (None, None)
        rows.append(list(d.values()) + list(center) + list(e.values()))
    if result.cards:
        d = result.cards[0].as_dict()
        e = d.pop("energy")
        d.pop("rest_center")
        write_csv(out / "cards.csv", list(d) + ["rest_x", "rest_y"] + [f"energy_{k}" for k in e], rows)
    p1 = result.phase_one
    write_csv(out / "phase_one.csv", ["controller", "time_s", "end_to_end_m"],
              [["pd", t, d] for t, d in zip(p1.times, p1.distance)] +
              ([["constant", t, d] for t, d in zip(p1.uncontrolled_times, p1.uncontrolled_distance)]
               if p1.uncontrolled_times is not None else []))
    plot_phase_one(p1, out / "figure1.png")
    if len(result.times) and (out / "cards.pvd").is_file():   # the frames FrameWriter wrote
        from .viewer import build_viewer
        build_viewer(out)


def plot_phase_one(p1, path: Path) -> None:
    """Figure 1 of the paper as data: end-to-end distance over time with and without PD."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot(p1.times, 1e3 * p1.distance, label=f"PD hand (settles at {p1.settle_time:.3f} s)"
            if p1.settle_time is not None else "PD hand")
    if p1.uncontrolled_times is not None:
        st = p1.uncontrolled_settle_time
        lab = f"constant push (settles at {st:.3f} s)" if st is not None else \
            f"constant push (not settled in {p1.uncontrolled_times[-1]:.2f} s)"
        ax.plot(p1.uncontrolled_times, 1e3 * p1.uncontrolled_distance, label=lab, alpha=0.8)
    ax.axhline(1e3 * p1.target, color="k", lw=0.8, ls="--", label="target d*")
    ax.axhspan(1e3 * 0.99 * p1.target, 1e3 * 1.01 * p1.target, color="k", alpha=0.08, label="+-1 %")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("end-to-end distance (mm)")
    ax.set_title("Phase I: bending (paper fig. 1)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
