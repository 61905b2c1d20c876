"""One card's implicit-step residual and Newton matrix in one compiled call.

A Newton iteration of a 25-node card is about a hundred NumPy calls on arrays of 24 to
900 entries (the element loops of :mod:`debspring.kernels`, the Kelvin-Voigt dashpots of
:mod:`debspring.damping`, two ``bincount`` scatters, the mass modification of
:class:`~debspring.step_problem.StepProblem`), each of which costs about a microsecond
however little it computes. Here the same arithmetic runs in one compiled function that
writes the residual and the gbsv band (:mod:`debspring.banded`) directly:

    r = M (v1 - v_hat) - gh S (F_ext + F_extra - grad U - grad D) - C M (v1 - v_pred),
    J = M + S (c (K + theta / (beta h) D_v + D_q) + blocks) - C M,

the residual and Jacobian of :class:`~debspring.step_problem.StepProblem` (Baraff &
Witkin 1998, sec. 5, with the Coulomb rows of :mod:`debspring.constraints`), grad U the
elastic forces of the scheme (the energy gradient at q_eval, or the element discrete
gradient from q0 to q1 of :mod:`debspring.discrete_gradient`), grad D the edge and
bending dashpots (:mod:`debspring.damping`), c = gh beta h. The element loops are the
compiled ones of :mod:`debspring.kernels`, unchanged, and every sum is taken in the
order of the NumPy path (element terms summed stretch first, then bending, then the
external forces' node blocks, as ``numpy.bincount`` adds them), so both paths give the
same numbers to the last bit; ``tests/test_step_kernel.py`` checks it and checks the
Jacobian against a finite difference of the residual.

The NumPy path stays the reference and the fallback: without numba, for the plate model
and for an integrator whose ``elastic_forces`` this module does not know.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from . import dashpot_kernels, kernels, problem_kernel
from .banded import DIAGONAL_ROW, STORAGE_ROWS

Array = NDArray[np.float64]

#: The scheme's elastic forces: the energy gradient at q_eval, the discrete gradient, or
#: the gradient at q_eval with the stretching in the invariant (:mod:`debspring.invariant_euler`).
EVALUATE, DISCRETE_GRADIENT, END_INVARIANT = 0, 1, 2
_EMPTY_BLOCKS = np.zeros((0, 2, 2))
_EMPTY_ENERGIES = np.zeros(0)
_TINY = 64.0 * np.finfo(float).eps   # the discrete gradient's round-off threshold


def _scatter(ab, terms, k, c):
    """Add c * terms[e] (E, 2k, 2k), the matrix of element e on the k nodes from node e,
    into band storage ab[D + i - j, j] = A[i, j], element by element and row by row, the
    order in which ``numpy.bincount`` adds them in :meth:`ChainLayout.hessian`."""
    for e in range(terms.shape[0]):
        base = 2 * e
        for a in range(2 * k):
            for b in range(2 * k):
                ab[DIAGONAL_ROW + a - b, base + b] += c * terms[e, a, b]


def _add_gradient(g, terms):
    """g[dofs of element e] += terms[e] (E, m), element e on the nodes from node e."""
    for e in range(terms.shape[0]):
        base = 2 * e
        for a in range(terms.shape[1]):
            g[base + a] += terms[e, a]


def _elastic(mode, q_eval, q0, q1, rest, lv, EA, EI, natural, measure, ub0, hessian,
             fs, js, fb, jb):
    """The scheme's elastic element forces into fs (E, 4), fb (E-1, 6) and, with
    ``hessian``, their Jacobians js, jb (the Hessians at q_eval, or twice the discrete
    gradient's Jacobian d/dq1, as :mod:`debspring.discrete_gradient` returns it)."""
    if mode != DISCRETE_GRADIENT:
        ne = fs.shape[0]
        # q_eval's edges, then q0's, by a loop into one allocation (an array expression
        # compiles to long code that every caller links in and loads)
        edges = np.empty((2, ne, 2))
        kernels._differences(q_eval, edges[0])
        energies = np.empty(ne + fb.shape[0])     # not used: the loops' outputs
        es, eb = energies[:ne], energies[ne:]
        if mode == EVALUATE:
            kernels._stretch_loop(edges[0], rest, EA, hessian, es, fs, js)
        else:
            kernels._differences(q0, edges[1])
            kernels._stretch_end_loop(edges[1], edges[0], rest, EA, hessian, es, fs, js)
        kernels._bend_loop(edges[0], lv, EI, natural, measure, hessian, eb, fb, jb)
        return
    # (its us0 is not used: ub0 stands in, the type it was compiled for)
    kernels._midpoint_loop(q0, q1, rest, lv, EA, EI, natural, measure, ub0, ub0, hessian,
                           _TINY, fs, js, fb, jb)
    if hessian:
        for e in range(js.shape[0]):
            for a in range(4):
                for b in range(4):
                    js[e, a, b] = 2.0 * js[e, a, b]
        for e in range(jb.shape[0]):
            for a in range(6):
                for b in range(6):
                    jb[e, a, b] = 2.0 * jb[e, a, b]


def _with_dashpots(hess, damp, stiff, scale):
    """hess + scale damp + stiff in place: theta / (beta h) d/dv + d/dq of a dashpot in the
    position-Hessian slots (:class:`debspring.damping._Dashpots`)."""
    for e in range(hess.shape[0]):
        for a in range(hess.shape[1]):
            for b in range(hess.shape[2]):
                hess[e, a, b] = hess[e, a, b] + scale * damp[e, a, b] + stiff[e, a, b]


def _card_step(mode, q_eval, v_eval, q0, q_end_base, beta_end_h, rest, lv, EA, EI, natural,
               measure, ub0, beta_EA, beta_EI, scale, hessian, c, v1, force, extra, dq, dv,
               beta_h, theta, masses, v_hat, gh, held, s_held, coulomb, c_blocks, v_pred, r,
               f, ab):
    """Residual r (2N,), net force f (N, 2) and, with ``hessian``, the step matrix ab
    (16, 2N) of one card (module docstring); ``extra``, ``dq`` and ``dv`` (the external
    forces' Jacobians) empty when absent, dashpots off at beta_EA = beta_EI = 0. The
    discrete gradient's end positions are q1 = q_end_base + beta_end_h v1."""
    n = q_eval.shape[0]
    q1 = q_eval
    if mode == DISCRETE_GRADIENT:      # q_end_base + beta_end_h v1, by a loop (_elastic)
        q1 = np.empty((n, 2))
        for i in range(n):
            for a in range(2):
                q1[i, a] = q_end_base[i, a] + beta_end_h * v1[i, a]
    ne = n - 1
    nh, nbh = (ne, ne - 1) if hessian else (0, 0)
    # the elastic and the dashpot arrays of each shape in one allocation: numba compiles
    # every allocation site with error constants of its own, which it loads at the first
    # call of every function this one is compiled into
    edge_f, bend_f = np.empty((2, ne, 4)), np.empty((2, ne - 1, 6))
    edge_j, bend_j = np.empty((3, nh, 4, 4)), np.empty((3, nbh, 6, 6))
    grads = np.zeros((2, 2 * n))
    fs, js, fb, jb, g = edge_f[0], edge_j[0], bend_f[0], bend_j[0], grads[0]
    _elastic(mode, q_eval, q0, q1, rest, lv, EA, EI, natural, measure, ub0, hessian,
             fs, js, fb, jb)
    _add_gradient(g, fs)
    _add_gradient(g, fb)
    damped = beta_EA != 0.0 or beta_EI != 0.0
    if damped:
        gd = grads[1]
        ga, da, sa = edge_f[1], edge_j[1], edge_j[2]
        dashpot_kernels._dashpot_loop(q_eval, v_eval, rest, beta_EA, hessian, ga, da, sa)
        _add_gradient(gd, ga)
        if hessian:
            _with_dashpots(js, da, sa, scale)
        if beta_EI > 0.0:
            gb, db, sb = bend_f[1], bend_j[1], bend_j[2]
            dashpot_kernels._bend_dashpot_loop(q_eval, v_eval, lv, beta_EI, measure, hessian, gb, db, sb)
            _add_gradient(gd, gb)
            if hessian:
                _with_dashpots(jb, db, sb, scale)
        for i in range(2 * n):
            g[i] = g[i] + gd[i]
    _residual(g, v1, force, extra, masses, v_hat, gh, held, s_held, coulomb, c_blocks,
              v_pred, r, f)
    if hessian:
        _band(ab, js, jb, c, dq, dv, beta_h, theta, gh, held, s_held, masses, coulomb,
              c_blocks)


def _residual(g, v1, force, extra, masses, v_hat, gh, held, s_held, coulomb, c_blocks,
              v_pred, r, f):
    """f = F_ext - grad (+ F_extra), r = M (v1 - v_hat) - gh S f - C M (v1 - v_pred)."""
    n = v1.shape[0]
    for i in range(n):
        for a in range(2):
            f[i, a] = force[i, a] - g[2 * i + a]
            if extra.shape[0]:
                f[i, a] = f[i, a] + extra[i, a]
    sf = f.copy()
    for k in range(held.shape[0]):
        i = held[k]
        for a in range(2):
            sf[i, a] = s_held[k, a, 0] * f[i, 0] + s_held[k, a, 1] * f[i, 1]
    for i in range(n):
        for a in range(2):
            r[2 * i + a] = masses[i] * (v1[i, a] - v_hat[i, a]) - gh * sf[i, a]
    for k in range(coulomb.shape[0]):
        i = coulomb[k]
        d0, d1 = v1[i, 0] - v_pred[i, 0], v1[i, 1] - v_pred[i, 1]
        for a in range(2):
            r[2 * i + a] -= c_blocks[k, a, 0] * d0 + c_blocks[k, a, 1] * d1


def _band(ab, js, jb, c, dq, dv, beta_h, theta, gh, held, s_held, masses, coulomb, c_blocks):
    """The step matrix M + S (c K + blocks) - C M in gbsv storage, blocks =
    -gh (beta h dF/dq + theta dF/dv) of the external forces: the steps of
    :meth:`~debspring.step_problem.StepProblem.linearise` and
    :meth:`debspring.banded.ChainLayout.step_matrix` in their order."""
    n_dofs = ab.shape[1]
    ab[:] = 0.0
    _scatter(ab, js, 2, c)
    _scatter(ab, jb, 3, c)
    if dq.shape[0] or dv.shape[0]:
        for i in range(n_dofs // 2):
            for a in range(2):
                for b in range(2):
                    dfx = beta_h * dq[i, a, b] if dq.shape[0] else 0.0
                    dfv = theta * dv[i, a, b] if dv.shape[0] else 0.0
                    ab[DIAGONAL_ROW + a - b, 2 * i + b] += -gh * (dfx + dfv)
    for k in range(held.shape[0]):   # rows of a held node: S_i times them, columns 2i-4 .. 2i+5
        i2 = 2 * held[k]
        for col in range(max(i2 - 4, 0), min(i2 + 6, n_dofs)):
            r0 = ab[DIAGONAL_ROW + i2 - col, col]
            r1 = ab[DIAGONAL_ROW + i2 + 1 - col, col]
            ab[DIAGONAL_ROW + i2 - col, col] = s_held[k, 0, 0] * r0 + s_held[k, 0, 1] * r1
            ab[DIAGONAL_ROW + i2 + 1 - col, col] = s_held[k, 1, 0] * r0 + s_held[k, 1, 1] * r1
    for j in range(n_dofs):
        ab[DIAGONAL_ROW, j] += masses[j // 2]
    for k in range(coulomb.shape[0]):
        i2 = 2 * coulomb[k]
        ab[DIAGONAL_ROW, i2] -= c_blocks[k, 0, 0]
        ab[DIAGONAL_ROW - 1, i2 + 1] -= c_blocks[k, 0, 1]
        ab[DIAGONAL_ROW + 1, i2] -= c_blocks[k, 1, 0]
        ab[DIAGONAL_ROW, i2 + 1] -= c_blocks[k, 1, 1]


def available() -> bool:
    """Whether the compiled step is in use: numba there and the kernels not switched off
    (``DEBSPRING_KERNELS=numpy``, or ``kernels.COMPILED`` set False)."""
    return _COMPILED and kernels.COMPILED


_COMPILED = kernels.COMPILED
if _COMPILED:
    _nb = kernels.numba
    _scatter = _nb.njit(cache=True)(_scatter)
    _add_gradient = _nb.njit(cache=True)(_add_gradient)
    _elastic = _nb.njit(cache=True)(_elastic)
    _with_dashpots = _nb.njit(cache=True)(_with_dashpots)
    _residual = _nb.njit(cache=True)(_residual)
    _band = _nb.njit(cache=True)(_band)
    _card_step = _nb.njit(cache=True)(_card_step)


class CardForces:
    """The elastic and dashpot forces of one scheme for one step of a
    :class:`~debspring.beam.DiscreteBeam`, evaluated with the step's residual and matrix
    in one compiled call (:meth:`evaluate`).

    Parameters
    ----------
    beam : the discrete beam (rest lengths m, EA N, EI N m^2).
    q0 : (N, 2) positions at the start of the step, m (used by the discrete gradient).
    mode : EVALUATE (the energy gradient at q_eval: implicit Euler, midpoint, BDF2) or
        DISCRETE_GRADIENT (from q0 to q1: the energy-conserving midpoint) or END_INVARIANT
        (the gradient at q_eval, its stretching in the invariant from q0: implicit Euler
        of :mod:`debspring.invariant_euler`).
    beta_axial, beta_bend : Kelvin-Voigt coefficients of the edge and bending dashpots, s.
    """

    def __init__(self, beam, q0: Array, mode: int, beta_axial: float = 0.0,
                 beta_bend: float = 0.0) -> None:
        if mode not in (EVALUATE, DISCRETE_GRADIENT, END_INVARIANT):
            raise ValueError("mode must be EVALUATE (0), DISCRETE_GRADIENT (1) or "
                             f"END_INVARIANT (2), got {mode!r}")
        self.beam, self.mode = beam, mode
        self.q0 = _writable(q0)
        self.constants = _constants(beam)
        # the bending energies at q0 of the discrete gradient, as beam.discrete_gradient has them
        self.ub0 = _EMPTY_ENERGIES
        if mode == DISCRETE_GRADIENT:
            self.ub0 = problem_kernel.bend_energies(self.q0, self.constants)
        self.beta_axial, self.beta_bend = float(beta_axial), float(beta_bend)

    def with_dashpots(self, beta_axial: float, beta_bend: float) -> "CardForces":
        """Add edge (``beta_axial``, s) and bending (``beta_bend``, s) dashpots to these
        forces, in place (each step builds its own); returns self."""
        self.beta_axial, self.beta_bend = float(beta_axial), float(beta_bend)
        return self

    def bind(self, problem) -> Callable[[Array, bool], tuple[Array, Array, Array | None]]:
        """The function x -> (r (2N,), f (N, 2) in N, J in gbsv storage or None) of
        ``problem`` (a :class:`~debspring.step_problem.StepProblem` of this beam) at
        x = v1.ravel(), m/s, with the Jacobian when asked; f is the net force
        F_ext + F_extra - grad U - grad D before the mass modification. What stays fixed
        over the step is gathered here once (:meth:`arguments`), not at every Newton
        iteration."""
        (mode, q0, q_end_base, beta_end_h, rest, lv, EA, EI, natural, measure, ub0, bea, bei,
         scale, c, beta_h, theta, masses, v_hat, gh, held, s_held, coulomb, c_blocks, v_pred,
         q_base, v_base) = self.arguments(problem)
        st = problem.stencil
        external, t_eval = problem.system.external, st.t_eval
        n_dofs, n = st.v_pred.size, len(st.v_pred)

        def evaluate(x: Array, jacobian: bool) -> tuple[Array, Array, Array | None]:
            v1 = x.reshape(-1, 2)
            q = q_base + beta_h * v1
            v = v_base + theta * v1
            ext = external(t_eval, q, v)
            dq = dv = _EMPTY_BLOCKS
            ab = _EMPTY_AB
            if jacobian:
                dq, dv = _node_blocks(ext.d_position, n), _node_blocks(ext.d_velocity, n)
                ab = np.empty((STORAGE_ROWS, n_dofs))
            r, f = np.empty(n_dofs), np.empty(v1.shape)
            extra = _EMPTY_FORCE if problem.extra is None else _writable(problem.extra)
            _card_step(mode, q, v, q0, q_end_base, beta_end_h, rest, lv, EA, EI, natural,
                       measure, ub0, bea, bei, scale, jacobian, c, _writable(v1),
                       _writable(ext.force), extra, dq, dv, beta_h,
                       theta, masses, v_hat, gh, held, s_held, coulomb, c_blocks, v_pred, r,
                       f, ab)
            return r, f, (ab if jacobian else None)

        return evaluate

    def arguments(self, problem) -> tuple:
        """The arguments of the compiled step that stay fixed over the step of ``problem``:
        (mode, q0, q_end_base, beta_end h, rest lengths, Voronoi lengths, EA, EI, natural
        curvatures, curvature measure, ub0, dashpots beta EA and beta EI, their scale
        theta / (beta h), c = gh beta h, beta h, theta, masses, v_hat, gh, held nodes,
        their projectors, Coulomb nodes, their blocks, v_pred, q_base, v_base), SI units;
        :mod:`debspring.newton_kernel` runs a whole Newton solve on them."""
        st, dt = problem.stencil, problem.dt
        beta_h, beta_end_h, theta = st.beta * dt, st.beta_end * dt, st.theta
        gh = problem.gh
        c, scale = gh * st.beta * dt, st.theta / beta_h
        rest, lv, EA, EI, natural, measure = self.constants
        bea, bei = float(self.beta_axial * EA), float(self.beta_bend * EI)
        masses, v_hat, v_pred = (_writable(problem.system.masses), _writable(problem.v_hat),
                                 _writable(st.v_pred))
        s_held, c_blocks = _writable(problem.s_held), _writable(problem.c_blocks)
        return (self.mode, self.q0, _writable(st.q_end_base), beta_end_h, rest, lv, EA, EI,
                natural, measure, self.ub0, bea, bei, scale, c, beta_h, theta, masses, v_hat,
                gh, problem.held, s_held, problem.coulomb, c_blocks, v_pred,
                _writable(st.q_base), _writable(st.v_base))


_FLOAT = np.dtype(np.float64)   # compared with as a dtype: faster than with the type
_EMPTY_AB = np.zeros((STORAGE_ROWS, 0))
_EMPTY_FORCE = np.zeros((0, 2))


def _constants(beam) -> tuple:
    """(rest lengths (N-1,) m, Voronoi lengths of the interior nodes (N-2,) m, EA N,
    EI N m^2, natural curvatures (N-2,), curvature measure code) of ``beam``, gathered once
    per beam (kept on it): a beam is frozen, they do not change over its life."""
    hit = beam.__dict__.get("_step_constants")
    if hit is None:
        natural = np.broadcast_to(np.asarray(beam.natural_curvature, float), (beam.n_nodes - 2,))
        hit = (_writable(beam.rest_lengths), _writable(beam._voronoi_interior),
               float(beam.card.EA), float(beam.card.EI), _writable(natural),
               kernels._MEASURE_CODES[beam.curvature_measure])
        object.__setattr__(beam, "_step_constants", hit)   # a cache, not a field
    return hit


def _node_blocks(jacobian: Array | None, n: int) -> Array:
    """An external force's node Jacobian blocks as (N, 2, 2) (:func:`_writable`); empty
    for None."""
    if jacobian is None:
        return _EMPTY_BLOCKS
    if jacobian.shape != (n, 2, 2):
        jacobian = np.broadcast_to(jacobian, (n, 2, 2))
    return _writable(jacobian)


def _writable(a: Array) -> Array:
    """``a`` as a writable C-ordered float array, copied only where it is not one: numba
    compiles each layout and a read-only array as types of their own, and the compiled
    step is built for one."""
    flags = a.flags                     # (read once: each read builds an object)
    if flags.c_contiguous and flags.writeable and a.dtype == _FLOAT:
        return a
    return np.array(a, dtype=float, order="C")
