"""Experiment protocols (probmp.experiments): search spaces, objectives, settings, the learning pipeline.

The learned via-point comparison itself is tests/test_viapoint_comparison.py.
"""

import dataclasses

import numpy as np
import pytest

from probmp.dmp_tracking import DMPTrackingParameters, TrackingPolicy
from probmp.experiments import balancing, viapoint
from probmp.experiments.comparison import (ComparisonSettings, DMPSearchSpace, LearnedPrimitives, PMPSearchSpace,
                                           episode_objective, kind_bounds, kind_sigma)
from probmp.feedback import BatchedFeedbackPolicy
from probmp.policy_search import PolicySearchResult
from probmp.tasks import BalancingTask, ViaPointTask


def fixed_result(theta):
    """A PolicySearchResult that 'learned' ``theta`` (for tests of what is done with a result)."""
    theta = np.asarray(theta, dtype=float)
    return PolicySearchResult(params=theta, best_params=theta, best_cost=0.0, episodes=np.array([1]),
                              costs=np.array([0.0]), n_episodes=1, n_generations=1)


# ---------------------------------------------------------------------- via-point
def test_via_point_dmp_tracking_round_trip_and_policy():
    task = ViaPointTask(noise_std=0.0)
    space = viapoint.ViaPointDMP(task, n_weights_per_dim=6)
    params, theta0 = space.tracking, space.theta0
    assert isinstance(params, DMPTrackingParameters) and isinstance(space, DMPSearchSpace)
    assert params.n_params == len(theta0) == len(space.theta_names()) == 9
    assert space.bounds is None and space.dmp is params.dmp
    np.testing.assert_array_equal(space.sigma0, np.r_[np.full(6, 200.0), 0.2, 0.5, 0.5])
    w, g, kp, kd = params.unpack(theta0)
    np.testing.assert_allclose(g, [[1.0]])
    np.testing.assert_allclose(kp, [[100.0]])
    np.testing.assert_allclose(params.pack(w[0], g[0], kp[0], kd[0]), theta0)
    # the batched policy runs candidate i in episodes i*repeat .. i*repeat + repeat - 1
    thetas = np.stack([theta0, theta0 + np.r_[np.full(6, 50.0), 0.1, 0.0, 0.0]])
    policy = space.policy(thetas, repeat=3)
    assert isinstance(policy, TrackingPolicy)
    out = task.rollout(policy, 6)
    np.testing.assert_allclose(out.costs[:3], out.costs[0])
    assert out.costs[3] != out.costs[0]
    # with perfect feed-forward and no noise the mass follows the DMP's reference closely
    Y, _, _ = params.references(theta0)
    assert np.max(np.abs(out.positions[0, :-1, 0] - Y[0, :, 0])) < 0.01


def test_dmp_objective_is_vectorised_over_candidates_and_episodes():
    task = ViaPointTask()
    space = viapoint.ViaPointDMP(task)
    objective = viapoint.objective(task, space)
    thetas = np.stack([space.theta0, space.theta0])
    costs = objective(thetas, 400, np.random.default_rng(0))
    assert costs.shape == (2,)
    assert abs(costs[0] / costs[1] - 1) < 0.15   # same candidate, independent noise
    # the objective is the mean of the task's rollouts of the batched policy with the same noise
    direct = task.rollout(space.policy(thetas, 400), 800, np.random.default_rng(0)).costs.reshape(2, 400).mean(axis=1)
    np.testing.assert_array_equal(costs, direct)


