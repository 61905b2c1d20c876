"""``index.html`` of a sweep: the status of the points, the main columns of the table, the
charts, and links to results.csv, results.parquet and the kept runs."""

from __future__ import annotations

import html
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: Columns shown in the page (the CSV has them all).
SHOWN = ("status", "wall_time_s", "card1.ejection_speed", "card1.ejection_angle",
         "card1.leave_time", "card1.first_ground_x", "card1.rest_center_x", "energy_closure",
         "message")
_CSS = """body{font-family:sans-serif;max-width:1300px;margin:auto;padding:1em;color:#222}
table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;
text-align:right}th{background:#eee}.bad{background:#f8d0d0}img{max-width:100%;
border:1px solid #ddd}"""


def _cell(x: Any) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.6g}"
    return html.escape(str(x))


def write_index(out_dir: Path, rows: Sequence[Mapping[str, Any]], varied: Sequence[str],
                figures: Sequence[tuple[Path, str]], n_points: int) -> Path:
    """Write ``out_dir/index.html``; returns its path."""
    counts = Counter(r["status"] for r in rows)
    cols = ["point", *varied, *SHOWN] + (["run_dir"] if any("run_dir" in r for r in rows) else [])
    body = [f"<h1>debspring sweep</h1><p>{len(rows)} of {n_points} points done ("
            + ", ".join(f"{n} {html.escape(s)}" for s, n in sorted(counts.items()))
            + f"); varied: {', '.join(f'<code>{html.escape(k)}</code>' for k in varied)}. "
            "The whole table, every card's observables and energy books (SI units): "
            "<a href=\"results.csv\">results.csv</a>, "
            "<a href=\"results.parquet\">results.parquet</a>.</p>",
            "<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols) + "</tr>"]
    for r in rows:
        cls = "" if r["status"] == "ok" else " class=\"bad\""
        cells = []
        for c in cols:
            if c == "run_dir" and r.get(c):
                cells.append(f"<td><a href=\"{html.escape(r[c])}/\">{html.escape(r[c])}</a></td>")
            else:
                cells.append(f"<td>{_cell(r.get(c))}</td>")
        body.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    body.append("</table>")
    for path, caption in figures:
        body.append(f"<figure><img src=\"{html.escape(path.name)}\" alt=\"{html.escape(caption)}\">"
                    f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    page = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>debspring sweep</title>"
            f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n")
    path = out_dir / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
