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

Any serial chain between two frames of a plant — a base frame that is an ancestor of the tip
frame, e.g. the world and the LWR's or WAM's end effector, or the iCub's root and its right hand
through the torso and the arm — is read once by :meth:`KinematicChain.from_plant` (or, cached per
robot, :func:`chain_for`); its pose and Jacobian are those of the tip in the base frame, Drake's
``CalcRelativeTransform(context, base, tip)`` and ``CalcJacobianSpatialVelocity(context, kV, tip,
0, base, base)``. :meth:`KinematicChain.fk_jacobian` and :meth:`KinematicChain.fk_batch` compute
them with the compiled kernels of :mod:`robots._chain_kernels` (the default path, ~0.3 µs per
configuration of a 7-joint arm); :meth:`KinematicChain.evaluate` and
:meth:`KinematicChain.jacobian` are the numpy reference they are tested against.
"""

from __future__ import annotations

import weakref

import numpy as np

from probmp.validation import check_array

__all__ = ["KinematicChain", "rotations_about_axis", "chain_for"]

_CHAINS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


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

    Raises
    ------
    ValueError, TypeError
        For a non-finite or non-unit axis or non-finite angles, naming the argument
        (:meth:`KinematicChain.evaluate` calls the unchecked rule once per joint).
    """
    axis = check_array(axis, "axis", shape=(3,))
    if abs(float(np.linalg.norm(axis)) - 1.0) > 1e-6:
        raise ValueError(f"axis must be a unit vector, got {axis} (norm {np.linalg.norm(axis):.3g})")
    theta = check_array(theta, "theta", ndim=1, min_rows=0)
    return _rotations(axis, theta)


