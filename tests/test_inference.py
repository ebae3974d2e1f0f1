"""Iterative inference for nonlinear dynamics."""

import numpy as np
import pytest

from probmp.dynamics import LinearGaussianDynamics, LocallyLinearDynamics
from probmp.elimination import solve
from probmp.factorgraph import ViaPointCost
from probmp.inference import QuadraticCost, finite_difference_jacobians, iterative_plan, rollout_mean

DT = 0.05


def pendulum(X, U):
    th, om = X[:, 0], X[:, 1]
    om_n = om + DT * (-9.81 * np.sin(th) - 0.2 * om + U[:, 0])
    return np.stack([th + DT * om_n, om_n], axis=1)


class AnalyticPendulum:
    n_controls_ = 1

    def predict(self, X, U):
        return pendulum(X, U)

    def linearize(self, X, U):
        N = len(X)
        A = np.zeros((N, 2, 2))
        dom_dth = -DT * 9.81 * np.cos(X[:, 0])
        A[:, 1, 0] = dom_dth
        A[:, 1, 1] = 1 - 0.2 * DT
        A[:, 0, 0] = 1 + DT * dom_dth
        A[:, 0, 1] = DT * (1 - 0.2 * DT)
        B = np.zeros((N, 2, 1))
        B[:, 1, 0] = DT
        B[:, 0, 0] = DT * DT
        a = pendulum(X, U) - np.einsum("nij,nj->ni", A, X) - np.einsum("nij,nj->ni", B, U)
        return A, B, a


T = 50
SWING_UP = QuadraticCost(R=0.01 * np.eye(1), via_points=[ViaPointCost(T, np.array([np.pi, 0.0]), 100.0)])


def test_finite_differences_match_analytic_jacobian():
    rng = np.random.default_rng(0)
    X, U = rng.uniform(-3, 3, (30, 2)), rng.uniform(-2, 2, (30, 1))
    A, B, a = finite_difference_jacobians(pendulum, X, U)
    A2, B2, a2 = AnalyticPendulum().linearize(X, U)
    np.testing.assert_allclose(A, A2, atol=1e-8)
    np.testing.assert_allclose(B, B2, atol=1e-8)
    np.testing.assert_allclose(a, a2, atol=1e-7)


def test_swing_up_converges_to_a_local_optimum():
    plan = iterative_plan(AnalyticPendulum(), SWING_UP, np.zeros(2), T, max_iter=200, tol=1e-9)
    assert plan.converged
    h = np.array(plan.cost_history)
    assert np.all(np.diff(h) < 0)                       # monotone decrease
    assert h[-1] < 0.05 * h[0]
    assert abs(plan.states[-1, 0] - np.pi) < 0.1
    # the trajectory is the noise-free rollout of its controls
    X, _ = rollout_mean(pendulum, np.zeros(2), plan.controls)
    np.testing.assert_allclose(plan.states, X, atol=1e-12)
    # local optimality: small random control perturbations do not lower the cost
    rng = np.random.default_rng(1)
    for _ in range(20):
        dU = 1e-3 * rng.standard_normal(plan.controls.shape)
        Xp, Up = rollout_mean(pendulum, np.zeros(2), plan.controls + dU)
        assert SWING_UP.evaluate(Xp, Up) >= h[-1] - 1e-9
    # the feedback passes through the final trajectory
    np.testing.assert_allclose(np.einsum("tij,tj->ti", plan.gains, plan.states[:-1]) + plan.offsets, plan.controls, atol=1e-12)


def test_finite_difference_and_analytic_linearisation_agree():
    a = iterative_plan(AnalyticPendulum(), SWING_UP, np.zeros(2), T, max_iter=200, tol=1e-10)
    b = iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), max_iter=200, tol=1e-10)
    np.testing.assert_allclose(a.controls, b.controls, atol=1e-3 * np.abs(a.controls).max())


def test_linear_dynamics_take_one_newton_step():
    rng = np.random.default_rng(2)
    A = np.eye(3) + 0.1 * rng.standard_normal((3, 3))
    B = rng.standard_normal((3, 1))
    model = LinearGaussianDynamics.from_matrices(A, B, a=0.1 * np.ones(3))
    cost = QuadraticCost(R=np.eye(1), Q=0.1 * np.eye(3), via_points=[ViaPointCost(10, np.ones(3), 10.0)])
    plan = iterative_plan(model, cost, np.zeros(3), 20, damping=0.0)
    exact = solve(cost.problem(A, B, 0.1 * np.ones(3), np.zeros(3), 20))
    np.testing.assert_allclose(plan.controls, exact.controls, atol=1e-9)
    np.testing.assert_allclose(plan.gains, exact.gains, atol=1e-9)
    assert plan.n_iter <= 2


