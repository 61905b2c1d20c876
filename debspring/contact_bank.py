"""Where a card's contact set keeps its per-obstacle states: one bank of arrays, a row an
obstacle, that the compiled rules (:mod:`debspring.contact_set_kernel`,
:mod:`debspring.contact_mass_kernel`) take whole, and the calls of those kernels.

:class:`ContactBank` is the part of :class:`~debspring.contact.ContactSet` that holds the
bank: the set's ``states`` (a dict of :class:`~debspring.contact.NodeContacts` by obstacle
key, as its callers have always read it) are views of the bank's rows, so what the
kernels write is what the states read, and the NumPy reference of the rules writes the
same arrays. A state added or dropped (:meth:`state`, :meth:`drop`, or the dict edited
by hand) rebuilds the bank from the states; a state's arrays are written in place, never
rebound. The per-step memory of the rules (which nodes joined, were let go, how often
they switched) and the nodes whose friction the solve carries are bank columns too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import contact_mass_kernel as mass_kernel
from . import contact_set_kernel as kernel
from .obstacles import D_KIND, D_LENGTH, D_SIZE, D_START, KIND_OTHER, KIND_POLYLINE, Obstacle

Array = NDArray[np.float64]

_NO_CHAIN = np.zeros((2, 0, 2))
_NO_BLOCKS = np.zeros((0, 2, 2))
_NO_NODES = np.zeros(0, np.int64)
_NO_COUNTS = np.zeros(5)
_NO_ROW = np.zeros(D_SIZE)         # the description of an absent obstacle (KIND_NONE)


#: Where each array of a state lies in its bank row: (0 mode, 1 fb, 2 ib; column).
_VIEWS = {"mode": (0, None), "normal": (1, slice(0, 2)), "target": (1, kernel.F_TARGET),
          "speed": (1, kernel.F_SPEED), "normal_force": (1, kernel.F_FORCE),
          "surface_velocity": (1, slice(kernel.F_SURFACE, kernel.F_SURFACE + 2)),
          "segment": (2, None), "weight": (1, kernel.F_WEIGHT),
          "slip": (1, kernel.F_SLIP)}


def state_view(name: str, bank: tuple | None) -> NDArray | None:
    """The array ``name`` of the state bound to ``bank`` (mode, fb, ib, row) as a view of
    its row; None where ``name`` is not a state's array or the state is not bound."""
    where = _VIEWS.get(name)
    if where is None or bank is None:
        return None
    array, column = bank[where[0]], where[1]
    return array[bank[3]] if column is None else array[bank[3], :, column]


class States(dict):
    """The states of a set by obstacle key: a dict that notes being changed (``stale``),
    so that the bank knows to follow."""

    stale = False

    def __setitem__(self, key, value) -> None:
        self.stale = True
        super().__setitem__(key, value)

    def __delitem__(self, key) -> None:
        self.stale = True
        super().__delitem__(key)

    def __ior__(self, other):
        self.stale = True
        return super().__ior__(other)

    def pop(self, *args):
        self.stale = True
        return super().pop(*args)

    def popitem(self):
        self.stale = True
        return super().popitem()

    def clear(self) -> None:
        self.stale = True
        super().clear()

    def update(self, *args, **kwargs) -> None:
        self.stale = True
        super().update(*args, **kwargs)

    def setdefault(self, key, default=None):
        self.stale = True
        return super().setdefault(key, default)


def _as(x) -> Array:
    """``x`` as a C-contiguous float array (what the kernels are compiled for)."""
    return np.ascontiguousarray(x, dtype=float)


