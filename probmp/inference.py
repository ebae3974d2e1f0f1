"""Iterative inference for nonlinear dynamics: linearise in numpy, solve each iterate in gtsam.

:func:`iterative_plan` is an iLQG / AICO-style sweep. Around the current trajectory
(x̄_t, ū_t) it

1. linearises the dynamics, x_{t+1} ≈ A_t x_t + B_t u_t + a_t — analytically when the model
   has ``linearize`` (e.g. :class:`probmp.dynamics.LocallyLinearDynamics`), otherwise by
   central finite differences, all steps and directions in one vectorised call;
2. expands the cost to second order (exact for :class:`QuadraticCost`);
3. adds a Levenberg–Marquardt damping ½ μ ‖u_t − ū_t‖² and solves the local
   linear-quadratic problem by elimination of its gtsam factor graph
   (:mod:`probmp.factorgraph`), which gives the affine feedback u_t = K_t x_t + k_t;
4. rolls the nonlinear model out under u_t = ū_t + α (K_t x̄_t + k_t − ū_t) + K_t (x_t − x̄_t),
   halving α until the cost decreases (line search); μ shrinks after a success and grows
   after a failure;

and stops when the relative cost change falls below ``tol``. Like iLQR it is a Gauss–Newton
method (second derivatives of the dynamics are dropped): convergence is linear when the
final residual of a soft target is large (the pendulum swing-up of the tests: ≈ 60 full
steps to a relative change of 1e-6), and fast when the targets can be met. The result is a
:class:`probmp.elimination.Plan` whose feedback is the local LQ policy around the final
trajectory: u_t = ū_t + K_t (x_t − x̄_t).

With ``process_noise_in_graph=True`` the local problems carry the model's process noise
(``transition_cov``) in their dynamics factors — inference control as in AICO and planning
movement primitives — instead of the certainty-equivalent iLQG subproblem.
"""

from __future__ import annotations

import logging

import numpy as np

from .elimination import Plan, solve
from .factorgraph import LinearQuadraticProblem, ViaPointCost
from .validation import MAX_STEPS, check_array, check_int, check_output, check_positive

__all__ = ["QuadraticCost", "iterative_plan", "rollout_mean", "finite_difference_jacobians"]

logger = logging.getLogger(__name__)


def _check_square(M, name):
    """A (k, k) or (T, k, k) array of square blocks."""
    M = check_array(M, name)
    if M.ndim not in (2, 3) or M.shape[-1] != M.shape[-2]:
        raise ValueError(f"{name} must have shape (k, k) or (T, k, k), got {M.shape}")
    return M


def _check_vectors(v, name):
    """A (k,) or (T, k) array."""
    v = check_array(v, name)
    if v.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape (k,) or (T, k), got {v.shape}")
    return v


class QuadraticCost:
    """Cost Σ_t ½ x_tᵀ Q_t x_t + q_tᵀ x_t + Σ_t ½ u_tᵀ R_t u_t + r_tᵀ u_t + via-point terms.

    Parameters
    ----------
    R : array (m, m) or (T, m, m)
        Control-cost Hessian (SPD).
    Q : array (n, n) or (T+1, n, n), optional
    q : array (n,) or (T+1, n), optional
    r : array (m,) or (T, m), optional
    via_points : sequence of :class:`probmp.factorgraph.ViaPointCost`

    A cost for :func:`iterative_plan` may be any object with ``evaluate(states, controls)``
    and ``quadratize(states, controls) -> dict(Q, q, R, r, via_points)`` (the second-order
    expansion written in absolute coordinates, ½ xᵀQx + qᵀx + …).
    """

    def __init__(self, R, Q=None, q=None, r=None, via_points=()):
        self.R = _check_square(R, "R")
        self.Q = None if Q is None else _check_square(Q, "Q")
        self.q = None if q is None else _check_vectors(q, "q")
        self.r = None if r is None else _check_vectors(r, "r")
        if isinstance(via_points, ViaPointCost) or not isinstance(via_points, (list, tuple)):
            raise TypeError(f"via_points must be a list of ViaPointCost, got {type(via_points).__name__}")
        for i, v in enumerate(via_points):
            if not isinstance(v, ViaPointCost):
                raise TypeError(f"via_points[{i}] must be a ViaPointCost, got {type(v).__name__}")
        self.via_points = tuple(via_points)

    def quadratize(self, states, controls):
        """The cost's terms (exact: the cost is quadratic).

        Parameters
        ----------
        states : array (T+1, n)
        controls : array (T, m)
            The trajectory to expand around (unused: the expansion is the cost itself).

        Returns
        -------
        dict
            ``Q``, ``q``, ``R``, ``r`` (arrays as given, or None) and ``via_points``.
        """
        return {"Q": self.Q, "q": self.q, "R": self.R, "r": self.r, "via_points": self.via_points}

    def problem(self, A, B, a, x0, horizon, noise_cov=None):
        """The linear-quadratic problem of this cost with given linear dynamics.

        Parameters
        ----------
        A : array (n, n) or (T, n, n)
        B : array (n, m) or (T, n, m)
        a : array (n,) or (T, n), or None
        x0 : array (n,)
        horizon : int
            T.
        noise_cov : array (n, n) or (T, n, n), optional

        Returns
        -------
        probmp.factorgraph.LinearQuadraticProblem
        """
        return LinearQuadraticProblem(A, B, a=a, noise_cov=noise_cov, Q=self.Q, q=self.q, R=self.R,
                                      r=self.r, x0=x0, via_points=self.via_points, horizon=horizon)

    def evaluate(self, states, controls):
        """Cost of a trajectory or of a batch of trajectories.

        Parameters
        ----------
        states : array (T+1, n) or (N, T+1, n)
        controls : array (T, m) or (N, T, m)

        Returns
        -------
        float or array (N,)
        """
        X = check_array(states, "states")
        U = check_array(controls, "controls")
        if X.ndim not in (2, 3) or U.ndim != X.ndim:
            raise ValueError(f"states and controls must be (T+1, n) and (T, m), or (N, T+1, n) and (N, T, m), got {X.shape} and {U.shape}")
        T, n = U.shape[-2], X.shape[-1]
        m = U.shape[-1]
        p = LinearQuadraticProblem(np.eye(n), np.zeros((n, m)), Q=self.Q, q=self.q, R=self.R, r=self.r,
                                   x0=np.zeros(n), via_points=self.via_points, horizon=T)
        return p.cost(X, U)


