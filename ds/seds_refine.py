"""SEDS's nonconvex refinement: every parameter by L-BFGS, stable at every iterate.

After the convex initialisation (:mod:`ds.seds_sdp`), :func:`refine` adjusts the priors,
means, covariances and the A_k of SEDS jointly, as in the original SEDS of
Khansari-Zadeh & Billard (2011), with an MSE or likelihood objective, analytic gradients
(:func:`refine_objective`) and L-BFGS-B. The parameterisation

    A_k = P⁻¹(−(L_k L_kᵀ + ½ margin I) + S_k),   S_k skew-symmetric (:func:`ds.lyapunov.stable_matrices`),

priors by softmax and covariances by Cholesky factors of their inverses keeps every
iterate stable and valid. With a learned P (d > 1) P = C Cᵀ is refined jointly, starting
from the LPV-DS estimate, with the margin scaled so that it holds for P normalised to
trace d. The likelihood objective also learns the velocity noise covariances Ω_k of the
joint model (their precision factors V_k). :class:`Packer` maps the flat parameter vector
of the optimiser to the named blocks (α, μ, W, L, N[, V][, C]).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import softmax

from ds.lyapunov import stable_factors, stable_matrices
from ds.seds_mixture import LOG_2PI, MARGIN_SAFETY, precision_factors
from probmp.validation import check_array, check_int, check_positive

__all__ = ["Packer", "refine_objective", "refine", "MAX_PRECISION_FACTOR"]

#: Refined (scaled) standard deviations stay above ~1/MAX_PRECISION_FACTOR (see Packer.bounds).
MAX_PRECISION_FACTOR = 300.0


# ----------------------------------------------------------------- refinement
class Packer:
    """Flat parameter vector <-> (α, μ, W, L, N[, V][, C]) of the refinement.

    Blocks, in order: ``alpha`` (K,) softmax logits of the priors; ``mu`` (K, d) means;
    ``w`` the lower triangles of the precision factors W_k (log diagonal); ``L`` (K, d, d)
    and ``N`` (the strict upper triangles of N_k) of :func:`ds.lyapunov.stable_matrices`;
    with the likelihood objective ``v``, the precision factors V_k of the velocity noise;
    with a learned Lyapunov matrix ``c``, its Cholesky factor C (P = C Cᵀ).

    Parameters
    ----------
    K, d : int
        Components and dimension.
    with_noise : bool
        Include the V_k (likelihood objective).
    with_P : bool
        Include C (learned P).
    """

    def __init__(self, K, d, with_noise, with_P=False):
        K = check_int(K, "K", minimum=1, maximum=10**6)
        d = check_int(d, "d", minimum=1, maximum=10**4)
        self.K, self.d = K, d
        self.il = np.tril_indices(d)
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


def refine_objective(theta, packer, xT, vT, P_inv, margin, objective):
    """Loss and analytic gradient of the refinement (MSE or negative mean log-likelihood).

    ``xT`` and ``vT`` are the (d, n) transposed data. Arrays are laid out (K, d, n),
    so that every contraction is a batched matrix product and every reduction
    runs over contiguous rows.

    Raises
    ------
    TypeError, ValueError
        For a ``packer`` that is not a :class:`Packer`, a non-finite ``theta`` or one of the
        wrong size, ``xT``/``vT`` that are not finite (d, n) arrays, or an unknown ``objective``.
    """
    if not isinstance(packer, Packer):
        raise TypeError(f"packer must be a Packer, got {type(packer).__name__}")
    theta = check_array(theta, "theta", shape=(int(packer.offsets[-1]),))
    xT = check_array(xT, "xT", shape=(packer.d, None))
    vT = check_array(vT, "vT", shape=xT.shape)
    margin = check_positive(margin, "margin", strict=False)
    if objective not in ("mse", "likelihood"):
        raise ValueError(f"objective must be 'mse' or 'likelihood', got {objective!r}")
    return _refine_objective(theta, packer, xT, vT, P_inv, margin, objective)


def _refine_objective(theta, packer, xT, vT, P_inv, margin, objective):
    """:func:`refine_objective` without the checks (the L-BFGS-B inner loop)."""
    p = packer.unpack(theta)
    d, n = xT.shape
    alpha, mu, W, L, N = p["alpha"], p["mu"], p["W"], p["L"], p["N"]
    amax = alpha.max()
    log_pi = alpha - (amax + np.log(np.exp(alpha - amax).sum()))
    delta = xT[None] - mu[:, :, None]                                  # (K, d, n)
    z = np.swapaxes(W, 1, 2) @ delta                                   # Wᵀ δ
    logdetW = np.log(np.diagonal(W, axis1=1, axis2=2)).sum(axis=1)
    ell = (log_pi + logdetW - 0.5 * d * LOG_2PI)[:, None] - 0.5 * (z * z).sum(axis=1)   # (K, n)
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
        joint = ell + (logdetV - 0.5 * d * LOG_2PI)[:, None] - 0.5 * (u * u).sum(axis=1)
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


def refine(x, v, P, margin, weights, means, W, A, noise, objective, learn_P, max_iter):
    """Refine a SEDS model (in scaled coordinates) by L-BFGS-B, stable at every iterate.

    Parameters
    ----------
    x, v : ndarray (n, d)
        Scaled positions relative to the target, scaled velocities.
    P : ndarray (d, d)
        Lyapunov matrix (trace d); the start of the refinement when ``learn_P``.
    margin : float
        Required margin (scaled units); the refinement enforces ``margin · MARGIN_SAFETY``.
    weights : ndarray (K,)
    means : ndarray (K, d)
    W : ndarray (K, d, d)
        Precision factors of the input covariances.
    A : ndarray (K, d, d)
        Initial systems, satisfying the margin for P.
    noise : ndarray (K, d, d)
        Velocity noise covariances Ω_k.
    objective : {"mse", "likelihood"}
    learn_P : bool
        Refine P = C Cᵀ too (d > 1).
    max_iter : int
        L-BFGS-B iterations.

    Returns
    -------
    weights, means, W, A, noise, P
        The refined parameters, P normalised to trace d (``noise`` unchanged with the MSE
        objective).
    n_iter : int
        L-BFGS-B iterations taken.
    """
    max_iter = check_int(max_iter, "max_iter", minimum=1, maximum=10**7)
    margin = check_positive(margin, "margin", strict=False)
    if objective not in ("mse", "likelihood"):
        raise ValueError(f"objective must be 'mse' or 'likelihood', got {objective!r}")
    x = check_array(x, "x", ndim=2)
    v = check_array(v, "v", shape=x.shape)
    A = check_array(A, "A", shape=(None, x.shape[1], x.shape[1]))
    K, d = A.shape[0], A.shape[1]
    likelihood = objective == "likelihood"
    packer = Packer(K, d, likelihood, learn_P)
    m_fit = margin * MARGIN_SAFETY
    L, N = stable_factors(A, P, m_fit)
    V = precision_factors(noise) if likelihood else None
    alpha = np.log(np.maximum(weights, 1e-12))
    theta0 = packer.pack(alpha, means, W, L, N, V, np.linalg.cholesky(P) if learn_P else None)
    P_inv = np.linalg.inv(P)
    xT = np.ascontiguousarray(x.T)
    vT = np.ascontiguousarray(v.T)
    lo, hi = packer.bounds(MAX_PRECISION_FACTOR)
    theta0 = np.clip(theta0, lo, hi)
    res = minimize(_refine_objective, theta0, args=(packer, xT, vT, P_inv, m_fit, objective),
                   jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)),
                   options={"maxiter": int(max_iter)})
    theta = res.x if np.all(np.isfinite(res.x)) and np.isfinite(res.fun) else theta0
    p = packer.unpack(theta)
    if learn_P:
        P = p["C"] @ p["C"].T
        m_fit = m_fit * np.trace(P) / d
        P_inv = np.linalg.inv(P)
    A_new = stable_matrices(p["L"], p["N"], P_inv, m_fit)
    P = d * P / np.trace(P)
    P = 0.5 * (P + P.T)
    noise_new = np.linalg.inv(p["V"] @ np.swapaxes(p["V"], 1, 2)) if likelihood else noise
    return softmax(p["alpha"]), p["mu"], p["W"], A_new, noise_new, P, int(res.nit)
