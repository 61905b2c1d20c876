"""The set-up of the semismooth solve, compiled, and the whole solve in one compiled call.

:func:`debspring.semismooth.semismooth_solve` built its candidate rows (a normal and a
tangential row per contact on each card: :class:`debspring.semismooth._Rates`, through
:class:`debspring.contact_rows._RowPattern`), their targets and softness
(:func:`debspring.joint_solve._row_targets`, :func:`debspring.joint_solve._row_softness`),
the start of the active set and the warm cards' cold tolerances in Python, some 0.4 ms a
solve around arrays of a few contacts, three times the compiled iterations' own work.
Here they are computed with the same arithmetic, operation for operation (the rows'
matrices, targets and softness to the bit), and :func:`_solve` runs them and the
iterations of :func:`debspring.semismooth_kernel._iterate` in one call; for one card or
two (:func:`_solve_pair`) the stacking of the cards' terms too, the 80 us of NumPy calls
of :func:`debspring.semismooth_kernel._stack`. The Python set-up stays the reference
(``semismooth_kernel.ENABLED = False`` runs it with the Python iterations);
``tests/test_semismooth_setup_kernel.py`` checks the two.
"""

from __future__ import annotations

import numpy as np

from . import kernels, newton_kernel, semismooth_kernel


def _card_rows(a, node, b, segment, weight, normal, ids, n_nodes, beta_ends):
    """Every candidate row (a normal row along n per contact, then a tangential one along
    tau = (-n_y, n_x)) on each card ``ids[k]`` (semismooth._Rates): the rows' directions
    e (2m, 2), the matrices D of all cards end to end (rows of card k from
    ``offsets[k]``), A = beta_end D, and each card's row of each candidate (-1: none).
    D is +e at node i where the card is a, -(1 - t) e and -t e at j, j + 1 where it is b
    (contact_rows._RowPattern.matrix, in its order of operations)."""
    m, n_cards, ndof = a.shape[0], ids.shape[0], 2 * n_nodes
    e = np.empty((2 * m, 2))
    for i in range(m):
        e[i, 0], e[i, 1] = normal[i, 0], normal[i, 1]
        e[m + i, 0], e[m + i, 1] = -normal[i, 1], normal[i, 0]
    wheres = np.full((n_cards, 2 * m), -1, np.int64)
    offsets = np.zeros(n_cards + 1, np.int64)
    for k in range(n_cards):
        q = 0
        for r in range(2 * m):
            c = r if r < m else r - m
            if a[c] == ids[k] or b[c] == ids[k]:
                wheres[k, r] = q
                q += 1
        offsets[k + 1] = offsets[k] + q
    D = np.zeros((offsets[n_cards], ndof))
    A = np.empty((offsets[n_cards], ndof))
    for k in range(n_cards):
        for r in range(2 * m):
            if wheres[k, r] < 0:
                continue
            j, c = offsets[k] + wheres[k, r], (r if r < m else r - m)
            if a[c] == ids[k]:
                for d in range(2):
                    D[j, 2 * node[c] + d] += e[r, d]
            if b[c] == ids[k]:
                w, s = weight[c], segment[c]
                for d in range(2):
                    D[j, 2 * s + d] -= (1.0 - w) * e[r, d]
                for d in range(2):
                    D[j, 2 * s + 2 + d] -= w * e[r, d]
        for j in range(offsets[k], offsets[k + 1]):
            for i in range(ndof):
                A[j, i] = beta_ends[k] * D[j, i]
    return e, D, A, offsets, wheres


def _field(card, ids, fixed_ids):
    """Where the positions of deck card ``card`` are: (0, k) the moving card ids[k],
    (1, f) the card at rest fixed_ids[f], (-1, 0) none (it counts as x = 0)."""
    for k in range(ids.shape[0]):
        if ids[k] == card:
            return 0, k
    for f in range(fixed_ids.shape[0]):
        if fixed_ids[f] == card:
            return 1, f
    return -1, 0


