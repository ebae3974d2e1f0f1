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
3. A convex semidefinite program for the A_k: least squares on the velocities,
   Σ_k h_k(ξ_i) A_k (ξ_i − ξ*) ≈ ξ̇_i, which is linear in the stacked A_k, subject to
   the Lyapunov inequalities. The regressor matrix is compressed once by a QR
   factorisation, so the program's size does not depend on the number of samples;
   the cvxpy problem is built once per (K, d) and re-solved with new parameters.
   Clarabel solves it, SCS is the fallback, and a failure of both raises.
4. Optional nonconvex refinement (``refine=True``) of priors, means, covariances
   and the A_k as in the original SEDS, with an MSE or likelihood objective,
   analytic gradients and L-BFGS. The parameterisation
   A_k = P⁻¹(−(L_k L_kᵀ + ½ margin I) + S_k), S_k skew-symmetric, priors by softmax
   and covariances by Cholesky factors of their inverses, keeps every iterate
   stable and valid. With ``lyapunov="learned"`` (and d > 1) P = C Cᵀ is refined
   jointly, starting from the LPV-DS estimate, with the margin scaled so that it
   holds for P normalised to trace d. The likelihood objective also learns the
   velocity noise covariances Ω_k of the joint model (below).

Measured on LASA (``benchmarks/lasa.py``: 26 single-pattern shapes, train demos 1–4,
test 5–7, every 2nd sample) the defaults — K = 15, likelihood objective, learned P,
margin 0.05, refinement with 100 L-BFGS iterations — reach a mean test velocity RMSE
of 4.65 (direction error 0.068, DTW 2161), against 6.34 (0.099, 3954) for the
published SEDS re-run and 5.49 (0.078) for LPV-DS; the median fit takes about 0.3 s
with one BLAS thread. The MSE objective fits the training demonstrations more closely
but generalises worse (test RMSE 4.79); without refinement the test RMSE is 5.01.

The certificate max_k λ_max(A_kᵀ P + P A_k) is verified numerically before
``fit`` returns; a model that fails it is never returned.

The fitted ``gmm_`` is the joint mixture over [ξ, ξ̇] consistent with the DS:
component k has mean [μ_k; A_k μ_k + b_k] and covariance
[[Σ_k, Σ_k A_kᵀ], [A_k Σ_k, A_k Σ_k A_kᵀ + Ω_k]], with Ω_k the component's
residual velocity covariance, so GMR on it reproduces :meth:`SEDS.predict`.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp, softmax

from ds.lyapunov import (certificate as _certificate, estimate_lyapunov, lyapunov_margins,
                         shift_to_margin, solve_cvxpy, stable_factors, stable_matrices)
from probmp.io import register
from probmp.validation import check_array, check_demos, check_positive, check_random_state

__all__ = ["SEDS"]

logger = logging.getLogger(__name__)

_LOG_2PI = np.log(2.0 * np.pi)
_END_TOL = 1e-2          # demos "end at a common point" within this fraction of the data extent
_MARGIN_SAFETY = 1.02    # the solvers enforce a slightly larger margin than the one certified
_ROLLOUT_MAX_STEPS = 10_000
_MAX_SUBSTEPS = 1024     # finest subdivision of a rollout step along which V would increase
_MAX_PRECISION_FACTOR = 300.0   # refined (scaled) standard deviations stay above ~1/300 (see _Packer.bounds)
_P_SAMPLES = 600         # at most about this many samples enter the Lyapunov-matrix estimation

# cvxpy problems for the A_k, built once per (K, d) and re-solved with new parameters
_SDP_CACHE: dict = {}


# --------------------------------------------------------------------------- helpers
def _tril(d):
    return np.tril_indices(d)


def _prec_chol(cov):
    """Lower Cholesky factor W of Σ⁻¹ for every (K, d, d) covariance (Σ⁻¹ = W Wᵀ)."""
    prec = np.linalg.inv(cov)
    prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
    return np.linalg.cholesky(prec)


def _log_gauss(x, means, W):
    """log N(x_i; μ_k, Σ_k) for x (n, d), means (K, d), precision factors W (K, d, d) -> (n, K)."""
    delta = x.T[None] - means[:, :, None]                               # (K, d, n)
    z = np.swapaxes(W, 1, 2) @ delta
    logdet = np.log(np.diagonal(W, axis1=1, axis2=2)).sum(axis=1)
    return (logdet - 0.5 * x.shape[1] * _LOG_2PI - 0.5 * (z * z).sum(axis=1).T)


