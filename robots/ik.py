"""Damped-least-squares inverse kinematics with adaptive damping, joint limits and a null-space task.

>>> q, info = robots.ik.solve(robot, X_target, q0=robot.home, return_info=True)

Method
------
Each iteration solves  J Δq ≈ e  for the pose error e = [e_R; e_p] (rows ordered as
:meth:`robots.plant.Robot.jacobian`, angular first; e_R = log(R* Rᵀ) as a rotation vector in the
world frame, e_p = p* − p), with the damped pseudo-inverse

    Δq = Σ_i σ_i / (σ_i² + λ²) v_i u_iᵀ e,

where the damping grows only near singularities (Nakamura & Hanafusa 1986; Chiaverini 1997):
λ² = (1 − (σ_min/ε)²) λ_max² when the smallest singular value σ_min < ε, else 0. A secondary
posture task k (q_posture − q) is projected into the null space of J. Joints are clamped to their
limits; a joint that sits at a limit and is pushed outwards is removed from the Jacobian and the
step is solved again (clamping loop), so the iterate never leaves the limits. The error is
clipped per iteration (0.2 m, 0.5 rad) and
the joint step is limited (``max_step``), so that far targets are approached along a straight line.
An attempt that stalls (no 1% progress in ``stall_iter`` iterations: a local minimum made by
the joint limits) restarts from a uniformly random configuration (``restarts``).

:func:`dls_velocity` is the same damped inverse for velocity control.

Damped solves
-------------
:func:`damped_pinv_solve_svd` is the formula above, by the SVD, for any (k, n) Jacobian: the
reference. :func:`damped_pinv_solve` uses it except for position-only Jacobians (3, n), n >= 3,
where it takes the closed form :func:`damped_solve_xyz`: σ_min² is the smallest eigenvalue of
A = J Jᵀ (trigonometric formula for symmetric 3×3 matrices) and Δq = Jᵀ (A + λ² I)⁻¹ e — the same
step, 2–3× cheaper (the tests compare the two). :mod:`robots.sim` calls :func:`damped_solve_xyz`
directly in its 1 kHz loop, with the task vector as three Python floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_int, check_positive, check_random_state

__all__ = ["solve", "solve_drake", "dls_velocity", "damped_pinv_solve", "damped_pinv_solve_svd", "damped_solve_xyz",
           "rotation_error", "IKInfo"]

_TWO_PI_3 = 2.0 * math.pi / 3.0


@dataclass
class IKInfo:
    """Outcome of :func:`solve`."""

    success: bool
    pos_error: float  # [m]
    rot_error: float  # [rad]
    iterations: int  # over all restarts
    restarts: int


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector of R_target·Rᵀ (world frame): the rotation that takes R to R_target.

    Parameters
    ----------
    R_target, R : ndarray (3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray (3,)
        Axis times angle [rad], angle in [0, π].
    """
    E = R_target @ R.T
    cos = (E[0, 0] + E[1, 1] + E[2, 2] - 1.0) * 0.5
    cos = min(1.0, max(-1.0, cos))
    w = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = 0.5 * math.sqrt(w @ w)
    angle = math.atan2(s, cos)
    if s < 1e-9:
        if cos > 0:
            return 0.5 * w  # small angle
        # angle ≈ π: axis from the symmetric part
        M = (E + np.eye(3)) * 0.5
        k = int(np.argmax(np.diag(M)))
        axis = M[:, k] / math.sqrt(max(M[k, k], 1e-300))
        return axis * angle
    return w * (angle / (2.0 * s))


def damped_pinv_solve(J: np.ndarray, e: np.ndarray, lambda_max: float = 0.05, epsilon: float = 0.05,
                      null_vector: np.ndarray | None = None, scale: float = 1.0) -> np.ndarray:
    """Damped least-squares step Δq (n,) for J (k, n) Δq ≈ e (k,), with an optional null-space vector.

    The step of :func:`damped_pinv_solve_svd`; for a (3, n) Jacobian with n >= 3 computed in
    closed form by :func:`damped_solve_xyz` (the same step to rounding).

    Parameters
    ----------
    J : ndarray (k, n)
    e : ndarray (k,)
    lambda_max : float
        Damping at a singularity.
    epsilon : float
        Size of the singular region: damping is applied when σ_min < ε.
    null_vector : ndarray (n,), optional
        Projected onto the null space of J (rows with σ > 1e-9) and added.
    scale : float in [0, 1]
        Multiplies λ² (IK lets the damping fade as the error vanishes, which keeps the
        convergence fast at targets that are themselves near a singularity).

    Returns
    -------
    ndarray (n,)
    """
    if J.shape[0] == 3 and J.shape[1] >= 3:
        x, y, z = e.tolist()
        return damped_solve_xyz(J, x, y, z, lambda_max, epsilon, null_vector, scale)
    return damped_pinv_solve_svd(J, e, lambda_max, epsilon, null_vector, scale)


