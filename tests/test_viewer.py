"""viewer.html: what the page holds (every frame to round-off against the VTK series),
what it says (a run that stopped early, a decimated deck), the hand and stack it draws,
and ``debspring view`` on a directory without frames. The browser checks are in
test_viewer_browser.py."""

from __future__ import annotations

import base64
import json
import math
import re

import meshio
import numpy as np
import pytest

from debspring import card_spring, load_scene
from debspring.cli import main
from debspring.io import card_surface
from debspring.viewer import build_viewer, geometry, load_run
from debspring.viewer.page import decimation, frame_bytes, render_page, run_payload
from debspring.viewer.rundata import RunData, read_pvd


def payload_of(page: str) -> dict:
    """The JSON a page carries, read back the way a browser gets it (text of the element)."""
    m = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


def decode(s: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype=dtype)


@pytest.fixture(scope="module")
def one_card(tmp_path_factory):
    """The quick scene with one card, run to rest (about 3 s), against the frozen stack:
    the flight the pictures' figures below were measured on."""
    out = tmp_path_factory.mktemp("viewer") / "run"
    scene = load_scene("quick").replace(deck={"n_cards": 1, "last_stack": "frozen"})
    return card_spring(scene, out=out, progress=False, render=False), out


def test_page_holds_every_frame_of_the_vtk_series(one_card):
    result, out = one_card
    page = (out / "viewer.html").read_text(encoding="utf-8")
    data = payload_of(page)
    entries = read_pvd(out / "cards.pvd")
    t, c, n = len(entries), data["n_cards"], data["n_nodes"]
    assert data["n_frames"] == t == len(result.times) and data["stride"] == 1
    q = decode(data["positions"], "<f8").reshape(t, c, n, 2)
    width = data["card"]["width"]
    for k, (time, name) in enumerate(entries):
        pts = meshio.read(out / name).points
        # the page's chains, made into the strips the VTK frame holds: equal to round-off
        assert np.max(np.abs(card_surface(q[k], width)[0] - pts)) <= 1e-12
        assert data["times"][k] == time
    # and against the run itself (cards.pvd writes times to 9 digits)
    assert np.max(np.abs(q - result.positions)) <= 1e-12
    assert np.max(np.abs(np.array(data["times"]) - result.times)) <= 1e-9
    phases = decode(data["phases"], "<i1").reshape(t, c)
    assert np.array_equal(phases, result.phases)
    # no network: nothing is loaded from elsewhere
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)


def test_view_rebuilds_the_same_page(one_card, tmp_path, capsys):
    _, out = one_card
    page = tmp_path / "again.html"
    assert main(["view", str(out), "--out", str(page)]) == 0
    assert page.read_text(encoding="utf-8") == (out / "viewer.html").read_text(encoding="utf-8")
    assert str(page) in capsys.readouterr().out


def test_view_of_a_directory_without_frames_is_one_clear_line(tmp_path, capsys):
    (tmp_path / "summary.json").write_text("{}")
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no frames" in err and "cards.pvd" in err
    assert not (tmp_path / "viewer.html").exists()


def test_run_that_stopped_early_says_so(tmp_path):
    scene = load_scene("quick").replace(deck={"n_cards": 1})
    result = card_spring(scene, out=tmp_path, progress=False, render=False, wall_limit=1e-3)
    assert result.status == "stopped" and len(result.times) >= 1
    data = payload_of((tmp_path / "viewer.html").read_text(encoding="utf-8"))
    assert data["n_frames"] == len(result.times)
    assert any("stopped early" in n and "wall-clock" in n for n in data["notes"])


