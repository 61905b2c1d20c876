"""The active-set rules of a card's contacts with its obstacles (paper Algorithm 1,
corrected; :mod:`debspring.contact` has the whole scheme): after a trial step a free node
whose end position penetrates joins, a held node whose reaction turned tensile leaves, and
on the floor a sticking node whose tangential reaction leaves Coulomb's cone slips while
a sliding node whose slip reversed sticks (Wriggers 2006, sec. 5.2). Also the friction
loads R_n and slip speeds of the regularised law, refreshed at each pass.

:class:`ActiveSetRules` is the part of :class:`~debspring.contact.ContactSet` that applies
them; the modes and tolerances are importable from :mod:`debspring.contact` too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from . import contact_set_kernel
from .obstacles import Obstacle, PolynomialCurve, Proximity, tangent_of

if TYPE_CHECKING:
    from .contact import NodeContacts

Array = NDArray[np.float64]

#: Modes of a node with respect to one obstacle: free, in contact (sliding, or with the
#: regularised friction law), sticking (exact Coulomb, obstacles with ``stick_slip``).
FREE, CONTACT, STICK = 0, 1, 2
#: Stick/slip switches a node may make within one step (the passes then end).
MAX_SWITCHES = 2
#: Relative slack of the Coulomb cone for a sticking contact: it slips once |R_t| exceeds
#: mu R_n (1 + CONE_TOLERANCE). A node held exactly on the cone (a sliding node brought to
#: a stop within the step) otherwise flips between stick and slip on round-off, a pass of
#: the active set each time; 1e-3 of the friction force is far below what the tests see.
CONE_TOLERANCE = 1e-3
# the compiled rules hold the same constants
assert (contact_set_kernel._FREE, contact_set_kernel._CONTACT, contact_set_kernel._STICK,
        contact_set_kernel._MAX_SWITCHES, contact_set_kernel._CONE) == \
    (FREE, CONTACT, STICK, MAX_SWITCHES, CONE_TOLERANCE)


@dataclass(frozen=True)
class Update:
    """What :meth:`ContactSet.update` changed: ``joined``, ``left``, ``stuck``, ``slipped``
    node counts and the largest relative change of a slipping node's friction load."""

    joined: int = 0
    left: int = 0
    stuck: int = 0
    slipped: int = 0
    friction_change: float = 0.0

    @property
    def changed(self) -> bool:
        return bool(self.joined or self.left or self.stuck or self.slipped)


