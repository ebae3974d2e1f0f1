"""Learned redundancy resolution on the KUKA LWR 4+ (report Sec. 2.1, Fig. 10; Nordmann et al. 2012).

A user teaches, by guiding the arm, postures that keep the elbow away from a permanent obstacle;
a learner maps task-space positions to joint postures, x → q, and the motion controller uses it
as its open-loop redundancy resolution. The scene, the teacher's elbow policy, Drake's clearance
queries and the test paths are in :mod:`robots.redundancy_scene`.

Exploration (:func:`explore`)
-----------------------------
The arm starts in the teacher's posture q_init at the first point of the session (the move
there in gravity compensation is not simulated). The robot runs a Cartesian impedance
controller with gravity compensation, soft in translation for easy interaction and stiff in
rotation (it holds ``scene.orientation``):

    τ = g(q) + J_vᵀ (K_t (x_s − x) − D_t ẋ) + J_ωᵀ (K_r e_R − D_r ω) − D_j q̇,

whose set point x_s follows the end effector with the time constant ``setpoint_lag`` (the arm
stays where it is released). The simulated teacher acts through two spring–dampers, applied as
``ExternallyAppliedSpatialForce`` on the Drake plant (1 kHz, discrete): the hand on the flange
pulls it along a random smooth path through the taught box, F = K_h (p(t) − x) + D_h (ṗ(t) − ẋ),
and the other hand on the elbow pulls it towards the teacher's elbow point
(:meth:`~robots.redundancy_scene.RedundancyScene.elbow_target`) of the current wrist,
F_e = K_e (e*(w) − e) − D_e ė. The recording (x_cur, q_cur) is at the control rate, with
encoder and Cartesian noise. One session per taught box.

Execution (:func:`execute`), Fig. 10's three loops
--------------------------------------------------
1. open loop: the learner maps the desired path x_des(t) to q_des(t) (computed for the whole
   path at once — it does not depend on the robot's state);
2. Cartesian position loop (1 kHz): Δq̇ = K_c J_v⁺(q) (x_des − fk(q)) with the damped pseudo-
   inverse of the position Jacobian — an integrating correction in the range of J_v⁺, which
   leaves the taught posture's null-space component alone; q_cmd = q_des + Δq;
3. the LWR's joint impedance loop in the Drake plant (1 kHz):
   τ = K_q (q_cmd − q) + D_q (q̇_des − q̇) + g(q).

The baselines feed the same loops (:func:`dls_reference`): the q_des of damped-least-squares
differential IK along the path with the library's default posture task (towards
``robot.home``), or with an explicit, hand-modelled obstacle term in the null space (repulsion
of elbow, forearm and wrist points from the obstacle box: the explicit modelling the taught
resolution avoids).

Bad input: paths with NaN or of the wrong shape raise ``ValueError`` naming the argument; a
path that leaves the reachable sphere of the wrist (x_des farther from the shoulder than the
stretched arm) raises ``ValueError`` naming ``x_des`` (:func:`check_path`); learned postures
are clipped to the joint limits (a documented saturation).

The module is longer than ~500 lines because it holds both Drake diagrams of the experiment
(the exploration and the three loops) with the baselines that feed the same loops; about a third
of it is docstrings.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_positive, check_random_state
from robots.redundancy_scene import ELBOW, FLANGE, WRIST, RedundancyScene, arm_geometry, teacher_posture

__all__ = ["Exploration", "Execution", "explore", "execute", "check_path", "learned_reference", "dls_reference",
           "make_learner", "LEARNERS"]

#: the learners compared (names as in the benchmark's JSON)
LEARNERS = ("reservoir", "elm", "mlp")


@dataclass
class Exploration:
    """The recording of the exploration phase (all sessions, concatenated).

    Attributes
    ----------
    t : ndarray (n,)
        Time within its session [s].
    session : ndarray (n,) int
    x, q : ndarray (n, 3), (n, n_q)
        Measured end-effector positions and joint positions (with sensor noise).
    x_true, q_true : ndarray (n, 3), (n, n_q)
    elbow_error : ndarray (n,)
        Distance of the elbow from the teacher's elbow point [m] (for the record; not learned).
    sim_seconds, wall_seconds : float
    """

    t: np.ndarray
    session: np.ndarray
    x: np.ndarray
    q: np.ndarray
    x_true: np.ndarray
    q_true: np.ndarray
    elbow_error: np.ndarray
    sim_seconds: float
    wall_seconds: float


@dataclass
class Execution:
    """One executed path.

    Attributes
    ----------
    t : ndarray (k,)
    x_des, x : ndarray (k, 3)
        Desired and reached end-effector positions.
    q_des, q : ndarray (k, n_q)
        Open-loop reference and measured joint positions.
    err_open, err_closed : ndarray (k,)
        ‖x_des − fk(q_des)‖ and ‖x_des − x‖ [m].
    """

    t: np.ndarray
    x_des: np.ndarray
    x: np.ndarray
    q_des: np.ndarray
    q: np.ndarray
    err_open: np.ndarray
    err_closed: np.ndarray


def _check_robot_scene(robot, scene):
    arm_geometry(robot)  # checks the robot
    if not isinstance(scene, RedundancyScene):
        raise TypeError(f"scene must be a RedundancyScene, got {type(scene).__name__}")


def _random_path(rng, box, duration, knot_period):
    from scipy.interpolate import CubicSpline

    lo, hi = box
    n = max(int(np.ceil(duration / knot_period)) + 1, 2)
    K = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(n, 3))
    spline = CubicSpline(np.linspace(0.0, duration, n), K, bc_type="clamped")
    d1 = spline.derivative()
    def path(t):
        return np.clip(spline(min(t, duration)), lo, hi)

    def velocity(t):
        return d1(t) if t < duration else np.zeros(3)

    return path, velocity, K[0]


def _exploration_diagram(robot, scene, geo, path, path_vel, duration, x0, dt, K_t, D_t, K_r, D_r, D_j, lag, K_h, D_h, K_e, D_e):
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
    from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LogVectorOutput

    from robots.ik import rotation_error

    n = robot.n_q
    kin_ee = robot.kinematics_function(FLANGE, spatial=True)
    kin_el = robot.kinematics_function(ELBOW)
    kin_wr = robot.kinematics_function(WRIST)
    R0 = scene.orientation
    # the teacher's hand path on the control grid (the spline once, not per step)
    T = np.arange(0.0, duration + 1.5 * dt, dt)
    P = np.array([path(ti) for ti in T])
    V = np.array([path_vel(ti) for ti in T])
    k_last = len(T) - 1
    s0, L1, L2 = geo["shoulder"].tolist(), geo["upper_arm"], geo["forearm"]
    d = scene.elbow_direction.tolist()

    def elbow_one(w):
        """scene.elbow_target for one wrist point, on Python floats (the 1 kHz path; same formula)."""
        vx, vy, vz = w[0] - s0[0], w[1] - s0[1], w[2] - s0[2]
        n0 = math.sqrt(vx * vx + vy * vy + vz * vz)
        dist = min(max(n0, abs(L1 - L2) + 1e-6), L1 + L2 - 1e-6)
        ux, uy, uz = vx / max(n0, 1e-12), vy / max(n0, 1e-12), vz / max(n0, 1e-12)
        a = (L1 * L1 - L2 * L2 + dist * dist) / (2 * dist)
        r = math.sqrt(max(L1 * L1 - a * a, 0.0))
        du = d[0] * ux + d[1] * uy + d[2] * uz
        px, py, pz = d[0] - du * ux, d[1] - du * uy, d[2] - du * uz
        pn = max(math.sqrt(px * px + py * py + pz * pz), 1e-12)
        return np.array([s0[0] + a * ux + r * px / pn, s0[1] + a * uy + r * py / pn, s0[2] + a * uz + r * pz / pn])

    class CartesianImpedance(LeafSystem):
        """Gravity compensation + Cartesian impedance; discrete state: the set point x_s (3,)."""

        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareDiscreteState(np.asarray(x0, float))
            self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
            self.DeclareVectorOutputPort("tau", BasicVector(n), self._calc)

        def _update(self, context, state):
            s = self.state_in.Eval(context)
            _, X = kin_ee(s[:n])
            xs = context.get_discrete_state(0).get_value()
            state.get_mutable_vector(0).SetFromVector(xs + (dt / lag) * (X[:3, 3] - xs))

        def _calc(self, context, output):
            s = self.state_in.Eval(context)
            q, v = s[:n], s[n:]
            J, X = kin_ee(q)
            xs = context.get_discrete_state(0).get_value()
            tw = J @ v
            F = np.concatenate([K_r * rotation_error(R0, X[:3, :3]) - D_r * tw[:3], K_t * (xs - X[:3, 3]) - D_t * tw[3:]])
            output.SetFromVector(robot.gravity_torques_one(q) + J.T @ F - D_j * v)

    class Teacher(LeafSystem):
        """The teacher's two hands: on the flange (along the path) and on the elbow (to e*(w))."""

        def __init__(self, bodies):
            super().__init__()
            self.bodies = bodies
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareAbstractOutputPort("forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                           self._calc)

        def forces(self, t, q, v):
            i = min(max(int(round(t / dt)), 0), k_last)
            Jv, x = kin_ee(q)
            xd = Jv[3:] @ v
            F_h = K_h * (P[i] - x[:3, 3]) + D_h * (V[i] - xd)
            Je, e = kin_el(q)
            _, w = kin_wr(q)
            target = elbow_one(w)
            F_e = K_e * (target - e) - D_e * (Je @ v)
            return F_h, F_e

        def _calc(self, context, output):
            s = self.state_in.Eval(context)
            F_h, F_e = self.forces(context.get_time(), s[:n], s[n:])
            out = []
            for body, F in zip(self.bodies, (F_h, F_e)):
                f = ExternallyAppliedSpatialForce()
                f.body_index = body.index()
                f.p_BoBq_B = np.zeros(3)
                f.F_Bq_W = SpatialForce(np.zeros(3), F)
                out.append(f)
            output.set_value(out)

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    plant.SetUseSampledOutputPorts(False)  # as robots.sim: a cheaper step, the same trajectory
    instance = robot.add_to_plant(plant)
    plant.Finalize()
    ctrl = builder.AddSystem(CartesianImpedance())
    teacher = builder.AddSystem(Teacher([plant.GetBodyByName(FLANGE, instance), plant.GetBodyByName(ELBOW, instance)]))
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
    builder.Connect(ctrl.get_output_port(0), plant.get_actuation_input_port())
    builder.Connect(plant.get_state_output_port(), teacher.get_input_port(0))
    builder.Connect(teacher.get_output_port(0), plant.get_applied_spatial_force_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, dt)
    return builder.Build(), plant, log, teacher


def explore(robot, scene: RedundancyScene, duration: float = 180.0, dt: float = 1e-3, knot_period: float = 1.5,
            stiffness: float = 100.0, damping: float = 30.0, rot_stiffness: float = 150.0, rot_damping: float = 8.0,
            joint_damping: float = 0.5, setpoint_lag: float = 0.3, hand_stiffness: float = 400.0,
            hand_damping: float = 30.0, elbow_stiffness: float = 300.0, elbow_damping: float = 20.0,
            noise_q: float = 1e-4, noise_x: float = 5e-4, random_state=None) -> Exploration:
    """Simulate the exploration phase: one teaching session per taught box (module docstring).

    Parameters
    ----------
    robot : robots.plant.Robot
        The ``kuka_lwr4``.
    scene : RedundancyScene
    duration : float
        Total simulated teaching time [s], split evenly over the taught boxes.
    dt : float
        Plant and control period [s]; the recording is at this rate.
    knot_period : float
        The teacher's path passes a new random point of the box every ``knot_period`` seconds.
    stiffness, damping : float
        Translational Cartesian impedance [N/m, N s/m] (soft: easy interaction).
    rot_stiffness, rot_damping : float
        Rotational impedance [N m/rad, N m s/rad] holding ``scene.orientation``.
    joint_damping : float
        [N m s/rad]
    setpoint_lag : float
        Time constant [s] of the set point following the end effector.
    hand_stiffness, hand_damping, elbow_stiffness, elbow_damping : float
        The teacher's grips on the flange and on the elbow [N/m, N s/m].
    noise_q, noise_x : float
        Encoder [rad] and Cartesian [m] noise deviations.
    random_state : None, int or Generator

    Returns
    -------
    Exploration
    """
    _check_robot_scene(robot, scene)
    duration = check_positive(duration, "duration")
    dt = check_positive(dt, "dt")
    if duration / dt > 1e8:
        raise ValueError(f"duration / dt must be <= 1e8 steps, got {duration / dt:.3g}")
    gains = dict(stiffness=stiffness, damping=damping, rot_stiffness=rot_stiffness, rot_damping=rot_damping,
                 joint_damping=joint_damping, setpoint_lag=setpoint_lag, hand_stiffness=hand_stiffness,
                 hand_damping=hand_damping, elbow_stiffness=elbow_stiffness, elbow_damping=elbow_damping,
                 knot_period=knot_period)
    g = {k: check_positive(v, k) for k, v in gains.items()}
    noise_q, noise_x = check_positive(noise_q, "noise_q", strict=False), check_positive(noise_x, "noise_x", strict=False)
    rng = check_random_state(random_state)
    from pydrake.systems.analysis import Simulator

    geo = arm_geometry(robot)
    n = robot.n_q
    per = duration / len(scene.taught)
    parts = []
    start = time.perf_counter()
    for k, box in enumerate(scene.taught):
        path, path_vel, x0 = _random_path(rng, box, per, g["knot_period"])
        q_init, err = teacher_posture(robot, scene, x0[None])
        diagram, plant, log, teacher = _exploration_diagram(
            robot, scene, geo, path, path_vel, per, x0, dt, g["stiffness"], g["damping"], g["rot_stiffness"], g["rot_damping"],
            g["joint_damping"], g["setpoint_lag"], g["hand_stiffness"], g["hand_damping"], g["elbow_stiffness"],
            g["elbow_damping"])
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q_init[0])
        sim.Initialize()
        sim.AdvanceTo(per)
        data = log.FindLog(ctx)
        S = data.data().T
        q_true = S[:, :n].copy()
        t = data.sample_times().copy()
        x_true = robot.fk(q_true, FLANGE)[:, :3, 3]
        W = robot.fk(q_true, WRIST)[:, :3, 3]
        E = robot.fk(q_true, ELBOW)[:, :3, 3]
        elbow_err = np.linalg.norm(scene.elbow_target(W, geo) - E, axis=1)
        parts.append((t, np.full(len(t), k), x_true, q_true, elbow_err))
    wall = time.perf_counter() - start
    t, session, x_true, q_true, elbow_err = (np.concatenate(a) for a in zip(*parts))
    return Exploration(t=t, session=session, x=x_true + noise_x * rng.standard_normal(x_true.shape),
                       q=q_true + noise_q * rng.standard_normal(q_true.shape), x_true=x_true, q_true=q_true,
                       elbow_error=elbow_err, sim_seconds=float(duration), wall_seconds=wall)