def test_via_point_pmp_space_box_step_sizes_and_policy():
    task = ViaPointTask()
    space = viapoint.ViaPointPMP(task, viapoint.learn_dynamics(task, 20, random_state=0))
    assert isinstance(space, PMPSearchSpace)
    names = space.theta_names()
    assert names == space.template.theta_names() and len(names) == space.n_params == 7
    assert space.theta_kinds() == ["time", "target", "log", "time", "target", "log", "log"]
    np.testing.assert_array_equal(space.sigma0, [0.05, 0.2, 1.0, 0.05, 0.2, 1.0, 1.0])
    lo, hi = space.bounds
    np.testing.assert_array_equal(lo, [0.01, -np.inf, -30, 0.01, -np.inf, -30, -30])
    np.testing.assert_array_equal(hi, [0.5, np.inf, 30, 0.5, np.inf, 30, 30])
    # the guess: the intermediate via-point at half the duration on the straight line, the goal at the end
    np.testing.assert_allclose(space.theta0[[0, 1, 3, 4]], [0.25, 0.5, 0.5, 1.0])
    np.testing.assert_allclose(space.theta0[[2, 5, 6]], np.log([1e3, 1e3, 0.01]))
    theta1 = space.theta0 + np.r_[0.05, 0.1, 0, 0, 0, 0, 0]
    policy = space.policy(np.stack([space.theta0, theta1]), repeat=2)
    assert isinstance(policy, BatchedFeedbackPolicy) and policy.n_episodes == 4
    single = space.primitive(theta1).policy(space.x0)
    np.testing.assert_array_equal(policy.gains[1], single.gains)
    np.testing.assert_array_equal(space.template.get_theta(), space.theta0)     # the template is unchanged


def test_a_degenerate_pmp_candidate_costs_inf_and_the_others_are_unaffected():
    task = ViaPointTask()
    space = viapoint.ViaPointPMP(task, task.true_dynamics())
    bad = space.theta0.copy()
    bad[-1] = -800.0                       # control cost exp(-800) = 0: no plan
    with pytest.raises(ValueError, match="control_cost"):
        space.policy(bad)
    policy, failed = space.search_policy(np.stack([space.theta0, bad]), repeat=3)
    np.testing.assert_array_equal(failed, [False, True])
    np.testing.assert_array_equal(policy.gains[1], 0.0)
    objective = viapoint.objective(task, space)
    costs = objective(np.stack([space.theta0, bad]), 50, np.random.default_rng(1))
    assert np.isfinite(costs[0]) and costs[1] == np.inf
    alone = objective(np.stack([space.theta0, space.theta0]), 50, np.random.default_rng(1))
    assert costs[0] == alone[0]
    np.testing.assert_array_equal(objective(np.stack([bad, bad]), 50, np.random.default_rng(1)), [np.inf, np.inf])


def test_optimal_pmp_cost_terms_follow_the_task():
    task = ViaPointTask(goal_velocity_weight=0.0)
    pmp = viapoint.optimal_pmp(task)
    assert len(pmp.via_points) == 2                       # the zero-weight goal velocity term is left out
    np.testing.assert_allclose([v.precision for v in pmp.via_points], [2e4, 2e4])
    assert pmp.control_cost == pytest.approx(2 * 0.5 * 0.01)
    assert len(viapoint.optimal_pmp(ViaPointTask(goal_velocity_weight=1.0)).via_points) == 3


def test_evaluate_gives_both_primitives_the_same_noise():
    task = ViaPointTask()
    pmp_space = viapoint.ViaPointPMP(task, task.true_dynamics())
    dmp_space = viapoint.ViaPointDMP(task)
    learned = LearnedPrimitives(task, pmp_space, fixed_result(pmp_space.theta0), dmp_space,
                                fixed_result(dmp_space.theta0), 20)
    settings = viapoint.ViaPointSettings(eval_episodes=30, eval_seed=7)
    out = viapoint.evaluate(learned, settings, seed=2)
    assert set(out) == {"pmp", "dmp"} and out["pmp"].costs.shape == (30,)
    np.testing.assert_array_equal(out["pmp"].costs, task.rollout(learned.pmp_policy(30), 30, 9).costs)
    np.testing.assert_array_equal(out["dmp"].costs, task.rollout(learned.dmp_policy(30), 30, 9).costs)
    assert learned.pmp_theta() == dict(zip(pmp_space.theta_names(), pmp_space.theta0.tolist()))
    assert list(learned.dmp_theta()) == dmp_space.theta_names()
    np.testing.assert_array_equal(learned.pmp.get_theta(), pmp_space.theta0)