def _relative(e, a, node, b, segment, weight, ids, fixed_ids, moving_q, fixed_q):
    """contact_rows._relative of the candidate rows (2m,): e_r . (x_a[i] - (1 - t) x_b[j]
    - t x_b[j + 1]), x the moving cards' ``moving_q`` (K, N, 2) and the cards at rest's
    ``fixed_q`` (F, N, 2)."""
    m = a.shape[0]
    diff = np.empty((m, 2))
    for c in range(m):
        ka, ia = _field(a[c], ids, fixed_ids)
        kb, ib = _field(b[c], ids, fixed_ids)
        t = weight[c]
        for d in range(2):
            xa = xj = xj1 = 0.0
            if ka == 0:
                xa = moving_q[ia, node[c], d]
            elif ka == 1:
                xa = fixed_q[ia, node[c], d]
            if kb == 0:
                xj, xj1 = moving_q[ib, segment[c], d], moving_q[ib, segment[c] + 1, d]
            elif kb == 1:
                xj, xj1 = fixed_q[ib, segment[c], d], fixed_q[ib, segment[c] + 1, d]
            diff[c, d] = xa - ((1.0 - t) * xj + t * xj1)
    out = np.empty(2 * m)
    for r in range(2 * m):
        c = r if r < m else r - m
        out[r] = e[r, 0] * diff[c, 0] + e[r, 1] * diff[c, 1]
    return out


def _targets(e, a, node, b, segment, weight, ids, fixed_ids, q0, q_end_base, fixed_q,
             thickness, share, h):
    """joint_solve._row_targets of the candidate rows: c (2m,), m/s, the gap closing at
    ``thickness`` (``share`` of a deep start's depth) along n, the start's relative
    position kept along tau."""
    m = a.shape[0]
    start = _relative(e, a, node, b, segment, weight, ids, fixed_ids, q0, fixed_q)
    end = _relative(e, a, node, b, segment, weight, ids, fixed_ids, q_end_base, fixed_q)
    c = np.empty(2 * m)
    for r in range(2 * m):
        value = start[r]
        if r < m:
            value = thickness
            if share < 1.0:
                v = start[r] + share * (thickness - start[r])
                if v < thickness or np.isnan(v):          # np.minimum: NaN goes through
                    value = v
        c[r] = (value - end[r]) / h
    return c


def _softness(a, b, ids, beta_ends, compliance, h):
    """joint_solve._row_softness of the candidate rows (2m,): compliance / (beta_end h)
    of the row's moving side, a's, or b's where a is at rest (inf, as NumPy's, where
    neither moves)."""
    m = a.shape[0]
    soft = np.empty(2 * m)
    for c in range(m):
        beta_a, beta_b, a_moves = 0.0, 0.0, False
        for k in range(ids.shape[0]):
            if ids[k] == a[c]:
                beta_a, a_moves = beta_ends[k], True
            if ids[k] == b[c]:
                beta_b = beta_ends[k]
        den = (beta_a if a_moves else beta_b) * h
        s = compliance / den if den != 0.0 else (np.inf if compliance > 0.0 else np.nan)
        soft[c], soft[m + c] = s, s
    return soft


def _start_state(active_in, pinned, stick_in, slip_in, force_n, force_t, friction):
    """The state semismooth_solve starts from (its :class:`debspring.semismooth._State`):
    active (the active contacts and the pinned), stick, slip, lam_n, lam_t, switches."""
    m = active_in.shape[0]
    active, stick = np.empty(m, np.bool_), np.empty(m, np.bool_)
    lam_n, lam_t = np.zeros(m), np.zeros(m)
    for i in range(m):
        active[i] = active_in[i] or pinned[i]
        stick[i] = stick_in[i] and active_in[i] and friction > 0.0
        if active_in[i]:
            f = force_n[i]
            lam_n[i] = f if (f >= 0.0 or np.isnan(f)) else 0.0      # np.maximum(f, 0)
            if stick_in[i]:
                lam_t[i] = force_t[i]
    return active, stick, slip_in.copy(), lam_n, lam_t, np.zeros(m, np.int64)


