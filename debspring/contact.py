"""The contact state of card nodes with the ground, the thumb, the stack and other cards:
which nodes each obstacle holds, how, and with what load.

Active set (paper Algorithm 1, corrected). A node joins an obstacle when the unconstrained
end-of-step position penetrates it; it is then held along the normal n at the closest
point of that predicted position, with normal velocity prescribed so that it ends exactly
on the contact curve (q1 = q0 + h v_n n along n), which cancels the approach velocity
(a perfectly plastic contact, no velocity kick). It leaves when the reaction along n turns
tensile. :meth:`ContactSet.update` applies these rules after a trial step and the scene
repeats the step until nothing changes, so the active set is consistent at the end of
every step (Baraff & Witkin 1998 sec. 5 for the mass modification, Moreau 1988 / Jean 1999
for plastic impacts).

Coulomb friction (coefficient mu). On the floor (obstacles with ``stick_slip``) it is
exact: a node that lands sticks (a second row holds it to the surface along the
tangent); it slips once its tangential reaction exceeds mu R_n, and then feels mu R_n
against its slip, constant over the step with R_n from the previous pass; it sticks again
once it moves along that force (its slip reversed within the step). The passes of the
active set go on until modes and R_n settle (Wriggers 2006, sec. 5.2; a flat card pushed
along the floor sticks below mu g and slides at a - mu g to round-off,
tests/test_stick_slip.py). Landed cards step with implicit Euler, for which the switch
is stable.

On the thumb and the frozen stack, friction is the regularised law of
:mod:`debspring.friction`, with its loads R_n and slip speeds s refreshed here at each
pass of the active set.

The rules themselves are in :mod:`debspring.contact_rules` (the mixin ContactSet takes
them from), the geometry they ask (closest points, normals, gaps) in
:mod:`debspring.obstacles`, the friction forces in :mod:`debspring.friction`; all are
importable from here too, where their callers have always found them.

Compiled. The rules, the mass modification, the plastic reset, the split of the reaction
and the step's refresh run as two compiled kernels a call
(:mod:`debspring.contact_set_kernel`, :mod:`debspring.contact_mass_kernel`) on the bank
of arrays where a set keeps its states (:mod:`debspring.contact_bank`), where numba is
installed; the NumPy code here and in :mod:`debspring.contact_rules` is their reference
(``DEBSPRING_KERNELS=numpy`` or ``contact_set_kernel.ENABLED = False``), which they match
to the bit on the scenes (tests/test_contact_set_kernel.py). The frozen stack's closest
points stay in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import contact_set_kernel
from .constraints import Constraints
from .contact_bank import ContactBank, state_view
# the modes, tolerances and rules, where the callers of this module have always found them
from .contact_rules import (CONE_TOLERANCE, CONTACT, FREE, MAX_SWITCHES, STICK,  # noqa: F401
                            ActiveSetRules, Update)
from .friction import CoulombFriction, SlipFriction
# the obstacles, where the callers of this module have always found them
from .obstacles import (CLEAR_SLACK, HalfPlane, Obstacle, Polyline, PolynomialCurve,  # noqa: F401
                        Proximity, _closest_numpy, closest_on_polyline, tangent_of)

Array = NDArray[np.float64]


@dataclass
class NodeContacts:
    """Per-node state of one card against one obstacle.

    ``mode`` (N,) FREE / CONTACT; ``normal`` (N, 2) the held normal; ``target`` (N,)
    prescribed normal velocity m/s; ``speed`` (N,) the regularised slip speed
    s = sqrt(|v_t|^2 + eps^2) of the friction law, m/s;
    ``normal_force`` (N,) the last normal reaction R_n in N (the friction load);
    ``surface_velocity`` (N, 2) m/s; ``segment`` and ``weight`` (N,) the closest point on
    a polyline obstacle; ``slip`` (N,) +-1, the direction along the tangent of the
    friction force on a sliding node (exact Coulomb law).

    The states of a :class:`ContactSet` are views of its bank's rows
    (:mod:`debspring.contact_bank`), made on first use: write them in place.
    """

    mode: NDArray[np.int8]
    normal: Array
    target: Array
    speed: Array
    normal_force: Array
    surface_velocity: Array
    segment: NDArray[np.int64]
    weight: Array
    slip: Array

    @classmethod
    def empty(cls, n: int) -> "NodeContacts":
        return cls(np.zeros(n, np.int8), np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.zeros(n),
                   np.zeros((n, 2)), np.zeros(n, np.int64), np.zeros(n), np.zeros(n))

    def __getattr__(self, name: str):
        # only for a missing attribute: a bank's state makes its arrays on first use
        d = self.__dict__
        view = state_view(name, d["_bank_of"]) if "_bank_of" in d else None
        if view is None:
            raise AttributeError(name)
        d[name] = view
        return view

    @property
    def active(self) -> NDArray[np.bool_]:
        return self.mode != FREE

    def copy(self) -> "NodeContacts":
        return NodeContacts(self.mode.copy(), self.normal.copy(), self.target.copy(),
                            self.speed.copy(), self.normal_force.copy(),
                            self.surface_velocity.copy(), self.segment.copy(),
                            self.weight.copy(), self.slip.copy())


@dataclass
class ContactSet(ActiveSetRules, ContactBank):
    """The active contacts of one card (N nodes) with every obstacle, by obstacle key.

    Parameters
    ----------
    n_nodes : int
    stick_speed : float
        Regularisation speed eps of the Coulomb law, m/s: a sticking node creeps at most
        about this fast.
    join_tolerance : float
        Penetration (m) beyond which a free node joins; round-off level.
    """

    n_nodes: int
    stick_speed: float = 1e-4
    join_tolerance: float = 1e-12
    # the states are views of the bank's rows (debspring.contact_bank), which holds the
    # per-step memory of the rules and, per obstacle, the sliding nodes whose friction the
    # solve carries (set by constraints, read by friction and _stick_slip) too
    states: dict[str, NodeContacts] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._begun = False
        self._rebuild()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_desc", None)        # the obstacles' descriptions: made again on use
        return state

    def __setstate__(self, state: dict) -> None:
        # a copied or unpickled set: its states' arrays are no longer the bank's views
        self.__dict__.update(state)
        self._rebuild()

    def copy(self) -> "ContactSet":
        """An independent copy (without the iteration memory of :meth:`begin_step`)."""
        self._bank()
        c = ContactSet.__new__(ContactSet)
        c.n_nodes, c.stick_speed = self.n_nodes, self.stick_speed
        c.join_tolerance = self.join_tolerance
        self._copy_bank(c, NodeContacts)
        return c

    def state(self, key: str) -> NodeContacts:
        if key not in self.states:
            self.states[key] = NodeContacts.empty(self.n_nodes)
            self._rebuild()
        return self.states[key]

    def any_active(self, keys=None) -> bool:
        # mode is FREE (0) where a node is free: its any() is the active mask's
        if keys is None:
            self._bank()
            return self._held()
        return any(s.mode.any() for k, s in self.states.items() if keys is None or k in keys)

    def drop(self, keys) -> None:
        """Forget the contacts with obstacles no longer present."""
        for k in list(self.states):
            if k in keys:
                del self.states[k]
        self._bank()

    # -- the step's constraints --------------------------------------------------------
    def prepare(self, obstacles: dict[str, Obstacle], q0: Array, dt: float) -> None:
        """Refresh normals and prescribed normal velocities of active nodes for a step of
        ``dt`` (s) from ``q0`` (N, 2): end exactly on the contact curve of the obstacle as
        it is now (its closest point from q0), v_n = -gap(q0) / dt."""
        self._bank()
        if not self._held():      # nothing held: nothing to refresh
            return
        rows = self._prepare_compiled(obstacles, q0, dt) if contact_set_kernel.available() \
            else range(len(self._keys))
        for r in rows:
            key, st = self._keys[r], self.states[self._keys[r]]
            act = st.active
            if not act.any() or key not in obstacles:
                continue
            prox = obstacles[key].query(q0[act])
            st.normal[act] = prox.normal
            st.target[act] = -prox.gap / dt
            st.surface_velocity[act] = prox.surface_velocity
            if prox.segment is not None:
                st.segment[act] = prox.segment
                st.weight[act] = prox.weight

    def rows(self) -> tuple[NDArray[np.int64], Array, Array, NDArray[np.int64]]:
        """Velocity constraint rows n . v1 = value of all active contacts: node indices,
        unit directions, values (m/s) and the kind of row (0: normal, 1: the tangent of a
        sticking node)."""
        nodes, dirs, vals, kinds = [], [], [], []
        for st in self.states.values():
            act = np.flatnonzero(st.mode)        # FREE is 0: the active nodes
            if not act.size:
                continue
            n = st.normal[act]
            vs = st.surface_velocity[act]
            nodes.append(act)
            dirs.append(n)
            vals.append(st.target[act] + np.einsum("ma,ma->m", vs, n))
            kinds.append(np.zeros(len(act), np.int64))
            stuck = np.flatnonzero(st.mode == STICK)
            if stuck.size:     # a sticking node moves with the surface along the tangent too
                t = tangent_of(st.normal[stuck])
                nodes.append(stuck)
                dirs.append(t)
                vals.append(np.einsum("ma,ma->m", st.surface_velocity[stuck], t))
                kinds.append(np.ones(len(stuck), np.int64))
        if not nodes:
            return (np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64))
        return np.concatenate(nodes), np.concatenate(dirs), np.concatenate(vals), np.concatenate(kinds)

    def constraints(self, base: Constraints, obstacles: dict[str, Obstacle] | None = None
                    ) -> Constraints:
        """``base`` (the hand) combined with the contact rows into one mass modification:
        per node the constrained subspace is the span of its rows, z their least-squares
        solution (rows of the base enter as (I - S) z = (I - S) z_base).

        With ``obstacles``, a node sliding on an obstacle with exact Coulomb friction, held
        by that one row only, carries its friction mu R_n implicitly, R_n the reaction of
        the solve itself (:meth:`Constraints.slide_with_friction`); :meth:`friction` then
        leaves it out, and its load is not lagged by a pass. Without active contacts the
        result is ``base`` itself (read, never written, by the step)."""
        self._bank()
        if contact_set_kernel.available() and base.dim == 2:
            if not self._held():
                self._bb[:, :, contact_set_kernel.B_IMPLICIT] = 0
                return base
            return self._constraints_compiled(base, obstacles)
        nodes, dirs, vals, _ = self.rows()
        self._bb[:, :, contact_set_kernel.B_IMPLICIT] = 0
        if not nodes.size:
            return base
        out = base.copy()
        a = np.eye(2) - base.projector            # constrained subspace of the base
        b = np.einsum("nab,nb->na", a, base.velocity)
        np.add.at(a, nodes, dirs[:, :, None] * dirs[:, None, :])
        np.add.at(b, nodes, dirs * vals[:, None])
        touched = np.unique(nodes)
        lam, vec = np.linalg.eigh(a[touched])
        keep = lam > 1e-6 * np.maximum(lam.max(axis=1, keepdims=True), 1.0)
        proj = np.einsum("mak,mbk,mk->mab", vec, vec, keep.astype(float))
        coeff = np.einsum("mak,ma->mk", vec, b[touched]) / np.where(keep, lam, 1.0) * keep
        out.projector[touched] = np.eye(2) - proj
        out.velocity[touched] = np.einsum("mak,mk->ma", vec, coeff)
        if obstacles is not None:
            self._coulomb_rows(out, obstacles, np.bincount(nodes, minlength=self.n_nodes),
                               base.constrained_nodes)
        return out

    def _coulomb_rows(self, out: Constraints, obstacles: dict[str, Obstacle], rows: Array,
                      base_held: NDArray[np.int64]) -> None:
        """Mark the sliding nodes of exact-Coulomb obstacles that one row holds, and give
        them their friction in ``out``."""
        alone = rows == 1
        alone[base_held] = False
        for key, st in self.states.items():
            obs = obstacles.get(key)
            if obs is None or not obs.stick_slip or obs.friction <= 0.0:
                continue
            mask = (st.mode == CONTACT) & alone
            if not mask.any():
                continue
            idx = np.flatnonzero(mask)
            n = st.normal[idx]
            out.slide_with_friction(idx, n, obs.friction * st.slip[idx, None] * tangent_of(n))
            self._bb[self._row(key), :, contact_set_kernel.B_IMPLICIT] = mask

    def friction(self, obstacles: dict[str, Obstacle],
                 start: Array | None = None) -> dict:
        """The friction force of every obstacle with friction and nodes in contact
        (``start``: the step's start velocities, for the midpoint rule)."""
        out = {}
        self._bank()
        for key, st in self.states.items():
            obs = obstacles.get(key)
            if obs is None or obs.friction <= 0.0 or not np.count_nonzero(st.mode):
                continue
            if obs.stick_slip:
                # sliding nodes: mu R_n along their slip direction (sticking ones are rows;
                # those that carry it in the solve, see constraints, are left out)
                sliding = st.mode == CONTACT
                sliding = sliding & ~self._memory(key, contact_set_kernel.B_IMPLICIT)
                load = np.where(sliding, obs.friction * np.maximum(st.normal_force, 0.0), 0.0)
                if sliding.any():
                    out[key] = SlipFriction((load * st.slip)[:, None] * tangent_of(st.normal))
                continue
            load = np.where(st.active, obs.friction * np.maximum(st.normal_force, 0.0), 0.0)
            speed = np.maximum(st.speed, self.stick_speed)
            out[key] = CoulombFriction(st.normal.copy(), load / speed, st.surface_velocity.copy(),
                                       start)
        return out

    # -- after a trial step --------------------------------------------------------------
    def split_reaction(self, reaction: Array) -> dict[str, tuple[Array, Array]]:
        """The reaction (N, 2) of the trial step shared among the active contacts of each
        node: per obstacle key the normal and tangential components (N,) along n and t."""
        self._bank()
        if contact_set_kernel.available():
            parts = self._split_compiled(reaction)
            return {k: (parts[r, 0], parts[r, 1]) for r, k in enumerate(self._keys)}
        out = {k: (np.zeros(self.n_nodes), np.zeros(self.n_nodes)) for k in self.states}
        active = {k: st.active for k, st in self.states.items() if st.mode.any()}
        if not active:              # a card in the air: nothing to share
            return out
        count = np.zeros(self.n_nodes)
        for act in active.values():
            count += act
        single = count == 1
        for key, act in active.items():
            one = act & single
            n = self.states[key].normal[one]
            out[key][0][one] = np.einsum("ma,ma->m", reaction[one], n)
            out[key][1][one] = np.einsum("ma,ma->m", reaction[one], tangent_of(n))
        for i in np.flatnonzero(count > 1):     # squeezed between two surfaces: rare
            keys = [k for k, act in active.items() if act[i]]
            normals = np.array([self.states[k].normal[i] for k in keys])
            coef, *_ = np.linalg.lstsq(normals.T, reaction[i], rcond=None)
            for k, c in zip(keys, coef):
                out[k][0][i] = c
        return out

def impact_reset(v0: Array, contacts: ContactSet, masses: Array,
                 obstacles: dict[str, Obstacle]) -> tuple[Array, float]:
    """Start-of-step velocities of the nodes in contact with their normal components set to
    the prescribed ones: the plastic impact.

    The midpoint scheme moves a node by h (v0 + v1)/2, so without the reset v0 would carry
    the approach velocity into the step and bounce the node back. The tangential velocity
    is left to friction, whose load R_n includes this impulse (Coulomb's law for impacts).

    Returns (velocities (N, 2), kinetic energy change J).
    """
    v = np.array(v0, float)
    ke = lambda w: 0.5 * float(np.einsum("n,na,na->", masses, w, w))
    contacts._bank()
    if contact_set_kernel.available():
        if not contacts._held():
            return v, 0.0
        start = v.copy()
        if not contacts._impact_compiled(v, obstacles):
            return v, 0.0
        return v, ke(v) - ke(start)
    if not contacts.any_active(obstacles):
        return v, 0.0
    e0 = ke(v)
    for key, st in contacts.states.items():
        act = np.flatnonzero(st.active)
        if not act.size or key not in obstacles:
            continue
        n = st.normal[act]
        vn_target = st.target[act] + np.einsum("ma,ma->m", st.surface_velocity[act], n)
        vn = np.einsum("ma,ma->m", v[act], n)
        v[act] += (vn_target - vn)[:, None] * n
    return v, ke(v) - e0
