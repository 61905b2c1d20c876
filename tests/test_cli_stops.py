"""Runs that stop keep what they have (issue 13): SIGTERM mid-run, an output directory that
cannot be written, and ``python -m debspring`` as the ``debspring`` command."""

import json
import os
import signal
import subprocess
import sys
import time

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _spring(out, *extra):
    return [sys.executable, "-m", "debspring", "spring", "quick", "--out", str(out),
            "--no-render", "--no-progress", *extra]


def test_sigterm_writes_an_interrupted_summary_and_keeps_the_frames(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(_spring(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)
    frames = out / "frames"
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and proc.poll() is None:
        if frames.is_dir() and len(list(frames.iterdir())) >= 3:   # in flight by now
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert "Traceback" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted (at t = " in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["phase"].startswith("phase ") and "interrupted (at t = " in summary["message"]
    assert summary["simulated_time_s"] > summary["cards"][0]["release_time"]
    assert (out / "cards.pvd").is_file() and len(list(frames.iterdir())) >= 3


def test_an_output_directory_that_cannot_be_written_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    proc = subprocess.run(_spring(blocker / "out"), capture_output=True, text=True, env=ENV,
                          timeout=120)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "out = " in lines[0] and "cannot be written" in lines[0]
    assert "Traceback" not in proc.stderr


def test_python_m_debspring_is_the_debspring_command(tmp_path):
    a = subprocess.run([sys.executable, "-m", "debspring", "--help"], capture_output=True,
                       text=True, env=ENV, timeout=120)
    assert a.returncode == 0 and "spring" in a.stdout and "view" in a.stdout
    b = subprocess.run([sys.executable, "-m", "debspring", "spring", "no-such-scene", "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, env=ENV, timeout=120)
    assert b.returncode == 2 and "no-such-scene" in b.stderr
