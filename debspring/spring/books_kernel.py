"""The energy books of a card's step and the energy terms of its acceptance checks, in one
compiled call.

:class:`debspring.spring.budget.Books` booked a step with some sixty NumPy calls on the
card's 25 nodes (each force's ``evaluate``, einsum dot products, the elastic energy, the
obstacles' split of the reaction), about a microsecond each: about 1 s of the default
scene's 7-8 s. Here the same arithmetic runs in one compiled function a card a step,
:func:`_step`, of two parts:

* :func:`_checks` (``ClusterStep._accept`` and ``_watch``): implicit Euler's curvature
  term grad U(q1) . dq - dU (Hairer, Lubich & Wanner 2006, ch. VII; the invariant
  stretching of :mod:`debspring.invariant_euler`), the obstacles' normal and friction
  work (the split of :meth:`debspring.contact.ContactSet.split_reaction`) and what they
  give the card (:meth:`~debspring.spring.budget.Books.obstacle_gain`);
* :func:`_account` (:meth:`~debspring.spring.budget.Books.account`): the work of the
  hand, the drag, the viscous and Kelvin-Voigt damping, friction and the reaction, the
  scheme's own loss and the state energies. It needs the checks' curvature term and the
  nodes the obstacles hold: a cluster step's checks compute its books with them, kept on
  the trial until the step is accepted (one call a card a step, where there were two).

The forces are the compiled kernels' the solver uses (the element loops of
:mod:`debspring.kernels`, the dashpots of :mod:`debspring.dashpot_kernels`, the hand of
:mod:`debspring.newton_kernel`): the numbers are the NumPy path's of :mod:`.budget` to
round-off (sums taken in another order). That path stays the reference (``ENABLED``
False, or ``DEBSPRING_KERNELS=numpy``), tests/test_books_kernel.py compares them. The
Python side of the call (its arguments) is :mod:`.books_calls`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import contact_set_kernel, dashpot_kernels, kernels, newton_kernel

Array = NDArray[np.float64]

#: Off: the books take the NumPy path of :mod:`.budget` (the reference).
ENABLED = True

# the layout of the constants array (:func:`pack`): scalars, then the (N-1,) rest
# lengths, the (N-2,) Voronoi lengths and natural curvatures, the (N,) node masses and
# drag coefficients
_EA, _EI, _MEASURE, _BETA_EA, _BETA_EI, _GRAVITY, _GROUND, _HEAD = range(8)


def available() -> bool:
    """Whether the books take the compiled path: numba present and the kernels' switch
    on (:data:`debspring.kernels.COMPILED`), and ``ENABLED``."""
    return ENABLED and kernels.COMPILED


def pack(beam, model=None, drag=None, gravity: float = 0.0, ground: float = 0.0) -> Array:
    """The constants of a world's books as one array (the layout above): ``beam`` a
    :class:`~debspring.beam.DiscreteBeam`, ``model`` the scene's model (its axial and
    bending damping beta_R, s; None: none), ``drag`` the
    :class:`~debspring.spring.world.QuadraticDrag` (None: none), ``gravity`` g in m/s^2
    and ``ground`` the floor's height, m (the zero of the gravitational energy)."""
    head = np.zeros(_HEAD)
    head[_EA], head[_EI] = beam.card.EA, beam.card.EI
    head[_MEASURE] = kernels._MEASURE_CODES[beam.curvature_measure]
    if model is not None:
        head[_BETA_EA] = model.axial_damping * beam.card.EA
        head[_BETA_EI] = model.bending_damping * beam.card.EI
    head[_GRAVITY], head[_GROUND] = gravity, ground
    n = beam.n_nodes
    nat = np.broadcast_to(np.asarray(beam.natural_curvature, float), (n - 2,))
    coefficients = np.zeros(n) if drag is None else np.broadcast_to(drag.coefficients, (n,))
    return np.concatenate([head, beam.rest_lengths, beam._voronoi_interior, nat, beam.masses,
                           coefficients])


def _beam(consts, n):
    """Views of ``consts`` for a card of ``n`` nodes: rest lengths (N-1,) m, Voronoi
    lengths (N-2,) m, natural curvatures (N-2,), masses (N,) kg, drag coefficients (N,)
    kg/m."""
    a = _HEAD
    b = a + n - 1
    c = b + n - 2
    d = c + n - 2
    return consts[a:b], consts[b:c], consts[c:d], consts[d:d + n], consts[d + n:d + 2 * n]


