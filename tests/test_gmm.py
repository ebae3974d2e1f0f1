import numpy as np
import pytest
from gmr import GMM as PeerGMM
from sklearn.exceptions import NotFittedError
from sklearn.mixture import GaussianMixture as SkGMM

from probmp.gmm import GaussianMixture


def random_mixture(rng, K, D):
    weights = rng.dirichlet(np.ones(K))
    means = rng.normal(size=(K, D))
    A = rng.normal(size=(K, D, D))
    covs = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(D)
    return weights, means, covs


@pytest.mark.parametrize("D", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_regress_matches_gmr_package(D, seed):
    rng = np.random.default_rng(seed)
    w, m, C = random_mixture(rng, K=int(rng.integers(1, 6)), D=D)
    ours = GaussianMixture.from_parameters(w, m, C)
    peer = PeerGMM(len(w), priors=w, means=m, covariances=C)
    n_in = int(rng.integers(1, D))
    in_idx = rng.permutation(D)[:n_in]
    X = rng.normal(scale=2.0, size=(300, n_in))
    np.testing.assert_allclose(ours.regress(X, in_idx), peer.predict(in_idx, X), rtol=0, atol=1e-10)


def test_condition_matches_gmr_package():
    rng = np.random.default_rng(3)
    w, m, C = random_mixture(rng, 4, 5)
    ours = GaussianMixture.from_parameters(w, m, C).condition([0, 3], [0.2, -0.4])
    peer = PeerGMM(4, priors=w, means=m, covariances=C).condition([0, 3], np.array([0.2, -0.4]))
    np.testing.assert_allclose(ours.weights_, peer.priors, atol=1e-12)
    np.testing.assert_allclose(ours.means_, peer.means, atol=1e-12)
    np.testing.assert_allclose(ours.covariances_, peer.covariances, atol=1e-12)


def test_regress_cov_is_conditional_mixture_cov():
    rng = np.random.default_rng(4)
    w, m, C = random_mixture(rng, 3, 4)
    g = GaussianMixture.from_parameters(w, m, C)
    X = rng.normal(size=(5, 2))
    mean, cov = g.regress(X, [0, 1], return_cov=True)
    for i, x in enumerate(X):
        cond = g.condition([0, 1], x)
        mu = cond.weights_ @ cond.means_
        second = np.einsum("k,kij->ij", cond.weights_, cond.covariances_ + cond.means_[:, :, None] * cond.means_[:, None, :])
        np.testing.assert_allclose(mean[i], mu, atol=1e-12)
        np.testing.assert_allclose(cov[i], second - np.outer(mu, mu), atol=1e-12)
        assert np.all(np.linalg.eigvalsh(cov[i]) > 0)


def test_log_likelihood_matches_sklearn():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(400, 3)) @ rng.normal(size=(3, 3))
    sk = SkGMM(4, random_state=0).fit(X)
    ours = GaussianMixture.from_parameters(sk.weights_, sk.means_, sk.covariances_)
    np.testing.assert_allclose(ours.log_likelihood(X), sk.score_samples(X), rtol=0, atol=1e-10)
    np.testing.assert_allclose(ours.responsibilities(X), sk.predict_proba(X), atol=1e-10)


@pytest.mark.parametrize("cov_type", ["full", "diag", "spherical", "tied"])
def test_fit_gives_full_covariances_and_is_seeded(cov_type):
    rng = np.random.default_rng(6)
    X = np.vstack([rng.normal(loc=c, size=(100, 2)) for c in ([0, 0], [5, 5], [-5, 4])])
    a = GaussianMixture(3, covariance_type=cov_type, random_state=1).fit(X)
    b = GaussianMixture(3, covariance_type=cov_type, random_state=1).fit(X)
    assert a.covariances_.shape == (3, 2, 2)
    np.testing.assert_array_equal(a.means_, b.means_)
    centres = sorted(map(tuple, np.round(a.means_)))
    assert np.allclose(sorted(centres), sorted([(0, 0), (5, 5), (-5, 4)]), atol=1.0)


