"""Compiled element kernels: the same stretching and bending terms as
:mod:`debspring.energies`, one loop over elements, compiled by numba when it is installed.

NumPy pays about a microsecond per array operation, and the bending Hessian takes a few
dozen of them, which at 51 nodes costs more than the arithmetic. A compiled loop does
the same arithmetic (the formulas and citations are in :mod:`debspring.energies`, the
reference implementation the tests compare these kernels against to round-off) in a few
microseconds. Without numba, or with ``DEBSPRING_KERNELS=numpy``, the NumPy reference
is used instead. The contact kernels are in :mod:`debspring.contact_kernels` and the
Kelvin-Voigt dashpot kernels in :mod:`debspring.dashpot_kernels`, under the same switch.
"""

from __future__ import annotations

import os

import numpy as np

from . import energies

try:  # optional: the "fast" extra
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None

#: True when the compiled kernels are in use.
COMPILED = numba is not None and os.environ.get("DEBSPRING_KERNELS", "") != "numpy"
_MEASURE_CODES = {"tangent": 0, "angle": 1, "sine": 2}


def compile_all(namespace: dict, names) -> None:
    """Compile the functions ``names`` of a module's ``namespace`` in place with numba
    (cached on disk), in the order given: a helper before the functions that call it, so
    that they resolve it as a compiled function. Only where :data:`COMPILED`."""
    for name in names:
        namespace[name] = numba.njit(cache=True)(namespace[name])


def _edge_block(out, e, xx, xy, yx, yy):
    """out[e] = [[M, -M], [-M, M]] for the 2x2 block M = [[xx, xy], [yx, yy]]: the 4x4
    matrix of an edge term that depends on its two nodes' difference only."""
    for a in range(2):
        for b in range(2):
            sign = 1.0 if a == b else -1.0
            out[e, 2 * a, 2 * b] = sign * xx
            out[e, 2 * a, 2 * b + 1] = sign * xy
            out[e, 2 * a + 1, 2 * b] = sign * yx
            out[e, 2 * a + 1, 2 * b + 1] = sign * yy


def _stretch_loop(edges, rest, EA, hessian, energy, grad, hess):
    for e in range(edges.shape[0]):
        x, y = edges[e, 0], edges[e, 1]
        length = np.sqrt(x * x + y * y)
        strain = length / rest[e] - 1.0
        energy[e] = 0.5 * EA * rest[e] * strain * strain
        tx, ty = x / length, y / length
        tension = EA * strain
        grad[e, 0] = -tension * tx
        grad[e, 1] = -tension * ty
        grad[e, 2] = tension * tx
        grad[e, 3] = tension * ty
        if hessian:
            c_geo = tension / length
            c_tt = EA / rest[e] - c_geo
            hxx = c_tt * tx * tx + c_geo
            hxy = c_tt * tx * ty
            hyy = c_tt * ty * ty + c_geo
            _edge_block(hess, e, hxx, hxy, hxy, hyy)


def _measure(phi, measure):
    """kappa(phi) and its first two derivatives: :func:`debspring.energies.curvature_of_angle`
    (0: "tangent", 1: "angle", 2: "sine")."""
    if measure == 0:
        kappa = 2.0 * np.tan(0.5 * phi)
        dk = 1.0 + 0.25 * kappa * kappa
        return kappa, dk, 0.5 * kappa * dk
    if measure == 1:
        return phi, 1.0, 0.0
    return 2.0 * np.sin(0.5 * phi), np.cos(0.5 * phi), -0.5 * np.sin(0.5 * phi)


