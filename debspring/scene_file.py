"""Reading a scene from TOML: the built-in scene files, parsing, coercing each value to
the type of its default, and error messages that name the key, the file and the line.

Apart from :mod:`debspring.scene` because it is a different concept: the scene's
dataclasses say what a scene is (every parameter, its default and its check) and need
nothing from a file; this module knows TOML, line numbers and the package's scene files,
and builds those dataclasses. :mod:`debspring.scene` re-exports what is here, where its
callers have always found it.
"""

from __future__ import annotations

import re
import sys
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .scene import _SECTIONS, Scene, SceneError, _renamed


def builtin_scenes() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.name[:-5] for p in resources.files("debspring.scenes").iterdir()
                  if p.name.endswith(".toml"))


def load_scene(source: str | Path = "default") -> Scene:
    """Read a scene from a TOML file path or a built-in scene name ("default", "paper").

    Raises
    ------
    SceneError
        For malformed TOML, an unknown section or key, or a bad value: naming the key,
        the file and the line.
    FileNotFoundError
        When the file does not exist and is no built-in name.
    """
    path = Path(source)
    if not path.suffix and str(source) in builtin_scenes():
        res = resources.files("debspring.scenes").joinpath(f"{source}.toml")
        text, name = res.read_text(encoding="utf-8"), f"{source}.toml (built-in)"
    else:
        if not path.is_file():
            raise FileNotFoundError(f"scene file {str(path)!r} not found; built-in scenes: "
                                    f"{', '.join(builtin_scenes())}")
        text, name = path.read_text(encoding="utf-8"), str(path)
    return parse_scene(text, name)


def parse_scene(text: str, filename: str = "<string>") -> Scene:
    """A scene from TOML ``text``; ``filename`` is used in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{filename}: malformed TOML: {exc}") from None
    lines = _key_lines(text)
    kwargs: dict[str, Any] = {"source": filename}
    for section, values in data.items():
        where = f"{filename}, line {lines.get((section, None), '?')}"
        if section == "name":
            if not isinstance(values, str):
                raise SceneError(f"name must be a string, got {values!r} ({where})")
            kwargs["name"] = values
            continue
        if section not in _SECTIONS or not isinstance(values, dict):
            raise SceneError(f"unknown scene section or key {section!r} ({where}); allowed: "
                             f"name, {', '.join(_SECTIONS)}")
        kwargs[section] = _build(_SECTIONS[section], section, values, filename, lines)
    kwargs.setdefault("name", Path(filename.split(" ")[0]).stem)
    try:
        return Scene(**kwargs)
    except ValueError as exc:  # a check across one section: locate its first key
        key = _named_key(str(exc))
        where = f"{filename}, line {lines.get(key, '?')}" if key else filename
        raise SceneError(f"{exc} ({where})") from None


def _build(cls, section: str, values: dict[str, Any], filename: str, lines) -> Any:
    known = {f.name: f for f in fields(cls)}
    clean: dict[str, Any] = {}
    for key, value in values.items():
        where = f"{filename}, line {lines.get((section, key), '?')}"
        _renamed(section, key, f" ({where})")
        if key not in known:
            raise SceneError(f"unknown key {section}.{key} ({where}); allowed in [{section}]: "
                             f"{', '.join(sorted(known))}")
        default = getattr(cls(), key)
        clean[key] = _coerce(f"{section}.{key}", value, default, where)
    try:
        obj = cls(**clean)
        obj.validate()
    except ValueError as exc:
        key = _named_key(str(exc))
        line = lines.get(key, lines.get((section, None), "?")) if key else "?"
        raise SceneError(f"{exc} ({filename}, line {line})") from None
    return obj


def _coerce(name: str, value: Any, default: Any, where: str) -> Any:
    """The TOML value as the type of the default (int -> float allowed)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SceneError(f"{name} must be true or false, got {value!r} ({where})")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{name} must be a number, got {value!r} ({where})")
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{name} must be an integer, got {value!r} ({where})")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise SceneError(f"{name} must be a string, got {value!r} ({where})")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list):
            raise SceneError(f"{name} must be a list, got {value!r} ({where})")
        return tuple(value)
    return value  # pragma: no cover


_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")
_TABLE = re.compile(r"^\s*\[\s*([A-Za-z0-9_\-\.]+)\s*\]")


def _key_lines(text: str) -> dict[tuple[str, str | None], int]:
    """Line numbers (1-based) of every [table] and key = in a TOML text."""
    out: dict[tuple[str, str | None], int] = {}
    table: str | None = None
    for i, line in enumerate(text.splitlines(), start=1):
        m = _TABLE.match(line)
        if m:
            table = m.group(1)
            out.setdefault((table, None), i)
            continue
        m = _KEY.match(line)
        if m:
            key = m.group(1).strip('"')
            if table is None:
                out.setdefault((key, None), i)
            else:
                out.setdefault((table, key), i)
    return out


def _named_key(message: str) -> tuple[str, str] | None:
    """(section, key) of the first 'section.key' a check message names."""
    m = re.search(r"\b(card|model|hand|deck|release|flight|output)\.([a-z_]+)", message)
    return (m.group(1), m.group(2)) if m else None