def make_learner(name: str, random_state=None):
    """A learner x → q by name: ``"reservoir"``, ``"elm"`` or ``"mlp"``.

    * ``"reservoir"`` — :class:`probmp.regression.StaticReservoir` (50 logistic units, 3
      settling steps) with batch intrinsic plasticity (one pass) and the GCV ridge readout: the
      static reservoir of Neumann, Emmerich & Steil, of the same group as the report's
      experiment. A static map suffices because the taught resolution is a function of the
      position alone; the associative reservoir of Reinhart & Steil (2009) would add the inverse
      direction q → x and a recurrent settling at run time, neither needed here;
    * ``"elm"`` — :class:`probmp.regression.ELM`, 100 tanh units, GCV ridge;
    * ``"mlp"`` — scikit-learn's ``MLPRegressor`` (100 tanh units, Adam, 500 epochs) on
      standardised inputs.

    The sizes were chosen on the held-out error of a 90 s exploration of the default scene.

    Parameters
    ----------
    name : str
    random_state : None or int

    Returns
    -------
    estimator with ``fit(X (n, 3), Q (n, n_q))`` and ``predict``.
    """
    if name == "reservoir":
        from probmp.regression import StaticReservoir

        return StaticReservoir(n_hidden=50, activation="logistic", n_steps=3, ip="batch", ip_epochs=1,
                               random_state=random_state)
    if name == "elm":
        from probmp.regression import ELM

        return ELM(n_hidden=100, random_state=random_state)
    if name == "mlp":
        from sklearn.neural_network import MLPRegressor
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        return make_pipeline(StandardScaler(), MLPRegressor(hidden_layer_sizes=(100,), activation="tanh", max_iter=500,
                                                            random_state=random_state))
    raise ValueError(f"name must be one of {LEARNERS}, got {name!r}")


