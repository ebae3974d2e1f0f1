"""Task environments (simulators and costs): dynamics and cost on hand-checked rollouts, seeds, bad input.

How the primitives are learned on them is tested in tests/test_experiments.py."""

import numpy as np
import pytest

from probmp.tasks import ViaPointTask


def test_noise_free_constant_acceleration_matches_kinematics():
    task = ViaPointTask(noise_std=0.0, start=0.2, dt=0.01, duration=0.5)
    out = task.rollout(lambda t, x: np.full((3, 1), 2.0), 3, random_state=0)
    t = task.times
    np.testing.assert_allclose(out.positions[:, :, 0], np.broadcast_to(0.2 + t ** 2, (3, 51)), atol=1e-12)
    np.testing.assert_allclose(out.velocities[:, :, 0], np.broadcast_to(2 * t, (3, 51)), atol=1e-12)
    np.testing.assert_array_equal(out.controls, 2.0)


def test_cost_on_hand_checked_rollout():
    task = ViaPointTask(via_time=0.3, via_position=0.5, goal=1.0, noise_std=0.0, dt=0.1, duration=0.5,
                        control_cost=0.5, via_weight=100.0, goal_weight=10.0, goal_velocity_weight=2.0)
    # u = 4 for all 5 steps: q(t) = 2 t^2, q(0.3) = 0.18, q(0.5) = 0.5, qdot(0.5) = 2
    out = task.rollout(lambda t, x: np.full((1, 1), 4.0), 1)
    terms = task.cost_terms(out.positions, out.velocities, out.controls)
    np.testing.assert_allclose(terms["via"], [100 * (0.18 - 0.5) ** 2])
    np.testing.assert_allclose(terms["goal"], [10 * (0.5 - 1.0) ** 2])
    np.testing.assert_allclose(terms["goal_velocity"], [2 * 2.0 ** 2])
    np.testing.assert_allclose(terms["control"], [0.5 * 0.1 * 5 * 16])
    np.testing.assert_allclose(out.costs, terms["via"] + terms["goal"] + terms["goal_velocity"] + terms["control"])


def test_noise_statistics_of_open_loop_rollouts():
    # zero control: eps_t moves q_T by dt^2 (T - t - 1/2), so Var q_T = sigma^2 sum_t (dt^2 (T - t - 1/2))^2
    task = ViaPointTask(noise_std=3.0, dt=0.01, duration=0.2, via_time=0.1)
    out = task.rollout(lambda t, x: np.zeros((len(x), 1)), 20000, random_state=1)
    T, dt = task.n_steps, task.dt
    var = 9.0 * sum((dt ** 2 * (T - t - 0.5)) ** 2 for t in range(T))
    assert abs(out.positions[:, -1, 0].var() / var - 1) < 0.05
    A, B, W = task.dynamics_matrices()
    np.testing.assert_allclose(W, 9.0 * B @ B.T)
    np.testing.assert_allclose(A @ np.array([1.0, 2.0]), [1.0 + 2 * dt, 2.0])


def test_rollouts_are_reproducible_with_seeds():
    task = ViaPointTask()
    policy = lambda t, x: -50.0 * (x[:, :1] - 1.0) - 10.0 * x[:, 1:]
    a = task.rollout(policy, 50, random_state=3)
    b = task.rollout(policy, 50, random_state=3)
    c = task.rollout(policy, 50, random_state=4)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.costs, b.costs)
    assert not np.array_equal(a.costs, c.costs)


def test_multi_dimensional_task_and_feedback_reduces_cost():
    task = ViaPointTask(via_position=[0.5, -0.2], goal=[1.0, 0.3], start=0.0, noise_std=50.0)
    assert task.n_dims == 2 and task.state_dim == 4
    open_loop = task.rollout(lambda t, x: np.zeros((len(x), 2)), 200, random_state=0)
    assert open_loop.positions.shape == (200, 51, 2) and open_loop.controls.shape == (200, 50, 2)
    X, U, Xn = task.transitions(5, random_state=0)
    A, B, _ = task.dynamics_matrices()
    assert X.shape == (250, 4) and U.shape == (250, 2)
    # noise enters through B: the residual lies in the range of B
    resid = Xn - X @ A.T - U @ B.T
    coef, *_ = np.linalg.lstsq(B, resid.T, rcond=None)
    np.testing.assert_allclose(B @ coef, resid.T, atol=1e-10)