def test_hand_and_stack_are_where_the_run_holds_the_cards(one_card):
    _, out = one_card
    run = load_run(out)
    p, first = run.params, run.positions[0]
    axis, front = geometry.hand_frame(p)
    caps = geometry.hand_capsules(run.positions, run.phases, p)
    th = caps[0, 3]
    # the thumb's upper surface passes through the front card's bottom node: the node is
    # one radius from the capsule's axis (a line along `front`)
    bottom = np.array([first[0, 0, 0], 0.0, first[0, 0, 1]])
    rel = bottom - th[:3]
    d = th[3:6] - th[:3]
    off = rel - (rel @ d) / (d @ d) * d
    assert abs(np.linalg.norm(off) - th[6]) <= 1e-12
    # while the card is held (frame 0 only: card 0 is released at t0) the fingers' caps
    # touch its top node; afterwards they rest on the top of the frozen stack
    top = np.array([first[0, -1, 0], 0.0, first[0, -1, 1]])
    mid = caps[0, 1]
    assert run.phases[0, 0] == 2 and run.phases[-1, 0] in (0, 3)
    spacing = geometry.spacing(first, p)
    assert spacing > 0
    stack_top = first[0, -1] - spacing * front
    assert abs(np.linalg.norm(mid[:3] - np.array([stack_top[0], 0, stack_top[1]])) - mid[6]) <= 1e-12
    assert np.linalg.norm(mid[:3] - top) > mid[6]
    # the frozen stack: the card's shape shifted back one spacing, fitted with degree 6;
    # every shifted node lies within 0.2 mm of the fitted curve (0.02 mm measured)
    stack = geometry.stack_curves(first, p, samples=2001)[0]
    behind = first[-1] - spacing * front
    gaps = np.min(np.linalg.norm(behind[:, None] - stack[None], axis=2), axis=1)
    assert np.max(gaps) <= 2e-4


def synthetic(n_frames: int, n_cards: int, n_nodes: int = 25) -> RunData:
    """A run of straight cards falling from the hand (no physics: only the page's sizes
    and decimation are tested with it)."""
    params = load_scene("default").replace(deck={"n_cards": n_cards}).to_dict()
    s = np.linspace(0.0, 0.0889, n_nodes)
    t = np.arange(n_frames) / 60.0
    q = np.zeros((n_frames, n_cards, n_nodes, 2))
    q[..., 0] = -5e-4 * np.arange(n_cards)[None, :, None] + 0.1 * t[:, None, None]
    q[..., 1] = s - 0.5 * 9.81 * t[:, None, None] ** 2 * 0.01
    phases = np.ones((n_frames, n_cards), np.int64)
    return RunData(t, q, phases, params, {"scene": "synthetic", "status": "ok", "cards": []})


def test_page_size_grows_by_the_estimated_bytes_per_frame():
    a, b = (len(render_page(run_payload(synthetic(k, 4)))) for k in (20, 220))
    per = (b - a) / 200
    assert abs(per - frame_bytes(4, 25)) <= 0.05 * frame_bytes(4, 25), per
    # the default scene: 4 cards, 42 frames; a 4-card run of 10 simulated seconds is < 10 MB
    assert a + 600 * per < 10e6


def test_a_52_card_deck_is_decimated_under_50_mb_and_says_so():
    run = synthetic(2400, 52)     # 40 s simulated at 60 frames a second
    stride = decimation(2400, 52, 25)
    assert stride == math.ceil(2400 * frame_bytes(52, 25) / 45e6) > 1
    page = render_page(run_payload(run))
    assert len(page.encode()) < 50e6
    data = payload_of(page)
    assert data["stride"] == stride and data["frames_run"] == 2400
    assert any("Decimated in time" in n and f"every {stride}th" in n for n in data["notes"])
    q = decode(data["positions"], "<f8").reshape(data["n_frames"], 52, 25, 2)
    keep = list(range(0, 2400, stride)) + ([2399] if 2399 % stride else [])
    assert data["n_frames"] == len(keep) and np.array_equal(q, run.positions[keep])


# ---- in a real browser: Debian's chromium, headless ---------------------------------------

def chromium() -> str:
    """The chromium executable, or skip (with the reason printed by pytest -rs)."""
    import shutil
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip("no chromium on PATH (.ci/run installs Debian's chromium where it can)")