def _elastic(q, consts):
    """The elastic energy U (J) at ``q`` (N, 2) with its element gradients, stretching
    (N-1, 4) and bending (N-2, 6), N: :meth:`debspring.beam.DiscreteBeam.elements`."""
    n = q.shape[0]
    rest, lv, natural, _, _ = _beam(consts, n)
    edges = np.empty((n - 1, 2))     # loops, not array expressions (kernels._mean)
    kernels._differences(q, edges)
    es, gs = np.empty(n - 1), np.empty((n - 1, 4))
    eb, gb = np.empty(n - 2), np.empty((n - 2, 6))
    kernels._stretch_loop(edges, rest, consts[_EA], False, es, gs, np.empty((0, 4, 4)))
    kernels._bend_loop(edges, lv, consts[_EI], natural, int(consts[_MEASURE]), False, eb, gb,
                       np.empty((0, 6, 6)))
    return es.sum() + eb.sum(), gs, gb


def _element_dot(grad, width, x):
    """sum over elements of grad[e] . x at the element's nodes e .. e + width/2 - 1:
    the assembled gradient's dot product with ``x`` (N, 2)."""
    total = 0.0
    for e in range(grad.shape[0]):
        for j in range(width):
            total += grad[e, j] * x[e + j // 2, j % 2]
    return total


def _curvature(q0, q1, invariant, consts):
    """grad U(q1) . (q1 - q0) - (U(q1) - U(q0)), J, with invariant Euler's stretching
    share sum U'(s1) (s1 - s0) where ``invariant``
    (:meth:`debspring.spring.budget.Books.curvature_term`)."""
    u1, gs, gb = _elastic(q1, consts)
    u0 = _elastic(q0, consts)[0]
    dq = kernels._difference(q1, q0)
    bend = _element_dot(gb, 6, dq)
    if not invariant:
        return _element_dot(gs, 4, dq) + bend - (u1 - u0)
    n = q1.shape[0]
    e0, e1 = np.empty((n - 1, 2)), np.empty((n - 1, 2))
    kernels._differences(q0, e0)
    kernels._differences(q1, e1)
    g_end = np.empty((n - 1, 4))
    kernels._stretch_end_loop(e0, e1, _beam(consts, n)[0], consts[_EA], False, np.empty(n - 1),
                              g_end, np.empty((0, 4, 4)))
    stretch = 0.0       # invariant_euler.stretch_work: sum g_e . (e1 - e0) on the edge's end
    for e in range(n - 1):
        stretch += g_end[e, 2] * (e1[e, 0] - e0[e, 0]) + g_end[e, 3] * (e1[e, 1] - e0[e, 1])
    return bend + stretch - (u1 - u0)


def _split(modes, normals, reaction):
    """:meth:`debspring.contact.ContactSet.split_reaction` of ``reaction`` (N, 2), N,
    among the obstacles' active contacts ``modes`` (K, N) and held normals ``normals``
    (K, N, >= 2; the contact set's bank, :mod:`debspring.contact_bank`): the normal and
    tangential components (K, N) along n and t = (-n_y, n_x) of the contact set's own
    compiled split, a node held by several obstacles sharing the reaction along their
    normals by least squares (as NumPy's lstsq: its default cutoff)."""
    k_all, n = modes.shape
    parts = np.empty((k_all, 2, n))
    multi = contact_set_kernel._split(modes, normals, reaction, parts)
    rn, rt = parts[:, 0], parts[:, 1]
    for i in range(n if multi else 0):
        count = 0
        for k in range(k_all):
            count += modes[k, i] != 0
        if count < 2:
            continue
        a = np.empty((2, count))         # squeezed between two surfaces: rare
        j = 0
        for k in range(k_all):
            if modes[k, i] != 0:
                a[0, j], a[1, j] = normals[k, i, 0], normals[k, i, 1]
                j += 1
        rcond = np.finfo(np.float64).eps * max(2, count)
        coef = np.linalg.lstsq(a, np.ascontiguousarray(reaction[i]), rcond)[0]
        j = 0
        for k in range(k_all):
            if modes[k, i] != 0:
                rn[k, i] = coef[j]
                j += 1
    return rn, rt


def _obstacle_work(modes, normals, reaction, v, dt, held, node_normal):
    """:meth:`debspring.spring.budget.Books.obstacle_work`: the work (J) of the obstacles'
    normal reactions and of their friction at the velocities ``v`` (N, 2), m/s, over a
    step of ``dt`` (s); fills ``held`` (N,) and the normal work on each node ``node_normal``
    (N,), J, both zero on entry."""
    rn, rt = _split(modes, normals, reaction)
    normal = friction = 0.0
    for k in range(modes.shape[0]):
        power = slip = 0.0
        for i in range(modes.shape[1]):
            if modes[k, i] == 0:
                continue
            held[i] = True
            nx, ny = normals[k, i, 0], normals[k, i, 1]
            p = rn[k, i] * (nx * v[i, 0] + ny * v[i, 1])
            power += p
            node_normal[i] += dt * p
            slip += rt[k, i] * (-ny * v[i, 0] + nx * v[i, 1])
        normal += dt * power
        friction += dt * slip
    return normal, friction


def _gain(node_normal, impulse, v0, dt, masses):
    """:meth:`debspring.spring.budget.Books.obstacle_gain`: the positive parts of the
    nodes' normal work plus the kinetic energy change of the start velocities' plastic
    reset by ``impulse`` (N, 2), N, summed, J."""
    reset = False
    for i in range(impulse.shape[0]):
        reset = reset or impulse[i, 0] != 0.0 or impulse[i, 1] != 0.0
    total = 0.0
    for i in range(node_normal.shape[0]):
        g = node_normal[i]
        if reset:
            s = dt / masses[i]
            wx, wy = v0[i, 0] + impulse[i, 0] * s, v0[i, 1] + impulse[i, 1] * s
            before = v0[i, 0] * v0[i, 0] + v0[i, 1] * v0[i, 1]
            g = g + 0.5 * masses[i] * ((wx * wx + wy * wy) - before)
        total += max(g, 0.0)
    return total


def _checks(q0, q1, v0, v_start, v1, impulse, reaction, dt, midpoint, invariant, obstacles,
            modes, normals, consts, held, node_normal):
    """The energy terms of a card's step for its acceptance checks: (the curvature term J,
    or NaN for the midpoint; the obstacles' normal and friction work J, the nodes they
    hold and their normal work on each node, J, into ``held`` and ``node_normal`` (N,),
    zero on entry, and what they give the card J; zeros without ``obstacles``). ``v0`` the
    card's start velocities, ``v_start`` and ``v1`` the step's (N, 2), m/s; ``modes`` and
    ``normals`` the obstacles' (:func:`_split`)."""
    n = q1.shape[0]
    curvature = np.nan if midpoint else _curvature(q0, q1, invariant, consts)
    normal = friction = gain = 0.0
    if obstacles:
        v = kernels._mean(v_start, v1) if midpoint else v1      # Scheme.point's
        if modes.shape[0]:
            normal, friction = _obstacle_work(modes, normals, reaction, v, dt, held, node_normal)
        gain = _gain(node_normal, impulse, v0, dt, _beam(consts, n)[3])
    return curvature, normal, friction, gain


def _power(force, v):
    """sum_i force_i . v_i of (N, 2) arrays, W."""
    total = 0.0
    for i in range(v.shape[0]):
        total += force[i, 0] * v[i, 0] + force[i, 1] * v[i, 1]
    return total


def _losses(q, v, masses, rate, consts):
    """The power (W) the drag and the damping (viscous, rate gamma 1/s on ``masses``;
    the Kelvin-Voigt dashpots of :func:`debspring.damping.dashpot_force`) take at ``q``,
    ``v`` (N, 2), m and m/s."""
    n = q.shape[0]
    rest, lv, _, _, drag_c = _beam(consts, n)
    force, jac = np.empty((n, 2)), np.empty((n, 2, 2))
    kernels._drag_loop(v, drag_c, force, jac)
    drag = -_power(force, v)
    damping = 0.0
    if rate != 0.0:         # ViscousDamping: -gamma m_i v_i
        for i in range(n):
            damping += rate * masses[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
    beta_ea, beta_ei = consts[_BETA_EA], consts[_BETA_EI]
    if beta_ea > 0.0 or beta_ei > 0.0:
        none = np.empty((0, 4, 4))
        grad = np.empty((n - 1, 4))       # minus the edge forces: their power is -grad . v
        dashpot_kernels._dashpot_loop(q, v, rest, beta_ea, False, grad, none, none)
        damping += _element_dot(grad, 4, v)
        if beta_ei > 0.0:
            none6 = np.empty((0, 6, 6))
            bend = np.empty((n - 2, 6))
            dashpot_kernels._bend_dashpot_loop(q, v, lv, beta_ei, int(consts[_MEASURE]), False,
                                               bend, none6, none6)
            damping += _element_dot(bend, 6, v)
    return drag, damping


def _account(q0, q1, v_start, v1, reaction, held, dt, midpoint, curvature, hands,
             hand_forces, rate, friction_forces, consts):
    """:meth:`debspring.spring.budget.Books.account`'s figures of a step of ``dt`` (s)
    from ``q0`` to ``q1`` (N, 2), m, with velocities ``v_start`` to ``v1``, m/s: (the
    scheme's own loss, the hand's work, the drag's and damping's losses, the friction
    forces' work, J; the kinetic, elastic and gravitational energies at the end, J).
    ``hands`` (H, 10): PD hands as :func:`debspring.newton_kernel._hand` takes them;
    ``hand_forces`` and ``friction_forces`` (M, N, 2): other hand forces and the friction
    forces, N; ``reaction`` (N, 2) the constraints' reaction, N, the hand's on the nodes
    no obstacle holds (``held`` (N,)); ``rate`` the viscous damping, 1/s."""
    n = q1.shape[0]
    masses = _beam(consts, n)[3]
    q = kernels._mean(q0, q1) if midpoint else q1
    v = kernels._mean(v_start, v1) if midpoint else v1
    numerical = 0.0
    if not midpoint:        # implicit Euler's energy identity: 1/2 m |dv|^2 + curvature
        for i in range(n):
            dx, dy = v1[i, 0] - v_start[i, 0], v1[i, 1] - v_start[i, 1]
            numerical += masses[i] * (dx * dx + dy * dy)
        numerical = 0.5 * numerical + curvature
    hand = 0.0
    term, blocks, blocks_q = np.empty((n, 2)), np.empty((n, 2, 2)), np.empty((n, 2, 2))
    for h in range(hands.shape[0]):
        newton_kernel._hand(hands[h], q, v, term, blocks, blocks_q)
        hand += dt * _power(term, v)
    for k in range(hand_forces.shape[0]):
        hand += dt * _power(hand_forces[k], v)
    drag, damping = _losses(q, v, masses, rate, consts)
    friction = 0.0
    for k in range(friction_forces.shape[0]):
        friction += dt * _power(friction_forces[k], v)
    free = 0.0              # the fingers and the roller: the reaction off the obstacles
    for i in range(n):
        if not held[i]:
            free += reaction[i, 0] * v[i, 0] + reaction[i, 1] * v[i, 1]
    hand += dt * free
    return (numerical, hand, dt * drag, dt * damping, friction) + _energies(q1, v1, consts)


def _energies(q, v, consts):
    """The kinetic, elastic and gravitational energies (J) at ``q`` and ``v`` (N, 2), m
    and m/s (:meth:`debspring.spring.budget.Books.energies`)."""
    masses = _beam(consts, q.shape[0])[3]
    kinetic = gravitational = 0.0
    for i in range(q.shape[0]):
        kinetic += masses[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        gravitational += masses[i] * (q[i, 1] - consts[_GROUND])
    return 0.5 * kinetic, _elastic(q, consts)[0], consts[_GRAVITY] * gravitational


def _step(q0, q1, v0, v_start, v1, impulse, reaction, dt, midpoint, invariant, obstacles,
          modes, normals, book, hands, hand_forces, rate, friction_forces, consts, held,
          node_normal):
    """A card's step in one call: :func:`_checks`' four terms (curvature, the obstacles'
    normal and friction work, their gain; J), then, where ``book``, :func:`_account`'s
    eight figures (J) with the checks' curvature term and held nodes (``held`` all False
    without ``obstacles``: the reaction works on every node), else eight zeros. The
    arguments are theirs."""
    curvature, normal, friction, gain = _checks(
        q0, q1, v0, v_start, v1, impulse, reaction, dt, midpoint, invariant, obstacles, modes,
        normals, consts, held, node_normal)
    if not book:
        return curvature, normal, friction, gain, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    numerical, hand, drag, damping, work, kinetic, elastic, gravitational = _account(
        q0, q1, v_start, v1, reaction, held, dt, midpoint, 0.0 if midpoint else curvature,
        hands, hand_forces, rate, friction_forces, consts)
    return (curvature, normal, friction, gain, numerical, hand, drag, damping, work, kinetic,
            elastic, gravitational)


if kernels.COMPILED:
    # the helpers first: the entry point resolves them as compiled functions (and only it
    # is called from Python: one cache to load in a fresh process)
    kernels.compile_all(globals(), ("_beam", "_elastic", "_element_dot", "_curvature",
        "_split", "_obstacle_work", "_gain", "_power", "_losses", "_energies", "_checks",
        "_account", "_step"))
