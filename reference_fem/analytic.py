"""Closed-form and quasi-closed-form references for the card, in SI units.

Every function here is independent of the finite-element code: elliptic integrals, roots of
characteristic equations found with :func:`scipy.optimize.brentq`, and one shooting solve.
The source of each formula is cited where it is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipj, ellipk, elliprd, elliprf

from . import _checks as checks
from .strip import Strip, as_strip

#: Beam supports understood by :func:`beam_frequencies` and :func:`euler_buckling_load`.
BEAM_SUPPORTS = ("free", "clamped-free", "pinned")

_BRENTQ = dict(xtol=1e-300, rtol=4.0 * np.finfo(float).eps, maxiter=200)


# --------------------------------------------------------------------------- elastica

@dataclass(frozen=True)
class ElasticaSolution:
    """The pinned-pinned elastica of given chord, in dimensionless form.

    Attributes
    ----------
    end_ratio : float
        Chord over length, d / L.
    m : float
        Elliptic parameter m = k^2 (SciPy's convention).
    k : float
        Modulus k = sin(alpha / 2).
    end_rotation : float
        End slope alpha, rad.
    load_ratio : float
        Axial load over the Euler load, P / (pi^2 EI / L^2) = (2 K / pi)^2.
    chord_ratio : float
        2 E / K - 1, recomputed from m (equals ``end_ratio`` to solver precision).
    mid_deflection_ratio : float
        Mid-span deflection over length, k / K.
    energy_ratio : float
        Bending energy U L / EI = 8 K (E - (1 - m) K).
    """

    end_ratio: float
    m: float
    k: float
    end_rotation: float
    load_ratio: float
    chord_ratio: float
    mid_deflection_ratio: float
    energy_ratio: float

    def axial_force(self, card: Strip) -> float:
        """Compressive end load P, N."""
        card = as_strip(card)
        return self.load_ratio * math.pi**2 * card.EI / card.length**2

    def mid_deflection(self, card: Strip) -> float:
        """Mid-span deflection, m."""
        card = as_strip(card)
        return self.mid_deflection_ratio * card.length

    def chord(self, card: Strip) -> float:
        """End-to-end distance, m."""
        card = as_strip(card)
        return self.chord_ratio * card.length

    def bending_energy(self, card: Strip) -> float:
        """Bending energy U, J."""
        card = as_strip(card)
        return self.energy_ratio * card.EI / card.length


def _elastica_parameter(end_ratio: float) -> float:
    """Elliptic parameter m with 2 E(m) / K(m) - 1 = end_ratio (Timoshenko & Gere 1961, 2.7)."""
    r = checks.in_open_interval("end_ratio", end_ratio, 0.0, 1.0)
    # 2E/K - 1 falls monotonically from 1 (m = 0) to 0 at m ~ 0.826 and -1 as m -> 1.
    return brentq(lambda m: 2.0 * ellipe(m) / ellipk(m) - 1.0 - r, 0.0, 0.99, **_BRENTQ)


def elastica_solution(end_ratio: float) -> ElasticaSolution:
    """Pinned-pinned elastica with chord ``end_ratio * L``.

    Formulas of Timoshenko & Gere (1961), *Theory of Elastic Stability*, section 2.7, and
    Love (1927), *Mathematical Theory of Elasticity*, ch. XIX: with k = sin(alpha/2),
    m = k^2, K = K(m), E = E(m): chord/L = 2E/K - 1, P/Pcr = (2K/pi)^2, mid deflection
    kL/K, bending energy U = 8 EI K (E - (1 - m) K) / L.

    Parameters
    ----------
    end_ratio : float
        Chord over length, in (0, 1).

    Returns
    -------
    ElasticaSolution
        Dimensionless solution; its methods give SI values for a card.
    """
    m = _elastica_parameter(end_ratio)
    kk, ee = float(ellipk(m)), float(ellipe(m))
    k = math.sqrt(m)
    return ElasticaSolution(
        end_ratio=float(end_ratio), m=m, k=k, end_rotation=2.0 * math.asin(k),
        load_ratio=float((2.0 * kk / math.pi) ** 2), chord_ratio=float(2.0 * ee / kk - 1.0),
        mid_deflection_ratio=float(k / kk), energy_ratio=float(8.0 * kk * (ee - (1.0 - m) * kk)))


def incomplete_ellipe(phi: np.ndarray, m: float) -> np.ndarray:
    """Incomplete elliptic integral of the second kind E(phi | m) for any real phi.

    Carlson's symmetric form on the reduced amplitude (DLMF 19.25.9):
    E(phi) = 2 j E(m) + s R_F(c^2, 1 - m s^2, 1) - (m/3) s^3 R_D(c^2, 1 - m s^2, 1) with
    j = round(phi / pi), s, c = sin, cos(phi - j pi).  Used instead of
    ``scipy.special.ellipeinc``, which returns wrong values at isolated arguments in SciPy
    1.17 (ellipeinc(2.153967131882394, 0.04968352528756078) gives 1.92728, not 2.12117).
    """
    phi = np.asarray(phi, dtype=float)
    j = np.round(phi / math.pi)
    s, c = np.sin(phi - j * math.pi), np.cos(phi - j * math.pi)
    delta = 1.0 - m * s**2
    return (2.0 * j * ellipe(m) + s * elliprf(c**2, delta, 1.0)
            - m / 3.0 * s**3 * elliprd(c**2, delta, 1.0))


def elastica_shape(card_or_length: Union[Strip, float], end_ratio: float,
                   s: np.ndarray) -> np.ndarray:
    """Positions of the pinned-pinned elastica at arclengths ``s``.

    Timoshenko & Gere (1961) section 2.7 with u = 2 K s / L + K:
    x = (L/K)(E(am u | m) - E) - s, y = -(k L / K) cn(u | m); this puts s = 0 at the
    origin, s = L at (end_ratio L, 0) and the bow towards +y (y(L/2) = k L / K).

    Parameters
    ----------
    card_or_length : Strip (or an object with its raw attributes) or float
        The card, or the length L in m.
    end_ratio : float
        Chord over length, in (0, 1).
    s : array_like
        Arclengths in [0, L], m.

    Returns
    -------
    numpy.ndarray
        Positions, shape (len(s), 2), m.
    """
    length = as_strip(card_or_length).length if hasattr(card_or_length, "length") else \
        checks.positive("card_or_length", card_or_length)
    s = np.asarray(s, dtype=float)
    if np.any(s < -1e-12 * length) or np.any(s > length * (1 + 1e-12)):
        raise ValueError(f"s must lie in [0, L] = [0, {length:g}] m, got values outside")
    m = _elastica_parameter(end_ratio)
    kk, ee = ellipk(m), ellipe(m)
    u = 2.0 * kk * s / length + kk
    _, cn, _, phi = ellipj(u, m)
    x = length / kk * (incomplete_ellipe(phi, m) - ee) - s
    y = -math.sqrt(m) * length / kk * cn
    return np.column_stack([x, y])


# --------------------------------------------------------------------------- cantilever

@dataclass(frozen=True)
class CantileverTip:
    """Tip of a clamped cantilever under a dead transverse tip load (unit length).

    Attributes
    ----------
    x : float
        Tip position along the undeformed axis over L.
    deflection : float
        Tip deflection in the load direction over L.
    rotation : float
        Tip slope, rad.
    """

    x: float
    deflection: float
    rotation: float


def cantilever_tip(load_parameter: float) -> CantileverTip:
    """Large-deflection cantilever with a dead tip load (Bisshopp & Drucker 1945).

    Solves theta'' = -alpha cos(theta) on s in [0, 1] with theta(0) = 0 (clamp) and
    theta'(1) = 0 (moment-free tip) by shooting on theta'(0), where alpha = F L^2 / EI
    (Bisshopp & Drucker, Quart. Appl. Math. 3, 272-275, 1945). alpha = 1 gives a tip
    deflection of 0.3017 L, alpha = 2 gives 0.4935 L.

    Parameters
    ----------
    load_parameter : float
        alpha = F L^2 / EI, dimensionless, > 0.

    Returns
    -------
    CantileverTip
        Dimensionless tip position, deflection and rotation.
    """
    alpha = checks.positive("load_parameter", load_parameter)

    def rhs(_s: float, z: np.ndarray) -> np.ndarray:
        theta, kappa = z[0], z[1]
        return np.array([kappa, -alpha * math.cos(theta), math.cos(theta), math.sin(theta)])

    def shoot(curvature0: float) -> np.ndarray:
        sol = solve_ivp(rhs, (0.0, 1.0), [0.0, curvature0, 0.0, 0.0], method="DOP853",
                        rtol=1e-13, atol=1e-14)
        return sol.y[:, -1]

    # theta'(0) = alpha * x_tip lies in (0, alpha]: the root moment is F times the lever arm.
    c0 = brentq(lambda c: shoot(c)[1], 0.0, alpha, **_BRENTQ)
    theta, _, x, y = shoot(c0)
    return CantileverTip(x=float(x), deflection=float(y), rotation=float(theta))


# --------------------------------------------------------------------------- beam modes

def beam_eigenvalues(support: str, count: int) -> np.ndarray:
    """Dimensionless beam frequency parameters beta_n L of a uniform Euler-Bernoulli beam.

    Roots of the characteristic equations (Blevins 1979, *Formulas for natural frequency and
    mode shape*, table 8-1): free-free cosh(bL) cos(bL) = 1 (rigid modes excluded),
    clamped-free cosh(bL) cos(bL) = -1, pinned-pinned sin(bL) = 0.

    Parameters
    ----------
    support : {"free", "clamped-free", "pinned"}
        Boundary conditions of both ends.
    count : int
        Number of elastic modes, >= 1.

    Returns
    -------
    numpy.ndarray
        beta_n L, shape (count,), increasing.
    """
    checks.choice("support", support, BEAM_SUPPORTS)
    count = checks.integer_at_least("count", count, 1)
    n = np.arange(1, count + 1)
    if support == "pinned":
        return n * math.pi
    # Written as cos x -/+ 1/cosh x so that it stays O(1): one root in each bracket below.
    if support == "free":
        f, brackets = (lambda x: math.cos(x) - 1.0 / math.cosh(x)), n
    else:
        f, brackets = (lambda x: math.cos(x) + 1.0 / math.cosh(x)), n - 1
    return np.array([brentq(f, j * math.pi, (j + 1) * math.pi, **_BRENTQ) for j in brackets])


def beam_frequencies(card: Strip, support: str, count: int) -> np.ndarray:
    """Natural frequencies of the card as an Euler-Bernoulli beam, Hz.

    omega_n = (beta_n L)^2 sqrt(EI / (rho A L^4)) (Blevins 1979, table 8-1) with
    ``card.EI`` and ``card.linear_density``.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card.
    support : {"free", "clamped-free", "pinned"}
        Boundary conditions.
    count : int
        Number of elastic modes.

    Returns
    -------
    numpy.ndarray
        Frequencies, Hz, shape (count,).
    """
    card = as_strip(card)
    bl = beam_eigenvalues(support, count)
    omega = bl**2 * math.sqrt(card.EI / (card.linear_density * card.length**4))
    return omega / (2.0 * math.pi)


def euler_buckling_load(card: Strip, support: str) -> float:
    """Euler buckling load of the card as a beam, N (Timoshenko & Gere 1961, 2.1-2.2).

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (uses ``card.EI``).
    support : {"pinned", "clamped-free"}
        pinned-pinned (pi^2 EI / L^2) or a cantilever loaded at its tip (pi^2 EI / (4 L^2)).

    Returns
    -------
    float
        Critical compressive load, N.
    """
    card = as_strip(card)
    checks.choice("support", support, ("pinned", "clamped-free"))
    factor = 1.0 if support == "pinned" else 0.25
    return factor * math.pi**2 * card.EI / card.length**2


# --------------------------------------------------------------------------- plates

@dataclass(frozen=True)
class NavierFrequencies:
    """Frequencies of the simply supported rectangular plate with their half-wave numbers.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Hz, sorted, shape (count,).
    orders : numpy.ndarray
        (m, n) half-waves along the length (x) and the width (y), shape (count, 2).
    """

    frequencies: np.ndarray
    orders: np.ndarray


def plate_navier_frequencies(card: Strip, count: int) -> NavierFrequencies:
    """Natural frequencies of the simply supported card as a Kirchhoff plate.

    Navier solution (Leissa 1969, *Vibration of Plates*, NASA SP-160, sec. 4.1):
    omega_mn = pi^2 (m^2/a^2 + n^2/b^2) sqrt(D / (rho h)), a = length, b = width.

    Parameters
    ----------
    card : Strip or any object with its raw attributes (see reference_fem.strip)
        The card (uses ``plate_rigidity``, ``density``, ``thickness``).
    count : int
        Number of modes, >= 1.

    Returns
    -------
    NavierFrequencies
        Sorted frequencies (Hz) and their (m, n).
    """
    card = as_strip(card)
    count = checks.integer_at_least("count", count, 1)
    # Any of the first ``count`` modes has m, n <= count, so this grid holds them all.
    m, n = np.meshgrid(np.arange(1, count + 1), np.arange(1, count + 1), indexing="ij")
    m, n = m.ravel(), n.ravel()
    rate = math.pi**2 * (m**2 / card.length**2 + n**2 / card.width**2)
    omega = rate * math.sqrt(card.plate_rigidity / (card.density * card.thickness))
    order = np.lexsort((n, m, omega))[:count]
    return NavierFrequencies(frequencies=omega[order] / (2.0 * math.pi),
                             orders=np.column_stack([m[order], n[order]]))


def plate_buckling_coefficient(aspect: float, m: int | None = None) -> float:
    """Buckling coefficient k of a simply supported plate in uniaxial compression.

    N_cr = k pi^2 D / b^2 with k = (m b/a + a/(m b))^2, a the loaded length, b the loaded
    edge, m the half-waves along a (Timoshenko & Gere 1961, sec. 9.2; Bryan 1891).

    Parameters
    ----------
    aspect : float
        a / b, > 0.
    m : int, optional
        Number of half-waves; if omitted, k is minimised over m >= 1.

    Returns
    -------
    float
        k, dimensionless.
    """
    aspect = checks.positive("aspect", aspect)
    if m is not None:
        m = checks.integer_at_least("m", m, 1)
        return (m / aspect + aspect / m) ** 2
    # k(m) is convex in m with its minimum near m = aspect: checking around it suffices.
    candidates = np.arange(max(1, math.floor(aspect)), math.ceil(aspect) + 2)
    return float(np.min((candidates / aspect + aspect / candidates) ** 2))
