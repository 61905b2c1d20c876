"""The semismooth Newton iterations of :func:`debspring.semismooth.semismooth_solve` in
one compiled call.

A semismooth solve of the card released against the card behind it takes about four
iterations, and each cost some 0.7 ms, of which the arithmetic (two card residuals and
band Jacobians, two multi-column band solves, a Schur matrix of up to 50 rows) is a
tenth: the rest is Python around small arrays. Here the iterations run compiled, step
for step as in :mod:`debspring.semismooth`: the active set of Alart & Curnier's (1991)
complementarity functions and the rows of its piece (:mod:`.active_set_kernel`), each
card's residual with its contact forces (:func:`debspring.newton_kernel._evaluate`), the
joint Newton step through the cards' band Jacobians and the multipliers' Schur complement
(Wriggers 2006, sec. 6.3; :func:`_newton_step`), and the rows' stiffness rho. The set-up
(the candidate rows, their targets and softness) is compiled in
:mod:`debspring.semismooth_setup_kernel`, whose one call runs it and these iterations;
:func:`iterate` runs them after the Python set-up of :mod:`debspring.semismooth`. The
products go through SciPy's BLAS where the Python loop used NumPy's, two builds whose
kernels differ in the last bit of about one sum in fifty: the outcomes, iteration counts
and active sets are the Python loop's, the iterates agree to round-off
(``tests/test_semismooth_kernel.py`` has the figures).
"""

from __future__ import annotations

import numpy as np

from . import active_set_kernel, dense_kernels, kernels, newton_kernel
from .newton import STAGNATION

#: Outcomes of :func:`_iterate`.
CONVERGED, FAILED = 0, 1


def _card(k, cards, beam):
    """Card k's (external terms, step arguments) of :mod:`.newton_kernel` from the stacked
    arrays of :func:`_stack` (``cards``) and the beam's constants ``beam``."""
    (modes, nodes, scal, ub0s, held, s_held, n_held, coulomb, c_blocks, n_coulomb,
     codes, n_terms, scalars, nodal, blocks, hands) = cards
    rest, lv, EA, EI, natural, measure, masses = beam
    nh, nc, nt = n_held[k], n_coulomb[k], n_terms[k]
    args = (modes[k], nodes[k, 0], nodes[k, 1], scal[k, 0], rest, lv, EA, EI, natural, measure,
            ub0s[k], scal[k, 1], scal[k, 2], scal[k, 3], scal[k, 4], scal[k, 5], scal[k, 6],
            masses, nodes[k, 2], scal[k, 7], held[k, :nh], s_held[k, :nh], coulomb[k, :nc],
            c_blocks[k, :nc], nodes[k, 3], nodes[k, 4], nodes[k, 5])
    ext = (codes[k, :nt], scalars[k, :nt], nodal[k, :nt], blocks[k, :nt], hands[k])
    return ext, args


def _rates(xs, A_alls, wheres, c):
    """The candidate rows' rates g = sum_k A_k x_k - c (semismooth._Rates.__call__)."""
    g = np.empty(c.shape[0])    # -c, by a loop (numba's array expressions are long code)
    for i in range(c.shape[0]):
        g[i] = -c[i]
    for k in range(len(A_alls)):
        own_all = np.flatnonzero(wheres[k] >= 0)
        ax = dense_kernels._mv(A_alls[k], xs[k])
        for j in range(len(own_all)):
            g[own_all[j]] += ax[j]
    return g


def _linearise(rows, lam, xs, terms, scales, tols, tol_terms, ratio, fs):
    """Each card's residual and band Jacobian under the contact forces of ``lam``
    (joint_solve._linearise): (finite, all within tolerance, residuals, Jacobians); the
    ratios to the tolerances into ``ratio``, the net forces into ``fs``, and a tolerance
    still unset (< 0) from the card's first residual."""
    n_cards = len(xs)
    lins_r = [np.zeros(0) for _ in range(n_cards)]
    lins_ab = [np.zeros((0, 0)) for _ in range(n_cards)]
    done = True
    for k in range(n_cards):
        own, A, D, normal_D, cols = rows[k]
        extra = dense_kernels._mv(D.T, lam[own]).reshape((-1, 2))
        r, f, ab = newton_kernel._evaluate(xs[k].copy(), newton_kernel._JACOBIAN, terms[k][0],
                                            terms[k][1], extra)
        norm = newton_kernel._norm(r, scales[k])
        if not np.isfinite(norm):
            return False, False, lins_r, lins_ab
        if tols[k] < 0.0:
            rtol, v_scale, floor = tol_terms[k]
            tols[k] = rtol * max(v_scale, norm) + floor
        done = done and norm <= tols[k]
        lins_r[k], lins_ab[k], fs[k] = r, ab, f
        ratio[k] = norm / tols[k]
    return True, done, lins_r, lins_ab


