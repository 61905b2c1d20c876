"""External node forces with their node-local Jacobians.

A force acts on each node through that node's own position and velocity only, so its
Jacobians are 2x2 blocks on the diagonal and the implicit system stays banded.
Every force returns ``NodeForce(force, d_position, d_velocity)``: (N, 2) in N and
(N, 2, 2) blocks in N/m and N s/m (None where the force does not depend on it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import checks

Array = NDArray[np.float64]


class NodeForce(NamedTuple):
    """Force on each node (N, 2) in N with optional Jacobian blocks (N, 2, 2).

    Immutable; a named tuple rather than a frozen dataclass because one is built for every
    force at every Newton iteration (0.3 us against 0.5 us)."""

    force: Array
    d_position: Array | None = None
    d_velocity: Array | None = None


class Force(Protocol):
    """Anything with ``evaluate(t, positions, velocities, masses) -> NodeForce``."""

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        """Force at time ``t`` (s), positions (N, 2) m, velocities (N, 2) m/s, masses (N,) kg."""
        ...


def _of_masses(force: object, masses: Array, build: Callable, tag: object = None):
    """``build(masses)``, an array (or a tuple of arrays) that depends on the node masses
    (and ``tag``) alone, computed once per masses array (a system passes the same one at
    every Newton iteration) and returned read-only, since every call shares it."""
    cached = force.__dict__.get("_of_masses")
    if cached is None or cached[0] is not masses or cached[1] != tag:
        value = build(masses)
        for a in value if isinstance(value, tuple) else (value,):
            a.setflags(write=False)
        cached = (masses, tag, value)
        object.__setattr__(force, "_of_masses", cached)   # a cache, not a field
    return cached[2]


@dataclass(frozen=True)
class Gravity:
    """Uniform gravity m_i g, with g in m/s^2 (default 9.81 m/s^2 along -y)."""

    g: tuple[float, float] = (0.0, -9.81)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        return NodeForce(_of_masses(self, masses, lambda m: m[:, None] * np.asarray(self.g, float)))


@dataclass(frozen=True)
class ViscousDamping:
    """Viscous damping -gamma m_i v_i of each node by its own velocity.

    ``rate`` gamma is in 1/s; proportional to the node masses, it damps the same per unit
    length whatever the node count. (The paper's code damped every node with one node's
    velocity, an index bug not repeated here.)
    """

    rate: float

    def __post_init__(self) -> None:
        checks.nonnegative("damping rate", self.rate)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        d = velocities.shape[1]
        minus_c, jac = _of_masses(self, masses, lambda m: _viscous_terms(self.rate * m, d), d)
        return NodeForce(minus_c * velocities, None, jac)


def _viscous_terms(c: Array, d: int) -> tuple[Array, Array]:
    """-c (N, 1) and the Jacobian blocks -c I (N, d, d) of viscous coefficients c, N s/m."""
    return -c[:, None], -c[:, None, None] * np.eye(d)


@dataclass(frozen=True)
class PointForce:
    """A force (N) on one node, constant or a function of time t (s)."""

    node: int
    value: tuple[float, float] | Callable[[float], ArrayLike]

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        f = np.zeros_like(positions)
        v = self.value(t) if callable(self.value) else self.value
        f[self.node] = np.asarray(v, float)
        return NodeForce(f)
