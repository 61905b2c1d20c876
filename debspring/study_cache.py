"""Where the resolution studies (:mod:`debspring.resolution`) are kept between runs: JSON
files in ``$DEBSPRING_CACHE``, else ``$XDG_CACHE_HOME/debspring`` or ``~/.cache/debspring``.
A study costs minutes of runs; its file is what makes the next error estimate of the same
physical scene free."""

from __future__ import annotations

import os
from pathlib import Path


def cache_directory(cache_dir: str | os.PathLike | None = None) -> Path:
    """The study cache: ``cache_dir``, else $DEBSPRING_CACHE, else $XDG_CACHE_HOME/debspring
    or ~/.cache/debspring."""
    if cache_dir is not None:
        return Path(cache_dir)
    if os.environ.get("DEBSPRING_CACHE"):
        return Path(os.environ["DEBSPRING_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "debspring"


def write(cache_dir: str | os.PathLike | None, name: str, text: str) -> Path:
    """Write ``text`` into the cache as file ``name``; returns the file."""
    directory = cache_directory(cache_dir)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    path.write_text(text)
    return path


def texts(cache_dir: str | os.PathLike | None, pattern: str) -> list[str]:
    """The texts of the cache's files matching the glob ``pattern``, by name; a file that
    cannot be read is skipped (another process may be writing it)."""
    out = []
    for path in sorted(cache_directory(cache_dir).glob(pattern)):
        try:
            out.append(path.read_text())
        except OSError:
            continue
    return out
