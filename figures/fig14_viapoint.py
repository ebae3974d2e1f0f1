"""Figure 14 of the report: DMP vs PMP on the stochastic via-point task.

For each primitive, learned by CMA-ES with the same episode budget
(:func:`probmp.experiments.viapoint.learn_primitives`): 100 trajectories of the point mass, the
variance of the position over time, the velocities and the applied accelerations, and the
average cost over 1000 trajectories in the row title (the report: DMP 1286 ± 556, PMP
1173 ± 596).

    python figures/fig14_viapoint.py [--out DIR] [--episodes N] [--seed K]

The settings are the experiment's (:class:`probmp.experiments.viapoint.ViaPointSettings`;
with PROBMP_QUICK=1 the budget is 4000 episodes per method instead of 20000).
"""

from __future__ import annotations

from probmp.experiments.viapoint import ViaPointSettings, evaluate, learn_primitives, variance_profile
from probmp.tasks.viapoint import ViaPointTask
from _common import pyplot, save, search_figure_arguments


def main(argv=None):
    args, settings = search_figure_arguments(__doc__, ViaPointSettings, argv)
    budget, n_eval = settings.max_episodes, settings.eval_episodes

    plt = pyplot()

    task = ViaPointTask()
    learned = learn_primitives(task, settings, random_state=args.seed)
    rollouts = evaluate(learned, settings, args.seed)
    rows = []
    for name in ("DMP", "PMP"):
        out = rollouts[name.lower()]
        prof = variance_profile(out.positions, task.via_step)
        rows.append((name, out, prof))
        print(f"{name}: cost over {n_eval} trajectories {out.costs.mean():.1f} ± {out.costs.std():.1f}; "
              f"position variance at the via-point {prof['at_via']:.5f}, at the goal {prof['at_goal']:.5f}, "
              f"max before the via-point {prof['max_before_via']:.5f}, max after {prof['max_after_via']:.5f}")

    t = task.times
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5), sharex=True)
    for r, (name, out, prof) in enumerate(rows):
        ax = axes[r]
        ax[0].plot(t, out.positions[:100, :, 0].T, color="C0" if name == "DMP" else "C1", lw=0.6, alpha=0.5)
        ax[0].plot([task.via_time], [task.via_position], "kx", ms=10, mew=2, label="via-point")
        ax[0].plot([task.duration], [task.goal], "k+", ms=12, mew=2, label="goal")
        ax[0].set_ylabel(f"{name}\nposition")
        ax[1].plot(t, prof["variance"], color="k")
        ax[1].axvline(task.via_time, color="0.6", ls="--")
        ax[1].set_ylabel("position variance")
        ax[2].plot(t, out.velocities[:100, :, 0].T, color="C2", lw=0.6, alpha=0.5)
        ax[2].set_ylabel("velocity")
        ax[3].plot(t[:-1], out.controls[:100, :, 0].T, color="C3", lw=0.6, alpha=0.5)
        ax[3].set_ylabel("acceleration")
        ax[0].set_title(f"{name}: average cost over {n_eval} trajectories {out.costs.mean():.0f} ± {out.costs.std():.0f}",
                        loc="left", fontsize=10)
    axes[0, 0].legend(loc="lower right", fontsize=8)
    ymax = max(prof["variance"].max() for _, _, prof in rows) * 1.05
    for r in range(2):
        axes[r, 1].set_ylim(0, ymax)
        for c in range(4):
            axes[1, c].set_xlabel("time [s]")
    fig.suptitle(f"Via-point task (our reconstruction of Fig. 14): DMP vs PMP, CMA-ES with {budget} episodes each")
    fig.tight_layout()
    save(fig, args.out, "fig14_viapoint", dpi=110)
    (dn, dout, dprof), (pn, pout, pprof) = rows
    ratio = pout.costs.mean() / dout.costs.mean()
    print(f"fig14_viapoint: DMP {dout.costs.mean():.0f} ± {dout.costs.std():.0f}, PMP {pout.costs.mean():.0f} ± "
          f"{pout.costs.std():.0f} (ratio {ratio:.3f}); var@via DMP {dprof['at_via']:.4f} PMP {pprof['at_via']:.4f}; "
          f"max var after via DMP {dprof['max_after_via']:.4f} PMP {pprof['max_after_via']:.4f}; budget {budget}")


if __name__ == "__main__":
    main()
