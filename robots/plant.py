"""Drake plant wrappers: :func:`load` a robot by name and query its kinematics and dynamics.

>>> import robots
>>> robot = robots.load("barrett_wam")          # or "kuka_lwr4", "icub"
>>> X = robot.fk(robot.home)                     # (4, 4) pose of the end effector
>>> J = robot.jacobian(robot.home)               # (6, 7): rows [ω; v]

Conventions
-----------
* Configurations ``q`` are in the order of :attr:`Robot.joint_names` (Drake's position order).
* :meth:`Robot.fk` returns the pose X_WF of a frame in the world as a (4, 4) homogeneous
  transform; batched over ``(m, n_q)`` configurations it returns ``(m, 4, 4)``.
* :meth:`Robot.jacobian` is the *geometric* Jacobian of the frame's origin expressed in the
  world frame, **angular rows first**: ``[ω; v] = J(q) q̇`` (Drake's spatial-velocity order).
* Single configurations use Drake's kinematics on the robot's own plant; batches of
  configurations ``(m, n_q)`` use numpy kinematic chains (:mod:`robots.chain`) extracted once
  from the same plant (vectorised: 1000 configurations in a few ms). Both agree to machine precision (tested).
  Dynamics (mass matrix, gravity, forward dynamics) are Drake's.
* Frames: every body of the model by name (``robot.frames``); the arms have ``ee`` (the DH
  flange), ``palm``, ``finger_1_tip``, ``finger_2_tip``; the iCub has ``r_hand_dh_frame`` (the
  default) and ``l_hand_dh_frame`` among its links.

Drake is imported lazily: ``import robots`` does not import pydrake.

This module is one concept, the :class:`Robot` model (building it from a URDF, validation,
kinematics, dynamics) and :func:`load`; it is longer than 500 lines because of the
numpydoc of its two dozen methods (about half of the lines are docstrings).
"""

from __future__ import annotations

import functools
import logging

import numpy as np

from probmp.validation import check_array, check_int, check_positive, check_random_state
from robots.chain import KinematicChain

__all__ = ["Robot", "load", "ROBOT_NAMES"]

logger = logging.getLogger(__name__)

ROBOT_NAMES = ("kuka_lwr4", "barrett_wam", "icub")

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False

_DEFAULT_FRAME = {"kuka_lwr4": "ee", "barrett_wam": "ee", "icub": "r_hand_dh_frame"}


def _pydrake():
    """Import the pydrake submodules we use (lazily)."""
    try:
        from pydrake.multibody import parsing, plant, tree  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("robots needs drake: pip install 'probmp[robots]'") from exc
    return plant, parsing, tree


@functools.lru_cache(maxsize=8)
def _urdf_text(name: str) -> str:
    if name == "icub":
        from robots.icub import icub_urdf

        return icub_urdf()
    from robots.models import URDF_FILES

    return URDF_FILES[name].read_text()