def _responsibilities(x, log_weights, means, W):
    """h_k(x_i) -> (n, K)."""
    ll = _log_gauss(x, means, W) + log_weights
    ll -= ll.max(axis=1, keepdims=True)
    h = np.exp(ll)
    h /= h.sum(axis=1, keepdims=True)
    return h


def _solve_A(x, v, h, P, margin, solver, ridge=1e-6):
    """Convex step: the A_k minimising Σ_i ‖Σ_k h_ik A_k x_i − v_i‖² s.t. A_kᵀP + PA_k ⪯ −margin I.

    Returns A (K, d, d) whose certificate has been verified (repaired by
    :func:`ds.lyapunov.shift_to_margin` if the solver's tolerance left a tiny violation).
    """
    import cvxpy as cp

    n, d = x.shape
    K = h.shape[1]
    m = K * d * d
    # Φ[(i, a), (k, a, b)] = h_ik x_ib: (Σ_k h_ik A_k x_i)_a with A_k flattened row-major
    eye = np.eye(d)
    Phi = (h[:, None, :, None, None] * eye[None, :, None, :, None] * x[:, None, None, None, :]).reshape(n * d, m)
    lam = ridge * max(n, 1)
    Phi = np.vstack([Phi, np.sqrt(lam) * np.eye(m)])
    y = np.concatenate([v.reshape(-1), np.zeros(m)])
    Q, R = np.linalg.qr(Phi)
    c = Q.T @ y
    key = (K, d)
    if key not in _SDP_CACHE:
        a = cp.Variable(m)
        R_par = cp.Parameter((m, m))
        c_par = cp.Parameter(m)
        P_par = cp.Parameter((d, d), PSD=True)
        margin_par = cp.Parameter(nonneg=True)
        cons = []
        for k in range(K):
            Ak = cp.reshape(a[k * d * d:(k + 1) * d * d], (d, d), order="C")
            Mk = Ak.T @ P_par + P_par @ Ak
            cons.append(0.5 * (Mk + Mk.T) + margin_par * eye << 0)
        prob = cp.Problem(cp.Minimize(cp.sum_squares(R_par @ a - c_par)), cons)
        _SDP_CACHE[key] = (prob, a, R_par, c_par, P_par, margin_par)
    prob, a, R_par, c_par, P_par, margin_par = _SDP_CACHE[key]
    scale = max(float(np.abs(R).max()), 1e-300)
    R_par.value = R / scale
    c_par.value = c / scale
    P_par.value = P
    margin_par.value = margin * _MARGIN_SAFETY
    what = f"SEDS A_k semidefinite program (K={K}, d={d})"
    errors = []
    for name in dict.fromkeys([solver.upper(), "SCS"]):
        try:
            used = solve_cvxpy(prob, name, what=what)
        except RuntimeError as exc:
            errors.append(str(exc))
            continue
        A = np.asarray(a.value, dtype=float).reshape(K, d, d)
        worst = float(np.max(lyapunov_margins(A, P)))
        if worst <= -margin:
            return A
        if worst <= -0.9 * margin:
            # a solver-tolerance effect: shift the violators by exactly their violation
            return shift_to_margin(A, P, margin * _MARGIN_SAFETY)
        errors.append(f"{what}: solver {used} returned A_k with Lyapunov margin {worst:.3g}, "
                      f"required <= {-margin:.3g}")
        logger.warning(errors[-1])
    raise RuntimeError("; ".join(errors))


