"""Compiled (numba) kernels of the closed-loop controller's joint-reference update (:mod:`robots.sim`).

Private: :mod:`robots.sim` is the public module and holds the numpy references of the kernels
(``_limit_and_integrate_reference``, the same algorithm in three numpy lines, and
``_joint_reference_step_reference``, the task vector, the null-space vector,
the joint-limit-aware damped step of :func:`robots._chain_kernels.limit_aware_velocity` and the limits as separate calls);
tests/test_robots_sim.py checks that they agree bit for bit on random inputs, the velocity
limit and the joint limits active. The controller calls :func:`joint_reference_step` at 1 kHz,
between Drake's steps: one compiled call after the DS instead of five numpy and compiled calls.
"""

import numba
import numpy as np

from robots._chain_kernels import limit_aware_velocity

__all__ = ["limit_and_integrate", "joint_reference_step"]


@numba.njit(cache=True)
def limit_and_integrate(qdot, inv_vlim, lower, upper, dt, xv):
    """Velocity limit by uniform scaling, then ``q_d <- clip(q_d + dt q̇_d, limits)`` and
    ``q̇_d = Δq_d / dt``, in place on the controller's state ``xv = [q_d, q̇_d]`` (2 n,).

    ``qdot`` (n,) the joint velocities of the damped step, ``inv_vlim`` (n,) the reciprocal
    velocity limits: q̇ is divided by ``max_i |q̇_i| inv_vlim_i`` where that exceeds 1.
    """
    n = qdot.shape[0]
    ratio = abs(qdot[0]) * inv_vlim[0]
    for i in range(1, n):
        r = abs(qdot[i]) * inv_vlim[i]
        if r > ratio:
            ratio = r
    scale = ratio > 1.0
    for i in range(n):
        b = qdot[i] / ratio if scale else qdot[i]
        a = xv[i]
        v = a + dt * b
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
    Jacobian ``J6`` (6, n) [ω; v] rows; then :func:`limit_and_integrate`.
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
    limit_and_integrate(qdot, inv_vlim, lower, upper, dt, xv)
