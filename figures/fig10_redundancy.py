"""Figure 10 of the report, regenerated as a results figure: learned redundancy resolution on the LWR.

The simulated teacher explores the three taught slabs of the default scene (an overhead cabinet
by the elbow) under Cartesian impedance; the static reservoir with intrinsic plasticity learns
x → q; test paths in a held-out slab (5 cm or more from every teaching sample) and in a taught
slab run through the three loops in the Drake plant. Panels: (a) the scene, the teaching
samples and a taught posture; (b) executed postures on the held-out path, learned vs DLS with
the default posture task; (c) the elbow's height along the paths against the cabinet's
underside; (d) the spatial split seen from above; (e) open- and closed-loop task-space errors of
the learned resolution along the held-out path; (f) the clearance to the cabinet along it for the
learned resolution, DLS and DLS with the explicit obstacle term. Prints the numbers.

Run: ``python figures/fig10_redundancy.py --out DIR`` (writes DIR/fig10_redundancy.png;
``PROBMP_QUICK=1``: 9 s of teaching, 2 s paths).
"""

from __future__ import annotations

import time

import numpy as np

from probmp import quick_mode
from robots import load
from robots.redundancy_scene import ELBOW, default_scene, teacher_posture
from robots.redundancy_study import StudySettings, run_paths, split_paths, summarize, teach_and_learn
from _common import figure_parser, pyplot, save

METHODS = ("reservoir", "dls", "dls_explicit")
COLORS = {"reservoir": "tab:green", "dls": "tab:red", "dls_explicit": "tab:purple"}
LABELS = {"reservoir": "learned (reservoir + IP)", "dls": "DLS, default posture", "dls_explicit": "DLS + explicit obstacle term"}


def box_edges(ax, box, **kw):
    lo, hi = box
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(c[i] != c[j]) == 1:
                ax.plot(*zip(c[i], c[j]), **kw)


