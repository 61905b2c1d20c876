"""The report: run every comparison, then write ``report.md`` and ``index.html``.

Each comparison fills one :class:`~validation.results.Section`; one that raises is kept
with its error and marked failed, and the rest still run. Every check is marked pass or
fail against ``tolerances.toml``; a tolerance no comparison evaluated is listed as failed
too, so the table of checks is complete by construction.
"""

from __future__ import annotations

import datetime
import html
import json
import os
import platform
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from . import (backing, contact_methods, convergence, energy, frequencies, pareto,
               scene_convergence, shapes, stability)
from . import plate
from . import executor
from .results import LEVELS, Check, Section, format_value, write_csv
from .tolerances import Tolerances


@dataclass(frozen=True)
class Comparison:
    """A report section: its key, heading and the function that fills it."""

    key: str
    title: str
    run: Callable[[Section, str, Tolerances], None]


COMPARISONS: tuple[Comparison, ...] = (
    Comparison("shapes", "1. Static buckled shapes", shapes.run),
    Comparison("frequencies", "2. Oscillation frequencies", frequencies.run),
    Comparison("energy", "3. Release energy", energy.run),
    Comparison("convergence", "4. Convergence by node count", convergence.run),
    Comparison("pareto", "5. Accuracy against speed", pareto.run),
    Comparison("stability", "6. Where methods fail", stability.run),
    Comparison("scene_convergence", "7. The card spring scene by node count and step",
               scene_convergence.run),
    Comparison("plate", "8. Plate model", plate.run),
    Comparison("contact_methods", "9. Contact methods side by side", contact_methods.run),
    Comparison("backing", "10. What stands behind a card", backing.run),
)

#: Tables longer than this are linked as CSV with only their first rows shown.
MAX_ROWS_SHOWN = 40


class OutputDirectoryError(OSError):
    """The output directory cannot be created or written."""


def prepare_output(out_dir: str | os.PathLike) -> Path:
    """Create ``out_dir`` (and ``vtk/`` in it) and prove it writable.

    Raises
    ------
    OutputDirectoryError
        Naming the directory and the reason.
    """
    path = Path(out_dir)
    try:
        (path / "vtk").mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        raise OutputDirectoryError(f"cannot write output directory {str(path)!r}: "
                                   f"{err.strerror or err}") from err
    return path


def build_report(out_dir: str | os.PathLike, level: str = "quick",
                 only: Sequence[str] | None = None,
                 tolerances: Tolerances | None = None, workers: int | None = None,
                 scheduler: str | None = None) -> list[Section]:
    """Run the comparisons at ``level`` and write the report into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output directory (created); receives PNG, CSV, ``vtk/``, ``report.md``,
        ``index.html``, ``checks.csv`` and ``summary.json``.
    level : {"quick", "full"}
        ``quick`` for CI (a few minutes), ``full`` for the convergence study.
    only : sequence of str, optional
        Run only these comparison keys (see :data:`COMPARISONS`).
    tolerances : Tolerances, optional
        Default: the packaged ``tolerances.toml``.
    workers, scheduler : optional
        Run the convergence, accuracy-speed and stability jobs on a dask LocalCluster of
        this many workers, or on the cluster at this address (:mod:`validation.executor`);
        default: serially here.

    Returns
    -------
    list of Section
        The sections, with their checks, in report order.

    Raises
    ------
    ValueError
        Unknown level or comparison key.
    OutputDirectoryError
        When ``out_dir`` cannot be written.
    """
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(map(repr, LEVELS))}, got {level!r}")
    keys = [c.key for c in COMPARISONS]
    if only is not None:
        unknown = [k for k in only if k not in keys]
        if unknown:
            raise ValueError(f"unknown comparison {unknown[0]!r}; known: {', '.join(keys)}")
    out = prepare_output(out_dir)
    tolerances = tolerances or Tolerances()
    sections = []
    started = time.perf_counter()
    with executor.using(workers, scheduler):   # the studies' jobs: here, or on dask
        for comp in COMPARISONS:
            if only is not None and comp.key not in only:
                continue
            section = Section(comp.key, comp.title, out)
            t0 = time.perf_counter()
            try:
                comp.run(section, level, tolerances)
            except Exception as err:  # a failed comparison is reported, the others still run
                section.error = f"{type(err).__name__}: {err}"
                section.text.append("Traceback (last lines):\n\n```\n"
                                    + "".join(traceback.format_exc().splitlines(True)[-8:])
                                    + "```")
            section.wall_time = time.perf_counter() - t0
            print(f"[validation] {comp.title}: {'ok' if section.passed else 'FAILED'} "
                  f"({section.wall_time:.1f} s)", flush=True)
            sections.append(section)
    total = time.perf_counter() - started
    missing = _unevaluated(sections, tolerances, only)
    write_outputs(out, sections, level, total, missing)
    return sections


