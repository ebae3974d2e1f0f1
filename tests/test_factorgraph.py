"""Factor-graph planning: gtsam elimination against Riccati and dense solves."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from probmp.elimination import closed_loop_moments, riccati, solve
from probmp.factorgraph import LinearQuadraticProblem, ViaPointCost


def _random_problem(seed, n=4, m=2, T=25, varying=False, x0_cov=False, noise=True, frac=0.0):
    rng = np.random.default_rng(seed)
    shape = (T,) if varying else ()
    A = np.eye(n) + 0.2 * rng.standard_normal(shape + (n, n))
    B = rng.standard_normal(shape + (n, m))
    a = 0.1 * rng.standard_normal(shape + (n,))
    G = rng.standard_normal(shape + (n, n))
    W = 0.05 * G @ np.swapaxes(G, -1, -2) + 0.01 * np.eye(n) if noise else None
    H = rng.standard_normal((m, m))
    R = H @ H.T + 0.1 * np.eye(m)
    M = rng.standard_normal((n, 2))
    Q = M @ M.T                              # PSD, rank 2
    q = Q @ rng.standard_normal(n)           # in range(Q)
    vias = [ViaPointCost(int(rng.integers(1, T)), rng.standard_normal(2), rng.uniform(1, 50, 2), [0, 2], frac),
            ViaPointCost(T, rng.standard_normal(n), 10.0)]
    Sigma0 = 0.2 * np.eye(n) if x0_cov else None
    return LinearQuadraticProblem(A, B, a=a, noise_cov=W, Q=Q, q=q, R=R, r=0.1 * rng.standard_normal(m),
                                  x0=rng.standard_normal(n), x0_cov=Sigma0, via_points=vias, horizon=T)


def _dense_quadratic(p):
    """Cost ½ zᵀHz + gᵀz over z = [x_0, u_0, x_1, …, x_T] and the dynamics rows E z = e."""
    T, n, m = p.horizon, p.n_states, p.n_controls
    N = T * (n + m) + n
    xs = [slice(t * (n + m), t * (n + m) + n) for t in range(T + 1)]
    us = [slice(t * (n + m) + n, (t + 1) * (n + m)) for t in range(T)]
    H = np.zeros((N, N))
    g = np.zeros(N)
    for t in range(T + 1):
        H[xs[t], xs[t]] += p.Q[t]
        g[xs[t]] += p.q[t]
    for t in range(T):
        H[us[t], us[t]] += p.R[t]
        g[us[t]] += p.r[t]
    for v in p.via_points:
        C = np.eye(n)[v.indices]
        P = np.diag(v.precision) if v.precision.ndim == 1 else v.precision
        Cz = np.zeros((len(C), N))
        Cz[:, xs[v.step]] = (1 - v.frac) * C
        if v.frac:
            Cz[:, xs[v.step + 1]] = v.frac * C
        H += Cz.T @ P @ Cz
        g -= Cz.T @ P @ v.target
    E = np.zeros((T * n, N))
    e = np.zeros(T * n)
    for t in range(T):
        rows = slice(t * n, (t + 1) * n)
        E[rows, xs[t + 1]] = np.eye(n)
        E[rows, xs[t]] = -p.A[t]
        E[rows, us[t]] = -p.B[t]
        e[rows] = p.a[t]
    return H, g, E, e, xs, us


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("varying", [False, True])
def test_gains_equal_riccati(seed, varying):
    p = _random_problem(seed, varying=varying, n=3 + seed % 3, m=1 + seed % 2)
    plan = solve(p)
    K, k = riccati(p)
    scale = max(1.0, np.abs(K).max())
    np.testing.assert_allclose(plan.gains, K, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(plan.offsets, k, rtol=0, atol=1e-9 * max(1.0, np.abs(k).max()))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("frac", [0.0, 0.35])
def test_map_trajectory_equals_dense_kkt(seed, frac):
    p = _random_problem(seed, varying=seed % 2 == 1, frac=frac)
    plan = solve(p)
    H, g, E, e, xs, us = _dense_quadratic(p)
    n = p.n_states
    E0 = np.zeros((n, H.shape[0]))
    E0[:, xs[0]] = np.eye(n)
    Eall = np.vstack([E, E0])
    eall = np.concatenate([e, p.x0])
    k = Eall.shape[0]
    kkt = np.block([[H, Eall.T], [Eall, np.zeros((k, k))]])
    z = np.linalg.solve(kkt, np.concatenate([-g, eall]))[: H.shape[0]]
    X = np.array([z[s] for s in xs])
    U = np.array([z[s] for s in us])
    np.testing.assert_allclose(plan.states, X, atol=1e-8 * max(1, np.abs(X).max()))
    np.testing.assert_allclose(plan.controls, U, atol=1e-8 * max(1, np.abs(U).max()))
    # the MAP controls are the feedback law evaluated along the MAP states
    np.testing.assert_allclose(plan.controls, np.einsum("tij,tj->ti", plan.gains, plan.states[:-1]) + plan.offsets, atol=1e-9)
    # and the plan's cost is minimal among perturbed feasible trajectories
    assert p.cost(plan.states, plan.controls) <= p.cost(X, U) + 1e-8


@pytest.mark.parametrize("seed", range(4))
def test_inference_control_equals_dense_posterior(seed):
    """process_noise_in_graph=True: MAP, p(u_t | x_t) and marginals of the joint Gaussian."""
    p = _random_problem(seed, x0_cov=True, varying=seed % 2 == 0, T=15, frac=0.6 * (seed % 2))
    plan = solve(p, process_noise_in_graph=True)
    H, g, E, e, xs, us = _dense_quadratic(p)
    T, n = p.horizon, p.n_states
    Winv = np.zeros((T * n, T * n))
    for t in range(T):
        Winv[t * n:(t + 1) * n, t * n:(t + 1) * n] = np.linalg.inv(p.noise_cov[t])
    S0inv = np.linalg.inv(p.x0_cov)
    Lam = H + E.T @ Winv @ E
    eta = -g + E.T @ Winv @ e
    Lam[xs[0], xs[0]] += S0inv
    eta[xs[0]] += S0inv @ p.x0
    cov = np.linalg.inv(Lam)
    mean = cov @ eta
    np.testing.assert_allclose(plan.states, np.array([mean[s] for s in xs]), atol=1e-8)
    np.testing.assert_allclose(plan.controls, np.array([mean[s] for s in us]), atol=1e-8)
    for t in range(T):
        Sxx = cov[xs[t], xs[t]]
        Sux = cov[us[t], xs[t]]
        K = Sux @ np.linalg.inv(Sxx)
        np.testing.assert_allclose(plan.gains[t], K, atol=1e-7 * max(1, np.abs(K).max()))
        np.testing.assert_allclose(plan.offsets[t], mean[us[t]] - K @ mean[xs[t]], atol=1e-7)
    for t in range(T + 1):
        np.testing.assert_allclose(plan.covariances[t], cov[xs[t], xs[t]], atol=1e-9)
    for t in range(T):                       # p(u_t | x_t): Σ_uu − Σ_ux Σ_xx⁻¹ Σ_xu
        Sxx, Sux = cov[xs[t], xs[t]], cov[us[t], xs[t]]
        want = cov[us[t], us[t]] - Sux @ np.linalg.solve(Sxx, Sux.T)
        np.testing.assert_allclose(plan.control_covariances[t], want, atol=1e-9 * max(1, np.abs(want).max()))


def test_inference_control_differs_from_lqg_and_shrinks_gains():
    """With noise in the graph the cost-to-go is flatter: smaller feedback before a via-point."""
    dt = 0.01
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.0], [dt]])
    W = np.diag([1e-6, 1e-2])
    vias = [ViaPointCost(30, np.array([1.0]), 1e5, [0]), ViaPointCost(100, np.zeros(2), 1e4)]
    p = LinearQuadraticProblem(A, B, noise_cov=W, R=1e-4 * np.eye(1), x0=np.zeros(2), via_points=vias, horizon=100)
    lqg = solve(p)
    aico = solve(p, process_noise_in_graph=True)
    g_lqg = np.abs(lqg.gains[20:30, 0, 0])
    g_aico = np.abs(aico.gains[20:30, 0, 0])
    assert np.all(g_aico < g_lqg)
    np.testing.assert_allclose(lqg.gains, riccati(p)[0], atol=1e-9 * np.abs(lqg.gains).max())


def test_singular_noise_and_hard_via_point():
    """Noise on velocity only (singular W) in the graph, and an exact (inf-precision) via-point."""
    dt = 0.05
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt * dt], [dt]])
    W = np.diag([0.0, 0.1])
    vias = [ViaPointCost(10, np.array([0.7]), np.inf, [0])]
    p = LinearQuadraticProblem(A, B, noise_cov=W, R=np.eye(1), x0=np.zeros(2), via_points=vias, horizon=20)
    for mode in (False, True):
        plan = solve(p, process_noise_in_graph=mode)
        assert abs(plan.states[10, 0] - 0.7) < 1e-10
        assert np.all(np.isfinite(plan.gains))
    lqg = solve(p)
    np.testing.assert_allclose(lqg.states[1:], lqg.states[:-1] @ A.T + lqg.controls @ B.T, atol=1e-12)


def test_closed_loop_moments_match_monte_carlo():
    p = _random_problem(3, T=10)
    plan = solve(p)
    mean, cov = plan.closed_loop(x0_cov=0.1 * np.eye(p.n_states))
    rng = np.random.default_rng(0)
    N = 20000
    X = p.x0 + rng.multivariate_normal(np.zeros(p.n_states), 0.1 * np.eye(p.n_states), N)
    for t in range(p.horizon):
        U = X @ plan.gains[t].T + plan.offsets[t]
        X = X @ p.A[t].T + U @ p.B[t].T + p.a[t] + rng.multivariate_normal(np.zeros(p.n_states), p.noise_cov[t], N)
    np.testing.assert_allclose(mean[-1], X.mean(0), atol=5 * np.sqrt(np.diag(cov[-1]).max() / N))
    np.testing.assert_allclose(cov[-1], np.cov(X.T), rtol=0.05, atol=0.05 * np.abs(cov[-1]).max())
    np.testing.assert_allclose(mean, plan.states, atol=1e-9)   # certainty equivalence


def test_bad_input():
    A, B = np.eye(2), np.ones((2, 1))
    with pytest.raises(ValueError, match="horizon"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2))
    with pytest.raises(ValueError, match="R"):
        LinearQuadraticProblem(A, B, x0=np.zeros(2), horizon=5)
    with pytest.raises(ValueError, match="x0_cov"):
        LinearQuadraticProblem(A, B, R=np.eye(1), horizon=5, x0_cov=np.eye(2))
    with pytest.raises(ValueError, match="x0_cov"):
        LinearQuadraticProblem(A, B, R=np.eye(1), horizon=5, x0=np.zeros(2), x0_cov=-np.eye(2))
    with pytest.raises(ValueError, match="degenerate"):
        solve(LinearQuadraticProblem(A, B, R=np.eye(1), horizon=5))      # x_0 free and undetermined
    with pytest.raises(ValueError, match="x0"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(3), horizon=5)
    with pytest.raises(ValueError, match="B"):
        LinearQuadraticProblem(A, np.ones((3, 1)), R=np.eye(1), x0=np.zeros(2), horizon=5)
    with pytest.raises(ValueError, match="A"):
        LinearQuadraticProblem(np.ones((4, 2, 2)), B, R=np.eye(1), x0=np.zeros(2), horizon=5)
    with pytest.raises(ValueError, match="NaN"):
        LinearQuadraticProblem(A * np.nan, B, R=np.eye(1), x0=np.zeros(2), horizon=5)
    with pytest.raises(ValueError, match=r"via_points\[0\].step"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(6, [0.0, 0.0], 1.0)])
    with pytest.raises(ValueError, match=r"via_points\[0\].frac"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(5, [0.0, 0.0], 1.0, frac=0.5)])
    with pytest.raises(ValueError, match="whole steps"):
        riccati(LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(2, [0.0, 0.0], 1.0, frac=0.5)]))
    with pytest.raises(ValueError, match=r"via_points\[0\].precision"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(2, [0.0, 0.0], -1.0)])
    with pytest.raises(ValueError, match=r"via_points\[0\].indices"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(2, [0.0], 1.0, [5])])
    with pytest.raises(TypeError, match="ViaPointCost"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[(2, [0.0, 0.0], 1.0)])
    with pytest.raises(ValueError, match="range"):
        solve(LinearQuadraticProblem(A, B, Q=np.diag([1.0, 0.0]), q=[0.0, 1.0], R=np.eye(1), x0=np.zeros(2), horizon=5))
    with pytest.raises(ValueError, match="semi-definite"):
        solve(LinearQuadraticProblem(A, B, Q=-np.eye(2), R=np.eye(1), x0=np.zeros(2), horizon=5))
    with pytest.raises(ValueError, match="noise_cov"):
        LinearQuadraticProblem(A, B, noise_cov=-np.eye(2), R=np.eye(1), x0=np.zeros(2), horizon=5)
    with pytest.raises(ValueError, match="R must be"):
        solve(LinearQuadraticProblem(A, B, R=-np.eye(1), x0=np.zeros(2), horizon=5))
    with pytest.raises(TypeError, match="LinearQuadraticProblem"):
        solve("problem")


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("x0_cov", [False, True])
def test_lqg_posterior_covariances(seed, x0_cov):
    """Hard dynamics: the posterior lives on (x_0, u), x = M (x_0, u) + c."""
    p = _random_problem(seed, T=8, x0_cov=x0_cov)
    plan = solve(p)
    H, g, E, e, xs, us = _dense_quadratic(p)
    T, n, m = p.horizon, p.n_states, p.n_controls
    M = np.zeros((H.shape[0], n + T * m))
    Phi = np.hstack([np.eye(n), np.zeros((n, T * m))])
    for t in range(T):
        M[xs[t]] = Phi
        M[us[t], n + t * m:n + (t + 1) * m] = np.eye(m)
        Phi = p.A[t] @ Phi
        Phi[:, n + t * m:n + (t + 1) * m] += p.B[t]
    M[xs[T]] = Phi
    Hw = M.T @ H @ M
    if x0_cov:
        Hw[:n, :n] += np.linalg.inv(p.x0_cov)
        cov = M @ np.linalg.inv(Hw) @ M.T
    else:
        cov = M[:, n:] @ np.linalg.inv(Hw[n:, n:]) @ M[:, n:].T
    want = np.array([cov[s, s] for s in xs])
    np.testing.assert_allclose(plan.covariances, want, atol=1e-10 * np.abs(want).max())
    assert np.all(plan.covariances[0] == 0) != x0_cov
    if x0_cov:                                # p(u_t | x_t), with the energy normalisation undone
        for t in range(T):
            Sxx, Sux = cov[xs[t], xs[t]], cov[us[t], xs[t]]
            cu = cov[us[t], us[t]] - Sux @ np.linalg.solve(Sxx, Sux.T)
            np.testing.assert_allclose(plan.control_covariances[t], cu, atol=1e-9 * np.abs(cu).max())


def _point_mass_problem(R, P, T=100):
    dt = 0.01
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt * dt], [dt]])
    vias = [ViaPointCost(30, np.array([0.5]), P, [0]), ViaPointCost(T, np.array([1.0, 0.0]), P)]
    return LinearQuadraticProblem(A, B, noise_cov=np.diag([0.0, 1e-4]), R=R * np.eye(1), x0=np.zeros(2),
                                  via_points=vias, horizon=T)


@pytest.mark.parametrize("scale", [1e-12, 1e-8, 1e8, 1e12])
def test_policy_invariant_to_the_scale_of_the_cost(scale):
    """Tiny or huge costs (gtsam's QR has absolute thresholds) give the same LQG policy."""
    ref = solve(_point_mass_problem(1e-4, 1e4))
    plan = solve(_point_mass_problem(1e-4 * scale, 1e4 * scale))
    np.testing.assert_allclose(plan.gains, ref.gains, rtol=0, atol=1e-8 * np.abs(ref.gains).max())
    np.testing.assert_allclose(plan.states, ref.states, atol=1e-10)
    # the posterior covariances scale with the inverse energy
    np.testing.assert_allclose(plan.covariances * scale, ref.covariances, rtol=1e-6, atol=1e-12 * np.abs(ref.covariances).max())


@pytest.mark.parametrize("mode", [False, True])
def test_small_control_cost_is_solvable(mode):
    p = _point_mass_problem(1e-10, 1e2)
    plan = solve(p, process_noise_in_graph=mode)
    assert np.all(np.isfinite(plan.gains))
    assert abs(plan.states[30, 0] - 0.5) < 1e-3
    if not mode:
        K, _ = riccati(p)
        np.testing.assert_allclose(plan.gains, K, atol=1e-6 * np.abs(K).max())


def test_free_initial_state_is_optimised():
    p = _random_problem(1, T=12)
    free = LinearQuadraticProblem(p.A, p.B, a=p.a, Q=p.Q + np.eye(p.n_states), q=p.q, R=p.R, r=p.r,
                                  via_points=p.via_points, horizon=p.horizon)
    plan = solve(free)
    H, g, E, e, xs, us = _dense_quadratic(free)
    k = E.shape[0]
    kkt = np.block([[H, E.T], [E, np.zeros((k, k))]])
    z = np.linalg.solve(kkt, np.concatenate([-g, e]))[: H.shape[0]]
    np.testing.assert_allclose(plan.states, np.array([z[s] for s in xs]), atol=1e-8)
    fixed = solve(LinearQuadraticProblem(p.A, p.B, a=p.a, Q=p.Q + np.eye(p.n_states), q=p.q, R=p.R, r=p.r,
                                         x0=np.ones(p.n_states), via_points=p.via_points, horizon=p.horizon))
    np.testing.assert_allclose(plan.gains, fixed.gains, atol=1e-9 * np.abs(fixed.gains).max())


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 5), m=st.integers(1, 3), T=st.integers(1, 12), seed=st.integers(0, 2**31 - 1),
       noise_in_graph=st.booleans())
