"""What a comparison hands to the report: tables (CSV), figures (PNG), checks, VTK files.

A :class:`Section` is filled by one comparison module; :mod:`validation.report` turns the
sections into ``report.md`` and ``index.html``. Keeping the results as plain data (no
formatting here) lets the tests read the same numbers the report prints.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

#: Report levels: ``quick`` for CI (minutes), ``full`` for the convergence study.
LEVELS = ("quick", "full")


@dataclass(frozen=True)
class Check:
    """One measured value held to a tolerance of ``tolerances.toml``.

    Attributes
    ----------
    key : str
        Tolerance id ``section.name``.
    case : str
        What was measured (node count, support, end ratio...).
    measured : float
        Measured value, in the tolerance's units.
    limit : float
        The tolerance.
    kind : {"max", "min"}
        ``max``: pass when measured <= limit; ``min``: pass when measured >= limit.
    why : str
        The tolerance's comment from ``tolerances.toml``.
    """

    key: str
    case: str
    measured: float
    limit: float
    kind: str
    why: str = ""

    @property
    def passed(self) -> bool:
        """True when the measured value is finite and on the right side of the limit."""
        if not math.isfinite(self.measured):
            return False
        return self.measured <= self.limit if self.kind == "max" else self.measured >= self.limit


@dataclass(frozen=True)
class Table:
    """A table written as CSV; ``rows`` hold numbers or strings, one per column."""

    name: str
    caption: str
    columns: Sequence[str]
    rows: Sequence[Sequence[Any]]
    path: Path | None = None


@dataclass(frozen=True)
class Figure:
    """A PNG figure already written to ``path``."""

    path: Path
    caption: str


@dataclass
class Section:
    """Everything one comparison produced.

    Attributes
    ----------
    key, title : str
        Short id (``shapes``, ``frequencies``...) and heading.
    text : list of str
        Markdown paragraphs: what was compared and what it shows.
    tables, figures, checks : lists
        Outputs; tables are written to CSV by :meth:`add_table`.
    vtk : list of Path
        ``.pvd`` collections written for ParaView.
    error : str or None
        Set when the comparison failed to compute; the report marks it failed.
    wall_time : float
        Seconds it took.
    skipped : list of str
        Tolerance keys it did not evaluate because an optional dependency is absent (the
        section's text says which); they are not counted as unevaluated.
    """

    key: str
    title: str
    out_dir: Path
    text: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    vtk: list[Path] = field(default_factory=list)
    error: str | None = None
    wall_time: float = 0.0
    skipped: list[str] = field(default_factory=list)

    def add_table(self, name: str, caption: str, columns: Sequence[str],
                  rows: Sequence[Sequence[Any]]) -> Table:
        """Write ``rows`` to ``out_dir/<name>.csv`` and keep the table for the report."""
        path = self.out_dir / f"{name}.csv"
        write_csv(path, columns, rows)
        table = Table(name, caption, list(columns), [list(r) for r in rows], path)
        self.tables.append(table)
        return table

    def add_figure(self, path: Path, caption: str) -> None:
        """Keep a PNG already saved at ``path``."""
        self.figures.append(Figure(Path(path), caption))

    @property
    def passed(self) -> bool:
        """No error and every check passed."""
        return self.error is None and all(c.passed for c in self.checks)


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Write a CSV file with a header row; floats keep full precision (repr)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([repr(float(x)) if isinstance(x, float) else x for x in row])


def format_value(x: Any) -> str:
    """Short text for a table cell: 4 significant digits for floats."""
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        return f"{x:.4g}"
    return str(x)
