"""Closed-loop simulation on Drake's ``Simulator`` at 1 kHz: DS -> DLS IK -> inverse dynamics -> plant.

>>> import robots, robots.sim
>>> robot = robots.load("barrett_wam")
>>> x_star = robot.fk(robot.home)[:3, 3] + [0.1, 0.0, -0.1]
>>> ds = robots.sim.linear_ds(x_star, gain=3.0)          # ξ̇ = −3 (ξ − ξ*)
>>> res = robots.sim.simulate(robot, ds, duration=2.0)
>>> res.x[-1]                                            # end-effector position (3,)

Loop (all at ``dt`` = 1 ms by default):

1. a discrete Python system reads the measured joint state (q, q̇) of the plant, computes the
   end-effector position ξ = fk(q) and the task velocity ξ̇ = f(ξ) of the dynamical system
   (optionally an angular velocity for the orientation), maps it to joint velocities with
   damped least squares (as :func:`robots.ik.dls_velocity`; kinematics and damped step are the
   compiled kernels of :mod:`robots.chain` on the chain read once from the plant, with an optional null-space
   posture task, velocity limits by uniform scaling; joint-limit aware: a joint that the step would
   push past its limit leaves the step, which is solved again on the others, as the IK's clamping
   loop does), and integrates the joint reference q_d ← clip(q_d + dt·q̇_d, limits)
   — two compiled calls per step around the Python callables, the kinematics before the DS and
   everything after it in one (:mod:`robots._sim_kernels`);
2. inverse dynamics (kp = 400, kd = 40 by default, Drake's ``InverseDynamics`` on the model's own
   continuous plant) turns (q_d, q̇_d) into joint torques τ = M(q)(kp e + kd ė) + C(q, q̇) − τ_g(q):
   the computation of Drake's ``InverseDynamicsController`` with ki = 0 (bit-identical), from
   stateless systems, so that the diagram has no continuous state and the ``Simulator`` runs no
   integrator between the events;
3. the discrete ``MultibodyPlant`` (time step ``dt``, joint damping of the model) integrates.

Timing: the plant steps at t_k = k·dt; the controller's events come half a step later, at
t_k + dt/2, so each reads the state x_{k+1} that the step at t_k has just produced and its output
drives the step at t_{k+1} (the DS and an orientation callable are given the time t_k). This is the
schedule of a controller event at t_k that runs after the plant's step — what Drake does with
its default sampled output ports, where the plant's step is an unrestricted update applied before
the discrete ones — with live output ports, whose step is much cheaper (no per-step copy of the
whole state and no sampling of contact results and reaction forces); the trajectories are the
same bit for bit.

Stepping: :func:`simulate` runs that schedule by its own loop (``stepping="loop"``, :func:`_step_loop`):
per step the diagram's forced discrete update (the plant's step, the inverse dynamics on the way),
the controller's update in Python on views of the new state, and the state logged into an array —
the trajectory and the sample times of ``Simulator.AdvanceTo`` with the controller's periodic event
and the ``VectorLogSink`` (``stepping="simulator"``, kept as its reference) bit for bit. The
``Simulator`` handles two event times per millisecond (the plant's and the controller's, half a step
apart) and calls the Python event through its trampoline: measured (loaded machine, CPU per simulated
second of a zero-DS catch loop, welded iCub / LWR) 0.100 → 0.082 s and 0.077 → 0.057 s. Measured, not
used: ``Simulator.AdvanceTo`` once per step with the desired state as a fixed input (0.083 s for the
iCub's plant and inverse dynamics against 0.074 s by forced updates, 0.060 s in one ``AdvanceTo``); the
forced update alone costs what the ``Simulator`` costs (61.5 µs a step with ``SetTime``, 58.8 µs
without, which the loop skips unless an external force reads the time). On the iCub's catches the plant
and the inverse dynamics cost ≈ 27 µs a step more with the arm moving than at rest (Drake's side,
the same numbers either way; benchmarks/catch_timing.py counts it in ``rest``).

An optional external wrench — a perturbation or a human pushing — acts on a body through
``ExternallyAppliedSpatialForce``: ``external_force(t, q, v) -> (6,)`` gives [torque; force] in
the world frame at the body's origin. The state is logged by Drake's ``VectorLogSink``; the
end-effector poses are recomputed from the logged q with the compiled batched kinematics.

``ds`` is any callable mapping positions (n, 3) to velocities (n, 3) — e.g. a fitted SEDS or
GMR model's ``predict`` — or, with ``time_varying=True``, ``ds(t, x)``.
:func:`timed_rotation_velocity` is a timed orientation DS for the ``orientation`` callable (the
catching loop's).

Welded joints: ``simulate(..., locked="still")`` simulates the model with the joints that do not move
the controlled frame welded at ``q0`` (:meth:`robots.plant.Robot.locked`; the iCub's head and left arm
when it reaches with the right hand), its result in the whole robot's joints.

The module is one concept, the closed loop on Drake's Simulator (its controller, the inverse dynamics,
the diagram, its reuse and the welded model); it is longer than 500 lines because of the numpydoc and
the comments on the 1 kHz path.

Reuse: :func:`simulate` keeps the built diagram and its ``Simulator`` (up to four, by their build
arguments) and runs the next call with the same robot and arguments on them, its time, states and
log reset and the two callables replaced — the same trajectory bit for bit, without the 10 ms of
building the iCub's diagram (the catching benchmark simulates hundreds of 1 s catches).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_float, check_positive

__all__ = ["SimResult", "simulate", "linear_ds", "build_diagram", "add_inverse_dynamics", "timed_rotation_velocity",
           "still_joints"]


def _integrate_and_clip_reference(qdot, lower, upper, dt, q_d):
    """Numpy reference of :func:`robots._sim_kernels.integrate_and_clip`: the new ``(q_d, q̇_d)`` (n,) each."""
    q_new = np.clip(q_d + dt * qdot, lower, upper)
    return q_new, (q_new - q_d) / dt


def _joint_reference_step_reference(J6, w, vx, vy, vz, orientation, lambda_max, epsilon, null_gain, posture, q,
                                    use_nv, inv_vlim, lower, upper, dt, xv):
    """Reference of :func:`robots._sim_kernels.joint_reference_step`: the same update of
    ``xv = [q_d, q̇_d]`` (2 n,) in place, as separate calls — the task and null-space vectors in
    numpy, the compiled joint-limit-aware damped step (:func:`robots._chain_kernels.limit_aware_velocity`,
    whose numpy reference is :func:`robots.ik_reference.limit_aware_velocity_reference`) and
    :func:`robots._sim_kernels.integrate_and_clip` (whose numpy reference is
    :func:`_integrate_and_clip_reference`)."""
    from robots._chain_kernels import limit_aware_velocity
    from robots._sim_kernels import integrate_and_clip

    e = np.concatenate([w, [vx, vy, vz]]) if orientation else np.array((vx, vy, vz))
    nv = null_gain * (posture - q) if use_nv else q
    qdot = limit_aware_velocity(J6, e, orientation, xv[:len(q)], lower, upper, dt, lambda_max, epsilon, nv, use_nv,
                                inv_vlim, True)
    integrate_and_clip(qdot, lower, upper, dt, xv)

logger = logging.getLogger(__name__)


@dataclass
class SimResult:
    """Logged trajectory of :func:`simulate`.

    Attributes
    ----------
    t : ndarray (n,)
    q, v : ndarray (n, n_q)
        Joint positions and velocities.
    X : ndarray (n, 4, 4)
        Pose of the controlled frame.
    x : ndarray (n, 3)
        Its position.
    xdot : ndarray (n, 3)
        Its linear velocity J_v(q) q̇.
    wall_time : float
        Seconds spent in the steps (:func:`simulate`'s loop or ``Simulator.AdvanceTo``).
    real_time_factor : float
        Simulated seconds per wall-clock second.
    cpu_time : float
        CPU seconds of this process in the steps (insensitive to other processes' load).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    X: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    wall_time: float
    real_time_factor: float
    cpu_time: float = float("nan")

    def __post_init__(self):
        self.t = check_array(self.t, "t", ndim=1, min_rows=0)
        n = len(self.t)
        for name in ("q", "v", "x", "xdot"):
            arr = check_array(getattr(self, name), name, ndim=2, min_rows=0)
            if len(arr) != n:
                raise ValueError(f"{name} must have one row per time in t ({n}), got {arr.shape}")
            setattr(self, name, arr)
        self.X = check_array(self.X, "X", shape=(n, 4, 4), min_rows=0)


def linear_ds(target, gain: float = 3.0):
    """The linear DS ξ̇ = −gain (ξ − ξ*): a callable on (n, 3) positions.

    Parameters
    ----------
    target : array_like (3,)
    gain : float

    Returns
    -------
    callable
        ``f(x)`` with x (n, 3) -> ξ̇ (n, 3).
    """
    target = check_array(target, "target", shape=(3,)).copy()
    gain = check_positive(gain, "gain")

    def f(x):
        return -gain * (np.asarray(x, float) - target)

    return f


_KERNEL: dict = {}   # the compiled kernel of timed_rotation_velocity, once imported


def _timed_rotation_velocity_reference(R_target, X, time_left, exponent, tau_min, max_omega):
    """Numpy reference of :func:`robots._sim_kernels.timed_rotation_velocity`: ω (3,)."""
    from robots.ik import rotation_error

    w = exponent * rotation_error(R_target, X[:3, :3], check=False) / max(time_left, tau_min)
    n = float(np.linalg.norm(w))
    return w * (max_omega / n) if n > max_omega else w


def timed_rotation_velocity(R_target, X, time_left: float, exponent: float, tau_min: float, max_omega: float,
                            check: bool = True, compiled: bool = True) -> np.ndarray:
    """A timed linear DS on the rotation group: the angular velocity that turns R to R_target by T.

    ω = c log(R_target Rᵀ) / max(τ, τ_min) with τ = T − t the time left (the rotation vector closes at the
    rate c/τ, as the position of :class:`ds.timed.TimedReach`; τ floored at ``tau_min``), its norm
    clipped to ``max_omega`` — an ``orientation`` of :func:`simulate` (the catching loop's,
    :mod:`robots.catching`), in world coordinates.

    Parameters
    ----------
    R_target : ndarray (3, 3)
        The rotation to reach.
    X : ndarray (3, 3) or (4, 4)
        The current rotation, or a pose whose rotation block it is.
    time_left : float
        τ [s] (a past T gives the fastest rate c/τ_min).
    exponent : float
        c > 0.
    tau_min, max_omega : float
        [s], [rad/s], > 0.
    check : bool
        Check the arguments (False: the 1 kHz caller's seam; floats and float arrays assumed).
    compiled : bool
        One compiled call (:func:`robots._sim_kernels.timed_rotation_velocity`); False: its numpy reference
        (:func:`robots.ik.rotation_error` and the gain and the clip in numpy; the same to rounding).

    Returns
    -------
    ndarray (3,)
    """
    if check:
        R_target = check_array(R_target, "R_target", shape=(3, 3))
        X = check_array(X, "X")
        if X.shape not in ((3, 3), (4, 4)):
            raise ValueError(f"X must be a rotation (3, 3) or a pose (4, 4), got shape {X.shape}")
        time_left = check_float(time_left, "time_left")
        exponent, tau_min, max_omega = (check_positive(v, name) for v, name in (
            (exponent, "exponent"), (tau_min, "tau_min"), (max_omega, "max_omega")))
        if not isinstance(compiled, (bool, np.bool_)):
            raise TypeError(f"compiled must be a bool, got {compiled!r}")
    if compiled:
        kernel = _KERNEL.get("rotation")
        if kernel is None:   # (imported on first use: importing robots.sim compiles nothing)
            from robots._sim_kernels import timed_rotation_velocity as kernel

            _KERNEL["rotation"] = kernel
        return kernel(R_target, X, time_left, exponent, tau_min, max_omega)
    return _timed_rotation_velocity_reference(R_target, X, time_left, exponent, tau_min, max_omega)


def _controller_system(robot, ds, frame, dt, q0, posture, null_gain, orientation, orientation_gain,
                       time_varying, lambda_max, max_speed, plant=None, model_instance=None, compiled=True):
    from pydrake.systems.framework import BasicVector, LeafSystem

    from robots.ik import rotation_error

    n = robot.n_q
    inv_vlim = np.ascontiguousarray(1.0 / robot.velocity_limits, dtype=float)
    lo, hi = (np.ascontiguousarray(b, dtype=float) for b in (robot.lower, robot.upper))
    R_hold = robot.fk(q0, frame)[:3, :3] if orientation == "hold" else None
    # frame and shapes were validated once at build time. The kinematics and the damped step are the
    # compiled kernels of robots.chain / robots.ik (robots._chain_kernels) on the chain read once from the
    # robot's plant (robots.chain.chain_for), at the measured q of the input port: no Drake call per step
    # (the same model as the diagram's plant; equal to Drake's kinematics to rounding, see the tests)
    from robots import _chain_kernels as kern
    from robots import _sim_kernels
    from robots.chain import chain_for

    chain_arrays = chain_for(robot, frame).arrays()
    fk_jac = kern.fk_jacobian_one
    step = _sim_kernels.joint_reference_step if compiled else _joint_reference_step_reference
    no_w = np.zeros(3)
    J6, P = np.zeros((6, n)), np.eye(4)
    posture = np.asarray(posture, float)
    use_null = null_gain > 0
    position_only = orientation is None
    hold = orientation == "hold"
    needs_time = time_varying or not (position_only or hold)   # a callable of t: t_k once per event
    asarray, ndarray, float64 = np.asarray, np.ndarray, np.dtype(float)
    # |ξ̇| > max_speed is decided on numpy's dot product, as always; the Python sum of squares (within a
    # few ulps of it) only skips that call when the speed is clearly below the limit
    speed2_below = max_speed**2 * (1.0 - 1e-6) if max_speed > 0 else -math.inf

    sqrt, half_dt = math.sqrt, 0.5 * dt
    fns = [ds, orientation]   # the DS and the orientation callable (replaceable: DsIkController.set_callables)

    class DsIkController(LeafSystem):
        """Discrete DS -> DLS controller: state [q_d, q̇_d], input plant state, output desired state."""

        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            index = self.DeclareDiscreteState(2 * n)
            # half a step after the plant's steps (see the module docstring): it reads the state the
            # plant's step at t_k has just produced, x_{k+1}, and its output drives the step at t_{k+1}
            self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.5 * dt, self._update)
            self.DeclareStateOutputPort("desired_state", index)
            self._eval_state = self.state_in.Eval
            self._bound = (None, None)

        def set_callables(self, ds, orientation):
            """Replace the DS and the orientation callable (of the kinds the diagram was built for: the
            same ``time_varying``, and a callable where a callable was, else the same None or "hold"); a
            diagram reused by :func:`simulate` runs another closed loop this way."""
            if callable(fns[1]) != callable(orientation) or (not callable(orientation) and orientation != fns[1]):
                raise ValueError("orientation must be of the kind the controller was built for")
            fns[0], fns[1] = ds, orientation

        def bind_context(self, root_context):
            """Remember the Simulator's root context this controller runs in (None forgets it).

            The controller's kinematics are the compiled chain's at the measured q either way
            (the trajectory does not depend on the binding); :func:`simulate` binds and unbinds.

            Parameters
            ----------
            root_context : pydrake Context or None
                The root context of the Simulator that runs the diagram; None unbinds.
            """
            if plant is not None and root_context is not None:
                self._bound = (self.GetMyContextFromRoot(root_context), plant.GetMyContextFromRoot(root_context))
            else:
                self._bound = (None, None)

        def _update(self, context, discrete_state):
            # Drake starts a discrete update from a copy of the current discrete state: this view of
            # the one group is [q_d, q̇_d] now and receives the new values
            # t_k = k dt, the time of the plant step this event follows (Drake's periodic event times are
            # offset + k·period, so this is the time an event at offset 0 would see, bit for bit)
            self.step_at(round((context.get_time() - half_dt) / dt) * dt if needs_time else 0.0,
                         self._eval_state(context)[:n], discrete_state.get_mutable_value(0))

        def step_at(self, t_k, q, xv):
            """The controller's update at t_k + dt/2: the new ``xv = [q_d, q̇_d]`` (2 n,), in place, from the
            measured positions ``q`` (n,) after the plant's step at ``t_k`` (the Simulator's event, and
            :func:`simulate`'s own loop of the plant's steps, ``stepping="loop"``)."""
            fk_jac(*chain_arrays, q, J6, P)
            p = P[:3, 3].copy()
            pdot = None
            r = fns[0](t_k, p[None]) if time_varying else fns[0](p[None])
            if r.__class__ is ndarray and r.dtype is float64 and r.shape == (1, 3):
                (x, y, z), = r.tolist()  # the numbers of asarray(r, float).reshape(3), fewer numpy calls
            else:
                pdot = asarray(r, float).reshape(3)
                x, y, z = pdot.tolist()
            if x * x + y * y + z * z > speed2_below:
                if pdot is None:
                    pdot = np.array([x, y, z])
                sp = sqrt(pdot.dot(pdot))
                if sp > max_speed:
                    x, y, z = (pdot * (max_speed / sp)).tolist()
            if position_only:
                w = no_w
            elif hold:
                w = orientation_gain * rotation_error(R_hold, P[:3, :3], check=False)   # (1 kHz)
            else:
                w = fns[1](t_k, P.copy())
                if not (w.__class__ is ndarray and w.dtype is float64 and w.shape == (3,)):
                    w = asarray(w, float).reshape(3)
            # the task vector, the null-space vector null_gain (posture − q), the joint-limit-aware damped
            # step scaled to the velocity limits, q_d <- clip(q_d + dt q̇_d, limits) and q̇_d = Δq_d / dt, in place in the
            # state's memory: one compiled call (robots._sim_kernels; its numpy reference
            # _joint_reference_step_reference gives the same numbers bit for bit)
            step(J6, w, x, y, z, not position_only, lambda_max, 0.05, null_gain, posture, q, use_null,
                 inv_vlim, lo, hi, dt, xv)

    ctrl = DsIkController()
    return ctrl


def _force_system(plant, body, external_force):
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce
    from pydrake.systems.framework import BasicVector, LeafSystem

    n = plant.num_positions()
    index = body.index()

    class ExternalWrench(LeafSystem):
        def __init__(self):
            super().__init__()
            self.state_in = self.DeclareVectorInputPort("plant_state", BasicVector(2 * n))
            self.DeclareAbstractOutputPort("spatial_forces",
                                           lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                           self._calc)

        def _calc(self, context, output):
            x = self.state_in.Eval(context)
            w = np.asarray(external_force(context.get_time(), x[:n], x[n:]), float).reshape(6)
            f = ExternallyAppliedSpatialForce()
            f.body_index = index
            f.p_BoBq_B = np.zeros(3)
            f.F_Bq_W = SpatialForce(w[:3], w[3:])
            output.set_value([f])

    return ExternalWrench()


def add_inverse_dynamics(builder, robot, kp, kd, state_port, desired_port):
    """τ = ID(q, q̇, kp (q_d − q) + kd (q̇_d − q̇)) from Drake systems without continuous state.

    The same arithmetic as Drake's ``InverseDynamicsController(robot.plant, kp, ki=0, kd, False)``
    (its output is bit-identical), without that controller's PID integral state: with
    ki = 0 the integral never reaches the torque, but being continuous state it made the
    ``Simulator`` run an error-controlled integrator between the 1 kHz events.

    Parameters
    ----------
    builder : pydrake DiagramBuilder
    robot : robots.plant.Robot
        Its continuous plant :attr:`~robots.plant.Robot.plant` is the inverse-dynamics model.
    kp, kd : float
        Position [1/s²] and velocity [1/s] gains, the same for every joint.
    state_port : pydrake OutputPort
        The measured state [q, q̇] (2 n_q,).
    desired_port : pydrake OutputPort
        The desired state [q_d, q̇_d] (2 n_q,).

    Returns
    -------
    pydrake OutputPort
        The generalized forces τ (n_q,) (joint torques; the actuators are in joint order).
    """
    from pydrake.systems.controllers import InverseDynamics
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, Gain, MatrixGain

    if not isinstance(builder, DiagramBuilder):
        raise TypeError(f"builder must be a pydrake DiagramBuilder, got {type(builder).__name__}")
    kp = check_positive(kp, "kp", strict=False)
    kd = check_positive(kd, "kd", strict=False)

    n = robot.n_q
    neg = builder.AddSystem(Gain(-1.0, 2 * n))
    err = builder.AddSystem(Adder(2, 2 * n))  # x_d + (−x): exactly x_d − x
    K = np.hstack([np.diag(np.full(n, float(kp))), np.diag(np.full(n, float(kd)))])
    acc = builder.AddSystem(MatrixGain(K))  # v̇_d = kp e_q + kd e_v
    inv = builder.AddSystem(InverseDynamics(robot.plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics))
    builder.Connect(state_port, neg.get_input_port())
    builder.Connect(desired_port, err.get_input_port(0))
    builder.Connect(neg.get_output_port(), err.get_input_port(1))
    builder.Connect(err.get_output_port(), acc.get_input_port())
    builder.Connect(acc.get_output_port(), inv.get_input_port_desired_acceleration())
    builder.Connect(state_port, inv.get_input_port_estimated_state())
    return inv.get_output_port_generalized_force()


def build_diagram(robot, ds, q0=None, frame=None, dt: float = 1e-3, kp: float = 400.0, kd: float | None = None,
                  posture=None, null_gain: float = 0.0, orientation=None, orientation_gain: float = 2.0,
                  external_force=None, force_body: str | None = None, time_varying: bool = False,
                  lambda_max: float = 0.05, max_speed: float = 1.0, log_period: float | None = None,
                  compiled: bool = True):
    """Build the closed-loop diagram (see the module docstring); returns a dict of its parts.

    Parameters
    ----------
    robot, ds, q0, frame, dt, kp, kd, posture, null_gain, orientation, orientation_gain
        As :func:`simulate`.
    external_force, force_body, time_varying, lambda_max, max_speed, log_period, compiled
        As :func:`simulate`.

    Returns
    -------
    dict
        ``diagram``, ``plant`` (the discrete MultibodyPlant), ``controller`` (the DS/DLS
        system, discrete state [q_d, q̇_d] (2 n_q,)), ``logger`` (VectorLogSink of the plant
        state), ``model_instance``, ``q0`` (n_q,) and ``frame`` (validated name).
        :func:`simulate` binds the controller to its simulator's root context
        (``controller.bind_context(root_context)``); the controller computes its kinematics
        from the measured state with the compiled chain, bound or not (the same numbers).
    """
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    n = robot.n_q
    frame = robot.frame_name(frame)
    q0 = robot.home.copy() if q0 is None else robot.check_q(q0, "q0", check_limits=True)
    if q0.ndim != 1:
        raise ValueError(f"q0 must have shape ({n},), got {q0.shape}")
    check_positive(dt, "dt")
    check_positive(kp, "kp")
    if kd is None:
        kd = 2.0 * np.sqrt(kp)
    posture = q0.copy() if posture is None else robot.check_q(posture, "posture")
    if not (callable(ds)):
        raise TypeError(f"ds must be a callable on (n, 3) positions, got {type(ds).__name__}")
    if orientation not in (None, "hold") and not callable(orientation):
        raise ValueError(f"orientation must be None, 'hold' or a callable (t, X) -> ω, got {orientation!r}")
    if not isinstance(compiled, (bool, np.bool_)):
        raise TypeError(f"compiled must be a bool, got {compiled!r}")

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    # live output ports: the plant's step is a discrete update, not an unrestricted one that copies
    # the whole state and samples every output (contact results, reaction forces, ...) each step;
    # the controller's events half a step later keep the schedule (module docstring)
    plant.SetUseSampledOutputPorts(False)
    instance = robot.add_to_plant(plant)
    plant.Finalize()
    B = plant.MakeActuationMatrix()
    if B.shape != (n, n) or not np.allclose(B, np.eye(n)):
        raise ValueError(f"{robot.name}: the actuators are not in joint order")
    ctrl = builder.AddSystem(_controller_system(robot, ds, frame, dt, q0, posture, null_gain, orientation,
                                                orientation_gain, time_varying, lambda_max, max_speed,
                                                plant, instance, compiled=bool(compiled)))
    torque_out = add_inverse_dynamics(builder, robot, kp, kd, plant.get_state_output_port(), ctrl.get_output_port(0))
    builder.Connect(torque_out, plant.get_actuation_input_port())
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
    if external_force is not None:
        if not callable(external_force):
            raise TypeError("external_force must be a callable (t, q, v) -> (6,) wrench [torque; force]")
        body_name = frame if force_body is None else force_body
        if body_name not in robot.frames:
            raise ValueError(f"force_body must be one of robot.frames, got {body_name!r}")
        body = plant.GetBodyByName(body_name, instance)
        wrench = builder.AddSystem(_force_system(plant, body, external_force))
        builder.Connect(plant.get_state_output_port(), wrench.get_input_port(0))
        builder.Connect(wrench.get_output_port(0), plant.get_applied_spatial_force_input_port())
    log = LogVectorOutput(plant.get_state_output_port(), builder, dt if log_period is None else log_period)
    diagram = builder.Build()
    return {"diagram": diagram, "plant": plant, "controller": ctrl, "logger": log, "model_instance": instance,
            "q0": q0, "frame": frame}


#: diagrams and simulators kept for reuse by :func:`simulate`, by their build arguments (at most _KEEP)
_REUSE: dict = {}
_KEEP = 4


def _released(*args):
    """The orientation callable a reused controller holds between runs (never called)."""
    raise RuntimeError("a controller between runs of simulate was called")


def _number(value) -> float:
    """A real number as a float for :func:`_reusable`'s key (TypeError for anything else)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError
    return float(value)


def _array_key(value):
    """The bytes of an array argument for :func:`_reusable`'s key (None stays None)."""
    return None if value is None else np.asarray(value, dtype=float).tobytes()


def _reusable(robot, ds, external_force, force_body, kw, reuse=True):
    """A built diagram and its ``Simulator`` for :func:`simulate`: ``{"parts", "simulator", "busy", "robot"}``.

    Building the iCub's diagram and simulator takes about 10 ms (the plant parsed and finalised, the
    inverse dynamics, the controller), 1 % of a simulated second; a run with the same robot and
    build arguments (everything but the two callables, which the controller takes anew:
    ``set_callables``) reuses the last one, its state reset by :func:`simulate` — the same
    trajectory bit for bit (tests/test_robots_sim.py). A diagram with an external force, one in use
    (a simulation started from inside a callback) and one built from arguments that are not plain
    numbers, arrays, None or strings are never shared (:func:`build_diagram` checks them).
    """
    from pydrake.systems.analysis import Simulator

    key = None
    if reuse and external_force is None and force_body is None and isinstance(kw["compiled"], (bool, np.bool_)):
        orientation = kw["orientation"]
        try:
            key = (id(robot), kw["frame"], _number(kw["dt"]), _number(kw["kp"]),
                   None if kw["kd"] is None else _number(kw["kd"]), _array_key(kw["posture"]), _number(kw["null_gain"]),
                   "callable" if callable(orientation) else orientation, _number(kw["orientation_gain"]),
                   bool(kw["time_varying"]), _number(kw["lambda_max"]), _number(kw["max_speed"]),
                   None if kw["log_period"] is None else _number(kw["log_period"]), bool(kw["compiled"]),
                   _array_key(kw["q0"]))
            hash(key)
        except (TypeError, ValueError):
            key = None
    entry = _REUSE.get(key) if key is not None else None
    if entry is not None and entry["robot"] is robot and not entry["busy"]:
        if not callable(ds):
            raise TypeError(f"ds must be a callable on (n, 3) positions, got {type(ds).__name__}")
        entry["busy"] = True   # (taken at once: no other run gets it until simulate gives it back)
        return entry
    parts = build_diagram(robot, ds, external_force=external_force, force_body=force_body, **kw)
    entry = {"parts": parts, "simulator": Simulator(parts["diagram"]), "busy": True, "robot": robot}
    if key is not None and not (key in _REUSE and _REUSE[key]["busy"]):
        _REUSE.pop(key, None)
        while len(_REUSE) >= _KEEP:
            _REUSE.pop(next(iter(_REUSE)))
        _REUSE[key] = entry
    return entry


def simulate(robot, ds, duration: float, q0=None, frame: str | None = None, dt: float = 1e-3,
             kp: float = 400.0, kd: float | None = None, posture=None, null_gain: float = 0.0,
             orientation=None, orientation_gain: float = 2.0, external_force=None,
             force_body: str | None = None, time_varying: bool = False, lambda_max: float = 0.05,
             max_speed: float = 1.0, log_period: float | None = None, compiled: bool = True,
             reuse: bool = True, locked=None, stepping: str = "loop") -> SimResult:
    """Run the closed loop for ``duration`` seconds.

    Parameters
    ----------
    robot : robots.plant.Robot
    ds : callable
        ``ds(x)`` with x (n, 3) -> ξ̇ (n, 3) [m/s]; with ``time_varying`` ``ds(t, x)``.
    duration : float
        Simulated time [s].
    q0 : array_like (n_q,), optional
        Initial configuration (default ``robot.home``), within the limits.
    frame : str, optional
        Controlled frame (default the end effector).
    dt : float
        Plant time step and control period [s] (1 kHz default).
    kp, kd : float
        Inverse-dynamics gains [1/s², 1/s] (kd default 2√kp, critically damped).
    posture : array_like (n_q,), optional
        Null-space posture (default q0), active when ``null_gain`` > 0.
    null_gain : float
    orientation : None, "hold" or callable
        None: position only (the orientation is free); "hold": keep the initial orientation
        with ω = orientation_gain · log(R₀ Rᵀ); a callable ``(t, X) -> ω (3,)``.
    orientation_gain : float
    external_force : callable, optional
        ``(t, q, v) -> (6,)`` wrench [torque; force] in the world frame applied at the origin of
        ``force_body`` (default the controlled frame's body).
    force_body : str, optional
    time_varying : bool
    lambda_max : float
        DLS damping at singularities.
    max_speed : float
        Commanded task speeds are clipped to this norm [m/s].
    log_period : float, optional
        Logging period (default ``dt``).
    compiled : bool
        The controller's update after the DS in one compiled call and the logged poses by the
        compiled batch kinematics (default); False: their numpy references (the same trajectory bit
        for bit, the poses to rounding; slower, for the benchmarks' comparison).
    reuse : bool
        Run on the diagram and ``Simulator`` of an earlier call with the same robot and build
        arguments when there is one (its state reset; the same trajectory bit for bit, without the
        10 ms of building the iCub's diagram), and keep this call's for the next (:func:`_reusable`).
        False: build a fresh one (the benchmarks' reference path).
    locked : None, "still" or sequence of str
        Joints welded at their positions in ``q0`` for the simulation (:meth:`robots.plant.Robot.locked`;
        the model is built once and kept): ``"still"`` those that do not move ``frame`` at ``q0``
        (the zero columns of its Jacobian: the iCub's head and left arm, when it reaches with the right
        arm), or joint names. The welded joints are not simulated — no dynamics, no inverse dynamics,
        no damped-least-squares column, no null-space pull — and are logged at their ``q0`` positions
        with zero velocity; the others move as on the whole plant up to its dynamic coupling with the
        welded ones (tests/test_robots_sim.py). On the iCub's catches (benchmarks/catch_timing.py) the
        head and the left arm, held by the controller on the whole plant, swing by up to 0.1–0.2 rad,
        and the arm's joints then differ by about 0.01 rad (the hand by a few mm); the catches' outcomes
        were the same on 80 throws (hammer and racket, seeds 0-1). ``external_force`` is given the
        whole robot's (q, v). None (default): every joint simulated.
    stepping : {"loop", "simulator"}
        ``"loop"`` (default): :func:`simulate`'s own loop of the diagram's discrete steps
        (:func:`_step_loop`: the plant's step as a forced discrete update, the controller's update and
        the log in Python), for ``log_period`` None; ``"simulator"``: Drake's ``Simulator.AdvanceTo``
        with the controller's periodic event and the ``VectorLogSink`` (the loop's reference: the same
        trajectory and sample times bit for bit, tests/test_robots_sim.py; the path of every
        ``log_period``).

    Returns
    -------
    SimResult
        With the whole robot's n_q joints, welded ones included.
    """
    check_positive(duration, "duration")
    if locked is not None:
        return _simulate_locked(robot, locked, ds, duration, q0, frame, posture, external_force,
                                dict(dt=dt, kp=kp, kd=kd, null_gain=null_gain, orientation=orientation,
                                     orientation_gain=orientation_gain, force_body=force_body,
                                     time_varying=time_varying, lambda_max=lambda_max, max_speed=max_speed,
                                     log_period=log_period, compiled=compiled, reuse=reuse, stepping=stepping))
    kw = dict(q0=q0, frame=frame, dt=dt, kp=kp, kd=kd, posture=posture, null_gain=null_gain, orientation=orientation,
              orientation_gain=orientation_gain, time_varying=time_varying, lambda_max=lambda_max,
              max_speed=max_speed, log_period=log_period, compiled=compiled)
    if not isinstance(reuse, (bool, np.bool_)):
        raise TypeError(f"reuse must be a bool, got {reuse!r}")
    if stepping not in ("loop", "simulator"):
        raise ValueError(f"stepping must be 'loop' or 'simulator', got {stepping!r}")
    entry = _reusable(robot, ds, external_force, force_body, kw, bool(reuse))
    parts, simulator = entry["parts"], entry["simulator"]
    plant, ctrl, log = parts["plant"], parts["controller"], parts["logger"]
    q0 = parts["q0"]
    n = robot.n_q
    context = simulator.get_mutable_context()
    try:
        # the initial state of every run (a reused diagram: time, plant state, controller state and log reset)
        context.SetTime(0.0)
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), np.concatenate([q0, np.zeros(n)]))
        ctrl.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0).SetFromVector(
            np.concatenate([q0, np.zeros(n)]))
        log.FindMutableLog(context).Clear()
        ctrl.set_callables(ds, orientation)
        ctrl.bind_context(context)
        if stepping == "loop" and log_period is None:
            start, cpu_start = time.perf_counter(), time.process_time()
            t, xs = _step_loop(entry, context, float(duration), float(dt), n, timed=external_force is not None)
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        else:
            simulator.Initialize()
            start, cpu_start = time.perf_counter(), time.process_time()
            simulator.AdvanceTo(float(duration))
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
            data = log.FindLog(context)
            t = data.sample_times().copy()
            xs = data.data().T.copy()
    finally:
        ctrl.bind_context(None)  # drop the controller's references to the contexts (no reference cycle)
        ctrl.set_callables(None, _released if callable(orientation) else orientation)   # (no reference kept)
        entry["busy"] = False    # the diagram is free for the next run
    q, v = xs[:, :n], xs[:, n:]
    # the logged poses and velocities by the compiled batch kinematics of the chain
    # (:meth:`robots.chain.KinematicChain.fk_jacobian`, the numbers of its numpy reference ``robot.jacobian``
    # to rounding; about 1 ms instead of 11 for a second of the iCub)
    from robots.chain import chain_for

    if compiled:
        J, X = chain_for(robot, parts["frame"]).fk_jacobian(q, n)
    else:
        J, X = robot.jacobian(q, parts["frame"], return_pose=True)
    xdot = np.einsum("mij,mj->mi", J[:, 3:], v)
    rtf = float(duration) / wall if wall > 0 else np.inf
    logger.info("simulated %.3f s in %.3f s wall (%.1fx real time)", duration, wall, rtf)
    return SimResult(t=t, q=q, v=v, X=X, x=X[:, :3, 3].copy(), xdot=xdot, wall_time=wall, real_time_factor=rtf,
                     cpu_time=cpu)


