"""Fig. 11: pointing without depth on the iCub (report Sec. 2.2), regenerated as a results figure.

(a) the mappings: stereo pixels -> joints (Mapping 1) and -> hand position (Mapping 2), learned
from the simulated tutor, against calibrated triangulation to 3-D (Mapping 3) followed by the
tutor's posture by IK (4b) or the gesture rule (4a), each path labelled with its measured
held-out median error (ELM; the calibrated pipeline also with a 1° vergence / 2 % focal-length
error); (b) executed pointing rays of Mapping 1 on the iCub's right arm for first-layer and
far objects, with the eyes (side view); (c) Mapping 1's held-out median error against the
hidden size for every learner (ridge by GCV; the MLP's L2 penalty 1e-4).

Setting (:mod:`robots.pointing`): teaching set 8 × 6 jittered positions per depth layer
(quick mode: 6 × 4), test set 40 (quick: 12) uniform positions per layer, seed 0.

Usage: ``python figures/fig11_pointing.py [--out DIR]``.
"""

from __future__ import annotations

import warnings

import numpy as np

from probmp import quick_mode
from robots.pointing import LEARNERS, PointingScene, learner, object_positions
from _common import figure_parser, pyplot, save

ARM_FRAMES = ("r_shoulder_1", "r_upper_arm", "r_elbow_1", "r_forearm", "r_wrist_1", "r_hand_dh_frame")


def _box(ax, xy, text, color):
    ax.text(*xy, text, ha="center", va="center", fontsize=8.5,
            bbox=dict(boxstyle="round,pad=0.4", fc=color, ec="0.3"))


def _arrow(ax, a, b, at, label, color="k"):
    ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", color=color, lw=1.4))
    ax.text(*at, label, ha="center", va="bottom", fontsize=7.5, color=color)


