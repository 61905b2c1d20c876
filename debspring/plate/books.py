"""The plate card's energy books: each step's work of every force with the integrator's
own quadrature, against the state energies (the beam's :mod:`debspring.spring.budget`
in 3-D):

    kinetic + elastic + gravitational = initial + hand - (damping + drag + friction
                                                          + contact + numerical)

* energy-conserving midpoint (Gonzalez 1996): work h F(q_mid, v_mid) . v_mid, exact with
  the discrete gradient (q1 - q0 = h v_mid);
* implicit Euler: work h F(q1, v1) . v1 and its own loss 1/2 m |v1 - v0|^2 +
  (grad U(q1) . dq - dU) (Hairer, Lubich & Wanner 2006, ch. VII), booked as numerical.

Gravity is the potential g m (y - floor). The reaction of the hand's constraints (the
fingers, the thumb's edge that turns the card) is work of the hand; the planes' normal
reactions and friction are contact and friction dissipation; what the reaction has on
nodes without a constraint is the Newton residual (zero to the solver's tolerance),
booked with the hand as the beam's books do.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..forces import ViscousDamping
from ..spring.results import Budget
from ..system import State, System
from .model import PlateModel
from .planes import PlaneContacts

Array = NDArray[np.float64]


class PlateBooks:
    """Books the steps of one plate card into its :class:`~debspring.spring.results.Budget`.

    Parameters
    ----------
    model : PlateModel
    gravity : float
        g, m/s^2 (along -y).
    ground : float
        Floor height, m (the zero of the gravitational energy).
    drag : the air drag force of the card (its work is booked as drag).
    """

    def __init__(self, model: PlateModel, gravity: float, ground: float, drag) -> None:
        self.model, self.gravity, self.ground, self.drag = model, gravity, ground, drag

    def energies(self, budget: Budget, state: State) -> None:
        """Refresh the state energies of ``budget`` (J) from ``state``."""
        m = self.model.masses
        v = state.velocities
        budget.kinetic = 0.5 * float(np.einsum("n,na,na->", m, v, v))
        budget.elastic = self.model.energy(state.positions)
        budget.gravitational = self.gravity * float(m @ (state.positions[:, 1] - self.ground))

    def curvature_term(self, q0: Array, q1: Array) -> float:
        """grad U(q1) . (q1 - q0) - (U(q1) - U(q0)), J: implicit Euler's loss to the
        elastic energy's curvature along the step."""
        grad = self.model.evaluate(q1, False).gradient
        return float(grad @ (q1 - q0).ravel()) - (self.model.energy(q1) - self.model.energy(q0))

    def account(self, budget: Budget, system: System, s0: State, s1: State, v_start: Array,
                reaction: Array, dt: float, midpoint: bool, hand_forces=(),
                contacts: PlaneContacts | None = None, impact: float = 0.0) -> None:
        """Add the step's work of every force to ``budget`` and refresh its energies.

        ``v_start`` is the start velocity the step used (after the plastic impacts, whose
        loss ``impact`` J is booked as contact); ``contacts`` None: every reaction is the
        hand's (phase I)."""
        m = system.masses
        if midpoint:
            t, q, v = 0.5 * (s0.t + s1.t), 0.5 * (s0.positions + s1.positions), \
                0.5 * (v_start + s1.velocities)
        else:
            t, q, v = s1.t, s1.positions, s1.velocities
            dv = s1.velocities - v_start
            budget.numerical += 0.5 * float(np.einsum("n,na,na->", m, dv, dv)) \
                + self.curvature_term(s0.positions, s1.positions)

        def work(force: Array) -> float:
            return dt * float(np.einsum("na,na->", force, v))

        for f in hand_forces:
            budget.hand += work(f.evaluate(t, q, v, m).force)
        budget.drag -= work(self.drag.evaluate(t, q, v, m).force)
        for f in system.forces:
            if isinstance(f, ViscousDamping):
                budget.damping -= work(f.evaluate(t, q, v, m).force)
        if contacts is None:
            budget.hand += work(reaction)
        else:
            normal, tangential, held = contacts.split_work(reaction, v, dt)
            budget.contact -= normal
            budget.friction -= tangential
            budget.hand += work(np.where(held[:, None], 0.0, reaction))
        budget.contact += impact
        self.energies(budget, s1)

    def settle(self, budget: Budget, state: State, mechanism: str = "friction") -> None:
        """A card put to rest loses its last (small) kinetic energy to ``mechanism``."""
        before = budget.kinetic
        budget.kinetic = 0.0
        setattr(budget, mechanism, getattr(budget, mechanism) + before)
