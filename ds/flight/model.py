"""Learned second-order free-flight dynamics ξ̈ = f(ξ, ξ̇) of thrown objects.

:class:`FlightDynamics` estimates flight states and accelerations from mocap frames
(:mod:`ds.flight.derivatives`), maps them to object-frame features
(:mod:`ds.flight.features`), fits a regressor (:mod:`ds.flight.regressors`: learned, or a
physical law — every one through the same protocol) and integrates the flight
(:mod:`ds.flight.integration`); for the EKF it offers the one-step transition and its
analytic Jacobian (:mod:`ds.flight.linearization`).
"""

from __future__ import annotations

import math
import time

import numpy as np
from sklearn.base import BaseEstimator, clone

from ds.base import MAX_ROLLOUT_VALUES
from ds.flight._kernels import model_input, model_linearization, rollout_for
from ds.flight.derivatives import estimate_derivatives
from ds.flight.features import (GRAVITY, Q, ROTATION_COEFFICIENTS, STATE_DIM, V, W, FeatureScaling,
                                object_frame_inputs, object_frame_targets)
from ds.flight.integration import INTEGRATORS, symplectic_euler_step
from ds.flight.regressors import REGRESSORS, make_regressor
from probmp import io
from probmp.rotations import quat_multiply, quat_to_matrix_scalar
from probmp.validation import check_array, check_fitted, check_int, check_positive, check_random_state

__all__ = ["FlightDynamics"]

_B = ROTATION_COEFFICIENTS


def _check_dt(dt) -> float:
    """dt as a float, finite and > 0 (the filter-interface methods' time step)."""
    if isinstance(dt, np.ndarray) and dt.ndim == 0:
        dt = dt[()]
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise TypeError(f"dt must be a real number (seconds), got {type(dt).__name__}")
    dt = float(dt)
    if not (0.0 < dt < math.inf):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    return dt


