"""Benchmark: damped-least-squares IK on FK-sampled random targets (success rate, time per solve).

Targets are poses of random configurations drawn uniformly within the joint limits; a solve
succeeds within 1 mm and 1°. The baseline, run in the same process on the same targets, is
Drake's ``InverseKinematics`` (SNOPT/IPOPT through ``Solve``, position box 1e-4 m and
orientation cone 1e-3 rad, initial guess ``robot.home``); times are also quoted as ratios.

With ``--before REV`` the solver of git revision REV (``robots/plant.py`` and ``robots/ik.py``
loaded from git history by ``benchmarks/robots_revision.py``, on its own Robot objects) solves
the same targets, interleaved with the current one; reported: its success rate, median wall
and CPU time per solve (the CPU time of this process is insensitive to other processes on a
shared machine), the ratios of the medians and the largest joint difference between the two
solutions (0 where both compute the same).

    python benchmarks/ik.py --n 1000 --json ik.json
    python benchmarks/ik.py --n 300 --n-drake 0 --before 97e0c2e
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from robots_revision import load_robots_revision


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=1000, help="targets per robot")
    parser.add_argument("--n-drake", type=int, default=50, help="targets for the Drake baseline")
    parser.add_argument("--robots", nargs="+", default=["kuka_lwr4", "barrett_wam", "icub"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--before", default="", help="git revision of robots/ik.py to compare with ('' to skip)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    import robots
    from robots import ik

    old = load_robots_revision(args.before) if args.before else None
    if args.before and old is None:
        print(f"(no 'before' columns: robots/ik.py at {args.before!r} could not be loaded from git)")

    def hit(robot, q, target):
        X = robot.fk(q)
        ep = np.linalg.norm(X[:3, 3] - target[:3, 3])
        er = np.linalg.norm(ik.rotation_error(target[:3, :3], X[:3, :3]))
        return bool(ep < 1e-3 and er < np.deg2rad(1.0))

    rows = []
    for name in args.robots:
        robot = robots.load(name)
        old_robot = old.load(name) if old is not None else None
        Q = robot.random_configurations(args.n, random_state=args.seed)
        T = robot.fk(Q)
        times, ok, iters, in_limits = [], 0, [], True
        old_times, old_ok, old_diff, cpu, old_cpu = [], 0, 0.0, [], []
        for i, target in enumerate(T):
            t0, c0 = time.perf_counter(), time.process_time()
            q, info = ik.solve(robot, target, random_state=i, return_info=True)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            ok += hit(robot, q, target)
            iters.append(info.iterations)
            in_limits &= bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))
            if old is not None:
                t0, c0 = time.perf_counter(), time.process_time()
                q_old = old.ik.solve(old_robot, target, random_state=i)
                old_times.append(time.perf_counter() - t0)
                old_cpu.append(time.process_time() - c0)
                old_ok += hit(robot, q_old, target)
                old_diff = max(old_diff, float(np.abs(q_old - q).max()))
        d_times, d_ok = [], 0
        for target in T[: args.n_drake]:
            t0 = time.perf_counter()
            q, success = ik.solve_drake(robot, target)
            d_times.append(time.perf_counter() - t0)
            X = robot.fk(q)
            d_ok += (np.linalg.norm(X[:3, 3] - target[:3, 3]) < 1e-3
                     and np.linalg.norm(ik.rotation_error(target[:3, :3], X[:3, :3])) < np.deg2rad(1.0))
        row = {"robot": name, "n": args.n, "success_rate": ok / args.n, "median_ms": 1e3 * float(np.median(times)),
               "mean_ms": 1e3 * float(np.mean(times)), "median_cpu_ms": 1e3 * float(np.median(cpu)),
               "median_iterations": float(np.median(iters)),
               "within_limits": in_limits, "drake_n": args.n_drake, "drake_success_rate": d_ok / max(args.n_drake, 1),
               "drake_median_ms": 1e3 * float(np.median(d_times)) if d_times else float("nan")}
        row["speedup_vs_drake_median"] = row["drake_median_ms"] / row["median_ms"]
        if old is not None:
            row.update({"before_revision": args.before, "before_success_rate": old_ok / args.n,
                        "before_median_ms": 1e3 * float(np.median(old_times)),
                        "before_mean_ms": 1e3 * float(np.mean(old_times)),
                        "before_median_cpu_ms": 1e3 * float(np.median(old_cpu)),
                        "max_joint_difference_to_before_rad": old_diff})
            row["speedup_vs_before_median"] = row["before_median_ms"] / row["median_ms"]
            row["speedup_vs_before_median_cpu"] = row["before_median_cpu_ms"] / row["median_cpu_ms"]
        rows.append(row)
    header = f"{'robot':12s} {'n':>5s} {'success':>8s} {'median ms':>10s} {'mean ms':>8s} {'iters':>6s} {'limits':>6s} | {'Drake succ':>10s} {'Drake ms':>9s} {'ratio':>6s}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['robot']:12s} {r['n']:5d} {r['success_rate']:8.3f} {r['median_ms']:10.2f} {r['mean_ms']:8.2f} "
              f"{r['median_iterations']:6.0f} {str(r['within_limits']):>6s} | {r['drake_success_rate']:10.3f} "
              f"{r['drake_median_ms']:9.2f} {r['speedup_vs_drake_median']:6.1f}")
    if old is not None:
        print(f"before ({args.before}), the same targets interleaved:")
        for r in rows:
            print(f"{r['robot']:12s} success {r['before_success_rate']:.3f}, median {r['before_median_ms']:.2f} ms "
                  f"(cpu {r['before_median_cpu_ms']:.2f} ms; current {r['median_ms']:.2f} / {r['median_cpu_ms']:.2f} ms); "
                  f"speedup vs before (median) {r['speedup_vs_before_median']:.2f}x wall, "
                  f"{r['speedup_vs_before_median_cpu']:.2f}x cpu; max |q - q_before| "
                  f"{r['max_joint_difference_to_before_rad']:.1g} rad")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