class ActiveSetRules:
    """The join / leave / stick-slip rules of :class:`~debspring.contact.ContactSet` (a
    mixin: it uses the set's ``states``, ``n_nodes``, ``stick_speed``,
    ``join_tolerance``, its bank's per-step memory (:mod:`debspring.contact_bank`),
    :meth:`state` and :meth:`split_reaction`). Compiled by
    :mod:`debspring.contact_set_kernel` where it is available; this is the reference."""

    def begin_step(self) -> None:
        """Start a step's active-set iterations: within one step a node that joined may not
        leave again, so the iterations end in at most a few passes."""
        self._bank()
        self._bb[:, :, :contact_set_kernel.B_IMPLICIT] = 0     # joined, let go, switches
        self._begun = True

    def update(self, obstacles: dict[str, Obstacle], q0: Array, v0: Array, q1: Array,
               v1: Array, reaction: Array, dt: float, v_mean: Array | None = None) -> Update:
        """Apply the join / leave rules after a trial step from (q0, v0) to (q1, v1);
        ``reaction`` (N, 2) in N is the whole constraint force over the step, the impact
        impulse of the start-of-step velocity reset included (divided by dt). Also
        refreshes the friction loads R_n and slip speeds s from ``v_mean`` (the scheme's
        velocity over the step, default v1) and reports their largest relative change."""
        v_mean = v1 if v_mean is None else v_mean
        self._bank()
        # a _leave reads them, only for an obstacle that holds nodes at the start: a card
        # with none (in the air) skips the split
        compiled = contact_set_kernel.available()
        parts = self.split_reaction(reaction) if not compiled and self.any_active() else {}
        if not self._begun:
            self.begin_step()
        for key in obstacles:        # every obstacle's state, in the obstacles' order
            self.state(key)
        if compiled:
            return Update(*self._update_compiled(obstacles, q0, v0, q1, v_mean, reaction, dt))
        counts = [0, 0, 0, 0, 0.0]   # joined, left, stuck, slipped, largest friction change
        for key, obs in obstacles.items():
            self._apply_rules(key, obs, parts, q0, v0, q1, v_mean, dt, counts)
        return Update(*counts)

    def _apply_rules(self, key: str, obs: Obstacle, parts: dict, q0: Array, v0: Array,
                     q1: Array, v_mean: Array, dt: float, counts: list) -> None:
        """The rules of :meth:`update` for one obstacle; ``counts`` (joined, left, stuck,
        slipped, largest friction change) are added to in place."""
        st = self.states[key]
        was_joined = self._memory(key, contact_set_kernel.B_JOINED)
        act = st.active
        if act.any():
            leave = self._leave(key, st, obs, act, was_joined, parts, v_mean, counts)
            counts[1] += int(leave.sum())
            free = np.flatnonzero(~st.active & ~leave)
        else:                    # nothing held, nothing to leave
            if obs.clear_of(q1, self.join_tolerance):
                return           # and nothing to join
            free = np.arange(self.n_nodes)
        # join: a free node whose end-of-step position penetrates
        if free.size and not obs.clear_of(q1[free], self.join_tolerance):
            # only penetration matters here: the stack may skip nodes surely clear of it
            prox = obs.query(q1[free], far=0.0) if isinstance(obs, PolynomialCurve) \
                else obs.query(q1[free])
            pen = prox.inside & (prox.gap < -self.join_tolerance)
            idx = free[pen]
            if idx.size:
                self._join(st, obs, idx, q0, v0, prox, pen, dt)
                was_joined[idx] = True
                counts[0] += int(idx.size)
        # an active node that left the obstacle's extent (slid off the thumb tip)
        actn = np.flatnonzero(st.active)
        if actn.size:
            off = actn[~obs.applies(q1[actn])]
            st.mode[off] = FREE
            counts[1] += int(off.size)

    def _leave(self, key: str, st: NodeContacts, obs: Obstacle, act, was_joined, parts,
               v_mean: Array, counts: list) -> NDArray[np.bool_]:
        """The leave rule and the friction loads of the active nodes ``act`` of one
        obstacle (:meth:`update`); returns the nodes that leave. ``counts`` (joined, left,
        stuck, slipped, largest relative friction change) are added to in place."""
        rn = parts.get(key, (np.zeros(self.n_nodes), None))[0]
        # leave: the reaction along n turned tensile (paper Alg. 1, second loop)
        # a node that joined in this step and is pulled (its neighbours stopped it short
        # of the surface) leaves once; if it penetrates again it stays for the step
        let_go = self._memory(key, contact_set_kernel.B_LET_GO)
        leave = act & (rn < 0.0) & (~was_joined | ~let_go)
        let_go |= leave & was_joined
        keep = act & ~leave
        change = counts[4]
        if obs.stick_slip and obs.friction > 0.0:
            rt = parts.get(key, (None, np.zeros(self.n_nodes)))[1]
            stuck, slipped, change = self._stick_slip(key, st, obs, keep, rn, rt, v_mean, change)
            counts[2] += stuck
            counts[3] += slipped
        elif keep.any() and obs.friction > 0.0:
            old = st.normal_force[keep]
            new = np.maximum(rn[keep], 0.0)
            scale = max(float(np.max(new)), 1e-12)
            change = max(change, float(np.max(np.abs(new - old))) / scale)
            vt = np.einsum("na,na->n", v_mean[keep] - st.surface_velocity[keep],
                           tangent_of(st.normal[keep]))
            s_new = np.sqrt(vt * vt + self.stick_speed**2)
            weight = new / scale     # nodes that carry load decide
            change = max(change, float(np.max(weight * np.abs(s_new - st.speed[keep]) / s_new)))
            st.speed[keep] = s_new
        counts[4] = change
        st.normal_force[act] = np.maximum(rn[act], 0.0)
        st.mode[leave] = FREE
        return leave

    def _stick_slip(self, key: str, st: NodeContacts, obs: Obstacle, keep, rn: Array, rt: Array,
                    v_mean: Array, change: float) -> tuple[int, int, float]:
        """Coulomb's law, exactly (Wriggers 2006, sec. 5.2, the return map of the active
        set): a sticking node slips once its tangential reaction |R_t| exceeds mu R_n, along
        R_t; a sliding node sticks once it moves along its friction force (its slip has
        reversed within the step). Where a sliding node's load mu R_n is not in the solve
        (see :meth:`constraints`) it is lagged by one pass, and the passes go on until it
        settles."""
        mu = obs.friction
        switches = self._bb[self._row(key), :, contact_set_kernel.B_SWITCHES]
        may = keep & (switches < MAX_SWITCHES)
        limit = mu * np.maximum(rn, 0.0) * (1.0 + CONE_TOLERANCE)
        to_slip = may & (st.mode == STICK) & (np.abs(rt) > limit)
        vt = np.einsum("na,na->n", v_mean - st.surface_velocity, tangent_of(st.normal))
        to_stick = may & (st.mode == CONTACT) & (st.slip * vt > 0.0)
        st.slip[to_slip] = np.sign(rt[to_slip])
        st.mode[to_slip] = CONTACT
        st.mode[to_stick] = STICK
        switches[to_slip | to_stick] += 1
        sliding = keep & (st.mode == CONTACT)
        lagged = sliding & ~self._memory(key, contact_set_kernel.B_IMPLICIT)
        if lagged.any():
            old, new = st.normal_force[lagged], np.maximum(rn[lagged], 0.0)
            scale = max(float(np.max(new)), 1e-12)
            change = max(change, float(np.max(np.abs(new - old))) / scale)
        return int(to_stick.sum()), int(to_slip.sum()), change

    def _join(self, st: NodeContacts, obs: Obstacle, idx, q0, v0, prox: Proximity, pen, dt) -> None:
        # the normal of the exact closest point of the predicted position (paper sec. 3.4)
        n = prox.normal[pen]
        st.normal[idx] = n
        vs = prox.surface_velocity[pen]
        st.surface_velocity[idx] = vs
        # gap of q0 measured along that normal from the closest point of q1
        g0 = np.einsum("ma,ma->m", q0[idx] - prox.point[pen], n) - obs.offset
        st.target[idx] = -g0 / dt
        if prox.segment is not None:
            st.segment[idx] = prox.segment[pen]
            st.weight[idx] = prox.weight[pen]
        # with exact Coulomb friction a landing node sticks first; the pass after tells
        # whether its tangential impulse fits mu times the normal one
        st.mode[idx] = STICK if (obs.stick_slip and obs.friction > 0.0) else CONTACT
        st.slip[idx] = 0.0
        st.normal_force[idx] = 0.0
        vt = np.einsum("ma,ma->m", v0[idx] - vs, tangent_of(n))
        st.speed[idx] = np.sqrt(vt * vt + self.stick_speed**2)
