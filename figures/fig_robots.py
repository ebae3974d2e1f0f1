"""Figure: the KUKA LWR 4+, Barrett WAM and iCub models drawn in a few poses, with their checks.

Run ``python figures/fig_robots.py --out DIR``; writes ``DIR/fig_robots.png`` and prints the
numbers it measured: per robot the largest FK-vs-DH deviation over random configurations (for
the iCub against IIT's URDF-derived DH table of the right arm), and the reach of motor babbling.
"""

from __future__ import annotations

import os
import time
from probmp import quick_mode
from _common import figure_parser, pyplot, save


def main(argv=None) -> None:
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    quick = quick_mode()
    os.environ.setdefault("MPLBACKEND", "Agg")
    plt = pyplot()
    import numpy as np

    import robots
    from robots.dh import ICUB_ARM_DH_URDF, dh_fk
    from robots.render import draw
    from robots.teaching import motor_babbling

    start = time.perf_counter()
    n_check = 200 if quick else 1000
    poses = {
        "kuka_lwr4": [[0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], [0.8, -0.4, 0.5, -1.6, 0.3, 1.0, 0.0],
                      [-0.9, 0.9, -0.4, -0.6, -0.6, -0.5, 0.0]],
        "barrett_wam": [[0.0, 0.6, 0.0, 1.6, 0.0, 0.3, 0.0], [0.9, -0.4, 0.6, 2.2, -1.0, 0.8, 0.0],
                        [-0.8, 1.1, -0.5, 0.7, 0.5, -0.6, 0.0]],
        "icub": None,
    }
    fig = plt.figure(figsize=(13, 4.6))
    summary = []
    for k, name in enumerate(("kuka_lwr4", "barrett_wam", "icub")):
        robot = robots.load(name)
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        qs = poses[name]
        if qs is None:
            home = robot.home
            q2 = home.copy()
            q2[6:13] = [-1.2, 1.0, 0.6, 1.2, 0.3, -0.3, 0.0]  # right arm raised
            q3 = home.copy()
            q3[13:20] = [-0.9, 0.3, 0.0, 1.6, 0.0, 0.0, 0.0]  # left arm forward
            q3[:3] = [0.3, 0.0, 0.4]
            qs = [home, q2, q3]
        colors = ["0.45", "tab:orange", "tab:blue"]
        for q, c, a in zip(qs, colors, (1.0, 0.55, 0.55)):
            frames = ["r_hand_dh_frame", "l_hand_dh_frame"] if name == "icub" else ["ee"]
            draw(robot, np.asarray(q, float), ax=ax, color=None if c == "0.45" else c, alpha=a, frames=frames)
        # checks
        Q = robot.random_configurations(n_check, random_state=k)
        if name == "icub":
            idx = [robot.joint_names.index(j) for j in ["torso_pitch", "torso_roll", "torso_yaw"] + [
                f"r_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_prosup",
                                   "wrist_pitch", "wrist_yaw")]]
            Qdh = Q[:, idx].copy()
            Qdh[:, 9] *= -1.0
            err = np.abs(robot.fk(Q, "r_hand_dh_frame")[:, :3, 3] - dh_fk(ICUB_ARM_DH_URDF["right"], Qdh)[:, :3, 3]).max()
        else:
            err = np.abs(robot.fk(Q)[:, :3, 3] - dh_fk(name, Q)[:, :3, 3]).max()
        b = motor_babbling(robot, 2000 if quick else 20000, random_state=k)
        reach = np.linalg.norm(b.x - robot.fk(robot.home, "chest" if name == "icub" else "base")[:3, 3], axis=1).max()
        print(f"{name}: n_q={robot.n_q} max|FK-DH|={err:.2e} m over {n_check} configs; babbling reach {reach:.3f} m")
        summary.append(f"{name} FK-DH {err:.1e} m")
        ax.set_title({"kuka_lwr4": "KUKA LWR 4+", "barrett_wam": "Barrett WAM", "icub": "iCub (v2.5)"}[name])
        lim = 0.45 if name == "icub" else 1.0
        zc = 0.0 if name == "icub" else 0.5
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(zc - lim, zc + lim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        if name == "icub":
            ax.view_init(elev=15, azim=200)
    fig.suptitle("Drake plant models drawn from their primitive geometry (three poses each)")
    fig.tight_layout()
    save(fig, args.out, "fig_robots", dpi=110)
    print(f"run time {time.perf_counter() - start:.1f} s")
    print("fig_robots: " + "; ".join(summary))


if __name__ == "__main__":
    main()
