"""Matplotlib set up for files only (Agg backend: no display on CI machines)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)


def new_figure(ncols: int = 1, nrows: int = 1, width: float = 6.4, height: float = 4.4):
    """A figure and its axes, sized in inches per panel."""
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows),
                             squeeze=False)
    return fig, axes


def save(fig, path: Path) -> Path:
    """Save ``fig`` as PNG at 110 dpi and close it (figures are many; memory is not)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