def damped_pinv_solve_svd(J: np.ndarray, e: np.ndarray, lambda_max: float = 0.05, epsilon: float = 0.05,
                          null_vector: np.ndarray | None = None, scale: float = 1.0) -> np.ndarray:
    """The damped least-squares step by the SVD J = U diag(σ) Vᵀ (the module docstring's formula).

    Δq = Σ_i σ_i / (σ_i² + λ²) v_i u_iᵀ e, with λ² = scale (1 − (σ_min/ε)²) λ_max² when
    σ_min < ε and 0 otherwise, plus (I − V_r V_rᵀ) ``null_vector`` where V_r holds the right
    singular vectors with σ > 1e-9.

    Parameters
    ----------
    J : ndarray (k, n)
    e : ndarray (k,)
    lambda_max, epsilon, null_vector, scale
        As :func:`damped_pinv_solve`.

    Returns
    -------
    ndarray (n,)
    """
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    smin = S[-1]
    lam2 = scale * (1.0 - (smin / epsilon) ** 2) * lambda_max**2 if smin < epsilon else 0.0
    dq = Vt.T @ ((S / (S * S + lam2)) * (U.T @ e))
    if null_vector is not None:
        Vr = Vt[S > 1e-9]
        dq = dq + null_vector - Vr.T @ (Vr @ null_vector)
    return dq


def _solve_sym3(a, b, c, d, f, g, x, y, z):
    """(x', y', z') = M⁻¹ (x, y, z) for the symmetric M = [[a, b, c], [b, d, f], [c, f, g]] by its
    adjugate (Python floats), or None when M is singular (|det| < 1e-300)."""
    c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d
    det = a * c00 + b * c01 + c * c02
    if abs(det) < 1e-300:
        return None
    c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
    return [(c00 * x + c01 * y + c02 * z) / det, (c01 * x + c11 * y + c12 * z) / det,
            (c02 * x + c12 * y + c22 * z) / det]


def damped_solve_xyz(J: np.ndarray, x: float, y: float, z: float, lambda_max: float = 0.05,
                     epsilon: float = 0.05, null_vector: np.ndarray | None = None,
                     scale: float = 1.0) -> np.ndarray:
    """Closed-form damped least-squares step for a position Jacobian (the 1 kHz control path).

    The step of :func:`damped_pinv_solve_svd` for J (3, n), n >= 3, and the task vector
    e = (x, y, z): σ_min² is the smallest eigenvalue of A = J Jᵀ (trigonometric formula for
    symmetric 3×3 matrices) and Δq = Jᵀ (A + λ² I)⁻¹ e, plus the null-space term
    ``null_vector`` − Jᵀ A⁻¹ J ``null_vector`` when σ_min > 1e-9. Scalar work on Python
    floats, no temporary arrays beyond J Jᵀ: 2–3× cheaper than the SVD. Inputs are not
    validated.

    Parameters
    ----------
    J : ndarray (3, n)
        Translational Jacobian, n >= 3.
    x, y, z : float
        The task vector e (3,) as Python floats (e.g. a desired linear velocity).
    lambda_max, epsilon, null_vector, scale
        As :func:`damped_pinv_solve`; ``null_vector`` is (n,) or None.

    Returns
    -------
    ndarray (n,)
    """
    # ndarray.dot: the BLAS call of J @ J.T (the same numbers) with less per-call overhead
    (a, b, c), (_, d, f), (_, _, g) = J.dot(J.T).tolist()
    eps2 = epsilon**2
    # σ_min² >= 4 det(A) / tr(A)² (A = J Jᵀ is positive semi-definite: λ₂λ₃ <= (tr/2)²). Where this
    # bound clears ε² by far more than the rounding of either computation (det: ~1e-14 tr³; the
    # trigonometric σ_min² below: ~1e-7 tr where acos is ill-conditioned), that σ_min² is >= ε² too:
    # λ² = 0 and the null-space test passes, so its value is not needed (the same step, bit for bit).
    c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d
    det = a * c00 + b * c01 + c * c02
    tr = a + d + g
    if eps2 > 1e-18 and 4.0 * det > tr * tr * (1.01 * eps2 + 1e-6 * tr):
        emin = math.inf
    else:
        p1 = b * b + c * c + f * f
        qm = tr / 3.0
        if p1 < 1e-300:
            emin = min(a, d, g)
        else:
            p = math.sqrt(((a - qm) ** 2 + (d - qm) ** 2 + (g - qm) ** 2 + 2.0 * p1) / 6.0)
            ba, bd, bg, bb, bc, bf = (a - qm) / p, (d - qm) / p, (g - qm) / p, b / p, c / p, f / p
            r = 0.5 * (ba * (bd * bg - bf * bf) - bb * (bb * bg - bf * bc) + bc * (bb * bf - bd * bc))
            r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
            emin = qm + 2.0 * p * math.cos(math.acos(r) / 3.0 + _TWO_PI_3)
        emin = max(emin, 0.0)
    if emin < eps2:
        lam2 = scale * (1.0 - emin / eps2) * lambda_max**2
        sol = _solve_sym3(a + lam2, b, c, d + lam2, f, g + lam2, x, y, z)
    elif abs(det) < 1e-300:  # λ² = 0: the adjugate above is the one _solve_sym3 would compute
        sol = None
    else:
        c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
        sol = [(c00 * x + c01 * y + c02 * z) / det, (c01 * x + c11 * y + c12 * z) / det,
               (c02 * x + c12 * y + c22 * z) / det]
    dq = np.zeros(J.shape[1]) if sol is None else J.T @ sol
    if null_vector is not None and emin > 1e-18:
        x, y, z = J.dot(null_vector).tolist()
        sol = _solve_sym3(a, b, c, d, f, g, x, y, z)
        if sol is not None:
            dq = dq + null_vector - J.T @ sol
    return dq


