"""Learned control Lyapunov functions: WSAQF (CLF-DM) and the certified GMR field ``CLFDS``.

A quadratic Lyapunov function V = (ξ − ξ*)ᵀP(ξ − ξ*) forces a certified DS to cut across
demonstrations that move away from the target in P's metric (LASA's BendedLine, the Leaf
shapes). CLF-DM (Khansari-Zadeh & Billard, RAS 62(6), 2014) learns V from the
demonstrations first, as a weighted sum of asymmetric quadratic functions (WSAQF); with
x = ξ − ξ*,

    V(x) = xᵀ P₀ x + Σ_{l=1}^{L} β_l(x) ψ_l(x)²,   ψ_l(x) = xᵀ P_l (x − μ_l),
    β_l(x) = 1 if ψ_l(x) ≥ 0 else 0,

with P₀ ≻ 0 and P_l ⪰ 0 symmetric. Its gradient is analytic and continuous (a term
switches on where its value is zero):

    ∇V(x) = 2 P₀ x + Σ_l 2 max(ψ_l, 0) P_l (2x − μ_l).

Properties (checked analytically, and by the tests on dense samples):

* positive definite and radially unbounded: V(x) ≥ λ_min(P₀)‖x‖², V(0) = 0;
* the gradient vanishes only at the target: xᵀ∇V = 2xᵀP₀x + Σ_l 2 max(ψ_l, 0)(xᵀP_l x + ψ_l)
  ≥ 2λ_min(P₀)‖x‖² > 0 for x ≠ 0, since xᵀP_l(2x − μ_l) = xᵀP_l x + ψ_l; V has no other
  critical point, so the stabilizing command of :mod:`ds.stabilizer` applies to it;
* xᵀ∇V ≥ 2V: xᵀ∇V − 2V = Σ_l 2 max(ψ_l, 0) xᵀP_l x ≥ 0. A bound V̇ ≤ −λ‖∇V‖‖x‖ (the
  rate term of the command) therefore gives V̇ ≤ −λxᵀ∇V ≤ −2λV: V decays at least as
  e^{−2λt}, as ½‖x‖² does for the report's V;
* V is convex: xᵀP₀x is, each ψ_l is (P_l ⪰ 0), and t ↦ max(t, 0)² is convex and
  non-decreasing, so max(ψ_l, 0)² is convex. Its largest value over a box is therefore
  taken at one of the box's 2^d corners (:meth:`WSAQF.box_maximum`), exactly.

Fitting (:class:`WSAQF`) is a constrained optimisation over P₀ ≻ 0 (normalised to
trace d, λ_min(P₀) ≥ 1/4 in scaled coordinates), P_l ⪰ 0 and c_l = P_l μ_l (bounded):
the constraints hold by the parameterisation P = LLᵀ (+ εI for P₀), the start is the convex LPV-DS estimate of a quadratic P₀
(:func:`ds.lyapunov.estimate_lyapunov`, cvxpy + Clarabel) and the nonconvex objective is
minimised by scipy's L-BFGS-B from ``n_init`` starts. The objective is the speed-weighted
mean squared violation of a decrease along the demonstrations,

    J = Σ_i ‖ξ̇_i‖² max(0, cos∠(∇V(ξ_i), ξ̇_i) + m)² / Σ_i ‖ξ̇_i‖²,

m = ``margin``: roughly the mean squared correction (relative to the RMS speed) that the
stabilizer has to apply to a field that reproduces the demonstrations — the accuracy it
costs. (CLF-DM's own objective penalises the positive part of the cosine; the margin and
the weights make the objective match the velocity RMSE the benchmark measures.)

:class:`CLFDS` is the certified model: GMR on [ξ, ξ̇] (:class:`probmp.gmm.GaussianMixture`,
scaled as :class:`ds.seds.SEDS` scales its data), made globally asymptotically stable by
the stabilizing command for the learned V (:func:`ds.stabilizer.stabilizing_command`, the
report's Eqs. 4-7 generalised), with the decay term that fixes the certified rate of V in the
demonstrations' time scale: from anywhere in a box twice the demonstrations' extent, within 1% of
the extent of the target after 3 mean durations (see :class:`CLFDS`).

The module holds one concept — a learned V and the DS it certifies — and is longer than
the usual 500 lines because CLFDS writes its one-point command out (the query-cost budget)
and carries its own V-monotone step rule and model-file state.
"""

from __future__ import annotations

import time

import numpy as np
from sklearn.base import BaseEstimator

from ds._clf_kernels import stabilized_field
from ds.base import STEP_RULES, DynamicalSystem
from ds.lyapunov import ShapedRate, demonstration_duration, estimate_lyapunov
from ds.stabilizer import check_points, direction_form_field
from probmp.io import register
from probmp.validation import check_array, check_demos, check_fitted, check_int, check_positive, check_random_state

__all__ = ["WSAQF", "CLFDS"]

_MIN_EIG_P0 = 0.25      # P₀ = (1 − a) d LLᵀ/trace(LLᵀ) + a I: trace d and λ_min(P₀) ≥ a (a bounded condition
#                         number: a decreasing V then keeps a path within √(cond) of its start's distance)
_CANDIDATES = 16        # random starts drawn per optimised start of the WSAQF fit
_MAX_SAMPLES = 400      # at most about this many samples enter the Lyapunov fit
_REG = 1e-3            # weight of the penalty Σ_l ‖P_l‖²_F (scaled coordinates, trace P₀ = d)
_FACTOR_BOUND = 3.0     # |entries of the Cholesky factor of P_l| ≤ this (scaled coordinates): λ_max(P_l) ≤ d²·this²
_LINEAR_BOUND = 16.0    # |entries of c_l = P_l μ_l| ≤ this (scaled coordinates, where λ_min(P₀) ≥ 1/4)
_END_TOL = 1e-2         # demos "end at a common point" within this fraction of the data extent


