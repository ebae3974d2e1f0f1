"""Simulated kinesthetic teaching (teacher spring-damper, null-space posture, sensor noise) and babbling."""

import numpy as np
import pytest

# tests marked ``robots`` need drake; the checks of arguments run before any drake import



@pytest.fixture(scope="module")
def wam():
    import robots

    return robots.load("barrett_wam")


@pytest.fixture(scope="module")
def waypoints(wam):
    x0 = wam.fk(wam.home)[:3, 3]
    return np.array([x0, x0 + [0.15, 0.1, 0.0], x0 + [0.25, 0.0, -0.15]])


@pytest.fixture(scope="module")
def demos(wam, waypoints):
    from robots import teaching

    low = teaching.kinesthetic_teaching(wam, waypoints, 2.0, q0=wam.home, settle=0.5, random_state=0)
    raised = wam.home.copy()
    raised[2] += 0.6
    high = teaching.kinesthetic_teaching(wam, waypoints, 2.0, q0=wam.home, posture=raised, settle=0.5,
                                         posture_stiffness=30.0, random_state=0)
    return low, high


@pytest.mark.robots
def test_teacher_guides_the_end_effector_along_the_path(demos, waypoints):
    demo = demos[0]
    n = demo.t.shape[0]
    assert abs(demo.t[-1] - 2.5) < 1e-9 and np.allclose(np.diff(demo.t), 0.01)
    for arr, d in ((demo.q, 7), (demo.qdot, 7), (demo.q_true, 7), (demo.x, 3), (demo.xdot, 3), (demo.x_path, 3)):
        assert arr.shape == (n, d)
    # compliant tracking of the teacher's hand, and the path is actually travelled
    assert np.linalg.norm(demo.x_true - demo.x_path, axis=1).max() < 0.03
    assert np.linalg.norm(demo.x_true[-1] - waypoints[-1]) < 0.01
    assert np.linalg.norm(demo.x_true[0] - waypoints[0]) < 1e-6
    # the teacher did the work: force along the motion, zero-ish at rest at the start
    assert np.abs(demo.force).max() > 1.0
    v_path = np.gradient(demo.x_path, demo.t, axis=0)
    assert np.mean(np.sum(demo.force * v_path, axis=1)) > 0


@pytest.mark.robots
def test_redundancy_resolution_changes_the_joints_not_the_path(demos):
    low, high = demos
    assert np.linalg.norm(low.x_true - high.x_true, axis=1).max() < 0.03
    assert np.abs(high.q_true[-1, 2] - low.q_true[-1, 2]) > 0.2


@pytest.mark.robots
def test_sensor_noise_is_gaussian_with_the_given_scale_and_reproducible(wam, waypoints, demos):
    from robots import teaching

    demo = demos[0]
    eq = demo.q - demo.q_true
    ex = demo.x - demo.x_true
    assert abs(eq.std() / 1e-4 - 1.0) < 0.15 and abs(eq.mean()) < 3e-5
    assert abs(ex.std() / 5e-4 - 1.0) < 0.15
    again = teaching.kinesthetic_teaching(wam, waypoints, 0.5, q0=wam.home, random_state=7)
    again2 = teaching.kinesthetic_teaching(wam, waypoints, 0.5, q0=wam.home, random_state=7)
    other = teaching.kinesthetic_teaching(wam, waypoints, 0.5, q0=wam.home, random_state=8)
    np.testing.assert_array_equal(again.q, again2.q)
    assert not np.array_equal(again.q, other.q)
    np.testing.assert_array_equal(again.q_true, other.q_true)


@pytest.mark.robots
def test_waypoint_path_is_minimum_jerk_and_starts_and_ends_at_rest(waypoints):
    from robots.teaching import waypoint_path

    path = waypoint_path(waypoints, 2.0)
    np.testing.assert_allclose(path(0.0), waypoints[0], atol=1e-12)
    np.testing.assert_allclose(path(2.0), waypoints[-1], atol=1e-12)
    np.testing.assert_allclose(path(5.0), waypoints[-1], atol=1e-12)
    assert np.linalg.norm(path.velocity(0.0)) < 1e-12 and np.linalg.norm(path.velocity(2.0)) < 1e-12
    ts = np.linspace(0, 2, 401)
    P = np.array([path(t) for t in ts])
    V = np.array([path.velocity(t) for t in ts])
    dP = np.gradient(P, ts, axis=0)
    # away from the polyline's corner (where the direction jumps) velocity = dP/dt
    u = V / np.maximum(np.linalg.norm(V, axis=1, keepdims=True), 1e-12)
    same = np.ones(len(ts), bool)
    same[1:-1] = np.sum(u[:-2] * u[2:], axis=1) > 1 - 1e-9
    assert same.sum() > len(ts) - 5
    np.testing.assert_allclose(dP[5:-5][same[5:-5]], V[5:-5][same[5:-5]], atol=2e-3)
    # the path passes through the intermediate waypoint and stays on the polyline
    assert np.linalg.norm(P - waypoints[1], axis=1).min() < 2e-3
    def seg_dist(p, a, b):
        u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        return np.linalg.norm(p - (a + u[:, None] * (b - a)), axis=1)
    d = np.minimum(seg_dist(P, waypoints[0], waypoints[1]), seg_dist(P, waypoints[1], waypoints[2]))
    assert d.max() < 1e-9


