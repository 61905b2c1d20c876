"""Small dense algebra for the compiled contact solves, each the NumPy or LAPACK call it
replaces to the bit where it can be: NumPy's pairwise sum, matrix products that skip BLAS
on empty operands, and the multi-column band solve of
:meth:`debspring.joint_solve._CardRows.back_substitute` (LAPACK gbsv).
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .banded import HALF_BANDWIDTH, STORAGE_ROWS


def _block_sum(a, lo, n):
    """NumPy's sum of a block of at most 128 entries a[lo:lo+n]: eight running sums
    combined pairwise, then the remainder."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _pairwise_sum(a):
    """NumPy's pairwise summation of ``a`` (numpy/_core/src/umath/loops_utils.h.src:
    blocks of 128, halves rounded to a multiple of 8 above), so that a mean here is
    NumPy's to the bit. The halving is walked with an explicit stack: numba's cache does
    not keep recursive functions."""
    lo_s, n_s = np.empty(64, np.int64), np.empty(64, np.int64)
    stage, left = np.zeros(64, np.int64), np.zeros(64)
    lo_s[0], n_s[0] = 0, a.shape[0]
    top, value, returning = 0, 0.0, False
    while top >= 0:
        if returning:                # a half's sum arrives at frame ``top``
            if stage[top] == 1:
                left[top], stage[top], returning = value, 2, False
            else:
                value = left[top] + value
                top -= 1
            continue
        if n_s[top] <= 128:
            value, returning = _block_sum(a, lo_s[top], n_s[top]), True
            top -= 1
            continue
        n2 = n_s[top] // 2
        n2 -= n2 % 8
        if stage[top] == 0:          # first the lower half, then the upper one
            stage[top], lo_s[top + 1], n_s[top + 1] = 1, lo_s[top], n2
        else:
            stage[top], lo_s[top + 1], n_s[top + 1] = 3, lo_s[top] + n2, n_s[top] - n2
        top += 1
        stage[top] = 0
    return value


def _mv(a, x):
    """a @ x, zeros where a dimension is 0 (BLAS is not called on empty operands)."""
    if a.shape[0] == 0 or a.shape[1] == 0:
        return np.zeros(a.shape[0])
    return np.dot(a, x)


def _mm(a, b):
    """a @ b, zeros where a dimension is 0."""
    if a.shape[0] == 0 or a.shape[1] == 0 or b.shape[1] == 0:
        return np.zeros((a.shape[0], b.shape[1]))
    return np.dot(a, b)


def _back_substitute(gbsv, ab, r, cols):
    """J^-1 [-r | gh S D^T] as (1 + R_k, 2N) rows (the columns of
    :meth:`debspring.joint_solve._CardRows.back_substitute`); ok False where the LU fails."""
    n = ab.shape[1]
    lu = ab.T.copy()
    b = cols.copy()
    for i in range(n):
        b[0, i] = -r[i]
    ints = np.array([n, HALF_BANDWIDTH, HALF_BANDWIDTH, b.shape[0], STORAGE_ROWS, n, 0], np.int32)
    pivots = np.empty(n, np.int32)
    gbsv(ints[0:].ctypes.data, ints[1:].ctypes.data, ints[2:].ctypes.data,
         ints[3:].ctypes.data, lu.ctypes.data, ints[4:].ctypes.data, pivots.ctypes.data,
         b.ctypes.data, ints[5:].ctypes.data, ints[6:].ctypes.data)
    return b, ints[6] == 0 and np.isfinite(b).all()


if kernels.COMPILED:
    _nb = kernels.numba
    _block_sum = _nb.njit(cache=True)(_block_sum)
    _pairwise_sum = _nb.njit(cache=True)(_pairwise_sum)
    _mv = _nb.njit(cache=True)(_mv)
    _mm = _nb.njit(cache=True)(_mm)
    _back_substitute = _nb.njit(cache=True)(_back_substitute)
