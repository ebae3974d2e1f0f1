"""Closed-loop simulation: DS -> DLS -> inverse dynamics -> discrete Drake plant at 1 kHz."""

import numpy as np
import pytest

pytestmark = pytest.mark.robots


@pytest.fixture(scope="module")
def robot_map():
    import robots

    return {name: robots.load(name) for name in robots.ROBOT_NAMES}


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam", "icub"])
def test_linear_ds_drives_each_robot_to_its_target_within_1mm(robot_map, name):
    from robots import sim

    robot = robot_map[name]
    x0 = robot.fk(robot.home)[:3, 3]
    target = x0 + (np.array([0.12, -0.1, -0.08]) if name != "icub" else np.array([-0.05, 0.04, 0.05]))
    res = sim.simulate(robot, sim.linear_ds(target, gain=4.0), duration=2.5)
    assert res.q.shape == (res.t.shape[0], robot.n_q) and res.X.shape == (res.t.shape[0], 4, 4)
    assert abs(res.t[-1] - 2.5) < 1.5e-3 and np.allclose(np.diff(res.t), 1e-3)
    assert np.linalg.norm(res.x[-1] - target) < 1e-3
    # the robot followed the DS: the distance to the target decreases (almost) monotonically
    d = np.linalg.norm(res.x - target, axis=1)
    assert np.all(np.diff(d) < 1e-5)
    assert np.all(res.q >= robot.lower - 1e-3) and np.all(res.q <= robot.upper + 1e-3)
    # the logged end-effector pose is the forward kinematics of the logged joints
    np.testing.assert_allclose(res.X[-1], robot.fk(res.q[-1]), atol=1e-12)


def test_push_perturbs_the_arm_and_the_ds_recovers(robot_map):
    from robots import sim

    robot = robot_map["barrett_wam"]
    x0 = robot.fk(robot.home)[:3, 3]
    target = x0 + np.array([0.1, 0.0, -0.05])

    def push(t, q, v):  # a 30 N sideways push from 0.8 s to 1.2 s
        return np.array([0.0, 0.0, 0.0, 0.0, 30.0, 0.0]) if 0.8 <= t < 1.2 else np.zeros(6)

    free = sim.simulate(robot, sim.linear_ds(target, 4.0), duration=3.0)
    pushed = sim.simulate(robot, sim.linear_ds(target, 4.0), duration=3.0, external_force=push, force_body="link_7")
    i = np.searchsorted(pushed.t, 1.2)
    assert np.linalg.norm(pushed.x[i] - free.x[i]) > 2e-3  # the push moved the arm
    assert pushed.x[i, 1] > free.x[i, 1]  # in the direction of the force
    assert np.linalg.norm(pushed.x[-1] - target) < 1e-3  # and the DS brought it back


def test_orientation_hold_keeps_the_initial_orientation(robot_map):
    from robots import sim
    from robots.ik import rotation_error

    robot = robot_map["kuka_lwr4"]
    x0 = robot.fk(robot.home)[:3, 3]
    target = x0 + np.array([0.0, 0.15, 0.05])
    res = sim.simulate(robot, sim.linear_ds(target, 4.0), duration=2.0, orientation="hold", orientation_gain=5.0)
    R0 = robot.fk(robot.home)[:3, :3]
    err = [np.linalg.norm(rotation_error(R0, X[:3, :3])) for X in res.X[::50]]
    assert max(err) < np.deg2rad(2.0)
    assert np.linalg.norm(res.x[-1] - target) < 1e-3
    free = sim.simulate(robot, sim.linear_ds(target, 4.0), duration=2.0)
    err_free = np.linalg.norm(rotation_error(R0, free.X[-1][:3, :3]))
    assert err_free > 5 * max(err[-5:]) + 1e-4  # without the task the orientation drifts


def test_time_varying_ds_tracks_a_moving_target(robot_map):
    from robots import sim

    robot = robot_map["barrett_wam"]
    x0 = robot.fk(robot.home)[:3, 3]
    vel = np.array([0.0, 0.05, 0.0])

    def ds(t, x):
        return vel + 5.0 * (x0 + t * vel - x)

    res = sim.simulate(robot, ds, duration=1.5, time_varying=True)
    assert np.linalg.norm(res.x[-1] - (x0 + res.t[-1] * vel)) < 5e-3