def _step_loop(entry, context, duration, dt, n, timed=True):
    """Run the diagram of a :func:`_reusable` entry from its initial ``context`` for ``duration`` s by its own
    loop: (sample times (m,), logged plant states (m, 2 n)), the numbers of ``Simulator.AdvanceTo`` and the
    ``VectorLogSink`` bit for bit (module docstring, "Timing").

    Each step k: the context's time t_k = k dt (``timed``: only the external force's system reads it; the
    plant's step and the inverse dynamics do not), the diagram's forced discrete update (the plant's step; the
    controller declares no forced event, and the log is a publish event) into one preallocated
    ``DiscreteValues``, the controller's :meth:`step_at` on that object's views of the plant's new state
    x_{k+1} and of the controller's group, then the context takes both (``SetDiscreteState``). As the
    ``Simulator`` schedules its events: the plant steps at t_k < duration, the controller updates at
    t_k + dt/2 < duration, the states at k dt <= duration are logged. Three pybind11 calls per step
    instead of the ``Simulator``'s two event dispatches and the Python event's trampoline
    (≈ 30 µs per 1 kHz step on the iCub, loaded machine).
    """
    diagram, plant, ctrl = entry["parts"]["diagram"], entry["parts"]["plant"], entry["parts"]["controller"]
    views = entry.get("views")
    if views is None:
        values = diagram.AllocateDiscreteVariables()
        group, groups = {}, 0                  # the diagram's groups: its subsystems' in their order
        for system in diagram.GetSystems():
            group[system.get_name()] = groups
            groups += system.num_discrete_state_groups()
        views = entry["views"] = (values, values.get_mutable_vector(group[plant.get_name()]).get_mutable_value(),
                                  values.get_mutable_vector(group[ctrl.get_name()]).get_mutable_value())
    values, x, xv = views
    # the Simulator's event times, offset + k·period: plant steps k dt < duration, controller events
    # k dt + dt/2 < duration, log samples k dt <= duration
    m = int(math.floor(duration / dt)) + 1
    while m > 1 and (m - 1) * dt > duration:
        m -= 1
    while m * dt <= duration:
        m += 1
    n_ctrl = int(math.floor(duration / dt)) + 1
    while n_ctrl > 0 and (n_ctrl - 1) * dt + 0.5 * dt >= duration:
        n_ctrl -= 1
    while n_ctrl * dt + 0.5 * dt < duration:
        n_ctrl += 1
    xs = np.empty((m, 2 * n))
    xs[0] = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))
    set_time, update, take, step_at = context.SetTime, diagram.CalcForcedDiscreteVariableUpdate, \
        context.SetDiscreteState, ctrl.step_at
    q = x[:n]
    for k in range(max(m - 1, n_ctrl)):
        if timed:
            set_time(k * dt)
        update(context, values)
        if k < n_ctrl:
            step_at(k * dt, q, xv)
        take(values)
        if k + 1 < m:
            xs[k + 1] = x
    return np.arange(m) * dt, xs


