"""The animation's timing (slow motion, holds, interpolation) and its camera, which keeps the
moving cards in view. The rendering itself is exercised by test_cli (cards.gif)."""

import math

import numpy as np

from debspring import load_scene
from debspring.render import END, HOLD, animation_frames, follow_camera, interpolate


def test_slow_motion_gives_fps_times_slow_motion_frames_a_simulated_second():
    times = 0.208 + np.arange(42) / 60.0        # the default scene: 42 frames at 1/60 s
    pos = animation_frames(times, fps=30, slow_motion=4.0)
    hold, end = round(HOLD * 30), round(END * 30)
    motion = pos[hold:-end]
    assert len(motion) == math.floor(41 / 60 * 120 + 1e-9) + 1 == 83
    assert len(pos) == 83 + hold + end >= 100
    assert np.all(pos[:hold] == 0) and np.all(pos[-end:] == 41)
    # two animation frames a saved frame: 0, 0.5, 1, ...
    assert np.allclose(np.diff(motion), 0.5)
    assert len(animation_frames(times, 30, 1.0)) == 41 // 2 + 1 + hold + end


def test_interpolation_is_exact_at_saved_frames_and_linear_between():
    rng = np.random.default_rng(1)
    frames = rng.normal(size=(5, 2, 3, 2))
    assert np.array_equal(interpolate(frames, np.arange(5.0)), frames)
    mid = interpolate(frames, np.array([1.25, 4.0]))
    assert np.allclose(mid[0], 0.75 * frames[1] + 0.25 * frames[2], rtol=0, atol=1e-15)


def test_camera_keeps_the_moving_cards_in_view():
    params = load_scene("default").to_dict()
    n, f = 25, 200
    t = np.linspace(0.0, 0.5, f)
    s = np.linspace(0.0, 0.0889, n)
    q = np.zeros((f, 2, n, 2))
    q[:, 0, :, 0] = 2.4 * t[:, None] + s * 0.5      # card 0 thrown, tilted
    q[:, 0, :, 1] = 0.6 * t[:, None] - 4.9 * t[:, None] ** 2 + s
    q[:, 1, :, 1] = s                               # card 1 in the hand
    phases = np.column_stack([np.full(f, 3), np.full(f, 1)])
    aspect, fov = 1.6, 25.0
    focal, eye = follow_camera(q, phases, rate=400.0, params=params, aspect=aspect, fov=fov)
    tan = math.tan(math.radians(fov / 2))
    for k in range(f):
        z = (eye[k] - focal[k]) / np.linalg.norm(eye[k] - focal[k])
        x = np.cross([0, 0, 1], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        for w in (-0.5, 0.5):                       # both edges of the flying card
            p = np.column_stack([q[k, 0, :, 0], np.full(n, w * 0.0635), q[k, 0, :, 1]]) - eye[k]
            depth = -(p @ z)
            assert np.all(np.abs(p @ x / depth) <= 0.95 * tan * aspect)
            assert np.all(np.abs(p @ y / depth) <= 0.95 * tan)
    # and it moves with the card: the focal point follows its centre
    centre = q[:, 0].mean(axis=1)
    assert np.max(np.abs(focal[20:-20, 0] - centre[20:-20, 0])) < 0.05
