"""Flight states and accelerations of mocap frames, by Savitzky-Golay differentiation.

Velocities and accelerations are Savitzky-Golay derivatives of positions and
quaternions; the angular velocity and acceleration in the object frame are
``ω = 2 vec(q̄ ⊗ q̇)`` and ``ω̇ = 2 vec(q̄ ⊗ q̈)``.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from ds.flight.features import STATE_DIM
from probmp.rotations import quat_conjugate, quat_multiply, quat_normalize
from probmp.validation import check_array, check_int

__all__ = ["estimate_derivatives"]


def estimate_derivatives(t, position, quaternion, window: int = 13, polyorder: int = 4):
    """Flight states and accelerations from mocap frames (Savitzky-Golay).

    Frames with NaN split the throw into segments; segments shorter than
    ``window`` are skipped and ``window // 2`` samples are dropped at each end of a
    segment (where the filter extrapolates).

    Parameters
    ----------
    t : array_like (T,)
        Uniformly spaced times, s.
    position : array_like (T, 3)
        NaN rows allowed for dropped frames (a row is all NaN or finite; inf is refused).
    quaternion : array_like (T, 4)
        Sign-continuous quaternions (NaN rows allowed for dropped frames, as ``position``).
    window : int
        Odd Savitzky-Golay window length, samples.
    polyorder : int

    Returns
    -------
    states : ndarray (n, 13)
        ``(p, q, ṗ, ω)``.
    accelerations : ndarray (n, 6)
        ``(p̈, ω̇)`` (world frame, object frame).
    """
    t = check_array(t, "t", ndim=1, min_rows=2)
    pos = check_array(position, "position", shape=(len(t), 3), finite=False)
    quat = check_array(quaternion, "quaternion", shape=(len(t), 4), finite=False)
    for arr, name in ((pos, "position"), (quat, "quaternion")):
        nan = np.isnan(arr)
        if np.isinf(arr).any() or np.any(nan.any(axis=1) & ~nan.all(axis=1)):
            raise ValueError(f"{name} must hold finite rows or all-NaN rows (dropped frames), got inf or a partly NaN row")
    window = check_int(window, "window", minimum=3)
    if window % 2 == 0:
        raise ValueError(f"window must be odd, got {window!r}")
    polyorder = check_int(polyorder, "polyorder", minimum=2, maximum=window - 1)
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise ValueError("t must be strictly increasing and uniformly spaced")
    dt = float(dt.mean())
    ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(quat), axis=1)
    states, accs = [], []
    half = window // 2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start < max(window, 2 * half + 1):
            continue
        seg = slice(start, stop)
        p = pos[seg]
        qq = quat[seg].copy()
        for i in range(1, len(qq)):  # enforce sign continuity within the segment
            if qq[i] @ qq[i - 1] < 0:
                qq[i] = -qq[i]
        sg = [savgol_filter(a, window, polyorder, deriv=d, delta=dt, axis=0) for a in (p, qq) for d in (0, 1, 2)]
        p0, p1, p2, q0, q1, q2 = sg
        qn = quat_normalize(q0)
        qc = quat_conjugate(qn)
        omega = 2.0 * quat_multiply(qc, q1)[:, 1:]
        omega_dot = 2.0 * quat_multiply(qc, q2)[:, 1:]
        keep = slice(half, len(p) - half)
        states.append(np.concatenate([p0, qn, p1, omega], axis=1)[keep])
        accs.append(np.concatenate([p2, omega_dot], axis=1)[keep])
    if not states:
        return np.empty((0, STATE_DIM)), np.empty((0, 6))
    return np.vstack(states), np.vstack(accs)
