"""The report without an optional dependency: section 9 lays the barrier contact beside
the paper's and the semismooth one when ipctk (the ``ipc`` extra) is there; without it the barrier half is
skipped, says so, and the report still passes (its keys are skipped, not missing), so the
README's first command works on a fresh machine without the extra."""

import json
import sys

from validation.report import build_report


def test_contact_methods_without_ipctk_skips_the_barrier_half(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ipctk", None)      # import ipctk -> ImportError
    sections = build_report(tmp_path, level="quick", only=["contact_methods"])
    (section,) = sections
    assert section.passed and section.error is None
    assert sorted(c.key for c in section.checks) == sorted(
        f"contact_methods.{k}_{m}" for k in ("max_depth", "max_rest_gap_error", "max_floor_error")
        for m in ("paper", "semismooth"))
    assert sorted(section.skipped) == sorted(
        f"contact_methods.{k}_barrier" for k in ("max_depth", "max_rest_gap_error", "max_floor_error"))
    assert any("skipped" in t and "ipc" in t for t in section.text)
    assert "**Overall: PASS** — 6 of 6 checks pass" in (tmp_path / "report.md").read_text()
    assert json.loads((tmp_path / "summary.json").read_text())["passed"] is True
