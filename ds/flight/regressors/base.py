"""Base of the flight regressors: the regressor protocol's defaults (see :mod:`ds.flight.regressors`)."""


from __future__ import annotations

import inspect

import numpy as np
from sklearn.base import BaseEstimator

from probmp.validation import check_array, check_fitted, check_int

__all__ = ["FlightRegressor", "subsample"]


class FlightRegressor(BaseEstimator):
    """Base of the flight regressors: the protocol's defaults (central-difference
    Jacobians, single-input paths through the batched ones, hyperparameters in files)."""

    #: the model standardises inputs/outputs and clips inputs to the training range
    standardized = True

    def _check_xy(self, X, Y):
        X = check_array(X, "X", ndim=2)
        Y = check_array(Y, "Y", ndim=2)
        if len(X) != len(Y):
            raise ValueError(f"X and Y must have the same number of rows, got {len(X)} and {len(Y)}")
        self.n_features_in_, self.n_outputs_ = X.shape[1], Y.shape[1]
        return X, Y

    def _check_fitted(self):
        if not hasattr(self, "n_outputs_"):  # (cheap on the per-step paths of a fitted regressor)
            check_fitted(self, "n_outputs_")

    def predict(self, X):
        """Outputs (n, n_out) of inputs X (n, n_in)."""
        raise NotImplementedError

    def predict_with_jacobian(self, X, eps: float = 1e-6):
        """Outputs (n, n_out) and Jacobians (n, n_out, n_in) (central differences, one
        batch of ``2 n_in n`` inputs plus the n inputs)."""
        n, d = X.shape
        step = eps * np.eye(d)
        batch = np.concatenate([X, (X[:, None, :] + step).reshape(-1, d), (X[:, None, :] - step).reshape(-1, d)])
        Y = self.predict(batch)
        plus, minus = Y[n:n + n * d].reshape(n, d, -1), Y[n + n * d:].reshape(n, d, -1)
        return Y[:n], np.swapaxes((plus - minus) / (2 * eps), 1, 2)

    def jacobian(self, X):
        """Jacobians dY/dX (n, n_out, n_in)."""
        return self.predict_with_jacobian(X)[1]

    def predict_one(self, x):
        """:meth:`predict` of one input (n_in,) -> (n_out,) (no checks)."""
        return self.predict(x[None])[0]

    def predict_with_jacobian_one(self, x):
        """:meth:`predict_with_jacobian` of one input (n_in,): ``(y (n_out,), J (n_out, n_in))``,
        C-contiguous, as the compiled linearisation takes them (no checks)."""
        Y, J = self.predict_with_jacobian(x[None])
        return np.ascontiguousarray(Y[0]), np.ascontiguousarray(J[0])

    def compiled_predict_one(self):
        """The compiled form of :meth:`predict_one` for compiled integrators, or None.

        ``(f, params)`` with ``f(x (n_in,), params) -> (n_out,)`` a numba function (no checks), the
        numbers of :meth:`predict_one`; None (the default) for a regressor without one, which the
        integrators then evaluate through :meth:`predict_one` from Python
        (:meth:`ds.flight.model.FlightDynamics.rollout`)."""
        return None

    @classmethod
    def from_options(cls, options=None, **kwargs):
        """The regressor of an options dict (``FlightDynamics(name, regressor_options)``):
        keys naming a constructor argument set it, the others go into ``options`` (the
        wrapped learner's extra keyword arguments) where the class has one."""
        names = set(inspect.signature(cls.__init__).parameters) - {"self"}
        own, extra = {}, {}
        for key, value in (options or {}).items():
            (own if key in names and key != "options" else extra)[key] = value
        if extra:
            if "options" not in names:
                raise ValueError(f"regressor_options: {cls.__name__} has no option {sorted(extra)[0]!r} "
                                 f"(its options: {sorted(names - {'random_state'})})")
            own["options"] = extra
        return cls(**own, **kwargs)

    # ------------------------------------------------------------------- io
    def hyperparameters(self) -> dict:
        """The constructor arguments, JSON-serialisable (a Generator random_state becomes None)."""
        params = self.get_params(deep=False)
        if "random_state" in params:  # a Generator is not stored (it has done its work in fit)
            rs = params["random_state"]
            params["random_state"] = int(rs) if isinstance(rs, (int, np.integer)) and not isinstance(rs, bool) else None
        return params

    def to_state(self):
        self._check_fitted()
        params = {"hyperparameters": self.hyperparameters(), "n_features_in": int(self.n_features_in_),
                  "n_outputs": int(self.n_outputs_)}
        fitted_params, arrays = self._fitted_state()
        return params | fitted_params, arrays

    def _fitted_state(self):
        return {}, {}

    @classmethod
    def from_state(cls, params, arrays):
        self = cls(**params["hyperparameters"])
        self.n_features_in_, self.n_outputs_ = int(params["n_features_in"]), int(params["n_outputs"])
        self._load_fitted(params, arrays)
        return self

    def _load_fitted(self, params, arrays):
        pass


def subsample(X, Y, max_samples, rng):
    """At most ``max_samples`` random rows of (X, Y); ``max_samples`` a positive int."""
    max_samples = check_int(max_samples, "max_samples", minimum=1)
    if len(X) > max_samples:
        idx = rng.choice(len(X), max_samples, replace=False)
        X, Y = X[idx], Y[idx]
    return X, Y
