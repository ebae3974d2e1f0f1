"""Compiled (numba) kernel of the catching loop's palm test (:mod:`robots.catching`).

Private: :mod:`robots.catching` is the public module. :func:`comes_into_palm` is
:meth:`robots.catching.CatchingSystem.comes_into_palm` in one call — the object flown back from its
predicted state at the catch and the judge's palm-crossing test of each hand pose; its numpy reference
is that method with ``compiled=False`` (:func:`probmp.rotations.quat_exp`, ``quat_multiply``,
``quat_to_matrix`` and ``CatchingSystem._crossings`` on arrays), and tests/test_catching_kernels.py
checks that the two agree on random states and poses, crossings and clear passes both present.
The loop calls it on every sensor frame that carries a catch (about 80 times a simulated second) and
in the grasp choice: one compiled call instead of some thirty numpy calls on arrays of 21 frames.
"""

import math

import numba
import numpy as np

__all__ = ["comes_into_palm"]


@numba.njit(cache=True)
def comes_into_palm(x, X, look_back, gravity, z, z_mid, hx, hy):
    """Whether the object reaches each hand pose without coming through its palm: (n,) of bool.

    ``x`` (13,) the predicted flight state at the catch (position, unit quaternion, velocity, ω in the
    object frame); the object's frames over the last ``look_back`` s, at 21 times τ from ``look_back``
    to 0, p − v τ + ½ g τ² (``gravity`` (3,)) and q ⊗ exp(−ω τ); ``X`` (n, 4, 4) the hand poses (world);
    the palm: ``z`` (m,) the grasp segment's points along the object's z, ``z_mid`` the palm's mid-plane
    height and ``hx``, ``hy`` the footprint's half sizes widened by the object's radius. A pose fails
    where a point of the segment crosses the palm's mid-plane between two frames within the footprint.
    """
    k_steps = 21
    m = z.shape[0]
    # the object's frames (rotation, position) at the 21 times, once for every pose
    Ro = np.empty((k_steps, 3, 3))
    po = np.empty((k_steps, 3))
    step = (0.0 - look_back) / (k_steps - 1)
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    for i in range(k_steps):
        tau = look_back + i * step if i < k_steps - 1 else 0.0
        for a in range(3):
            po[i, a] = x[a] - x[7 + a] * tau + 0.5 * gravity[a] * tau * tau
        a0, a1, a2 = -x[10] * tau, -x[11] * tau, -x[12] * tau
        theta = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        s = math.sin(0.5 * theta) / theta if theta > 1e-8 else 0.5
        ew, ex, ey, ez = math.cos(0.5 * theta), s * a0, s * a1, s * a2
        w = qw * ew - qx * ex - qy * ey - qz * ez          # q ⊗ exp(−ω τ)
        u = qw * ex + qx * ew + qy * ez - qz * ey
        v = qw * ey - qx * ez + qy * ew + qz * ex
        t = qw * ez + qx * ey - qy * ex + qz * ew
        Ro[i, 0, 0], Ro[i, 0, 1], Ro[i, 0, 2] = w * w + u * u - v * v - t * t, 2 * (u * v - w * t), 2 * (u * t + w * v)
        Ro[i, 1, 0], Ro[i, 1, 1], Ro[i, 1, 2] = 2 * (u * v + w * t), w * w - u * u + v * v - t * t, 2 * (v * t - w * u)
        Ro[i, 2, 0], Ro[i, 2, 1], Ro[i, 2, 2] = 2 * (u * t - w * v), 2 * (v * t + w * u), w * w - u * u - v * v + t * t
    n = X.shape[0]
    out = np.ones(n, dtype=np.bool_)
    prev = np.empty((m, 3))
    cur = np.empty((m, 3))
    for j in range(n):
        hit = False
        for i in range(k_steps):
            # the object's z axis and origin in the hand frame: Rᵀ R_o[:, 2] and Rᵀ (p_o − p)
            d0, d1, d2 = po[i, 0] - X[j, 0, 3], po[i, 1] - X[j, 1, 3], po[i, 2] - X[j, 2, 3]
            for a in range(3):
                za = X[j, 0, a] * Ro[i, 0, 2] + X[j, 1, a] * Ro[i, 1, 2] + X[j, 2, a] * Ro[i, 2, 2]
                pa = X[j, 0, a] * d0 + X[j, 1, a] * d1 + X[j, 2, a] * d2
                for k in range(m):
                    cur[k, a] = za * z[k] + pa
            if i > 0:
                for k in range(m):
                    h0, h1 = prev[k, 2] - z_mid, cur[k, 2] - z_mid
                    if h0 * h1 < 0.0:
                        f = h0 / (h0 - h1)
                        ax = prev[k, 0] + f * (cur[k, 0] - prev[k, 0])
                        ay = prev[k, 1] + f * (cur[k, 1] - prev[k, 1])
                        if abs(ax) <= hx and abs(ay) <= hy:
                            hit = True
                            break
            if hit:
                break
            prev, cur = cur, prev
        out[j] = not hit
    return out
