"""The stochastic via-point task of the report's Fig. 14 — our reconstruction.

The report (Sec. 3, Fig. 14) and Rückert, Neumann, Toussaint & Maass (Frontiers in
Computational Neuroscience, 2013) describe a point mass under stochastic dynamics that must
pass a via-point at t = 0.3 s and then reach a goal, scored by via-point error + goal error +
control cost; the report gives no other number than the costs of the best policies
(DMP 1286 ± 556, PMP 1173 ± 596 over 1000 trajectories). Every other number below is our
choice, and each one is a parameter.

Dynamics (per dimension, exact zero-order-hold double integrator with step ``dt``)::

    q_{t+1} = q_t + dt q̇_t + ½ dt² (u_t + ε_t)
    q̇_{t+1} = q̇_t + dt (u_t + ε_t),        ε_t ~ N(0, noise_std² I)

i.e. the commanded acceleration u_t is disturbed by white acceleration noise held over each
step; x = [q, q̇] starts at rest at ``start``.

Cost of one episode with T = duration / dt steps and s = via_time / dt::

    c = via_weight ‖q_s − via_position‖² + goal_weight ‖q_T − goal‖²
        + goal_velocity_weight ‖q̇_T‖² + control_cost Σ_t ‖u_t‖² dt

How the defaults were chosen (without looking at which method they favour):
``dt = 0.01`` s and ``duration = 0.5`` s (50 steps, the via-point at step 30) and a unit
movement from 0 through 0.5 to 1 (a via-point close to the straight line, so that both
primitives can represent the mean movement); ``via_weight = goal_weight = 1e4`` (an error of
1 cm costs 1); ``control_cost = 0.5``, the order at which moving the mass costs about as much
effort as a few centimetres of error; then ``noise_std = 150`` so that the optimal expected
cost (about 1270 by the Riccati recursion of the true model) is of the order of the report's
costs. The expected cost of the best time-varying linear feedback (LQG) against that of
the best *constant-gain* PD tracking of the same mean trajectory — the two policy classes
the comparison is about — is 0.88 for these defaults, and it depends on ``control_cost``:
about 0.76 at 0.1, 0.84 at 0.3 and 0.91 at 1.0 (cheaper control lets a time-varying
controller concentrate its corrections where they matter). ``benchmarks/viapoint.py``
reports what the *learned* primitives reach.

This module is the task only — the simulator and its cost. The comparison protocol (the
primitives' parameterisations for policy search, the objectives, the learning pipeline and
its settings) is :mod:`probmp.experiments.viapoint`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_positive, check_random_state

from .episode_checks import check_episodes, check_n_steps, check_rollout, initial_states, policy_output

__all__ = ["ViaPointTask", "ViaPointRollouts"]


@dataclass
class ViaPointRollouts:
    """Episodes of :meth:`ViaPointTask.rollout`.

    Attributes
    ----------
    positions, velocities : ndarray (n_episodes, n_steps + 1, d)
    controls : ndarray (n_episodes, n_steps, d)
        Commanded accelerations u_t (without the noise).
    costs : ndarray (n_episodes,)
    times : ndarray (n_steps + 1,)
    """

    positions: np.ndarray
    velocities: np.ndarray
    controls: np.ndarray
    costs: np.ndarray
    times: np.ndarray

    def __post_init__(self):
        self.positions = check_array(self.positions, "positions", ndim=3)
        self.velocities = check_array(self.velocities, "velocities")
        self.controls = check_array(self.controls, "controls")


class ViaPointTask:
    """Point mass with acceleration control and acceleration noise, via-point and goal.

    See the module docstring for the dynamics, the cost and how the defaults were chosen.

    Parameters
    ----------
    via_time : float
        Time of the via-point in seconds (a multiple of ``dt`` in (0, duration)).
    via_position, goal, start : float or array_like (d,)
        Via-point, goal and start positions; their common length is the dimension d.
    noise_std : float
        Standard deviation of the acceleration noise ε_t (>= 0).
    dt, duration : float
        Step and duration in seconds (``duration`` a multiple of ``dt``).
    control_cost, via_weight, goal_weight, goal_velocity_weight : float
        Cost weights (>= 0).
    """

    def __init__(self, via_time=0.3, via_position=0.5, goal=1.0, start=0.0, noise_std=150.0,
                 dt=0.01, duration=0.5, control_cost=0.5, via_weight=1e4, goal_weight=1e4,
                 goal_velocity_weight=0.0):
        self.via_time = via_time
        self.via_position = via_position
        self.goal = goal
        self.start = start
        self.noise_std = noise_std
        self.dt = dt
        self.duration = duration
        self.control_cost = control_cost
        self.via_weight = via_weight
        self.goal_weight = goal_weight
        self.goal_velocity_weight = goal_velocity_weight
        self._validate()

    # ------------------------------------------------------------------ definition
    def _validate(self):
        dt = check_positive(self.dt, "dt")
        duration = check_positive(self.duration, "duration")
        check_n_steps(duration, dt)
        n = duration / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 2:
            raise ValueError(f"duration must be a multiple (>= 2) of dt, got duration={self.duration!r}, dt={self.dt!r}")
        via = check_positive(self.via_time, "via_time")
        s = via / dt
        if abs(s - round(s)) > 1e-6:
            raise ValueError(f"via_time must be a multiple of dt, got via_time={self.via_time!r}, dt={self.dt!r}")
        if not 0 < round(s) < round(n):
            raise ValueError(f"via_time must lie strictly between 0 and duration={self.duration!r}, got {self.via_time!r}")
        check_positive(self.noise_std, "noise_std", strict=False)
        for name in ("control_cost", "via_weight", "goal_weight", "goal_velocity_weight"):
            check_positive(getattr(self, name), name, strict=False)
        points = [np.atleast_1d(check_array(getattr(self, k), k)) for k in ("via_position", "goal", "start")]
        for k, p in zip(("via_position", "goal", "start"), points):
            if p.ndim != 1:
                raise ValueError(f"{k} must be a number or a 1-D array, got shape {p.shape}")
        d = max(len(p) for p in points)
        for k, p in zip(("via_position", "goal", "start"), points):
            if len(p) not in (1, d):
                raise ValueError(f"{k} has {len(p)} dimensions, the other points {d}")
        self._via, self._goal, self._start = (np.broadcast_to(p, (d,)).astype(float) for p in points)

    @property
    def n_dims(self) -> int:
        """Dimension d of the point mass."""
        return len(self._goal)

    @property
    def state_dim(self) -> int:
        """n = 2 d (positions, then velocities)."""
        return 2 * self.n_dims

    @property
    def n_steps(self) -> int:
        """Number of control steps T."""
        return int(round(self.duration / self.dt))

    @property
    def via_step(self) -> int:
        """Time index s of the via-point."""
        return int(round(self.via_time / self.dt))

    @property
    def times(self) -> np.ndarray:
        """(T + 1,) sample times."""
        return np.arange(self.n_steps + 1) * float(self.dt)

    @property
    def start_point(self) -> np.ndarray:
        """Start position (d,) (``start`` broadcast to the dimension; a fresh array)."""
        return self._start.copy()

    @property
    def via_point(self) -> np.ndarray:
        """Via-point position (d,) (``via_position`` broadcast; a fresh array)."""
        return self._via.copy()

    @property
    def goal_point(self) -> np.ndarray:
        """Goal position (d,) (``goal`` broadcast; a fresh array)."""
        return self._goal.copy()

    def dynamics_matrices(self):
        """The true linear dynamics x_{t+1} = A x_t + B (u_t + ε_t).

        Returns
        -------
        A : ndarray (n, n)
        B : ndarray (n, d)
        noise_cov : ndarray (n, n)
            Covariance of B ε_t (rank d).
        """
        d, dt = self.n_dims, float(self.dt)
        eye = np.eye(d)
        A = np.block([[eye, dt * eye], [np.zeros((d, d)), eye]])
        B = np.vstack([0.5 * dt ** 2 * eye, dt * eye])
        return A, B, float(self.noise_std) ** 2 * B @ B.T

    def initial_state(self, n_episodes=1) -> np.ndarray:
        """States at rest at ``start``.

        Parameters
        ----------
        n_episodes : int

        Returns
        -------
        ndarray (n_episodes, n)
        """
        x = np.zeros((check_episodes(n_episodes, self.state_dim), self.state_dim))
        x[:, :self.n_dims] = self._start
        return x

    # ------------------------------------------------------------------ costs
    def cost_terms(self, positions, velocities, controls) -> dict:
        """The cost's terms per episode.

        Parameters
        ----------
        positions, velocities : array_like (n_episodes, T + 1, d)
        controls : array_like (n_episodes, T, d)

        Returns
        -------
        dict of ndarray (n_episodes,)
            ``via``, ``goal``, ``goal_velocity``, ``control`` and their sum ``total``.
        """
        T, d = self.n_steps, self.n_dims
        P = check_array(positions, "positions", shape=(None, T + 1, d))
        V = check_array(velocities, "velocities", shape=(P.shape[0], T + 1, d))
        U = check_array(controls, "controls", shape=(P.shape[0], T, d))
        terms = {
            "via": float(self.via_weight) * np.sum((P[:, self.via_step] - self._via) ** 2, axis=1),
            "goal": float(self.goal_weight) * np.sum((P[:, T] - self._goal) ** 2, axis=1),
            "goal_velocity": float(self.goal_velocity_weight) * np.sum(V[:, T] ** 2, axis=1),
            "control": float(self.control_cost) * float(self.dt) * np.sum(U ** 2, axis=(1, 2)),
        }
        terms["total"] = terms["via"] + terms["goal"] + terms["goal_velocity"] + terms["control"]
        return terms

    def cost(self, positions, velocities, controls) -> np.ndarray:
        """Total cost per episode; see :meth:`cost_terms`.

        Parameters
        ----------
        positions, velocities : array_like (n_episodes, T + 1, d)
        controls : array_like (n_episodes, T, d)

        Returns
        -------
        ndarray (n_episodes,)
        """
        return self.cost_terms(positions, velocities, controls)["total"]

    # ------------------------------------------------------------------ simulation
    def rollout(self, policy, n_episodes, random_state=None, x0=None) -> ViaPointRollouts:
        """Simulate ``n_episodes`` noisy episodes of ``policy`` at once.

        Parameters
        ----------
        policy : callable
            ``policy(t_index, X) -> U`` with X (n_episodes, n) = [q, q̇], U (n_episodes, d).
        n_episodes : int
        random_state : None, int or numpy.random.Generator
            Source of the acceleration noise.
        x0 : array_like (n,) or (n_episodes, n), optional
            Initial states; default at rest at ``start``.

        Returns
        -------
        ViaPointRollouts
        """
        n_episodes = check_rollout(policy, n_episodes, 2 * (self.n_steps + 1) * self.state_dim)
        rng = check_random_state(random_state)
        n, d, T, dt = self.state_dim, self.n_dims, self.n_steps, float(self.dt)
        x = initial_states(x0, self.initial_state(n_episodes), n_episodes, n)
        X = np.empty((n_episodes, T + 1, n))
        U = np.empty((n_episodes, T, d))
        noise = rng.standard_normal((T, n_episodes, d)) * float(self.noise_std)
        X[:, 0] = x
        for t in range(T):
            u = policy_output(policy, t, x, d)
            a = u + noise[t]
            q, qd = x[:, :d], x[:, d:]
            x = np.concatenate([q + dt * qd + 0.5 * dt ** 2 * a, qd + dt * a], axis=1)
            X[:, t + 1] = x
            U[:, t] = u
        P, V = X[:, :, :d], X[:, :, d:]
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
            costs = np.full(n_episodes, np.inf)
            finite = np.all(np.isfinite(X), axis=(1, 2)) & np.all(np.isfinite(U), axis=(1, 2))
            if finite.any():
                costs[finite] = self.cost(P[finite], V[finite], U[finite])
        else:
            costs = self.cost(P, V, U)
        return ViaPointRollouts(positions=P, velocities=V, controls=U, costs=costs, times=self.times)

    def transitions(self, n_episodes, random_state=None, control_std=None):
        """Exploration data for learning the dynamics: random controls from the start state.

        Parameters
        ----------
        n_episodes : int
        random_state : None, int or numpy.random.Generator
        control_std : float, optional
            Standard deviation of the white exploration controls; default
            ``max(1, 2 noise_std)``, so that the controls' effect stands out of the noise.

        Returns
        -------
        X : ndarray (n_episodes * T, n)
        U : ndarray (n_episodes * T, d)
        Xnext : ndarray (n_episodes * T, n)
        """
        n_episodes = check_episodes(n_episodes, 4 * (self.n_steps + 1) * self.state_dim)
        rng = check_random_state(random_state)
        if control_std is None:
            control_std = max(1.0, 2.0 * float(self.noise_std))
        std = check_positive(control_std, "control_std")
        controls = rng.standard_normal((n_episodes, self.n_steps, self.n_dims)) * std
        out = self.rollout(lambda t, x: controls[:, t], n_episodes, rng)
        S = np.concatenate([out.positions, out.velocities], axis=2)
        return (S[:, :-1].reshape(-1, self.state_dim), out.controls.reshape(-1, self.n_dims),
                S[:, 1:].reshape(-1, self.state_dim))

    def true_dynamics(self):
        """The task's exact dynamics as a model, x' = A x + B u + w, w ~ N(0, W) (:meth:`dynamics_matrices`).

        Returns
        -------
        probmp.dynamics.LinearGaussianDynamics
        """
        from probmp.dynamics import LinearGaussianDynamics

        A, B, W = self.dynamics_matrices()
        return LinearGaussianDynamics.from_matrices(A, B, noise_cov=W)

