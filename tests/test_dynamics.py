"""Learned dynamics: least squares with noise, GMR with exact Jacobians, model files."""

import numpy as np
import pytest

from probmp import io
from probmp.dynamics import LinearGaussianDynamics, LocallyLinearDynamics, transitions


def _linear_data(seed, N=4000, n=3, m=2):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    a = rng.standard_normal(n)
    G = rng.standard_normal((n, n))
    W = 0.01 * G @ G.T
    X = rng.standard_normal((N, n))
    U = rng.standard_normal((N, m))
    Xn = X @ A.T + U @ B.T + a + rng.multivariate_normal(np.zeros(n), W, N)
    return A, B, a, W, X, U, Xn


def _pendulum(X, U, dt=0.05):
    th, om = X[:, 0], X[:, 1]
    om_n = om + dt * (-9.81 * np.sin(th) - 0.2 * om + U[:, 0])
    return np.stack([th + dt * om_n, om_n], axis=1)


def _pendulum_data(seed, N=3000, noise=1e-3):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-2.5, 2.5, N), rng.uniform(-4, 4, N)])
    U = rng.uniform(-3, 3, (N, 1))
    return X, U, _pendulum(X, U) + noise * rng.standard_normal((N, 2))


@pytest.fixture(scope="module")
def gmr_model():
    X, U, Xn = _pendulum_data(0)
    return LocallyLinearDynamics(n_components=8, random_state=0).fit(X, U, Xn)


@pytest.mark.parametrize("seed", range(3))
def test_linear_gaussian_recovers_parameters(seed):
    A, B, a, W, X, U, Xn = _linear_data(seed)
    model = LinearGaussianDynamics().fit(X, U, Xn)
    se = 4 * np.sqrt(np.abs(W).max() / len(X))
    np.testing.assert_allclose(model.A_, A, atol=se * 3)
    np.testing.assert_allclose(model.B_, B, atol=se * 3)
    np.testing.assert_allclose(model.a_, a, atol=se * 3)
    np.testing.assert_allclose(model.noise_cov_, W, atol=6 * np.abs(W).max() / np.sqrt(len(X)))
    Xs = model.sample(X, U, random_state=1)
    resid = Xs - model.predict(X, U)
    np.testing.assert_allclose(np.cov(resid.T), model.noise_cov_, atol=6 * np.abs(W).max() / np.sqrt(len(X)))
    Al, Bl, al = model.linearize(X[:5], U[:5])
    assert Al.shape == (5, 3, 3) and Bl.shape == (5, 3, 2) and al.shape == (5, 3)
    np.testing.assert_array_equal(Al[2], model.A_)


def test_linear_gaussian_exact_and_singular_noise():
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.0], [0.1]])
    W = np.diag([0.0, 0.04])
    model = LinearGaussianDynamics.from_matrices(A, B, noise_cov=W)
    x, u = np.array([1.0, 2.0]), np.array([0.5])
    np.testing.assert_allclose(model.predict(x, u), A @ x + B @ u)
    S = model.sample(np.tile(x, (5000, 1)), np.tile(u, (5000, 1)), random_state=0)
    assert np.all(S[:, 0] == S[0, 0])            # no noise on position
    assert abs(S[:, 1].std() - 0.2) < 0.01
    # noise-free data are fitted exactly
    rng = np.random.default_rng(0)
    X, U = rng.standard_normal((50, 2)), rng.standard_normal((50, 1))
    fit = LinearGaussianDynamics().fit(X, U, X @ A.T + U @ B.T + 0.3)
    np.testing.assert_allclose(fit.A_, A, atol=1e-12)
    np.testing.assert_allclose(fit.a_, [0.3, 0.3], atol=1e-12)


def test_transitions_from_rollouts():
    rng = np.random.default_rng(0)
    S = [rng.standard_normal((6, 2)), rng.standard_normal((4, 2))]
    C = [rng.standard_normal((5, 1)), rng.standard_normal((3, 1))]
    X, U, Xn = transitions(S, C)
    assert X.shape == (8, 2) and U.shape == (8, 1)
    np.testing.assert_array_equal(Xn[5], S[1][1])
    with pytest.raises(ValueError, match="controls\\[1\\]"):
        transitions(S, [C[0], C[0]])


