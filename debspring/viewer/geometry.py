"""What the viewer and the animation draw besides the cards: the hand, the rest of the deck,
the floor and the camera, all derived from a run's saved frames and its scene parameters.

Coordinates are those of the VTK series (:mod:`debspring.io`): a point (x, y) of the
bending plane is (x, 0, y) in 3-D, z up, and the card width runs along the 3-D y axis.

The hand of the run (:mod:`debspring.spring`, paper sec. 2.2a): the fingers pin the top node
(N-1) of every card still held, the thumb is a surface through the front card's bottom
node at the end of phase I, perpendicular to the card axis a = (sin tilt, cos tilt),
ending ``hand.thumb_tip`` in front of it along f = (cos tilt, -sin tilt). The frames start
at the first release (t0, the end of phase I), so frame 0 holds every card at its hand
position: the front card's phase-I shape shifted back by k ``deck.spacing`` along f. The
stack behind the last card (``deck.last_stack = "frozen"``, or every card's with
``deck.stack = "frozen"``) is that card's shape shifted back one more spacing and fitted
by a polynomial of degree ``deck.stack_degree`` in the hand frame, as the run fits it
(:meth:`debspring.obstacles.PolynomialCurve.fit`). With ``deck.last_stack = "card"`` that
curve is the reserve, the rest of the deck's front card held for good (the run's frozen
curve lies one spacing behind it): the frames leave the reserve out, and it moves by
microns when the last card pushes it, so the viewer draws it still.

Fingers and thumb are drawn as capsules (segment p0-p1 and radius, m): three fingers lying
on the top edge of the deck across its thickness, whose front end follows the front-most
card still held, and one thumb under the bottom edge up to its tip. They do not move
otherwise, as in the run (phase I, where the thumb pushes, is not in the frames).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..obstacles import PolynomialCurve

Array = NDArray[np.float64]

#: Radii of the drawn finger and thumb capsules, m (a finger is about 16 mm thick).
FINGER_RADIUS = 8e-3
THUMB_RADIUS = 10e-3
#: Across-width positions of the three fingers, as fractions of the card width.
FINGER_OFFSETS = (-0.3, 0.0, 0.3)
#: How far fingers and thumb reach back from the front of the deck, m.
REACH = 0.06
#: Depth of the rest of the deck drawn behind the frozen stack, m, and its layers.
DECK_DEPTH = 8e-3
DECK_LAYERS = 8
#: Phase numbers of the frames (SpringResult.phases): 1 held, 2 release, 3 flight, 0 rest.
HELD = 1


def hand_frame(params: dict[str, Any]) -> tuple[Array, Array]:
    """The card axis a (bottom -> top) and the front direction f of the hand (unit, -)."""
    tilt = math.radians(float(params["hand"]["tilt"]))
    return np.array([math.sin(tilt), math.cos(tilt)]), np.array([math.cos(tilt), -math.sin(tilt)])


def _to3(p: Array, y: float = 0.0) -> Array:
    """Bending-plane points (..., 2) to 3-D (..., 3) at width coordinate ``y`` (m)."""
    p = np.asarray(p, float)
    out = np.empty(p.shape[:-1] + (3,))
    out[..., 0], out[..., 1], out[..., 2] = p[..., 0], y, p[..., 1]
    return out


#: Spacing drawn for a one-card run whose parameters leave it to the engine (0), m: the
#: smallest automatic spacing of debspring.spring.world.
FALLBACK_SPACING = 5e-4


def spacing(first: Array, params: dict[str, Any]) -> float:
    """The deck spacing of the run, m: ``deck.spacing`` where the parameters give it;
    where they leave it to the engine (0), the distance along f between the first two
    cards of frame 0 (exact: card k is the front card shifted back k spacings)."""
    s = float(params["deck"]["spacing"])
    if s > 0.0:
        return s
    if len(first) > 1:
        return float((first[0, 0] - first[1, 0]) @ hand_frame(params)[1])
    return FALLBACK_SPACING


def fingers(first: Array, positions: Array, phases: Array, params: dict[str, Any]) -> Array:
    """Finger capsules of one frame, (3, 7): p0 (3), p1 (3), radius, m.

    Parameters
    ----------
    first : (C, N, 2) node positions of frame 0 (every card in the hand), m.
    positions : (C, N, 2) node positions of this frame, m.
    phases : (C,) phase numbers of this frame.
    params : the scene parameters (summary.json "parameters").
    """
    axis, front = hand_frame(params)
    held = np.flatnonzero(np.asarray(phases) == HELD)
    # the front-most card still held; with none, the top of the rest of the deck
    top = positions[held[0], -1] if len(held) else first[-1, -1] - spacing(first, params) * front
    r = FINGER_RADIUS
    p0 = top + r * axis                      # the cap rests on the top node
    p1 = first[0, -1] + r * axis - REACH * front
    width = float(params["card"]["width"])
    out = np.empty((len(FINGER_OFFSETS), 7))
    for i, k in enumerate(FINGER_OFFSETS):
        out[i, :3], out[i, 3:6], out[i, 6] = _to3(p0, k * width), _to3(p1, k * width), r
    return out


def thumb(first: Array, params: dict[str, Any]) -> Array:
    """The thumb capsule, (1, 7): p0 (3), p1 (3), radius, m. Its upper surface is the
    run's thumb line through the front card's bottom node; its cap ends at the tip."""
    axis, front = hand_frame(params)
    bottom = first[0, 0]
    r = THUMB_RADIUS
    tip = float(params["hand"]["thumb_tip"])
    p0 = bottom - r * axis + (tip - r) * front
    p1 = bottom - r * axis - REACH * front
    return np.concatenate([_to3(p0), _to3(p1), [r]])[None]


def hand_capsules(positions: Array, phases: Array, params: dict[str, Any]) -> Array:
    """Finger and thumb capsules of every frame, (T, 4, 7), m: p0, p1, radius.

    positions : (T, C, N, 2) node positions, m; phases : (T, C).
    """
    first = positions[0]
    th = thumb(first, params)
    return np.stack([np.concatenate([fingers(first, q, p, params), th])
                     for q, p in zip(positions, phases)])


def stack_curves(first: Array, params: dict[str, Any], samples: int = 41) -> Array:
    """The frozen stack behind the last card and the rest of the deck behind it, (L, M, 2),
    m: layer 0 is the fitted curve the run uses, the others are it shifted back by
    DECK_DEPTH / DECK_LAYERS each (drawn only). Empty (0, M, 2) when the scene has none."""
    deck = params["deck"]
    if deck["last_stack"] == "none" and deck["stack"] != "frozen":
        return np.zeros((0, samples, 2))
    axis, front = hand_frame(params)
    s = spacing(first, params)
    origin = -len(first) * s * front         # the shift of the hand position behind the last card
    behind = first[-1] - s * front
    curve = PolynomialCurve.fit("stack", behind, origin, axis, front, int(deck["stack_degree"]))
    lo, hi = curve.w_range
    line = curve.curve(np.linspace(lo, hi, samples))
    step = DECK_DEPTH / DECK_LAYERS
    return np.stack([line - k * step * front for k in range(DECK_LAYERS)])


def floor_extent(positions: Array, params: dict[str, Any]) -> tuple[float, float, float]:
    """Floor height and its x range (m): the frames' x range with a margin."""
    x = positions[..., 0]
    lo, hi = float(x.min()), float(x.max())
    margin = max(0.1, 0.25 * (hi - lo))
    return float(params["flight"]["ground_height"]), lo - margin, hi + margin


def camera(positions: Array, params: dict[str, Any], fov: float = 25.0,
           aspect: float = 1.3) -> dict[str, list[float] | float]:
    """A perspective camera that sees every frame's cards, the hand and the floor from in
    front of the deck and to its side: position, target, up (m) and vertical fov (deg)."""
    x, y = positions[..., 0], positions[..., 1]
    ground = float(params["flight"]["ground_height"])
    lo = np.array([x.min() - REACH, ground])
    hi = np.array([x.max(), max(float(y.max()) + 2 * FINGER_RADIUS, 0.0)])
    centre = 0.5 * (lo + hi)
    width = float(params["card"]["width"])
    # half-extents seen by the camera; distance so that both fit the field of view
    half_h, half_w = 0.5 * (hi[1] - lo[1]), 0.5 * max(hi[0] - lo[0], width)
    t = math.tan(math.radians(0.5 * fov))
    dist = 1.3 * max(half_h / t, half_w / (t * aspect)) + width
    view = np.array([0.30, -0.92, 0.20])
    view /= np.linalg.norm(view)
    target = np.array([centre[0], 0.0, centre[1]])
    return {"position": (target + dist * view).tolist(), "target": target.tolist(),
            "up": [0.0, 0.0, 1.0], "fov": fov}