# ----------------------------------------------------------------- refinement
class _Packer:
    """Flat parameter vector <-> (α, μ, W, L, N[, V][, C]) of the refinement."""

    def __init__(self, K, d, with_noise, with_P=False):
        self.K, self.d = K, d
        self.il = _tril(d)
        self.iu = np.triu_indices(d, 1)
        nt = len(self.il[0])
        self.sizes = [("alpha", K), ("mu", K * d), ("w", K * nt), ("L", K * d * d), ("N", K * len(self.iu[0]))]
        if with_noise:
            self.sizes.append(("v", K * nt))
        if with_P:
            self.sizes.append(("c", nt))
        self.nt = nt
        self.offsets = np.cumsum([0] + [s for _, s in self.sizes])
        self.diag_pos = np.flatnonzero(self.il[0] == self.il[1])

    def _tri_to_mat(self, t):
        d = self.d
        t = t.reshape(-1, self.nt).copy()
        t[:, self.diag_pos] = np.exp(t[:, self.diag_pos])
        M = np.zeros((t.shape[0], d, d))
        M[:, self.il[0], self.il[1]] = t
        return M

    def _mat_to_tri(self, M):
        t = M[:, self.il[0], self.il[1]].copy()
        t[:, self.diag_pos] = np.log(t[:, self.diag_pos])
        return t.ravel()

    def _tri_grad(self, G, M):
        """Gradient w.r.t. tril params (log-diagonal) from the gradient G w.r.t. the matrix M."""
        g = G[:, self.il[0], self.il[1]].copy()
        g[:, self.diag_pos] *= M[:, self.il[0], self.il[1]][:, self.diag_pos]
        return g.ravel()

    def bounds(self, max_precision_factor):
        """L-BFGS-B bounds: the precision factors W (and V) stay below ``max_precision_factor``.

        This keeps every covariance above ~1/max_precision_factor² (in the scaled units),
        so that the likelihood objective cannot collapse a Gaussian onto a few samples.
        """
        lo = np.full(self.offsets[-1], -np.inf)
        hi = np.full(self.offsets[-1], np.inf)
        for i, (name, _) in enumerate(self.sizes):
            if name in ("w", "v"):
                block = slice(self.offsets[i], self.offsets[i + 1])
                is_diag = np.zeros(self.nt, bool)
                is_diag[self.diag_pos] = True
                is_diag = np.tile(is_diag, self.K)
                lo[block] = np.where(is_diag, -np.inf, -max_precision_factor)
                hi[block] = np.where(is_diag, np.log(max_precision_factor), max_precision_factor)
        return lo, hi

    def pack(self, alpha, mu, W, L, N, V=None, C=None):
        parts = [alpha, mu.ravel(), self._mat_to_tri(W), L.ravel(), N[:, self.iu[0], self.iu[1]].ravel()]
        if V is not None:
            parts.append(self._mat_to_tri(V))
        if C is not None:
            parts.append(self._mat_to_tri(C[None]))
        return np.concatenate(parts)

    def unpack(self, theta):
        K, d = self.K, self.d
        get = {name: theta[self.offsets[i]:self.offsets[i + 1]] for i, (name, _) in enumerate(self.sizes)}
        N = np.zeros((K, d, d))
        N[:, self.iu[0], self.iu[1]] = get["N"].reshape(K, -1)
        out = dict(alpha=get["alpha"], mu=get["mu"].reshape(K, d), W=self._tri_to_mat(get["w"]),
                   L=get["L"].reshape(K, d, d), N=N)
        if "v" in get:
            out["V"] = self._tri_to_mat(get["v"])
        if "c" in get:
            out["C"] = self._tri_to_mat(get["c"])[0]
        return out

    def pack_grad(self, p, g_alpha, g_mu, g_W, g_L, g_N, g_V=None, g_C=None):
        parts = [g_alpha, g_mu.ravel(), self._tri_grad(g_W, p["W"]), g_L.ravel(),
                 (g_N - np.swapaxes(g_N, 1, 2))[:, self.iu[0], self.iu[1]].ravel()]
        if g_V is not None:
            parts.append(self._tri_grad(g_V, p["V"]))
        if g_C is not None:
            parts.append(self._tri_grad(g_C[None], p["C"][None]))
        return np.concatenate(parts)


