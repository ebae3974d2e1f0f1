"""Planning movement primitives (PMPs): a movement primitive whose parameters are a graphical model.

A PMP (Rückert, Neumann, Toussaint & Maass 2013; report Sec. 3) holds a dynamics model and an
intrinsic cost — via-points ``ViaPoint(time, target, precision)``, a control cost and an
optional state cost — and obtains its control policy by inference in the graphical model
they define: :meth:`PlanningMovementPrimitive.plan` builds the gtsam factor graph of the
problem (:mod:`probmp.factorgraph`) and eliminates it; for nonlinear dynamics (a model with
``linearize`` other than :class:`probmp.dynamics.LinearGaussianDynamics`) it iterates local
linearisations (:mod:`probmp.inference`). The policy is time-varying affine feedback,
u_t = K_t x_t + k_t (:class:`probmp.feedback.LinearFeedbackPolicy`), so the primitive corrects the state only
where the cost makes it matter — the minimum-intervention principle.

For policy search the learnable parameters — via-point times, targets, log-precisions and
the log control cost — are a flat vector θ (:meth:`~PlanningMovementPrimitive.get_theta`,
:meth:`~PlanningMovementPrimitive.set_theta`, :meth:`~PlanningMovementPrimitive.theta_names`);
``get_params``/``set_params`` are scikit-learn's, over the constructor arguments.
A via-point time between two steps targets the linearly interpolated state
(1 − f) x_s + f x_{s+1} (a factor on both), so the plan is continuous in the time parameter.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from . import io
from .dynamics import LinearGaussianDynamics
from .elimination import solve
from .factorgraph import LinearQuadraticProblem, ViaPointCost
from .feedback import LinearFeedbackPolicy, check_control_limits
from .inference import QuadraticCost, iterative_plan
from .linalg import check_indices, eig_psd
from .validation import MAX_STEPS, check_array, check_int, check_positive, check_spd

__all__ = ["ViaPoint", "PlanningMovementPrimitive"]

_PARAM_NAMES = ("dynamics", "via_points", "control_cost", "dt", "horizon", "state_cost",
                "process_noise_in_graph", "control_limits", "max_iter", "tol")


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

    The time (finite, > 0), the target (finite, 1-D) and the precision (finite; a scalar or
    diagonal > 0) are checked here, naming the field; the indices, the target's length and
    a full precision's definiteness against the primitive in
    :class:`PlanningMovementPrimitive`.
    """

    time: float
    target: object
    precision: object
    indices: object = None

    def __post_init__(self):
        check_positive(self.time, "time")
        check_array(self.target, "target", ndim=1)
        P = check_array(self.precision, "precision")
        if P.ndim > 2 or (P.ndim <= 1 and np.any(P <= 0)):
            raise ValueError(f"precision must be a scalar > 0, a positive (k,) diagonal or a (k, k) matrix, got {self.precision!r}")


