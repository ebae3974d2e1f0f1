"""The base of the random-feature regressors with a ridge readout: what the extreme learning
machine (:mod:`probmp.regression.elm`) and static reservoir computing
(:mod:`probmp.regression.static_reservoir`) share — parameter and data checks, input
standardisation, intrinsic plasticity's place in the fit, the readout, prediction, the
Jacobian's chain rule and model files. (A private module: the abstract base is not an
estimator of its own.)
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from sklearn.base import BaseEstimator

from probmp.validation import check_array, check_fitted, check_int, check_positive, check_random_state

from .plasticity import ACTIVATIONS
from .readout import centered_ridge, centered_ridge_blocks, centered_ridge_stats

__all__ = ["MAX_HIDDEN", "RandomFeatureRegressor"]


#: Upper bound on the number of hidden units (a sanity check on the size argument).
MAX_HIDDEN = 100_000

#: Rows of hidden states computed at a time during ``fit`` (the Cholesky readout never holds
#: the whole hidden-state matrix; a block of 1024 × 300 states stays in cache).
FIT_BLOCK = 1024


class RandomFeatureRegressor(BaseEstimator, ABC):
    """Base of the random-feature regressors with a ridge readout (ELM, static reservoir).

    Subclasses define ``fit`` (calling :meth:`_fit_features`), draw their random weights (:meth:`_draw`), compute hidden states from
    standardised inputs (:meth:`_hidden`, with the Jacobian where asked) and adapt gains and
    biases by IP (:meth:`_plasticity`). Fitted attributes common to all: ``n_features_in_``,
    ``n_outputs_``, ``x_mean_``, ``x_scale_`` (n_in,), ``W_in_`` (n_in, N), ``c_`` (N,) (drawn
    biases of the synaptic sums), ``gain_``, ``bias_`` (N,), ``coef_`` (N, n_out),
    ``intercept_`` (n_out,), ``alpha_`` (the absolute ridge penalty used: ``ridge`` times the
    centred hidden features' mean variance, :func:`probmp.regression.readout.centered_ridge`).
    """

    _ARRAYS = ("x_mean", "x_scale", "W_in", "c", "gain", "bias", "coef", "intercept")

    # ------------------------------------------------------------ validation
    def _check_params(self) -> None:
        check_int(self.n_hidden, "n_hidden", minimum=1, maximum=MAX_HIDDEN)
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be 'tanh' or 'logistic', got {self.activation!r}")
        check_positive(self.input_scaling, "input_scaling")
        check_positive(self.bias_scaling, "bias_scaling", strict=False)
        if isinstance(self.ridge, str):
            if self.ridge != "gcv":
                raise ValueError(f"ridge must be a number >= 0 or 'gcv', got {self.ridge!r}")
        else:
            check_positive(self.ridge, "ridge", strict=False)
        if self.solver not in ("cholesky", "svd"):
            raise ValueError(f"solver must be 'cholesky' or 'svd', got {self.solver!r}")
        if self.ip not in (None, "online", "batch"):
            raise ValueError(f"ip must be None, 'online' or 'batch', got {self.ip!r}")
        if self.ip_mean is not None:
            m = float(check_array(self.ip_mean, "ip_mean", ndim=0))
            if self.activation == "logistic" and not 0 < m < 0.5:
                raise ValueError(f"ip_mean must be in (0, 0.5) for logistic units, got {self.ip_mean!r}")
            if self.activation == "tanh" and not -1 < m < 1:
                raise ValueError(f"ip_mean must be in (-1, 1) for tanh units, got {self.ip_mean!r}")
        if self.ip_std is not None:
            s = check_positive(self.ip_std, "ip_std")
            if s >= 1:
                raise ValueError(f"ip_std must be in (0, 1), got {self.ip_std!r}")
        check_positive(self.ip_learning_rate, "ip_learning_rate")
        check_int(self.ip_epochs, "ip_epochs", minimum=1, maximum=10_000)
        check_random_state(self.random_state)

    def _check_X(self, X, name="X"):
        X = check_array(X, name, ndim=2)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"{name} must have shape (n, {self.n_features_in_}), got {X.shape}")
        return X

    @staticmethod
    def _check_XY(X, Y):
        X = check_array(X, "X", ndim=2, min_rows=2)
        if X.shape[1] < 1:
            raise ValueError(f"X must have at least one column, got shape {X.shape}")
        Y = check_array(Y, "Y")
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.ndim != 2 or Y.shape[0] != X.shape[0] or Y.shape[1] < 1:
            raise ValueError(f"Y must have shape ({X.shape[0]}, n_outputs) or ({X.shape[0]},), got {np.shape(Y)}")
        return X, Y

    # ---------------------------------------------------------- subclass API
    @abstractmethod
    def _draw(self, rng, n_in):
        """Random weights: dict with ``W_in`` (n_in, N), ``c`` (N,) and any others."""

    @abstractmethod
    def _hidden(self, U, weights, jacobian=False):
        """Hidden states H (n, N) of standardised inputs U (n, n_in) and, with ``jacobian``,
        dH/dU as (n, n_in, N)."""

    @abstractmethod
    def _plasticity(self, U, weights, rng):
        """Gains and biases (N,) after IP on the standardised training inputs U."""

    def _has_fast_stats(self):
        """Whether :meth:`_readout_stats` is available (the compiled ELM layer)."""
        return False

    def _readout_stats(self, U, Yc, weights):
        """``(G, HtY, sums, shift)`` of the shifted hidden states ``F = H − shift``:
        ``FᵀF``, ``Fᵀ Yc``, the column sums of ``F`` (:func:`probmp.regression.readout.centered_ridge_stats`)."""
        raise NotImplementedError

    def _weights(self):
        return {k: getattr(self, k + "_") for k in self._ARRAYS if k not in ("x_mean", "x_scale", "coef", "intercept")}

    # ------------------------------------------------------------- estimator
    def _fit_features(self, X, Y):
        """The shared ``fit`` (the subclasses' ``fit`` calls it; the base has no ``fit`` of its own,
        so that it is not taken for an estimator)."""
        self._check_params()
        X, Y = self._check_XY(X, Y)
        rng = check_random_state(self.random_state)
        x_mean = X.mean(axis=0)
        std = X.std(axis=0)
        x_scale = np.where(std > 0, std, 1.0)
        U = (X - x_mean) / x_scale
        weights = self._draw(rng, X.shape[1])
        N = weights["c"].shape[0]
        weights["gain"], weights["bias"] = np.ones(N), np.zeros(N)
        if self.ip is not None:
            weights["gain"], weights["bias"] = self._plasticity(U, weights, rng)
        if self.solver == "svd":
            H = self._hidden(U, weights)
            coef, intercept, alpha = centered_ridge(H, Y, self.ridge, "svd", overwrite=True, relative=True)
        elif self._has_fast_stats():  # compiled: hidden rows, shift, sums and HᵀY in one pass
            y_mean = Y.mean(axis=0)
            Yc = Y - y_mean
            G, HtY, sums, shift = self._readout_stats(U, Yc, weights)
            coef, intercept, alpha = centered_ridge_stats(G, HtY, sums, shift, Yc, y_mean, self.ridge, relative=True)
        else:  # the hidden states in blocks of rows, added to the Gram matrix while in cache
            blocks = ((slice(i, i + FIT_BLOCK), self._hidden(U[i:i + FIT_BLOCK], weights))
                      for i in range(0, U.shape[0], FIT_BLOCK))
            coef, intercept, alpha = centered_ridge_blocks(blocks, Y, self.ridge, relative=True)
        if not (np.all(np.isfinite(coef)) and np.all(np.isfinite(intercept))):
            raise ValueError("X: the hidden states or the readout are not finite (inputs or weights too large)")
        # assign only once everything succeeded (a failed fit changes nothing)
        for k, v in weights.items():
            setattr(self, k + "_", v)
        self.x_mean_, self.x_scale_ = x_mean, x_scale
        self.coef_, self.intercept_, self.alpha_ = coef, intercept, alpha
        self.n_features_in_, self.n_outputs_ = X.shape[1], Y.shape[1]
        return self

    def transform(self, X):
        """Hidden states.

        Parameters
        ----------
        X : array_like (n, n_features)

        Returns
        -------
        ndarray (n, n_hidden)
        """
        check_fitted(self, "coef_")
        X = self._check_X(X)
        return self._hidden((X - self.x_mean_) / self.x_scale_, self._weights())

    def predict(self, X):
        """Outputs.

        Parameters
        ----------
        X : array_like (n, n_features)

        Returns
        -------
        ndarray (n, n_outputs)
        """
        return self.transform(X) @ self.coef_ + self.intercept_

    def jacobian(self, X):
        """Analytic Jacobians of the outputs with respect to the inputs.

        Parameters
        ----------
        X : array_like (n, n_features)

        Returns
        -------
        ndarray (n, n_outputs, n_features)
            ``J[i, o, k] = ∂y_o/∂x_k`` at ``X[i]``.
        """
        check_fitted(self, "coef_")
        X = self._check_X(X)
        _, dH = self._hidden((X - self.x_mean_) / self.x_scale_, self._weights(), jacobian=True)
        return np.swapaxes(dH @ self.coef_, 1, 2) / self.x_scale_

    # ------------------------------------------------------------------- io
    def to_state(self):
        """``(params, arrays)``: the hyperparameters (an int or None ``random_state``; a
        Generator is stored as None), ``alpha`` and the fitted arrays by name."""
        check_fitted(self, "coef_")
        params = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in self.get_params().items()}
        if not (params["random_state"] is None or isinstance(params["random_state"], int)):
            params["random_state"] = None
        params["alpha"] = float(self.alpha_)
        return params, {k: np.array(getattr(self, k + "_")) for k in self._ARRAYS}

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        alpha = float(params.pop("alpha"))
        model = cls(**params)
        model._check_params()
        values = {k: check_array(arrays[k], k) for k in cls._ARRAYS}
        n_in, N = values["W_in"].shape
        if values["coef"].shape[0] != N or values["x_mean"].shape != (n_in,) or values["gain"].shape != (N,):
            raise ValueError("model file: the arrays' shapes do not agree")
        for k, v in values.items():
            setattr(model, k + "_", v)
        model.alpha_ = alpha
        model.n_features_in_, model.n_outputs_ = n_in, values["coef"].shape[1]
        return model
