"""Off-screen animation of a plate card spring run (issue 15, item 4): ``cards.gif``.

The conventions are the beam's (:mod:`debspring.render`): pyvista off screen in a window
of ``output.window`` pixels, ``output.fps`` frames a second, the run played
``output.slow_motion`` times slower than real time, the animation frames between two saved
frames their linear interpolation (:func:`debspring.render.animation_frames`), the first
frame held :data:`debspring.render.HOLD` s and the last :data:`debspring.render.END` s, and
the camera following the card from in front of the deck and to its side
(:func:`debspring.render.follow_camera`, which keeps it centred in a view at least three
card lengths across).

It draws the card's real triangulated mid-surface (the plate mesh's nodes where the run
put them) with the card's face on the side its rest normal points to (the front, the bow's
side in the hand) and the card back on the other side, the floor, and the thumb while the
card is against it (phase II): the frictionless plane of
:func:`debspring.plate.spring.thumb_plane`, drawn from ``THUMB_BACK`` behind the card's
bottom edge to the thumb's tip, across the card's width.

Coordinates: the plate run's (x front, y up, z across, m) are drawn as the beam's viewer
draws its bending plane (x front, z up): (x, y, z) -> (x, -z, y), a rotation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .. import render as beam_render
from ..viewer import geometry
from .hand import PlateFrame
from .mesh import PlateMesh

Array = NDArray[np.float64]

#: How far the drawn thumb reaches behind the card's bottom edge, m (the contact plane
#: itself has no end on that side).
THUMB_BACK = 0.02
#: How far the drawn thumb and floor reach beyond the card's width on each side (-).
SIDE_MARGIN = 0.2
#: The card's phase numbers (as :mod:`debspring.plate.spring`): against the thumb.
RELEASE = 2


def to_view(points: Array) -> Array:
    """Plate-run points (..., 3), x front, y up, z across (m), to the viewer's frame
    (x front, z up): (x, y, z) -> (x, -z, y), a rotation by 90 deg about x."""
    p = np.asarray(points, float)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def card_meshes(pv, mesh: PlateMesh, points: Array) -> list:
    """The card twice on one surface, (face, back): the face textured seen from the side
    of the rest normal (+z of :class:`PlateMesh`, the front in the hand), the back from the
    other; ``points`` (N, 3) in the viewer's frame, m."""
    cells = np.hstack([np.full((len(mesh.triangles), 1), 3), mesh.triangles]).ravel()
    s, w = mesh.rest[:, 0] / mesh.length, mesh.rest[:, 1] / mesh.width
    # the image's height runs along the card, bottom edge (x = 0) at its foot; seen from
    # the rest normal's side the width coordinate runs right to left, so the face flips u
    out = []
    for u in (1.0 - w, w):
        m = pv.PolyData(points.copy(), cells)
        m.active_texture_coordinates = np.column_stack([u, s]).astype(np.float32)
        out.append(m)
    return out


def thumb_corners(scene, first: Array) -> Array | None:
    """The thumb's drawn rectangle (4, 3), m, in the plate run's frame, from the card at
    the start of phase II, ``first`` (N, 3); None for a scene without a thumb tip ahead."""
    from .spring import thumb_plane
    mesh = PlateMesh(scene.card.card().length, scene.card.card().width, scene.model.nx,
                     scene.model.ny)
    frame = PlateFrame(scene, mesh)
    plane = thumb_plane(frame, scene.hand.thumb_tip, first)
    o, f = plane.origin, frame.front
    half = (0.5 + SIDE_MARGIN) * mesh.width
    z = first[:, 2].mean()
    lo, hi = -THUMB_BACK, scene.hand.thumb_tip
    corners = [o + a * f + (z - o[2] + b) * frame.across
               for a, b in ((lo, -half), (hi, -half), (hi, half), (lo, half))]
    return np.array(corners)


def _floor(pv, positions: Array, params: dict, width: float):
    ground, xmin, xmax = geometry.floor_extent(positions, params)
    z = positions[..., 2]
    span = max(float(z.max() - z.min()), width) + 4 * width
    centre = (0.5 * (xmin + xmax), -0.5 * float(z.max() + z.min()), ground - 1e-4)
    return pv.Plane(center=centre, direction=(0, 0, 1), i_size=xmax - xmin, j_size=span)


