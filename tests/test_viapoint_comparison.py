"""PMP vs DMP on the via-point task: the principle (exact model) and a small learned comparison.

The full comparison (20000 episodes per method, 1000 evaluation rollouts) is
``benchmarks/viapoint.py``; here a 3000-episode budget, which already separates the two.
"""

import numpy as np
import pytest

from probmp.dmp_tracking import TrackingPolicy
from probmp.feedback import BatchedFeedbackPolicy, LinearFeedbackPolicy
from probmp.experiments.viapoint import ViaPointSettings, learn_primitives, optimal_pmp, variance_profile
from probmp.tasks.viapoint import ViaPointTask


@pytest.mark.parametrize("control_cost", [0.1, 0.5, 2.0])
def test_time_varying_feedback_beats_constant_gain_tracking_of_the_same_mean(control_cost):
    # minimum intervention: the LQG-optimal PMP against PD trackers of its own mean movement
    task = ViaPointTask(control_cost=control_cost)
    policy = optimal_pmp(task).policy(task.initial_state(1)[0])
    mean = ViaPointTask(control_cost=control_cost, noise_std=0.0).rollout(policy, 1)
    Y, Yd = mean.positions[:, :-1], mean.velocities[:, :-1]
    ff = mean.controls
    pmp_out = task.rollout(policy, 2000, random_state=1)
    best = None
    for kp in (30.0, 100.0, 300.0, 1000.0):
        for kd in (5.0, 20.0, 60.0):
            pd = TrackingPolicy(Y[0], Yd[0], ff[0], kp, kd)
            out = task.rollout(pd, 2000, random_state=1)
            if best is None or out.costs.mean() < best[0].costs.mean():
                best = (out, kp, kd)
    pd_out = best[0]
    assert pmp_out.costs.mean() < pd_out.costs.mean()
    p = variance_profile(pmp_out.positions, task.via_step)
    q = variance_profile(pd_out.positions, task.via_step)
    assert p["at_via"] < q["at_via"]
    assert p["max_before_via"] > q["max_before_via"]


@pytest.mark.parametrize("seed", range(3))
def test_optimal_pmp_cost_is_the_task_cost(seed):
    rng = np.random.default_rng(seed)
    task = ViaPointTask(via_position=rng.uniform(-1, 1, 2), goal=rng.uniform(-1, 1, 2), noise_std=0.0,
                        control_cost=rng.uniform(0.1, 2), via_weight=rng.uniform(1, 1e4),
                        goal_weight=rng.uniform(1, 1e4), goal_velocity_weight=rng.uniform(0, 10))
    out = task.rollout(lambda t, x: rng.normal(0, 5, (len(x), 2)), 4)
    states = np.concatenate([out.positions, out.velocities], axis=2)
    np.testing.assert_allclose(optimal_pmp(task).cost().evaluate(states, out.controls), out.costs, rtol=1e-12)
    np.testing.assert_array_equal(task.true_dynamics().A_, task.dynamics_matrices()[0])


def test_batched_feedback_matches_single_policies():
    task = ViaPointTask()
    pmp = optimal_pmp(task)
    x0 = task.initial_state(1)[0]
    p1 = pmp.policy(x0)
    p2 = pmp.with_theta(pmp.get_theta() + np.r_[0.02, 0.1, 0, 0, 0, 0, 0]).policy(x0)
    batch = BatchedFeedbackPolicy.from_policies([p1, p2], repeat=3)
    X = np.random.default_rng(0).normal(size=(6, 2))
    U = batch(7, X)
    np.testing.assert_allclose(U[:3], p1(7, X[:3]), atol=1e-12)
    np.testing.assert_allclose(U[3:], p2(7, X[3:]), atol=1e-12)
    assert isinstance(p1, LinearFeedbackPolicy)


def test_learned_pmp_beats_learned_dmp_with_the_same_budget():
    task = ViaPointTask()
    learned = learn_primitives(task, ViaPointSettings(max_episodes=3000), random_state=0)
    assert learned.pmp_result.n_episodes + learned.n_explore <= 3000
    assert learned.dmp_result.n_episodes <= 3000
    pmp = task.rollout(learned.pmp_policy(1000), 1000, random_state=123)
    dmp = task.rollout(learned.dmp_policy(1000), 1000, random_state=123)
    assert pmp.costs.mean() <= 0.92 * dmp.costs.mean()
    # the learned intermediate via-point sits near the task's via-point
    params = learned.pmp_theta()
    assert abs(params["via0.time"] - task.via_time) < 0.05
    np.testing.assert_allclose(learned.pmp.get_theta(), learned.pmp_result.params, rtol=1e-12)
    # learning curves decrease
    assert learned.pmp_result.costs[-5:].mean() < learned.pmp_result.costs[0]
    assert learned.dmp_result.costs[-5:].mean() < learned.dmp_result.costs[0]


def test_learn_primitives_bad_input():
    with pytest.raises(TypeError, match="ViaPointTask"):
        learn_primitives("task")
    with pytest.raises(ValueError, match="n_explore"):
        learn_primitives(ViaPointTask(), ViaPointSettings(n_explore=0))
    with pytest.raises(TypeError, match="settings must be ViaPointSettings"):
        learn_primitives(ViaPointTask(), 3000)
    with pytest.raises(ValueError, match="margin"):
        variance_profile(np.zeros((3, 11, 1)), via_step=1)
    with pytest.raises(ValueError, match="control_cost > 0"):
        optimal_pmp(ViaPointTask(control_cost=0.0))