@io.register
class FlightDynamics(BaseEstimator):
    """Second-order flight dynamics ξ̈ = f(ξ, ξ̇) of a thrown object's grasp point.

    ``f(ξ, ξ̇) = (g + R y_p(u), y_ω(u))`` with the object-frame inputs ``u = (Rᵀ ṗ, ω)``
    and a regressor ``y(u)`` (:mod:`ds.flight.features`).

    Parameters
    ----------
    regressor : str or regressor object
        A name of :data:`ds.flight.regressors.REGRESSORS` (``"gmr"``, ``"gpr"``, ``"svr"``,
        ``"lwpr"``, ``"esn"``, ``"ballistic"``, ``"drag"``) or an object following the
        regressor protocol (cloned by ``fit``).
    regressor_options : dict, optional
        Options of a regressor given by name (e.g. ``{"n_components": 12}`` for GMR,
        ``{"max_samples": 400}`` for GPR/SVR, ``{"n_reservoir": 200}`` for ESN).
    window : int
        Savitzky-Golay window (samples) of the derivative estimates.
    polyorder : int
        Savitzky-Golay polynomial order.
    max_samples : int
        Training samples kept (random subset) after derivative estimation.
    random_state : None, int or Generator
        Drives the subset and, unless it has its own, the regressor.

    Attributes
    ----------
    regressor_ : FlightRegressor
        The fitted regressor (for ``"drag"``, ``regressor_.drag_`` is the drag coefficient).
    scaling_ : ds.flight.features.FeatureScaling
        Standardisation of the regressor's inputs and outputs and the clipping range of
        its inputs (the identity, unclipped, for physical laws).
    n_samples_ : int
        Training samples used.
    fit_time_ : float
        Seconds spent in ``fit``.
    """

    #: 1: the layout of commit 84c22ba (string-special-cased baselines); 2: a nested regressor
    state_version = 2
    nonfinite_arrays = ("u_low", "u_high")  # the clip bounds of an unbounded input are ±inf (probmp.io.load)

    def __init__(self, regressor="gmr", regressor_options=None, window=13, polyorder=4,
                 max_samples=8000, random_state=None):
        self.regressor = regressor
        self.regressor_options = regressor_options
        self.window = window
        self.polyorder = polyorder
        self.max_samples = max_samples
        self.random_state = random_state

    # ---------------------------------------------------------------- fitting
    def fit(self, throws):
        """Learn f from observed throws.

        Parameters
        ----------
        throws : list of objects with attributes ``t`` (T,), ``position`` (T, 3) and
            ``quaternion`` (T, 4) (e.g. :class:`robots.throws.Measurements`; NaN frames
            are allowed and split a throw), or of ``(t, position, quaternion)`` tuples.

        Returns
        -------
        self
        """
        start = time.perf_counter()
        regressor = make_regressor(self.regressor, self.regressor_options)
        check_int(self.max_samples, "max_samples", minimum=10)
        if not isinstance(throws, (list, tuple)) or len(throws) == 0:
            raise ValueError("throws must be a non-empty list of throws")
        states, accs = [], []
        for i, th in enumerate(throws):
            if isinstance(th, tuple):
                if len(th) != 3:
                    raise ValueError(f"throws[{i}] must be (t, position, quaternion)")
                t, pos, quat = th
            elif all(hasattr(th, a) for a in ("t", "position", "quaternion")):
                t, pos, quat = th.t, th.position, th.quaternion
            else:
                raise TypeError(f"throws[{i}] must have t, position and quaternion, got {type(th).__name__}")
            s, a = estimate_derivatives(t, pos, quat, self.window, self.polyorder)
            states.append(s)
            accs.append(a)
        X = np.vstack(states)
        A = np.vstack(accs)
        if len(X) < 10:
            raise ValueError(f"throws hold only {len(X)} usable samples (need >= 10): are they longer than window={self.window}?")
        rng = check_random_state(self.random_state)
        if len(X) > self.max_samples:
            idx = rng.choice(len(X), int(self.max_samples), replace=False)
            X, A = X[idx], A[idx]
        if regressor.get_params().get("random_state", False) is None:
            regressor.set_params(random_state=rng)
        U, R = object_frame_inputs(X[:, Q], X[:, V], X[:, W])
        Y = object_frame_targets(R, A)
        self.scaling_ = FeatureScaling.fit(U, Y) if regressor.standardized else FeatureScaling.identity()
        self.regressor_ = regressor.fit(self.scaling_.inputs(U), self.scaling_.standardize_outputs(Y))
        self.n_samples_ = len(X)
        self._prepare()
        self.fit_time_ = time.perf_counter() - start
        return self

    def _prepare(self):
        """Constants of the single-state paths, derived once from the fitted attributes."""
        s = self.scaling_
        self._consts = s.packed()  # of the compiled linearisation
        self._u_lists = tuple(a.tolist() for a in (s.u_mean, s.u_scale, s.u_low, s.u_high))
        self._gravity = tuple(GRAVITY.tolist())
        self._standardized = bool(self.regressor_.standardized)

    def _check_fitted(self):
        check_fitted(self, "regressor_")

    # ------------------------------------------------------------- dynamics
    def _acc_parts(self, q, v, w, unit=False):
        """Accelerations (p̈ world (n, 3), ω̇ object frame (n, 3)) of quaternions (n, 4)
        (``unit``: already normalised), velocities (n, 3) and angular velocities (n, 3)."""
        U, R = object_frame_inputs(q, v, w, unit, check=False)   # (per step: the entry points checked the states)
        Y = self.scaling_.outputs(self.regressor_.predict(self.scaling_.inputs(U)))
        return GRAVITY + np.matmul(R, Y[:, :3, None])[:, :, 0], Y[:, 3:]

    def _acc_floats(self, q, v, w):
        """Accelerations ``(p̈, ω̇)`` as 6 floats of one state given as tuples of floats:
        the quaternion q (4, normalised here), ṗ and ω (3 each)."""
        qw, qx, qy, qz = q
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix_scalar(qw * n, qx * n, qy * n, qz * n)
        v0, v1, v2 = v
        u = (r00 * v0 + r10 * v1 + r20 * v2, r01 * v0 + r11 * v1 + r21 * v2, r02 * v0 + r12 * v1 + r22 * v2, *w)
        if self._standardized:  # standardised and clipped to the training range, as in _acc_parts
            un = np.array([min(max((ui - m) / s, lo), hi) for ui, m, s, lo, hi in zip(u, *self._u_lists)])
            y0, y1, y2, y3, y4, y5 = (self.regressor_.predict_one(un) * self.scaling_.y_scale + self.scaling_.y_mean).tolist()
        else:  # physical units (the identity scaling, skipped)
            y0, y1, y2, y3, y4, y5 = self.regressor_.predict_one(np.array(u)).tolist()
        g0, g1, g2 = self._gravity
        return (g0 + r00 * y0 + r01 * y1 + r02 * y2, g1 + r10 * y0 + r11 * y1 + r12 * y2,
                g2 + r20 * y0 + r21 * y1 + r22 * y2, y3, y4, y5)

    def _check_state(self, state, name="state"):
        if state.__class__ is np.ndarray and state.dtype == np.float64 and state.shape == (STATE_DIM,) and \
                math.isfinite(state.sum()) and state[3:7] @ state[3:7] >= 1e-12:
            return state[None], True   # one finite state, the per-frame call (the checks below, cheaply)
        x = check_array(state, name)
        single = x.ndim == 1
        x = np.atleast_2d(x)
        if x.ndim != 2 or x.shape[1] != STATE_DIM:
            raise ValueError(f"{name} must have shape (13,) or (n, 13): (p, q, ṗ, ω), got {np.shape(state)}")
        if np.any(np.linalg.norm(x[:, Q], axis=1) < 1e-6):
            raise ValueError(f"{name} holds a zero quaternion")
        return x, single

    def acceleration(self, state):
        """ξ̈ = f(ξ, ξ̇).

        Parameters
        ----------
        state : array_like (13,) or (n, 13)

        Returns
        -------
        ndarray (6,) or (n, 6)
            ``(p̈, ω̇)``: grasp-point acceleration (world) and angular acceleration (object frame).
        """
        self._check_fitted()
        x, single = self._check_state(state)
        a, wd = self._acc_parts(x[:, Q], x[:, V], x[:, W])
        out = np.concatenate([a, wd], axis=1)
        return out[0] if single else out

    def regressor_input(self, state):
        """The regressor's input (standardised, clipped object-frame features) of states
        (13,) or (n, 13) -> (6,) or (n, 6)."""
        self._check_fitted()
        x, single = self._check_state(state)
        out = self.scaling_.inputs(object_frame_inputs(x[:, Q], x[:, V], x[:, W])[0])
        return out[0] if single else out

    def predict(self, X):
        """Time derivatives of states: ``Ẋ = (ṗ, q̇, p̈, ω̇)`` with ``q̇ = ½ q ⊗ (0, ω)``.

        Parameters
        ----------
        X : array_like (n, 13) or (13,)

        Returns
        -------
        ndarray (n, 13) or (13,)
        """
        self._check_fitted()
        x, single = self._check_state(X, "X")
        a, wd = self._acc_parts(x[:, Q], x[:, V], x[:, W])
        qdot = 0.5 * quat_multiply(x[:, Q], np.concatenate([np.zeros((len(x), 1)), x[:, W]], axis=1))
        out = np.concatenate([x[:, V], qdot, a, wd], axis=1)
        return out[0] if single else out

    def rollout(self, x0, dt, n_steps=1000, method="midpoint", tol=0.0, compiled=True):
        """Integrate the flight from one or many states (:mod:`ds.flight.integration`).

        Parameters
        ----------
        x0 : array_like (13,) or (m, 13)
        dt : float
            Integration step, s.
        n_steps : int
        method : {"midpoint", "ab2"}
            Second-order schemes on R³ x SO(3): the explicit midpoint rule (two model
            evaluations per step) or the two-step Adams-Bashforth rule (one evaluation per
            step, about half the cost). A single state is integrated with the rule's fast
            scalar path, several with its batched numpy reference (equal to rounding); a single
            state with a regressor that has a compiled form
            (:meth:`~ds.flight.regressors.FlightRegressor.compiled_predict_one`, the echo-state
            network) in one compiled call, :func:`ds.flight._kernels.midpoint_rollout` or
            :func:`ds.flight._kernels.ab2_rollout` (the scalar path's arithmetic in the same
            order, the same numbers bit for bit; on the hammer's ESN about 20 µs per midpoint step
            and half that per ``"ab2"`` step, the two model evaluations of 150 tanh units each).
        tol : float
            Must be 0: a flight has no attractor to stop at.
        compiled : bool
            False: never the compiled call (the scalar path, the same numbers; the benchmarks'
            baseline).

        Returns
        -------
        ndarray (n_steps + 1, 13) or (m, n_steps + 1, 13)
            States at times ``0, dt, ..., n_steps dt`` (quaternions normalised).
        """
        self._check_fitted()
        x, single = self._check_state(x0, "x0")
        dt = dt if isinstance(dt, float) and 0.0 < dt < math.inf else check_positive(dt, "dt")
        n_max = MAX_ROLLOUT_VALUES // (STATE_DIM * len(x)) - 1
        n_steps = n_steps if type(n_steps) is int and 0 <= n_steps <= n_max else \
            check_int(n_steps, "n_steps", minimum=0, maximum=n_max)
        if not isinstance(method, str) or method not in INTEGRATORS:
            raise ValueError(f"method must be one of {sorted(INTEGRATORS)}, got {method!r}")
        if isinstance(tol, str) or not np.isscalar(tol) or tol != 0:
            raise ValueError(f"tol must be 0 for flight dynamics (no attractor to stop at), got {tol!r}")
        rule = INTEGRATORS[method]
        kernel = self.regressor_.compiled_predict_one() if compiled and len(x) == 1 else None
        cause = None
        if kernel is not None:   # (compiled: no numpy warnings, a non-finite result refused below)
            out = rollout_for(kernel[0], method)(x[0], dt, n_steps, self._consts, self._standardized, kernel[1])
        else:
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    if len(x) == 1:
                        out = rule.scalar(self._acc_floats, x[0], dt, n_steps)
                    else:
                        out = rule.reference(self._acc_parts, x, dt, n_steps)
            except (ValueError, OverflowError, ZeroDivisionError) as exc:   # math on overflowed floats
                out = np.array([np.nan])
                cause = exc
        if not math.isfinite(out.sum()) and not np.isfinite(out).all():
            raise ValueError(f"the rollout left the representable range (NaN or inf) with dt={dt!r}, "
                             f"n_steps={n_steps}: the step or the horizon is too large") from cause
        return out if (single or len(x) > 1) else out[None]

    # -------------------------------------------------- filter interface
    def transition(self, state, dt: float):
        """The state (13,) or states (n, 13) ``dt`` seconds later, for the EKF: one
        symplectic Euler step (quaternion not renormalised). Use :meth:`rollout` to predict."""
        self._check_fitted()
        x, single = self._check_state(state)
        dt = _check_dt(dt)
        out = symplectic_euler_step(self._acc_parts, x, dt, check=False)   # (checked above)
        return out[0] if single else out

    # Protocol of probmp.filtering.FactorGraphEKF
    f = transition

    def transition_jacobian(self, state, dt: float, eps: float = 1e-6):
        """Jacobian (13, 13) of :meth:`transition` by central differences (one batch of
        26 states): the reference for the analytic :meth:`jacobian`."""
        self._check_fitted()
        x = check_array(state, "state", shape=(STATE_DIM,))
        dt = _check_dt(dt)
        eps = check_positive(eps, "eps")
        if eps > 1e-1:
            raise ValueError(f"eps must be a small step, <= 0.1, got {eps!r}")
        E = eps * np.eye(STATE_DIM)
        y = self.transition(np.concatenate([x + E, x - E]), dt)
        return ((y[:STATE_DIM] - y[STATE_DIM:]) / (2 * eps)).T

    def linearize(self, state, dt: float):
        """:meth:`transition` and its Jacobian together, for the EKF.

        The Jacobian is analytic (:mod:`ds.flight.linearization`): the regressor's input
        Jacobian chained with the feature map and the symplectic Euler step, in compiled
        kernels. :meth:`transition_jacobian` is the finite-difference reference.

        Parameters
        ----------
        state : array_like (13,)
        dt : float

        Returns
        -------
        x_next : ndarray (13,)
        F : ndarray (13, 13)
        """
        try:
            c = self._consts
        except AttributeError:  # (no fitted check on the per-step path of a fitted model)
            self._check_fitted()
            raise
        try:
            x = np.asarray(state, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"state must be a numeric array (13,), got {type(state).__name__}") from exc
        if x.shape != (STATE_DIM,):
            raise ValueError(f"state must have shape (13,), got {x.shape}")
        if not math.isfinite(x.sum()):
            raise ValueError("state must be finite, got NaN or inf")
        if x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6] < 1e-12:
            raise ValueError("state holds a zero quaternion")
        dt = _check_dt(dt)
        yn, Jn = self.regressor_.predict_with_jacobian_one(model_input(x, c, _B))
        return model_linearization(x, dt, yn, Jn, c, _B)

    def jacobian(self, state, dt: float):
        """Analytic Jacobian (13, 13) of :meth:`transition` (see :meth:`linearize`)."""
        return self.linearize(state, dt)[1]

    # ------------------------------------------------------------------- io
    def to_state(self):
        self._check_fitted()
        named = isinstance(self.regressor, str)
        rs = self.random_state
        params = {"regressor": self.regressor if named else None, "regressor_options": self.regressor_options,
                  "window": int(self.window), "polyorder": int(self.polyorder),
                  "max_samples": int(self.max_samples), "n_samples": int(self.n_samples_),
                  "fit_time": float(self.fit_time_),
                  "random_state": int(rs) if isinstance(rs, (int, np.integer)) and not isinstance(rs, bool) else None}
        params["regressor_state"], arrays = io.pack(self.regressor_, "regressor")
        for k in FeatureScaling.FIELDS:
            arrays[k] = getattr(self.scaling_, k)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        fitted = io.unpack(params["regressor_state"], arrays, "regressor")
        regressor = params["regressor"] if params["regressor"] is not None else clone(fitted)
        self = cls(regressor, params["regressor_options"], params["window"], params["polyorder"],
                   params["max_samples"], params.get("random_state"))
        self.regressor_ = fitted
        self.scaling_ = FeatureScaling(**{k: check_array(arrays[k], k, shape=(6,), finite=False)
                                           for k in FeatureScaling.FIELDS})
        self.n_samples_ = int(params["n_samples"])
        self.fit_time_ = float(params["fit_time"])
        self._prepare()
        return self

    @classmethod
    def upgrade_state(cls, version, params, arrays):
        """Layout 1 (commit 84c22ba: ``"ballistic"``/``"drag"`` special cases, the learned
        adapter's state under ``adapter`` and ``reg/``) -> layout 2 (a nested regressor)."""
        if version != 1:
            raise ValueError(f"FlightDynamics: no upgrade from state version {version!r}")
        name = params["regressor"]
        new = {k: params[k] for k in ("regressor", "regressor_options", "window", "polyorder", "max_samples",
                                      "n_samples", "fit_time")}
        new["random_state"] = None
        reg_cls = REGRESSORS[name]
        reg = {"hyperparameters": reg_cls.from_options(params["regressor_options"]).hyperparameters(),
               "n_features_in": 6, "n_outputs": 6}
        if name == "drag":
            reg["drag"] = float(params["drag"])
        out = {}
        if name in ("ballistic", "drag"):
            identity = FeatureScaling.identity()
            out = {k: getattr(identity, k) for k in FeatureScaling.FIELDS}
        else:
            key = {"gmr": "gmm", "lwpr": "lwpr", "esn": "esn"}[name]
            adapter = params["adapter"]
            reg[key] = adapter[key]
            if name == "gmr":
                reg["n_features_in"], reg["n_outputs"] = int(adapter["n_in"]), int(adapter["n_out"])
            for k, v in arrays.items():
                out[f"regressor/{k[len('reg/'):]}" if k.startswith("reg/") else k] = v
        new["regressor_state"] = {"class": f"{reg_cls.__module__}.{reg_cls.__qualname__}", "version": 1, "params": reg}
        return new, out
