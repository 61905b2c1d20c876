"""The fixed terms of one card's implicit step, and its finished step, in one compiled
call each.

:class:`~debspring.step_problem.StepProblem` is built for every card at every pass of
every step (some four thousand times in the default scene), and its NumPy set-up (the
held nodes of :meth:`~debspring.constraints.Constraints.constrained_nodes`, their
projectors, v_hat = S v_pred + (I - S) z, the Coulomb blocks, the velocity scale) was a
score of NumPy calls on (25, 2) arrays, about a microsecond each: more than the card's
compiled Newton solve. Here the same arithmetic runs in one call (:func:`setup`); so do
the reaction and end positions of :meth:`~debspring.step_problem.StepProblem.finish`
(:func:`finish`), the midpoint and BDF2 stencils of :mod:`debspring.integrators` and the
start bending energies of the discrete gradient (:func:`bend_energies`). Each sum is
taken as NumPy takes it (``einsum`` adds its products to a zero, so 0 + a + b, which
differs from a + b only in the sign of a zero), so both paths give the same numbers to
the bit (``tests/test_problem_kernel.py``); the NumPy path stays the reference and serves
the plate model (3 DOFs a node) and installs without numba.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kernels

Array = NDArray[np.float64]


def _setup(projector, velocity, v_pred, coulomb, coulomb_blocks, masses):
    """(held nodes (H,), their projectors S (H, 2, 2) less C on Coulomb nodes, v_hat
    (N, 2) m/s, C m (K, 2, 2) kg, max |v_hat| m/s, whether every Coulomb node is held) of
    a 2-D card: the steps of :class:`~debspring.step_problem.StepProblem`'s NumPy set-up."""
    n = projector.shape[0]
    flags = np.zeros(n, np.bool_)
    count = 0
    for i in range(n):
        if (projector[i, 0, 0] != 1.0 or projector[i, 0, 1] != 0.0
                or projector[i, 1, 0] != 0.0 or projector[i, 1, 1] != 1.0):
            flags[i] = True
            count += 1
    held = np.empty(count, np.int64)
    s_held = np.empty((count, 2, 2))
    v_hat = v_pred.copy()
    k = 0
    for i in range(n):
        if flags[i]:
            held[k] = i
            for a in range(2):          # loops, not array assignments: numba compiles
                for b in range(2):      # those to long broadcasting code with error text
                    s_held[k, a, b] = projector[i, a, b]
            for a in range(2):
                acc = 0.0               # einsum's sum: products added to a zero
                acc += projector[i, a, 0] * v_pred[i, 0]
                acc += projector[i, a, 1] * v_pred[i, 1]
                v_hat[i, a] = acc
            k += 1
    v_scale, nan = 0.0, False
    for i in range(n):
        for a in range(2):
            acc = 0.0
            acc += projector[i, a, 0] * velocity[i, 0]
            acc += projector[i, a, 1] * velocity[i, 1]
            v_hat[i, a] = v_hat[i, a] + (velocity[i, a] - acc)
            size = abs(v_hat[i, a])
            nan = nan or size != size
            if size > v_scale:
                v_scale = size
    if nan:                             # NumPy's max: NaN where an entry is
        v_scale = np.nan
    c_blocks = np.empty((coulomb.shape[0], 2, 2))
    ok = True
    for j in range(coulomb.shape[0]):
        node = coulomb[j]
        for a in range(2):
            for b in range(2):
                c_blocks[j, a, b] = coulomb_blocks[j, a, b] * masses[node]
        at = 0                          # its row among the held (sorted) nodes
        while at < count and held[at] < node:
            at += 1
        if at >= count or held[at] != node:
            ok = False
            continue
        for a in range(2):              # S - C, from S (NumPy's s_held[at] -= C)
            for b in range(2):
                s_held[at, a, b] = projector[node, a, b] - coulomb_blocks[j, a, b]
    return held, s_held, v_hat, c_blocks, v_scale, ok


def _finish(masses, v1, v_pred, gh, f, q_end_base, beta_end_h):
    """(reaction m (v1 - v_pred) / gh - f (N, 2) N, end positions q_end_base +
    beta_end_h v1 (N, 2) m), in :meth:`StepProblem.finish`'s order of operations."""
    n = v1.shape[0]
    reaction, q1 = np.empty((n, 2)), np.empty((n, 2))
    for i in range(n):
        for a in range(2):
            reaction[i, a] = masses[i] * (v1[i, a] - v_pred[i, a]) / gh - f[i, a]
            q1[i, a] = q_end_base[i, a] + beta_end_h * v1[i, a]
    return reaction, q1