def test_sim_bad_input(robot_map):
    from robots import sim

    robot = robot_map["kuka_lwr4"]
    ds = sim.linear_ds(np.zeros(3))
    with pytest.raises(TypeError, match="ds"):
        sim.simulate(robot, "not a ds", duration=0.1)
    q = robot.home.copy()
    q[0] = 4.0
    with pytest.raises(ValueError, match="limits"):
        sim.simulate(robot, ds, duration=0.1, q0=q)
    with pytest.raises(ValueError, match="force_body"):
        sim.simulate(robot, ds, duration=0.1, external_force=lambda t, q, v: np.zeros(6), force_body="nope")
    with pytest.raises(ValueError, match="duration"):
        sim.simulate(robot, ds, duration=-1.0)
    with pytest.raises(ValueError, match="target"):
        sim.linear_ds(np.zeros(2))
    with pytest.raises(ValueError, match="orientation"):
        sim.simulate(robot, ds, duration=0.1, orientation="spin")


def test_inverse_dynamics_equals_drakes_inverse_dynamics_controller(robot_map):
    """The stateless τ = ID(q, q̇, kp e + kd ė) chain computes what InverseDynamicsController(ki=0) does."""
    from pydrake.systems.controllers import InverseDynamicsController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import PassThrough

    from robots import sim

    rng = np.random.default_rng(0)
    for name in ("kuka_lwr4", "icub"):
        robot = robot_map[name]
        n = robot.n_q
        kp, kd = 400.0, 40.0
        builder = DiagramBuilder()
        state, desired = builder.AddSystem(PassThrough(2 * n)), builder.AddSystem(PassThrough(2 * n))
        builder.ExportInput(state.get_input_port())
        builder.ExportInput(desired.get_input_port())
        idc = builder.AddSystem(InverseDynamicsController(robot.plant, np.full(n, kp), np.zeros(n), np.full(n, kd), False))
        builder.Connect(state.get_output_port(), idc.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), idc.get_input_port_desired_state())
        builder.ExportOutput(idc.get_output_port_control())
        tau = sim.add_inverse_dynamics(builder, robot, kp, kd, state.get_output_port(), desired.get_output_port())
        builder.ExportOutput(tau)
        diagram = builder.Build()
        ctx = diagram.CreateDefaultContext()
        for _ in range(20):
            q, qd = robot.random_configurations(2, random_state=rng)
            x = np.concatenate([q, rng.normal(size=n)])
            xd = np.concatenate([qd, rng.normal(size=n)])
            diagram.get_input_port(0).FixValue(ctx, x)
            diagram.get_input_port(1).FixValue(ctx, xd)
            expected = diagram.get_output_port(0).Eval(ctx)
            assert np.abs(expected).max() > 1.0
            np.testing.assert_allclose(diagram.get_output_port(1).Eval(ctx), expected, rtol=1e-12, atol=1e-10)


def test_diagram_has_no_continuous_state_and_the_controller_sees_the_latest_step(robot_map):
    from robots import sim

    robot = robot_map["kuka_lwr4"]
    x0 = robot.fk(robot.home)[:3, 3]
    base = sim.linear_ds(x0 + np.array([0.1, 0.0, -0.05]), 4.0)
    parts = sim.build_diagram(robot, base)
    assert parts["diagram"].CreateDefaultContext().num_continuous_states() == 0  # no integrator runs
    calls = []

    def ds(t, x):
        calls.append((t, x[0].copy()))
        return base(x)

    res = sim.simulate(robot, ds, duration=0.05, time_varying=True)
    t = np.array([c[0] for c in calls])
    seen = np.array([c[1] for c in calls])
    assert len(calls) == 50
    np.testing.assert_array_equal(t, np.arange(50) * 1e-3)  # the DS is given t_k = k dt
    # at t_k it sees the end effector of x_{k+1}, the state the plant's step at t_k produced
    np.testing.assert_allclose(seen, res.x[1:51], rtol=0, atol=1e-12)
    assert np.linalg.norm(seen[-1] - seen[0]) > 1e-4  # (the arm moved)