def _cold_tolerances(cards, beam, scales, tol_terms, warm, extras, has_extra):
    """StepProblem.cold_tolerance of each warm card (-1 elsewhere: the iterations set it
    from the card's first residual): rtol max(v_scale, |scale r(x0)|) + floor, r under
    the card's extra force at the call, x0 = v_hat."""
    n_cards = scales.shape[0]
    tols = np.full(n_cards, -1.0)
    for k in range(n_cards):
        if not warm[k]:
            continue
        ext, args = semismooth_kernel._card(k, cards, beam)
        extra = extras[k] if has_extra[k] else np.zeros((0, 2))
        r = newton_kernel._evaluate(args[18].copy().reshape(-1), newton_kernel._NO_JACOBIAN,
                                   ext, args, extra)[0]
        kick = newton_kernel._norm(r, scales[k])
        rtol, v_scale, floor = tol_terms[k]
        tols[k] = rtol * (kick if kick > v_scale else v_scale) + floor   # Python's max
    return tols


def _solve(gbsv, cards, beam, scales, tol_terms, warm, extras, has_extra, xs, ids, beta_ends,
           contacts, active_in, pinned, fixed_ids, fixed_q, friction, thickness, share,
           compliance, h, limits):
    """semismooth_solve from its set-up to its result in one call: (outcome, iterations,
    the net forces f (K, N, 2), N, of the cards' last residuals and which cards have one,
    the normal and tangential contact forces (K, N, 2), N, active, stick, slip, force_n,
    force_t (m,), N); ``xs`` (K, 2N), m/s, are updated in place. ``contacts``: (a, node,
    b, segment, weight, normal, stick, slip, force_n, force_t) of the candidates;
    ``limits``: (max_iterations, max_switches, cone_tolerance, regularisation)."""
    a, node, b, segment, weight, normal, stick_in, slip_in, force_n, force_t = contacts
    max_iterations, max_switches, cone_tolerance, regularisation = limits
    n_nodes = scales.shape[1] // 2
    tols = _cold_tolerances(cards, beam, scales, tol_terms, warm, extras, has_extra)
    e, D, A, offsets, wheres = _card_rows(a, node, b, segment, weight, normal, ids, n_nodes,
                                          beta_ends)
    nodes = cards[1]
    c = _targets(e, a, node, b, segment, weight, ids, fixed_ids, nodes[:, 0], nodes[:, 1],
                 fixed_q, thickness, share, h)
    soft = _softness(a, b, ids, beta_ends, compliance, h)
    active, stick, slip, lam_n, lam_t, switches = _start_state(active_in, pinned, stick_in,
                                                               slip_in, force_n, force_t,
                                                               friction)
    outcome, iterations, fs, normals, tangentials = semismooth_kernel._iterate(
        gbsv, cards, beam, scales, tol_terms, tols, A, D, offsets, wheres, xs, c, soft, pinned,
        active, stick, slip, lam_n, lam_t, switches, friction, max_iterations, max_switches,
        cone_tolerance, regularisation)
    n_cards = xs.shape[0]
    f_out, n_out, t_out = (np.zeros((n_cards, n_nodes, 2)), np.zeros((n_cards, n_nodes, 2)),
                           np.zeros((n_cards, n_nodes, 2)))
    f_set = np.zeros(n_cards, np.bool_)
    for k in range(n_cards):
        if fs[k].shape[0]:
            _fill(f_out[k], fs[k])
            f_set[k] = True
        if normals[k].shape[0]:
            _fill(n_out[k], normals[k])
            _fill(t_out[k], tangentials[k])
    m = active.shape[0]
    out_n, out_t = np.zeros(m), np.zeros(m)
    for i in range(m):
        if active[i]:
            out_n[i] = lam_n[i]
            if stick[i]:
                out_t[i] = lam_t[i]
    return (outcome, iterations, f_out, f_set, n_out, t_out, active, stick, slip, out_n,
            out_t)



