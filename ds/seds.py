"""SEDS: Stable Estimator of Dynamical Systems (Khansari-Zadeh & Billard, 2011).

A SEDS model is a mixture of linear systems

    ξ̇ = f(ξ) = Σ_k h_k(ξ) (A_k ξ + b_k),   b_k = −A_k ξ*,
    h_k(ξ) = π_k N(ξ; μ_k, Σ_k) / Σ_j π_j N(ξ; μ_j, Σ_j),

that is globally asymptotically stable at the target ξ* by construction: every
A_k satisfies A_kᵀ P + P A_k ⪯ −margin·I for one symmetric positive definite P,
so V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) decreases along every trajectory
(:mod:`ds.lyapunov`).

Fitting (:meth:`SEDS.fit`) runs in four steps, all in internally rescaled
coordinates x = (ξ − ξ*)/s_x, v = ξ̇/s_v (two scalars, which leave the Lyapunov
structure unchanged):

1. EM on the joint data [ξ, ξ̇] (:class:`probmp.gmm.GaussianMixture`) gives the
   priors π_k, input means μ_k and input covariances Σ_k.
2. ``lyapunov="learned"`` estimates P from the data first, as in LPV-DS
   (:func:`ds.lyapunov.estimate_lyapunov`); ``"identity"`` uses P = I.
3. A convex semidefinite program for the A_k (:mod:`ds.seds_sdp`): least squares on
   the velocities, Σ_k h_k(ξ_i) A_k (ξ_i − ξ*) ≈ ξ̇_i, which is linear in the stacked
   A_k, subject to the Lyapunov inequalities. The regressor matrix is compressed once by
   a QR factorisation, so the program's size does not depend on the number of samples;
   the cvxpy problem is built once per (K, d) and re-solved with new parameters.
   Clarabel solves it, SCS is the fallback, and a failure of both raises.
4. Optional nonconvex refinement (``refine=True``, :mod:`ds.seds_refine`) of priors,
   means, covariances and the A_k as in the original SEDS, with an MSE or likelihood objective,
   analytic gradients and L-BFGS. The parameterisation
   A_k = P⁻¹(−(L_k L_kᵀ + ½ margin I) + S_k), S_k skew-symmetric, priors by softmax
   and covariances by Cholesky factors of their inverses, keeps every iterate
   stable and valid. With ``lyapunov="learned"`` (and d > 1) P = C Cᵀ is refined
   jointly, starting from the LPV-DS estimate, with the margin scaled so that it
   holds for P normalised to trace d. The likelihood objective also learns the
   velocity noise covariances Ω_k of the joint model (below).

Measured on LASA (``benchmarks/lasa.py``: 26 single-pattern shapes, train demos 1–4,
test 5–7, every 2nd sample) the defaults — K = 15, likelihood objective,
learned P, margin 0.05 with no rate (``rate=0``), refinement with 100 L-BFGS iterations — fit a
field f (``horizon=None``, no command) that reaches a mean test velocity RMSE
of 4.65 (direction error 0.068, DTW 2161), against 6.34 (0.099, 3954) for the
published SEDS re-run and 5.49 (0.078) for LPV-DS; the median fit takes about 0.3 s
with one BLAS thread. The MSE objective fits the training demonstrations more closely
but generalises worse (test RMSE 4.79); without refinement the test RMSE is 5.01. 
``rate=1`` (issue 22) raises the certified margin to at least 1/T: on Line every random
start then converges within 3 T (52 of 300 did not with the margin alone), but on
BendedLine 161 of 200 still do not, and the mean test RMSE over BendedLine,
DoubleBendedLine, Leaf_1, Leaf_2 and Line is 5.35 (BendedLine 8.60 against 6.03 without
the rate); so the default stays ``rate=0`` until a rate that meets issue 22's convergence
line on every shape is found at an acceptable cost. ``horizon=3`` certifies that line
(every path from a box twice the demonstrations' extent within 1% of it after 3 T, see
``horizon``): it needs a uniform rate ρT = ln(V̄/(λ_min(P)ε²))/3 of about 3.5 on LASA
(the default certifies about 0.1), and costs too much accuracy to be the default (seed 0,
every 2nd sample: Line's test RMSE 4.32 → 10.64, BendedLine's 6.10 → 19.71); a quadratic
V with one uniform rate cannot follow demonstrations that start slowly far from the target.
That is ``horizon_method="margin"``. The default, ``horizon=3`` with ``horizon_method="command"``,
keeps the fitted field f and certifies the horizon as :class:`ds.clf.CLFDS` does: the
stabilizing command's decay term (:func:`ds.stabilizer.decay_command`) enforces
V̇ ≤ −ρ(V)V on SEDS's own quadratic V with the shaped rate of :class:`ds.lyapunov.ShapedRate`
(slow near the data, fast far away, G(V̄) = 3 T), so it corrects f only where f is slower
than that rate. Measured (seed 0, every 2nd sample, the command applied to the same fits): the
mean test RMSE over the 26 single-pattern shapes is 4.73 with ``exponent`` β = 0.5 against 4.64
for the bare field, 4.82 with β = 0.25 and 5.10 with β = 0.1 (β ≥ 0.75: 6.0 and more);
``benchmarks/lasa.py`` with the default: 4.73 (GMR 4.03 in the same run), one-point query cost at
most 1.84× GMR's. ``benchmarks/convergence.py --models seds --seeds 0-9``: every one of 1000
random starts of the box within 1% of the extent after 3 T on all 30 shapes and 10 seeds.

The certificate max_k λ_max(A_kᵀ P + P A_k) is verified numerically before
``fit`` returns; a model that fails it is never returned.

The fitted ``gmm_`` is the joint mixture over [ξ, ξ̇] consistent with the DS:
component k has mean [μ_k; A_k μ_k + b_k] and covariance
[[Σ_k, Σ_k A_kᵀ], [A_k Σ_k, A_k Σ_k A_kᵀ + Ω_k]], with Ω_k the component's
residual velocity covariance, so GMR on it reproduces :meth:`SEDS.predict`.

SEDS follows the dynamical-system protocol of :mod:`ds.base` (RK4 by default); its step
rule keeps the certificate's monotone decrease of V along the returned paths (a step along
which V would increase is redone with substeps, see :class:`SEDS`). The
gating functions are in :mod:`ds.seds_mixture`.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ds.base import STEP_RULES, DynamicalSystem
from ds.lyapunov import ShapedRate, certificate as _certificate, demonstration_duration, descending_step, estimate_lyapunov
from ds.seds_mixture import precision_factors, residual_covariances, responsibilities
from ds.seds_refine import refine
from ds.seds_sdp import solve_stable_systems
from ds.stabilizer import direction_form_field
from probmp.io import register
from probmp.validation import check_array, check_demos, check_fitted, check_positive, check_random_state

__all__ = ["SEDS"]

logger = logging.getLogger(__name__)

_END_TOL = 1e-2          # demos "end at a common point" within this fraction of the data extent
_MAX_SUBSTEPS = 1024     # finest subdivision of a rollout step along which V would increase
_MAX_MARGIN = 1e3        # a larger relative margin only makes the convex program ill-conditioned
_P_SAMPLES = 600         # at most about this many samples enter the Lyapunov-matrix estimation
_HORIZON_TOLERANCE = 1e-2   # ``horizon``: paths end within this fraction of the extent
_HORIZON_BOX = 2.0          # ``horizon``: from a box this many times the demonstrations' bounding box
_HORIZON_REFITS = 4         # refits that raise the margin to the rate the fitted P needs
# the command of horizon_method="command" (the decay term alone: κ_ξ = 0, see SEDS's ``horizon``)
_BAND = 0.01                # (π/τ)/s_v: the activation's margin band, relative to the RMS speed


def _start_box(Xall):
    """The box of random starts of ``horizon``: _HORIZON_BOX times the bounding box, same centre, (2, d)."""
    lo, hi = Xall.min(axis=0), Xall.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * _HORIZON_BOX * (hi - lo)
    return np.stack([centre - half, centre + half])


@register
class SEDS(DynamicalSystem):
    """Stable Estimator of Dynamical Systems, certified globally asymptotically stable.

    Parameters
    ----------
    n_components : int
        Number of Gaussians / linear systems K.
    objective : {"mse", "likelihood"}
        Refinement objective: mean squared velocity error, or the negative mean
        log-likelihood of [ξ, ξ̇] under the joint mixture ``gmm_``.
    lyapunov : {"learned", "identity"}
        Lyapunov matrix P: estimated from the data as in LPV-DS, or the identity
        (the original SEDS condition A_k + A_kᵀ ≺ 0).
    margin : float
        Required stability margin, relative to the data's characteristic rate
        s_v/s_x (RMS speed over RMS distance to the target): the fitted model
        satisfies max_k λ_max(A_kᵀ P + P A_k) ≤ −margin · s_v/s_x (``margin_``,
        in the data's units, with trace(P) = d). Then V̇ ≤ −margin_ ‖ξ − ξ*‖², so V
        decays at least at the rate margin_/λ_max(P): a larger margin guarantees
        faster convergence far from the data at a small cost in accuracy.
    rate : float
        Required convergence rate in the demonstrations' time scale, ≥ 0: the certified
        margin is at least ``rate``/T, T the demonstrations' mean duration (``duration_``,
        :func:`ds.lyapunov.demonstration_duration`; exact when ``fit`` is given ``dt``), so
        V(ξ(t)) ≤ V(ξ(0)) exp(−rate · t / (T λ_max(P))) along every path, whatever the
        data's units. With 1.0 every rollout from a box twice the demonstrations'
        extent reaches 1% of the extent within 3 T on Line (issue 22's example), not yet on
        every LASA shape, at a cost in accuracy (module docstring); the default 0 keeps only
        ``margin`` (the fits before issue 22, unchanged).
    horizon : None or float
        H/T > 0: make the certified rate meet a convergence horizon in the demonstrations'
        time units. V̇ ≤ −margin_‖ξ − ξ*‖² ≤ −(margin_/λ_max(P))V, so V decays at least at
        ρ = margin_/λ_max(P) (``certified_rate_T_`` = ρT). With V̄ the largest V over the box
        B of side twice the demonstrations' bounding box (exact: V is quadratic, so convex, and
        its maximum is at a corner) and ε = 1% of the extent, V(ξ(t)) ≤ V̄e^{−ρt} and
        λ_min(P)‖ξ − ξ*‖² ≤ V give ‖ξ(H) − ξ*‖ ≤ ε from every start in B as soon as
        ρ ≥ ρ_req = ln(V̄/(λ_min(P)ε²))/H (``required_rate_T_`` = ρ_req·T, computed for
        H = 3T when ``horizon`` is None). With ``horizon_method="margin"``, ``fit`` refits with
        the margin that the fitted P needs (at most 4 times) and raises if it cannot certify it.
        With ``horizon_method="command"`` (the default) the fit is unchanged and :meth:`predict`
        adds the command that enforces V̇ ≤ −ρ(V)V (``rate_``, a :class:`ds.lyapunov.ShapedRate`
        with G(V̄) = H, held at ρ(V_ε) below V_ε; κ_ξ = 0, so the field stays continuous and
        Lipschitz at the target): every path of the exact flow from the box is within 1% of the
        extent after H. None keeps the bare fitted field (the fits before issue 22).
    horizon_method : {"command", "margin"}
        How ``horizon`` is met (above).
    exponent : float
        β in (0, 1] of the shaped rate ρ(V) = ρ₀(V_d/V)^β below V_d (``horizon_method="command"``).
    far_exponent : float
        γ ≥ 0 of the shaped rate ρ(V) = ρ₀(V/V_d)^γ above V_d.
    refine : bool
        Run the nonconvex refinement after the convex initialisation.
    max_iter : int
        Maximum number of L-BFGS iterations of the refinement.
    solver : str
        cvxpy solver of the convex programs; SCS is tried if it fails.
    random_state : None, int or numpy.random.Generator
        Seed of the EM initialisation.

    Attributes
    ----------
    weights_ : ndarray (K,)
        Priors π_k.
    means_ : ndarray (K, d)
        Input means μ_k.
    covariances_ : ndarray (K, d, d)
        Input covariances Σ_k.
    A_ : ndarray (K, d, d)
    b_ : ndarray (K, d)
        b_k = −A_k ξ*.
    P_ : ndarray (d, d)
        Lyapunov matrix (trace d).
    target_ : ndarray (d,)
        ξ*.
    noise_ : ndarray (K, d, d)
        Velocity noise covariances Ω_k of the joint model.
    gmm_ : probmp.gmm.GaussianMixture
        Joint mixture over [ξ, ξ̇], dimensions 0..d−1 positions, d..2d−1 velocities.
    margin_ : float
        Certified margin in the data's units: max(margin · s_v/s_x, rate/T).
    duration_ : float
        T, the demonstrations' mean duration (s).
    certified_rate_T_ : float
        ρT = margin_·T/λ_max(P): V decays at least as e^{−ρt} (``horizon``).
    required_rate_T_ : float
        ρ_req·T, the rate a path from the box needs to end within 1% of the extent after
        ``horizon`` (3 when None) mean durations (``horizon``); NaN for files without the box.
    box_ : ndarray (2, d)
        The box of starts of ``horizon``.
    rate_ : ds.lyapunov.ShapedRate or None
        The rate the command enforces (``horizon_method="command"``), else None.
    decay_rate_T_ : float
        ρ₀·T of ``rate_`` (NaN without it).
    scale_ : ndarray (2,)
        (s_x, s_v), the RMS distance to the target and the RMS speed of the training data.
    v_data_ : float
        V_d, the largest V at a training position.
    extent_ : float
        Largest range of the training positions over the dimensions.
    fit_time_ : float
        Seconds spent in :meth:`fit`.
    n_iter_ : int
        Refinement iterations (0 without refinement).
    n_features_in_ : int
        d.

    Notes
    -----
    :meth:`rollout` (:class:`ds.base.DynamicalSystem`, ``method="rk4"`` by default) keeps
    the certificate's monotone decrease: the exact flow decreases the Lyapunov function
    V strictly, so a step along which V would increase — an integration error, typically
    chattering across a sharp switch between two Gaussians when dt is large — is
    recomputed for that start point with 2, 4, … up to 1024 substeps, so the returned
    paths keep V decreasing while staying on the dt grid.
    """

    rollout_method = "rk4"

    def __init__(self, n_components=15, objective="likelihood", lyapunov="learned", margin=5e-2, rate=0.0,
                 horizon=3.0, horizon_method="command", exponent=0.5, far_exponent=2.0, refine=True, max_iter=100,
                 solver="CLARABEL", random_state=None):
        self.n_components = n_components
        self.objective = objective
        self.lyapunov = lyapunov
        self.margin = margin
        self.rate = rate
        self.horizon = horizon
        self.horizon_method = horizon_method
        self.exponent = exponent
        self.far_exponent = far_exponent
        self.refine = refine
        self.max_iter = max_iter
        self.solver = solver
        self.random_state = random_state

    # ----------------------------------------------------------------- checks
    def _check_params(self):
        if not isinstance(self.n_components, (int, np.integer)) or isinstance(self.n_components, bool) \
                or self.n_components < 1:
            raise ValueError(f"n_components must be a positive integer, got {self.n_components!r}")
        if self.objective not in ("mse", "likelihood"):
            raise ValueError(f"objective must be 'mse' or 'likelihood', got {self.objective!r}")
        if self.lyapunov not in ("learned", "identity"):
            raise ValueError(f"lyapunov must be 'learned' or 'identity', got {self.lyapunov!r}")
        if check_positive(self.margin, "margin") > _MAX_MARGIN:
            raise ValueError(f"margin must be <= {_MAX_MARGIN:g} (relative to the data's rate), got {self.margin!r}")
        check_positive(self.rate, "rate", strict=False)
        if self.horizon is not None:
            check_positive(self.horizon, "horizon")
        if self.horizon_method not in ("command", "margin"):
            raise ValueError(f"horizon_method must be 'command' or 'margin', got {self.horizon_method!r}")
        if not 0 < check_positive(self.exponent, "exponent") <= 1:
            raise ValueError(f"exponent must be in (0, 1], got {self.exponent!r}")
        check_positive(self.far_exponent, "far_exponent", strict=False)
        if not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 0:
            raise ValueError(f"max_iter must be a non-negative integer, got {self.max_iter!r}")
        if not isinstance(self.solver, str):
            raise TypeError(f"solver must be a string naming a cvxpy solver, got {type(self.solver).__name__}")

    def _check_fitted(self):
        if getattr(self, "A_", None) is None:      # the cheap test first: predict is called per step
            check_fitted(self, "A_")

    def _check_points(self, X, name="X"):
        X = check_array(X, name)
        d = self.target_.shape[0]
        if X.ndim == 1 and X.shape[0] == d:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != d:
            raise ValueError(f"{name} must have shape (n, {d}), got {np.shape(X)}")
        return X

    # -------------------------------------------------------------------- fit
    def fit(self, X, Xdot, target=None, dt=None) -> "SEDS":
        """Fit the model to demonstrations (with ``horizon``, refit until the rate meets it).

        Parameters
        ----------
        X : list of array_like, each (n_steps_i, d), or array (n_demos, n_steps, d)
            Demonstrated positions ξ.
        Xdot : same structure as X
            Demonstrated velocities ξ̇.
        target : array_like (d,), optional
            Target ξ*. By default the demonstrations' common end point; they must
            all end within 1% of the data's extent of each other, else ``ValueError``.
        dt : float, optional
            Sampling step of the demonstrations, for their duration T (the time scale of
            ``rate``); estimated from the samples by default.

        Returns
        -------
        self

        Raises
        ------
        ValueError
            Bad input (NaN/inf, mismatched shapes, single-sample demos, no common end point).
        RuntimeError
            If the convex programs fail with every solver, or (never expected) the
            final certificate fails.
        """
        t0 = time.perf_counter()
        self._check_params()
        self._fit(X, Xdot, target, dt, float(self.rate))
        if self.horizon is not None and self.horizon_method == "margin":
            # the certified rate must meet the required one, which depends on the fitted P: refit
            # with the margin that the last P needs (P moves a little with the margin)
            for _ in range(_HORIZON_REFITS):
                if self.certified_rate_T_ >= self.required_rate_T_:
                    break
                lam_max = float(np.linalg.eigvalsh(self.P_)[-1])
                self._fit(X, Xdot, target, dt, 1.05 * self.required_rate_T_ * lam_max)
            if self.certified_rate_T_ < self.required_rate_T_:
                raise RuntimeError(f"SEDS could not certify the rate {self.required_rate_T_:.3g}/T that horizon="
                                   f"{self.horizon!r} needs (certified {self.certified_rate_T_:.3g}/T)")
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _fit(self, X, Xdot, target, dt, rate):
        """One fit with the margin at least ``rate``/T (the body of :meth:`fit`)."""
        t0 = time.perf_counter()
        X = check_demos(X, "X")
        d = X[0].shape[1]
        Xdot = check_demos(Xdot, "Xdot", n_dims=d)
        if len(Xdot) != len(X):
            raise ValueError(f"X and Xdot must hold the same number of demonstrations, got {len(X)} and {len(Xdot)}")
        for i, (a, b) in enumerate(zip(X, Xdot)):
            if a.shape != b.shape:
                raise ValueError(f"Xdot[{i}] has shape {b.shape}, expected {a.shape} like X[{i}]")
        Xall = np.concatenate(X)
        Vall = np.concatenate(Xdot)
        extent = float(np.max(Xall.max(axis=0) - Xall.min(axis=0)))
        if target is None:
            ends = np.array([a[-1] for a in X])
            spread = float(np.max(np.linalg.norm(ends - ends.mean(axis=0), axis=1)))
            if spread > _END_TOL * max(extent, 1e-300):
                raise ValueError(
                    f"the demonstrations in X do not end at a common point (end points spread {spread:.3g}, "
                    f"more than {_END_TOL:.0%} of the data extent {extent:.3g}); pass target explicitly")
            target = ends.mean(axis=0)
        else:
            target = check_array(target, "target", shape=(d,))
        K = int(self.n_components)
        if K > len(Xall):
            raise ValueError(f"n_components={K} is larger than the number of samples ({len(Xall)})")
        rng = check_random_state(self.random_state)

        x = Xall - target
        s_x = float(np.sqrt(np.mean(np.sum(x * x, axis=1))))
        s_v = float(np.sqrt(np.mean(np.sum(Vall * Vall, axis=1))))
        if s_x <= 0 or s_v <= 0:
            raise ValueError("the demonstrations must move: positions all at the target or velocities all zero")
        x = x / s_x
        v = Vall / s_v
        duration = demonstration_duration(X, Xdot, dt)
        # the margin in the scaled units: the larger of margin and rate/T (times s_x/s_v)
        margin = min(max(float(self.margin), rate * s_x / (s_v * duration)), _MAX_MARGIN)

        # 1. EM on [x, v]
        from probmp.gmm import GaussianMixture

        em = GaussianMixture(n_components=K, reg_covar=1e-4, random_state=int(rng.integers(2**31 - 1)))
        em.fit(np.hstack([x, v]))
        weights = em.weights_.copy()
        means = em.means_[:, :d].copy()
        covs = em.covariances_[:, :d, :d] + 1e-6 * np.eye(d)
        # 2. Lyapunov matrix
        if self.lyapunov == "learned":
            # the LP does not need every sample: a fixed number, so that its cvxpy problem is reused
            idx = np.unique(np.linspace(0, len(x) - 1, min(len(x), _P_SAMPLES)).round().astype(int))
            P = estimate_lyapunov(x[idx], v[idx], solver=self.solver)
        else:
            P = np.eye(d)
        # 3. convex step for the A_k
        W = precision_factors(covs)
        h = responsibilities(x, np.log(weights), means, W)
        A = solve_stable_systems(x, v, h, P, margin, self.solver)
        noise = residual_covariances(x, v, h, A, 1e-4)
        # 4. refinement
        n_iter = 0
        if self.refine and self.max_iter > 0 and K * d > 0:
            weights, means, W, A, noise, P, n_iter = refine(
                x, v, P, margin, weights, means, W, A, noise, self.objective,
                learn_P=self.lyapunov == "learned" and d > 1, max_iter=self.max_iter)
        if self.objective == "mse" or not self.refine:
            h = responsibilities(x, np.log(weights), means, W)
            noise = residual_covariances(x, v, h, A, 1e-4)
        covs = np.linalg.inv(W @ np.swapaxes(W, 1, 2))
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        # keep the joint covariance [[Σ, ΣAᵀ], [AΣ, AΣAᵀ + Ω]] numerically positive definite:
        # its Schur complement is Ω, floored relative to the scale of AΣAᵀ
        out_scale = np.trace(A @ covs @ np.swapaxes(A, 1, 2), axis1=1, axis2=2) / d
        lam_min = np.linalg.eigvalsh(noise)[:, 0]
        noise = noise + np.clip(1e-8 * out_scale - lam_min, 0.0, None)[:, None, None] * np.eye(d)

        # back to the data's units; the model changes only once everything succeeded
        # (a fit that raises leaves an earlier fit untouched)
        rate = s_v / s_x      # (the data's rate; ``rate``, the argument, is not used below)
        fitted = {"weights_": weights / weights.sum(), "means_": s_x * means + target,
                  "covariances_": s_x**2 * covs, "A_": rate * A, "P_": P,
                  "target_": np.asarray(target, dtype=float), "noise_": s_v**2 * noise,
                  "margin_": margin * rate, "extent_": extent, "duration_": duration, "n_features_in_": d, "n_iter_": n_iter,
                  "box_": _start_box(Xall), "scale_": np.array([s_x, s_v]),
                  "v_data_": float(np.max(np.einsum("nd,de,ne->n", Xall - target, P, Xall - target)))}
        worst = _certificate(fitted["A_"], fitted["P_"])
        if not worst <= -fitted["margin_"]:
            raise RuntimeError(f"SEDS fit produced a model whose certificate {worst:.3g} fails the required "
                               f"margin {-fitted['margin_']:.3g}; refusing to return an uncertified model")
        candidate = SEDS.__new__(type(self))
        candidate.__dict__.update(fitted, **{k: getattr(self, k) for k in
                                             ("horizon", "horizon_method", "exponent", "far_exponent")})
        candidate._finalize()                  # derived quantities, computed before self changes
        fitted.update({k: v for k, v in candidate.__dict__.items() if k not in fitted})
        self.__dict__.update(fitted)
        self.fit_time_ = time.perf_counter() - t0
        logger.debug("SEDS fit: K=%d d=%d n=%d certificate=%.3g time=%.3fs", K, d, len(x), worst, self.fit_time_)
        return self

    def _finalize(self):
        """Derived quantities (precision factors, b_k, gmm_, the rates) from the stored parameters."""
        from probmp.gmm import GaussianMixture

        # the certified and the required rate (class docstring, ``horizon``)
        lam = np.linalg.eigvalsh(self.P_)
        self.certified_rate_T_ = float(self.margin_ / lam[-1] * self.duration_)
        box = getattr(self, "box_", None)
        if box is None:
            self.required_rate_T_ = float("nan")
        else:
            d = box.shape[1]
            bits = (np.arange(2**d)[:, None] >> np.arange(d)) & 1
            corners = np.where(bits == 1, box[1], box[0]) - self.target_
            vbar = float(np.max(np.einsum("ni,ij,nj->n", corners, self.P_, corners)))
            v_eps = float(lam[0]) * (_HORIZON_TOLERANCE * self.extent_) ** 2
            H = 3.0 if self.horizon is None else float(self.horizon)
            self.required_rate_T_ = max(float(np.log(vbar / v_eps)), 0.0) / H
        # the shaped rate that the command enforces (horizon_method="command"): G(V̄) = H·T
        self.rate_ = None
        if self.horizon is not None and self.horizon_method == "command":
            if box is None:
                raise ValueError("horizon_method='command' needs the box of starts (box_), which the model lacks")
            self.rate_ = ShapedRate.for_horizon(float(self.horizon) * self.duration_, vbar, self.v_data_, v_eps,
                                                float(self.exponent), float(self.far_exponent), hold=True)
            s_x, s_v = self.scale_
            self._command = (0.0, 1.0 / s_x, np.pi / (_BAND * s_v))     # κ_ξ, σ_ξ (unused with κ_ξ = 0), τ
        self.decay_rate_T_ = float("nan") if self.rate_ is None else float(self.rate_.rho0 * self.duration_)

        self._W = precision_factors(self.covariances_)
        with np.errstate(divide="ignore"):
            self._log_weights = np.log(self.weights_)
        # V below this is "at the target": the rollout's step rule does not substep there
        self._V_floor = ((1e-9 * max(self.extent_, np.finfo(float).tiny)) ** 2
                         * float(np.linalg.eigvalsh(self.P_)[0]))
        self.b_ = -np.einsum("kde,e->kd", self.A_, self.target_)
        d = self.target_.shape[0]
        K = len(self.weights_)
        out_means = np.einsum("kde,ke->kd", self.A_, self.means_) + self.b_
        cross = self.covariances_ @ np.swapaxes(self.A_, 1, 2)                 # Σ_k A_kᵀ
        out_cov = self.A_ @ cross + self.noise_
        joint = np.empty((K, 2 * d, 2 * d))
        joint[:, :d, :d] = self.covariances_
        joint[:, :d, d:] = cross
        joint[:, d:, :d] = np.swapaxes(cross, 1, 2)
        joint[:, d:, d:] = 0.5 * (out_cov + np.swapaxes(out_cov, 1, 2))
        self.gmm_ = GaussianMixture.from_parameters(self.weights_, np.hstack([self.means_, out_means]), joint)

    # -------------------------------------------------------------- inference
    def certificate(self) -> float:
        """Worst Lyapunov margin max_k λ_max(A_kᵀ P + P A_k), in the data's units.

        Negative means V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) is a strict Lyapunov function;
        a fitted model always has ``certificate() <= -margin_``.
        """
        self._check_fitted()
        return _certificate(self.A_, self.P_)

    def attractor(self) -> np.ndarray:
        """The target ξ*, shape (d,)."""
        self._check_fitted()
        return self.target_

    def responsibilities(self, X) -> np.ndarray:
        """h_k(ξ) for every point.

        Parameters
        ----------
        X : array_like (n, d)

        Returns
        -------
        ndarray (n, K)
        """
        self._check_fitted()
        X = self._check_points(X)
        return responsibilities(X, self._log_weights, self.means_, self._W)

    def predict(self, X) -> np.ndarray:
        """Velocities ξ̇ = f(ξ) + u(ξ): the fitted field plus the certified decay command.

        u is zero with ``horizon`` None or ``horizon_method="margin"``, and wherever f already
        decreases V at the rate ρ(V) (:meth:`fitted_field` gives f alone).

        Parameters
        ----------
        X : array_like (n, d) or (d,)

        Returns
        -------
        ndarray (n, d)

        Raises
        ------
        ValueError
            For points so far from the target that the command's velocity leaves the float range.
        """
        self._check_fitted()
        return self._F(self._check_points(X))

    def fitted_field(self, X) -> np.ndarray:
        """The mixture of linear systems f(ξ) = Σ_k h_k(ξ)(A_k ξ + b_k) without the command.

        :meth:`predict` is f plus the stabilizing command of ``horizon_method="command"``
        (f itself otherwise); GMR on ``gmm_`` reproduces f.

        Parameters
        ----------
        X : array_like (n, d) or (d,)

        Returns
        -------
        ndarray (n, d)
        """
        self._check_fitted()
        return self._f(self._check_points(X))

    def decay(self, X) -> np.ndarray:
        """ρ(V(ξ)) (1/s), the rate the command enforces (V̇ ≤ −ρV), (n, d) -> (n,).

        Raises
        ------
        ValueError
            If the model has no command (``horizon`` None or ``horizon_method="margin"``).
        """
        self._check_fitted()
        if self.rate_ is None:
            raise ValueError("this SEDS model has no shaped rate: fit it with horizon set and horizon_method='command'")
        return self.rate_.rate(self._V(self._check_points(X)))

    def lyapunov_derivative(self, X) -> np.ndarray:
        """V̇ = ∇V(ξ)ᵀ ξ̇ = 2(ξ − ξ*)ᵀ P F(ξ) along :meth:`predict`, (n, d) -> (n,)."""
        self._check_fitted()
        X = self._check_points(X)
        return 2.0 * np.einsum("nd,de,ne->n", X - self.target_, self.P_, self._F(X))

    def _F(self, X):
        """The velocity of :meth:`predict` on validated rows: f, plus the command where it has one.

        The command (:func:`ds.stabilizer.decay_command`, the generalised stabilizing command
        with the decay term ρ(V) of ``rate_`` for V = (ξ − ξ*)ᵀP(ξ − ξ*), ∇V = 2P(ξ − ξ*))
        is zero wherever f already decreases V at the rate ρ(V) with the margin band, so it
        corrects f only where f is slower than the certified rate.
        """
        f = self._f(X)
        if self.rate_ is None:
            return f
        # with κ_ξ = 0 the command uses ∇V only through its direction
        def value_gradient(xt, s):
            Pxt = xt @ self.P_
            return np.einsum("nd,nd->n", xt, Pxt), 2.0 * Pxt

        return direction_form_field(f, X - self.target_, value_gradient, self.rate_.rate, *self._command,
                                    bare="fitted_field")

    def _f(self, X):
        h = responsibilities(X, self._log_weights, self.means_, self._W)        # (n, K)
        y = self.A_ @ (X - self.target_).T                                     # (K, d, n)
        out = (h.T[:, None, :] * y).sum(axis=0).T
        if not np.isfinite(out).all():
            # far from the data a component with h_k = 0 may overflow (0 · inf): only the
            # components that carry weight enter the sum
            with np.errstate(invalid="ignore", over="ignore"):
                out = np.where(h.T[:, None, :] > 0, h.T[:, None, :] * y, 0.0).sum(axis=0).T
        return out

    def lyapunov_function(self, X) -> np.ndarray:
        """V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) for (n, d) points -> (n,)."""
        self._check_fitted()
        X = self._check_points(X) - self.target_
        return np.einsum("nd,de,ne->n", X, self.P_, X)

    # ------------------------------------------------------- rollout hooks
    def _field(self):
        self._check_fitted()
        return self._F

    def _V(self, x):
        e = x - self.target_
        return np.einsum("nd,de,ne->n", e, self.P_, e)

    def _step(self, x, dt, method, f):
        """One output step of length dt; steps that would increase V are redone with substeps.

        The exact flow decreases V = (ξ − ξ*)ᵀ P (ξ − ξ*) strictly, so a step that
        increases it is an integration error (typically chattering across a sharp
        switch between Gaussians); such start points are re-integrated over the same
        dt with 2, 4, …, up to ``_MAX_SUBSTEPS`` substeps until V decreases on every
        substep.
        """
        if self.rate_ is None:
            return descending_step(STEP_RULES[method], f, x, dt, self._V, self._V_floor, _MAX_SUBSTEPS)
        # the command: the step must keep the certified rate down to V_ε and a decrease below it; the
        # field is Lipschitz at the target (κ_ξ = 0, the rate held below V_ε), so no row chatters there
        return self.rate_.step(STEP_RULES[method], f, x, dt, self._V, self.target_, 0.0, floor=self._V_floor,
                               max_substeps=_MAX_SUBSTEPS)

    # --------------------------------------------------------------------- io
    def to_state(self):
        self._check_fitted()
        params = self.get_params(deep=False)
        if not (params["random_state"] is None or isinstance(params["random_state"], (int, np.integer))):
            params["random_state"] = None
        elif params["random_state"] is not None:
            params["random_state"] = int(params["random_state"])
        params.update(n_components=int(self.n_components), margin=float(self.margin),
                      max_iter=int(self.max_iter), refine=bool(self.refine),
                      rate=float(self.rate), horizon=None if self.horizon is None else float(self.horizon),
                      horizon_method=str(self.horizon_method), exponent=float(self.exponent),
                      far_exponent=float(self.far_exponent),
                      margin_=float(self.margin_), extent_=float(self.extent_),
                      duration_=float(self.duration_), n_iter_=int(self.n_iter_))
        arrays = {"weights": self.weights_, "means": self.means_, "covariances": self.covariances_,
                  "A": self.A_, "P": self.P_, "target": self.target_, "noise": self.noise_}
        if getattr(self, "box_", None) is not None:
            arrays["box"] = self.box_
        if getattr(self, "scale_", None) is not None:        # files before the shaped rate have none
            arrays["scale"] = self.scale_
            params["v_data_"] = float(self.v_data_)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        own = {k: params[k] for k in ("n_components", "objective", "lyapunov", "margin", "refine",
                                      "max_iter", "solver", "random_state")}
        own["rate"] = params.get("rate", 0.0)           # files of the previous layout: margin only
        own["horizon"] = params.get("horizon")          # files before issue 22's horizon: None
        # files before the shaped rate: a horizon was met by the margin, and there was no command
        own["horizon_method"] = params.get("horizon_method", "margin")
        own["exponent"] = params.get("exponent", 0.5)
        own["far_exponent"] = params.get("far_exponent", 2.0)
        model = cls(**own)
        cls._check_params(model)          # the class's own checks, on the instance built here
        model.weights_ = check_array(arrays["weights"], "weights", ndim=1)
        K = len(model.weights_)
        model.means_ = check_array(arrays["means"], "means", ndim=2)
        d = model.means_.shape[1]
        model.covariances_ = check_array(arrays["covariances"], "covariances", shape=(K, d, d))
        model.A_ = check_array(arrays["A"], "A", shape=(K, d, d))
        model.P_ = check_array(arrays["P"], "P", shape=(d, d))
        model.target_ = check_array(arrays["target"], "target", shape=(d,))
        model.noise_ = check_array(arrays["noise"], "noise", shape=(K, d, d))
        model.margin_ = float(params["margin_"])
        model.extent_ = float(params["extent_"])
        model.duration_ = float(params.get("duration_", float("nan")))
        model.n_iter_ = int(params["n_iter_"])
        model.box_ = check_array(arrays["box"], "box", shape=(2, d)) if "box" in arrays else None
        model.scale_ = check_array(arrays["scale"], "scale", shape=(2,), positive=True) if "scale" in arrays else None
        model.v_data_ = float(params.get("v_data_", float("nan")))
        if model.horizon is not None and model.horizon_method == "command" and \
                (model.scale_ is None or not model.v_data_ > 0):
            raise ValueError("model file holds a SEDS model with horizon_method='command' but no scale or v_data_")
        model.n_features_in_ = d
        cls._finalize(model)
        if not model.certificate() <= -model.margin_:
            raise ValueError("model file holds a SEDS model whose stability certificate fails")
        return model
