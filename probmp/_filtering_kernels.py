"""Compiled (numba) glue of the gtsam step of :class:`probmp.filtering.FactorGraphEKF`.

A dozen small numpy calls per filter step cost more than the arithmetic they do, so these
three are compiled. Each docstring gives the numpy expression it computes (its reference),
and ``tests/test_filtering.py`` compares kernel and expression on random inputs; the whole
filter's reference is its ``backend="numpy"`` (a covariance-form EKF).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["all_finite", "fill_step_blocks", "gate_and_solve"]


@numba.njit(cache=True)
def all_finite(x, F):
    """Whether every entry of x (n,) and F (n, n) is finite: ``np.isfinite(x).all() and np.isfinite(F).all()``."""
    for v in x:
        if not math.isfinite(v):
            return False
    for i in range(F.shape[0]):
        for j in range(F.shape[1]):
            if not math.isfinite(F[i, j]):
                return False
    return True


@numba.njit(cache=True)
def fill_step_blocks(A0, R, nWq, F, b, Wz, y):
    """Write the prior and motion blocks of the step's factor, ``A0[:n] = R`` and
    ``A0[n:2n] = nWq @ F`` (``nWq = -Wq``), and the whitened innovation ``b[:] = Wz @ y``
    (when ``b`` is not empty)."""
    n = R.shape[0]
    for i in range(n):
        for j in range(n):
            A0[i, j] = R[i, j]
            s = 0.0
            for k in range(n):
                s += nWq[i, k] * F[k, j]
            A0[n + i, j] = s
    for i in range(b.shape[0]):
        s = 0.0
        for k in range(y.shape[0]):
            s += Wz[i, k] * y[k]
        b[i] = s


@numba.njit(cache=True)
def gate_and_solve(b, d0, R, d, x_bar, gate, scale=1.0):
    """The step's squared Mahalanobis distance ``scale**2 * max(0, b @ b - d0 @ d0 - d @ d)``
    and, if it is within ``gate``, the updated mean ``x_bar + scale * solve_triangular(R, d)``
    (back substitution, ``R`` upper triangular). ``scale`` is the power of two by which the
    innovation behind ``b`` was divided (1 unless it was huge); a distance that is NaN (an
    elimination that overflowed) or overflows is ``inf``, never 0. Returns
    ``(distance, x_new, status)``: status 1 updated, 0 gated out (``x_new`` is ``x̄``), -1 singular ``R``."""
    m = 0.0
    for v in b:
        m += v * v
    for v in d0:
        m -= v * v
    for v in d:
        m -= v * v
    if m != m:
        m = np.inf
    m = max(0.0, m)
    if scale != 1.0 and m > 0.0:
        m = m * scale * scale
    x_new = x_bar.copy()
    if m > gate:
        return m, x_new, 0
    n = d.shape[0]
    delta = np.empty(n)
    for i in range(n - 1, -1, -1):
        if R[i, i] == 0.0:
            return m, x_new, -1
        s = d[i]
        for j in range(i + 1, n):
            s -= R[i, j] * delta[j]
        delta[i] = s / R[i, i]
    for i in range(n):
        x_new[i] += delta[i] if scale == 1.0 else scale * delta[i]
    return m, x_new, 1
