"""Planning movement primitives: plans, policies, parameters, minimum intervention, files."""

import numpy as np
import pytest

from probmp import io
from probmp.dynamics import LocallyLinearDynamics
from probmp.elimination import riccati
from probmp.factorgraph import LinearQuadraticProblem, ViaPointCost
from probmp.feedback import BatchedFeedbackPolicy, LinearFeedbackPolicy
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask

DT = 0.01
T = 50


def point_mass(noise_std=0.5):
    """2-D point mass (the via-point task's model), state (p, v), control = acceleration, noise on the acceleration."""
    return ViaPointTask(start=[0.0, 0.0], goal=[1.0, 0.0], via_position=[0.5, 0.2], noise_std=noise_std,
                        dt=DT, duration=T * DT).true_dynamics()


def via_pmp(**kw):
    vias = [ViaPoint(0.3, [0.5, 0.2], 1e4, indices=[0, 1]),
            ViaPoint(0.5, [1.0, 0.0, 0.0, 0.0], [1e4, 1e4, 1e2, 1e2])]
    return PlanningMovementPrimitive(point_mass(), vias, control_cost=1e-4, dt=DT, horizon=T, **kw)


def test_linear_pmp_is_the_riccati_policy():
    pmp = via_pmp(state_cost=[0, 0, 1e-3, 1e-3])
    plan = pmp.plan(np.zeros(4))
    d = pmp.dynamics
    vias = [ViaPointCost(30, np.array([0.5, 0.2]), 1e4, [0, 1]),
            ViaPointCost(50, np.array([1.0, 0, 0, 0]), np.array([1e4, 1e4, 1e2, 1e2]))]
    p = LinearQuadraticProblem(d.A_, d.B_, Q=np.diag([0, 0, 1e-3, 1e-3]), R=1e-4 * np.eye(2),
                               x0=np.zeros(4), via_points=vias, horizon=T)
    K, k = riccati(p)
    np.testing.assert_allclose(plan.gains, K, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(plan.offsets, k, atol=1e-9 * np.abs(k).max())
    assert np.abs(plan.states[30, :2] - [0.5, 0.2]).max() < 0.01
    assert np.abs(plan.states[50, :2] - [1.0, 0.0]).max() < 0.01


def test_policy_is_vectorised_and_matches_the_plan():
    pmp = via_pmp()
    policy = pmp.policy(np.zeros(4))
    rng = np.random.default_rng(0)
    X = rng.standard_normal((7, 4))
    U = policy(12, X)
    assert U.shape == (7, 2)
    for i in range(7):
        np.testing.assert_allclose(U[i], policy(12, X[i]), atol=1e-12)
        np.testing.assert_allclose(U[i], pmp.plan_.gains[12] @ X[i] + pmp.plan_.offsets[12], atol=1e-12)
    S, C = policy.rollout(pmp.dynamics, np.zeros(4), n_episodes=1, noise=False)
    np.testing.assert_allclose(S[0], pmp.plan_.states, atol=1e-9)
    np.testing.assert_allclose(C[0], pmp.plan_.controls, atol=1e-9)
    limited = LinearFeedbackPolicy(policy.gains, policy.offsets, DT, control_limits=0.5)
    assert np.all(np.abs(limited(0, X * 100)) <= 0.5)


def test_closed_loop_rollouts_match_predicted_moments_and_intervene_minimally():
    pmp = via_pmp()
    policy = pmp.policy(np.zeros(4))
    S, _ = policy.rollout(pmp.dynamics, np.zeros(4), n_episodes=4000, random_state=1)
    mean, cov = pmp.plan_.closed_loop()
    np.testing.assert_allclose(S.mean(0), mean, atol=5 * np.sqrt(cov.diagonal(axis1=1, axis2=2).max() / 4000) + 1e-12)
    var = S[:, :, 0].var(0)
    np.testing.assert_allclose(var[1:], cov[1:, 0, 0], rtol=0.15)
    # minimum intervention: the variance dips at the via-point (step 30) and grows after it
    assert var[30] < 0.5 * var[40]
    assert var[30] < var[20]


def test_noise_in_graph_changes_the_policy():
    vias = via_pmp().via_points
    noisy = point_mass(noise_std=20.0)
    lqg = PlanningMovementPrimitive(noisy, vias, 1e-4, DT, T).plan(np.zeros(4))
    aico = PlanningMovementPrimitive(noisy, vias, 1e-4, DT, T, process_noise_in_graph=True).plan(np.zeros(4))
    assert np.all(np.isfinite(aico.gains))
    # flatter cost-to-go in the graph: smaller position gains before the via-point
    assert np.all(np.abs(aico.gains[20:30, 0, 0]) < np.abs(lqg.gains[20:30, 0, 0]))


def test_params_round_trip_and_change_the_plan():
    pmp = via_pmp()
    theta = pmp.get_theta()
    names = pmp.theta_names()
    assert len(names) == len(theta) == len(set(names))
    assert names[0] == "via0.time" and theta[0] == 0.3
    assert "log_control_cost" in names
    np.testing.assert_allclose(theta[names.index("log_control_cost")], np.log(1e-4))
    np.testing.assert_array_equal(pmp.with_theta(theta).get_theta(), theta)
    plan0 = pmp.plan(np.zeros(4))
    theta2 = theta.copy()
    theta2[names.index("via0.target[0]")] = 0.8
    other = pmp.with_theta(theta2)
    np.testing.assert_array_equal(pmp.get_theta(), theta)          # unchanged
    plan2 = other.plan(np.zeros(4))
    assert abs(plan2.states[30, 0] - 0.8) < 0.01 and abs(plan0.states[30, 0] - 0.5) < 0.01
    assert pmp.set_theta(theta2) is pmp
    np.testing.assert_array_equal(pmp.get_theta(), theta2)
    # a time outside the horizon is clipped into it
    theta3 = theta.copy()
    theta3[0] = 5.0
    assert pmp.with_theta(theta3).via_points[0].time == pytest.approx(T * DT)


def test_via_time_is_continuous_between_steps():
    pmp = via_pmp()
    names = pmp.theta_names()
    theta = pmp.get_theta()
    states = []
    for time in (0.3, 0.3025, 0.305, 0.3075, 0.31):
        th = theta.copy()
        th[names.index("via0.time")] = time
        states.append(pmp.with_theta(th).plan(np.zeros(4)).states)
    steps = [np.abs(b - a).max() for a, b in zip(states, states[1:])]
    assert max(steps) < 2 * min(steps) + 1e-9          # no jump at a step boundary
    assert max(steps) < 0.5 * np.abs(states[-1] - states[0]).max() + 1e-9


def test_nonlinear_dynamics_use_iterative_inference():
    rng = np.random.default_rng(0)
    N = 2000
    X = np.column_stack([rng.uniform(-1, 4, N), rng.uniform(-5, 5, N)])
    U = rng.uniform(-8, 8, (N, 1))
    dt = 0.05
    om = X[:, 1] + dt * (-9.81 * np.sin(X[:, 0]) - 0.2 * X[:, 1] + U[:, 0])
    Xn = np.column_stack([X[:, 0] + dt * om, om]) + 1e-3 * rng.standard_normal((N, 2))
    model = LocallyLinearDynamics(n_components=10, random_state=0).fit(X, U, Xn)
    pmp = PlanningMovementPrimitive(model, [ViaPoint(2.5, [np.pi, 0.0], 100.0)], control_cost=0.01, dt=dt, horizon=50)
    with pytest.raises(ValueError, match="plan"):
        pmp.policy()
    plan = pmp.plan(np.zeros(2))
    assert plan.n_iter > 1
    assert abs(plan.states[-1, 0] - np.pi) < 0.2
    policy = pmp.policy()
    S, _ = policy.rollout(model, np.zeros(2), n_episodes=3, noise=False)
    np.testing.assert_allclose(S[0], plan.states, atol=1e-8)


def test_model_file_round_trip(tmp_path):
    pmp = via_pmp(state_cost=np.diag([0, 0, 1e-3, 1e-3]), control_limits=50.0)
    back = io.load(io.save(pmp, tmp_path / "pmp"))
    np.testing.assert_array_equal(back.get_theta(), pmp.get_theta())
    p1, p2 = pmp.policy(np.zeros(4)), back.policy(np.zeros(4))
    np.testing.assert_array_equal(p1.gains, p2.gains)
    np.testing.assert_array_equal(p1.offsets, p2.offsets)
    pol = io.load(io.save(p1, tmp_path / "policy"))
    X = np.random.default_rng(0).standard_normal((5, 4))
    np.testing.assert_array_equal(pol(3, X), p1(3, X))


def test_bad_input():
    d = point_mass()
    v = [ViaPoint(0.3, [0.5, 0.2], 1e4, indices=[0, 1])]
    with pytest.raises(TypeError, match="horizon"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, 0.5).get_theta()
    with pytest.raises(ValueError, match="time"):
        PlanningMovementPrimitive(d, [ViaPoint(0.8, [0.5, 0.2], 1e4, [0, 1])], 1e-4, DT, T).get_theta()
    with pytest.raises(ValueError, match="control_cost"):
        PlanningMovementPrimitive(d, v, -1.0, DT, T).get_theta()
    with pytest.raises(ValueError, match="target"):
        PlanningMovementPrimitive(d, [ViaPoint(0.3, [0.5], 1e4, [0, 1])], 1e-4, DT, T).get_theta()
    with pytest.raises(ValueError, match="precision"):
        ViaPoint(0.3, [0.5, 0.2], [1.0, -1.0], [0, 1])
    with pytest.raises(ValueError, match="indices"):
        PlanningMovementPrimitive(d, [ViaPoint(0.3, [0.5, 0.2], 1.0, [0, 7])], 1e-4, DT, T).get_theta()
    with pytest.raises(TypeError, match="ViaPoint"):
        PlanningMovementPrimitive(d, v[0], 1e-4, DT, T).get_theta()
    with pytest.raises(TypeError, match="dynamics"):
        PlanningMovementPrimitive("model", v, 1e-4, DT, T).get_theta()
    with pytest.raises(ValueError, match="dt"):
        PlanningMovementPrimitive(d, v, 1e-4, 0.0, T).get_theta()
    pmp = PlanningMovementPrimitive(d, v, 1e-4, DT, T)
    with pytest.raises(ValueError, match="theta"):
        pmp.set_theta(np.zeros(2))
    with pytest.raises(ValueError, match="x0"):
        pmp.plan(np.zeros(3))
    policy = pmp.policy()
    with pytest.raises(ValueError, match="t_index"):
        policy(T, np.zeros(4))
    with pytest.raises(ValueError, match="X must"):
        policy(0, np.zeros(3))


def test_bad_input_of_weights_times_settings_and_rollouts():
    d = point_mass()
    v = [ViaPoint(0.3, [0.5, 0.2], 1e4, indices=[0, 1])]
    for time in (-0.1, 0.0, np.nan, np.inf):   # refused by the ViaPoint itself, naming the field
        with pytest.raises(ValueError, match=r"^time"):
            ViaPoint(time, [0.5, 0.2], 1e4, [0, 1])
    with pytest.raises(ValueError, match=r"via_points\[0\].time must lie in"):   # past the horizon
        PlanningMovementPrimitive(d, [ViaPoint(100.0, [0.5, 0.2], 1e4, [0, 1])], 1e-4, DT, T).get_theta()
    with pytest.raises(TypeError, match=r"^time"):
        ViaPoint("soon", [0.5, 0.2], 1e4, [0, 1])
    with pytest.raises(ValueError, match=r"^target contains NaN"):
        ViaPoint(0.3, [np.nan, 0.2], 1e4, [0, 1])
    with pytest.raises(ValueError, match=r"via_points\[0\].precision must be positive definite"):
        PlanningMovementPrimitive(d, [ViaPoint(0.3, [0.5, 0.2], np.diag([1.0, 0.0]), [0, 1])], 1e-4, DT, T).get_theta()
    with pytest.raises(ValueError, match="control_cost must be symmetric"):
        PlanningMovementPrimitive(d, v, np.array([[1.0, 0.5], [0.0, 1.0]]), DT, T).get_theta()
    with pytest.raises(ValueError, match="state_cost must be positive semi-definite"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, T, state_cost=-np.eye(4)).get_theta()
    with pytest.raises(ValueError, match="state_cost"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, T, state_cost=np.ones(3)).get_theta()
    with pytest.raises(TypeError, match="via_points must be a list"):
        PlanningMovementPrimitive(d, None, 1e-4, DT, T).get_theta()
    with pytest.raises(ValueError, match="max_iter"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, T, max_iter=0).get_theta()
    with pytest.raises(ValueError, match="tol"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, T, tol=-1.0).get_theta()
    with pytest.raises(ValueError, match="control_limits must be a scalar or have shape"):
        PlanningMovementPrimitive(d, v, 1e-4, DT, T, control_limits=np.ones(3)).get_theta()
    with pytest.raises(ValueError, match="control_limits must be > 0"):
        LinearFeedbackPolicy(np.zeros((T, 2, 4)), np.zeros((T, 2)), DT, control_limits=-1.0)(0, np.zeros(4))
    policy = PlanningMovementPrimitive(d, v, 1e-4, DT, T).policy()
    with pytest.raises(TypeError, match="dynamics must have a sample"):
        policy.rollout("model", np.zeros(4))
    with pytest.raises(ValueError, match="x0 must have shape"):
        policy.rollout(d, np.zeros((3, 4)), n_episodes=2)
    with pytest.raises(ValueError, match="n_episodes"):
        policy.rollout(d, np.zeros(4), n_episodes=0)


def test_batched_feedback_policy_bad_input():
    p = via_pmp().policy(np.zeros(4))
    batch = BatchedFeedbackPolicy.from_policies([p, p], repeat=2)
    assert batch.n_episodes == 4
    with pytest.raises(ValueError, match="X must have shape"):
        batch(0, np.zeros((3, 4)))
    with pytest.raises(ValueError, match="t_index"):
        batch(T, np.zeros((4, 4)))
    with pytest.raises(ValueError, match="repeat"):
        BatchedFeedbackPolicy.from_policies([p], repeat=0)
    with pytest.raises(ValueError, match="policies must not be empty"):
        BatchedFeedbackPolicy.from_policies([])
    with pytest.raises(TypeError, match="gains and offsets"):
        BatchedFeedbackPolicy.from_policies([p, "policy"])
    short = LinearFeedbackPolicy(p.gains[:-1], p.offsets[:-1], DT)
    with pytest.raises(ValueError, match="share one horizon"):
        BatchedFeedbackPolicy.from_policies([p, short])
    with pytest.raises(ValueError, match="offsets must have shape"):
        BatchedFeedbackPolicy(p.gains[None], p.offsets[None, :-1])


def test_x0_cov_is_refused_for_nonlinear_dynamics():
    rng = np.random.default_rng(1)
    X, U = rng.standard_normal((300, 2)), rng.standard_normal((300, 1))
    model = LocallyLinearDynamics(n_components=2, random_state=0).fit(X, U, X + 0.1 * np.c_[X[:, 1], U[:, 0]])
    pmp = PlanningMovementPrimitive(model, [ViaPoint(0.1, [1.0, 0.0], 10.0)], 0.1, 0.01, 10)
    with pytest.raises(ValueError, match="x0_cov"):
        pmp.plan(np.zeros(2), x0_cov=np.eye(2))


def test_theta_round_trips():
    vias = [ViaPoint(0.3, [0.5, 0.2], np.array([1e4, 2e4]), indices=[0, 1]),
            ViaPoint(0.45, [1.0, 0.0, 0.0, 0.0], np.diag([1e4, 1e4, 1e2, 1e2]))]
    pmp = PlanningMovementPrimitive(point_mass(), vias, control_cost=np.array([1e-4, 2e-4]), dt=DT, horizon=T)
    names = pmp.theta_names()
    assert names == ["via0.time", "via0.target[0]", "via0.target[1]", "via0.log_precision[0]", "via0.log_precision[1]",
                     "via1.time"] + [f"via1.target[{j}]" for j in range(4)] + ["via1.log_precision",
                     "log_control_cost[0]", "log_control_cost[1]"]
    theta = pmp.get_theta()
    np.testing.assert_allclose(theta, [0.3, 0.5, 0.2, np.log(1e4), np.log(2e4), 0.45, 1.0, 0, 0, 0, 0.0,
                                       np.log(1e-4), np.log(2e-4)], rtol=1e-15)
    plan0 = pmp.plan(np.zeros(4))
    # set_theta(get_theta()) leaves the primitive as it was (to the rounding of exp(log p))
    assert pmp.set_theta(theta) is pmp and pmp.plan_ is None
    np.testing.assert_allclose(pmp.get_theta(), theta, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(pmp.plan(np.zeros(4)).gains, plan0.gains, rtol=1e-12, atol=1e-12 * np.abs(plan0.gains).max())
    # a θ with times inside the horizon comes back unchanged, except the log scale of a
    # full-matrix precision, which is folded into the matrix (and reads 0 again)
    rng = np.random.default_rng(2)
    theta2 = theta + 0.1 * rng.standard_normal(theta.size)
    theta2[[0, 5]] = [0.2237, 0.4113]
    other = pmp.with_theta(theta2)
    back = other.get_theta()
    np.testing.assert_allclose(np.delete(back, 10), np.delete(theta2, 10), rtol=1e-14, atol=1e-14)
    assert back[10] == 0.0
    np.testing.assert_allclose(other.via_points[1].precision, np.exp(theta2[10]) * np.diag([1e4, 1e4, 1e2, 1e2]), rtol=1e-14)
    np.testing.assert_array_equal(other.with_theta(back).get_theta(), back)
    np.testing.assert_allclose(other.get_params()["control_cost"], np.exp(theta2[-2:]), rtol=1e-14)
    np.testing.assert_array_equal(pmp.get_theta(), theta)                 # with_theta copies


def test_estimator_protocol():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    pmp = via_pmp(state_cost=[0, 0, 1e-3, 1e-3])
    params = pmp.get_params(deep=False)
    assert set(params) == {"dynamics", "via_points", "control_cost", "dt", "horizon", "state_cost",
                           "process_noise_in_graph", "control_limits", "max_iter", "tol"}
    assert params["control_cost"] == 1e-4 and params["horizon"] == T
    assert "dynamics__alpha" in pmp.get_params()                          # the model's own parameters
    assert not [k for k in vars(pmp) if k not in params]                  # __init__ only stores
    # bad arguments are accepted by the constructor and refused on first use, naming them
    lazy = PlanningMovementPrimitive(point_mass(), [], -1.0, DT, T)
    with pytest.raises(ValueError, match="control_cost"):
        lazy.plan(np.zeros(4))
    twin = clone(pmp)
    assert twin.dynamics is not pmp.dynamics and not hasattr(twin.dynamics, "A_")   # clone copies unfitted
    twin.dynamics = pmp.dynamics
    np.testing.assert_array_equal(twin.plan(np.zeros(4)).gains, pmp.plan(np.zeros(4)).gains)
    assert pmp.set_params(control_cost=2e-4) is pmp
    assert pmp.get_theta()[pmp.theta_names().index("log_control_cost")] == pytest.approx(np.log(2e-4))
    # a nonlinear model needs a plan before its policy
    rng = np.random.default_rng(1)
    X, U = rng.standard_normal((300, 2)), rng.standard_normal((300, 1))
    model = LocallyLinearDynamics(n_components=2, random_state=0).fit(X, U, X + 0.1 * np.c_[X[:, 1], U[:, 0]])
    with pytest.raises(NotFittedError, match="plan"):
        PlanningMovementPrimitive(model, [ViaPoint(0.1, [1.0, 0.0], 10.0)], 0.1, 0.01, 10).policy()
    # the feedback policy: parameters stored, checked at construction and on use, cloned
    policy = via_pmp().policy(np.zeros(4))
    assert set(policy.get_params()) == {"gains", "offsets", "dt", "control_limits"}
    copy = clone(policy)
    Xq = rng.standard_normal((3, 4))
    np.testing.assert_array_equal(copy(5, Xq), policy(5, Xq))
    with pytest.raises(ValueError, match="offsets"):
        LinearFeedbackPolicy(np.zeros((T, 2, 4)), np.zeros((T, 3)), DT)
    bad = clone(policy).set_params(offsets=np.zeros((T, 3)))
    with pytest.raises(ValueError, match="offsets"):
        bad.horizon
