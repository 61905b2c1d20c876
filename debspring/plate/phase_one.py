"""Phase I of the plate card: it bends (and twists) in the hand (paper sec. 2.2).

The fingers hold the top edge still; the thumb holds the bottom edge: each of its nodes
slides freely along the card axis and is pushed along it by its share of the PD hand
(:class:`debspring.plate.hand.PlateHand`), while across the axis it moves with the
thumb's edge, which turns about the axis by ``hand.twist``
(prescribed velocities by mass modification, :meth:`Constraints.slide_along`; Baraff &
Witkin 1998, sec. 5), over TWIST_TIME from when the push has taken the card half-way to
the target (:meth:`PlateFrame.twist_rate`). A sin^2 pulse across the middle row picks the bow toward the front.
The phase ends, as the beam's, in the bent equilibrium: every node slower than
``hand.equilibrium_speed``, the out-of-balance force of every row across the width below
``hand.equilibrium_force`` and the mean end-to-end distance within
``hand.target_tolerance`` of the target.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..constraints import Constraints
from ..errors import ConvergenceError
from ..forces import ViscousDamping
from ..spring.results import Budget, PhaseOne, SpringError
from ..system import State, System
from .hand import INTEGRAL_TIME, TWIST_TIME, PlateHand, RowPulse, edge_weights

Array = NDArray[np.float64]

#: How often a step Newton cannot solve is split in two.
MAX_HALVINGS = 6


def twist_angle(positions: Array, nx: int, ny: int) -> float:
    """The card's twist, degrees: the angle from its top edge (x = L) to its bottom edge
    (x = 0), each the vector across the width, about the chord from the bottom edge's
    centre to the top edge's, after projecting both on the plane normal to the chord."""
    grid = np.asarray(positions, float).reshape(ny, nx, 3)
    bottom, top = grid[:, 0], grid[:, -1]
    c = top.mean(axis=0) - bottom.mean(axis=0)
    c /= np.linalg.norm(c)
    e0, e1 = bottom[-1] - bottom[0], top[-1] - top[0]
    e0, e1 = e0 - (e0 @ c) * c, e1 - (e1 @ c) * c
    return math.degrees(math.atan2(float(c @ np.cross(e1, e0)), float(e1 @ e0)))


