"""Wall time of whole card spring scenes (issue 6, item 5): the default 4-card scene with
rendering off (target: under 10 s) and the 52-card deck.

The scene runner is looked up at run time (``debspring.card_spring``, or a ``card_spring``
function in ``debspring.spring`` / ``debspring.card_spring``), so this benchmark works as
soon as the scene module lands and says "scene not available yet" before. Rendering,
progress bars and VTK output are switched off where the scene or the runner allows it,
and output goes to a temporary folder, so the time is the simulation's.
"""

from __future__ import annotations

import importlib
import inspect
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

from .timing import Timing

#: Target for the default scene, s (issue 6).
DEFAULT_SCENE_TARGET = 10.0
NOT_AVAILABLE = "scene not available yet"


@dataclass(frozen=True)
class SceneRow:
    """Wall time of one scene; ``note`` says why it is missing or what else it reported."""

    name: str
    n_cards: int
    wall: Timing | None
    note: str = ""


def find_runner() -> Callable | None:
    """The card spring scene runner, or None while it does not exist."""
    import debspring

    fn = getattr(debspring, "card_spring", None)
    if callable(fn):
        return fn
    for module in ("debspring.card_spring", "debspring.spring"):
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        for name in ("card_spring", "run", "run_scene", "simulate_scene"):
            fn = getattr(mod, name, None)
            if callable(fn):
                return fn
    return None


def _scene(n_cards: int):
    """The default scene with ``n_cards`` cards, rendering and progress bars off."""
    from debspring.scene import Scene, load_scene

    try:
        scene = load_scene("default")
    except Exception:  # the shipped TOML missing (a partial install): its in-code defaults
        scene = Scene()
    return scene.replace(deck={"n_cards": n_cards}, output={"render": False, "progress": False})


def _call(runner: Callable, scene, out_dir: str):
    """Call the runner with whatever output-folder and switches its signature takes: no
    output at all where ``out=None`` is accepted (the simulation alone), else a
    temporary folder."""
    try:
        params = inspect.signature(runner).parameters
    except (TypeError, ValueError):
        params = {}
    kwargs = {}
    for name in ("out", "out_dir", "output_dir", "directory", "outdir"):
        if name in params:
            default = params[name].default
            kwargs[name] = None if default is None else out_dir
            break
    for name, value in (("render", False), ("progress", False), ("write_vtk", False),
                        ("vtk", False)):
        if name in params:
            kwargs[name] = value
    return runner(scene, **kwargs)


def measure(n_cards: int, repeats: int) -> SceneRow:
    """Median wall time of ``repeats`` runs of the default scene with ``n_cards`` cards."""
    name = "default (4 cards)" if n_cards == 4 else f"deck ({n_cards} cards)"
    runner = find_runner()
    if runner is None:
        return SceneRow(name, n_cards, None, NOT_AVAILABLE)
    samples, result = [], None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="debspring-bench-") as tmp:
            try:
                scene = _scene(n_cards)
                t0 = time.perf_counter()
                result = _call(runner, scene, tmp)
                samples.append(time.perf_counter() - t0)
            except Exception as exc:  # a scene module mid-development must not sink the rest
                return SceneRow(name, n_cards, Timing.of(samples) if samples else None,
                                f"failed: {type(exc).__name__}: {exc}"[:200])
    return SceneRow(name, n_cards, Timing.of(samples), _describe(result))


def _describe(result) -> str:
    """What the scene result says about itself (steps, simulated time), if anything."""
    parts = []
    for attr, fmt in (("steps", "{} steps"), ("simulated_time", "{:.3g} s simulated"),
                      ("duration", "{:.3g} s simulated")):
        value = getattr(result, attr, None)
        if isinstance(value, (int, float)):
            parts.append(fmt.format(value))
    cards = getattr(result, "cards", None)
    if cards is not None:
        try:
            rest = sum(getattr(c, "rest_time", None) is not None for c in cards)
            parts.append(f"{rest}/{len(cards)} cards at rest")
        except TypeError:
            pass
    return ", ".join(parts)


def run(quick: bool = False, repeats: int = 3) -> list[SceneRow]:
    """The default scene (``repeats`` runs; one in quick mode) and the 52-card deck (once;
    skipped in quick mode)."""
    rows = [measure(4, 1 if quick else repeats)]
    if not quick:
        rows.append(measure(52, 1))
    return rows
