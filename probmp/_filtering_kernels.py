"""Compiled (numba) glue of the gtsam step of :class:`probmp.filtering.FactorGraphEKF`, and the
covariance-form step of its ``backend="compiled"``.

A dozen small numpy calls per filter step cost more than the arithmetic they do, so these
are compiled. Each docstring gives the numpy expression it computes (its reference),
and ``tests/test_filtering.py`` compares kernel and expression on random inputs; the whole
filter's reference is its ``backend="numpy"`` (a covariance-form EKF), whose step
``FactorGraphEKF._step_numpy`` is the reference of :func:`covariance_step` (the same
operations; the same numbers to rounding, tested).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["all_finite", "fill_step_blocks", "gate_and_solve", "covariance_step"]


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


@numba.njit(cache=True)
def covariance_step(x_bar, P, F, Qdt, y, s, H, Rz, gate, predicted, measured):
    """One covariance-form EKF step, ``FactorGraphEKF._step_numpy`` in one call.

    ``P̄ = F P Fᵀ + Qdt`` (``Qdt`` = Q_c dt; ``P̄ = P`` unless ``predicted``); without a measurement
    (``measured`` False) or with an innovation that overflowed (``s`` inf) the prior; else, with the
    innovation ``y`` (m,) divided by the power of two ``s``, ``S = H P̄ Hᵀ + Rz``, ``[a, B] = S⁻¹ [y, H P̄]``,
    the squared Mahalanobis distance ``s² y·a`` (no NaN: an overflow is inf) and, within ``gate``, the
    update ``x̄ + s (H P̄)ᵀ a``, ``P̄ − (H P̄)ᵀ B`` symmetrised. Returns ``(x (n,), P (n, n), distance,
    accepted)``; the distance is NaN without a measurement.
    """
    Pb = F @ P @ F.T + Qdt if predicted else P.copy()
    if not measured:
        return x_bar.copy(), Pb, np.nan, False
    if s == np.inf:
        return x_bar.copy(), Pb, np.inf, False
    HP = H @ Pb
    S = HP @ H.T + Rz
    m = y.shape[0]
    rhs = np.empty((m, 1 + Pb.shape[0]))
    rhs[:, 0] = y
    rhs[:, 1:] = HP
    sol = np.linalg.solve(S, rhs)
    d = 0.0
    for i in range(m):
        d += y[i] * sol[i, 0]
    if s != 1.0 and d > 0.0:
        d = d * s * s
    if d <= gate:
        gain_y = HP.T @ np.ascontiguousarray(sol[:, 0])
        x_new = x_bar + (gain_y if s == 1.0 else s * gain_y)
        Pn = Pb - HP.T @ np.ascontiguousarray(sol[:, 1:])
        return x_new, 0.5 * (Pn + Pn.T), d, True
    return x_bar.copy(), Pb, d, False
