"""Benchmark metrics for dynamical systems learned from demonstrations.

Every benchmark of the project reads its numbers from these functions:

- :func:`velocity_rmse` — pointwise velocity error (as in the published re-run of SEDS
  on the LASA dataset);
- :func:`direction_error` — mean cosine dissimilarity of velocity directions;
- :func:`dtw_distance` — dynamic time warping between trajectories of any lengths;
- :func:`swept_error_area` — Khansari-Zadeh et al. (2014)'s swept error area (SEA);
- :func:`final_point_error` — distance of a trajectory's end point from the target;
- :func:`flight_errors` — position and orientation errors of predicted flight states
  (:mod:`ds.flight`).

Trajectories are sample-major arrays ``(n_steps, n_dims)``.
"""

from __future__ import annotations

import numpy as np

from ds.scaled import pow2_scale, row_scales
from probmp.rotations import quat_angle, quat_normalize
from probmp.validation import MAX_ELEMENTS, check_array, check_int, check_positive

__all__ = ["velocity_rmse", "direction_error", "dtw_distance", "swept_error_area", "final_point_error",
           "flight_errors"]


def _paired(predicted, observed, names=("predicted", "observed")) -> tuple[np.ndarray, np.ndarray]:
    """Validate two (n, d) arrays of the same shape (1-D inputs are (n, 1))."""
    p = check_array(predicted, names[0])
    o = check_array(observed, names[1])
    for arr, name in ((p, names[0]), (o, names[1])):
        if arr.ndim not in (1, 2):
            raise ValueError(f"{name} must have shape (n_points, n_dims), got {arr.shape}")
        if arr.size == 0:
            raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    p = p.reshape(len(p), -1)
    o = o.reshape(len(o), -1)
    if p.shape != o.shape:
        raise ValueError(f"{names[0]} and {names[1]} must have the same shape (point-by-point comparison), "
                         f"got {p.shape} and {o.shape}")
    return p, o


def _trajectory(x, name: str, min_rows: int = 1) -> np.ndarray:
    arr = check_array(x, name, min_rows=min_rows)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise ValueError(f"{name} must have shape (n_steps, n_dims), got {arr.shape}")
    return arr


def velocity_rmse(predicted, observed) -> float:
    r"""Velocity root-mean-square error, averaged over points.

    .. math:: e = \frac{1}{N} \sum_{i=1}^{N} \sqrt{\frac{1}{d} \sum_{j=1}^{d}
              (\hat{\dot\xi}_{ij} - \dot\xi_{ij})^2}

    For each point the RMS over the ``d`` dimensions of the difference between the
    predicted velocity :math:`\hat{\dot\xi}_i = f(\xi_i)` and the demonstrated one
    :math:`\dot\xi_i`, then the mean over the ``N`` points. This is the definition used by
    the published re-run of SEDS on the LASA dataset (the numbers our SEDS benchmark is
    compared with); it is in the units of the velocities.

    Parameters
    ----------
    predicted : array_like, shape (n_points, n_dims)
        Velocities predicted by the model at the demonstrated positions.
    observed : array_like, shape (n_points, n_dims)
        Demonstrated velocities at the same positions (a point-by-point comparison:
        both arrays must have the same shape; 1-D arrays are read as ``(n_points, 1)``).

    Returns
    -------
    float
    """
    p, o = _paired(predicted, observed)
    s = pow2_scale(p, o)        # scale before squaring (exact: a power of two)
    return float(np.mean(np.sqrt(np.mean((p / s - o / s) ** 2, axis=1)))) * s


def direction_error(predicted, observed, zero_tol: float = 0.0) -> float:
    r"""Mean cosine dissimilarity of velocity directions.

    .. math:: e = \frac{1}{N} \sum_{i=1}^{N} \left| 1 - \frac{\hat{\dot\xi}_i^\top \dot\xi_i}
              {\|\hat{\dot\xi}_i\| \, \|\dot\xi_i\|} \right|

    The directional term of the error measure of Khansari-Zadeh and Billard (2011, SEDS,
    Eq. 56); it ranges from 0 (same directions) over 1 (orthogonal) to 2 (opposite) and does
    not depend on speed.

    Zero vectors have no direction. A vector whose norm is ``<= zero_tol`` counts as zero,
    and then: if *both* vectors of a pair are zero they agree (error 0: both say "stand
    still", as the model and the data do at the target); if exactly *one* is zero the pair
    counts as orthogonal (error 1: no information about the direction, neither right nor
    wrong).

    Parameters
    ----------
    predicted : array_like, shape (n_points, n_dims)
    observed : array_like, shape (n_points, n_dims)
        Same shape as ``predicted`` (point-by-point comparison).
    zero_tol : float
        Norm at or below which a vector counts as zero (default 0: only exact zeros).

    Returns
    -------
    float
        In [0, 2].
    """
    p, o = _paired(predicted, observed)
    zero_tol = check_positive(zero_tol, "zero_tol", strict=False)
    # each row scaled by a power of two before squaring (ds.scaled): exact, and the cosine
    # never squares an unscaled entry
    sp, so = row_scales(p), row_scales(o)
    P, O = p / sp[:, None], o / so[:, None]
    nP, nO = np.linalg.norm(P, axis=1), np.linalg.norm(O, axis=1)
    np_, no = sp * nP, so * nO
    zp, zo = np_ <= zero_tol, no <= zero_tol
    ok = ~(zp | zo)
    cos = np.empty(len(p))
    cos[ok] = np.einsum("ij,ij->i", P[ok], O[ok]) / (nP[ok] * nO[ok])
    cos = np.clip(cos, -1.0, 1.0)
    cos[zp & zo] = 1.0
    cos[zp ^ zo] = 0.0
    return float(np.mean(np.abs(1.0 - cos)))


