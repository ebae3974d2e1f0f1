"""Timed reaching: a learned DS modulated to arrive at a (moving, replaceable) target at a time T.

After Kim, Gribovskaya & Billard (Humanoids 2010), "Learning motion dynamics to catch a
moving object": the hand must reach the intercept point at the intercept time, not merely
converge to it. This module implements a formulation with the same properties (not the
paper's equations, which were not available here):

* **same attractor**: the command is ẋ = ẋ*(t) + ρ · d(e) with e = x − x*(t) the error to the
  target, d a direction that vanishes only at e = 0, so e = 0 is the only equilibrium of the
  relative motion;
* **the learned shape is kept**: d is the learned DS's velocity direction f̂(e) (``base``, a
  fitted DS whose attractor is the origin of the relative coordinates, e.g. a SEDS learned on
  hand paths relative to their end point), bent towards −ê only where f̂ points less than
  ``min_cos`` towards the target: d = f̂ + max(0, min_cos − cos)(−ê), cos = f̂·(−ê);
* **timing**: ρ is chosen so that the distance closes at the rate c‖e‖/τ, with τ = T − t the
  time left, d‖e‖/dt = −c‖e‖/τ exactly (for a static target), whose solution
  ‖e(t)‖ = ‖e₀‖ (τ/τ₀)^c reaches 0 at T with a speed c‖e₀‖τ^{c−1}/τ₀^c that goes to 0 with
  τ (c > 1: the hand arrives at rest relative to the target). The law is a feedback on the
  current (e, τ), so a new target or a new T at any cycle is simply the next input;
* **feasible for the arm**: the relative speed is clipped to ``max_speed`` and the commanded
  velocity's change per step to ``max_acceleration`` · dt (:class:`TimedReach`, which keeps
  the last command as its state), so replacing the target or T never makes the command jump;
  τ is floored at ``tau_min`` (a late hand converges at the fastest rate c/τ_min).

When the time is feasible (the speed and acceleration the law asks for stay under the limits)
the hand reaches the target at T to within the discretisation; the tests check 1 cm over
random targets, target velocities and times.
"""

from __future__ import annotations

import math

import numpy as np

from ds._timed_kernels import mixture_field_one, timed_step
from ds.base import DynamicalSystem
from probmp.validation import check_array, check_float, check_positive

__all__ = ["timed_velocity", "TimedReach", "single_point_field"]


def _check_base(base):
    if not isinstance(base, DynamicalSystem) and not callable(getattr(base, "predict", None)):
        raise TypeError(f"base must be a fitted DS with predict(X) (ds.base.DynamicalSystem), got {type(base).__name__}")
    return base


def mixture_constants(base):
    """The constants of :func:`ds._timed_kernels.mixture_field_one` of a fitted SEDS-like mixture
    (its public fitted attributes), or None for any other DS: ``(mu (K, d), Linv (K, d, d), log_c (K,),
    A (K, d, d), target (d,))`` (the compiled callers' seam: :func:`single_point_field`,
    :class:`TimedReach`, :meth:`ds.cds.CoupledDS.finger_rate_function`)."""
    if not all(hasattr(base, a) for a in ("weights_", "means_", "covariances_", "A_", "target_")):
        return None
    mu = np.ascontiguousarray(base.means_, dtype=float)
    L = np.linalg.cholesky(base.covariances_)
    Linv = np.ascontiguousarray(np.linalg.inv(L))
    d = mu.shape[1]
    log_c = np.log(base.weights_) - np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * d * np.log(2 * np.pi)
    return (mu, Linv, np.ascontiguousarray(log_c, dtype=float), np.ascontiguousarray(base.A_, dtype=float),
            np.asarray(base.target_, dtype=float).copy())


