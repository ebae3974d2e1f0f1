"""Via-point task of the report's Fig. 14: PMP vs DMP, both learned by CMA-ES with one budget.

Learns a planning movement primitive (learned linear-Gaussian dynamics + via-points +
control cost, policy by factor-graph inference) and a DMP driving a PD tracking
controller (basis weights, goal and gains), each with the same number of episodes, then
evaluates both on the same 1000 fresh noisy rollouts. Prints mean ± std of the cost (the
report: DMP 1286 ± 556, PMP 1173 ± 596, ratio 0.91), the position variance at the via-point
time and elsewhere (minimum intervention), the optimal LQG cost of the true model as a
bound, and the planning / rollout timings (T = 100).

    python benchmarks/viapoint.py [--via-time T] [--via-position P] [--noise-std S]
                                  [--episodes N] [--seed K] [--json PATH]
    python benchmarks/viapoint.py --seeds 0 1 2 3 4 5 6 7 --jobs 2 [--compare-serial]
    python benchmarks/viapoint.py --seeds 0 1 2 3 --scheduler tcp://HOST:8786

A grid of learning seeds (``--seeds``) runs one job per seed through ``probmp.parallel``:
serially, on ``--jobs`` local processes or on a Dask cluster (``--scheduler``), with the
same numbers everywhere.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from probmp import quick_mode
from probmp.parallel import Job, add_parallel_arguments, compare_to_serial, parallel_options, run_jobs
from probmp.experiments.viapoint import ViaPointSettings, evaluate, learn_primitives, optimal_pmp, variance_profile
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask


def lqg_bound(task, n_eval, seed):
    """The optimal policy of the true model and the true cost (LQG) and its rollouts."""
    policy = optimal_pmp(task).policy(task.initial_state(1)[0])
    return policy, task.rollout(policy, n_eval, seed)


def pd_class_bound(task, lqg_noise_free_cost):
    """Lower bound on the expected cost of any constant-gain PD tracker (the DMP's class).

    Under u = ff_t + kp (y_t - q) + kd (y'_t - q'), the expected cost splits into the cost of the
    mean trajectory (at least that of the noise-free optimum, ``lqg_noise_free_cost``) and the
    cost of the fluctuations, which depends only on the gains and is minimised here by
    Nelder-Mead over (log kp, log kd) with exact covariance propagation.
    """
    from scipy.optimize import minimize

    A, B, W = task.dynamics_matrices()
    d, T, s, dt = task.n_dims, task.n_steps, task.via_step, task.dt

    def fluctuation_cost(log_gains):
        kp, kd = np.exp(log_gains)
        K = -np.hstack([kp * np.eye(d), kd * np.eye(d)])
        Acl = A + B @ K
        S = np.zeros((2 * d, 2 * d))
        c = 0.0
        for t in range(T):
            c += task.control_cost * dt * np.trace(K @ S @ K.T)
            S = Acl @ S @ Acl.T + W
            if t + 1 == s:
                c += task.via_weight * np.trace(S[:d, :d])
        return c + task.goal_weight * np.trace(S[:d, :d]) + task.goal_velocity_weight * np.trace(S[d:, d:])

    best = minimize(fluctuation_cost, np.log([100.0, 20.0]), method="Nelder-Mead",
                    options={"xatol": 1e-6, "fatol": 1e-6, "maxiter": 2000})
    kp, kd = np.exp(best.x)
    return float(lqg_noise_free_cost + best.fun), float(kp), float(kd)


def timings(repeats=30):
    """Planning a T = 100 via-point problem, and 1000 closed-loop rollouts."""
    task = ViaPointTask(duration=1.0, via_time=0.3)
    dyn = task.true_dynamics()
    vias = [ViaPoint(0.3, [0.5], 2e4, [0]), ViaPoint(1.0, [1.0], 2e4, [0])]
    x0 = task.initial_state(1)[0]
    plan_times = []
    for _ in range(repeats):
        pmp = PlanningMovementPrimitive(dyn, vias, 1e-2, task.dt, task.n_steps)
        t0 = time.perf_counter()
        policy = pmp.policy(x0)
        plan_times.append(time.perf_counter() - t0)
    roll_times = []
    for k in range(5):
        t0 = time.perf_counter()
        task.rollout(policy, 1000, k)
        roll_times.append(time.perf_counter() - t0)
    return {"T": task.n_steps, "plan_ms_median": 1e3 * float(np.median(plan_times)),
            "rollouts_1000_s_median": float(np.median(roll_times))}


def summary(out, via_step):
    prof = variance_profile(out.positions, via_step)
    return {"mean": float(out.costs.mean()), "std": float(out.costs.std()), "var_at_via": prof["at_via"],
            "var_at_goal": prof["at_goal"], "var_max_before_via": prof["max_before_via"],
            "var_max_after_via": prof["max_after_via"]}, prof["variance"]


def run_seed(seed, via_time, via_position, noise_std, settings):
    """Learn both primitives with the learning seed ``seed`` and evaluate them: one job of the seed grid."""
    task = ViaPointTask(via_time=via_time, via_position=via_position, noise_std=noise_std)
    t0 = time.perf_counter()
    learned = learn_primitives(task, settings, random_state=seed)
    learn_s = time.perf_counter() - t0
    rollouts = evaluate(learned, settings, seed)     # the same fresh noise for both primitives
    pmp_out, dmp_out = rollouts["pmp"], rollouts["dmp"]
    _, lqg_out = lqg_bound(task, settings.eval_episodes, settings.eval_seed + seed)
    pmp_s, pmp_var = summary(pmp_out, task.via_step)
    dmp_s, dmp_var = summary(dmp_out, task.via_step)
    lqg_s, _ = summary(lqg_out, task.via_step)
    pmp_s["episodes"] = int(learned.pmp_result.n_episodes + learned.n_explore)
    dmp_s["episodes"] = int(learned.dmp_result.n_episodes)
    higher = pmp_var > dmp_var
    profile = {
        "times": task.times.tolist(), "pmp_variance": pmp_var.tolist(), "dmp_variance": dmp_var.tolist(),
        "pmp_lower_at_via": bool(pmp_s["var_at_via"] < dmp_s["var_at_via"]),
        "pmp_higher_elsewhere": bool(pmp_s["var_max_before_via"] > dmp_s["var_max_before_via"]
                                     and pmp_s["var_max_after_via"] > dmp_s["var_max_after_via"]),
        "fraction_of_steps_pmp_higher": float(higher[1:].mean()),
    }
    return {"seed": seed, "pmp": pmp_s, "dmp": dmp_s, "lqg_bound": lqg_s, "ratio": pmp_s["mean"] / dmp_s["mean"],
            "variance_profile": profile, "learn_s": learn_s,
            "learning_curves": {"pmp": {"episodes": (learned.pmp_result.episodes + learned.n_explore).tolist(),
                                        "cost": learned.pmp_result.costs.tolist()},
                                "dmp": {"episodes": learned.dmp_result.episodes.tolist(),
                                        "cost": learned.dmp_result.costs.tolist()}}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--via-time", type=float, default=0.3)
    parser.add_argument("--via-position", type=float, default=0.5)
    parser.add_argument("--noise-std", type=float, default=150.0)
    parser.add_argument("--episodes", type=int, default=None,
                        help="episode budget of each method (default: ViaPointSettings, 20000; 4000 with PROBMP_QUICK=1)")
    parser.add_argument("--episodes-per-candidate", type=int, default=None, help="default: ViaPointSettings (20)")
    parser.add_argument("--eval-episodes", type=int, default=None, help="default: ViaPointSettings (1000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="a grid of learning seeds (one job each; default: --seed alone)")
    parser.add_argument("--no-timings", action="store_true", help="skip the planning / rollout timings")
    parser.add_argument("--json", type=str, default=None)
    add_parallel_arguments(parser)
    args = parser.parse_args(argv)
    settings = ViaPointSettings.for_mode(quick_mode())
    overrides = {"max_episodes": args.episodes, "episodes_per_candidate": args.episodes_per_candidate,
                 "eval_episodes": args.eval_episodes}
    settings = dataclasses.replace(settings, **{k: v for k, v in overrides.items() if v is not None})
    budget = settings.max_episodes
    seeds = args.seeds if args.seeds is not None else [args.seed]

    task = ViaPointTask(via_time=args.via_time, via_position=args.via_position, noise_std=args.noise_std)
    jobs = [Job(seed, (seed, args.via_time, args.via_position, args.noise_std, settings)) for seed in seeds]
    options = dict(parallel_options(args), desc="via-point seeds")
    record = None
    t0 = time.perf_counter()
    if args.compare_serial:
        rows, record = compare_to_serial(run_seed, jobs, ignore={"learn_s"}, **options)
    else:
        rows = run_jobs(run_seed, jobs, **options)
    grid_s = time.perf_counter() - t0
    lqg_policy = optimal_pmp(task).policy(task.initial_state(1)[0])
    noise_free = ViaPointTask(via_time=args.via_time, via_position=args.via_position, noise_std=0.0)
    lqg_det = float(noise_free.rollout(lqg_policy, 1).costs[0])
    pd_bound, pd_kp, pd_kd = pd_class_bound(task, lqg_det)
    timing = None if args.no_timings else timings()

    print(f"via-point task: via {task.via_position} at {task.via_time} s, goal {task.goal} at {task.duration} s, "
          f"noise_std {task.noise_std}, budget {budget} episodes per method, seed{'s' if len(seeds) > 1 else ''} "
          f"{' '.join(map(str, seeds))}")
    for row in rows:
        pmp_s, dmp_s, lqg_s, profile = row["pmp"], row["dmp"], row["lqg_bound"], row["variance_profile"]
        if len(rows) > 1:
            print(f"-- seed {row['seed']}")
        print(f"{'':6s} {'mean':>9s} {'std':>9s} {'var@via':>10s} {'var@goal':>10s} {'max var<via':>12s} {'max var>via':>12s} {'episodes':>9s}")
        for name, s in (("PMP", pmp_s), ("DMP", dmp_s), ("LQG*", lqg_s)):
            print(f"{name:6s} {s['mean']:9.1f} {s['std']:9.1f} {s['var_at_via']:10.5f} {s['var_at_goal']:10.5f} "
                  f"{s['var_max_before_via']:12.5f} {s['var_max_after_via']:12.5f} {s.get('episodes', 0):9d}")
        print(f"PMP / DMP mean cost: {row['ratio']:.3f} (report 1173 / 1286 = 0.912; must be <= 0.92)")
        print(f"minimum intervention: PMP variance at the via-point {'lower' if profile['pmp_lower_at_via'] else 'NOT lower'} "
              f"than DMP's, elsewhere {'higher' if profile['pmp_higher_elsewhere'] else 'NOT higher'} "
              f"(PMP higher at {100 * profile['fraction_of_steps_pmp_higher']:.0f}% of the steps)")
    lqg_s = rows[0]["lqg_bound"]
    print("LQG*: optimal policy of the true model and cost (a bound, not learned)")
    print(f"best possible constant-gain PD tracker (the DMP's policy class): {pd_bound:.1f} "
          f"(kp {pd_kp:.0f}, kd {pd_kd:.1f}); LQG* / PD bound = {lqg_s['mean'] / pd_bound:.3f}")
    if timing is not None:
        print(f"timing: plan T={timing['T']} {timing['plan_ms_median']:.2f} ms, 1000 rollouts "
              f"{timing['rollouts_1000_s_median']:.3f} s; learning both {rows[0]['learn_s']:.1f} s (seed {seeds[0]})")
    print(f"grid of {len(seeds)} seed(s): {grid_s:.1f} s with {args.jobs} job(s)"
          + (f" on {args.scheduler}" if args.scheduler else ""))
    if record is not None:
        print(f"serial {record['serial_s']:.1f} s, parallel {record['parallel_s']:.1f} s: speed-up {record['speedup']:.2f}x, "
              f"numbers identical: {record['identical']} (load average "
              f"{' '.join(f'{v:.2f}' for v in record['load_average_before'])} before, "
              f"{' '.join(f'{v:.2f}' for v in record['load_average_after'])} after; {record['cpu_count']} CPUs)")
    first = rows[0]
    result = {"pmp": first["pmp"], "dmp": first["dmp"], "lqg_bound": first["lqg_bound"], "ratio": first["ratio"],
              "pd_class_bound": {"mean": pd_bound, "kp": pd_kp, "kd": pd_kd},
              "variance_profile": first["variance_profile"], "budget": budget, "seed": seeds[0],
              "settings": settings.as_dict(), "timing": timing, "learning_curves": first["learning_curves"],
              "task": {"via_time": task.via_time, "via_position": task.via_position, "goal": task.goal,
                       "noise_std": task.noise_std, "dt": task.dt, "duration": task.duration,
                       "control_cost": task.control_cost, "via_weight": task.via_weight,
                       "goal_weight": task.goal_weight},
              "jobs": args.jobs, "scheduler": args.scheduler, "grid_s": grid_s}
    if len(rows) > 1:
        ratios = np.array([r["ratio"] for r in rows])
        result.update(seeds=seeds, per_seed=rows, ratio_mean=float(ratios.mean()), ratio_max=float(ratios.max()))
    if record is not None:
        result["parallel"] = record
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    pmp_s, dmp_s = first["pmp"], first["dmp"]
    grid_txt = (f"; {len(rows)} seeds: ratio mean {result['ratio_mean']:.3f}, worst {result['ratio_max']:.3f}"
                if len(rows) > 1 else "")
    speed_txt = f"; speed-up {record['speedup']:.2f}x, identical {record['identical']}" if record else ""
    time_txt = (f"; plan {timing['plan_ms_median']:.2f} ms, 1000 rollouts {timing['rollouts_1000_s_median']:.3f} s"
                if timing is not None else "")
    print(f"summary: PMP {pmp_s['mean']:.0f} ± {pmp_s['std']:.0f} vs DMP {dmp_s['mean']:.0f} ± {dmp_s['std']:.0f} "
          f"(ratio {first['ratio']:.3f}); var@via PMP {pmp_s['var_at_via']:.4f} vs DMP {dmp_s['var_at_via']:.4f}"
          + time_txt + grid_txt + speed_txt)
    return result


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