def open_page(url: str, tmp_path, screenshot: bool = True, size=(1400, 820)) -> tuple[str, str]:
    """Open ``url`` headless; returns (console log lines, DOM after the scripts ran or
    the screenshot path). WebGL runs on SwiftShader, the software renderer."""
    import subprocess
    what = f"--screenshot={tmp_path / 'shot.png'}" if screenshot else "--dump-dom"
    cmd = [chromium(), "--headless", "--no-sandbox", "--enable-unsafe-swiftshader",
           "--use-angle=swiftshader", "--hide-scrollbars", f"--user-data-dir={tmp_path / 'profile'}",
           f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=4000",
           "--enable-logging=stderr", "--v=0", what, url]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    console = "\n".join(line for line in p.stderr.splitlines() if ":CONSOLE" in line)
    return console, str(tmp_path / "shot.png") if screenshot else p.stdout


def console_errors(console: str) -> list[str]:
    """Console lines that report an error: console.error (marked by the page), uncaught
    exceptions, WebGL errors."""
    bad = ("[viewer console.error]", "[viewer uncaught]", "Uncaught", "GL_INVALID", "WebGL: ")
    return [line for line in console.splitlines() if any(b in line for b in bad)]


def test_console_error_detection_sees_an_error(tmp_path):
    # the check below must be able to fail: a page with the viewer's console hook and an error
    from importlib import resources
    js = resources.files("debspring.viewer").joinpath("viewer.js").read_text()
    hook = js[js.index("const origError"):js.index("const T3")]
    (tmp_path / "bad.html").write_text(f"<script>{hook}\nconsole.error('boom');"
                                       "undefined_function();</script>")
    console, _ = open_page((tmp_path / "bad.html").as_uri(), tmp_path, screenshot=False)
    errors = console_errors(console)
    assert any("boom" in e for e in errors) and any("undefined_function" in e for e in errors)


def project(points: np.ndarray, cam: dict, rect: tuple[float, ...]) -> np.ndarray:
    """Pixels (M, 2) of 3-D points (M, 3) m seen by three.js's PerspectiveCamera ``cam``
    (lookAt target with up; vertical fov) on a canvas at ``rect`` = (left, top, w, h) px."""
    pos, tgt, up = (np.array(cam[k], float) for k in ("position", "target", "up"))
    z = (pos - tgt) / np.linalg.norm(pos - tgt)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rel = points - pos
    xc, yc, zc = rel @ x, rel @ y, rel @ z
    f = 1.0 / math.tan(math.radians(cam["fov"]) / 2)
    left, top, w, h = rect
    ndc = np.column_stack([f / (w / h) * xc / -zc, f * yc / -zc])
    return np.column_stack([left + (ndc[:, 0] + 1) / 2 * w, top + (1 - ndc[:, 1]) / 2 * h])


def card_pixels(img: np.ndarray) -> np.ndarray:
    """Where the screenshot shows a card: its white face and border, or its blue back."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (np.minimum(np.minimum(r, g), b) >= 225) | ((b > r + 40) & (b > g + 20))


def inside_quads(px: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Whether pixels (P, 2) lie in any of the convex quads (Q, 4, 2) (either winding)."""
    hit = np.zeros(len(px), bool)
    for q in quads:
        e = np.roll(q, -1, axis=0) - q
        cross = e[None, :, 0] * (px[:, None, 1] - q[None, :, 1]) - e[None, :, 1] * (px[:, None, 0] - q[None, :, 0])
        hit |= np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return hit


