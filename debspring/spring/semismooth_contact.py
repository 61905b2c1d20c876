"""The semismooth contact solver: card-card contact and Coulomb friction resolved inside
each joint Newton solve (:mod:`debspring.semismooth`), obstacles by mass modification.

At the start of a step every node that may reach another card within it becomes a
candidate contact: a node whose predicted end position (its start position advanced by
its start velocity over the step) lies within CANDIDATE_GAP of the other card's face.
The candidates and the contacts kept from the last step are the rows of one semismooth
solve, which finds which are active and which stick or slip. The plastic impact at the
step's start (:func:`debspring.card_impact.plastic_reset`) acts on the kept contacts and
on the candidates whose approach would close their gap within the step. Active-set passes
are left only for what the solve cannot see: the obstacles' rules (the floor, the thumb,
the stack; :mod:`debspring.contact_rules`), and a node that goes through another card
where no candidate was (a new contact, as the mass-modification solver finds it; found a
second time within a step it stays active for the rest of it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import card_impact_kernel, coupling, detect_kernel
from ..contact_rows import _relative, make_rows
from ..semismooth import semismooth_solve
from . import free_flight
from .contact_solver import CONTACT_COMPLIANCE, StepOutcome, Watch, box_pairs
from .mass_modification import MassModificationContact
from .passes import Passes
from .deck import CardState, gathered, selected, touching

Array = NDArray[np.float64]

#: Predicted gap (m) within which a node becomes a candidate contact of a step.
CANDIDATE_GAP = 1e-4


class SemismoothContact(MassModificationContact):
    """Card-card contact by a semismooth Newton on its complementarity conditions;
    obstacles by mass modification (as :class:`MassModificationContact`)."""

    def step(self, moving: list[CardState], dt: float, links: coupling.CardContacts,
             fixed: dict[int, Array], may_halve: bool = True, watch: Watch | None = None,
             closing: float | None = None) -> StepOutcome:
        """One step of the moving cards (the arguments of :meth:`MassModificationContact.step`)."""
        if free_flight.applies(moving, links, fixed):
            out = free_flight.step(self, moving[0], dt, links)
            if out is not None:
                return out
        return _SemismoothPasses(self, moving, dt, links, fixed, may_halve, watch, closing).solve()


def _keys(contacts: coupling.CardContacts) -> list[tuple[int, int, int]]:
    return list(zip(contacts.a.tolist(), contacts.node.tolist(), contacts.b.tolist()))


def _settled(contacts: coupling.CardContacts, sol, where: NDArray[np.bool_]
             ) -> coupling.CardContacts:
    """The ``contacts`` of a semismooth solve ``sol`` where ``where`` selects, with the
    stick, slip and multipliers (N) the solve left them."""
    if not np.count_nonzero(where):
        return selected(contacts, where)
    out = contacts.take(where)      # a copy: the solve's figures go into it, not into contacts
    out.stick, out.slip = sol.stick[where], sol.slip[where]
    out.force_n, out.force_t = sol.force_n[where], sol.force_t[where]
    return out


class _SemismoothPasses(Passes):
    """The passes of one step with the card-card active set inside each solve: the
    candidates (``cands``, inactive contacts) live beside the active ``links``."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        self.through: set[tuple[int, int, int]] = set()
        self.pinned: set[tuple[int, int, int]] = set()
        self.cands = self._candidates()

    def _candidates(self) -> coupling.CardContacts:
        """The nodes that may reach another card within the step (module docstring)."""
        dt, h = self.dt, self.s.h_c
        pred = {**self.fixed, **{k: c.state.positions + dt * c.state.velocities
                                 for k, c in self.cards.items()}}
        found: dict[tuple[int, int], coupling.CardContacts] = {}
        pairs = box_pairs(sorted(self.cards), pred, 2.0 * h + CANDIDATE_GAP, self.fixed)
        links = self.links
        if pairs:
            compiled = detect_kernel.candidates(pairs, self.q0, pred, h, links, -CANDIDATE_GAP,
                                                coupling.COVERED_DEPTH, coupling.NODE_TOUCH)
            if compiled is not None:
                return compiled
        for a, b in coupling.may_detect(pairs, self.q0, pred, h, -CANDIDATE_GAP):
            # detect reads the contacts of the pair alone (either way round), as masks on
            # ``existing``; with those found the other way round this step, the pair's
            # alone: a pile has many, and a copy of all of them a pair cost more than the
            # detection
            existing = links
            if (b, a) in found:
                mine = ((links.a == a) & (links.b == b)) | ((links.a == b) & (links.b == a))
                existing = links.take(mine).join(found[(b, a)])
            new = coupling.detect(a, b, self.q0, pred, h, existing, -CANDIDATE_GAP)
            if len(new):
                found[(a, b)] = new
        return coupling.CardContacts.concat([coupling.CardContacts.empty(), *found.values()])

    def _impact_links(self, dirty: set[int]) -> coupling.CardContacts:
        own = super()._impact_links(dirty)
        cands = selected(self.cands, touching(self.cands, dirty))
        if not len(cands):
            return own
        # a candidate whose approach closes its gap within the step meets the other card;
        # one that starts inside it (a covered node, or one let through) is no contact
        # yet: an impulse closing its depth at the step's start would push the cards
        # apart, and give them energy (1.5e-6 J in a step of 16 us on the suit); its row
        # closes the depth over the step if the solve takes it
        v = {**self.still_v, **{k: self.starts[k] for k in dirty}}
        gap, approach = card_impact_kernel.normal_relative(cands, self.q0), \
            card_impact_kernel.normal_relative(cands, v)
        if gap is None or approach is None:
            rows = make_rows(cands, 0.0)
            gap, approach = _relative(cands, rows, self.q0), _relative(cands, rows, v)
        gap = gap - self.s.h_c
        return gathered([own, selected(cands, (approach * self.dt + gap < 0.0) & (gap > 0.0))])

    def _solve_components(self, problems: dict) -> None:
        if not len(self.links) and not len(self.cands):
            # cards in the air, each alone: nothing to split or join
            options = self.s.flying.integrator.newton_options
            for k in sorted(problems):
                self._solve_alone(k, problems[k], options)
            return
        # the solves read these contacts and write none of them: their outcome is taken
        # into new ones (_settled)
        everything = gathered([self.links, self.cands])
        n_links = len(self.links)
        links, cands = [selected(self.links, ~touching(self.links, problems))], \
            [selected(self.cands, ~touching(self.cands, problems))]
        pinned = np.array([key in self.pinned for key in _keys(everything)], bool) \
            if self.pinned else None
        for group, mask in self._joined_groups(problems, everything):
            sub = selected(everything, mask)
            active = np.flatnonzero(mask) < n_links
            sol = semismooth_solve({k: problems[k] for k in group}, sub, self.s.mu, self.s.h_c,
                                   CONTACT_COMPLIANCE, active,
                                   start={k: self.warm[k] for k in group if k in self.warm},
                                   fixed=self.fixed, closing=self.closing,
                                   pinned=None if pinned is None else pinned[mask])
            self._take_joint(group, problems, sol, "semismooth")
            links.append(_settled(sub, sol, sol.active))
            cands.append(_settled(sub, sol, ~sol.active))
        self.links = gathered(links)
        self.cands = gathered(cands)

    def _update_links(self, changed: set[int]) -> None:
        """The solve left every candidate consistent; a candidate that the rows' linear
        gap let through the other card (its true distance there is less than the contact
        thickness by more than coupling.JOIN_DEPTH) is dropped and found again by
        detection, with the trial's geometry."""
        if not len(self.cands):
            return
        q1 = {**self.fixed, **{k: s.state.positions for k, s in self.steps.items()}}
        keep = coupling.depths(self.cands, q1, self.s.h_c) <= coupling.JOIN_DEPTH
        if not keep.all():
            self.cands = self.cands.take(keep)

    def _known(self) -> coupling.CardContacts:
        return gathered([self.links, self.cands])     # read by the detection alone

    def _joined(self, new: coupling.CardContacts) -> None:
        keys = _keys(new)
        self.pinned.update(key for key in keys if key in self.through)
        self.through.update(keys)
        self.links = gathered([self.links, new])      # the passes write no contact