def test_unbound_controller_uses_the_robots_own_kinematics_with_the_same_result(robot_map):
    """build_diagram in a Simulator of one's own evaluates the robot's plant unless the controller is
    bound to the simulator's context (bind_context, as simulate does): the same trajectory either way."""
    from pydrake.systems.analysis import Simulator

    from robots import sim

    robot = robot_map["barrett_wam"]
    x0 = robot.fk(robot.home)[:3, 3]
    ds = sim.linear_ds(x0 + np.array([0.1, -0.05, -0.05]), 4.0)
    res = sim.simulate(robot, ds, duration=0.3, null_gain=1.0)
    parts = sim.build_diagram(robot, ds, null_gain=1.0)
    simulator = Simulator(parts["diagram"])
    ctx = simulator.get_mutable_context()
    parts["plant"].SetPositions(parts["plant"].GetMyMutableContextFromRoot(ctx), robot.home)
    parts["controller"].GetMyMutableContextFromRoot(ctx).get_mutable_discrete_state(0).SetFromVector(
        np.concatenate([robot.home, np.zeros(robot.n_q)]))
    simulator.AdvanceTo(0.3)
    q = parts["logger"].FindLog(ctx).data().T[:, :robot.n_q]
    assert np.abs(q[-1] - q[0]).max() > 1e-3
    np.testing.assert_allclose(q, res.q, rtol=0, atol=1e-12)
    # bound to this simulator's context, as simulate binds it: the diagram's plant context is read
    parts = sim.build_diagram(robot, ds, null_gain=1.0)
    simulator = Simulator(parts["diagram"])
    ctx = simulator.get_mutable_context()
    parts["controller"].bind_context(ctx)
    parts["plant"].SetPositions(parts["plant"].GetMyMutableContextFromRoot(ctx), robot.home)
    parts["controller"].GetMyMutableContextFromRoot(ctx).get_mutable_discrete_state(0).SetFromVector(
        np.concatenate([robot.home, np.zeros(robot.n_q)]))
    simulator.AdvanceTo(0.3)
    parts["controller"].bind_context(None)
    q_bound = parts["logger"].FindLog(ctx).data().T[:, :robot.n_q]
    np.testing.assert_array_equal(q_bound, res.q)


def test_joint_reference_kernel_equals_its_numpy_reference():
    """robots._sim_kernels.integrate_and_clip (in place on [q_d, q̇_d]) against the numpy reference
    in robots.sim, bit for bit, with the joint limits active and not; it does not scale the step (the
    damped step arrives scaled to the velocity limits)."""
    from robots._sim_kernels import integrate_and_clip
    from robots.sim import _integrate_and_clip_reference

    rng = np.random.default_rng(5)
    n_clipped = n_fast = 0
    for _ in range(300):
        n = int(rng.integers(1, 21))
        lower, upper = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
        q_d = rng.uniform(lower, upper)
        on = rng.random(n) < 0.2
        q_d[on] = upper[on]   # some joints on a limit
        qdot = rng.normal(scale=rng.choice([0.5, 5.0, 500.0]), size=n)
        dt = float(rng.choice([1e-3, 0.05]))
        xv = np.concatenate([q_d, rng.normal(size=n)])
        integrate_and_clip(qdot, lower, upper, dt, xv)
        q_ref, qd_ref = _integrate_and_clip_reference(qdot, lower, upper, dt, q_d)
        np.testing.assert_array_equal(xv[:n], q_ref)
        np.testing.assert_array_equal(xv[n:], qd_ref)
        inside = (q_ref > lower) & (q_ref < upper)
        np.testing.assert_allclose(xv[n:][inside], qdot[inside], rtol=1e-6, atol=1e-9)   # not rescaled
        n_fast += np.any(np.abs(qdot[inside]) > 3.0)
        n_clipped += np.any((q_ref == lower) | (q_ref == upper))
    assert n_fast > 50 and n_clipped > 50, (n_fast, n_clipped)


