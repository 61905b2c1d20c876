"""A system's external forces as the arrays of the compiled Newton solve
(:func:`debspring.newton_kernel._external`), gathered once per system.

Each step's problem of each card needs its system's forces as codes and arrays (about
four thousand times in the default scene); building them was a score of NumPy calls a
problem. A card's :class:`~debspring.system.System` is kept from pass to pass and step to
step while its hand and damping stay (:class:`debspring.spring.mass_modification`), and
its forces are frozen dataclasses (the drag's coefficients are set once), so the arrays
are built once per system and kept on it; only what depends on time (a point force's
value, the hand's ramp) is taken again, at each new time, on copies.
"""

from __future__ import annotations

import functools
import operator

import numpy as np

from .forces import Gravity, PointForce, ViscousDamping

#: The external forces the compiled solve evaluates itself, by code: gravity, drag,
#: mass-proportional damping, a force constant over the step (a point force at the step's
#: time, an exact-Coulomb slip friction), regularised Coulomb friction, the PD hand.
GRAVITY, DRAG, DAMPING, CONSTANT, FRICTION, HAND = 0, 1, 2, 3, 4, 5


@functools.cache
def _force_kinds() -> tuple:
    """The force classes :func:`external_terms` knows beyond this module's imports,
    imported at its first call (they import this module's neighbours) and kept: an import
    statement in the call cost a third of it."""
    from .friction import CoulombFriction, SlipFriction
    from .hand import PDHand
    from .spring.world import QuadraticDrag     # the scene's drag, a node-local force
    return CoulombFriction, SlipFriction, PDHand, QuadraticDrag


def external_terms(system, t: float) -> tuple | None:
    """The external forces of ``system`` at time ``t`` (s) as the compiled residual takes
    them (:func:`debspring.newton_kernel._external`'s codes, scalars, nodal and block
    arrays, hand), or None where one is a force it does not evaluate. The forces that
    depend on time alone (a point force, the hand's ramp) are taken at ``t``, the time of
    the step's forces. The arrays are shared by the problems of one system: read, never
    written."""
    forces = system.forces
    hit = system.__dict__.get("_force_terms")
    if hit is None or len(hit[0]) != len(forces) or not all(map(operator.is_, hit[0], forces)):
        hit = (tuple(forces), _time_free(system), [None, None])
        object.__setattr__(system, "_force_terms", hit)   # a cache, not a field
    base, last = hit[1], hit[2]
    if base is None or not base[5]:
        return None if base is None else base[:5]
    if last[0] != t:
        last[0], last[1] = t, _at(base, t, system.beam.n_nodes)
    return last[1]


def _time_free(system) -> tuple | None:
    """(codes, scalars, nodal, blocks, hand, timed) of ``system``'s forces with what
    depends on time left for :func:`_at` (``timed``: (k, force) of each such force), or
    None where a force is not one the compiled residual knows."""
    CoulombFriction, SlipFriction, PDHand, QuadraticDrag = _force_kinds()
    forces = system.forces
    n = system.beam.n_nodes
    k_all = len(forces)
    codes = np.empty(k_all, np.int64)
    scalars = np.zeros((k_all, 2))
    nodal = np.zeros((k_all, n, 2, 3))
    blocks = np.zeros((k_all, n, 2, 4))
    hand = np.zeros(10)
    timed = []
    for k, force in enumerate(forces):
        kind = type(force)
        if kind is Gravity:
            codes[k] = GRAVITY
            scalars[k] = force.g
        elif kind is QuadraticDrag:
            codes[k] = DRAG
            nodal[k, :, 0, 0] = force.coefficients
        elif kind is ViscousDamping:
            codes[k] = DAMPING
            scalars[k, 0] = force.rate
        elif kind is SlipFriction:
            codes[k] = CONSTANT
            nodal[k, :, :, 0] = force.evaluate(0.0, np.zeros((n, 2)), np.zeros((n, 2)), None).force
        elif kind is PointForce:
            codes[k] = CONSTANT
            timed.append((k, force))
        elif kind is CoulombFriction:
            codes[k] = FRICTION
            if force.start is not None:
                scalars[k, 0] = 1.0
                nodal[k, :, :, 2] = force.start
            nodal[k, :, 0, 0] = force.coefficient
            nodal[k, :, :, 1] = force.surface_velocity
            blocks[k, :, :, :2] = force._projector
            blocks[k, :, :, 2:] = force._jacobian
        elif kind is PDHand and not any(codes[:k] == HAND):
            codes[k] = HAND
            hand[:] = (force.node, *force._top, *force._axis, force.target, force.feed_forward,
                       force.kp, force.kd, 0.0)
            timed.append((k, force))
        else:
            return None
    return codes, scalars, nodal, blocks, hand, timed


def _at(base: tuple, t: float, n: int) -> tuple:
    """The terms of :func:`_time_free`'s ``base`` at time ``t`` (s): the point forces and
    the hand's ramp of that time written on copies of the arrays they change (the hand's
    alone, with no point force: the nodal array is then shared, read, never written)."""
    codes, scalars, nodal, blocks, hand, timed = base
    hand = hand.copy()
    still = None          # a point force reads neither positions nor velocities, only their shape
    for k, force in timed:
        if codes[k] == HAND:
            hand[9] = force.ramp(t)
            continue
        if still is None:
            nodal, still = nodal.copy(), np.zeros((n, 2))
        nodal[k, :, :, 0] = force.evaluate(t, still, still, None).force
    return codes, scalars, nodal, blocks, hand
