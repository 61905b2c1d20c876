"""The command line: outputs on disk (VTK readable by pyvista, JSON, GIF), exit codes."""

import json

import pytest

from debspring.cli import main

TINY = """
[model]
n_nodes = 11
[deck]
n_cards = 1
[output]
frame_interval = 0.02
fps = 25
window = [240, 160]
progress = false
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("spring")
    scene = d / "tiny.toml"
    scene.write_text(TINY)
    out = d / "out"
    rc = main(["spring", str(scene), "--out", str(out), "--no-progress"])
    return rc, out


def test_cli_writes_summary_vtk_and_animation(run):
    rc, out = run
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and len(s["cards"]) == 1
    card = s["cards"][0]
    for key in ("release_time", "ejection_speed", "ejection_angle", "first_ground_time",
                "first_ground_x", "rest_center", "energy"):
        assert card[key] is not None, key
    assert s["energy_closure"] <= 1e-6  # the engine closes the budget to ~4e-8 (issue 14: 1e-6)
    for name in ("energy.csv", "cards.csv", "phase_one.csv", "figure1.png", "cards.gif"):
        assert (out / name).stat().st_size > 0, name


def test_vtk_series_is_readable_by_pyvista_with_real_width(run):
    pv = pytest.importorskip("pyvista")
    _, out = run
    reader = pv.get_reader(str(out / "cards.pvd"))
    assert len(reader.time_values) > 5
    reader.set_active_time_value(reader.time_values[-1])
    mesh = reader.read()[0]
    y = mesh.points[:, 1]
    assert y.max() - y.min() == pytest.approx(0.0635, rel=1e-6)   # the card's width
    assert mesh.n_cells == 10                                       # N - 1 quads


def test_cli_bad_scene_exits_2_and_names_the_key(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[deck]\nn_card = 3\n")
    assert main(["spring", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "deck.n_card" in err and "line 2" in err and str(f) in err


def test_cli_impossible_scene_exits_2(tmp_path, capsys):
    f = tmp_path / "ground.toml"
    f.write_text("[flight]\nground_height = -0.01\n")
    assert main(["spring", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "ground" in capsys.readouterr().err
