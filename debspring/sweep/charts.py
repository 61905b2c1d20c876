"""Charts of a sweep (matplotlib PNG): each observable against each varied key, and a heat
map of card 1's observables when two keys vary over a grid.

With one varied key every card is drawn (one line a card); with several, card 1 is drawn
with one line for each combination of the other keys (at most :data:`MAX_LINES`, else
points only). Points without a value (failed, or the card never left) are gaps.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: Card observables charted: (column suffix, axis label with SI unit).
CARD_OBSERVABLES = (("ejection_speed", "ejection speed, m/s"),
                    ("ejection_angle", "ejection angle, deg"),
                    ("leave_time", "time it leaves the hand, s"),
                    ("first_ground_x", "first landing x, m"),
                    ("rest_center_x", "rest x, m"),
                    ("rest_angle", "rest angle, deg"))
#: Run observables charted.
RUN_OBSERVABLES = (("phase_one.settle_time_s", "phase I settle time, s"),
                   ("energy_closure", "energy closure (relative)"),
                   ("wall_time_s", "wall time of the point, s"))
_CARD_COLUMN = re.compile(r"^card(\d+)\.")
#: Most lines drawn in one panel.
MAX_LINES = 8


def _float(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _label(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _numeric(rows: Sequence[Mapping[str, Any]], key: str) -> bool:
    return all(isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)
               for r in rows)


def n_cards(rows: Sequence[Mapping[str, Any]]) -> int:
    """Most cards any row has."""
    found = (_CARD_COLUMN.match(k) for r in rows for k in r)
    return max((int(m.group(1)) for m in found if m), default=0)


def _series(column: str, cards: int, others: list[str]) -> list[tuple[str, str]]:
    """(table column, legend name) of the lines of one panel: every card when one key
    varies, card 1 when several do; a run observable has one line."""
    if not column.startswith("card."):
        return [(column, "")]
    suffix = column[len("card."):]
    if others or cards <= 1:
        return [(f"card1.{suffix}", "card 1")]
    return [(f"card{k}.{suffix}", f"card {k}") for k in range(1, cards + 1)]


def write_charts(out_dir: Path, rows: Sequence[Mapping[str, Any]], varied: Sequence[str],
                 grid: bool = True) -> list[tuple[Path, str]]:
    """Write ``chart_<key>.png`` for every varied key (and ``heatmap.png`` for a 2-key
    grid) into ``out_dir``; returns (path, caption) of each."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cards = n_cards(rows)
    figures = []
    for key in varied:
        fig = _line_chart(plt, rows, key, [k for k in varied if k != key], cards)
        path = out_dir / f"chart_{key}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figures.append((path, f"Observables against {key}"))
    if grid and len(varied) == 2:
        fig = _heat_map(plt, rows, varied)
        path = out_dir / "heatmap.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figures.append((path, f"Card 1 over the grid of {varied[0]} and {varied[1]}"))
    return figures


def _grid_axes(plt, n: int, width: float = 3.6, height: float = 2.8):
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def _line_chart(plt, rows, key: str, others: list[str], cards: int):
    panels = [(f"card.{c}", label) for c, label in CARD_OBSERVABLES] + list(RUN_OBSERVABLES)
    fig, axes = _grid_axes(plt, len(panels))
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(o) for o in others), []).append(r)
    connect = len(groups) <= MAX_LINES
    numeric = _numeric(rows, key)
    for ax, (column, label) in zip(axes, panels):
        lines = _series(column, cards, others)
        for g, (values, members) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
            members = sorted(members, key=lambda r: _float(r[key]) if numeric else str(r[key]))
            x = [r[key] if numeric else str(r[key]) for r in members]
            tag = ", ".join(f"{o}={_label(v)}" for o, v in zip(others, values))
            for c, (col, name) in enumerate(lines):
                text = ", ".join(t for t in (name if len(lines) > 1 else "", tag) if t)
                ax.plot(x, [_float(r.get(col)) for r in members], "o-" if connect else "o",
                        ms=4, color=f"C{(g + c) % 10}", label=text or None)
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        if numeric and _log_spaced(rows, key):
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
        if connect and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    fig.suptitle(f"card spring sweep: observables against {key}", fontsize=10)
    return fig


def _log_spaced(rows, key: str) -> bool:
    """True when the key's values are positive and span more than a decade."""
    x = sorted({_float(r[key]) for r in rows})
    return len(x) > 2 and x[0] > 0 and x[-1] / x[0] > 10.0


def _heat_map(plt, rows, varied: Sequence[str]):
    import numpy as np
    kx, ky = varied[1], varied[0]
    xs = sorted({r[kx] for r in rows}, key=lambda v: (_float(v), str(v)))
    ys = sorted({r[ky] for r in rows}, key=lambda v: (_float(v), str(v)))
    panels = [(f"card1.{c}", label) for c, label in CARD_OBSERVABLES] + list(RUN_OBSERVABLES)
    fig, axes = _grid_axes(plt, len(panels), 4.0, 3.2)
    for ax, (column, label) in zip(axes, panels):
        img = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            img[ys.index(r[ky]), xs.index(r[kx])] = _float(r.get(column))
        im = ax.imshow(img, origin="lower", aspect="auto", cmap="viridis")
        for (i, j), v in np.ndenumerate(img):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6, color="w")
        ax.set_xticks(range(len(xs)), [_label(v) for v in xs], fontsize=6, rotation=45)
        ax.set_yticks(range(len(ys)), [_label(v) for v in ys], fontsize=6)
        ax.set_xlabel(kx, fontsize=7)
        ax.set_ylabel(ky, fontsize=7)
        ax.set_title(label, fontsize=8)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle("card spring sweep: heat maps (card 1; blank: no value)", fontsize=10)
    return fig
