"""Benchmark: planning a T = 100 via-point PMP with gtsam, and 1000 closed-loop rollouts.

Times (median of repeats, one process, single-threaded BLAS recommended):

- ``pmp.plan``: building the factor graph, eliminating it, extracting the feedback policy and
  the MAP trajectory (the whole planning call, input validation included), also split into
  graph building / elimination / extraction;
- the numpy discrete Riccati recursion on the same problem (the ratio reference);
- the posterior marginal covariances of all states (forward pass over the Bayes net), and
  the same task at 10x the horizon;
- 1000 closed-loop rollouts of the resulting policy on the stochastic point mass,
  vectorised over episodes.

Usage: ``python benchmarks/pmp_planning.py [--horizon 100] [--episodes 1000] [--repeats 50] [--json PATH]``
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from probmp.elimination import posterior_covariances, riccati, solve
from probmp.factorgraph import elimination_ordering
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask


def point_mass(dt, noise_std):
    """2-D point mass over 1 s (the via-point task's model): state (p, v), control = acceleration,
    noise on the acceleration; the via-point at 0.3 s must fall on a step (as ``riccati`` needs)."""
    return ViaPointTask(via_time=0.3, via_position=[0.5, 0.8], goal=[1.0, 0.0], start=[0.0, 0.0],
                        noise_std=noise_std, dt=dt, duration=1.0).true_dynamics()


class Timing(float):
    """A median wall time (s) that also remembers the minimum."""

    def __new__(cls, median, minimum):
        obj = super().__new__(cls, median)
        obj.min = minimum
        return obj


def median_time(fn, repeats):
    """Median (and minimum) wall time of ``fn`` over ``repeats`` calls, after one warm-up."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return Timing(float(np.median(times)), float(np.min(times)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--noise-std", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    T = args.horizon
    dt = 1.0 / T
    dyn = point_mass(dt, args.noise_std)
    vias = [ViaPoint(0.3, [0.5, 0.8], 1e5, indices=[0, 1]),
            ViaPoint(1.0, [1.0, 0.0, 0.0, 0.0], [1e5, 1e5, 1e3, 1e3])]
    pmp = PlanningMovementPrimitive(dyn, vias, control_cost=1e-3, dt=dt, horizon=T)
    x0 = np.zeros(4)
    plan = pmp.plan(x0)
    problem = plan.problem

    t_plan = median_time(lambda: pmp.plan(x0), args.repeats)
    t_plan_aico = median_time(lambda: PlanningMovementPrimitive(dyn, vias, 1e-3, dt, T, process_noise_in_graph=True).plan(x0), args.repeats)
    t_build = median_time(lambda: problem.build_graph(), args.repeats)
    graph = problem.build_graph()
    order = elimination_ordering(T)
    t_elim = median_time(lambda: graph.eliminateSequential(order), args.repeats)
    t_solve = median_time(lambda: solve(problem), args.repeats)
    t_ric = median_time(lambda: riccati(problem), args.repeats)
    bn = plan.bayes_net
    t_marg = median_time(lambda: posterior_covariances(bn, T, 4, 2), max(3, args.repeats // 5))
    # scaling with the horizon: the same task at 10x the steps
    T_long = 10 * T
    dyn_long = point_mass(1.0 / T_long, args.noise_std)
    pmp_long = PlanningMovementPrimitive(dyn_long, vias, 1e-3, 1.0 / T_long, T_long)
    t_long = median_time(lambda: pmp_long.plan(x0), max(3, args.repeats // 10))
    problem_long = pmp_long.plan(x0).problem
    t_ric_long = median_time(lambda: riccati(problem_long), max(3, args.repeats // 10))
    K, k = riccati(problem)
    gain_err = float(np.abs(plan.gains - K).max() / np.abs(K).max())
    policy = pmp.policy()
    t_roll = median_time(lambda: policy.rollout(dyn, x0, args.episodes, random_state=args.seed), max(3, args.repeats // 10))
    S, _ = policy.rollout(dyn, x0, args.episodes, random_state=args.seed)
    var = S[:, :, 0].var(0)
    s_via = int(round(0.3 / dt))

    rows = [
        ("numpy Riccati recursion (baseline)", t_ric),
        ("pmp.plan (graph + elimination + policy + MAP)", t_plan),
        ("pmp.plan, process noise in graph", t_plan_aico),
        ("  of which: build factor graph", t_build),
        ("  of which: gtsam eliminateSequential", t_elim),
        ("elimination.solve (problem given)", t_solve),
        ("posterior marginals of all x_t (Bayes-net pass)", t_marg),
        (f"{args.episodes} closed-loop rollouts", t_roll),
        (f"numpy Riccati, T = {T_long}", t_ric_long),
        (f"pmp.plan, T = {T_long}", t_long),
    ]
    print(f"PMP planning benchmark: T = {T}, point mass n = 4, m = 2, 2 via-points, {os.environ.get('OPENBLAS_NUM_THREADS', 'default')} BLAS thread(s)")
    print(f"{'step':52s} {'median [ms]':>11s} {'min [ms]':>9s} {'x Riccati':>10s}")
    for name, t in rows:
        print(f"{name:52s} {1e3 * t:11.3f} {1e3 * t.min:9.3f} {t / t_ric:10.2f}")
    print(f"max relative gain difference gtsam vs Riccati: {gain_err:.2e}")
    print(f"position variance: at via-point step {s_via}: {var[s_via]:.3e}; max over the movement: {var.max():.3e}")
    result = {"horizon": T, "episodes": args.episodes, "riccati_s": t_ric, "plan_s": t_plan,
              "plan_noise_in_graph_s": t_plan_aico, "build_s": t_build, "eliminate_s": t_elim,
              "solve_s": t_solve, "rollouts_s": t_roll, "marginals_s": t_marg,
              "long_horizon": T_long, "plan_long_s": t_long, "riccati_long_s": t_ric_long, "plan_over_riccati": t_plan / t_ric,
              "gain_rel_err": gain_err, "min_s": {name: t.min for name, t in rows}, "plan_ok": t_plan <= 5e-3, "rollouts_ok": t_roll <= 0.5}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    print(f"summary: plan {1e3 * t_plan:.2f} ms (target <= 5 ms, {t_plan / t_ric:.1f}x numpy Riccati), "
          f"{args.episodes} rollouts {1e3 * t_roll:.1f} ms (target <= 500 ms), gain error {gain_err:.1e}")
    return result


if __name__ == "__main__":
    main()
