"""Balancing a pushed 4-link pendulum: PMP with learned dynamics vs DMP tracking.

Both primitives are learned by CMA-ES with the same episode budget on pushes of 10-40 N
(``BalancingTask.push_range``); then both are evaluated, without re-learning, against pushes
from 0 to 150 N at random times and with random signs. Prints the learning curves (mean
population cost vs episodes) and, per push strength, the rate of episodes that end upright
(not fallen and every link within ``upright_angle`` of the vertical at the end), the fall
rate and the mean cost.

    python benchmarks/balancing.py [--episodes N] [--eval-episodes M] [--seed K] [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from probmp import quick_mode
from probmp.experiments.balancing import BalancingSettings, evaluate, learn_balancing
from probmp.tasks.balancing import BalancingTask


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=None,
                        help="episode budget of each method (default: BalancingSettings, 3000; 800 with PROBMP_QUICK=1)")
    parser.add_argument("--episodes-per-candidate", type=int, default=None, help="default: BalancingSettings (10)")
    parser.add_argument("--eval-episodes", type=int, default=None,
                        help="per push strength (default: BalancingSettings, 200; 50 with PROBMP_QUICK=1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)
    settings = BalancingSettings.for_mode(quick_mode())
    overrides = {"max_episodes": args.episodes, "episodes_per_candidate": args.episodes_per_candidate,
                 "eval_episodes": args.eval_episodes}
    settings = dataclasses.replace(settings, **{k: v for k, v in overrides.items() if v is not None})
    budget, n_eval, strengths = settings.max_episodes, settings.eval_episodes, settings.push_strengths

    task = BalancingTask()
    t0 = time.perf_counter()
    learned = learn_balancing(task, settings, random_state=args.seed)
    learn_s = time.perf_counter() - t0
    sweeps = evaluate(learned, settings, args.seed)        # the same pushes for both primitives

    print(f"balancing: {task.n_links}-link pendulum, torque limits {tuple(task.torque_limits)} N m, "
          f"learning pushes {tuple(task.push_range)} N, budget {budget} episodes per method, seed {args.seed}")
    print("learning curves (mean population cost):")
    for name, res, extra in (("PMP", learned.pmp_result, learned.n_explore), ("DMP", learned.dmp_result, 0)):
        pts = np.linspace(0, len(res.costs) - 1, min(8, len(res.costs))).astype(int)
        curve = ", ".join(f"{int(res.episodes[i] + extra)}: {res.costs[i]:.1f}" for i in pts)
        print(f"  {name}: {curve}")
    print(f"{'push [N]':>9s} {'PMP up':>8s} {'DMP up':>8s} {'PMP fall':>9s} {'DMP fall':>9s} {'PMP cost':>9s} "
          f"{'DMP cost':>9s}   (learned on 10-40 N)")
    for i, F in enumerate(strengths):
        print(f"{F:9.0f} {sweeps['pmp']['upright_rate'][i]:8.2f} {sweeps['dmp']['upright_rate'][i]:8.2f} "
              f"{sweeps['pmp']['fall_rate'][i]:9.2f} {sweeps['dmp']['fall_rate'][i]:9.2f} "
              f"{sweeps['pmp']['mean_cost'][i]:9.1f} {sweeps['dmp']['mean_cost'][i]:9.1f}")
    unseen = np.array(strengths) > task.push_range[1]
    seen = (np.array(strengths) >= task.push_range[0]) & ~unseen
    up = {k: float(sweeps[k]["upright_rate"][unseen].mean()) for k in sweeps}
    up_seen = {k: float(sweeps[k]["upright_rate"][seen].mean()) for k in sweeps}
    pmp_unseen = float(sweeps["pmp"]["fall_rate"][unseen].mean())
    dmp_unseen = float(sweeps["dmp"]["fall_rate"][unseen].mean())
    print(f"learning took {learn_s:.1f} s for both")
    result = {
        "budget": budget, "seed": args.seed, "eval_episodes_per_strength": n_eval, "settings": settings.as_dict(),
        "strengths": list(strengths), "learning_push_range": list(task.push_range),
        "pmp": {"fall_rate": sweeps["pmp"]["fall_rate"].tolist(), "mean_cost": sweeps["pmp"]["mean_cost"].tolist(),
                "upright_rate": sweeps["pmp"]["upright_rate"].tolist(),
                "params": learned.pmp_theta(),
                "learning_curve": {"episodes": (learned.pmp_result.episodes + learned.n_explore).tolist(),
                                   "cost": learned.pmp_result.costs.tolist()}},
        "dmp": {"fall_rate": sweeps["dmp"]["fall_rate"].tolist(), "mean_cost": sweeps["dmp"]["mean_cost"].tolist(),
                "upright_rate": sweeps["dmp"]["upright_rate"].tolist(),
                "learning_curve": {"episodes": learned.dmp_result.episodes.tolist(),
                                   "cost": learned.dmp_result.costs.tolist()}},
        "unseen_fall_rate": {"pmp": pmp_unseen, "dmp": dmp_unseen}, "unseen_upright_rate": up,
        "learned_range_upright_rate": up_seen, "learn_seconds": learn_s,
    }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    print(f"summary: upright at the end, unseen pushes (> {task.push_range[1]:.0f} N up to {strengths[-1]:.0f} N): "
          f"PMP {up['pmp']:.2f} vs DMP {up['dmp']:.2f} (fall rate PMP {pmp_unseen:.2f} vs DMP {dmp_unseen:.2f}); "
          f"learned pushes (20, 40 N): PMP {up_seen['pmp']:.2f} vs DMP {up_seen['dmp']:.2f}; "
          f"final learning cost PMP {learned.pmp_result.costs[-1]:.1f} vs DMP {learned.dmp_result.costs[-1]:.1f}")
    return result


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