def dtw_distance(a, b, normalize: bool = False) -> float:
    r"""Dynamic time warping distance between two trajectories of any lengths.

    With the Euclidean point cost :math:`c_{ij} = \|a_i - b_j\|` the cumulative cost

    .. math:: D_{ij} = c_{ij} + \min(D_{i-1,j-1},\; D_{i-1,j},\; D_{i,j-1}),
              \qquad D_{00} = c_{00},

    is accumulated over warping paths from ``(0, 0)`` to ``(n-1, m-1)`` with unit steps
    (Sakoe and Chiba, 1978; no window). By default the result is the *unnormalised*
    :math:`D_{n-1,m-1}`, the sum of point distances along the optimal path — the number
    reported by the published re-run of SEDS on the LASA dataset; it grows with the number
    of samples, so only compare values computed at the same sampling. With
    ``normalize=True`` it is divided by the number of cells on the optimal path (between
    ``max(n, m)`` and ``n + m - 1``), giving a mean point distance; where several paths are
    optimal, the one preferring diagonal, then vertical (``i-1``), then horizontal steps is
    counted.

    The dynamic programme runs over anti-diagonals, vectorised in numpy, computing the point
    costs of each anti-diagonal as it goes: O(n m) time, O(n + m) memory; two 1000-point
    trajectories take well under a second.

    Parameters
    ----------
    a : array_like, shape (n, n_dims)
    b : array_like, shape (m, n_dims)
        1-D arrays are read as one-dimensional trajectories.
    normalize : bool
        Divide by the length of the optimal warping path.

    Returns
    -------
    float
        Symmetric in ``a`` and ``b``; zero for identical trajectories.
    """
    a = _trajectory(a, "a")
    b = _trajectory(b, "b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a and b must have the same number of dimensions, got {a.shape[1]} and {b.shape[1]}")
    n, m = len(a), len(b)
    scale = pow2_scale(a, b)       # the costs in scaled units (exact: a power of two)
    a, b = a / scale, b / scale
    # prev2[k] / prev1[k] hold D[k-1, s-k-1] on the anti-diagonals s-2 and s-1 (index 0 is
    # the virtual row -1); D[-1, -1] = 0 starts the recursion, every other border is inf.
    inf = np.inf
    prev2 = np.full(n + 1, inf)
    prev2[0] = 0.0
    prev1 = np.full(n + 1, inf)
    len2 = np.zeros(n + 1)
    len1 = np.zeros(n + 1)
    for s in range(n + m - 1):
        lo, hi = max(0, s - m + 1), min(s, n - 1)
        rows = np.arange(lo, hi + 1)
        c = np.sqrt(np.sum((a[rows] - b[s - rows]) ** 2, axis=1))  # point costs on this anti-diagonal
        diag, up, left = prev2[lo:hi + 1], prev1[lo:hi + 1], prev1[lo + 1:hi + 2]
        cur = np.full(n + 1, inf)
        cur[lo + 1:hi + 2] = c + np.minimum(np.minimum(diag, up), left)
        if normalize:  # the length of the chosen predecessor's path, ties: diagonal, up, left
            cur_len = np.zeros(n + 1)
            cur_len[lo + 1:hi + 2] = 1 + np.where(
                (diag <= up) & (diag <= left), len2[lo:hi + 1],
                np.where(up <= left, len1[lo:hi + 1], len1[lo + 1:hi + 2]))
            len2, len1 = len1, cur_len
        prev2, prev1 = prev1, cur
    total = float(prev1[n])
    return (total / float(len1[n])) * scale if normalize else total * scale


def _resample(x: np.ndarray, n_points: int) -> np.ndarray:
    """Linear interpolation of ``x`` (n, d) at ``n_points`` equally spaced sample times."""
    if len(x) == n_points:
        return x
    s_old = np.linspace(0.0, 1.0, len(x))
    s_new = np.linspace(0.0, 1.0, n_points)
    return np.column_stack([np.interp(s_new, s_old, x[:, j]) for j in range(x.shape[1])])