def _wsaqf_value(x, P0, P, c):
    """V(x) of the WSAQF, x relative to the target.

    Parameters
    ----------
    x : ndarray (n, d)
        ξ − ξ*.
    P0 : ndarray (d, d)
        Symmetric positive definite.
    P : ndarray (L, d, d)
        Symmetric positive semidefinite.
    c : ndarray (L, d)
        Linear coefficients c_l = P_l μ_l of the asymmetric terms, ψ_l(x) = xᵀP_l x − c_lᵀx.

    Returns
    -------
    ndarray (n,)
    """
    v = np.einsum("ni,ij,nj->n", x, P0, x)
    if len(P):
        psi = np.einsum("ni,lij,nj->ln", x, P, x) - c @ x.T
        v = v + np.sum(np.maximum(psi, 0.0) ** 2, axis=0)
    return v


def _wsaqf_value_gradient(x, P0, P, c, scale=None):
    """V(x) and ∇V(x) (analytic) of the WSAQF in one pass, x relative to the target; same
    arguments as :func:`_wsaqf_value`; returns (n,) and (n, d).

    With ``scale`` (n,) s > 0, x holds directions x̃ = (ξ − ξ*)/s and the result is (Ṽ, ∇̃)
    with V = s²Ṽ and ∇V = s∇̃: the formulas with P_l x̃ replaced by s P_l x̃ (ψ_l = s ψ̃_l).
    """
    P0x = x @ P0
    v = np.einsum("ni,ni->n", x, P0x)
    g = 2.0 * P0x
    if len(P):
        Px = np.einsum("lij,nj->lni", P, x)                      # P_l x
        if scale is not None:
            Px = Px * scale[None, :, None]
        psi = np.maximum(np.einsum("ni,lni->ln", x, Px) - c @ x.T, 0.0)   # (L, n)
        v = v + np.sum(psi * psi, axis=0)
        g = g + np.einsum("ln,lni->ni", 2.0 * psi, 2.0 * Px - c[:, None, :])
    return v, g


def _wsaqf_gradient(x, P0, P, c):
    """∇V(x) of the WSAQF (analytic), (n, d); see :func:`_wsaqf_value_gradient`."""
    return _wsaqf_value_gradient(x, P0, P, c)[1]


def _unpack(theta, d, L):
    """θ -> (P₀, P, c): the parameterisation that keeps P₀ ≻ 0 (trace d) and P_l ⪰ 0."""
    tril = np.tril_indices(d)
    m = len(tril[0])
    C = np.zeros((d, d))
    C[tril] = theta[:m]
    M = C @ C.T
    P0 = (1.0 - _MIN_EIG_P0) * d * M / max(np.trace(M), 1e-300) + _MIN_EIG_P0 * np.eye(d)
    P = np.empty((L, d, d))
    c = np.empty((L, d))
    pos = m
    for l in range(L):
        C = np.zeros((d, d))
        C[tril] = theta[pos:pos + m]
        P[l] = C @ C.T
        c[l] = theta[pos + m:pos + m + d]
        pos += m + d
    return P0, P, c


def _objective(theta, x, vhat, w, margin, d, L):
    P0, P, c = _unpack(theta, d, L)
    g = _wsaqf_gradient(x, P0, P, c)
    gn = np.sqrt(np.einsum("ij,ij->i", g, g))
    cos = np.einsum("ij,ij->i", g, vhat) / np.maximum(gn, 1e-300)
    # the penalty keeps the asymmetric terms from dominating P₀ (a steep, narrow valley of V
    # makes its gradient turn over a tiny distance, which a fixed-step integrator cannot follow)
    return float(np.dot(w, np.maximum(cos + margin, 0.0) ** 2) + _REG * np.sum(P * P))


