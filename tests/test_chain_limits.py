"""The controller's joint-limit-aware damped step (robots._chain_kernels.limit_aware_velocity):
the existing step where no limit is active, its numpy reference, and the task it saves at a limit."""

import numpy as np
import pytest

pytestmark = pytest.mark.robots

DT = 1e-3


@pytest.fixture(scope="module")
def robot_map():
    import robots

    return {name: robots.load(name) for name in ("icub", "kuka_lwr4")}


def _jacobian(robot, q):
    from robots import _chain_kernels as kern
    from robots.chain import chain_for

    J6, T = np.zeros((6, robot.n_q)), np.eye(4)
    kern.fk_jacobian_one(*chain_for(robot).arrays(), q, J6, T)
    return J6, T


def _mid_configuration(robot, rng):
    """A configuration in the middle half of every joint's range."""
    lo, hi = robot.lower, robot.upper
    return lo + (hi - lo) * rng.uniform(0.25, 0.75, robot.n_q)


@pytest.mark.parametrize("name", ["icub", "kuka_lwr4"])
def test_no_active_limit_gives_the_existing_step_bit_for_bit(robot_map, name):
    from robots import _chain_kernels as kern
    from robots.chain import chain_for

    robot = robot_map[name]
    arrays = chain_for(robot).arrays()
    inv_vlim = 1.0 / robot.velocity_limits
    rng = np.random.default_rng(0)
    checked = 0
    for trial in range(40):
        q = _mid_configuration(robot, rng)
        orientation = bool(trial % 2)
        use_nv = trial % 4 < 2
        limit = trial % 3 != 0
        xdot = rng.normal(scale=0.3, size=6 if orientation else 3)
        nv = 0.5 * (robot.home - q) if use_nv else q
        J6, _ = _jacobian(robot, q)
        old = kern.dls_velocity_step(*arrays, q, xdot, orientation, 0.05, 0.05, nv, use_nv, inv_vlim, limit)
        assert np.all(q + DT * old > robot.lower) and np.all(q + DT * old < robot.upper)  # no limit is active
        new = kern.limit_aware_velocity(J6, xdot, orientation, q, robot.lower, robot.upper, DT, 0.05, 0.05, nv,
                                        use_nv, inv_vlim, limit)
        np.testing.assert_array_equal(new, old)
        checked += 1
    assert checked == 40


@pytest.mark.parametrize("name", ["icub", "kuka_lwr4"])
def test_kernel_agrees_with_the_numpy_reference_and_never_passes_a_limit(robot_map, name):
    from robots import _chain_kernels as kern
    from robots.ik_reference import limit_aware_velocity_reference

    robot = robot_map[name]
    lo, hi, vlim = robot.lower, robot.upper, robot.velocity_limits
    rng = np.random.default_rng(1)
    dropped = 0
    for trial in range(60):
        q = _mid_configuration(robot, rng)
        at = rng.choice(robot.n_q, size=1 + trial % 3, replace=False)
        q[at] = np.where(rng.uniform(size=at.size) < 0.5, lo[at], hi[at])  # some joints on a limit
        orientation = bool(trial % 2)
        use_nv = trial % 4 < 2
        limit = trial % 3 != 0
        xdot = rng.normal(scale=0.5, size=6 if orientation else 3)
        nv = 0.5 * (robot.home - q) if use_nv else np.zeros(robot.n_q)
        J6, _ = _jacobian(robot, q)
        dq = kern.limit_aware_velocity(J6, xdot, orientation, q, lo, hi, DT, 0.05, 0.05, nv, use_nv, 1.0 / vlim,
                                       limit)
        ref = limit_aware_velocity_reference(J6 if orientation else J6[3:], xdot, q, lo, hi, DT,
                                             null_vector=nv if use_nv else None,
                                             velocity_limits=vlim if limit else None)
        np.testing.assert_allclose(dq, ref, rtol=1e-7, atol=1e-9)
        q_new = q + DT * dq
        assert np.all(q_new >= lo) and np.all(q_new <= hi)
        if limit:
            assert np.all(np.abs(dq) <= vlim * (1 + 1e-12))
        dropped += np.any(dq[at] == 0.0)
    assert dropped > 10  # the limits were active in many trials


def _task_error(J, xdot, q, dq, lo, hi):
    """‖ẋ − J q̇_eff‖ with q̇_eff the motion the clipped integration realises."""
    return np.linalg.norm(xdot - J @ ((np.clip(q + DT * dq, lo, hi) - q) / DT))


