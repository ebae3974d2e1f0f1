"""Batched numpy kinematics of one world-to-frame chain of a robot model.

A :class:`KinematicChain` is the path from the world to one body of a Drake plant, read once
from the plant's joints (:meth:`KinematicChain.from_body`) as a list of operations:

* ``("const", X)`` — a constant homogeneous transform X (4, 4) (consecutive ones are fused);
* ``("rot", i, axis)`` — a rotation by the configuration's angle ``q[i]`` about the unit
  ``axis`` (3,) of a revolute joint.

:meth:`KinematicChain.evaluate` applies them to many configurations at once (m, n_q) with
numpy, and :meth:`KinematicChain.jacobian` gives the geometric Jacobian from the joints' axes
and origins in the world (rows ``[ω; v]``, as Drake's spatial velocity):

    J_ω[:, i] = a_i,     J_v[:, i] = a_i × (p − o_i),

for joint i with world axis a_i and origin o_i, p the frame's origin. :class:`robots.plant.Robot`
uses these for batches of configurations (1000 configurations in a few ms) and Drake for
single ones; the tests check that both agree to machine precision.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KinematicChain", "rotations_about_axis"]


def rotations_about_axis(axis: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotation matrices about one unit axis by many angles (Rodrigues' formula).

    Parameters
    ----------
    axis : ndarray (3,)
        Unit rotation axis.
    theta : ndarray (m,)
        Angles [rad].

    Returns
    -------
    ndarray (m, 3, 3)
    """
    c, s = np.cos(theta), np.sin(theta)
    m = theta.shape[0]
    R = np.empty((m, 3, 3))
    x, y, z = axis
    if x == 0.0 and y == 0.0:
        sz = s * z
        R[:, 0, 0] = c
        R[:, 0, 1] = -sz
        R[:, 0, 2] = 0.0
        R[:, 1, 0] = sz
        R[:, 1, 1] = c
        R[:, 1, 2] = 0.0
        R[:, 2, 0] = 0.0
        R[:, 2, 1] = 0.0
        R[:, 2, 2] = 1.0
        return R
    C = 1.0 - c
    R[:, 0, 0] = c + x * x * C
    R[:, 0, 1] = x * y * C - z * s
    R[:, 0, 2] = x * z * C + y * s
    R[:, 1, 0] = y * x * C + z * s
    R[:, 1, 1] = c + y * y * C
    R[:, 1, 2] = y * z * C - x * s
    R[:, 2, 0] = z * x * C - y * s
    R[:, 2, 1] = z * y * C + x * s
    R[:, 2, 2] = c + z * z * C
    return R


class KinematicChain:
    """World -> frame kinematic chain: alternating constant transforms and joint rotations.

    Parameters
    ----------
    ops : list of tuple
        ``("const", X (4, 4))`` or ``("rot", i, axis (3,))`` from the world to the frame (see
        the module docstring); consecutive constants are fused.

    Attributes
    ----------
    ops : list of tuple
        The fused operations.
    q_index : list of int
        Configuration index of each joint rotation, in chain order.
    """

    def __init__(self, ops: list):
        fused: list = []
        for op in ops:
            if op[0] == "const" and fused and fused[-1][0] == "const":
                fused[-1] = ("const", fused[-1][1] @ op[1])
            else:
                fused.append(op)
        self.ops = fused
        self.q_index = [op[1] for op in fused if op[0] == "rot"]

    @classmethod
    def from_body(cls, body, inboard: dict, robot_name: str = "robot") -> "KinematicChain":
        """Read the chain from the world to a Drake body.

        Parameters
        ----------
        body : pydrake Body
            The last body of the chain (its body frame is the chain's frame).
        inboard : dict
            Body index (int) -> the joint whose child is that body, for the plant's joints.
        robot_name : str
            For error messages.

        Returns
        -------
        KinematicChain

        Raises
        ------
        ValueError
            For a joint that is neither revolute (one position) nor a weld.
        """
        ops: list = []
        while int(body.index()) in inboard:
            joint = inboard[int(body.index())]
            X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4()
            X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
            X_MC = X_CM.inverse().GetAsMatrix4()
            step = [("const", X_MC)]
            if joint.num_positions() == 1:
                step.insert(0, ("rot", joint.position_start(), np.asarray(joint.revolute_axis(), float)))
            else:
                if joint.type_name() != "weld":
                    raise ValueError(f"{robot_name}: unsupported joint type {joint.type_name()!r}")
                step.insert(0, ("const", joint.X_FM().GetAsMatrix4()))
            step.insert(0, ("const", X_PF))
            ops = step + ops
            body = joint.parent_body()
        return cls(ops)

    def evaluate(self, Q: np.ndarray, want_joints: bool = False):
        """Poses of the frame in the world, and optionally the joints' world axes and origins.

        Parameters
        ----------
        Q : ndarray (m, n_q)
            Configurations (not validated).
        want_joints : bool

        Returns
        -------
        T : ndarray (m, 4, 4)
        axes, origins : ndarray (m, k, 3) each, only with ``want_joints``
            World axis and origin of each of the chain's k joints, in :attr:`q_index` order.
        """
        m = Q.shape[0]
        T = np.broadcast_to(np.eye(4), (m, 4, 4)).copy()
        axes, origins = [], []
        for op in self.ops:
            if op[0] == "const":
                T = T @ op[1]
            else:
                _, qi, axis = op
                if want_joints:
                    axes.append(T[:, :3, :3] @ axis)
                    origins.append(T[:, :3, 3].copy())
                R = rotations_about_axis(axis, Q[:, qi])
                T[:, :3, :3] = T[:, :3, :3] @ R
        if want_joints:
            if axes:
                return T, np.stack(axes, axis=1), np.stack(origins, axis=1)
            return T, np.zeros((m, 0, 3)), np.zeros((m, 0, 3))
        return T

    def jacobian(self, Q: np.ndarray, n_q: int):
        """Geometric Jacobians of the frame's origin in the world, rows ``[ω; v]``, and the poses.

        Parameters
        ----------
        Q : ndarray (m, n_q)
            Configurations (not validated).
        n_q : int
            Number of the robot's joints (columns of J; joints off the chain give zero columns).

        Returns
        -------
        J : ndarray (m, 6, n_q)
        T : ndarray (m, 4, 4)
        """
        T, axes, origins = self.evaluate(Q, want_joints=True)
        m = Q.shape[0]
        J = np.zeros((m, 6, n_q))
        if self.q_index:
            p = T[:, None, :3, 3]
            lin = np.cross(axes, p - origins)
            idx = np.asarray(self.q_index)
            J[:, :3, idx] = np.transpose(axes, (0, 2, 1))
            J[:, 3:, idx] = np.transpose(lin, (0, 2, 1))
        return J, T