@register
class WSAQF(BaseEstimator):
    """Weighted sum of asymmetric quadratic functions, a Lyapunov function learned from demos.

    Parameters
    ----------
    n_asymmetric : int
        Number L of asymmetric terms (0 gives a quadratic V, the LPV-DS estimate).
    margin : float
        m ≥ 0 of the objective: the cosine between ∇V and each demonstrated velocity should
        be below −m.
    n_init : int
        Starts of the nonconvex optimisation (the best is kept).
    max_iter : int
        L-BFGS-B iterations per start.
    random_state : None, int or numpy.random.Generator
        Seed of the starts (μ_l drawn among the demonstrated positions).

    Attributes
    ----------
    P0_ : ndarray (d, d)
        P₀ in the data's units.
    P_ : ndarray (L, d, d)
        P_l in the data's units.
    c_ : ndarray (L, d)
        c_l = P_l μ_l, the linear coefficients of ψ_l (the target at the origin), data units.
    target_ : ndarray (d,)
        ξ*, the unique minimum.
    violation_ : float
        Fraction of the (subsampled, moving) demonstrated samples along which V increases.
    objective_ : float
        Final J.
    n_features_in_ : int
        d.
    """

    state_version = 2   # 1 stored the centres μ_l ("mu"); 2 stores c_l = P_l μ_l ("c")

    def __init__(self, n_asymmetric=3, margin=0.1, n_init=2, max_iter=100, random_state=None):
        self.n_asymmetric = n_asymmetric
        self.margin = margin
        self.n_init = n_init
        self.max_iter = max_iter
        self.random_state = random_state

    def fit(self, X, Xdot, target=None):
        """Fit V to demonstrated positions and velocities.

        Parameters
        ----------
        X : array_like (n, d), or list of (n_i, d) demonstrations
            Positions ξ.
        Xdot : same structure as X
            Velocities ξ̇.
        target : array_like (d,), optional
            ξ*; by default the mean end point of the demonstrations (the last row of X for
            a single array).

        Returns
        -------
        self
        """
        from scipy.optimize import minimize

        L = check_int(self.n_asymmetric, "n_asymmetric", minimum=0, maximum=50)
        margin = check_positive(self.margin, "margin", strict=False)
        n_init = check_int(self.n_init, "n_init", minimum=1, maximum=100)
        max_iter = check_int(self.max_iter, "max_iter", minimum=0, maximum=10**5)
        if isinstance(X, np.ndarray) and X.ndim == 2:
            X, Xdot = [X], [Xdot]
        Xs = check_demos(X, "X", min_steps=1)
        d = Xs[0].shape[1]
        Vs = check_demos(Xdot, "Xdot", n_dims=d, min_steps=1)
        if len(Xs) != len(Vs) or any(a.shape != b.shape for a, b in zip(Xs, Vs)):
            raise ValueError("X and Xdot must hold the same number of samples in the same shapes")
        target = np.mean([a[-1] for a in Xs], axis=0) if target is None else \
            check_array(target, "target", shape=(d,))
        rng = check_random_state(self.random_state)
        x = np.concatenate(Xs) - target
        v = np.concatenate(Vs)
        s = float(np.sqrt(np.mean(np.sum(x * x, axis=1))))
        if not s > 0:
            raise ValueError("X must not lie entirely at the target")
        nx = np.linalg.norm(x, axis=1)
        nv = np.linalg.norm(v, axis=1)
        keep = (nx > 1e-6 * nx.max()) & (nv > 1e-6 * max(nv.max(), 1e-300))
        if not np.any(keep):
            raise ValueError("Xdot must hold moving samples away from the target")
        x, v, nv = x[keep] / s, v[keep], nv[keep]
        idx = np.unique(np.linspace(0, len(x) - 1, min(len(x), _MAX_SAMPLES)).round().astype(int))
        x, v, nv = x[idx], v[idx], nv[idx]
        vhat = v / nv[:, None]
        w = nv**2 / np.sum(nv**2)
        # start: the convex LPV-DS estimate of a quadratic V (cvxpy + Clarabel)
        P_lpv = estimate_lyapunov(x, v) if d > 1 else np.eye(1)
        C0 = np.linalg.cholesky(P_lpv + 1e-9 * np.eye(d))
        tril = np.tril_indices(d)
        # bounds that keep V well conditioned beside P₀: without them μ_l ran off far beyond
        # the data (on BendedLine to 50 times its extent), ψ_l became nearly linear and its
        # square a half-space cliff 10⁴ times steeper than xᵀP₀x, a crease narrower than a
        # rollout step across which ∇V turned by 90° or more and fixed-step paths stalled.
        # With c_l = P_l μ_l as the parameter, that half-space limit is reached with bounded
        # parameters, and the bounds fix how steep it may be.
        m_tril = len(tril[0])
        bounds = [(None, None)] * m_tril
        for _ in range(L):
            bounds += [(-_FACTOR_BOUND, _FACTOR_BOUND)] * m_tril + [(-_LINEAR_BOUND, _LINEAR_BOUND)] * d
        # the objective has many local minima: draw _CANDIDATES·n_init random starts and
        # optimise the n_init with the lowest objective
        starts = []
        for _ in range(_CANDIDATES * n_init):
            theta = [C0[tril]]
            for _ in range(L):
                C = np.eye(d) * rng.uniform(0.2, 1.0) + 0.1 * np.tril(rng.normal(size=(d, d)))
                C = np.clip(C, -_FACTOR_BOUND, _FACTOR_BOUND)
                theta += [C[tril], rng.uniform(-_LINEAR_BOUND, _LINEAR_BOUND, size=d)]
            theta = np.concatenate(theta)
            starts.append((_objective(theta, x, vhat, w, margin, d, L), len(starts), theta))
        starts.sort(key=lambda s: s[:2])
        best = None
        for _, _, theta in starts[:n_init]:
            if max_iter > 0:
                res = minimize(_objective, theta, args=(x, vhat, w, margin, d, L), method="L-BFGS-B",
                               bounds=bounds, options={"maxiter": max_iter})
                theta = res.x
            J = _objective(theta, x, vhat, w, margin, d, L)
            if best is None or J < best[0]:
                best = (J, theta)
        J, theta = best
        P0, P, c = _unpack(theta, d, L)
        g = _wsaqf_gradient(x, P0, P, c)
        self.violation_ = float(np.mean(np.einsum("ij,ij->i", g, v) > 0))
        self.objective_ = J
        # back to the data's units: V_data(ξ) = V(x/s), exactly
        self.P0_ = P0 / s**2
        self.P_ = P / s**2
        self.c_ = c / s
        self.target_ = np.asarray(target, dtype=float)
        self.n_features_in_ = d
        return self

    def _check_fitted(self):
        if getattr(self, "P0_", None) is None:
            check_fitted(self, "P0_")

    def value(self, X):
        """V(ξ), (n, d) -> (n,); 0 only at the target."""
        self._check_fitted()
        X = check_points(X, self.n_features_in_)
        return _wsaqf_value(X - self.target_, self.P0_, self.P_, self.c_)

    def gradient(self, X):
        """∇V(ξ) (analytic), (n, d) -> (n, d); zero only at the target."""
        self._check_fitted()
        X = check_points(X, self.n_features_in_)
        return _wsaqf_gradient(X - self.target_, self.P0_, self.P_, self.c_)

    def lower_bound(self):
        """λ_min(P₀): V(ξ) ≥ λ_min(P₀)‖ξ − ξ*‖² (positive definite, radially unbounded)."""
        self._check_fitted()
        return float(np.linalg.eigvalsh(self.P0_)[0])

    def box_maximum(self, lo, hi):
        """max V over the box lo ≤ ξ ≤ hi, exactly: V is convex, so the maximum is at a corner.

        Parameters
        ----------
        lo, hi : array_like (d,)
            Opposite corners of the box.

        Returns
        -------
        float
        """
        self._check_fitted()
        lo = check_array(lo, "lo", shape=(self.n_features_in_,))
        hi = check_array(hi, "hi", shape=(self.n_features_in_,))
        d = self.n_features_in_
        bits = (np.arange(2**d)[:, None] >> np.arange(d)) & 1
        return float(np.max(self.value(np.where(bits == 1, hi, lo))))

    def to_state(self):
        self._check_fitted()
        params = {"n_asymmetric": int(self.n_asymmetric), "margin": float(self.margin), "n_init": int(self.n_init),
                  "max_iter": int(self.max_iter),
                  "random_state": self.random_state if isinstance(self.random_state, (int, type(None))) else None,
                  "violation_": self.violation_, "objective_": self.objective_}
        return params, {"P0": self.P0_, "P": self.P_, "c": self.c_, "target": self.target_}

    @classmethod
    def upgrade_state(cls, version, params, arrays):
        """Layout 1 -> 2: the centres μ_l become the linear coefficients c_l = P_l μ_l."""
        if version == 1:
            arrays = dict(arrays)
            mu = check_array(arrays.pop("mu"), "mu", ndim=2)
            arrays["c"] = np.einsum("lij,lj->li", check_array(arrays["P"], "P", ndim=3), mu)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        model = cls(**{k: params[k] for k in ("n_asymmetric", "margin", "n_init", "max_iter", "random_state")})
        target = check_array(arrays["target"], "target", ndim=1)
        d = target.shape[0]
        model.P0_ = check_array(arrays["P0"], "P0", shape=(d, d))
        model.P_ = check_array(arrays["P"], "P", shape=(None, d, d))
        model.c_ = check_array(arrays["c"], "c", shape=(len(model.P_), d))
        if np.linalg.eigvalsh(0.5 * (model.P0_ + model.P0_.T))[0] <= 0:
            raise ValueError("model file holds a WSAQF whose P0 is not positive definite")
        if len(model.P_) and np.linalg.eigvalsh(0.5 * (model.P_ + np.swapaxes(model.P_, 1, 2)))[:, 0].min() < \
                -1e-12 * np.abs(model.P_).max():
            raise ValueError("model file holds a WSAQF with an indefinite P_l")
        model.target_ = target
        model.n_features_in_ = d
        model.violation_ = float(params["violation_"])
        model.objective_ = float(params["objective_"])
        return model


