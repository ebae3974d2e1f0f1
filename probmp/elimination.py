"""Elimination of a linear-quadratic factor graph, and what it yields: the :class:`Plan`.

:func:`solve` eliminates the gtsam graph of a :class:`probmp.factorgraph.LinearQuadraticProblem`
in the order x_T, u_{T-1}, x_{T-1}, …, u_0, x_0 (:func:`probmp.factorgraph.elimination_ordering`),
the backward Riccati sweep: the conditional of u_t given x_t in the resulting Bayes net,
R u_t + S x_t = d, is the feedback law u_t = K_t x_t + k_t with K_t = −R⁻¹S and k_t = R⁻¹d.
Back-substitution gives the MAP trajectory, and a forward pass through the conditionals
(:func:`posterior_covariances`) the marginal covariances of the graph's posterior.
:func:`riccati` is the readable numpy reference of the same policy (LQG), and
:func:`closed_loop_moments` propagates the state distribution when the policy runs on the
noisy linear(ised) model. The two planners (process noise in the graph or not) are described
in :mod:`probmp.factorgraph`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .factorgraph import LinearQuadraticProblem, elimination_ordering, state_key
from .linalg import broadcast_time, eig_psd
from .validation import MAX_STEPS, check_array, check_int, check_positive

__all__ = ["Plan", "solve", "riccati", "closed_loop_moments", "posterior_covariances"]


class Plan:
    """Result of planning: MAP trajectory, time-varying affine feedback, marginals.

    Attributes
    ----------
    states : array (T+1, n)
        MAP states of the graph (for ``process_noise_in_graph=False``: the noise-free
        closed-loop trajectory from x_0).
    controls : array (T, m)
        MAP controls; ``controls[t] = gains[t] @ states[t] + offsets[t]``.
    gains : array (T, m, n)
        K_t of the feedback law u_t = K_t x_t + k_t.
    offsets : array (T, m)
        k_t.
    covariances : array (T+1, n, n)
        Marginal covariances of x_t in the graph's posterior (computed on first access).
    problem : LinearQuadraticProblem
        The (local) linear-quadratic problem that was solved.
    bayes_net : gtsam.GaussianBayesNet
        The eliminated graph (conditionals x_T | x_{T-1}, u_{T-1}; u_{T-1} | x_{T-1}; …; x_0).
    process_noise_in_graph : bool
    n_iter : int
        Iterations of the iterative planner (1 for a linear problem).
    converged : bool
    cost_history : list of float
        Cost after each accepted iteration (iterative planner only).
    control_covariances : array (T, m, m)
        Covariances of p(u_t | x_t) in the graph's posterior (computed on first access).
    energy_scale : float
        s, the factor of the graph's energy over the cost (see
        :meth:`probmp.factorgraph.LinearQuadraticProblem.build_graph`); the posterior
        covariances are divided by it.
    control_map : array (T, m, m) or (m, m), or None
        Linv with u_t = Linv_t ũ_t, the map from the graph's whitened controls ũ to u.

    Parameters
    ----------
    states, controls, gains, offsets, problem, bayes_net, process_noise_in_graph, n_iter, converged, cost_history :
        The attributes above (shapes checked).
    energy_scale, control_map :
        The attributes above.
    """

    def __init__(self, states, controls, gains, offsets, problem=None, bayes_net=None,
                 process_noise_in_graph=False, n_iter=1, converged=True, cost_history=None,
                 energy_scale=1.0, control_map=None):
        K = check_array(gains, "gains", ndim=3)
        T, m, n = K.shape
        self.states = check_array(states, "states", shape=(T + 1, n))
        self.controls = check_array(controls, "controls", shape=(T, m))
        self.gains = K
        self.offsets = check_array(offsets, "offsets", shape=(T, m))
        self.problem = problem
        self.bayes_net = bayes_net
        self.process_noise_in_graph = process_noise_in_graph
        self.n_iter = n_iter
        self.converged = converged
        self.cost_history = [] if cost_history is None else list(cost_history)
        self.energy_scale = check_positive(energy_scale, "energy_scale")   # the graph's energy is s × the cost
        self.control_map = None if control_map is None else check_array(control_map, "control_map")

    @property
    def horizon(self) -> int:
        """Number of control steps T."""
        return self.gains.shape[0]

    @cached_property
    def covariances(self) -> np.ndarray:
        """Marginal covariances (T+1, n, n) of x_t in the graph's posterior.

        Computed by a forward pass through the Bayes-net conditionals (ancestral order
        x_0, u_0, x_1, …; zero-sigma rows of constrained conditionals add no noise). The
        posterior is the Gaussian ∝ prior(x_0) · exp(−cost) [· dynamics noise factors]: with
        ``process_noise_in_graph=False`` it spreads only through the controls, pushed through
        the deterministic dynamics. (``gtsam.Marginals`` accepts a linear graph too, but its
        marginals are wrong when the graph holds constrained factors — measured 0.1 off on a
        T = 8 problem with a fixed x_0 — so they are not used.) For the state distribution when
        the policy runs on the noisy system see :meth:`closed_loop`.
        """
        if self.bayes_net is None:
            raise ValueError("this plan holds no Bayes net")
        cov = posterior_covariances(self.bayes_net, self.horizon, self.states.shape[1], self.controls.shape[1])
        return cov * self.energy_scale

    @cached_property
    def control_covariances(self) -> np.ndarray:
        """Covariances (T, m, m) of the Bayes-net conditionals p(u_t | x_t).

        The feedback law is the mean of p(u_t | x_t); this is its spread in the graph's
        posterior (a stochastic policy, e.g. for exploration).
        """
        if self.bayes_net is None:
            raise ValueError("this plan holds no Bayes net")
        T, m = self.controls.shape
        N = self.bayes_net.size()
        out = np.empty((T, m, m))
        for t in range(T):
            out[t] = _conditional_noise(self.bayes_net.at(N - 2 - 2 * t))[1]
        if self.control_map is not None:
            out = self.control_map @ out @ np.swapaxes(self.control_map, -1, -2)
        return out * self.energy_scale

    def closed_loop(self, x0_cov=None, noise_cov=None, x0=None):
        """Moments of x_t when the feedback policy runs on the linear(ised) model with noise.

        Parameters
        ----------
        x0_cov : array (n, n), optional
            Covariance of x_0 (zero by default).
        noise_cov : array (n, n) or (T, n, n), optional
            Process noise; the problem's by default.
        x0 : array (n,), optional
            Mean of x_0; ``states[0]`` by default.

        Returns
        -------
        means : array (T+1, n)
        covariances : array (T+1, n, n)
        """
        if self.problem is None:
            raise ValueError("this plan holds no linear problem")
        p = self.problem
        return closed_loop_moments(p.A, p.B, p.a, p.noise_cov if noise_cov is None else noise_cov, self.gains, self.offsets,
                                   self.states[0] if x0 is None else x0, x0_cov)


def closed_loop_moments(A, B, a, noise_cov, gains, offsets, x0, x0_cov=None):
    """Mean and covariance of x_{t+1} = (A_t + B_t K_t) x_t + B_t k_t + a_t + w_t.

    Parameters
    ----------
    A : array (T, n, n) or (n, n)
    B : array (T, n, m) or (n, m)
    a : array (T, n) or (n,)
    noise_cov : array (T, n, n) or (n, n)
        Covariance of w_t (PSD).
    gains : array (T, m, n)
        K_t.
    offsets : array (T, m)
        k_t.
    x0 : array (n,)
        Mean of x_0.
    x0_cov : array (n, n), optional
        Covariance of x_0 (PSD; zero by default).

    Returns
    -------
    means : array (T+1, n)
    covariances : array (T+1, n, n)
    """
    K = check_array(gains, "gains", ndim=3)
    T, m, n = K.shape
    A = broadcast_time(A, "A", T, (n, n))[0]
    B = broadcast_time(B, "B", T, (n, m))[0]
    a = broadcast_time(a, "a", T, (n,))[0]
    noise_cov = broadcast_time(noise_cov, "noise_cov", T, (n, n))[0]
    eig_psd(noise_cov, "noise_cov")
    offsets = check_array(offsets, "offsets", shape=(T, m))
    x0 = check_array(x0, "x0", shape=(n,))
    if x0_cov is not None:
        x0_cov = check_array(x0_cov, "x0_cov", shape=(n, n))
        eig_psd(x0_cov, "x0_cov")
    F = A + B @ K
    f = np.einsum("tij,tj->ti", B, offsets) + a
    mu = np.empty((T + 1, n))
    S = np.empty((T + 1, n, n))
    mu[0] = x0
    S[0] = 0.0 if x0_cov is None else x0_cov
    for t in range(T):
        mu[t + 1] = F[t] @ mu[t] + f[t]
        S[t + 1] = F[t] @ S[t] @ F[t].T + noise_cov[t]
    return mu, S


def _conditional_noise(c):
    """R⁻¹ and the covariance R⁻¹ diag(σ²) R⁻ᵀ of a Gaussian conditional R z + S p = d + σ ε."""
    model = c.get_model()
    sig = np.ones(c.rows()) if model is None else np.asarray(model.sigmas()).ravel()
    Rinv = np.linalg.inv(c.R())
    return Rinv, Rinv @ (sig[:, None] ** 2 * Rinv.T)


def posterior_covariances(bn, T, n, m):
    """Marginal covariances of x_t by a forward pass over the conditionals (x_0, u_0, x_1, …).

    Parameters
    ----------
    bn : gtsam.GaussianBayesNet
        The eliminated graph of a horizon-T problem (see :func:`solve`).
    T, n, m : int
        Horizon, state and control dimensions.

    Returns
    -------
    array (T+1, n, n)
        In the graph's energy units (:attr:`Plan.covariances` multiplies by the energy scale).
    """
    T = check_int(T, "T", minimum=1, maximum=MAX_STEPS)
    n = check_int(n, "n", minimum=1)
    m = check_int(m, "m", minimum=1)
    if not callable(getattr(bn, "size", None)) or not callable(getattr(bn, "at", None)):
        raise TypeError(f"bn must be a gtsam.GaussianBayesNet, got {type(bn).__name__}")
    N = bn.size()
    if N != 2 * T + 1:
        raise ValueError(f"bn must hold the 2 T + 1 = {2 * T + 1} conditionals of a horizon-{T} problem, got {N}")
    out = np.empty((T + 1, n, n))
    noise = _conditional_noise
    cov_x = noise(bn.at(N - 1))[1]        # p(x_0)
    out[0] = cov_x
    for t in range(T):
        cu = bn.at(N - 2 - 2 * t)        # p(u_t | x_t)
        Rinv, Nu = noise(cu)
        G = -Rinv @ cu.S()
        Cux = G @ cov_x
        joint = np.block([[cov_x, Cux.T], [Cux, G @ Cux.T + Nu]])
        cx = bn.at(N - 3 - 2 * t)        # p(x_{t+1} | x_t, u_t)
        Rinv, Nx = noise(cx)
        keys = list(cx.keys())[1:]
        S = cx.S()
        H = np.empty((n, n + m))
        col = 0
        xt = state_key(t)
        for key in keys:
            width = n if key == xt else m
            dst = slice(0, n) if key == xt else slice(n, n + m)
            H[:, dst] = S[:, col:col + width]
            col += width
        H = -Rinv @ H
        cov_x = H @ joint @ H.T + Nx
        cov_x = 0.5 * (cov_x + cov_x.T)
        out[t + 1] = cov_x
    return out


def solve(problem: LinearQuadraticProblem, process_noise_in_graph: bool = False) -> Plan:
    """Build the factor graph, eliminate it, and read off the plan.

    Parameters
    ----------
    problem : LinearQuadraticProblem
    process_noise_in_graph : bool
        ``False``: LQG (dynamics as hard constraints, Riccati policy). ``True``: inference
        control (dynamics factors carry the process noise); see the module docstring.

    Returns
    -------
    Plan
    """
    if not isinstance(problem, LinearQuadraticProblem):
        raise TypeError(f"problem must be a LinearQuadraticProblem, got {type(problem).__name__}")
    T, n, m = problem.horizon, problem.n_states, problem.n_controls
    graph, Linv, energy_scale = problem.build(bool(process_noise_in_graph))
    try:
        bn = graph.eliminateSequential(elimination_ordering(T))
    except RuntimeError as exc:
        raise ValueError(f"the planning problem is degenerate and cannot be eliminated ({exc})") from exc
    N = bn.size()
    Rs = np.empty((T, m, m))
    Ss = np.empty((T, m, n))
    ds = np.empty((T, m))
    for t in range(T):
        c = bn.at(N - 2 - 2 * t)
        Rs[t] = c.R()
        Ss[t] = c.S()
        ds[t] = c.d()
    gains = Linv @ -np.linalg.solve(Rs, Ss)                       # u = Linv ũ
    offsets = (Linv @ np.linalg.solve(Rs, ds[..., None]))[..., 0]
    v = bn.optimize().vector().reshape(-1)
    # VectorValues is ordered by key: U(0), …, U(T-1), then X(0), …, X(T) ('u' < 'x')
    ctrl = v[: T * m].reshape(T, m)
    states = v[T * m:].reshape(T + 1, n)
    controls = np.einsum("...ij,...j->...i", Linv, ctrl) if Linv.ndim == 3 else ctrl @ Linv.T
    return Plan(states, controls, gains, offsets, problem=problem, bayes_net=bn,
                process_noise_in_graph=bool(process_noise_in_graph), energy_scale=energy_scale, control_map=Linv)


def riccati(problem: LinearQuadraticProblem):
    """Reference backward Riccati recursion in numpy (LQG, ``process_noise_in_graph=False``).

    Parameters
    ----------
    problem : LinearQuadraticProblem
        With via-points at whole steps (``frac = 0``) and finite precisions.

    Returns
    -------
    gains : array (T, m, n)
    offsets : array (T, m)
    """
    if not isinstance(problem, LinearQuadraticProblem):
        raise TypeError(f"problem must be a LinearQuadraticProblem, got {type(problem).__name__}")
    T, n, m = problem.horizon, problem.n_states, problem.n_controls
    Qs = np.array(problem.Q, dtype=float)
    qs = np.array(problem.q, dtype=float)
    for v in problem.via_points:
        k = v.indices.size
        C = np.zeros((k, n))
        C[np.arange(k), v.indices] = 1.0
        if v.precision.ndim == 1:
            if np.any(np.isinf(v.precision)):
                raise ValueError("riccati does not handle infinite via-point precisions")
            P = np.diag(v.precision)
        else:
            P = v.precision
        if v.frac:
            raise ValueError("riccati handles via-points at whole steps only (frac = 0)")
        Qs[v.step] += C.T @ P @ C
        qs[v.step] -= C.T @ P @ v.target
    A, B, a, R, r = problem.A, problem.B, problem.a, problem.R, problem.r
    P, p = Qs[T], qs[T]
    gains = np.empty((T, m, n))
    offsets = np.empty((T, m))
    for t in range(T - 1, -1, -1):
        PB = P @ B[t]
        g = P @ a[t] + p
        Huu = R[t] + B[t].T @ PB
        Hux = PB.T @ A[t]
        hu = r[t] + B[t].T @ g
        K = -np.linalg.solve(Huu, Hux)
        k = -np.linalg.solve(Huu, hu)
        P = Qs[t] + A[t].T @ P @ A[t] + Hux.T @ K
        P = 0.5 * (P + P.T)
        p = qs[t] + A[t].T @ g + Hux.T @ k
        gains[t], offsets[t] = K, k
    return gains, offsets
