"""Input checks of the references: each raises ValueError naming the parameter, the value
and what is allowed. Kept here, not shared with debspring, so that reference_fem imports
nothing of the code it judges."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def positive(name: str, value: Any) -> float:
    """``value`` as float if finite and > 0."""
    x = _float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return x


def finite(name: str, value: Any) -> float:
    """``value`` as float if finite."""
    x = _float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def in_open_interval(name: str, value: Any, low: float, high: float) -> float:
    """``value`` as float if low < value < high."""
    x = _float(value)
    if not low < x < high:
        raise ValueError(f"{name} must lie in the open interval ({low:g}, {high:g}), got {value!r}")
    return x


def integer_at_least(name: str, value: Any, minimum: int) -> int:
    """``value`` as int if it is an integer (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not hasattr(value, "__index__") or int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def choice(name: str, value: Any, allowed: Iterable[str]) -> str:
    """``value`` if it is one of ``allowed``."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value