def _fill(dst, src):
    """dst[...] = src of two C-ordered arrays of one shape, entry by entry: a loop, where
    numba compiles an array assignment to long broadcasting code (and its error text)."""
    flat, values = dst.reshape(dst.size), src.reshape(src.size)
    for i in range(values.shape[0]):
        flat[i] = values[i]


def _put(k, ext, args, cards):
    """Card k's terms (``ext``, ``args``) into the stacked arrays ``cards`` (its row of
    semismooth_kernel._stack)."""
    (modes, nodes, scal, ub0s, held, s_held, n_held, coulomb, c_blocks, n_coulomb,
     codes, n_terms, scalars, nodal, blocks, hands) = cards
    modes[k] = args[0]
    _fill(nodes[k, 0], args[1])
    _fill(nodes[k, 1], args[2])
    _fill(nodes[k, 2], args[18])
    _fill(nodes[k, 3], args[24])
    _fill(nodes[k, 4], args[25])
    _fill(nodes[k, 5], args[26])
    scal[k, 0], scal[k, 1], scal[k, 2], scal[k, 3] = args[3], args[11], args[12], args[13]
    scal[k, 4], scal[k, 5], scal[k, 6], scal[k, 7] = args[14], args[15], args[16], args[19]
    if args[10].shape[0]:
        _fill(ub0s[k], args[10])
    h, cb, t = args[20].shape[0], args[22].shape[0], ext[0].shape[0]
    _fill(held[k, :h], args[20])
    _fill(s_held[k, :h], args[21])
    _fill(coulomb[k, :cb], args[22])
    _fill(c_blocks[k, :cb], args[23])
    _fill(codes[k, :t], ext[0])
    _fill(scalars[k, :t], ext[1])
    _fill(nodal[k, :t], ext[2])
    _fill(blocks[k, :t], ext[3])
    _fill(hands[k], ext[4])
    n_held[k], n_coulomb[k], n_terms[k] = h, cb, t


def _stack_pair(first, second, n_cards):
    """semismooth_kernel._stack of one card's terms ``first`` (``second`` unread) or of
    two: the same arrays, built here rather than by some twenty NumPy calls."""
    a0 = first[1]
    n, K = a0[1].shape[0], n_cards
    T = first[0][0].shape[0]
    if K == 2:
        T = max(T, second[0][0].shape[0])
    cards = (np.zeros(K, np.int64), np.zeros((K, 6, n, 2)), np.zeros((K, 8)),
             np.zeros((K, max(n - 2, 0))), np.zeros((K, n), np.int64), np.zeros((K, n, 2, 2)),
             np.zeros(K, np.int64), np.zeros((K, n), np.int64), np.zeros((K, n, 2, 2)),
             np.zeros(K, np.int64), np.zeros((K, T), np.int64), np.zeros(K, np.int64),
             np.zeros((K, T, 2)), np.zeros((K, T, n, 2, 3)), np.zeros((K, T, n, 2, 4)),
             np.zeros((K, 10)))
    for k in range(K):      # k not a literal: one compiled _put, not one per card index
        terms = first if k == 0 else second
        _put(k, terms[0], terms[1], cards)
    return cards, (a0[4], a0[5], float(a0[6]), float(a0[7]), a0[8], int(a0[9]), a0[17])


def _solve_pair(gbsv, first, second, n_cards, *rest):
    """:func:`_solve` of one card or two from their terms as :func:`newton_kernel.bind`
    keeps them (``first``, ``second``): the stacking in the call too."""
    cards, beam = _stack_pair(first, second, n_cards)
    return _solve(gbsv, cards, beam, *rest)

#: Off: a solve of one card or two stacks its cards' terms in Python too
#: (semismooth_kernel._stack, as a solve of three cards or more does).
PAIRS = True