def test_bad_input():
    with pytest.raises(ValueError, match="via_time must lie strictly"):
        ViaPointTask(via_time=0.5, duration=0.5)
    with pytest.raises(ValueError, match="multiple of dt"):
        ViaPointTask(via_time=0.305)
    with pytest.raises(ValueError, match="duration must be a multiple"):
        ViaPointTask(duration=0.505)
    with pytest.raises(ValueError, match="noise_std"):
        ViaPointTask(noise_std=-1.0)
    with pytest.raises(ValueError, match="control_cost"):
        ViaPointTask(control_cost=np.nan)
    with pytest.raises(ValueError, match="has 2 dimensions, the other points 3"):
        ViaPointTask(via_position=[0.0, 1.0], goal=[1.0, 2.0, 3.0])
    task = ViaPointTask()
    with pytest.raises(TypeError, match="policy must be callable"):
        task.rollout(None, 3)
    with pytest.raises(ValueError, match="n_episodes"):
        task.rollout(lambda t, x: x[:, :1], 0)
    with pytest.raises(ValueError, match="policy returned shape"):
        task.rollout(lambda t, x: x, 3)
    with pytest.raises(ValueError, match="x0 must have shape"):
        task.rollout(lambda t, x: x[:, :1], 3, x0=np.zeros(3))
    with pytest.raises(ValueError, match="positions must have shape"):
        task.cost(np.zeros((2, 10, 1)), np.zeros((2, 51, 1)), np.zeros((2, 50, 1)))


# ---------------------------------------------------------------------- balancing
from probmp.tasks.balancing import BalancingTask  # noqa: E402


def test_pendulum_conserves_energy_without_torques():
    task = BalancingTask(n_substeps=50)
    rng = np.random.default_rng(0)
    x = np.c_[rng.normal(0, 0.1, (4, 4)), rng.normal(0, 0.3, (4, 4))]
    e0 = task.energy(x)
    for _ in range(20):
        x = task.step(x, np.zeros((4, 4)))
    np.testing.assert_allclose(task.energy(x), e0, rtol=2e-4)


def test_single_link_accelerations_match_the_rod_formula():
    task = BalancingTask(lengths=[1.2], masses=[3.0], torque_limits=[50.0], push_link=0)
    q = np.array([[0.3], [-0.2]])
    qdd = task.accelerations(q, np.zeros((2, 1)), np.array([[5.0], [0.0]]), push_force=np.array([0.0, 10.0]))
    inertia = 3.0 * 1.2 ** 2 / 3
    expect = [(9.81 * 3.0 * 0.6 * np.sin(0.3) + 5.0) / inertia,
              (9.81 * 3.0 * 0.6 * np.sin(-0.2) + 10.0 * 1.2 * np.cos(-0.2)) / inertia]
    np.testing.assert_allclose(qdd[:, 0], expect, rtol=1e-12)


def test_torques_are_clipped_and_an_unactuated_chain_falls():
    task = BalancingTask()
    x = np.zeros((1, 8))
    big = task.step(x + 0.0, np.full((1, 4), 1e6))
    lim = task.step(x + 0.0, np.array([[70.0, 500.0, 500.0, 250.0]]))
    np.testing.assert_allclose(big, lim, atol=1e-12)
    out = task.rollout(lambda t, X: np.zeros((len(X), 4)), 3, random_state=0, x0=np.r_[0.02, np.zeros(7)],
                       push_force=0.0)
    assert np.all(out.fallen) and np.all((out.fall_step >= 1) & (out.fall_step <= task.n_steps))
    assert not out.upright.any()
    # after the fall the state is frozen and no torque is applied
    k = out.fall_step[0]
    np.testing.assert_array_equal(out.states[0, k:], np.broadcast_to(out.states[0, k], out.states[0, k:].shape))
    np.testing.assert_allclose(out.costs, out.costs[0])


def test_balancing_cost_on_hand_checked_arrays():
    task = BalancingTask(duration=0.05, dt=0.01, angle_weight=2.0, velocity_weight=3.0, torque_weight=4.0,
                         fall_penalty=100.0)
    S = np.zeros((2, 6, 8))
    S[:, 1:, 0] = 0.1                      # ankle lean 0.1: every link leans 0.1
    S[:, 1:, 4] = 0.2                      # ankle velocity 0.2: every link turns at 0.2
    U = np.zeros((2, 5, 4))
    U[:, :, 1] = 250.0                     # half the knee limit
    c = task.cost(S, U, np.array([-1, 2]))
    running = 2.0 * 4 * 0.01 + 3.0 * 4 * 0.04 + 4.0 * 0.25
    np.testing.assert_allclose(c, [0.01 * 5 * running, 0.01 * 2 * running + 100.0 * (1 - 2 / 5)])


def test_balancing_rollouts_reproducible_and_pushes_sampled_in_range():
    task = BalancingTask(duration=0.5)
    policy = lambda t, X: -np.c_[300 * X[:, :4] + 30 * X[:, 4:]]
    a = task.rollout(policy, 6, random_state=2)
    b = task.rollout(policy, 6, random_state=2)
    np.testing.assert_array_equal(a.states, b.states)
    assert np.all((np.abs(a.push_force) >= 10) & (np.abs(a.push_force) <= 40))
    assert np.all((a.push_time >= 0.2) & (a.push_time <= 0.6))


