"""Fig. 13: the modular skill architecture with each level's measured error (report Sec. 2.3).

Left: the levels — sequencer, movement primitive of g, task expansion g → (T_r, T_l),
modulation, redundancy resolution p → q per arm — each annotated with its error on one held-out
demonstration per skill (a new demonstration by the tutor, not used for learning):

* primitive: mean distance of the held-out guide path to the primitive's reproduction from the
  held-out start (discrete), or to the learned cycle (periodic) [mm];
* expansion: the other hand's position predicted from the held-out guide pose [mm] (it includes
  the tutor's variation of the stick's turn between demonstrations: the follow fraction α varies
  by ±0.04, which turns a 0.31 m stick by a degree or so; the hands' relative pose, the tool
  constraint, is what the expansion keeps: see the right panel);
* modulation: an analytic transform (exact);
* redundancy resolution: FK(q̂(p)) against p for the held-out hand poses (the learned map alone)
  [mm], after the DLS steps [mm], and the joint distance of the result to the tutor's
  configuration [rad] (the learned redundancy choice);
* holistic map g → q: FK against the held-out hand positions [mm].

Right: the tool-constraint error at three new placements (one per skill; shifted, turned,
scaled, other speeds) for the separated architecture, its learned maps without DLS steps, and
the holistic architecture.

Usage: ``python figures/fig13_architecture.py [--out DIR]`` (``PROBMP_QUICK=1``: 3
demonstrations, no SEDS refinement).
"""

from __future__ import annotations


import numpy as np

from probmp import quick_mode
from robots.bimanual_execution import evaluate_execution
from robots.bimanual_experiment import FIGURE_PLACEMENTS, TAUGHT, figure_setup
from robots.bimanual_tutor import default_skill
from _common import figure_parser, pyplot, save



def level_errors(setup, random_state=7):
    """Each level's error on one held-out demonstration per skill (see the module docstring)."""
    arms, tutor = setup["arms"], setup["tutor"]
    rng = np.random.default_rng(random_state)
    err = {"primitive": [], "expansion": [], "learned_map": [], "dls": [], "joint_choice": [], "holistic": []}
    for name, (kind, guide) in TAUGHT.items():
        skill = setup["skills"][name]
        d = tutor.demonstrate(dict(default_skill(kind, guide), name=name), rng)
        T = {"right": arms.fk("right", d.q_right), "left": arms.fk("left", d.q_left)}
        g = T[skill.guide][:, :3, 3]
        if skill.periodic:
            lc = skill.primitives[0]
            on = np.linalg.norm(g - lc.center_, axis=1) > 0.5 * np.median(np.linalg.norm(g - lc.center_, axis=1))
            err["primitive"].append(np.mean(lc.distance_to_cycle(g[on])) * 1e3)
        else:
            ex = setup["sequencer"].run([name], setup["separated"], check_reach=False)
            dist = np.min(np.linalg.norm(g[:, None] - ex.xi[None], axis=2), axis=1)
            err["primitive"].append(np.mean(dist) * 1e3)
        hands, _ = skill.expand(g)
        other = "left" if skill.guide == "right" else "right"
        err["expansion"].append(np.median(np.linalg.norm(hands[other][:, :3, 3] - T[other][:, :3, 3], axis=1)) * 1e3)
        for arm in ("right", "left"):
            q_true = d.q_right if arm == "right" else d.q_left
            q_hat = np.clip(setup["redundancy"].predict(arm, T[arm]), arms.lower[arm], arms.upper[arm])
            err["learned_map"].append(np.median(np.linalg.norm(arms.fk(arm, q_hat)[:, :3, 3] - T[arm][:, :3, 3], axis=1)) * 1e3)
            Q, pe, _ = arms.ik(arm, T[arm], q_hat, posture=q_hat, n_iter=setup["separated"].refine_iter)
            err["dls"].append(np.median(pe) * 1e3)
            err["joint_choice"].append(np.median(np.linalg.norm(Q - q_true, axis=1)))
        out = setup["holistic"].maps[name].predict(g)
        for arm, q in (("right", out[:, :7]), ("left", out[:, 7:])):
            q = np.clip(q, arms.lower[arm], arms.upper[arm])
            err["holistic"].append(np.median(np.linalg.norm(arms.fk(arm, q)[:, :3, 3] - T[arm][:, :3, 3], axis=1)) * 1e3)
    return {k: float(np.mean(v)) for k, v in err.items()}


