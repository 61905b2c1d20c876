"""The friction forces that the active set of a card hands to its step: the regularised
Coulomb law on the thumb and the frozen stack, and the constant slip force of exact
Coulomb friction on the floor.

They are forces like those of :mod:`debspring.forces`, evaluated by the integrator at
every Newton iterate, and so stand apart from the active set (:mod:`debspring.contact`),
which decides once a pass which nodes stick or slip and with what load R_n.

On the thumb and the frozen stack, where the card moves under the midpoint rule, friction
is the regularised law

    f = -mu R_n v_t / sqrt(|v_t|^2 + eps^2),      v_t = (I - n n^T)(v - v_surface),

(:class:`CoulombFriction`): it slips with |f| = mu R_n, and sticks, creeping no faster
than eps |f| / sqrt((mu R_n)^2 - |f|^2), under any tangential load below mu R_n (Oden &
Martins 1985, with eps = ``stick_speed``, 1e-4 m/s). Within a step it is applied as
f = -(mu R_n / s) v_t, linear and implicit in v with the Jacobian -(mu R_n / s)(I - n n^T),
while s and R_n are iterated to consistency with the step's own velocity (a Kacanov fixed
point; Newton on the regularised sign itself cycles). Evaluated at the scheme's velocity
its work is never positive. (A set-valued stick/slip switch with the midpoint rule
alternates from step to step with the stiff axial modes of a card.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction of the nodes in contact with one obstacle, linearised for a step.

    ``normal`` (N, 2) contact normals, ``coefficient`` (N,) mu R_n / s in N s/m (0 on free
    nodes), ``surface_velocity`` (N, 2) m/s: f = -coefficient (I - n n^T)(v1 - v_s), with
    the node-local Jacobian -coefficient (I - n n^T).

    The force acts with the end-of-step velocity v1 (backward Euler), not the scheme's
    mean velocity: near sticking mu R_n / s is a stiff viscosity (c h / m ~ 50), which the
    trapezoidal (midpoint) rule would turn into a velocity alternating in sign from step to
    step instead of stopping it. With ``start`` the step's start velocities v0 and
    ``midpoint`` set, the velocity the integrator passes, (v0 + v1)/2, is turned back into
    v1 = 2 v - v0 (and the Jacobian doubled accordingly).
    """

    normal: Array
    coefficient: Array
    surface_velocity: Array
    start: Array | None = None

    def __post_init__(self) -> None:
        # the projectors and the Jacobian do not depend on the state: built once, shared
        # read-only by every evaluation (a cache, not fields)
        n = self.normal
        p = np.eye(2) - n[:, :, None] * n[:, None, :]
        factor = 1.0 if self.start is None else 2.0
        jacobian = -factor * self.coefficient[:, None, None] * p
        p.setflags(write=False)
        jacobian.setflags(write=False)
        object.__setattr__(self, "_projector", p)
        object.__setattr__(self, "_jacobian", jacobian)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array):
        from .forces import NodeForce
        v = velocities
        if self.start is not None:
            v = 2.0 * velocities - self.start
        vt = np.einsum("nab,nb->na", self._projector, v - self.surface_velocity)
        force = -self.coefficient[:, None] * vt
        return NodeForce(force, None, self._jacobian)


@dataclass(frozen=True)
class SlipFriction:
    """The friction force (N, 2) in N on the sliding nodes of an obstacle with exact
    Coulomb friction: mu R_n along the friction direction, constant over a step (R_n of
    the previous pass of the active set; no velocity dependence, so no Jacobian)."""

    force: Array

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array):
        from .forces import NodeForce
        return NodeForce(self.force)