def _bend_loop(edges, lv, EI, natural, measure, hessian, energy, grad, hess):
    c1 = (-1.0, 1.0, 0.0)
    c2 = (0.0, -1.0, 1.0)
    dphi = np.empty(6)
    for e in range(edges.shape[0] - 1):
        x1, y1, x2, y2 = edges[e, 0], edges[e, 1], edges[e + 1, 0], edges[e + 1, 1]
        r1, r2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
        phi = np.arctan2(x1 * y2 - y1 * x2, x1 * x2 + y1 * y2)
        kappa, dk, ddk = _measure(phi, measure)
        k = EI / lv[e]
        mismatch = kappa - natural[e]
        energy[e] = 0.5 * k * mismatch * mismatch
        dE = k * mismatch * dk
        dphi[0], dphi[1] = -y1 / r1, x1 / r1
        dphi[4], dphi[5] = -y2 / r2, x2 / r2
        dphi[2], dphi[3] = -dphi[0] - dphi[4], -dphi[1] - dphi[5]
        for i in range(6):
            grad[e, i] = dE * dphi[i]
        if hessian:
            ddE = k * (dk * dk + mismatch * ddk)
            q1, q2 = dE / (r1 * r1), dE / (r2 * r2)
            # dE * [kron(P2, H(e2)) - kron(P1, H(e1))], H = [[a, b], [b, -a]] of atan2
            a1, b1 = -2.0 * x1 * y1 * q1, (x1 * x1 - y1 * y1) * q1
            a2, b2 = 2.0 * x2 * y2 * q2, (y2 * y2 - x2 * x2) * q2
            for i in range(3):
                for j in range(3):
                    p1, p2 = c1[i] * c1[j], c2[i] * c2[j]
                    a = p1 * a1 + p2 * a2
                    b = p1 * b1 + p2 * b2
                    hess[e, 2 * i, 2 * j] = a + ddE * dphi[2 * i] * dphi[2 * j]
                    hess[e, 2 * i, 2 * j + 1] = b + ddE * dphi[2 * i] * dphi[2 * j + 1]
                    hess[e, 2 * i + 1, 2 * j] = b + ddE * dphi[2 * i + 1] * dphi[2 * j]
                    hess[e, 2 * i + 1, 2 * j + 1] = -a + ddE * dphi[2 * i + 1] * dphi[2 * j + 1]


def _gradient_loop(u0, u1, gm, g1, hm, d, k, hessian, tiny, force, jac):
    m = 2 * k
    ad = np.empty(m)
    dc = np.empty(m)
    for e in range(d.shape[0]):
        for a in range(2):
            mean = 0.0
            for n in range(k):
                mean += d[e, 2 * n + a]
            mean /= k
            for n in range(k):
                ad[2 * n + a] = d[e, 2 * n + a] - mean
        dad = 0.0
        gd = 0.0
        for i in range(m):
            dad += d[e, i] * ad[i]
            gd += gm[e, i] * d[e, i]
        num = u1[e] - u0[e] - gd
        active = abs(num) > tiny * (abs(u0[e]) + abs(u1[e])) and dad > 0.0
        c = num / dad if active else 0.0
        for i in range(m):
            force[e, i] = gm[e, i] + c * ad[i]
        if hessian:
            for i in range(m):
                hd = 0.0
                for j in range(m):
                    hd += hm[e, i, j] * d[e, j]
                dc[i] = (g1[e, i] - gm[e, i] - 0.5 * hd - 2.0 * c * ad[i]) / dad if active else 0.0
            for i in range(m):
                for j in range(m):
                    centering = (1.0 if i == j else 0.0) - (1.0 / k if i % 2 == j % 2 else 0.0)
                    jac[e, i, j] = 0.5 * hm[e, i, j] + c * centering + ad[i] * dc[j]


def _mid_edge_force(force, jac, e, e0, e1, coef, w, hessian):
    """The edge terms of both invariant stretching forces: force[e] = coef e_mid on the
    edge's two nodes (minus, plus), e_mid = (e0 + e1) / 2, and with ``hessian`` jac[e] the
    blocks of d/de1 = coef / 2 I + w e_mid e1^T."""
    mx, my = 0.5 * (e0[e, 0] + e1[e, 0]), 0.5 * (e0[e, 1] + e1[e, 1])
    force[e, 0] = -coef * mx
    force[e, 1] = -coef * my
    force[e, 2] = coef * mx
    force[e, 3] = coef * my
    if hessian:
        half = 0.5 * coef
        _edge_block(jac, e, half + w * mx * e1[e, 0], w * mx * e1[e, 1],
                    w * my * e1[e, 0], half + w * my * e1[e, 1])