@pytest.mark.robots
@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam", "icub"])
def test_motor_babbling_samples_reachable_poses_within_limits(name):
    import robots
    from robots.teaching import motor_babbling

    robot = robots.load(name)
    b = motor_babbling(robot, 2000, random_state=0)
    assert b.q.shape == (2000, robot.n_q) and b.X.shape == (2000, 4, 4) and b.x.shape == (2000, 3)
    assert np.all(b.q >= robot.lower) and np.all(b.q <= robot.upper)
    for i in (0, 999, 1999):
        np.testing.assert_allclose(b.X[i], robot.fk(b.q[i]), atol=1e-12)
    # uniform in each joint: the sample mean is the middle of the range
    mid = 0.5 * (robot.lower + robot.upper)
    assert np.all(np.abs(b.q.mean(axis=0) - mid) < 0.1 * (robot.upper - robot.lower))
    if name != "icub":
        from robots.dh import DH_TABLES

        tab = DH_TABLES[name]
        reach = sum(abs(a) for a in tab.a) + sum(abs(d) for d in tab.d[1:])
        shoulder = np.array([0.0, 0.0, tab.d[0]])
        assert np.linalg.norm(b.x - shoulder, axis=1).max() <= reach + 1e-9
    with_margin = motor_babbling(robot, 500, margin=0.2, random_state=1)
    lo = robot.lower + 0.2 * (robot.upper - robot.lower)
    assert np.all(with_margin.q >= lo)


@pytest.mark.robots
def test_teaching_and_babbling_bad_input(wam, waypoints):
    from robots import teaching

    with pytest.raises(ValueError, match="waypoints"):
        teaching.waypoint_path(np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError, match="coincide"):
        teaching.waypoint_path(np.zeros((3, 3)), 1.0)
    with pytest.raises(ValueError, match="duration"):
        teaching.kinesthetic_teaching(wam, waypoints, -1.0)
    with pytest.raises(ValueError, match="stiffness"):
        teaching.kinesthetic_teaching(wam, waypoints, 1.0, stiffness=0.0)
    with pytest.raises(ValueError, match="n_samples"):
        teaching.motor_babbling(wam, 0)
    with pytest.raises(ValueError, match="frame"):
        teaching.motor_babbling(wam, 10, frame="elbow_of_nobody")
    q = wam.home.copy()
    q[3] = 10.0
    with pytest.raises(ValueError, match="limits"):
        teaching.kinesthetic_teaching(wam, waypoints, 1.0, q0=q)


def test_arguments_checked_before_drake_is_needed():
    """The arguments are validated before Drake is imported, so these run without it."""
    from robots import teaching

    with pytest.raises(TypeError, match="robot"):
        teaching.kinesthetic_teaching("barrett_wam", np.zeros((2, 3)), 1.0)
    with pytest.raises(TypeError, match="robot"):
        teaching.motor_babbling(None, 10)
    with pytest.raises(ValueError, match="duration"):
        teaching.waypoint_path([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], float("nan"))
    with pytest.raises(ValueError, match="waypoints"):
        teaching.waypoint_path([[0.0, 0.0, 0.0]], 1.0)
    with pytest.raises(ValueError, match="waypoints"):
        teaching.waypoint_path([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]], 1.0)
    with pytest.raises(TypeError, match="waypoints"):
        teaching.waypoint_path("abc", 1.0)


def test_records_check_their_shapes():
    from robots.teaching import Babbling, Demonstration

    n, nq = 5, 7
    good = dict(t=np.arange(n) * 0.01, q=np.zeros((n, nq)), qdot=np.zeros((n, nq)), x=np.zeros((n, 3)),
                xdot=np.zeros((n, 3)), q_true=np.zeros((n, nq)), x_true=np.zeros((n, 3)),
                X_true=np.tile(np.eye(4), (n, 1, 1)), x_path=np.zeros((n, 3)), force=np.zeros((n, 3)))
    Demonstration(**good)
    with pytest.raises(ValueError, match="qdot"):
        Demonstration(**{**good, "qdot": np.zeros((n, nq + 1))})
    with pytest.raises(ValueError, match="X_true"):
        Demonstration(**{**good, "X_true": np.zeros((n, 3, 3))})
    with pytest.raises(ValueError, match="force"):
        Demonstration(**{**good, "force": np.full((n, 3), np.nan)})
    Babbling(q=np.zeros((n, nq)), X=np.tile(np.eye(4), (n, 1, 1)), x=np.zeros((n, 3)))
    with pytest.raises(ValueError, match="x"):
        Babbling(q=np.zeros((n, nq)), X=np.tile(np.eye(4), (n, 1, 1)), x=np.zeros((n - 1, 3)))


@pytest.mark.robots
def test_more_bad_input_with_a_robot(wam, waypoints):
    from robots import teaching

    with pytest.raises(ValueError, match="margin"):
        teaching.motor_babbling(wam, 10, margin=0.5)
    with pytest.raises(ValueError, match="margin"):
        teaching.motor_babbling(wam, 10, margin=float("nan"))
    with pytest.raises(ValueError, match="n_samples"):
        teaching.motor_babbling(wam, 10**12)
    with pytest.raises(TypeError, match="n_samples"):
        teaching.motor_babbling(wam, 10.0)
    with pytest.raises(TypeError, match="path"):
        teaching.kinesthetic_teaching(wam, 3.0, 1.0)
    with pytest.raises(ValueError, match="dt"):
        teaching.kinesthetic_teaching(wam, waypoints, 1e6, dt=1e-3)
    with pytest.raises(ValueError, match="path"):
        teaching.kinesthetic_teaching(wam, lambda t: np.zeros(2), 1.0)