def _unevaluated(sections: list[Section], tolerances: Tolerances,
                 only: Sequence[str] | None) -> list[str]:
    """Tolerance keys no check used (restricted to the sections run; a key a section
    skipped for an absent optional dependency, saying so, is not missing)."""
    used = {c.key for s in sections for c in s.checks}
    skipped = {k for s in sections for k in s.skipped}
    ran = {s.key for s in sections}
    return [k for k in tolerances.keys() if k not in used and k not in skipped and
            (only is None or k.split(".")[0] in ran)]


def all_checks(sections: list[Section]) -> list[tuple[Section, Check]]:
    """Every (section, check) pair, in report order."""
    return [(s, c) for s in sections for c in s.checks]


def write_outputs(out: Path, sections: list[Section], level: str, total: float,
                  missing: list[str]) -> None:
    """``checks.csv``, ``summary.json``, ``report.md`` and ``index.html``."""
    checks = all_checks(sections)
    write_csv(out / "checks.csv", ["section", "tolerance", "case", "measured", "kind", "limit",
                                   "passed", "why"],
              [[s.key, c.key, c.case, c.measured, c.kind, c.limit, c.passed, c.why]
               for s, c in checks])
    passed = all(s.passed for s in sections) and not missing
    summary = dict(level=level, passed=passed, wall_time_s=total, environment=_environment(),
                   sections=[dict(key=s.key, title=s.title, passed=s.passed, error=s.error,
                                  wall_time_s=s.wall_time) for s in sections],
                   checks=[dict(section=s.key, key=c.key, case=c.case, measured=c.measured,
                                kind=c.kind, limit=c.limit, passed=c.passed) for s, c in checks],
                   unevaluated_tolerances=missing)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    (out / "report.md").write_text(_markdown(sections, level, total, missing, passed))
    _write_vtk_viewers(sections)
    (out / "index.html").write_text(_html(sections, level, total, missing, passed))


def _write_vtk_viewers(sections: list[Section]) -> None:
    """A viewer page beside each VTK collection (``NAME.html``, :mod:`debspring.viewer.series`)."""
    from debspring.viewer.series import build_series_viewer
    for s in sections:
        for p in s.vtk:
            build_series_viewer(p, title=f"debspring validation: {s.title} ({p.name})")


def _environment() -> dict:
    import numpy
    import scipy
    import skfem
    return dict(python=platform.python_version(), platform=platform.platform(),
                cpus=os.cpu_count(), numpy=numpy.__version__, scipy=scipy.__version__,
                scikit_fem=getattr(skfem, "__version__", "?"),
                blas_threads=os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
                date=datetime.datetime.now().isoformat(timespec="seconds"))