def check_path(robot, x_des, name: str = "x_des") -> np.ndarray:
    """Validate a task-space path (k, 3): finite, within the reach of the stretched arm.

    Parameters
    ----------
    robot : robots.plant.Robot
    x_des : array_like (k, 3)
    name : str

    Returns
    -------
    ndarray (k, 3)

    Raises
    ------
    ValueError
        Naming ``name``: wrong shape, NaN/inf, or a point farther from the shoulder than the
        upper arm, forearm and flange together (not reachable).
    """
    geo = arm_geometry(robot)
    X = check_array(x_des, name, ndim=2, min_rows=2)
    if X.shape[1] != 3:
        raise ValueError(f"{name} must have shape (k, 3), got {X.shape}")
    reach = geo["upper_arm"] + geo["forearm"] + geo["flange_offset"]
    far = np.linalg.norm(X - geo["shoulder"], axis=1)
    if np.any(far > reach):
        raise ValueError(f"{name} leaves the reachable space: a point is {far.max():.3f} m from the shoulder "
                         f"(the stretched arm reaches {reach:.3f} m)")
    return X


def learned_reference(robot, model, x_des) -> np.ndarray:
    """The open-loop redundancy resolution q_des = model(x_des), clipped to the joint limits.

    Parameters
    ----------
    robot : robots.plant.Robot
    model : fitted learner (:func:`make_learner`)
    x_des : array_like (k, 3)

    Returns
    -------
    ndarray (k, n_q)
    """
    X = check_path(robot, x_des)
    Q = np.asarray(model.predict(X), float).reshape(len(X), -1)
    if Q.shape[1] != robot.n_q:
        raise ValueError(f"model must predict {robot.n_q} joint positions, got {Q.shape[1]}")
    return np.clip(Q, robot.lower, robot.upper)


