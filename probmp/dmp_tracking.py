"""PD tracking of DMP references, and the flat policy-search parameters of that controller.

The baseline of the PMP comparison (Rückert et al. 2013): a :class:`probmp.dmp.DMP`
generates a reference trajectory and a PD controller with feed-forward acceleration
(:class:`TrackingPolicy`) follows it; :class:`DMPTrackingParameters` maps one flat vector
θ = [weights, goal, log kp, log kd] to such controllers, batched over a population.
"""

from __future__ import annotations

import numpy as np

from probmp.dmp import DMP
from probmp.validation import MAX_STEPS, check_array, check_fitted, check_int

__all__ = ["TrackingPolicy", "DMPTrackingParameters"]


class TrackingPolicy:
    """PD tracking of reference trajectories with feed-forward acceleration, batched.

    .. math:: u_t = \\ddot y^{ref}_t + K_p (y^{ref}_t - q_t) + K_d (\\dot y^{ref}_t - \\dot q_t)

    The state is ``X = [q, q̇]`` (positions first), as in the tasks of :mod:`probmp.tasks`.

    Parameters
    ----------
    Y, Yd : array_like (n_steps, d) or (n_episodes, n_steps, d)
        Reference positions and velocities at the control steps.
    Ydd : array_like, same shape, optional
        Feed-forward accelerations; ``None`` gives a pure PD controller.
    kp, kd : float or array_like (d,) or (n_episodes, d)
        Position and velocity gains.
    """

    def __init__(self, Y, Yd, Ydd=None, kp=1.0, kd=1.0):
        self.Y = check_array(Y, "Y")
        if self.Y.ndim not in (2, 3):
            raise ValueError(f"Y must have shape (n_steps, d) or (n_episodes, n_steps, d), got {self.Y.shape}")
        self.Yd = check_array(Yd, "Yd", shape=self.Y.shape)
        self.Ydd = None if Ydd is None else check_array(Ydd, "Ydd", shape=self.Y.shape)
        d = self.Y.shape[-1]
        lead = self.Y.shape[:-2]
        gains = []
        for name, k in (("kp", kp), ("kd", kd)):
            g = check_array(k, name)
            if np.any(g < 0):
                raise ValueError(f"{name} must be >= 0, got {k!r}")
            try:
                gains.append(np.broadcast_to(g, lead + (d,)) if lead else g)
            except ValueError as exc:
                raise ValueError(f"{name} must be a scalar, (d,) or (n_episodes, d) with d = {d}, got shape {g.shape}") from exc
        self.kp, self.kd = gains

    @property
    def n_steps(self) -> int:
        """Number of control steps of the reference."""
        return self.Y.shape[-2]

    def __call__(self, t_index, X):
        """Controls for all episodes at step ``t_index``.

        Parameters
        ----------
        t_index : int
        X : ndarray (n_episodes, 2 d)

        Returns
        -------
        U : ndarray (n_episodes, d)
        """
        d = self.Y.shape[-1]
        t_index = check_int(t_index, "t_index", minimum=0, maximum=self.n_steps - 1)
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2 * d:
            raise ValueError(f"X must have shape (n_episodes, {2 * d}), got {X.shape}")
        q, qd = X[:, :d], X[:, d:2 * d]
        y, yd = self.Y[..., t_index, :], self.Yd[..., t_index, :]
        u = self.kp * (y - q) + self.kd * (yd - qd)
        if self.Ydd is not None:
            u = u + self.Ydd[..., t_index, :]
        return u


