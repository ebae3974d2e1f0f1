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

With ``relative=True`` (what the random-feature learners use) the penalty is given in units
of the centred features' mean variance ``v̄ = tr(H_cᵀH_c) / (n N)``: the problem solved is
ridge with penalty ``λ`` on the features ``H_c / √v̄``, i.e. ``W = (H_cᵀH_c + λ v̄ I)⁻¹ H_cᵀY``
on the features themselves. The readout is then invariant to a common rescaling of the
features, so one ``λ`` regularises equally strongly whether a hidden layer's outputs vary by
±1 (plain ``tanh``, ``v̄ ≈ 0.45``) or by ±0.2 (logistic units after intrinsic plasticity,
``v̄ ≈ 0.03``). A single scalar (not a per-feature standardisation) keeps the penalty isotropic
in feature space, so near-constant units are not amplified. The penalty returned is the
absolute one, ``λ v̄``, for which scikit-learn's ``Ridge(alpha=λ v̄)`` on the features gives
the same readout.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg as sla

from probmp.validation import check_array, check_float

__all__ = ["GCV_GRID", "ridge_solve", "gcv_ridge", "centered_ridge", "centered_ridge_blocks", "centered_ridge_stats"]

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


def _check_ridge(ridge):
    """``ridge``: ``"gcv"`` or a float >= 0."""
    if isinstance(ridge, str):
        if ridge != "gcv":
            raise ValueError(f"ridge must be a float >= 0 or 'gcv', got {ridge!r}")
        return ridge
    return check_float(ridge, "ridge", minimum=0.0)


def _unit(trace, shape, relative):
    """The penalty's unit: the centred features' mean variance ``trace / (n N)`` with
    ``relative`` (1 where that is 0), else 1."""
    unit = trace / (shape[0] * shape[1]) if relative else 1.0
    return unit if unit > 0 else 1.0


#: Default grid of ridge penalties searched by generalised cross-validation (four per decade;
#: in units of the features' mean variance where the learners use it).
GCV_GRID = np.logspace(-10, 2, 49)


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
    G, HtY = (H.T @ H, H.T @ Y) if gram is None else gram
    return _gcv_gram(G, HtY, H.shape[0], float(np.sum(Y * Y)), alphas, return_eig)


def _gcv_gram(G, HtY, n, total, alphas, return_eig=False):
    """:func:`gcv_ridge` from ``G = HᵀH``, ``HtY = HᵀY``, ``n`` and ``total = ‖Y‖²``."""
    s2, V = sla.eigh(G, driver="evd", check_finite=False)
    s2 = np.clip(s2, 0.0, None)
    P = V.T @ HtY                            # = S Uᵀ Y
    keep = s2 > s2.max() * 1e-14 if s2.max() > 0 else np.zeros_like(s2, dtype=bool)
    s2k = s2[keep]
    UtY2 = P[keep] ** 2 / s2k[:, None]       # (Uᵀ Y)² per direction
    captured = float(UtY2.sum())
    per_dir = UtY2.sum(axis=1)
    shrink = alphas[:, None] / (s2k[None, :] + alphas[:, None])       # (k, r)
    resid = np.maximum(total - captured + (shrink ** 2) @ per_dir, 0.0)
    dof = np.sum(1.0 - shrink, axis=1)
    scores = n * resid / np.maximum(n - dof, 1e-12) ** 2
    best = float(alphas[int(np.argmin(scores))])
    return (best, scores, (s2, V)) if return_eig else (best, scores)


def centered_ridge(H, Y, ridge="gcv", solver="cholesky", overwrite=False, relative=False):
    """Ridge readout with an unpenalised intercept, as scikit-learn's ``Ridge``.

    Parameters
    ----------
    H : ndarray (n, N)
    Y : ndarray (n, n_out)
    ridge : float or "gcv"
    solver : {"cholesky", "svd"}
    overwrite : bool
        Centre ``H`` in place (saves a copy; ``H`` is changed).
    relative : bool
        ``ridge`` (and the GCV grid) in units of the centred features' mean variance ``v̄``
        (the module's docstring); the absolute penalty is ``ridge * v̄``.

    Returns
    -------
    coef : ndarray (N, n_out)
    intercept : ndarray (n_out,)
    alpha : float
        The absolute penalty used (chosen by GCV when ``ridge="gcv"``): ``coef`` solves
        ``(H_cᵀH_c + alpha I) coef = H_cᵀY_c``.
    """
    H, Y = _check_problem(H, Y, solver)
    ridge = _check_ridge(ridge)
    h_mean = H.mean(axis=0)
    y_mean = Y.mean(axis=0)
    Hc = H if overwrite else H - h_mean
    if overwrite:
        Hc -= h_mean
    Yc = Y - y_mean
    if solver == "cholesky":
        return centered_ridge_stats(Hc.T @ Hc, Hc.T @ Yc, np.zeros(Hc.shape[1]), h_mean, Yc, y_mean, ridge, relative)
    unit = _unit(float(np.einsum("ij,ij->", Hc, Hc)), Hc.shape, relative)
    alpha = gcv_ridge(Hc, Yc, GCV_GRID * unit)[0] if isinstance(ridge, str) else float(ridge) * unit
    coef = ridge_solve(Hc, Yc, alpha, "svd")
    return coef, y_mean - h_mean @ coef, alpha