def _refine_objective(theta, packer, xT, vT, P_inv, margin, objective):
    """Loss and analytic gradient of the refinement (MSE or negative mean log-likelihood).

    ``xT`` and ``vT`` are the (d, n) transposed data. Arrays are laid out (K, d, n),
    so that every contraction is a batched matrix product and every reduction
    runs over contiguous rows.
    """
    p = packer.unpack(theta)
    d, n = xT.shape
    alpha, mu, W, L, N = p["alpha"], p["mu"], p["W"], p["L"], p["N"]
    amax = alpha.max()
    log_pi = alpha - (amax + np.log(np.exp(alpha - amax).sum()))
    delta = xT[None] - mu[:, :, None]                                  # (K, d, n)
    z = np.swapaxes(W, 1, 2) @ delta                                   # Wᵀ δ
    logdetW = np.log(np.diagonal(W, axis1=1, axis2=2)).sum(axis=1)
    ell = (log_pi + logdetW - 0.5 * d * _LOG_2PI)[:, None] - 0.5 * (z * z).sum(axis=1)   # (K, n)
    if "C" in p:
        # P = C Cᵀ learned too; the margin is scaled so that it holds for P·d/trace(P)
        C = p["C"]
        P = C @ C.T
        P_inv = np.linalg.inv(P)
        margin = margin * np.trace(P) / d
    A = stable_matrices(L, N, P_inv, margin)
    y = A @ xT                                                         # A_k x_i, (K, d, n)
    if objective == "mse":
        h = np.exp(ell - ell.max(axis=0))
        h /= h.sum(axis=0)
        f = (h[:, None, :] * y).sum(axis=0)                            # (d, n)
        r = f - vT
        loss = float((r * r).sum()) / n
        gA = (2.0 / n) * ((h[:, None, :] * r[None]) @ xT.T)            # Σ_i h_ik r_i x_iᵀ
        g = (2.0 / n) * (y * r[None]).sum(axis=1)                      # dL/dh, (K, n)
        G = h * (g - (h * g).sum(axis=0))                              # dL/dℓ
        g_V = None
    else:
        V = p["V"]
        e = vT[None] - y                                               # (K, d, n)
        u = np.swapaxes(V, 1, 2) @ e
        logdetV = np.log(np.diagonal(V, axis1=1, axis2=2)).sum(axis=1)
        joint = ell + (logdetV - 0.5 * d * _LOG_2PI)[:, None] - 0.5 * (u * u).sum(axis=1)
        jmax = joint.max(axis=0)
        ex = np.exp(joint - jmax)
        tot = ex.sum(axis=0)
        loss = -float(np.mean(jmax + np.log(tot)))
        G = -(ex / tot) / n                                            # dL/dℓ = dL/dm
        Vu = V @ u                                                     # Ω⁻¹ e
        gA = (G[:, None, :] * Vu) @ xT.T                               # dm/dy = Ω⁻¹ e
        g_V = -((G[:, None, :] * e) @ np.swapaxes(u, 1, 2)) + G.sum(axis=1)[:, None, None] * _inv_diag(V)
    Gsum = G.sum(axis=1)
    g_alpha = Gsum - np.exp(log_pi) * Gsum.sum()
    Wz = W @ z                                                         # Λ δ
    g_mu = (G[:, None, :] * Wz).sum(axis=2)
    g_W = -((G[:, None, :] * delta) @ np.swapaxes(z, 1, 2)) + Gsum[:, None, None] * _inv_diag(W)
    g_M = P_inv.T @ gA                                                  # A = P⁻¹ M
    g_L = -(g_M + np.swapaxes(g_M, 1, 2)) @ L
    g_C = None
    if "C" in p:
        M = P @ A
        g_P = -(P_inv @ gA @ np.swapaxes(M, 1, 2) @ P_inv).sum(axis=0)
        g_P -= 0.5 * (margin / np.trace(P)) * np.trace(g_M, axis1=1, axis2=2).sum() * np.eye(d)
        g_C = (g_P + g_P.T) @ C
    return loss, packer.pack_grad(p, g_alpha, g_mu, g_W, g_L, g_M, g_V, g_C)


def _inv_diag(M):
    K, d, _ = M.shape
    out = np.zeros_like(M)
    idx = np.arange(d)
    out[:, idx, idx] = 1.0 / M[:, idx, idx]
    return out


def _residual_covariances(x, v, h, A, reg):
    """Ω_k: responsibility-weighted covariance of v − A_k x, plus reg·I -> (K, d, d)."""
    e = v[:, None, :] - np.einsum("kde,ne->nkd", A, x)
    w = h / np.maximum(h.sum(axis=0), 1e-300)
    omega = np.einsum("nk,nkd,nke->kde", w, e, e)
    return 0.5 * (omega + np.swapaxes(omega, 1, 2)) + reg * np.eye(x.shape[1])