def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    quick = quick_mode()
    settings = StudySettings(teach_seconds=9.0 if quick else 60.0, n_heldout=1, n_taught=1,
                             path_seconds=2.0 if quick else 3.0, stride=10 if quick else 20)
    t0 = time.perf_counter()
    robot = load("kuka_lwr4")
    scene = default_scene()
    ex, models, fit_s = teach_and_learn(robot, scene, settings.teach_seconds, settings.stride, names=("reservoir",))
    t, paths = split_paths(scene, ex, settings, random_state=1)
    results = run_paths(robot, scene, models, t, paths, methods=METHODS)
    summary = summarize(results, METHODS)
    print(f"teaching: {settings.teach_seconds:.0f} s simulated, {len(ex.t)} samples at 1 kHz; reservoir trained in "
          f"{fit_s['reservoir']:.3f} s on {len(ex.t[::settings.stride])} samples")
    for m in METHODS:
        s = summary[m]
        print(f"{m:13s} held-out: collision-free {s['collision_free_heldout']:.0%}, clearance "
              f"{s['clearance_min_mm_heldout']:.0f} mm, open loop median {s['err_open_mm_median_heldout']:.1f} mm, closed "
              f"loop median {s['err_closed_mm_median_heldout']:.2f} mm; taught: collision-free {s['collision_free_taught']:.0%}")

    plt = pyplot()

    from robots.render import draw

    held = {r.method: r for r in results if r.region == "heldout"}
    taught = {r.method: r for r in results if r.region == "taught"}
    fig = plt.figure(figsize=(15, 8.5))
    # (a) scene and teaching
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    box_edges(ax, scene.obstacle_box, color="0.4", lw=1.0)
    ax.scatter(*ex.x_true[::200].T, s=2, color="tab:blue", alpha=0.5, label="teaching samples")
    draw(robot, ex.q_true[len(ex.t) // 2], ax=ax, color="tab:blue", alpha=0.8)
    ax.set_title("(a) exploration: taught posture, samples, cabinet")
    ax.legend(loc="upper left", fontsize=7)
    # (b) executed postures on the held-out path
    ax = fig.add_subplot(2, 3, 2, projection="3d")
    box_edges(ax, scene.obstacle_box, color="0.4", lw=1.0)
    for m in ("reservoir", "dls"):
        q = held[m].execution.q
        for k in (0, len(q) // 2):
            draw(robot, q[k], ax=ax, color=COLORS[m], alpha=0.8 if k else 0.35)
        ax.plot(*held[m].execution.x.T, color="k", lw=1)
    ax.set_title("(b) held-out path: learned (green) vs DLS (red)")
    for a in fig.axes[:2]:
        a.set_xlim(-0.9, 0.3)
        a.set_ylim(-0.6, 0.6)
        a.set_zlim(0.0, 1.1)
        a.view_init(elev=18, azim=-60)
    # (c) elbow height along the paths
    ax = fig.add_subplot(2, 3, 3)
    for m in METHODS:
        for res, ls in ((held[m], "-"), (taught.get(m), ":")):
            if res is None:
                continue
            e = robot.fk(res.execution.q, ELBOW)[:, 2, 3]
            ax.plot(res.execution.t, e, ls, color=COLORS[m], label=f"{LABELS[m]}" if ls == "-" else None)
    Q_T, _ = teacher_posture(robot, scene, held["reservoir"].execution.x_des[::10])
    ax.plot(held["reservoir"].execution.t[::10], robot.fk(Q_T, ELBOW)[:, 2, 3], "k--", lw=1, label="teacher's elbow")
    ax.axhline(scene.obstacle_box[0, 2], color="0.4", lw=2, label="cabinet underside")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("elbow height [m]")
    ax.set_title("(c) elbow height (solid: held-out, dotted: taught)")
    ax.legend(fontsize=7)
    # (d) spatial split from above
    ax = fig.add_subplot(2, 3, 4)
    ax.plot(ex.x_true[::20, 0], ex.x_true[::20, 1], ".", ms=1, color="tab:blue", label="teaching samples")
    for region, color in (("heldout", "tab:orange"), ("taught", "tab:cyan")):
        for k, (_, P) in enumerate(paths[region]):
            ax.plot(P[:, 0], P[:, 1], color=color, lw=2, label=f"{region} path" if k == 0 else None)
    for b in scene.heldout:
        ax.add_patch(plt.Rectangle(b[0, :2], *(b[1, :2] - b[0, :2]), fill=False, ls="--", color="tab:orange"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.set_title("(d) spatial split (top view; dashed: held-out slabs)")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    # (e) errors along the held-out path
    ax = fig.add_subplot(2, 3, 5)
    r = held["reservoir"]
    ax.semilogy(r.execution.t, 1e3 * r.err_open, color="tab:green", ls="--", label="open loop (network)")
    ax.semilogy(r.execution.t, 1e3 * np.maximum(r.err_closed, 1e-6), color="tab:green", label="closed loop")
    ax.axhline(2.0, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("task-space error [mm]")
    ax.set_title("(e) learned resolution on the held-out path")
    ax.legend(fontsize=7)
    # (f) clearance along the held-out path
    ax = fig.add_subplot(2, 3, 6)
    for m in METHODS:
        ax.plot(held[m].execution.t, 1e3 * held[m].clearance, color=COLORS[m], label=LABELS[m])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance to the cabinet [mm]")
    ax.set_title("(f) clearance (Drake signed distance)")
    ax.legend(fontsize=7)
    fig.suptitle("Learned redundancy resolution on the KUKA LWR 4+: teaching the elbow to avoid an overhead cabinet")
    fig.tight_layout()
    save(fig, args.out, "fig10_redundancy", dpi=110)
    print(f"run time {time.perf_counter() - t0:.1f} s")
    s, d = summary["reservoir"], summary["dls"]
    print(f"fig10_redundancy: learned collision-free {s['collision_free_heldout']:.0%} held-out vs DLS "
          f"{d['collision_free_heldout']:.0%}, closed-loop median {s['err_closed_mm_median']:.2f} mm, open loop held-out "
          f"{s['err_open_mm_median_heldout']:.1f} mm")


if __name__ == "__main__":
    main()
