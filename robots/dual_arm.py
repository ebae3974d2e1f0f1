"""The iCub's two arms holding a stick: per-arm kinematics, batched IK, and the tool constraint.

The bi-manual experiment (:mod:`robots.bimanual`, :mod:`robots.bimanual_tutor`) moves the two
7-joint arms of the iCub (``r_*`` and ``l_*`` joints of :data:`robots.icub.ICUB_JOINTS`) with the
torso and the head held at ``robot.home``. The hands are the frames ``r_hand_dh_frame`` and
``l_hand_dh_frame``; their origins are the grasp points on the stick.

The stick is a rigid body held in both hands, so the pose of one hand relative to the other is
fixed while the robot holds it: with T_r, T_l the hands' poses in the world,

    T_l⁻¹ T_r = G    (the grip: set when the stick is grasped, :class:`Stick`).

:meth:`Stick.errors` measures how far a motion is from that constraint along the executed
motion — the kinematic check of the tool constraint used instead of a Drake body held between
the hands: the distance error | ‖p_r − p_l‖ − L | (L the distance between the grasp points) and
the relative-orientation error, the angle of G_R⁻¹ R_l⁻¹ R_r.

:meth:`DualArm.ik` is batched damped least squares on one arm's chain (the compiled kinematics
of :func:`robots.chain.chain_for`, only that arm's seven columns of the Jacobian), with a
null-space spring to a posture per target — the redundancy resolution that a caller chooses
(the tutor's preference, or a learned one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_int, check_positive

__all__ = ["ARMS", "DualArm", "Stick", "rotation_angle"]

#: the arms and their hand frames
ARMS = {"right": "r_hand_dh_frame", "left": "l_hand_dh_frame"}
_PREFIX = {"right": "r_", "left": "l_"}
_ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_prosup", "wrist_pitch",
               "wrist_yaw")


def rotation_angle(R) -> np.ndarray:
    """The angle [rad] of rotation matrices R (..., 3, 3), in [0, π]."""
    R = check_array(R, "R")
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got {R.shape}")
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    cos = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), cos)


def check_arm(arm) -> str:
    """``arm`` must be ``"right"`` or ``"left"``."""
    if not isinstance(arm, str) or arm not in ARMS:
        raise ValueError(f"arm must be one of {tuple(ARMS)}, got {arm!r}")
    return arm


def check_arms(arms):
    """``arms`` must be a :class:`DualArm`."""
    if not isinstance(arms, DualArm):
        raise TypeError(f"arms must be a robots.dual_arm.DualArm, got {type(arms).__name__}")
    return arms


class DualArm:
    """The iCub's arms with the torso and head held at ``robot.home``.

    Parameters
    ----------
    robot : robots.plant.Robot, optional
        The iCub (default ``robots.load("icub")``).

    Attributes
    ----------
    robot : robots.plant.Robot
    index : dict arm -> ndarray (7,)
        The arm's columns in the robot's configuration.
    lower, upper, home, velocity_limits : dict arm -> ndarray (7,)
    """

    def __init__(self, robot=None):
        from robots.chain import chain_for
        from robots.plant import Robot, load

        if robot is None:
            robot = load("icub")
        if not isinstance(robot, Robot) or robot.name != "icub":
            raise TypeError(f"robot must be the iCub (robots.load('icub')), got {robot!r}")
        self.robot = robot
        self.base = robot.home.copy()
        self.index = {a: np.array([robot.joint_names.index(_PREFIX[a] + j) for j in _ARM_JOINTS]) for a in ARMS}
        self.lower = {a: robot.lower[i] for a, i in self.index.items()}
        self.upper = {a: robot.upper[i] for a, i in self.index.items()}
        self.home = {a: robot.home[i] for a, i in self.index.items()}
        self.velocity_limits = {a: robot.velocity_limits[i] for a, i in self.index.items()}
        self._chains = {a: chain_for(robot, f) for a, f in ARMS.items()}

    def _full(self, arm, Qa):
        Q = np.tile(self.base, (Qa.shape[0], 1))
        Q[:, self.index[arm]] = Qa
        return Q

    def _arm_q(self, arm, Qa, name):
        check_arm(arm)
        Qa = check_array(Qa, name)
        if Qa.ndim == 1:
            Qa = Qa[None]
        if Qa.ndim != 2 or Qa.shape[1] != 7:
            raise ValueError(f"{name} must have shape (m, 7) (one arm's joints), got {np.shape(Qa)}")
        return Qa

    def fk(self, arm, Qa) -> np.ndarray:
        """Poses of the hand for arm configurations Qa (m, 7) -> (m, 4, 4)."""
        Qa = self._arm_q(arm, Qa, "Qa")
        return self._chains[arm].fk_batch(self._full(arm, Qa), self.robot.n_q)

    def limit_violations(self, arm, Qa, tol: float = 1e-9) -> int:
        """Number of joint values of Qa (m, 7) outside the arm's limits by more than ``tol``."""
        Qa = self._arm_q(arm, Qa, "Qa")
        return int(np.sum((Qa < self.lower[arm] - tol) | (Qa > self.upper[arm] + tol)))

    def ik(self, arm, targets, q0, posture=None, null_gain: float = 0.3, n_iter: int = 60,
           rot_weight: float = 0.3, damping: float = 0.01, max_step: float = 0.2):
        """Batched damped-least-squares IK of one arm (position and orientation of its hand).

        Iterates, for all m targets at once, Δq = J_wᵀA⁻¹ e_w + (I − J_wᵀA⁻¹J_w) k (q_p − q), A = J_w J_wᵀ + λ² I,
        with e the [rotation; position] error (rotation rows weighted by ``rot_weight`` [m/rad]),
        the step scaled to at most ``max_step`` rad per joint, and q clipped into the limits.

        Parameters
        ----------
        arm : {"right", "left"}
        targets : array_like (m, 4, 4)
            Hand poses in the world.
        q0 : array_like (m, 7) or (7,)
            Initial configurations.
        posture : array_like (m, 7) or (7,), optional
            Null-space attractors (default q0).
        null_gain, rot_weight, damping, max_step : float
        n_iter : int

        Returns
        -------
        Q : ndarray (m, 7)
            Within the joint limits.
        pos_error : ndarray (m,)
            [m]
        rot_error : ndarray (m,)
            [rad]
        """
        check_arm(arm)
        T_t = check_array(targets, "targets", ndim=3)
        m = T_t.shape[0]
        if T_t.shape[1:] != (4, 4):
            raise ValueError(f"targets must have shape (m, 4, 4), got {T_t.shape}")
        Q = np.broadcast_to(self._arm_q(arm, q0, "q0"), (m, 7)).copy()
        post = Q.copy() if posture is None else np.broadcast_to(self._arm_q(arm, posture, "posture"), (m, 7))
        n_iter = check_int(n_iter, "n_iter", minimum=0, maximum=100_000)
        null_gain = check_positive(null_gain, "null_gain", strict=False)
        w = check_positive(rot_weight, "rot_weight")
        lam2 = check_positive(damping, "damping", strict=False) ** 2
        max_step = check_positive(max_step, "max_step")
        lo, hi, idx, chain = self.lower[arm], self.upper[arm], self.index[arm], self._chains[arm]
        R_t, p_t = T_t[:, :3, :3], T_t[:, :3, 3]
        eye6 = np.eye(6)
        for _ in range(n_iter):
            J, T = chain.fk_jacobian(self._full(arm, Q), self.robot.n_q)
            Jw = J[:, :, idx]
            Jw[:, :3] *= w
            E = R_t @ np.swapaxes(T[:, :3, :3], 1, 2)        # e_rot = ½ vee(E − Eᵀ) = ½ Σ_i r_i × r_t,i
            e_rot = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
            e = np.concatenate([w * e_rot, p_t - T[:, :3, 3]], axis=1)
            JT = np.swapaxes(Jw, 1, 2)
            A = Jw @ JT + lam2 * eye6
            # Jwᵀ A⁻¹ e + (I − Jwᵀ A⁻¹ Jw) z = z + Jwᵀ A⁻¹ (e − Jw z): one solve
            z = null_gain * (post - Q)
            dq = z + (JT @ np.linalg.solve(A, (e - (Jw @ z[:, :, None])[:, :, 0])[:, :, None]))[:, :, 0]
            big = np.max(np.abs(dq), axis=1, keepdims=True)
            dq *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))
            Q = np.clip(Q + dq, lo, hi)
        T = self.fk(arm, Q)
        pos_err = np.linalg.norm(T[:, :3, 3] - p_t, axis=1)
        rot_err = rotation_angle(np.swapaxes(R_t, 1, 2) @ T[:, :3, :3])
        return Q, pos_err, rot_err


