"""Time-varying affine feedback policies u_t = K_t x_t + k_t, the controllers a PMP plans.

:class:`LinearFeedbackPolicy` is the policy of one plan (:meth:`probmp.pmp.PlanningMovementPrimitive.policy`),
vectorised over episodes and saveable with :mod:`probmp.io`; :class:`BatchedFeedbackPolicy`
stacks the policies of a policy-search population so that all candidates run in one
vectorised loop.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from . import io
from .validation import MAX_ELEMENTS, check_array, check_int, check_output, check_positive, check_random_state

__all__ = ["LinearFeedbackPolicy", "BatchedFeedbackPolicy", "check_control_limits"]


def check_control_limits(control_limits, m):
    """``control_limits`` as a positive (m,) array, or None.

    Parameters
    ----------
    control_limits : None, float or array_like (m,)
    m : int
        Control dimension.

    Returns
    -------
    array (m,) or None
    """
    if control_limits is None:
        return None
    lim = check_array(control_limits, "control_limits", positive=True)
    if lim.ndim > 1 or lim.size not in (1, m):
        raise ValueError(f"control_limits must be a scalar or have shape ({m},), got shape {lim.shape}")
    return np.broadcast_to(lim, (m,)).astype(float)


@io.register
class LinearFeedbackPolicy(BaseEstimator):
    """Time-varying affine feedback u_t = K_t x_t + k_t, vectorised over episodes.

    A model with saved state but nothing to fit: the constructor stores its arguments
    unchanged (the same objects, so ``get_params`` and ``sklearn.base.clone`` work) and
    checks them — NaN or inf gains or offsets, a wrong shape, a ``dt`` that is not > 0 raise
    ``ValueError``/``TypeError`` naming the argument. A parameter replaced later
    (``set_params``) is checked again on first use: the first call, :attr:`horizon` or
    :meth:`to_state`.

    Parameters
    ----------
    gains : array (T, m, n)
    offsets : array (T, m)
    dt : float
        Time step (seconds).
    control_limits : float or array (m,), optional
        Controls are clipped to [−limit, limit].
    """

    def __init__(self, gains, offsets, dt, control_limits=None):
        self.gains = gains
        self.offsets = offsets
        self.dt = dt
        self.control_limits = control_limits
        self._checked()

    def _checked(self):
        """(gains, offsets, dt, limits, Kᵀ) validated, recomputed when a parameter is replaced."""
        params = (self.gains, self.offsets, self.dt, self.control_limits)
        cache = self.__dict__.get("_checked_cache")
        if cache is None or any(a is not b for a, b in zip(cache[0], params)):
            K = check_array(self.gains, "gains", ndim=3)
            T, m, n = K.shape
            k = check_array(self.offsets, "offsets", shape=(T, m))
            dt = check_positive(self.dt, "dt")
            lim = check_control_limits(self.control_limits, m)
            cache = (params, (K, k, dt, lim, np.ascontiguousarray(np.swapaxes(K, 1, 2))))
            self._checked_cache = cache
        return cache[1]

    @property
    def horizon(self) -> int:
        """Number of control steps T."""
        return self._checked()[0].shape[0]

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return self._checked()[0].shape[2]

    @property
    def n_controls(self) -> int:
        """Control dimension m."""
        return self._checked()[0].shape[1]

    def __call__(self, t_index, X):
        """Controls at step ``t_index`` for states X.

        Parameters
        ----------
        t_index : int
            0 ≤ t_index < T.
        X : array (N, n) or (n,)

        Returns
        -------
        array (N, m) or (m,)
        """
        K, k, _, lim, KT = self._checked()
        T, _, n = K.shape
        t_index = check_int(t_index, "t_index", minimum=0, maximum=T - 1)
        X = check_array(X, "X")
        if X.shape[-1:] != (n,) or X.ndim > 2:
            raise ValueError(f"X must have shape (N, {n}) or ({n},), got {X.shape}")
        U = X @ KT[t_index] + k[t_index]
        if lim is not None:
            U = np.clip(U, -lim, lim)
        return U

    def rollout(self, dynamics, x0, n_episodes=1, random_state=None, noise=True):
        """Closed-loop rollouts on a model, vectorised over episodes.

        Parameters
        ----------
        dynamics : model with ``sample(X, U, random_state)`` (and ``predict`` for ``noise=False``)
        x0 : array (n,) or (n_episodes, n)
        n_episodes : int
        random_state : None, int or Generator
        noise : bool
            Sample the process noise (``dynamics.sample``) or use the mean (``predict``).

        Returns
        -------
        states : array (n_episodes, T+1, n)
        controls : array (n_episodes, T, m)
        """
        n_episodes = check_int(n_episodes, "n_episodes", minimum=1,
                               maximum=max(1, MAX_ELEMENTS // ((self.horizon + 1) * (self.n_states + self.n_controls))))
        step = "sample" if noise else "predict"
        if not callable(getattr(dynamics, step, None)):
            raise TypeError(f"dynamics must have a {step}(X, U{', random_state' if noise else ''}) method, got {type(dynamics).__name__}")
        rng = check_random_state(random_state)
        x0 = check_array(x0, "x0")
        X = np.broadcast_to(x0, (n_episodes, self.n_states)).astype(float) if x0.ndim == 1 else x0
        if X.shape != (n_episodes, self.n_states):
            raise ValueError(f"x0 must have shape ({self.n_states},) or ({n_episodes}, {self.n_states}), got {x0.shape}")
        T = self.horizon
        states = np.empty((n_episodes, T + 1, self.n_states))
        controls = np.empty((n_episodes, T, self.n_controls))
        states[:, 0] = X
        for t in range(T):
            U = self(t, X)
            X = dynamics.sample(X, U, rng) if noise else dynamics.predict(X, U)
            X = check_output(X, f"dynamics.{step}", (n_episodes, self.n_states))
            controls[:, t] = U
            states[:, t + 1] = X
        return states, controls

    def to_state(self):
        K, k, dt, lim, _ = self._checked()
        params = {"dt": dt}
        arrays = {"gains": K, "offsets": k}
        if lim is not None:
            arrays["control_limits"] = lim
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        return cls(arrays["gains"], arrays["offsets"], params["dt"], arrays.get("control_limits"))


class BatchedFeedbackPolicy:
    """Time-varying affine feedback of several candidates, each run on ``repeat`` episodes.

    Episode ``i * repeat + j`` uses u_t = K^{(i)}_t x_t + k^{(i)}_t, so that a whole
    policy-search population of PMPs (:class:`LinearFeedbackPolicy` each) is simulated in one
    vectorised loop. A transient simulation helper (not saved, nothing fitted), so its
    constructor checks its arguments.

    Parameters
    ----------
    gains : array_like (n_candidates, T, m, n)
    offsets : array_like (n_candidates, T, m)
    repeat : int
        Episodes per candidate.
    control_limits : float or array_like (m,), optional
        Controls are clipped to [-limit, limit].
    """

    def __init__(self, gains, offsets, repeat=1, control_limits=None):
        self.gains = check_array(gains, "gains", ndim=4)
        c, T, m, n = self.gains.shape
        self.offsets = check_array(offsets, "offsets", shape=(c, T, m))
        self.repeat = check_int(repeat, "repeat", minimum=1)
        self.control_limits = check_control_limits(control_limits, m)
        self._KT = np.ascontiguousarray(np.swapaxes(self.gains, 2, 3))     # (c, T, n, m)

    @classmethod
    def from_policies(cls, policies, repeat=1, control_limits=None):
        """Stack policies that have ``gains`` (T, m, n) and ``offsets`` (T, m).

        Parameters
        ----------
        policies : sequence of LinearFeedbackPolicy (or objects with ``gains`` and ``offsets``)
        repeat : int
        control_limits : float or array_like (m,), optional

        Returns
        -------
        BatchedFeedbackPolicy
        """
        policies = list(policies)
        if not policies:
            raise ValueError("policies must not be empty")
        if not all(hasattr(p, "gains") and hasattr(p, "offsets") for p in policies):
            raise TypeError("policies must have gains and offsets (e.g. LinearFeedbackPolicy)")
        shapes = {(np.shape(p.gains), np.shape(p.offsets)) for p in policies}
        if len(shapes) > 1:
            raise ValueError(f"policies must share one horizon and dimensions, got gains/offsets shapes {sorted(shapes)}")
        return cls(np.stack([p.gains for p in policies]), np.stack([p.offsets for p in policies]),
                   repeat, control_limits)

    @property
    def n_episodes(self) -> int:
        """Number of episodes the policy drives, n_candidates · repeat."""
        return self.gains.shape[0] * self.repeat

    def __call__(self, t_index, X):
        """Controls at step ``t_index``.

        Parameters
        ----------
        t_index : int
            0 ≤ t_index < T.
        X : array (n_episodes, n)

        Returns
        -------
        array (n_episodes, m)
        """
        c, T, m, n = self.gains.shape
        t_index = check_int(t_index, "t_index", minimum=0, maximum=T - 1)
        # states are not checked for finiteness here: a diverging candidate's episodes carry
        # inf/NaN to the task, which gives them an infinite cost (policy search's rule)
        X = check_array(X, "X", finite=False)
        if X.shape != (c * self.repeat, n):
            raise ValueError(f"X must have shape ({c * self.repeat}, {n}), got {X.shape}")
        Xc = X.reshape(c, self.repeat, n)
        U = (Xc @ self._KT[:, t_index] + self.offsets[:, t_index, None, :]).reshape(c * self.repeat, m)
        if self.control_limits is not None:
            U = np.clip(U, -self.control_limits, self.control_limits)
        return U