def dls_velocity(robot, q, xdot, frame: str | None = None, orientation: bool = False, J=None,
                 lambda_max: float = 0.05, epsilon: float = 0.05, posture=None, null_gain: float = 0.0,
                 limit_velocity: bool = True) -> np.ndarray:
    """Joint velocities q̇ (n_q,) that realise a task-space velocity with damped least squares.

    Parameters
    ----------
    robot : robots.plant.Robot
    q : array_like (n_q,)
    xdot : array_like (3,) or (6,)
        Linear velocity [m/s]; with ``orientation`` the twist [ω; v] (6,).
    frame : str, optional
    orientation : bool
        Control orientation too (``xdot`` is (6,)).
    J : ndarray (6, n_q), optional
        Precomputed Jacobian at ``q`` (skips the kinematics).
    lambda_max, epsilon : float
        Adaptive damping (see :func:`damped_pinv_solve`).
    posture : array_like (n_q,), optional
        Null-space attractor; adds null_gain·(posture − q) in the null space.
    null_gain : float
    limit_velocity : bool
        Scale q̇ uniformly so that no joint exceeds its velocity limit.

    Returns
    -------
    ndarray (n_q,)
        q̇ [rad/s].
    """
    q = robot.check_q(q)
    xdot = check_array(xdot, "xdot", shape=(6,) if orientation else (3,))
    if J is None:
        J = robot.jacobian(q, frame)
    Jt = J if orientation else J[3:]
    nv = None
    if posture is not None and null_gain > 0:
        nv = null_gain * (np.asarray(posture, float) - q)
    qdot = damped_pinv_solve(Jt, xdot, lambda_max, epsilon, nv)
    if limit_velocity:
        ratio = np.max(np.abs(qdot) / robot.velocity_limits)
        if ratio > 1.0:
            qdot = qdot / ratio
    return qdot


def _parse_target(target, orientation: bool):
    T = check_array(target, "target")
    if T.shape == (4, 4):
        return T[:3, 3].copy(), T[:3, :3].copy(), orientation
    if T.shape == (3,):
        return T.copy(), None, False
    raise ValueError(f"target must be a (4, 4) pose or a (3,) position, got shape {T.shape}")