@pytest.mark.parametrize("name", ["icub", "kuka_lwr4"])
def test_aware_step_reduces_the_task_error_more_than_clip_after_step(robot_map, name):
    """A joint on a limit, a task velocity that the free step would realise by pushing it outward:
    the damped step clipped after the fact loses that joint's part of the task; the aware step gives it
    to the other joints (a least-squares step on their columns: never worse, here better in every case)."""
    from robots import _chain_kernels as kern

    robot = robot_map[name]
    lo, hi, n = robot.lower, robot.upper, robot.n_q
    rng = np.random.default_rng(2)
    gains = []
    for trial in range(40):
        q = _mid_configuration(robot, rng)
        J6, _ = _jacobian(robot, q)
        orientation = bool(trial % 2)
        J = J6 if orientation else J6[3:]
        j = rng.choice(np.flatnonzero(np.abs(J).sum(axis=0) > 1e-6))
        upper = rng.uniform() < 0.5
        q[j] = hi[j] if upper else lo[j]
        J6, _ = _jacobian(robot, q)
        J = J6 if orientation else J6[3:]
        push = np.zeros(n)
        push[j] = 1.0 if upper else -1.0
        xdot = J @ (0.5 * push + 0.1 * rng.normal(size=n))
        zeros = np.zeros(n)
        plain = kern.damped_velocity(J6, xdot, orientation, 0.05, 0.05, zeros, False)
        if plain[j] * push[j] <= 0:  # the free step does not push the limited joint outward: no case
            continue
        aware = kern.limit_aware_velocity(J6, xdot, orientation, q, lo, hi, DT, 0.05, 0.05, zeros, False, zeros,
                                          False)
        e_clip = _task_error(J, xdot, q, plain, lo, hi)
        e_aware = _task_error(J, xdot, q, aware, lo, hi)
        free = aware != 0.0
        if np.linalg.svd(J[:, free], compute_uv=False)[-1] >= 0.05:  # undamped: least squares on the free columns
            assert e_aware < e_clip, (trial, e_aware, e_clip)
        gains.append(1.0 - e_aware / e_clip)
    gains = np.array(gains)
    assert len(gains) >= 20
    assert np.mean(gains > 0) >= 0.9 and np.median(gains) > 0.1, gains


def test_orientation_servo_with_the_wrist_on_a_limit_converges_where_clip_stalls(robot_map):
    """The catching failure in small: the iCub hand servoed to an orientation that needs a wrist joint
    past its limit; 1 s at 1 kHz of the controller's loop (damped step, velocity limits, clipped
    integration) with each step. The aware step ends closer to the target pose."""
    from robots import _chain_kernels as kern
    from robots.chain import chain_for
    from robots.ik import rotation_error

    robot = robot_map["icub"]
    arrays = chain_for(robot).arrays()
    lo, hi = robot.lower, robot.upper
    inv_vlim = 1.0 / robot.velocity_limits
    q0 = np.clip(robot.home, lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo))
    j = robot.joint_names.index("r_wrist_yaw")  # the chain's last joint
    q0[j] = hi[j]
    beyond = q0.copy()
    beyond[j] = hi[j] + 0.4
    T_t = _jacobian(robot, beyond)[1]
    errors = {}
    for aware in (False, True):
        q = q0.copy()
        for _ in range(1000):
            J6, T = _jacobian(robot, q)
            xdot = np.concatenate([5.0 * rotation_error(T_t[:3, :3], T[:3, :3]), 5.0 * (T_t[:3, 3] - T[:3, 3])])
            if aware:
                dq = kern.limit_aware_velocity(J6, xdot, True, q, lo, hi, DT, 0.05, 0.05, q, False, inv_vlim, True)
            else:
                dq = kern.dls_velocity_step(*arrays, q, xdot, True, 0.05, 0.05, q, False, inv_vlim, True)
            q = np.clip(q + DT * dq, lo, hi)
        T = _jacobian(robot, q)[1]
        errors[aware] = (np.linalg.norm(rotation_error(T_t[:3, :3], T[:3, :3])), np.linalg.norm(T_t[:3, 3] - T[:3, 3]))
    assert errors[True][0] + errors[True][1] / 0.1 < 0.5 * (errors[False][0] + errors[False][1] / 0.1), errors
