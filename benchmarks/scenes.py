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
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

from .timing import Timing

#: Target for the default scene, s (issue 6).
DEFAULT_SCENE_TARGET = 10.0
#: Target for the 52-card deck, s (issue 13; its spread: benchmarks.deck_spread).
DECK_TARGET = 120.0
#: Every target a scene's wall time has been given, by its number of cards: (s, the issue
#: that set it, whether the wall may equal it). Issue 13 asked the default scene for 3 s.
TARGETS = {4: ((DEFAULT_SCENE_TARGET, "issue 6", False), (3.0, "issue 13", True)),
           52: ((DECK_TARGET, "issue 13", True),)}
#: Wall-clock caps of one run, s: a scene still being written may run on or hang.
TIMEOUT_DEFAULT = 300.0
TIMEOUT_DECK = 1200.0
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


def _call(runner: Callable, scene, out_dir: str, wall_limit: float | None = None):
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
    if wall_limit is not None and "wall_limit" in params:
        kwargs["wall_limit"] = wall_limit
    return runner(scene, **kwargs)


def measure(n_cards: int, repeats: int, timeout: float | None = None) -> SceneRow:
    """Median wall time of ``repeats`` runs of the default scene with ``n_cards`` cards.

    Each run is a child process (``python -m benchmarks.scenes N``, same environment, so the
    same pinned BLAS) killed after ``timeout`` s: a scene that hangs or diverges becomes a
    note in the table instead of stalling the benchmark. The child times only the call of
    the runner. A deck gets a wall-clock limit a little under ``timeout``, so a run too
    long to finish says how far it got (simulated time, cards released, landed, at rest)
    instead of being killed.
    """
    name = "default (4 cards)" if n_cards == 4 else f"deck ({n_cards} cards)"
    if find_runner() is None:
        return SceneRow(name, n_cards, None, NOT_AVAILABLE)
    if timeout is None:
        timeout = TIMEOUT_DEFAULT if n_cards <= 4 else TIMEOUT_DECK
    samples, note = [], ""
    for _ in range(repeats):
        try:
            limit = [] if n_cards <= 4 else [str(max(timeout - 120.0, 0.5 * timeout))]
            proc = subprocess.run([sys.executable, "-m", "benchmarks.scenes", str(n_cards)] + limit,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            note = f"timed out after {timeout:g} s"
            break
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if proc.returncode != 0 or not lines:
            tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            note = f"failed: {tail}"[:200]
            break
        out = json.loads(lines[-1])
        if "error" in out:
            note = f"failed: {out['error']}"[:200]
            break
        if "stopped" in out:
            note = out["stopped"][:300]
            break
        samples.append(out["wall_s"])
        note = out.get("note", "")
    return SceneRow(name, n_cards, Timing.of(samples) if samples else None, note)


def measure_in_process(n_cards: int, wall_limit: float | None = None) -> dict:
    """One run in this process: {"wall_s", "note"}, {"stopped"} (at ``wall_limit``, s) or
    {"error"} (what the child prints)."""
    runner = find_runner()
    if runner is None:
        return {"error": NOT_AVAILABLE}
    with tempfile.TemporaryDirectory(prefix="debspring-bench-") as tmp:
        try:
            scene = _scene(n_cards)
            t0 = time.perf_counter()
            result = _call(runner, scene, tmp, wall_limit)
            wall = time.perf_counter() - t0
            if getattr(result, "status", "ok") == "stopped":
                return {"stopped": getattr(result, "message", "stopped")}
        except Exception as exc:  # a scene module mid-development must not sink the rest
            return {"error": f"{type(exc).__name__}: {exc}"}
    return {"wall_s": wall, "note": _describe(result)}


def _describe(result) -> str:
    """What the scene result says about itself (steps, simulated time), if anything."""
    parts = []
    times = getattr(result, "times", None)
    if times is not None and len(times) > 1:
        parts.append(f"{float(times[-1] - times[0]):.3g} s simulated")
    for attr, fmt in (("steps", "{} steps"), ("simulated_time", "{:.3g} s simulated"),
                      ("duration", "{:.3g} s simulated"), ("energy_closure", "closure {:.1e}"),
                      ("max_card_penetration", "card penetration {:.1e} m")):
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


def run(quick: bool = False, repeats: int = 3, deck_timeout: float = TIMEOUT_DECK) -> list[SceneRow]:
    """The default scene (``repeats`` runs; one in quick mode, capped at 60 s) and the
    52-card deck (once, killed after ``deck_timeout`` s and stopped at its wall-clock
    limit a little before; skipped in quick mode, and when the default scene did not
    finish, since 13x as many cards would not either)."""
    rows = [measure(4, 1 if quick else repeats, timeout=60.0 if quick else None)]
    if not quick:
        if rows[0].wall is None:
            note = NOT_AVAILABLE if rows[0].note == NOT_AVAILABLE else \
                "skipped: the default scene did not finish"
            rows.append(SceneRow("deck (52 cards)", 52, None, note))
        else:
            rows.append(measure(52, 1, timeout=deck_timeout))
    return rows


if __name__ == "__main__":  # the child process of measure(): one run, one JSON line
    import os
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    print(json.dumps(measure_in_process(int(sys.argv[1]) if len(sys.argv) > 1 else 4,
                                        float(sys.argv[2]) if len(sys.argv) > 2 else None)))