def single_point_field(base, compiled: bool = True):
    """A fast single-point evaluator ``f(x (d,)) -> (d,)`` of a fitted SEDS-like mixture of linear systems.

    Built from the model's public fitted attributes (``weights_``, ``means_``,
    ``covariances_``, ``A_``, ``target_``): f(x) = Σ_k h_k(x) A_k (x − x*) with h the Gaussian
    responsibilities, the formula of :meth:`ds.seds.SEDS.predict` (the tests compare them), in one
    compiled call (:func:`ds._timed_kernels.mixture_field_one`) instead of the batched path's
    validation — the control loop calls it at 1 kHz. ``x`` is not validated (a float array (d,)).
    Any other DS falls back to ``base.predict``.

    Parameters
    ----------
    base : ds.seds.SEDS or DynamicalSystem
    compiled : bool
        False: the same formula in a few numpy operations (the kernel's reference, and the
        benchmarks' baseline; about 10x slower per call).

    Returns
    -------
    callable
    """
    _check_base(base)
    consts = mixture_constants(base)
    if consts is None:
        return lambda x: np.asarray(base.predict(np.asarray(x, float)[None]), float)[0]
    if compiled:
        def f(x):
            return mixture_field_one(np.asarray(x, dtype=float), *consts)
        return f
    mu, Linv, log_c, A, target = consts
    einsum, exp = np.einsum, np.exp

    def f_numpy(x):
        w = einsum("kij,kj->ki", Linv, x - mu)
        a = log_c - 0.5 * einsum("ki,ki->k", w, w)
        h = exp(a - a.max())
        h /= h.sum()
        return einsum("k,kij,j->i", h, A, x - target)

    return f_numpy


def _is_float(value) -> bool:
    """A finite Python or numpy float (the per-step calls' common case, checked without the
    general validator)."""
    return isinstance(value, float) and math.isfinite(value)


def _is_vector(value, d) -> bool:
    """A finite float64 ndarray of shape (d,) (the per-step calls' common case)."""
    return value.__class__ is np.ndarray and value.dtype == np.float64 and value.shape == (d,) and \
        math.isfinite(value.sum())


def timed_velocity(base, e, time_left, exponent: float = 2.0, min_cos: float = 0.7, tau_min: float = 0.05,
                   max_speed: float = np.inf) -> np.ndarray:
    """The timed relative velocity ρ d(e) of the module docstring, batched over errors.

    Parameters
    ----------
    base : DynamicalSystem
        Fitted; its field is evaluated at ``base.attractor() + e`` (relative coordinates).
    e : array_like (n, d) or (d,)
        Errors x − x* to the target.
    time_left : float or array_like (n,)
        τ = T − t [s] (floored at ``tau_min``; a past T gives the fastest rate).
    exponent : float
        c > 1 of the closing law ‖e‖ ∝ τ^c.
    min_cos : float in (0, 1]
        Least cosine between the direction and −e (bends the learned direction where it does
        not point towards the target).
    tau_min : float
        [s]
    max_speed : float
        Norm clip of the relative velocity [m/s].

    Returns
    -------
    ndarray, the shape of ``e``
    """
    E = check_array(e, "e")
    single = E.ndim == 1
    E = np.atleast_2d(E)
    tau = np.maximum(np.broadcast_to(check_array(time_left, "time_left", finite=False), (len(E),)), tau_min)
    if np.isnan(tau).any():
        raise ValueError("time_left contains NaN")
    target = np.asarray(base.attractor(), dtype=float)
    if E.shape[1] != target.shape[0]:
        raise ValueError(f"e must have {target.shape[0]} columns (the base DS's dimension), got shape {np.shape(e)}")
    f = np.asarray(base.predict(target + E), dtype=float)
    dist = np.linalg.norm(E, axis=1)
    out = np.zeros_like(E)
    moving = dist > 0
    if moving.any():
        Em, fm, dm = E[moving], f[moving], dist[moving]
        u = -Em / dm[:, None]                              # unit vector towards the target
        nf = np.linalg.norm(fm, axis=1)
        fhat = np.where(nf[:, None] > 0, fm / np.maximum(nf, 1e-300)[:, None], u)
        cos = np.sum(fhat * u, axis=1)
        d = fhat + np.maximum(0.0, min_cos - cos)[:, None] * u
        radial = np.maximum(cos, min_cos)                  # = d · u by construction
        rate = exponent * dm / tau[moving]                 # the closing speed the timing asks for
        v = (rate / radial)[:, None] * d
        speed = np.linalg.norm(v, axis=1)
        over = speed > max_speed
        v[over] *= (max_speed / speed[over])[:, None]
        out[moving] = v
    return out[0] if single else out


