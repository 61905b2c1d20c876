"""The validation's expensive studies on dask give the serial run's results.

The quick level's convergence ladders, accuracy-against-speed grid and stability
bisections and ladders are run twice, serially here and on a 2-worker LocalCluster; every
table entry and every check must agree to round-off (rel. 1e-12: each job is the serial
loop's computation in another process, with BLAS on one thread in both). Wall-time columns
and the Pareto-front marks, which follow the wall times, are the only entries left out.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("distributed")

from validation.report import build_report  # noqa: E402

STUDIES = ["convergence", "pareto", "stability"]
#: Entries that are timings (or follow from them), not results.
TIMED = {"wall_s", "pareto_front"}


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-300)
    return a == b


@pytest.mark.slow
def test_quick_studies_on_two_workers_match_serial(tmp_path, quick_report):
    serial = [s for s in quick_report[1] if s.key in STUDIES]     # the session's serial run
    dask = build_report(tmp_path / "dask", "quick", only=STUDIES, workers=2)
    assert [s.key for s in dask] == STUDIES and not any(s.error for s in serial + dask)
    compared = 0
    for s, d in zip(serial, dask):
        assert [t.name for t in s.tables] == [t.name for t in d.tables]
        for ts, td in zip(s.tables, d.tables):
            assert list(ts.columns) == list(td.columns) and len(ts.rows) == len(td.rows)
            keep = [i for i, c in enumerate(ts.columns) if c not in TIMED]
            for rs, rd in zip(ts.rows, td.rows):
                bad = [(ts.columns[i], rs[i], rd[i]) for i in keep if not _same(rs[i], rd[i])]
                assert not bad, f"{ts.name}: {bad}"
                compared += len(keep)
        assert [(c.key, c.case, c.passed) for c in s.checks] == \
            [(c.key, c.case, c.passed) for c in d.checks]
        assert all(_same(c.measured, e.measured) for c, e in zip(s.checks, d.checks))
    assert compared > 1000
    pareto = next(s for s in dask if s.key == "pareto")
    assert any("one per core" in t for t in pareto.text)
