"""Scale-robust norms and distances for the ds package (issue 13, "numbers survive extreme scales").

A Euclidean norm computed as sqrt(Σ x²) overflows for entries near 1e154 and underflows
(to 0) for entries near 1e-162, although the norm itself is representable. The helpers
here scale by a power of two before squaring: multiplying by 2^e is exact in floating
point (outside the subnormal range), so for ordinary inputs the results are bit-identical
to the naive formulas, and at extreme scales they return the representable value.
"""

from __future__ import annotations

import numpy as np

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
    m = max((float(np.max(np.abs(a))) if np.size(a) else 0.0) for a in arrays)
    if not (m > 0.0 and np.isfinite(m)):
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
    m = np.max(np.abs(X), axis=1) if X.shape[1] else np.zeros(len(X))
    m = np.where((m > 0.0) & np.isfinite(m), m, 1.0)
    return np.ldexp(1.0, np.minimum(np.frexp(m)[1], _MAX_EXP))


def row_norms(X) -> np.ndarray:
    """Euclidean norms of the rows of X without overflow or underflow, (n, d) -> (n,).

    Equal bit for bit to ``np.sqrt(np.einsum("ij,ij->i", X, X))`` wherever that is
    neither overflowed nor in the subnormal range.
    """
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
    s = row_scales(X)
    Z = X / s[:, None]
    n = np.sqrt(np.einsum("ij,ij->i", Z, Z))
    safe = np.where(n > 0.0, n, 1.0)
    return Z / safe[:, None], s * n