def _row_residual(rows, at, lam, soft, c, xs):
    """The piece's rows' residual soft lam - c + sum_k A_k x_k, and the velocity scale
    max |x| of the cards."""
    rr = np.empty(len(at))
    for j in range(len(at)):
        rr[j] = soft[at[j]] * lam[j] - c[at[j]]
    v_scale = 0.0
    for k in range(len(rows)):
        own, A = rows[k][0], rows[k][1]
        ax = dense_kernels._mv(A, xs[k])
        for j in range(len(own)):
            rr[own[j]] += ax[j]
        v_scale = max(v_scale, newton_kernel._max_abs(xs[k]))
    return rr, v_scale


def _forces(rows, lam, normals, tangentials):
    """semismooth._Piece.forces: the contact force on each card split into its normal
    and tangential parts, into ``normals`` and ``tangentials``."""
    for k in range(len(rows)):
        own, A, D, normal_D, cols = rows[k]
        full = dense_kernels._mv(D.T, lam[own]).reshape((-1, 2))
        normals[k] = dense_kernels._mv(normal_D.T, lam[own]).reshape((-1, 2))
        tangentials[k] = kernels._difference(full, normals[k])


def _newton_step(gbsv, rows, lins_r, lins_ab, rr, soft, at, compliance, xs):
    """joint_solve._newton_step: the cards' velocities (``xs``, in place) and the
    multipliers' update through the Schur complement; (ok, dlam, |diag H|)."""
    n_rows = len(at)
    H = np.zeros((n_rows, n_rows))
    rhs = np.empty(n_rows)       # -rr, by a loop (as _rates)
    for j in range(n_rows):
        rhs[j] = -rr[j]
    subs = [np.zeros((0, 0)) for _ in range(len(rows))]
    for k in range(len(rows)):
        own, A, D, normal_D, cols = rows[k]
        s, ok = dense_kernels._back_substitute(gbsv, lins_ab[k], lins_r[k], cols)
        if not ok:
            return False, rhs, rhs
        subs[k] = s
        hk = dense_kernels._mm(A, s[1:].T)
        for a in range(len(own)):
            for b in range(len(own)):
                H[own[a], own[b]] += hk[a, b]
        a0 = dense_kernels._mv(A, s[0])
        for a in range(len(own)):
            rhs[own[a]] -= a0[a]
    diag = np.empty(n_rows)
    for j in range(n_rows):
        diag[j] = abs(H[j, j])
    top = diag.max() if n_rows else 0.0          # NaN where an entry is (as NumPy's)
    shift = compliance * max(top, 1e-300)
    for j in range(n_rows):
        H[j, j] += soft[at[j]] + shift
    dlam = np.linalg.solve(H, rhs) if n_rows else rhs
    for k in range(len(rows)):
        s = subs[k]
        step = dense_kernels._mv(s[1:].T, dlam[rows[k][0]])
        for i in range(xs.shape[1]):          # xs[k] + s[0] + step, a row of (K, 2N)
            xs[k, i] = xs[k, i] + s[0, i] + step[i]
    return True, dlam, diag


def _take(at, m, lam, lam_n, lam_t):
    """semismooth._State.take: keep the piece's multipliers ``lam``."""
    for j in range(len(at)):
        if at[j] >= m:
            lam_t[at[j] - m] = lam[j]
        else:
            lam_n[at[j]] = lam[j]


def _stiffness(at, m, diag, rho):
    """semismooth._stiffness into ``rho``: 1 / H_rr of each normal row, the mean of those
    elsewhere; whether there was one (else rho stays as it was)."""
    count = 0
    for j in range(len(at)):
        if at[j] < m:
            count += 1
    if count == 0:
        return False
    inv = np.empty(count)
    q = 0
    for j in range(len(at)):
        if at[j] < m:
            inv[q] = 1.0 / max(diag[j], 1e-300)
            q += 1
    mean = dense_kernels._pairwise_sum(inv) / count
    for i in range(rho.shape[0]):
        rho[i] = mean
    q = 0
    for j in range(len(at)):
        if at[j] < m:
            rho[at[j]] = inv[q]
            q += 1
    return True


