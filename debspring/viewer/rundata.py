"""A card spring run as the viewer needs it, read back from its output directory.

``debspring spring`` and ``card_spring(..., out=DIR)`` write (:mod:`debspring.io`):
``cards.pvd`` listing ``frames/cards_#####.vtu`` with their times (s), each frame the
cards' quad strips (x, +-b/2, y) with cell data ``phase``; ``summary.json`` (the
summary and the scene parameters) and ``energy.csv`` (the deck's energies per saved step,
J). The node chains (x, y) in the bending plane are the strips' first edge.
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshio
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class ViewerError(ValueError):
    """A directory holds no run the viewer can show; the message says what is missing."""


@dataclass
class RunData:
    """The frames, energies and summary of one run.

    Attributes
    ----------
    times : (T,) frame times, s.
    positions : (T, C, N, 2) node positions, m.
    phases : (T, C) phase numbers (1 held, 2 release, 3 flight, 0 rest).
    params : scene parameters by section (summary.json "parameters").
    summary : summary.json without "parameters" ({} when the file is missing).
    energy_header : energy.csv columns; energy : (E, K) its rows (s, J).
    notes : what the page must say about the data (a run that stopped early, ...).
    """

    times: Array
    positions: Array
    phases: NDArray[np.int64]
    params: dict[str, Any]
    summary: dict[str, Any]
    energy_header: list[str] = field(default_factory=list)
    energy: Array = field(default_factory=lambda: np.zeros((0, 0)))
    notes: list[str] = field(default_factory=list)

    @property
    def faces(self) -> list[str]:
        """Face of each card ("AS", ...), from the summary or the scene's deck."""
        cards = self.summary.get("cards") or []
        if len(cards) == self.positions.shape[1]:
            return [c["face"] for c in cards]
        from ..scene import DeckConfig
        deck = DeckConfig(faces=tuple(self.params["deck"]["faces"]))
        return [deck.face(i) for i in range(self.positions.shape[1])]


def read_pvd(path: Path) -> list[tuple[float, str]]:
    """(time in s, file relative to the .pvd) of each dataset of a ParaView collection."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def read_frame(path: Path) -> tuple[Array, NDArray[np.int64]]:
    """Node chains (C, N, 2) in m and phases (C,) of one frame file of :mod:`debspring.io`."""
    mesh = meshio.read(path)
    card = np.asarray(mesh.point_data["card"])
    c = int(card.max()) + 1
    pts = np.asarray(mesh.points, float).reshape(c, -1, 2, 3)[:, :, 0]
    phase = np.asarray(mesh.cell_data["phase"][0]).reshape(c, -1)[:, 0]
    return np.stack([pts[..., 0], pts[..., 2]], axis=-1), phase.astype(np.int64)


def _read_energy(path: Path) -> tuple[list[str], Array]:
    if not path.is_file():
        return [], np.zeros((0, 0))
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        return rows[0] if rows else [], np.zeros((0, len(rows[0]) if rows else 0))
    return rows[0], np.array(rows[1:], float)


def load_run(directory: str | Path, scene=None) -> RunData:
    """Read a run's output directory.

    Parameters
    ----------
    directory : the output directory.
    scene : the Scene that ran, for a run that did not write summary.json (it was
        killed): its parameters say what the cards, the hand and the floor are.

    Raises
    ------
    ViewerError
        When ``directory`` has no ``cards.pvd`` listing frames, a listed frame is missing,
        or neither summary.json nor ``scene`` says what the cards are.
    """
    d = Path(directory)
    pvd = d / "cards.pvd"
    entries = read_pvd(pvd) if pvd.is_file() else []
    if not entries:
        raise ViewerError(f"no frames in {str(d)!r}: expected cards.pvd listing frames/*.vtu, "
                          "as debspring spring writes them")
    missing = [f for _, f in entries if not (d / f).is_file()]
    if missing:
        raise ViewerError(f"{str(d)!r}: cards.pvd lists {len(missing)} frame files that are not "
                          f"there, the first {missing[0]!r}")
    summary_path = d / "summary.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    elif scene is not None:
        summary = {"scene": scene.name, "status": "unfinished", "parameters": scene.to_dict(),
                   "message": "there is no summary.json, the run did not finish writing its "
                              f"outputs; drawn with the parameters of scene {scene.source}"}
    else:
        raise ViewerError(f"no summary.json in {str(d)!r}: the scene parameters (card size, hand, "
                          "floor) are needed to draw the run; give the scene that ran (--scene)")
    params = summary.pop("parameters", None)
    if not params:
        raise ViewerError(f"{str(summary_path)!r} has no 'parameters': not written by debspring spring")
    frames = [read_frame(d / f) for _, f in entries]
    header, energy = _read_energy(d / "energy.csv")
    run = RunData(np.array([t for t, _ in entries]), np.stack([q for q, _ in frames]),
                  np.stack([p for _, p in frames]), params, summary, header, energy)
    run.notes += stopped_notes(run)
    return run


def stopped_notes(run: RunData) -> list[str]:
    """What the page says about a run that did not end with every card at rest."""
    s = run.summary
    status = s.get("status", "ok")
    cards = s.get("cards") or []
    rest = sum(c.get("rest_time") is not None for c in cards)
    t_end = float(run.times[-1])
    if status != "ok":
        why = s.get("message") or "no message"
        return [f"This run stopped early (status '{status}'): {why}. Its frames end at "
                f"t = {t_end:.4g} s; {rest} of {len(cards)} cards came to rest."]
    if cards and rest < len(cards):
        return [f"The run ended at t = {t_end:.4g} s (flight.max_time) with {rest} of "
                f"{len(cards)} cards at rest."]
    return []
