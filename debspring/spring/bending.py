"""Phase I: the card bends in the hand (paper sec. 2.2, figure 1).

The fingers pin the top node, the thumb holds the bottom node on a roller along the card
axis and pushes with a PD law on the end-to-end distance (:mod:`debspring.hand`); a short
transverse pulse picks the bow. The phase ends in the bent equilibrium at the target:
every node slower than ``hand.equilibrium_speed``, the out-of-balance force below
``hand.equilibrium_force`` and the end-to-end distance within ``hand.target_tolerance``
of the target. A straight card pushed past the Euler load is an equilibrium too, an
unstable one; it is never taken for the end of the phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..constraints import Constraints
from ..errors import ConvergenceError
from ..forces import PointForce
from ..system import State, System
from .budget import Books, Scheme
from .results import Budget, PhaseOne, SpringError
from .world import World, pulse

Array = NDArray[np.float64]

#: How often a step of a held card that Newton cannot solve is split in two.
MAX_HALVINGS = 6


def bow(q: Array) -> float:
    """Largest distance (m) of a node of chain ``q`` (N, 2) from its chord."""
    chord = (q[-1] - q[0]) / np.linalg.norm(q[-1] - q[0])
    rel = q - q[0]
    return float(np.max(np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0])))


@dataclass
class Bend:
    """One run of phase I: the final state, d(t) (s, m), the settle time (s, None if it did
    not settle) and the card's budget."""

    state: State
    times: Array
    distance: Array
    settle: float | None
    budget: Budget


class Bending:
    """Phase I of the front card.

    Parameters
    ----------
    world : World
    scheme : the integrator and quadrature of a card in the hand
    books : Books
    stats : the run's counters (``steps`` counts every accounted step)
    """

    def __init__(self, world: World, scheme: Scheme, books: Books, stats: dict) -> None:
        self.world, self.scheme, self.books, self.stats = world, scheme, books, stats
        self.partial: tuple[Array, Array] = (np.zeros(0), np.zeros(0))
        #: called after each step of the hand (the run's Stops.check: a stop asked for by a
        #: signal raises KeyboardInterrupt there, with the step kept in ``partial``)
        self.check = lambda: None

    def bend(self, kp: float, kd: float, duration: float | None = None,
             stop_when_settled: bool = True, require_target: bool = True) -> Bend:
        """Phase I with gains kp (N/m), kd (N s/m), for at most ``duration`` s (None:
        ``hand.max_time``); settled means in equilibrium by the hand's tolerances and, with
        ``require_target``, within ``hand.target_tolerance`` of the target."""
        w = self.world
        h = w.scene.hand
        n = w.beam.n_nodes
        hand = w.hand(kp, kd)
        node = int(round(h.perturbation_position * (n - 1)))
        pert = PointForce(node, pulse(h.perturbation_force * w.front, h.perturbation_time))
        system = System(w.beam, w.forces(hand, h.damping, [pert]))
        cons = w.hand_constraints()
        q = w.straight()
        state = State(0.0, q, np.zeros_like(q))
        budget = Budget()
        self.books.energies(budget, state)
        budget.initial = budget.total
        times, dist = [0.0], [hand.distance(q)]
        settle = None
        limit = h.max_time if duration is None else duration
        steps = int(math.ceil(limit / h.dt - 1e-9))
        settle_start = max(h.perturbation_time, h.ramp_time)
        for _ in range(steps):
            state = self._held_step(system, state, h.dt, cons, budget, (hand, pert))
            times.append(state.t)
            dist.append(hand.distance(state.positions))
            self.partial = (np.array(times), np.array(dist))
            self.check()
            near = not require_target or abs(dist[-1] - w.target) <= h.target_tolerance * w.target
            ok = state.t >= settle_start and near and self.in_equilibrium(system, state, cons)
            if ok and settle is None:
                settle = state.t
                if stop_when_settled:
                    break
            elif not ok:
                settle = None
        return Bend(state, np.array(times), np.array(dist), settle, budget)

    def _held_step(self, system: System, state: State, dt: float, cons: Constraints,
                   budget: Budget, hand_forces, depth: int = 0) -> State:
        """One accounted step of a card in the hand, halved where Newton fails."""
        try:
            step = self.scheme.integrator.advance(system, state, dt, cons)
        except ConvergenceError:
            if depth >= MAX_HALVINGS:
                raise
            mid = self._held_step(system, state, 0.5 * dt, cons, budget, hand_forces, depth + 1)
            return self._held_step(system, mid, 0.5 * dt, cons, budget, hand_forces, depth + 1)
        self.books.account(budget, system, state, step.state, state.velocities, step.reaction,
                           dt, self.scheme, hand_forces=hand_forces)
        self.stats["steps"] += 1
        return step.state

    def in_equilibrium(self, system: System, state: State, cons: Constraints) -> bool:
        """Every node slower than hand.equilibrium_speed and every free force component
        below hand.equilibrium_force."""
        h = self.world.scene.hand
        if float(np.max(np.linalg.norm(state.velocities, axis=1))) > h.equilibrium_speed:
            return False
        ext = system.external(state.t, state.positions, state.velocities).force
        f = ext - self.world.beam.evaluate(state.positions, False).gradient.reshape(-1, 2)
        free = np.einsum("nab,nb->na", cons.projector, f)
        return float(np.max(np.abs(free))) <= h.equilibrium_force

    def phase_one(self) -> tuple[State, Budget, PhaseOne]:
        """Phase I with the scene's PD gains and, for figure 1, the constant-push hand.
        Raises SpringError unless it ends in the bent equilibrium at the target."""
        w = self.world
        h = w.scene.hand
        pd = self.bend(h.kp, h.kd, require_target=True)
        if pd.settle is None:
            raise SpringError(self._failure(pd), float(pd.times[-1]), "phase I (bending)")
        un_t = un_d = un_settle = None
        if h.kp > 0 or h.kd > 0:
            window = min(h.max_time, max(3.0 * pd.settle, 0.5))
            try:
                un = self.bend(0.0, 0.0, duration=window, require_target=False)
                un_t, un_d, un_settle = un.times, un.distance, un.settle
            except ConvergenceError:   # the constant push can fold the card: it never settles
                un_t, un_d = self.partial
        q = pd.state.positions
        hand = w.hand(h.kp, h.kd)
        push = hand.evaluate(pd.state.t, q, pd.state.velocities, w.beam.masses).force[0]
        deflection = bow(q)
        record = PhaseOne(pd.times, pd.distance, pd.settle,
                          abs(pd.distance[-1] - w.target) / w.target, w.target, w.feed_forward,
                          un_t, un_d, un_settle, end_load=float(push @ w.axis),
                          mid_deflection=deflection)
        return pd.state, pd.budget, record

    def _failure(self, pd: Bend) -> str:
        """Why phase I did not end in the bent equilibrium at the target."""
        w = self.world
        h = w.scene.hand
        q = pd.state.positions
        deflection = bow(q)
        error = abs(pd.distance[-1] - w.target) / w.target
        why = (f"phase I did not end in the bent equilibrium at the target within "
               f"hand.max_time = {h.max_time:g} s: end-to-end {pd.distance[-1]:.6g} m, target "
               f"{w.target:.6g} m (error {error:.3g}, hand.target_tolerance = "
               f"{h.target_tolerance:g}), mid-deflection {deflection:.3g} m")
        if deflection < 0.01 * w.card.length:
            why += ("; the card stayed straight (it did not buckle): raise "
                    "hand.perturbation_force or hand.perturbation_time")
        return why
