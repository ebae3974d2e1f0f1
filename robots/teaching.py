"""Simulated kinesthetic teaching and motor babbling.

Kinesthetic teaching (:func:`kinesthetic_teaching`): the robot is gravity-compensated and
compliant; a simulated teacher holds its end effector through a spring-damper and pulls it along
a Cartesian path,

    F = K (x_path(t) − x) + D (ẋ_path(t) − ẋ)            (applied to the end-effector body),

while the robot's controller resolves the redundancy with a joint-space posture spring projected
into the null space of the position Jacobian (an "elbow posture"),

    τ = g(q) + (I − J⁺J) [K_n (q_posture − q) − D_n q̇] − D_j q̇.

The teacher's force enters the Drake plant as an ``ExternallyAppliedSpatialForce``; the plant
is discrete at 1 kHz. The recording holds the true joint and Cartesian trajectories and their
"sensor" versions with Gaussian noise (``noise_q`` on the joint encoders, ``noise_x`` on the
Cartesian positions, from ``random_state``), sampled every ``record_period`` seconds.

``path`` is a callable ``t -> (3,)`` or an array of waypoints (m, 3) traversed in ``duration``
seconds with a minimum-jerk time law along the polyline's arc length.

Motor babbling (:func:`motor_babbling`): joint configurations drawn uniformly within the limits
and their end-effector poses (batched forward kinematics) — samples of the reachable space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_int, check_positive, check_random_state
from robots.plant import Robot

__all__ = ["Demonstration", "Babbling", "kinesthetic_teaching", "waypoint_path", "motor_babbling"]


@dataclass
class Demonstration:
    """One simulated kinesthetic demonstration.

    Attributes
    ----------
    t : ndarray (n,)
    q, qdot : ndarray (n, n_q)
        Measured joint positions (with encoder noise) and velocities (finite differences of q).
    x, xdot : ndarray (n, 3)
        Measured end-effector positions (with noise) and velocities (finite differences).
    q_true, x_true : ndarray (n, n_q), (n, 3)
        Noise-free trajectories.
    X_true : ndarray (n, 4, 4)
        Noise-free end-effector poses.
    x_path : ndarray (n, 3)
        The teacher's reference.
    force : ndarray (n, 3)
        The teacher's force on the end effector [N].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    q_true: np.ndarray
    x_true: np.ndarray
    X_true: np.ndarray
    x_path: np.ndarray
    force: np.ndarray

    def __post_init__(self):
        n = len(check_array(self.t, "t", ndim=1))
        q = check_array(self.q, "q", ndim=2)
        shapes = {"q": (n, None), "qdot": (n, q.shape[1]), "q_true": (n, q.shape[1]), "x": (n, 3), "xdot": (n, 3),
                  "x_true": (n, 3), "X_true": (n, 4, 4), "x_path": (n, 3), "force": (n, 3)}
        for name, shape in shapes.items():
            check_array(getattr(self, name), name, shape=shape)


@dataclass
class Babbling:
    """Motor-babbling samples: joint configurations q (n, n_q), poses X (n, 4, 4), positions x (n, 3)."""

    q: np.ndarray
    X: np.ndarray
    x: np.ndarray

    def __post_init__(self):
        n = len(check_array(self.q, "q", ndim=2))
        check_array(self.X, "X", shape=(n, 4, 4))
        check_array(self.x, "x", shape=(n, 3))


#: upper bounds of one call's sizes (sane sizes, not limits of the methods)
MAX_SAMPLES = 10_000_000
MAX_STEPS = 100_000_000


def _check_robot(robot) -> None:
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a robots.plant.Robot (robots.load(name)), got {type(robot).__name__}")


def waypoint_path(waypoints, duration: float):
    """A callable t -> (3,) that traverses the polyline ``waypoints`` (m, 3) in ``duration`` s.

    The arc length follows a minimum-jerk law s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ = t/duration), so the
    path starts and ends at rest.

    Parameters
    ----------
    waypoints : array_like (m, 3)
        m >= 2 points, not all equal.
    duration : float
        [s]

    Returns
    -------
    callable
        ``path(t)`` -> position (3,), with the attribute ``path.velocity(t)`` -> velocity (3,).
    """
    W = check_array(waypoints, "waypoints", ndim=2, min_rows=2)
    if W.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (m, 3), got {W.shape}")
    check_positive(duration, "duration")
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if total <= 0:
        raise ValueError("waypoints must not all coincide")

    def _s(t):
        tau = min(max(t / duration, 0.0), 1.0)
        return total * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), total * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration

    def _at(s):
        k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
        u = 0.0 if seg[k] == 0 else (s - cum[k]) / seg[k]
        direction = (W[k + 1] - W[k]) / seg[k] if seg[k] > 0 else np.zeros(3)
        return W[k] + u * (W[k + 1] - W[k]), direction

    def path(t):
        return _at(_s(t)[0])[0]

    def velocity(t):
        s, sd = _s(t)
        return _at(s)[1] * sd

    path.velocity = velocity
    return path