class ContactBank:
    """The bank of :class:`~debspring.contact.ContactSet` (a mixin: it uses the set's
    ``states``, ``n_nodes``, ``stick_speed``, ``join_tolerance``)."""

    def _rebuild(self) -> None:
        """A new bank from the states (their data, and the memory of the old bank's rows
        by key), the states made views of it."""
        old = getattr(self, "_keys", ())
        old_bb = getattr(self, "_bb", None)
        if not isinstance(self.states, States):
            self.states = States(self.states)
        keys = tuple(self.states)
        k, n = len(keys), self.n_nodes
        self._mode = np.zeros((k, n), np.int8)
        self._fb = np.zeros((k, n, kernel.F_SIZE))
        self._ib = np.zeros((k, n), np.int64)
        self._bb = np.zeros((k, n, kernel.B_SIZE), np.uint8)
        arrays = (self._mode, self._fb, self._ib)
        for r, st in enumerate(self.states.values()):
            for name in _VIEWS:
                state_view(name, (*arrays, r))[...] = getattr(st, name)
            if keys[r] in old:
                j = old.index(keys[r])
                self._bb[r] = old_bb[j]
        self._desc = None
        self._bind(keys, fresh=False)

    def _bind(self, keys: tuple, fresh: bool = True) -> None:
        """Make the states views of the bank's rows (in ``keys``' order); ``fresh``:
        states that have no arrays of their own yet."""
        self._keys, self._bound = keys, self.states
        self.states.stale = False
        arrays = (self._mode, self._fb, self._ib)
        for r, st in enumerate(self.states.values()):
            d = st.__dict__
            if not fresh:
                for name in _VIEWS:
                    d.pop(name, None)
            d["_bank_of"] = (*arrays, r)

    def _bank(self) -> None:
        """Rebuild the bank where the states are no longer its views."""
        if self.states is not self._bound or self._bound.stale:
            self._rebuild()

    def _held(self) -> bool:
        """Whether a node of the bank is held by an obstacle (a mode not FREE, 0), the
        bank current (the caller's :meth:`_bank`). np.count_nonzero is one C call where
        ndarray.any goes through NumPy's Python-level reductions at three times its cost
        on these small rows, and the passes ask it of each card several times a pass."""
        return np.count_nonzero(self._mode) != 0

    def _row(self, key: str) -> int:
        return self._keys.index(key)

    def _memory(self, key: str, column: int) -> NDArray[np.bool_]:
        """The bank's flags ``column`` (B_JOINED, B_LET_GO, B_IMPLICIT) of obstacle
        ``key``, (N,) bool, a view."""
        return self._bb[self._row(key), :, column].view(bool)

    def _copy_bank(self, into, state: type) -> None:
        """Give the new set ``into`` a copy of the bank without the step's memory, and
        its states (of class ``state``) bound to it."""
        into._mode, into._fb, into._ib = self._mode.copy(), self._fb.copy(), self._ib.copy()
        into._bb = np.zeros(self._bb.shape, np.uint8)
        into._begun = False
        into._desc = self._desc        # the same rows: the descriptions hold
        into._keys = self._keys
        into.states = into._bound = states = States()
        arrays, new, put = (into._mode, into._fb, into._ib), state.__new__, dict.__setitem__
        for r, key in enumerate(self._keys):
            st = new(state)
            st.__dict__["_bank_of"] = (*arrays, r)
            put(states, key, st)

    def _described(self, obstacles: dict[str, Obstacle]) -> tuple[Array, Array]:
        """The obstacles' compiled descriptions by bank row (D_SIZE columns; KIND_NONE
        where the obstacle is absent) and their chains (2, C, 2); kept while the rows and
        the obstacles are the same objects (by identity: the cache holds them, so their
        ids stay theirs)."""
        keys, ids = tuple(obstacles), tuple(map(id, obstacles.values()))
        cache = self._desc
        if cache is not None and cache[0] is self._keys and cache[1] == keys and cache[2] == ids:
            return cache[4], cache[5]
        rows, chains, others, start = [], [], [], 0
        for r, key in enumerate(self._keys):
            obs = obstacles.get(key)
            d = _NO_ROW if obs is None else obs.description()
            kind = d[D_KIND]
            if kind == KIND_POLYLINE:
                chain = obs.chain()
                d = d.copy()
                d[D_START], d[D_LENGTH] = start, chain.shape[1]
                chains.append(chain)
                start += chain.shape[1]
            elif kind == KIND_OTHER:
                others.append(r)
            rows.append(d)
        desc = np.array(rows) if rows else np.zeros((0, D_SIZE))
        chain = _as(np.concatenate(chains, axis=1)) if chains else _NO_CHAIN
        self._desc = (self._keys, keys, ids, tuple(obstacles.values()), desc, chain, others)
        return desc, chain

    def _others(self) -> list[int]:
        """The bank rows of the obstacles last described whose queries stay in Python."""
        return self._desc[6]

    # -- the compiled calls ----------------------------------------------------------
    def _split_compiled(self, reaction: Array) -> Array:
        """split_reaction into (K, 2, N): normal and tangential parts by bank row."""
        reaction = _as(reaction)
        parts = np.empty((len(self._keys), 2, self.n_nodes))
        desc = np.zeros((len(self._keys), D_SIZE))
        if kernel._rules(kernel.OP_SPLIT, desc, _NO_CHAIN, self._mode, self._fb, self._ib,
                         self._bb, parts, reaction, reaction, reaction, reaction, reaction,
                         1.0, 0.0, 0.0, np.zeros(5)):
            self._share_squeezed(parts, reaction)
        return parts

    def _share_squeezed(self, parts: Array, reaction: Array) -> None:
        """The normal parts of the nodes that several obstacles hold: the least-squares
        coefficients of the reaction on their normals (split_reaction's rare case)."""
        held = self._mode != 0
        for i in np.flatnonzero(held.sum(axis=0) > 1):
            rows = np.flatnonzero(held[:, i])
            normals = self._fb[rows, i, 0:2]
            coef, *_ = np.linalg.lstsq(normals.T, reaction[i], rcond=None)
            parts[rows, 0, i] = coef

    def _update_compiled(self, obstacles, q0, v0, q1, v_mean, reaction, dt) -> list:
        """The rules of every obstacle with a description compiled, the others by the
        reference; the counts [joined, left, stuck, slipped, friction change]."""
        desc, chains = self._described(obstacles)
        parts = np.empty((len(self._keys), 2, self.n_nodes))
        counts = np.zeros(5)
        q0, v0, q1, v_mean, reaction = _as(q0), _as(v0), _as(q1), _as(v_mean), _as(reaction)
        args = (desc, chains, self._mode, self._fb, self._ib, self._bb, parts, q0, v0, q1,
                v_mean, reaction, float(dt), float(self.stick_speed), float(self.join_tolerance),
                counts)
        if kernel._rules(kernel.OP_UPDATE, *args):
            self._share_squeezed(parts, reaction)
            kernel._rules(kernel.OP_RULES, *args)
        joined, left, stuck, slipped, change = counts.tolist()
        out = [int(joined), int(left), int(stuck), int(slipped), change]
        others = self._others()
        if others:
            split = {key: (parts[r, 0], parts[r, 1]) for r, key in enumerate(self._keys)}
            for r in others:
                key = self._keys[r]
                self._apply_rules(key, obstacles[key], split, q0, v0, q1, v_mean, dt, out)
        return out

    def _prepare_compiled(self, obstacles: dict[str, Obstacle], q0: Array, dt: float) -> list[int]:
        """prepare for the obstacles with a description compiled; the bank rows left to
        the reference."""
        desc, chains = self._described(obstacles)
        q0 = _as(q0)
        kernel._rules(kernel.OP_PREPARE, desc, chains, self._mode, self._fb, self._ib, self._bb,
                      self._fb, q0, q0, q0, q0, q0, float(dt), 0.0, 0.0, _NO_COUNTS)
        return self._others()

    def _constraints_compiled(self, base, obstacles):
        """constraints by the compiled mass modification (the caller has checked that
        some node is held)."""
        out = base.copy()
        if obstacles is not None:
            desc = self._described(obstacles)[0]
        else:
            desc = np.zeros((len(self._keys), D_SIZE))
        cnodes = np.empty(self.n_nodes, np.int64)
        cblocks = np.empty((self.n_nodes, 2, 2))
        count = mass_kernel._mass(mass_kernel.OP_CONSTRAINTS, desc, self._mode, self._fb,
                                  self._bb, base.projector, base.velocity, out.projector,
                                  out.velocity, cnodes, cblocks, obstacles is not None)
        if count < 0:
            raise ValueError("nodes must be held along their normals to slide with friction")
        if count:
            out.coulomb_nodes = np.concatenate([out.coulomb_nodes, cnodes[:count]])
            out.coulomb_blocks = np.concatenate([out.coulomb_blocks, cblocks[:count]])
        return out

    def _impact_compiled(self, v: Array, obstacles: dict[str, Obstacle]) -> bool:
        """impact_reset's velocities ``v`` (N, 2) in place; whether a node is held."""
        desc = self._described(obstacles)[0]
        return bool(mass_kernel._mass(mass_kernel.OP_IMPACT, desc, self._mode, self._fb,
                                      self._bb, _NO_BLOCKS, v, _NO_BLOCKS, v, _NO_NODES,
                                      _NO_BLOCKS, False))
