"""The dynamical-system protocol shared by every DS of ``ds`` (ARCHITECTURE.md, "Dynamical systems").

A first-order dynamical system ξ̇ = f(ξ) with an attractor ξ* is a scikit-learn estimator
(:class:`sklearn.base.BaseEstimator`: ``get_params``/``set_params``/``clone``) with

* ``predict(X) -> Ẋ``: the velocities f(ξ) at the rows of X, (n, d) -> (n, d);
* ``attractor() -> ξ*``: the target, (d,);
* ``rollout(x0, dt, n_steps=1000, method=..., tol=0.0)``: trajectories from one start
  x0 (d,) -> (k + 1, d) or from m starts (m, d) -> (m, k + 1, d), the first row being x0.
  k = ``n_steps``, unless ``tol > 0`` and every path came within ``tol`` of the target
  after k < ``n_steps`` steps: the loop checks before each step and stops there (all paths
  keep the same length; those already converged keep being integrated).

:meth:`DynamicalSystem.rollout` is the one rollout loop of the package; it validates its
arguments once and calls two hooks that a subclass may override:

``_field(**predict_params) -> field``
    Called once per rollout: the velocity field as a callable on already validated (m, d)
    rows, with the model's parameters validated here, once (default:
    ``lambda X: self.predict(X, **predict_params)``). A class with an unchecked fast path
    returns it, computing exactly what :meth:`predict` computes.
``_step(X, dt, method, field)``
    One step of length dt (default: the reference rule ``STEP_RULES[method]`` applied to
    ``field``). :class:`ds.seds.SEDS` overrides it with its V-monotone substepping.

The reference integrators are :func:`euler_step` (explicit Euler) and :func:`rk4_step`
(classical Runge–Kutta), which check their arguments and every evaluation of ``f``;
``STEP_RULES`` maps the ``method`` names to the same rules unchecked — the seam for inner
loops (``rollout`` checks x0 and dt once and the states after every step). Keyword
arguments of ``rollout`` beyond its own are passed on to ``predict`` (e.g. the
``context`` of :class:`ds.incremental.IncrementalDS`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from sklearn.base import BaseEstimator

from probmp.validation import check_array, check_output, check_positive

__all__ = ["DynamicalSystem", "euler_step", "rk4_step", "STEP_RULES", "MAX_ROLLOUT_VALUES"]


def _euler(f, X, dt):
    return X + dt * f(X)


def _rk4(f, X, dt):
    k1 = f(X)
    k2 = f(X + 0.5 * dt * k1)
    k3 = f(X + 0.5 * dt * k2)
    k4 = f(X + dt * k3)
    return X + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _checked_step(rule, f, X, dt):
    if not callable(f):
        raise TypeError(f"f must be callable, (m, d) -> (m, d), got {type(f).__name__}")
    X = check_array(X, "X", ndim=2)
    dt = check_positive(dt, "dt")

    def checked(Y):
        return check_output(f(Y), "f", X.shape)
    return rule(checked, X, dt)


def euler_step(f, X, dt):
    """One explicit-Euler step, X + dt·f(X).

    Parameters
    ----------
    f : callable
        Velocity field, (m, d) -> (m, d).
    X : ndarray (m, d)
    dt : float
        > 0.

    Returns
    -------
    ndarray (m, d)

    Raises
    ------
    ValueError, TypeError
        Naming ``X``, ``dt`` or ``f`` (not callable, or returning a wrong shape or NaN/inf).
        ``STEP_RULES["euler"]`` is the same rule unchecked.
    """
    return _checked_step(_euler, f, X, dt)


def rk4_step(f, X, dt):
    """One step of the classical fourth-order Runge–Kutta rule.

    Parameters
    ----------
    f : callable
        Velocity field, (m, d) -> (m, d).
    X : ndarray (m, d)
    dt : float
        > 0.

    Returns
    -------
    ndarray (m, d)
        X + dt/6 (k1 + 2 k2 + 2 k3 + k4) with k1 = f(X), k2 = f(X + dt/2 k1),
        k3 = f(X + dt/2 k2), k4 = f(X + dt k3).

    Raises
    ------
    ValueError, TypeError
        As :func:`euler_step`; ``STEP_RULES["rk4"]`` is the same rule unchecked.
    """
    return _checked_step(_rk4, f, X, dt)


#: Largest number of values (steps + 1) x points x d that one rollout may return (2 GiB of floats).
MAX_ROLLOUT_VALUES = 2**28

#: The integration rules of :meth:`DynamicalSystem.rollout`, by ``method`` name: those of
#: :func:`euler_step` and :func:`rk4_step` without their checks, ``rule(f, X, dt)``.
STEP_RULES = {"euler": _euler, "rk4": _rk4}


class DynamicalSystem(BaseEstimator, ABC):
    """Base class of the first-order dynamical systems ξ̇ = f(ξ) of ``ds``.

    Subclasses implement :meth:`predict` and :meth:`attractor`, and set the class
    attribute ``rollout_method`` (``"euler"`` or ``"rk4"``), the default ``method`` of
    :meth:`rollout`. See the module docstring for the protocol and the hooks.
    """

    #: Default integration rule of :meth:`rollout` (a key of ``STEP_RULES``).
    rollout_method = "euler"

    @abstractmethod
    def predict(self, X):
        """Velocities f(ξ) at the rows of X, (n, d) -> (n, d)."""

    @abstractmethod
    def attractor(self) -> np.ndarray:
        """The target ξ*, shape (d,)."""

    # ------------------------------------------------------------------ hooks
    def _field(self, **predict_params):
        """The field of a rollout, a callable on validated (m, d) rows (default: :meth:`predict`)."""
        return lambda X: self.predict(X, **predict_params)

    def _step(self, X, dt, method, field):
        """One rollout step of length dt from the (m, d) rows X by the rule ``method``."""
        return STEP_RULES[method](field, X, dt)

    # ---------------------------------------------------------------- rollout
    def rollout(self, x0, dt, n_steps=1000, method=None, tol=0.0, **predict_params) -> np.ndarray:
        """Integrate ξ̇ = f(ξ) from one or many start points, vectorised over them.

        Parameters
        ----------
        x0 : array_like (d,) or (m, d)
            Start point(s).
        dt : float
            Time step, > 0.
        n_steps : int
            Number of steps, >= 0 (default 1000).
        method : {"euler", "rk4"}, optional
            Integration rule; the class's ``rollout_method`` by default.
        tol : float
            Early stop: once every path is within ``tol`` of :meth:`attractor` (Euclidean
            distance), checked before each step. 0 (the default) integrates ``n_steps``.
        **predict_params
            Passed on to :meth:`predict` at every evaluation of the field.

        Returns
        -------
        ndarray (k + 1, d) for one start point, (m, k + 1, d) for m start points
            The trajectories, starting with x0; k = ``n_steps`` unless ``tol`` stopped
            the integration earlier.

        Raises
        ------
        ValueError
            Naming the argument (``x0``, ``dt``, ``n_steps``, ``method`` or ``tol``).
        sklearn.exceptions.NotFittedError
            If the system is not fitted.
        """
        target = np.asarray(self.attractor(), dtype=float)
        d = target.shape[0]
        x0 = check_array(x0, "x0")
        single = x0.ndim == 1
        if (single and x0.shape != (d,)) or (not single and (x0.ndim != 2 or x0.shape[1] != d)):
            raise ValueError(f"x0 must have shape ({d},) or (m, {d}), got {x0.shape}")
        X = x0[None] if single else x0
        dt = check_positive(dt, "dt")
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        if (int(n_steps) + 1) * X.size > MAX_ROLLOUT_VALUES:
            raise ValueError(f"n_steps={n_steps} is too large: the paths of {X.shape[0]} start point(s) would hold "
                             f"{(int(n_steps) + 1) * X.size:.3g} values, more than {MAX_ROLLOUT_VALUES:.3g}")
        method = self.rollout_method if method is None else method
        if not isinstance(method, str) or method not in STEP_RULES:
            raise ValueError(f"method must be one of {sorted(STEP_RULES)}, got {method!r}")
        tol = check_positive(tol, "tol", strict=False)
        field = self._field(**predict_params)
        path = [X]
        for _ in range(int(n_steps)):
            if tol > 0 and np.all(np.linalg.norm(X - target, axis=1) <= tol):
                break
            X = self._step(X, dt, method, field)
            if not np.isfinite(X).all():
                raise ValueError(f"the rollout left the representable range (NaN or inf) after {len(path)} "
                                 f"step(s) of dt={dt!r}: the step is too large for the field (or the field diverges)")
            path.append(X)
        out = np.stack(path, axis=1)
        return out[0] if single else out