def _box_repulsion(P, box, radius, influence):
    """Unit directions away from the box (m, 3) and the activations (influence − d + r)/influence ∈ [0, 1].

    Outside the box d is the distance to it and the direction points from its nearest point;
    inside, the direction is the normal of the nearest face (d ≤ 0, the activation saturates at 1).
    """
    c = np.clip(P, box[0], box[1])
    v = P - c
    d = np.linalg.norm(v, axis=1)
    u = v / np.maximum(d, 1e-12)[:, None]
    inside = d < 1e-12
    if np.any(inside):
        gaps = np.concatenate([P[inside] - box[0], box[1] - P[inside]], axis=1)  # (k, 6)
        face = np.argmin(gaps, axis=1)
        normal = np.zeros((len(face), 3))
        normal[np.arange(len(face)), face % 3] = np.where(face < 3, -1.0, 1.0)
        u[inside] = normal
        d[inside] = -gaps[np.arange(len(face)), face]
    return u, np.clip((influence - d + radius) / influence, 0.0, 1.0)


def dls_reference(robot, t, x_des, scene: RedundancyScene | None = None, null_gain: float = 2.0, gain: float = 20.0,
                  obstacle_gain: float = 30.0, influence: float = 0.2, settle: float = 3.0) -> np.ndarray:
    """The baselines' q_des: DLS differential IK along the path, default posture task (+ obstacle term).

    q̇ = J_v⁺ (ẋ_des + gain (x_des − fk(q))) + N(null_gain (home − q) + Σ_p J_pᵀ k_o a_p u_p),
    integrated on the path's time grid from the IK solution at x_des(0) (position only, from
    ``robot.home``). With ``scene`` the hand-modelled obstacle term acts: for the elbow, the
    forearm's midpoint and the wrist, u_p the unit vector away from the obstacle box, a_p =
    max(0, (influence − d_p − r_p)/influence) with d_p the distance to the box and r_p the
    link's radius (6 cm), k_o = ``obstacle_gain``; before the path starts, ``settle`` seconds at
    x_des(0) let that term move the elbow away.

    Parameters
    ----------
    robot : robots.plant.Robot
    t : array_like (k,)
        Increasing times [s].
    x_des : array_like (k, 3)
    scene : RedundancyScene, optional
        Enables the explicit obstacle term.
    null_gain, gain, obstacle_gain, influence, settle : float

    Returns
    -------
    ndarray (k, n_q)
    """
    from robots import ik

    X = check_path(robot, x_des)
    t = check_array(t, "t", shape=(len(X),))
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be increasing")
    for name, v in (("null_gain", null_gain), ("gain", gain), ("obstacle_gain", obstacle_gain), ("influence", influence),
                    ("settle", settle)):
        check_positive(v, name, strict=name not in ("null_gain", "obstacle_gain", "settle"))
    if scene is not None and not isinstance(scene, RedundancyScene):
        raise TypeError(f"scene must be a RedundancyScene or None, got {type(scene).__name__}")
    kin = robot.kinematics_function(FLANGE)
    kin_el, kin_wr = robot.kinematics_function(ELBOW), robot.kinematics_function(WRIST)
    home = robot.home
    box = None if scene is None else scene.obstacle_box
    radius = 0.06
    q = ik.solve(robot, X[0], q0=home, orientation=False)

    def null_vector(q):
        v = null_gain * (home - q)
        if box is not None:
            Je, e = kin_el(q)
            Jw, w = kin_wr(q)
            P = np.stack([e, 0.5 * (e + w), w])
            Js = (Je, 0.5 * (Je + Jw), Jw)
            u, a = _box_repulsion(P, box, radius, influence)
            for Jp, up, ap in zip(Js, u, a):
                if ap > 0:
                    v = v + obstacle_gain * ap * (Jp.T @ up)
        return v

    def step(q, x, xd, h):
        J, p = kin(q)
        qd = ik.damped_pinv_solve(J, xd + gain * (x - p), null_vector=null_vector(q))
        ratio = np.max(np.abs(qd) / robot.velocity_limits)
        if ratio > 1.0:
            qd = qd / ratio
        return np.clip(q + h * qd, robot.lower, robot.upper)

    h0 = float(t[1] - t[0])
    if box is not None:
        for _ in range(int(settle / h0)):
            q = step(q, X[0], np.zeros(3), h0)
    Q = np.empty((len(X), robot.n_q))
    Q[0] = q
    Xd = np.gradient(X, t, axis=0)
    for i in range(1, len(X)):
        q = step(q, X[i], Xd[i], float(t[i] - t[i - 1]))
        Q[i] = q
    return Q