def solve(robot, target, q0=None, frame: str | None = None, orientation: bool = True, posture=None,
          null_gain: float = 0.1, tol_pos: float = 1e-4, tol_rot: float = 1e-3, max_iter: int = 100,
          restarts: int = 20, lambda_max: float = 0.05, epsilon: float = 0.05, max_step: float = 0.3,
          stall_iter: int = 10, random_state=None, return_info: bool = False):
    """Solve inverse kinematics by damped least squares.

    Parameters
    ----------
    robot : robots.plant.Robot
    target : array_like (4, 4) or (3,)
        Desired pose of ``frame`` in the world, or a position only.
    q0 : array_like (n_q,), optional
        Initial configuration (default ``robot.home``); clipped into the limits.
    frame : str, optional
        Controlled frame (default the end effector).
    orientation : bool
        Also match the orientation of a (4, 4) target.
    posture : array_like (n_q,), optional
        Null-space posture attractor (default ``q0``); ``null_gain`` 0 disables it.
    null_gain : float
    tol_pos, tol_rot : float
        Convergence thresholds [m] and [rad].
    max_iter : int
        Iterations per attempt.
    restarts : int
        Further attempts from random configurations if an attempt does not converge.
    lambda_max, epsilon : float
        Adaptive damping parameters; the damping fades as the error falls below 2 cm.
    max_step : float
        Largest joint step per iteration [rad] (the step is scaled down uniformly).
    stall_iter : int
        An attempt ends early when its error has not fallen by 1% for this many iterations.
    random_state : None, int or numpy Generator
        For the restarts.
    return_info : bool

    Returns
    -------
    q : ndarray (n_q,)
        Always within the joint limits (the best attempt if none converged).
    info : IKInfo, only with ``return_info``
    """
    p_t, R_t, use_rot = _parse_target(target, orientation)
    q = robot.home.copy() if q0 is None else robot.check_q(q0, "q0", single=True).copy()
    frame = robot.frame_name(frame)
    check_positive(tol_pos, "tol_pos")
    check_positive(tol_rot, "tol_rot")
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    restarts = check_int(restarts, "restarts", minimum=0)
    lo, hi = robot.lower, robot.upper
    q = np.clip(q, lo, hi)
    post = q.copy() if posture is None else robot.check_q(posture, "posture")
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
            J, X = robot.jacobian(q, frame, return_pose=True)
            e_p = p_t - X[:3, 3]
            ep = math.sqrt(e_p @ e_p)
            if use_rot:
                e_r = rotation_error(R_t, X[:3, :3])
                er = math.sqrt(e_r @ e_r)
            else:
                er = 0.0
            score = ep + 0.1 * er
            if score < best[0]:
                best = (score, q.copy(), ep, er)
            if ep < tol_pos and er < tol_rot:
                break
            # stagnation (a limit-bound local minimum): give up this attempt early
            if score < 0.99 * attempt_best:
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
                e = np.concatenate([e_r, e_p])
                Jt = J
            else:
                e = e_p
                Jt = J[3:]
            nv = null_gain * (post - q) if null_gain > 0 else None
            free = np.ones(robot.n_q, bool)
            for _clamp in range(3):
                Jf = Jt * free
                dq = damped_pinv_solve(Jf, e, lambda_max, epsilon, None if nv is None else nv * free,
                                       scale=min(1.0, score / 0.02))
                dq *= free
                big = np.abs(dq).max()
                if big > max_step:
                    dq *= max_step / big
                q_new = q + dq
                out = ((q_new < lo) & (dq < 0)) | ((q_new > hi) & (dq > 0))
                if not np.any(out & free):
                    break
                free &= ~out
            q = np.clip(q_new, lo, hi)
        if best[2] < tol_pos and best[3] < tol_rot:
            break
    success = best[2] < tol_pos and best[3] < tol_rot
    q_best = best[1]
    if return_info:
        return q_best, IKInfo(bool(success), float(best[2]), float(best[3]), total, attempt)
    return q_best


def solve_drake(robot, target, q0=None, frame: str | None = None, tol_pos: float = 1e-4,
                tol_rot: float = 1e-3):
    """Drake's ``InverseKinematics`` on the same problem, for cross-checks of :func:`solve`.

    Parameters
    ----------
    robot : robots.plant.Robot
    target : array_like (4, 4)
        Target pose of ``frame`` in the world.
    q0 : array_like (n_q,), optional
        Initial guess (default ``robot.home``).
    frame : str, optional
        Controlled frame (default the robot's default frame).
    tol_pos : float
        Half-width of the box around the target position [m].
    tol_rot : float
        Orientation tolerance [rad].

    Returns
    -------
    q : ndarray (n_q,)
    success : bool
        Whether Drake's solver reported success.
    """
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    X = RigidTransform(check_array(target, "target", shape=(4, 4)))
    q0 = robot.home if q0 is None else robot.check_q(q0, "q0", single=True)
    tol_pos, tol_rot = check_positive(tol_pos, "tol_pos"), check_positive(tol_rot, "tol_rot")
    plant = robot.plant
    ee = plant.GetFrameByName(robot.frame_name(frame))
    problem = InverseKinematics(plant)
    problem.AddPositionConstraint(ee, np.zeros(3), plant.world_frame(), X.translation() - tol_pos,
                                  X.translation() + tol_pos)
    problem.AddOrientationConstraint(ee, RotationMatrix(), plant.world_frame(), X.rotation(), tol_rot)
    prog = problem.get_mutable_prog()
    prog.SetInitialGuess(problem.q(), q0)
    result = Solve(prog)
    return result.GetSolution(problem.q()), bool(result.is_success())
