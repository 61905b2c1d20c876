"""Closed-form reference of the benchmark cantilever: linear Euler-Bernoulli modal superposition.

A uniform clamped-free Euler-Bernoulli beam of length L, bending stiffness EI and mass per
length rho A has modes (Meirovitch 1967, *Analytical Methods in Vibrations*, sec. 5.10;
Blevins 1979, *Formulas for Natural Frequency and Mode Shape*, table 8-1)

    phi_n(x) = cosh(b x) - cos(b x) - sigma_n (sinh(b x) - sin(b x)),   b = beta_n,
    cos(beta_n L) cosh(beta_n L) = -1,   sigma_n = (cosh bL + cos bL) / (sinh bL + sin bL),
    omega_n = (beta_n L)^2 sqrt(EI / (rho A L^4)),

normalised so that int_0^L phi_n^2 dx = L and |phi_n(L)| = 2. Released from rest out of the
static tip-load deflection w0(x) = P x^2 (3L - x) / (6 EI) (tip deflection P L^3 / (3 EI)),
the tip moves as

    w(L, t) = sum_n a_n phi_n(L) cos(omega_n t),   a_n = int w0 phi_n dx / int phi_n^2 dx.

The coefficients have a second, independent closed form: the static shape is the modal
response to the tip load, a_n = P phi_n(L) / (rho A L omega_n^2); the tests check that the
quadrature projection agrees with it, that the series reproduces the static tip at t = 0 and
that the roots match the tabulated beta_n L = 1.87510, 4.69409, 7.85476.

The hyperbolic terms are evaluated in an overflow-free form, so any number of modes works.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Tabulated first roots of cos(x) cosh(x) = -1 (Blevins 1979, table 8-1).
TABULATED_BETA_L = (1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839)


def clamped_free_roots(count: int) -> Array:
    """The first ``count`` roots beta_n L of cos(x) cosh(x) = -1 (dimensionless).

    Solved as cos(x) + 1/cosh(x) = 0 (same roots, no overflow), bracketed around the
    asymptote (2n - 1) pi / 2.
    """
    def f(x: float) -> float:
        return np.cos(x) + 1.0 / np.cosh(x)

    roots = []
    for n in range(1, count + 1):
        guess = (2 * n - 1) * np.pi / 2
        roots.append(scipy.optimize.brentq(f, guess - 0.5, guess + 0.5, xtol=1e-14, rtol=1e-15))
    return np.array(roots)


def mode_shape(beta_l: float, xi: ArrayLike) -> Array:
    """phi(xi) of the clamped-free mode with root ``beta_l`` at xi = x / L in [0, 1] (-),
    normalised to int_0^1 phi^2 dxi = 1.

    cosh(z) - sigma sinh(z) is rewritten as ((1 - sigma) e^z + (1 + sigma) e^-z) / 2 with
    1 - sigma = (sin bL - cos bL - e^-bL) / (sinh bL + sin bL), so that e^z / sinh(bL)
    never overflows for z <= bL.
    """
    z = beta_l * np.asarray(xi, float)
    bl = beta_l
    denom = np.sinh(bl) + np.sin(bl) if bl < 30.0 else None
    if denom is not None:
        sigma = (np.cosh(bl) + np.cos(bl)) / denom
        one_minus = (np.sin(bl) - np.cos(bl) - np.exp(-bl)) / denom
        grow = 0.5 * one_minus * np.exp(z)
    else:  # sinh(bL) ~ e^bL / 2: (1 - sigma) e^z ~ 2 (sin bL - cos bL) e^(z - bL)
        sigma = 1.0 + 2.0 * (np.cos(bl) - np.sin(bl)) * np.exp(-bl)
        grow = (np.sin(bl) - np.cos(bl)) * np.exp(z - bl)
    hyperbolic = grow + 0.5 * (1.0 + sigma) * np.exp(-z)
    return hyperbolic - np.cos(z) + sigma * np.sin(z)


@dataclass(frozen=True)
class ModalCantilever:
    """The released clamped-free beam of the performance benchmark.

    Parameters
    ----------
    length : float
        Free length L, m.
    EI : float
        Bending stiffness, N m^2.
    linear_density : float
        Mass per length rho A, kg/m.
    tip_deflection : float
        Initial static tip deflection w0(L), m (its sign is the direction).
    n_modes : int
        Modes kept in the superposition.
    """

    length: float
    EI: float
    linear_density: float
    tip_deflection: float
    n_modes: int = 40

    @cached_property
    def beta_l(self) -> Array:
        """Roots beta_n L (-)."""
        return clamped_free_roots(self.n_modes)

    @property
    def omega(self) -> Array:
        """Angular frequencies omega_n, rad/s."""
        return self.beta_l**2 * np.sqrt(self.EI / (self.linear_density * self.length**4))

    @property
    def frequencies(self) -> Array:
        """Frequencies omega_n / 2 pi, Hz."""
        return self.omega / (2.0 * np.pi)

    @property
    def tip_load(self) -> float:
        """The static tip load P = 3 EI w0(L) / L^3 that makes the initial shape, N."""
        return 3.0 * self.EI * self.tip_deflection / self.length**3

    def static_shape(self, x: ArrayLike) -> Array:
        """w0(x) = P x^2 (3L - x) / (6 EI), m."""
        x = np.asarray(x, float)
        return self.tip_load * x**2 * (3.0 * self.length - x) / (6.0 * self.EI)

    def coefficients(self, method: str = "analytic") -> Array:
        """Modal amplitudes a_n (m) of the unit-normalised shapes phi_n(x / L).

        ``"analytic"``: a_n = P phi_n(L) / (rho A L omega_n^2); ``"projection"``: Gauss-Legendre
        quadrature of int w0 phi_n dx / L (an independent check of the former).
        """
        bl = self.beta_l
        tip_phi = np.array([mode_shape(b, 1.0) for b in bl])
        if method == "analytic":
            return self.tip_load * tip_phi / (self.linear_density * self.length * self.omega**2)
        if method == "projection":
            # polynomial times oscillation: 400 Gauss points on 8 panels are exact to round-off
            nodes, weights = np.polynomial.legendre.leggauss(50)
            edges = np.linspace(0.0, 1.0, 9)
            xi = np.concatenate([0.5 * (b - a) * nodes + 0.5 * (a + b) for a, b in zip(edges, edges[1:])])
            wq = np.concatenate([0.5 * (b - a) * weights for a, b in zip(edges, edges[1:])])
            w0 = self.static_shape(xi * self.length)
            return np.array([np.sum(wq * w0 * mode_shape(b, xi)) for b in bl])
        raise ValueError(f"method must be 'analytic' or 'projection', got {method!r}")

    def displacement(self, x: ArrayLike, t: ArrayLike) -> Array:
        """w(x, t), m, on the outer grid of ``t`` (s) by ``x`` (m): shape (len(t), len(x))."""
        t = np.atleast_1d(np.asarray(t, float))
        xi = np.atleast_1d(np.asarray(x, float)) / self.length
        a = self.coefficients()
        shapes = np.array([mode_shape(b, xi) for b in self.beta_l])  # (modes, x)
        return (np.cos(np.outer(t, self.omega)) * a) @ shapes

    def tip_velocity(self, t: ArrayLike) -> Array:
        """Tip velocity dw(L, t)/dt, m/s, at times ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, float))
        amp = self.coefficients() * np.array([mode_shape(b, 1.0) for b in self.beta_l])
        return -(np.sin(np.outer(t, self.omega)) * (amp * self.omega)).sum(axis=1)

    def tip(self, t: ArrayLike) -> Array:
        """Tip deflection w(L, t), m, at times ``t`` (s)."""
        return self.displacement([self.length], t)[:, 0]