def main(argv=None):
    parser = figure_parser(__doc__)
    args = parser.parse_args(argv)
    setup = figure_setup(quick_mode())
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    lev = level_errors(setup)
    for k, v in lev.items():
        print(f"held-out error, {k:12s}: {v:.3f} {'rad' if k == 'joint_choice' else 'mm'}")
    bars = {}
    for key in ("separated", "open_loop", "holistic"):
        bars[key] = [float(np.median(evaluate_execution(seq.run([(n, m)], setup[key], check_reach=False), arms,
                                                        stick)["tool_error_mm"])) for n, m in FIGURE_PLACEMENTS.items()]
        print(f"new placements, tool error [mm], {key:9s}: " + ", ".join(f"{v:.2f}" for v in bars[key]))
    plt = pyplot()
    from matplotlib.patches import FancyBboxPatch

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 6.2), gridspec_kw={"width_ratios": [1.35, 1]})
    ax.set_xlim(0, 10)
    ax.set_ylim(-0.3, 10)
    ax.axis("off")
    boxes = [(9.0, "Sequencer layer", "selects skills; switches on completion or an external signal;\n"
              "modulation signals filtered (critically damped), speed gates at starts/stops"),
             (7.3, "Movement primitive of g (guiding hand)", f"SEDS per discrete motion, stable limit cycle if periodic\n"
              f"held-out path error {lev['primitive']:.2f} mm"),
             (5.6, "Task expansion g → (p_l, p_r)", f"ELM, in the guiding hand's frame\nheld-out other-hand error "
              f"{lev['expansion']:.2f} mm (with the tutor's variation between demonstrations)"),
             (3.9, "Modulation: speed, shift, rotation, scale", "analytic transform of g and of both hands (exact)"),
             (2.2, "Redundancy resolution p → q (per arm)", f"learned map alone {lev['learned_map']:.2f} mm; with DLS "
              f"{lev['dls']:.3f} mm;\njoint distance to the tutor's choice {lev['joint_choice']:.3f} rad"),
             (0.5, "Holistic alternative g → (q_l, q_r)", f"one ELM: held-out hand error {lev['holistic']:.2f} mm")]
    for y, title, text in boxes:
        color = "#fde0dd" if title.startswith("Holistic") else "#deebf7"
        ax.add_patch(FancyBboxPatch((0.3, y - 0.55), 9.4, 1.25, boxstyle="round,pad=0.05", fc=color, ec="0.3"))
        ax.text(0.55, y + 0.35, title, fontsize=10, weight="bold", va="center")
        ax.text(0.55, y - 0.15, text, fontsize=8, va="center")
    for y in (8.45, 6.75, 5.05, 3.35):
        ax.annotate("", xy=(5, y - 0.55), xytext=(5, y), arrowprops={"arrowstyle": "->", "color": "0.3"})
    ax.set_title("Fig. 13: the skill architecture, each level's measured error (held-out demonstrations)", fontsize=10)
    x = np.arange(len(FIGURE_PLACEMENTS))
    for i, (key, color) in enumerate((("separated", "tab:blue"), ("open_loop", "tab:cyan"), ("holistic", "tab:red"))):
        bx.bar(x + (i - 1) * 0.27, bars[key], 0.27, color=color, label=key.replace("_", " "))
    bx.set_xticks(x, list(FIGURE_PLACEMENTS))
    bx.set_yscale("log")
    bx.set_ylabel("median tool-constraint error | ‖p_r − p_l‖ − L | [mm]")
    bx.set_title("new placements (shift, rotation, scale, speed)", fontsize=10)
    bx.legend(fontsize=8)
    fig.tight_layout()
    save(fig, args.out, "fig13_architecture", dpi=120)
    print(f"fig13: held-out errors primitive {lev['primitive']:.2f} mm, expansion {lev['expansion']:.2f} mm, "
          f"redundancy {lev['learned_map']:.2f}/{lev['dls']:.3f} mm (map/DLS), holistic {lev['holistic']:.2f} mm; "
          f"new placements separated {np.median(bars['separated']):.2f} vs holistic {np.median(bars['holistic']):.1f} mm")


if __name__ == "__main__":
    main()
