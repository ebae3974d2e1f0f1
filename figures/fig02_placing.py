"""Figure 2 of the report: placing an orange on a plate with the WAM, modelled with GMR.

Seven simulated kinesthetic demonstrations on the Barrett WAM (Drake; ``--mode task`` samples
the teacher's paths without Drake), GMR with 7 Gaussians on [ξ, ξ̇] as the base DS (run through
the stabilizing command), and closed-loop reproductions from start points not used in the
demonstrations. Prints how many reproductions reach the plate and their final errors.

Run: ``python figures/fig02_placing.py --out DIR`` (writes DIR/fig02_placing.png).
"""

from __future__ import annotations

import time

import numpy as np

from robots.placing import experiment_settings, run_experiment
from probmp import quick_mode
from _common import figure_parser, pyplot, save


def draw(ax_top, ax_side, result):
    """Demonstrations, GMR ellipses' centres and reproductions: top (x-y) and side (y-z) views."""
    sc = result["scene"]
    X, _ = result["demos"]
    for i, x in enumerate(X):
        for ax, (a, b) in ((ax_top, (0, 1)), (ax_side, (1, 2))):
            ax.plot(x[:, a], x[:, b], color="tab:red", lw=1.0, alpha=0.8, label="demonstrations" if i == 0 else None)
    for i, tr in enumerate(result["base_trajectories"]):
        for ax, (a, b) in ((ax_top, (0, 1)), (ax_side, (1, 2))):
            ax.plot(tr[:, a], tr[:, b], color="k", lw=1.2, label="reproductions (GMR)" if i == 0 else None)
            ax.plot(tr[0, a], tr[0, b], "o", color="k", ms=3)
    means = result["base"].gmm_.means_[:, :3]
    ax_top.plot(means[:, 0], means[:, 1], "s", color="tab:blue", ms=5, label="GMM centres")
    ax_side.plot(means[:, 1], means[:, 2], "s", color="tab:blue", ms=5)
    for ax, (a, b) in ((ax_top, (0, 1)), (ax_side, (1, 2))):
        ax.plot(sc.target[a], sc.target[b], "*", color="tab:green", ms=12, label="plate (target)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    ax_side.plot(sc.target[1] + np.array([-0.08, 0.08]), [sc.target[2] - 0.005] * 2, color="tab:green", lw=3)
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_side.set_xlabel("y [m]")
    ax_side.set_ylabel("z [m]")
    ax_top.legend(fontsize=7, loc="upper left")


def main(argv=None):
    parser = figure_parser(__doc__)
    parser.add_argument("--mode", choices=("drake", "task"), default=None,
                        help="closed loop in Drake (default when installed) or task-space integration")
    parser.add_argument("--n-test", type=int, default=None, help="number of reproductions")
    args = parser.parse_args(argv)
    settings = experiment_settings("plate", quick_mode())  # the protocol of robots.placing
    if args.mode:
        settings["mode"] = args.mode
    if args.n_test:
        settings["n_test"] = args.n_test
    mode, n_test = settings["mode"], settings["n_test"]

    t0 = time.perf_counter()
    r = run_experiment(**settings)
    elapsed = time.perf_counter() - t0
    sc = r["scene"]
    finals = np.array([np.linalg.norm(t[-1] - sc.target) for t in r["base_trajectories"]])
    lengths = [len(x) for x in r["demos"][0]]
    print(f"mode: {mode} ({'closed loop in Drake, WAM at 1 kHz' if mode == 'drake' else 'task-space integration'})")
    print(f"demonstrations: {len(lengths)} kinesthetic, {sum(lengths)} samples; GMR with "
          f"{r['base'].gmm_.n_components} Gaussians")
    print(f"reproductions from new starts reaching the plate (< {100 * sc.reach_tol:.1f} cm): {r['base_plate']}/{n_test}")
    print(f"final distance to the plate: median {1e3 * np.median(finals):.1f} mm, max {1e3 * finals.max():.1f} mm")
    print(f"of these, entering a bucket at the plate's place from above: {r['base_bucket']}/{n_test}")
    print(f"run time {elapsed:.1f} s")

    plt = pyplot()

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    draw(a1, a2, r)
    fig.suptitle("Placing on a plate: kinesthetic demonstrations and GMR reproductions (WAM)")
    fig.tight_layout()
    save(fig, args.out, "fig02_placing", dpi=120)
    print(f"fig02_placing: {mode}, 7 demos, GMR K=7, plate reached {r['base_plate']}/{n_test}, "
          f"median final error {1e3 * np.median(finals):.1f} mm")


if __name__ == "__main__":
    main()