def test_browser_shows_a_card_in_flight_where_its_nodes_project(one_card, tmp_path):
    import imageio.v3 as iio
    _, out = one_card
    data = payload_of((out / "viewer.html").read_text(encoding="utf-8"))
    t, n = data["n_frames"], data["n_nodes"]
    q = decode(data["positions"], "<f8").reshape(t, 1, n, 2)[:, 0]
    ph = decode(data["phases"], "<i1").reshape(t)
    flying = [k for k in range(t) if ph[k] == 3 and q[k, :, 1].min() > data["floor"]["z"] + 0.05
              and q[k, :, 0].min() > 0.05]
    k = flying[len(flying) // 2]
    console, shot = open_page((out / "viewer.html").as_uri() + f"#frame={k}", tmp_path)
    assert console_errors(console) == [], console
    assert f"debspring-viewer ready frame={k} " in console, console
    # the canvas as the screenshot shows it: the last position the page logged
    views = re.findall(r"debspring-viewer \w+ frame=\d+ canvas=([\d.]+),([\d.]+),([\d.]+),([\d.]+)", console)
    rect = tuple(float(v) for v in views[-1])
    img = iio.imread(shot)[..., :3]
    mask = card_pixels(img)
    b = data["card"]["width"]
    strip = card_surface(q[k][None], b)[0]                       # (2N, 3): both edges
    corners = project(strip, data["camera"], rect).reshape(n, 2, 2)
    quads = np.stack([corners[:-1, 0], corners[1:, 0], corners[1:, 1], corners[:-1, 1]], axis=1)
    # 1. the card's mid-line nodes: a card pixel within 3 px of each
    mid = project(np.column_stack([q[k, :, 0], np.zeros(n), q[k, :, 1]]), data["camera"], rect)
    near = [mask[int(y) - 3:int(y) + 4, int(x) - 3:int(x) + 4].any() for x, y in mid]
    assert np.mean(near) >= 0.9, near
    # 2. the card pixels around it: inside the projected card (2 px of slack for the
    # edges' antialiasing), not beside it
    lo, hi = np.floor(corners.reshape(-1, 2).min(0)) - 30, np.ceil(corners.reshape(-1, 2).max(0)) + 30
    ys, xs = np.mgrid[int(lo[1]):int(hi[1]), int(lo[0]):int(hi[0])]
    px = np.column_stack([xs.ravel(), ys.ravel()]) + 0.5
    shown = mask[ys.ravel(), xs.ravel()]
    grown = [inside_quads(px + d, quads) for d in ((0, 0), (2, 0), (-2, 0), (0, 2), (0, -2))]
    inside = np.any(grown, axis=0)
    # measured (quick scene, one card, chromium 156 with SwiftShader): 1.0 of the mid-line
    # nodes, 1.0 of the card pixels inside, 0.90 of the outline filled; the same image
    # with the projection shifted by 10 px (8 % of the card) gives 0.93, 0.90 and 0.72
    assert shown.sum() > 200                                    # the card is drawn at all
    assert np.mean(inside[shown]) >= 0.97                       # and drawn where it projects
    assert np.mean(shown[inside_quads(px, quads)]) >= 0.8       # and fills its outline


def test_browser_opens_a_run_that_stopped_early_and_says_so(tmp_path):
    scene = load_scene("quick").replace(deck={"n_cards": 1})
    card_spring(scene, out=tmp_path / "run", progress=False, render=False, wall_limit=1e-3)
    console, dom = open_page((tmp_path / "run" / "viewer.html").as_uri(), tmp_path, screenshot=False)
    assert console_errors(console) == [], console
    assert "debspring-viewer ready frame=0" in console
    notes = re.search(r'<div id="notes">(.*?)</div></header>', dom, re.S).group(1)
    assert "This run stopped early" in notes and "wall-clock limit" in notes


def test_view_of_a_killed_run_needs_the_scene_and_says_so(one_card, tmp_path, capsys):
    import shutil
    _, out = one_card
    killed = tmp_path / "killed"
    shutil.copytree(out, killed)
    (killed / "summary.json").unlink()
    assert main(["view", str(killed)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no summary.json" in err and "--scene" in err
    assert main(["view", str(killed), "--scene", "quick"]) == 0
    data = payload_of((killed / "viewer.html").read_text(encoding="utf-8"))
    assert any("did not finish" in n for n in data["notes"]) and data["table"]["rows"] == []


def test_a_spacing_left_to_the_engine_is_read_from_the_frames():
    run = synthetic(3, 4)                 # cards 5e-4 m apart along x (tilt 0)
    run.params["deck"]["spacing"] = 0.0
    assert abs(geometry.spacing(run.positions[0], run.params) - 5e-4) <= 1e-15
    run.params["deck"]["spacing"] = 7e-4  # where the parameters give it, it is theirs
    assert geometry.spacing(run.positions[0], run.params) == 7e-4
