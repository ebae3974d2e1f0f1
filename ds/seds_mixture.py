"""The mixture of linear systems behind SEDS: gating, Gaussian log-densities, residuals.

SEDS (:mod:`ds.seds`) writes its field as ξ̇ = Σ_k h_k(ξ) A_k (ξ − ξ*) with the gating

    h_k(ξ) = π_k N(ξ; μ_k, Σ_k) / Σ_j π_j N(ξ; μ_j, Σ_j).

The covariances enter through the lower Cholesky factors W_k of their inverses
(Σ_k⁻¹ = W_k W_kᵀ), the parameterisation of the refinement (:mod:`ds.seds_refine`).
These functions are shared by the model, its convex initialisation (:mod:`ds.seds_sdp`)
and its refinement; they work in whatever (scaled or data) units their inputs are in.
"""

from __future__ import annotations

import numpy as np

from ds.scaled import pow2_scale, row_scales
from probmp.validation import check_array

__all__ = ["LOG_2PI", "MARGIN_SAFETY", "precision_factors", "log_gaussian", "responsibilities",
           "residual_covariances"]

LOG_2PI = np.log(2.0 * np.pi)
#: The solvers enforce a slightly larger margin than the one certified (convex step and refinement).
MARGIN_SAFETY = 1.02


def precision_factors(cov):
    """Lower Cholesky factor W of Σ⁻¹ for every covariance (Σ⁻¹ = W Wᵀ).

    Parameters
    ----------
    cov : ndarray (K, d, d)

    Returns
    -------
    W : ndarray (K, d, d)

    Raises
    ------
    ValueError
        If ``cov`` is not finite, not (K, d, d), or a covariance is not positive definite.
    """
    cov = check_array(cov, "cov", ndim=3)
    if cov.shape[1] != cov.shape[2]:
        raise ValueError(f"cov must have shape (K, d, d), got {cov.shape}")
    try:
        prec = np.linalg.inv(cov)
        prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
        return np.linalg.cholesky(prec)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"cov must hold positive definite covariances ({exc})") from None


def log_gaussian(x, means, W):
    """log N(x_i; μ_k, Σ_k) for every point and component.

    Parameters
    ----------
    x : ndarray (n, d)
    means : ndarray (K, d)
    W : ndarray (K, d, d)
        Precision factors (:func:`precision_factors`).

    Returns
    -------
    ndarray (n, K)
    """
    _check_points(x)
    return _log_gaussian(x, means, W)


def _check_points(x):
    """Cheap check (these run per step of a rollout): x is a finite (n, d) array."""
    if not isinstance(x, np.ndarray) or x.ndim != 2:
        x = check_array(x, "x", ndim=2)
    if not np.isfinite(x).all():
        raise ValueError("x contains NaN or inf")
    return x


def _log_gaussian(x, means, W):
    delta = x.T[None] - means[:, :, None]                               # (K, d, n)
    z = np.swapaxes(W, 1, 2) @ delta
    logdet = np.log(np.diagonal(W, axis1=1, axis2=2)).sum(axis=1)
    return (logdet - 0.5 * x.shape[1] * LOG_2PI - 0.5 * (z * z).sum(axis=1).T)


def responsibilities(x, log_weights, means, W):
    """The gating h_k(x_i).

    Parameters
    ----------
    x : ndarray (n, d)
    log_weights : ndarray (K,)
        log π_k.
    means : ndarray (K, d)
    W : ndarray (K, d, d)
        Precision factors.

    Returns
    -------
    h : ndarray (n, K)
        Rows sum to 1.
    """
    x = _check_points(x)
    with np.errstate(over="ignore", invalid="ignore"):
        ll = _log_gaussian(x, means, W) + log_weights
    far = ~np.isfinite(ll).any(axis=1) | np.isnan(ll).any(axis=1)
    if np.any(far):          # squared distances overflowed: recompute those rows in scaled form
        ll[far] = _far_log_terms(x[far], log_weights, means, W)
    ll -= ll.max(axis=1, keepdims=True)
    h = np.exp(ll)
    h /= h.sum(axis=1, keepdims=True)
    return h


def _far_log_terms(x, log_weights, means, W):
    """log π_k N(x_i; μ_k, Σ_k) up to a per-row constant, for rows whose squared
    Mahalanobis distances overflow: the differences are computed after scaling each row
    (and the means) by a power of two s_i, and the quadratic forms relative to the row's
    smallest one, −½ s_i² (q_ik − min_k q_ik), never square an unscaled coordinate."""
    s = np.maximum(row_scales(x), pow2_scale(means))                     # (n,)
    delta = (x / s[:, None]).T[None] - means[:, :, None] / s[None, None, :]  # (K, d, n)
    z = np.swapaxes(W, 1, 2) @ delta
    q = (z * z).sum(axis=1).T                                            # (n, K), scaled units
    q -= q.min(axis=1, keepdims=True)
    logdet = np.log(np.diagonal(W, axis1=1, axis2=2)).sum(axis=1)
    with np.errstate(over="ignore"):
        quad = s[:, None] * (s[:, None] * q)                             # inf where it overflows
    return logdet + log_weights - 0.5 * quad


def residual_covariances(x, v, h, A, reg):
    """Ω_k: the responsibility-weighted covariance of v − A_k x, plus reg·I.

    Parameters
    ----------
    x, v : ndarray (n, d)
        Positions relative to the target and velocities.
    h : ndarray (n, K)
        Responsibilities.
    A : ndarray (K, d, d)
    reg : float

    Returns
    -------
    ndarray (K, d, d)
    """
    x = check_array(x, "x", ndim=2)
    v = check_array(v, "v", shape=x.shape)
    e = v[:, None, :] - np.einsum("kde,ne->nkd", A, x)
    w = h / np.maximum(h.sum(axis=0), 1e-300)
    omega = np.einsum("nk,nkd,nke->kde", w, e, e)
    return 0.5 * (omega + np.swapaxes(omega, 1, 2)) + reg * np.eye(x.shape[1])