def _teacher_system(robot, plant, ee_body, p_BE, frame, path, path_vel, K, D):
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce
    from pydrake.systems.framework import BasicVector, LeafSystem

    n = robot.n_q
    index = ee_body.index()

    class Teacher(LeafSystem):
        """Spring-damper between the teacher's hand (on the path) and the end effector."""

        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareAbstractOutputPort("spatial_forces",
                                           lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc)

        def force(self, t, q, v):
            J, X = robot.jacobian_one(q, frame)
            x = X[:3, 3]
            xd = J[3:] @ v
            return K * (path(t) - x) + D * (path_vel(t) - xd)

        def _calc(self, context, output):
            s = self.state_in.Eval(context)
            F = self.force(context.get_time(), s[:n], s[n:])
            f = ExternallyAppliedSpatialForce()
            f.body_index = index
            f.p_BoBq_B = p_BE
            f.F_Bq_W = SpatialForce(np.zeros(3), F)
            output.set_value([f])

    return Teacher()


def _compliant_controller(robot, frame, posture, k_null, d_null, d_joint):
    from pydrake.systems.framework import BasicVector, LeafSystem

    n = robot.n_q
    eye = np.eye(n)

    class GravityCompensation(LeafSystem):
        """τ = g(q) + null-space posture spring − joint damping."""

        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareVectorOutputPort("tau", BasicVector(n), self._calc)

        def _calc(self, context, output):
            s = self.state_in.Eval(context)
            q, v = s[:n], s[n:]
            J, _ = robot.jacobian_one(q, frame)
            g = robot.gravity_torques_one(q)
            Jp = J[3:]
            N = eye - np.linalg.pinv(Jp, rcond=1e-6) @ Jp
            tau = g + N @ (k_null * (posture - q) - d_null * v) - d_joint * v
            output.SetFromVector(tau)

    return GravityCompensation()