def test_joint_reference_step_kernel_equals_its_reference():
    """robots._sim_kernels.joint_reference_step (task vector, null-space vector, damped step and limits in
    one compiled call) against robots.sim's reference of separate calls, bit for bit: with and without the
    orientation rows and the null-space task, near singular Jacobians, the velocity and joint limits active."""
    from robots._sim_kernels import joint_reference_step
    from robots.sim import _joint_reference_step_reference

    rng = np.random.default_rng(7)
    n_scaled = n_clipped = 0
    for i in range(300):
        n = int(rng.integers(3, 21))
        J6 = rng.normal(size=(6, n))
        if i % 5 == 0:
            J6[:, 1:] = J6[:, :1] * rng.normal(size=n - 1)   # rank one: the damping active
        w = rng.normal(size=3)
        vx, vy, vz = rng.normal(scale=rng.choice([0.1, 3.0]), size=3).tolist()
        orientation, use_nv = bool(i % 2), bool(i % 3)
        lower, upper = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
        q = rng.uniform(lower, upper)
        posture = rng.uniform(lower, upper)
        inv_vlim = 1.0 / rng.uniform(0.5, 3.0, n)
        xv = np.concatenate([rng.uniform(lower, upper), rng.normal(size=n)])
        on = rng.random(n) < 0.2
        xv[:n][on] = upper[on]
        dt = float(rng.choice([1e-3, 0.05]))
        args = (J6, w, vx, vy, vz, orientation, 0.05, 0.05, 0.5, posture, q, use_nv, inv_vlim, lower, upper, dt)
        xv_ref = xv.copy()
        joint_reference_step(*args, xv)
        _joint_reference_step_reference(*args, xv_ref)
        np.testing.assert_array_equal(xv, xv_ref)
        n_scaled += np.any(np.abs(xv[n:]) > 1.0 / inv_vlim * (1 - 1e-12)) and dt == 1e-3
        n_clipped += np.any((xv[:n] == lower) | (xv[:n] == upper))
    assert n_scaled > 20 and n_clipped > 50, (n_scaled, n_clipped)


def test_compiled_and_reference_controllers_simulate_the_same_trajectory(robot_map):
    """simulate(compiled=True) (one compiled call after the DS) and compiled=False (separate calls) give the
    same trajectory bit for bit: the iCub with a time-varying DS, an orientation callable, the null-space task
    and joints at their limits; the WAM holding its orientation."""
    from robots import sim

    icub, wam = robot_map["icub"], robot_map["barrett_wam"]
    x0 = icub.fk(icub.home)[:3, 3]

    def ds(t, x):
        return -6.0 * (x - (x0 + [0.25, -0.3 * np.cos(3 * t), 0.2]))

    runs = [(icub, ds, dict(time_varying=True, orientation=lambda t, X: np.array([0.5, -1.0, 2.0]),
                            max_speed=2.0, null_gain=0.5, kp=1600.0)),
            (wam, sim.linear_ds(wam.fk(wam.home)[:3, 3] + [0.3, 0.2, -0.4], 8.0),
             dict(orientation="hold", null_gain=1.0))]
    for robot, f, kw in runs:
        new = sim.simulate(robot, f, 0.4, **kw)
        old = sim.simulate(robot, f, 0.4, compiled=False, **kw)
        np.testing.assert_array_equal(new.q, old.q)
        np.testing.assert_array_equal(new.v, old.v)
        if robot is icub:
            assert (np.isclose(new.q, icub.lower) | np.isclose(new.q, icub.upper)).any(), "no joint reached a limit"


def test_the_step_loop_simulates_what_drakes_simulator_does(robot_map):
    """simulate's own loop of the plant's steps (stepping="loop", the default) gives the trajectory and the
    sample times of Drake's Simulator with the controller's event and the log sink (stepping="simulator")
    bit for bit: durations on and between the 1 ms grid and of the catches' throws; a time-varying DS, an
    orientation callable, "hold", the welded iCub, an external force that depends on the time, and a DS
    called at exactly the times t_k."""
    from robots import sim

    icub, wam = robot_map["icub"], robot_map["barrett_wam"]
    for robot in (icub, wam):
        x0 = robot.fk(robot.home)[:3, 3]
        seen = {}

        def ds(t, x, seen=seen, x0=x0):
            seen.setdefault(seen["run"], []).append(t)
            return -5.0 * (x - (x0 + [0.15, -0.1 * np.cos(7 * t), 0.1]))

        kinds = [dict(time_varying=True, orientation=lambda t, X: np.array([0.4, -0.6, 0.3]) * np.cos(4 * t),
                      null_gain=0.5),
                 dict(time_varying=True, orientation="hold", locked="still"),
                 dict(time_varying=True, external_force=lambda t, q, v: np.array([0.0, 0.0, 0.0, 0.0, 20.0 * t, 0.0]))]
        for duration in (0.01, 0.0105, 0.137, 0.7370000000000001):
            for kw in kinds:
                seen["run"] = "loop"
                a = sim.simulate(robot, ds, duration, **kw)
                seen["run"] = "simulator"
                b = sim.simulate(robot, ds, duration, stepping="simulator", **kw)
                for name in ("t", "q", "v", "X"):
                    np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{name} {duration} {kw}")
                assert seen.pop("loop") == seen.pop("simulator")
    assert abs(a.t[-1] - 0.737) < 1e-12 and len(a.t) == 738
    # a log period other than dt: the Simulator's path either way
    c = sim.simulate(wam, sim.linear_ds(wam.fk(wam.home)[:3, 3] + 0.1), 0.05, log_period=0.01)
    assert len(c.t) == 6
    with pytest.raises(ValueError, match="stepping"):
        sim.simulate(wam, sim.linear_ds(np.zeros(3)), 0.01, stepping="euler")