def _mark(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _rel(path: Path, out: Path) -> str:
    try:
        return Path(path).resolve().relative_to(out.resolve()).as_posix()
    except ValueError:
        return str(path)


def _md_table(columns: Sequence[str], rows: Sequence[Sequence]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(format_value(x).replace("|", "\\|") for x in r) + " |")
    return lines


def _check_rows(checks: list[tuple[Section, Check]]) -> list[list]:
    return [[s.key, c.key.split(".", 1)[1], c.case, c.measured,
             f"{'<=' if c.kind == 'max' else '>='} {c.limit:g}", _mark(c.passed)]
            for s, c in checks]


CHECK_COLUMNS = ["section", "tolerance", "case", "measured", "required", "result"]


def _markdown(sections: list[Section], level: str, total: float, missing: list[str],
              passed: bool) -> str:
    out = sections[0].out_dir if sections else Path(".")
    env = _environment()
    lines = ["# debspring validation report", "",
             f"Level **{level}**, {env['date']}, wall time {total:.1f} s on {env['cpus']} CPUs "
             f"({env['platform']}; Python {env['python']}, NumPy {env['numpy']}, SciPy "
             f"{env['scipy']}, scikit-fem {env['scikit_fem']}; OPENBLAS_NUM_THREADS="
             f"{env['blas_threads']}).", "",
             f"**Overall: {_mark(passed)}** — "
             f"{sum(c.passed for _, c in all_checks(sections))} of "
             f"{len(all_checks(sections))} checks pass; tolerances from "
             "`validation/tolerances.toml`.", "", "## Checks", ""]
    lines += _md_table(CHECK_COLUMNS, _check_rows(all_checks(sections)))
    for key in missing:
        lines.append(f"\n**FAIL**: tolerance `{key}` was not evaluated by any comparison.")
    failed = [s for s in sections if s.error]
    for s in failed:
        lines.append(f"\n**FAIL**: comparison *{s.title}* failed to compute: `{s.error}`")
    lines += ["", "### Why each tolerance", ""]
    seen = set()
    for _, c in all_checks(sections):
        if c.key not in seen:
            seen.add(c.key)
            lines.append(f"* `{c.key}` ({'<=' if c.kind == 'max' else '>='} {c.limit:g}): {c.why}")
    for s in sections:
        lines += ["", f"## {s.title}", "",
                  f"Status: **{_mark(s.passed)}**" + (f" — error: `{s.error}`" if s.error else "")
                  + f"; {s.wall_time:.1f} s.", ""]
        lines += [p + "\n" for p in s.text]
        for f in s.figures:
            lines += [f"![{f.caption}]({_rel(f.path, out)})", "", f"*{f.caption}*", ""]
        for t in s.tables:
            lines += [f"**{t.caption}** ([{t.name}.csv]({_rel(t.path, out)}))", ""]
            lines += _md_table(t.columns, t.rows[:MAX_ROWS_SHOWN])
            if len(t.rows) > MAX_ROWS_SHOWN:
                lines.append(f"\n({len(t.rows) - MAX_ROWS_SHOWN} more rows in the CSV)")
            lines.append("")
        if s.checks:
            lines += ["Checks:", ""] + _md_table(CHECK_COLUMNS, _check_rows([(s, c) for c in s.checks]))
        if s.vtk:
            lines += ["", "VTK for ParaView: " + ", ".join(f"[{_rel(p, out)}]({_rel(p, out)})"
                                                         for p in s.vtk)]
    lines.append("")
    return "\n".join(lines)


_CSS = """body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em;color:#222}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0}td,th{border:1px solid #ccc;
padding:2px 6px;text-align:right}th{background:#eee}.pass{background:#d8f5d0}
.fail{background:#f8d0d0}img{max-width:100%;border:1px solid #ddd}pre{background:#f4f4f4;
padding:0.5em;overflow-x:auto}caption{text-align:left;font-weight:bold;padding:4px 0}"""


def _html_table(columns: Sequence[str], rows: Sequence[Sequence], caption: str = "",
                result_col: int | None = None) -> str:
    parts = ["<table>"]
    if caption:
        parts.append(f"<caption>{caption}</caption>")
    parts.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in columns) + "</tr>")
    for r in rows:
        cls = ""
        if result_col is not None:
            cls = ' class="pass"' if r[result_col] == "PASS" else ' class="fail"'
        parts.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(format_value(x))}</td>"
                                              for x in r) + "</tr>")
    parts.append("</table>")
    return "\n".join(parts)


