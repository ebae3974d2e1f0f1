"""Numpy reference of the damped-least-squares IK of :func:`robots.ik.solve`, to be read.

:func:`solve_reference` is the iteration of :func:`robots.ik.solve` written with numpy on the
chain's numpy kinematics (:meth:`robots.chain.KinematicChain.jacobian`) and the SVD form of the
damped step (:func:`robots.ik.damped_pinv_solve`); :func:`robots.ik.solve` runs the same
iteration in the compiled kernel :func:`robots._chain_kernels.ik_attempt`, and the tests check
that both give the same configurations. The method is described in :mod:`robots.ik`.
:func:`limit_aware_velocity_reference` is the same clamping loop on the 1 kHz controller's step
(the kernel :func:`robots._chain_kernels.limit_aware_velocity`).
"""

from __future__ import annotations

import math

import numpy as np

from probmp.validation import check_random_state
from robots.chain import chain_for
from robots.ik import IKInfo, check_target, damped_pinv_solve, damped_pinv_solve_svd, rotation_error

__all__ = ["solve_reference"]  # neighbour_starts_reference, limit_aware_velocity_reference: test references


def solve_reference(robot, target, q0=None, frame: str | None = None, orientation: bool = True, posture=None,
                    null_gain: float = 0.1, tol_pos: float = 1e-4, tol_rot: float = 1e-3, max_iter: int = 100,
                    restarts: int = 20, lambda_max: float = 0.05, epsilon: float = 0.05, max_step: float = 0.3,
                    stall_iter: int = 6, random_state=None):
    """The IK of :func:`robots.ik.solve` in numpy; the same arguments (``return_info`` implied).

    Returns
    -------
    q : ndarray (n_q,)
    info : IKInfo
    """
    p_t, R_t, use_rot = check_target(target, orientation)
    q = robot.home.copy() if q0 is None else robot.check_q(q0, "q0", single=True).copy()
    chain = chain_for(robot, frame)
    lo, hi, n = robot.lower, robot.upper, robot.n_q
    q = np.clip(q, lo, hi)
    post = q.copy() if posture is None else robot.check_q(posture, "posture", single=True)
    rng = None
    best = (np.inf, q.copy(), np.inf, np.inf)
    total = 0
    attempt = 0
    for attempt in range(restarts + 1):
        if attempt > 0:
            if rng is None:
                rng = check_random_state(random_state)
            q = rng.uniform(lo, hi)
        attempt_best, since = np.inf, 0
        for _ in range(max_iter):
            total += 1
            J, X = chain.jacobian(q[None], n)
            J, X = J[0], X[0]
            e_p = p_t - X[:3, 3]
            ep = math.sqrt(e_p @ e_p)
            if use_rot:
                e_r = rotation_error(R_t, X[:3, :3], check=False)
                er = math.sqrt(e_r @ e_r)
            else:
                er = 0.0
            score = ep + 0.1 * er
            if score < best[0]:
                best = (score, q.copy(), ep, er)
            if ep < tol_pos and er < tol_rot:
                break
            if score < 0.99 * attempt_best:  # stagnation (a limit-bound local minimum) ends the attempt
                attempt_best, since = score, 0
            else:
                since += 1
                if since >= stall_iter:
                    break
            if ep > 0.2:
                e_p = e_p * (0.2 / ep)
            if use_rot:
                if er > 0.5:
                    e_r = e_r * (0.5 / er)
                e, Jt = np.concatenate([e_r, e_p]), J
            else:
                e, Jt = e_p, J[3:]
            nv = null_gain * (post - q) if null_gain > 0 else None
            free = np.ones(n, bool)
            for _clamp in range(3):  # the clamping loop: joints pushed out of their limits leave J
                dq = damped_pinv_solve(Jt * free, e, lambda_max, epsilon, None if nv is None else nv * free,
                                       scale=min(1.0, score / 0.02), check=False)
                dq *= free
                big = np.abs(dq).max()
                if big > max_step:
                    dq *= max_step / big
                q_new = q + dq
                out = _outward(q_new, dq, lo, hi)
                if not np.any(out & free):
                    break
                free &= ~out
            q = np.clip(q_new, lo, hi)
        if best[2] < tol_pos and best[3] < tol_rot:
            break
    success = best[2] < tol_pos and best[3] < tol_rot
    return best[1], IKInfo(bool(success), float(best[2]), float(best[3]), total, attempt)


def _outward(q_new, dq, lo, hi):
    """(n,) of bool: q_new is past a limit and dq pushes it outward."""
    return ((q_new < lo) & (dq < 0)) | ((q_new > hi) & (dq > 0))


def limit_aware_velocity_reference(J, e, q, lo, hi, dt, lambda_max: float = 0.05, epsilon: float = 0.05,
                                   null_vector=None, velocity_limits=None):
    """The joint-limit-aware controller step of :func:`robots._chain_kernels.limit_aware_velocity` in
    numpy: the damped step (SVD form) on the free joints' columns, scaled to the velocity limits; the
    joints that q + dt dq takes past a limit while dq pushes outward leave, and the step is solved
    again (the clamping loop of :func:`solve_reference`), at most n passes.

    Parameters
    ----------
    J : ndarray (r, n)
        The task rows of the Jacobian (r = 3, or 6 with the rows [ω; v]).
    e : ndarray (r,)
    q, lo, hi : ndarray (n,)
    dt : float
    lambda_max, epsilon : float
    null_vector : ndarray (n,) or None
    velocity_limits : ndarray (n,) or None

    Returns
    -------
    ndarray (n,)
    """
    free = np.ones(J.shape[1], bool)
    for _ in range(J.shape[1]):
        nv = None if null_vector is None else null_vector * free
        dq = damped_pinv_solve_svd(J * free, e, lambda_max, epsilon, nv, check=False) * free
        if velocity_limits is not None:
            ratio = np.max(np.abs(dq) / velocity_limits)
            dq = dq / ratio if ratio > 1.0 else dq
        out = _outward(q + dt * dq, dq, lo, hi) & free
        if not np.any(out):
            return dq
        free &= ~out
    return dq * free


def neighbour_starts_reference(P, R, solved, Q, idx, rank: int):
    """The restarts' start configurations of :func:`robots.ik.solve_batch` in numpy: the solution of
    each target's ``rank``-th nearest solved target (0 the nearest; ties to the earlier target), or
    None when fewer than ``rank + 1`` targets are solved; the distance ‖p − p'‖ + 0.1 √(3 − tr(R R'ᵀ))
    (= 0.1 · 2 sin(θ/2), θ the angle between the orientations; positions only when ``R`` is None).

    Parameters
    ----------
    P : ndarray (m, 3)
    R : ndarray (m, 3, 3) or None
    solved : ndarray (m,) of bool
    Q : ndarray (m, n_q)
    idx : ndarray (f,) of int
    rank : int

    Returns
    -------
    ndarray (f, n_q) or None
    """
    good = np.flatnonzero(solved)
    if good.size <= rank or len(idx) == 0:
        return None
    d = np.sqrt(np.sum((P[idx][:, None, :] - P[good][None, :, :]) ** 2, axis=2))
    if R is not None:
        tr = np.einsum("iuv,juv->ij", R[idx], R[good])
        d += 0.1 * np.sqrt(np.maximum(3.0 - tr, 0.0))
    pick = np.argsort(d, axis=1, kind="stable")[:, rank]
    return np.ascontiguousarray(Q[good[pick]])