#: the welded models of :func:`simulate`'s ``locked``, by (robot, joints, positions) (at most _KEEP)
_LOCKED: dict = {}


def still_joints(robot, q, frame: str | None = None) -> tuple:
    """The joints that do not move ``frame`` at the configuration ``q`` (n_q,): the zero columns of its
    Jacobian (:func:`simulate`'s ``locked="still"``; the iCub's head and left arm for the right hand).

    Returns
    -------
    tuple of str
        Names in ``robot.joint_names`` order.
    """
    q = robot.check_q(q, "q", single=True)
    still = np.all(robot.jacobian(q, robot.frame_name(frame)) == 0.0, axis=0)
    return tuple(j for j, s in zip(robot.joint_names, still) if s)


def _locked_model(robot, locked, q0, frame):
    """(model with the ``locked`` joints welded at ``q0``, indices of its joints in ``robot``'s q, q0 (n_q,))."""
    q0 = robot.home.copy() if q0 is None else robot.check_q(q0, "q0", check_limits=True, single=True)
    if isinstance(locked, str):
        if locked != "still":
            raise ValueError(f"locked must be None, 'still' or a sequence of joint names, got {locked!r}")
        names = still_joints(robot, q0, frame)
    else:
        try:
            names = tuple(locked)
        except TypeError:
            raise TypeError(f"locked must be None, 'still' or a sequence of joint names, got {locked!r}") from None
    if not all(isinstance(j, str) for j in names):
        raise TypeError(f"locked must be None, 'still' or a sequence of joint names, got {locked!r}")
    if any(j not in robot.joint_names for j in names) or len(set(names)) != len(names) or len(names) >= robot.n_q:
        raise ValueError(f"locked must name distinct joints of {robot.name} {robot.joint_names}, not all, got {locked!r}")
    if not names:      # nothing to weld: the whole plant
        return robot, np.arange(robot.n_q), q0
    key = (id(robot), names, q0.tobytes())
    sub = _LOCKED.get(key)
    if sub is None or sub.locked_from[0] is not robot:
        sub = robot.locked(q0, names)      # (checks the names)
        while len(_LOCKED) >= _KEEP:
            _LOCKED.pop(next(iter(_LOCKED)))
        _LOCKED[key] = sub
    return sub, sub.locked_from[1], q0


