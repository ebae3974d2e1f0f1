"""Linear-Gaussian planning problems as gtsam factor graphs; feedback policies by elimination.

A finite-horizon problem with T steps, state x_t ∈ R^n (t = 0..T) and control u_t ∈ R^m
(t = 0..T-1)::

    x_{t+1} = A_t x_t + B_t u_t + a_t + w_t,          w_t ~ N(0, W_t)
    cost    = Σ_{t=0}^{T}   ½ x_tᵀ Q_t x_t + q_tᵀ x_t
            + Σ_{t=0}^{T-1} ½ u_tᵀ R_t u_t + r_tᵀ u_t
            + Σ_via         ½ (C x_s − y)ᵀ P (C x_s − y)          (via-point factors)

is turned into a gtsam ``GaussianFactorGraph`` of pre-whitened ``JacobianFactor`` s with keys
``x_t = X(t)`` and ``u_t = U(t)`` (``gtsam.symbol_shorthand``; :func:`state_key`, :func:`control_key`): one factor per step on (x_t, u_t, x_{t+1}) stacking the
dynamics rows, the control-cost rows and the state-cost rows of x_t; one factor for the
state cost of x_T; one per via-point; one prior on x_0. Full covariances and precisions are
whitened here (gtsam's Python ``JacobianFactor`` takes diagonal noise models only); rows
that must hold exactly (noise-free dynamics, infinite precisions, a fixed x_0) carry a
``noiseModel.Constrained`` with zero sigma, which makes gtsam eliminate them by weighted QR.

This module builds the problem and its graph; :mod:`probmp.elimination` eliminates it.
Elimination in the order x_T, u_{T-1}, x_{T-1}, …, u_0, x_0 (:func:`elimination_ordering`)
is the backward Riccati sweep: the conditional of u_t given x_t in the resulting Bayes net,
R u_t + S x_t = d, is the feedback law u_t = K_t x_t + k_t with K_t = −R⁻¹S and k_t = R⁻¹d.
Back-substitution gives the MAP trajectory, and a forward pass through the conditionals the
marginal covariances of the graph's posterior.

Process noise: two planners
---------------------------
``process_noise_in_graph=False`` (default) — LQG / certainty-equivalent control. The
dynamics rows are hard constraints, so the graph is the deterministic optimal-control
problem and the policy is exactly the discrete Riccati (LQR) policy; by certainty
equivalence it is also the optimal policy of the stochastic linear-quadratic-Gaussian
problem (the noise only adds a constant to the expected cost).

``process_noise_in_graph=True`` — inference control (Toussaint's AICO; Rückert et al. 2013,
planning movement primitives). The dynamics factors carry the noise W_t, and the graph is
the joint posterior p(x, u) ∝ p(x_0) Π p(x_{t+1} | x_t, u_t) exp(−cost). Eliminating x_{t+1}
integrates the next state over the noise instead of taking the expected cost, so the
cost-to-go Hessian V becomes (V⁻¹ + W)⁻¹ ⪯ V: the planner acts as if the noise could help
it reach the targets (a risk-seeking controller) and the gains are smaller, most of all
where the cost-to-go is steep (just before a precise via-point). The MAP trajectory is
that of the posterior, not the noise-free rollout of the policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .linalg import broadcast_time, check_indices, eig_psd, linear_rows, sqrt_psd
from .validation import MAX_STEPS, check_array, check_float, check_int, check_positive, check_spd

__all__ = ["ViaPointCost", "LinearQuadraticProblem", "WhitenedGraph", "state_key", "control_key",
           "elimination_ordering"]

_MU = 1000.0  # penalty weight gtsam keeps with constrained rows (unused by linear QR)


def state_key(t: int) -> int:
    """gtsam key of x_t (t = 0..T): ``gtsam.symbol_shorthand.X(t)``."""
    from gtsam.symbol_shorthand import X

    t = check_int(t, "t", minimum=0, maximum=MAX_STEPS)
    return X(t)


def control_key(t: int) -> int:
    """gtsam key of u_t (t = 0..T-1): ``gtsam.symbol_shorthand.U(t)``."""
    from gtsam.symbol_shorthand import U

    t = check_int(t, "t", minimum=0, maximum=MAX_STEPS)
    return U(t)


_KEYS: dict[int, tuple] = {}


def _keys(T):
    """Keys (x_0..x_T, u_0..u_{T-1}) of a horizon-T problem, as two lists (cached per horizon)."""
    keys = _KEYS.get(T)
    if keys is None:
        from gtsam.symbol_shorthand import U, X

        keys = ([X(t) for t in range(T + 1)], [U(t) for t in range(T)])
        if len(_KEYS) > 64:
            _KEYS.clear()
        _KEYS[T] = keys
    return keys


_ORDERINGS: dict[int, object] = {}


def elimination_ordering(T):
    """Elimination ordering x_T, u_{T-1}, x_{T-1}, …, u_0, x_0 of a horizon-T graph (cached).

    Parameters
    ----------
    T : int

    Returns
    -------
    gtsam.Ordering
    """
    import gtsam

    T = check_int(T, "T", minimum=1, maximum=MAX_STEPS)
    order = _ORDERINGS.get(T)
    if order is None:
        xk, uk = _keys(T)
        order = gtsam.Ordering()
        order.push_back(xk[T])
        for t in range(T - 1, -1, -1):
            order.push_back(uk[t])
            order.push_back(xk[t])
        if len(_ORDERINGS) > 64:
            _ORDERINGS.clear()
        _ORDERINGS[T] = order
    return order


class _WhitenedGraphFields(NamedTuple):
    graph: object
    control_map: np.ndarray
    energy_scale: float


class WhitenedGraph(_WhitenedGraphFields):
    """The factor graph of a :class:`LinearQuadraticProblem` and the maps back to its variables.

    Attributes
    ----------
    graph : gtsam.GaussianFactorGraph
    control_map : array (T, m, m) or (m, m)
        Linv with u_t = Linv_t ũ_t, from the graph's whitened controls ũ to u.
    energy_scale : float
        s, the factor of the graph's energy over the cost (finite, > 0).
    """

    __slots__ = ()

    def __new__(cls, graph, control_map, energy_scale):
        control_map = check_array(control_map, "control_map")
        if control_map.ndim not in (2, 3) or control_map.shape[-1] != control_map.shape[-2]:
            raise ValueError(f"control_map must have shape (m, m) or (T, m, m), got {control_map.shape}")
        return super().__new__(cls, graph, control_map, check_positive(energy_scale, "energy_scale"))


@dataclass(frozen=True)
class ViaPointCost:
    """Quadratic target ½ (x_s[indices] − target)ᵀ P (x_s[indices] − target) at step ``step``.

    Parameters
    ----------
    step : int
        Time index s (0..T).
    target : array (k,)
    precision : float, array (k,) or array (k, k)
        P: a scalar (isotropic), the diagonal, or a full SPD matrix. Diagonal entries may be
        ``np.inf`` (a hard constraint on that component).
    indices : array of int (k,), optional
        Components of x the target applies to; all n by default.
    frac : float in [0, 1)
        With ``frac > 0`` the target applies to the linearly interpolated state
        (1 − frac) x_s + frac x_{s+1} — a via-point between two time steps (a factor on
        both states).

    ``step`` (an int >= 0), ``target`` (finite, 1-D) and ``frac`` are checked here; the
    precision and indices against the problem's state in :class:`LinearQuadraticProblem`.
    """

    step: int
    target: np.ndarray
    precision: object
    indices: object = None
    frac: float = 0.0

    def __post_init__(self):
        check_int(self.step, "step", minimum=0, maximum=MAX_STEPS)
        object.__setattr__(self, "target", check_array(self.target, "target", ndim=1))
        frac = check_float(self.frac, "frac", minimum=0.0)
        if not frac < 1.0:
            raise ValueError(f"frac must lie in [0, 1), got {self.frac!r}")



class LinearQuadraticProblem:
    """A finite-horizon linear-Gaussian control problem (see the module docstring).

    Parameters
    ----------
    A : array (n, n) or (T, n, n)
        State transition A_t.
    B : array (n, m) or (T, n, m)
        Control matrix B_t.
    a : array (n,) or (T, n), optional
        Drift a_t (zero by default).
    noise_cov : array (n, n) or (T, n, n), optional
        Process-noise covariance W_t (PSD, may be singular); zero by default.
    Q : array (n, n) or (T+1, n, n), optional
        State-cost Hessian Q_t (PSD); zero by default.
    q : array (n,) or (T+1, n), optional
        Linear state cost q_t; must lie in the range of Q_t.
    R : array (m, m) or (T, m, m)
        Control-cost Hessian R_t (SPD). Required.
    r : array (m,) or (T, m), optional
        Linear control cost r_t.
    x0 : array (n,) or None
        Initial state (mean of the prior on x_0). ``None`` leaves x_0 free: it is optimised
        with the rest, which needs a cost that determines it (else :func:`probmp.elimination.solve` raises).
        The feedback policy does not depend on x0, only the MAP trajectory does.
    x0_cov : array (n, n), optional
        Covariance of the prior on x_0; ``None`` fixes x_0 = ``x0`` (a constrained factor).
    via_points : sequence of ViaPointCost
    horizon : int, optional
        T; needed when A and B are both time-invariant, otherwise read from their shapes.
    """

    def __init__(self, A, B, a=None, noise_cov=None, Q=None, q=None, R=None, r=None,
                 x0=None, x0_cov=None, via_points=(), horizon=None):
        A = check_array(A, "A")
        B = check_array(B, "B")
        if A.ndim not in (2, 3) or A.shape[-1] != A.shape[-2]:
            raise ValueError(f"A must have shape (n, n) or (T, n, n), got {A.shape}")
        if B.ndim not in (2, 3):
            raise ValueError(f"B must have shape (n, m) or (T, n, m), got {B.shape}")
        n, m = A.shape[-1], B.shape[-1]
        T = horizon
        for arr, nm in ((A, "A"), (B, "B")):
            if arr.ndim == 3:
                if T is not None and arr.shape[0] != T:
                    raise ValueError(f"{nm} is time-varying with {arr.shape[0]} steps but the horizon is {T}")
                T = arr.shape[0]
        if T is None:
            raise ValueError("horizon is required when A and B are time-invariant")
        T = check_int(T, "horizon", minimum=1, maximum=MAX_STEPS)
        if R is None:
            raise ValueError("R (the control-cost Hessian) is required")
        self.n_states, self.n_controls, self.horizon = n, m, T
        self.A, self.A_varying = broadcast_time(A, "A", T, (n, n))
        self.B, self.B_varying = broadcast_time(B, "B", T, (n, m))
        self.a, self.a_varying = broadcast_time(np.zeros(n) if a is None else a, "a", T, (n,))
        self.noise_cov, self.noise_varying = broadcast_time(np.zeros((n, n)) if noise_cov is None else noise_cov, "noise_cov", T, (n, n))
        # eigen-decomposition of W_t (checked PSD), reused to whiten the dynamics factors
        self._noise_eig = eig_psd(self.noise_cov if self.noise_varying else self.noise_cov[:1], "noise_cov")
        self.has_state_cost = Q is not None or q is not None
        self.Q, _ = broadcast_time(np.zeros((n, n)) if Q is None else Q, "Q", T + 1, (n, n))
        self.q, _ = broadcast_time(np.zeros(n) if q is None else q, "q", T + 1, (n,))
        self.R, self.R_varying = broadcast_time(R, "R", T, (m, m))
        self.r, _ = broadcast_time(np.zeros(m) if r is None else r, "r", T, (m,))
        if x0 is None and x0_cov is not None:
            raise ValueError("x0_cov needs x0 (the mean of the prior on x_0)")
        self.x0 = None if x0 is None else check_array(x0, "x0", shape=(n,))
        self.x0_cov = None if x0_cov is None else check_spd(x0_cov, "x0_cov")
        if self.x0_cov is not None and self.x0_cov.shape != (n, n):
            raise ValueError(f"x0_cov must have shape ({n}, {n}), got {self.x0_cov.shape}")
        self.via_points = tuple(self._check_via(v, i) for i, v in enumerate(via_points))

    def _check_via(self, via, i):
        if not isinstance(via, ViaPointCost):
            raise TypeError(f"via_points[{i}] must be a ViaPointCost, got {type(via).__name__}")
        step = via.step
        frac = float(via.frac)
        step = check_int(step, f"via_points[{i}].step", minimum=0, maximum=self.horizon)
        if not 0.0 <= frac < 1.0 or (frac > 0 and step == self.horizon):
            raise ValueError(f"via_points[{i}].frac must lie in [0, 1) (and be 0 at the last step), got {via.frac!r}")
        idx = check_indices(via.indices, self.n_states, f"via_points[{i}].indices")
        k = idx.size
        target = check_array(via.target, f"via_points[{i}].target", shape=(k,))
        P = check_array(via.precision, f"via_points[{i}].precision", finite=False)
        if P.ndim == 0:
            P = np.full(k, float(P))
        if P.ndim == 1:
            if P.shape != (k,) or np.any(np.isnan(P)) or np.any(P < 0) or not np.any(P > 0):
                raise ValueError(f"via_points[{i}].precision must be a positive scalar or a ({k},) vector of non-negative values (inf allowed), got {via.precision!r}")
        else:
            P = check_array(P, f"via_points[{i}].precision", shape=(k, k))
            sqrt_psd(P, f"via_points[{i}].precision")
        return ViaPointCost(int(step), target, P, idx, frac)

    # ---- quadratic cost of a trajectory -------------------------------------------------
    def cost(self, states, controls):
        """Cost of trajectories.

        Parameters
        ----------
        states : array (T+1, n) or (N, T+1, n)
        controls : array (T, m) or (N, T, m)

        Returns
        -------
        float or array (N,)
        """
        T, n, m = self.horizon, self.n_states, self.n_controls
        X = check_array(states, "states")
        U = check_array(controls, "controls")
        single = X.ndim == 2
        if single:
            X, U = X[None], U[None]
        if X.shape[1:] != (T + 1, n) or U.shape[1:] != (T, m) or X.shape[0] != U.shape[0]:
            raise ValueError(f"states must be (N, {T + 1}, {n}) and controls (N, {T}, {m}), got {X.shape} and {U.shape}")
        c = 0.5 * np.einsum("kti,tij,ktj->k", X, self.Q, X) + np.einsum("kti,ti->k", X, self.q)
        c += 0.5 * np.einsum("kti,tij,ktj->k", U, self.R, U) + np.einsum("kti,ti->k", U, self.r)
        for v in self.via_points:
            e = X[:, v.step, v.indices] - v.target
            if v.frac:
                e = (1.0 - v.frac) * e + v.frac * (X[:, v.step + 1, v.indices] - v.target)
            if v.precision.ndim == 1:
                P = np.where(np.isinf(v.precision), 0.0, v.precision)  # hard rows are constraints, not costs
                c += 0.5 * np.sum(P * e * e, axis=1)
            else:
                c += 0.5 * np.einsum("ki,ij,kj->k", e, v.precision, e)
        return float(c[0]) if single else c

    def solve(self, process_noise_in_graph=False):
        """Solve with gtsam; see :func:`probmp.elimination.solve`.

        Parameters
        ----------
        process_noise_in_graph : bool
            ``False``: LQG; ``True``: inference control (see the module docstring).

        Returns
        -------
        probmp.elimination.Plan
        """
        from .elimination import solve  # the solver imports this module

        return solve(self, process_noise_in_graph)

    # ---- graph construction ----------------------------------------------------------------
    def build_graph(self, process_noise_in_graph=False):
        """The gtsam ``GaussianFactorGraph`` of the problem (keys: :func:`state_key`, :func:`control_key`).

        Conditioning: gtsam's constrained QR treats a column whose information is below 1e-8
        as missing, and loses accuracy when the blocks of a factor differ by many orders of
        magnitude. Two exact transformations keep the graph balanced:

        - the control variables are whitened, ũ_t = √s L_tᵀ u_t with L_t L_tᵀ = R_t, so that
          every control column carries unit information from its cost (a change of
          variables: MAP, policy and state marginals are unchanged; the solver maps the
          controls back with :attr:`WhitenedGraph.control_map`);
        - with ``process_noise_in_graph=False`` every soft factor (the whole cost and the x_0
          prior) is multiplied by s = m / Σ_t tr(R_t) / T, i.e. the energy by s: the MAP and
          every conditional mean, hence the policy, are unchanged, and the posterior
          covariances scale by 1/s, which :attr:`probmp.elimination.Plan.covariances` undoes. With the noise
          in the graph s = 1: scaling the noise factors as well could push the state columns
          below gtsam's absolute threshold.

        Parameters
        ----------
        process_noise_in_graph : bool
            Whether the dynamics factors carry the process noise (see the module docstring).

        Returns
        -------
        gtsam.GaussianFactorGraph
        """
        return self.build(process_noise_in_graph).graph

    def _energy_scale(self, process_noise_in_graph):
        if process_noise_in_graph:
            return 1.0
        tr = float(np.trace(self.R, axis1=-2, axis2=-1).mean()) / self.n_controls
        return 1.0 / tr if np.isfinite(tr) and tr > 0 else 1.0

    def build(self, process_noise_in_graph=False):
        """The factor graph with the control map and energy scale (see :meth:`build_graph`).

        Parameters
        ----------
        process_noise_in_graph : bool

        Returns
        -------
        WhitenedGraph
            ``graph``; ``control_map`` Linv (T, m, m) or (m, m) with u_t = Linv_t ũ_t;
            ``energy_scale`` s.
        """
        import gtsam

        T, n, m = self.horizon, self.n_states, self.n_controls
        xk, uk = _keys(T)
        unit = gtsam.noiseModel.Unit
        # dynamics rows: D (x_{t+1} − A x − B u − a), with whitening D and sigmas
        if process_noise_in_graph:
            lam, V = self._noise_eig                                # (T or 1, n), (T or 1, n, n)
            sig = np.sqrt(lam)
            inv = np.where(sig > 0, 1.0 / np.where(sig > 0, sig, 1.0), 1.0)
            Dn = inv[..., :, None] * np.swapaxes(V, -1, -2)   # rows whitened; constrained rows keep Vᵀ
            dyn_sig = np.where(sig > 0, 1.0, 0.0)
            if not self.noise_varying:
                Dn = np.broadcast_to(Dn, (T, n, n))
                dyn_sig = np.broadcast_to(dyn_sig, (T, n))
        else:
            Dn = np.broadcast_to(np.eye(n), (T, n, n))
            dyn_sig = np.zeros((T, n))
        varying_dyn = self.A_varying or self.B_varying or (process_noise_in_graph and self.noise_varying)
        es = self._energy_scale(process_noise_in_graph)
        rs = np.sqrt(es)                                            # row scale of soft factors
        try:
            if self.R_varying:
                L = np.linalg.cholesky(self.R)                         # L Lᵀ = R; ũ = Lᵀ u
                Linv = np.linalg.inv(np.swapaxes(L, -1, -2)) / rs      # u = Linv ũ
                bR = -rs * np.linalg.solve(L, self.r[..., None])[..., 0]
                Bw = self.B @ Linv
            else:
                L = np.linalg.cholesky(self.R[0])
                Linv = np.linalg.inv(L.T) / rs
                bR = -rs * np.linalg.solve(L, self.r.T).T              # (T, m)
                Bw = self.B if self.B_varying else self.B[:1]
                Bw = Bw @ Linv
        except np.linalg.LinAlgError as exc:
            raise ValueError("R must be symmetric positive definite") from exc
        nq = n if self.has_state_cost else 0
        rows = n + m + nq
        Ax = np.zeros((T, rows, n))
        Au = np.zeros((T, rows, m))
        Ax1 = np.zeros((T, rows, n))
        b = np.empty((T, rows))
        varying_dyn = varying_dyn or self.R_varying
        if varying_dyn:
            Ax[:, :n] = -Dn @ self.A
            Au[:, :n] = -Dn @ Bw
            Ax1[:, :n] = Dn
        else:
            Ax[:, :n] = -Dn[0] @ self.A[0]
            Au[:, :n] = -Dn[0] @ Bw[0]
            Ax1[:, :n] = Dn[0]
        b[:, :n] = self.a @ Dn[0].T if not (process_noise_in_graph and self.noise_varying) else np.einsum("tij,tj->ti", Dn, self.a)
        Au[:, n:n + m] = np.eye(m)
        b[:, n:n + m] = bR
        if nq:
            LQ, s_inv, VQ, lamQ = sqrt_psd(self.Q, "Q")
            bQ = linear_rows(s_inv, VQ, lamQ, self.q, "Q, q")
            LQ, bQ = rs * LQ, rs * bQ
            Ax[:, n + m:] = LQ[:T]
            b[:, n + m:] = bQ[:T]
        else:
            LQ = bQ = None
        sig = np.concatenate([dyn_sig, np.ones((T, m + nq))], axis=1)
        if np.all(sig == 1.0):
            models = [unit.Create(rows)] * T
        elif np.all(sig == sig[0]):
            models = [gtsam.noiseModel.Constrained.MixedSigmas(np.full(rows, _MU), sig[0])] * T
        else:
            models = [gtsam.noiseModel.Constrained.MixedSigmas(np.full(rows, _MU), s) for s in sig]
        graph = gtsam.GaussianFactorGraph()
        JF = gtsam.JacobianFactor
        for t in range(T):
            graph.push_back(JF(xk[t], Ax[t], uk[t], Au[t], xk[t + 1], Ax1[t], b[t], models[t]))
        if nq:
            graph.push_back(JF(xk[T], LQ[T], bQ[T], unit.Create(n)))
        for v in self.via_points:
            k = v.indices.size
            C = np.zeros((k, n))
            C[np.arange(k), v.indices] = 1.0
            if v.precision.ndim == 1:
                P = v.precision
                hard = np.isinf(P)
                keep = P > 0
                w = np.where(hard, 1.0, rs * np.sqrt(np.where(hard, 0.0, P)))
                rows_v = (w[:, None] * C)[keep]
                b_v = (w * v.target)[keep]
                s_v = np.where(hard, 0.0, 1.0)[keep]
                model = gtsam.noiseModel.Constrained.MixedSigmas(np.full(s_v.size, _MU), s_v) if np.any(hard) else unit.Create(s_v.size)
            else:
                L = np.linalg.cholesky(v.precision).T if np.all(np.linalg.eigvalsh(v.precision) > 0) else sqrt_psd(v.precision, "precision")[0]
                rows_v, b_v = rs * (L @ C), rs * (L @ v.target)
                model = unit.Create(k)
            if v.frac:
                graph.push_back(JF(xk[v.step], (1.0 - v.frac) * rows_v, xk[v.step + 1], v.frac * rows_v, b_v, model))
            else:
                graph.push_back(JF(xk[v.step], rows_v, b_v, model))
        if self.x0 is None:
            pass                                                    # x_0 free
        elif self.x0_cov is None:
            graph.push_back(JF(xk[0], np.eye(n), self.x0, gtsam.noiseModel.Constrained.All(n)))
        else:
            P0 = rs * np.linalg.inv(np.linalg.cholesky(self.x0_cov))
            graph.push_back(JF(xk[0], P0, P0 @ self.x0, unit.Create(n)))
        return WhitenedGraph(graph, Linv, es)