def test_a_reused_diagram_simulates_the_same_trajectory_as_a_fresh_one(robot_map):
    """simulate keeps its diagram and Simulator for the next run with the same build arguments (the
    state, time and log reset, the callables replaced): a run after another on the reused diagram equals
    the run on a freshly built one bit for bit; an external force is never shared; a DS in use is not."""
    from robots import sim

    icub = robot_map["icub"]
    x0 = icub.fk(icub.home)[:3, 3]

    def moving(c):
        return lambda t, x: -6.0 * (x - (x0 + [0.2, -c * np.cos(3 * t), 0.15]))

    kw = dict(time_varying=True, orientation=lambda t, X: np.array([0.5, -1.0, 2.0]), max_speed=2.0, null_gain=0.5,
              kp=1600.0)
    sim._REUSE.clear()
    first = sim.simulate(icub, moving(0.3), 0.3, **kw)
    assert len(sim._REUSE) == 1
    reused = sim.simulate(icub, moving(0.1), 0.3, **{**kw, "orientation": lambda t, X: np.array([-1.0, 0.2, 0.0])})
    assert len(sim._REUSE) == 1
    sim._REUSE.clear()
    fresh = sim.simulate(icub, moving(0.1), 0.3, **{**kw, "orientation": lambda t, X: np.array([-1.0, 0.2, 0.0])})
    assert np.abs(first.q - fresh.q).max() > 1e-3            # another DS: another trajectory
    for name in ("t", "q", "v", "X", "xdot"):
        np.testing.assert_array_equal(getattr(reused, name), getattr(fresh, name))
    # a different build argument (the gain) builds anew; an external force is never kept
    sim.simulate(icub, moving(0.1), 0.05, **{**kw, "kp": 900.0})
    assert len(sim._REUSE) == 2
    sim.simulate(icub, moving(0.1), 0.05, external_force=lambda t, q, v: np.zeros(6), **kw)
    assert len(sim._REUSE) == 2
    # a simulation started inside a callback of a running one gets its own diagram
    inner = []

    def nested(t, x):
        if not inner:
            inner.append(sim.simulate(icub, moving(0.1), 0.02, **kw))
        return moving(0.1)(t, x)

    outer = sim.simulate(icub, nested, 0.05, **kw)
    base = sim.simulate(icub, moving(0.1), 0.05, **kw)
    np.testing.assert_array_equal(inner[0].q, base.q[:len(inner[0].q)])
    np.testing.assert_array_equal(outer.q, base.q)
    with pytest.raises(TypeError, match="ds must be a callable"):
        sim.simulate(icub, "not a ds", 0.05, **kw)


