"""Damped-least-squares IK: success on FK-sampled targets, limits, null space, Drake cross-check."""

import numpy as np
import pytest

pytestmark = pytest.mark.robots


@pytest.fixture(scope="module")
def robot_map():
    import robots

    return {name: robots.load(name) for name in robots.ROBOT_NAMES}


def _errors(robot, q, target, frame=None):
    from robots.ik import rotation_error

    X = robot.fk(q, frame)
    return np.linalg.norm(X[:3, 3] - target[:3, 3]), np.linalg.norm(rotation_error(target[:3, :3], X[:3, :3]))


@pytest.mark.parametrize("name, n_targets", [("kuka_lwr4", 1000), ("barrett_wam", 1000), ("icub", 200)])
def test_dls_reaches_99_percent_of_random_reachable_targets_within_limits(robot_map, name, n_targets):
    from robots import ik

    robot = robot_map[name]
    Q = robot.random_configurations(n_targets, random_state=10)
    targets = robot.fk(Q)
    hits = 0
    for i, target in enumerate(targets):
        q = ik.solve(robot, target, random_state=i)
        assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
        ep, er = _errors(robot, q, target)
        hits += ep < 1e-3 and er < np.deg2rad(1.0)
    assert hits >= 0.99 * n_targets, f"{name}: {hits}/{n_targets}"


def test_position_only_target_and_null_space_posture(robot_map):
    from robots import ik

    robot = robot_map["barrett_wam"]
    p = robot.fk(robot.home)[:3, 3] + np.array([0.05, -0.05, 0.05])
    # two postures for the same position: the null-space task picks the redundancy
    post_a = robot.home.copy()
    post_b = robot.home.copy()
    post_b[2] += 0.8
    qa = ik.solve(robot, p, q0=robot.home, posture=post_a, null_gain=0.5, max_iter=300, stall_iter=300)
    qb = ik.solve(robot, p, q0=robot.home, posture=post_b, null_gain=0.5, max_iter=300, stall_iter=300)
    for q in (qa, qb):
        assert np.linalg.norm(robot.fk(q)[:3, 3] - p) < 1e-4
    assert abs(qb[2] - qa[2]) > 0.1
    assert np.linalg.norm(qb - post_b) < np.linalg.norm(qa - post_b)


def test_unreachable_target_reports_failure_and_stays_in_limits(robot_map):
    from robots import ik

    robot = robot_map["kuka_lwr4"]
    q, info = ik.solve(robot, np.array([3.0, 0.0, 0.5]), restarts=2, random_state=0, return_info=True)
    assert not info.success and info.pos_error > 1.0
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)


def test_adaptive_damping_is_bounded_at_a_singularity(robot_map):
    from robots.ik import dls_velocity

    robot = robot_map["kuka_lwr4"]
    q = np.zeros(7)  # stretched out: singular
    s = np.linalg.svd(robot.jacobian(q)[3:], compute_uv=False)
    assert s[-1] < 1e-9
    qdot = dls_velocity(robot, q, np.array([0.0, 0.0, -0.1]), limit_velocity=False)
    assert np.all(np.isfinite(qdot)) and np.linalg.norm(qdot) < 100.0
    # away from singularities the damping vanishes: the velocity is realised exactly
    J = robot.jacobian(robot.home)
    xdot = np.array([0.05, -0.02, 0.03])
    qdot = dls_velocity(robot, robot.home, xdot, J=J, limit_velocity=False)
    np.testing.assert_allclose(J[3:] @ qdot, xdot, atol=1e-12)
    # velocity limits are respected by uniform scaling
    qdot = dls_velocity(robot, robot.home, 100 * xdot)
    assert np.all(np.abs(qdot) <= robot.velocity_limits + 1e-12)


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam"])
def test_cross_check_against_drake_inverse_kinematics(robot_map, name):
    from robots import ik

    robot = robot_map[name]
    Q = robot.random_configurations(4, random_state=20, margin=0.1)
    n_drake = 0
    for i, target in enumerate(robot.fk(Q)):
        q_drake, drake_success = ik.solve_drake(robot, target)
        q_ours, info = ik.solve(robot, target, random_state=i, return_info=True)
        assert info.success
        if drake_success:
            n_drake += 1
            # both reach the same pose (the configurations may differ: the arms are redundant)
            for q in (q_drake, q_ours):
                ep, er = _errors(robot, q, target)
                assert ep < 2e-4 and er < 2e-3
            assert np.all(q_drake >= robot.lower - 1e-6) and np.all(q_drake <= robot.upper + 1e-6)
    assert n_drake >= 3, f"Drake's InverseKinematics solved only {n_drake}/4"


