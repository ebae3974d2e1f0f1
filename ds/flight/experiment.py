"""Settings of the flight-prediction study (report section 1.2.1), stated once.

Imported by ``figures/fig_flight.py``, ``benchmarks/flight.py`` and
``notebooks/03_flight.ipynb``: the objects, the models and their regressor options (full
and quick mode), the numbers of throws, the sensor rate, the integration step and the
prediction horizons. The throws themselves come from :mod:`robots.throws`.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ds.flight.model import FlightDynamics
from ds.flight.regressors import LEARNED, PHYSICAL, REGRESSORS

__all__ = ["OBJECT_NAMES", "LEARNED", "PHYSICAL", "MODELS", "HORIZONS", "RATE", "DT", "DURATION", "DIRTY_SENSOR",
           "regressor_options", "n_throws", "fit_models"]

#: Thrown objects (names of :data:`robots.throws.OBJECTS`).
OBJECT_NAMES = ("ball", "bottle_half", "bottle_empty", "hammer", "racket")
#: Models compared: the physical baselines, then the learned regressors.
MODELS = PHYSICAL + LEARNED
#: Prediction horizons, s (multiples of DT).
HORIZONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
#: Mocap frame rate, Hz.
RATE = 120.0
#: Integration step of the predictions, s.
DT = 0.025
#: Simulated flight time of a throw, s.
DURATION = 1.1
#: Sensor faults of the tracking experiments: 30 % dropped frames, 2 % gross outliers
#: (keyword arguments of :class:`robots.throws.MocapSensor`).
DIRTY_SENSOR = {"drop_rate": 0.3, "outlier_rate": 0.02}


def _check_quick(quick):
    if not isinstance(quick, (bool, np.bool_)):
        raise TypeError(f"quick must be a bool, got {quick!r}")


def regressor_options(quick: bool) -> dict:
    """Regressor options by model name (models not listed use their defaults)."""
    _check_quick(quick)
    if quick:
        return {"gpr": {"max_samples": 300}, "svr": {"max_samples": 600},
                "lwpr": {"max_samples": 500, "n_epochs": 1}}
    return {"gpr": {"max_samples": 800}, "svr": {"max_samples": 1500},
            "lwpr": {"max_samples": 2000, "n_epochs": 2}}


def n_throws(quick: bool) -> tuple[int, int]:
    """Numbers of training and test throws."""
    _check_quick(quick)
    return (20, 4) if quick else (40, 10)


def fit_models(train, models=MODELS, quick: bool = False, random_state=0):
    """Fit every model on the training throws.

    Parameters
    ----------
    train : list of throws (see :meth:`FlightDynamics.fit`)
    models : sequence of str
    quick : bool
        Quick-mode regressor options.
    random_state : int

    Returns
    -------
    fitted : dict of str -> FlightDynamics
    fit_s : dict of str -> float
        CPU seconds of each fit.
    """
    options = regressor_options(quick)
    if isinstance(models, str) or not all(isinstance(m, str) for m in models):
        raise TypeError(f"models must be a sequence of regressor names, got {models!r}")
    unknown = [m for m in models if m not in REGRESSORS]
    if unknown:
        raise ValueError(f"models must name regressors of {sorted(REGRESSORS)}, got unknown {unknown}")
    fitted, fit_s = {}, {}
    for m in models:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GPR convergence warnings
            t0 = time.process_time()
            fitted[m] = FlightDynamics(m, options.get(m), random_state=random_state).fit(train)
            fit_s[m] = time.process_time() - t0
    return fitted, fit_s
