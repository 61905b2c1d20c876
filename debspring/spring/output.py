"""A run with its output directory: checked writable before any work, frames written as
they come, everything else written at the end, and kept when the run fails or is
interrupted (summary.json then says where it stopped)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..scene import Scene
from .results import SpringError, SpringResult


def check_writable(out: str | Path) -> Path:
    """Create ``out`` if needed and check a file can be written in it; ValueError naming
    the directory otherwise."""
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".debspring-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(f"out = {str(out)!r}: the output directory cannot be written "
                         f"({exc.strerror or exc})") from None
    return path


def _resolve(scene: Scene, tolerance: float | None, estimate_error: bool):
    """The scene at the resolution ``tolerance`` asks for, and the summary's extra sections
    (:mod:`debspring.resolution`)."""
    if tolerance is None and not estimate_error:
        return scene, None
    from .. import resolution
    choice = None
    if tolerance is not None:
        scene, choice = resolution.choose_resolution(scene, tolerance)
    return scene, (choice, estimate_error)


def _extras(scene: Scene, wanted) -> dict:
    if wanted is None:
        return {}
    from .. import resolution
    choice, run = wanted
    return resolution.summary_fields(choice, resolution.error_estimate(scene, run=run))


def run_with_output(scene: Scene, out, progress, render, wall_limit, tolerance,
                    estimate_error) -> SpringResult:
    """:func:`debspring.spring.card_spring` behind its argument handling."""
    from .run import CardSpring
    path = check_writable(out) if out is not None else None
    scene, wanted = _resolve(scene, tolerance, estimate_error)
    if path is None:
        result = CardSpring(scene, progress, wall_limit=wall_limit).run()
        result.extras.update(_extras(scene, wanted))
        return result
    from .. import io
    writer = io.FrameWriter(path, scene)
    sim = CardSpring(scene, progress, writer.write, wall_limit=wall_limit)
    try:
        result = sim.run()
    except SpringError as exc:
        writer.close()
        if exc.partial is not None:
            exc.partial.message = str(exc)
            io.write_outputs(exc.partial, path)
        raise
    writer.close()
    result.extras.update(_extras(scene, wanted))
    io.write_outputs(result, path)
    if render if render is not None else scene.output.render:
        from ..render import render_animation
        render_animation(result, path)
    return result