class _Model:
    """Uniform access to a dynamics model or a vectorised callable f(X, U) -> X'."""

    def __init__(self, dynamics, n, m, fd_eps):
        if hasattr(dynamics, "predict"):
            self.predict = dynamics.predict
            self.linearize = getattr(dynamics, "linearize", None)
            self.transition_cov = getattr(dynamics, "transition_cov", None)
        elif callable(dynamics):
            self.predict = dynamics
            self.linearize = None
            self.transition_cov = None
        else:
            raise TypeError(f"dynamics must be a model with predict(X, U) or a callable f(X, U), got {type(dynamics).__name__}")
        self.n, self.m, self.fd_eps = n, m, fd_eps

    def jacobians(self, X, U):
        if self.linearize is not None:
            out = self.linearize(X, U)
            if not isinstance(out, tuple) or len(out) != 3:
                raise ValueError("dynamics.linearize must return a tuple (A, B, a)")
            N, n, m = len(X), self.n, self.m
            return (check_output(out[0], "dynamics.linearize's A", (N, n, n)),
                    check_output(out[1], "dynamics.linearize's B", (N, n, m)),
                    check_output(out[2], "dynamics.linearize's a", (N, n)))
        A, B, a = finite_difference_jacobians(self.predict, X, U, self.fd_eps)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(a))):
            raise ValueError("dynamics (predict) returned NaN or inf near the trajectory: its finite-difference Jacobians are not finite")
        return A, B, a


def finite_difference_jacobians(f, X, U, eps=1e-6):
    """Central-difference linearisation of a vectorised f(X, U) -> X' at N points, one call.

    Parameters
    ----------
    f : callable (N, n), (N, m) -> (N, n)
    X : array (N, n)
    U : array (N, m)
    eps : float
        Step, relative to max(1, |value|) per coordinate.

    Returns
    -------
    A : array (N, n, n)
    B : array (N, n, m)
    a : array (N, n)
        with A x + B u + a = f(x, u) at each point.
    """
    if not callable(f):
        raise TypeError(f"f must be callable f(X, U), got {type(f).__name__}")
    X = check_array(X, "X", ndim=2)
    U = check_array(U, "U", ndim=2)
    if len(U) != len(X):
        raise ValueError(f"X and U must have the same number of rows, got {X.shape} and {U.shape}")
    eps = check_positive(eps, "eps")
    N, n = X.shape
    m = U.shape[1]
    d = n + m
    Z = np.hstack([X, U])
    h = eps * np.maximum(1.0, np.abs(Z))                        # (N, d)
    E = np.eye(d)[None] * h[:, None, :]                         # (N, d, d): row j perturbs coord j
    Zp = np.concatenate([Z[:, None, :] + E, Z[:, None, :] - E, Z[:, None, :]], axis=1).reshape(-1, d)
    Y = np.asarray(f(Zp[:, :n], Zp[:, n:]), float)
    if Y.shape != (N * (2 * d + 1), n):
        raise ValueError(f"f must return an array of shape (N, {n}) for N queries, got {Y.shape} for N = {N * (2 * d + 1)}")
    Y = Y.reshape(N, 2 * d + 1, n)
    J = (Y[:, :d] - Y[:, d:2 * d]) / (2 * h[:, :, None])        # (N, d, n)
    J = np.swapaxes(J, 1, 2)
    A, B = J[:, :, :n], J[:, :, n:]
    f0 = Y[:, 2 * d]
    a = f0 - np.einsum("nij,nj->ni", A, X) - np.einsum("nij,nj->ni", B, U)
    return A, B, a


