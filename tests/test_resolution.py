"""Richardson extrapolation, the scene resolution study, its cache and the auto-resolution.

The extrapolation is checked on ladders with a known limit and order; the study is card 1
of the default scene on the quick report's ladders (nodes 13, 25, 49; steps x 1, 1/2, 1/4):
the report's own study where the session runs the quick report, else run once for this
module (about 15 s; conftest ``default_scene_study``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from debspring import load_scene
from debspring import resolution as res
from debspring.richardson import extrapolate, local_orders


# ----------------------------------------------------------------------------- Richardson

@pytest.mark.parametrize("order", [1.0, 2.0, 3.0])
def test_richardson_recovers_order_and_limit(order):
    h = 0.1 * 2.0 ** -np.arange(4)
    f = 3.0 + 0.7 * h**order                     # exact power law, limit 3
    ext = extrapolate(f)
    assert ext.order == pytest.approx(order, rel=1e-9)
    assert ext.limit == pytest.approx(3.0, rel=1e-12)
    np.testing.assert_allclose(ext.errors, 0.7 * h**order, rtol=1e-8)


def test_richardson_claims_no_order_when_differences_change_sign():
    f = [2.5507, 2.5418, 2.5407, 2.5415]         # the default scene's ejection speeds, m/s
    ext = extrapolate(f)
    assert not ext.has_order and ext.limit == f[-1]
    last = abs(f[-1] - f[-2])
    np.testing.assert_allclose(ext.errors, [abs(x - f[-1]) + last for x in f])
    assert np.isnan(local_orders(f)[-1]) and local_orders(f)[0] == pytest.approx(
        math.log2((f[1] - f[0]) / (f[2] - f[1])), rel=1e-12)


def test_richardson_rejects_short_ladders_and_bad_ratio():
    with pytest.raises(ValueError, match="at least 3"):
        extrapolate([1.0, 2.0])
    with pytest.raises(ValueError, match="ratio"):
        extrapolate([1.0, 2.0, 2.5], ratio=1.0)


def test_node_ladder_halves_the_spacing():
    assert res.node_ladder(25) == [13, 25, 49, 97]
    assert res.node_ladder(15) == [15, 29, 57]   # 8 nodes would be below MIN_NODES
    assert res.node_ladder(21) == [11, 21, 41, 81]


# ----------------------------------------------------------------------------- the study

@pytest.fixture(scope="module")
def study(default_scene_study, tmp_path_factory):
    scene, st = default_scene_study               # 25 nodes: ladders 13, 25, 49 and dt0/1, /2, /4
    assert st.nodes == [13, 25, 49] and st.dt_factors == [1.0, 0.5, 0.25]
    cache = tmp_path_factory.mktemp("cache")
    res.save_study(st, cache)
    return scene, st, cache


def test_phase_one_converges_as_dl_squared(study):
    _, st, _ = study
    # the bent card's shape and end load are the static elastica's, O(dl^2) (issue 2);
    # measured 1.99 (both), a first-order error (a pin an edge off) gives ~1
    for name in ("phase1_mid_deflection_m", "phase1_end_load_N"):
        assert 1.8 <= st.node_extrapolation(name).order <= 2.3
        assert st.dt_extrapolation(name).errors == (0.0, 0.0, 0.0)   # hand.dt is not refined


def test_error_estimate_from_cache(study):
    scene, st, cache = study
    est = res.error_estimate(scene, cache_dir=cache)
    i = st.nodes.index(25)
    speed = est["card1"]["ejection_speed_m_s"]
    assert speed["error"] == pytest.approx(st.node_extrapolation("ejection_speed_m_s").errors[i]
                                           + st.dt_extrapolation("ejection_speed_m_s").errors[0])
    # the default scene's four cards and a deck of two share card 1's physics: the same
    # study serves them
    assert res.error_estimate(scene.replace(deck={"n_cards": 2}), cache_dir=cache) == est
    # an unstudied resolution or other physics has no estimate without a run
    assert res.error_estimate(scene.replace(model={"n_nodes": 21}), cache_dir=cache) is None
    with pytest.raises(ValueError, match="node_levels"):
        res.run_study(scene.replace(model={"n_nodes": 7}))
    assert res.error_estimate(scene.replace(card={"thickness": 3.1e-4}), cache_dir=cache) is None
    json.dumps(res.summary_fields(None, est), allow_nan=False)


def test_choose_resolution_is_the_coarsest_that_meets_the_tolerance(study):
    scene, st, cache = study
    cands = []
    for i, n in enumerate(st.nodes):
        for j, f in enumerate(st.dt_factors):
            cands.append((n / f, n, f, max(res._ejection_errors(st, i, j))))
    loose = max(c[3] for c in cands) * 1.01
    chosen, why = res.choose_resolution(scene, loose, cache_dir=cache, run=False)
    assert chosen.model.n_nodes == st.nodes[0] and chosen.release.dt == scene.release.dt
    best = min(c[3] for c in cands)
    tol = 0.5 * (best + sorted(c[3] for c in cands)[1])   # only the best point passes
    chosen, why = res.choose_resolution(scene, tol, cache_dir=cache, run=False)
    pick = min(cands, key=lambda c: c[3])
    assert (chosen.model.n_nodes, chosen.release.dt / scene.release.dt) == (pick[1], pick[2])
    assert chosen.flight.dt == pytest.approx(pick[2] * scene.flight.dt)
    assert why["speed_rel_error"] <= tol and why["angle_error_rad"] <= tol and "coarsest" in why["why"]
    with pytest.raises(ValueError, match=f"best reachable estimated error on the ejection is {best:.3g}"):
        res.choose_resolution(scene, 0.5 * best, cache_dir=cache, run=False)


def test_choose_resolution_bad_input(tmp_path):
    with pytest.raises(ValueError, match="tolerance"):
        res.choose_resolution(load_scene("quick"), -1.0, cache_dir=tmp_path, run=False)
    with pytest.raises(ValueError, match="no cached resolution study"):
        res.choose_resolution(load_scene("quick"), 1e-2, cache_dir=tmp_path, run=False)


def test_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("DEBSPRING_CACHE", str(tmp_path / "c"))
    assert res.cache_directory() == tmp_path / "c"
    monkeypatch.delenv("DEBSPRING_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert res.cache_directory() == tmp_path / "x" / "debspring"


def test_cli_tolerance_and_estimate_error(study, tmp_path, monkeypatch, capsys):
    from debspring.cli import main
    scene, st, cache = study
    monkeypatch.setenv("DEBSPRING_CACHE", str(cache))
    loose = 1.01 * max(max(res._ejection_errors(st, i, j)) for i in range(len(st.nodes))
                       for j in range(len(st.dt_factors)))
    out = tmp_path / "run"
    assert main(["spring", "default", "--out", str(out), "--cards", "1", "--no-render",
                 "--no-progress", "--tolerance", f"{loose:.6g}"]) == 0
    said = capsys.readouterr().out
    assert "n_nodes = 13" in said and "coarsest" in said
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resolution"]["n_nodes"] == 13 and "why" in summary["resolution"]
    est = summary["error_estimate"]["card1"]["ejection_speed_m_s"]
    # the run's error bar is the study's at the resolution it chose (13 nodes, dt0)
    chosen = scene.replace(model={"n_nodes": 13})
    assert est["error"] == pytest.approx(res.error_estimate(chosen, cache_dir=cache)
                                         ["card1"]["ejection_speed_m_s"]["error"])
    assert main(["spring", "default", "--out", str(tmp_path / "no"), "--cards", "1",
                 "--no-render", "--no-progress", "--tolerance", "1e-9"]) == 2
    assert "best reachable" in capsys.readouterr().err