def swept_error_area(a, b, n_points: int | None = None) -> float:
    r"""Swept error area (SEA) between a reproduction and a demonstration.

    Khansari-Zadeh and Billard (2014, "Learning control Lyapunov function to ensure
    stability of dynamical system-based robot reaching motions", Robotics and Autonomous
    Systems 62(6)): both trajectories are resampled to the same number ``T`` of points,
    equally spaced in time (linear interpolation over the sample index, from the first to
    the last sample of each), and

    .. math:: \mathrm{SEA} = \sum_{t=1}^{T-1} \mathcal{A}\big(\xi(t), \xi(t+1),
              \hat\xi(t+1), \hat\xi(t)\big),

    where :math:`\mathcal{A}` is the area of the quadrilateral with these corners.

    2-D: :math:`\mathcal{A}` is the absolute value of the shoelace (Gauss) area of the
    quadrilateral, which is its area whenever it is simple (convex or not); for a
    self-crossing ("twisted") quadrilateral it is the difference of its two lobes, as in
    the published implementations. ``d > 2``: the quadrilateral is generally not planar, so
    :math:`\mathcal{A}` is defined as the sum of the areas of the triangles
    :math:`(\xi(t), \xi(t+1), \hat\xi(t+1))` and :math:`(\xi(t), \hat\xi(t+1),
    \hat\xi(t))`; for planar convex quadrilaterals this equals the 2-D value.
    ``d = 1`` raises ``ValueError``.

    Parameters
    ----------
    a : array_like, shape (n, n_dims)
        Reproduction :math:`\xi`.
    b : array_like, shape (m, n_dims)
        Demonstration :math:`\hat\xi`; lengths may differ.
    n_points : int, optional
        Number ``T`` of resampled points; by default ``max(n, m)``.

    Returns
    -------
    float
        In squared position units; symmetric in ``a`` and ``b``, zero for identical
        trajectories.
    """
    a = _trajectory(a, "a", min_rows=2)
    b = _trajectory(b, "b", min_rows=2)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"a and b must have the same number of dimensions, got {a.shape[1]} and {b.shape[1]}")
    if a.shape[1] < 2:
        raise ValueError(f"swept_error_area needs trajectories of at least 2 dimensions, got {a.shape[1]}")
    if n_points is None:
        n_points = max(len(a), len(b))
    # the resampled paths hold n_points x d numbers each (at most MAX_ELEMENTS)
    n_points = check_int(n_points, "n_points", minimum=2, maximum=MAX_ELEMENTS // (4 * a.shape[1]))
    scale = pow2_scale(a, b)       # areas in scaled units, times scale² at the end
    x = _resample(a / scale, n_points)
    y = _resample(b / scale, n_points)
    p1, p2, p3, p4 = x[:-1], x[1:], y[1:], y[:-1]
    if x.shape[1] == 2:
        quad = np.stack((p1, p2, p3, p4), axis=1)  # (T-1, 4, 2)
        xs, ys = quad[..., 0], quad[..., 1]
        signed = 0.5 * np.sum(xs * np.roll(ys, -1, axis=1) - np.roll(xs, -1, axis=1) * ys, axis=1)
        return float(np.sum(np.abs(signed))) * scale * scale
    return float(np.sum(_triangle_area(p1, p2, p3) + _triangle_area(p1, p3, p4))) * scale * scale


def _triangle_area(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Areas of the triangles (p_k, q_k, r_k) in any dimension, (K,)."""
    u, v = q - p, r - p
    uu = np.einsum("ij,ij->i", u, u)
    vv = np.einsum("ij,ij->i", v, v)
    uv = np.einsum("ij,ij->i", u, v)
    return 0.5 * np.sqrt(np.maximum(uu * vv - uv**2, 0.0))


def final_point_error(trajectory, target) -> float:
    r"""Euclidean distance :math:`\|\xi(T) - \xi^*\|` of a trajectory's last point from the target.

    The standard convergence check of reaching motions (e.g. Khansari-Zadeh and Billard
    2011): a stable DS started anywhere ends at :math:`\xi^*`.

    Parameters
    ----------
    trajectory : array_like, shape (n_steps, n_dims)
    target : array_like, shape (n_dims,)

    Returns
    -------
    float
    """
    x = _trajectory(trajectory, "trajectory")
    t = check_array(target, "target", ndim=1, shape=(x.shape[1],))
    s = pow2_scale(x[-1], t)
    return float(np.linalg.norm(x[-1] / s - t / s)) * s


def flight_errors(predicted, truth):
    """Grasp-point position error (m) and orientation error (rad) per sample.

    Parameters
    ----------
    predicted, truth : array_like (..., 13)
        Flight states ``(p, q, ṗ, ω)`` (:mod:`ds.flight.features`).

    Returns
    -------
    position_error, orientation_error : ndarray (...)
    """
    from ds.flight.features import P, Q, STATE_DIM  # (ds.flight imports this module)

    predicted = np.asarray(predicted, dtype=float)
    truth = np.asarray(truth, dtype=float)
    if predicted.shape != truth.shape or predicted.shape[-1] != STATE_DIM:
        raise ValueError(f"predicted and truth must have the same shape (..., 13), got {predicted.shape} and {truth.shape}")
    return (np.linalg.norm(predicted[..., P] - truth[..., P], axis=-1),
            quat_angle(quat_normalize(predicted[..., Q]), quat_normalize(truth[..., Q])))
