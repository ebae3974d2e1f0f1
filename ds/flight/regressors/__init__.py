"""Regressors of the flight models: learned adapters and physical laws, one protocol.

A flight model (:class:`ds.flight.model.FlightDynamics`) learns the object-frame
outputs ``y = (Rᵀ (p̈ - g), ω̇)`` (6) as a function of the object-frame inputs
``u = (Rᵀ ṗ, ω)`` (6) (:mod:`ds.flight.features`). Every regressor here follows the
regressor protocol of ARCHITECTURE.md:

* ``fit(X, Y) -> self`` (X (n, 6), Y (n, 6)), ``predict(X) -> (n, 6)``,
  ``jacobian(X) -> (n, 6, 6)`` and ``predict_with_jacobian(X) -> (Y, J)`` (central
  differences in the inputs unless the family has an analytic Jacobian);
* the single-input fast paths of the EKF and of single-trajectory integration:
  ``predict_one(x) -> (6,)`` and ``predict_with_jacobian_one(x) -> (y (6,), J (6, 6))``, and
  ``compiled_predict_one() -> (f, params)`` or None, the compiled form of ``predict_one`` that the
  compiled single-trajectory integration calls (the echo-state network has one);
* scikit-learn's ``get_params``/``set_params`` (``sklearn.base.clone`` works),
  ``NotFittedError`` before ``fit``, fitted attributes ``n_features_in_`` and ``n_outputs_``;
* probmp model files (``to_state``/``from_state``) with named fields.

The class attribute ``standardized`` says how the model feeds the regressor: learned
regressors (True) see standardised inputs, clipped to the training range, and return
standardised outputs; physical laws (False) see physical units, unclipped.

Learned: :class:`GMRRegressor` (probmp's GaussianMixture), :class:`GPRRegressor`
(scikit-learn Gaussian-process regression), :class:`SVRRegressor` (scikit-learn SVR, one per
output), :class:`LWPRRegressor` (probmp.regression.lwpr), :class:`ESNRegressor` (an echo-state
network used as a static regressor, probmp.regression.esn); the original study (Kim, Shukla &
Billard) compared genetic programming as its fifth method, not Gaussian processes.
Physical: :class:`BallisticRegressor` (``p̈ = g``, ω̇ = 0: y = 0) and :class:`DragRegressor`
(``p̈ = g - k |ṗ| ṗ``, ω̇ = 0, ``k`` fitted by least squares; in the object frame
``y_p = -k |u_p| u_p``, as ``|Rᵀ ṗ| = |ṗ|``).

The GPR and SVR adapters fit with scikit-learn and predict from named fields (training
inputs, dual coefficients, kernel hyperparameters), so they save without pickle and a
loaded model predicts bit for bit as the saved one.
"""

from __future__ import annotations

from ds.flight.regressors.base import FlightRegressor
from ds.flight.regressors.learned import ESNRegressor, GMRRegressor, GPRRegressor, LWPRRegressor, SVRRegressor
from ds.flight.regressors.physical import BallisticRegressor, DragRegressor

__all__ = ["FlightRegressor", "GMRRegressor", "GPRRegressor", "SVRRegressor", "LWPRRegressor", "ESNRegressor",
           "BallisticRegressor", "DragRegressor", "REGRESSORS", "LEARNED", "PHYSICAL", "make_regressor"]


#: Regressor classes by name (adding one is one entry here).
REGRESSORS: dict[str, type] = {"gmr": GMRRegressor, "gpr": GPRRegressor, "svr": SVRRegressor, "lwpr": LWPRRegressor,
                               "esn": ESNRegressor, "ballistic": BallisticRegressor, "drag": DragRegressor}
LEARNED = ("gmr", "gpr", "svr", "lwpr", "esn")
PHYSICAL = ("ballistic", "drag")


def make_regressor(regressor, options=None):
    """A fresh regressor: a name of :data:`REGRESSORS` with its options dict, or a clone
    of a regressor object (``options`` must then be None)."""
    if isinstance(regressor, str):
        if regressor not in REGRESSORS:
            raise ValueError(f"regressor must be one of {sorted(REGRESSORS)} or a regressor object, got {regressor!r}")
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"regressor_options must be a dict or None, got {type(options).__name__}")
        return REGRESSORS[regressor].from_options(options)
    if not all(callable(getattr(regressor, m, None)) for m in ("fit", "predict", "get_params")):
        raise TypeError(f"regressor must be a name or a regressor object with fit, predict and get_params, "
                        f"got {type(regressor).__name__}")
    if options:
        raise ValueError("regressor_options applies to a regressor given by name; set the options of the object instead")
    from sklearn.base import clone
    return clone(regressor)
