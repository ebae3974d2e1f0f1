"""Fig. 7: the graspable space of the hammer learned from simulated grasp demonstrations
(report Sec. 1.2.2), in the hammer's frame (handle along z, origin at its point of interest).

(a, b) log-likelihood contours of the hand-position marginal in the planes y = 0 and z = 0
with the demonstrated positions; (c) the density of the fingers' closing direction R e_y
(azimuth, elevation) — the approach side around the handle — with the demonstrations.
Prints the size, the held-out log-likelihood, the threshold and the fraction of held-out
demonstrations it keeps.

Usage: ``python figures/fig07_graspable.py [--out DIR] [--obj NAME]``.
"""

from __future__ import annotations

import numpy as np

from _common import figure_parser, pyplot, save
from probmp import quick_mode
from robots.graspable_space import GraspableSpace, grasp_demonstrations


def main(argv=None):
    parser = figure_parser(__doc__)
    parser.add_argument("--obj", default="hammer")
    args = parser.parse_args(argv)
    n = 1500 if quick_mode() else 3000
    gs = GraspableSpace(args.obj, n_components=12, n_demos=n, random_state=0).fit()
    D = grasp_demonstrations(args.obj, 1000, random_state=1)
    keep = gs.contains(D).mean()
    print(f"{args.obj}: {gs.n_components} Gaussians from {gs.n_train_} demonstrations; held-out mean log-likelihood "
          f"{gs.holdout_log_likelihood_:.2f}, threshold {gs.threshold_:.2f}; fresh demonstrations kept {keep:.3f}")
    plt = pyplot()

    pos = gs.gmm_.marginal([0, 1, 2])
    P = D[:, :3, 3]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for a, (i, j, fixed, title) in zip(axes[:2], [(0, 2, 1, "(a) y = 0"), (0, 1, 2, "(b) z = 0")]):
        g1, g2 = np.meshgrid(np.linspace(-0.08, 0.08, 80), np.linspace(-0.15, 0.1, 80) if j == 2 else np.linspace(-0.08, 0.08, 80))
        Q = np.zeros((g1.size, 3))
        Q[:, i], Q[:, j] = g1.ravel(), g2.ravel()
        L = pos.log_likelihood(Q).reshape(g1.shape)
        cs = a.contourf(g1, g2, np.maximum(L, L.max() - 20), levels=15, cmap="viridis")
        near = np.abs(P[:, fixed]) < (0.01 if fixed == 1 else 0.02)
        a.scatter(P[near, i], P[near, j], s=2, c="w", alpha=0.6)
        a.set_xlabel(f"{'xyz'[i]} [m]")
        a.set_ylabel(f"{'xyz'[j]} [m]")
        a.set_aspect("equal")
        a.set_title(title)
        fig.colorbar(cs, ax=a, shrink=0.8)
    az = np.linspace(-np.pi, np.pi, 90)
    el = np.linspace(-np.pi / 2, np.pi / 2, 45)
    A, E = np.meshgrid(az, el)
    U = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)
    L = gs.gmm_.marginal([6, 7, 8]).log_likelihood(U).reshape(A.shape)
    a = axes[2]
    a.contourf(np.rad2deg(A), np.rad2deg(E), np.maximum(L, L.max() - 15), levels=15, cmap="magma")
    ey = D[:, :3, 1]
    a.scatter(np.rad2deg(np.arctan2(ey[:, 1], ey[:, 0])), np.rad2deg(np.arcsin(np.clip(ey[:, 2], -1, 1))), s=2, c="c")
    a.set_xlabel("azimuth of R e_y [deg]")
    a.set_ylabel("elevation [deg]")
    a.set_title("(c) closing direction of the fingers")
    fig.tight_layout()
    save(fig, args.out, f"fig07_graspable{'' if args.obj == 'hammer' else '_' + args.obj}", dpi=110)
    print(f"fig07_graspable: {args.obj}, {gs.n_components} Gaussians, held-out log-likelihood "
          f"{gs.holdout_log_likelihood_:.2f}, fresh demonstrations kept {keep:.3f}")


if __name__ == "__main__":
    main()
