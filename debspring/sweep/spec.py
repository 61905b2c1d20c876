"""What a sweep varies: ``--vary KEY=SPEC`` parsed, checked against the scene, and expanded.

A KEY is ``section.key`` as in the scene TOML (``hand.end_to_end_ratio``). A SPEC is

* a list, ``3e9,4e9,5e9`` (numbers, strings such as ``implicit-euler``, ``true``/``false``);
* a linear range, ``LO:HI:N`` (N >= 2 values from LO to HI, both included, NumPy linspace);
* a log-spaced range, ``LO:HI:N:log`` (N values, a geometric progression, both > 0).

Several keys form a grid (every combination, the first key slowest) or, zipped, pair
their i-th values (every key then needs as many values). Every point's
:class:`~debspring.scene.Scene` is built, and so checked by the scene's own validation,
before anything runs: a bad key or value is a ValueError naming the ``--vary`` option.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..scene import Scene

#: A value a swept key may take.
Value = float | int | str | bool


@dataclass(frozen=True)
class Vary:
    """One varied key and its values, in the order given."""

    key: str
    values: tuple[Value, ...]

    @property
    def option(self) -> str:
        """How the command line names it."""
        return f"--vary {self.key}"


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, the varied values, and its scene."""

    index: int
    params: dict[str, Value]
    scene: Scene


@lru_cache(maxsize=1)
def _defaults() -> dict[str, dict[str, Any]]:
    """Every scene section's keys with their defaults."""
    return {k: v for k, v in Scene().to_dict().items() if isinstance(v, dict)}


def _default(key: str) -> Any:
    """The scene default of ``section.key`` (its type is the type the key takes)."""
    sections = _defaults()
    section, _, name = key.partition(".")
    if section not in sections or not name:
        raise ValueError(f"--vary {key}: unknown scene key; a key is section.key with section "
                         f"one of {', '.join(sections)}")
    if name not in sections[section]:
        raise ValueError(f"--vary {key}: unknown scene key; allowed in [{section}]: "
                         f"{', '.join(sorted(sections[section]))}")
    default = sections[section][name]
    if isinstance(default, list):
        raise ValueError(f"--vary {key}: a list-valued key cannot be varied")
    return default


def _number(key: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ValueError(f"--vary {key}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"--vary {key}: {text!r} is not a finite number")
    return x


def _as_type(key: str, value: Any, default: Any) -> Value:
    """``value`` (text or a Python value) as the type of the key's default."""
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        if str(value).strip().lower() in ("true", "false"):
            return str(value).strip().lower() == "true"
        raise ValueError(f"--vary {key}: must be true or false, got {value!r}")
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError(f"--vary {key}: must be a string, got {value!r}")
        return value.strip()
    if isinstance(value, bool):
        raise ValueError(f"--vary {key}: must be a number, got {value!r}")
    x = _number(key, value.strip()) if isinstance(value, str) else float(value)
    if isinstance(default, int):
        if x != round(x):
            raise ValueError(f"--vary {key}: must be an integer, got {value!r}")
        return int(round(x))
    return x


def _range(key: str, spec: str) -> list[float]:
    parts = [p.strip() for p in spec.split(":")]
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] not in ("lin", "log")):
        raise ValueError(f"--vary {key}: range {spec!r} must be LO:HI:N or LO:HI:N:log")
    lo, hi = _number(key, parts[0]), _number(key, parts[1])
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"--vary {key}: range {spec!r}: N must be an integer, got "
                         f"{parts[2]!r}") from None
    if n < 2:
        raise ValueError(f"--vary {key}: range {spec!r} is empty or has one value: N must be "
                         f"at least 2, got {n} (a single value is written KEY=VALUE)")
    if len(parts) == 4 and parts[3] == "log":
        if lo <= 0 or hi <= 0:
            raise ValueError(f"--vary {key}: log range {spec!r} needs LO and HI > 0")
        return [float(x) for x in np.geomspace(lo, hi, n)]
    return [float(x) for x in np.linspace(lo, hi, n)]


def parse_vary(key: str, spec: str | Sequence[Any]) -> Vary:
    """One varied key from its SPEC text (list, range, log range) or a sequence of values.

    Raises
    ------
    ValueError
        Naming ``--vary KEY`` for an unknown key, an empty or malformed range, or a value
        of the wrong type (values out of their allowed range are caught by
        :func:`build_points`, which builds each point's scene).
    """
    key = key.strip()
    default = _default(key)
    if isinstance(spec, str):
        if not spec.strip():
            raise ValueError(f"--vary {key}: no values given (write KEY=V1,V2 or KEY=LO:HI:N)")
        if ":" in spec:
            if isinstance(default, (bool, str)):
                raise ValueError(f"--vary {key}: a range needs a numeric key, got {spec!r}")
            raw: Sequence[Any] = _range(key, spec)
        else:
            raw = [v for v in spec.split(",")]
            if any(not v.strip() for v in raw):
                raise ValueError(f"--vary {key}: empty value in the list {spec!r}")
    else:
        raw = list(spec)
    if not raw:
        raise ValueError(f"--vary {key}: no values given")
    values = tuple(_as_type(key, v, default) for v in raw)
    if len(set(values)) != len(values):
        raise ValueError(f"--vary {key}: a value repeats in {list(values)}")
    return Vary(key, values)


def parse_option(text: str) -> Vary:
    """``KEY=SPEC`` of one ``--vary`` option."""
    key, eq, spec = text.partition("=")
    if not eq or not key.strip():
        raise ValueError(f"--vary {text!r}: must be KEY=SPEC, e.g. card.youngs_modulus=3e9,4e9")
    return parse_vary(key, spec)


def combinations(varies: Sequence[Vary], zipped: bool = False) -> list[dict[str, Value]]:
    """The points' varied values: every combination (grid), or the i-th of each (zip)."""
    keys = [v.key for v in varies]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ValueError(f"--vary {dup}: the key is given twice")
    if zipped:
        lengths = {v.key: len(v.values) for v in varies}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"--zip needs as many values for every key, got "
                             + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        return [dict(zip(keys, vals)) for vals in zip(*(v.values for v in varies))]
    return [dict(zip(keys, vals)) for vals in itertools.product(*(v.values for v in varies))]


def point_scene(base: Scene, params: Mapping[str, Value]) -> Scene:
    """``base`` with the varied values set; the scene's own validation checks them."""
    sections: dict[str, dict[str, Value]] = {}
    for key, value in params.items():
        section, _, name = key.partition(".")
        sections.setdefault(section, {})[name] = value
    return base.replace(**sections)


def build_points(base: Scene, varies: Sequence[Vary], zipped: bool = False) -> list[Point]:
    """Every point with its scene, each checked by the scene's validation.

    Raises
    ------
    ValueError
        Naming the ``--vary`` key and value a point's scene rejects (a value outside its
        allowed range, or a combination the scene refuses).
    """
    if not varies:
        raise ValueError("a sweep needs at least one --vary KEY=SPEC")
    points = []
    for i, params in enumerate(combinations(varies, zipped)):
        try:
            scene = point_scene(base, params)
        except ValueError as exc:
            named = [k for k in params if k in str(exc)] or list(params)
            shown = ", ".join(f"{k}={params[k]!r}" for k in named)
            raise ValueError(f"--vary {named[0]}: point {i} ({shown}) is refused by the "
                             f"scene: {exc}") from None
        points.append(Point(i, dict(params), scene))
    return points
