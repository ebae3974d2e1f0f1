"""Compiled (numba) kernels of the closed-loop controller's joint-reference update (:mod:`robots.sim`).

Private: :mod:`robots.sim` is the public module and holds the numpy references of the kernels
(``_integrate_and_clip_reference``, the same algorithm in two numpy lines, and
``_joint_reference_step_reference``, the task vector, the null-space vector,
the joint-limit-aware damped step of :func:`robots._chain_kernels.limit_aware_velocity` and the limits as separate calls);
tests/test_robots_sim.py checks that they agree bit for bit on random inputs, the velocity
limit and the joint limits active. The controller calls :func:`joint_reference_step` at 1 kHz,
between Drake's steps: one compiled call after the DS instead of five numpy and compiled calls.
:func:`timed_rotation_velocity` is the timed orientation DS of :func:`robots.sim.timed_rotation_velocity`
(its numpy reference ``_timed_rotation_velocity_reference`` there, :func:`robots.ik.rotation_error` and
the gain and the clip in numpy; the same to rounding, tested).
"""

import math

import numba
import numpy as np

from robots._chain_kernels import limit_aware_velocity, rotation_error

__all__ = ["integrate_and_clip", "joint_reference_step", "timed_rotation_velocity"]


@numba.njit(cache=True)
def integrate_and_clip(qdot, lower, upper, dt, xv):
    """``q_d <- clip(q_d + dt q̇, limits)`` and ``q̇_d = Δq_d / dt``, in place on the controller's state
    ``xv = [q_d, q̇_d]`` (2 n,); ``qdot`` (n,) the joint velocities of the damped step, already scaled
    to the velocity limits (:func:`robots._chain_kernels.limit_aware_velocity` with ``limit_velocity``).
    """
    n = qdot.shape[0]
    for i in range(n):
        a = xv[i]
        v = a + dt * qdot[i]
        q = upper[i] if v > upper[i] else (lower[i] if v < lower[i] else v)
        xv[n + i] = (q - a) / dt
        xv[i] = q


@numba.njit(cache=True)
def joint_reference_step(J6, w, vx, vy, vz, orientation, lambda_max, epsilon, null_gain, posture, q, use_nv,
                         inv_vlim, lower, upper, dt, xv):
    """The controller's update after the DS, in place on ``xv = [q_d, q̇_d]`` (2 n,).

    The task vector e = [ω; v] (6,) with ``orientation`` (``w`` (3,) the angular velocity), else
    v = (vx, vy, vz) (3,); the null-space vector ``null_gain (posture − q)`` (n,) when ``use_nv``
    (else q, unused); the joint-limit-aware damped step q̇ of :func:`robots._chain_kernels.limit_aware_velocity`
    (integrated from the reference q_d = ``xv[:n]``, scaled to the velocity limits) on the
    Jacobian ``J6`` (6, n) [ω; v] rows; then :func:`integrate_and_clip` (the step is scaled once, inside
    the damped step, where the joint-limit test must see the scaled step).
    """
    if orientation:
        e = np.empty(6)
        e[0], e[1], e[2] = w[0], w[1], w[2]
        e[3], e[4], e[5] = vx, vy, vz
    else:
        e = np.empty(3)
        e[0], e[1], e[2] = vx, vy, vz
    nv = null_gain * (posture - q) if use_nv else q
    qdot = limit_aware_velocity(J6, e, orientation, xv[:q.shape[0]], lower, upper, dt, lambda_max, epsilon, nv,
                                use_nv, inv_vlim, True)
    integrate_and_clip(qdot, lower, upper, dt, xv)


@numba.njit(cache=True)
def timed_rotation_velocity(R_target, X, time_left, exponent, tau_min, max_omega):
    """ω (3,) = c log(R_t Rᵀ) / max(τ, τ_min), its norm clipped to ``max_omega``: ``R_target`` (3, 3), R the
    rotation block of ``X`` ((3, 3) or a pose (4, 4)), τ = ``time_left``, c = ``exponent``; the rotation
    vector by :func:`robots._chain_kernels.rotation_error`."""
    w = np.empty(3)
    rotation_error(R_target, X, w)
    tau = max(time_left, tau_min)
    for i in range(3):
        w[i] = exponent * w[i] / tau
    n = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if n > max_omega:
        for i in range(3):
            w[i] = w[i] * (max_omega / n)
    return w
