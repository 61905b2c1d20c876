"""The validation command line and its pieces: bad input, the convergence study, the fit."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from debspring import Card
from reference_fem import analytic
from validation import convergence, pareto, report
from validation.__main__ import main
from validation.results import Check, Section
from validation.tolerances import Tolerances, _parse


# ----------------------------------------------------------------------------- bad input

def test_unknown_quantity_is_named(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["converge", "--quantity", "wobble", "--nodes", "11", "21"])
    assert exc.value.code == 2
    assert "wobble" in capsys.readouterr().err


def test_unknown_level_is_named(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["report", "--out", str(tmp_path), "--level", "medium"])
    assert exc.value.code == 2
    assert "medium" in capsys.readouterr().err


def test_unwritable_output_directory_is_named(capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    target = blocker / "report"
    assert main(["report", "--out", str(target), "--level", "quick"]) == 2
    err = capsys.readouterr().err
    assert str(target) in err and "cannot write" in err


def test_build_report_rejects_unknown_level(tmp_path):
    with pytest.raises(ValueError, match="'slow'"):
        report.build_report(tmp_path, "slow")


def test_failed_comparison_is_reported_and_the_rest_runs(tmp_path, monkeypatch):
    def explode(section, level, tolerances):
        raise RuntimeError("reference not ready")
    comparisons = (report.Comparison("broken", "0. Broken", explode),
                   report.COMPARISONS[0])  # shapes, about a second
    monkeypatch.setattr(report, "COMPARISONS", comparisons)
    sections = report.build_report(tmp_path, "quick")
    broken, shapes = sections
    assert broken.error == "RuntimeError: reference not ready" and not broken.passed
    assert shapes.error is None and shapes.checks and all(c.passed for c in shapes.checks)
    md = (tmp_path / "report.md").read_text()
    assert "failed to compute" in md and "reference not ready" in md
    assert "Overall: FAIL" in md


# ----------------------------------------------------------------------------- converge

def test_converge_command_writes_table_csv_and_plot(capsys, tmp_path):
    assert main(["converge", "--quantity", "frequency-pinned", "--nodes", "11", "21", "41",
                 "81", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "fitted order (mode 1)" in out
    csv_path = tmp_path / "convergence_frequency-pinned.csv"
    assert (tmp_path / "convergence_frequency-pinned.png").stat().st_size > 10_000
    rows = list(csv.DictReader(csv_path.open()))
    assert [int(r["nodes"]) for r in rows] == [11, 21, 41, 81]
    # The discrete pinned beam is the chain with lumped masses: its frequencies follow in
    # closed form, omega_n^2 = (EI / (rho A dl^4)) (2 sin(n pi / (2 (N - 1))))^4
    # (central differences of w''''), so the error at N nodes is known exactly.
    card = Card.poker()
    for r in rows:
        n = int(r["nodes"])
        dl = card.length / (n - 1)
        omega = (2 * math.sin(math.pi / (2 * (n - 1))))**2 * math.sqrt(
            card.EI / (card.linear_density * dl**4))
        exact = omega / (2 * math.pi) / analytic.beam_frequencies(card, "pinned", 1)[0] - 1
        # to 1e-4 of the error itself: the banded eigen-solve loses ~N^4 eps to round-off
        assert float(r["err_mode_1"]) == pytest.approx(abs(exact), rel=1e-4)


def test_converge_rejects_too_few_nodes():
    with pytest.raises(ValueError, match="nodes"):
        convergence.run_study("buckle-force", [11])


def test_fit_order_recovers_orders_and_stops_at_a_floor():
    dl = 0.1 / 2.0 ** np.arange(6)
    order, used = convergence.fit_order(dl, 3.0 * dl**2)
    assert order == pytest.approx(2.0, abs=1e-12) and used.all()
    floored = 3.0 * dl**2 + 3.0 * dl[3]**2  # a floor reached at the 4th point
    order, used = convergence.fit_order(dl, floored)
    assert used.tolist() == [True, True, True, False, False, False]
    assert 1.6 < order < 2.0
    # a first-order error cannot pass: its first local order is 1 < 1.5, nothing is fitted
    order, used = convergence.fit_order(dl, 0.5 * dl)
    assert math.isnan(order)


# ----------------------------------------------------------------------------- pieces

def test_tolerance_file_needs_a_reason_and_a_direction():
    with pytest.raises(ValueError, match="no comment"):
        _parse("[a]\nmax_x = 1.0\n")
    with pytest.raises(ValueError, match="max_ or min_"):
        _parse("[a]\n# why\nx = 1.0\n")
    tol = _parse("[a]\n# because\n# it matters\nmin_order = 1.8\n")["a.min_order"]
    assert (tol.kind, tol.value, tol.why) == ("min", 1.8, "because it matters")


def test_packaged_tolerances_all_have_reasons():
    tol = Tolerances()
    assert len(tol.keys()) >= 15
    assert all(len(tol[k].why) > 40 for k in tol.keys())


def test_check_direction_and_nan():
    assert Check("a.max_x", "", 1.0, 1.0, "max").passed
    assert not Check("a.max_x", "", 1.01, 1.0, "max").passed
    assert not Check("a.min_x", "", 0.99, 1.0, "min").passed
    assert not Check("a.max_x", "", float("nan"), 1.0, "max").passed


def test_pareto_front():
    wall = np.array([1.0, 2.0, 3.0, 1.5, 4.0])
    err = np.array([0.5, 0.1, 0.2, 0.6, np.inf])
    assert pareto.pareto_front(wall, err).tolist() == [True, True, False, False, False]


def test_cantilever_reference_starts_at_the_static_shape():
    card = Card.poker()
    xi = np.linspace(0.0, 1.0, 5)
    for b in analytic.beam_eigenvalues("clamped-free", 6):
        phi = pareto.clamped_free_mode(b, xi)
        assert abs(phi[0]) < 1e-12  # clamped: phi(0) = 0
    # sum over modes of the static shape's coefficients gives back the 1% tip deflection
    tip0 = pareto.reference_tip(card, np.array([0.0]))[0]
    assert tip0 == pytest.approx(pareto.AMPLITUDE * card.length, rel=1e-4)


def test_section_writes_csv(tmp_path):
    s = Section("x", "X", tmp_path)
    s.add_table("t", "caption", ["a", "b"], [[1, 0.1], [2, 1e-17]])
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines == ["a,b", "1,0.1", "2,1e-17"]
