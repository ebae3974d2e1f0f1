"""Ridge-regression readouts of random-feature networks, shared by every learner here.

The extreme learning machine (:mod:`probmp.regression.elm`), static reservoir computing
(:mod:`probmp.regression.static_reservoir`) and the echo-state network
(:mod:`probmp.regression.esn`) fit only a linear readout ``Y ≈ H W`` of their hidden
features ``H`` by ridge regression,

    W = (HᵀH + λ I)⁻¹ HᵀY,

solved once, either through the Cholesky factor of ``HᵀH + λ I`` or through the
eigendecomposition of ``HᵀH`` (the SVD of ``H``: ``HᵀH = V S² Vᵀ``), which also gives the
generalised cross-validation score (Golub, Heath & Wahba 1979)

    GCV(λ) = n ‖Y − H W_λ‖² / (n − tr H (HᵀH + λ I)⁻¹ Hᵀ)²,   tr = Σ s_i² / (s_i² + λ),

for every λ of a grid at the cost of one decomposition. :func:`centered_ridge` is the
scikit-learn ``Ridge(fit_intercept=True)`` problem (features and targets centred, the
intercept not penalised).
"""

from __future__ import annotations

import numpy as np
from scipy import linalg as sla

from probmp.validation import check_array, check_float

__all__ = ["GCV_GRID", "ridge_solve", "gcv_ridge", "centered_ridge"]

_SOLVERS = ("cholesky", "svd")


def _check_problem(H, Y, solver="cholesky"):
    """``H`` (n, N) and ``Y`` (n, n_out) as finite float arrays (one pass each, cheap beside
    the products of a fit), and the solver's name."""
    H = check_array(H, "H", ndim=2)
    Y = check_array(Y, "Y", ndim=2)
    if len(Y) != len(H):
        raise ValueError(f"Y must have one row per row of H ({len(H)}), got {len(Y)}")
    if solver not in _SOLVERS:
        raise ValueError(f"solver must be one of {_SOLVERS}, got {solver!r}")
    return H, Y


#: Default grid of ridge penalties searched by generalised cross-validation.
GCV_GRID = np.logspace(-10, 2, 25)


def ridge_solve(H, Y, alpha, solver="cholesky"):
    """``W = (HᵀH + alpha I)⁻¹ HᵀY``.

    Parameters
    ----------
    H : ndarray (n, N)
    Y : ndarray (n, n_out)
    alpha : float
        Ridge penalty (>= 0; with 0 the Gram matrix must be positive definite).
    solver : {"cholesky", "svd"}

    Returns
    -------
    ndarray (N, n_out)

    Raises
    ------
    ValueError, TypeError
        For NaN or inf in ``H`` or ``Y``, mismatched rows, a negative or non-finite
        ``alpha`` or an unknown solver, naming the argument.
    """
    H, Y = _check_problem(H, Y, solver)
    alpha = check_float(alpha, "alpha", minimum=0.0)
    if solver == "svd":
        U, s, Vt = np.linalg.svd(H, full_matrices=False)
        return Vt.T @ ((s / (s * s + alpha))[:, None] * (U.T @ Y))
    G = H.T @ H
    G[np.diag_indices_from(G)] += alpha
    return _spd_solve(G, H.T @ Y)


def _spd_solve(G, B, eig=None, alpha=0.0):
    """``G⁻¹ B`` by Cholesky; where ``G`` is numerically only semi-definite, through the
    eigendecomposition ``eig = (s², V)`` of ``G − alpha I`` if given, else least squares."""
    try:
        return sla.cho_solve(sla.cho_factor(G, check_finite=False), B, check_finite=False)
    except np.linalg.LinAlgError:
        if eig is not None:
            s2, V = eig
            return V @ ((V.T @ B) / (s2 + alpha)[:, None])
        return np.linalg.lstsq(G, B, rcond=None)[0]