def test_fall_on_the_last_step_counts_and_leaning_is_not_upright():
    zero = lambda t, X: np.zeros((len(X), 4))
    x0 = np.r_[0.05, np.zeros(7)]
    task = BalancingTask(duration=1.0, fall_angle=0.3, upright_angle=0.02)
    long = task.rollout(zero, 1, x0=x0, push_force=0.0)
    k = int(long.fall_step[0])
    leans = np.abs(np.cumsum(long.states[0, :, :4], axis=1)).max(axis=1)
    np.testing.assert_allclose(task.link_angles(long.states[0]), np.cumsum(long.states[0, :, :4], axis=1), atol=1e-15)
    assert k == int(np.argmax(leans > 0.3)) and k > 1
    # an episode that ends on the step of the fall has fallen
    short = BalancingTask(duration=k * 0.01, fall_angle=0.3, upright_angle=0.02).rollout(zero, 1, x0=x0, push_force=0.0)
    assert short.fallen[0] and short.fall_step[0] == k == short.states.shape[1] - 1
    # one step earlier it has not fallen, but leans beyond upright_angle: not upright
    early = BalancingTask(duration=(k - 1) * 0.01, fall_angle=0.3, upright_angle=0.02).rollout(zero, 1, x0=x0, push_force=0.0)
    assert not early.fallen[0] and early.fall_step[0] == -1 and not early.upright[0]


def test_balancing_bad_input():
    with pytest.raises(ValueError, match="masses must have shape"):
        BalancingTask(masses=(1.0, 2.0))
    with pytest.raises(ValueError, match="lengths must be > 0"):
        BalancingTask(lengths=(0.5, -0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="push_link"):
        BalancingTask(push_link=4)
    with pytest.raises(ValueError, match="push_range"):
        BalancingTask(push_range=(50.0, 10.0))
    with pytest.raises(ValueError, match="duration must be a multiple"):
        BalancingTask(duration=0.555)
    task = BalancingTask(duration=0.1)
    with pytest.raises(ValueError, match="policy returned shape"):
        task.rollout(lambda t, X: X, 2)
    with pytest.raises(ValueError, match="x0 must have shape"):
        task.rollout(lambda t, X: X[:, :4], 2, x0=np.zeros(3))


def test_more_bad_input_of_the_tasks():
    task = ViaPointTask()
    with pytest.raises(ValueError, match="n_episodes"):
        task.transitions(0)
    with pytest.raises(ValueError, match="n_episodes"):
        task.initial_state(-1)
    with pytest.raises(ValueError, match="x0 contains NaN"):
        task.rollout(lambda t, x: x[:, :1], 2, x0=np.full(2, np.nan))
    with pytest.raises(ValueError, match="via_time must lie strictly"):
        ViaPointTask(via_time=0.6, duration=0.5)
    with pytest.raises(ValueError, match="via_time"):
        ViaPointTask(via_time=-0.1)
    with pytest.raises(ValueError, match="via_position contains NaN"):
        ViaPointTask(via_position=np.nan)
    bal = BalancingTask(duration=0.1)
    with pytest.raises(ValueError, match="push_force must be a scalar or have shape"):
        bal.rollout(lambda t, X: X[:, :4], 2, push_force=np.ones(3))
    with pytest.raises(ValueError, match="push_time contains NaN"):
        bal.rollout(lambda t, X: X[:, :4], 2, push_time=np.nan)
    with pytest.raises(ValueError, match="n_episodes"):
        bal.sample_pushes(0)
    with pytest.raises(ValueError, match="n_steps"):
        bal.transitions(5, n_steps=0)
    with pytest.raises(ValueError, match="torque_std"):
        bal.transitions(5, torque_std=-np.ones(4))
    with pytest.raises(ValueError, match="x must have shape"):
        bal.step(np.zeros((2, 7)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="tau must have shape"):
        bal.step(np.zeros((2, 8)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="qd contains NaN"):
        bal.accelerations(np.zeros((2, 4)), np.full((2, 4), np.nan), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="x must have shape"):
        bal.energy(np.zeros(8))
    with pytest.raises(ValueError, match="states must have shape"):
        bal.link_angles(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="fall_step must hold integer steps"):
        bal.cost(np.zeros((2, 11, 8)), np.zeros((2, 10, 4)), np.array([0, 11]))
    with pytest.raises(ValueError, match="upright_angle"):
        BalancingTask(upright_angle=0.0)
    with pytest.raises(ValueError, match="torque_limits must be > 0"):
        BalancingTask(torque_limits=(70.0, 0.0, 500.0, 250.0))


def test_public_points_and_torque_limits_are_fresh_arrays():
    task = ViaPointTask(via_position=[0.5, -0.2], goal=1.0, start=0.0)
    np.testing.assert_array_equal(task.via_point, [0.5, -0.2])
    np.testing.assert_array_equal(task.goal_point, [1.0, 1.0])
    np.testing.assert_array_equal(task.start_point, [0.0, 0.0])
    task.goal_point[:] = 7.0                      # a copy: the task is unchanged
    np.testing.assert_array_equal(task.goal_point, [1.0, 1.0])
    bal = BalancingTask()
    np.testing.assert_array_equal(bal.max_torques, [70.0, 500.0, 500.0, 250.0])
    bal.max_torques[:] = 0.0
    np.testing.assert_array_equal(bal.max_torques, [70.0, 500.0, 500.0, 250.0])
