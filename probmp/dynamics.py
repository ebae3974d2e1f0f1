"""Dynamics models learned from rollouts, for planning movement primitives.

Two models of the transition x' = f(x, u) + w:

- :class:`LinearGaussianDynamics` — x' = A x + B u + a + w, w ~ N(0, W), fitted by (ridge)
  least squares with an intercept; W is the residual covariance.
- :class:`LocallyLinearDynamics` — Gaussian mixture regression over (x, u, x' − x) (or
  (x, u, x')): p(x' | x, u) is the conditional mixture, and its mean is a smooth blend of
  local linear models. :meth:`LocallyLinearDynamics.linearize` returns the exact Jacobian of
  the GMR mean, including the derivative of the responsibilities.

Both expose the protocol that :mod:`probmp.inference` and :mod:`probmp.pmp` use:
``predict(X, U)``, ``linearize(X, U) -> (A, B, a)``, ``transition_cov(X, U)`` and
``sample(X, U, random_state)``, vectorised over samples, and both are saveable with
:mod:`probmp.io`. :func:`transitions` turns rollouts into (X, U, X') training triples.

Both are scikit-learn estimators: the constructor stores the hyperparameters, ``fit(X, U,
Xnext)`` returns the model, and every query before ``fit`` (or
:meth:`LinearGaussianDynamics.from_matrices`) raises ``sklearn.exceptions.NotFittedError``.
The module is one concept — the learned transition models behind one protocol — and,
at about 510 lines, is kept whole: the two models share the query and training checks.
"""

from __future__ import annotations

import copy

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from . import io
from .gmm import GaussianMixture
from .linalg import eig_psd, psd_factor
from .validation import check_array, check_fitted, check_positive, check_random_state

__all__ = ["LinearGaussianDynamics", "LocallyLinearDynamics", "transitions"]


def transitions(states, controls):
    """Training triples from rollouts.

    Parameters
    ----------
    states : list of arrays (T_i + 1, n) or array (N, T + 1, n)
    controls : list of arrays (T_i, m) or array (N, T, m)

    Returns
    -------
    X : array (Σ T_i, n)
    U : array (Σ T_i, m)
    Xnext : array (Σ T_i, n)
    """
    for name, value in (("states", states), ("controls", controls)):
        if not isinstance(value, (list, tuple, np.ndarray)):
            raise TypeError(f"{name} must be a list of arrays or an array, got {type(value).__name__}")
    if isinstance(states, np.ndarray) and states.ndim == 2:
        states, controls = [states], [controls]
    if len(states) != len(controls) or len(states) == 0:
        raise ValueError(f"states and controls must list the same, non-zero number of rollouts, got {len(states)} and {len(controls)}")
    Xs, Us, Ys = [], [], []
    for i, (S, C) in enumerate(zip(states, controls)):
        S = check_array(S, f"states[{i}]", ndim=2, min_rows=2)
        C = check_array(C, f"controls[{i}]", ndim=2)
        if len(C) != len(S) - 1:
            raise ValueError(f"controls[{i}] must have one row fewer than states[{i}] ({len(S) - 1}), got {len(C)}")
        Xs.append(S[:-1])
        Us.append(C)
        Ys.append(S[1:])
    return np.vstack(Xs), np.vstack(Us), np.vstack(Ys)


def _check_xu(X, U, n, m):
    """Validate query states/controls; return 2-D arrays and whether the input was one sample."""
    X = check_array(X, "X")
    U = check_array(U, "U")
    single = X.ndim == 1
    if single:
        X, U = X[None], np.atleast_1d(U)[None]
    if X.ndim != 2 or X.shape[1] != n:
        raise ValueError(f"X must have shape (N, {n}) or ({n},), got {X.shape}")
    if U.ndim != 2 or U.shape != (len(X), m):
        raise ValueError(f"U must have shape ({len(X)}, {m}), got {U.shape}")
    return X, U, single