def test_timed_rotation_velocity_kernel_equals_its_reference():
    """timed_rotation_velocity (the compiled kernel) and its numpy reference (robots.ik.rotation_error, the
    gain c/max(τ, τ_min) and the clip) agree to rounding on random rotations — the clip active and not, τ
    below τ_min, angles near 0 and near π — on a pose (4, 4) and on its rotation (3, 3)."""
    from probmp.rotations import quat_to_matrix
    from robots import sim

    rng = np.random.default_rng(5)
    Q = rng.normal(size=(400, 2, 4))
    R = quat_to_matrix((Q / np.linalg.norm(Q, axis=2, keepdims=True)).reshape(-1, 4)).reshape(400, 2, 3, 3)
    R[:20, 1] = R[:20, 0]                                           # angle 0
    flip = np.diag([1.0, -1.0, -1.0])
    R[20:40, 1] = R[20:40, 0] @ flip                                # angle π
    R[40:60, 1] = R[40:60, 0] @ quat_to_matrix(np.array([np.cos(0.5e-6), np.sin(0.5e-6), 0.0, 0.0]))
    clipped = 0
    for k in range(400):
        X = np.eye(4)
        X[:3, :3] = R[k, 1]
        tau = rng.uniform(-0.2, 1.0)
        args = (tau, rng.uniform(0.5, 3.0), 0.15, rng.choice([2.0, 12.0, 100.0]))
        ref = sim.timed_rotation_velocity(R[k, 0], X, *args, compiled=False)
        for target in (X, X[:3, :3].copy()):
            fast = sim.timed_rotation_velocity(R[k, 0], target, *args, check=False)
            np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
        clipped += np.linalg.norm(ref) >= args[3] * (1 - 1e-12)
    assert 50 < clipped < 350
    with pytest.raises(ValueError, match="X"):
        sim.timed_rotation_velocity(np.eye(3), np.eye(2), 0.5, 1.5, 0.15, 12.0)
    with pytest.raises(ValueError, match="tau_min"):
        sim.timed_rotation_velocity(np.eye(3), np.eye(3), 0.5, 1.5, -0.15, 12.0)


def test_a_failed_run_gives_the_reused_diagram_back(robot_map):
    """A DS that raises inside the loop leaves the kept diagram free: the next run reuses it, bit for bit."""
    from robots import sim

    wam = robot_map["barrett_wam"]
    ds = sim.linear_ds(wam.fk(wam.home)[:3, 3] + [0.1, 0.0, -0.05], 4.0)
    sim._REUSE.clear()
    first = sim.simulate(wam, ds, 0.05)

    def broken(x):
        raise RuntimeError("a DS that fails")

    with pytest.raises(RuntimeError, match="a DS that fails"):
        sim.simulate(wam, broken, 0.05)
    assert len(sim._REUSE) == 1 and not next(iter(sim._REUSE.values()))["busy"]
    again = sim.simulate(wam, ds, 0.05)
    np.testing.assert_array_equal(again.q, first.q)
    assert len(sim._REUSE) == 1


def test_a_locked_model_keeps_the_poses_and_the_mass_of_the_welded_bodies(robot_map):
    """Robot.locked welds joints at a configuration: every frame's pose, the free joints' mass matrix and
    gravity torques are the whole model's at that configuration (to rounding), for any free joints."""
    icub = robot_map["icub"]
    rng = np.random.default_rng(3)
    q = icub.random_configurations(1, rng)[0]
    welded = [j for j in icub.joint_names if j.startswith(("l_", "neck"))]
    sub = icub.locked(q, welded)
    owner, free, q_at = sub.locked_from
    assert owner is icub and icub.locked_from is None and sub.n_q == 10 and sub.name == "icub"
    assert sub.joint_names == [j for j in icub.joint_names if j not in welded] == [icub.joint_names[i] for i in free]
    np.testing.assert_array_equal(q_at, q)
    np.testing.assert_array_equal(sub.home, icub.home[free])
    np.testing.assert_array_equal(sub.lower, icub.lower[free])
    np.testing.assert_array_equal(sub.velocity_limits, icub.velocity_limits[free])
    for k in range(3):
        qq = q.copy()
        qq[free] = sub.random_configurations(1, k)[0]
        for frame in ("r_hand_dh_frame", "l_hand_dh_frame", "head"):
            np.testing.assert_allclose(sub.fk(qq[free], frame), icub.fk(qq, frame), atol=1e-12)
        np.testing.assert_allclose(sub.mass_matrix(qq[free]), icub.mass_matrix(qq)[np.ix_(free, free)], atol=1e-12)
        np.testing.assert_allclose(sub.gravity_torques(qq[free]), icub.gravity_torques(qq)[free], atol=1e-12)
    # the LWR's URDF has transmissions: a welded joint's goes with it
    lwr = robot_map["kuka_lwr4"]
    sub = lwr.locked(lwr.home, ["joint_7"])
    assert sub.n_q == 6
    np.testing.assert_allclose(sub.fk(lwr.home[:6]), lwr.fk(lwr.home), atol=1e-12)
    for bad, err in (([], ValueError), (["nope"], ValueError), (list(lwr.joint_names), ValueError),
                     (["joint_1", "joint_1"], ValueError), ("joint_1", TypeError), ([3], TypeError)):
        with pytest.raises(err, match="joints"):
            lwr.locked(lwr.home, bad)
    with pytest.raises(ValueError, match="limits"):
        lwr.locked(lwr.upper + 1.0, ["joint_7"])


