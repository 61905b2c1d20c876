"""Off-screen animation of a card spring run with pyvista: the cards, the hand, the rest of
the deck and the floor, as the viewer draws them (:mod:`debspring.viewer.geometry`).

Each card is drawn as the surface of its real width (:func:`debspring.io.card_surface`)
with its face on the front (rank in two corners, the suit symbol in the middle, red for
hearts and diamonds) and a back pattern on the back, both drawn with matplotlib. The
animation plays the run ``output.slow_motion`` times slower than real time at
``output.fps``: frames between two saved frames are their linear interpolation. It opens
on the deck in the hand, held for :data:`HOLD` s, and ends on the cards at rest for
:data:`END` s while the camera pulls back to the whole scene (the viewer's first view).
During the motion the camera follows the cards that move (their bounding box, smoothed
over :data:`CAMERA_SMOOTHING` s of the run). The animation is a GIF (pyvista with Pillow) or an
MP4 (needs imageio-ffmpeg, the 'video' extra). Rendering needs an OpenGL library on a
headless machine (Debian: libgl1, libegl1 with libegl-mesa0 and libgl1-mesa-dri, or
libosmesa6; VTK 9.4+ picks EGL or OSMesa by itself).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .io import card_surface
from .viewer import geometry

#: Real time (s) the animation holds its first frame (the deck in the hand), and its last
#: (the cards at rest) while the camera pulls back to the whole scene.
HOLD = 0.5
END = 1.0
#: Simulated time (s) over which the camera's focal point and distance are averaged.
CAMERA_SMOOTHING = 0.1
#: Colours of the viewer: the rest of the deck, the hand, the floor.
STACK_COLOR, SKIN_COLOR, FLOOR_COLOR = "#9aa7c7", "#e2b08e", "#b08a5a"

SUIT_SYMBOL = {"S": "\u2660", "H": "\u2665", "D": "\u2666", "C": "\u2663"}
SUIT_COLOR = {"S": "black", "C": "black", "H": "#c00018", "D": "#c00018"}


def _canvas(pixels: tuple[int, int]):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    w, h = pixels
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(plt.Rectangle((0, 0), 1, 1, color="white"))
    return plt, fig, ax


def _pixels(plt, fig) -> NDArray[np.uint8]:
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def back_image(pixels: tuple[int, int] = (140, 200)) -> NDArray[np.uint8]:
    """RGB image (H, W, 3) of a card back: a white border round a blue lattice."""
    plt, fig, ax = _canvas(pixels)
    ax.add_patch(plt.Rectangle((0.055, 0.04), 0.89, 0.92, color="#1d3f8f"))
    for k in np.linspace(-1.0, 1.0, 15):
        ax.plot([0.055, 0.945], [0.04 + k, 0.96 + k], color="#6f8fd8", lw=1.2, clip_on=True)
        ax.plot([0.055, 0.945], [0.96 + k, 0.04 + k], color="#6f8fd8", lw=1.2, clip_on=True)
    ax.add_patch(plt.Rectangle((0, 0), 0.055, 1, color="white", zorder=3))
    ax.add_patch(plt.Rectangle((0.945, 0), 0.055, 1, color="white", zorder=3))
    ax.add_patch(plt.Rectangle((0, 0), 1, 0.04, color="white", zorder=3))
    ax.add_patch(plt.Rectangle((0, 0.96), 1, 0.04, color="white", zorder=3))
    return _pixels(plt, fig)


def face_image(face: str, pixels: tuple[int, int] = (140, 200)) -> NDArray[np.uint8]:
    """RGB image (H, W, 3) of a card face such as "AS" (ace of spades), "10H"."""
    rank, suit = face[:-1], face[-1]
    plt, fig, ax = _canvas(pixels)
    ax.add_patch(plt.Rectangle((0.02, 0.015), 0.96, 0.97, fill=False, lw=2, ec="#444444"))
    color = SUIT_COLOR[suit]
    sym = SUIT_SYMBOL[suit]
    ax.text(0.1, 0.9, f"{rank}\n{sym}", color=color, fontsize=15, ha="left", va="top",
            fontweight="bold", linespacing=0.9)
    ax.text(0.9, 0.1, f"{rank}\n{sym}", color=color, fontsize=15, ha="right", va="bottom",
            fontweight="bold", rotation=180, linespacing=0.9)
    ax.text(0.5, 0.5, sym, color=color, fontsize=56 if rank in ("A", "J", "Q", "K") else 40,
            ha="center", va="center")
    return _pixels(plt, fig)



def _pyvista():
    import pyvista as pv
    pv.OFF_SCREEN = True
    return pv


def animation_frames(times: NDArray[np.float64], fps: int, slow_motion: float) -> NDArray[np.float64]:
    """Fractional saved-frame positions of the animation frames: ``fps * slow_motion``
    a simulated second from the first saved frame to the last, with HOLD s of real time on
    the first and END s on the last. Position 2.5 is halfway between saved frames 2 and 3."""
    rate = fps * slow_motion                       # animation frames a simulated second
    n = int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    t = times[0] + np.arange(n) / rate
    motion = np.interp(t, times, np.arange(len(times), dtype=float))
    return np.concatenate([np.zeros(int(round(HOLD * fps))), motion,
                           np.full(int(round(END * fps)), len(times) - 1.0)])


def interpolate(frames: NDArray[np.float64], pos: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear interpolation (F, ...) of the saved ``frames`` (T, ...) at positions ``pos``."""
    i = np.clip(np.floor(pos).astype(int), 0, max(len(frames) - 2, 0))
    j = np.minimum(i + 1, len(frames) - 1)
    a = (pos - i).reshape((-1,) + (1,) * (frames.ndim - 1))
    return (1.0 - a) * frames[i] + a * frames[j]


