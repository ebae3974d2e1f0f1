"""Plots of 2-D dynamical systems: streamplots, GMM ellipses, demonstrations vs reproductions.

matplotlib is imported inside the functions, so ``import ds.plotting`` costs nothing and
works without a display. Every function draws on ``ax`` (the current axes when ``None``),
returns the artists it created and never calls ``plt.show()``.
"""

from __future__ import annotations

import numpy as np

from probmp.validation import check_array, check_demos, check_int, check_positive, check_spd

__all__ = ["streamplot", "plot_gmm_ellipses", "plot_demos_vs_reproductions", "demo_extent"]

_DEMO_STYLE = {"color": "0.2", "linestyle": "--", "linewidth": 1.0}
_REPRO_STYLE = {"color": "tab:red", "linestyle": "-", "linewidth": 1.5}


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.gca()
    return ax


def _check_idx(idx, n_dims: int, name: str = "idx") -> tuple[int, int]:
    try:
        i, j = (int(k) for k in idx)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a pair of dimension indices, got {idx!r}") from exc
    if not (0 <= i < n_dims and 0 <= j < n_dims) or i == j:
        raise ValueError(f"{name} must name two different dimensions in [0, {n_dims}), got {idx!r}")
    return i, j


def _check_extent(extent) -> tuple[float, float, float, float]:
    e = check_array(extent, "extent", shape=(4,))
    if not (e[0] < e[1] and e[2] < e[3]):
        raise ValueError(f"extent must be (xmin, xmax, ymin, ymax) with xmin < xmax and ymin < ymax, got {tuple(e)}")
    return tuple(float(v) for v in e)


def demo_extent(demos, margin: float = 0.1) -> tuple[float, float, float, float]:
    """Bounding box of demonstrations in their first two dimensions, with a margin.

    Parameters
    ----------
    demos : list of array_like, each (n_steps, n_dims >= 2), or array (n_demos, n_steps, n_dims)
    margin : float
        Fraction of the box's larger side added on every side (>= 0).

    Returns
    -------
    tuple of float
        ``(xmin, xmax, ymin, ymax)``, usable as the ``extent`` of :func:`streamplot`.
    """
    demos = check_demos(demos, "demos", min_steps=1)
    if demos[0].shape[1] < 2:
        raise ValueError(f"demos must have at least 2 dimensions, got {demos[0].shape[1]}")
    margin = check_positive(margin, "margin", strict=False)
    points = np.concatenate([d[:, :2] for d in demos])
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = float(np.max(hi - lo)) or 1.0  # a single point still gets a non-degenerate box
    lo, hi = lo - margin * span, hi + margin * span
    flat = hi - lo <= 0  # an axis without extent (margin 0): widen it by the larger side
    lo[flat] -= 0.5 * span
    hi[flat] += 0.5 * span
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def _draw_paths(ax, paths, name, style, label):
    lines = []
    for k, p in enumerate(check_demos(paths, name, min_steps=1)):
        if p.shape[1] < 2:
            raise ValueError(f"{name}[{k}] must have at least 2 dimensions, got {p.shape[1]}")
        (line,) = ax.plot(p[:, 0], p[:, 1], label=label if k == 0 else None, **style)
        lines.append(line)
    return lines


def streamplot(f, extent, demos=None, reproductions=None, target=None, ax=None,
               density: float = 1.0, n_grid: int = 60, **stream_kw):
    """Streamlines of a 2-D dynamical system ξ̇ = f(ξ), with demonstrations and reproductions.

    Parameters
    ----------
    f : callable or estimator
        Maps positions ``(n, 2)`` to velocities ``(n, 2)``: a function, or an object with a
        ``predict`` method (a fitted DS).
    extent : tuple of 4 floats
        ``(xmin, xmax, ymin, ymax)`` of the grid (see :func:`demo_extent`).
    demos : list of array_like, each (n_steps, 2), optional
        Demonstrations, drawn as dashed lines.
    reproductions : list of array_like, each (n_steps, 2), optional
        Trajectories integrated from the DS, drawn as solid lines.
    target : array_like, shape (2,), optional
        The attractor ξ*, drawn as a star.
    ax : matplotlib Axes, optional
    density : float
        Streamline density (matplotlib's ``density``).
    n_grid : int
        Grid points per axis at which ``f`` is evaluated (2 to 10,000: the field is evaluated at n_grid² points).
    **stream_kw
        Passed on to ``Axes.streamplot`` (e.g. ``color``, ``linewidth``).

    Returns
    -------
    dict
        ``"stream"``: the ``StreamplotSet``; ``"demos"``, ``"reproductions"``: lists of
        ``Line2D``; ``"target"``: the target's ``Line2D`` or ``None``.
    """
    ext = _check_extent(extent)
    density = check_positive(density, "density")
    n_grid = check_int(n_grid, "n_grid", minimum=2, maximum=10_000)
    predict = f.predict if hasattr(f, "predict") else f
    if not callable(predict):
        raise TypeError(f"f must be a callable or have a predict method, got {type(f).__name__}")
    xs = np.linspace(ext[0], ext[1], int(n_grid))
    ys = np.linspace(ext[2], ext[3], int(n_grid))
    X, Y = np.meshgrid(xs, ys)
    grid = np.column_stack([X.ravel(), Y.ravel()])
    vel = np.asarray(predict(grid), dtype=float)
    if vel.shape != grid.shape:
        raise ValueError(f"f must map (n, 2) positions to (n, 2) velocities, returned shape {vel.shape} for {grid.shape}")
    if not np.all(np.isfinite(vel)):
        raise ValueError("f returned NaN or inf velocities on the grid")
    ax = _axes(ax)
    kw = {"color": "0.6", "linewidth": 0.8, "arrowsize": 0.8}
    kw.update(stream_kw)
    stream = ax.streamplot(X, Y, vel[:, 0].reshape(X.shape), vel[:, 1].reshape(X.shape), density=density, **kw)
    out = {"stream": stream, "demos": [], "reproductions": [], "target": None}
    if demos is not None:
        out["demos"] = _draw_paths(ax, demos, "demos", _DEMO_STYLE, "demonstrations")
    if reproductions is not None:
        out["reproductions"] = _draw_paths(ax, reproductions, "reproductions", _REPRO_STYLE, "reproductions")
    if target is not None:
        t = check_array(target, "target", shape=(2,))
        (out["target"],) = ax.plot([t[0]], [t[1]], marker="*", color="k", markersize=12, linestyle="none",
                                   label="target")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    return out