def _setup(pv, plotter, result, chains: Array) -> tuple[list, object | None]:
    """Card meshes (textured), the floor and the thumb (None without one) into ``plotter``."""
    sc = result.scene
    card = sc.card.card()
    mesh = PlateMesh(card.length, card.width, sc.model.nx, sc.model.ny)
    if chains.shape[-2] != mesh.n_nodes:
        raise ValueError(f"result.positions has {chains.shape[-2]} nodes a card: the scene's "
                         f"model.nx x model.ny mesh has {mesh.n_nodes}")
    meshes = card_meshes(pv, mesh, to_view(chains[0, 0]))
    face = result.cards[0].face if getattr(result, "cards", None) else sc.deck.face(0)
    textures = (pv.Texture(beam_render.face_image(face)), pv.Texture(beam_render.back_image()))
    for m, tex, cull in zip(meshes, textures, ("back", "front")):
        plotter.add_mesh(m, texture=tex, culling=cull, show_edges=False, ambient=0.5,
                         diffuse=0.6, specular=0.1)
    plotter.add_mesh(_floor(pv, result.positions[:, 0], sc.to_dict(), card.width),
                     color=beam_render.FLOOR_COLOR, ambient=0.3)
    thumb = None
    if result.phases[0, 0] == RELEASE:
        c = to_view(thumb_corners(sc, result.positions[0, 0]))
        thumb = plotter.add_mesh(pv.PolyData(c, np.array([4, 0, 1, 2, 3])),
                                 color=beam_render.SKIN_COLOR, ambient=0.4)
    return meshes, thumb


def render_plate_animation(result, out: Path, filename: str | None = None) -> Path:
    """Render the plate run ``result`` to ``out/cards.gif`` (or .mp4), off screen.

    Parameters
    ----------
    result : SpringResult
        A plate run's (:func:`debspring.plate.spring.plate_spring`): its ``scene``,
        ``times`` (T,) s, ``positions`` (T, 1, N, 3) m and ``phases`` (T, 1).
    out : Path
        Directory to write into.
    filename : str, optional
        Name of the file (default ``cards.<output.video>``).

    Returns
    -------
    Path
        The animation written.

    Raises
    ------
    ValueError
        When the run saved no frames, or its frames are not of the scene's mesh.
    """
    if not len(result.positions):
        raise ValueError("nothing to render: the run saved no frames")
    import pyvista as pv
    pv.OFF_SCREEN = True
    sc = result.scene
    path = Path(out) / (filename or f"cards.{sc.output.video}")
    pos = beam_render.animation_frames(result.times, sc.output.fps, sc.output.slow_motion)
    chains = beam_render.interpolate(result.positions, pos)
    phases = result.phases[np.floor(pos + 1e-9).astype(int)]
    w, h = sc.output.window
    focal, eye = beam_render.follow_camera(chains[..., :2], phases, sc.output.fps
                                           * sc.output.slow_motion, sc.to_dict(), w / h)
    plotter = pv.Plotter(off_screen=True, window_size=[w, h])
    plotter.set_background("#cfd8e3")
    meshes, thumb = _setup(pv, plotter, result, chains)
    plotter.camera.view_angle = 25.0
    text = plotter.add_text("", font_size=10)
    if sc.output.video == "mp4":
        plotter.open_movie(str(path), framerate=sc.output.fps)
    else:
        plotter.open_gif(str(path), fps=sc.output.fps)
    for f in range(len(pos)):
        for m in meshes:
            m.points = to_view(chains[f, 0])
        if thumb is not None:
            thumb.SetVisibility(bool(phases[f, 0] == RELEASE))
        plotter.camera_position = [tuple(eye[f]), tuple(focal[f]), (0, 0, 1)]
        t = np.interp(pos[f], np.arange(len(result.times)), result.times)
        text.SetText(2, f"t = {t:.3f} s  ({sc.output.slow_motion:g}x slow motion)")
        plotter.write_frame()
    plotter.close()
    return path