# ---------------------------------------------------------------------- balancing
def test_pmp_feedback_survives_a_push_that_topples_pd_tracking():
    task = BalancingTask()
    dynamics = balancing.learn_dynamics(task, 500, random_state=0)
    np.testing.assert_allclose(dynamics.A_[:4, :4], np.eye(4), atol=0.05)
    pmp = balancing.BalancingPMP(task, dynamics)
    assert len(pmp.full_theta(pmp.theta0)) == len(pmp.template.theta_names())
    push = np.array([80.0, -80.0])
    out = task.rollout(pmp.policy(pmp.theta0, repeat=2), 2, push_force=push, push_time=0.3)
    assert not out.fallen.any() and out.upright.all()
    dmp = balancing.BalancingDMP(task)
    pd = task.rollout(dmp.policy(dmp.theta0[None], repeat=2), 2, push_force=push, push_time=0.3)
    assert pd.fallen.all()
    # without a push both stay up
    assert not task.rollout(dmp.policy(dmp.theta0[None], repeat=2), 2, push_force=0.0).fallen.any()


def test_balancing_pmp_compact_parameters():
    task = BalancingTask(duration=0.5)
    pmp = balancing.BalancingPMP(task, balancing.learn_dynamics(task, 200, random_state=1))
    assert pmp.n_params == 6 and len(pmp.theta_names()) == 6
    np.testing.assert_array_equal(pmp.sigma0, [0.2, 1.0, 1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(pmp.bounds[0], [0.01, -30, -30, -30, -30, -30])
    np.testing.assert_array_equal(pmp.bounds[1], [0.5, 30, 30, 30, 30, 30])
    theta = np.array([0.3, 1.0, 2.0, 3.0, 4.0, -1.0])
    full = dict(zip(pmp.template.theta_names(), pmp.full_theta(theta)))
    assert full["via0.time"] == full["via1.time"] == 0.3
    assert [full[f"via{i}.log_precision"] for i in range(4)] == [1.0, 2.0, 3.0, 4.0]
    assert full["log_control_cost"] == -1.0
    prim = pmp.primitive(theta)
    np.testing.assert_array_equal(prim.control_limits, task.max_torques)
    policy = pmp.policy(theta)
    np.testing.assert_array_equal(policy.control_limits, task.max_torques)
    # the PD search space of the DMP: zero weights, upright goal, no feed-forward
    dmp = balancing.BalancingDMP(task)
    assert not dmp.tracking.feedforward
    np.testing.assert_array_equal(dmp.sigma0, np.r_[np.full(20, 50.0), np.full(4, 0.05), np.full(8, 0.5)])


def test_balancing_objective_draws_pushes_from_the_given_range():
    task = BalancingTask(duration=0.3)
    dmp = balancing.BalancingDMP(task)
    thetas = np.stack([dmp.theta0, dmp.theta0])
    calm = balancing.objective(task, dmp, push_range=(0.0, 0.0))(thetas, 3, np.random.default_rng(0))
    pushed = balancing.objective(task, dmp, push_range=(300.0, 300.0))(thetas, 3, np.random.default_rng(0))
    np.testing.assert_allclose(calm, calm[0])
    assert np.all(pushed > calm)


def test_push_sweep_uses_the_same_pushes_for_every_strength():
    task = BalancingTask(duration=0.3)
    dmp = balancing.BalancingDMP(task)
    make = lambda n: dmp.policy(dmp.theta0[None], n)
    a = balancing.push_sweep(task, make, [0.0, 50.0], n_episodes=4, random_state=3)
    b = balancing.push_sweep(task, make, [50.0], n_episodes=4, random_state=3)
    assert a["mean_cost"][1] == b["mean_cost"][0]
    assert a["fall_rate"].shape == a["upright_rate"].shape == (2,)


# ---------------------------------------------------------------------- settings and shared pieces
def test_settings_defaults_quick_mode_and_validation():
    assert viapoint.ViaPointSettings.for_mode(False) == viapoint.ViaPointSettings()
    assert viapoint.ViaPointSettings().max_episodes == 20000
    assert viapoint.ViaPointSettings.for_mode(True).max_episodes == 4000
    quick = balancing.BalancingSettings.for_mode(True)
    assert (quick.max_episodes, quick.eval_episodes, quick.n_explore) == (800, 50, 500)
    assert balancing.BalancingSettings().push_strengths == balancing.PUSH_STRENGTHS
    assert viapoint.ViaPointSettings().as_dict()["episodes_per_candidate"] == 20
    with pytest.raises(ValueError, match="n_explore"):
        viapoint.ViaPointSettings(n_explore=0)
    with pytest.raises(ValueError, match="max_episodes"):
        dataclasses.replace(balancing.BalancingSettings(), max_episodes=0)
    with pytest.raises(ValueError, match="push_strengths must be >= 0"):
        balancing.BalancingSettings(push_strengths=(10.0, -1.0))
    with pytest.raises(TypeError, match="quick must be a bool"):
        ComparisonSettings.for_mode("yes")
    with pytest.raises(dataclasses.FrozenInstanceError):
        viapoint.ViaPointSettings().max_episodes = 5


def test_kind_tables():
    np.testing.assert_array_equal(kind_sigma(["a", "b", "a"], {"a": 1, "b": 2}), [1.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="no step size for the kinds"):
        kind_sigma(["a", "c"], {"a": 1})
    lo, hi = kind_bounds(["time", "log", "target"], 0.1, 2.0)
    np.testing.assert_array_equal(lo, [0.1, -30, -np.inf])
    np.testing.assert_array_equal(hi, [2.0, 30, np.inf])
    with pytest.raises(ValueError, match="no box"):
        kind_bounds(["weights"], 0.1, 2.0)


def test_experiment_bad_input():
    task, bal = ViaPointTask(), BalancingTask(duration=0.1)
    with pytest.raises(TypeError, match="ViaPointTask"):
        viapoint.ViaPointPMP(bal, None)
    with pytest.raises(TypeError, match="ViaPointTask"):
        viapoint.objective("task", viapoint.ViaPointDMP(task))
    with pytest.raises(TypeError, match="space must be"):
        viapoint.objective(task, None)
    with pytest.raises(TypeError, match="simulate must be callable"):
        episode_objective(viapoint.ViaPointDMP(task), None)
    with pytest.raises(TypeError, match="template must be a PlanningMovementPrimitive"):
        PMPSearchSpace("pmp", np.zeros(2), {})
    with pytest.raises(TypeError, match="tracking must be DMPTrackingParameters"):
        DMPSearchSpace("params", np.zeros(3), {})
    with pytest.raises(TypeError, match="BalancingTask"):
        balancing.BalancingPMP("task", None)
    with pytest.raises(TypeError, match="BalancingTask"):
        balancing.learn_balancing(ViaPointTask())
    with pytest.raises(TypeError, match="settings must be BalancingSettings"):
        balancing.learn_balancing(bal, settings={"max_episodes": 10})
    with pytest.raises(TypeError, match="learned must be LearnedPrimitives"):
        balancing.evaluate("learned")
    with pytest.raises(TypeError, match="make_policy"):
        balancing.push_sweep(bal, None, [10.0])
    with pytest.raises(ValueError, match="strengths must be >= 0"):
        balancing.push_sweep(bal, lambda n: None, [-10.0])
    with pytest.raises(TypeError, match="BalancingTask"):
        balancing.push_sweep(task, lambda n: None, [10.0])
    with pytest.raises(TypeError, match="via_step must be an integer"):
        viapoint.variance_profile(np.zeros((3, 51, 1)), via_step=30.0)
    with pytest.raises(ValueError, match="margin"):
        viapoint.variance_profile(np.zeros((3, 51, 1)), via_step=30, margin=-1)
    space = viapoint.ViaPointDMP(task)
    with pytest.raises(ValueError, match="thetas must have shape"):
        space.tracking.unpack(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="kp and kd must be > 0"):
        space.tracking.pack(np.zeros((1, 10)), [1.0], [-1.0], [1.0])