def _stretch_invariant_loop(e0, e1, rest, EA, hessian, energy, force, jac):
    """The stretching discrete gradient of :func:`debspring.discrete_gradient.stretch_discrete_gradient`
    (the formulas are there), its Jacobian d/dq1 and the energies at q1."""
    for e in range(e0.shape[0]):
        l0 = rest[e]
        len0 = np.sqrt(e0[e, 0] * e0[e, 0] + e0[e, 1] * e0[e, 1])
        len1 = np.sqrt(e1[e, 0] * e1[e, 0] + e1[e, 1] * e1[e, 1])
        lam0, lam1 = len0 / l0, len1 / l0
        total = lam0 + lam1
        energy[e] = 0.5 * EA * l0 * (lam1 - 1.0) * (lam1 - 1.0)
        coef = EA * (total - 2.0) / (l0 * total)
        _mid_edge_force(force, jac, e, e0, e1, coef,
                        2.0 * EA / (l0 * l0 * total * total * len1), hessian)


def _stretch_end_loop(e0, e1, rest, EA, hessian, energy, force, jac):
    """The stretching forces of :mod:`debspring.invariant_euler` (the formulas are there):
    the tension at e1 along the mid edge, its Jacobian d/dq1 and the energies at e1."""
    for e in range(e0.shape[0]):
        l0 = rest[e]
        len1 = np.sqrt(e1[e, 0] * e1[e, 0] + e1[e, 1] * e1[e, 1])
        strain = len1 / l0 - 1.0
        energy[e] = 0.5 * EA * l0 * strain * strain
        _mid_edge_force(force, jac, e, e0, e1, EA * strain / len1, EA / (len1 * len1 * len1),
                        hessian)


def _differences(q, out):
    """out[e] = q[e + 1] - q[e] (E, 2): a chain's edge vectors, q[1:] - q[:-1]."""
    for e in range(out.shape[0]):
        for a in range(2):
            out[e, a] = q[e + 1, a] - q[e, a]


def _mean(a, b):
    """0.5 (a + b) of (N, 2) arrays, by a loop: numba compiles an array expression to a
    long broadcasting loop, with its error text, that every caller links in and loads."""
    out = np.empty((a.shape[0], 2))
    for i in range(a.shape[0]):
        for d in range(2):
            out[i, d] = 0.5 * (a[i, d] + b[i, d])
    return out


def _difference(a, b):
    """a - b of (N, 2) arrays, by a loop (as :func:`_mean`)."""
    out = np.empty((a.shape[0], 2))
    for i in range(a.shape[0]):
        for d in range(2):
            out[i, d] = a[i, d] - b[i, d]
    return out


#: hessian=False for a compiled callee: np.bool_, not the literal False, for which numba
#: would compile (and every caller load) a second copy of the callee
_NO_HESSIAN = np.bool_(False)