def test_inference_control_with_learned_gmr_dynamics():
    rng = np.random.default_rng(3)
    N = 3000
    X = np.column_stack([rng.uniform(-1.0, 4.0, N), rng.uniform(-5, 5, N)])
    U = rng.uniform(-8, 8, (N, 1))
    Xn = pendulum(X, U) + 1e-3 * rng.standard_normal((N, 2))
    model = LocallyLinearDynamics(n_components=10, random_state=0).fit(X, U, Xn)
    for mode in (False, True):
        plan = iterative_plan(model, SWING_UP, np.zeros(2), T, max_iter=60, process_noise_in_graph=mode)
        assert plan.cost_history[-1] < 0.1 * plan.cost_history[0]
        # the plan works on the true system within the model error
        Xtrue, Utrue = rollout_mean(pendulum, np.zeros(2), plan.controls, plan.gains, plan.states)
        assert abs(Xtrue[-1, 0] - np.pi) < 0.3


def test_bad_input():
    with pytest.raises(ValueError, match="u_init"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T)
    with pytest.raises(ValueError, match="u_init"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T - 1, 1)))
    with pytest.raises(ValueError, match="T must"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), 0, u_init=np.zeros((1, 1)))
    with pytest.raises(ValueError, match="x0"):
        iterative_plan(pendulum, SWING_UP, np.array([np.nan, 0.0]), T, u_init=np.zeros((T, 1)))
    with pytest.raises(TypeError, match="dynamics"):
        iterative_plan(3.0, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)))
    with pytest.raises(TypeError, match="cost"):
        iterative_plan(pendulum, "cost", np.zeros(2), T, u_init=np.zeros((T, 1)))
    with pytest.raises(ValueError, match="noise_cov"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), process_noise_in_graph=True)


def test_final_problem_carries_the_model_noise():
    W = np.diag([1e-6, 1e-4])
    plan = iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), noise_cov=W)
    mean, cov = plan.closed_loop()
    np.testing.assert_allclose(cov[1], W, atol=1e-15)
    assert np.all(np.diff(np.trace(cov, axis1=1, axis2=2)[:5]) > 0)
    np.testing.assert_allclose(mean, plan.states, atol=1e-9)   # feedback around its own trajectory


def test_bad_input_of_costs_jacobians_and_rollouts():
    with pytest.raises(ValueError, match="R must have shape"):
        QuadraticCost(R=np.ones(2))
    with pytest.raises(ValueError, match="R contains NaN"):
        QuadraticCost(R=np.full((1, 1), np.nan))
    with pytest.raises(ValueError, match="Q must have shape"):
        QuadraticCost(R=np.eye(1), Q=np.ones((2, 3)))
    with pytest.raises(ValueError, match="q must have shape"):
        QuadraticCost(R=np.eye(1), q=np.ones((2, 3, 1)))
    with pytest.raises(TypeError, match=r"via_points\[0\]"):
        QuadraticCost(R=np.eye(1), via_points=[(T, [0.0, 0.0], 1.0)])
    with pytest.raises(TypeError, match="via_points must be a list"):
        QuadraticCost(R=np.eye(1), via_points=ViaPointCost(T, np.zeros(2), 1.0))
    with pytest.raises(ValueError, match="states and controls"):
        SWING_UP.evaluate(np.zeros((T + 1, 2)), np.zeros((2, T, 1)))
    X, U = np.zeros((4, 2)), np.zeros((4, 1))
    with pytest.raises(ValueError, match="same number of rows"):
        finite_difference_jacobians(pendulum, X, U[:3])
    with pytest.raises(ValueError, match="eps"):
        finite_difference_jacobians(pendulum, X, U, eps=0.0)
    with pytest.raises(ValueError, match="X contains NaN"):
        finite_difference_jacobians(pendulum, X * np.nan, U)
    with pytest.raises(TypeError, match="f must be callable"):
        finite_difference_jacobians("pendulum", X, U)
    with pytest.raises(ValueError, match="f must return"):
        finite_difference_jacobians(lambda X, U: X[:, :1], X, U)
    with pytest.raises(ValueError, match="ref_states"):
        rollout_mean(pendulum, np.zeros(2), np.zeros((T, 1)), gains=np.zeros((T, 1, 2)))
    with pytest.raises(ValueError, match="gains must have shape"):
        rollout_mean(pendulum, np.zeros(2), np.zeros((T, 1)), gains=np.zeros((T, 2, 2)), ref_states=np.zeros((T + 1, 2)))
    with pytest.raises(ValueError, match="controls must have 2"):
        rollout_mean(pendulum, np.zeros(2), np.zeros(T))
    with pytest.raises(TypeError, match="dynamics"):
        rollout_mean(3.0, np.zeros(2), np.zeros((T, 1)))
    with pytest.raises(ValueError, match="fd_eps"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), fd_eps=-1.0)
    with pytest.raises(ValueError, match="damping"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), damping=-1.0)
    with pytest.raises(ValueError, match="max_iter"):
        iterative_plan(pendulum, SWING_UP, np.zeros(2), T, u_init=np.zeros((T, 1)), max_iter=0)