if kernels.COMPILED and newton_kernel._COMPILED:
    kernels.compile_all(globals(), ("_card_rows", "_field", "_relative", "_targets",
        "_softness", "_start_state", "_cold_tolerances", "_fill", "_solve", "_put",
        "_stack_pair", "_solve_pair"))


def _fixed(contacts, problems: dict, fixed: dict, n_nodes: int) -> tuple | None:
    """The cards at rest that the contacts name (deck indices (F,)) and their positions
    (F, N, 2); None where one is not of the moving cards' N nodes."""
    named = [k for k in set(contacts.a.tolist()) | set(contacts.b.tolist())
             if k in fixed and k not in problems]
    if not named:
        return np.zeros(0, np.int64), np.zeros((0, n_nodes, 2))
    q = [np.asarray(fixed[k], float) for k in named]
    if any(p.shape != (n_nodes, 2) for p in q):
        return None
    return np.array(named, np.int64), np.stack(q)


def solve(problems: dict, contacts, friction: float, thickness: float, compliance: float,
          active, x: dict, start: dict, fixed: dict, share: float, pinned, limits: tuple):
    """:func:`debspring.semismooth.semismooth_solve`'s solve in one compiled call, from the
    start iterates ``x`` (by card, updated): (converged, iterations, active, stick, slip,
    force_n, force_t, normal and tangential forces by card); each problem keeps its last
    residual's force, and where converged the contact force as its extra force (as the
    Python solve leaves them). None where it does not apply (numba absent, a card without
    a compiled residual, cards of several beams): the caller runs the Python solve."""
    if not semismooth_kernel.available():
        return None
    cards = sorted(problems)
    terms = [problems[k].__dict__.get("_kernel_terms") for k in cards]
    if any(t is None for t in terms) or any(problems[k].system.beam is not
                                            problems[cards[0]].system.beam for k in cards):
        return None
    n_nodes = terms[0][1][1].shape[0]
    rest = _fixed(contacts, problems, fixed, n_nodes)
    if rest is None:
        return None
    extras = np.zeros((len(cards), n_nodes, 2))
    has_extra = np.zeros(len(cards), np.bool_)
    for i, k in enumerate(cards):
        if k in start and problems[k].extra is not None:
            extras[i], has_extra[i] = problems[k].extra, True
    xs = np.stack([np.asarray(x[k], float) for k in cards])
    co = contacts
    args = (np.stack([problems[k].scale for k in cards]),
            np.array([problems[k].tolerance_terms for k in cards], float),
            np.array([k in start for k in cards], np.bool_), extras, has_extra, xs,
            np.array(cards, np.int64),
            np.array([problems[k].stencil.beta_end for k in cards], float),
            (co.a, co.node, co.b, co.segment, co.weight, co.normal, co.stick, co.slip,
             co.force_n, co.force_t), np.asarray(active, np.bool_),
            np.asarray(pinned, np.bool_), rest[0], rest[1], float(friction), float(thickness),
            float(share), float(compliance), float(problems[cards[0]].dt), limits)
    if PAIRS and len(cards) <= 2:         # the stacking in the compiled call too
        out = _solve_pair(newton_kernel._GBSV, terms[0], terms[-1], len(cards), *args)
    else:
        out = _solve(newton_kernel._GBSV, *semismooth_kernel._stack([problems[k] for k in cards]),
                     *args)
    outcome, iterations, fs, f_set, normals, tangentials = out[:6]
    for i, k in enumerate(cards):
        x[k] = xs[i].copy()
        problems[k]._last["x"] = x[k]
        problems[k]._last["f"] = fs[i] if f_set[i] else np.zeros((0, 2))
    if outcome != semismooth_kernel.CONVERGED:
        return False, iterations
    normal = {k: normals[i] for i, k in enumerate(cards)}
    tangential = {k: tangentials[i] for i, k in enumerate(cards)}
    for k in cards:
        problems[k].extra = normal[k] + tangential[k]
    return (True, iterations) + tuple(out[6:]) + (normal, tangential)
