"""Figure 3 of the report: adapting the placing DS to a bucket by incremental learning.

(a) The GMR model alone sweeps through the bucket's wall (black); the teaching data collected
while a simulated teacher pushes the WAM's end effector over the rim (blue hollow circles).
(b) The teaching episodes. (c) Reproductions of the combined GMR + LWPR DS (Eq. 8) from start
points not used in teaching end in the bucket; with the correction switched off the plate
behaviour is back. Closed loop in Drake by default (``--mode task``: task-space integration).

Run: ``python figures/fig03_bucket.py --out DIR`` (writes DIR/fig03_bucket.png).
"""

from __future__ import annotations

import time

import numpy as np

from robots.placing import experiment_settings, run_experiment
from probmp import quick_mode
from _common import figure_parser, pyplot, save


def draw_bucket(ax, sc, view):
    """Outline of the bucket in the side (y-z) or top (x-y) view."""
    R, z0, z1 = sc.bucket_radius, sc.target[2] - 0.02, sc.target[2] + sc.rim_height
    if view == "side":
        y = sc.target[1]
        ax.plot([y - R, y - R, y + R, y + R], [z1, z0, z0, z1], color="tab:brown", lw=2.5)
    else:
        t = np.linspace(0, 2 * np.pi, 100)
        ax.plot(sc.target[0] + R * np.cos(t), sc.target[1] + R * np.sin(t), color="tab:brown", lw=2.5)


def panel(ax, sc, trajs, color, label, view, teach_X=None):
    a, b = (1, 2) if view == "side" else (0, 1)
    for i, tr in enumerate(trajs):
        ax.plot(tr[:, a], tr[:, b], color=color, lw=1.1, label=label if i == 0 else None)
        ax.plot(tr[0, a], tr[0, b], "o", color=color, ms=3)
    if teach_X is not None and len(teach_X):
        step = max(1, len(teach_X) // 300)
        ax.plot(teach_X[::step, a], teach_X[::step, b], "o", mfc="none", mec="tab:blue", ms=4, lw=0.5,
                label="teaching data")
    draw_bucket(ax, sc, view)
    ax.plot(sc.target[a], sc.target[b], "*", color="tab:green", ms=10)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("y [m]" if view == "side" else "x [m]")
    ax.set_ylabel("z [m]" if view == "side" else "y [m]")
    ax.legend(fontsize=7, loc="upper right")


def main(argv=None):
    parser = figure_parser(__doc__)
    parser.add_argument("--mode", choices=("drake", "task"), default=None,
                        help="closed loop in Drake (default when installed) or task-space integration")
    parser.add_argument("--n-teach", type=int, default=None, help="teaching episodes")
    parser.add_argument("--n-test", type=int, default=None, help="reproductions from new starts")
    args = parser.parse_args(argv)
    # the protocol of robots.placing; under PROBMP_QUICK (within a minute) task-space integration
    settings = experiment_settings("bucket", quick_mode())
    for key in ("mode", "n_teach", "n_test"):
        if getattr(args, key):
            settings[key] = getattr(args, key)
    mode, n_teach, n_test = settings["mode"], settings["n_teach"], settings["n_test"]

    t0 = time.perf_counter()
    r = run_experiment(**settings)
    elapsed = time.perf_counter() - t0
    sc = r["scene"]
    print(f"mode: {mode} ({'closed loop in Drake, WAM at 1 kHz' if mode == 'drake' else 'task-space integration'})")
    print(f"bucket: inner radius {100 * sc.bucket_radius:.0f} cm, rim {100 * sc.rim_height:.0f} cm above the target")
    print(f"GMR alone: {r['base_bucket']}/{n_test} reproductions end in the bucket "
          f"({r['base_plate']}/{n_test} reach the plate's place through the wall)")
    print(f"teaching: {n_teach} episodes, {len(r['teach_X'])} correction samples, "
          f"{r['n_receptive_fields']} LWPR receptive fields (3 outputs)")
    print(f"GMR + LWPR: {r['corrected_bucket']}/{n_test} reproductions from new starts end in the bucket")
    print(f"correction switched off: {r['plate_again_reached']}/{n_test} reach the plate")
    print(f"run time {elapsed:.1f} s")

    plt = pyplot()

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for row, view in enumerate(("side", "top")):
        panel(axes[row, 0], sc, r["base_trajectories"], "k", "GMR only", view, r["teach_X"])
        panel(axes[row, 1], sc, r["teach_trajectories"], "tab:purple", "teaching episodes", view)
        panel(axes[row, 2], sc, r["corrected"], "tab:orange", "GMR + LWPR", view)
        for tr in r["plate_again"][:3]:
            a, b = (1, 2) if view == "side" else (0, 1)
            axes[row, 2].plot(tr[:, a], tr[:, b], color="k", lw=0.6, ls="--")
    axes[0, 0].set_title(f"(a) GMR only: {r['base_bucket']}/{n_test} in the bucket")
    axes[0, 1].set_title("(b) interactive correction")
    axes[0, 2].set_title(f"(c) GMR + LWPR: {r['corrected_bucket']}/{n_test} in the bucket")
    fig.tight_layout()
    save(fig, args.out, "fig03_bucket", dpi=110)
    print(f"fig03_bucket: {mode}, bucket before {r['base_bucket']}/{n_test}, after {r['corrected_bucket']}/{n_test}, "
          f"correction off plate {r['plate_again_reached']}/{n_test}, {r['n_receptive_fields']} RFs")


if __name__ == "__main__":
    main()