def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    quick = quick_mode()
    warnings.filterwarnings("ignore", message=".*lbfgs failed to converge.*")
    scene = PointingScene()
    rng = np.random.default_rng(0)
    P, L = object_positions("train", *((6, 4) if quick else (8, 6)), random_state=rng)
    train = scene.teach(P, L, random_state=rng)
    P, L = object_positions("test", n_per_layer=12 if quick else 40, random_state=rng)
    test = scene.teach(P, L, random_state=rng)

    m1 = learner("ELM", random_state=0).fit(train.pixels, train.joints)
    m2 = learner("ELM", random_state=0).fit(train.pixels, train.hand)
    q1 = m1.predict(test.pixels)
    e1 = scene.pointing_error_deg(q1, test.objects)
    e2 = 1000 * np.linalg.norm(m2.predict(test.pixels) - test.hand, axis=1)
    wrong = scene.eyes.perturbed(np.deg2rad(1.0), 1.02)
    res = {}
    for key, eyes in (("cal", scene.eyes), ("mis", wrong)):
        q, X = scene.calibrated_pointing(test.pixels, eyes)
        res[key + "_4b"] = np.median(scene.pointing_error_deg(q, test.objects))
        res[key + "_3"] = 1000 * np.median(np.linalg.norm(X - test.objects, axis=1))
        res[key + "_4a"] = 1000 * np.median(np.linalg.norm(scene.calibrated_gesture(test.pixels, eyes) - test.hand,
                                                           axis=1))
    print(f"teaching {len(train)} demonstrations (dropped {train.dropped}), test {len(test)}")
    print(f"Mapping 1 (ELM): median {np.median(e1):.2f} deg (first layer {np.median(e1[test.layer == 0]):.2f}); "
          f"Mapping 2 (ELM): median {np.median(e2):.2f} mm")
    print(f"calibrated: 3 {res['cal_3']:.1f} mm, 3+4b {res['cal_4b']:.2f} deg, 3+4a {res['cal_4a']:.2f} mm; "
          f"miscalibrated: 3 {res['mis_3']:.1f} mm, 3+4b {res['mis_4b']:.2f} deg, 3+4a {res['mis_4a']:.2f} mm")

    hidden = (25, 100) if quick else (25, 50, 100, 200, 400)
    curves = {}
    for name in LEARNERS:
        curves[name] = [float(np.median(scene.pointing_error_deg(
            learner(name, h, random_state=0).fit(train.pixels, train.joints).predict(test.pixels), test.objects)))
            for h in hidden]
        print(f"{name:<13} Mapping 1 median [deg] vs hidden {hidden}: " + ", ".join(f"{v:.2f}" for v in curves[name]))

    plt = pyplot()

    fig = plt.figure(figsize=(15, 4.6))
    ax = fig.add_subplot(1, 3, 1)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    _box(ax, (0.1, 0.5), "pixels\n(i_L, j_L, i_R, j_R)", "#dde8f5")
    _box(ax, (0.88, 0.88), "7 arm joints\n(exact pointing)", "#e6f2dd")
    _box(ax, (0.88, 0.12), "hand position\n(gesture)", "#e6f2dd")
    _box(ax, (0.55, 0.5), "3-D position\n(calibrated\ncameras)", "#f5e6dd")
    _arrow(ax, (0.15, 0.58), (0.75, 0.88), (0.4, 0.8), f"Mapping 1: {np.median(e1):.2f}°", "tab:green")
    _arrow(ax, (0.15, 0.42), (0.75, 0.12), (0.4, 0.2), f"Mapping 2: {np.median(e2):.1f} mm", "tab:green")
    _arrow(ax, (0.24, 0.5), (0.44, 0.5), (0.34, 0.53), f"3: {res['cal_3']:.0f} | {res['mis_3']:.0f} mm", "tab:red")
    _arrow(ax, (0.6, 0.6), (0.84, 0.8), (0.8, 0.66), f"4b: {res['cal_4b']:.2f}° | {res['mis_4b']:.1f}°", "tab:red")
    _arrow(ax, (0.6, 0.4), (0.84, 0.2), (0.8, 0.34), f"4a: {res['cal_4a']:.1f} | {res['mis_4a']:.1f} mm", "tab:red")
    ax.text(0.5, 0.99, "(a) held-out median errors (ELM; 3+4: calibrated | miscalibrated)", ha="center",
            va="top", fontsize=9)

    ax = fig.add_subplot(1, 3, 2)
    for layer, color in ((0, "tab:orange"), (len(set(test.layer)) - 1, "tab:blue")):
        idx = np.flatnonzero(test.layer == layer)[:3]
        Q = scene.full_configuration(q1[idx])
        pts = np.stack([scene.robot.fk(Q, f)[:, :3, 3] for f in ARM_FRAMES], axis=1)   # (k, frames, 3)
        o, d = scene.pointer_ray(q1[idx])
        for k, i in enumerate(idx):
            ax.plot(-pts[k, :, 0], pts[k, :, 2], "-o", color=color, ms=3, lw=2)
            t = np.linalg.norm(test.objects[i] - o[k])
            ray = np.stack([o[k], o[k] + 1.15 * t * d[k]])
            ax.plot(-ray[:, 0], ray[:, 2], "--", color=color, lw=1)
            ax.plot(-test.objects[i, 0], test.objects[i, 2], "o", ms=9, mfc="none", mec="k")
            ax.text(-test.objects[i, 0] + 0.015, test.objects[i, 2] + 0.012 * (k - 1), f"{e1[i]:.1f}°", fontsize=7,
                    ha="left", va="center", color=color)
    for pose in (scene.eyes.pose_left, scene.eyes.pose_right):
        c, z = pose[:3, 3], pose[:3, 2]
        ax.plot(-c[0], c[2], "k^", ms=7)
        ax.plot([-c[0], -c[0] - 0.08 * z[0]], [c[2], c[2] + 0.08 * z[2]], "k-", lw=1)
    ax.plot(-scene.shoulder[0], scene.shoulder[2], "ks", ms=6)
    ax.set_xlabel("forward [m]")
    ax.set_ylabel("up [m]")
    ax.set_aspect("equal")
    ax.set_title("(b) Mapping 1 executed: first layer (orange), far layer (blue)", fontsize=9)

    ax = fig.add_subplot(1, 3, 3)
    for name, vals in curves.items():
        ax.plot(hidden, vals, "-o", label=name)
    ax.axhline(3.0, color="0.5", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xticks(hidden, [str(h) for h in hidden])
    ax.minorticks_off()
    ax.set_xlabel("hidden units")
    ax.set_ylabel("Mapping 1 median error [deg]")
    ax.set_title("(c) error against hidden size", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, args.out, "fig11_pointing", dpi=110)
    best = min(curves, key=lambda n: min(curves[n]))
    print(f"fig11_pointing: Mapping 1 (ELM) {np.median(e1):.2f} deg, Mapping 2 (ELM) {np.median(e2):.2f} mm, "
          f"calibrated {res['cal_4b']:.2f} deg / miscalibrated {res['mis_4b']:.2f} deg, best learner {best} "
          f"{min(curves[best]):.2f} deg")


if __name__ == "__main__":
    main()
