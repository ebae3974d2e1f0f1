"""Tracking a thrown object from motion-capture frames with the factor-graph EKF."""

from __future__ import annotations

import logging
import math

import numpy as np

from ds.flight._kernels import normalize_quaternion, pose_residual
from ds.flight.features import STATE_DIM
from ds.flight.model import FlightDynamics
from probmp.filtering import FactorGraphEKF
from probmp.rotations import quat_conjugate, quat_log, quat_multiply
from probmp.validation import check_array, check_fitted, check_int, check_positive

_MAX_NOISE = 1e6        # standard deviations above this (metres, radians, per second²) are not a sensor


def _check_noise(value, name):
    v = check_positive(value, name)
    if v > _MAX_NOISE:
        raise ValueError(f"{name} must be <= {_MAX_NOISE:g}, got {value!r}")
    return v

__all__ = ["FlightTracker"]

logger = logging.getLogger(__name__)


class _Linearized:
    """A transition with another linearisation, in the EKF's model protocol."""

    def __init__(self, f, linearize):
        self.f, self.linearize = f, linearize

    def jacobian(self, x, dt):
        return self.linearize(x, dt)[1]


class FlightTracker:
    """Track a thrown object's state from mocap frames with the factor-graph EKF.

    The EKF (:class:`probmp.filtering.FactorGraphEKF`) uses the flight model's
    transition and its Jacobian; the measurement is the grasp point's position and
    quaternion (7 numbers, linear in the state); the quaternion residual takes the
    measured quaternion's sign closest to the prediction, and the state's quaternion
    is renormalised after every step. The filter starts from the first two valid
    frames (finite-difference velocity and angular velocity); after
    ``max_rejections`` consecutive gated frames it restarts from the latest two.

    Parameters
    ----------
    model : FlightDynamics
        Fitted model.
    noise_position : float
        Measurement noise, m.
    noise_rotation : float
        Orientation measurement noise, rad.
    acceleration_noise : float
        Process-noise density of the grasp-point acceleration, m/s² per √Hz.
    angular_acceleration_noise : float
        Process-noise density of ω̇, rad/s² per √Hz.
    gate_probability : float or None
    max_rejections : int
    backend : {"gtsam", "numpy", "compiled"}
        Of the :class:`probmp.filtering.FactorGraphEKF` (``"compiled"``: the covariance-form step in one
        compiled call, the numbers of ``"numpy"`` to rounding; the catching loop's).
    linearization : callable, optional
        ``linearization(x (13,), dt) -> (x_next (13,), F (13, 13))`` replacing the model's
        analytic :meth:`~ds.flight.model.FlightDynamics.linearize` in the EKF (e.g. a
        finite-difference baseline); the transition stays the model's.
    """

    def __init__(self, model, noise_position=1e-3, noise_rotation=np.deg2rad(0.5), acceleration_noise=0.5,
                 angular_acceleration_noise=5.0, gate_probability=0.9999, max_rejections=6, backend="gtsam",
                 linearization=None):
        if not isinstance(model, FlightDynamics):
            raise TypeError(f"model must be a FlightDynamics, got {type(model).__name__}")
        check_fitted(model, "regressor_")
        if linearization is not None and not callable(linearization):
            raise TypeError(f"linearization must be a callable linearization(x, dt) -> (x_next, F), "
                            f"got {type(linearization).__name__}")
        self.model = model
        sp, sr, sa, sw = (_check_noise(v, name) for v, name in (
            (noise_position, "noise_position"), (noise_rotation, "noise_rotation"),
            (acceleration_noise, "acceleration_noise"), (angular_acceleration_noise, "angular_acceleration_noise")))
        Qc = np.diag(np.concatenate([np.full(3, 1e-6), np.full(4, 1e-6), np.full(3, sa ** 2), np.full(3, sw ** 2)]))
        Rz = np.diag(np.concatenate([np.full(3, sp ** 2), np.full(4, (0.5 * sr) ** 2)]))
        self._P0 = np.diag(np.concatenate([np.full(3, 4 * sp ** 2), np.full(4, sr ** 2), np.full(3, 0.3 ** 2), np.full(3, 3.0 ** 2)]))
        self.max_rejections = check_int(max_rejections, "max_rejections", minimum=1)
        transition = model if linearization is None else _Linearized(model.transition, linearization)
        self.ekf = FactorGraphEKF(transition, Qc, Rz, measurement_matrix=np.eye(7, STATE_DIM),
                                  gate_probability=gate_probability, residual=pose_residual,
                                  normalize=normalize_quaternion, backend=backend)
        self._pending = None
        self._streak = 0
        self.initialized = False
        self.n_restarts_ = 0

    def update(self, z, t: float) -> bool:
        """Fuse one frame ``z`` (7,) = (position, quaternion) at time ``t`` (NaN = dropped).

        Returns True if the frame was fused.
        """
        # the checks of every frame, once (the EKF's update is called unchecked below)
        if type(z) is not np.ndarray or z.dtype != np.float64 or z.shape != (7,):
            z = check_array(z, "z", shape=(7,), finite=False)
        valid = math.isfinite(z.sum())
        if not valid:   # NaN (dropped), inf (refused), or finite entries whose sum overflowed
            if np.isinf(z).any():
                raise ValueError("z holds inf (a dropped frame is NaN, a measured one finite)")
            valid = not np.isnan(z).any()
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise TypeError(f"t must be a real number (seconds), got {type(t).__name__}")
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        t = float(t)
        if valid and z[3:] @ z[3:] < 1e-12:
            raise ValueError("z holds a zero quaternion (a measured frame needs a unit quaternion, a dropped one NaN)")
        if self.initialized and t < self.ekf.t_:
            raise ValueError(f"t must be >= the time of the last frame {self.ekf.t_}, got {t!r}")
        if not self.initialized:
            if not valid:
                return False
            if self._pending is None or t <= self._pending[1]:
                self._pending = (z.copy(), float(t))
                return False
            z0, t0 = self._pending
            dt = float(t) - t0
            q0 = z0[3:] / np.linalg.norm(z0[3:])
            q1 = z[3:] / np.linalg.norm(z[3:])
            if q0 @ q1 < 0:
                q1 = -q1
            rel = quat_multiply(quat_conjugate(q0), q1)
            x0 = np.concatenate([z[:3], q1, (z[:3] - z0[:3]) / dt, quat_log(rel) / dt])
            self.ekf.initialize(x0, self._P0, float(t))
            self.initialized = True
            self._pending = None
            self._streak = 0
            return True
        try:
            accepted = self.ekf.update(z if valid else None, t, check=False)   # (z and t checked above)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # diverged (gtsam: indeterminate system)
            logger.info("FlightTracker: filter failed (%s), restarting", exc)
            self.initialized = False
            self._pending = (z.copy(), float(t)) if valid else None
            self.n_restarts_ += 1
            return False
        if valid and not accepted:
            self._streak += 1
            if self._streak >= self.max_rejections:
                logger.info("FlightTracker: %d consecutive gated frames, restarting", self._streak)
                self.initialized = False
                self._pending = (z.copy(), float(t))
                self.n_restarts_ += 1
        else:
            self._streak = 0
        return accepted

    @property
    def state_(self) -> np.ndarray:
        """Current state estimate (13,)."""
        if not self.initialized:
            raise ValueError("the tracker has not seen two valid frames yet")
        return self.ekf.x_.copy()

    def predict(self, horizon: float, dt: float = 0.025, method: str = "midpoint"):
        """Predicted trajectory ``(t, states (n_steps + 1, 13))`` from the current estimate:
        :meth:`ds.flight.model.FlightDynamics.rollout` over ``ceil(horizon / dt)`` steps
        with its integration rule ``method`` ("midpoint" or "ab2"), with the absolute times ``t``."""
        horizon = check_positive(horizon, "horizon", strict=False)
        dt = check_positive(dt, "dt")
        n = np.ceil(horizon / dt - 1e-9)
        if not n <= 10**7:
            raise ValueError(f"horizon / dt must be at most 1e7 steps, got horizon={horizon!r}, dt={dt!r}")
        n_steps = int(n)
        state = self.state_     # (refuses before two valid frames)
        return self.ekf.t_ + dt * np.arange(n_steps + 1), self.model.rollout(state, dt, n_steps, method=method)

    def track(self, t, z):
        """Run over frames; return the estimates (T, 13) (NaN before initialisation).

        Parameters
        ----------
        t : array_like (T,)
        z : array_like (T, 7)
        """
        t = check_array(t, "t", ndim=1)
        z = check_array(z, "z", shape=(len(t), 7), finite=False)
        out = np.full((len(t), STATE_DIM), np.nan)
        for k in range(len(t)):
            self.update(z[k], t[k])
            if self.initialized:
                out[k] = self.ekf.x_
        return out