def follow_camera(positions: NDArray[np.float64], phases: NDArray[np.int64], rate: float,
                  params: dict, aspect: float, fov: float = 25.0) -> tuple[NDArray, NDArray]:
    """Focal points (F, 3) and camera positions (F, 3), m, that keep the moving cards (in
    release or flight; all cards when none moves) in view, from the viewer's direction.

    positions : (F, C, N, 2) at the animation frames, m; phases : (F, C); rate : animation
    frames a simulated second (the smoothing window is CAMERA_SMOOTHING s of the run).
    """
    moving = np.isin(phases, (2, 3))
    use = np.where(moving.any(axis=1, keepdims=True), moving, True)[..., None, None]
    big = np.where(use, positions, np.nan)
    lo, hi = np.nanmin(big, axis=(1, 2)), np.nanmax(big, axis=(1, 2))
    width = float(params["card"]["width"])
    length = float(params["card"]["length"])
    half = np.maximum(0.5 * (hi - lo), 1.5 * length)          # at least 3 card lengths seen
    t = np.tan(np.radians(0.5 * fov))
    dist = 1.3 * np.maximum(half[:, 1] / t, half[:, 0] / (t * aspect)) + width
    centre = 0.5 * (lo + hi)
    k = max(1, int(round(CAMERA_SMOOTHING * rate)))
    kernel = np.ones(2 * k + 1) / (2 * k + 1)
    smooth = [np.convolve(np.pad(v, k, mode="edge"), kernel, mode="valid")
              for v in (centre[:, 0], centre[:, 1], dist)]
    focal = np.column_stack([smooth[0], np.zeros(len(dist)), smooth[1]])
    view = np.array([0.30, -0.92, 0.20])
    return focal, focal + smooth[2][:, None] * (view / np.linalg.norm(view))


def _card_meshes(pv, plotter, chains, faces, width) -> list:
    """Each card twice on one surface: the face seen from the front, the back from behind."""
    meshes = []
    back = pv.Texture(back_image())
    for k, face in enumerate(faces):
        pts, quads, uv = card_surface(chains[k:k + 1], width)
        mesh = pv.PolyData(pts, np.hstack([np.full((len(quads), 1), 4), quads]).ravel())
        mesh.active_texture_coordinates = uv.astype(np.float32)
        # the strip's quads wind toward -x (the back of the deck in the hand)
        for tex, cull in ((pv.Texture(face_image(face)), "front"), (back, "back")):
            plotter.add_mesh(mesh, texture=tex, culling=cull, show_edges=False, ambient=0.5,
                             diffuse=0.6, specular=0.1)
        meshes.append(mesh)
    return meshes


