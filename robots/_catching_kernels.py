"""Compiled (numba) kernels of the catching loop's palm test and grasp window (:mod:`robots.catch_judge`).

Private: :mod:`robots.catch_judge` is the public module. :func:`comes_into_palm` is
:meth:`robots.catch_judge.CatchJudge.comes_into_palm` in one call — the object flown back from its
predicted state at the catch and the judge's palm-crossing test of each hand pose; its numpy reference
is that method with ``compiled=False`` (:func:`probmp.rotations.quat_exp`, ``quat_multiply``,
``quat_to_matrix`` and ``CatchJudge._crossings`` on arrays), and tests/test_catching_kernels.py
checks that the two agree on random states and poses, crossings and clear passes both present.
The loop calls it on every sensor frame that carries a catch (about 80 times a simulated second) and
in the grasp choice: one compiled call instead of some thirty numpy calls on arrays of 21 frames.
:func:`grasp_window` is :meth:`robots.catch_judge.CatchJudge.grasp_window` likewise (the object flown
±``window_span`` past each hand pose and the judge's grasp-volume test, :func:`robots.graspable_space.in_grasp_region`,
per frame); its reference is that method with ``compiled=False``, checked the same way.
:func:`control_step` is the loop's 1 kHz step of a committed catch in one call — the coupling's time to the
object, the fingers' rate (:func:`ds._cds_kernels.finger_rate`), the closure's actuator step and the timed
reach's step (:func:`ds._timed_kernels.timed_step`); its reference is the loop's Python path of the same
calls (:meth:`ds.timed.TimedReach.remaining_fraction`, ``target_at``, the finger rate function,
:meth:`robots.hand.Hand.step`, :meth:`ds.timed.TimedReach.step`), and tests/test_catching_kernels.py checks
they agree bit for bit. Measured (loaded machine): 4.8 µs a call against 13.2 µs for the separate calls; the loop's
DS step (its median, ``CatchOutcome.control_step_s``) 0.033 → 0.013 ms on the three keys of
benchmarks/catch_timing.py. Of the 4.8 µs most is numba's dispatch of the two argument tuples (29 entries): a
call with four array arguments costs 0.4 µs, one with 36 scalar and array arguments 1.7 µs, the same in tuples
1.9 µs (not packed further).
"""

import math

import numba
import numpy as np

from ds.cds import finger_rate          # (ds._cds_kernels' kernel)
from ds.timed import timed_step         # (ds._timed_kernels' kernel)

__all__ = ["comes_into_palm", "grasp_window", "control_step"]


@numba.njit(cache=True)
def _object_frames(x, tau, gravity):
    """The object's frames flown from the flight state ``x`` (13,) by ``tau`` (k,) seconds (negative: back):
    rotations (k, 3, 3) of q ⊗ exp(ω τ) and positions (k, 3) p + v τ + ½ g τ²."""
    k_steps = tau.shape[0]
    Ro = np.empty((k_steps, 3, 3))
    po = np.empty((k_steps, 3))
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    for i in range(k_steps):
        t_i = tau[i]
        for a in range(3):
            po[i, a] = x[a] + x[7 + a] * t_i + 0.5 * gravity[a] * t_i * t_i
        a0, a1, a2 = x[10] * t_i, x[11] * t_i, x[12] * t_i
        theta = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        s = math.sin(0.5 * theta) / theta if theta > 1e-8 else 0.5
        ew, ex, ey, ez = math.cos(0.5 * theta), s * a0, s * a1, s * a2
        w = qw * ew - qx * ex - qy * ey - qz * ez          # q ⊗ exp(ω τ)
        u = qw * ex + qx * ew + qy * ez - qz * ey
        v = qw * ey - qx * ez + qy * ew + qz * ex
        t = qw * ez + qx * ey - qy * ex + qz * ew
        Ro[i, 0, 0], Ro[i, 0, 1], Ro[i, 0, 2] = w * w + u * u - v * v - t * t, 2 * (u * v - w * t), 2 * (u * t + w * v)
        Ro[i, 1, 0], Ro[i, 1, 1], Ro[i, 1, 2] = 2 * (u * v + w * t), w * w - u * u + v * v - t * t, 2 * (v * t - w * u)
        Ro[i, 2, 0], Ro[i, 2, 1], Ro[i, 2, 2] = 2 * (u * t - w * v), 2 * (v * t + w * u), w * w - u * u - v * v + t * t
    return Ro, po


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
    tau = np.empty(k_steps)
    step = (0.0 - look_back) / (k_steps - 1)
    for i in range(k_steps):
        tau[i] = -(look_back + i * step) if i < k_steps - 1 else 0.0   # back in time: −look_back … 0
    Ro, po = _object_frames(x, tau, gravity)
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


