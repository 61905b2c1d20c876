"""The active-set passes of one step of the paper's contact solver
(:class:`~debspring.spring.mass_modification.MassModificationContact`): each pass solves
the cards whose contacts changed in the pass before, then applies the obstacles' join,
leave and friction rules (:mod:`debspring.contact_rules`) and the card-card rules
(:mod:`debspring.card_rules`) to its trial, and detects new card-card contacts; the
passes end when nothing changes (Wriggers 2006, ch. 6, the active set strategy).
:class:`~debspring.spring.semismooth_contact.SemismoothContact` keeps them for the
obstacles' rules alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .. import coupling, detect_kernel
from ..contact import ContactSet, impact_reset
from ..errors import ConvergenceError
from ..system import State
from .contact_solver import (ACTIVE_SET_ITERATIONS, CONTACT_COMPLIANCE, StepOutcome, Watch, box_pairs,
                             reset_energy)
from .deck import FLIGHT, CardState, Trial, components, selected, touching
from .energy_guard import EnergyGuard

if TYPE_CHECKING:        # the solver imports this module
    from .mass_modification import MassModificationContact

Array = NDArray[np.float64]


class Passes:
    """The active-set passes of one step (state shared by the passes)."""

    def __init__(self, solver: MassModificationContact, moving: list[CardState], dt: float,
                 links: coupling.CardContacts, fixed: dict[int, Array],
                 may_halve: bool = True, watch: Watch | None = None,
                 closing: float | None = None) -> None:
        self.s, self.dt, self.links, self.fixed = solver, dt, links, fixed
        self.closing = closing
        self.watch = watch
        self.masses = solver.masses
        self.cards = {c.index: c for c in moving}
        self.q0 = {**fixed, **{k: c.state.positions for k, c in self.cards.items()}}
        self.still_v = {k: np.zeros(p.shape, p.dtype) for k, p in fixed.items()}
        self.still_w = {k: np.zeros((len(p), 2, 2)) for k, p in fixed.items()}
        self.impact: dict[tuple[int, int], Array] = {}
        self.obs = {k: solver.obstacles.for_card(c) for k, c in self.cards.items()}
        self.sets = {}
        for k, c in self.cards.items():
            cs = c.contacts.copy()
            cs.drop([key for key in cs.states if key not in self.obs[k]])
            cs.prepare(self.obs[k], self.q0[k], dt)
            cs.begin_step()
            self.sets[k] = cs
        self.info, self.starts, self.v_reset, self.systems, self.steps = {}, {}, {}, {}, {}
        self.used, self.v_eval, self.impulses, self.schemes = {}, {}, {}, {}
        self.joint: dict[str, dict[int, Array]] = {"normal": {}, "tangential": {}}
        self.warm: dict[int, Array] = {}
        self.copied: set[int] = set()     # cards whose last v_reset copies their starts
        self.let_go: set = set()
        # cards pushed by a hand gain its work: their trials are not held to the bound
        self.guarded = may_halve and all(c.hand is None for c in moving)
        self._guard: EnergyGuard | None = None

    def solve(self) -> StepOutcome:
        dirty = set(self.cards)
        resolved = False
        stats = self.s.deck.stats
        # what the passes cost, counted: step attempts, and cards in them
        stats["solves"] = stats.get("solves", 0) + 1
        stats["card_solves"] = stats.get("card_solves", 0) + len(self.cards)
        for _ in range(ACTIVE_SET_ITERATIONS):
            stats["passes"] = stats.get("passes", 0) + 1
            stats["card_passes"] = stats.get("card_passes", 0) + len(dirty)
            changed = self._pass(dirty)
            if not changed:
                resolved = True
                break
            self._check_energy(dirty)
            if self.watch is not None:
                # each with the scheme its pass was solved with
                self.watch({k: (self.steps[k].state.positions, self.info[k][2]) for k in dirty
                            if not self.info[k][2].midpoint})
            dirty = set().union(*(g for g in components(sorted(self.cards), self._known())
                                  if changed & set(g)))
        trials = {k: self._trial(k, c, resolved) for k, c in self.cards.items()}
        return StepOutcome(trials, self.systems, self.links, self.impact)

    def _check_energy(self, dirty: set[int]) -> None:
        """Stop the passes (ConvergenceError: the step is halved) at a trial that gives the
        cards more energy than gravity and their elastic energy could."""
        if not self.guarded:
            return
        if self._guard is None:     # built at the first pass another follows: most steps take one
            self._guard = EnergyGuard(self.s.world.beam, self.s.world.scene.flight.gravity,
                                      {k: (c.state.positions, c.state.velocities)
                                       for k, c in self.cards.items()})
        made = self._guard.broken({k: (self.steps[k].state.positions, self.steps[k].state.velocities)
                                  for k in dirty})
        if made is not None:
            c = next(iter(self.cards.values()))
            raise ConvergenceError(f"an active-set pass gives the cards {made:.3g} J",
                                   time=c.state.t, dt=self.dt, residual=made)

    def _pass(self, dirty: set[int]) -> set[int]:
        """Solve the ``dirty`` cards once; return the cards whose contacts changed."""
        weights = {}
        for k in dirty:
            c = self.cards[k]
            # the card's contacts and the deck's links are the step's start ones: one scheme
            scheme = self.schemes.get(k) or self.schemes.setdefault(k, self.s.scheme(c))
            cons, v_start, de_n, friction = self._obstacle_terms(k, scheme.midpoint)
            self.starts[k] = v_start
            weights[k] = cons.weights(self.masses)
            self.info[k] = (cons, de_n, scheme, friction)
        own = self._impact_links(dirty)
        kicks = np.zeros(len(own))
        reset = coupling.plastic_reset({k: self.starts[k] for k in dirty},
                                       {**weights, **self.still_w}, own, self.q0, self.s.h_c,
                                       self.dt, self.fixed, kicks, self.closing)
        self.v_reset.update({k: reset[k] for k in dirty})
        # with no contact to reset, plastic_reset hands back copies of the start velocities
        self.copied = (self.copied | dirty) if not len(own) else (self.copied - dirty)
        self._impact_on_fixed(own, kicks, dirty)
        problems = {}
        for k in dirty:
            c = self.cards[k]
            cons, de_n, scheme, friction = self.info[k]
            self.systems[k] = self.s.system(c, friction)
            start = State(c.state.t, self.q0[k], self.v_reset[k], c.state.previous)
            problems[k] = scheme.integrator.problem(self.systems[k], start, self.dt, cons)
        self._solve_components(problems)
        return self._update(dirty)

    def _obstacle_terms(self, k: int, midpoint: bool) -> tuple:
        """Card ``k``'s obstacles in this pass: its constraints (the hand's with the
        contact rows), its start velocities (N, 2) m/s after the plastic impact and the
        kinetic energy that took (J), and the friction forces (given the start velocities
        for the ``midpoint`` rule). A card none of whose nodes is held (most cards of most
        passes) has no rows, no impact and no friction: the set is asked that once, not by
        each of the three."""
        c, cs, obs = self.cards[k], self.sets[k], self.obs[k]
        cons = cs.constraints(c.base, obs)
        if not cs.any_active():
            return cons, np.array(c.state.velocities, float), 0.0, {}
        v_start, de_n = impact_reset(c.state.velocities, cs, self.masses, obs)
        return cons, v_start, de_n, cs.friction(obs, v_start if midpoint else None)

    def _impact_links(self, dirty: set[int]) -> coupling.CardContacts:
        """The card-card contacts whose approach the pass's plastic impact cancels: those
        of the ``dirty`` cards."""
        return selected(self.links, touching(self.links, dirty))

    def _update(self, dirty: set[int]) -> set[int]:
        """Obstacles: join / leave / friction loads, per card; cards: the multipliers' signs
        and Coulomb's cone, then new penetrations."""
        changed = self._update_obstacles(dirty)
        self._update_links(changed)
        self._detect(dirty, changed)
        return changed

    def _update_obstacles(self, dirty: set[int]) -> set[int]:
        """The obstacles' join / leave / friction rules on each ``dirty`` card's trial; the
        cards whose contacts changed."""
        changed: set[int] = set()
        for k in dirty:
            cons, de_n, scheme, friction = self.info[k]
            s1 = self.steps[k].state
            impulse = self.masses[:, None] * (self.starts[k] - self.cards[k].state.velocities) / self.dt
            self.impulses[k] = impulse
            v_mean = 0.5 * (self.v_reset[k] + s1.velocities) if scheme.midpoint else s1.velocities
            self.v_eval[k] = v_mean
            self.used[k] = self.sets[k].copy()
            upd = self.sets[k].update(self.obs[k], self.q0[k], self.starts[k], s1.positions,
                                      s1.velocities, self.steps[k].reaction + impulse, self.dt,
                                      v_mean)
            if upd.changed or upd.friction_change >= 5e-2:
                changed.add(k)
            if scheme.midpoint and self.cards[k].phase == FLIGHT and self.sets[k].any_active():
                # it lands on the floor in this step: its plastic contacts there need the
                # step of a card that touches (scheme()); the midpoint rule booked a
                # landing's elastic energy as work of the floor, -2.5e-2 J in one step
                self.schemes[k] = self.s.settling
                changed.add(k)
        return changed

    def _update_links(self, changed: set[int]) -> None:
        """The card-card rules on the trial: tensile contacts leave, Coulomb's cone
        switches stick and slip; the cards they touch join ``changed``."""
        if len(self.links):
            _, slip = coupling.relative_velocity(self.links, {**self.still_v, **self.v_eval})
            before = self.links
            self.links, moved = coupling.apply_rules(self.links, self.s.mu, slip, self.let_go)
            changed.update(before.a[moved].tolist() + before.b[moved].tolist())

    def _detect(self, dirty: set[int], changed: set[int]) -> None:
        """New card-card contacts where a node of a trial lies inside another card; the
        cards they join are added to ``changed``."""
        q1 = {**self.fixed, **{k: s.state.positions for k, s in self.steps.items()}}
        # pairs neither of whose cards moved since the last pass have nothing new
        pairs = [(a, b) for a, b in box_pairs(sorted(self.cards), q1, 2.0 * self.s.h_c, self.fixed)
                 if a in dirty or b in dirty]
        pairs = coupling.may_detect(pairs, self.q0, q1, self.s.h_c)
        found = detect_kernel.candidates(pairs, self.q0, q1, self.s.h_c, self._known(),
                                         coupling.JOIN_DEPTH, coupling.COVERED_DEPTH,
                                         coupling.NODE_TOUCH) if pairs else None
        if found is not None:
            self._take_found(found, changed)
            return
        known = None
        for a, b in pairs:
            known = self._known() if known is None else known
            new = coupling.detect(a, b, self.q0, q1, self.s.h_c, known)
            if len(new):
                self._joined(new)
                known = known.join(new)
                changed.update((a, b))
                if a in self.sets:
                    self._lift_off_ground(self.sets[a], new)

    def _take_found(self, found: coupling.CardContacts, changed: set[int]) -> None:
        """Take the new contacts of one compiled search, pair by pair in its order (as the
        search pair by pair takes them); their cards join ``changed``."""
        if not len(found):
            return
        pair = found.a * (int(max(found.a.max(), found.b.max())) + 1) + found.b
        starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
        for lo, hi in zip(starts.tolist(), starts[1:].tolist() + [len(found)]):
            new = found.take(np.arange(lo, hi))
            a, b = int(new.a[0]), int(new.b[0])
            self._joined(new)
            changed.update((a, b))
            if a in self.sets:
                self._lift_off_ground(self.sets[a], new)

    def _known(self) -> coupling.CardContacts:
        """The contacts a new detection must not repeat."""
        return self.links

    def _joined(self, new: coupling.CardContacts) -> None:
        """Take the contacts a detection found."""
        self.links = self.links.join(new)

    def _trial(self, k: int, c: CardState, resolved: bool) -> Trial:
        cons, de_n, scheme, friction = self.info[k]
        s1 = self.steps[k].state
        t, q, v = scheme.point(c.state, s1, self.v_reset[k])
        ff = {key: f.evaluate(t, q, v, self.masses).force for key, f in friction.items()}
        zero = np.zeros(q.shape, q.dtype)   # (np.zeros_like costs five times as much)
        extra = (self.joint["normal"].get(k, zero), self.joint["tangential"].get(k, zero))
        impulse = self.impulses[k]       # of the card's last pass, from its start velocities
        # the books use the contacts the step was solved with; the next step starts from
        # the updated ones
        tr = Trial(s1, self.used[k], self.steps[k].reaction, self.v_reset[k], de_n, friction, ff,
                   extra, resolved, impulse, scheme, next_contacts=self.sets[k])
        tr.card_reset = reset_energy(self.masses, self.v_reset[k], self.starts[k], k in self.copied)
        return tr

    def _impact_on_fixed(self, links: coupling.CardContacts, kicks: Array, dirty) -> None:
        """Record the force (N, 2) that the impact impulses ``kicks`` of a pass (N s, one
        per contact of ``links``, along its normal) put on each fixed card, over dt, by
        (fixed card, moving card)."""
        for key in [key for key in self.impact if key[1] in dirty]:
            del self.impact[key]
        for k in self.fixed:
            for side, other in ((links.a, links.b), (links.b, links.a)):
                mine = side == k
                sign = 1.0 if side is links.a else -1.0
                for m in set(other[mine].tolist()):
                    sel = mine & (other == m)
                    f = sign * (kicks[sel][:, None] * links.normal[sel]).sum(axis=0) / self.dt
                    self.impact[(k, m)] = self.impact.get((k, m), np.zeros(2)) + f

    def _lift_off_ground(self, contacts: ContactSet, new: coupling.CardContacts) -> None:
        """A node that lands on another card is held by that card, not by the ground under
        it: the ground contact it joined in the same trial (through the card) is dropped."""
        g = contacts.states.get("ground")
        if g is None:
            return
        up = new.normal @ self.s.world.ground.normal > 0.7
        g.mode[new.node[up]] = 0

    def _solve_components(self, problems: dict) -> None:
        """Solve the cards of ``problems``: every set joined by contacts together (with the
        fixed cards they touch), lone cards alone, each from its warm start; raise
        ConvergenceError (the step is halved) when a solve fails."""
        links = self.links
        for group, mask in self._joined_groups(problems, links):
            sub = links.take(mask)
            sol = coupling.joint_solve({k: problems[k] for k in group}, sub, self.s.mu, self.s.h_c,
                                       compliance=CONTACT_COMPLIANCE,
                                       start={k: self.warm[k] for k in group if k in self.warm},
                                       fixed=self.fixed, closing=self.closing)
            self._take_joint(group, problems, sol, "joint")
            coupling.store_forces(sub, self.s.mu, sol.force)
            links.force_n[mask] = sub.force_n
            links.force_t[mask] = sub.force_t

    def _joined_groups(self, problems: dict, links: coupling.CardContacts):
        """Solve each card of ``problems`` that no contact of ``links`` joins alone; yield
        every other set of cards ``links`` join, with the mask of its contacts."""
        options = self.s.flying.integrator.newton_options
        for group in components(sorted(problems), links):
            mask = touching(links, group) if len(links) else np.zeros(0, bool)
            if len(group) == 1 and not mask.any():
                self._solve_alone(group[0], problems[group[0]], options)
                continue
            yield group, mask

    def _take_joint(self, group: list[int], problems: dict, sol, what: str) -> None:
        """Keep the ``what`` ("joint", "semismooth") solve ``sol`` of the cards ``group``:
        their steps, warm starts and card-card forces; raise ConvergenceError (the step is
        halved) where it did not converge (None)."""
        if sol is None:
            p = problems[group[0]]
            raise ConvergenceError(f"the {what} step of cards {group} did not converge",
                                   time=p.state.t, dt=p.dt, residual=float("inf"))
        for k in group:
            self.steps[k] = problems[k].finish(sol.x[k], sol.iterations)
            self.warm[k] = sol.x[k]
            self.joint["normal"][k] = sol.normal[k]
            self.joint["tangential"][k] = sol.tangential[k]

    def _solve_alone(self, k: int, p, options) -> None:
        p.extra = None
        step, residual = p.solve(options, self.warm.get(k))
        if step is None:
            raise ConvergenceError("a card's step did not converge", time=p.state.t,
                                   dt=p.dt, residual=residual)
        self.steps[k] = step
        self.warm[k] = step.state.velocities.ravel()
        self.joint["normal"].pop(k, None)
        self.joint["tangential"].pop(k, None)