def _timed_one(e, f, time_left, exponent, min_cos, tau_min):
    """:func:`timed_velocity` for one error e (d,) with the field f(e) already evaluated (unclipped)."""
    dist = math.sqrt(e @ e)
    if dist == 0.0:
        return np.zeros_like(e)
    u = -e / dist
    nf = math.sqrt(f @ f)
    fhat = f / nf if nf > 0 else u
    cos = float(fhat @ u)
    d = fhat + max(0.0, min_cos - cos) * u
    return (exponent * dist / max(time_left, tau_min) / max(cos, min_cos)) * d


class TimedReach:
    """Stateful timed reach: target and arrival time replaceable at every cycle, no jump in the command.

    Parameters
    ----------
    base : DynamicalSystem
        Fitted DS on relative coordinates (attractor = the origin of the errors).
    exponent, min_cos, tau_min
        As :func:`timed_velocity`.
    max_speed : float
        Relative speed limit [m/s].
    max_acceleration : float
        Limit of the change of the commanded velocity [m/s²].
    timed : bool
        False gives the untimed reach (the plain learned DS towards the moving target, ẋ =
        ẋ* + gain · f(e)), the ablation of the catching benchmark.
    gain : float
        Speed-up of the plain DS when ``timed`` is False.
    compiled : bool
        True: :meth:`step` on a SEDS-like base in one compiled call; False: the numpy path
        (:meth:`desired`, :func:`single_point_field` with ``compiled=False``), the kernels'
        reference and the benchmarks' baseline (benchmarks/catch_timing.py).
    """

    def __init__(self, base, exponent=2.0, min_cos=0.7, tau_min=0.05, max_speed=1.5, max_acceleration=25.0,
                 timed=True, gain=1.0, compiled=True):
        self.base = _check_base(base)
        self.exponent = check_float(exponent, "exponent", minimum=1.0)
        self.min_cos = check_float(min_cos, "min_cos", minimum=1e-3, maximum=1.0)
        self.tau_min = check_positive(tau_min, "tau_min")
        self.max_speed = check_positive(max_speed, "max_speed")
        self.max_acceleration = check_positive(max_acceleration, "max_acceleration")
        self.timed = bool(timed)
        self.gain = check_positive(gain, "gain")
        self.d = int(np.asarray(base.attractor()).shape[0])
        self.compiled = bool(compiled)
        self._f = single_point_field(base, compiled=self.compiled)
        self._origin = np.asarray(base.attractor(), dtype=float).copy()
        # the compiled step's base (None: the numpy path)
        self._mixture = mixture_constants(base) if self.compiled else None
        self.reset()

    def reset(self, velocity=None) -> None:
        """Forget the target; the last command becomes ``velocity`` (default zero)."""
        self.command_ = np.zeros(self.d) if velocity is None else check_array(velocity, "velocity", shape=(self.d,)).copy()
        self.target_ = None
        self.target_velocity_ = np.zeros(self.d)
        self.arrival_time_ = math.nan
        self.set_time_ = math.nan

    def set_target(self, target, arrival_time: float, t: float, target_velocity=None) -> None:
        """Replace the target x*(t') = target + target_velocity (t' − t) and the arrival time T.

        Parameters
        ----------
        target : array_like (d,)
        arrival_time : float
            T [s], absolute (a T in the past is accepted: the reach is then late and
            converges at the fastest rate).
        t : float
            Now [s].
        target_velocity : array_like (d,), optional
            ẋ* (default zero).
        """
        d = self.d
        # (the control loop's call: finite floats and float arrays pass without the general validator)
        self.target_ = (target if _is_vector(target, d) else check_array(target, "target", shape=(d,))).copy()
        self.arrival_time_ = float(arrival_time) if _is_float(arrival_time) else check_float(arrival_time, "arrival_time")
        self.set_time_ = float(t) if _is_float(t) else check_float(t, "t")
        if target_velocity is None:
            self.target_velocity_ = np.zeros(d)
        else:
            self.target_velocity_ = (target_velocity if _is_vector(target_velocity, d)
                                     else check_array(target_velocity, "target_velocity", shape=(d,))).copy()

    def remaining_fraction(self, time_left: float) -> float:
        """The fraction of the hand's deviation from the target that the timed law still leaves at T,
        from ``time_left`` = T − t [s] before it (for a static target, without the clipping).

        Integrating d‖e‖/dt = −c‖e‖/max(τ, τ_min) from τ down to 0: (τ_min/τ)^c e^{−c} for
        τ > τ_min, e^{−cτ/τ_min} for 0 ≤ τ ≤ τ_min, 1 for τ ≤ 0; 1 for the untimed reach, which
        does not aim at T.

        Parameters
        ----------
        time_left : float

        Returns
        -------
        float
            In (0, 1].
        """
        tau = max(float(time_left) if _is_float(time_left) else check_float(time_left, "time_left"), 0.0)
        if not self.timed:
            return 1.0
        c, m = self.exponent, self.tau_min
        return math.exp(-c * tau / m) if tau <= m else (m / tau) ** c * math.exp(-c)

    def target_at(self, t: float) -> np.ndarray:
        """x*(t) (d,)."""
        return self.target_ + self.target_velocity_ * (t - self.set_time_)

    def desired(self, x, t: float) -> np.ndarray:
        """The unsmoothed command ẋ* + ρ d(e) at position x (d,) and time t (no target: zero)."""
        if self.target_ is None:
            return np.zeros(self.d)
        e = np.asarray(x, dtype=float) - self.target_at(t)
        f = self._f(self._origin + e)
        if self.timed:
            v = _timed_one(e, f, self.arrival_time_ - t, self.exponent, self.min_cos, self.tau_min)
        else:
            v = self.gain * f
        s = math.sqrt(v @ v)
        if s > self.max_speed:
            v = v * (self.max_speed / s)
        return self.target_velocity_ + v

    def step(self, x, t: float, dt: float) -> np.ndarray:
        """The command at (x, t) after one control period dt: the desired velocity, its change clipped.

        The control loop's call: x (d,) float and dt > 0 are not validated here (1 kHz). On a
        SEDS-like base (the mixture attributes of :func:`single_point_field`) one compiled call,
        :func:`ds._timed_kernels.timed_step` (equal to the Python path below to rounding, tested);
        on any other base, or without a target (desired velocity zero), :meth:`desired` and the
        clipping in numpy.

        Returns
        -------
        ndarray (d,)
            The commanded velocity (also kept as ``command_``).
        """
        args = self.kernel_arguments()
        if args is not None:
            self.command_ = timed_step(np.asarray(x, dtype=float), float(t), float(dt), *args)
            return self.command_.copy()
        dv = self.desired(x, t) - self.command_
        n = math.sqrt(dv @ dv)
        lim = self.max_acceleration * dt
        if n > lim:
            dv *= lim / n
        self.command_ = self.command_ + dv
        return self.command_.copy()

    def kernel_arguments(self):
        """The arguments of :func:`ds._timed_kernels.timed_step` after ``(x, t, dt)`` — the last command
        ``command_`` (written in place by a compiled caller that steps the reach,
        :func:`robots._catching_kernels.control_step`), the target, its velocity, the set and arrival
        times, the base's mixture and the settings — or None where :meth:`step` takes the numpy path (no
        target, ``compiled=False`` or a base without the mixture attributes).

        Returns
        -------
        tuple or None
        """
        if self._mixture is None or self.target_ is None:
            return None
        return (self.command_, self.target_, self.target_velocity_, self.set_time_, self.arrival_time_,
                self._origin, *self._mixture, self.exponent, self.min_cos, self.tau_min, self.max_speed,
                self.max_acceleration, self.timed, self.gain)

    def rollout(self, x0, t0: float, dt: float, n_steps: int) -> np.ndarray:
        """Integrate the commanded motion x ← x + dt · step(x, t) from (x0, t0): (n_steps + 1, d)."""
        x = check_array(x0, "x0", shape=(self.d,)).copy()
        dt = check_positive(dt, "dt")
        out = [x.copy()]
        t = float(t0)
        for _ in range(int(n_steps)):
            x = x + dt * self.step(x, t, dt)
            t += dt
            out.append(x.copy())
        return np.array(out)
