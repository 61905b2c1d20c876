"""Input checks shared by the public API.

Every check raises :class:`ValueError` that names the parameter, the value it got and
what is allowed, so a bad call fails before any numerics run.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def positive(name: str, value: Any) -> float:
    """Return ``value`` as float if it is finite and > 0, else raise ``ValueError``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return x


def nonnegative(name: str, value: Any) -> float:
    """Return ``value`` as float if it is finite and >= 0, else raise ``ValueError``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}") from None
    if not math.isfinite(x) or x < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return x


def finite(name: str, value: Any) -> float:
    """Return ``value`` as float if it is finite, else raise ``ValueError``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def in_open_interval(name: str, value: Any, low: float, high: float) -> float:
    """Return ``value`` as float if ``low < value < high``, else raise ``ValueError``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not low < x < high:  # also false for nan
        raise ValueError(f"{name} must lie in the open interval ({low:g}, {high:g}), got {value!r}")
    return x


def integer_at_least(name: str, value: Any, minimum: int) -> int:
    """Return ``value`` as int if it is an integer >= ``minimum``, else raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        hasattr(value, "__index__")
    ):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    n = int(value)
    if n < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return n


def choice(name: str, value: Any, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise ``ValueError``."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value