@dataclass(frozen=True)
class Stick:
    """A rigid stick held in both hands: the grip G = T_l⁻¹ T_r and the grasp distance L.

    Attributes
    ----------
    grip : ndarray (4, 4)
        Pose of the right hand in the left hand's frame while the stick is held.
    length : float
        Distance between the grasp points [m] (‖G[:3, 3]‖).
    """

    grip: np.ndarray

    def __post_init__(self):
        G = check_array(self.grip, "grip", shape=(4, 4))
        R = G[:3, :3]
        if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0 and np.allclose(G[3], [0, 0, 0, 1])):
            raise ValueError("grip must be a homogeneous transform (4, 4) with a rotation block")
        object.__setattr__(self, "grip", G.copy())

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.grip[:3, 3]))

    @classmethod
    def grasped(cls, T_right, T_left) -> "Stick":
        """The stick as grasped with the hands at the poses T_right, T_left (4, 4)."""
        T_r = check_array(T_right, "T_right", shape=(4, 4))
        T_l = check_array(T_left, "T_left", shape=(4, 4))
        return cls(np.linalg.solve(T_l, T_r))

    def errors(self, T_right, T_left):
        """The tool-constraint errors of hand poses (m, 4, 4) each.

        Returns
        -------
        distance : ndarray (m,)
            | ‖p_r − p_l‖ − L | [m].
        angle : ndarray (m,)
            Angle of G_R⁻¹ R_l⁻¹ R_r [rad], the relative-orientation error.
        """
        T_r = check_array(T_right, "T_right", ndim=3)
        T_l = check_array(T_left, "T_left", shape=T_r.shape)
        dist = np.abs(np.linalg.norm(T_r[:, :3, 3] - T_l[:, :3, 3], axis=1) - self.length)
        rel = np.swapaxes(T_l[:, :3, :3], 1, 2) @ T_r[:, :3, :3]
        return dist, rotation_angle(self.grip[:3, :3].T @ rel)

    def right_from_left(self, T_left) -> np.ndarray:
        """The right hand's poses implied by the left hand's (m, 4, 4)."""
        return check_array(T_left, "T_left", ndim=3) @ self.grip
