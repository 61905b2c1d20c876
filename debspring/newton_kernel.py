"""A card's whole Newton solve in one compiled call.

:func:`debspring.newton.solve` on a :class:`~debspring.step_problem.StepProblem` cost
about 0.5 ms for a card in the air, most of it Python between the compiled residuals of
:mod:`debspring.step_kernel`: the external forces' objects, the band solve's wrapper, the
watchdog's bookkeeping, a few microseconds each, at every one of some five iterations.
Here the same iterations run in one compiled function: the residual and band Jacobian of
:func:`debspring.step_kernel._card_step`; the external forces of the scene (gravity, the
air's quadratic drag, mass-proportional damping, the PD hand, a point force, the
obstacles' regularised and slip friction: :func:`_external`, each force's own arithmetic,
summed in the order :meth:`debspring.system.System.external` sums them); LAPACK's gbsv
(the routine :func:`debspring.banded.solve` calls, through SciPy's Cython LAPACK); and the
watchdog and Armijo backtracking of :func:`debspring.newton.solve` (Chamberlain et al.
1982; Nocedal & Wright 2006, sec. 3.1 and 15.6), step for step. It gives the same
iterates to the last bit; ``tests/test_newton_kernel.py`` checks that for each force, on
free and held cards, where the solve converges and where it fails.

:func:`bind` gives a problem this residual (a joint solve of several cards evaluates it
at every iteration, :mod:`debspring.semismooth_kernel` inside its own compiled loop);
:func:`solve` returns None where it does not apply (numba absent, a force it does not
know, a contact force in ``extra``, the dense solver), and the caller runs
:func:`debspring.newton.solve`.

Numba caches each module's compiled functions on its own: after an edit of this module,
clear the ``__pycache__`` entries of the modules that call it (:mod:`.semismooth_kernel`)
or they keep the old code (a fresh install or checkout has no such entries).
"""

from __future__ import annotations

import ctypes

import numpy as np
from numpy.typing import NDArray

from . import kernels, step_kernel
from .banded import HALF_BANDWIDTH, STORAGE_ROWS
# the external forces the compiled solve evaluates itself, by code (their arrays gathered
# by debspring.force_terms)
from .force_terms import CONSTANT, DAMPING, DRAG, FRICTION, GRAVITY, HAND, external_terms  # noqa: F401
from .newton import STAGNATION, WATCHDOG, NewtonOptions

Array = NDArray[np.float64]

_NO_EXTRA = np.zeros((0, 2))
_NO_START = np.zeros(0)   # solve's "no warm start" for _newton
# _evaluate's flag in compiled callers as np.bool_, not the literals True and False:
# numba compiles a callee once for each literal it is passed, and the card step would be
# compiled twice into each caller (and loaded twice at its first call)
_JACOBIAN, _NO_JACOBIAN = np.bool_(True), np.bool_(False)


def _friction(v, midpoint, nodal, blocks_in, term, tdv):
    """:meth:`debspring.friction.CoulombFriction.evaluate` into ``term`` (N, 2), N, and
    ``tdv`` (N, 2, 2), N s/m: -c (I - n n^T)(v1 - v_s), v1 = 2 v - v0 for the midpoint,
    the arrays of :func:`_external`'s term."""
    for i in range(v.shape[0]):
        w0, w1 = v[i, 0], v[i, 1]
        if midpoint:
            w0, w1 = 2.0 * w0 - nodal[i, 0, 2], 2.0 * w1 - nodal[i, 1, 2]
        w0, w1 = w0 - nodal[i, 0, 1], w1 - nodal[i, 1, 1]
        for a in range(2):
            vt = blocks_in[i, a, 0] * w0 + blocks_in[i, a, 1] * w1
            term[i, a] = -nodal[i, 0, 0] * vt
            for b in range(2):
                tdv[i, a, b] = blocks_in[i, a, 2 + b]


