"""Fig. 6: the reachable space of the iCub's right arm learned by motor babbling (report Sec. 1.2.2).

(a) babbled hand positions; (b–d) log-likelihood contours of the position marginal of the
10-Gaussian mixture in three slices through the workspace (the reachability threshold's
position-marginal level dashed); (e) the orientation at the fixed hand position
[−0.2, 0.2, 0.45] m (Fig. 6g's): density of the hand's x axis R e_x (azimuth, elevation) under
the GMR conditional p(R e_x, R e_y | p), with the babbled orientations within 4 cm of that
position. Prints the mixture's size, BIC's choice among 5–30 Gaussians, the held-out
log-likelihood and the calibrated threshold.

Usage: ``python figures/fig06_reachable.py [--out DIR] [--torso]`` (``PROBMP_QUICK=1``: smaller babbling).
"""

from __future__ import annotations

import numpy as np

from _common import figure_parser, pyplot, save
from probmp import quick_mode
from robots.pose_features import poses_to_features
from robots.reachable_space import ReachableSpace, babble, bic_scores, wrist_points

POSITION = np.array([-0.2, 0.2, 0.45])


def sphere_grid(n_az=90, n_el=45):
    az = np.linspace(-np.pi, np.pi, n_az)
    el = np.linspace(-np.pi / 2, np.pi / 2, n_el)
    A, E = np.meshgrid(az, el)
    U = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1)
    return A, E, U


def main(argv=None):
    parser = figure_parser(__doc__)
    parser.add_argument("--torso", action="store_true", help="the right arm with the torso")
    args = parser.parse_args(argv)
    quick = quick_mode()
    chain = "right_arm_torso" if args.torso else "right_arm"
    n = 8000 if quick else 20000
    rs = ReachableSpace("icub", chain, n_components=10, n_samples=n, random_state=0).fit()
    _, X = babble("icub", chain, n, random_state=1)
    P = X[:, :3, 3]
    bic = bic_scores(poses_to_features(X), (5, 10, 15, 22, 30) if not quick else (5, 10, 15), random_state=0)
    best = min(bic, key=bic.get)
    print(f"iCub {chain}: {rs.n_components} Gaussians (BIC's choice among {sorted(bic)}: {best}); "
          f"held-out mean log-likelihood {rs.holdout_log_likelihood_:.2f}, threshold {rs.threshold_:.2f} "
          f"(keeps {rs.keep:.0%} of held-out babbling)")
    pos = rs.gmm_.marginal([0, 1, 2])
    level = np.quantile(pos.log_likelihood(P), 0.01)
    print(f"position {POSITION.tolist()}: position log-density {pos.log_likelihood(POSITION[None])[0]:.2f} "
          f"(1% quantile of babbled positions {level:.2f})")

    plt = pyplot()

    fig = plt.figure(figsize=(18, 3.4))
    ax = fig.add_subplot(1, 6, 1, projection="3d")
    ax.scatter(*P[:3000].T, s=1, alpha=0.3)
    ax.set_title("(a) babbled hand positions")
    c = np.median(P, 0)
    lo, hi = P.min(0) - 0.05, P.max(0) + 0.05
    names = "xyz"
    for k, (i, j, fixed) in enumerate([(0, 1, 2), (0, 2, 1), (1, 2, 0)]):
        a = fig.add_subplot(1, 6, k + 2)
        g1, g2 = np.meshgrid(np.linspace(lo[i], hi[i], 80), np.linspace(lo[j], hi[j], 80))
        Q = np.tile(c, (g1.size, 1))
        Q[:, i], Q[:, j] = g1.ravel(), g2.ravel()
        L = pos.log_likelihood(Q).reshape(g1.shape)
        cs = a.contourf(g1, g2, np.maximum(L, level - 10), levels=15, cmap="viridis")
        a.contour(g1, g2, L, levels=[level], colors="w", linestyles="--")
        near = np.abs(P[:, fixed] - c[fixed]) < 0.02
        a.scatter(P[near, i], P[near, j], s=1, c="k", alpha=0.3)
        a.set_xlabel(f"{names[i]} [m]")
        a.set_ylabel(f"{names[j]} [m]")
        a.set_title(f"({'bcd'[k]}) {names[fixed]} = {c[fixed]:.2f} m")
        fig.colorbar(cs, ax=a, shrink=0.8)
    a = fig.add_subplot(1, 6, 5)
    A, E, U = sphere_grid()
    cond = rs.orientation_given_position(POSITION).marginal([0, 1, 2])
    L = cond.log_likelihood(U.reshape(-1, 3)).reshape(A.shape)
    a.contourf(np.rad2deg(A), np.rad2deg(E), np.maximum(L, L.max() - 15), levels=15, cmap="magma")
    near = np.linalg.norm(P - POSITION, axis=1) < 0.04
    ex = X[near, :3, 0]
    a.scatter(np.rad2deg(np.arctan2(ex[:, 1], ex[:, 0])), np.rad2deg(np.arcsin(np.clip(ex[:, 2], -1, 1))), s=4, c="c")
    a.set_xlabel("azimuth of R e_x [deg]")
    a.set_ylabel("elevation [deg]")
    a.set_title(f"(e) orientation at p = {POSITION.tolist()}")
    print(f"babbled poses within 4 cm of that position: {int(near.sum())}")
    a = fig.add_subplot(1, 6, 6)
    W = wrist_points(X, rs.wrist_offset_)
    cw, wlo, whi = np.median(W, 0), W.min(0) - 0.05, W.max(0) + 0.05
    g1, g2 = np.meshgrid(np.linspace(wlo[0], whi[0], 80), np.linspace(wlo[1], whi[1], 80))
    Q = np.column_stack([g1.ravel(), g2.ravel(), np.full(g1.size, cw[2])])
    L = rs.wrist_gmm_.log_likelihood(Q).reshape(g1.shape)
    cs = a.contourf(g1, g2, np.maximum(L, rs.wrist_threshold_ - 10), levels=15, cmap="viridis")
    a.contour(g1, g2, L, levels=[rs.wrist_threshold_], colors="w", linestyles="--")
    near = np.abs(W[:, 2] - cw[2]) < 0.02
    a.scatter(W[near, 0], W[near, 1], s=1, c="k", alpha=0.3)
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.set_title(f"(f) wrist centres, z = {cw[2]:.2f} m")
    fig.colorbar(cs, ax=a, shrink=0.8)
    print(f"wrist-centre mixture: {rs.wrist_components} Gaussians, c = {np.round(rs.wrist_offset_, 4).tolist()} m in the hand "
          f"frame, threshold {rs.wrist_threshold_:.2f}; babbled poses both mixtures accept: {rs.contains(X).mean():.3f}")
    fig.tight_layout()
    save(fig, args.out, "fig06_reachable", dpi=110)
    print(f"fig06_reachable: iCub {chain}, {rs.n_components} Gaussians (BIC: {best}), held-out log-likelihood "
          f"{rs.holdout_log_likelihood_:.2f}, threshold {rs.threshold_:.2f}; wrist centre {rs.wrist_components} "
          f"Gaussians, threshold {rs.wrist_threshold_:.2f}")


if __name__ == "__main__":
    main()