def _execution_diagram(robot, t0, h, X, Qd, Qdd, dq0, dt, K_c, K_q, D_q):
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import LogVectorOutput

    from robots.ik import damped_solve_xyz

    n = robot.n_q
    kin = robot.kinematics_function(FLANGE)
    k_last = len(X) - 1

    def at(A, tc):
        """A (k, d) linearly interpolated at the time tc (held at the ends)."""
        u = (tc - t0) / h
        if u <= 0.0:
            return A[0]
        if u >= k_last:
            return A[k_last]
        i = int(u)
        w = u - i
        return A[i] + w * (A[i + 1] - A[i])

    class ThreeLoops(LeafSystem):
        """Cartesian integrating correction Δq (discrete state) + joint impedance with gravity."""

        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareDiscreteState(np.asarray(dq0, float))
            self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._update)
            self.DeclareVectorOutputPort("tau", BasicVector(n), self._calc)

        def _update(self, context, state):
            q = self.state_in.Eval(context)[:n]
            J, p = kin(q)
            ex, ey, ez = (at(X, context.get_time()) - p).tolist()
            dq = context.get_discrete_state(0).get_value()
            state.get_mutable_vector(0).SetFromVector(dq + (dt * K_c) * damped_solve_xyz(J, ex, ey, ez))

        def _calc(self, context, output):
            s = self.state_in.Eval(context)
            q, v = s[:n], s[n:]
            tc = context.get_time()
            q_cmd = at(Qd, tc) + context.get_discrete_state(0).get_value()
            output.SetFromVector(K_q * (q_cmd - q) + D_q * (at(Qdd, tc) - v) + robot.gravity_torques_one(q))

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    plant.SetUseSampledOutputPorts(False)
    robot.add_to_plant(plant)
    plant.Finalize()
    ctrl = builder.AddSystem(ThreeLoops())
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
    builder.Connect(ctrl.get_output_port(0), plant.get_actuation_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, h)
    return builder.Build(), plant, log