def _hand(hand, q, v, term, tdv, dq):
    """:meth:`debspring.hand.PDHand.evaluate` into ``term`` (N), ``tdv`` (N s/m) and
    ``dq`` (N/m): the ramped PD push s F a on the bottom node (:func:`_external`'s
    ``hand`` parameters)."""
    node = int(hand[0])
    d = (hand[1] - q[node, 0]) * hand[3] + (hand[2] - q[node, 1]) * hand[4]
    d_rate = -(v[node, 0] * hand[3] + v[node, 1] * hand[4])
    push = hand[6] + hand[7] * (d - hand[5]) + hand[8] * d_rate
    s = hand[9]
    term[:, :] = 0.0
    tdv[:, :, :] = 0.0
    dq[:, :, :] = 0.0
    for a in range(2):
        term[node, a] = s * push * hand[3 + a]
        for b in range(2):
            aa = hand[3 + a] * hand[3 + b]
            dq[node, a, b] = -s * hand[7] * aa
            tdv[node, a, b] = -s * hand[8] * aa


def _external(codes, scalars, nodal, blocks_in, hand, masses, q, v, force, dq, dv):
    """Sum the external forces ``codes`` (K,) at positions q and velocities v (N, 2), m
    and m/s, into ``force`` (N, 2), N, and their Jacobians into ``dq`` (N, 2, 2), N/m, and
    ``dv``, N s/m, in the order of ``codes``, as System.external adds them (each the
    arithmetic of its force's own ``evaluate``); returns whether any had a dq and a dv.

    Term k reads ``scalars[k]`` (gravity: g_x, g_y; damping: its rate gamma 1/s; friction:
    1 where its velocity is the midpoint's, 2 v - v0), ``nodal[k]`` (N, 2, 3) (drag: its
    coefficients c_i kg/m in [:, 0, 0]; constant: the force in [:, :, 0]; friction: mu R_n
    / s in [:, 0, 0], the surface velocity in [:, :, 1], v0 in [:, :, 2]) and
    ``blocks_in[k]`` (N, 2, 4) (friction: its projector I - n n^T in [:, :, :2] and
    Jacobian in [:, :, 2:]); the hand ``hand`` (node, top x, y, axis x, y, target m,
    feed-forward N, kp N/m, kd N s/m, ramp factor)."""
    n = v.shape[0]
    term = np.zeros((n, 2))
    tdv = np.zeros((n, 2, 2))
    has_dq = has_dv = False
    if codes.shape[0] == 0:          # no external force: System.external's zeros
        force[:, :] = 0.0
    for k in range(codes.shape[0]):
        code = codes[k]
        term_dv = True
        if code == GRAVITY:
            term_dv = False
            for i in range(n):
                for a in range(2):
                    term[i, a] = masses[i] * scalars[k, a]
        elif code == DRAG:
            kernels._drag_loop(v, nodal[k, :, 0, 0].copy(), term, tdv)
        elif code == DAMPING:
            for i in range(n):
                minus_c = -(scalars[k, 0] * masses[i])
                for a in range(2):
                    term[i, a] = minus_c * v[i, a]
                    for b in range(2):
                        tdv[i, a, b] = minus_c * (1.0 if a == b else 0.0)
        elif code == CONSTANT:
            term_dv = False
            for i in range(n):
                for a in range(2):
                    term[i, a] = nodal[k, i, a, 0]
        elif code == FRICTION:
            _friction(v, scalars[k, 0] != 0.0, nodal[k], blocks_in[k], term, tdv)
        else:
            _hand(hand, q, v, term, tdv, dq)
            has_dq = True
        for i in range(n):
            for a in range(2):
                force[i, a] = term[i, a] if k == 0 else force[i, a] + term[i, a]
        if term_dv:
            for i in range(n):
                for a in range(2):
                    for b in range(2):
                        dv[i, a, b] = tdv[i, a, b] if not has_dv else dv[i, a, b] + tdv[i, a, b]
            has_dv = True
    return has_dq, has_dv