def test_far_points_and_near_singular_covariance_stay_finite():
    w = np.array([0.5, 0.5])
    m = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    C = np.array([np.diag([1.0, 1.0, 1.0]), np.diag([1.0, 1.0, 1.0])])
    C[1, :2, :2] = [[1.0, 1.0 - 1e-13], [1.0 - 1e-13, 1.0]]  # nearly singular input block
    C[1] += 1e-15 * np.eye(3)
    g = GaussianMixture.from_parameters(w, m, C)
    X = np.array([[1e4, -1e4], [0.3, 0.2], [1e-8, 0.0]])
    y, cov = g.regress(X, [0, 1], return_cov=True)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(cov))
    assert np.all(np.isfinite(g.log_likelihood(np.c_[X, np.zeros(3)])))


def test_sample_moments_and_reproducibility():
    rng = np.random.default_rng(7)
    w, m, C = random_mixture(rng, 3, 2)
    g = GaussianMixture.from_parameters(w, m, C)
    S = g.sample(200_000, random_state=0)
    np.testing.assert_array_equal(S[:10], g.sample(200_000, random_state=0)[:10])
    mean = w @ m
    np.testing.assert_allclose(S.mean(0), mean, atol=0.03)
    cov = np.einsum("k,kij->ij", w, C + m[:, :, None] * m[:, None, :]) - np.outer(mean, mean)
    np.testing.assert_allclose(np.cov(S.T), cov, atol=0.05)


def test_marginal_and_ellipses():
    C = np.array([[[4.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 9.0]]])
    g = GaussianMixture.from_parameters([1.0], [[1.0, 2.0, 3.0]], C)
    marg = g.marginal([2, 0])
    np.testing.assert_array_equal(marg.means_, [[3.0, 1.0]])
    np.testing.assert_array_equal(marg.covariances_[0], [[9.0, 0.0], [0.0, 4.0]])
    e = g.ellipses((0, 1), n_std=1.0)
    np.testing.assert_allclose([e.widths[0], e.heights[0]], [4.0, 2.0])
    assert abs(e.angles[0]) % 180 == pytest.approx(0.0, abs=1e-9)
    rot = g.ellipses((1, 0), n_std=1.0)
    assert abs(abs(rot.angles[0]) - 90.0) < 1e-9


def test_bad_input_is_refused_with_the_argument_named():
    X = np.random.default_rng(0).normal(size=(10, 2))
    with pytest.raises(ValueError, match="X contains NaN"):
        GaussianMixture(2).fit(np.r_[X, [[np.nan, 0.0]]])
    with pytest.raises(ValueError, match="X contains NaN or inf"):
        GaussianMixture(2).fit(np.r_[X, [[np.inf, 0.0]]])
    with pytest.raises(ValueError, match="X must have 2"):
        GaussianMixture(2).fit(X[:, 0])
    with pytest.raises(ValueError, match="X needs at least 1"):
        GaussianMixture(1).fit(np.empty((0, 2)))
    with pytest.raises(ValueError, match="n_components=11 is larger"):
        GaussianMixture(11).fit(X)
    with pytest.raises(ValueError, match="covariance_type"):
        GaussianMixture(2, covariance_type="banana").fit(X)
    with pytest.raises(ValueError, match=r"covariances\[0\] is not positive definite"):
        GaussianMixture.from_parameters([1.0], [[0.0, 0.0]], [[[1.0, 2.0], [2.0, 1.0]]])
    with pytest.raises(ValueError, match="covariances must be symmetric"):
        GaussianMixture.from_parameters([1.0], [[0.0, 0.0]], [[[1.0, 0.5], [0.0, 1.0]]])
    with pytest.raises(ValueError, match="weights must be non-negative and sum to 1"):
        GaussianMixture.from_parameters([0.7, 0.7], np.zeros((2, 1)), np.ones((2, 1, 1)))
    with pytest.raises(ValueError, match="covariances must have shape"):
        GaussianMixture.from_parameters([1.0], [[0.0, 0.0]], np.eye(3)[None])
    g = GaussianMixture(2, random_state=0).fit(X)
    with pytest.raises(ValueError, match=r"X must have shape \(n_samples, 1\)"):
        g.regress(X, [0])
    with pytest.raises(ValueError, match="in_idx must index dimensions"):
        g.regress(X[:, :1], [5])
    with pytest.raises(ValueError, match="overlap"):
        g.regress(X[:, :1], [0], [0])
    with pytest.raises(ValueError, match="nothing left to predict"):
        g.regress(X, [0, 1])
    g.regress(X[:, :1], [0])  # a cached valid request must not make similar invalid ones pass
    for bad in ([[0]], [0.0], np.array([0.0])):
        with pytest.raises(ValueError, match="in_idx must be a non-empty 1-D sequence of integer"):
            g.regress(X[:, :1], bad)
    with pytest.raises(NotFittedError):
        GaussianMixture(2).log_likelihood(X)
    with pytest.raises(NotFittedError):
        GaussianMixture(2).log_likelihood_function()