class DMPTrackingParameters:
    """Flat policy-search parameters of a DMP driving a PD tracking controller.

    ``theta = [weights (d * n_w), goal (d), log kp (d), log kd (d)]``: the DMP generates
    the reference (and its acceleration as feed-forward term), the PD gains are learned
    with it (as in the comparison of Rückert et al. 2013); gains enter through their
    logarithm so that they stay positive.

    Parameters
    ----------
    dmp : DMP
        Template with ``y0_``, ``execution_time_``, ``dt`` and the basis configuration.
    n_steps : int
        Number of control steps; the reference is sampled at ``k * dmp.dt``, k < n_steps.
    feedforward : bool
        Add the reference acceleration to the PD command.
    """

    def __init__(self, dmp, n_steps, feedforward=True):
        if not isinstance(dmp, DMP):
            raise TypeError(f"dmp must be a DMP, got {type(dmp).__name__}")
        check_fitted(dmp, "weights_")
        n_steps = check_int(n_steps, "n_steps", minimum=1, maximum=MAX_STEPS)
        if not isinstance(feedforward, (bool, np.bool_)):
            raise TypeError(f"feedforward must be a bool, got {type(feedforward).__name__}")
        self.dmp = dmp
        self.n_steps = int(n_steps)
        self.feedforward = bool(feedforward)

    @property
    def n_params(self) -> int:
        """Length of ``theta``: d · n_w weights, d goal entries, d log kp, d log kd."""
        d, n_w = self.dmp.n_dims, self.dmp.n_weights_per_dim
        return d * n_w + 3 * d

    def param_names(self) -> list[str]:
        """Names of the entries of ``theta`` (list of str)."""
        d, n_w = self.dmp.n_dims, self.dmp.n_weights_per_dim
        names = [f"w[{i},{j}]" for i in range(d) for j in range(n_w)]
        names += [f"goal[{i}]" for i in range(d)] + [f"log_kp[{i}]" for i in range(d)]
        return names + [f"log_kd[{i}]" for i in range(d)]

    def pack(self, weights, goal, kp, kd) -> np.ndarray:
        """The flat parameter vector of given weights, goal and gains.

        Parameters
        ----------
        weights : array_like (d, n_w)
        goal, kp, kd : float or array_like (d,)
            Goal position and positive PD gains (scalars broadcast).

        Returns
        -------
        theta : ndarray (n_params,)
        """
        d = self.dmp.n_dims
        w = check_array(weights, "weights", shape=(d, self.dmp.n_weights_per_dim))
        vectors = []
        for name, v in (("goal", goal), ("kp", kp), ("kd", kd)):
            a = check_array(v, name)
            if a.shape not in ((), (1,), (d,)):
                raise ValueError(f"{name} must be a scalar or have shape ({d},), got shape {a.shape}")
            vectors.append(np.broadcast_to(a, (d,)))
        g, kp, kd = vectors
        if np.any(kp <= 0) or np.any(kd <= 0):
            raise ValueError("kp and kd must be > 0")
        return np.concatenate([w.ravel(), g, np.log(kp), np.log(kd)])

    def unpack(self, thetas):
        """Split flat parameter vectors into their parts.

        Parameters
        ----------
        thetas : array_like (k, n_params) or (n_params,)

        Returns
        -------
        weights : ndarray (k, d, n_w)
        goal, kp, kd : ndarray (k, d)
        """
        d, n_w = self.dmp.n_dims, self.dmp.n_weights_per_dim
        th = check_array(thetas, "thetas")
        th = th[None] if th.ndim == 1 else th
        if th.ndim != 2 or th.shape[1] != self.n_params:
            raise ValueError(f"thetas must have shape (k, {self.n_params}), got {np.shape(thetas)}")
        w = th[:, :d * n_w].reshape(-1, d, n_w)
        g = th[:, d * n_w:d * n_w + d]
        kp = np.exp(th[:, d * n_w + d:d * n_w + 2 * d])
        kd = np.exp(th[:, d * n_w + 2 * d:])
        return w, g, kp, kd

    def references(self, thetas):
        """Reference trajectories of k candidates.

        The feed-forward acceleration is the mean acceleration of the DMP over each step,
        ``(Yd[t + 1] - Yd[t]) / dt``, so that a zero-order-hold plant driven by it alone
        reproduces the reference velocities at the samples.

        Parameters
        ----------
        thetas : array_like (k, n_params) or (n_params,)

        Returns
        -------
        Y, Yd, Ydd : ndarray (k, n_steps, d)
            Positions, velocities and feed-forward accelerations at the control steps.
        """
        w, g, _, _ = self.unpack(thetas)
        _, Y, Yd, _ = self.dmp.rollout(goal=g, weights=w, n_steps=self.n_steps + 1)
        Ydd = np.diff(Yd, axis=1) / float(self.dmp.dt)
        return Y[:, :-1], Yd[:, :-1], Ydd

    def policy(self, thetas, repeat=1) -> TrackingPolicy:
        """One batched controller for k candidates, each repeated ``repeat`` times.

        Episode ``i * repeat + j`` runs candidate ``i``.

        Parameters
        ----------
        thetas : array_like (k, n_params) or (n_params,)
        repeat : int

        Returns
        -------
        TrackingPolicy
            For k · repeat episodes.
        """
        repeat = check_int(repeat, "repeat", minimum=1)
        Y, Yd, Ydd = self.references(thetas)
        _, _, kp, kd = self.unpack(thetas)
        rep = lambda a: np.repeat(a, repeat, axis=0)
        return TrackingPolicy(rep(Y), rep(Yd), rep(Ydd) if self.feedforward else None, rep(kp), rep(kd))