def _evaluate(x, jacobian, ext, args, extra):
    """(r (2N,), f (N, 2), ab (16, 2N) or empty) at x = v1.ravel(): the function that
    :meth:`debspring.step_kernel.CardForces.bind` returns, compiled with its external
    forces ``ext``; ``extra`` (N, 2) N, or empty: the contact forces of a joint solve."""
    (mode, q0, q_end_base, beta_end_h, rest, lv, EA, EI, natural, measure, ub0, bea, bei,
     scale, c, beta_h, theta, masses, v_hat, gh, held, s_held, coulomb, c_blocks, v_pred,
     q_base, v_base) = args
    codes, scalars, nodal, blocks_in, hand = ext
    n = q_base.shape[0]
    v1 = x.reshape((n, 2))
    # q, v, the external force and f in one allocation, dq and dv in another: each
    # allocation site brings error constants of its own, loaded at every caller's first
    # call (q = q_base + beta_h v1, v = v_base + theta v1 as NumPy computes them)
    nodal_out, blocks = np.empty((4, n, 2)), np.empty((2, n, 2, 2))
    q, v, force, f = nodal_out[0], nodal_out[1], nodal_out[2], nodal_out[3]
    for i in range(n):
        for a in range(2):
            q[i, a] = q_base[i, a] + beta_h * v1[i, a]
            v[i, a] = v_base[i, a] + theta * v1[i, a]
    dq, dv = blocks[0], blocks[1]
    has_dq, has_dv = _external(codes, scalars, nodal, blocks_in, hand, masses, q, v, force,
                               dq, dv)
    no_blocks = blocks[0, :0]
    if not (jacobian and has_dq):
        dq = no_blocks
    if not (jacobian and has_dv):
        dv = no_blocks
    ab = np.empty((STORAGE_ROWS, 2 * n if jacobian else 0))
    r = np.empty(2 * n)
    step_kernel._card_step(mode, q, v, q0, q_end_base, beta_end_h, rest, lv, EA, EI, natural,
                           measure, ub0, bea, bei, scale, jacobian, c, v1, force,
                           extra, dq, dv, beta_h, theta, masses, v_hat, gh,
                           held, s_held, coulomb, c_blocks, v_pred, r, f, ab)
    return r, f, ab


def _band_solve(gbsv, ab, rhs):
    """LAPACK gbsv on a gbsv-storage matrix ``ab`` (16, n) and ``rhs`` (n,): the solution,
    or NaNs where the matrix is singular (as :func:`debspring.banded.solve`)."""
    n = ab.shape[1]
    lu = ab.T.copy()            # (n, 16) row-major: the (16, n) column-major array LAPACK reads
    b = rhs.copy()
    # gbsv's integer arguments, then its pivots: one allocation (fewer error constants)
    ints = np.empty(7 + n, np.int32)
    ints[0], ints[1], ints[2], ints[3] = n, HALF_BANDWIDTH, HALF_BANDWIDTH, 1
    ints[4], ints[5], ints[6] = STORAGE_ROWS, n, 0
    gbsv(ints[0:].ctypes.data, ints[1:].ctypes.data, ints[2:].ctypes.data,
         ints[3:].ctypes.data, lu.ctypes.data, ints[4:].ctypes.data, ints[7:].ctypes.data,
         b.ctypes.data, ints[5:].ctypes.data, ints[6:].ctypes.data)
    if ints[6] > 0:
        b[:] = np.nan
    return b


def _norm(r, scale):
    """max |scale r|, the first NaN where an entry is one (NumPy's max propagates it);
    a loop, not np.abs(r * scale).max(): no temporaries, no error constants of theirs."""
    top = 0.0
    for i in range(r.shape[0]):
        a = abs(r[i] * scale[i])
        if a != a:
            return a
        if a > top:
            top = a
    return top


