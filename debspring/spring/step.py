"""One accepted step of a cluster of moving cards, and the checks that accept it.

A step is taken by the contact solver, with the sleeping cards in reach (and any moving
card of another cluster in reach) as still partners. The sleeping cards it runs into, or
loads more than their support holds, wake, join the cluster, and the step is taken again.
It is then accepted, or halved (a ConvergenceError the scheduler catches) where

* its active sets did not reach consistency within the solver's passes, or a pass gave
  the cards more energy than anything on them could (:mod:`.energy_guard`);
* the mid-lines of two cards end crossed and did not at its start (a segment passed
  through the other card between its nodes, where no contact row could see it);
* an implicit Euler step creates energy through the curvature of the elastic energy along
  it (a card turned far in one step: IE_ENERGY_SLACK);
* card-card contacts do net work on the cards, or their plastic impulse or their friction
  does (CONTACT_ENERGY_SLACK), or the obstacles' normal impulses (the start reset and the
  reaction) give a card energy (OBSTACLE_ENERGY_SLACK);
* a card-card contact ends deeper than CONTACT_TOLERANCE (or, where it started deeper,
  deeper than at its start: halving does not change a depth that other rows squeeze in).

At the smallest step (MAX_HALVINGS) the run goes on and the step is counted: as
unresolved, deep, or forced (it makes energy by the implicit Euler, the card-contact
or the obstacle check).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import coupling
from ..errors import ConvergenceError
from .budget import Books, Scheme
from .contact_solver import ContactSolver, StepOutcome, box_pairs
from .deck import CardState, Deck, card_boxes, touching
from .sleeping import Sleeping
from .world import World, boxes_meet, near

Array = NDArray[np.float64]

#: How often a world step is split in two at most.
MAX_HALVINGS = 6
#: Largest depth (m) a card-card contact may end a step with before it is halved.
CONTACT_TOLERANCE = 5e-6
#: How much deeper (m) than at its start a contact that started deeper may end.
DEEPER = 1e-6
#: Energy (J) an implicit Euler step may create through the curvature of the elastic
#: energy along it before it is halved: 1e-3 of a card's spring energy (~10 mJ).
IE_ENERGY_SLACK = 1e-5
#: Work (J) card-card contacts may do on the cards of a step before it is halved: plastic
#: impacts and friction only take energy, and what the gap-closing rows put back is of
#: order 1e-9 J.
CONTACT_ENERGY_SLACK = 1e-6
#: Energy (J) the obstacles may give a card in a step before it is halved, node by node
#: (Books.obstacle_gain: the normal reactions' work and the plastic reset of the start
#: velocity, one contact impulse): they stand still, and pushing nodes out of a
#: penetration gives back below 2e-6 J (the default scene). A node that joined the floor,
#: left and joined again within one step stays held even where it is pulled (the rules'
#: way to end the passes); on a card landing flat at 3 m/s the floor so gave it 3e-3 J in
#: one step. Without the reset, a node the reset slowed and the reaction then pulled
#: seemed to gain what the reset had taken, at every step size (a forced step of the deck).
OBSTACLE_ENERGY_SLACK = 1e-5


def _contact_gain(work: dict[int, tuple[float, float, float]]) -> float:
    """The energy (J) the card-card contacts of a step give the cards: the largest of their
    whole work, of their plastic impulse's (the normal forces' work with the plastic reset
    of the start velocities, one impulse: Books.contact_work's first and third parts) and
    of friction's. Each of the two only takes energy (Moreau 1988), so neither may pass
    for the other: on the default deck two cards colliding in the air once had normal
    forces give 4.67e-3 J and friction take 4.70e-3 J in one step of 1 ms, and the books
    a negative contact dissipation."""
    if not work:
        return 0.0
    impulse = sum(w[0] + w[2] for w in work.values())
    friction = sum(w[1] for w in work.values())
    return max(impulse + friction, impulse, friction)


def _hand_forces(c: CardState) -> tuple:
    """The hand forces on card ``c`` as its books take them: its hand, if any."""
    return (c.hand,) if c.hand is not None else ()


class ClusterStep:
    """Steps a cluster of moving cards once, accepts or rejects the step and books it.

    Parameters
    ----------
    world, deck, books, sleeping : the run's
    solver : the ContactSolver
    """

    def __init__(self, world: World, deck: Deck, books: Books, sleeping: Sleeping,
                 solver: ContactSolver) -> None:
        self.world, self.deck, self.books = world, deck, books
        self.sleeping, self.solver = sleeping, solver
        self.h_c = world.contact_thickness

    def take(self, members: set[int], dt: float, depth: int) -> None:
        """Step the moving cards ``members`` (deck indices, grown by the cards it wakes) by
        ``dt`` (s) at halving level ``depth``; raise ConvergenceError to have it halved."""
        cards = self.deck.cards
        for _ in range(len(cards)):
            moving = [cards[k] for k in sorted(members)]
            fixed = {**self.sleeping.asleep_near(moving, dt), **self._outsiders_near(members, dt)}
            idx = set(members)
            q0 = {**fixed, **{c.index: c.state.positions for c in moving}}
            links = self.deck.links
            if len(links):
                # the pile's contacts, most of them of other cards: the members' first
                mine = touching(links, idx)
                if mine.any():
                    mine &= links.involving(idx | set(fixed))
                links = links.take(mine)
            links = coupling.refresh(links, q0, self.h_c)
            # no contact, no depth: most steps are a card's in the air
            start_depth = coupling.depth(links, q0, self.h_c) if len(links) else 0.0
            last = depth >= MAX_HALVINGS
            watch = None if last else self._watch(moving, dt)
            out = self.solver.step(moving, dt, links, fixed, not last, watch,
                                   closing=dt * 2 ** depth)
            woke = self.sleeping.wake_touched(out.trials) | \
                self.sleeping.wake_loaded(out.links, out.impact, dt)
            if not woke:
                break
            members |= woke | self._unstepped_near(woke, members, moving[0].state.t, dt)
        q1 = {**fixed, **{k: tr.state.positions for k, tr in out.trials.items()}}
        curvature, work = self._accept(moving, out, q0, q1, fixed, start_depth, dt, depth)
        self._commit(members, moving, out, curvature, work, dt)

    def _watch(self, moving: list[CardState], dt: float):
        """The implicit Euler energy check (IE_ENERGY_SLACK) on each pass's trial, for the
        contact solver: the curvature term settles within 10 % by the second pass and
        stays (measured on the 52-card deck), so a trial that fails it is halved at once,
        not after all the passes (and after every restart of the step with a card it
        woke: one step of the deck took 53 passes, five times to the end)."""
        start = {c.index: c.state.positions for c in moving}
        t = moving[0].state.t

        def watch(ends: dict[int, tuple[Array, Scheme]]) -> None:
            for k, (q1, scheme) in ends.items():
                term = self.books.curvature_term(start[k], q1, scheme.invariant)
                if term < -IE_ENERGY_SLACK:
                    raise ConvergenceError(f"implicit Euler step makes {-term:.3g} J of energy",
                                           time=t, dt=dt, residual=-term)
        return watch

    def _outsiders_near(self, members: set[int], dt: float) -> dict[int, Array]:
        """Moving cards of other clusters that a member may reach in a step of ``dt`` (s),
        by deck index: their positions (N, 2), m. Clusters keep apart cards that cannot
        meet within a world step, so these are the neighbours of a card this cluster woke
        that could not join it (stepped already, or at another time: the cluster is in a
        halved sub-step). They are still partners of infinite mass for the step, as
        sleeping cards are: seen, so that neither cluster passes through the other."""
        others = [o for o in self.deck.cards if o.moving and o.index not in members]
        if not others:
            return {}
        lo, hi = card_boxes(others)
        speed = np.array([o.top_speed() for o in others])
        hit = np.zeros(len(others), bool)
        for k in members:
            c = self.deck.cards[k]
            hit |= near(lo, hi, c.state.positions,
                        2.0 * self.h_c + 2.0 * dt * (speed + c.top_speed()))
        return {others[i].index: others[i].state.positions for i in np.flatnonzero(hit).tolist()}

    def _unstepped_near(self, woke: set[int], members: set[int], t0: float, dt: float) -> set[int]:
        """Moving cards of other clusters, not yet stepped from ``t0`` (s), that the cards
        ``woke`` woke may reach: they join the cluster, which a card woken by it may now
        touch."""
        out = set()
        for k in woke:
            w = self.deck.cards[k]
            for o in self.deck.cards:
                if o.index in members or o.index in woke or not o.moving or abs(o.state.t - t0) > 1e-12:
                    continue
                reach = 2.0 * self.h_c + 2.0 * dt * (o.top_speed() + w.top_speed())
                if boxes_meet(o.state.positions, w.state.positions, reach):
                    out.add(o.index)
        return out

    def _accept(self, moving: list[CardState], out: StepOutcome, q0, q1, fixed, start_depth: float,
                dt: float, depth: int) -> tuple[dict[int, float], dict]:
        """Raise ConvergenceError where the step must be halved (module docstring); return
        the implicit Euler curvature terms and the card-card contact work for the books."""
        last = depth >= MAX_HALVINGS
        t = moving[0].state.t
        if not all(tr.resolved for tr in out.trials.values()):
            if not last:
                raise ConvergenceError("the contact active sets did not settle within the step",
                                       time=t, dt=dt, residual=float("inf"))
            self.deck.stats["unresolved"] += 1
        self._check_crossing(moving, q0, q1, fixed, dt, last)
        # each card's curvature term and obstacles' gain, and its books for _commit, in one
        # call (the books' kernel), judged in the checks' order below
        terms = {c.index: self.books.step_terms(c, out.trials[c.index], dt,
                                                out.systems[c.index], _hand_forces(c))
                 for c in moving}
        curvature = {k: term for k, (term, _) in terms.items() if term is not None}
        forced = False
        for k, term in curvature.items():
            if term < -IE_ENERGY_SLACK:
                if not last:
                    raise ConvergenceError(f"implicit Euler step makes {-term:.3g} J of energy",
                                           time=t, dt=dt, residual=-term)
                forced = True
        work = self.books.contact_work(moving, out.trials, dt)
        made = _contact_gain(work)
        if made > CONTACT_ENERGY_SLACK:
            if not last:
                raise ConvergenceError(f"card contacts make {made:.3g} J of energy in a step",
                                       time=t, dt=dt, residual=made)
            forced = True
        for c in moving:
            given = terms[c.index][1]
            if given > OBSTACLE_ENERGY_SLACK:
                if not last:
                    raise ConvergenceError(f"the obstacles give a card {given:.3g} J in a step",
                                           time=t, dt=dt, residual=given)
                forced = True
        # kept at the smallest step although it makes energy: counted, as deep steps are
        self.deck.stats["forced"] += int(forced)
        deepest = coupling.depth(out.links, q1, self.h_c) if len(out.links) else 0.0
        if deepest > max(CONTACT_TOLERANCE, start_depth + DEEPER):
            if not last:
                raise ConvergenceError(f"card contact {deepest:.3g} m deep at the end of the step",
                                       time=t, dt=dt, residual=deepest)
            self.deck.stats["deep"] += 1
        return curvature, work

    def _check_crossing(self, moving: list[CardState], q0, q1, fixed, dt: float,
                        last: bool) -> None:
        """Halve a step at whose end the mid-lines of two cards cross and did not at its
        start (:func:`debspring.coupling.crossing`)."""
        for a, b in box_pairs([c.index for c in moving], q1, 2.0 * self.h_c, fixed):
            if a < b and coupling.crossing(q1[a], q1[b]) and not coupling.crossing(q0[a], q0[b]):
                if not last:
                    raise ConvergenceError(f"cards {a} and {b} cross",
                                           time=self.deck.cards[a].state.t, dt=dt,
                                           residual=float("inf"))
                self.deck.stats["deep"] += 1
                return

    def _commit(self, members: set[int], moving: list[CardState], out: StepOutcome,
                curvature: dict[int, float], work: dict, dt: float) -> None:
        """Book the accepted step and move the cards to its end."""
        for c in moving:
            trial = out.trials[c.index]
            # the books _accept's checks computed (trial.books), or the NumPy path's
            self.books.account(c.summary.budget, out.systems[c.index], c.state, trial.state,
                               trial.v_start, trial.reaction, dt, trial.scheme,
                               hand_forces=_hand_forces(c), trial=trial,
                               curvature=curvature.get(c.index))
        self.books.exchange(moving, work)
        masses = self.books.masses          # the beam's property computes them each time
        for c in moving:
            trial = out.trials[c.index]
            f = masses[:, None] * (trial.state.velocities - c.state.velocities)
            # |m dv| of each node as np.linalg.norm takes it, without its checks
            c.unbalanced = float(np.sqrt(np.add.reduce(f * f, axis=1)).max()) / dt
            c.state = trial.state
            c.contacts = trial.next_contacts if trial.next_contacts is not None else trial.contacts
        # this cluster's contacts replace its old ones; the other clusters' stay
        links = self.deck.links
        if not len(links) and not len(out.links):
            return          # no card touches another
        mine = touching(links, members)
        if not len(out.links) and not mine.any():
            return          # a card in the air: the pile's contacts stay as they are
        kept = links.take(~mine) if len(links) else links
        self.deck.links = kept.join(out.links)