def _rotations(axis, theta):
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
        if isinstance(ops, (str, bytes)) or not isinstance(ops, (list, tuple)):
            raise TypeError(f"ops must be a list of ('const', X (4, 4)) and ('rot', i, axis (3,)) tuples, got {type(ops).__name__}")
        for k, op in enumerate(ops):
            if not isinstance(op, tuple) or not op or op[0] not in ("const", "rot"):
                raise TypeError(f"ops[{k}] must be ('const', X (4, 4)) or ('rot', i, axis (3,)), got {op!r:.60}")
            if op[0] == "const":
                if len(op) != 2:
                    raise ValueError(f"ops[{k}] must be ('const', X (4, 4)), got {len(op)} entries")
                check_array(op[1], f"ops[{k}] transform", shape=(4, 4))
            else:
                if len(op) != 3 or isinstance(op[1], bool) or not isinstance(op[1], (int, np.integer)) or op[1] < 0:
                    raise ValueError(f"ops[{k}] must be ('rot', i >= 0, axis (3,)), got {op!r:.60}")
                axis = check_array(op[2], f"ops[{k}] axis", shape=(3,))
                if abs(float(np.linalg.norm(axis)) - 1.0) > 1e-6:
                    raise ValueError(f"ops[{k}] axis must be a unit vector, got {axis}")
        fused: list = []
        for op in ops:
            if op[0] == "const" and fused and fused[-1][0] == "const":
                fused[-1] = ("const", fused[-1][1] @ op[1])
            else:
                fused.append(op)
        self.ops = fused
        self.q_index = [op[1] for op in fused if op[0] == "rot"]

    @classmethod
    def from_plant(cls, plant, tip: str, base: str | None = None, model_instance=None,
                   robot_name: str = "robot") -> "KinematicChain":
        """Read the chain from frame ``base`` (default the world) to frame ``tip`` of a Drake plant.

        Parameters
        ----------
        plant : pydrake MultibodyPlant
            A finalized plant.
        tip : str
            Name of the chain's last frame (a body frame or a fixed offset frame).
        base : str, optional
            Name of a frame on a body that is an ancestor of ``tip``'s body (default the world).
        model_instance : pydrake ModelInstanceIndex, optional
            Where to look the names up (default: the plant's unique frame of that name).
        robot_name : str
            For error messages.

        Returns
        -------
        KinematicChain
            Poses and Jacobians of ``tip`` in ``base``.

        Raises
        ------
        ValueError
            For an unknown frame name, a base that is not on the path from the tip to the world,
            or a joint that is neither revolute nor a weld.
        """

        def frame(name, what):
            if not isinstance(name, str):
                raise TypeError(f"{what} must be a frame name (str), got {type(name).__name__}")
            try:
                if model_instance is None:
                    return plant.GetFrameByName(name)
                return plant.GetFrameByName(name, model_instance)
            except RuntimeError as exc:
                raise ValueError(f"{what} must name a frame of {robot_name}, got {name!r}") from exc

        tip_frame = frame(tip, "tip")
        base_frame = plant.world_frame() if base is None else frame(base, "base")
        inboard = {}
        for ji in plant.GetJointIndices():
            joint = plant.get_joint(ji)
            inboard[int(joint.child_body().index())] = joint
        stop = int(base_frame.body().index())
        ops = cls.body_ops(tip_frame.body(), inboard, robot_name, stop=stop)
        if ops is None:
            raise ValueError(f"{robot_name}: base frame {base!r} is not on the path from {tip!r} to the world")
        X_BbF = base_frame.GetFixedPoseInBodyFrame()
        return cls([("const", X_BbF.inverse().GetAsMatrix4())] + ops
                   + [("const", tip_frame.GetFixedPoseInBodyFrame().GetAsMatrix4())])

    @staticmethod
    def body_ops(body, inboard: dict, robot_name: str = "robot", stop: int = 0):
        """The operations from body index ``stop`` (an ancestor; 0, the world, by default) to ``body``.

        Parameters
        ----------
        body : pydrake Body
        inboard : dict
            Body index (int) -> the joint whose child is that body.
        robot_name : str
        stop : int
            Body index where the chain starts.

        Returns
        -------
        list of tuple or None
            None when the walk from ``body`` reached the root without meeting ``stop``.
        """
        ops: list = []
        while int(body.index()) != stop:
            if int(body.index()) not in inboard:
                return None
            joint = inboard[int(body.index())]
            X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4()
            X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
            X_MC = X_CM.inverse().GetAsMatrix4()
            step = [("const", X_MC)]
            if joint.num_positions() == 1:
                if joint.type_name() != "revolute":
                    raise ValueError(f"{robot_name}: unsupported joint type {joint.type_name()!r}")
                step.insert(0, ("rot", joint.position_start(), np.asarray(joint.revolute_axis(), float)))
            else:
                if joint.type_name() != "weld":
                    raise ValueError(f"{robot_name}: unsupported joint type {joint.type_name()!r}")
                step.insert(0, ("const", joint.X_FM().GetAsMatrix4()))
            step.insert(0, ("const", X_PF))
            ops = step + ops
            body = joint.parent_body()
        return ops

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
        b = body
        while int(b.index()) in inboard:  # the root of the walk: the world for a welded or fixed base
            b = inboard[int(b.index())].parent_body()
        return cls(cls.body_ops(body, inboard, robot_name, stop=int(b.index())))

    def evaluate(self, Q: np.ndarray, want_joints: bool = False, *, check: bool = True):
        """Poses of the frame in the world, and optionally the joints' world axes and origins.

        Parameters
        ----------
        Q : ndarray (m, n_q)
            Configurations: finite, with a column for every joint of the chain.
        want_joints : bool
        check : bool
            Check ``Q`` (``False``: the seam for callers that checked it, such as
            :meth:`robots.plant.Robot.fk`).

        Returns
        -------
        T : ndarray (m, 4, 4)
        axes, origins : ndarray (m, k, 3) each, only with ``want_joints``
            World axis and origin of each of the chain's k joints, in :attr:`q_index` order.
        """
        if check:
            Q = check_array(Q, "Q", ndim=2, min_rows=0)
            if self.q_index and Q.shape[1] <= max(self.q_index):
                raise ValueError(f"Q must have at least {max(self.q_index) + 1} columns, got shape {Q.shape}")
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
                R = _rotations(axis, Q[:, qi])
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
        T, axes, origins = self.evaluate(Q, want_joints=True, check=False)
        m = Q.shape[0]
        J = np.zeros((m, 6, n_q))
        if self.q_index:
            p = T[:, None, :3, 3]
            lin = np.cross(axes, p - origins)
            idx = np.asarray(self.q_index)
            J[:, :3, idx] = np.transpose(axes, (0, 2, 1))
            J[:, 3:, idx] = np.transpose(lin, (0, 2, 1))
        return J, T

    def arrays(self):
        """The chain as the arrays of the compiled kernels (computed once).

        Returns
        -------
        pre : ndarray (4, 4)
            Constant transform before the first joint.
        axes : ndarray (k, 3)
            Unit axis of each joint in its frame.
        qidx : ndarray (k,) of int64
            Configuration index of each joint (:attr:`q_index`).
        post : ndarray (k, 4, 4)
            Constant transform after each joint's rotation (identity where two joints follow
            each other directly).
        """
        cached = getattr(self, "_arrays", None)
        if cached is not None:
            return cached
        pre, axes, qidx, post = np.eye(4), [], [], []
        for op in self.ops:
            if op[0] == "const":
                if axes:
                    post[-1] = post[-1] @ op[1]
                else:
                    pre = pre @ op[1]
            else:
                axes.append(np.asarray(op[2], float))
                qidx.append(int(op[1]))
                post.append(np.eye(4))
        self._arrays = (np.ascontiguousarray(pre), np.ascontiguousarray(np.reshape(axes, (-1, 3)), dtype=float),
                        np.asarray(qidx, dtype=np.int64), np.ascontiguousarray(np.reshape(post, (-1, 4, 4))))
        return self._arrays

    def z_arrays(self):
        """The chain with every joint turned about its frame's +z axis: the arrays of the batched kernels.

        A joint about the unit axis a is S Rz(q) Sᵀ with S a rotation that takes z to a
        (Rodrigues' formula; S = I for a = z, diag(1, −1, −1) for a = −z); the S and Sᵀ are folded
        into the constant transforms around the joint. The chain is then
        ``pre · Rz(q_0) · post_0 · Rz(q_1) · post_1 ⋯`` and the world axis of joint j is the third
        column of the running rotation before its Rz — one rotation of two columns per joint
        (computed once).

        Returns
        -------
        pre : ndarray (4, 4)
        qidx : ndarray (k,) of int64
        post : ndarray (k, 4, 4)
        """
        cached = getattr(self, "_z_arrays", None)
        if cached is not None:
            return cached
        pre, axes, qidx, post = self.arrays()
        S = np.empty((len(qidx), 4, 4))
        z = np.array([0.0, 0.0, 1.0])
        for j, a in enumerate(axes):
            S[j] = np.eye(4)
            v = np.cross(z, a)
            s, c = float(np.linalg.norm(v)), float(a[2])
            if s < 1e-15:
                if c < 0:
                    S[j, :3, :3] = np.diag([1.0, -1.0, -1.0])
            else:
                K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
                S[j, :3, :3] = np.eye(3) + K + K @ K * ((1.0 - c) / s**2)
        pre_z, post_z = pre.copy(), post.copy()
        for j in range(len(qidx)):
            if j == 0:
                pre_z = pre @ S[0]
            post_z[j] = S[j].T @ post[j] @ (S[j + 1] if j + 1 < len(qidx) else np.eye(4))
        self._z_arrays = (np.ascontiguousarray(pre_z), qidx, np.ascontiguousarray(post_z))
        return self._z_arrays

    def _configurations(self, Q, n_q):
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1:
            Q = Q[None]
        if Q.ndim != 2:
            raise ValueError(f"Q must have shape (m, n_q), got {Q.shape}")
        if n_q is None:
            n_q = (max(self.q_index) + 1) if self.q_index else 0
        if Q.shape[1] != n_q or (self.q_index and Q.shape[1] <= max(self.q_index)):
            raise ValueError(f"Q must have shape (m, {n_q}) (n_q joints), got {Q.shape}")
        if not np.all(np.isfinite(Q)):
            raise ValueError("Q must be finite (no NaN or inf)")
        return np.ascontiguousarray(Q), n_q

    def fk_batch(self, Q, n_q: int | None = None) -> np.ndarray:
        """Poses of the tip for many configurations, compiled (the numbers of :meth:`evaluate` to rounding).

        Parameters
        ----------
        Q : array_like (m, n_q) or (n_q,)
            Configurations (finite).
        n_q : int, optional
            The robot's number of joints (default: the largest chain index + 1).

        Returns
        -------
        ndarray (m, 4, 4)
        """
        from robots import _chain_kernels as kern

        Q, n_q = self._configurations(Q, n_q)
        T = np.empty((Q.shape[0], 4, 4))
        kern.call(kern.fk_jacobian_batch, False, *self.z_arrays(), Q, T, np.empty((0, 6, n_q)), False)
        return T

    def fk_jacobian(self, Q, n_q: int | None = None, parallel: bool = False):
        """Geometric Jacobians (rows ``[ω; v]``) and poses of the tip, compiled.

        The numbers of :meth:`jacobian` (the numpy reference) to rounding.

        Parameters
        ----------
        Q : array_like (m, n_q) or (n_q,)
            Configurations (finite).
        n_q : int, optional
            Columns of J (default: the largest chain index + 1); joints off the chain give zero
            columns.
        parallel : bool
            Spread the configurations over numba's threads (the same numbers; faster on idle
            cores, slower on an overloaded machine).

        Returns
        -------
        J : ndarray (m, 6, n_q)
        T : ndarray (m, 4, 4)
        """
        from robots import _chain_kernels as kern

        Q, n_q = self._configurations(Q, n_q)
        T = np.empty((Q.shape[0], 4, 4))
        J = np.empty((Q.shape[0], 6, n_q))
        kern.call(kern.fk_jacobian_batch, bool(parallel), *self.z_arrays(), Q, T, J, True)
        return J, T


def chain_for(robot, frame: str | None = None, base: str | None = None) -> KinematicChain:
    """The chain of a :class:`robots.plant.Robot` from ``base`` to ``frame``, read once and cached.

    Parameters
    ----------
    robot : robots.plant.Robot
    frame : str, optional
        Tip frame, a name in ``robot.frames`` (default ``robot.default_frame``).
    base : str, optional
        Base frame, a name in ``robot.frames`` on the path from ``frame`` to the world (default
        the world).

    Returns
    -------
    KinematicChain
    """
    if not callable(getattr(robot, "frame_name", None)) or not hasattr(robot, "plant"):
        raise TypeError(f"robot must be a robots.plant.Robot, got {type(robot).__name__}")
    frame = robot.frame_name(frame)
    if base is not None:
        base = robot.frame_name(base)
    cache = _CHAINS.get(robot)
    if cache is None:
        cache = _CHAINS[robot] = {}
    chain = cache.get((frame, base))
    if chain is None:
        chain = cache[(frame, base)] = KinematicChain.from_plant(robot.plant, frame, base, robot.model_instance,
                                                                 robot.name)
    return chain
