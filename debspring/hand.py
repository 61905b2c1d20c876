"""The hand of phase I: fingers, thumb roller and a PD controller on the end-to-end distance.

The fingers pin the top node; the thumb holds the bottom node on a roller that moves only
along the card axis a and pushes it toward the fingers with

    F = F_ff + K_p (d - d*) + K_d d'(t),       d = (q_top - q_bottom) . a,

(paper sec. 2.2a; a PD law, Franklin, Powell & Emami-Naeini 2015, sec. 4.3). F_ff is the
feed-forward load: by default the load of the pinned-pinned elastica whose chord is d*
(Timoshenko & Gere 1961, sec. 2.7: P = (2K(m)/pi)^2 pi^2 EI / L^2 with chord / L =
2E(m)/K(m) - 1, m = k^2 = sin^2(alpha/2)). With K_p = K_d = 0 the hand pushes with the
constant F_ff, the paper's uncontrolled case (figure 1, right), and the card oscillates.

The force acts on the bottom node only and depends on that node's own position and
velocity (the top node is pinned), so it is node-local with 2x2 Jacobian blocks
-K_p a a^T and -K_d a a^T: the controller is integrated implicitly with the beam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.special
from numpy.typing import NDArray

from . import checks
from .forces import NodeForce

Array = NDArray[np.float64]


def elastica_load(EI: float, length: float, chord: float) -> float:
    """Compressive end load (N) of the pinned-pinned elastica of arclength ``length`` (m)
    and bending stiffness ``EI`` (N m^2) whose ends are ``chord`` (m) apart.

    Timoshenko & Gere (1961) sec. 2.7: with m = sin^2(alpha/2) (SciPy's parameter),
    chord / L = 2 E(m)/K(m) - 1 and P = (2 K(m)/pi)^2 pi^2 EI / L^2.
    """
    EI = checks.positive("EI", EI)
    length = checks.positive("length", length)
    ratio = checks.in_open_interval("chord / length", chord / length, 0.0, 1.0)

    def mismatch(m: float) -> float:
        return 2.0 * scipy.special.ellipe(m) / scipy.special.ellipk(m) - 1.0 - ratio

    m = scipy.optimize.brentq(mismatch, 1e-14, 1.0 - 1e-14, xtol=1e-15)
    return float((2.0 * scipy.special.ellipk(m) / np.pi) ** 2 * np.pi**2 * EI / length**2)


@dataclass(frozen=True)
class PDHand:
    """The thumb's axial push on the bottom node, a PD law on the end-to-end distance.

    Parameters
    ----------
    node : int
        The bottom node the thumb pushes (the roller).
    top : (2,) array
        Position of the pinned top node, m.
    axis : (2,) array
        Unit card axis a, from the bottom node toward the top node (-).
    target : float
        Target end-to-end distance d*, m.
    feed_forward : float
        Constant part of the push F_ff, N.
    kp : float
        Proportional gain K_p, N/m (0: no proportional action).
    kd : float
        Derivative gain K_d, N s/m (0: no derivative action).
    ramp_time : float
        The push rises from 0 with a smoothstep 3 s^2 - 2 s^3, s = t / ramp_time, over this
        many seconds, s (0: a step). A step load rings the stiff axial modes of the card
        (period ~0.1 ms), which no physical damping of the hand would leave.
    """

    node: int
    top: tuple[float, float]
    axis: tuple[float, float]
    target: float
    feed_forward: float
    kp: float = 0.0
    kd: float = 0.0
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        checks.positive("target end-to-end distance", self.target)
        checks.finite("feed_forward", self.feed_forward)
        checks.nonnegative("kp", self.kp)
        checks.nonnegative("kd", self.kd)
        checks.nonnegative("ramp_time", self.ramp_time)
        a = np.asarray(self.axis, float)
        if a.shape != (2,) or not np.isclose(np.linalg.norm(a), 1.0):
            raise ValueError(f"axis must be a unit 2-vector, got {self.axis!r}")
        # the arrays every evaluation uses, once (a cache, not fields: eq and hash ignore it)
        axis = np.asarray(self.axis)
        object.__setattr__(self, "_axis", axis)
        object.__setattr__(self, "_top", np.asarray(self.top))
        object.__setattr__(self, "_aa", np.outer(axis, axis))

    @property
    def controlled(self) -> bool:
        """Whether any feedback acts (False: the paper's constant-force hand)."""
        return self.kp > 0.0 or self.kd > 0.0

    def distance(self, positions: Array) -> float:
        """End-to-end distance d = (q_top - q_bottom) . a, m."""
        return float((self._top - positions[self.node]) @ self._axis)

    def push(self, positions: Array, velocities: Array) -> float:
        """The axial push F (N) at a state; positive toward the fingers."""
        a = self._axis
        d = self.distance(positions)
        d_rate = -float(velocities[self.node] @ a)
        return self.feed_forward + self.kp * (d - self.target) + self.kd * d_rate

    def ramp(self, t: float) -> float:
        """Smoothstep factor of the push at time ``t`` (s), in [0, 1]."""
        if self.ramp_time <= 0.0:
            return 1.0
        s = min(max(t / self.ramp_time, 0.0), 1.0)
        return s * s * (3.0 - 2.0 * s)

    def evaluate(self, t: float, positions: Array, velocities: Array, masses: Array) -> NodeForce:
        """Force on the bottom node (N) with its Jacobian blocks (N/m, N s/m)."""
        n = len(positions)
        a = self._axis
        s = self.ramp(t)
        force = np.zeros((n, 2))
        force[self.node] = s * self.push(positions, velocities) * a
        aa = self._aa
        dq = np.zeros((n, 2, 2))
        dv = np.zeros((n, 2, 2))
        dq[self.node] = -s * self.kp * aa   # d grows as the bottom node moves along -a
        dv[self.node] = -s * self.kd * aa
        return NodeForce(force, dq, dv)
