"""Planning movement primitives (PMPs): a movement primitive whose parameters are a graphical model.

A PMP (Rückert, Neumann, Toussaint & Maass 2013; report Sec. 3) holds a dynamics model and an
intrinsic cost — via-points ``ViaPoint(time, target, precision)``, a control cost and an
optional state cost — and obtains its control policy by inference in the graphical model
they define: :meth:`PlanningMovementPrimitive.plan` builds the gtsam factor graph of the
problem (:mod:`probmp.factorgraph`) and eliminates it; for nonlinear dynamics (a model with
``linearize`` other than :class:`probmp.dynamics.LinearGaussianDynamics`) it iterates local
linearisations (:mod:`probmp.inference`). The policy is time-varying affine feedback,
u_t = K_t x_t + k_t (:class:`LinearFeedbackPolicy`), so the primitive corrects the state only
where the cost makes it matter — the minimum-intervention principle.

For policy search the learnable parameters — via-point times, targets, log-precisions and
the log control cost — are a flat vector (:meth:`~PlanningMovementPrimitive.get_params`,
:meth:`~PlanningMovementPrimitive.set_params`, :meth:`~PlanningMovementPrimitive.param_names`).
A via-point time between two steps targets the linearly interpolated state
(1 − f) x_s + f x_{s+1} (a factor on both), so the plan is continuous in the time parameter.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from . import io
from .dynamics import LinearGaussianDynamics
from .factorgraph import LinearQuadraticProblem, ViaPointCost, _check_indices, _eig_psd, solve
from .inference import QuadraticCost, iterative_plan
from .validation import check_array, check_int, check_positive, check_random_state, check_spd

__all__ = ["ViaPoint", "PlanningMovementPrimitive", "LinearFeedbackPolicy", "BatchedFeedbackPolicy"]


@dataclass(frozen=True)
class ViaPoint:
    """A via-point of a PMP's cost: ½ (x(time)[indices] − target)ᵀ P (x(time)[indices] − target).

    Parameters
    ----------
    time : float
        Seconds from the start (0 < time ≤ horizon·dt).
    target : array (k,)
    precision : float, array (k,) or array (k, k)
        P: isotropic, diagonal or full SPD.
    indices : sequence of int (k,), optional
        State components constrained (all by default).
    """

    time: float
    target: object
    precision: object
    indices: object = None


def _check_limits(control_limits, m):
    """``control_limits`` (None, a scalar or (m,)) as a positive (m,) array, or None."""
    if control_limits is None:
        return None
    lim = check_array(control_limits, "control_limits", positive=True)
    if lim.ndim > 1 or lim.size not in (1, m):
        raise ValueError(f"control_limits must be a scalar or have shape ({m},), got shape {lim.shape}")
    return np.broadcast_to(lim, (m,)).astype(float)


@io.register
class LinearFeedbackPolicy:
    """Time-varying affine feedback u_t = K_t x_t + k_t, vectorised over episodes.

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
        self.gains = check_array(gains, "gains", ndim=3)
        T, m, n = self.gains.shape
        self.offsets = check_array(offsets, "offsets", shape=(T, m))
        self.dt = check_positive(dt, "dt")
        self.control_limits = _check_limits(control_limits, m)
        self._KT = np.ascontiguousarray(np.swapaxes(self.gains, 1, 2))

    @property
    def horizon(self) -> int:
        """Number of control steps T."""
        return self.gains.shape[0]

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return self.gains.shape[2]

    @property
    def n_controls(self) -> int:
        """Control dimension m."""
        return self.gains.shape[1]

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
        t_index = check_int(t_index, "t_index", minimum=0, maximum=self.horizon - 1)
        X = np.asarray(X, dtype=float)
        if X.shape[-1:] != (self.n_states,) or X.ndim > 2:
            raise ValueError(f"X must have shape (N, {self.n_states}) or ({self.n_states},), got {X.shape}")
        U = X @ self._KT[t_index] + self.offsets[t_index]
        if self.control_limits is not None:
            U = np.clip(U, -self.control_limits, self.control_limits)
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
        n_episodes = check_int(n_episodes, "n_episodes", minimum=1)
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
            controls[:, t] = U
            states[:, t + 1] = X
        return states, controls

    def to_state(self):
        params = {"dt": self.dt}
        arrays = {"gains": self.gains, "offsets": self.offsets}
        if self.control_limits is not None:
            arrays["control_limits"] = self.control_limits
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        return cls(arrays["gains"], arrays["offsets"], params["dt"], arrays.get("control_limits"))