def _max_abs(a):
    """np.abs(a).max(), without its temporary: the first NaN where an entry is one (as
    NumPy's max), 0 where ``a`` is empty."""
    top = 0.0
    for i in range(a.shape[0]):
        v = abs(a[i])
        if v != v:
            return v
        if v > top:
            top = v
    return top


def _finite(a):
    """np.isfinite(a).all(), without its temporary."""
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    return True


def _merit(r, scale):
    rs = r * scale
    m = np.dot(rs, rs)
    return m if np.isfinite(m) else np.inf


def _backtrack(ext, args, scale, x, dx, merit):
    """:func:`debspring.newton._backtrack`: halve from 1/2 until Armijo holds."""
    best, best_merit = x + dx, np.inf
    alpha = 0.5
    for _ in range(11):
        trial = x + alpha * dx
        m = _merit(_evaluate(trial, _NO_JACOBIAN, ext, args, _NO_EXTRA)[0], scale)
        if m <= (1.0 - 1e-4 * alpha) * merit:
            return trial
        if m < best_merit:
            best, best_merit = trial, m
        alpha *= 0.5
    return best


def _tolerance(tol_terms, kick):
    """rtol max(v_scale, kick) + floor of ``tol_terms`` (rtol, v_scale, floor): the
    tolerance :class:`debspring.step_problem.StepProblem` sets from a first scaled residual
    ``kick`` (Python's max: v_scale unless kick is larger)."""
    rtol, v_scale, floor = tol_terms
    return rtol * (kick if kick > v_scale else v_scale) + floor


def _newton(gbsv, ext, args, x0, start, scale, tol_terms, max_iterations, line_search,
            step_tol):
    """:func:`debspring.newton.solve` of one card from x0, or from ``start`` where it is
    not empty (a warm start): (x, iterations, residual, converged, f at x). The tolerance
    is :func:`_tolerance` of the first scaled residual at x0, a warm start's too
    (StepProblem.cold_tolerance: its residual at x0, without the Jacobian)."""
    x = start.copy() if start.shape[0] else x0.copy()
    r, f, jac = _evaluate(x, _JACOBIAN, ext, args, _NO_EXTRA)
    merit = _merit(r, scale)
    norm = kick = _norm(r, scale)
    if start.shape[0]:
        kick = _norm(_evaluate(x0, _NO_JACOBIAN, ext, args, _NO_EXTRA)[0], scale)
    tol = _tolerance(tol_terms, kick)
    best_x, best_merit, best_dx = x, np.inf, x
    have_best = False
    stalled = 0
    for it in range(1, max_iterations + 1):
        if not np.isfinite(norm):
            return x, it - 1, norm, False, f
        if norm <= tol:
            return x, it - 1, norm, True, f
        dx = _band_solve(gbsv, jac, -r)
        if not _finite(dx):
            if not (line_search and stalled):
                return x, it, np.nan, False, f
            x = _backtrack(ext, args, scale, best_x, best_dx, best_merit)
            r, f, jac = _evaluate(x, _JACOBIAN, ext, args, _NO_EXTRA)
            merit = _merit(r, scale)
            norm, stalled = _norm(r, scale), 0
            continue
        if not have_best or merit < best_merit:
            best_x, best_merit, best_dx, stalled, have_best = x, merit, dx, 0, True
        # the watchdog step (newton._watchdog_step)
        x = x + dx
        r, f, jac = _evaluate(x, _JACOBIAN, ext, args, _NO_EXTRA)
        merit = _merit(r, scale)
        if line_search and not merit <= (1.0 - 1e-4) * best_merit:
            if stalled < WATCHDOG and np.isfinite(merit):
                stalled += 1
            else:
                x = _backtrack(ext, args, scale, best_x, best_dx, best_merit)
                r, f, jac = _evaluate(x, _JACOBIAN, ext, args, _NO_EXTRA)
                merit = _merit(r, scale)
                stalled = 0
        previous, norm = norm, _norm(r, scale)
        if norm <= 100.0 * tol and (_max_abs(dx) <= step_tol or norm > STAGNATION * previous):
            return x, it, norm, True, f
    return x, max_iterations, norm, norm <= tol, f