def _iterate(gbsv, cards, beam, scales, tol_terms, tols, A_cat, D_cat, offsets, wheres, xs, c,
             soft, pinned, active, stick, slip, lam_n, lam_t, switches, friction,
             max_iterations, max_switches, cone_tolerance, compliance):
    """The iterations of :func:`debspring.semismooth.semismooth_solve` from the iterates
    ``xs`` (K, 2N) (updated in place) and the state arrays (in place): (outcome,
    iterations, the net forces f of the cards' last residuals, the normal and tangential
    contact forces on each card (N, 2)). ``tols[k]`` < 0: set from card k's first
    residual by ``tol_terms[k]`` (rtol, v_scale, floor)."""
    n_cards, m = len(xs), active.shape[0]
    rho, have_rho = np.zeros(m), False
    last, ratio = np.zeros(n_cards), np.zeros(n_cards)
    fs = [np.zeros((0, 2)) for _ in range(n_cards)]
    normals = [np.zeros((0, 2)) for _ in range(n_cards)]
    tangentials = [np.zeros((0, 2)) for _ in range(n_cards)]
    terms = [_card(k, cards, beam) for k in range(n_cards)]
    A_alls = [A_cat[offsets[k]:offsets[k + 1]] for k in range(n_cards)]
    D_alls = [D_cat[offsets[k]:offsets[k + 1]] for k in range(n_cards)]
    at, partner, friction_of = active_set_kernel._piece(active, stick, slip, friction, m)
    rows = [active_set_kernel._piece_rows(wheres[k], A_alls[k], D_alls[k], at, partner,
                                          friction_of, terms[k][1][19], terms[k][1][20],
                                          terms[k][1][21]) for k in range(n_cards)]
    for it in range(max_iterations + 1):
        moved = active_set_kernel._decide(_rates(xs, A_alls, wheres, c), soft, rho, have_rho,
                                          friction, pinned, active, stick, slip, lam_n, lam_t,
                                          switches, max_switches, cone_tolerance)
        if it == 0 or moved:
            at, partner, friction_of = active_set_kernel._piece(active, stick, slip, friction, m)
            rows = [active_set_kernel._piece_rows(wheres[k], A_alls[k], D_alls[k], at,
                                                  partner, friction_of, terms[k][1][19],
                                                  terms[k][1][20], terms[k][1][21])
                    for k in range(n_cards)]
        lam = np.empty(len(at))
        for j in range(len(at)):
            lam[j] = lam_t[at[j] - m] if at[j] >= m else lam_n[at[j]]
        finite, done, lins_r, lins_ab = _linearise(rows, lam, xs, terms, scales, tols,
                                                   tol_terms, ratio, fs)
        if not finite:
            return FAILED, it, fs, normals, tangentials
        rr, v_scale = _row_residual(rows, at, lam, soft, c, xs)
        stalled = it >= 2
        for k in range(n_cards):
            stalled = stalled and ratio[k] <= 100.0 and ratio[k] > STAGNATION * last[k]
        for k in range(n_cards):
            last[k] = ratio[k]
        worst = newton_kernel._max_abs(rr)
        if not moved and (done or stalled) and worst <= 1e-9 * max(v_scale, 1e-6):
            _forces(rows, lam, normals, tangentials)
            return CONVERGED, it, fs, normals, tangentials
        if it == max_iterations:
            return FAILED, it, fs, normals, tangentials
        ok, dlam, diag = _newton_step(gbsv, rows, lins_r, lins_ab, rr, soft, at, compliance, xs)
        if not ok:
            return FAILED, it, fs, normals, tangentials
        for j in range(len(at)):                # lam + dlam, in place
            lam[j] = lam[j] + dlam[j]
        _take(at, m, lam, lam_n, lam_t)
        have_rho = _stiffness(at, m, diag, rho) or have_rho
    return FAILED, max_iterations, fs, normals, tangentials


def available() -> bool:
    """Whether the compiled iterations are in use (those of :mod:`.newton_kernel`)."""
    return ENABLED and newton_kernel.available()


#: Off: every semismooth solve runs the Python iterations (the reference).
ENABLED = True

if newton_kernel._COMPILED:
    _nb = kernels.numba
    _card = _nb.njit(cache=True)(_card)
    _rates = _nb.njit(cache=True)(_rates)
    _linearise = _nb.njit(cache=True)(_linearise)
    _row_residual = _nb.njit(cache=True)(_row_residual)
    _forces = _nb.njit(cache=True)(_forces)
    _newton_step = _nb.njit(cache=True)(_newton_step)
    _take = _nb.njit(cache=True)(_take)
    _stiffness = _nb.njit(cache=True)(_stiffness)
    _iterate = _nb.njit(cache=True)(_iterate)


