"""Gaussian mixture models and Gaussian mixture regression (GMR).

A mixture p(x) = Σ_k π_k N(x; μ_k, Σ_k) is fitted by EM (scikit-learn, k-means
initialisation) or built from given parameters with
:meth:`GaussianMixture.from_parameters`. Everything downstream works with full
covariances and their Cholesky factors: log-likelihoods, responsibilities by
log-sum-exp, marginals, conditionals and GMR

    E[y | x] = Σ_k h_k(x) (μ_k^y + Σ_k^{yx} (Σ_k^{xx})⁻¹ (x − μ_k^x)),
    h_k(x) ∝ π_k N(x; μ_k^x, Σ_k^{xx}),

vectorised over query points. A covariance that is numerically singular on the
conditioning dimensions is regularised by the smallest diagonal jitter that makes
its Cholesky factorisation succeed, so regression never divides by zero.

Far queries (squared Mahalanobis distances beyond the float range, e.g. coordinates near
1e300) take a second, scaled path: the query is divided by its magnitude before the
difference and the product, and all weight goes to the nearest component — the exact limit
of the responsibilities — so GMR returns that component's conditional mean instead of
NaN. That path is why this module runs past the ~500 lines of ARCHITECTURE.md: it shares
the per-component terms and caches of the ordinary one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.special import logsumexp
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from probmp.io import register
from probmp.validation import MAX_ELEMENTS, check_array, check_float, check_int, check_positive, check_random_state

__all__ = ["GaussianMixture", "Ellipses", "ConditionalTerms"]

_LOG_2PI = np.log(2.0 * np.pi)
_COVARIANCE_TYPES = ("full", "diag", "spherical", "tied")


class _EllipsesFields(NamedTuple):
    centers: np.ndarray
    widths: np.ndarray
    heights: np.ndarray
    angles: np.ndarray


class Ellipses(_EllipsesFields):
    """Covariance ellipses of a mixture in two dimensions.

    Attributes
    ----------
    centers : ndarray (K, 2)
    widths, heights : ndarray (K,)
        Full axis lengths (2 n_std standard deviations) along the major and minor axes.
    angles : ndarray (K,)
        Counter-clockwise angle of the major axis, in degrees.

    The fields are checked on construction: finite, the centers (K, 2) and the rest (K,),
    the axis lengths >= 0.
    """

    __slots__ = ()

    def __new__(cls, centers, widths, heights, angles):
        centers = check_array(centers, "centers", ndim=2, min_rows=0)
        K = len(centers)
        if centers.shape[1] != 2:
            raise ValueError(f"centers must have shape (K, 2), got {centers.shape}")
        widths, heights, angles = (check_array(v, name, shape=(K,), min_rows=0) for v, name in
                                   ((widths, "widths"), (heights, "heights"), (angles, "angles")))
        for v, name in ((widths, "widths"), (heights, "heights")):
            if np.any(v < 0):
                raise ValueError(f"{name} must be >= 0 (axis lengths), got {v}")
        return super().__new__(cls, centers, widths, heights, angles)


class _ConditionalTermsFields(NamedTuple):
    input_means: np.ndarray
    input_chol: np.ndarray
    output_means: np.ndarray
    maps: np.ndarray
    log_norms: np.ndarray
    covariances: np.ndarray


class ConditionalTerms(_ConditionalTermsFields):
    """Per-component terms of the conditional p(y | x) of a mixture (K components).

    With the input block Σ_k^xx = L_k L_kᵀ and W_k = Σ_k^yx (Σ_k^xx)⁻¹, the conditional of
    component k is N(y; μ_k^y + W_k (x − μ_k^x), Σ_k^yy − W_k Σ_k^xy), and its
    responsibility is h_k(x) ∝ exp(log_norm_k − ½ ‖L_k⁻¹ (x − μ_k^x)‖²).

    Attributes
    ----------
    input_means : ndarray (K, d_in)
        μ_k^x.
    input_chol : ndarray (K, d_in, d_in)
        Lower Cholesky factors L_k of Σ_k^xx (with the least jitter that works).
    output_means : ndarray (K, d_out)
        μ_k^y.
    maps : ndarray (K, d_in, d_in + d_out)
        The stacked maps [L_k⁻ᵀ | W_kᵀ], so that (x − μ_k^x)ᵀ maps_k gives the whitened
        input and the regression offset in one product.
    log_norms : ndarray (K,)
        log π_k − ½ log|2π Σ_k^xx|.
    covariances : ndarray (K, d_out, d_out)
        Conditional covariances Σ_k^yy − W_k Σ_k^xy.

    The fields are checked on construction (once per regression split): finite (a
    ``log_norms`` entry may be −inf, a component of zero weight) and of consistent shapes.
    """

    __slots__ = ()

    def __new__(cls, input_means, input_chol, output_means, maps, log_norms, covariances):
        mu_x = check_array(input_means, "input_means", ndim=2)
        K, d_in = mu_x.shape
        chol = check_array(input_chol, "input_chol", shape=(K, d_in, d_in))
        mu_y = check_array(output_means, "output_means", ndim=2)
        if len(mu_y) != K:
            raise ValueError(f"output_means must have shape ({K}, d_out), got {mu_y.shape}")
        d_out = mu_y.shape[1]
        M = check_array(maps, "maps", shape=(K, d_in, d_in + d_out))
        ln = check_array(log_norms, "log_norms", shape=(K,), finite=False)
        if np.any(np.isnan(ln)) or np.any(ln == np.inf):
            raise ValueError("log_norms contains NaN or +inf")
        cov = check_array(covariances, "covariances", shape=(K, d_out, d_out))
        return super().__new__(cls, mu_x, chol, mu_y, M, ln, cov)


def _far_projection(X: np.ndarray, center: np.ndarray, transform: np.ndarray):
    """``(x − c) @ transform`` for far rows without overflow, as a log distance and a product.

    Each row is divided by ``p = max(|x|, |c|)`` before the difference and the product,
    so nothing overflows on the way. Returns ``(log_sq, proj)``: ``log_sq`` (r,) is
    ``log ‖((x − c) @ transform)[:d]‖²`` with ``d = len(c)`` (the whitened part) and
    ``proj`` (r, n_cols) the product itself, ``inf`` only where its true value is not
    representable.
    """
    p = np.maximum(np.max(np.abs(X), axis=1), np.max(np.abs(center)))
    p = np.where(p > 0, p, 1.0)
    ratio = X / p[:, None] - center / p[:, None]
    unit = ratio @ transform
    z = unit[:, :len(center)]
    with np.errstate(divide="ignore", over="ignore"):
        log_sq = 2.0 * np.log(p) + np.log(np.einsum("ri,ri->r", z, z))
        return log_sq, unit * p[:, None]


def _nearest(log_sq: np.ndarray, log_weights: np.ndarray) -> np.ndarray:
    """Index (r,) of the component of least log squared distance among those of positive weight."""
    return np.argmin(np.where(np.isneginf(log_weights)[None, :], np.inf, log_sq), axis=1)


def _cholesky(cov: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of ``cov`` (d, d), with the least jitter that works."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        pass
    scale = max(float(np.trace(cov)) / len(cov), np.finfo(float).tiny)
    for exponent in range(-12, 1):
        try:
            return np.linalg.cholesky(cov + (scale * 10.0**exponent) * np.eye(len(cov)))
        except np.linalg.LinAlgError:
            continue
    raise ValueError("covariance is not positive semi-definite even after regularisation")


def _check_indices(idx, n_features: int, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(idx))
    if arr.size == 0 or arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be a non-empty 1-D sequence of integer indices, got {idx!r}")
    if np.any(arr < 0) or np.any(arr >= n_features):
        raise ValueError(f"{name} must index dimensions 0..{n_features - 1}, got {arr.tolist()}")
    if len(np.unique(arr)) != len(arr):
        raise ValueError(f"{name} has repeated indices: {arr.tolist()}")
    return arr.astype(int)


@register
class GaussianMixture(BaseEstimator):
    """Gaussian mixture model with exact, vectorised GMR.

    Parameters
    ----------
    n_components : int
        Number of Gaussians K.
    covariance_type : {"full", "diag", "spherical", "tied"}
        Constraint on the covariances during EM; the fitted ``covariances_`` are
        always stored as full (K, D, D) matrices.
    reg_covar : float
        Non-negative regularisation added to the covariance diagonals during EM.
    max_iter : int
        Maximum number of EM iterations.
    tol : float
        EM convergence threshold on the lower-bound gain.
    n_init : int
        Number of EM restarts; the best is kept.
    random_state : None, int or numpy.random.Generator
        Seed of the k-means initialisation.

    Attributes
    ----------
    weights_ : ndarray (K,)
        Mixing weights π_k.
    means_ : ndarray (K, D)
    covariances_ : ndarray (K, D, D)
    n_features_in_ : int
        D.
    """

    def __init__(self, n_components=1, covariance_type="full", reg_covar=1e-6,
                 max_iter=100, tol=1e-3, n_init=1, random_state=None):
        self.n_components = n_components
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.random_state = random_state

    # ------------------------------------------------------------------ fitting
    def fit(self, X) -> "GaussianMixture":
        """Fit the mixture to samples by EM.

        Parameters
        ----------
        X : array_like (n_samples, D)

        Returns
        -------
        self
        """
        from sklearn.mixture import GaussianMixture as _SkGMM

        X = check_array(X, "X", ndim=2)
        if X.shape[1] == 0:
            raise ValueError("X must have at least one feature (column), got shape (n, 0)")
        if isinstance(self.n_components, (bool, np.bool_)) or not isinstance(self.n_components, (int, np.integer)) \
                or self.n_components < 1:
            raise ValueError(f"n_components must be a positive integer, got {self.n_components!r}")
        check_int(self.max_iter, "max_iter", minimum=1)
        check_int(self.n_init, "n_init", minimum=1)
        check_float(self.tol, "tol", minimum=0.0)
        if self.n_components > len(X):
            raise ValueError(f"n_components={self.n_components} is larger than the number of samples ({len(X)})")
        if self.covariance_type not in _COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {_COVARIANCE_TYPES}, got {self.covariance_type!r}")
        if isinstance(self.reg_covar, (str, bytes)) or not np.isfinite(self.reg_covar) or self.reg_covar < 0:
            raise ValueError(f"reg_covar must be >= 0, got {self.reg_covar!r}")
        rng = check_random_state(self.random_state)
        sk = _SkGMM(n_components=int(self.n_components), covariance_type=self.covariance_type,
                    reg_covar=self.reg_covar, max_iter=self.max_iter, tol=self.tol,
                    n_init=self.n_init, init_params="kmeans",
                    random_state=int(rng.integers(2**31 - 1)))
        sk.fit(X)
        if not all(np.all(np.isfinite(a)) for a in (sk.weights_, sk.means_, sk.covariances_)):
            raise ValueError("X: EM produced non-finite parameters (values too large or too spread "
                             f"for float64: max |X| = {np.max(np.abs(X)):.3g}); rescale X")
        K, D = sk.means_.shape
        if self.covariance_type == "full":
            covs = sk.covariances_
        elif self.covariance_type == "tied":
            covs = np.broadcast_to(sk.covariances_, (K, D, D))
        elif self.covariance_type == "diag":
            covs = sk.covariances_[:, :, None] * np.eye(D)
        else:
            covs = sk.covariances_[:, None, None] * np.eye(D)
        self._set_parameters(sk.weights_, sk.means_, np.array(covs))
        self.converged_ = bool(sk.converged_)
        self.n_iter_ = int(sk.n_iter_)
        return self

    @classmethod
    def from_parameters(cls, weights, means, covariances) -> "GaussianMixture":
        """Build a fitted mixture from given parameters.

        Parameters
        ----------
        weights : array_like (K,)
            Non-negative, summing to one (renormalised if within 1e-8 of one).
        means : array_like (K, D)
        covariances : array_like (K, D, D)
            Symmetric positive definite.
        """
        means = check_array(means, "means", ndim=2)
        model = cls(n_components=len(means))
        model._set_parameters(weights, means, covariances)
        return model

    def _set_parameters(self, weights, means, covariances, normalize=True) -> None:
        weights = check_array(weights, "weights", ndim=1)
        means = check_array(means, "means", ndim=2)
        K, D = means.shape
        if weights.shape != (K,):
            raise ValueError(f"weights must have shape ({K},) to match means, got {weights.shape}")
        if np.any(weights < 0) or abs(weights.sum() - 1.0) > 1e-8:
            raise ValueError(f"weights must be non-negative and sum to 1, got sum {weights.sum()!r}")
        covariances = check_array(covariances, "covariances", ndim=3)
        if covariances.shape != (K, D, D):
            raise ValueError(f"covariances must have shape ({K}, {D}, {D}), got {covariances.shape}")
        if not np.allclose(covariances, np.swapaxes(covariances, 1, 2),
                           rtol=1e-10, atol=1e-12 * max(1.0, float(np.abs(covariances).max()))):
            raise ValueError("covariances must be symmetric")
        chol = np.empty_like(covariances)
        for k in range(K):
            try:
                chol[k] = np.linalg.cholesky(covariances[k])
            except np.linalg.LinAlgError as exc:
                raise ValueError(f"covariances[{k}] is not positive definite") from exc
        self.weights_ = weights / weights.sum() if normalize else weights
        self.means_ = means
        self.covariances_ = covariances
        self.n_features_in_ = D
        self._chol = chol
        self._regression_cache: dict = {}
        self._index_cache: dict = {}

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise NotFittedError("this GaussianMixture is not fitted yet: call fit or from_parameters")

    def _check_X(self, X, n_features: int, name: str = "X") -> np.ndarray:
        X = check_array(X, name)
        if X.ndim == 1 and n_features >= 1:
            X = X.reshape(1, -1) if X.shape[0] == n_features else X.reshape(-1, 1)
        if X.ndim != 2 or X.shape[1] != n_features:
            raise ValueError(f"{name} must have shape (n_samples, {n_features}), got {np.shape(X)}")
        return X

    # --------------------------------------------------------------- densities
    def _weighted_log_densities(self, X) -> np.ndarray:
        """log π_k + log N(x_i; μ_k, Σ_k) for every sample and component -> (n, K).

        An entry whose squared Mahalanobis distance exceeds the float range is -inf.
        """
        out = np.empty((len(X), len(self.means_)))
        for k, (mean, chol) in enumerate(zip(self.means_, self._chol)):
            with np.errstate(over="ignore", invalid="ignore"):
                z = solve_triangular(chol, (X - mean).T, lower=True, check_finite=False)
                sq = np.einsum("ij,ij->j", z, z)
            out[:, k] = -0.5 * np.where(np.isnan(sq), np.inf, sq) - np.log(np.diag(chol)).sum()
        with np.errstate(divide="ignore"):
            return out + np.log(self.weights_) - 0.5 * X.shape[1] * _LOG_2PI

    def _far_responsibilities(self, X, log_p) -> np.ndarray:
        """Responsibilities (n, K) from log weights ``log_p``; a query whose distances to
        every component overflowed belongs wholly to its nearest component (in the
        Mahalanobis sense), the exact limit of the responsibilities far out."""
        peak = log_p.max(axis=1, keepdims=True)
        lost = ~np.isfinite(peak[:, 0])
        if not lost.any():
            return np.exp(log_p - logsumexp(log_p, axis=1, keepdims=True))
        h = np.zeros_like(log_p)
        kept = ~lost
        h[kept] = np.exp(log_p[kept] - logsumexp(log_p[kept], axis=1, keepdims=True))
        rows = X[lost]
        log_sq = np.column_stack([_far_projection(rows, mean, np.linalg.inv(chol).T)[0]
                                  for mean, chol in zip(self.means_, self._chol)])
        h[np.flatnonzero(lost), _nearest(log_sq, np.log(np.where(self.weights_ > 0, self.weights_, 0) + 0.0))] = 1.0
        return h

    def log_likelihood(self, X) -> np.ndarray:
        """Log density log p(x) of each sample.

        Parameters
        ----------
        X : array_like (n_samples, D)

        Returns
        -------
        ndarray (n_samples,)
        """
        self._check_fitted()
        X = self._check_X(X, self.n_features_in_)
        return logsumexp(self._weighted_log_densities(X), axis=1)

    def log_likelihood_function(self):
        """A fast evaluator ``f(X (n, D)) -> (n,)`` of :meth:`log_likelihood` for repeated small
        queries (a sensor loop checking a few poses at 100 Hz): the inverse Cholesky factors are
        computed once, and each call is two einsums and a log-sum-exp instead of one triangular
        solve per component (from 256 points on, one matrix product per component: the same values
        to rounding). ``f`` does no input checking and has no far-query path: use it on
        finite points of dimension D that the caller has checked (the tests compare it with
        :meth:`log_likelihood`).

        Returns
        -------
        callable
            ``f(X)`` with X an ndarray (n, D) of floats, returning log p(x) as an ndarray (n,).
        """
        self._check_fitted()
        mu = np.ascontiguousarray(self.means_, dtype=float)
        L = np.linalg.cholesky(np.asarray(self.covariances_, float))
        Linv = np.ascontiguousarray(np.linalg.inv(L))
        with np.errstate(divide="ignore"):
            log_c = np.log(self.weights_) - np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * mu.shape[1] * _LOG_2PI
        einsum = np.einsum
        LinvT = np.ascontiguousarray(Linv.transpose(0, 2, 1))
        shift = np.einsum("kj,kij->ki", mu, Linv)[:, None, :]       # L_k⁻¹ μ_k, (K, 1, D)

        def f(X):
            if len(X) >= 256:   # many points: one matrix product per component, (K, n, D)
                w = np.matmul(X[None], LinvT) - shift
                a = log_c - 0.5 * einsum("kni,kni->nk", w, w)
            else:
                w = einsum("kij,nkj->nki", Linv, X[:, None, :] - mu[None])
                a = log_c - 0.5 * einsum("nki,nki->nk", w, w)
            m = a.max(axis=1)
            return m + np.log(np.exp(a - m[:, None]).sum(axis=1))

        return f

    def responsibilities(self, X) -> np.ndarray:
        """Posterior probability of each component, p(k | x), by log-sum-exp.

        Parameters
        ----------
        X : array_like (n_samples, D)

        Returns
        -------
        ndarray (n_samples, K)
            Rows sum to one.
        """
        self._check_fitted()
        X = self._check_X(X, self.n_features_in_)
        with np.errstate(divide="ignore"):
            return self._far_responsibilities(X, self._weighted_log_densities(X))

    # ------------------------------------------------------ marginals, conditionals
    def marginal(self, idx) -> "GaussianMixture":
        """Mixture over the dimensions ``idx`` (in that order)."""
        self._check_fitted()
        idx = _check_indices(idx, self.n_features_in_, "idx")
        return GaussianMixture.from_parameters(self.weights_, self.means_[:, idx],
                                               self.covariances_[:, idx[:, None], idx])

    def conditional_terms(self, in_idx, out_idx=None) -> ConditionalTerms:
        """Per-component terms of the conditional p(y | x) (the GMR of :meth:`regress`).

        Parameters
        ----------
        in_idx : sequence of int
            Input dimensions x.
        out_idx : sequence of int, optional
            Output dimensions y; by default all others in ascending order.

        Returns
        -------
        ConditionalTerms
            Cached per (in_idx, out_idx): treat the arrays as read-only.
        """
        in_idx, out_idx = self._prepare_regression(in_idx, out_idx)
        return self._regression_terms(in_idx, out_idx)

    def _regression_terms(self, in_idx: np.ndarray, out_idx: np.ndarray) -> ConditionalTerms:
        """:meth:`conditional_terms` for checked index arrays, cached per (in_idx, out_idx)."""
        key = (in_idx.tobytes(), out_idx.tobytes())
        if key not in self._regression_cache:
            K, d_in, d_out = len(self.weights_), len(in_idx), len(out_idx)
            chol_in = np.empty((K, d_in, d_in))
            maps = np.empty((K, d_in, d_in + d_out))
            cond_cov = np.empty((K, d_out, d_out))
            for k in range(K):
                cov = self.covariances_[k]
                chol_in[k] = _cholesky(cov[np.ix_(in_idx, in_idx)])
                cov_xy = cov[np.ix_(in_idx, out_idx)]
                W = cho_solve((chol_in[k], True), cov_xy, check_finite=False).T
                maps[k, :, :d_in] = solve_triangular(chol_in[k], np.eye(d_in), lower=True).T
                maps[k, :, d_in:] = W.T
                cond = cov[np.ix_(out_idx, out_idx)] - W @ cov_xy
                cond_cov[k] = 0.5 * (cond + cond.T)
            with np.errstate(divide="ignore"):
                log_norm = (np.log(self.weights_) - np.log(np.diagonal(chol_in, axis1=1, axis2=2)).sum(1)
                            - 0.5 * d_in * _LOG_2PI)
            self._regression_cache[key] = ConditionalTerms(self.means_[:, in_idx], chol_in, self.means_[:, out_idx],
                                                           maps, log_norm, cond_cov)
        return self._regression_cache[key]

    def _prepare_regression(self, in_idx, out_idx):
        """Validated (in_idx, out_idx) index arrays, cached per distinct request."""
        self._check_fitted()
        key = tuple(None if idx is None else (np.asarray(idx).dtype.kind, np.shape(idx), tuple(np.ravel(idx).tolist()))
                    for idx in (in_idx, out_idx))
        if key not in self._index_cache:
            D = self.n_features_in_
            checked_in = _check_indices(in_idx, D, "in_idx")
            if out_idx is None:
                checked_out = np.setdiff1d(np.arange(D), checked_in)
                if checked_out.size == 0:
                    raise ValueError("in_idx covers every dimension: nothing left to predict")
            else:
                checked_out = _check_indices(out_idx, D, "out_idx")
            if np.intersect1d(checked_in, checked_out).size:
                raise ValueError(f"in_idx {checked_in.tolist()} and out_idx {checked_out.tolist()} overlap")
            self._index_cache[key] = (checked_in, checked_out)
        return self._index_cache[key]

    def condition(self, in_idx, x) -> "GaussianMixture":
        """Conditional mixture p(y | x) over the remaining dimensions (ascending order).

        Parameters
        ----------
        in_idx : sequence of int
            Conditioning dimensions.
        x : array_like (len(in_idx),)
            Their values.
        """
        in_idx, out_idx = self._prepare_regression(in_idx, None)
        x = check_array(x, "x", shape=(len(in_idx),))
        _, h, means_k, cond_cov = self._gmr(x[None, :], in_idx, out_idx)
        return GaussianMixture.from_parameters(h[0], means_k[0], cond_cov)

    def regress(self, X, in_idx, out_idx=None, return_cov=False):
        """Gaussian mixture regression: the mean (and covariance) of p(y | x) per sample.

        Parameters
        ----------
        X : array_like (n_samples, len(in_idx))
            Values of the input dimensions.
        in_idx : sequence of int
            Input dimensions.
        out_idx : sequence of int, optional
            Output dimensions; by default all others in ascending order.
        return_cov : bool
            Also return the covariance of the conditional mixture.

        Returns
        -------
        mean : ndarray (n_samples, len(out_idx))
        cov : ndarray (n_samples, len(out_idx), len(out_idx)), if ``return_cov``
        """
        in_idx, out_idx = self._prepare_regression(in_idx, out_idx)
        X = self._check_X(X, len(in_idx))
        mean, h, means_k, cond_cov = self._gmr(X, in_idx, out_idx)
        if not return_cov:
            return mean
        cov = np.einsum("nk,kij->nij", h, cond_cov)
        within = np.einsum("nii->n", cov)
        with np.errstate(over="ignore", invalid="ignore"):
            second = np.max(np.where(h[:, :, None] > 0, means_k, 0.0) ** 2, axis=(1, 2))
            # the difference of second moments loses the digits of the spread where the means
            # are far larger than it (far queries): there, Σ_k h_k (m_k − m)(m_k − m)ᵀ instead
            spread = ~(second <= 1e8 * within)
        keep = ~spread
        second_moments = cov[keep].copy()
        for k in range(h.shape[1]):
            mk = means_k[keep, k]
            second_moments += h[keep, k, None, None] * (mk[:, :, None] * mk[:, None, :])
        cov[keep] = second_moments - mean[keep, :, None] * mean[keep, None, :]
        for k in range(h.shape[1]):
            rows = spread & (h[:, k] > 0)
            if not rows.any():
                continue
            with np.errstate(invalid="ignore"):
                dev = means_k[rows, k] - mean[rows]
            dev = np.where(means_k[rows, k] != mean[rows], dev, 0.0)
            cov[rows] += h[rows, k, None, None] * (dev[:, :, None] * dev[:, None, :])
        return mean, cov

    def _gmr(self, X, in_idx, out_idx):
        """GMR core, vectorised over components and samples.

        Returns the mean of p(y | x) (n, d_out), the responsibilities h (n, K), the
        per-component conditional means (n, K, d_out) and covariances (K, d_out, d_out).
        """
        mu_in, _, mu_out, maps, log_norm, cond_cov = self._regression_terms(in_idx, out_idx)
        d_in = X.shape[1]
        with np.errstate(over="ignore", invalid="ignore"):
            proj = np.matmul(X[None] - mu_in[:, None], maps)  # (K, n, d_in + d_out)
            z = proj[..., :d_in]
            log_p = log_norm[:, None] - 0.5 * np.einsum("kni,kni->kn", z, z)
        means_k = proj[..., d_in:]
        means_k += mu_out[:, None]
        peak = log_p.max(axis=0)
        lost = ~np.isfinite(peak)  # every distance overflowed (or is NaN): a far query
        if lost.any():
            log_p[:, lost] = -np.inf
            peak[lost] = 0.0
        log_p -= peak
        h = np.exp(log_p, out=log_p)
        if lost.any():
            self._far_gmr(X, lost, mu_in, mu_out, maps, log_norm, h, means_k)
        h /= h.sum(axis=0)
        if np.all(np.isfinite(means_k)):
            mean = np.einsum("kn,kno->no", h, means_k)
        else:  # a component of zero responsibility may be infinitely far: 0 · inf is 0 here
            mean = np.einsum("kn,kno->no", h, np.where(h[..., None] > 0, means_k, 0.0))
        return mean, h.T, means_k.transpose(1, 0, 2), cond_cov

    @staticmethod
    def _far_gmr(X, lost, mu_in, mu_out, maps, log_norm, h, means_k) -> None:
        """GMR at far queries (``lost``), in place on ``h`` (K, n) and ``means_k`` (K, n, d_out).

        Where every squared distance overflows the float range, the responsibilities'
        exact limit is all weight on the nearest component (least Mahalanobis
        distance), and the prediction is its conditional mean μ_k^y + W_k (x − μ_k^x),
        computed with the query scaled first so that a representable answer is returned.
        """
        d_in = X.shape[1]
        rows = X[lost]
        cols = np.flatnonzero(lost)
        log_sq = np.empty((len(rows), len(mu_in)))
        for k in range(len(mu_in)):
            log_sq[:, k], unit = _far_projection(rows, mu_in[k], maps[k])
            means_k[k, cols] = unit[:, d_in:] + mu_out[k]
        nearest = _nearest(log_sq, log_norm)
        h[:, cols] = 0.0
        h[nearest, cols] = 1.0

    # ---------------------------------------------------------------- sampling
    def sample(self, n_samples: int, random_state=None) -> np.ndarray:
        """Draw samples from the mixture.

        Parameters
        ----------
        n_samples : int
        random_state : None, int or numpy.random.Generator

        Returns
        -------
        ndarray (n_samples, D)
        """
        self._check_fitted()
        if isinstance(n_samples, (bool, np.bool_)) or not isinstance(n_samples, (int, np.integer)) or n_samples < 0:
            raise ValueError(f"n_samples must be a non-negative integer, got {n_samples!r}")
        check_int(n_samples, "n_samples", minimum=0, maximum=MAX_ELEMENTS // max(1, self.n_features_in_))
        rng = check_random_state(random_state)
        labels = rng.choice(len(self.weights_), size=n_samples, p=self.weights_)
        z = rng.standard_normal((n_samples, self.n_features_in_))
        return self.means_[labels] + np.einsum("nij,nj->ni", self._chol[labels], z)

    # ---------------------------------------------------------------- geometry
    def ellipses(self, idx=(0, 1), n_std: float = 2.0) -> Ellipses:
        """Covariance ellipses of the components projected on two dimensions.

        Parameters
        ----------
        idx : pair of int
            The two dimensions.
        n_std : float
            Number of standard deviations of the half-axes.
        """
        self._check_fitted()
        idx = _check_indices(idx, self.n_features_in_, "idx")
        if len(idx) != 2:
            raise ValueError(f"idx must name exactly two dimensions, got {idx.tolist()}")
        n_std = check_positive(n_std, "n_std")
        cov = self.covariances_[:, idx[:, None], idx]
        eigval, eigvec = np.linalg.eigh(cov)  # ascending
        major = eigvec[:, :, 1]
        angles = np.degrees(np.arctan2(major[:, 1], major[:, 0]))
        axes = 2.0 * n_std * np.sqrt(np.clip(eigval, 0.0, None))
        return Ellipses(self.means_[:, idx].copy(), axes[:, 1], axes[:, 0], angles)

    # ------------------------------------------------------------- persistence
    def to_state(self):
        self._check_fitted()
        seed = self.random_state if isinstance(self.random_state, (int, type(None))) else None
        params = {"n_components": int(self.n_components), "covariance_type": self.covariance_type,
                  "reg_covar": float(self.reg_covar), "max_iter": int(self.max_iter),
                  "tol": float(self.tol), "n_init": int(self.n_init), "random_state": seed}
        return params, {"weights": self.weights_, "means": self.means_, "covariances": self.covariances_}

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(**params)
        model._set_parameters(arrays["weights"], arrays["means"], arrays["covariances"], normalize=False)
        return model