class PlateBending:
    """Phase I of the plate card of a :class:`~debspring.plate.spring.PlateSpring` ``run``
    (its model, frame, forces, scheme, books and counters)."""

    def __init__(self, run) -> None:
        self.run = run
        self.partial: tuple[list, list] = ([], [])
        self.twist_start: float | None = None

    def hand(self) -> PlateHand:
        r, h = self.run, self.run.scene.hand
        f = r.frame
        return PlateHand(f.bottom, edge_weights(r.model.mesh), f.fingers, f.axis, f.target,
                         r.feed_forward, h.kp, h.kd, h.ramp_time)

    def pulse(self) -> RowPulse:
        r, h = self.run, self.run.scene.hand
        mesh = r.model.mesh
        i = int(round(h.perturbation_position * (mesh.nx - 1)))
        row = np.arange(mesh.ny) * mesh.nx + i
        return RowPulse(row, edge_weights(mesh), h.perturbation_force * r.frame.front,
                        h.perturbation_time)

    def constraints(self) -> Constraints:
        f = self.run.frame
        return Constraints(self.run.model.n_nodes, 3).fix(f.top).slide_along(f.bottom, f.axis)

    def bend(self) -> tuple[State, Budget, PhaseOne]:
        """Run phase I; SpringError unless it ends in the bent equilibrium at the target."""
        r, h = self.run, self.run.scene.hand
        hand, pulse = self.hand(), self.pulse()
        extra = [ViscousDamping(h.damping)] if h.damping > 0.0 else []
        cons = self.constraints()
        q = r.frame.straight()
        state = State(0.0, q, np.zeros_like(q))
        budget = Budget()
        r.books.energies(budget, state)
        budget.initial = budget.total
        times, dist = [0.0], [hand.distance(q)]
        self.partial = (times, dist)
        settle = None
        settle_start = max(h.perturbation_time, h.ramp_time)
        halfway = r.frame.length - 0.5 * (r.frame.length - r.frame.target)
        for _ in range(int(math.ceil(h.max_time / h.dt - 1e-9))):
            system = System(r.model, [r.gravity, r.drag, *extra, hand, pulse])
            state = self._held_step(system, state, h.dt, cons, budget, (hand, pulse))
            times.append(state.t)
            dist.append(hand.distance(state.positions))
            if self.twist_start is None and dist[-1] <= halfway:
                self.twist_start = state.t
            hand = replace(hand, bias=hand.bias + h.kp / INTEGRAL_TIME
                           * (dist[-1] - r.frame.target) * h.dt)
            near = abs(dist[-1] - r.frame.target) <= h.target_tolerance * r.frame.target
            turned = self.twist_start is not None and state.t >= self.twist_start + TWIST_TIME
            if state.t >= settle_start and near and (turned or r.frame.twist == 0.0) \
                    and self.in_equilibrium(system, state, cons):
                settle = state.t
                break
        if settle is None:
            raise SpringError(
                f"phase I of the plate did not end in the bent equilibrium at the target within "
                f"hand.max_time = {h.max_time:g} s: end-to-end {dist[-1]:.6g} m, target "
                f"{r.frame.target:.6g} m (hand.target_tolerance = {h.target_tolerance:g})",
                state.t, "phase I (bending)")
        return state, budget, self._record(hand, state, times, dist, settle)

    def _record(self, hand: PlateHand, state: State, times, dist, settle) -> PhaseOne:
        r = self.run
        q = state.positions
        mesh = r.model.mesh
        mid = q.reshape(mesh.ny, mesh.nx, 3)[mesh.ny // 2]
        chord = (mid[-1] - mid[0]) / np.linalg.norm(mid[-1] - mid[0])
        rel = mid - mid[0]
        deflection = float(np.max(np.linalg.norm(rel - np.outer(rel @ chord, chord), axis=1)))
        push = hand.evaluate(state.t, q, state.velocities, r.model.masses).force.sum(0) \
            @ r.frame.axis
        return PhaseOne(np.array(times), np.array(dist), settle,
                        abs(dist[-1] - r.frame.target) / r.frame.target, r.frame.target,
                        r.feed_forward, end_load=float(push), mid_deflection=deflection)

    def _held_step(self, system: System, state: State, dt: float, cons: Constraints,
                   budget: Budget, hand_forces, depth: int = 0) -> State:
        """One accounted step in the hand (the thumb's edge turning), halved where Newton
        fails."""
        r = self.run
        rate = r.frame.twist_rate(state.t + dt, self.twist_start)
        cons.velocity[r.frame.bottom] = r.frame.twist_velocity(state.positions, rate)
        try:
            step = r.flying.advance(system, state, dt, cons)
        except ConvergenceError:
            if depth >= MAX_HALVINGS:
                raise
            mid = self._held_step(system, state, 0.5 * dt, cons, budget, hand_forces, depth + 1)
            return self._held_step(system, mid, 0.5 * dt, cons, budget, hand_forces, depth + 1)
        r.books.account(budget, system, state, step.state, state.velocities, step.reaction, dt,
                        r.flying_midpoint, hand_forces=hand_forces)
        r.stats["steps"] += 1
        return step.state

    def in_equilibrium(self, system: System, state: State, cons: Constraints) -> bool:
        """Every node slower than hand.equilibrium_speed and every row's free force
        (summed across the width) below hand.equilibrium_force."""
        h, mesh = self.run.scene.hand, self.run.model.mesh
        if float(np.max(np.linalg.norm(state.velocities, axis=1))) > h.equilibrium_speed:
            return False
        ext = system.external(state.t, state.positions, state.velocities).force
        f = ext - self.run.model.evaluate(state.positions, False).gradient.reshape(-1, 3)
        free = np.einsum("nab,nb->na", cons.projector, f).reshape(mesh.ny, mesh.nx, 3)
        return float(np.max(np.abs(free.sum(axis=0)))) <= h.equilibrium_force