@io.register
class PlanningMovementPrimitive(BaseEstimator):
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
    plan_ : probmp.elimination.Plan
        The last plan (made by :meth:`plan`, or by :meth:`policy`).

    Notes
    -----
    The constructor stores its arguments unchanged (scikit-learn's rule; ``clone`` copies
    the dynamics model with them); they are checked when first used — by :meth:`plan`,
    :meth:`policy`, :meth:`cost`, the θ methods or :meth:`to_state` — and again after a
    parameter is replaced (``set_params``, :meth:`set_theta`). Replace parameters rather
    than mutating them in place.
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

    # ---- validation and the cost ---------------------------------------------------------
    def _spec(self):
        """The checked parameters (n, m, dt, R, Q, via_points), recomputed when one is replaced."""
        params = tuple(getattr(self, name) for name in _PARAM_NAMES)
        cache = self.__dict__.get("_spec_cache")
        if cache is not None and all(a is b for a, b in zip(cache[0], params)):
            return cache[1]
        d = self.dynamics
        if not (hasattr(d, "predict") and hasattr(d, "n_states_") and hasattr(d, "n_controls_")):
            raise TypeError(f"dynamics must be a fitted dynamics model (predict, n_states_, n_controls_), got {type(d).__name__}")
        if not isinstance(d, LinearGaussianDynamics) and not hasattr(d, "linearize"):
            raise TypeError(f"nonlinear dynamics {type(d).__name__} must provide linearize(X, U)")
        dt = check_positive(self.dt, "dt")
        horizon = check_int(self.horizon, "horizon (the number of steps T, e.g. int(round(duration / dt)))", minimum=1,
                            maximum=MAX_STEPS)
        n, m = int(d.n_states_), int(d.n_controls_)
        check_int(self.max_iter, "max_iter", minimum=1)
        check_positive(self.tol, "tol", strict=False)
        check_control_limits(self.control_limits, m)
        R = self._check_weight(self.control_cost, m, "control_cost", strict=True)
        if self.state_cost is None:
            Q = None
        else:
            Q = self._as_matrix(self._check_weight(self.state_cost, n, "state_cost", strict=False), n)
        if isinstance(self.via_points, ViaPoint):
            raise TypeError("via_points must be a list of ViaPoint, got a single ViaPoint; wrap it in a list")
        if not isinstance(self.via_points, (list, tuple)):
            raise TypeError(f"via_points must be a list of ViaPoint, got {type(self.via_points).__name__}")
        vias = [self._check_via(v, i, n, dt, horizon) for i, v in enumerate(self.via_points)]
        spec = SimpleNamespace(n=n, m=m, dt=dt, horizon=horizon, R=R, Q=Q, via_points=vias)
        self._spec_cache = (params, spec)
        return spec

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
        eig_psd(W, name)
        return W

    @staticmethod
    def _as_matrix(W, k):
        return float(W) * np.eye(k) if W.ndim == 0 else (np.diag(W) if W.ndim == 1 else W)

    def _check_via(self, v, i, n, dt, horizon):
        if not isinstance(v, ViaPoint):
            raise TypeError(f"via_points[{i}] must be a ViaPoint, got {type(v).__name__}")
        idx = check_indices(v.indices, n, f"via_points[{i}].indices")
        k = idx.size
        idx = None if v.indices is None else tuple(int(j) for j in idx)
        time = check_positive(v.time, f"via_points[{i}].time")
        if time > horizon * dt * (1 + 1e-12):
            raise ValueError(f"via_points[{i}].time must lie in (0, {horizon * dt:g}] seconds, got {v.time!r}")
        target = check_array(v.target, f"via_points[{i}].target", shape=(k,))
        P = self._check_weight(v.precision, k, f"via_points[{i}].precision", strict=True)
        return ViaPoint(time, target, P, idx)

    def _via_costs(self, spec):
        """ViaPointCost factors; a time between two steps targets the interpolated state."""
        out = []
        T = spec.horizon
        for v in spec.via_points:
            s = min(max(v.time / spec.dt, 0.0), float(T))
            lo = int(np.floor(s + 1e-9))
            frac = s - lo
            if frac < 1e-9 or lo >= T:
                lo, frac = min(int(round(s)), T), 0.0
            out.append(ViaPointCost(lo, v.target, v.precision, None if v.indices is None else list(v.indices), frac))
        return out

    def cost(self):
        """The intrinsic cost as a :class:`probmp.inference.QuadraticCost`."""
        spec = self._spec()
        R = self._as_matrix(spec.R, spec.m)
        return QuadraticCost(R=R, Q=spec.Q, via_points=self._via_costs(spec))

    # ---- planning --------------------------------------------------------------------------
    def plan(self, x0, x0_cov=None, u_init=None):
        """Plan from the initial state x0 by inference in the PMP's graphical model.

        The plan depends only on the parameters and the arguments: nothing of an earlier
        plan is reused (pass ``u_init`` to warm-start the iterative planner explicitly).

        Parameters
        ----------
        x0 : array (n,)
        x0_cov : array (n, n), optional
            Prior covariance of x_0 in the graph (linear dynamics only).
        u_init : array (T, m), optional
            Initial controls of the iterative planner (nonlinear dynamics only); zeros
            by default.

        Returns
        -------
        probmp.elimination.Plan
        """
        spec = self._spec()
        x0 = check_array(x0, "x0", shape=(spec.n,))
        cost = self.cost()
        d = self.dynamics
        T = spec.horizon
        if isinstance(d, LinearGaussianDynamics):
            if u_init is not None:
                raise ValueError("u_init (a warm start of the iterative planner) is for nonlinear dynamics only")
            problem = LinearQuadraticProblem(d.A_, d.B_, a=d.a_, noise_cov=d.noise_cov_, Q=cost.Q, R=cost.R,
                                             x0=x0, x0_cov=x0_cov, via_points=cost.via_points, horizon=T)
            plan = solve(problem, self.process_noise_in_graph)
        else:
            if x0_cov is not None:
                raise ValueError("x0_cov (a prior on x_0 in the graph) is supported for linear dynamics only")
            u_init = np.zeros((T, spec.m)) if u_init is None else check_array(u_init, "u_init", shape=(T, spec.m))
            plan = iterative_plan(d, cost, x0, T, u_init=u_init, max_iter=self.max_iter,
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
        probmp.feedback.LinearFeedbackPolicy

        Raises
        ------
        sklearn.exceptions.NotFittedError
            For nonlinear dynamics without ``x0`` before any plan.
        """
        spec = self._spec()
        if x0 is not None:
            self.plan(x0)
        elif getattr(self, "plan_", None) is None:
            if not isinstance(self.dynamics, LinearGaussianDynamics):
                raise NotFittedError("nonlinear dynamics: call plan(x0) or policy(x0) first (the policy depends on x0)")
            self.plan(np.zeros(spec.n))
        return LinearFeedbackPolicy(self.plan_.gains, self.plan_.offsets, spec.dt, self.control_limits)

    # ---- learnable parameters ----------------------------------------------------------------
    def _theta_layout(self, spec):
        layout = []
        for i, v in enumerate(spec.via_points):
            layout.append((f"via{i}.time", i, "time", None))
            for j in range(len(v.target)):
                layout.append((f"via{i}.target[{j}]", i, "target", j))
            P = np.asarray(v.precision)
            if P.ndim == 1:
                for j in range(P.size):
                    layout.append((f"via{i}.log_precision[{j}]", i, "log_precision", j))
            else:
                layout.append((f"via{i}.log_precision", i, "log_precision", None))
        if spec.R.ndim == 1:
            for j in range(spec.R.size):
                layout.append((f"log_control_cost[{j}]", None, "log_control_cost", j))
        else:
            layout.append(("log_control_cost", None, "log_control_cost", None))
        return layout

    def theta_names(self):
        """Names of the entries of :meth:`get_theta` (list of str), e.g. ``"via0.time"``,
        ``"via0.target[1]"``, ``"via1.log_precision[0]"``, ``"log_control_cost"``."""
        return [name for name, *_ in self._theta_layout(self._spec())]

    def get_theta(self):
        """Flat vector θ (p,) of via-point times (s), targets, log-precisions, log control cost.

        A scalar or full-matrix precision (or control cost) contributes one log scale
        (log of the scalar, or of the factor multiplying the matrix, 0 initially); a
        diagonal one contributes the log of each entry.

        Returns
        -------
        array (p,)
            In the layout of :meth:`theta_names`.
        """
        spec = self._spec()
        theta = []
        for name, i, kind, j in self._theta_layout(spec):
            if kind == "time":
                theta.append(spec.via_points[i].time)
            elif kind == "target":
                theta.append(spec.via_points[i].target[j])
            elif kind == "log_precision":
                P = np.asarray(spec.via_points[i].precision)
                theta.append(np.log(P[j]) if P.ndim == 1 else (np.log(float(P)) if P.ndim == 0 else 0.0))
            else:
                R = spec.R
                theta.append(np.log(R[j]) if R.ndim == 1 else (np.log(float(R)) if R.ndim == 0 else 0.0))
        return np.array(theta, dtype=float)

    def set_theta(self, theta):
        """Set the learnable parameters from a flat vector θ.

        Via-point times are clipped into [dt, T·dt] (policy-search proposals may leave it).
        A full-matrix precision or control cost is multiplied by exp(θ).

        Parameters
        ----------
        theta : array (p,)
            In the layout of :meth:`theta_names`.

        Returns
        -------
        self
        """
        spec = self._spec()
        layout = self._theta_layout(spec)
        theta = check_array(theta, "theta", shape=(len(layout),))
        vias = [dict(time=v.time, target=np.array(v.target, float), precision=np.array(v.precision, float),
                     indices=v.indices) for v in spec.via_points]
        R = np.array(spec.R, float)
        with np.errstate(over="ignore"):
            self._apply_theta(theta, layout, spec, vias, R)
        return self

    def _apply_theta(self, theta, layout, spec, vias, R):
        """Write θ into the via points and control cost; on a bad θ (an exponent that
        overflows, a non-positive precision) raise and leave the primitive as it was."""
        for value, (name, i, kind, j) in zip(theta, layout):
            if kind == "time":
                vias[i]["time"] = float(np.clip(value, spec.dt, spec.horizon * spec.dt))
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
        saved = {name: self.__dict__[name] for name in ("via_points", "control_cost", "_spec_cache", "plan_")
                 if name in self.__dict__}
        try:
            via_points = [ViaPoint(v["time"], v["target"], v["precision"] if v["precision"].ndim else float(v["precision"]),
                                   v["indices"]) for v in vias]
        except ValueError as exc:   # (nothing changed yet)
            raise ValueError(f"theta gives an invalid via point: {exc}") from exc
        self.via_points = via_points
        self.control_cost = float(R) if R.ndim == 0 else R
        try:
            self._spec()
        except (ValueError, TypeError) as exc:
            for name in ("via_points", "control_cost", "_spec_cache", "plan_"):
                self.__dict__.pop(name, None)
            self.__dict__.update(saved)
            raise ValueError(f"theta gives an invalid primitive ({exc}); the primitive is unchanged") from exc
        self.plan_ = None

    def with_theta(self, theta):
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
        return other.set_theta(theta)

    # ---- model files -------------------------------------------------------------------------
    def to_state(self):
        spec = self._spec()
        entry, arrays = io.pack(self.dynamics, "dynamics")
        vias = []
        for i, v in enumerate(spec.via_points):
            arrays[f"via{i}/target"] = np.asarray(v.target, float)
            arrays[f"via{i}/precision"] = np.asarray(v.precision, float)
            vias.append({"time": float(v.time), "indices": None if v.indices is None else list(v.indices)})
        arrays["control_cost"] = np.asarray(spec.R, float)   # 0-d, (m,) or (m, m)
        if spec.Q is not None:
            arrays["state_cost"] = spec.Q
        if self.control_limits is not None:
            arrays["control_limits"] = np.asarray(self.control_limits, float)
        params = {"dynamics": entry, "via_points": vias, "dt": spec.dt, "horizon": spec.horizon,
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
