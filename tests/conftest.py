"""Fixtures shared by test files."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory):
    """The quick validation report, built once a session (about 1.5 minutes on 2 cores):
    its tolerances (test_tolerances) and its serial studies (test_validation_executor)."""
    from validation.report import build_report
    out = tmp_path_factory.mktemp("report")
    return out, build_report(out, "quick")