def _html(sections: list[Section], level: str, total: float, missing: list[str],
          passed: bool) -> str:
    out = sections[0].out_dir if sections else Path(".")
    env = _environment()
    checks = all_checks(sections)
    body = [f"<h1>debspring validation report</h1><p>Level <b>{level}</b>, {env['date']}, wall "
            f"time {total:.1f} s on {env['cpus']} CPUs ({html.escape(env['platform'])}; Python "
            f"{env['python']}, NumPy {env['numpy']}, SciPy {env['scipy']}, scikit-fem "
            f"{env['scikit_fem']}).</p>",
            f"<p class=\"{'pass' if passed else 'fail'}\"><b>Overall: {_mark(passed)}</b> — "
            f"{sum(c.passed for _, c in checks)} of {len(checks)} checks pass (tolerances from "
            "<code>validation/tolerances.toml</code>).</p><h2>Checks</h2>",
            _html_table(CHECK_COLUMNS, _check_rows(checks), result_col=5)]
    for key in missing:
        body.append(f"<p class='fail'>FAIL: tolerance <code>{key}</code> was not evaluated.</p>")
    for s in sections:
        if s.error:
            body.append(f"<p class='fail'>FAIL: <i>{html.escape(s.title)}</i> failed to compute: "
                        f"<code>{html.escape(s.error)}</code></p>")
    body.append("<h3>Why each tolerance</h3><ul>")
    seen = set()
    for _, c in checks:
        if c.key not in seen:
            seen.add(c.key)
            body.append(f"<li><code>{c.key}</code> ({'&le;' if c.kind == 'max' else '&ge;'} "
                        f"{c.limit:g}): {html.escape(c.why)}</li>")
    body.append("</ul>")
    for s in sections:
        body.append(f"<h2>{html.escape(s.title)}</h2><p class=\"{'pass' if s.passed else 'fail'}\">"
                    f"Status: <b>{_mark(s.passed)}</b>"
                    + (f" — error: <code>{html.escape(s.error)}</code>" if s.error else "")
                    + f"; {s.wall_time:.1f} s.</p>")
        for p in s.text:
            if p.startswith("Traceback"):
                body.append(f"<pre>{html.escape(p)}</pre>")
            else:
                body.append(f"<p>{html.escape(p)}</p>")
        for f in s.figures:
            body.append(f"<figure><img src=\"{_rel(f.path, out)}\" alt=\"{html.escape(f.caption)}\">"
                        f"<figcaption>{html.escape(f.caption)}</figcaption></figure>")
        for t in s.tables:
            cap = (f"{html.escape(t.caption)} (<a href=\"{_rel(t.path, out)}\">{t.name}.csv</a>)")
            body.append(_html_table(t.columns, t.rows[:MAX_ROWS_SHOWN], cap))
            if len(t.rows) > MAX_ROWS_SHOWN:
                body.append(f"<p>({len(t.rows) - MAX_ROWS_SHOWN} more rows in the CSV)</p>")
        if s.checks:
            body.append(_html_table(CHECK_COLUMNS, _check_rows([(s, c) for c in s.checks]),
                                    "Checks", result_col=5))
        if s.vtk:
            body.append("<p>VTK for ParaView: " + ", ".join(
                f"<a href=\"{_rel(p, out)}\">{_rel(p, out)}</a>" for p in s.vtk) + "</p>")
            pages = [p.with_suffix(".html") for p in s.vtk if p.with_suffix(".html").is_file()]
            body.append("<p>In the browser, with a slider over the cases, modes or time: " + ", ".join(
                f"<a href=\"{_rel(v, out)}\">{_rel(v, out)}</a>" for v in pages) + "</p>")
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>debspring validation"
            f"</title><style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n")
