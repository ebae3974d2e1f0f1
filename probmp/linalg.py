"""Small linear-algebra helpers shared by the planners and the dynamics models.

Symmetric positive semi-definite (PSD) matrices — process-noise covariances, state-cost
Hessians, via-point precisions — may be singular, so they are handled through their
eigen-decomposition M = V diag(λ) Vᵀ with numerically zero eigenvalues set to exactly 0:
:func:`eig_psd` (checked), :func:`sqrt_psd` (square-root rows L with Lᵀ L = M) and
:func:`psd_factor` (F with F Fᵀ = M, for sampling N(0, M)). :func:`linear_rows` writes a
linear cost term on the rows of such a square root; :func:`check_indices` validates a
list of state components; :func:`broadcast_time` accepts time-invariant or per-step arrays.
"""

from __future__ import annotations

import numpy as np

from .validation import check_array

__all__ = ["EIG_TOL", "eig_psd", "sqrt_psd", "psd_factor", "linear_rows", "check_indices", "broadcast_time"]

#: Relative eigenvalue threshold below which a variance is treated as zero.
EIG_TOL = 1e-12


def eig_psd(M, name):
    """Eigen-decomposition M = V diag(λ) Vᵀ of a symmetric PSD M (…, d, d), checked.

    Parameters
    ----------
    M : array (…, d, d)
    name : str
        Argument name for the error messages.

    Returns
    -------
    lam : array (…, d)
        λ ≥ 0, with eigenvalues below :data:`EIG_TOL` × the largest set to 0.
    V : array (…, d, d)

    Raises
    ------
    ValueError
        If M is not a finite square (…, d, d) array, not symmetric, or has an eigenvalue
        below −1e-9 × the largest (``TypeError`` for a non-numeric M).
    """
    M = check_array(M, name)
    if M.ndim < 2 or M.shape[-1] != M.shape[-2]:
        raise ValueError(f"{name} must be square (…, d, d), got shape {M.shape}")
    sym = 0.5 * (M + np.swapaxes(M, -1, -2))
    if not np.allclose(sym, M, atol=1e-10 * max(1.0, float(np.max(np.abs(M), initial=0.0)))):
        raise ValueError(f"{name} must be symmetric")
    lam, V = np.linalg.eigh(sym)
    scale = np.maximum(np.max(np.abs(lam), axis=-1, keepdims=True), 1e-300)
    if np.any(lam < -1e-9 * scale):
        raise ValueError(f"{name} must be positive semi-definite")
    return np.where(lam > EIG_TOL * scale, lam, 0.0), V


def sqrt_psd(M, name):
    """Square-root rows of a symmetric PSD M (…, d, d), M = V diag(λ) Vᵀ (checked by :func:`eig_psd`).

    Parameters
    ----------
    M : array (…, d, d)
    name : str
        Argument name for the error messages.

    Returns
    -------
    rows : array (…, d, d)
        L = diag(√λ) Vᵀ, so that Lᵀ L = M (zero rows on the null space); F = Lᵀ has
        F Fᵀ = M (a factor for sampling N(0, M)).
    s_inv : array (…, d)
        1/√λ, zero on the null space.
    V : array (…, d, d)
    lam : array (…, d)
        λ with numerically zero eigenvalues set to 0.
    """
    lam, V = eig_psd(M, name)
    s = np.sqrt(lam)
    rows = s[..., :, None] * np.swapaxes(V, -1, -2)            # diag(s) Vᵀ
    s_inv = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)
    return rows, s_inv, V, lam


def psd_factor(C, name):
    """Factor F (…, n, n) with F Fᵀ = C for a PSD (possibly singular) covariance C (…, n, n).

    Parameters
    ----------
    C : array (…, n, n)
    name : str
        Argument name for the error messages.

    Returns
    -------
    array (…, n, n)
    """
    return np.swapaxes(sqrt_psd(C, name)[0], -1, -2)


def linear_rows(s_inv, V, lam, lin, name):
    """Right-hand side b with ½‖L z − b‖² = ½ zᵀ M z + linᵀ z + const, for L from :func:`sqrt_psd`.

    Parameters
    ----------
    s_inv, V, lam : arrays (…, d), (…, d, d), (…, d)
        The outputs of :func:`sqrt_psd` for M.
    lin : array (…, d)
        The linear term; it must lie in the range of M.
    name : str
        Name of the cost in the error message.

    Returns
    -------
    b : array (…, d)

    Raises
    ------
    ValueError
        If an input holds NaN or inf, or ``lin`` has a component in the null space of M
        (the cost is unbounded below).
    """
    s_inv = check_array(s_inv, f"s_inv of {name}")
    V = check_array(V, f"V of {name}")
    lam = check_array(lam, f"lam of {name}")
    lin = check_array(lin, f"the linear term of {name}")
    # L = diag(s) Vᵀ  =>  −Lᵀ b = lin  =>  b = −diag(1/s) Vᵀ lin (on the range)
    proj = np.einsum("...ji,...j->...i", V, lin)               # Vᵀ lin
    null = (lam == 0)
    scale = max(1.0, float(np.max(np.abs(lin), initial=0.0)))
    if np.any(np.abs(np.where(null, proj, 0.0)) > 1e-9 * scale):
        raise ValueError(f"the linear term of {name} has a component outside the range of its quadratic term (the cost is unbounded below)")
    return -s_inv * proj


def check_indices(indices, n, name):
    """State indices (k,) for a target on some components of x ∈ R^n.

    Parameters
    ----------
    indices : sequence of int or None
        ``None`` selects all n components.
    n : int
    name : str
        Argument name for the error message.

    Returns
    -------
    array of int (k,)
        Distinct indices (a repeated index is refused: it would count one component twice).
    """
    if indices is None:
        return np.arange(n)
    idx = np.asarray(indices)
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n:
        raise ValueError(f"{name} must be a non-empty list of state indices in [0, {n}), got {indices!r}")
    if len(np.unique(idx)) != idx.size:
        raise ValueError(f"{name} must not repeat an index, got {indices!r}")
    return idx


def broadcast_time(x, name, n_steps, tail):
    """``x`` as an array (n_steps, *tail), from a time-invariant ``tail`` or a per-step array.

    Parameters
    ----------
    x : array_like, shape ``tail`` or (n_steps, *tail)
    name : str
    n_steps : int
    tail : tuple of int

    Returns
    -------
    array (n_steps, *tail)
        A read-only broadcast view when ``x`` was time-invariant.
    varying : bool
        Whether ``x`` was given per step.
    """
    arr = check_array(x, name)
    if arr.shape == tuple(tail):
        return np.broadcast_to(arr, (n_steps, *tail)), False
    if arr.shape == (n_steps, *tail):
        return arr, True
    want = ", ".join(map(str, tail))
    raise ValueError(f"{name} must have shape ({want}) or ({n_steps}, {want}), got {arr.shape}")
