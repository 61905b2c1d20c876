"""Off-screen animation of a card spring run with pyvista: card faces, a ground plane.

Each card is drawn as the surface of its real width (:func:`debspring.io.card_surface`)
with a texture of its face, drawn procedurally with matplotlib (rank in two corners, the
suit symbol in the middle, red for hearts and diamonds). The animation is a GIF (pyvista
with Pillow) or an MP4 (needs imageio-ffmpeg, the 'video' extra). Rendering needs an
OpenGL library on a headless machine (Debian: libgl1, libegl1 with libegl-mesa0 and
libgl1-mesa-dri, or libosmesa6; VTK 9.4+ picks EGL or OSMesa by itself).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .io import card_surface

SUIT_SYMBOL = {"S": "\u2660", "H": "\u2665", "D": "\u2666", "C": "\u2663"}
SUIT_COLOR = {"S": "black", "C": "black", "H": "#c00018", "D": "#c00018"}


def face_image(face: str, pixels: tuple[int, int] = (140, 200)) -> NDArray[np.uint8]:
    """RGB image (H, W, 3) of a card face such as "AS" (ace of spades), "10H"."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rank, suit = face[:-1], face[-1]
    w, h = pixels
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(plt.Rectangle((0, 0), 1, 1, color="white"))
    ax.add_patch(plt.Rectangle((0.02, 0.015), 0.96, 0.97, fill=False, lw=2, ec="#444444"))
    color = SUIT_COLOR[suit]
    sym = SUIT_SYMBOL[suit]
    ax.text(0.1, 0.9, f"{rank}\n{sym}", color=color, fontsize=15, ha="left", va="top",
            fontweight="bold", linespacing=0.9)
    ax.text(0.9, 0.1, f"{rank}\n{sym}", color=color, fontsize=15, ha="right", va="bottom",
            fontweight="bold", rotation=180, linespacing=0.9)
    ax.text(0.5, 0.5, sym, color=color, fontsize=56 if rank in ("A", "J", "Q", "K") else 40,
            ha="center", va="center")
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def _pyvista():
    import pyvista as pv
    pv.OFF_SCREEN = True
    return pv


def render_animation(result, out: Path, filename: str | None = None) -> Path:
    """Render the frames of ``result`` to ``out/cards.gif`` (or .mp4), off screen.

    Returns the path written.
    """
    pv = _pyvista()
    sc = result.scene
    video = sc.output.video
    path = Path(out) / (filename or f"cards.{video}")
    width = sc.card.card().width
    frames = result.positions
    times = result.times
    if not len(frames):
        raise ValueError("nothing to render: the run saved no frames")
    stride = max(1, int(round(1.0 / (sc.output.fps * sc.output.frame_interval))))
    picks = list(range(0, len(frames), stride))
    if picks[-1] != len(frames) - 1:
        picks.append(len(frames) - 1)
    n_cards = frames.shape[1]
    faces = [c.face for c in result.cards]

    plotter = pv.Plotter(off_screen=True, window_size=list(sc.output.window))
    plotter.set_background("#dfe6ee")
    meshes = []
    for k in range(n_cards):
        pts, quads, uv = card_surface(frames[picks[0]][k:k + 1], width)
        cells = np.hstack([np.full((len(quads), 1), 4), quads]).ravel()
        mesh = pv.PolyData(pts, cells)
        mesh.active_texture_coordinates = uv.astype(np.float32)
        tex = pv.Texture(face_image(faces[k]))
        plotter.add_mesh(mesh, texture=tex, smooth_shading=True, show_edges=False, ambient=0.5,
                         diffuse=0.6, specular=0.1)
        meshes.append(mesh)
    all_pts = frames.reshape(-1, 2)
    lo, hi = all_pts.min(axis=0), all_pts.max(axis=0)
    ground = sc.flight.ground_height
    size_x = max(hi[0] - lo[0], 0.2) * 1.3
    plane = pv.Plane(center=(0.5 * (lo[0] + hi[0]), 0.0, ground), direction=(0, 0, 1),
                     i_size=size_x, j_size=max(0.3, 4 * width))
    plotter.add_mesh(plane, color="#b08a5a", ambient=0.3)
    centre = (0.5 * (lo[0] + hi[0]), 0.0, 0.5 * (ground + hi[1]))
    span = max(size_x, hi[1] - ground)
    # from in front and to the side of the thumb, so the card faces (normal along x while
    # the cards stand in the hand) are seen obliquely rather than edge-on
    plotter.camera_position = [(centre[0] - 0.75 * span, -0.85 * span, centre[2] + 0.35 * span),
                               centre, (0, 0, 1)]
    text = plotter.add_text("", font_size=10)
    if video == "mp4":
        plotter.open_movie(str(path), framerate=sc.output.fps)
    else:
        plotter.open_gif(str(path), fps=sc.output.fps)
    for i in picks:
        for k, mesh in enumerate(meshes):
            pts, _, _ = card_surface(frames[i][k:k + 1], width)
            mesh.points = pts
        text.SetText(2, f"t = {times[i]:.3f} s")
        plotter.write_frame()
    plotter.close()
    return path