def test_gmr_jacobian_equals_finite_differences(gmr_model):
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-2, 2, 20), rng.uniform(-3, 3, 20)])
    U = rng.uniform(-2, 2, (20, 1))
    A, B, a = gmr_model.linearize(X, U)
    eps = 1e-6
    for j in range(2):
        E = np.zeros(2)
        E[j] = eps
        fd = (gmr_model.predict(X + E, U) - gmr_model.predict(X - E, U)) / (2 * eps)
        np.testing.assert_allclose(A[:, :, j], fd, rtol=1e-6, atol=1e-7)
    fd = (gmr_model.predict(X, U + eps) - gmr_model.predict(X, U - eps)) / (2 * eps)
    np.testing.assert_allclose(B[:, :, 0], fd, rtol=1e-6, atol=1e-7)
    # the affine model passes through the GMR mean
    np.testing.assert_allclose(np.einsum("nij,nj->ni", A, X) + np.einsum("nij,nj->ni", B, U) + a,
                               gmr_model.predict(X, U), atol=1e-12)


def test_gmr_learns_nonlinear_dynamics(gmr_model):
    X, U, _ = _pendulum_data(7, N=500)
    err = gmr_model.predict(X, U) - _pendulum(X, U)
    step = _pendulum(X, U) - X
    assert np.sqrt(np.mean(err ** 2)) < 0.1 * np.sqrt(np.mean(step ** 2))
    # the Jacobian approximates the true one (dt·(−g cos θ) in ∂ω'/∂θ)
    A, B, _ = gmr_model.linearize(np.array([0.0, 0.0]), np.array([0.0]))
    assert abs(A[1, 0] - 0.05 * -9.81) < 0.15
    assert abs(B[1, 0] - 0.05) < 0.02


def test_gmr_sampling_matches_conditional_moments(gmr_model):
    x, u = np.array([0.5, -1.0]), np.array([1.0])
    N = 20000
    S = gmr_model.sample(np.tile(x, (N, 1)), np.tile(u, (N, 1)), random_state=3)
    mean, cov = gmr_model.predict(x, u), gmr_model.transition_cov(x, u)
    np.testing.assert_allclose(S.mean(0), mean, atol=5 * np.sqrt(np.diag(cov).max() / N))
    np.testing.assert_allclose(np.cov(S.T), cov, rtol=0.1, atol=0.1 * np.abs(cov).max())
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_one_component_gmr_is_linear_regression():
    A, B, a, W, X, U, Xn = _linear_data(1, N=2000)
    lin = LinearGaussianDynamics().fit(X, U, Xn)
    gmr = LocallyLinearDynamics(n_components=1, reg_covar=0.0, random_state=0).fit(X, U, Xn)
    np.testing.assert_allclose(gmr.predict(X[:50], U[:50]), lin.predict(X[:50], U[:50]), atol=1e-9)
    Ag, Bg, ag = gmr.linearize(X[:3], U[:3])
    np.testing.assert_allclose(Ag[0], lin.A_, atol=1e-9)
    np.testing.assert_allclose(Bg[1], lin.B_, atol=1e-9)