class Robot:
    """A robot model: joints, limits and named frames, numpy kinematics, Drake dynamics.

    Use :func:`load` to build one. Attributes are read-only by convention.

    Attributes
    ----------
    name : str
    joint_names : list of str, (n_q,)
    lower, upper : ndarray (n_q,)
        Joint position limits [rad].
    velocity_limits, effort_limits : ndarray (n_q,)
        [rad/s] and [N m] from the model file.
    n_q : int
    frames : list of str
        Names of every frame ``fk`` accepts.
    default_frame : str
        The end effector (``"ee"``), or ``"r_hand_dh_frame"`` for the iCub.
    home : ndarray (n_q,)
        A comfortable configuration inside the limits, away from singularities.
    plant : pydrake MultibodyPlant
        A continuous-time plant (no SceneGraph) used for dynamics queries.
    urdf : str
        The model's URDF text (read-only).

    Notes
    -----
    The methods ending in ``_one`` (:meth:`jacobian_one`, :meth:`gravity_torques_one`) and the
    callables of :meth:`kinematics_function` take one
    configuration without validating it: they are the fast paths of the 1 kHz loops in
    :mod:`robots.sim` and :mod:`robots.teaching`. They share one Drake context, so they are not
    thread-safe.
    """

    def __init__(self, name: str, urdf: str, default_frame: str, home=None):
        for arg, value in (("name", name), ("urdf", urdf), ("default_frame", default_frame)):
            if not isinstance(value, str) or not value:
                raise TypeError(f"{arg} must be a non-empty str, got {value!r}")
        mbp, parsing, _ = _pydrake()
        self.name = name
        self._urdf = urdf
        self.plant = mbp.MultibodyPlant(0.0)
        self.model_instance = self._parse_into(self.plant)
        self.plant.Finalize()
        self._context = self.plant.CreateDefaultContext()
        plant = self.plant
        joints = [plant.get_joint(j) for j in plant.GetJointIndices(self.model_instance)]
        movable = sorted((j for j in joints if j.num_positions() == 1), key=lambda j: j.position_start())
        if plant.num_positions() != len(movable) or any(j.type_name() != "revolute" for j in movable):
            raise ValueError(f"{name}: only fixed-base robots with revolute joints are supported")
        self.joint_names = [j.name() for j in movable]
        self.n_q = len(movable)
        self.lower = plant.GetPositionLowerLimits().copy()
        self.upper = plant.GetPositionUpperLimits().copy()
        vel = plant.GetVelocityUpperLimits().copy()
        # placeholder limits (the iCub Gazebo model's 50000 rad/s): EST 5 rad/s
        self.velocity_limits = np.where(vel >= 1e3, 5.0, vel)
        eff = np.full(self.n_q, np.inf)
        for ai in plant.GetJointActuatorIndices():
            act = plant.get_joint_actuator(ai)
            eff[act.joint().velocity_start()] = act.effort_limit()
        self.effort_limits = eff
        self._B = plant.MakeActuationMatrix()  # (n_v, n_u)
        # kinematic tree for the numpy chains
        self._inboard = {}
        for j in joints:
            self._inboard[int(j.child_body().index())] = j
        self._bodies = {}
        from pydrake.multibody.tree import BodyIndex

        for bi in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(bi))
            if body.model_instance() == self.model_instance:
                self._bodies[body.name()] = body
        self.frames = sorted(self._bodies)
        if default_frame not in self._bodies:
            raise ValueError(f"{name}: default frame {default_frame!r} not in the model")
        self.default_frame = default_frame
        self._chains: dict[str, KinematicChain] = {}
        self._frame_objs: dict = {}
        from pydrake.multibody.tree import JacobianWrtVariable

        self._kV = JacobianWrtVariable.kV
        self._world_frame = plant.world_frame()
        if home is None:
            home = np.clip(np.zeros(self.n_q), self.lower, self.upper)
        self.home = self.check_q(home, "home", check_limits=True)

    @property
    def urdf(self) -> str:
        """The URDF text the robot was built from."""
        return self._urdf

    # ------------------------------------------------------------------ model building
    def _parse_into(self, plant):
        """Add this robot's model to ``plant`` (not finalized); return its model instance."""
        _, parsing, _ = _pydrake()
        parser = parsing.Parser(plant)
        parser.SetAutoRenaming(True)
        (instance,) = parser.AddModelsFromString(self._urdf, "urdf")
        # joints without a transmission get an actuator (the iCub; 50 N m is an estimate, the
        # Gazebo model's 50 kN m effort limits are placeholders)
        from pydrake.multibody.tree import JointActuatorIndex

        actuated = {int(plant.get_joint_actuator(JointActuatorIndex(a)).joint().index())
                    for a in range(plant.num_actuators())}
        for ji in plant.GetJointIndices(instance):
            joint = plant.get_joint(ji)
            if joint.num_positions() == 1 and int(joint.index()) not in actuated:
                plant.AddJointActuator(f"{joint.name()}_motor", joint, 50.0)
        return instance

    def add_to_plant(self, plant):
        """Add this robot to another (not yet finalized) plant, e.g. a discrete one in a diagram.

        With a SceneGraph, call :meth:`filter_adjacent_collisions` after ``plant.Finalize()`` to
        exclude collisions between bodies at most three movable joints apart.

        Parameters
        ----------
        plant : pydrake MultibodyPlant

        Returns
        -------
        ModelInstanceIndex
        """
        return self._parse_into(plant)

    def filter_adjacent_collisions(self, plant, scene_graph, model_instance) -> int:
        """Exclude collisions between bodies at most three movable joints apart.

        Parameters
        ----------
        plant : pydrake MultibodyPlant
            Finalized, holding this robot (see :meth:`add_to_plant`).
        scene_graph : pydrake SceneGraph
            The plant's scene graph.
        model_instance : ModelInstanceIndex
            The robot's instance in ``plant``.

        Returns
        -------
        int
            Number of body pairs excluded.
        """
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        from robots.icub import adjacent_pairs

        manager = scene_graph.collision_filter_manager()
        count = 0
        for a, b in adjacent_pairs(plant, model_instance, 3):
            ga = plant.GetCollisionGeometriesForBody(a)
            gb = plant.GetCollisionGeometriesForBody(b)
            if ga and gb:
                manager.Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(ga), GeometrySet(gb)))
                count += 1
        return count

    # ------------------------------------------------------------------ validation
    def check_q(self, q, name: str = "q", check_limits: bool = False, tol: float = 1e-9,
                single: bool = False) -> np.ndarray:
        """Validate joint configurations: (n_q,) or (m, n_q), finite, optionally within limits.

        Parameters
        ----------
        q : array_like (n_q,) or (m, n_q)
        name : str
            The argument's name in error messages.
        check_limits : bool
            Raise for configurations outside [lower − tol, upper + tol].
        tol : float
            [rad]
        single : bool
            Accept only one configuration (n_q,).

        Returns
        -------
        ndarray (n_q,) or (m, n_q)
            Float array.

        Raises
        ------
        ValueError
            Naming ``name``: wrong shape, NaN or infinite entries, outside the limits.
        """
        if not isinstance(name, str):
            raise TypeError(f"name must be a str, got {type(name).__name__}")
        _check_flag(check_limits, "check_limits")
        _check_flag(single, "single")
        tol = check_positive(tol, "tol", strict=False)
        q = check_array(q, name)
        if single and q.shape != (self.n_q,):
            raise ValueError(f"{name} must have shape ({self.n_q},) for {self.name}, got {q.shape}")
        if q.ndim not in (1, 2) or q.shape[-1] != self.n_q:
            raise ValueError(f"{name} must have shape ({self.n_q},) or (m, {self.n_q}) for {self.name}, got {q.shape}")
        if check_limits:
            bad = (q < self.lower - tol) | (q > self.upper + tol)
            if np.any(bad):
                idx = np.argwhere(bad)[0]
                j = idx[-1]
                raise ValueError(f"{name} is outside the joint limits of {self.joint_names[j]} "
                                 f"[{self.lower[j]:.4g}, {self.upper[j]:.4g}]: {q[tuple(idx)]:.4g}")
        return q

    def frame_name(self, frame=None) -> str:
        """Validate a frame name: ``frame`` itself, or :attr:`default_frame` for None.

        Parameters
        ----------
        frame : str or None

        Returns
        -------
        str
            A name in :attr:`frames`.

        Raises
        ------
        ValueError
            If ``frame`` is not one of :attr:`frames`.
        """
        if frame is None:
            return self.default_frame
        if not isinstance(frame, str) or frame not in self._bodies:
            raise ValueError(f"frame must be one of robot.frames of {self.name} (e.g. {self.default_frame!r}), got {frame!r}")
        return frame

    def _chain(self, frame: str) -> KinematicChain:
        chain = self._chains.get(frame)
        if chain is None:
            chain = self._chains[frame] = KinematicChain.from_body(self._bodies[frame], self._inboard, self.name)
        return chain

    # ------------------------------------------------------------------ kinematics
    def _drake_frame(self, frame: str):
        f = self._frame_objs.get(frame)
        if f is None:
            f = self._frame_objs[frame] = self._bodies[frame].body_frame()
        return f

    def _fk1(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Single configuration, no validation: Drake's kinematics (faster than numpy for one q)."""
        self.plant.SetPositions(self._context, q)
        return self._drake_frame(frame).CalcPoseInWorld(self._context).GetAsMatrix4()

    def jacobian_one(self, q: np.ndarray, frame: str):
        """Jacobian and pose at one configuration, unchecked: the fast path for control loops.

        The numbers of :meth:`jacobian` with ``return_pose=True`` (the same Drake calls) without
        its validation.

        Parameters
        ----------
        q : ndarray (n_q,)
            A configuration of floats (not checked).
        frame : str
            A name in :attr:`frames` (not checked; see :meth:`frame_name`).

        Returns
        -------
        J : ndarray (6, n_q)
            Rows [ω; v].
        X : ndarray (4, 4)
        """
        ctx = self._context
        self.plant.SetPositions(ctx, q)
        f = self._drake_frame(frame)
        W = self._world_frame
        J = self.plant.CalcJacobianSpatialVelocity(ctx, self._kV, f, _ZERO3, W, W)
        return J, f.CalcPoseInWorld(ctx).GetAsMatrix4()

    def gravity_torques_one(self, q: np.ndarray) -> np.ndarray:
        """Gravity-holding joint torques at one configuration, unchecked (control loops).

        The numbers of :meth:`gravity_torques` without its validation.

        Parameters
        ----------
        q : ndarray (n_q,)
            Not checked.

        Returns
        -------
        ndarray (n_q,)
        """
        self.plant.SetPositions(self._context, q)
        return -self.plant.CalcGravityGeneralizedForces(self._context)

    def kinematics_function(self, frame: str | None = None, spatial: bool = False):
        """Unchecked single-configuration kinematics for a 1 kHz loop, with Drake's methods pre-bound.

        Parameters
        ----------
        frame : str, optional
            A name in :attr:`frames` (checked once here, default :attr:`default_frame`).
        spatial : bool
            Return the spatial Jacobian and the pose instead of the translational ones.

        Returns
        -------
        kin : callable
            ``kin(q)`` with q (n_q,) (not checked) returns ``(J_v (3, n_q), p (3,))``, the
            translational rows of :meth:`jacobian_one` and the frame's position, or with
            ``spatial`` ``(J (6, n_q), X (4, 4))`` as :meth:`jacobian_one` (the same numbers).
        """
        _check_flag(spatial, "spatial")
        plant, ctx, W, kV = self.plant, self._context, self._world_frame, self._kV
        f = self._drake_frame(self.frame_name(frame))
        set_q, pose = plant.SetPositions, f.CalcPoseInWorld
        if spatial:
            jac = plant.CalcJacobianSpatialVelocity

            def kin(q):
                set_q(ctx, q)
                return jac(ctx, kV, f, _ZERO3, W, W), pose(ctx).GetAsMatrix4()
        else:
            jac = plant.CalcJacobianTranslationalVelocity

            def kin(q):
                set_q(ctx, q)
                return jac(ctx, kV, f, _ZERO3, W, W), pose(ctx).translation()
        return kin

    def fk(self, q, frame: str | None = None, check_limits: bool = False) -> np.ndarray:
        """Pose of ``frame`` in the world.

        Parameters
        ----------
        q : array_like (n_q,) or (m, n_q)
        frame : str, optional
            A name in :attr:`frames`; default :attr:`default_frame`.
        check_limits : bool
            Raise ``ValueError`` for configurations outside the joint limits.

        Returns
        -------
        ndarray (4, 4) or (m, 4, 4)
        """
        q = self.check_q(q, check_limits=check_limits)
        frame = self.frame_name(frame)
        if q.ndim == 1:
            return self._fk1(q, frame)
        return self._chain(frame).evaluate(q, check=False)   # (q checked above)

    def jacobian(self, q, frame: str | None = None, check_limits: bool = False, return_pose: bool = False):
        """Geometric Jacobian of ``frame``'s origin in the world frame, rows ``[ω; v]``.

        Parameters
        ----------
        q : array_like (n_q,) or (m, n_q)
        frame : str, optional
        check_limits : bool
        return_pose : bool
            Also return the pose (as :meth:`fk`), computed in the same pass.

        Returns
        -------
        J : ndarray (6, n_q) or (m, 6, n_q)
        X : ndarray (4, 4) or (m, 4, 4), only with ``return_pose``
        """
        _check_flag(return_pose, "return_pose")
        q = self.check_q(q, check_limits=check_limits)
        frame = self.frame_name(frame)
        if q.ndim == 1:
            J, T = self.jacobian_one(q, frame)
        else:
            J, T = self._chain(frame).jacobian(q, self.n_q)
        return (J, T) if return_pose else J

    # ------------------------------------------------------------------ dynamics (Drake)
    def _set_state(self, q, v=None):
        self.plant.SetPositions(self._context, q)
        self.plant.SetVelocities(self._context, np.zeros(self.n_q) if v is None else v)

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q), including reflected rotor inertias.

        Parameters
        ----------
        q : array_like (n_q,)

        Returns
        -------
        ndarray (n_q, n_q)
        """
        q = self.check_q(q, single=True)
        self._set_state(q)
        return self.plant.CalcMassMatrix(self._context)

    def gravity_torques(self, q) -> np.ndarray:
        """Joint torques that hold the robot still against gravity.

        Parameters
        ----------
        q : array_like (n_q,) or (m, n_q)

        Returns
        -------
        ndarray (n_q,) or (m, n_q)
        """
        q = self.check_q(q)
        if q.ndim == 2:
            return np.stack([self.gravity_torques(qi) for qi in q])
        self._set_state(q)
        return -self.plant.CalcGravityGeneralizedForces(self._context)

    def bias_torques(self, q, v) -> np.ndarray:
        """Coriolis/centrifugal plus gravity-holding torques C(q, v)v − τ_g(q).

        Parameters
        ----------
        q : array_like (n_q,)
        v : array_like (n_q,)
            Joint velocities [rad/s].

        Returns
        -------
        ndarray (n_q,)
        """
        q = self.check_q(q, single=True)
        v = check_array(v, "v", shape=(self.n_q,))
        self._set_state(q, v)
        return self.plant.CalcBiasTerm(self._context) - self.plant.CalcGravityGeneralizedForces(self._context)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Joint accelerations under joint torques (Drake, with the model's joint damping).

        Parameters
        ----------
        q, v : array_like (n_q,)
            Joint positions [rad] and velocities [rad/s].
        tau : array_like (n_q,)
            Joint torques [N m].

        Returns
        -------
        ndarray (n_q,)
            v̇ [rad/s²].
        """
        q = self.check_q(q, single=True)
        v = check_array(v, "v", shape=(self.n_q,))
        tau = check_array(tau, "tau", shape=(self.n_q,))
        self._set_state(q, v)
        self.plant.get_actuation_input_port().FixValue(self._context, self._B.T @ tau)
        derivs = self.plant.AllocateTimeDerivatives()
        self.plant.CalcTimeDerivatives(self._context, derivs)
        return derivs.get_vector().CopyToVector()[self.n_q:]

    def actuation_from_torques(self, tau) -> np.ndarray:
        """Map joint torques to the plant's actuation vector.

        Parameters
        ----------
        tau : array_like (n_q,)

        Returns
        -------
        ndarray (n_u,)
        """
        tau = check_array(tau, "tau", shape=(self.n_q,))
        return self._B.T @ tau

    def random_configurations(self, n: int, random_state=None, margin: float = 0.0) -> np.ndarray:
        """Uniform joint samples within the limits.

        Parameters
        ----------
        n : int
        random_state : None, int or numpy Generator
        margin : float
            Fraction of each joint range kept away from both limits.

        Returns
        -------
        ndarray (n, n_q)
        """
        n = check_int(n, "n", minimum=0, maximum=MAX_CONFIGURATIONS)
        margin = check_positive(margin, "margin", strict=False)
        if margin >= 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {margin!r}")
        rng = check_random_state(random_state)
        lo = self.lower + margin * (self.upper - self.lower)
        hi = self.upper - margin * (self.upper - self.lower)
        return rng.uniform(lo, hi, size=(n, self.n_q))

    # ------------------------------------------------------------------ reduced models
    def locked(self, q, joints) -> "Robot":
        """The model with ``joints`` welded at their positions in ``q``: fewer joints to simulate.

        Each named joint becomes a fixed joint whose origin carries its rotation by q_j about its
        axis, so every body keeps its pose at ``q`` (to rounding) and its mass and inertia (Drake
        merges welded bodies into composite bodies); the other joints keep their limits, damping and
        actuators. The catching loop's iCub moves the right arm and the torso (10 of its 20 joints):
        with the head and the left arm welded its discrete plant and inverse dynamics step 1.3x as
        fast (0.082 -> 0.064 s of CPU per simulated second, loaded machine; :func:`robots.sim.simulate`'s
        ``locked``) — Drake's discrete solver has a large cost per step whatever the joints.

        Parameters
        ----------
        q : array_like (n_q,)
            A configuration of this robot within its limits: the welded joints' positions.
        joints : sequence of str
            Names in :attr:`joint_names`, at least one and not all of them.

        Returns
        -------
        Robot
            n_q − len(joints) joints, in this robot's order without the welded ones; its
            :attr:`home` is this robot's without them; ``locked_from`` is ``(self, free, q)``
            (``free`` the (n_free,) indices of its joints in this robot's configurations,
            ``q`` (n_q,) the configuration it was welded at), None on a loaded model.
        """
        q = self.check_q(q, "q", check_limits=True, single=True)
        if isinstance(joints, str) or not all(isinstance(j, str) for j in np.atleast_1d(np.asarray(joints, dtype=object))):
            raise TypeError(f"joints must be a sequence of joint names, got {joints!r}")
        names = list(joints)
        unknown = [j for j in names if j not in self.joint_names]
        if unknown or not names or len(set(names)) != len(names) or len(names) >= self.n_q:
            raise ValueError(f"joints must be distinct names of {self.name}'s joints {self.joint_names}, at least one "
                             f"and not all, got {names!r}")
        import xml.etree.ElementTree as ET

        from pydrake.common.eigen_geometry import AngleAxis
        from pydrake.math import RollPitchYaw, RotationMatrix

        root = ET.fromstring(self._urdf)
        value = {j: float(q[self.joint_names.index(j)]) for j in names}
        for el in root.findall("joint"):
            name = el.get("name")
            if name not in value:
                continue
            origin = el.find("origin")
            if origin is None:
                origin = ET.SubElement(el, "origin")
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            axis = el.find("axis")
            a = np.array([float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()])
            R = RotationMatrix(RollPitchYaw(rpy)).multiply(RotationMatrix(AngleAxis(value[name], a / np.linalg.norm(a))))
            origin.set("rpy", " ".join(repr(float(v)) for v in RollPitchYaw(R).vector()))
            el.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "safety_controller", "calibration", "mimic"):
                for child in el.findall(tag):
                    el.remove(child)
        for tr in list(root.findall("transmission")):
            if any(j.get("name") in value for j in tr.findall("joint")):
                root.remove(tr)
        free = np.array([i for i, j in enumerate(self.joint_names) if j not in value])
        robot = Robot(self.name, ET.tostring(root, encoding="unicode"), self.default_frame, home=self.home[free])
        if robot.joint_names != [self.joint_names[i] for i in free]:   # (Drake orders the joints as the URDF)
            raise RuntimeError(f"{self.name}: the welded model's joints are not in this model's order")
        q.flags.writeable = False
        robot.locked_from = (self, free, q)
        return robot

    #: (robot, free, q) of a model made by :meth:`locked`; None for a loaded one
    locked_from = None

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n_q={self.n_q}, default_frame={self.default_frame!r})"


#: upper bound on the configurations :meth:`Robot.random_configurations` draws at once
MAX_CONFIGURATIONS = 10_000_000


def _check_flag(value, name: str) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {value!r} ({type(value).__name__})")


_HOME = {
    "kuka_lwr4": [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0],
    "barrett_wam": [0.0, 0.6, 0.0, 1.6, 0.0, 0.3, 0.0],
    # torso, neck, right arm, left arm (iCub "home"-like pose, within the limits)
    "icub": [0.1, 0.0, 0.0, 0.0, 0.0, 0.0,
             -0.5, 0.5, 0.3, 0.9, 0.0, 0.0, 0.0,
             -0.5, 0.5, 0.3, 0.9, 0.0, 0.0, 0.0],
}


def load(name: str) -> Robot:
    """Load a robot by name.

    Parameters
    ----------
    name : {"kuka_lwr4", "barrett_wam", "icub"}

    Returns
    -------
    Robot
    """
    if not isinstance(name, str) or name not in ROBOT_NAMES:
        raise ValueError(f"name must be one of {ROBOT_NAMES}, got {name!r}")
    return Robot(name, _urdf_text(name), _DEFAULT_FRAME[name], home=_HOME[name])
