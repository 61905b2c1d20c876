"""The tolerances of ``validation/tolerances.toml``, each with the comment that explains it.

Every tolerance name starts with ``max_`` (the measured value must not exceed it) or
``min_`` (it must not fall below it). The comment lines right above a key are its reason;
they are read back so the report shows why each number is what it is.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .results import Check

_KEY_LINE = re.compile(r"^\s*([A-Za-z0-9_]+)\s*=")
_SECTION_LINE = re.compile(r"^\s*\[([A-Za-z0-9_.]+)\]")


@dataclass(frozen=True)
class Tolerance:
    """One entry: ``key`` is ``section.name``, ``kind`` is ``max`` or ``min``."""

    key: str
    value: float
    kind: str
    why: str


class Tolerances:
    """All tolerances of a TOML file, looked up by ``section.name``.

    Parameters
    ----------
    path : Path, optional
        The file; default the packaged ``validation/tolerances.toml``.
    """

    def __init__(self, path: Path | None = None) -> None:
        if path is None:
            text = resources.files("validation").joinpath("tolerances.toml").read_text()
        else:
            text = Path(path).read_text()
        self.entries = _parse(text)

    def __getitem__(self, key: str) -> Tolerance:
        try:
            return self.entries[key]
        except KeyError:
            raise KeyError(f"tolerance {key!r} is not in tolerances.toml "
                           f"(known: {', '.join(sorted(self.entries))})") from None

    def keys(self) -> list[str]:
        """All ``section.name`` keys, in file order."""
        return list(self.entries)

    def check(self, key: str, case: str, measured: float) -> Check:
        """Hold ``measured`` to tolerance ``key``."""
        tol = self[key]
        return Check(key, case, float(measured), tol.value, tol.kind, tol.why)


def _parse(text: str) -> dict[str, Tolerance]:
    data = tomllib.loads(text)
    comments: dict[str, str] = {}
    section = ""
    pending: list[str] = []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            pending.append(stripped.lstrip("#").strip())
            continue
        match = _SECTION_LINE.match(line)
        if match:
            section, pending = match.group(1), []
            continue
        match = _KEY_LINE.match(line)
        if match:
            comments[f"{section}.{match.group(1)}"] = " ".join(pending)
        pending = []
    entries = {}
    for sec, table in data.items():
        if not isinstance(table, dict):
            raise ValueError(f"tolerances.toml: top-level key {sec!r} must be a [section]")
        for name, value in table.items():
            key = f"{sec}.{name}"
            kind = name.split("_", 1)[0]
            if kind not in ("max", "min") or not isinstance(value, (int, float)):
                raise ValueError(f"tolerances.toml: {key} must start with max_ or min_ and be "
                                 f"a number, got {value!r}")
            why = comments.get(key, "")
            if not why:
                raise ValueError(f"tolerances.toml: {key} has no comment saying why")
            entries[key] = Tolerance(key, float(value), kind, why)
    return entries