def plot_gmm_ellipses(gmm, idx=(0, 1), n_std: float = 2.0, ax=None, **patch_kw):
    """Covariance ellipses of a Gaussian mixture's components on two dimensions.

    The geometry is computed here from ``gmm.means_`` and ``gmm.covariances_`` only: for
    component k with the 2x2 block Σ_k = V diag(λ) Vᵀ of the dimensions ``idx`` the
    ellipse is centred at μ_k, has full axes 2·n_std·√λ and is rotated by the angle of the
    major eigenvector.

    Parameters
    ----------
    gmm : object
        Anything with ``means_`` (K, D) and full ``covariances_`` (K, D, D), e.g. a fitted
        :class:`probmp.gmm.GaussianMixture`.
    idx : pair of int
        The two dimensions drawn.
    n_std : float
        Half-axes in standard deviations.
    ax : matplotlib Axes, optional
    **patch_kw
        Passed on to ``matplotlib.patches.Ellipse``.

    Returns
    -------
    list of matplotlib.patches.Ellipse
        One per component, in component order.
    """
    from matplotlib.patches import Ellipse

    for attr in ("means_", "covariances_"):
        if not hasattr(gmm, attr):
            raise TypeError(f"gmm must have a {attr} attribute (a fitted Gaussian mixture), got {type(gmm).__name__}")
    means = check_array(gmm.means_, "gmm.means_", ndim=2)
    K, D = means.shape
    covs = check_array(gmm.covariances_, "gmm.covariances_", shape=(K, D, D))
    i, j = _check_idx(idx, D)
    n_std = check_positive(n_std, "n_std")
    blocks = covs[:, [i, j]][:, :, [i, j]]
    check_spd(blocks, "gmm.covariances_ (the idx block)")
    eigval, eigvec = np.linalg.eigh(blocks)  # ascending eigenvalues
    angles = np.degrees(np.arctan2(eigvec[:, 1, 1], eigvec[:, 0, 1]))
    ax = _axes(ax)
    kw = {"facecolor": "tab:blue", "edgecolor": "tab:blue", "alpha": 0.3}
    kw.update(patch_kw)
    patches = []
    for k in range(K):
        e = Ellipse(xy=(means[k, i], means[k, j]), width=2 * n_std * np.sqrt(eigval[k, 1]),
                    height=2 * n_std * np.sqrt(eigval[k, 0]), angle=angles[k], **kw)
        ax.add_patch(e)
        patches.append(e)
    ax.update_datalim(np.concatenate([means[:, [i, j]] - n_std * np.sqrt(eigval[:, 1:]),
                                      means[:, [i, j]] + n_std * np.sqrt(eigval[:, 1:])]))
    ax.autoscale_view()
    return patches


def plot_demos_vs_reproductions(demos, reproductions, ax=None, target=None):
    """Demonstrations (dashed) and the model's reproductions from the same starts (solid).

    Parameters
    ----------
    demos : list of array_like, each (n_steps, n_dims >= 2)
    reproductions : list of array_like, each (n_steps_i, n_dims >= 2)
        Lengths may differ from the demonstrations'; only the first two dimensions are drawn.
    ax : matplotlib Axes, optional
    target : array_like, shape (2,), optional
        The attractor, drawn as a star.

    Returns
    -------
    dict
        ``"demos"``, ``"reproductions"``: lists of ``Line2D``; ``"starts"``: the ``Line2D``
        of the demonstrations' start points; ``"target"``: ``Line2D`` or ``None``.
    """
    ax = _axes(ax)
    demo_lines = _draw_paths(ax, demos, "demos", _DEMO_STYLE, "demonstrations")
    repro_lines = _draw_paths(ax, reproductions, "reproductions", _REPRO_STYLE, "reproductions")
    starts = np.array([np.asarray(d, dtype=float)[0, :2] for d in demos])
    (start_line,) = ax.plot(starts[:, 0], starts[:, 1], "o", color="0.2", markersize=4, label="starts")
    out = {"demos": demo_lines, "reproductions": repro_lines, "starts": start_line, "target": None}
    if target is not None:
        t = check_array(target, "target", shape=(2,))
        (out["target"],) = ax.plot([t[0]], [t[1]], marker="*", color="k", markersize=12, linestyle="none",
                                   label="target")
    return out