def kinesthetic_teaching(robot, path, duration: float, q0=None, frame: str | None = None,
                         stiffness: float = 600.0, damping: float = 40.0, posture=None,
                         posture_stiffness: float = 20.0, posture_damping: float = 1.0,
                         joint_damping: float = 0.2, noise_q: float = 1e-4, noise_x: float = 5e-4,
                         record_period: float = 0.01, settle: float = 0.0, dt: float = 1e-3,
                         random_state=None) -> Demonstration:
    """Simulate one kinesthetic demonstration (see the module docstring).

    Parameters
    ----------
    robot : robots.plant.Robot
    path : callable t -> (3,) or array_like (m, 3)
        The teacher's hand trajectory, or waypoints traversed in ``duration`` (minimum jerk).
        If the callable has a ``velocity`` attribute it is used for the damper.
    duration : float
        Length of the demonstration [s].
    q0 : array_like (n_q,), optional
        Initial configuration (default: IK of the path's start from ``robot.home``).
    frame : str, optional
        The guided frame (default the end effector).
    stiffness, damping : float
        Teacher spring [N/m] and damper [N s/m].
    posture : array_like (n_q,), optional
        Redundancy resolution: the joint posture the null-space spring pulls towards
        (default q0), e.g. a raised or a lowered elbow.
    posture_stiffness, posture_damping : float
        Null-space spring [N m/rad] and damper [N m s/rad].
    joint_damping : float
        Extra joint damping of the compliant controller [N m s/rad].
    noise_q, noise_x : float
        Standard deviations of the encoder [rad] and Cartesian [m] noise.
    record_period : float
        Sampling period of the recording [s].
    settle : float
        Extra time after ``duration`` during which the teacher holds the final point.
    dt : float
        Plant and controller step [s].
    random_state : None, int or Generator

    Returns
    -------
    Demonstration
    """
    _check_robot(robot)
    duration = check_positive(duration, "duration")
    for name, val in (("stiffness", stiffness), ("damping", damping), ("record_period", record_period), ("dt", dt)):
        check_positive(val, name)
    for name, val in (("noise_q", noise_q), ("noise_x", noise_x), ("posture_stiffness", posture_stiffness),
                      ("posture_damping", posture_damping), ("joint_damping", joint_damping), ("settle", settle)):
        check_positive(val, name, strict=False)
    for name, period in (("dt", dt), ("record_period", record_period)):
        if (duration + settle) / period > MAX_STEPS:
            raise ValueError(f"(duration + settle) / {name} must be <= {MAX_STEPS} steps, got {(duration + settle) / period:.3g}")
    rng = check_random_state(random_state)
    frame = robot.frame_name(frame)
    if not callable(path) and not isinstance(path, (list, tuple, np.ndarray)):
        raise TypeError(f"path must be a callable t -> (3,) or waypoints (m, 3), got {type(path).__name__}")

    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from robots import ik

    if callable(path):
        path_fn = path
        path_vel = getattr(path, "velocity", None)
        check_array(path_fn(0.0), "path(0)", shape=(3,))
    else:
        path_fn = waypoint_path(path, duration)
        path_vel = path_fn.velocity
    if path_vel is None:
        def path_vel(t, h=1e-4):
            return (np.asarray(path_fn(t + h)) - np.asarray(path_fn(max(t - h, 0.0)))) / (t + h - max(t - h, 0.0))
    n = robot.n_q
    if q0 is None:
        q0 = ik.solve(robot, np.asarray(path_fn(0.0), float), q0=robot.home, frame=frame, random_state=rng)
    q0 = robot.check_q(q0, "q0", check_limits=True)
    posture = q0.copy() if posture is None else robot.check_q(posture, "posture", check_limits=True)

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    instance = robot.add_to_plant(plant)
    plant.Finalize()
    B = plant.MakeActuationMatrix()
    if B.shape != (n, n) or not np.allclose(B, np.eye(n)):
        raise ValueError(f"{robot.name}: the actuators are not in joint order")
    ee_body = plant.GetBodyByName(frame, instance)
    ctrl = builder.AddSystem(_compliant_controller(robot, frame, posture, posture_stiffness, posture_damping, joint_damping))
    teacher = builder.AddSystem(_teacher_system(robot, plant, ee_body, np.zeros(3), frame, path_fn, path_vel,
                                                float(stiffness), float(damping)))
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
    builder.Connect(ctrl.get_output_port(0), plant.get_actuation_input_port())
    builder.Connect(plant.get_state_output_port(), teacher.get_input_port(0))
    builder.Connect(teacher.get_output_port(0), plant.get_applied_spatial_force_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, record_period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q0)
    simulator.Initialize()
    simulator.AdvanceTo(float(duration + settle))
    data = log.FindLog(context)
    t = data.sample_times().copy()
    S = data.data().T.copy()
    q_true, v_true = S[:, :n], S[:, n:]
    X_true = robot.fk(q_true, frame)
    x_true = X_true[:, :3, 3].copy()
    x_path = np.array([path_fn(ti) for ti in t])
    force = np.array([teacher.force(ti, qi, vi) for ti, qi, vi in zip(t, q_true, v_true)])
    q_meas = q_true + noise_q * rng.standard_normal(q_true.shape)
    x_meas = x_true + noise_x * rng.standard_normal(x_true.shape)
    qdot = np.gradient(q_meas, t, axis=0)
    xdot = np.gradient(x_meas, t, axis=0)
    return Demonstration(t=t, q=q_meas, qdot=qdot, x=x_meas, xdot=xdot, q_true=q_true, x_true=x_true,
                         X_true=X_true, x_path=x_path, force=force)


def motor_babbling(robot, n_samples: int, frame: str | None = None, margin: float = 0.0,
                   random_state=None) -> Babbling:
    """Uniform joint sampling within the limits and the reached poses (batched FK).

    Parameters
    ----------
    robot : robots.plant.Robot
    n_samples : int
    frame : str, optional
    margin : float in [0, 0.5)
        Keep this fraction of each joint range away from the limits.
    random_state : None, int or Generator

    Returns
    -------
    Babbling
    """
    _check_robot(robot)
    n_samples = check_int(n_samples, "n_samples", minimum=1, maximum=MAX_SAMPLES)
    if not check_positive(margin, "margin", strict=False) < 0.5:
        raise ValueError(f"margin must be in [0, 0.5), got {margin}")
    frame = robot.frame_name(frame)
    q = robot.random_configurations(int(n_samples), random_state=random_state, margin=margin)
    X = robot.fk(q, frame)
    return Babbling(q=q, X=X, x=X[:, :3, 3].copy())
