"""Parameter sweeps on dask.distributed: the points, a 2-worker LocalCluster sweep of the
quick scene, resume after a stop, a worker killed mid-task, failed points as rows, and bad
--vary options named before any task starts.

The reference of every sweep value is the same scene run directly with ``card_spring`` in
this process: a point is that computation in another process, so the two agree to the bit
(asserted to 1e-12 relative, far above round-off differences, which there are none of).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from debspring import ConvergenceError, card_spring, load_scene  # noqa: E402
from debspring.cli import main  # noqa: E402
from debspring.sweep import (build_points, parse_option, parse_vary, run_point,  # noqa: E402
                             scene_hash, sweep)
from debspring.sweep.executor import Executor  # noqa: E402
from debspring.sweep.store import PointStore  # noqa: E402

#: The quick scene with one card and no frozen stack behind it, its flight cut 50 ms after
#: the release (the card has left the hand 5 ms after it, so its ejection is measured): a
#: point is about 0.4 s (0.7-2.5 s with the frozen stack, whose contact phase II resolves).
QUICK = load_scene("quick").replace(deck={"n_cards": 1, "last_stack": "none"},
                                    flight={"max_time": 0.05})
GRID = ["hand.end_to_end_ratio=0.80,0.85", "card.youngs_modulus=4e9,5e9"]
ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ specs and points

def test_list_range_and_log_specs():
    assert parse_vary("card.youngs_modulus", "3e9,4e9,5e9").values == (3e9, 4e9, 5e9)
    assert parse_vary("hand.end_to_end_ratio", "0.70:0.95:6").values == \
        tuple(np.linspace(0.70, 0.95, 6))
    log = parse_vary("card.youngs_modulus", "1e9:1e10:3:log").values
    np.testing.assert_allclose(log, [1e9, 10**9.5, 1e10], rtol=1e-14)
    nodes = parse_vary("model.n_nodes", "11:21:3").values
    assert nodes == (11, 16, 21) and all(type(n) is int for n in nodes)
    assert parse_vary("model.integrator", "energy-midpoint,implicit-euler").values == \
        ("energy-midpoint", "implicit-euler")


def test_grid_and_zip_points():
    varies = [parse_option(GRID[0]), parse_option(GRID[1])]
    grid = build_points(QUICK, varies)
    assert [(p.params["hand.end_to_end_ratio"], p.params["card.youngs_modulus"]) for p in grid] \
        == [(0.80, 4e9), (0.80, 5e9), (0.85, 4e9), (0.85, 5e9)]
    assert grid[3].scene.hand.end_to_end_ratio == 0.85 and grid[3].scene.card.youngs_modulus == 5e9
    zipped = build_points(QUICK, varies, zipped=True)
    assert [(p.scene.hand.end_to_end_ratio, p.scene.card.youngs_modulus) for p in zipped] == \
        [(0.80, 4e9), (0.85, 5e9)]
    with pytest.raises(ValueError, match=r"hand.end_to_end_ratio: 2, .*youngs_modulus: 3"):
        build_points(QUICK, [varies[0], parse_option("card.youngs_modulus=3e9,4e9,5e9")], True)


@pytest.mark.parametrize("option, named", [
    ("hand.thumb_force=1,2", "hand.thumb_force"),          # unknown key
    ("hand.end_to_end_ratio=0.8:0.9:0", "0.8:0.9:0"),      # empty range
    ("hand.end_to_end_ratio=0.8,1.2", "1.2"),              # a value outside (0, 1)
    ("model.n_nodes=11,15.5", "15.5"),                     # not an integer
])
def test_bad_vary_is_named_before_any_task(option, named, tmp_path, capsys, monkeypatch):
    def no_cluster(self):
        raise AssertionError("a cluster was started for a bad --vary")
    monkeypatch.setattr(Executor, "__enter__", no_cluster)
    out = tmp_path / "sweep"
    assert main(["sweep", "quick", "--vary", option, "--out", str(out), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert named in err and option.split("=")[0] in err, err
    assert not out.exists()
    with pytest.raises(ValueError, match=option.split("=")[0]):
        sweep(QUICK, [option], out, workers=2)
    assert not out.exists()


def test_a_stopped_point_runs_again_only_with_a_longer_wall_limit(tmp_path):
    store = PointStore(tmp_path)
    store.save("a", dict(status="stopped", wall_limit=30.0))
    store.save("b", dict(status="worker-died", wall_limit=None))
    assert store.done("a", wall_limit=30.0) and store.done("a", wall_limit=10.0)
    assert not store.done("a", wall_limit=60.0) and not store.done("a")
    assert not store.done("b") and not store.done("missing")
    assert not list(tmp_path.glob("points/*.tmp*"))   # written whole, then renamed


# ------------------------------------------------------------ a sweep on 2 workers

@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("grid")
    result = sweep(QUICK, GRID, out, workers=2, progress=False)
    return out, result


def test_four_point_sweep_on_two_local_workers(grid_sweep):
    out, result = grid_sweep
    assert result.ran == 4 and result.skipped == 0
    assert [r["status"] for r in result.rows] == ["ok"] * 4
    records = [json.loads(p.read_text()) for p in (out / "points").glob("*.json")]
    assert len({r["worker_pid"] for r in records}) == 2 and os.getpid() not in \
        {r["worker_pid"] for r in records}
    # the reference: point 1 (0.80, 5e9) run here, directly
    direct = card_spring(QUICK.replace(hand={"end_to_end_ratio": 0.80},
                                       card={"youngs_modulus": 5e9}),
                         out=None, progress=False, render=False).summary()["cards"][0]
    row = result.rows[1]
    assert row["hand.end_to_end_ratio"] == 0.80 and row["card.youngs_modulus"] == 5e9
    for name in ("ejection_speed", "ejection_angle", "release_time", "leave_time"):
        assert row[f"card1.{name}"] == pytest.approx(direct[name], rel=1e-12, abs=1e-15)


def test_tables_charts_and_page(grid_sweep):
    out, result = grid_sweep
    table = pq.read_table(out / "results.parquet").to_pydict()
    assert table["point"] == [0, 1, 2, 3]
    assert table["card1.ejection_speed"] == [r["card1.ejection_speed"] for r in result.rows]
    lines = (out / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 5 and header[:4] == ["point", "hand.end_to_end_ratio",
                                              "card.youngs_modulus", "status"]
    speeds = [float(line.split(",")[header.index("card1.ejection_speed")]) for line in lines[1:]]
    assert speeds == table["card1.ejection_speed"]
    page = (out / "index.html").read_text()
    for name in ("chart_hand.end_to_end_ratio.png", "chart_card.youngs_modulus.png",
                 "heatmap.png"):
        assert (out / name).stat().st_size > 20_000 and name in page
    assert not (out / "runs").exists()          # full outputs only with keep_runs


def test_rerun_skips_the_points_done(grid_sweep):
    out, first = grid_sweep
    again = sweep(QUICK, GRID, out, workers=2, charts=False, progress=False)
    assert again.ran == 0 and again.skipped == 4 and again.rows == first.rows


def test_resume_after_a_stop(grid_sweep, tmp_path):
    """The command line stopped by Ctrl-C after its first point; the same sweep then runs
    only the rest, and its table equals the uninterrupted sweep's."""
    _, reference = grid_sweep
    out = tmp_path / "stopped"
    scene = tmp_path / "quick-short.toml"
    scene.write_text('name = "quick"\n[model]\nn_nodes = 15\n[deck]\nn_cards = 1\n'
                     'last_stack = "none"\n[flight]\nmax_time = 0.05\n'
                     '[output]\nrender = false\nprogress = false\n')
    assert scene_hash(load_scene(scene)) == scene_hash(QUICK)
    args = [sys.executable, "-m", "debspring.cli", "sweep", str(scene), "--vary", GRID[0],
            "--vary", GRID[1], "--out", str(out), "--workers", "2", "--no-progress"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    # Ctrl-C as at a terminal: a test run started in the background of a non-interactive
    # shell (``bash .ci/run &``) ignores SIGINT, and so would the sweep it starts (seen:
    # exit code 0, every point done); the child gets SIGINT's default disposition back
    proc = subprocess.Popen(args, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not list((out / "points").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    done = len(list((out / "points").glob("*.json")))
    assert proc.returncode == 130 and "stopped" in err, err
    assert 1 <= done < 4
    resumed = sweep(QUICK, GRID, out, workers=2, charts=False, progress=False)
    assert resumed.skipped == done and resumed.ran == 4 - done
    assert [r["card1.ejection_speed"] for r in resumed.rows] == \
        [r["card1.ejection_speed"] for r in reference.rows]


# ----------------------------------------------------------------- faults

def test_worker_killed_mid_task_loses_nothing(grid_sweep, tmp_path):
    """A worker process killed (SIGKILL) while it runs a point: dask gives the point to
    another worker and the table is complete, equal to the sweep no worker died in.

    The sweep runs as the command line against this process's cluster: a second dask
    client in the process that watches the workers could bind distributed's events to the
    other client's event loop (seen once in a fresh-clone CI run: "is bound to a different
    event loop")."""
    from distributed import Client, LocalCluster
    _, reference = grid_sweep
    out = tmp_path / "killed"
    scene = tmp_path / "quick-short.toml"
    scene.write_text('name = "quick"\n[model]\nn_nodes = 15\n[deck]\nn_cards = 1\n'
                     'last_stack = "none"\n[flight]\nmax_time = 0.05\n'
                     '[output]\nrender = false\nprogress = false\n')
    assert scene_hash(load_scene(scene)) == scene_hash(QUICK)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        args = [sys.executable, "-m", "debspring.cli", "sweep", str(scene), "--vary", GRID[0],
                "--vary", GRID[1], "--out", str(out), "--scheduler", cluster.scheduler_address,
                "--no-progress"]
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        proc = subprocess.Popen(args, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        killed: list[tuple[int, tuple]] = []
        deadline = time.monotonic() + 60
        while not list((out / "points").glob("*.json")) and time.monotonic() < deadline:
            time.sleep(0.05)
        while time.monotonic() < deadline and not killed:
            busy = {a: ks for a, ks in client.processing().items() if ks and a in pids}
            if busy:
                address, keys = next(iter(busy.items()))
                os.kill(pids[address], signal.SIGKILL)
                killed.append((pids[address], tuple(keys)))
            time.sleep(0.02)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert killed and killed[0][1], "no worker was killed mid-task"
        assert killed[0][0] not in client.run(os.getpid).values()
    result = sweep(QUICK, GRID, out, charts=False, progress=False)   # the table, run nothing
    assert result.ran == 0
    assert [r["status"] for r in result.rows] == ["ok"] * 4
    assert [r["card1.ejection_speed"] for r in result.rows] == \
        [r["card1.ejection_speed"] for r in reference.rows]


def faulty_runner(scene, out):
    """A runner for the failure rows: by deck.spacing, a real run, a run whose solver gives
    up, or one that kills its worker process every time."""
    if scene.deck.spacing == 6e-4:
        # die mid-run, not at once: a point that finished on this worker just before (the
        # invalid one is refused in milliseconds) keeps its result in the worker's memory
        # until the sweep fetches it, and dies with it otherwise (seen: 'worker-died')
        time.sleep(0.5)
        os._exit(3)
    if scene.deck.spacing == 7e-4:
        raise ConvergenceError("Newton gave up (test)", time=0.1, dt=1e-4, residual=1.0)
    return run_point(scene, out)


def test_failed_points_are_rows_and_the_rest_go_on(tmp_path):
    frozen = QUICK.replace(deck={"last_stack": "frozen"})   # 2e-4 m: the stack meets the card
    result = sweep(frozen, ["deck.spacing=2e-4,5e-4,6e-4,7e-4"], tmp_path, workers=2,
                   allowed_failures=0, runner=faulty_runner, keep_runs=True, charts=False,
                   progress=False)
    status = {r["deck.spacing"]: (r["status"], r["message"]) for r in result.rows}
    assert status[2e-4][0] == "invalid" and "deck.spacing" in status[2e-4][1]  # engine refuses
    assert status[5e-4] == ("ok", "")
    assert status[6e-4][0] == "worker-died" and "KilledWorker" in status[6e-4][1]
    assert status[7e-4][0] == "failed" and "Newton gave up" in status[7e-4][1]
    kept = tmp_path / result.rows[1]["run_dir"]       # --keep-runs: the point's full output
    summary = json.loads((kept / "summary.json").read_text())
    assert summary["cards"][0]["ejection_speed"] == result.rows[1]["card1.ejection_speed"]
    store = PointStore(tmp_path)                      # a rerun runs only the lost point
    assert [store.done(r["scene_hash"], tmp_path / "runs" / r["scene_hash"][:16])
            for r in result.rows] == [True, True, False, True]
    shutil.rmtree(kept)                               # and a run whose output went missing
    assert not store.done(result.rows[1]["scene_hash"], kept)


def test_local_workers_pin_blas_to_one_thread():
    with Executor(workers=2) as ex:
        names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
        envs = ex.client.run(lambda: {k: os.environ.get(k) for k in names})
        nthreads = ex.client.nthreads()
    assert len(envs) == 2 and all(set(e.values()) == {"1"} for e in envs.values())
    assert sorted(nthreads.values()) == [1, 1]