def centered_ridge_blocks(blocks, Y, ridge="gcv", relative=False):
    """:func:`centered_ridge` (Cholesky) from the features given as blocks of rows, never held
    whole: each block is shifted by the first block's column means and added to the Gram
    matrix while it is in cache; the centred Gram is ``G − n d dᵀ`` with ``d`` the remaining
    mean shift (small, so the correction loses no precision).

    Parameters
    ----------
    blocks : iterable of (slice, ndarray (rows, N))
        The features of the rows ``Y[slice]``, covering all rows of ``Y`` once (the blocks
        may be modified).
    Y : ndarray (n, n_out)
    ridge : float or "gcv"
    relative : bool
        As :func:`centered_ridge`.

    Returns
    -------
    coef, intercept, alpha
        As :func:`centered_ridge`.
    """
    Y = check_array(Y, "Y", ndim=2)
    ridge = _check_ridge(ridge)
    y_mean = Y.mean(axis=0)
    Yc = Y - y_mean
    n = Y.shape[0]
    G = HtY = shift = sums = None
    covered = 0
    for rows, Hb in blocks:
        if not np.isfinite(Hb).all():
            raise ValueError(f"blocks: the features of rows {rows} are not all finite")
        if len(Hb) != len(Yc[rows]):
            raise ValueError(f"blocks: rows {rows} select {len(Yc[rows])} rows of Y, the block has {len(Hb)}")
        covered += len(Hb)
        if G is None:
            shift = Hb.mean(axis=0)
            G = np.zeros((Hb.shape[1], Hb.shape[1]))
            HtY = np.zeros((Hb.shape[1], Y.shape[1]))
            sums = np.zeros(Hb.shape[1])
        Hb -= shift
        sums += Hb.sum(axis=0)
        G += Hb.T @ Hb
        HtY += Hb.T @ Yc[rows]
    if covered != n:
        raise ValueError(f"blocks must cover the {n} rows of Y once, got {covered} rows")
    return centered_ridge_stats(G, HtY, sums, shift, Yc, y_mean, ridge, relative)


def centered_ridge_stats(G, HtY, sums, shift, Yc, y_mean, ridge="gcv", relative=False):
    """The Cholesky readout of :func:`centered_ridge` and :func:`centered_ridge_blocks` from the
    accumulated sums of the shifted features ``F = H − shift``, also for callers that accumulate
    them themselves (the ELM's compiled hidden layer,
    :func:`probmp.regression._random_features_kernels.hidden_block_stats`).

    Parameters
    ----------
    G : ndarray (N, N)
        ``FᵀF`` (modified: it becomes the penalised centred Gram matrix).
    HtY : ndarray (N, n_out)
        ``Fᵀ Yc``.
    sums : ndarray (N,)
        Column sums of ``F``.
    shift : ndarray (N,)
    Yc : ndarray (n, n_out)
        The centred targets.
    y_mean : ndarray (n_out,)
    ridge : float or "gcv"
    relative : bool
        As :func:`centered_ridge`.

    Returns
    -------
    coef, intercept, alpha
        As :func:`centered_ridge`.

    Raises
    ------
    ValueError, TypeError
        For NaN or inf, or shapes that do not agree, naming the argument.
    """
    G = check_array(G, "G", ndim=2)
    N = G.shape[0]
    if G.shape != (N, N):
        raise ValueError(f"G must be square, got shape {G.shape}")
    Yc = check_array(Yc, "Yc", ndim=2)
    n, n_out = Yc.shape
    HtY = check_array(HtY, "HtY", shape=(N, n_out))
    sums = check_array(sums, "sums", shape=(N,))
    shift = check_array(shift, "shift", shape=(N,))
    y_mean = check_array(y_mean, "y_mean", shape=(n_out,))
    ridge = _check_ridge(ridge)
    d = sums / n
    G -= n * np.outer(d, d)                  # Σ (h − m)(h − m)ᵀ with m = shift + d
    h_mean = shift + d                       # (Σ yc = 0, so HtY needs no correction)
    unit = _unit(float(np.trace(G)), (n, N), relative)
    eig = None
    if isinstance(ridge, str):
        alpha, _, eig = _gcv_gram(G, HtY, n, float(np.sum(Yc * Yc)), GCV_GRID * unit, return_eig=True)
    else:
        alpha = float(ridge) * unit
    G[np.diag_indices_from(G)] += alpha
    coef = _spd_solve(G, HtY, eig, alpha)
    return coef, y_mean - h_mean @ coef, alpha