def test_model_files_round_trip(tmp_path, gmr_model):
    A, B, a, W, X, U, Xn = _linear_data(2, N=300)
    lin = LinearGaussianDynamics().fit(X, U, Xn)
    for model in (lin, gmr_model):
        Xq = X[:20, :model.n_states_]
        Uq = U[:20, :model.n_controls_]
        back = io.load(io.save(model, tmp_path / type(model).__name__))
        np.testing.assert_array_equal(back.predict(Xq, Uq), model.predict(Xq, Uq))
        for got, want in zip(back.linearize(Xq, Uq), model.linearize(Xq, Uq)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(back.sample(Xq, Uq, random_state=0), model.sample(Xq, Uq, random_state=0))
        np.testing.assert_array_equal(back.noise_cov_, model.noise_cov_)


def test_bad_input(gmr_model):
    X, U = np.zeros((10, 2)), np.zeros((10, 1))
    with pytest.raises(ValueError, match="Xnext"):
        LinearGaussianDynamics().fit(X, U, np.zeros((9, 2)))
    with pytest.raises(ValueError, match="NaN"):
        LinearGaussianDynamics().fit(X * np.nan, U, X)
    with pytest.raises(ValueError, match="singular design"):
        LinearGaussianDynamics().fit(X, U, X)
    with pytest.raises(ValueError, match="alpha"):
        LinearGaussianDynamics(alpha=-1).fit(X + np.arange(10)[:, None], U, X)
    with pytest.raises(ValueError, match="not fitted"):
        LinearGaussianDynamics().predict(X, U)
    with pytest.raises(ValueError, match="not fitted"):
        LocallyLinearDynamics().linearize(X, U)
    with pytest.raises(ValueError, match="U must have shape"):
        gmr_model.predict(X, np.zeros((9, 1)))
    with pytest.raises(ValueError, match="X must have shape"):
        gmr_model.linearize(np.zeros((10, 3)), U)
    with pytest.raises(ValueError, match="noise_cov"):
        LinearGaussianDynamics.from_matrices(np.eye(2), np.ones((2, 1)), noise_cov=-np.eye(2))


def test_bad_input_of_known_matrices_and_transitions():
    with pytest.raises(ValueError, match="noise_cov must be symmetric"):
        LinearGaussianDynamics.from_matrices(np.eye(2), np.ones((2, 1)), noise_cov=[[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(ValueError, match="noise_cov must have shape"):
        LinearGaussianDynamics.from_matrices(np.eye(2), np.ones((2, 1)), noise_cov=np.eye(3))
    with pytest.raises(ValueError, match="A must be square"):
        LinearGaussianDynamics.from_matrices(np.ones((2, 3)), np.ones((2, 1)))
    with pytest.raises(ValueError, match="B must have 2 rows"):
        LinearGaussianDynamics.from_matrices(np.eye(2), np.ones((3, 1)))
    with pytest.raises(ValueError, match="a must have shape"):
        LinearGaussianDynamics.from_matrices(np.eye(2), np.ones((2, 1)), a=np.zeros(3))
    with pytest.raises(ValueError, match="same, non-zero number of rollouts"):
        transitions([np.zeros((3, 2))], [np.zeros((2, 1)), np.zeros((2, 1))])
    with pytest.raises(TypeError, match="states must be a list"):
        transitions(3.0, [np.zeros((2, 1))])
    with pytest.raises(ValueError, match=r"states\[0\] contains NaN"):
        transitions([np.full((3, 2), np.nan)], [np.zeros((2, 1))])


@pytest.mark.parametrize("cls, fitted", [(LinearGaussianDynamics, "A_"), (LocallyLinearDynamics, "gmm_")])
def test_estimator_protocol(cls, fitted):
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    rng = np.random.default_rng(3)
    X, U = rng.standard_normal((200, 2)), rng.standard_normal((200, 1))
    Xn = X + 0.1 * np.column_stack([X[:, 1], U[:, 0]]) + 0.01 * rng.standard_normal((200, 2))
    kw = {"alpha": 0.5} if cls is LinearGaussianDynamics else {"n_components": 2, "random_state": 1}
    model = cls(**kw)
    params = model.get_params()
    assert all(params[k] == v for k, v in kw.items())
    assert not [k for k in vars(model) if k not in params]       # __init__ only stores
    for call in (lambda: model.predict(X, U), lambda: model.linearize(X, U), lambda: model.transition_cov(X, U),
                 lambda: model.sample(X, U, 0), lambda: model.to_state()):
        with pytest.raises(NotFittedError):
            call()
    assert model.fit(X, U, Xn) is model and hasattr(model, fitted)
    twin = clone(model)
    assert twin.get_params() == params and not hasattr(twin, fitted)
    np.testing.assert_array_equal(twin.fit(X, U, Xn).predict(X, U), model.predict(X, U))
    assert model.set_params(**{next(iter(kw)): kw[next(iter(kw))]}) is model