def _capsule(pv, cap):
    d = cap[3:6] - cap[:3]
    return pv.Capsule(center=0.5 * (cap[:3] + cap[3:6]), direction=d, radius=cap[6],
                      cylinder_length=float(np.linalg.norm(d)), resolution=16)


def _still_scene(pv, plotter, result, params, width) -> None:
    """The rest of the deck (frozen stack) and the floor, which do not move."""
    for layer in geometry.stack_curves(result.positions[0], params):
        pts, quads, _ = card_surface(layer[None], width)
        plotter.add_mesh(pv.PolyData(pts, np.hstack([np.full((len(quads), 1), 4), quads]).ravel()),
                         color=STACK_COLOR, ambient=0.4)
    ground, xmin, xmax = geometry.floor_extent(result.positions, params)
    plotter.add_mesh(pv.Plane(center=(0.5 * (xmin + xmax), 0.0, ground - 1e-4), direction=(0, 0, 1),
                              i_size=xmax - xmin, j_size=4 * width), color=FLOOR_COLOR, ambient=0.3)


def render_animation(result, out: Path, filename: str | None = None) -> Path:
    """Render ``result`` to ``out/cards.gif`` (or .mp4), off screen; returns the path."""
    pv = _pyvista()
    sc = result.scene
    params = sc.to_dict()
    path = Path(out) / (filename or f"cards.{sc.output.video}")
    if not len(result.positions):
        raise ValueError("nothing to render: the run saved no frames")
    width = sc.card.card().width
    pos = animation_frames(result.times, sc.output.fps, sc.output.slow_motion)
    chains = interpolate(result.positions, pos)
    phases = result.phases[np.floor(pos + 1e-9).astype(int)]
    w, h = sc.output.window
    focal, eye = follow_camera(chains, phases, sc.output.fps * sc.output.slow_motion, params, w / h)
    # the end: from the last follow view back to the whole scene (smoothstep)
    end = int(round(END * sc.output.fps))
    if end > 1:
        whole = geometry.camera(result.positions, params, 25.0, w / h)
        a = np.linspace(0.0, 1.0, end)
        a = (a * a * (3.0 - 2.0 * a))[:, None]
        focal[-end:] = (1 - a) * focal[-end - 1] + a * np.array(whole["target"])
        eye[-end:] = (1 - a) * eye[-end - 1] + a * np.array(whole["position"])

    plotter = pv.Plotter(off_screen=True, window_size=[w, h])
    plotter.set_background("#cfd8e3")
    meshes = _card_meshes(pv, plotter, chains[0], [c.face for c in result.cards], width)
    first = result.positions[0]
    caps = [_capsule(pv, c) for c in np.concatenate([geometry.fingers(first, chains[0], phases[0], params),
                                                      geometry.thumb(first, params)])]
    for c in caps:
        plotter.add_mesh(c, color=SKIN_COLOR, smooth_shading=True, ambient=0.3)
    _still_scene(pv, plotter, result, params, width)
    plotter.camera.view_angle = 25.0
    text = plotter.add_text("", font_size=10)
    if sc.output.video == "mp4":
        plotter.open_movie(str(path), framerate=sc.output.fps)
    else:
        plotter.open_gif(str(path), fps=sc.output.fps)
    for f in range(len(pos)):
        for k, mesh in enumerate(meshes):
            mesh.points = card_surface(chains[f][k:k + 1], width)[0]
        for c, cap in zip(caps, geometry.fingers(first, chains[f], phases[f], params)):
            c.points = _capsule(pv, cap).points
        plotter.camera_position = [tuple(eye[f]), tuple(focal[f]), (0, 0, 1)]
        t = np.interp(pos[f], np.arange(len(result.times)), result.times)
        text.SetText(2, f"t = {t:.3f} s  ({sc.output.slow_motion:g}x slow motion)")
        plotter.write_frame()
    plotter.close()
    return path
