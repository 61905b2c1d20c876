"""The energy books of every card: each step's work of every force, summed with the
integrator's own quadrature, against the state energies.

kinetic + elastic + gravitational = initial + hand work + exchange
                                    - (damping + drag + friction + contact + numerical)

where ``exchange`` is the energy other cards passed on through contact (their work on the
card, less its share of what they dissipated); it sums to zero over the deck. A scheme
pairs an integrator with the quadrature under which its books close:

* the energy-conserving midpoint (Gonzalez 1996): work h F(q_mid, v_mid) . v_mid, exact
  for the discrete gradient;
* implicit Euler: work h F(q1, v1) . v1, and its own loss from its discrete energy identity,
  1/2 m |v1 - v0|^2 + (grad U(q1) . dq - dU) (Hairer, Lubich & Wanner 2006, ch. VII);
* invariant Euler (:mod:`debspring.invariant_euler`): the same, with the stretching's
  share of grad U(q1) . dq taken as the scheme's force does, sum U'(s1) (s1 - s0).

A step's books and its checks' energy terms take one compiled call where numba is
available (:mod:`.books_kernel`; a cluster step's in its checks, booked once accepted);
the NumPy code here is their reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter

import numpy as np
from numpy.typing import NDArray

from ..damping import dashpot_force, make_damped_integrator
from ..forces import ViscousDamping
from ..integrators import Integrator
from ..invariant_euler import stretch_work
from ..system import State, System
from . import books_calls, books_kernel
from .deck import CardState, Trial
from .results import Budget
from ..contact import tangent_of

Array = NDArray[np.float64]

#: Configurations whose elastic energy the books remember (a cluster's cards, start and end).
RECENT = 16


@dataclass(frozen=True)
class Scheme:
    """An integrator and its energy-budget quadrature: ``midpoint`` evaluates the work at
    the step's midpoint, otherwise at its end, with the scheme's own loss booked as
    ``numerical``; ``invariant``: its stretching force is that of invariant Euler."""

    integrator: Integrator
    midpoint: bool
    invariant: bool = False

    def point(self, s0: State, s1: State, v_start: Array) -> tuple[float, Array, Array]:
        """Time (s), positions (m) and velocities (m/s) at which the step's work is taken."""
        if self.midpoint:
            return (0.5 * (s0.t + s1.t), 0.5 * (s0.positions + s1.positions),
                    0.5 * (v_start + s1.velocities))
        return s1.t, s1.positions, s1.velocities


def make_scheme(name: str, model) -> Scheme:
    """The scheme of integrator ``name`` with the scene's material damping; no halving
    inside the integrator: the scene halves whole steps, so the books see every step."""
    integ = make_damped_integrator(name, model.axial_damping, max_halvings=0,
                                   beta_bend=model.bending_damping)
    return Scheme(integ, name == "energy-midpoint", name == "invariant-euler")