@register
class CLFDS(DynamicalSystem):
    """GMR made globally asymptotically stable by a learned Lyapunov function (CLF-DM).

    ξ̇ = F(ξ) = f(ξ) + u(ξ, f(ξ)) with f the GMR of ξ̇ on ξ (K Gaussians on [ξ, ξ̇], fitted
    by EM in coordinates scaled as :class:`ds.seds.SEDS` scales them), V a :class:`WSAQF`
    learned from the same demonstrations, and u the stabilizing command of
    :mod:`ds.stabilizer` for V (the report's Eqs. 4-7 with ξ̄ the unit gradient of V) with
    its decay term ρ:

        α = ḡᵀ f,  α' = α + ρV/‖∇V‖,  u = −φ(α')(α' + κ_ξ e^{−σ_ξ‖ξ − ξ*‖}) ḡ,
        V̇ = ∇VᵀF ≤ −ρV < 0   for every ξ ≠ ξ*.

    u is zero wherever GMR already decreases V at the rate ρ with the margin π/τ
    (α' < −π/τ), so the model is GMR along the demonstrations wherever they do.

    The rate, in the demonstrations' time units. Let T be the demonstrations' mean duration
    (``duration_``; (n_i − 1)·``dt`` when ``fit`` is given dt), E their extent (largest range
    of the training positions over the dimensions), B the box of side ``box`` times their
    bounding box about its centre (the benchmark's box of random starts), ε = ``tolerance``·E
    and H = ``horizon``·T. The two bounds of V that the rate needs are computed at fit time:

        c₁‖ξ − ξ*‖² ≤ V(ξ)  everywhere,  c₁ = λ_min(P₀) (WSAQF, module docstring);
        V(ξ) ≤ V̄ on B,  V̄ = max of V over B's corners (exact: V is convex),

    (``lyapunov_bounds_``: c₁, V̄, V_ε = c₁ε², c₂ = V̄ / min over B's corners of
    ‖ξ − ξ*‖², and V_d, the largest V at a training position). The command enforces
    V̇ ≤ −ρ(V)·V with the rate

        ρ(V) = ρ₀ (V_d/V)^β  for V ≤ V_d,   ρ(V) = ρ₀ (V/V_d)^γ  for V ≥ V_d,

    β = ``exponent``, γ = ``far_exponent`` (continuous, ≥ ρ₀ everywhere: at least an
    exponential decay of V at the rate ρ₀, ``decay_rate_`` in 1/s, ``decay_rate_T_`` = ρ₀·T
    in units of 1/T). Its shape follows the demonstrations: their own rate −V̇/V grows as
    they approach the target (they stop there), and beyond V_d there are no demonstrations
    to reproduce, so the rate is lowest where the demonstrations start. ρ₀ is the smallest
    rate that meets the horizon: with the time-to-go

        G(V) = ∫_{V_ε}^{V} dW / (ρ(W) W)
             = ((V/V_d)^β − (V_ε/V_d)^β) / (βρ₀)                        for V ≤ V_d,
             = G(V_d) + (1 − (V/V_d)^{−γ}) / (γρ₀)                       for V ≥ V_d,

    ρ₀ is chosen so that G(V̄) = H. (Measured with ``benchmarks/lasa.py --model clfds``, seed
    0: the mean test velocity RMSE over the 26 single-pattern shapes is 4.54 with the rate
    ρ₀(V̄/V)^{0.2} and 4.13 with this shape, GMR 4.03; a constant rate ρ₀ = ln(V̄/V_ε)/H,
    tried on four shapes, gave 4.73, 7.13, 3.71 and 8.84 on Line, Saeghe, BendedLine and
    Angle against GMR's 4.35, 5.08, 2.81 and 6.34.)

    Claim: every path from ξ(0) ∈ B has ‖ξ(t) − ξ*‖ ≤ ε for all t ≥ H. Proof: along it
    d G(V)/dt = V̇ / (ρ(V)V) ≤ −1, so G(V(H)) ≤ G(V(0)) − H ≤ G(V̄) − H = 0 (V(0) ≤ V̄ as V
    is convex, G increasing), i.e. V(H) ≤ V_ε = c₁ε²; V does not increase afterwards, and
    c₁‖ξ − ξ*‖² ≤ V. The claim is about the exact flow; :meth:`rollout` integrates it with
    fixed steps whose decrease of V is checked against G (:meth:`_step`).

    Status (issue 22): ``benchmarks/lasa.py --model clfds`` prints the accuracy, the bounds
    and the convergence from random starts in B after H per shape; measured numbers are in
    the issue's notes (a docstring does not keep them current).

    Parameters
    ----------
    n_components : int
        K, Gaussians of the GMR.
    n_asymmetric : int
        L, asymmetric terms of the WSAQF.
    lyapunov_margin : float
        ``margin`` of the WSAQF fit (cosine margin of the decrease along the demos).
    horizon : float
        H/T > 0: paths from the box reach the tolerance within this many mean durations.
    exponent : float
        β in (0, 1]: the rate grows as (V_d/V)^β below V_d.
    far_exponent : float
        γ ≥ 0: the rate grows as (V/V_d)^γ above V_d.
    tolerance : float
        ε/E in (0, 1): the distance from the target, relative to the extent, reached by H.
    box : float
        Side of the box B relative to the demonstrations' bounding box (≥ 1).
    kappa : float
        κ_ξ / s_v > 0 (s_v the RMS demonstrated speed): the inward speed the command imposes
        where f increases V, near the target.
    sigma : float
        σ_ξ · s_x > 0 (s_x the RMS distance of the demos to the target).
    band : float
        (π/τ) / s_v > 0: the margin band of the activation, relative to the RMS speed.
    reg_covar : float
        Added to the covariance diagonals in EM (scaled coordinates).
    n_init : int
        Starts of the WSAQF fit.
    random_state : None, int or numpy.random.Generator

    Attributes
    ----------
    gmm_ : probmp.gmm.GaussianMixture
        Joint mixture over the scaled [(ξ − ξ*)/s_x, ξ̇/s_v].
    lyapunov_ : WSAQF
        The learned V (``value(X)``, ``gradient(X)``), in the data's units.
    target_ : ndarray (d,)
    scale_ : ndarray (2,)
        (s_x, s_v).
    duration_ : float
        T, the demonstrations' mean duration (s).
    box_ : ndarray (2, d)
        Lower and upper corner of B.
    lyapunov_bounds_ : dict
        ``c1``, ``vbar``, ``c2`` of the rate's argument above.
    decay_rate_ : float
        ρ (1/s).
    decay_rate_T_ : float
        ρ·T, the rate in units of 1/T.
    stabilizer_params_ : dict
        κ_ξ, κ_ξ̇ (0), σ_ξ, σ_ξ̇, τ and ρ (``decay``) in the data's units.
    rate_ : ds.lyapunov.ShapedRate
        The certified rate ρ(V) (shared with :class:`ds.seds.SEDS`), its time-to-go and the
        rollout step that keeps it.
    extent_ : float
        E, the largest range of the training positions over the dimensions.
    radius_ : float
        R, the largest distance of a training position from the target.
    fit_time_ : float
    n_features_in_ : int
    """

    rollout_method = "rk4"
    state_version = 2   # 1: a rate term that faded to 0 near the data (GMM density); 2: the decay rate ρ

    def __init__(self, n_components=15, n_asymmetric=3, lyapunov_margin=0.1, horizon=3.0, exponent=0.25,
                 far_exponent=2.0, tolerance=0.01, box=2.0, kappa=0.05, sigma=1.0, band=0.05, reg_covar=1e-4, n_init=2,
                 random_state=None):
        self.n_components = n_components
        self.n_asymmetric = n_asymmetric
        self.lyapunov_margin = lyapunov_margin
        self.horizon = horizon
        self.exponent = exponent
        self.far_exponent = far_exponent
        self.tolerance = tolerance
        self.box = box
        self.kappa = kappa
        self.sigma = sigma
        self.band = band
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.random_state = random_state

    def fit(self, X, Xdot, target=None, dt=None):
        """Fit GMR and the Lyapunov function to demonstrations.

        Parameters
        ----------
        X : list of array_like, each (n_steps_i, d), or array (n_demos, n_steps, d)
            Demonstrated positions ξ.
        Xdot : same structure as X
            Demonstrated velocities ξ̇.
        target : array_like (d,), optional
            ξ*; by default the demonstrations' common end point (they must end within 1% of
            the data's extent of each other).
        dt : float, optional
            Sampling step of the demonstrations; by default estimated from them
            (:func:`ds.lyapunov.demonstration_duration`).

        Returns
        -------
        self
        """
        from probmp.gmm import GaussianMixture

        t0 = time.perf_counter()
        K = check_int(self.n_components, "n_components", minimum=1)
        horizon = check_positive(self.horizon, "horizon")
        tolerance = check_positive(self.tolerance, "tolerance")
        if tolerance >= 1:
            raise ValueError(f"tolerance must be in (0, 1) (a fraction of the extent), got {self.tolerance!r}")
        beta = check_positive(self.exponent, "exponent")
        if beta > 1:
            raise ValueError(f"exponent must be in (0, 1], got {self.exponent!r}")
        gamma = check_positive(self.far_exponent, "far_exponent", strict=False)
        box = check_positive(self.box, "box")
        if box < 1:
            raise ValueError(f"box must be >= 1 (relative to the demonstrations' bounding box), got {self.box!r}")
        kappa = check_positive(self.kappa, "kappa")
        sigma = check_positive(self.sigma, "sigma")
        band = check_positive(self.band, "band")
        check_positive(self.reg_covar, "reg_covar", strict=False)
        Xs = check_demos(X, "X")
        d = Xs[0].shape[1]
        Vs = check_demos(Xdot, "Xdot", n_dims=d)
        if len(Xs) != len(Vs) or any(a.shape != b.shape for a, b in zip(Xs, Vs)):
            raise ValueError("X and Xdot must hold the same number of demonstrations in the same shapes")
        Xall, Vall = np.concatenate(Xs), np.concatenate(Vs)
        if K > len(Xall):
            raise ValueError(f"n_components={K} is larger than the number of samples ({len(Xall)})")
        extent = float(np.max(Xall.max(axis=0) - Xall.min(axis=0)))
        if target is None:
            ends = np.array([a[-1] for a in Xs])
            spread = float(np.max(np.linalg.norm(ends - ends.mean(axis=0), axis=1)))
            if spread > _END_TOL * max(extent, 1e-300):
                raise ValueError(f"the demonstrations in X do not end at a common point (end points spread "
                                 f"{spread:.3g}, more than {_END_TOL:.0%} of the data extent {extent:.3g}); "
                                 f"pass target explicitly")
            target = ends.mean(axis=0)
        else:
            target = check_array(target, "target", shape=(d,))
        T = demonstration_duration(Xs, Vs, dt)
        rng = check_random_state(self.random_state)
        x = Xall - target
        s_x = float(np.sqrt(np.mean(np.sum(x * x, axis=1))))
        s_v = float(np.sqrt(np.mean(np.sum(Vall * Vall, axis=1))))
        if not (s_x > 0 and s_v > 0):
            raise ValueError("the demonstrations must move: positions all at the target or velocities all zero")
        gmm = GaussianMixture(n_components=K, reg_covar=self.reg_covar,
                              random_state=int(rng.integers(2**31 - 1))).fit(np.hstack([x / s_x, Vall / s_v]))
        lyap = WSAQF(n_asymmetric=self.n_asymmetric, margin=self.lyapunov_margin, n_init=self.n_init,
                     random_state=int(rng.integers(2**31 - 1))).fit(Xs, Vs, target=target)
        # the rate's bounds (class docstring): c₁ = λ_min(P₀), V̄ = max of V over the box's corners
        lo, hi = Xall.min(axis=0), Xall.max(axis=0)
        centre, half = 0.5 * (lo + hi), 0.5 * box * (hi - lo)
        box_ = np.stack([centre - half, centre + half])
        c1 = lyap.lower_bound()
        vbar = lyap.box_maximum(*box_)
        bits = (np.arange(2**d)[:, None] >> np.arange(d)) & 1
        r2_corner = float(np.min(np.sum((np.where(bits == 1, box_[1], box_[0]) - target) ** 2, axis=1)))
        eps = tolerance * extent
        v_eps = c1 * eps * eps
        v_data = float(np.max(lyap.value(Xall)))
        rate = ShapedRate.for_horizon(horizon * T, vbar, v_data, v_eps, beta, gamma)     # G(V̄) = H
        decay = rate.rho0
        self.gmm_ = gmm
        self.lyapunov_ = lyap
        self.target_ = np.asarray(target, dtype=float)
        self.scale_ = np.array([s_x, s_v])
        self.duration_ = T
        self.extent_ = extent
        self.radius_ = float(np.max(np.linalg.norm(x, axis=1)))
        self.box_ = box_
        self.lyapunov_bounds_ = {"c1": c1, "vbar": vbar, "v_eps": v_eps, "v_data": v_data,
                                 "c2": vbar / max(r2_corner, 1e-300)}
        self.rate_ = rate
        self.decay_rate_ = decay
        self.decay_rate_T_ = decay * T
        self.stabilizer_params_ = {"kappa_xi": kappa * s_v, "kappa_xidot": 0.0, "sigma_xi": sigma / s_x,
                                   "sigma_xidot": 1.0 / s_v, "tau": np.pi / (band * s_v), "decay": decay,
                                   "exponent": beta, "far_exponent": gamma, "v_data": v_data}
        self.n_features_in_ = d
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _check_fitted(self):
        if getattr(self, "lyapunov_", None) is None:
            check_fitted(self, "lyapunov_")

    def attractor(self):
        """The target ξ*, shape (d,)."""
        self._check_fitted()
        return self.target_

    def gmr(self, X):
        """The unstabilized GMR field f(ξ), (n, d) -> (n, d)."""
        self._check_fitted()
        return self._gmr(check_points(X, self.n_features_in_))

    def _gmr(self, X):
        s_x, s_v = self.scale_
        return s_v * self.gmm_.regress((X - self.target_) / s_x, self._in, self._out)

    @property
    def _in(self):
        return np.arange(self.n_features_in_)

    @property
    def _out(self):
        return np.arange(self.n_features_in_, 2 * self.n_features_in_)

    def command(self, X):
        """The stabilizing command u(ξ, f(ξ)) for the learned V, (n, d) -> (n, d)."""
        self._check_fitted()
        X = check_points(X, self.n_features_in_)
        return self._F(X) - self._gmr(X)

    def predict(self, X):
        """Stabilized velocity F(ξ) = f(ξ) + u(ξ, f(ξ)), (n, d) or (d,) -> (n, d)."""
        self._check_fitted()
        return self._F(check_points(X, self.n_features_in_))

    def _F(self, X):
        """F on validated rows (n, d): the compiled kernel (``ds._clf_kernels``), the numpy
        reference (:meth:`field_reference`) on the rows it leaves (far GMR queries, overflow)."""
        fitted = (self.gmm_, self.lyapunov_, self.rate_)
        cached = getattr(self, "_kernel_fitted", (None,) * 3)
        if any(a is not b for a, b in zip(cached, fitted)):         # the kernel's arguments, once per fit
            terms = self.gmm_.conditional_terms(self._in, self._out)
            lyap, rate, p = self.lyapunov_, self.rate_, self.stabilizer_params_
            self._kernel_args = (self.target_, self.scale_[0], self.scale_[1], terms.input_means, terms.maps,
                                 terms.log_norms, terms.output_means, lyap.P0_, lyap.P_, lyap.c_, rate.rho0,
                                 rate.v_data, rate.v_eps / rate.v_data if rate.hold else 0.0, rate.exponent,
                                 rate.far_exponent, p["kappa_xi"], p["sigma_xi"], p["tau"])
            self._kernel_fitted = fitted
        out = np.empty_like(X)
        ok = stabilized_field(X, *self._kernel_args, out)
        if not ok.all():
            out[~ok] = self._F_reference(X[~ok])
        return out

    def field_reference(self, X):
        """F(ξ) by the readable numpy path (the reference of the compiled :meth:`predict`), (n, d) -> (n, d)."""
        self._check_fitted()
        return self._F_reference(check_points(X, self.n_features_in_))

    def _F_reference(self, X):
        """F on validated rows in numpy: GMR, V and its gradient, and the command.

        The command is :func:`ds.stabilizer.stabilizing_command` with κ_ξ̇ = 0 and the decay
        ρ(V), written out in plain numpy (:func:`ds.stabilizer.decay_command`); the tests check
        that the two agree.
        """
        p = self.stabilizer_params_
        lyap = self.lyapunov_

        def value_gradient(xt, s):
            # ψ_l = s ψ̃_l with ψ̃_l = s x̃ᵀP_l x̃ − c_lᵀx̃: the WSAQF's formulas with P_l scaled by s
            return _wsaqf_value_gradient(xt, lyap.P0_, lyap.P_, lyap.c_, scale=s)

        return direction_form_field(self._gmr(X), X - self.target_, value_gradient, self.rate_.rate,
                                    p["kappa_xi"], p["sigma_xi"], p["tau"], bare="gmr")

    def decay(self, X):
        """ρ(V(ξ)) = ρ₀(V̄/V)^β, the rate the command enforces (V̇ ≤ −ρV), (n, d) -> (n,) in 1/s."""
        self._check_fitted()
        return self.rate_at_value(self.lyapunov_.value(X))

    def rate_at_value(self, v):
        """ρ(V) (1/s) for values V ≥ 0 of the learned Lyapunov function, any shape (``rate_``)."""
        self._check_fitted()
        return self.rate_.rate(v)

    def _field(self):
        self._check_fitted()
        return self._F

    def _V(self, X):
        lyap = self.lyapunov_
        return _wsaqf_value(X - self.target_, lyap.P0_, lyap.P_, lyap.c_)

    def _step(self, X, dt, method, field):
        """One output step of length dt; steps that fall short of the certified decrease are redone.

        The exact flow keeps the time-to-go G(V) falling at least at rate 1 (class docstring), so
        a step that ends above that bound — typically a fixed step chattering across a narrow
        valley of V, where its gradient turns over a short distance and the path stalls — is an
        integration error; such start points are re-integrated over the same dt with 2, 4, … up
        to 64 substeps until every substep meets the bound (required down to V_ε, where the claim
        holds; below it, a decrease); where the rate is stiff (far starts, ρ(V)·dt ≫ 1) dt is first
        split into equal parts that an explicit rule can follow (:meth:`ds.lyapunov.ShapedRate.step`;
        SEDS's default rule checks only that V decreases).

        Near the target F has the command's inward speed κ_ξ and GMR's own velocity there, so a
        fixed step chatters within about r = 2(κ_ξ + ‖f(ξ*)‖)·dt of it: those rows count as at the
        target. The cut is a distance: a floor on V instead (λ_max(P₀)r²) missed the chattering
        points where the asymmetric terms are on (V ≈ xᵀ(P₀ + Σ_l c_l c_lᵀ)x there, 10²-10³ times
        more), and every step redid them with all substeps; λ_max(P₀ + Σ c_l c_lᵀ)r² reached 1% of
        the extent along P₀'s flat direction, where paths then hovered (Trapezoid). Rows with
        V ≤ V_ε/4 are not checked, and no slack is allowed (``slack=0``): with the floor V_ε and the
        slack 0.5 the rollouts cost about 50 instead of about 200 field evaluations per row and step on
        Line, but 43 and 32 of 100 random starts ended just outside 1% of the extent (at most 1.16%)
        on Sine with random_state 2 and 3. An error-controlled Dormand–Prince 5(4) step with a step
        size per row (local error ≤ 10⁻⁶ of the extent + 10⁻⁴ of the distance to ξ*) cost about 44
        field evaluations per row and step on Line (random_state 0) but was no honest integration
        there: near a flat spot of the learned V (‖∇V‖ ≈ 0.015 against 0.3 around it, 6 units from
        the target), where F turns by more than 90° over 0.05 units, accepted steps raised V by up
        to 25% although the exact flow lowers it everywhere (the error estimate aliases a field
        finer than its stages), and 16 of 20 random starts ended 10-14% of the extent away after
        3 T; with the V-bound check added to its acceptance test 4 starts converged, in 638,000
        calls of the field against 357,000 for 100 starts with the checked fixed step.
        """
        speed = self.stabilizer_params_["kappa_xi"] + float(np.linalg.norm(self._gmr(self.target_[None])))
        return self.rate_.step(STEP_RULES[method], field, X, dt, self._V, self.target_, 2.0 * speed * dt,
                               slack=0.0)

    def lyapunov_derivative(self, X):
        """V̇ = ∇V(ξ)ᵀ F(ξ) for the learned V, shape (n,)."""
        self._check_fitted()
        X = check_points(X, self.n_features_in_)
        return np.einsum("ij,ij->i", self.lyapunov_.gradient(X), self._F(X))

    def to_state(self):
        from probmp import io

        self._check_fitted()
        gmm_entry, arrays = io.pack(self.gmm_, "gmm")
        lyap_entry, lyap_arrays = io.pack(self.lyapunov_, "lyapunov")
        arrays.update(lyap_arrays)
        arrays.update({"target": self.target_, "scale": self.scale_, "box": self.box_})
        params = self.get_params(deep=False)
        if not isinstance(params["random_state"], (int, type(None))):
            params["random_state"] = None
        params.update(gmm=gmm_entry, lyapunov=lyap_entry, duration_=float(self.duration_),
                      extent_=float(self.extent_), radius_=float(self.radius_),
                      decay_rate_=float(self.decay_rate_), decay_rate_T_=float(self.decay_rate_T_),
                      lyapunov_bounds_={k: float(v) for k, v in self.lyapunov_bounds_.items()},
                      stabilizer_params_={k: float(v) for k, v in self.stabilizer_params_.items()})
        return params, arrays

    @classmethod
    def upgrade_state(cls, version, params, arrays):
        """Layout 1 (a rate that faded near the data) has no decay rate ρ to upgrade to."""
        raise ValueError(f"CLFDS model files of layout {version} (before the decay rate ρ of issue 22) "
                         f"cannot be upgraded: fit the model again")

    @classmethod
    def from_state(cls, params, arrays):
        from probmp import io

        model = cls(**{k: params[k] for k in ("n_components", "n_asymmetric", "lyapunov_margin", "horizon",
                                              "exponent", "far_exponent", "tolerance", "box", "kappa", "sigma", "band", "reg_covar", "n_init",
                                              "random_state")})
        model.gmm_ = io.unpack(params["gmm"], arrays, "gmm")
        model.lyapunov_ = io.unpack(params["lyapunov"], arrays, "lyapunov")
        model.target_ = check_array(arrays["target"], "target", ndim=1)
        model.scale_ = check_array(arrays["scale"], "scale", shape=(2,), positive=True)
        model.duration_ = float(params["duration_"])
        model.extent_ = float(params["extent_"])
        model.radius_ = float(params["radius_"])
        model.box_ = check_array(arrays["box"], "box", shape=(2, model.target_.shape[0]))
        model.decay_rate_ = float(params["decay_rate_"])
        model.decay_rate_T_ = float(params["decay_rate_T_"])
        model.lyapunov_bounds_ = {k: float(v) for k, v in params["lyapunov_bounds_"].items()}
        model.stabilizer_params_ = dict(params["stabilizer_params_"])
        p = model.stabilizer_params_
        model.rate_ = ShapedRate(p["decay"], p["v_data"], model.lyapunov_bounds_["v_eps"], p["exponent"],
                                 p["far_exponent"])
        model.n_features_in_ = model.target_.shape[0]
        return model
