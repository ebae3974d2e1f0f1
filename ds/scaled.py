"""Scale-robust norms and distances for the ds package (issue 13, "numbers survive extreme scales").

A Euclidean norm computed as sqrt(Σ x²) overflows for entries near 1e154 and underflows
(to 0) for entries near 1e-162, although the norm itself is representable. The helpers
here scale by a power of two before squaring: multiplying by 2^e is exact in floating
point (outside the subnormal range), so for ordinary inputs the results are bit-identical
to the naive formulas, and at extreme scales they return the representable value.

The inputs must be finite: a NaN or inf entry is refused with a ``ValueError`` naming the
argument. The check rides on the per-row maxima the scaling computes anyway (a NaN or inf
entry makes its row's maximum non-finite), so it costs one pass over ``n`` numbers, not
``n d`` — these helpers run inside the stabilizer's and the mixture's per-step paths.
"""

from __future__ import annotations

import numpy as np

from probmp.validation import check_array

__all__ = ["pow2_scale", "row_scales", "row_norms", "unit_rows"]

_MAX_EXP = 1023          # 2**1023, the largest power of two; above 2**1023 the ratio is in [1, 2)


def pow2_scale(*arrays) -> float:
    """A power of two s with max |a| / s in [0.5, 1) over all the arrays (1.0 if all are 0;
    in [1, 2) above 2**1023).

    Parameters
    ----------
    *arrays : ndarray, any shapes, finite

    Returns
    -------
    float
        2^e; dividing the arrays by it is exact (outside the subnormal range).
    """
    m = 0.0
    for a in arrays:
        if not isinstance(a, np.ndarray) or a.dtype.kind not in "fiu":
            a = check_array(a, "arrays", finite=False, min_rows=0)
        if a.size:
            peak = float(np.max(np.abs(a)))
            if not np.isfinite(peak):   # (NaN propagates through np.max)
                raise ValueError("arrays contain NaN or inf")
            m = max(m, peak)
    if not m > 0.0:
        return 1.0
    return float(np.ldexp(1.0, min(int(np.frexp(m)[1]), _MAX_EXP)))


def row_scales(X) -> np.ndarray:
    """Per-row power of two s_i with max_j |X_ij| / s_i in [0.5, 1) (1 for a zero row).

    Parameters
    ----------
    X : ndarray (n, d)

    Returns
    -------
    ndarray (n,)
    """
    X = _rows(X)
    m = np.max(np.abs(X), axis=1) if X.shape[1] else np.zeros(len(X))
    if not np.isfinite(m).all():
        raise ValueError("X contains NaN or inf")
    m = np.where(m > 0.0, m, 1.0)
    return np.ldexp(1.0, np.minimum(np.frexp(m)[1], _MAX_EXP))


def _rows(X):
    """X as a 2-D numeric array; the full check only for what is not already one (the
    per-step callers pass float arrays)."""
    if not isinstance(X, np.ndarray) or X.ndim != 2 or X.dtype.kind not in "fiu":
        X = check_array(X, "X", ndim=2, finite=False, min_rows=0)
    return X


def row_norms(X) -> np.ndarray:
    """Euclidean norms of the rows of X without overflow or underflow, (n, d) -> (n,).

    Equal bit for bit to ``np.sqrt(np.einsum("ij,ij->i", X, X))`` wherever that is
    neither overflowed nor in the subnormal range.
    """
    X = _rows(X)
    s = row_scales(X)
    Z = X / s[:, None]
    return s * np.sqrt(np.einsum("ij,ij->i", Z, Z))


def unit_rows(X):
    """Unit vectors and norms of the rows of X, computed in normalised form.

    Parameters
    ----------
    X : ndarray (n, d)

    Returns
    -------
    unit : ndarray (n, d)
        X_i / ‖X_i‖ (0 for a zero row).
    norms : ndarray (n,)
        ‖X_i‖ (inf only where it is not representable).
    """
    X = _rows(X)
    s = row_scales(X)
    Z = X / s[:, None]
    n = np.sqrt(np.einsum("ij,ij->i", Z, Z))
    safe = np.where(n > 0.0, n, 1.0)
    return Z / safe[:, None], s * n