class Books:
    """Books the steps of the deck's cards into their :class:`Budget`.

    Parameters
    ----------
    world : the :class:`~debspring.spring.world.World`.
    """

    def __init__(self, world) -> None:
        self.world = world
        self.beam = world.beam
        self.masses = world.beam.masses        # a property that computes them: once
        self.model = world.scene.model
        self._recent: list[tuple[Array, Array, float]] = []
        self._consts: Array | None = None      # books_kernel.pack's, at the first use
        self._hand_rows: dict = {}

    def _constants(self) -> Array:
        """The world's constants as the compiled books take them (:func:`.books_kernel.pack`)."""
        if self._consts is None:
            flight = getattr(self.world.scene, "flight", None)
            self._consts = books_kernel.pack(
                self.beam, self.model, getattr(self.world, "drag", None),
                0.0 if flight is None else flight.gravity,
                0.0 if flight is None else flight.ground_height)
        return self._consts

    def _elastic(self, q: Array) -> float:
        """The beam's elastic energy at ``q`` (N, 2), J, remembered for the last few
        configurations (a step's end is booked by ``curvature_term`` and ``energies``,
        and is the next step's start)."""
        for known, copy, energy in self._recent:
            if known is q and np.array_equal(copy, q):
                return energy
        terms = self.beam.elements(q, False)     # the energy alone, without its gradient
        return self._remember(q, float(terms.stretch_energy.sum()) + float(terms.bend_energy.sum()))

    def _remember(self, q: Array, energy: float) -> float:
        self._recent = [(q, q.copy(), energy)] + self._recent[:RECENT - 1]
        return energy

    def energies(self, budget: Budget, state: State) -> None:
        """Refresh the state energies of ``budget`` (J) from ``state``."""
        m = self.masses
        sc = self.world.scene
        budget.kinetic = 0.5 * float(np.einsum("n,na,na->", m, state.velocities, state.velocities))
        budget.elastic = self._elastic(state.positions)
        budget.gravitational = sc.flight.gravity * float(
            m @ (state.positions[:, 1] - sc.flight.ground_height))

    def curvature_term(self, q0: Array, q1: Array, invariant: bool = False) -> float:
        """grad U(q1) . (q1 - q0) - (U(q1) - U(q0)), J: the part of implicit Euler's energy
        loss that the elastic energy's curvature along the step makes. Non-negative where U
        is convex along the step; a card turning far in one step (a hard landing) makes
        it negative, and the step is then too long. With ``invariant`` (invariant Euler)
        the stretching's share is non-negative for any step, and only bending can make
        the term negative."""
        if books_kernel.available():
            return books_calls.curvature(self._constants(), q0, q1, invariant)
        if not invariant:
            at_end = self.beam.evaluate(q1, False)
            du = self._remember(q1, at_end.energy) - self._elastic(q0)
            return float(at_end.gradient @ (q1 - q0).ravel()) - du
        terms = self.beam.elements(q1, False)
        u1 = float(terms.stretch_energy.sum()) + float(terms.bend_energy.sum())
        du = self._remember(q1, u1) - self._elastic(q0)
        bend = self.beam.layout.gradient(np.zeros_like(terms.stretch_grad), terms.bend_grad)
        return float(bend @ (q1 - q0).ravel()) + stretch_work(self.beam, q0, q1) - du

    def account(self, budget: Budget, system: System, s0: State, s1: State, v_start: Array,
                reaction: Array, dt: float, scheme: Scheme, hand_forces=(),
                trial: Trial | None = None, curvature: float | None = None) -> None:
        """Add the step's work of every force to ``budget`` and refresh its energies
        (``curvature``: the step's :meth:`curvature_term`, where already computed). A
        ``trial`` whose compiled checks computed its books (:meth:`step_terms`) has them
        booked as they are."""
        if books_kernel.available() and system.beam is self.beam:   # the packed masses
            return self._account_compiled(budget, system, s0, s1, v_start, reaction, dt, scheme,
                                          hand_forces, trial)
        t, q, v = scheme.point(s0, s1, v_start)
        m = system.masses
        if not scheme.midpoint:
            dv = s1.velocities - v_start
            if curvature is None:
                curvature = self.curvature_term(s0.positions, s1.positions, scheme.invariant)
            budget.numerical += 0.5 * float(np.einsum("n,na,na->", m, dv, dv)) + curvature

        def work(force: Array) -> float:
            return dt * float(np.einsum("na,na->", force, v))

        for f in hand_forces:
            budget.hand += work(f.evaluate(t, q, v, m).force)
        budget.drag -= work(self.world.drag.evaluate(t, q, v, m).force)
        for f in system.forces:
            if isinstance(f, ViscousDamping):
                budget.damping -= work(f.evaluate(t, q, v, m).force)
        if self.model.axial_damping > 0.0 or self.model.bending_damping > 0.0:
            budget.damping -= work(dashpot_force(self.beam, q, v, self.model.axial_damping,
                                                 self.model.bending_damping))
        if trial is None:
            budget.hand += work(reaction)      # the fingers and the roller (no work when held)
        else:
            self._contacts(budget, trial, reaction, dt, v, work)
        self.energies(budget, s1)

    def _forces(self, system: System, s0: State, s1: State, v_start: Array, scheme: Scheme,
                hand_forces, trial: Trial | None) -> books_calls.Forces:
        """The forces of a step's compiled books (:class:`.books_calls.Forces`): the hand
        at the scheme's time, the system's viscous damping and the trial's friction."""
        t = 0.5 * (s0.t + s1.t) if scheme.midpoint else s1.t
        hands, others = books_calls.hand_terms(
            hand_forces, t, lambda: (*scheme.point(s0, s1, v_start), system.masses),
            self._hand_rows)
        rate = 0.0
        for f in system.forces:
            if isinstance(f, ViscousDamping):
                rate += f.rate
        friction = () if trial is None else list(trial.friction_force.values())
        return books_calls.Forces(hands, others, rate, books_calls.friction_array(friction))

    def _compiled(self, system: System, s0: State, s1: State, v_start: Array, reaction: Array,
                  dt: float, scheme: Scheme, hand_forces, trial: Trial | None, book: bool):
        """The one compiled call of a step (:func:`.books_calls.step`): its checks' terms,
        the obstacles' with a ``trial`` (none without), and its books where ``book``."""
        forces = self._forces(system, s0, s1, v_start, scheme, hand_forces, trial) if book else None
        contacts, impulse = (None, reaction) if trial is None else (trial.contacts, trial.impulse)
        return books_calls.step(self._constants(), s0.positions, s1.positions, s0.velocities,
                                v_start, s1.velocities, impulse, reaction, dt, scheme.midpoint,
                                scheme.invariant, contacts, forces)

    def _account_compiled(self, budget: Budget, system: System, s0: State, s1: State,
                          v_start: Array, reaction: Array, dt: float, scheme: Scheme,
                          hand_forces, trial: Trial | None) -> None:
        """:meth:`account` by the compiled books: a trial's as its checks computed them,
        else in one call (phase I; a trial the compiled checks did not book gets its
        obstacles' work from that call too)."""
        figures = None if trial is None else trial.books
        if figures is None:
            _, work, _, figures = self._compiled(system, s0, s1, v_start, reaction, dt, scheme,
                                                 hand_forces, trial, True)
        else:
            work = trial.obstacle_work          # of the same call as the figures
        numerical, hand, drag, damping, friction, kinetic, elastic, gravitational = figures
        if not scheme.midpoint:
            budget.numerical += numerical
        budget.hand += hand
        budget.drag += drag
        budget.damping += damping
        if trial is not None:
            budget.contact -= work[0]
            budget.friction -= work[1]
            budget.friction -= friction
            budget.contact -= trial.reset_normal
        budget.kinetic, budget.elastic, budget.gravitational = kinetic, elastic, gravitational

    def step_terms(self, card: CardState, trial: Trial, dt: float, system: System,
                   hand_forces=()) -> tuple[float | None, float]:
        """The energy terms of the acceptance checks of ``card``'s step ``trial`` of ``dt``
        (s) under ``system`` and ``hand_forces``: its :meth:`curvature_term` (None for the
        midpoint scheme) and what the obstacles give it (:meth:`obstacle_gain`), J; sets
        ``trial.obstacle_work``. The compiled books compute in the same call the step's
        books (:meth:`account`'s figures), kept as ``trial.books`` for :meth:`account`
        to book once the step is accepted: a rejected step books nothing."""
        scheme, s0, s1 = trial.scheme, card.state, trial.state
        if books_kernel.available():
            book = system.beam is self.beam     # the packed masses (as account asks)
            curv, trial.obstacle_work, given, trial.books = self._compiled(
                system, s0, s1, trial.v_start, trial.reaction, dt, scheme, hand_forces, trial,
                book)
            return (None if scheme.midpoint else curv), given
        curv = None if scheme.midpoint else self.curvature_term(s0.positions, s1.positions,
                                                                 scheme.invariant)
        _, _, v = scheme.point(s0, s1, trial.v_start)
        trial.obstacle_work = Books.obstacle_work(trial, trial.reaction, dt, v)
        return curv, Books.obstacle_gain(trial, s0.velocities, dt, self.masses)

    @staticmethod
    def _contacts(budget: Budget, trial: Trial, reaction: Array, dt: float, v: Array,
                  work) -> None:
        """The obstacles' normal and friction work, and the hand's through its rows."""
        normal, friction, held, _ = trial.obstacle_work or Books.obstacle_work(trial, reaction, dt, v)
        budget.contact -= normal
        budget.friction -= friction
        for f in trial.friction_force.values():
            budget.friction -= work(f)
        # card-card forces (trial.extra) are booked by exchange(); base constraints
        # (fingers and roller of a held card): their reaction on nodes without contacts
        budget.hand += work(np.where(held[:, None], 0.0, reaction))
        budget.contact -= trial.reset_normal

    @staticmethod
    def obstacle_work(trial: Trial, reaction: Array, dt: float, v: Array
                      ) -> tuple[float, float, NDArray[np.bool_], Array]:
        """The work (J) of the obstacles' normal reactions and of their exact (stick/slip)
        friction on a card over a step, at the scheme's velocities ``v`` (N, 2), m/s, the
        nodes (N,) that some obstacle holds and the normal reactions' work on each (N,), J.
        The obstacles stand still: their normal reactions only take energy, but for what
        pushing a node out of a penetration gives back (measured below 2e-6 J a step on the
        default scene)."""
        held = np.zeros(len(v), bool)
        node_normal = np.zeros(len(v))
        normal = friction = 0.0
        if not trial.contacts.any_active():      # a card in the air: nothing to split
            return normal, friction, held, node_normal
        parts = trial.contacts.split_reaction(reaction)
        for key, st in trial.contacts.states.items():
            act = st.active
            if not act.any():        # no work, no node held
                continue
            held |= act
            n = st.normal
            rn, rt = parts[key]
            power = rn * np.einsum("na,na->n", n, v)
            normal += dt * float(np.sum(power[act]))
            node_normal[act] += dt * power[act]
            friction += dt * float(np.sum(rt[act] * np.einsum("na,na->n", tangent_of(n), v)[act]))
        return normal, friction, held, node_normal

    @staticmethod
    def obstacle_gain(trial: Trial, v0: Array, dt: float, masses: Array) -> float:
        """The energy (J) the obstacles give a card over a step, node by node: the work of
        their normal reactions (``trial.obstacle_work``) plus the kinetic energy change of
        the plastic reset of the node's start velocity ``v0`` (N, 2), m/s, by
        ``trial.impulse`` (:func:`debspring.contact.impact_reset`), the positive parts
        summed. The reset and the reaction are one impulse of a plastic contact (Moreau
        1988), and the leave rule judges them together: a node the reset slowed more than
        the step slows it is pulled by the reaction to close its gap, and gets back part
        of what the reset took; a reset that speeds a node up to close its gap gives."""
        gain = trial.obstacle_work[3]
        if trial.impulse.any():
            v_reset = v0 + trial.impulse * (dt / masses[:, None])
            gain = gain + 0.5 * masses * (np.einsum("na,na->n", v_reset, v_reset)
                                          - np.einsum("na,na->n", v0, v0))
        return float(np.maximum(gain, 0.0).sum())

    @staticmethod
    def contact_work(moving: list[CardState], trials: dict[int, Trial],
                     dt: float) -> dict[int, tuple[float, float, float]]:
        """The work (J) of the card-card forces of a step on each card they acted on: of
        the normal forces, of friction, and of the plastic reset of its start velocity."""
        start = {c.index: c.state for c in moving}
        # count_nonzero: one C call where any() goes through NumPy's Python reductions
        pool = [k for k, tr in trials.items() if np.count_nonzero(tr.extra[0])
                or np.count_nonzero(tr.extra[1]) or tr.card_reset != 0.0]
        work = {}
        for k in pool:
            tr = trials[k]
            _, _, v = tr.scheme.point(start[k], tr.state, tr.v_start)
            en, et = tr.extra
            work[k] = (dt * float(np.einsum("na,na->", en, v)),
                       dt * float(np.einsum("na,na->", et, v)), tr.card_reset)
        return work

    @staticmethod
    def exchange(moving: list[CardState], work: dict[int, tuple[float, float, float]]) -> None:
        """Book the card-card contact forces (their ``work`` on each card): what they do on
        each card is energy moved between cards (``exchange``), less an equal share of what
        they dissipate overall (``contact``: the plastic normal impacts; ``friction``)."""
        pool = list(work)
        budgets = {c.index: c.summary.budget for c in moving}
        for part, name in ((0, "contact"), (1, "friction"), (2, "contact")):
            lost = -sum(w[part] for w in work.values())
            for k in pool:
                b = budgets[k]
                b.exchange += work[k][part] + lost / len(pool)
                setattr(b, name, getattr(b, name) + lost / len(pool))

    @staticmethod
    def settle(c: CardState, mechanism: str) -> None:
        """A card put to sleep loses its last (small) kinetic energy to ``mechanism``.

        Its velocities are zeroed where it stands, so its elastic and gravitational
        energies stay those the account of its last step booked at these positions (a
        card's state changes only by accounted steps): recomputing them cost a NumPy
        evaluation of the beam each time the held card is put back to sleep in the hand,
        at most once a world step of a release."""
        b = c.summary.budget
        setattr(b, mechanism, getattr(b, mechanism) + b.kinetic)
        b.kinetic = 0.0

    @staticmethod
    def deck_totals(cards: list[CardState], columns) -> list[float]:
        """The deck's sum of each budget entry named in ``columns``, J."""
        get = attrgetter(*columns)
        rows = [get(c.summary.budget) for c in cards]      # a tuple a card (one a column)
        if len(columns) == 1:
            rows = [(r,) for r in rows]
        # summed card by card in deck order, as getattr column by column did (the same bits)
        return [sum(col) for col in zip(*rows)] if rows else [0] * len(columns)
