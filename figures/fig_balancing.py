"""Balancing a pushed, torque-limited 4-link pendulum: PMP vs DMP.

Left: learning curves (mean population cost vs episodes) of both primitives, learned by
CMA-ES with the same budget on pushes of 10-40 N. Middle: failure rate against push
strength, without re-learning (solid: not upright at the end — fallen, or leaning more than
``upright_angle``; dotted: fallen; the shaded band is the learning range). Right: link angles from the
vertical under one strong push (80 N at 0.3 s) for both.

    python figures/fig_balancing.py [--out DIR] [--episodes N] [--seed K]

The settings are the experiment's (:class:`probmp.experiments.balancing.BalancingSettings`;
with PROBMP_QUICK=1: 800 episodes per method and 50 evaluation episodes per strength).
"""

from __future__ import annotations

import numpy as np

from probmp.experiments.balancing import BalancingSettings, evaluate, learn_balancing
from probmp.tasks.balancing import BalancingTask
from _common import pyplot, save, search_figure_arguments


def main(argv=None):
    args, settings = search_figure_arguments(__doc__, BalancingSettings, argv)
    budget, strengths = settings.max_episodes, settings.push_strengths

    plt = pyplot()

    task = BalancingTask()
    learned = learn_balancing(task, settings, random_state=args.seed)
    sweeps = {name.upper(): sweep for name, sweep in evaluate(learned, settings, args.seed).items()}
    for name in ("PMP", "DMP"):
        rates = ", ".join(f"{F:.0f} N: {u:.2f}/{r:.2f}" for F, u, r in
                          zip(strengths, sweeps[name]["upright_rate"], sweeps[name]["fall_rate"]))
        print(f"{name} upright/fall rates: {rates}")
    push = dict(push_force=80.0, push_time=0.3)
    examples = {"PMP": task.rollout(learned.pmp_policy(1), 1, **push),
                "DMP": task.rollout(learned.dmp_policy(1), 1, **push)}

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for name, res, extra, color in (("PMP", learned.pmp_result, learned.n_explore, "C1"),
                                    ("DMP", learned.dmp_result, 0, "C0")):
        ax[0].plot(res.episodes + extra, res.costs, color=color, label=name)
        ax[1].plot(strengths, 1 - sweeps[name]["upright_rate"], "o-", color=color, label=f"{name} not upright")
        ax[1].plot(strengths, sweeps[name]["fall_rate"], ":", color=color, label=f"{name} fallen")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("episodes")
    ax[0].set_ylabel("mean cost of the CMA-ES population")
    ax[0].set_title("learning curves (pushes 10-40 N)")
    ax[0].legend()
    ax[1].axvspan(*task.push_range, color="0.85", label="learning range")
    ax[1].set_xlabel("push strength [N]")
    ax[1].set_ylabel("failure rate")
    ax[1].set_ylim(-0.03, 1.03)
    ax[1].set_title("generalisation without re-learning")
    ax[1].legend()
    t = task.times
    for name, style in (("PMP", "-"), ("DMP", "--")):
        phi = task.link_angles(examples[name].states[0])
        for i in range(task.n_links):
            ax[2].plot(t, phi[:, i], style, color=f"C{i + 2}", label=f"{name} link {i + 1}" if i in (0, 2) else None)
    ax[2].axvspan(0.3, 0.3 + task.push_duration, color="0.85")
    ax[2].set_xlabel("time [s]")
    ax[2].set_ylabel("link angle from vertical [rad]")
    ax[2].set_title("80 N push at 0.3 s (solid PMP, dashed DMP)")
    ax[2].legend(fontsize=8)
    fig.suptitle(f"Pushed 4-link pendulum: PMP (learned dynamics) vs DMP tracking, {budget} episodes each")
    fig.tight_layout()
    save(fig, args.out, "fig_balancing", dpi=110)
    unseen = np.array(strengths) > task.push_range[1]
    print(f"fig_balancing: upright rate on unseen pushes (40-150 N] PMP {sweeps['PMP']['upright_rate'][unseen].mean():.2f} "
          f"vs DMP {sweeps['DMP']['upright_rate'][unseen].mean():.2f} (fall rate PMP "
          f"{sweeps['PMP']['fall_rate'][unseen].mean():.2f} vs DMP {sweeps['DMP']['fall_rate'][unseen].mean():.2f}); 80 N example fell: PMP "
          f"{bool(examples['PMP'].fallen[0])}, DMP {bool(examples['DMP'].fallen[0])}; final learning cost PMP "
          f"{learned.pmp_result.costs[-1]:.1f} vs DMP {learned.dmp_result.costs[-1]:.1f}; budget {budget}")


if __name__ == "__main__":
    main()