def _stack(problems: list) -> tuple | None:
    """The cards' compiled-residual terms (``_kernel_terms`` of :func:`newton_kernel.bind`)
    stacked into arrays, one leading index per card, padded where their lengths differ
    (held and Coulomb nodes, force terms), and the beam's constants; None where a card has
    none or the cards are not of one beam."""
    terms = [p.__dict__.get("_kernel_terms") for p in problems]
    if any(t is None for t in terms) or any(p.system.beam is not problems[0].system.beam
                                            for p in problems):
        return None
    K = len(problems)
    a0 = terms[0][1]
    n = a0[1].shape[0]
    modes = np.array([t[1][0] for t in terms], np.int64)
    nodes = np.stack([np.stack([t[1][1], t[1][2], t[1][18], t[1][24], t[1][25], t[1][26]])
                      for t in terms])
    scal = np.array([[t[1][i] for i in (3, 11, 12, 13, 14, 15, 16, 19)] for t in terms], float)
    ub0s = np.zeros((K, max(n - 2, 0)))
    held, s_held = np.zeros((K, n), np.int64), np.zeros((K, n, 2, 2))
    coulomb, c_blocks = np.zeros((K, n), np.int64), np.zeros((K, n, 2, 2))
    n_held, n_coulomb = np.zeros(K, np.int64), np.zeros(K, np.int64)
    T = max(len(t[0][0]) for t in terms)
    codes, n_terms = np.zeros((K, T), np.int64), np.zeros(K, np.int64)
    scalars, nodal = np.zeros((K, T, 2)), np.zeros((K, T, n, 2, 3))
    blocks, hands = np.zeros((K, T, n, 2, 4)), np.zeros((K, 10))
    for k, (ext, args) in enumerate(terms):
        if len(args[10]):
            ub0s[k] = args[10]
        h, cb = len(args[20]), len(args[22])
        held[k, :h], s_held[k, :h], n_held[k] = args[20], args[21], h
        coulomb[k, :cb], c_blocks[k, :cb], n_coulomb[k] = args[22], args[23], cb
        t = len(ext[0])
        codes[k, :t], scalars[k, :t], nodal[k, :t], blocks[k, :t] = ext[0], ext[1], ext[2], ext[3]
        hands[k], n_terms[k] = ext[4], t
    cards = (modes, nodes, scal, ub0s, held, s_held, n_held, coulomb, c_blocks, n_coulomb,
             codes, n_terms, scalars, nodal, blocks, hands)
    beam = (a0[4], a0[5], float(a0[6]), float(a0[7]), a0[8], int(a0[9]), a0[17])
    return cards, beam


def iterate(problems: dict, cards: list[int], rates, state, x: dict, tol: dict,
            friction: float, pinned, max_iterations: int, max_switches: int,
            cone_tolerance: float, compliance: float):
    """Run the iterations compiled: (converged, iterations, normal and tangential contact
    forces by card), with ``x`` and the ``state`` arrays updated and each problem's last
    residual kept (as the Python loop leaves them); None where a card's residual is not
    compiled (the caller runs the Python loop)."""
    if not available():
        return None
    stacked = _stack([problems[k] for k in cards])
    if stacked is None:
        return None
    per_card, beam = stacked
    A = [rates.cards[k][2] for k in cards]
    offsets = np.concatenate([[0], np.cumsum([len(a) for a in A])]).astype(np.int64)
    xs = np.stack([np.asarray(x[k], float) for k in cards])
    out = _iterate(newton_kernel._GBSV, per_card, beam,
                   np.stack([problems[k].scale for k in cards]),
                   np.array([problems[k].tolerance_terms for k in cards], float),
                   np.array([tol.get(k, -1.0) for k in cards]),
                   np.concatenate(A), np.concatenate([rates.cards[k][3] for k in cards]),
                   offsets, np.stack([np.asarray(rates.cards[k][1], np.int64) for k in cards]),
                   xs, rates.c, rates.soft, np.asarray(pinned, np.bool_), state.active,
                   state.stick, state.slip, state.lam_n, state.lam_t, state.switches,
                   float(friction), max_iterations, max_switches, cone_tolerance, compliance)
    outcome, iterations, fs, normals, tangentials = out
    for i, k in enumerate(cards):
        x[k] = xs[i].copy()
        problems[k]._last["x"], problems[k]._last["f"] = x[k], fs[i]
    if outcome != CONVERGED:
        return False, iterations, {}, {}
    return True, iterations, {k: normals[i] for i, k in enumerate(cards)}, \
        {k: tangentials[i] for i, k in enumerate(cards)}