class BatchedFeedbackPolicy:
    """Time-varying affine feedback of several candidates, each run on ``repeat`` episodes.

    Episode ``i * repeat + j`` uses u_t = K^{(i)}_t x_t + k^{(i)}_t, so that a whole
    policy-search population of PMPs (:class:`LinearFeedbackPolicy` each) is simulated in one
    vectorised loop.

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
        self.control_limits = _check_limits(control_limits, m)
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
        X = np.asarray(X, dtype=float)
        if X.shape != (c * self.repeat, n):
            raise ValueError(f"X must have shape ({c * self.repeat}, {n}), got {X.shape}")
        Xc = X.reshape(c, self.repeat, n)
        U = (Xc @ self._KT[:, t_index] + self.offsets[:, t_index, None, :]).reshape(c * self.repeat, m)
        if self.control_limits is not None:
            U = np.clip(U, -self.control_limits, self.control_limits)
        return U


@io.register
class PlanningMovementPrimitive:
    """A planning movement primitive: dynamics + via-point cost, policy by inference.

    Parameters
    ----------
    dynamics : fitted dynamics model
        :class:`probmp.dynamics.LinearGaussianDynamics` (one exact factor-graph solve) or any
        model with ``predict``, ``linearize`` (and ``transition_cov``, ``sample``) such as
        :class:`probmp.dynamics.LocallyLinearDynamics` (iterative inference).
    via_points : sequence of ViaPoint
    control_cost : float, array (m,) or array (m, m)
        Control-cost Hessian R (cost ½ uᵀ R u per step): isotropic, diagonal or full SPD.
    dt : float
        Time step of the dynamics (seconds).
    horizon : int
        Number of control steps T (the movement lasts T·dt seconds).
    state_cost : array (n, n) or (n,), optional
        PSD Hessian Q of a cost ½ xᵀ Q x at every step (e.g. a velocity penalty).
    process_noise_in_graph : bool
        ``False``: LQG / certainty-equivalent control; ``True``: inference control with the
        model's process noise in the graph (see :mod:`probmp.factorgraph`).
    control_limits : float or array (m,), optional
        Passed to the policy, which clips its controls.
    max_iter, tol : int, float
        Settings of the iterative planner for nonlinear dynamics.

    Attributes
    ----------
    plan_ : probmp.factorgraph.Plan
        The last plan.
    """

    def __init__(self, dynamics, via_points, control_cost, dt, horizon, state_cost=None,
                 process_noise_in_graph=False, control_limits=None, max_iter=50, tol=1e-6):
        self.dynamics = dynamics
        self.via_points = via_points
        self.control_cost = control_cost
        self.dt = dt
        self.horizon = horizon
        self.state_cost = state_cost
        self.process_noise_in_graph = process_noise_in_graph
        self.control_limits = control_limits
        self.max_iter = max_iter
        self.tol = tol
        self._validate()

    # ---- validation and the cost ---------------------------------------------------------
    def _validate(self):
        d = self.dynamics
        if not (hasattr(d, "predict") and hasattr(d, "n_states_") and hasattr(d, "n_controls_")):
            raise TypeError(f"dynamics must be a fitted dynamics model (predict, n_states_, n_controls_), got {type(d).__name__}")
        if not isinstance(d, LinearGaussianDynamics) and not hasattr(d, "linearize"):
            raise TypeError(f"nonlinear dynamics {type(d).__name__} must provide linearize(X, U)")
        self.dt = check_positive(self.dt, "dt")
        check_int(self.horizon, "horizon (the number of steps T, e.g. int(round(duration / dt)))", minimum=1)
        n, m = int(d.n_states_), int(d.n_controls_)
        self._n, self._m = n, m
        check_int(self.max_iter, "max_iter", minimum=1)
        check_positive(self.tol, "tol", strict=False)
        _check_limits(self.control_limits, m)
        self._R = self._check_weight(self.control_cost, m, "control_cost", strict=True)
        if self.state_cost is None:
            self._Q = None
        else:
            self._Q = self._as_matrix(self._check_weight(self.state_cost, n, "state_cost", strict=False), n)
        if isinstance(self.via_points, ViaPoint):
            raise TypeError("via_points must be a list of ViaPoint, got a single ViaPoint; wrap it in a list")
        if not isinstance(self.via_points, (list, tuple)):
            raise TypeError(f"via_points must be a list of ViaPoint, got {type(self.via_points).__name__}")
        self.via_points = [self._check_via(v, i) for i, v in enumerate(self.via_points)]

    @staticmethod
    def _check_weight(w, k, name, strict):
        """A scalar (kept 0-d), a (k,) diagonal or a (k, k) symmetric matrix, checked."""
        W = check_array(w, name)
        if W.ndim == 0:
            if W < 0 or (strict and W == 0):
                raise ValueError(f"{name} must be {'> 0' if strict else '>= 0'}, got {w!r}")
            return W
        if W.ndim == 1:
            if W.shape != (k,) or np.any(W < 0) or (strict and np.any(W == 0)):
                raise ValueError(f"{name} must be a {'positive' if strict else 'non-negative'} scalar, a ({k},) vector or a ({k}, {k}) matrix, got {w!r}")
            return W
        if W.shape != (k, k):
            raise ValueError(f"{name} must be a scalar, a ({k},) vector or a symmetric ({k}, {k}) matrix, got shape {W.shape}")
        if strict:
            return check_spd(W, name)
        _eig_psd(W, name)
        return W

    @staticmethod
    def _as_matrix(W, k):
        return float(W) * np.eye(k) if W.ndim == 0 else (np.diag(W) if W.ndim == 1 else W)

    def _check_via(self, v, i):
        if not isinstance(v, ViaPoint):
            raise TypeError(f"via_points[{i}] must be a ViaPoint, got {type(v).__name__}")
        n = self._n
        idx = _check_indices(v.indices, n, f"via_points[{i}].indices")
        k = idx.size
        idx = None if v.indices is None else tuple(int(j) for j in idx)
        time = check_positive(v.time, f"via_points[{i}].time")
        if time > self.horizon * self.dt * (1 + 1e-12):
            raise ValueError(f"via_points[{i}].time must lie in (0, {self.horizon * self.dt:g}] seconds, got {v.time!r}")
        target = check_array(v.target, f"via_points[{i}].target", shape=(k,))
        P = self._check_weight(v.precision, k, f"via_points[{i}].precision", strict=True)
        return ViaPoint(time, target, P, idx)

    def _via_costs(self):
        """ViaPointCost factors; a time between two steps targets the interpolated state."""
        out = []
        T = self.horizon
        for v in self.via_points:
            s = min(max(v.time / self.dt, 0.0), float(T))
            lo = int(np.floor(s + 1e-9))
            frac = s - lo
            if frac < 1e-9 or lo >= T:
                lo, frac = min(int(round(s)), T), 0.0
            out.append(ViaPointCost(lo, v.target, v.precision, None if v.indices is None else list(v.indices), frac))
        return out

    def cost(self):
        """The intrinsic cost as a :class:`probmp.inference.QuadraticCost`."""
        R = self._as_matrix(self._R, self._m)
        return QuadraticCost(R=R, Q=self._Q, via_points=self._via_costs())

    # ---- planning --------------------------------------------------------------------------
    def plan(self, x0, x0_cov=None):
        """Plan from the initial state x0 by inference in the PMP's graphical model.

        Parameters
        ----------
        x0 : array (n,)
        x0_cov : array (n, n), optional
            Prior covariance of x_0 in the graph (linear dynamics only).

        Returns
        -------
        probmp.factorgraph.Plan
        """
        x0 = check_array(x0, "x0", shape=(self._n,))
        cost = self.cost()
        d = self.dynamics
        if isinstance(d, LinearGaussianDynamics):
            problem = LinearQuadraticProblem(d.A_, d.B_, a=d.a_, noise_cov=d.noise_cov_, Q=cost.Q, R=cost.R,
                                             x0=x0, x0_cov=x0_cov, via_points=cost.via_points, horizon=self.horizon)
            plan = solve(problem, self.process_noise_in_graph)
        else:
            if x0_cov is not None:
                raise ValueError("x0_cov (a prior on x_0 in the graph) is supported for linear dynamics only")
            prev = getattr(self, "plan_", None)
            u_init = prev.controls if prev is not None and prev.controls.shape == (self.horizon, self._m) else np.zeros((self.horizon, self._m))
            plan = iterative_plan(d, cost, x0, self.horizon, u_init=u_init, max_iter=self.max_iter,
                                  tol=self.tol, process_noise_in_graph=self.process_noise_in_graph,
                                  noise_cov=getattr(d, "noise_cov_", None))
        self.plan_ = plan
        return plan

    def policy(self, x0=None):
        """The feedback controller of the plan from ``x0`` (default: the last plan).

        For linear dynamics the policy does not depend on x0, and a plan from x0 = 0 is made
        when none exists.

        Parameters
        ----------
        x0 : array (n,), optional
            Plan from this initial state first (see :meth:`plan`).

        Returns
        -------
        LinearFeedbackPolicy
        """
        if x0 is not None:
            self.plan(x0)
        elif getattr(self, "plan_", None) is None:
            if not isinstance(self.dynamics, LinearGaussianDynamics):
                raise ValueError("nonlinear dynamics: call plan(x0) or policy(x0) first (the policy depends on x0)")
            self.plan(np.zeros(self._n))
        return LinearFeedbackPolicy(self.plan_.gains, self.plan_.offsets, self.dt, self.control_limits)

    # ---- learnable parameters ----------------------------------------------------------------
    def _param_layout(self):
        layout = []
        for i, v in enumerate(self.via_points):
            layout.append((f"via{i}.time", i, "time", None))
            for j in range(len(v.target)):
                layout.append((f"via{i}.target[{j}]", i, "target", j))
            P = np.asarray(v.precision)
            if P.ndim == 1:
                for j in range(P.size):
                    layout.append((f"via{i}.log_precision[{j}]", i, "log_precision", j))
            else:
                layout.append((f"via{i}.log_precision", i, "log_precision", None))
        if self._R.ndim == 1:
            for j in range(self._R.size):
                layout.append((f"log_control_cost[{j}]", None, "log_control_cost", j))
        else:
            layout.append(("log_control_cost", None, "log_control_cost", None))
        return layout

    def param_names(self):
        """Names of the entries of :meth:`get_params` (list of str)."""
        return [name for name, *_ in self._param_layout()]

    def get_params(self):
        """Flat vector (p,) of via-point times (s), targets, log-precisions, log control cost.

        A scalar or full-matrix precision (or control cost) contributes one log scale
        (log of the scalar, or of the factor multiplying the matrix, 0 initially); a
        diagonal one contributes the log of each entry.
        """
        theta = []
        for name, i, kind, j in self._param_layout():
            if kind == "time":
                theta.append(self.via_points[i].time)
            elif kind == "target":
                theta.append(self.via_points[i].target[j])
            elif kind == "log_precision":
                P = np.asarray(self.via_points[i].precision)
                theta.append(np.log(P[j]) if P.ndim == 1 else (np.log(float(P)) if P.ndim == 0 else 0.0))
            else:
                R = self._R
                theta.append(np.log(R[j]) if R.ndim == 1 else (np.log(float(R)) if R.ndim == 0 else 0.0))
        return np.array(theta, dtype=float)

    def set_params(self, theta):
        """Set the learnable parameters from a flat vector.

        Via-point times are clipped into [dt, T·dt] (policy-search proposals may leave it).
        A full-matrix precision or control cost is multiplied by exp(θ).

        Parameters
        ----------
        theta : array (p,)
            In the layout of :meth:`param_names`.

        Returns
        -------
        self
        """
        layout = self._param_layout()
        theta = check_array(theta, "theta", shape=(len(layout),))
        vias = [dict(time=v.time, target=np.array(v.target, float), precision=np.array(v.precision, float),
                     indices=v.indices) for v in self.via_points]
        R = np.array(self._R, float)
        for value, (name, i, kind, j) in zip(theta, layout):
            if kind == "time":
                vias[i]["time"] = float(np.clip(value, self.dt, self.horizon * self.dt))
            elif kind == "target":
                vias[i]["target"][j] = value
            elif kind == "log_precision":
                P = vias[i]["precision"]
                if P.ndim == 1:
                    P[j] = np.exp(value)
                elif P.ndim == 0:
                    vias[i]["precision"] = np.array(np.exp(value))
                else:
                    vias[i]["precision"] = P * np.exp(value)
            else:
                if R.ndim == 1:
                    R[j] = np.exp(value)
                elif R.ndim == 0:
                    R = np.array(np.exp(value))
                else:
                    R = R * np.exp(value)
        self.via_points = [ViaPoint(v["time"], v["target"], v["precision"] if v["precision"].ndim else float(v["precision"]), v["indices"]) for v in vias]
        self.control_cost = float(R) if R.ndim == 0 else R
        self._validate()
        self.plan_ = None
        return self

    def with_params(self, theta):
        """A copy of this primitive with the parameters ``theta`` (this one is unchanged).

        Parameters
        ----------
        theta : array (p,)

        Returns
        -------
        PlanningMovementPrimitive
        """
        other = copy.copy(self)
        other.plan_ = None
        return other.set_params(theta)

    # ---- model files -------------------------------------------------------------------------
    def to_state(self):
        entry, arrays = io.pack(self.dynamics, "dynamics")
        vias = []
        for i, v in enumerate(self.via_points):
            arrays[f"via{i}/target"] = np.asarray(v.target, float)
            arrays[f"via{i}/precision"] = np.asarray(v.precision, float)
            vias.append({"time": float(v.time), "indices": None if v.indices is None else list(v.indices)})
        arrays["control_cost"] = np.asarray(self._R, float)   # 0-d, (m,) or (m, m)
        if self._Q is not None:
            arrays["state_cost"] = self._Q
        if self.control_limits is not None:
            arrays["control_limits"] = np.asarray(self.control_limits, float)
        params = {"dynamics": entry, "via_points": vias, "dt": self.dt, "horizon": int(self.horizon),
                  "process_noise_in_graph": bool(self.process_noise_in_graph),
                  "max_iter": int(self.max_iter), "tol": float(self.tol)}
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        dynamics = io.unpack(params["dynamics"], arrays, "dynamics")
        vias = []
        for i, v in enumerate(params["via_points"]):
            P = arrays[f"via{i}/precision"]
            vias.append(ViaPoint(v["time"], arrays[f"via{i}/target"], float(P) if P.ndim == 0 else P, v["indices"]))
        R = arrays["control_cost"]
        return cls(dynamics, vias, float(R) if R.ndim == 0 else R, params["dt"], params["horizon"],
                   state_cost=arrays.get("state_cost"), process_noise_in_graph=params["process_noise_in_graph"],
                   control_limits=arrays.get("control_limits"), max_iter=params["max_iter"], tol=params["tol"])