def test_property_random_shapes(n, m, T, seed, noise_in_graph):
    """Any shapes and horizons: Riccati gains (LQG), a feasible MAP, the feedback law on it."""
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    G = rng.standard_normal((n, n))
    W = 0.1 * G @ G.T + 1e-3 * np.eye(n)
    H = rng.standard_normal((m, m))
    vias = [ViaPointCost(int(rng.integers(0, T + 1)), rng.standard_normal(n), rng.uniform(0.1, 100))]
    p = LinearQuadraticProblem(A, B, a=rng.standard_normal(n), noise_cov=W, Q=0.1 * np.eye(n), R=H @ H.T + 0.1 * np.eye(m),
                               x0=rng.standard_normal(n), via_points=vias, horizon=T)
    plan = solve(p, process_noise_in_graph=noise_in_graph)
    assert plan.gains.shape == (T, m, n) and plan.offsets.shape == (T, m)
    assert plan.states.shape == (T + 1, n) and plan.controls.shape == (T, m)
    np.testing.assert_allclose(plan.states[0], p.x0, atol=1e-10)
    np.testing.assert_allclose(plan.controls, np.einsum("tij,tj->ti", plan.gains, plan.states[:-1]) + plan.offsets,
                               atol=1e-8 * max(1.0, np.abs(plan.controls).max()))
    if not noise_in_graph:
        K, k = riccati(p)
        np.testing.assert_allclose(plan.gains, K, atol=1e-9 * max(1.0, np.abs(K).max()))
        np.testing.assert_allclose(plan.offsets, k, atol=1e-9 * max(1.0, np.abs(k).max()))
        np.testing.assert_allclose(plan.states[1:], plan.states[:-1] @ A.T + plan.controls @ B.T + p.a[0],
                                   atol=1e-8 * max(1.0, np.abs(plan.states).max()))


