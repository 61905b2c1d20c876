"""Small in-plane vibrations of the straight card: bending frequencies and mode shapes."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from . import checks
from .banded import DIAGONAL_ROW
from .beam import DiscreteBeam
from .card import Card
from .statics import clamped_beam

Array = NDArray[np.float64]

#: Supports accepted by :func:`frequencies`.
SUPPORTS = ("free", "clamped-free", "pinned")


def frequencies(card: Card, n_nodes: int, support: str, count: int = 3) -> Array:
    """Lowest in-plane bending frequencies of the straight card, Hz.

    The linearised problem K phi = omega^2 M phi about the straight state splits into an
    axial and a transverse part exactly (Hessian y-y block, lumped masses), so only the
    transverse block is solved, as a banded symmetric eigenproblem (LAPACK sbevx); the
    axial modes, thousands of Hz higher, never mix into the list.

    Parameters
    ----------
    card : Card
    n_nodes : int
        Number of nodes, >= 3 (>= 5 for "free").
    support : {"free", "clamped-free", "pinned"}
        ``"free"`` drops the two rigid modes (translation, rotation); ``"clamped-free"``
        holds the first two nodes (the clamp mid-way between them, see
        :func:`~debspring.statics.clamped_beam`); ``"pinned"`` holds both ends in y.
    count : int
        How many frequencies, >= 1.

    Returns
    -------
    (count,) array of frequencies in Hz, ascending.
    """
    omega2, _, _ = _modes(card, n_nodes, support, count)
    return np.sqrt(np.maximum(omega2, 0.0)) / (2.0 * np.pi)


def mode_shapes(card: Card, n_nodes: int, support: str, count: int = 3) -> tuple[Array, Array, Array]:
    """Frequencies (Hz), node arclengths s (N,) in m and transverse mode shapes (count, N),
    each normalised to unit maximum displacement."""
    omega2, s, shapes = _modes(card, n_nodes, support, count)
    shapes = shapes / np.max(np.abs(shapes), axis=1, keepdims=True)
    return np.sqrt(np.maximum(omega2, 0.0)) / (2.0 * np.pi), s, shapes


def _modes(card: Card, n_nodes: int, support: str, count: int) -> tuple[Array, Array, Array]:
    checks.choice("support", support, SUPPORTS)
    n_nodes = checks.integer_at_least("n_nodes", n_nodes, 5 if support == "free" else 3)
    count = checks.integer_at_least("count", count, 1)
    beam = clamped_beam(card, n_nodes) if support == "clamped-free" else \
        DiscreteBeam.uniform(card, n_nodes)
    # held nodes sit at the ends, so the free ones are one contiguous run [a, b)
    a, b = {"free": (0, n_nodes), "clamped-free": (2, n_nodes),
            "pinned": (1, n_nodes - 1)}[support]
    rigid = 2 if support == "free" else 0
    n_free = b - a
    if count > n_free - rigid:
        raise ValueError(f"count must be at most {n_free - rigid} for {n_nodes} nodes with "
                         f"support {support!r}, got {count}")
    k_yy = _transverse_stiffness(beam)
    # M^-1/2 K M^-1/2 keeps the band: entry K[i+j, i] is scaled by 1/sqrt(m_i m_{i+j})
    inv_sqrt_m = 1.0 / np.sqrt(beam.masses[a:b])
    band = np.zeros((3, n_free))
    for j in range(3):  # the three diagonals of the y-y block, not nodes
        band[j, : n_free - j] = k_yy[j, a: b - j] * inv_sqrt_m[: n_free - j] * inv_sqrt_m[j:]
    vals, vecs = scipy.linalg.eig_banded(band, lower=True, select="i",
                                         select_range=(0, rigid + count - 1))
    vals, vecs = vals[rigid:], vecs[:, rigid:]
    shapes = np.zeros((count, n_nodes))
    shapes[:, a:b] = (vecs * inv_sqrt_m[:, None]).T
    return vals, beam.arclength, shapes


def _transverse_stiffness(beam: DiscreteBeam) -> Array:
    """Lower band (3, N) of the y-y block of the Hessian at the straight state, N/m:
    row j holds the j-th sub-diagonal (entries K[i+j, i] at column i)."""
    el = beam.evaluate(beam.straight())
    ab = beam.layout.hessian(el.stretch_hess, el.bend_hess)
    n = beam.n_nodes
    band = np.zeros((3, n))
    for j in range(3):  # node offsets 0, 1, 2: DOF offsets 0, 2, 4 between y DOFs
        # K[2(i+j)+1, 2i+1] sits at ab[DIAGONAL_ROW + 2j, 2i + 1]
        band[j, : n - j] = ab[DIAGONAL_ROW + 2 * j, 1: 2 * (n - j): 2]
    return band