def rollout_mean(dynamics, x0, controls, gains=None, ref_states=None):
    """Noise-free rollout of a model under open-loop controls or u_t = ū_t + K_t (x_t − x̄_t).

    Parameters
    ----------
    dynamics : model with ``predict`` or callable f(X, U)
    x0 : array (n,)
    controls : array (T, m)
        ū_t.
    gains : array (T, m, n), optional
    ref_states : array (T+1, n), optional
        x̄_t (required with ``gains``).

    Returns
    -------
    states : array (T+1, n)
    controls : array (T, m)
        The controls applied.
    """
    predict = dynamics.predict if hasattr(dynamics, "predict") else dynamics
    if not callable(predict):
        raise TypeError(f"dynamics must be a model with predict(X, U) or a callable f(X, U), got {type(dynamics).__name__}")
    x0 = check_array(x0, "x0", ndim=1)
    U = check_array(controls, "controls", ndim=2).copy()
    T = len(U)
    if gains is not None:
        gains = check_array(gains, "gains", shape=(T, U.shape[1], len(x0)))
        if ref_states is None:
            raise ValueError("ref_states (the reference trajectory x̄_t) is required with gains")
        ref_states = check_array(ref_states, "ref_states", shape=(T + 1, len(x0)))
    return _rollout(predict, x0, U, gains, ref_states)


def _rollout(predict, x0, U, gains=None, ref_states=None):
    """:func:`rollout_mean` on checked input; overwrites U (T, m) with the applied controls."""
    T = len(U)
    X = np.empty((T + 1, len(x0)))
    X[0] = x0
    for t in range(T):
        if gains is not None:
            U[t] = U[t] + gains[t] @ (X[t] - ref_states[t])
        x_next = np.asarray(predict(X[t][None], U[t][None]), float)
        if x_next.shape != (1, len(x0)):
            raise ValueError(f"dynamics (predict) returned shape {x_next.shape} for one query, expected (1, {len(x0)})")
        X[t + 1] = x_next[0]  # may be non-finite: a diverging trial trajectory is rejected by its cost
    return X, U


