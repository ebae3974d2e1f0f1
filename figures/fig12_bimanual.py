"""Fig. 12: bi-manual skills with a stick on the iCub — taught and reproduced (report Sec. 2.3).

Per taught skill (lift; stir; lift-and-place), seen from above (x forward is down the page,
y to the robot's right) and from the side: the demonstrated grasp-point paths of both hands
(thin), the stick at a few instants of the first demonstration (grey bars), the reproduction at
the demonstrated placement (black), and at a new placement (shifted, turned, scaled, at another
speed): the separated architecture (blue, with its stick) and the holistic one (red, dashed;
the right-hand and left-hand grasp points it reaches). Prints per skill the median
tool-constraint error | ‖p_r − p_l‖ − L | of both architectures at the new placement.

Usage: ``python figures/fig12_bimanual.py [--out DIR]`` (``PROBMP_QUICK=1``: 3 demonstrations,
no SEDS refinement).
"""

from __future__ import annotations


import numpy as np

from probmp import quick_mode
from robots.bimanual_execution import evaluate_execution
from robots.bimanual_experiment import FIGURE_PLACEMENTS, figure_setup
from _common import figure_parser, pyplot, save



def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    setup = figure_setup(quick_mode())
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    plt = pyplot()

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    summary = []
    for j, (name, demos) in enumerate(setup["demos"].items()):
        base = seq.run([name], setup["separated"])
        sep = seq.run([(name, FIGURE_PLACEMENTS[name])], setup["separated"], check_reach=False)
        hol = seq.run([(name, FIGURE_PLACEMENTS[name])], setup["holistic"], check_reach=False)
        e_sep, e_hol = (evaluate_execution(x, arms, stick) for x in (sep, hol))
        t_sep, t_hol = np.median(e_sep["tool_error_mm"]), np.median(e_hol["tool_error_mm"])
        summary.append((name, t_sep, t_hol))
        print(f"{name:15s} guide {setup['skills'][name].guide:5s}: new placement, tool error separated "
              f"{t_sep:.2f} mm, holistic {t_hol:.2f} mm; guide error {np.median(e_sep['guide_error_mm']):.2f} vs "
              f"{np.median(e_hol['guide_error_mm']):.2f} mm")
        for i, (a, b) in enumerate(((1, 0), (1, 2))):           # top view (y, x), side view (y, z)
            ax = axes[i, j]
            for d in demos:
                for arm in ("right", "left"):
                    P = d.truth[f"T_{arm}"][:, :3, 3]
                    ax.plot(P[:, a], P[:, b], color="0.6", lw=0.6)
            d0 = demos[0].truth
            for k in np.linspace(0, len(d0["T_right"]) - 1, 6).astype(int):
                pr, pl = d0["T_right"][k, :3, 3], d0["T_left"][k, :3, 3]
                ax.plot([pr[a], pl[a]], [pr[b], pl[b]], color="0.8", lw=3, solid_capstyle="round", zorder=0)
            for ex, color, ls, label in ((base, "k", "-", "reproduced"), (sep, "tab:blue", "-", "separated, new placement"),
                                         (hol, "tab:red", "--", "holistic, new placement")):
                for arm in ("right", "left"):
                    P = arms.fk(arm, ex.Q[arm])[:, :3, 3]
                    ax.plot(P[:, a], P[:, b], color=color, ls=ls, lw=1.3, label=label if arm == "right" else None)
            T = {arm: arms.fk(arm, sep.Q[arm]) for arm in ("right", "left")}
            for k in np.linspace(0, len(sep.t) - 1, 5).astype(int):
                pr, pl = T["right"][k, :3, 3], T["left"][k, :3, 3]
                ax.plot([pr[a], pl[a]], [pr[b], pl[b]], color="tab:blue", lw=1.8, alpha=0.35)
            ax.set_xlabel("y [m]")
            ax.set_ylabel(("x [m]", "z [m]")[i])
            ax.set_aspect("equal", adjustable="datalim")
            if i == 0:
                ax.invert_yaxis()
                ax.set_title(f"{name} ({'periodic' if setup['skills'][name].periodic else 'discrete'}, "
                             f"{setup['skills'][name].guide} hand guides)\ntool error: separated {t_sep:.2f} mm, "
                             f"holistic {t_hol:.1f} mm", fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    save(fig, args.out, "fig12_bimanual", dpi=120)
    print("fig12: new-placement tool error separated/holistic [mm]: "
          + ", ".join(f"{n} {s:.2f}/{h:.1f}" for n, s, h in summary))


if __name__ == "__main__":
    main()