def _simulate_locked(robot, locked, ds, duration, q0, frame, posture, external_force, kw):
    """:func:`simulate` with ``locked`` joints welded (its ``locked`` argument): the run of the welded model,
    its joints logged in the whole robot's order."""
    sub, free, q0 = _locked_model(robot, locked, q0, frame)
    if sub is robot:
        return simulate(robot, ds, duration, q0=q0, frame=frame, posture=posture, external_force=external_force,
                        locked=None, **kw)
    n = robot.n_q
    posture = None if posture is None else robot.check_q(posture, "posture", single=True)[free]
    if external_force is not None and not callable(external_force):
        raise TypeError("external_force must be a callable (t, q, v) -> (6,) wrench [torque; force]")
    q_all, v_all = q0.copy(), np.zeros(n)

    def whole_state_force(t, q, v):
        """``external_force`` on the whole robot's (q, v), the welded joints at q0 and at rest."""
        q_all[free], v_all[free] = q, v
        return external_force(t, q_all.copy(), v_all.copy())

    res = simulate(sub, ds, duration, q0=q0[free], frame=frame, posture=posture, locked=None,
                   external_force=None if external_force is None else whole_state_force, **kw)
    q, v = np.tile(q0, (len(res.t), 1)), np.zeros((len(res.t), n))
    q[:, free], v[:, free] = res.q, res.v
    return SimResult(t=res.t, q=q, v=v, X=res.X, x=res.x, xdot=res.xdot, wall_time=res.wall_time,
                     real_time_factor=res.real_time_factor, cpu_time=res.cpu_time)