def available() -> bool:
    """Whether the compiled solve is in use: the compiled step's conditions, and
    ``ENABLED`` (the tests and the benchmark set it False to run the Python iterations)."""
    return ENABLED and _COMPILED and step_kernel.available()


#: Off: every solve runs :func:`debspring.newton.solve` (the reference).
ENABLED = True


_COMPILED = step_kernel._COMPILED
_GBSV = None
if _COMPILED:
    from numba.extending import get_cython_function_address

    _nb = kernels.numba
    _friction = _nb.njit(cache=True)(_friction)
    _hand = _nb.njit(cache=True)(_hand)
    _external = _nb.njit(cache=True)(_external)
    _evaluate = _nb.njit(cache=True)(_evaluate)
    _band_solve = _nb.njit(cache=True)(_band_solve)
    _norm = _nb.njit(cache=True)(_norm)
    _max_abs = _nb.njit(cache=True)(_max_abs)
    _finite = _nb.njit(cache=True)(_finite)
    _merit = _nb.njit(cache=True)(_merit)
    _backtrack = _nb.njit(cache=True)(_backtrack)
    _tolerance = _nb.njit(cache=True)(_tolerance)
    _newton = _nb.njit(cache=True)(_newton)
    # a ctypes pointer passed as an argument, not read as a global, so the solve caches
    _P = ctypes.c_void_p
    _GBSV = ctypes.CFUNCTYPE(None, *[_P] * 10)(
        get_cython_function_address("scipy.linalg.cython_lapack", "dgbsv"))


def bind(kernel: step_kernel.CardForces, problem):
    """The residual function x -> (r, f, J or None) of ``problem`` for
    :meth:`debspring.step_kernel.CardForces.bind`'s callers, its external forces
    evaluated in the compiled call where :func:`external_terms` knows them (a joint solve
    of the card with others calls it at every iteration); else ``kernel.bind``'s."""
    ext = external_terms(problem.system, problem.stencil.t_eval) if available() else None
    if ext is None:
        return kernel.bind(problem)
    args = kernel.arguments(problem)     # its float arrays writable and C-ordered already
    problem._kernel_terms = (ext, args)
    writable = step_kernel._writable

    def evaluate(x: Array, jacobian: bool) -> tuple[Array, Array, Array | None]:
        extra = _NO_EXTRA if problem.extra is None else writable(problem.extra)
        r, f, ab = _evaluate(writable(x), jacobian, ext, args, extra)
        return r, f, (ab if jacobian else None)

    return evaluate


def solve(problem, options: NewtonOptions, start: Array | None = None
          ) -> tuple[Array, int, float, bool, Array] | None:
    """:meth:`debspring.step_problem.StepProblem.solve`'s Newton solve in one compiled
    call: (x, iterations, residual, converged, net force f (N, 2) in N at x), or None
    where it does not apply (module docstring)."""
    terms = problem.__dict__.get("_kernel_terms")
    if (terms is None or not available() or problem.extra is not None
            or options.linear_solver != "banded"):
        return None
    ext, args = terms
    writable = step_kernel._writable
    # a warm start's tolerance is the cold solve's: _newton takes it from x0's residual
    warm = _NO_START if start is None else writable(np.asarray(start, float))
    x, iterations, norm, converged, f = _newton(
        _GBSV, ext, args, writable(np.asarray(problem.x0, float)), warm, problem.scale,
        problem.tolerance_terms, options.max_iterations, options.line_search,
        problem.step_tol)
    return x, int(iterations), float(norm), bool(converged), f