def _midpoint_loop(q0, q1, rest, lv, EA, EI, natural, measure, us0, ub0, hessian, tiny,
                   fs, js, fb, jb):
    """Both element discrete gradients between q0 and q1 in one compiled call; returns the
    stretching and bending energies at q1 (``us0`` is not needed: the stretching form is
    closed)."""
    n = q0.shape[0]
    ne, nb = n - 1, n - 2
    nbh = nb if hessian else 0
    # loops into a few shared allocations, not array expressions: numba compiles each
    # expression and allocation to long code that every caller links in and loads
    chain = np.empty((4, n, 2))     # the midpoint positions, the edges of q0, q1 and qm
    qm, e0, e1, em = chain[0], chain[1, :ne], chain[2, :ne], chain[3, :ne]
    for i in range(n):
        for a in range(2):
            qm[i, a] = 0.5 * (q0[i, a] + q1[i, a])
    _differences(q0, e0)
    _differences(q1, e1)
    _differences(qm, em)
    energies = np.empty(ne + 2 * nb)  # us1 (at q1), the bending at qm, ub1 (at q1)
    us1, eb_m, ub1 = energies[:ne], energies[ne:ne + nb], energies[ne + nb:]
    rows = np.empty((3, nb, 6))       # the bending gradients at qm and q1, q1 - q0 by element
    gb_m, gb_1, db = rows[0], rows[1], rows[2]
    hb_m = np.empty((nbh, 6, 6))
    _stretch_invariant_loop(e0, e1, rest, EA, hessian, us1, fs, js)
    _bend_loop(em, lv, EI, natural, measure, hessian, eb_m, gb_m, hb_m)
    _bend_loop(e1, lv, EI, natural, measure, _NO_HESSIAN, ub1, gb_1, hb_m[:0])
    for e in range(nb):
        for j in range(6):
            db[e, j] = q1[e + j // 2, j % 2] - q0[e + j // 2, j % 2]
    _gradient_loop(ub0, ub1, gb_m, gb_1, hb_m, db, 3, hessian, tiny, fb, jb)
    return us1.sum(), ub1.sum()


def _drag_loop(v, c, force, dv):
    """Node-local quadratic drag and its velocity Jacobian; the formulas are at
    :class:`debspring.spring.QuadraticDrag`, whose NumPy form is the reference."""
    for i in range(v.shape[0]):
        vx, vy = v[i, 0], v[i, 1]
        speed = np.sqrt(vx * vx + vy * vy)
        force[i, 0] = -c[i] * speed * vx
        force[i, 1] = -c[i] * speed * vy
        safe = speed if speed > 0.0 else 1.0
        dv[i, 0, 0] = -c[i] * (speed + vx * vx / safe)
        dv[i, 0, 1] = -c[i] * vx * vy / safe
        dv[i, 1, 0] = dv[i, 0, 1]
        dv[i, 1, 1] = -c[i] * (speed + vy * vy / safe)


if COMPILED:
    # the helper first: the loops resolve it as a compiled function
    _edge_block = numba.njit(cache=True, inline="always")(_edge_block)
    _measure = numba.njit(cache=True, inline="always")(_measure)
    _mid_edge_force = numba.njit(cache=True, inline="always")(_mid_edge_force)
    _differences = numba.njit(cache=True)(_differences)
    _mean = numba.njit(cache=True)(_mean)
    _difference = numba.njit(cache=True)(_difference)
    _stretch_loop = numba.njit(cache=True)(_stretch_loop)
    _bend_loop = numba.njit(cache=True)(_bend_loop)
    _gradient_loop = numba.njit(cache=True)(_gradient_loop)
    _stretch_invariant_loop = numba.njit(cache=True)(_stretch_invariant_loop)
    _stretch_end_loop = numba.njit(cache=True)(_stretch_end_loop)
    _midpoint_loop = numba.njit(cache=True)(_midpoint_loop)
    _drag_loop = numba.njit(cache=True)(_drag_loop)


def stretch(edges, rest_lengths, EA, hessian=True):
    """Same as :func:`debspring.energies.stretch`, compiled where numba is available."""
    if not COMPILED:
        return energies.stretch(edges, rest_lengths, EA, hessian)
    n = len(edges)
    energy, grad = np.empty(n), np.empty((n, 4))
    hess = np.empty((n, 4, 4)) if hessian else np.empty((0, 4, 4))
    _stretch_loop(np.ascontiguousarray(edges), rest_lengths, float(EA), hessian, energy, grad, hess)
    return energy, grad, hess if hessian else None


def bend(edges, voronoi_lengths, EI, natural, measure, hessian=True):
    """:func:`debspring.energies.bend` over consecutive edge pairs of ``edges`` (E+1, 2)."""
    if not COMPILED:
        return energies.bend(edges[:-1], edges[1:], voronoi_lengths, EI, natural, measure, hessian)
    n = len(edges) - 1
    energy, grad = np.empty(n), np.empty((n, 6))
    hess = np.empty((n, 6, 6)) if hessian else np.empty((0, 6, 6))
    nat = natural if isinstance(natural, np.ndarray) and natural.shape == (n,) else \
        np.ascontiguousarray(np.broadcast_to(np.asarray(natural, float), (n,)))
    _bend_loop(np.ascontiguousarray(edges), voronoi_lengths, float(EI), nat,
               _MEASURE_CODES[measure], hessian, energy, grad, hess)
    return energy, grad, hess if hessian else None


def element_discrete_gradient(u0, u1, gm, g1, hm, d, k):
    """The element discrete gradient of :mod:`debspring.discrete_gradient` (force and,
    when ``hm`` is given, its Jacobian), compiled; None where numba is absent."""
    if not COMPILED:
        return None
    n, m = d.shape
    force = np.empty((n, m))
    hessian = hm is not None
    jac = np.empty((n, m, m)) if hessian else np.empty((0, m, m))
    _gradient_loop(u0, u1, gm, g1, hm if hessian else np.empty((0, m, m)), np.ascontiguousarray(d),
                   k, hessian, 64.0 * np.finfo(float).eps, force, jac)
    return force, jac if hessian else None


def midpoint_discrete_gradient(beam, q0, q1, u0, hessian):
    """Element discrete gradients of ``beam`` between ``q0`` and ``q1`` in one compiled call:
    (stretch force, stretch Jacobian, bend force, bend Jacobian, stretch energy at q1,
    bend energy at q1); None where numba is absent."""
    if not COMPILED:
        return None
    ne = beam.n_nodes - 1
    fs, fb = np.empty((ne, 4)), np.empty((ne - 1, 6))
    js = np.empty((ne, 4, 4)) if hessian else np.empty((0, 4, 4))
    jb = np.empty((ne - 1, 6, 6)) if hessian else np.empty((0, 6, 6))
    nat = beam.natural_curvature
    us1, ub1 = _midpoint_loop(np.ascontiguousarray(q0, dtype=float), np.ascontiguousarray(q1, dtype=float),
                              beam.rest_lengths, beam._voronoi_interior, float(beam.card.EA),
                              float(beam.card.EI), nat, _MEASURE_CODES[beam.curvature_measure],
                              u0[0], u0[1], hessian, 64.0 * np.finfo(float).eps, fs, js, fb, jb)
    return fs, (js if hessian else None), fb, (jb if hessian else None), us1, ub1


def quadratic_drag(velocities, coefficients):
    """:class:`debspring.spring.QuadraticDrag` compiled: (force (N, 2) in N, d force / d v
    (N, 2, 2) in N s/m); None where numba is absent (the NumPy form takes ~30 us a call,
    a dozen small array operations, at every Newton residual of a card in the air)."""
    if not COMPILED:
        return None
    n = len(velocities)
    force, dv = np.empty((n, 2)), np.empty((n, 2, 2))
    _drag_loop(np.ascontiguousarray(velocities, dtype=float), coefficients, force, dv)
    return force, dv


#: The contact kernels, moved to :mod:`debspring.contact_kernels`, and the dashpot kernels,
#: moved to :mod:`debspring.dashpot_kernels`, where the callers of this module have always
#: found them (looked up on first use: those modules import this one).
_CONTACT_KERNELS = frozenset({"contact_candidates", "deep_pairs", "closest_on_polyline",
                              "crossing"})
_DASHPOT_KERNELS = frozenset({"axial_dashpots", "bending_dashpots", "_dashpot_loop",
                              "_bend_dashpot_loop"})


def __getattr__(name):
    if name in _CONTACT_KERNELS:
        from . import contact_kernels
        return getattr(contact_kernels, name)
    if name in _DASHPOT_KERNELS:
        from . import dashpot_kernels
        return getattr(dashpot_kernels, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