def iterative_plan(dynamics, cost, x0, T, u_init=None, max_iter=50, tol=1e-6, damping=1e-6,
                   process_noise_in_graph=False, noise_cov=None, fd_eps=1e-6):
    """Plan for nonlinear dynamics by iterated local linear-quadratic inference.

    Parameters
    ----------
    dynamics : model or callable
        A model with ``predict(X, U) -> (N, n)`` (and optionally ``linearize(X, U)`` returning
        batched (A, B, a), and ``transition_cov(X, U)``), or a vectorised callable
        ``f(X (N, n), U (N, m)) -> (N, n)``.
    cost : QuadraticCost or object with ``evaluate`` and ``quadratize``
    x0 : array (n,)
    T : int
        Horizon (number of control steps).
    u_init : array (T, m), optional
        Initial controls (zeros by default; required if the control dimension cannot be read
        from ``dynamics.n_controls_``).
    max_iter : int
    tol : float
        Stop when |J_old − J_new| ≤ tol · max(1, |J_old|).
    damping : float
        Initial Levenberg–Marquardt weight μ on ‖u − ū‖².
    process_noise_in_graph : bool
        Put the process noise (``dynamics.transition_cov`` or ``noise_cov``) into the local
        graphs (inference control); see :mod:`probmp.factorgraph`.
    noise_cov : array (n, n), optional
        Process noise for models without ``transition_cov``.
    fd_eps : float
        Finite-difference step for models without ``linearize``.

    Returns
    -------
    Plan
        ``states``/``controls``: the final noise-free trajectory; ``gains``/``offsets``: its
        local feedback, u_t = K_t x_t + k_t with k_t = ū_t − K_t x̄_t; ``cost_history``;
        ``n_iter``; ``converged``; ``problem``: the local LQ problem at the final trajectory,
        with the model's process noise where it has one (so ``plan.closed_loop()`` gives the
        linearised closed-loop state covariances).
    """
    x0 = check_array(x0, "x0", ndim=1)
    n = x0.size
    T = check_int(T, "T", minimum=1, maximum=MAX_STEPS)
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    tol = check_positive(tol, "tol", strict=False)
    mu = check_positive(damping, "damping", strict=False)
    fd_eps = check_positive(fd_eps, "fd_eps")
    if u_init is None:
        m = getattr(dynamics, "n_controls_", None)
        if m is None:
            raise ValueError("u_init is required when the control dimension cannot be read from dynamics.n_controls_")
        U = np.zeros((T, int(m)))
    else:
        U = check_array(u_init, "u_init", ndim=2)
        if U.shape[0] != T:
            raise ValueError(f"u_init must have shape ({T}, m), got {U.shape}")
    m = U.shape[1]
    model = _Model(dynamics, n, m, fd_eps)
    W_fixed = None if noise_cov is None else check_array(noise_cov, "noise_cov", shape=(n, n))
    if not (hasattr(cost, "evaluate") and hasattr(cost, "quadratize")):
        raise TypeError(f"cost must have evaluate and quadratize methods, got {type(cost).__name__}")

    def noise(X, U, required):
        """Process noise along the trajectory: needed in the graph, optional otherwise."""
        if model.transition_cov is not None:
            return np.asarray(model.transition_cov(X[:-1], U), float)
        if W_fixed is None and required:
            raise ValueError("process_noise_in_graph=True needs dynamics.transition_cov or noise_cov")
        return W_fixed

    def local_problem(X, U, mu, final=False):
        A, B, a = model.jacobians(X[:-1], U)
        terms = dict(cost.quadratize(X, U))
        R = np.broadcast_to(np.asarray(terms["R"], float), (T, m, m))
        r = np.zeros((T, m)) if terms.get("r") is None else np.broadcast_to(np.asarray(terms["r"], float), (T, m))
        if mu > 0:
            R = R + mu * np.eye(m)
            r = r - mu * U
        W = noise(X, U, True) if process_noise_in_graph else (noise(X, U, False) if final else None)
        return LinearQuadraticProblem(A, B, a=a, noise_cov=W, Q=terms.get("Q"), q=terms.get("q"),
                                      R=R, r=r, x0=x0, via_points=terms.get("via_points", ()), horizon=T)

    X, U = _rollout(model.predict, x0, U.copy())
    J = float(cost.evaluate(X, U))
    if not np.isfinite(J):
        raise ValueError("the initial trajectory has a non-finite cost; give a better u_init")
    history = [J]
    converged = False
    mu_min = 1e-8
    it = 0
    for it in range(1, max_iter + 1):
        plan = solve(local_problem(X, U, mu), process_noise_in_graph)
        dk = np.einsum("tij,tj->ti", plan.gains, X[:-1]) + plan.offsets - U
        accepted = False
        alpha = 1.0
        for _ in range(12):
            Xn, Un = _rollout(model.predict, x0, U + alpha * dk, plan.gains, X)
            Jn = float(cost.evaluate(Xn, Un)) if np.all(np.isfinite(Xn)) else np.inf
            if Jn < J:
                accepted = True
                break
            alpha *= 0.5
        if accepted:
            change = J - Jn
            X, U, J = Xn, Un, Jn
            history.append(J)
            mu = max(mu / 10.0, mu_min) if mu > 0 else 0.0
            logger.debug("iteration %d: cost %.6g (alpha %.3g, mu %.3g)", it, J, alpha, mu)
            if change <= tol * max(1.0, abs(history[-2])):
                converged = True
                break
        else:
            if np.max(np.abs(dk), initial=0.0) <= 1e-12 * max(1.0, np.abs(U).max()):
                converged = True
                break
            mu = max(mu * 10.0, 1e-6)
            logger.debug("iteration %d: no decrease, mu -> %.3g", it, mu)
            if mu > 1e10:
                break
    final = local_problem(X, U, 0.0, final=True)
    plan = solve(final, process_noise_in_graph)
    gains = plan.gains
    offsets = U - np.einsum("tij,tj->ti", gains, X[:-1])
    if not converged:
        logger.info("iterative_plan stopped after %d iterations without meeting tol=%g", it, tol)
    return Plan(X, U, gains, offsets, problem=final, bayes_net=plan.bayes_net,
                process_noise_in_graph=bool(process_noise_in_graph), n_iter=it, converged=converged,
                cost_history=history, energy_scale=plan.energy_scale, control_map=plan.control_map)