def test_simulate_with_the_joints_off_the_chain_welded_moves_the_chain_as_the_whole_plant(robot_map):
    """simulate(locked="still") welds the joints that do not move the controlled frame (the iCub's head and
    left arm for the right hand) at q0: they are logged at q0 with zero velocity, the chain's joints follow
    the whole plant's to 5 mrad and the hand to 1 mm (a moving target, orientation and null-space posture
    on, no joint reaching its limit: 1.9 mrad and 0.2 mm measured; where joints reach their limits the two
    plants part more, 0.03 rad on a faster reach); the LWR has none to weld (the same run bit for bit);
    named joints and an external force on the whole (q, v)."""
    from robots import sim

    icub = robot_map["icub"]
    x0 = icub.fk(icub.home)[:3, 3]
    ds = lambda t, x: -6.0 * (x - (x0 + [0.08, -0.05 * np.cos(3 * t), 0.05]))  # noqa: E731
    kw = dict(time_varying=True, orientation=lambda t, X: np.array([0.2, -0.3, 0.3]), max_speed=2.0, null_gain=0.5)
    whole = sim.simulate(icub, ds, 0.6, **kw)
    sim._LOCKED.clear()
    welded = sim.simulate(icub, ds, 0.6, locked="still", **kw)
    assert len(sim._LOCKED) == 1 and next(iter(sim._LOCKED.values())).n_q == 10
    still = np.all(icub.jacobian(icub.home) == 0.0, axis=0)
    assert still.sum() == 10 and not still[[0, 1, 2, 6]].any()
    assert welded.q.shape == whole.q.shape and welded.v.shape == whole.v.shape
    np.testing.assert_array_equal(welded.q[:, still], np.broadcast_to(icub.home[still], welded.q[:, still].shape))
    np.testing.assert_array_equal(welded.v[:, still], 0.0)
    moved = np.abs(whole.q[:, ~still] - icub.home[~still]).max()
    diff = np.abs(welded.q[:, ~still] - whole.q[:, ~still]).max()
    assert moved > 0.1 and 0.0 < diff < 5e-3
    assert not np.any((whole.q <= icub.lower + 1e-3) | (whole.q >= icub.upper - 1e-3))
    np.testing.assert_allclose(welded.X[-1], icub.fk(welded.q[-1]), atol=1e-12)
    assert np.abs(welded.x - whole.x).max() < 1e-3
    again = sim.simulate(icub, ds, 0.6, locked=[j for j, s in zip(icub.joint_names, still) if s], **kw)
    np.testing.assert_array_equal(again.q, welded.q)
    assert len(sim._LOCKED) == 1                                   # the same welded model, kept
    seen = []
    sim.simulate(icub, ds, 0.01, locked="still", external_force=lambda t, q, v: seen.append((q, v)) or np.zeros(6), **kw)
    assert seen and seen[0][0].shape == (20,) and np.array_equal(seen[0][0][still], icub.home[still])
    lwr = robot_map["kuka_lwr4"]
    target = lwr.fk(lwr.home)[:3, 3] + [0.1, 0.0, -0.1]
    a = sim.simulate(lwr, sim.linear_ds(target), 0.2)
    b = sim.simulate(lwr, sim.linear_ds(target), 0.2, locked="still")
    np.testing.assert_array_equal(a.q, b.q)
    for bad, err in (("all", ValueError), (3, TypeError), (["nope"], ValueError)):
        with pytest.raises(err, match="locked|joints"):
            sim.simulate(icub, ds, 0.01, locked=bad, **kw)