@numba.njit(cache=True)
def grasp_window(x, X, tau, gravity, F_inv, kind, s_lo, s_hi, dist, tol_pos, cos_tol, phi_max):
    """Per hand pose, how many of the object's frames at the times ``tau`` (k,) put the hand in the grasp volume.

    ``x`` (13,) the predicted flight state at the catch; the object flown by each τ (:func:`_object_frames`);
    ``X`` (n, 4, 4) the hand poses (world); ``F_inv`` (f, 4, 4) the inverses of the object's symmetries; the
    region of :func:`robots.graspable_space.in_grasp_region` — ``kind`` 0 handle, 1 body, 2 sphere, ``s_lo``,
    ``s_hi``, ``dist`` (:func:`robots.graspable_space.grasp_region`), ``tol_pos``, ``cos_tol`` = cos(tol_rot)
    and ``phi_max`` = the handle's ``arc`` + tol_rot. Returns (n,) int64 counts.
    """
    Ro, po = _object_frames(x, tau, gravity)
    n, k_steps, n_sym = X.shape[0], tau.shape[0], F_inv.shape[0]
    out = np.zeros(n, dtype=np.int64)
    R = np.empty((3, 3))
    p = np.empty(3)
    for j in range(n):
        for i in range(k_steps):
            # the hand in the object frame: R_oᵀ R_h, R_oᵀ (p_h − p_o)
            for a in range(3):
                p[a] = (Ro[i, 0, a] * (X[j, 0, 3] - po[i, 0]) + Ro[i, 1, a] * (X[j, 1, 3] - po[i, 1])
                        + Ro[i, 2, a] * (X[j, 2, 3] - po[i, 2]))
                for b in range(3):
                    R[a, b] = Ro[i, 0, a] * X[j, 0, b] + Ro[i, 1, a] * X[j, 1, b] + Ro[i, 2, a] * X[j, 2, b]
            inside = False
            for f in range(n_sym):
                # F⁻¹ rel: its position, x axis (column 0) and approach axis (column 2)
                q0 = F_inv[f, 0, 0] * p[0] + F_inv[f, 0, 1] * p[1] + F_inv[f, 0, 2] * p[2] + F_inv[f, 0, 3]
                q1 = F_inv[f, 1, 0] * p[0] + F_inv[f, 1, 1] * p[1] + F_inv[f, 1, 2] * p[2] + F_inv[f, 1, 3]
                q2 = F_inv[f, 2, 0] * p[0] + F_inv[f, 2, 1] * p[1] + F_inv[f, 2, 2] * p[2] + F_inv[f, 2, 3]
                x2 = F_inv[f, 2, 0] * R[0, 0] + F_inv[f, 2, 1] * R[1, 0] + F_inv[f, 2, 2] * R[2, 0]
                a0 = F_inv[f, 0, 0] * R[0, 2] + F_inv[f, 0, 1] * R[1, 2] + F_inv[f, 0, 2] * R[2, 2]
                a1 = F_inv[f, 1, 0] * R[0, 2] + F_inv[f, 1, 1] * R[1, 2] + F_inv[f, 1, 2] * R[2, 2]
                a2 = F_inv[f, 2, 0] * R[0, 2] + F_inv[f, 2, 1] * R[1, 2] + F_inv[f, 2, 2] * R[2, 2]
                if kind == 2:
                    d = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
                    ok = abs(d - dist) < tol_pos and -(q0 * a0 + q1 * a1 + q2 * a2) / max(d, 1e-9) > cos_tol
                else:
                    r = math.sqrt(q0 * q0 + q1 * q1)
                    ok = (q2 > s_lo - tol_pos and q2 < s_hi + tol_pos and abs(r - dist) < tol_pos
                          and -(q0 * a0 + q1 * a1) / max(r, 1e-9) > cos_tol and x2 > cos_tol)
                    if kind == 0:
                        ok = ok and abs(math.atan2(q1, q0)) < phi_max
                if ok:
                    inside = True
                    break
            if inside:
                out[j] += 1
    return out


@numba.njit(cache=True)
def control_step(x, t, dt, c, T, T_arr, w, lag, coupling_speed, max_rate, finger, reach):
    """The loop's control step of a committed catch: ``(c_new, v (3,))``, the reach's command updated in place.

    The time to the object τ = T_a − t + g(T − t) ((x − x*(t)) · w) / max(w · w, 1e-9) (``T_arr`` = T_a, w (3,)
    the relative velocity at T, g the fraction of the deviation the timed law leaves at T:
    :meth:`ds.timed.TimedReach.remaining_fraction`), the fingers' rate at the coupling distance
    ``coupling_speed`` · max(τ − ``lag``, 0) (:func:`ds._cds_kernels.finger_rate` with ``finger``, the
    arguments after (c, φ): ``CoupledDS.finger_rate_function().kernel_arguments``), the closure's step
    c ← clip(c + dt clip(rate, ±``max_rate``), 0, 1) (:meth:`robots.hand.Hand.step`) and the reach's command
    (:func:`ds._timed_kernels.timed_step` with ``reach``, the arguments after (x, t, dt):
    :meth:`ds.timed.TimedReach.kernel_arguments`; the new command is written into ``reach[0]``, the
    reach's ``command_``). ``x`` (3,) the hand's position, ``t``, ``dt`` [s]; Python's ``max``/``min`` on
    floats and numpy's dot of three numbers, operation for operation.
    """
    command, target, target_velocity, set_time = reach[0], reach[1], reach[2], reach[3]
    exponent, tau_min, timed = reach[11], reach[13], reach[16]
    left = T - t
    left = 0.0 if 0.0 > left else left
    if not timed:
        g = 1.0
    elif left <= tau_min:
        g = math.exp(-exponent * left / tau_min)
    else:
        g = (tau_min / left) ** exponent * math.exp(-exponent)
    d0 = x[0] - (target[0] + target_velocity[0] * (t - set_time))
    d1 = x[1] - (target[1] + target_velocity[1] * (t - set_time))
    d2 = x[2] - (target[2] + target_velocity[2] * (t - set_time))
    dw = d0 * w[0] + d1 * w[1] + d2 * w[2]
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    ww = 1e-9 if 1e-9 > ww else ww
    tau = T_arr - t + g * dw / ww
    phi = tau - lag
    phi = 0.0 if 0.0 > phi else phi
    rate = finger_rate(c, coupling_speed * phi, *finger)
    rate = -max_rate if -max_rate > rate else rate
    rate = max_rate if max_rate < rate else rate
    c_new = c + dt * rate
    c_new = 0.0 if 0.0 > c_new else c_new
    c_new = 1.0 if 1.0 < c_new else c_new
    v = timed_step(x, t, dt, *reach)
    command[:] = v
    return c_new, v
