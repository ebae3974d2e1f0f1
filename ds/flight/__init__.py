"""Learned free-flight dynamics of thrown objects, and a tracker (report section 1.2.1).

Modules: :mod:`~ds.flight.features` (state layout, object-frame features, their
scaling), :mod:`~ds.flight.derivatives` (flight states and accelerations of mocap frames),
:mod:`~ds.flight.regressors` (learned regressors and physical laws, one protocol),
:mod:`~ds.flight.model` (:class:`FlightDynamics`), :mod:`~ds.flight.integration` (the
integration rules, reference and fast path), :mod:`~ds.flight.linearization` (the EKF
transition's analytic Jacobian; numpy references of the compiled kernels),
:mod:`~ds.flight.tracker` (:class:`FlightTracker`), :mod:`~ds.flight.evaluation`
(:func:`evaluate_predictions`) and :mod:`~ds.flight.experiment` (the flight study's
settings, shared by its figure, benchmark and notebook). The simulator of throws and the
motion-capture sensor are :mod:`robots.throws`; error metrics :func:`ds.metrics.flight_errors`.
"""

from ds.flight.derivatives import estimate_derivatives
from ds.flight.evaluation import evaluate_predictions
from ds.flight.features import GRAVITY, STATE_DIM
from ds.flight.model import FlightDynamics
from ds.flight.regressors import REGRESSORS
from ds.flight.tracker import FlightTracker

__all__ = ["FlightDynamics", "FlightTracker", "REGRESSORS", "estimate_derivatives", "evaluate_predictions",
           "GRAVITY", "STATE_DIM"]