def test_ik_bad_input(robot_map):
    from robots import ik

    robot = robot_map["kuka_lwr4"]
    with pytest.raises(ValueError, match="target must have shape"):
        ik.solve_drake(robot, np.eye(3))
    with pytest.raises(ValueError, match="frame must be one of"):
        ik.solve_drake(robot, np.eye(4), frame="nose")
    with pytest.raises(ValueError, match="target"):
        ik.solve(robot, np.eye(3))
    with pytest.raises(ValueError, match="NaN"):
        ik.solve(robot, np.full(3, np.nan))
    with pytest.raises(ValueError, match="q0"):
        ik.solve(robot, np.zeros(3), q0=np.zeros(6))
    with pytest.raises(ValueError, match="frame"):
        ik.solve(robot, np.zeros(3), frame="nope")
    with pytest.raises(ValueError, match="xdot"):
        ik.dls_velocity(robot, robot.home, np.zeros(4))


def test_closed_form_3_row_damped_solve_equals_the_svd_form(robot_map):
    from robots.ik import damped_pinv_solve

    robot = robot_map["barrett_wam"]
    rng = np.random.default_rng(3)
    configs = np.vstack([robot.random_configurations(300, random_state=4), np.zeros((1, 7))])
    for q in configs:
        J = robot.jacobian(q)[3:]
        e, nv = rng.normal(size=3), rng.normal(size=7)
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        lam2 = (1 - (S[-1] / 0.05) ** 2) * 0.05**2 if S[-1] < 0.05 else 0.0
        ref = Vt.T @ ((S / (S * S + lam2)) * (U.T @ e))
        if S[-1] > 1e-6:
            ref = ref + nv - Vt.T @ (Vt @ nv)
            got = damped_pinv_solve(J, e, 0.05, 0.05, nv)
        else:
            got = damped_pinv_solve(J, e, 0.05, 0.05)
        np.testing.assert_allclose(got, ref, atol=1e-9 * max(1.0, np.abs(ref).max()))


def test_public_closed_form_solve_equals_the_svd_reference(robot_map):
    """damped_solve_xyz (the 1 kHz path of robots.sim) equals damped_pinv_solve_svd, the general
    damped pseudo-inverse, with and without damping, null-space vector and scale; damped_pinv_solve
    is damped_solve_xyz for (3, n) Jacobians and the SVD form otherwise, bit for bit."""
    from robots.ik import damped_pinv_solve, damped_pinv_solve_svd, damped_solve_xyz

    rng = np.random.default_rng(13)
    cases = []
    for name in ("barrett_wam", "icub"):
        robot = robot_map[name]
        Q = np.vstack([robot.random_configurations(100, random_state=14), np.zeros((1, robot.n_q))])
        cases += [robot.jacobian(q) for q in Q]
    cases += [rng.normal(size=(6, 3)) * [[1.0, 1.0, 1e-3]]]  # and random, nearly singular ones
    cases += [np.vstack([np.ones((1, n)), rng.normal(size=(2, n)) * 1e-2]) for n in (3, 5, 8) for _ in range(5)]
    n_damped = 0
    for J6 in cases:
        Jv = J6[3:] if J6.shape[0] == 6 else J6
        n = Jv.shape[1]
        smin = np.linalg.svd(Jv, compute_uv=False)[-1]
        n_damped += smin < 0.05
        e, nv = rng.normal(size=3), rng.normal(size=n)
        x, y, z = e.tolist()
        for lambda_max, epsilon, null_vector, scale in ((0.05, 0.05, None, 1.0), (0.1, 0.08, nv, 0.5),
                                                        (0.05, 0.05, nv, 1.0)):
            if null_vector is not None and smin < 1e-6:
                continue  # the null space of a rank-deficient J is decided by a threshold: not compared
            ref = damped_pinv_solve_svd(Jv, e, lambda_max, epsilon, null_vector, scale)
            got = damped_solve_xyz(Jv, x, y, z, lambda_max, epsilon, null_vector, scale)
            assert got.shape == (n,)
            np.testing.assert_allclose(got, ref, atol=1e-9 * max(1.0, np.abs(ref).max()))
            np.testing.assert_array_equal(damped_pinv_solve(Jv, e, lambda_max, epsilon, null_vector, scale), got)
        if J6.shape[0] == 6:
            e6 = rng.normal(size=6)
            np.testing.assert_array_equal(damped_pinv_solve(J6, e6, 0.05, 0.05, nv),
                                          damped_pinv_solve_svd(J6, e6, 0.05, 0.05, nv))
    assert n_damped >= 5  # the damped branch was exercised
    # the defaults are damped_pinv_solve's
    J = robot_map["barrett_wam"].jacobian(robot_map["barrett_wam"].home)[3:]
    np.testing.assert_array_equal(damped_solve_xyz(J, 0.1, -0.2, 0.3), damped_pinv_solve(J, np.array([0.1, -0.2, 0.3])))

