"""Dynamic balancing: a torque-limited 4-link planar pendulum that is pushed and must stay up.

The balancing task of Rückert, Neumann, Toussaint & Maass (2013) — our reconstruction, with
every number a parameter. A chain of ``n_links`` uniform rods stands on a pinned base joint
("ankle") and is actuated at every joint with saturating torques. Angles are relative joint
angles q (q = 0 upright); the absolute angle of link i from the vertical is φ_i = q_1 + … + q_i.

Equations of motion (Lagrange, absolute angles, vectorised over episodes)::

    M(φ) φ̈ + H ∘ sin(φ_i − φ_j) φ̇_j²  − g G ∘ sin φ = L⁻ᵀ τ + Q_push
    M_ij = I_i δ_ij + H_ij cos(φ_i − φ_j),   H_ij = Σ_k m_k a_ki a_kj,   G_i = Σ_k m_k a_ki

with a_kj = l_j (j < k), l_k / 2 (j = k), 0 (j > k), I_i = m_i l_i² / 12, φ = L q (L the lower
triangular matrix of ones) so that the joint torques τ act on φ through L⁻ᵀ. A push is a
horizontal force F on the top of link ``push_link`` during ``push_duration`` seconds from a
random time; its generalised force is Q_push,j = F l_j cos φ_j for the links below that point.
Integration: ``n_substeps`` semi-implicit Euler sub-steps per control step ``dt``; the torque
command is clipped to ± ``torque_limits`` and held over the step.

An episode *falls* when any link leans more than ``fall_angle`` from the vertical; its state is
frozen from then on. An episode that has not fallen but ends leaning more than
``upright_angle`` (a chain toppling slowly) is not *upright* either; benchmarks report both
rates. Cost of an episode::

    c = Σ_t dt (angle_weight ‖φ_t‖² + velocity_weight ‖φ̇_t‖² + torque_weight ‖τ_t / τ_max‖²)
        + fall_penalty · (1 − t_fall / duration)      (if it falls)

Default numbers (our choice): a humanoid-like chain — shank, thigh, trunk, arm — with
lengths (0.5, 0.5, 0.6, 0.5) m, masses (8, 16, 40, 8) kg and torque limits
(70, 500, 500, 250) N m (a weak ankle: a foot can resist only a limited moment); pushes on
the shoulder (top of the trunk) of 0.1 s with a force uniform in ``push_range`` and a random
sign, at a time uniform in ``push_time_range``; learning sees pushes of 10–40 N.

This module is the task only — the simulator and its cost. The comparison of a PMP and a DMP
on it (their parameterisations for policy search, the objective, the learning pipeline, the
push sweep and its settings) is :mod:`probmp.experiments.balancing`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import MAX_STEPS, check_array, check_int, check_positive, check_random_state

from .episode_checks import check_episodes, check_n_steps, check_rollout, initial_states, per_episode, policy_output

__all__ = ["BalancingTask", "BalancingRollouts"]


@dataclass
class BalancingRollouts:
    """Episodes of :meth:`BalancingTask.rollout`.

    Attributes
    ----------
    states : ndarray (n_episodes, T + 1, 2 n_links)
        [q, q̇] (relative joint angles and velocities).
    torques : ndarray (n_episodes, T, n_links)
        Applied (clipped) torques.
    costs : ndarray (n_episodes,)
    fallen : ndarray (n_episodes,) of bool
    fall_step : ndarray (n_episodes,) of int
        Step (1 .. T) at which the episode fell, -1 where it did not.
    upright : ndarray (n_episodes,) of bool
        Did not fall and ends with every link within ``upright_angle`` of the vertical.
    push_force, push_time : ndarray (n_episodes,)
    times : ndarray (T + 1,)
    """

    states: np.ndarray
    torques: np.ndarray
    costs: np.ndarray
    fallen: np.ndarray
    fall_step: np.ndarray
    upright: np.ndarray
    push_force: np.ndarray
    push_time: np.ndarray
    times: np.ndarray

    def __post_init__(self):
        self.states = check_array(self.states, "states", ndim=3)
        self.torques = check_array(self.torques, "torques")


class BalancingTask:
    """Pushed, torque-limited n-link planar inverted pendulum (see the module docstring).

    Parameters
    ----------
    lengths, masses, torque_limits : array_like (n_links,)
    gravity : float
    dt : float
        Control step in seconds.
    duration : float
        Episode length (a multiple of ``dt``).
    n_substeps : int
        Integration sub-steps per control step.
    push_link : int
        The push acts on the top of this link (0-based).
    push_range : (float, float)
        Range of the push force magnitude in N (uniform, random sign).
    push_time_range : (float, float)
        Range of the push onset in seconds.
    push_duration : float
    fall_angle : float
        Largest lean of any link from the vertical (rad) before the episode counts as fallen.
    upright_angle : float
        An episode that did not fall counts as *upright* if at the end every link is within
        this angle of the vertical (a slowly toppling chain has not fallen yet, but is not up).
    angle_weight, velocity_weight, torque_weight, fall_penalty : float
        Cost weights.
    """

    def __init__(self, lengths=(0.5, 0.5, 0.6, 0.5), masses=(8.0, 16.0, 40.0, 8.0),
                 torque_limits=(70.0, 500.0, 500.0, 250.0), gravity=9.81, dt=0.01, duration=2.0,
                 n_substeps=5, push_link=2, push_range=(10.0, 40.0), push_time_range=(0.2, 0.6),
                 push_duration=0.1, fall_angle=0.8, upright_angle=0.1, angle_weight=100.0, velocity_weight=1.0,
                 torque_weight=1.0, fall_penalty=1000.0):
        self.lengths = lengths
        self.masses = masses
        self.torque_limits = torque_limits
        self.gravity = gravity
        self.dt = dt
        self.duration = duration
        self.n_substeps = n_substeps
        self.push_link = push_link
        self.push_range = push_range
        self.push_time_range = push_time_range
        self.push_duration = push_duration
        self.fall_angle = fall_angle
        self.upright_angle = upright_angle
        self.angle_weight = angle_weight
        self.velocity_weight = velocity_weight
        self.torque_weight = torque_weight
        self.fall_penalty = fall_penalty
        self._validate()

    # ------------------------------------------------------------------ definition
    def _validate(self):
        self._l = check_array(self.lengths, "lengths", ndim=1, positive=True)
        k = len(self._l)
        self._m = check_array(self.masses, "masses", shape=(k,), positive=True)
        self._tau_max = check_array(self.torque_limits, "torque_limits", shape=(k,), positive=True)
        check_positive(self.gravity, "gravity", strict=False)
        dt = check_positive(self.dt, "dt")
        check_n_steps(check_positive(self.duration, "duration"), dt)
        n = check_positive(self.duration, "duration") / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ValueError(f"duration must be a multiple of dt, got duration={self.duration!r}, dt={self.dt!r}")
        check_int(self.n_substeps, "n_substeps", minimum=1)
        check_int(self.push_link, "push_link", minimum=0, maximum=k - 1)
        for name in ("push_range", "push_time_range"):
            r = check_array(getattr(self, name), name, shape=(2,))
            if r[0] < 0 or r[1] < r[0]:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got {tuple(r)}")
        check_positive(self.push_duration, "push_duration", strict=False)
        check_positive(self.fall_angle, "fall_angle")
        check_positive(self.upright_angle, "upright_angle")
        for name in ("angle_weight", "velocity_weight", "torque_weight", "fall_penalty"):
            check_positive(getattr(self, name), name, strict=False)
        # constant parts of the equations of motion
        a = np.zeros((k, k))
        for i in range(k):
            a[i, :i] = self._l[:i]
            a[i, i] = 0.5 * self._l[i]
        self._H = np.einsum("k,ki,kj->ij", self._m, a, a)
        self._G = self._m @ a
        self._I = self._m * self._l ** 2 / 12.0
        self._L = np.tril(np.ones((k, k)))
        self._Linv_T = np.linalg.inv(self._L).T
        self._lever = np.zeros(k)                   # lever arms of the push on the absolute angles
        self._lever[:self.push_link + 1] = self._l[:self.push_link + 1]

    @property
    def n_links(self) -> int:
        """Number of links (and actuated joints)."""
        return len(self._l)

    @property
    def state_dim(self) -> int:
        """n = 2 n_links: joint angles, then joint velocities."""
        return 2 * self.n_links

    @property
    def n_steps(self) -> int:
        """Number of control steps T of an episode."""
        return int(round(self.duration / self.dt))

    @property
    def times(self) -> np.ndarray:
        """(T + 1,) sample times in seconds."""
        return np.arange(self.n_steps + 1) * float(self.dt)

    @property
    def max_torques(self) -> np.ndarray:
        """Torque limits τ_max (n_links,) in N m (``torque_limits`` as an array; a fresh copy)."""
        return self._tau_max.copy()

    def link_angles(self, states):
        """Absolute angles of the links from the vertical, φ_i = q_1 + … + q_i.

        Parameters
        ----------
        states : array_like (..., n)
            States [q, q̇].

        Returns
        -------
        ndarray (..., n_links)
        """
        S = check_array(states, "states")
        if S.ndim == 0 or S.shape[-1] != self.state_dim:
            raise ValueError(f"states must have shape (..., {self.state_dim}), got {S.shape}")
        return S[..., :self.n_links] @ self._L.T

    # ------------------------------------------------------------------ dynamics
    def accelerations(self, q, qd, tau, push_force=0.0):
        """Joint accelerations q̈ of the chain.

        Parameters
        ----------
        q, qd : ndarray (n_episodes, n_links)
        tau : ndarray (n_episodes, n_links)
            Joint torques (not clipped here).
        push_force : float or ndarray (n_episodes,)
            Horizontal force on the top of link ``push_link`` in N.

        Returns
        -------
        qdd : ndarray (n_episodes, n_links)
        """
        k = self.n_links
        q = check_array(q, "q", shape=(None, k))
        qd = check_array(qd, "qd", shape=(len(q), k))
        tau = check_array(tau, "tau", shape=(len(q), k))
        return self._accelerations(q, qd, tau, per_episode(push_force, "push_force", len(q)))

    def _accelerations(self, q, qd, tau, push_force):
        """:meth:`accelerations` on checked input."""
        phi = q @ self._L.T
        phid = qd @ self._L.T
        diff = phi[:, :, None] - phi[:, None, :]
        M = self._H * np.cos(diff) + np.diag(self._I)
        rhs = tau @ self._Linv_T.T - np.einsum("ij,eij,ej->ei", self._H, np.sin(diff), phid ** 2)
        rhs = rhs + float(self.gravity) * self._G * np.sin(phi)
        F = np.broadcast_to(np.asarray(push_force, dtype=float), (len(q),))
        rhs = rhs + F[:, None] * self._lever * np.cos(phi)
        phidd = np.linalg.solve(M, rhs[:, :, None])[:, :, 0]
        return phidd @ self._Linv_T

    def step(self, x, tau, push_force=0.0):
        """One control step with the torques clipped to the limits and held.

        Parameters
        ----------
        x : array_like (n_episodes, n)
            States [q, q̇].
        tau : array_like (n_episodes, n_links)
            Commanded joint torques.
        push_force : float or array_like (n_episodes,)
            Horizontal push on the top of link ``push_link`` (N), held over the step.

        Returns
        -------
        x_next : ndarray (n_episodes, n)
        """
        x = check_array(x, "x", shape=(None, self.state_dim))
        tau = check_array(tau, "tau", shape=(len(x), self.n_links))
        return self._step(x, tau, per_episode(push_force, "push_force", len(x)))

    def _step(self, x, tau, push_force=0.0):
        """:meth:`step` on checked input."""
        k = self.n_links
        tau = np.clip(tau, -self._tau_max, self._tau_max)
        q, qd = x[:, :k].copy(), x[:, k:].copy()
        h = float(self.dt) / int(self.n_substeps)
        for _ in range(int(self.n_substeps)):
            qd += h * self._accelerations(q, qd, tau, push_force)
            q += h * qd
        return np.concatenate([q, qd], axis=1)

    def energy(self, x):
        """Total mechanical energy of states, for checks.

        Parameters
        ----------
        x : array_like (n_episodes, n)

        Returns
        -------
        ndarray (n_episodes,)
        """
        x = check_array(x, "x", shape=(None, self.state_dim))
        k = self.n_links
        phi = x[:, :k] @ self._L.T
        phid = x[:, k:] @ self._L.T
        M = self._H * np.cos(phi[:, :, None] - phi[:, None, :]) + np.diag(self._I)
        kinetic = 0.5 * np.einsum("ei,eij,ej->e", phid, M, phid)
        return kinetic + float(self.gravity) * np.cos(phi) @ self._G

    def sample_pushes(self, n_episodes, random_state=None, push_range=None):
        """Random pushes: magnitudes uniform in ``push_range``, random signs, onsets uniform in ``push_time_range``.

        Parameters
        ----------
        n_episodes : int
        random_state : None, int or numpy.random.Generator
        push_range : (float, float), optional
            Magnitude range in N; the task's ``push_range`` by default.

        Returns
        -------
        force : ndarray (n_episodes,)
            Signed push forces in N.
        onset : ndarray (n_episodes,)
            Push onsets in seconds.
        """
        n_episodes = check_episodes(n_episodes, 2)
        rng = check_random_state(random_state)
        lo, hi = check_array(self.push_range if push_range is None else push_range, "push_range", shape=(2,))
        if lo < 0 or hi < lo:
            raise ValueError(f"push_range must be (low, high) with 0 <= low <= high, got {(lo, hi)}")
        t_lo, t_hi = np.asarray(self.push_time_range, dtype=float)
        force = rng.uniform(lo, hi, n_episodes) * rng.choice([-1.0, 1.0], n_episodes)
        return force, rng.uniform(t_lo, t_hi, n_episodes)

    # ------------------------------------------------------------------ episodes
    def rollout(self, policy, n_episodes, random_state=None, push_force=None, push_time=None,
                x0=None) -> BalancingRollouts:
        """Simulate pushed episodes of ``policy`` at once.

        Parameters
        ----------
        policy : callable
            ``policy(t_index, X) -> torques`` with X (n_episodes, n), torques (n_episodes, n_links).
        n_episodes : int
        random_state : None, int or numpy.random.Generator
            Draws the pushes that are not given.
        push_force, push_time : array_like (n_episodes,), optional
            Signed push forces (N) and onsets (s); default :meth:`sample_pushes`.
        x0 : array_like (n,) or (n_episodes, n), optional
            Initial states (default upright at rest).

        Returns
        -------
        BalancingRollouts
        """
        n_episodes = check_rollout(policy, n_episodes, 2 * (self.n_steps + 1) * self.state_dim)
        rng = check_random_state(random_state)
        F, t_push = self.sample_pushes(n_episodes, rng)
        if push_force is not None:
            F = per_episode(push_force, "push_force", n_episodes)
        if push_time is not None:
            t_push = per_episode(push_time, "push_time", n_episodes)
        n, k, T, dt = self.state_dim, self.n_links, self.n_steps, float(self.dt)
        x = initial_states(x0, np.zeros((n_episodes, n)), n_episodes, n)
        X = np.empty((n_episodes, T + 1, n))
        TAU = np.zeros((n_episodes, T, k))
        X[:, 0] = x
        alive = np.ones(n_episodes, dtype=bool)
        fall_step = np.full(n_episodes, -1)
        times = self.times
        for t in range(T):
            u = policy_output(policy, t, x, k)
            u = np.where(np.isfinite(u), u, 0.0)
            tau = np.clip(u, -self._tau_max, self._tau_max)
            mid = times[t] + 0.5 * dt
            force = np.where((mid >= t_push) & (mid < t_push + float(self.push_duration)), F, 0.0)
            x_new = x.copy()
            if alive.any():
                x_new[alive] = self._step(x[alive], tau[alive], force[alive])
            tau[~alive] = 0.0
            TAU[:, t] = tau
            phi = x_new[:, :k] @ self._L.T
            down = alive & (np.any(np.abs(phi) > float(self.fall_angle), axis=1) | ~np.all(np.isfinite(x_new), axis=1))
            fall_step[down] = t + 1
            x_new[down] = np.where(np.isfinite(x_new[down]), x_new[down], x[down])
            alive &= ~down
            x = x_new
            X[:, t + 1] = x
        costs = self.cost(X, TAU, fall_step)
        lean = np.abs(X[:, T, :k] @ self._L.T).max(axis=1)
        upright = (fall_step < 0) & (lean <= float(self.upright_angle))
        return BalancingRollouts(states=X, torques=TAU, costs=costs, fallen=fall_step >= 0, fall_step=fall_step,
                                 upright=upright,
                                 push_force=F, push_time=t_push, times=times)

    def cost(self, states, torques, fall_step):
        """Episode costs (n_episodes,); see the module docstring.

        Parameters
        ----------
        states : array_like (n_episodes, T + 1, n)
        torques : array_like (n_episodes, T, n_links)
        fall_step : array_like (n_episodes,)
            Step of the fall (1 .. T; -1 for none); the running cost stops there.
        """
        k, T, dt = self.n_links, self.n_steps, float(self.dt)
        S = check_array(states, "states", shape=(None, T + 1, self.state_dim))
        U = check_array(torques, "torques", shape=(S.shape[0], T, k))
        fs = np.asarray(fall_step)
        if fs.shape != (S.shape[0],):
            raise ValueError(f"fall_step must have shape ({S.shape[0]},), got {fs.shape}")
        if not np.issubdtype(fs.dtype, np.integer) or np.any((fs != -1) & ((fs < 1) | (fs > T))):
            raise ValueError(f"fall_step must hold integer steps in 1..{T} or -1 (no fall), got {fall_step!r}")
        phi = S[:, 1:, :k] @ self._L.T
        phid = S[:, 1:, k:] @ self._L.T
        running = (float(self.angle_weight) * np.sum(phi ** 2, axis=2)
                   + float(self.velocity_weight) * np.sum(phid ** 2, axis=2)
                   + float(self.torque_weight) * np.sum((U / self._tau_max) ** 2, axis=2))
        fell = fs >= 0
        fs = np.where(fell, fs, T)
        mask = np.arange(T)[None, :] < fs[:, None]
        return dt * np.sum(running * mask, axis=1) + float(self.fall_penalty) * fell * (1.0 - fs / T)

    def transitions(self, n_episodes, n_steps=1, random_state=None, state_std=0.01, torque_std=None):
        """Exploration transitions near upright for learning the dynamics.

        Episodes start at random small perturbations of upright and apply white random
        torques for ``n_steps`` steps (no push); transitions after a fall are dropped.

        Parameters
        ----------
        n_episodes, n_steps : int
        random_state : None, int or numpy.random.Generator
        state_std : float
            Standard deviation of the initial joint angles and velocities.
        torque_std : array_like (n_links,), optional
            Default: 1/40 of the torque limits.

        The defaults (one-step rollouts from states spread by 0.01 rad and rad/s) sample the
        neighbourhood of upright where the linear model is to hold: longer random-torque
        rollouts drift far from upright within a few steps (the light arm link spins up) and
        the least-squares fit then averages over the nonlinearity.

        Returns
        -------
        X : ndarray (N, n)
        U : ndarray (N, n_links)
        Xnext : ndarray (N, n)
        """
        n_steps = check_int(n_steps, "n_steps", minimum=1, maximum=MAX_STEPS)
        n_episodes = check_episodes(n_episodes, 4 * (n_steps + 1) * self.state_dim)
        rng = check_random_state(random_state)
        if torque_std is None:
            std = self._tau_max / 40
        else:
            std = check_array(torque_std, "torque_std")
            if std.shape not in ((), (1,), (self.n_links,)) or np.any(std < 0):
                raise ValueError(f"torque_std must be a non-negative scalar or ({self.n_links},) array, got {torque_std!r}")
            std = np.broadcast_to(std, (self.n_links,))
        x = rng.normal(0.0, check_positive(state_std, "state_std", strict=False), (n_episodes, self.state_dim))
        Xs, Us, Xn = [], [], []
        alive = np.ones(n_episodes, dtype=bool)
        for _ in range(n_steps):
            u = np.clip(rng.normal(0.0, 1.0, (n_episodes, self.n_links)) * std, -self._tau_max, self._tau_max)
            x_new = self._step(x, u)
            phi = x_new[:, :self.n_links] @ self._L.T
            ok = alive & np.all(np.abs(phi) < float(self.fall_angle), axis=1) & np.all(np.isfinite(x_new), axis=1)
            Xs.append(x[ok]), Us.append(u[ok]), Xn.append(x_new[ok])
            alive = ok
            x = np.where(ok[:, None], x_new, x)
        return np.concatenate(Xs), np.concatenate(Us), np.concatenate(Xn)
