"""The plate run's animation (debspring.plate.render): its frame count from the slow motion
and fps arithmetic, the card drawn where the frames put it, the thumb while the card is
against it, and plate_spring writing cards.gif.

The pixel tests use synthetic frames (a rigid card thrown from upright in the hand to flat
on the floor: the motion is known, the run's physics is tested in test_plate_spring) in a
small window; the GIF is read back with Pillow, which stores a run of identical frames
once with their durations added (the held first and last frames), so the frame count is
checked as the GIF's total duration and its distinct frames.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from debspring import Scene, card_spring
from debspring.plate.hand import PlateFrame
from debspring.plate.mesh import PlateMesh
from debspring.plate.render import render_plate_animation, thumb_corners, to_view
from debspring.plate.spring import thumb_plane
from debspring.render import END, HOLD

ONE = {"n_cards": 1, "last_stack": "none"}
FPS, SLOW = 20, 2.0                # 50 ms a frame: whole centiseconds, as a GIF stores them
WINDOW = (200, 125)
TEXT_ROWS = 22                     # the time line in the top left corner


def scene(**output) -> Scene:
    return Scene().replace(model={"kind": "plate", "nx": 7, "ny": 5}, deck=ONE,
                           output={"render": False, "progress": False, "fps": FPS,
                                   "slow_motion": SLOW, "window": list(WINDOW), **output})


def thrown(sc: Scene, n: int = 25, dt: float = 1 / 60, held: int = 3, rest: int = 4):
    """A rigid card from upright in the hand (phase 2 for ``held`` frames) turned by 90 deg
    about the across axis while it flies 0.15 m forward, flat on the floor at the end (the
    last ``rest`` frames at rest, phase 0)."""
    card = sc.card.card()
    mesh = PlateMesh(card.length, card.width, 7, 5)
    q0 = PlateFrame(sc, mesh).straight()
    c0 = q0.mean(axis=0)
    land = np.array([0.15, sc.flight.ground_height + 0.5 * sc.card.contact_thickness, 0.0])
    a = np.clip(np.arange(n) / (n - 1 - rest), 0.0, 1.0)
    frames = []
    for s in a:
        phi = -0.5 * math.pi * s                     # top edge toward the front, down
        rot = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0],
                        [0, 0, 1]])
        frames.append((q0 - c0) @ rot.T + (1 - s) * c0 + s * land)
    phases = np.where(np.arange(n) < held, 2, 3)
    phases[-rest:] = 0
    return SimpleNamespace(scene=sc, times=0.3 + dt * np.arange(n),
                           positions=np.array(frames)[:, None], phases=phases[:, None])


def gif_frames(path) -> tuple[list[np.ndarray], list[int], int]:
    """The GIF's stored frames (RGB), the animation frame each starts at, and the GIF's
    total duration, ms."""
    im = Image.open(path)
    frames, starts, total = [], [], 0
    for k in range(im.n_frames):
        im.seek(k)
        starts.append(total * FPS // 1000)
        total += im.info["duration"]
        frames.append(np.asarray(im.convert("RGB")).astype(int))
    return frames, starts, total


def frame_at(frames: list, starts: list[int], k: int) -> np.ndarray:
    """Animation frame ``k`` of the stored ``frames`` that begin at ``starts``."""
    return frames[int(np.searchsorted(starts, k, side="right")) - 1]


def card_box(img: np.ndarray) -> tuple[int, int]:
    """Height and width (pixels) of the card's pixels below the time line: the back's blue
    (b > r + 50) or the face's greys (channels within 12 of each other; the background
    #cfd8e3 spans 20, the floor, the thumb and their blends with it are warmer), its
    largest connected patch."""
    body = img[TEXT_ROWS:]
    r, b = body[..., 0], body[..., 2]
    card = (b > r + 50) | (body.max(axis=-1) - body.min(axis=-1) <= 12)
    # the largest connected patch: the GIF's palette leaves grey specks along the floor's
    # anti-aliased outline
    labels, n = ndimage.label(card)
    ys, xs = np.nonzero(labels == 1 + np.argmax(ndimage.sum(card, labels, range(1, n + 1))))
    return int(ys.max() - ys.min() + 1), int(xs.max() - xs.min() + 1)


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    sc = scene()
    result = thrown(sc)
    path = render_plate_animation(result, tmp_path_factory.mktemp("anim"))
    return result, path


def test_frame_count_from_slow_motion_and_fps(animation):
    """0.4 s of run at 20 fps and 2x slow motion: 16 intervals, 17 frames, after HOLD = 0.5 s
    (10 frames) on the first and before END = 1 s (20 frames) on the last: 47 frames,
    2.35 s. Stored: each of the 17 moving frames and at least one held frame; the camera,
    smoothed over 0.1 s of run (4 frames each side), still moves in the first frames of
    the end and last frames of the hold, which are stored too (measured: 23 of 47)."""
    result, path = animation
    span = result.times[-1] - result.times[0]
    motion = math.floor(span * FPS * SLOW + 1e-9) + 1
    assert motion == 17
    expected = round(HOLD * FPS) + motion + round(END * FPS)
    frames, _, total = gif_frames(path)
    assert total == expected * 1000 // FPS == 2350
    assert motion + 1 <= len(frames) <= motion + 1 + 2 * 4
    assert frames[0].shape == (WINDOW[1], WINDOW[0], 3)


def test_card_goes_from_upright_to_flat(animation):
    """Upright in the hand, seen from the side nearly along its width, the card is taller
    than wide; flat on the floor, seen from 11.5 deg above, wider than tall. Measured:
    (h, w) = (31, 6) px at the start, (5, 30) at the end."""
    _, path = animation
    frames, _, _ = gif_frames(path)
    h0, w0 = card_box(frames[0])
    h1, w1 = card_box(frames[-1])
    assert h0 > 2 * w0
    assert w1 > 4 * h1


def test_thumb_only_while_the_card_is_against_it(animation):
    """Thumb-coloured pixels (b / r near the skin's 0.63, the floor's is 0.51) in the
    first frame (phase 2) and none in the first frame of the flight (phase 3 from saved
    frame 3, animation frame HOLD * FPS + 2 at 1.5 saved frames an animation frame), the
    thumb still in view there. Measured: 40 and 0; 44 in that frame with the thumb
    drawn throughout."""
    _, path = animation
    frames, starts, _ = gif_frames(path)

    def skin(img):
        r, g, b = (img[TEXT_ROWS:, :, k].astype(float) + 1e-9 for k in range(3))
        return int(np.count_nonzero((r > 60) & (g < r) & (abs(b / r - 0.63) < 0.05)
                                    & (abs(g / r - 0.78) < 0.05)))
    assert skin(frames[0]) > 20
    assert skin(frame_at(frames, starts, round(HOLD * FPS) + 2)) == 0


def test_thumb_rectangle_lies_on_the_contact_plane():
    """The drawn thumb's corners lie on the thumb's plane (normal the card axis) through
    the bottom edge's lowest point, reaching thumb_tip in front of it, and to_view is a
    rotation (determinant 1)."""
    sc = Scene().replace(model={"kind": "plate", "nx": 7, "ny": 5}, deck=ONE,
                         hand={"tilt": 12.0})
    card = sc.card.card()
    frame = PlateFrame(sc, PlateMesh(card.length, card.width, 7, 5))
    q = frame.straight()
    c = thumb_corners(sc, q)
    plane = thumb_plane(frame, sc.hand.thumb_tip, q)
    assert np.max(np.abs(plane.gap(c))) < 1e-15
    ahead = (c - plane.origin) @ frame.front
    assert abs(ahead.max() - sc.hand.thumb_tip) < 1e-15
    assert abs(np.linalg.det(to_view(np.eye(3))) - 1.0) < 1e-15


def test_plate_spring_writes_the_gif(tmp_path):
    """A 5 x 3 card stopped 2 ms after release with render on: cards.gif with the
    summary naming it (and the run's frames: hold, 1 + floor(0.002 * 40), end). The gains
    are twist.toml's (kp 50 N/m, kd 1 N s/m): phase I ends at 0.38 s, not 0.71 s."""
    import json
    r = card_spring(scene().replace(model={"nx": 5, "ny": 3}, hand={"kp": 50.0, "kd": 1.0},
                                    flight={"max_time": 0.002}), out=tmp_path, render=True)
    assert r.extras["plate"]["animation"] == "cards.gif"
    assert json.loads((tmp_path / "summary.json").read_text())["plate"]["animation"] \
        == "cards.gif"
    _, _, total = gif_frames(tmp_path / "cards.gif")
    motion = math.floor((r.times[-1] - r.times[0]) * FPS * SLOW + 1e-9) + 1
    assert total == (round(HOLD * FPS) + motion + round(END * FPS)) * 1000 // FPS
