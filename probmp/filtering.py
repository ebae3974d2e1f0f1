"""Factor-graph extended Kalman filter (gtsam) with Mahalanobis gating.

Each filter step is a two-variable linear-Gaussian factor graph over the
deviations ``δ_k`` (of ``x_k`` from the current estimate ``x̂_k``) and ``δ_{k+1}``
(of ``x_{k+1}`` from the prediction ``x̄ = f(x̂_k)``):

* a **prior** factor ``‖R_k δ_k‖²`` — ``R_k`` is the upper-triangular square-root
  information of the current posterior, exactly what the previous elimination
  returned, so no covariance is ever inverted or factorised;
* a **motion** factor ``‖Q^{-1/2} (δ_{k+1} - F_k δ_k)‖²`` from the linearisation
  ``F_k = ∂f/∂x (x̂_k)`` of the model;
* a **measurement** factor ``‖R_z^{-1/2} (H δ_{k+1} - (z - h(x̄)))‖²`` (left out on a
  dropped frame or a gated outlier).

gtsam's Python ``JacobianFactor`` takes only diagonal noise models, so every block is
pre-whitened and a unit noise model is used. The three factors enter the graph as the
row blocks of one ``JacobianFactor`` on (δ_k, δ_{k+1}) — the same least-squares
problem, handed to gtsam in one conversion — assembled in preallocated buffers; the
small per-step arithmetic around gtsam (the motion block ``-Q^{-1/2} F_k``, the whitened
innovation, the gate and the back substitution) is compiled with numba
(:mod:`probmp._filtering_kernels`, each kernel beside its numpy one-liner). Eliminating ``δ_k`` then ``δ_{k+1}``
(sequential QR) leaves the conditional ``R_{k+1} δ_{k+1} = d``: the update is
``x̂_{k+1} = x̄ + R_{k+1}^{-1} d`` and ``R_{k+1}`` is the new square-root
information — an EKF in square-root information form, equal to the textbook EKF
(tested against filterpy's ``ExtendedKalmanFilter``).

Outliers are rejected by gating: a measurement whose squared Mahalanobis distance
``yᵀ S⁻¹ y`` (``S = H P̄ Hᵀ + R_z``) exceeds the chi-square quantile
``gate_probability`` is treated as missing. In the factor-graph form the distance
needs no covariance at all: only the measurement factor has a right-hand side
``b``, so the least-squares residual left after elimination, ``‖b‖² - Σ‖d_i‖²``,
is exactly ``yᵀ S⁻¹ y``; a rejected measurement is re-eliminated without its factor.

``backend="numpy"`` runs the same filter as a covariance-form EKF in pure numpy (the
speed reference; same numbers to rounding); ``backend="compiled"`` the same covariance-form
step in one compiled call (:func:`probmp._filtering_kernels.covariance_step`, whose reference is
the numpy backend's step; the same numbers to rounding) — the cheapest per step for a small state
(the flight tracker's 13 at 100 Hz).

The two variables of a step's graph are the gtsam keys ``X(0)`` (δ_k) and ``X(1)``
(δ_{k+1}) of ``gtsam.symbol_shorthand``.

The filter knows nothing about the model beyond two callables: ``f(x, dt)`` (the
discrete-time transition) and ``jacobian(x, dt)`` (its Jacobian).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular
from scipy.stats import chi2

from ._filtering_kernels import all_finite, covariance_step, fill_step_blocks, gate_and_solve
from probmp.validation import MAX_STEPS, check_array, check_float, check_output, check_positive, check_spd

__all__ = ["FactorGraphEKF"]

_BIG = 2.0 ** 400  # innovations larger than this are scaled by a power of two before whitening


def _scaled(y):
    """(y / s, s) with s a power of two (exact) making max|y / s| < 2 when max|y| > 2**400;
    (y, 1.0) otherwise, and (y, inf) for an innovation that overflowed to inf."""
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    if peak <= _BIG:
        return y, 1.0
    if peak == np.inf:
        return y, np.inf
    s = math.ldexp(1.0, math.frexp(peak)[1] - 1)  # max|y / s| in [1, 2)
    return y / s, s


def _unscale(distance, s):
    """s² · distance without NaN: an overflow gives inf."""
    if s == 1.0 or distance <= 0.0:
        return distance
    return distance * s * s


def _gtsam():
    import gtsam  # noqa: PLC0415  (a core dependency; imported here to keep module import cheap)
    return gtsam


class FactorGraphEKF:
    """Extended Kalman filter solved as a gtsam factor graph at every step.

    Parameters
    ----------
    model : object with methods ``f(x, dt)`` and ``jacobian(x, dt)``, or a tuple
        ``(f, jacobian)`` of callables. ``f`` maps a state (n,) to the state (n,)
        ``dt`` seconds later; ``jacobian`` returns its (n, n) Jacobian. An object may
        also offer ``linearize(x, dt) -> (f(x, dt), jacobian(x, dt))``, used by the
        filter steps when present (one model evaluation for both).
    process_noise : array_like (n, n)
        Process-noise spectral density ``Q_c``: a step of length ``dt`` adds
        ``Q_c dt`` to the covariance. Symmetric positive definite.
    measurement_noise : array_like (m, m)
        Measurement covariance ``R_z``, SPD.
    measurement_matrix : array_like (m, n), optional
        Linear measurement ``z = H x``. Default: the first ``m`` state entries.
    measurement_function, measurement_jacobian : callable, optional
        Nonlinear measurement ``h(x) -> (m,)`` and its Jacobian ``(m, n)``, used
        instead of ``measurement_matrix`` when given (both are needed).
    gate_probability : float or None
        Chi-square probability of the Mahalanobis gate (``None`` disables gating).
    residual : callable, optional
        ``residual(z, z_pred) -> (m,)``; default ``z - z_pred``.
    normalize : callable, optional
        ``normalize(x) -> x`` applied after every step (e.g. renormalising a
        quaternion held in the state).
    backend : {"gtsam", "numpy", "compiled"}

    Attributes
    ----------
    x_ : ndarray (n,)
        Posterior mean.
    sqrt_information_ : ndarray (n, n)
        Upper-triangular ``R`` with ``P⁻¹ = RᵀR`` (gtsam backend).
    t_ : float
        Time of the estimate.
    n_rejected_ : int
        Measurements rejected by the gate.
    mahalanobis_ : float
        Squared Mahalanobis distance of the last measurement (NaN if none).
    """

    def __init__(self, model, process_noise, measurement_noise, measurement_matrix=None,
                 measurement_function=None, measurement_jacobian=None, gate_probability=0.999,
                 residual=None, normalize=None, backend="gtsam"):
        if isinstance(model, tuple):
            if len(model) != 2 or not all(callable(c) for c in model):
                raise TypeError("model must be an object with f(x, dt) and jacobian(x, dt), or a tuple (f, jacobian) of callables")
            self._f, self._jac = model
        elif callable(getattr(model, "f", None)) and callable(getattr(model, "jacobian", None)):
            self._f, self._jac = model.f, model.jacobian
            if callable(getattr(model, "linearize", None)):
                self._linearize = model.linearize
        else:
            raise TypeError("model must be an object with f(x, dt) and jacobian(x, dt), or a tuple (f, jacobian) of callables")
        if not hasattr(self, "_linearize"):
            self._linearize = lambda x, dt: (self._f(x, dt), self._jac(x, dt))
        self._Qc = check_spd(process_noise, "process_noise")
        self._Rz = check_spd(measurement_noise, "measurement_noise")
        n, m = self._Qc.shape[0], self._Rz.shape[0]
        if (measurement_function is None) != (measurement_jacobian is None):
            raise ValueError("measurement_function and measurement_jacobian must be given together")
        if measurement_function is not None:
            if not callable(measurement_function) or not callable(measurement_jacobian):
                raise TypeError("measurement_function and measurement_jacobian must be callables")
            self._h, self._H = measurement_function, measurement_jacobian
            self._H_const = None
        else:
            if measurement_matrix is None:
                if m > n:
                    raise ValueError(f"measurement_noise is {m}x{m} but the state has only {n} entries; pass measurement_matrix")
                H = np.eye(m, n)
            else:
                H = check_array(measurement_matrix, "measurement_matrix", shape=(m, n))
            self._H_const = H
            if np.array_equal(H, np.eye(m, n)):  # the first m state entries: a view, no product
                self._h = lambda x: x[:m]
            else:
                self._h = lambda x: H @ x
            self._H = lambda x: H
        if gate_probability is not None:
            p = check_positive(gate_probability, "gate_probability")
            if p >= 1:
                raise ValueError(f"gate_probability must be in (0, 1) or None, got {gate_probability!r}")
            self._gate = float(chi2.ppf(p, m))
        else:
            self._gate = np.inf
        self.gate_probability = gate_probability
        if residual is not None and not callable(residual):
            raise TypeError("residual must be a callable residual(z, z_pred)")
        if normalize is not None and not callable(normalize):
            raise TypeError("normalize must be a callable normalize(x)")
        self._residual = residual
        self._normalize = normalize
        if backend not in ("gtsam", "numpy", "compiled"):
            raise ValueError(f"backend must be 'gtsam', 'numpy' or 'compiled', got {backend!r}")
        self.backend = backend
        self._no_y = np.zeros(m)
        self.n_state, self.n_measurement = n, m
        self._Wz = np.linalg.inv(np.linalg.cholesky(self._Rz))  # whitening of measurements
        self._WzH = self._Wz @ self._H_const if self._H_const is not None else None
        self._Wq_cache = (None, None, None)
        if backend == "gtsam":
            gtsam = _gtsam()
            self._gtsam = gtsam
            # the step's graph is one JacobianFactor on (δ_k, δ_{k+1}) whose row blocks
            # are the prior, motion and measurement factors: [R 0; -Wq F Wq; 0 Wz H], b =
            # [0; 0; Wz y], assembled in these buffers (gtsam copies them into the factor)
            self._A0 = np.zeros((2 * n + m, n))
            self._A1 = np.zeros((2 * n + m, n))
            self._b = np.zeros(2 * n + m)
            if self._WzH is not None:
                self._A1[2 * n:] = self._WzH
            self._A1_Wq = None  # the Wq written into self._A1
            self._units = {r: gtsam.noiseModel.Unit.Create(r) for r in (n, 2 * n, n + m, 2 * n + m)}
            from gtsam.symbol_shorthand import X

            self._keys = (X(0), X(1))  # δ_k, δ_{k+1}
            self._ordering = gtsam.Ordering()
            self._ordering.push_back(self._keys[0])
            self._ordering.push_back(self._keys[1])
            self._ordering_1 = gtsam.Ordering()
            self._ordering_1.push_back(self._keys[1])

    # ------------------------------------------------------------------ state
    def initialize(self, x0, P0, t0: float = 0.0) -> "FactorGraphEKF":
        """Set the initial estimate.

        Parameters
        ----------
        x0 : array_like (n,)
        P0 : array_like (n, n), SPD
        t0 : float
            Finite.

        Raises
        ------
        ValueError, TypeError
            On a bad argument; the filter is then left as it was.
        """
        n = self.n_state
        x0 = check_array(x0, "x0", shape=(n,)).copy()
        P0 = check_spd(P0, "P0")
        if P0.shape != (n, n):
            raise ValueError(f"P0 must have shape ({n}, {n}), got {P0.shape}")
        t0 = check_float(t0, "t0")
        if self.backend == "gtsam":
            # P0 = L Lᵀ  ->  P0⁻¹ = L⁻ᵀ L⁻¹: R = L⁻¹ is a valid (lower) square root; make it upper
            R0 = np.linalg.cholesky(np.linalg.inv(P0)).T
            if not np.all(np.isfinite(R0)):
                raise ValueError("P0 is too badly conditioned: its square-root information is not finite")
            self.sqrt_information_ = R0
        else:
            self._P = P0.copy()
        self.x_ = x0
        self.t_ = t0
        self.n_rejected_ = 0
        self.mahalanobis_ = np.nan
        return self

    @property
    def P_(self) -> np.ndarray:
        """Posterior covariance (n, n)."""
        self._check_initialized()
        if self.backend != "gtsam":
            return self._P.copy()
        Ri = solve_triangular(self.sqrt_information_, np.eye(self.n_state))
        return Ri @ Ri.T

    def _check_initialized(self):
        if not hasattr(self, "x_"):
            raise ValueError("the filter is not initialised: call initialize(x0, P0, t0) first")

    def _whitened_Q(self, dt: float) -> np.ndarray:
        """Whitening ``Q^{-1/2}`` of the process noise over ``dt`` (cached with its negative)."""
        key, W, _ = self._Wq_cache
        if key is None or abs(key - dt) > 1e-12 * max(1.0, dt):  # dt from time differences jitters by rounding
            W = np.linalg.inv(np.linalg.cholesky(self._Qc * dt))
            self._Wq_cache = (dt, W, -W)
        return W

    # ------------------------------------------------------------------- step
    def update(self, z, t: float, *, check: bool = True) -> bool:
        """Advance the estimate to time ``t`` and fuse measurement ``z``.

        Parameters
        ----------
        z : array_like (m,) or None
            Measurement at time ``t``; ``None`` or any NaN entry means a dropped
            frame (predict only).
        t : float
            Time of the measurement, ``>= t_``.
        check : bool
            Check ``z`` and ``t`` and the outputs of ``residual`` and ``normalize``.
            ``False`` is the seam for a caller that checked its frame once per step already
            and whose ``residual``/``normalize`` are its own kernels
            (:class:`ds.flight.tracker.FlightTracker`): ``z`` is then a finite float array
            (m,) or None and ``t`` a finite float. The model's state and Jacobian are
            checked either way (that is how a diverging filter is caught).

        Returns
        -------
        bool
            True if the measurement was fused, False if it was missing or gated out.

        Raises
        ------
        ValueError, TypeError
            On a bad argument or a model/measurement callable returning a wrong shape or
            non-finite values; the filter is then left exactly as it was.

        Notes
        -----
        The gate compares the squared Mahalanobis distance with the chi-square quantile
        in the same way in both backends, also for measurements far out (1e160–1e300):
        an innovation larger than 2**400 is scaled by a power of two before it is
        whitened (exact), and a distance that overflows is ``inf``, never 0.
        """
        self._check_initialized()
        if check:
            t = check_float(t, "t")
        dt = t - self.t_
        if not math.isfinite(dt) or dt < 0:
            raise ValueError(f"t must be finite and >= the current time {self.t_}, got {t!r}")
        zz = None
        if not check:
            zz = z
        elif z is not None:
            if isinstance(z, (str, bytes)):
                raise TypeError(f"z must be a numeric array (m,) or None, got {type(z).__name__}")
            try:
                zz = np.asarray(z, dtype=float)
            except (TypeError, ValueError) as exc:
                raise TypeError(f"z must be a numeric array (m,) or None, got {type(z).__name__}") from exc
            if zz.shape != (self.n_measurement,):
                raise ValueError(f"z must have shape ({self.n_measurement},), got {zz.shape}")
            if np.isinf(zz).any():
                raise ValueError("z contains inf (a dropped frame is None or NaN)")
            if not math.isfinite(zz.sum()) and np.isnan(zz).any():
                zz = None
        if dt > 0:
            x_bar, F = self._linearize(self.x_, dt)
            x_bar, F = np.asarray(x_bar, dtype=float), np.asarray(F, dtype=float)
            n = self.n_state
            if x_bar.shape != (n,) or F.shape != (n, n):
                raise ValueError(f"the model must return a state ({n},) and a Jacobian ({n}, {n}), "
                                 f"got {x_bar.shape} and {F.shape}")
            if not all_finite(x_bar, F):
                raise ValueError("the model returned a non-finite state or Jacobian: the filter diverged")
            Wq = self._whitened_Q(dt)
        else:
            x_bar, F, Wq = self.x_, None, None
        innovation = None if zz is None else self._innovation(x_bar, zz, check)
        if self.backend == "numpy":
            state = self._step_numpy(x_bar, F, dt, innovation)
        elif self.backend == "compiled":
            state = self._step_compiled(x_bar, F, dt, innovation)
        else:
            state = self._step_gtsam(x_bar, F, Wq, innovation)
        x_new, square_root, mahalanobis, accepted = state
        if self._normalize is not None:
            x_new = self._normalize(x_new)
            if check:
                x_new = check_output(x_new, "normalize", (self.n_state,))
        # commit: nothing above changed the filter
        if self.backend != "gtsam":
            self._P = square_root
        else:
            self.sqrt_information_ = square_root
        self.x_ = x_new
        self.t_ = t
        self.mahalanobis_ = mahalanobis
        if innovation is not None and not accepted:
            self.n_rejected_ += 1
        return accepted

    def _innovation(self, x_bar, zz, check=True):
        """(y / s, H, s): the innovation scaled by a power of two s (1 unless |y| > 2**400)."""
        m, n = self.n_measurement, self.n_state
        z_pred = self._h(x_bar)
        if self._H_const is None:
            z_pred = check_output(z_pred, "measurement_function", (m,))
            H = check_output(self._H(x_bar), "measurement_jacobian", (m, n))
        else:
            H = self._H_const
        if self._residual is not None and not check:   # (the caller's own residual kernel)
            y = self._residual(zz, z_pred)
        elif self._residual is not None:
            y = np.asarray(self._residual(zz, z_pred), dtype=float)
            if y.shape != (m,):
                raise ValueError(f"residual returned shape {y.shape}, expected ({m},)")
            if np.isnan(y).any():
                raise ValueError("residual returned NaN")
        else:
            y = zz - z_pred
        return _scaled(y) + (H,)

    def _step_numpy(self, x_bar, F, dt, innovation):
        P = self._P if F is None else F @ self._P @ F.T + self._Qc * dt
        if innovation is None:
            return x_bar, P, np.nan, False
        y, s, H = innovation
        if s == np.inf:  # the innovation overflowed: infinitely far
            return x_bar, P, np.inf, False
        HP = H @ P
        S = HP @ H.T + self._Rz
        sol = np.linalg.solve(S, np.column_stack([y, HP]))  # S⁻¹ [y, H P̄]
        mahalanobis = _unscale(float(y @ sol[:, 0]), s)
        if mahalanobis <= self._gate:
            gain_y = HP.T @ sol[:, 0]
            x_new = x_bar + (gain_y if s == 1.0 else s * gain_y)
            P = P - HP.T @ sol[:, 1:]
            return x_new, 0.5 * (P + P.T), mahalanobis, True
        return x_bar, P, mahalanobis, False

    def _step_compiled(self, x_bar, F, dt, innovation):
        """:meth:`_step_numpy` in one compiled call (:func:`probmp._filtering_kernels.covariance_step`)."""
        n = self.n_state
        measured = innovation is not None
        y, s, H = innovation if measured else (self._no_y, 1.0, self._H_const if self._H_const is not None else
                                                 np.zeros((self.n_measurement, n)))
        Fm = F if F is not None else self._P
        x_new, P, mahalanobis, accepted = covariance_step(
            np.ascontiguousarray(x_bar, dtype=float), self._P, np.ascontiguousarray(Fm, dtype=float),
            self._Qc * dt, np.ascontiguousarray(y, dtype=float), float(s), np.ascontiguousarray(H, dtype=float),
            self._Rz, self._gate, F is not None, measured)
        return x_new, P, float(mahalanobis), bool(accepted)

    def _eliminate(self, R, F, Wq, measured):
        """Eliminate the step's graph; return (R_{k+1}, d_{k+1}, d_k).

        The graph is one JacobianFactor whose row blocks are the prior, motion and (if
        ``measured``) measurement factors, assembled in ``self._A0``, ``self._A1`` and
        ``self._b`` (the prior and motion blocks by :func:`probmp._filtering_kernels.fill_step_blocks`); with no
        time elapsed (``F`` None) it has the prior and measurement on δ_{k+1} only.
        """
        gtsam = self._gtsam
        n = self.n_state
        graph = gtsam.GaussianFactorGraph()
        if F is None:  # no time elapsed: one variable, prior + measurement
            if measured:
                A = np.concatenate([R, self._A1[2 * n:]])
                b = np.concatenate([self._b[n:2 * n], self._b[2 * n:]])  # (0, Wz y)
            else:
                A, b = R, self._b[n:2 * n]
            graph.add(gtsam.JacobianFactor(self._keys[1], A, b, self._units[len(b)]))
            Rd = graph.eliminateSequential(self._ordering_1).at(0).augmentedJacobian()  # [R d], a copy
            return np.ascontiguousarray(Rd[:, :n]), Rd[:, n], self._b[:0]
        if self._A1_Wq is not Wq:
            self._A1[n:2 * n] = Wq
            self._A1_Wq = Wq
        rows = 2 * n + self.n_measurement if measured else 2 * n
        graph.add(gtsam.JacobianFactor(self._keys[0], self._A0[:rows], self._keys[1], self._A1[:rows], self._b[:rows], self._units[rows]))
        bayes_net = graph.eliminateSequential(self._ordering)
        # the conditionals' whitened [R S d] (unit noise models), copies: p(δ_k | δ_{k+1}), p(δ_{k+1})
        Rd0 = bayes_net.at(0).augmentedJacobian()
        Rd = bayes_net.at(1).augmentedJacobian()
        return np.ascontiguousarray(Rd[:, :n]), Rd[:, n], Rd0[:, -1]

    def _step_gtsam(self, x_bar, F, Wq, innovation):
        R = self.sqrt_information_
        n = self.n_state
        measured = innovation is not None and innovation[1] != np.inf
        if measured:
            y, s, H = innovation
            if self._H_const is None:
                np.matmul(self._Wz, H, out=self._A1[2 * n:])
            b = self._b[2 * n:]
        else:
            y = b = self._b[:0]
        if F is not None:
            fill_step_blocks(self._A0, R, self._Wq_cache[2], F, b, self._Wz, y)
        elif measured:
            np.matmul(self._Wz, y, out=b)
        if not measured:
            R_prior = self._eliminate(R, F, Wq, False)[0]
            if innovation is None:
                return x_bar, R_prior, np.nan, False
            return x_bar, R_prior, np.inf, False  # an innovation that overflowed: infinitely far
        R_new, d_new, d0 = self._eliminate(R, F, Wq, True)
        # least-squares residual of the step's graph = yᵀ S⁻¹ y (only the measurement
        # factor has a right-hand side): ‖b‖² - ‖d_k‖² - ‖d_{k+1}‖²
        mahalanobis, x_new, status = gate_and_solve(b, d0, R_new, d_new, x_bar, self._gate, s)
        if status < 0:
            raise np.linalg.LinAlgError("singular square-root information")
        if status == 0:
            return x_bar, self._eliminate(R, F, Wq, False)[0], mahalanobis, False
        return x_new, R_new, mahalanobis, True

    # -------------------------------------------------------------- predict
    def predict(self, horizon: float, dt: float, return_cov: bool = False):
        """Mean (and covariance) of the state over ``horizon`` seconds from now.

        Parameters
        ----------
        horizon : float
            s.
        dt : float
            Step of the prediction, s.
        return_cov : bool

        Returns
        -------
        t : ndarray (n_steps + 1,)
        x : ndarray (n_steps + 1, n)
        P : ndarray (n_steps + 1, n, n), if ``return_cov``
        """
        self._check_initialized()
        horizon = check_positive(horizon, "horizon", strict=False)
        dt = check_positive(dt, "dt")
        steps = np.ceil(horizon / dt - 1e-9)
        if not steps <= MAX_STEPS:
            raise ValueError(f"horizon / dt must be at most {MAX_STEPS} steps, got horizon={horizon!r}, dt={dt!r}")
        n_steps = int(steps)
        n = self.n_state
        xs = np.empty((n_steps + 1, n))
        xs[0] = self.x_
        Ps = None
        if return_cov:
            Ps = np.empty((n_steps + 1, n, n))
            Ps[0] = self.P_
        for i in range(n_steps):
            if return_cov:
                F = check_output(self._jac(xs[i], dt), "jacobian", (n, n))
                Ps[i + 1] = F @ Ps[i] @ F.T + self._Qc * dt
            x = check_output(self._f(xs[i], dt), "f", (n,))
            xs[i + 1] = check_output(self._normalize(x), "normalize", (n,)) if self._normalize is not None else x
        t = self.t_ + dt * np.arange(n_steps + 1)
        return (t, xs, Ps) if return_cov else (t, xs)
