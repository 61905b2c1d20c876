"""Card contact by a barrier inside the step's Newton solve: Incremental Potential Contact
(IPC; Li, Ferguson, Schneider, Langlois, Zorin, Panozzo, Jiang, Kaufman 2020, "Incremental
Potential Contact", ACM TOG 39(4) 49), through the IPC Toolkit (``ipctk``, the ``ipc``
extra), on the cards' mid-line polylines in 2-D.

One implicit Euler step of a set of cards and the still polylines around them (the floor,
sleeping cards) is one Newton solve on the cards' end-of-step velocities v1:

    R_k(v1) = r_k(v1) + h [ kappa grad_k B(q1) + grad_k D(v1) ] = 0,    q1 = q0 + h v1,

with r_k the card's own implicit Euler residual (the Baraff-Witkin form multiplied through
by M, :class:`~debspring.step_problem.StepProblem`), B the IPC log barrier summed over
every point-edge pair closer than ``dhat`` beyond the contact thickness (IPC eq. 6, on
squared distances offset by the toolkit's ``dmin``: two mid-lines stay a card thickness
apart), kappa its stiffness (set from the force a node carries, :func:`barrier_stiffness`)
and D the lagged smoothed Coulomb dissipation potential (IPC sec. 5: normal forces and
tangent bases from the step's start, the stick/slip switch smoothed over ``eps_v``).
There are no active sets and no passes: a contact is a smooth term that is on within
``dhat`` and off beyond it. Each Newton step is cut back to what continuous collision
detection allows (no step of the iteration passes a node through a face: IPC sec. 4.3)
and then backtracked on the residual, or else on the step's incremental potential.

This is the peer that ``benchmarks/contact_methods.py`` lays beside the paper's
mass-modification contact (:mod:`debspring.spring.contact_solver`) on a pile of the deck;
it is not a :class:`~debspring.spring.contact_solver.ContactSolver` of the scene yet (no
energy books, no hand, no thumb, no sleeping: docs/deck/README.md lists what that needs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from numpy.typing import NDArray

from . import checks
from .banded import block_band_pattern
from .constraints import Constraints
from .system import State, System

Array = NDArray[np.float64]

#: Contact band of the comparisons with the paper's contact, m: mid-lines may come this
#: much closer than a card thickness and no closer (the paper's card contacts end at most
#: 5e-6 m deep, its checks allow 1e-5).
CONTACT_BAND = 1e-5


def floor_line(contact_height: float, thickness: float) -> Array:
    """The floor as a still polyline (2, 2), m, for a BarrierStep keeping ``thickness``
    (m): a node resting on it sits at ``contact_height`` (m) or up to dhat above, never
    below (1e-9 m of slack keeps a node lying exactly there feasible)."""
    y = contact_height - thickness - 1e-9
    return np.array([[-10.0, y], [10.0, y]])


def _ipctk():
    try:
        import ipctk
    except ImportError as exc:          # the optional peer: say what to install
        raise ImportError("barrier contact needs the IPC Toolkit: pip install 'debspring[ipc]' "
                          "(ipctk)") from exc
    return ipctk


@dataclass(frozen=True)
class BarrierSettings:
    """Parameters of the barrier contact (SI units).

    Attributes
    ----------
    dhat : float
        Distance (m) beyond the contact thickness within which the barrier acts.
    stiffness : float
        Barrier stiffness kappa; 0 sets it from ``weight`` (:func:`barrier_stiffness`).
    weight : float
        Force (N) one node of a card carries at rest at distance dhat / 2, for the automatic
        stiffness: a few cards' weight per node keeps a pile's gaps within dhat.
    friction : float
        Coulomb coefficient of every contact (-).
    eps_v : float
        Slip speed (m/s) below which friction is smoothed to a viscous stick (IPC sec. 5).
    max_iterations : int
        Newton iterations before the step fails.
    """

    dhat: float = 1e-5
    stiffness: float = 0.0
    weight: float = 1e-2
    friction: float = 0.3
    eps_v: float = 1e-3
    max_iterations: int = 60

    def __post_init__(self) -> None:
        checks.positive("dhat", self.dhat)
        checks.nonnegative("stiffness", self.stiffness)
        checks.positive("weight", self.weight)
        checks.nonnegative("friction", self.friction)
        checks.positive("eps_v", self.eps_v)
        checks.integer_at_least("max_iterations", self.max_iterations, 1)


def barrier_stiffness(dhat: float, thickness: float, force: float) -> float:
    """kappa such that the barrier pushes a node with ``force`` (N) at a gap of dhat / 2
    (m) beyond the contact ``thickness`` (m): measured on one point over one edge with the
    toolkit's own barrier (it acts on squared distances offset by the thickness), so the
    calibration follows its conventions."""
    ipc = _ipctk()
    y = thickness + 0.5 * dhat
    verts = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, y]])
    mesh = ipc.CollisionMesh(verts, np.array([[0, 1]], np.int32))
    collisions = ipc.NormalCollisions()
    collisions.build(mesh, verts, dhat, dmin=thickness)
    unit = -ipc.BarrierPotential(dhat, 1.0).gradient(collisions, mesh, verts)[5]
    return force / unit


@dataclass
class StepSetup:
    """One step's cards' problems (StepProblem), contact mesh, lagged friction and dt (s)."""

    problems: list
    mesh: object
    tangential: object
    dt: float


@dataclass
class BarrierStats:
    """What a step cost: Newton iterations, card linearisations, line-search cuts and the
    smallest gap (m, distance less the contact thickness) at its end."""

    iterations: int = 0
    linearisations: int = 0
    cuts: int = 0
    contacts: int = 0
    min_gap: float = float("inf")
    history: list = field(default_factory=list)


class BarrierStep:
    """Implicit steps of cards in contact with each other and with still polylines.

    Parameters
    ----------
    integrator : an implicit Euler integrator of :mod:`debspring.integrators` (its
        ``problem`` gives each card's residual and band Jacobian)
    systems : each moving card's System (its beam and forces)
    statics : still polylines (M_j, 2), m: the floor, sleeping cards
    thickness : float
        Distance (m) every node keeps from every other card's mid-line and from the still
        polylines (the card thickness: place a floor polyline where a node resting on the
        floor is, less this).
    settings : BarrierSettings
    gravity : (2,) array, m/s^2, and drag : (N,) array, kg/m (the node drag coefficients
        c_i of F_i = -c_i |v_i| v_i): the cards' forces whose potentials enter the line
        search's merit (see :meth:`merit`)
    still_friction : Coulomb coefficient of each still polyline (-), or None for
        ``settings.friction``; a contact takes the larger of its two sides' (the floor's
        against a card's, the cards' with each other)
    """

    def __init__(self, integrator, systems: list[System], statics: list[Array],
                 thickness: float, settings: BarrierSettings = BarrierSettings(),
                 gravity=(0.0, -9.81), drag: Array | None = None,
                 still_friction: list[float] | None = None) -> None:
        self.gravity = np.asarray(gravity, float)
        self.drag = drag
        ipc = _ipctk()
        self.ipc, self.integrator, self.systems = ipc, integrator, systems
        self.settings, self.thickness = settings, checks.positive("thickness", thickness)
        self.n_nodes = [s.beam.n_nodes for s in systems]
        self.statics = [np.asarray(p, float) for p in statics]
        sizes = self.n_nodes + [len(p) for p in self.statics]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        self.offsets = starts
        edges = [np.stack([np.arange(a, b - 1), np.arange(a + 1, b)], axis=1)
                 for a, b in zip(starts[:-1], starts[1:])]
        self.edges = np.asfortranarray(np.concatenate(edges).astype(np.int32))
        self.n_moving = int(starts[len(systems)])
        kappa = settings.stiffness or barrier_stiffness(settings.dhat, thickness, settings.weight)
        self.barrier = ipc.BarrierPotential(settings.dhat, kappa)
        self.friction = ipc.FrictionPotential(settings.eps_v)
        self.kappa = kappa
        self._pattern = None
        self._still_pairs_apart = ipc.make_static_obstacle_filter(self.n_moving)
        mu = [settings.friction] * len(self.statics) if still_friction is None else still_friction
        self.mu = np.concatenate([np.full(self.n_moving, settings.friction)]
                                 + [np.full(len(p), f) for p, f in zip(self.statics, mu)])

    def _vertices(self, moving: list[Array]) -> Array:
        return np.asfortranarray(np.concatenate(moving + self.statics))

    def setup(self, states: list[State], dt: float) -> "StepSetup":
        """What one step of ``dt`` (s) from ``states`` solves with: each card's problem,
        the contact mesh, and the friction lagged from the step's start (IPC sec. 5.2:
        normal forces and tangents of the start)."""
        problems = [self.integrator.problem(sys, st, dt, Constraints(sys.beam.n_nodes))
                    for sys, st in zip(self.systems, states)]
        mesh = self._mesh([st.positions for st in states])
        v0 = self._vertices([st.positions for st in states])
        tangential = self.ipc.TangentialCollisions()
        tangential.build(mesh, v0, self._collisions(mesh, v0), self.barrier, self.mu, self.mu,
                         max)
        return StepSetup(problems, mesh, tangential, dt)

    def _mesh(self, positions: list[Array]):
        mesh = self.ipc.CollisionMesh(self._vertices(positions), self.edges)
        # still polylines (after the cards' vertices) do not meet each other: sleeping
        # cards lie on each other and on the floor closer than the contact thickness,
        # which would stop every step (a collision-free step of 0) and make the barrier
        # infinite
        mesh.can_collide = self._still_pairs_apart
        return mesh

    def contact_forces(self, positions: list[Array]) -> Array:
        """The barrier's push (N, 2), N, on every node of the moving cards at
        ``positions`` (each (N_k, 2), m), in deck order."""
        mesh = self._mesh(positions)
        verts = self._vertices(positions)
        collisions = self._collisions(mesh, verts)
        if not len(collisions):
            return np.zeros((self.n_moving, 2))
        return -self.barrier.gradient(collisions, mesh, verts)[:2 * self.n_moving].reshape(-1, 2)

    def step(self, states: list[State], dt: float, stats: BarrierStats | None = None
             ) -> list[State]:
        """The cards' states after one step of ``dt`` (s); raises RuntimeError where Newton
        does not converge (the caller halves the step)."""
        s = self.settings
        stats = stats if stats is not None else BarrierStats()
        su = self.setup(states, dt)
        problems, mesh = su.problems, su.mesh
        # first guess: the cards' own predicted velocities, cut to a collision-free step
        x = np.concatenate([p.x0 for p in problems])
        x *= self._free_fraction(mesh, problems, np.zeros_like(x), x)
        while not np.isfinite(self.merit(su, x)):
            x *= 0.5        # the CCD's tolerance let a node within the thickness
            if not np.any(x):
                break
        tol = None
        scale = np.concatenate([p.scale for p in problems])
        ev = None
        for it in range(s.max_iterations + 1):
            if ev is None:
                ev = self.evaluate(su, x)
                if ev is None:
                    raise RuntimeError("barrier step: a node within the contact thickness")
                stats.linearisations += len(problems)
            r, jac, collisions = ev
            norms = [float(np.abs(rk * p.scale).max()) for rk, p in zip(self._split(r), problems)]
            if not np.isfinite(norms).all():
                raise RuntimeError("barrier step: residual not finite")
            if tol is None:
                tol = [p.tolerance(n) for p, n in zip(problems, norms)]
            stats.history.append(max(norms))
            if all(n <= t for n, t in zip(norms, tol)):
                break
            if it == s.max_iterations:
                raise RuntimeError(f"barrier step: Newton did not converge in {it} iterations")
            # the cards' bands in deck order: natural ordering keeps the fill small
            dx = scipy.sparse.linalg.splu(jac, permc_spec="NATURAL").solve(-r)
            x, ev = self._line_search(su, x, dx, r, scale, stats)
        stats.iterations += it
        stats.contacts = max(stats.contacts, len(collisions))
        ends = [p.finish(xk, it).state for p, xk in zip(problems, self._split(x))]
        v1 = self._vertices([e.positions for e in ends])
        if len(collisions):
            # the toolkit's distances are squared
            stats.min_gap = min(stats.min_gap, float(np.sqrt(
                collisions.compute_minimum_distance(mesh, v1))) - self.thickness)
        return ends

    def _split(self, x: Array) -> list[Array]:
        cuts = np.cumsum([2 * n for n in self.n_nodes])[:-1]
        return np.split(x, cuts)

    def _positions(self, problems, x: Array) -> list[Array]:
        return [p.end_positions(xk.reshape(-1, 2)) for p, xk in zip(problems, self._split(x))]

    def _free_fraction(self, mesh, problems, x_from: Array, x_to: Array) -> float:
        """The largest fraction (-) of the move x_from -> x_to that keeps every node a
        contact thickness from every face (the toolkit's continuous collision detection,
        Tight Inclusion: Wang, Ferguson, Schneider, Zorin & Panozzo 2021, whose time of
        impact is cut by 20 % already)."""
        a = self._vertices(self._positions(problems, x_from))
        b = self._vertices(self._positions(problems, x_to))
        return self.ipc.compute_collision_free_stepsize(mesh, a, b, min_distance=self.thickness)

    def _collisions(self, mesh, verts: Array):
        """The point-edge pairs within dhat of the contact thickness at ``verts``."""
        s = self.settings
        out = self.ipc.NormalCollisions()
        out.build(mesh, verts, s.dhat, dmin=self.thickness)
        return out

    def evaluate(self, su: "StepSetup", x: Array, jacobian: bool = True):
        """(R (2 n_moving,), its sparse Jacobian or None, the contact pairs) at the
        cards' end-of-step velocities x (m/s, flat, deck order) of the step ``su``; None
        where a node is within the contact thickness of a face (the barrier is infinite
        there)."""
        ipc = self.ipc
        problems, mesh, tangential, h = su.problems, su.mesh, su.tangential, su.dt
        verts = self._vertices(self._positions(problems, x))
        collisions = self._collisions(mesh, verts)
        m2 = 2 * self.n_moving
        grad = np.zeros(2 * len(verts))
        hess = None
        if len(collisions):
            # the toolkit's distances are squared
            if collisions.compute_minimum_distance(mesh, verts) <= self.thickness ** 2:
                return None
            grad += self.barrier.gradient(collisions, mesh, verts)
            if jacobian:
                hess = (h * h) * self.barrier.hessian(collisions, mesh, verts,
                                                      ipc.PSDProjectionMethod.CLAMP)
        if len(tangential):
            vel = np.zeros_like(verts)
            vel[:self.n_moving] = x.reshape(-1, 2)
            grad += self.friction.gradient(tangential, mesh, vel)
            if jacobian:
                hf = h * self.friction.hessian(tangential, mesh, vel,
                                               ipc.PSDProjectionMethod.CLAMP)
                hess = hf if hess is None else hess + hf
        residual, bands = [], []
        for p, xk, gk in zip(problems, self._split(x), self._split(grad[:m2])):
            p.extra = -gk.reshape(-1, 2)
            if jacobian:
                rk, ab = p.linearise(xk)
                bands.append(ab)
            else:
                rk = p.residual(xk)
            residual.append(rk)
        jac = self._jacobian(bands, hess) if jacobian else None
        return np.concatenate(residual), jac, collisions

    def _jacobian(self, bands: list[Array], hess) -> scipy.sparse.csc_matrix:
        """The cards' band Jacobians (gbsv storage) on the block diagonal, plus the
        contact terms ``hess`` (sparse over all vertices' DOFs, or None), in one sparse
        assembly."""
        if self._pattern is None:
            self._pattern = block_band_pattern([2 * n for n in self.n_nodes])
        rows, cols, take = self._pattern
        data = np.concatenate([ab.ravel() for ab in bands])[take]
        m2 = 2 * self.n_moving
        if hess is not None:
            h = hess.tocoo()
            keep = (h.row < m2) & (h.col < m2)
            rows = np.concatenate([rows, h.row[keep]])
            cols = np.concatenate([cols, h.col[keep]])
            data = np.concatenate([data, h.data[keep]])
        return scipy.sparse.csc_matrix((data, (rows, cols)), shape=(m2, m2))

    def merit(self, su: StepSetup, x: Array) -> float:
        """The incremental potential of the step at x (J), whose gradient in v1 is the
        residual where the forces are conservative or derive from a dissipation potential
        (IPC sec. 3; Kane, Marsden, Ortiz & West 2000): 1/2 |v1 - v_hat|_M^2 + elastic
        energy + gravity's (of m g) at q1 + kappa B(q1) + h D(v1) + h sum c |v|^3 / 3 (the
        drag). The Kelvin-Voigt dashpots are left out: at the scenes' rates (3e-5 s) their
        power is a small part of a step's, and the merit only has to fall along Newton's
        direction."""
        problems, mesh, tangential, h = su.problems, su.mesh, su.tangential, su.dt
        q1 = self._positions(problems, x)
        verts = self._vertices(q1)
        total = 0.0
        for p, qk, xk in zip(problems, q1, self._split(x)):
            v = xk.reshape(-1, 2)
            dv = v - p.v_hat
            m = p.system.masses
            total += 0.5 * float(np.einsum("n,na,na->", m, dv, dv))
            total += p.system.beam.energy(qk) - float(m @ (qk @ self.gravity))
            if self.drag is not None:
                total += h * float(self.drag @ np.linalg.norm(v, axis=1) ** 3) / 3.0
        collisions = self._collisions(mesh, verts)
        if len(collisions):
            total += self.barrier(collisions, mesh, verts)
        if len(tangential):
            vel = np.zeros_like(verts)
            vel[:self.n_moving] = x.reshape(-1, 2)
            total += h * self.friction(tangential, mesh, vel)
        return total

    def _line_search(self, su: StepSetup, x, dx, r, scale, stats: BarrierStats):
        """x + alpha dx and its evaluation (:meth:`_evaluate`, reused by the next Newton
        iteration): alpha cut to the collision-free fraction, then halved (at most twelve
        times) until the scaled residual falls, or else the merit falls by Armijo's rule
        (Nocedal & Wright 2006, sec. 3.1). The residual first: it costs one compiled call
        a card where the merit needs the elastic energy; the merit where the residual
        rises on the way into a barrier that Newton's step overshot. A trial that brings a
        node within the contact thickness (the collision-free fraction is found to a
        tolerance) is halved at once."""
        alpha = self._free_fraction(su.mesh, su.problems, x, x + dx)
        size = float(np.abs(r * scale).max())
        slope = float(r @ dx)         # r is the merit's gradient (up to the dashpots)
        base = None
        for _ in range(12):
            trial = x + alpha * dx
            ev = self.evaluate(su, trial)
            if ev is not None:
                stats.linearisations += len(su.problems)
                if float(np.abs(ev[0] * scale).max()) < (1.0 - 1e-4 * alpha) * size:
                    return trial, ev
                if base is None:
                    base = self.merit(su, x)
                # a fall the merit's round-off can hide does not count: where the dashpots
                # (left out of it) hold the residual, it would accept steps that cycle
                fall = base - self.merit(su, trial)
                if fall > max(-1e-4 * alpha * slope, 1e-12 * abs(base)):
                    return trial, ev
            alpha *= 0.5
            stats.cuts += 1
        return x + alpha * dx, None