def test_fast_log_likelihood_function_matches_log_likelihood():
    """The precomputed evaluator gives log_likelihood's values, on several mixtures and dimensions,
    including points far in the tails (log-sum-exp, not a sum of exponentials)."""
    rng = np.random.default_rng(11)
    for d, k in ((1, 1), (3, 4), (9, 10)):
        X = rng.standard_normal((300, d)) @ rng.standard_normal((d, d)) + rng.standard_normal(d)
        g = GaussianMixture(k, random_state=0).fit(X)
        Q = np.vstack([X[:20], 30.0 * rng.standard_normal((20, d))])
        np.testing.assert_allclose(g.log_likelihood_function()(Q), g.log_likelihood(Q), rtol=1e-9, atol=1e-9)
        # and on a batch large enough for the per-component matrix products
        Q = np.vstack([X, 30.0 * rng.standard_normal((20, d))])
        np.testing.assert_allclose(g.log_likelihood_function()(Q), g.log_likelihood(Q), rtol=1e-9, atol=1e-9)


def test_estimator_protocol_and_conditional_terms():
    from sklearn.base import clone

    from probmp.gmm import ConditionalTerms

    rng = np.random.default_rng(4)
    X = np.column_stack([rng.standard_normal(200), rng.standard_normal(200)])
    X[:, 1] += 2 * X[:, 0]
    g = GaussianMixture(n_components=2, covariance_type="diag", reg_covar=1e-5, random_state=3)
    params = g.get_params()
    assert params == {"n_components": 2, "covariance_type": "diag", "reg_covar": 1e-5, "max_iter": 100,
                      "tol": 1e-3, "n_init": 1, "random_state": 3}
    assert not [k for k in vars(g) if k not in params]          # __init__ only stores
    for call in (lambda: g.regress(X[:, :1], [0]), lambda: g.conditional_terms([0]), lambda: g.sample(3)):
        with pytest.raises(NotFittedError):
            call()
    assert g.fit(X) is g
    twin = clone(g)
    assert twin.get_params() == params and not hasattr(twin, "means_")
    np.testing.assert_array_equal(twin.fit(X).means_, g.means_)
    assert g.set_params(n_components=3) is g and g.n_components == 3
    g.set_params(n_components=2).fit(X)
    terms = g.conditional_terms([0], [1])
    assert isinstance(terms, ConditionalTerms)
    assert terms.input_means.shape == (2, 1) and terms.maps.shape == (2, 1, 2) and terms.covariances.shape == (2, 1, 1)
    # the named terms are the conditional of each component: N(μ_y + W (x − μ_x), Σ_yy − W Σ_xy)
    for k in range(2):
        S = g.covariances_[k]
        W = S[1, 0] / S[0, 0]
        np.testing.assert_allclose(terms.maps[k, 0, 1], W, rtol=1e-12)
        np.testing.assert_allclose(terms.covariances[k, 0, 0], S[1, 1] - W * S[0, 1], rtol=1e-12)
        np.testing.assert_allclose(terms.input_chol[k, 0, 0], np.sqrt(S[0, 0]), rtol=1e-12)
        np.testing.assert_allclose(terms.log_norms[k], np.log(g.weights_[k]) - 0.5 * np.log(2 * np.pi * S[0, 0]), rtol=1e-12)
    np.testing.assert_array_equal(terms.output_means, g.means_[:, [1]])
    # the regression those terms define is regress's
    x = np.array([[0.3], [-1.2]])
    h = np.exp(terms.log_norms - 0.5 * ((x - terms.input_means[:, 0]) / terms.input_chol[:, 0, 0]) ** 2)
    h /= h.sum(1, keepdims=True)
    mean = (h * (terms.output_means[:, 0] + terms.maps[:, 0, 1] * (x - terms.input_means[:, 0]))).sum(1)
    np.testing.assert_allclose(g.regress(x, [0], [1])[:, 0], mean, rtol=1e-12)
    assert g.conditional_terms([0]) is g.conditional_terms(np.array([0]), [1])   # cached
    with pytest.raises(ValueError, match="overlap"):
        g.conditional_terms([0], [0])
