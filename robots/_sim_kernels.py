"""Compiled (numba) kernel of the closed-loop controller's joint-reference update (:mod:`robots.sim`).

Private: :mod:`robots.sim` is the public module and holds the numpy reference of the kernel
(``_limit_and_integrate_reference``, the same algorithm in three numpy lines);
tests/test_robots_sim.py checks that they agree bit for bit on random inputs, the velocity
limit and the joint limits active. The controller calls it at 1 kHz, between Drake's steps.
"""

import numba

__all__ = ["limit_and_integrate"]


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
