"""CI: the quick validation report meets every tolerance of validation/tolerances.toml.

The report runs once per test session (the ``quick_report`` fixture of conftest.py); each tolerance is
its own test, so a failure names the tolerance, the case, the measured value and the limit.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from validation.tolerances import Tolerances

TOLERANCES = Tolerances()


def test_every_comparison_computed(quick_report):
    _, sections = quick_report
    assert [s.key for s in sections] == ["shapes", "frequencies", "energy", "convergence",
                                         "pareto", "stability", "scene_convergence", "plate",
                                         "contact_methods", "backing"]
    errors = {s.key: s.error for s in sections if s.error}
    assert not errors, f"comparisons failed to compute: {errors}"


@pytest.mark.parametrize("key", TOLERANCES.keys())
def test_tolerance(quick_report, key):
    _, sections = quick_report
    checks = [c for s in sections for c in s.checks if c.key == key]
    assert checks, f"no comparison evaluated tolerance {key}"
    failed = [f"{c.case}: measured {c.measured:.4g}, required {c.kind} {c.limit:g}"
              for c in checks if not c.passed]
    assert not failed, f"{key} ({TOLERANCES[key].why}): " + "; ".join(failed)


def test_report_files(quick_report):
    out, sections = quick_report
    md = (out / "report.md").read_text()
    html = (out / "index.html").read_text()
    for s in sections:
        for fig in s.figures:
            assert fig.path.is_file() and fig.path.stat().st_size > 10_000
            assert fig.path.name in md and fig.path.name in html
        for table in s.tables:
            assert table.path.is_file()
            assert len(table.path.read_text().splitlines()) == len(table.rows) + 1
    n_checks = sum(len(s.checks) for s in sections)
    assert md.count("| PASS |") + md.count("| FAIL |") >= n_checks
    assert "Overall: PASS" in md


def test_vtk_collections_point_at_files(quick_report):
    out, sections = quick_report
    pvds = sorted((out / "vtk").glob("*.pvd"))
    names = {p.stem for p in pvds}
    assert {"shapes", "frequencies_free", "frequencies_clamped_free", "frequencies_pinned",
            "release"} <= names
    for pvd in pvds:
        datasets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
        assert len({d.get("part") for d in datasets}) >= 2  # side by side: several solutions
        for d in datasets:
            assert (pvd.parent / d.get("file")).is_file()