# ------------------------------------------------------------------------ model
@register
class SEDS:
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
        Certified margin in the data's units.
    extent_ : float
        Largest range of the training positions over the dimensions.
    fit_time_ : float
        Seconds spent in :meth:`fit`.
    n_iter_ : int
        Refinement iterations (0 without refinement).
    """

    def __init__(self, n_components=15, objective="likelihood", lyapunov="learned", margin=5e-2,
                 refine=True, max_iter=100, solver="CLARABEL", random_state=None):
        self.n_components = n_components
        self.objective = objective
        self.lyapunov = lyapunov
        self.margin = margin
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
        check_positive(self.margin, "margin")
        if not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 0:
            raise ValueError(f"max_iter must be a non-negative integer, got {self.max_iter!r}")
        if not isinstance(self.solver, str):
            raise TypeError(f"solver must be a string naming a cvxpy solver, got {type(self.solver).__name__}")

    def _check_fitted(self):
        if not hasattr(self, "A_"):
            from sklearn.exceptions import NotFittedError
            raise NotFittedError("this SEDS model is not fitted yet: call fit")

    def _check_points(self, X, name="X"):
        X = check_array(X, name)
        d = self.target_.shape[0]
        if X.ndim == 1 and X.shape[0] == d:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != d:
            raise ValueError(f"{name} must have shape (n, {d}), got {np.shape(X)}")
        return X

    # -------------------------------------------------------------------- fit
    def fit(self, X, Xdot, target=None) -> "SEDS":
        """Fit the model to demonstrations.

        Parameters
        ----------
        X : list of array_like, each (n_steps_i, d), or array (n_demos, n_steps, d)
            Demonstrated positions ξ.
        Xdot : same structure as X
            Demonstrated velocities ξ̇.
        target : array_like (d,), optional
            Target ξ*. By default the demonstrations' common end point; they must
            all end within 1% of the data's extent of each other, else ``ValueError``.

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
        margin = float(self.margin)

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
        W = _prec_chol(covs)
        h = _responsibilities(x, np.log(weights), means, W)
        A = _solve_A(x, v, h, P, margin, self.solver)
        noise = _residual_covariances(x, v, h, A, 1e-4)
        # 4. refinement
        self.n_iter_ = 0
        if self.refine and self.max_iter > 0 and K * d > 0:
            weights, means, W, A, noise, P = self._refine(x, v, P, margin, weights, means, W, A, noise)
        if self.objective == "mse" or not self.refine:
            h = _responsibilities(x, np.log(weights), means, W)
            noise = _residual_covariances(x, v, h, A, 1e-4)
        covs = np.linalg.inv(W @ np.swapaxes(W, 1, 2))
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        # keep the joint covariance [[Σ, ΣAᵀ], [AΣ, AΣAᵀ + Ω]] numerically positive definite:
        # its Schur complement is Ω, floored relative to the scale of AΣAᵀ
        out_scale = np.trace(A @ covs @ np.swapaxes(A, 1, 2), axis1=1, axis2=2) / d
        lam_min = np.linalg.eigvalsh(noise)[:, 0]
        noise = noise + np.clip(1e-8 * out_scale - lam_min, 0.0, None)[:, None, None] * np.eye(d)

        # back to the data's units
        rate = s_v / s_x
        self.weights_ = weights / weights.sum()
        self.means_ = s_x * means + target
        self.covariances_ = s_x**2 * covs
        self.A_ = rate * A
        self.P_ = P
        self.target_ = np.asarray(target, dtype=float)
        self.noise_ = s_v**2 * noise
        self.margin_ = margin * rate
        self.extent_ = extent
        self.n_features_in_ = d
        self._finalize()
        worst = self.certificate()
        if not worst <= -self.margin_:
            raise RuntimeError(f"SEDS fit produced a model whose certificate {worst:.3g} fails the required "
                               f"margin {-self.margin_:.3g}; refusing to return an uncertified model")
        self.fit_time_ = time.perf_counter() - t0
        logger.debug("SEDS fit: K=%d d=%d n=%d certificate=%.3g time=%.3fs", K, d, len(x), worst, self.fit_time_)
        return self

    def _refine(self, x, v, P, margin, weights, means, W, A, noise):
        K, d = A.shape[0], A.shape[1]
        likelihood = self.objective == "likelihood"
        learn_P = self.lyapunov == "learned" and d > 1
        packer = _Packer(K, d, likelihood, learn_P)
        m_fit = margin * _MARGIN_SAFETY
        L, N = stable_factors(A, P, m_fit)
        V = _prec_chol(noise) if likelihood else None
        alpha = np.log(np.maximum(weights, 1e-12))
        theta0 = packer.pack(alpha, means, W, L, N, V, np.linalg.cholesky(P) if learn_P else None)
        P_inv = np.linalg.inv(P)
        xT = np.ascontiguousarray(x.T)
        vT = np.ascontiguousarray(v.T)
        lo, hi = packer.bounds(_MAX_PRECISION_FACTOR)
        theta0 = np.clip(theta0, lo, hi)
        res = minimize(_refine_objective, theta0, args=(packer, xT, vT, P_inv, m_fit, self.objective),
                       jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)),
                       options={"maxiter": int(self.max_iter)})
        theta = res.x if np.all(np.isfinite(res.x)) and np.isfinite(res.fun) else theta0
        p = packer.unpack(theta)
        self.n_iter_ = int(res.nit)
        if learn_P:
            P = p["C"] @ p["C"].T
            m_fit = m_fit * np.trace(P) / d
            P_inv = np.linalg.inv(P)
        A_new = stable_matrices(p["L"], p["N"], P_inv, m_fit)
        P = d * P / np.trace(P)
        P = 0.5 * (P + P.T)
        noise_new = np.linalg.inv(p["V"] @ np.swapaxes(p["V"], 1, 2)) if likelihood else noise
        return softmax(p["alpha"]), p["mu"], p["W"], A_new, noise_new, P

    def _finalize(self):
        """Derived quantities (precision factors, b_k, gmm_) from the stored parameters."""
        from probmp.gmm import GaussianMixture

        self._W = _prec_chol(self.covariances_)
        with np.errstate(divide="ignore"):
            self._log_weights = np.log(self.weights_)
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
        return _responsibilities(X, self._log_weights, self.means_, self._W)

    def predict(self, X) -> np.ndarray:
        """Velocities f(ξ) = Σ_k h_k(ξ)(A_k ξ + b_k).

        Parameters
        ----------
        X : array_like (n, d) or (d,)

        Returns
        -------
        ndarray (n, d)
        """
        self._check_fitted()
        X = self._check_points(X)
        return self._f(X)

    def _f(self, X):
        h = _responsibilities(X, self._log_weights, self.means_, self._W)       # (n, K)
        y = self.A_ @ (X - self.target_).T                                     # (K, d, n)
        return (h.T[:, None, :] * y).sum(axis=0).T

    def lyapunov_function(self, X) -> np.ndarray:
        """V(ξ) = (ξ − ξ*)ᵀ P (ξ − ξ*) for (n, d) points -> (n,)."""
        self._check_fitted()
        X = self._check_points(X) - self.target_
        return np.einsum("nd,de,ne->n", X, self.P_, X)

    def rollout(self, x0, dt, n_steps=None, tol=None, method="rk4") -> np.ndarray:
        """Integrate ξ̇ = f(ξ) from one or many start points, vectorised over them.

        Integration stops after ``n_steps`` steps, or earlier once every
        trajectory is within ``tol`` of the target (all trajectories keep the same
        length; those already converged keep being integrated). The exact flow
        decreases the Lyapunov function V strictly; a step along which V would
        increase — an integration error, typically chattering across a sharp switch
        between two Gaussians when dt is large — is recomputed for that start point
        with 2, 4, … up to 1024 substeps, so the returned paths keep the certificate's
        monotone decrease while staying on the dt grid.

        Parameters
        ----------
        x0 : array_like (d,) or (m, d)
            Start point(s).
        dt : float
            Time step, > 0.
        n_steps : int, optional
            Maximum number of steps (default 10 000).
        tol : float, optional
            Convergence radius ‖ξ − ξ*‖ (default 1e-3 · ``extent_``); 0 disables
            early stopping.
        method : {"rk4", "euler"}
            Classical Runge–Kutta (default) or explicit Euler.

        Returns
        -------
        ndarray (n, d) for one start point, (m, n, d) for m start points
            The trajectory, starting with x0; n ≤ n_steps + 1.
        """
        self._check_fitted()
        d = self.target_.shape[0]
        x0 = check_array(x0, "x0")
        single = x0.ndim == 1
        if single:
            if x0.shape != (d,):
                raise ValueError(f"x0 must have shape ({d},) or (m, {d}), got {x0.shape}")
            x0 = x0[None]
        elif x0.ndim != 2 or x0.shape[1] != d or x0.shape[0] < 1:
            raise ValueError(f"x0 must have shape ({d},) or (m, {d}), got {x0.shape}")
        dt = check_positive(dt, "dt")
        if n_steps is None:
            n_steps = _ROLLOUT_MAX_STEPS
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        tol = 1e-3 * self.extent_ if tol is None else check_positive(tol, "tol", strict=False)
        if method not in ("rk4", "euler"):
            raise ValueError(f"method must be 'rk4' or 'euler', got {method!r}")
        floor = (1e-9 * max(self.extent_, np.finfo(float).tiny)) ** 2 * float(np.linalg.eigvalsh(self.P_)[0])
        path = [x0]
        x = x0
        for _ in range(int(n_steps)):
            if tol > 0 and np.all(np.linalg.norm(x - self.target_, axis=1) <= tol):
                break
            x = self._advance(x, dt, method, floor)
            path.append(x)
        out = np.stack(path, axis=1)
        return out[0] if single else out

    def _step(self, x, dt, method):
        f = self._f
        if method == "euler":
            return x + dt * f(x)
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def _V(self, x):
        e = x - self.target_
        return np.einsum("nd,de,ne->n", e, self.P_, e)

    def _advance(self, x, dt, method, floor):
        """One output step of length dt; steps that would increase V are redone with substeps.

        The exact flow decreases V = (ξ − ξ*)ᵀ P (ξ − ξ*) strictly, so a step that
        increases it is an integration error (typically chattering across a sharp
        switch between Gaussians); such start points are re-integrated over the same
        dt with 2, 4, …, up to ``_MAX_SUBSTEPS`` substeps until V decreases on every
        substep.
        """
        V0 = self._V(x)
        new = self._step(x, dt, method)
        bad = (self._V(new) > V0) & (V0 > floor)
        n_sub = 1
        while np.any(bad) and n_sub < _MAX_SUBSTEPS:
            n_sub *= 2
            idx = np.flatnonzero(bad)
            y, Vy = x[idx], V0[idx]
            ok = np.ones(len(idx), dtype=bool)
            for _ in range(n_sub):
                y = self._step(y, dt / n_sub, method)
                Vn = self._V(y)
                ok &= ~((Vn > Vy) & (Vy > floor))
                Vy = Vn
            new[idx] = y
            bad[idx] = ~ok
        return new

    # --------------------------------------------------------------------- io
    def get_params(self, deep=True) -> dict:
        """Constructor parameters (scikit-learn convention)."""
        return {name: getattr(self, name) for name in
                ("n_components", "objective", "lyapunov", "margin", "refine", "max_iter", "solver", "random_state")}

    def set_params(self, **params) -> "SEDS":
        """Set constructor parameters (scikit-learn convention)."""
        valid = self.get_params()
        for key, value in params.items():
            if key not in valid:
                raise ValueError(f"invalid parameter {key!r} for SEDS")
            setattr(self, key, value)
        return self

    def to_state(self):
        self._check_fitted()
        params = self.get_params()
        if not (params["random_state"] is None or isinstance(params["random_state"], (int, np.integer))):
            params["random_state"] = None
        elif params["random_state"] is not None:
            params["random_state"] = int(params["random_state"])
        params.update(n_components=int(self.n_components), margin=float(self.margin),
                      max_iter=int(self.max_iter), refine=bool(self.refine),
                      margin_=float(self.margin_), extent_=float(self.extent_), n_iter_=int(self.n_iter_))
        arrays = {"weights": self.weights_, "means": self.means_, "covariances": self.covariances_,
                  "A": self.A_, "P": self.P_, "target": self.target_, "noise": self.noise_}
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        own = {k: params[k] for k in ("n_components", "objective", "lyapunov", "margin", "refine",
                                      "max_iter", "solver", "random_state")}
        model = cls(**own)
        model._check_params()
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
        model.n_iter_ = int(params["n_iter_"])
        model.n_features_in_ = d
        model._finalize()
        if not model.certificate() <= -model.margin_:
            raise ValueError("model file holds a SEDS model whose stability certificate fails")
        return model
