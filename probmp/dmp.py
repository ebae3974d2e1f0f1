"""Discrete dynamic movement primitives (DMPs), the baseline of the PMP comparison.

The formulation is that of Ijspeert, Nakanishi, Hoffmann, Pastor & Schaal,
"Dynamical movement primitives: learning attractor models for motor behaviors",
Neural Computation 25(2), 2013 (Eqs. 2.1-2.3):

.. math::

    \\tau \\dot z = \\alpha_z (\\beta_z (g - y) - z) + f(x), \\qquad
    \\tau \\dot y = z, \\qquad
    \\tau \\dot x = -\\alpha_x x,

    f(x) = \\frac{\\sum_i \\psi_i(x) w_i}{\\sum_i \\psi_i(x)} \\, x \\, (g - y_0),
    \\qquad \\psi_i(x) = \\exp(-h_i (x - c_i)^2),

so that :math:`\\tau^2 \\ddot y = \\alpha_z(\\beta_z(g - y) - \\tau \\dot y) + f(x)`.
The canonical system is solved in closed form, :math:`x(t) = \\exp(-\\alpha_x t / \\tau)`,
with :math:`\\alpha_x` chosen so that :math:`x(\\tau) = 0.01`. The centres :math:`c_i` are
the phases at times equally spaced over :math:`[0, \\tau]`; the widths follow the rule of
the ``movement_primitives`` package: neighbouring basis functions overlap at the value
``overlap`` (the paper leaves :math:`h_i` free).

Relation to ``movement_primitives.dmp.DMP`` (version 0.9; its source was read and its
trajectories are compared in ``tests/test_dmp.py``):

* Transformation system, canonical system, basis centres and widths, and imitation
  (``np.gradient`` derivatives, final velocity and acceleration set to zero, global
  ridge regression on :math:`x \\psi / \\sum \\psi`) are identical.
* Forcing-term scaling: ``movement_primitives`` uses :math:`f = x \\sum\\psi_i w_i/\\sum\\psi_i`
  without the factor :math:`(g - y_0)` of Ijspeert et al. Use ``forcing_scale="none"`` to
  get the same weights and trajectories; with the default ``"amplitude"`` our weights equal
  theirs divided by :math:`(g - y_0)`.
* ``smooth_scaling=True`` adds the term :math:`-\\alpha_z\\beta_z(g - y_0)x` of Pastor et al.
  (2009), as their option of the same name.
* Integration: ``integrator="euler"`` is their Euler scheme (``n_substeps`` semi-implicit
  Euler sub-steps per ``dt``, phase taken at the end of each sub-step); it agrees to 1e-8.
  ``integrator="rk4"`` is the classical Runge-Kutta step with the phase at :math:`t`,
  :math:`t + dt/2`, :math:`t + dt`. Their RK4 step from :math:`t - dt` to :math:`t` evaluates
  the forcing term at the phases of :math:`t, t + dt/2, t + dt` — one step ahead — so it equals
  our RK4 rollout started at phase time ``t_start=dt``; with zero weights both agree from
  ``t_start=0``.

The PD tracking controller that a DMP drives in the via-point comparison, and its flat
policy-search parameters, are in :mod:`probmp.dmp_tracking`.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from probmp.io import register
from probmp.validation import MAX_ELEMENTS, MAX_STEPS, check_array, check_float, check_int, check_positive

__all__ = ["DMP"]

_FORCING_SCALES = ("amplitude", "none")
_INTEGRATORS = ("euler", "rk4")


@register
class DMP(BaseEstimator):
    """Discrete DMP (Ijspeert et al. 2013) with imitation and vectorised rollouts.

    Parameters
    ----------
    n_dims : int
        Number of degrees of freedom (one transformation system per dimension, one shared
        canonical system).
    execution_time : float
        Movement duration :math:`\\tau` in seconds used by :meth:`from_weights`; :meth:`fit`
        takes it from the demonstration.
    dt : float
        Time step of :meth:`rollout` and :meth:`step`, in seconds.
    n_weights_per_dim : int
        Number of Gaussian basis functions per dimension (> 1).
    alpha_z, beta_z : float
        Gains of the transformation system (critically damped for ``beta_z = alpha_z / 4``).
    alpha_x : float, optional
        Canonical-system gain; default :math:`-\\ln 0.01`, so the phase decays to 0.01 at
        :math:`t = \\tau`.
    overlap : float
        Value in (0, 1) at which neighbouring basis functions intersect.
    forcing_scale : {"amplitude", "none"}
        ``"amplitude"`` multiplies the forcing term by :math:`(g - y_0)` (Ijspeert et al.);
        ``"none"`` leaves it out (``movement_primitives``).
    smooth_scaling : bool
        Add :math:`-\\alpha_z \\beta_z (g - y_0) x` to the transformation system.
    integrator : {"euler", "rk4"}
        Integration scheme of each ``dt`` step.
    n_substeps : int
        Euler sub-steps per ``dt`` (ignored by ``"rk4"``).
    regularization : float
        Ridge coefficient of the imitation regression (>= 0).

    Attributes
    ----------
    weights_ : ndarray (n_dims, n_weights_per_dim)
    y0_ : ndarray (n_dims,)
        Start position.
    goal_ : ndarray (n_dims,)
        Goal position :math:`g`.
    execution_time_ : float
        Duration :math:`\\tau` of the fitted movement.
    """

    def __init__(self, n_dims=1, execution_time=1.0, dt=0.01, n_weights_per_dim=10,
                 alpha_z=25.0, beta_z=6.25, alpha_x=None, overlap=0.8,
                 forcing_scale="amplitude", smooth_scaling=False, integrator="euler",
                 n_substeps=10, regularization=0.0):
        self.n_dims = n_dims
        self.execution_time = execution_time
        self.dt = dt
        self.n_weights_per_dim = n_weights_per_dim
        self.alpha_z = alpha_z
        self.beta_z = beta_z
        self.alpha_x = alpha_x
        self.overlap = overlap
        self.forcing_scale = forcing_scale
        self.smooth_scaling = smooth_scaling
        self.integrator = integrator
        self.n_substeps = n_substeps
        self.regularization = regularization

    # ------------------------------------------------------------------ parameters
    def _check_params(self):
        check_int(self.n_dims, "n_dims", minimum=1)
        check_int(self.n_weights_per_dim, "n_weights_per_dim", minimum=2)
        check_int(self.n_substeps, "n_substeps", minimum=1)
        check_positive(self.execution_time, "execution_time")
        check_positive(self.dt, "dt")
        check_positive(self.alpha_z, "alpha_z")
        check_positive(self.beta_z, "beta_z")
        if self.alpha_x is not None:
            check_positive(self.alpha_x, "alpha_x")
        ov = check_positive(self.overlap, "overlap")
        if ov >= 1.0:
            raise ValueError(f"overlap must lie in (0, 1), got {self.overlap!r}")
        check_positive(self.regularization, "regularization", strict=False)
        if self.forcing_scale not in _FORCING_SCALES:
            raise ValueError(f"forcing_scale must be one of {_FORCING_SCALES}, got {self.forcing_scale!r}")
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {self.integrator!r}")

    @property
    def _alpha_x(self) -> float:
        return float(-math.log(0.01)) if self.alpha_x is None else float(self.alpha_x)

    def _basis(self, tau):
        """Centres and widths of the basis functions, each (n_weights_per_dim,)."""
        n = int(self.n_weights_per_dim)
        times = np.arange(n) * (tau / (n - 1))
        centers = np.exp(-self._alpha_x * times / tau)
        widths = np.empty(n)
        widths[:-1] = -math.log(self.overlap) / np.diff(centers) ** 2
        widths[-1] = widths[-2]
        return centers, widths

    def phase(self, t):
        """Phase :math:`x(t) = \\exp(-\\alpha_x t / \\tau)` of the fitted DMP.

        Parameters
        ----------
        t : array_like (...)
            Times in seconds since the movement start.

        Returns
        -------
        x : ndarray (...)
        """
        self._check_fitted()
        return np.exp(-self._alpha_x * check_array(t, "t") / self.execution_time_)

    def features(self, t):
        """Normalised, phase-weighted basis :math:`x \\psi_i(x) / \\sum_j \\psi_j(x)`.

        Parameters
        ----------
        t : array_like (n_times,)

        Returns
        -------
        phi : ndarray (n_times, n_weights_per_dim)
        """
        self._check_fitted()
        return self._features(self.phase(t), self.execution_time_)

    def _features(self, x, tau):
        centers, widths = self._basis(tau)
        x = np.asarray(x, dtype=float)[..., None]
        psi = np.exp(-widths * (x - centers) ** 2)
        return x * psi / psi.sum(axis=-1, keepdims=True)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_weights(cls, weights, y0, goal, **params):
        """A ready-to-run DMP with given weights, start and goal.

        Parameters
        ----------
        weights : array_like (n_dims, n_weights_per_dim)
        y0, goal : array_like (n_dims,)
        **params
            Constructor parameters; ``n_dims`` and ``n_weights_per_dim`` are taken from
            ``weights``; ``execution_time`` becomes ``execution_time_``.
        """
        w = check_array(weights, "weights", ndim=2)
        params = dict(params)
        params["n_dims"], params["n_weights_per_dim"] = int(w.shape[0]), int(w.shape[1])
        dmp = cls(**params)
        dmp._check_params()
        dmp.weights_ = np.ascontiguousarray(w).copy()
        dmp.y0_ = check_array(y0, "y0", shape=(w.shape[0],)).copy()
        dmp.goal_ = check_array(goal, "goal", shape=(w.shape[0],)).copy()
        dmp.execution_time_ = float(dmp.execution_time)
        return dmp

    def fit(self, Y, t=None):
        """Imitate one demonstration: regress the forcing-term weights.

        The target forcing term is
        :math:`f_{target} = \\tau^2 \\ddot y - \\alpha_z(\\beta_z(g - y) - \\tau \\dot y)`
        (plus the smooth-scaling term), with derivatives by ``np.gradient`` and the final
        velocity and acceleration set to zero; :math:`y_0` and :math:`g` are the first and
        last samples and :math:`\\tau` the demonstration's duration.

        Parameters
        ----------
        Y : array_like (n_steps, n_dims)
            Demonstrated positions.
        t : array_like (n_steps,), optional
            Strictly increasing sample times; default ``arange(n_steps) * dt``.

        Returns
        -------
        self
        """
        self._check_params()
        Y = check_array(Y, "Y", ndim=2, min_rows=3)
        if Y.shape[1] != self.n_dims:
            raise ValueError(f"Y must have shape (n_steps, {self.n_dims}), got {Y.shape}")
        if t is None:
            t = np.arange(len(Y)) * float(self.dt)
        else:
            t = check_array(t, "t", shape=(len(Y),))
            if np.any(np.diff(t) <= 0):
                raise ValueError("t must be strictly increasing")
        t = t - t[0]
        tau = float(t[-1])
        step = np.gradient(t)
        Yd = np.gradient(Y, axis=0) / step[:, None]
        Yd[-1] = 0.0
        Ydd = np.gradient(Yd, axis=0) / step[:, None]
        Ydd[-1] = 0.0
        y0, goal = Y[0].copy(), Y[-1].copy()
        x = np.exp(-self._alpha_x * t / tau)
        F = tau ** 2 * Ydd - self.alpha_z * (self.beta_z * (goal - Y) - tau * Yd)
        if self.smooth_scaling:
            F += self.alpha_z * self.beta_z * (goal - y0) * x[:, None]
        if self.forcing_scale == "amplitude":
            amplitude = goal - y0
            if np.any(np.abs(amplitude) < 1e-10):
                raise ValueError("Y starts and ends at the same position in some dimension, so the "
                                 "amplitude (g - y0) of forcing_scale='amplitude' is zero; use forcing_scale='none'")
            F = F / amplitude
        Phi = self._features(x, tau)                               # (n_steps, n_w)
        gram = Phi.T @ Phi + float(self.regularization) * np.eye(Phi.shape[1])
        weights = np.ascontiguousarray((np.linalg.pinv(gram) @ Phi.T @ F).T)  # (n_dims, n_w)
        if not np.all(np.isfinite(weights)):
            raise ValueError("Y: the forcing-term weights are not finite (positions or their derivatives "
                             "too large for float64, or t too finely spaced); rescale Y")
        self.weights_ = weights
        self.y0_, self.goal_, self.execution_time_ = y0, goal, tau
        return self

    def _check_fitted(self):
        if getattr(self, "weights_", None) is None:
            raise NotFittedError("this DMP has no weights yet: call fit(Y) or DMP.from_weights(...)")

    # ------------------------------------------------------------------ dynamics
    def _batch(self, goal, y0, weights):
        """Broadcast goal, start and weights to a batch; returns (goal, y0, w, batched)."""
        d, n_w = self.n_dims, self.n_weights_per_dim
        g = self.goal_ if goal is None else check_array(goal, "goal")
        s = self.y0_ if y0 is None else check_array(y0, "y0")
        w = self.weights_ if weights is None else check_array(weights, "weights")
        if g.shape[-1:] != (d,) or g.ndim > 2:
            raise ValueError(f"goal must have shape ({d},) or (n_episodes, {d}), got {g.shape}")
        if s.shape[-1:] != (d,) or s.ndim > 2:
            raise ValueError(f"y0 must have shape ({d},) or (n_episodes, {d}), got {s.shape}")
        if w.shape[-2:] != (d, n_w) or w.ndim > 3:
            raise ValueError(f"weights must have shape ({d}, {n_w}) or (n_episodes, {d}, {n_w}), got {w.shape}")
        batched = g.ndim == 2 or s.ndim == 2 or w.ndim == 3
        sizes = {a.shape[0] for a, nd in ((g, 2), (s, 2), (w, 3)) if a.ndim == nd}
        if len(sizes) > 1:
            raise ValueError(f"goal, y0 and weights disagree on the number of episodes: {sorted(sizes)}")
        n = sizes.pop() if sizes else 1
        g = np.broadcast_to(g, (n, d))
        s = np.broadcast_to(s, (n, d))
        w = np.broadcast_to(w, (n, d, n_w))
        return g, s, w, batched

    def _acc(self, y, yd, x, g, y0, w, tau):
        """Acceleration of the transformation system; y, yd, g, y0 (n, d), w (n, d, n_w)."""
        phi = self._features(x, tau)                               # (n_w,)
        f = w @ phi                                                # (n, d)
        if self.forcing_scale == "amplitude":
            f = f * (g - y0)
        acc = self.alpha_z * (self.beta_z * (g - y) - tau * yd) + f
        if self.smooth_scaling:
            acc = acc - self.alpha_z * self.beta_z * (g - y0) * x
        return acc / tau ** 2

    def _advance(self, t, y, yd, g, y0, w):
        """One ``dt`` step from phase time ``t``; returns new (y, yd) without modifying inputs."""
        tau, dt, ax = self.execution_time_, float(self.dt), self._alpha_x
        if self.integrator == "euler":
            y, yd = y.copy(), yd.copy()
            h = dt / int(self.n_substeps)
            for k in range(1, int(self.n_substeps) + 1):
                x = math.exp(-ax * (t + k * h) / tau)
                yd += h * self._acc(y, yd, x, g, y0, w, tau)
                y += h * yd
            return y, yd
        x0, xm, x1 = (math.exp(-ax * s / tau) for s in (t, t + 0.5 * dt, t + dt))
        k0 = self._acc(y, yd, x0, g, y0, w, tau)
        k1 = self._acc(y + 0.5 * dt * yd, yd + 0.5 * dt * k0, xm, g, y0, w, tau)
        k2 = self._acc(y + 0.5 * dt * (yd + 0.5 * dt * k0), yd + 0.5 * dt * k1, xm, g, y0, w, tau)
        k3 = self._acc(y + dt * (yd + 0.5 * dt * k1), yd + dt * k2, x1, g, y0, w, tau)
        y_new = y + dt * (yd + dt / 6.0 * (k0 + k1 + k2))
        yd_new = yd + dt / 6.0 * (k0 + 2 * k1 + 2 * k2 + k3)
        return y_new, yd_new

    def step(self, t, y, yd, goal=None, y0=None, weights=None):
        """Integrate the DMP over one step ``dt`` from phase time ``t``.

        Parameters
        ----------
        t : float
            Phase time (seconds since the movement start) at the beginning of the step.
        y, yd : array_like (n_dims,) or (n_episodes, n_dims)
            Current position and velocity.
        goal, y0 : array_like (n_dims,) or (n_episodes, n_dims), optional
            Default: the fitted ``goal_`` and ``y0_``.
        weights : array_like (n_dims, n_w) or (n_episodes, n_dims, n_w), optional

        Returns
        -------
        y_next, yd_next : ndarray, same shape as the batch
        """
        self._check_fitted()
        t = check_float(t, "t")
        g, s, w, batched = self._batch(goal, y0, weights)
        y = check_array(y, "y")
        yd = check_array(yd, "yd")
        batched = batched or y.ndim == 2
        n = max(g.shape[0], y.shape[0] if y.ndim == 2 else 1)
        try:
            y = np.broadcast_to(y, (n, self.n_dims)).astype(float)
            yd = np.broadcast_to(yd, (n, self.n_dims)).astype(float)
            g, s, w = (np.broadcast_to(a, (n,) + a.shape[1:]) for a in (g, s, w))
        except ValueError as exc:
            raise ValueError(f"y, yd and the batch of goals/weights do not match: {exc}") from exc
        y_new, yd_new = self._advance(t, y, yd, g, s, w)
        if not batched:
            return y_new[0], yd_new[0]
        return y_new, yd_new

    def rollout(self, goal=None, y0=None, weights=None, n_steps=None, t_start=0.0):
        """Integrate the DMP from rest at ``y0``; vectorised over episodes.

        Parameters
        ----------
        goal, y0 : array_like (n_dims,) or (n_episodes, n_dims), optional
            Default: the fitted ``goal_`` and ``y0_``.
        weights : array_like (n_dims, n_w) or (n_episodes, n_dims, n_w), optional
            Default: ``weights_``.
        n_steps : int, optional
            Number of samples including the start; default ``round(tau / dt) + 1``.
        t_start : float
            Phase time of the first sample (0: the movement start).

        Returns
        -------
        t : ndarray (n_steps,)
            Times ``t_start + k dt``.
        Y, Yd, Ydd : ndarray (n_steps, n_dims), or (n_episodes, n_steps, n_dims) for a batch
            Positions, velocities and accelerations (the transformation system's
            acceleration at each sample).
        """
        self._check_fitted()
        g, s, w, batched = self._batch(goal, y0, weights)
        n = g.shape[0]
        limit = min(MAX_STEPS, MAX_ELEMENTS // (3 * n * self.n_dims))
        if n_steps is None:
            ratio = self.execution_time_ / float(self.dt)
            if not ratio <= limit:
                raise ValueError(f"dt: execution_time_ / dt = {ratio:.3g} steps is more than a rollout allows "
                                 f"({limit}); pass n_steps or a larger dt")
            n_steps = int(round(ratio)) + 1
        n_steps = check_int(n_steps, "n_steps", minimum=1, maximum=limit)
        t_start = check_float(t_start, "t_start")
        t = t_start + np.arange(n_steps) * float(self.dt)
        Y = np.empty((n, n_steps, self.n_dims))
        Yd = np.empty_like(Y)
        Ydd = np.empty_like(Y)
        y, yd = s.astype(float).copy(), np.zeros((n, self.n_dims))
        tau, ax = self.execution_time_, self._alpha_x
        for k in range(n_steps):
            Y[:, k], Yd[:, k] = y, yd
            Ydd[:, k] = self._acc(y, yd, math.exp(-ax * t[k] / tau), g, s, w, tau)
            if k + 1 < n_steps:
                y, yd = self._advance(t[k], y, yd, g, s, w)
        if not batched:
            return t, Y[0], Yd[0], Ydd[0]
        return t, Y, Yd, Ydd

    # ------------------------------------------------------------------ model files
    def to_state(self):
        self._check_fitted()
        params = {key: getattr(self, key) for key in (
            "n_dims", "execution_time", "dt", "n_weights_per_dim", "alpha_z", "beta_z", "alpha_x",
            "overlap", "forcing_scale", "smooth_scaling", "integrator", "n_substeps", "regularization")}
        params = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in params.items()}
        params["execution_time_"] = float(self.execution_time_)
        return params, {"weights": self.weights_, "y0": self.y0_, "goal": self.goal_}

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        tau = float(params.pop("execution_time_"))
        params.pop("n_dims")
        params.pop("n_weights_per_dim")
        dmp = cls.from_weights(arrays["weights"], arrays["y0"], arrays["goal"], **params)
        dmp.execution_time_ = tau
        return dmp
