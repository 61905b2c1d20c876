"""Richardson extrapolation of a refinement ladder: observed order, limit, error estimates.

A ladder is one quantity f_0, f_1, ..., f_K computed at resolutions h_i = h_0 / r^i (node
spacing or time step, each level ``r`` times finer). With an error C h^p the differences
d_i = f_{i+1} - f_i shrink by r^p per level, so the local order of a triple is
p_i = log(d_i / d_{i+1}) / log r, and the limit is f_K + d_{K-1} / (r^p - 1)
(Richardson 1911; Roache 1998, "Verification and Validation in Computational Science and
Engineering", ch. 5: the observed order and the grid-convergence error estimate).

An order is claimed only where the ladder shows one: the trailing triples whose
differences keep their sign and shrink by a local order of at least :data:`MIN_ORDER`.
Otherwise (the differences change sign or stop shrinking: a noise floor, e.g. an event
that lands on a different step) no order is claimed, the limit is the finest value and
the error at each level is its distance from the finest value plus the last change, which
the finest value itself may still carry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import checks

#: Least local order that counts as asymptotic convergence; below it the "extrapolation"
#: 1 / (r^p - 1) would amplify noise into an arbitrary limit.
MIN_ORDER = 0.5


@dataclass(frozen=True)
class Extrapolation:
    """One ladder's Richardson analysis (units of the quantity, order dimensionless).

    Attributes
    ----------
    values : the ladder, coarsest first.
    ratio : refinement ratio r between levels (-).
    order : observed order p; NaN where none is claimed.
    limit : the extrapolated value (the finest value where no order is claimed).
    errors : estimated |value - converged value| at each level, same units as ``values``.
    local_orders : p of each consecutive triple, NaN where its differences change sign.
    note : how the estimate was made, in words.
    """

    values: tuple[float, ...]
    ratio: float
    order: float
    limit: float
    errors: tuple[float, ...]
    local_orders: tuple[float, ...]
    note: str

    @property
    def has_order(self) -> bool:
        """Whether an asymptotic order was found."""
        return math.isfinite(self.order)

    def as_dict(self) -> dict:
        """Plain JSON-ready fields (NaN stays NaN)."""
        return dict(values=list(self.values), ratio=self.ratio, order=self.order,
                    limit=self.limit, errors=list(self.errors),
                    local_orders=list(self.local_orders), note=self.note)


def local_orders(values: Sequence[float], ratio: float = 2.0) -> np.ndarray:
    """Observed order of each consecutive triple of a ladder (NaN where undefined).

    Parameters
    ----------
    values : ladder f_0..f_K, coarsest first (K >= 2).
    ratio : refinement ratio r > 1 between levels.
    """
    f = np.asarray(values, float)
    d = np.diff(f)
    out = np.full(max(len(d) - 1, 0), np.nan)
    for i in range(len(out)):
        a, b = d[i], d[i + 1]
        if np.isfinite(a) and np.isfinite(b) and a * b > 0.0:
            out[i] = math.log(abs(a) / abs(b)) / math.log(ratio)
        elif np.isfinite(a) and np.isfinite(b) and a == 0.0 and b == 0.0:
            out[i] = np.inf                      # exact at every level: nothing left to fit
    return out


def extrapolate(values: Sequence[float], ratio: float = 2.0) -> Extrapolation:
    """Richardson analysis of a ladder (see the module docstring).

    Parameters
    ----------
    values : sequence of float
        The quantity at each level, coarsest first; at least 3 levels.
    ratio : float
        Refinement ratio r > 1 (2: dl or dt halved per level).

    Returns
    -------
    Extrapolation

    Raises
    ------
    ValueError
        Fewer than 3 values, or a ratio not above 1.
    """
    f = np.asarray(values, float)
    if f.ndim != 1 or len(f) < 3:
        raise ValueError(f"values must be a ladder of at least 3 levels, got {list(values)!r}")
    r = checks.positive("ratio", ratio)
    if r <= 1.0:
        raise ValueError(f"ratio must be > 1, got {ratio!r}")
    p_local = local_orders(f, r)
    if not np.all(np.isfinite(f)):
        n = len(f)
        return Extrapolation(tuple(f), r, math.nan, math.nan, (math.nan,) * n,
                             tuple(p_local), "a level failed to compute: no estimate")
    d = np.diff(f)
    if np.all(d == 0.0):
        return Extrapolation(tuple(f), r, math.inf, float(f[-1]), (0.0,) * len(f),
                             tuple(p_local), "identical at every level")
    # the asymptotic range: trailing triples with a finite local order >= MIN_ORDER
    k = len(p_local)
    while k > 0 and np.isfinite(p_local[k - 1]) and p_local[k - 1] >= MIN_ORDER:
        k -= 1
    n_trailing = len(p_local) - k
    if n_trailing == 0:
        last = abs(float(d[-1]))
        errors = tuple(abs(float(x - f[-1])) + last for x in f)
        return Extrapolation(tuple(f), r, math.nan, float(f[-1]), errors, tuple(p_local),
                             "no order: the last differences change sign or stop shrinking; "
                             "error = distance from the finest value + the last change")
    used = d[k:]                                   # the differences of the asymptotic range
    h = r ** -np.arange(k, len(d), dtype=float)    # their coarse-level spacing, h_0 = 1
    order = max(float(np.polyfit(np.log(h), np.log(np.abs(used)), 1)[0]), MIN_ORDER)
    limit = float(f[-1] + d[-1] / (r**order - 1.0))
    errors = tuple(abs(float(x) - limit) for x in f)
    return Extrapolation(tuple(f), r, order, limit, errors, tuple(p_local),
                         f"order {order:.2f} from the {n_trailing} finest triple(s); "
                         "error = distance from the Richardson limit")