def test_bad_input_of_closed_loop_moments_and_precisions():
    p = _random_problem(0, T=6)
    plan = solve(p)
    n = p.n_states
    with pytest.raises(ValueError, match="x0_cov must have shape"):
        plan.closed_loop(x0_cov=np.eye(n + 1))
    with pytest.raises(ValueError, match="x0_cov must be positive semi-definite"):
        plan.closed_loop(x0_cov=-np.eye(n))
    with pytest.raises(ValueError, match="noise_cov must be symmetric"):
        plan.closed_loop(noise_cov=np.triu(np.ones((n, n))))
    with pytest.raises(ValueError, match="noise_cov must have shape"):
        plan.closed_loop(noise_cov=np.eye(n)[None].repeat(7, 0))
    with pytest.raises(ValueError, match="x0 contains NaN"):
        plan.closed_loop(x0=np.full(n, np.nan))
    with pytest.raises(ValueError, match="offsets must have shape"):
        closed_loop_moments(p.A, p.B, p.a, p.noise_cov, plan.gains, plan.offsets[:-1], p.x0)
    with pytest.raises(ValueError, match="gains must have 3"):
        closed_loop_moments(p.A, p.B, p.a, p.noise_cov, plan.gains[0], plan.offsets, p.x0)
    A, B = np.eye(2), np.ones((2, 1))
    for P in (np.nan, [1.0, np.nan], 0.0, np.ones(3)):
        with pytest.raises(ValueError, match=r"via_points\[0\].precision"):
            LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(2, [0.0, 0.0], P)])
    with pytest.raises(ValueError, match=r"via_points\[0\].precision must be positive semi-definite"):
        solve(LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5,
                                     via_points=[ViaPointCost(2, [0.0, 0.0], np.diag([1.0, -1.0]))]))
    with pytest.raises(ValueError, match=r"^target"):   # refused by the ViaPointCost itself
        ViaPointCost(2, [np.inf, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"^step"):
        ViaPointCost(-1, [0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"via_points\[0\].step"):   # past the horizon
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=5, via_points=[ViaPointCost(6, [0.0, 0.0], 1.0)])
    with pytest.raises(ValueError, match="noise_cov must be positive semi-definite"):
        LinearQuadraticProblem(np.eye(2)[None].repeat(5, 0), B, noise_cov=np.diag([1.0, -1e-3])[None].repeat(5, 0),
                               R=np.eye(1), x0=np.zeros(2))
    with pytest.raises(TypeError, match="horizon must be an integer"):
        LinearQuadraticProblem(A, B, R=np.eye(1), x0=np.zeros(2), horizon=2.5)


def test_plan_checks_its_arrays():
    from probmp.elimination import Plan

    T, m, n = 4, 1, 2
    with pytest.raises(ValueError, match="states must have shape"):
        Plan(np.zeros((T, n)), np.zeros((T, m)), np.zeros((T, m, n)), np.zeros((T, m)))
    with pytest.raises(ValueError, match="offsets must have shape"):
        Plan(np.zeros((T + 1, n)), np.zeros((T, m)), np.zeros((T, m, n)), np.zeros((T, m + 1)))
    with pytest.raises(ValueError, match="energy_scale"):
        Plan(np.zeros((T + 1, n)), np.zeros((T, m)), np.zeros((T, m, n)), np.zeros((T, m)), energy_scale=0.0)
    with pytest.raises(ValueError, match="no Bayes net"):
        Plan(np.zeros((T + 1, n)), np.zeros((T, m)), np.zeros((T, m, n)), np.zeros((T, m))).covariances


def test_keys_are_gtsam_symbols():
    from gtsam import Symbol
    from gtsam.symbol_shorthand import U, X

    from probmp.factorgraph import control_key, elimination_ordering, state_key

    assert state_key(3) == X(3) and control_key(3) == U(3)
    assert Symbol(state_key(7)).chr() == ord("x") and Symbol(control_key(7)).index() == 7
    p = _random_problem(0, T=4)
    graph = p.build_graph()
    keys = set()
    for i in range(graph.size()):
        keys.update(graph.at(i).keys())
    assert keys == {X(t) for t in range(5)} | {U(t) for t in range(4)}
    order = elimination_ordering(4)
    assert [order.at(i) for i in range(order.size())] == [X(4), U(3), X(3), U(2), X(2), U(1), X(1), U(0), X(0)]
    built = p.build()
    assert built.graph.size() == graph.size() and built.control_map.shape[-2:] == (2, 2) and built.energy_scale > 0
