"""Interactive offline viewer of a card spring run: ``viewer.html`` in its output directory.

:func:`build_viewer` reads a run's output directory (:mod:`debspring.viewer.rundata`) and
writes one self-contained page (:mod:`debspring.viewer.page`) that works from the file
system: the cards with their faces, the hand, the rest of the deck and the floor in 3-D
(three.js), play, pause, a time slider and speeds from 1/20x to 1x, the energy budget
against time with a cursor, and the summary table. ``debspring view DIR`` does the same
from the command line; every run with an output directory writes one.
"""

from __future__ import annotations

from pathlib import Path

from .page import run_payload, write_page
from .rundata import RunData, ViewerError, load_run

__all__ = ["build_viewer", "load_run", "RunData", "ViewerError", "VIEWER_NAME"]

#: File name of the page in a run's output directory.
VIEWER_NAME = "viewer.html"


def build_viewer(directory: str | Path, path: str | Path | None = None, scene=None) -> Path:
    """Write the viewer page of the run in ``directory``.

    Parameters
    ----------
    directory : a run's output directory (cards.pvd, frames/, summary.json, energy.csv).
    path : the page to write (default ``directory/viewer.html``).
    scene : the Scene that ran, needed only where summary.json is missing (a killed run).

    Returns
    -------
    The path written.

    Raises
    ------
    ViewerError
        (a ValueError) when the directory holds no frames or no summary.json.
    """
    run = load_run(directory, scene)
    return write_page(run_payload(run), path or Path(directory) / VIEWER_NAME)