def _bend_energies(q0, lv, EI, natural, measure):
    """The bending energies (N-2,) J at positions q0 (N, 2) m: ``kernels.bend``'s loop on
    q0's edges, without its Python wrapper."""
    edges = np.empty((q0.shape[0] - 1, 2))
    kernels._differences(q0, edges)     # q0[1:] - q0[:-1], without an array expression
    n = edges.shape[0] - 1
    energy = np.empty(n)
    kernels._bend_loop(edges, lv, EI, natural, measure, False, energy, np.empty((n, 6)),
                       np.empty((0, 6, 6)))
    return energy


def _midpoint_stencil(q0, v0, dt):
    """The midpoint rule's q_base = q0 + (h/4) v0, v_base = v0 / 2 and q_end_base =
    q0 + (h/2) v0 (m, m/s) of :meth:`debspring.integrators.ImplicitMidpoint.stencil`."""
    quarter, half = 0.25 * dt, 0.5 * dt
    q_base, v_base, q_end = np.empty_like(q0), np.empty_like(v0), np.empty_like(q0)
    for i in range(q0.shape[0]):
        for a in range(q0.shape[1]):
            q_base[i, a] = q0[i, a] + quarter * v0[i, a]
            v_base[i, a] = 0.5 * v0[i, a]
            q_end[i, a] = q0[i, a] + half * v0[i, a]
    return q_base, v_base, q_end


def _bdf2_stencil(q0, v0, qm, vm):
    """BDF2's q_base = (4 q0 - q_-1) / 3 (m) and v_pred = (4 v0 - v_-1) / 3 (m/s) of
    :meth:`debspring.integrators.BDF2.stencil`."""
    q_base, v_pred = np.empty_like(q0), np.empty_like(v0)
    for i in range(q0.shape[0]):
        for a in range(q0.shape[1]):
            q_base[i, a] = (4.0 * q0[i, a] - qm[i, a]) / 3.0
            v_pred[i, a] = (4.0 * v0[i, a] - vm[i, a]) / 3.0
    return q_base, v_pred


_COMPILED = kernels.COMPILED
if _COMPILED:
    kernels.compile_all(globals(), ("_midpoint_stencil", "_bdf2_stencil", "_setup", "_finish",
        "_bend_energies"))


def available() -> bool:
    """Whether the compiled set-up is in use (numba there, the kernels not switched off)."""
    return _COMPILED and kernels.COMPILED


def setup(constraints, v_pred: Array, masses: Array) -> tuple:
    """:func:`_setup` of ``constraints`` (2-D) with the predicted velocity ``v_pred``
    (N, 2) m/s and node ``masses`` (N,) kg; raises ValueError where a Coulomb node is not
    held (as the NumPy path)."""
    # (numba compiles each array layout it is given: the card's arrays are C-ordered)
    out = _setup(constraints.projector, constraints.velocity, v_pred,
                 constraints.coulomb_nodes, constraints.coulomb_blocks, masses)
    if not out[5]:
        raise ValueError("nodes with Coulomb friction must be constrained nodes")
    return out


def _plain(*arrays: Array) -> bool:
    """Whether ``arrays`` are all C-ordered 2-D float arrays of one shape (what the
    compiled stencils take; anything else keeps the NumPy arithmetic)."""
    shape = arrays[0].shape
    for a in arrays:
        if a.dtype != np.float64 or a.shape != shape or len(shape) != 2 \
                or not a.flags.c_contiguous:
            return False
    return True


def midpoint_stencil(q0: Array, v0: Array, dt: float) -> tuple[Array, Array, Array] | None:
    """:func:`_midpoint_stencil` (positions m, velocities m/s, step s), or None where it
    does not apply (no numba, arrays of another layout)."""
    if not (available() and _plain(q0, v0)):
        return None
    return _midpoint_stencil(q0, v0, float(dt))


def bdf2_stencil(q0: Array, v0: Array, qm: Array, vm: Array) -> tuple[Array, Array] | None:
    """:func:`_bdf2_stencil`, or None where it does not apply."""
    if not (available() and _plain(q0, v0, qm, vm)):
        return None
    return _bdf2_stencil(q0, v0, qm, vm)


def bend_energies(q0: Array, constants: tuple) -> Array:
    """The bending energies (N-2,) J at ``q0`` (N, 2) m, C-ordered float, of the beam of
    ``constants`` (:func:`debspring.step_kernel._constants`), as ``kernels.bend`` gives
    them."""
    rest, lv, EA, EI, natural, measure = constants
    return _bend_energies(q0, lv, EI, natural, measure)


def finish(masses: Array, v1: Array, v_pred: Array, gh: float, f: Array,
           q_end_base: Array, beta_end_h: float) -> tuple[Array, Array]:
    """:func:`_finish`: (reaction N, end positions m)."""
    return _finish(masses, v1, v_pred, gh, f, q_end_base, beta_end_h)
