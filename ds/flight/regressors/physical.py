"""Physical laws as flight regressors: gravity only, and gravity with quadratic drag
(protocol: :mod:`ds.flight.regressors`)."""

from __future__ import annotations

import math

import numpy as np

from ds.flight.regressors.base import FlightRegressor
from probmp import io
from probmp.validation import check_fitted

__all__ = ["BallisticRegressor", "DragRegressor"]


@io.register
class BallisticRegressor(FlightRegressor):
    """Gravity only: ``p̈ = g``, ω̇ = 0, i.e. ``y = 0`` (a physical law: physical units)."""

    standardized = False

    def __init__(self):
        pass

    def fit(self, X, Y):
        self._check_xy(X, Y)
        return self

    def predict(self, X):
        self._check_fitted()
        return np.zeros((len(X), self.n_outputs_))

    def predict_with_jacobian(self, X, eps=None):
        return self.predict(X), np.zeros((len(X), self.n_outputs_, self.n_features_in_))

    def predict_one(self, x):
        return np.zeros(self.n_outputs_)


@io.register
class DragRegressor(FlightRegressor):
    """Gravity and quadratic drag: ``p̈ = g - k |ṗ| ṗ``, ω̇ = 0 (a physical law).

    In the object frame ``y_p = -k |u_p| u_p`` with ``u_p = Rᵀ ṗ`` the first three
    inputs; ``k >= 0`` is fitted by least squares.

    Attributes
    ----------
    drag_ : float
        Drag coefficient k, 1/m.
    """

    standardized = False

    def __init__(self):
        pass

    def fit(self, X, Y):
        X, Y = self._check_xy(X, Y)
        v = X[:, :3]
        basis = -np.linalg.norm(v, axis=1, keepdims=True) * v
        self.drag_ = float(max(0.0, np.sum(basis * Y[:, :3]) / np.sum(basis * basis)))
        return self

    def predict(self, X):
        check_fitted(self, "drag_")
        out = np.zeros((len(X), self.n_outputs_))
        v = X[:, :3]
        out[:, :3] = -self.drag_ * np.sqrt(np.sum(v * v, axis=1, keepdims=True)) * v
        return out

    def predict_with_jacobian(self, X, eps=None):
        """Analytic: ``∂y_p/∂u_p = -k (|u_p| I + u_p u_pᵀ / |u_p|)``."""
        J = np.zeros((len(X), self.n_outputs_, self.n_features_in_))
        v = X[:, :3]
        speed = np.sqrt(np.sum(v * v, axis=1))
        moving = speed > 0
        J[moving, :3, :3] = -self.drag_ * (speed[moving, None, None] * np.eye(3)
                                           + v[moving, :, None] * v[moving, None, :] / speed[moving, None, None])
        return self.predict(X), J

    def predict_one(self, x):
        v0, v1, v2 = x[:3].tolist()
        k = -self.drag_ * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        out = np.zeros(self.n_outputs_)
        out[:3] = k * v0, k * v1, k * v2
        return out

    def _fitted_state(self):
        return {"drag": self.drag_}, {}

    def _load_fitted(self, params, arrays):
        self.drag_ = float(params["drag"])