def gcv_ridge(H, Y, alphas=None, gram=None, return_eig=False):
    """The ridge penalty of ``alphas`` minimising the GCV score, and the scores.

    Parameters
    ----------
    H : ndarray (n, N)
    Y : ndarray (n, n_out)
    alphas : ndarray (k,), optional
        Candidate penalties (> 0); :data:`GCV_GRID` by default.
    gram : tuple (HᵀH, HᵀY), optional
        Precomputed products.
    return_eig : bool
        Also return the eigendecomposition ``(s², V)`` of ``HᵀH``.

    Returns
    -------
    alpha : float
    scores : ndarray (k,)
        GCV score of each candidate (summed over outputs).
    eig : tuple (ndarray (N,), ndarray (N, N)), only with ``return_eig``
    """
    H, Y = _check_problem(H, Y)
    alphas = GCV_GRID if alphas is None else check_array(alphas, "alphas", ndim=1, positive=True)
    n = H.shape[0]
    G, HtY = (H.T @ H, H.T @ Y) if gram is None else gram
    s2, V = sla.eigh(G, driver="evd", check_finite=False)
    s2 = np.clip(s2, 0.0, None)
    P = V.T @ HtY                            # = S Uᵀ Y
    keep = s2 > s2.max() * 1e-14 if s2.max() > 0 else np.zeros_like(s2, dtype=bool)
    s2k = s2[keep]
    UtY2 = P[keep] ** 2 / s2k[:, None]       # (Uᵀ Y)² per direction
    total = float(np.sum(Y * Y))
    captured = float(UtY2.sum())
    per_dir = UtY2.sum(axis=1)
    shrink = alphas[:, None] / (s2k[None, :] + alphas[:, None])       # (k, r)
    resid = np.maximum(total - captured + (shrink ** 2) @ per_dir, 0.0)
    dof = np.sum(1.0 - shrink, axis=1)
    scores = n * resid / np.maximum(n - dof, 1e-12) ** 2
    best = float(alphas[int(np.argmin(scores))])
    return (best, scores, (s2, V)) if return_eig else (best, scores)


def centered_ridge(H, Y, ridge="gcv", solver="cholesky", overwrite=False):
    """Ridge readout with an unpenalised intercept, as scikit-learn's ``Ridge``.

    Parameters
    ----------
    H : ndarray (n, N)
    Y : ndarray (n, n_out)
    ridge : float or "gcv"
    solver : {"cholesky", "svd"}
    overwrite : bool
        Centre ``H`` in place (saves a copy; ``H`` is changed).

    Returns
    -------
    coef : ndarray (N, n_out)
    intercept : ndarray (n_out,)
    alpha : float
        The penalty used (chosen by GCV when ``ridge="gcv"``).
    """
    H, Y = _check_problem(H, Y, solver)
    if isinstance(ridge, str):
        if ridge != "gcv":
            raise ValueError(f"ridge must be a float >= 0 or 'gcv', got {ridge!r}")
    else:
        ridge = check_float(ridge, "ridge", minimum=0.0)
    h_mean = H.mean(axis=0)
    y_mean = Y.mean(axis=0)
    Hc = H if overwrite else H - h_mean
    if overwrite:
        Hc -= h_mean
    Yc = Y - y_mean
    if solver == "svd":
        alpha = gcv_ridge(Hc, Yc)[0] if isinstance(ridge, str) else float(ridge)
        coef = ridge_solve(Hc, Yc, alpha, "svd")
    else:
        G = Hc.T @ Hc
        HtY = Hc.T @ Yc
        eig = None
        if isinstance(ridge, str):
            alpha, _, eig = gcv_ridge(Hc, Yc, gram=(G, HtY), return_eig=True)
        else:
            alpha = float(ridge)
        G[np.diag_indices_from(G)] += alpha
        coef = _spd_solve(G, HtY, eig, alpha)
    return coef, y_mean - h_mean @ coef, alpha