def execute(robot, t, x_des, q_des, dt: float = 1e-3, cartesian_gain: float = 30.0, joint_stiffness=None,
            joint_damping=None) -> Execution:
    """Run the three loops of Fig. 10 in the Drake plant along one path (module docstring).

    The arm starts at rest at q_des(0) plus the Cartesian loop's converged correction at x_des(0)
    (the arm at the start of the path).

    Parameters
    ----------
    robot : robots.plant.Robot
    t : array_like (k,)
        Equally spaced times [s] of the path's samples (the logging period; the loops
        interpolate the path linearly between them).
    x_des : array_like (k, 3)
    q_des : array_like (k, n_q)
        The open-loop reference (learned or a baseline's).
    dt : float
        Plant and control period [s].
    cartesian_gain : float
        K_c [1/s] of the integrating Cartesian loop.
    joint_stiffness, joint_damping : array_like (n_q,), optional
        K_q [N m/rad], D_q [N m s/rad] (default 2000, 60 for the first four joints, 600, 20 for
        the wrist).

    Returns
    -------
    Execution
    """
    from pydrake.systems.analysis import Simulator

    from robots.ik import damped_solve_xyz

    X = check_path(robot, x_des)
    t = check_array(t, "t", shape=(len(X),))
    h = float(t[1] - t[0])
    if h <= 0 or not np.allclose(np.diff(t), h, rtol=1e-6, atol=1e-12):
        raise ValueError("t must be equally spaced and increasing")
    Qd = robot.check_q(q_des, "q_des")
    if Qd.shape != (len(X), robot.n_q):
        raise ValueError(f"q_des must have shape ({len(X)}, {robot.n_q}), got {Qd.shape}")
    dt = check_positive(dt, "dt")
    K_c = check_positive(cartesian_gain, "cartesian_gain")
    K_q = (np.array([2000.0] * 4 + [600.0] * 3) if joint_stiffness is None
           else check_array(joint_stiffness, "joint_stiffness", shape=(robot.n_q,), positive=True))
    D_q = (np.array([60.0] * 4 + [20.0] * 3) if joint_damping is None
           else check_array(joint_damping, "joint_damping", shape=(robot.n_q,), positive=True))
    Qdd = np.gradient(Qd, t, axis=0)
    kin = robot.kinematics_function(FLANGE)
    dq0 = np.zeros(robot.n_q)
    for _ in range(50):  # converge the Cartesian correction at the start point
        J, p = kin(Qd[0] + dq0)
        e = X[0] - p
        if np.linalg.norm(e) < 1e-7:
            break
        dq0 = dq0 + damped_solve_xyz(J, *e.tolist())
    diagram, plant, log = _execution_diagram(robot, float(t[0]), h, X, Qd, Qdd, dq0, dt, K_c, K_q, D_q)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), np.clip(Qd[0] + dq0, robot.lower, robot.upper))
    sim.get_mutable_context().SetTime(float(t[0]))
    sim.Initialize()
    sim.AdvanceTo(float(t[-1]) + 1e-9)
    data = log.FindLog(ctx)
    S = data.data().T
    q = S[: len(X), : robot.n_q].copy()
    k = len(q)
    x = robot.fk(q, FLANGE)[:, :3, 3]
    x_open = robot.fk(Qd, FLANGE)[:, :3, 3]
    return Execution(t=t[:k], x_des=X[:k], x=x, q_des=Qd[:k], q=q, err_open=np.linalg.norm(X - x_open, axis=1)[:k],
                     err_closed=np.linalg.norm(X[:k] - x, axis=1))