def _check_training(X, U, Xnext):
    X = check_array(X, "X", ndim=2, min_rows=2)
    U = check_array(U, "U", ndim=2)
    Xnext = check_array(Xnext, "Xnext", ndim=2)
    if len(U) != len(X) or Xnext.shape != X.shape:
        raise ValueError(f"X, U and Xnext must have the same number of rows and X, Xnext the same shape, got {X.shape}, {U.shape}, {Xnext.shape}")
    return X, U, Xnext


@io.register
class LinearGaussianDynamics(BaseEstimator):
    """Linear-Gaussian dynamics x' = A x + B u + a + w, w ~ N(0, W), by least squares.

    Parameters
    ----------
    fit_intercept : bool
        Estimate the drift a (otherwise a = 0).
    alpha : float
        Ridge penalty on [A, B] (not on a).

    Attributes
    ----------
    A_ : array (n, n)
    B_ : array (n, m)
    a_ : array (n,)
    noise_cov_ : array (n, n)
        Residual covariance, with the degrees-of-freedom correction N − (n + m + 1).
    n_states_, n_controls_ : int
    """

    def __init__(self, fit_intercept=True, alpha=0.0):
        self.fit_intercept = fit_intercept
        self.alpha = alpha

    def fit(self, X, U, Xnext):
        """Fit from transitions.

        Parameters
        ----------
        X : array (N, n)
        U : array (N, m)
        Xnext : array (N, n)

        Returns
        -------
        self
        """
        X, U, Xnext = _check_training(X, U, Xnext)
        alpha = check_positive(self.alpha, "alpha", strict=False)
        N, n = X.shape
        m = U.shape[1]
        Z = np.hstack([X, U])
        if self.fit_intercept:
            zc, yc = Z.mean(0), Xnext.mean(0)
        else:
            zc, yc = np.zeros(n + m), np.zeros(n)
        Zc, Yc = Z - zc, Xnext - yc
        G = Zc.T @ Zc + alpha * np.eye(n + m)
        try:
            coef = np.linalg.solve(G, Zc.T @ Yc).T                  # (n, n + m)
        except np.linalg.LinAlgError as exc:
            raise ValueError("the transitions do not excite every state and control direction (singular design); add data or set alpha > 0") from exc
        resid = Yc - Zc @ coef.T
        dof = max(N - (n + m + int(bool(self.fit_intercept))), 1)
        self._set(coef[:, :n], coef[:, n:], yc - coef @ zc, resid.T @ resid / dof)
        return self

    @classmethod
    def from_matrices(cls, A, B, a=None, noise_cov=None):
        """A fitted model with given matrices (known dynamics).

        Parameters
        ----------
        A : array (n, n)
        B : array (n, m)
        a : array (n,), optional
        noise_cov : array (n, n), optional
            PSD process-noise covariance (zero by default).

        Returns
        -------
        LinearGaussianDynamics
        """
        A = check_array(A, "A", ndim=2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square, got {A.shape}")
        B = check_array(B, "B", ndim=2)
        if B.shape[0] != n:
            raise ValueError(f"B must have {n} rows, got {B.shape}")
        a = np.zeros(n) if a is None else check_array(a, "a", shape=(n,))
        W = np.zeros((n, n)) if noise_cov is None else check_array(noise_cov, "noise_cov", shape=(n, n))
        eig_psd(W, "noise_cov")
        model = cls()
        model._set(A, B, a, W)
        return model

    def _set(self, A, B, a, W):
        """Set the fitted matrices, all checked first (a failure leaves the model as it was)."""
        if not all(np.all(np.isfinite(M)) for M in (A, B, a, W)):
            raise ValueError("X, U, Xnext: the least-squares fit is not finite (values too large for float64?); rescale the data")
        W = 0.5 * (W + W.T)
        noise_sqrt = psd_factor(W, "noise_cov")
        self.A_, self.B_, self.a_ = A, B, a
        self.noise_cov_ = W
        self.n_states_, self.n_controls_ = B.shape
        self._noise_sqrt = noise_sqrt

    def _check_fitted(self):
        if getattr(self, "A_", None) is None:
            raise NotFittedError("this LinearGaussianDynamics is not fitted: call fit or from_matrices")

    def predict(self, X, U):
        """Mean next state A x + B u + a.

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.

        Returns
        -------
        array (N, n) or (n,)
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        Y = X @ self.A_.T + U @ self.B_.T + self.a_
        return Y[0] if single else Y

    def sample(self, X, U, random_state=None):
        """Draw next states x' ~ N(A x + B u + a, W).

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.
        random_state : None, int or numpy.random.Generator

        Returns
        -------
        array (N, n) or (n,)
        """
        rng = check_random_state(random_state)
        mean = self.predict(X, U)
        return mean + rng.standard_normal(mean.shape) @ self._noise_sqrt.T

    def linearize(self, X, U):
        """Local model (A, B, a) at each query; constant for a linear model.

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.

        Returns
        -------
        A : array (N, n, n) or (n, n)
        B : array (N, n, m) or (n, m)
        a : array (N, n) or (n,)
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        if single:
            return self.A_.copy(), self.B_.copy(), self.a_.copy()
        N = len(X)
        return (np.broadcast_to(self.A_, (N,) + self.A_.shape).copy(),
                np.broadcast_to(self.B_, (N,) + self.B_.shape).copy(),
                np.broadcast_to(self.a_, (N,) + self.a_.shape).copy())

    def transition_cov(self, X, U):
        """Process-noise covariance W at each query.

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.

        Returns
        -------
        array (N, n, n) or (n, n)
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        return self.noise_cov_.copy() if single else np.broadcast_to(self.noise_cov_, (len(X),) + self.noise_cov_.shape).copy()

    def to_state(self):
        self._check_fitted()
        return ({"fit_intercept": bool(self.fit_intercept), "alpha": float(self.alpha)},
                {"A": self.A_, "B": self.B_, "a": self.a_, "noise_cov": self.noise_cov_})

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(**params)
        model._set(arrays["A"], arrays["B"], arrays["a"], arrays["noise_cov"])
        return model


@io.register
class LocallyLinearDynamics(BaseEstimator):
    """GMR dynamics: a Gaussian mixture over (x, u, y), y = x' − x (``delta=True``) or x'.

    The mean E[y | x, u] = Σ_k h_k(z) (μ_k^y + W_k (z − μ_k^z)), z = (x, u), blends local linear
    models with the responsibilities h_k(z) ∝ π_k N(z; μ_k^z, Σ_k^zz); data are standardised
    per dimension before EM.

    Parameters
    ----------
    n_components : int
    covariance_type : {"full", "diag", "spherical", "tied"}
    reg_covar : float
        Regularisation of the covariances during EM (in standardised units).
    max_iter, tol, n_init :
        EM settings, see :class:`probmp.gmm.GaussianMixture`.
    delta : bool
        Model the increment x' − x (better conditioned for small time steps).
    random_state : None, int or Generator

    Attributes
    ----------
    gmm_ : GaussianMixture
        Mixture over the standardised (x, u, y).
    center_, scale_ : array (2n + m,)
        Standardisation.
    noise_cov_ : array (n, n)
        Residual covariance of the GMR mean on the training data.
    n_states_, n_controls_ : int
    """

    def __init__(self, n_components=5, covariance_type="full", reg_covar=1e-6, max_iter=100,
                 tol=1e-3, n_init=1, delta=True, random_state=None):
        self.n_components = n_components
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.delta = delta
        self.random_state = random_state

    def fit(self, X, U, Xnext):
        """Fit the mixture to transitions.

        Parameters
        ----------
        X : array (N, n)
        U : array (N, m)
        Xnext : array (N, n)

        Returns
        -------
        self
        """
        X, U, Xnext = _check_training(X, U, Xnext)
        Y = Xnext - X if self.delta else Xnext
        D = np.hstack([X, U, Y])
        center = D.mean(0)
        scale = D.std(0)
        scale = np.where(scale > 1e-12 * max(1.0, np.abs(center).max()), scale, 1.0)
        gmm = GaussianMixture(n_components=self.n_components, covariance_type=self.covariance_type,
                              reg_covar=self.reg_covar, max_iter=self.max_iter, tol=self.tol,
                              n_init=self.n_init, random_state=self.random_state)
        if not (np.all(np.isfinite(center)) and np.all(np.isfinite(scale))):
            raise ValueError("X, U, Xnext: their mean or spread is not finite (values too large for float64); rescale the data")
        gmm.fit((D - center) / scale)
        trial = copy.copy(self)  # fitted on a copy, so that a failure leaves this model as it was
        trial._set(gmm, center, scale, X.shape[1], U.shape[1], None)
        resid = Xnext - trial.predict(X, U)
        dof = max(len(X) - 1, 1)
        noise_cov = resid.T @ resid / dof
        if not np.all(np.isfinite(noise_cov)):
            raise ValueError("X, U, Xnext: the residual covariance is not finite; rescale the data")
        self._set(gmm, center, scale, X.shape[1], U.shape[1], noise_cov)
        return self

    def _set(self, gmm, center, scale, n, m, noise_cov):
        """Set the fitted state, everything derived first (a failure leaves the model as it was)."""
        d = n + m
        inputs, outputs = np.arange(d), np.arange(d, d + n)
        # the per-component GMR terms of p(y | z), the same (cached) ones GaussianMixture.regress
        # uses: maps[k] = [L_k⁻ᵀ | W_kᵀ] with L_k L_kᵀ = Σ_k^zz and W_k = Σ_k^yz (Σ_k^zz)⁻¹
        terms = gmm.conditional_terms(inputs, outputs)
        maps, cond = terms.maps, terms.covariances
        Linv_T = maps[:, :, :d]
        cond_sqrt = psd_factor(cond, "the conditional covariances of the mixture")
        gmm_in = gmm.marginal(inputs)
        self.gmm_, self.center_, self.scale_ = gmm, center, scale
        self.n_states_, self.n_controls_ = n, m
        self.noise_cov_ = noise_cov
        self._in, self._out = inputs, outputs
        self._Szz_inv = Linv_T @ np.swapaxes(Linv_T, 1, 2)          # (K, d, d)
        self._W = np.swapaxes(maps[:, :, d:], 1, 2)                 # (K, n, d)
        self._cond_sqrt = cond_sqrt
        self._gmm_in = gmm_in

    def _check_fitted(self):
        check_fitted(self, "gmm_")

    def _standardised_inputs(self, X, U):
        d = self.n_states_ + self.n_controls_
        return (np.hstack([X, U]) - self.center_[:d]) / self.scale_[:d]

    def _to_next(self, X, Ys):
        """Next state from standardised outputs (N, n)."""
        d = self.n_states_ + self.n_controls_
        Y = self.center_[d:] + self.scale_[d:] * Ys
        return X + Y if self.delta else Y

    def predict(self, X, U):
        """GMR mean of x', via :meth:`GaussianMixture.regress`.

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.

        Returns
        -------
        array (N, n) or (n,)
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        Ys = self.gmm_.regress(self._standardised_inputs(X, U), self._in, self._out)
        Xn = self._to_next(X, Ys)
        return Xn[0] if single else Xn

    def transition_cov(self, X, U):
        """Covariance of the conditional mixture p(x' | x, u).

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.

        Returns
        -------
        array (N, n, n) or (n, n)
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        _, C = self.gmm_.regress(self._standardised_inputs(X, U), self._in, self._out, return_cov=True)
        s = self.scale_[self.n_states_ + self.n_controls_:]
        C = C * s[:, None] * s[None, :]
        return C[0] if single else C

    def sample(self, X, U, random_state=None):
        """Draw x' from the conditional mixture p(x' | x, u).

        Parameters
        ----------
        X : array (N, n) or (n,)
            States.
        U : array (N, m) or (m,)
            Controls.
        random_state : None, int or numpy.random.Generator

        Returns
        -------
        array (N, n) or (n,)
        """
        self._check_fitted()
        rng = check_random_state(random_state)
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        Zs = self._standardised_inputs(X, U)
        h = self._gmm_in.responsibilities(Zs)
        k = (rng.random((len(X), 1)) > np.cumsum(h, axis=1)).sum(1)
        k = np.minimum(k, h.shape[1] - 1)
        d = self.n_states_ + self.n_controls_
        mu = self.gmm_.means_
        mean = mu[k, d:] + np.einsum("nij,nj->ni", self._W[k], Zs - mu[k, :d])
        Ys = mean + np.einsum("nij,nj->ni", self._cond_sqrt[k], rng.standard_normal((len(X), self.n_states_)))
        Xn = self._to_next(X, Ys)
        return Xn[0] if single else Xn

    def linearize(self, X, U):
        """Jacobian of the GMR mean: x' ≈ A x + B u + a around each query.

        The derivative of the responsibilities is included:
        ∂μ/∂z = Σ_k h_k [W_k + m_k (g_k − ḡ)ᵀ], g_k = −(Σ_k^zz)⁻¹ (z − μ_k^z), ḡ = Σ_k h_k g_k.

        Parameters
        ----------
        X : array (N, n) or (n,)
        U : array (N, m) or (m,)

        Returns
        -------
        A : array (N, n, n) or (n, n)
        B : array (N, n, m) or (n, m)
        a : array (N, n) or (n,)
            with A x + B u + a equal to :meth:`predict` at the query.
        """
        self._check_fitted()
        X, U, single = _check_xu(X, U, self.n_states_, self.n_controls_)
        n, m = self.n_states_, self.n_controls_
        d = n + m
        Zs = self._standardised_inputs(X, U)
        h = self._gmm_in.responsibilities(Zs)                       # (N, K)
        mu = self.gmm_.means_
        diff = Zs[:, None, :] - mu[None, :, :d]                     # (N, K, d)
        mk = mu[None, :, d:] + np.einsum("kij,nkj->nki", self._W, diff)   # (N, K, n)
        gk = -np.einsum("kij,nkj->nki", self._Szz_inv, diff)        # (N, K, d)
        gbar = np.einsum("nk,nkd->nd", h, gk)
        mean = np.einsum("nk,nki->ni", h, mk)
        J = np.einsum("nk,kij->nij", h, self._W) + np.einsum("nk,nki,nkj->nij", h, mk, gk - gbar[:, None, :])
        s_in, s_out = self.scale_[:d], self.scale_[d:]
        J = J * s_out[None, :, None] / s_in[None, None, :]          # physical units
        Xn = self._to_next(X, mean)
        A = J[:, :, :n].copy()
        if self.delta:
            A += np.eye(n)
        B = J[:, :, n:].copy()
        a = Xn - np.einsum("nij,nj->ni", A, X) - np.einsum("nij,nj->ni", B, U)
        if single:
            return A[0], B[0], a[0]
        return A, B, a

    def to_state(self):
        self._check_fitted()
        entry, arrays = io.pack(self.gmm_, "gmm")
        seed = self.random_state if isinstance(self.random_state, (int, type(None))) else None
        params = {"n_components": int(self.n_components), "covariance_type": self.covariance_type,
                  "reg_covar": float(self.reg_covar), "max_iter": int(self.max_iter), "tol": float(self.tol),
                  "n_init": int(self.n_init), "delta": bool(self.delta), "random_state": seed,
                  "gmm": entry, "n_states": int(self.n_states_), "n_controls": int(self.n_controls_)}
        arrays.update({"center": self.center_, "scale": self.scale_, "noise_cov": self.noise_cov_})
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        entry = params.pop("gmm")
        n, m = params.pop("n_states"), params.pop("n_controls")
        model = cls(**params)
        gmm = io.unpack(entry, arrays, "gmm")
        model._set(gmm, arrays["center"], arrays["scale"], n, m, arrays["noise_cov"])
        return model
