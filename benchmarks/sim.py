"""Benchmark: real-time factor of the 1 kHz closed loop (DS -> DLS -> inverse dynamics -> plant).

For each robot, 2 s of simulated time of :func:`robots.sim.simulate` driving the end effector
along a linear DS to a target 0.15 m away; reported: wall time, real-time factor (simulated s
per wall s), the same from the process's CPU time (insensitive to other processes on a shared
machine), final distance to the target; best of ``--repeats`` runs. The runs are interleaved,
in the same process, with

* **before**: the implementation of ``robots/plant.py``, ``robots/ik.py`` and ``robots/sim.py``
  at git revision ``--before`` (default: the last one before the latest loop optimisation),
  loaded from git history (``benchmarks/robots_revision.py``) and driving its own Robot
  objects; its final error and the largest joint difference to the current trajectory are
  reported as well (0 where the two compute the same);
* **Drake-only**: the current Drake diagram without the Python DS/IK system (the inverse
  dynamics holding a constant reference), i.e. the cost of Drake's plant and controller alone;
  ``ratio`` says what the whole loop costs relative to it.

The load average of the machine (``os.getloadavg``) is printed before and after.

    OPENBLAS_NUM_THREADS=1 python benchmarks/sim.py --json sim.json
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from robots_revision import load_robots_revision

BEFORE_REVISION = "3b7b82e"  # robots/sim.py and robots/ik.py before the last round of loop optimisation


def _baseline(robot, duration, dt=1e-3):
    """CPU and wall time of the current diagram without the DS/IK system (constant reference)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from robots import sim

    n = robot.n_q
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(dt))
    plant.SetUseSampledOutputPorts(False)  # as robots.sim.build_diagram
    robot.add_to_plant(plant)
    plant.Finalize()
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([robot.home, np.zeros(n)])))
    tau = sim.add_inverse_dynamics(builder, robot, 400.0, 40.0, plant.get_state_output_port(), src.get_output_port())
    builder.Connect(tau, plant.get_actuation_input_port())
    LogVectorOutput(plant.get_state_output_port(), builder, dt)
    simulator = Simulator(builder.Build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), robot.home)
    simulator.Initialize()
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - t0, time.process_time() - c0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--robots", nargs="+", default=["kuka_lwr4", "barrett_wam", "icub"])
    parser.add_argument("--before", default=BEFORE_REVISION,
                        help="git revision of robots/sim.py to compare with ('' to skip)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    import robots
    from robots import sim

    old = load_robots_revision(args.before) if args.before else None
    if old is not None and old.sim is None:
        old = None
    if args.before and old is None:
        print(f"(no 'before' column: robots/sim.py at {args.before!r} could not be loaded from git)")
    load0 = os.getloadavg()
    rows = []
    for name in args.robots:
        robot = robots.load(name)
        old_robot = old.load(name) if old is not None else None
        x0 = robot.fk(robot.home)[:3, 3]
        offset = np.array([0.1, -0.08, -0.08]) if name != "icub" else np.array([-0.05, 0.04, 0.05])
        target = x0 + offset
        ds = sim.linear_ds(target, gain=4.0)
        sim.simulate(robot, ds, duration=0.1)  # warm-up (first-call costs)
        if old is not None:
            old.sim.simulate(old_robot, ds, duration=0.1)
        t = {k: [] for k in ("wall", "cpu", "old_wall", "old_cpu", "base_wall", "base_cpu")}
        err = old_err = old_diff = None
        for _ in range(args.repeats):
            res = sim.simulate(robot, ds, duration=args.duration)
            t["wall"].append(res.wall_time)
            t["cpu"].append(res.cpu_time)
            err = float(np.linalg.norm(res.x[-1] - target))
            if old is not None:
                ref = old.sim.simulate(old_robot, ds, duration=args.duration)
                t["old_wall"].append(ref.wall_time)
                t["old_cpu"].append(ref.cpu_time)
                old_err = float(np.linalg.norm(ref.x[-1] - target))
                old_diff = float(np.abs(ref.q - res.q).max()) if ref.q.shape == res.q.shape else float("nan")
            bw, bc = _baseline(robot, args.duration)
            t["base_wall"].append(bw)
            t["base_cpu"].append(bc)
        best = {k: (min(v) if v else float("nan")) for k, v in t.items()}
        d = args.duration
        rows.append({"robot": name, "duration_s": d, "wall_s": best["wall"], "real_time_factor": d / best["wall"],
                     "cpu_s": best["cpu"], "cpu_real_time_factor": d / best["cpu"], "final_error_m": err,
                     "before_revision": args.before if old is not None else None,
                     "before_wall_s": best["old_wall"], "before_real_time_factor": d / best["old_wall"],
                     "before_cpu_s": best["old_cpu"], "before_cpu_real_time_factor": d / best["old_cpu"],
                     "before_final_error_m": old_err, "max_joint_difference_to_before_rad": old_diff,
                     "speedup_cpu_vs_before": best["old_cpu"] / best["cpu"],
                     "baseline_wall_s": best["base_wall"], "baseline_real_time_factor": d / best["base_wall"],
                     "baseline_cpu_s": best["base_cpu"], "baseline_cpu_real_time_factor": d / best["base_cpu"],
                     "cost_ratio_vs_baseline_cpu": best["cpu"] / best["base_cpu"]})
    load1 = os.getloadavg()
    header = (f"{'robot':12s} {'sim s':>5s} {'wall s':>6s} {'RTF':>5s} {'cpu s':>6s} {'RTF(cpu)':>8s} {'err mm':>6s} "
              "| "
              f"{'before RTF':>10s} {'RTF(cpu)':>8s} {'speedup':>7s} {'max|dq|':>7s} | "
              f"{'Drake-only RTF':>14s} {'RTF(cpu)':>8s} {'ratio':>5s}")
    print(f"load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} (on {os.cpu_count()} CPUs)")
    print(header)
    print("-" * len(header))
    for r in rows:
        dq = r["max_joint_difference_to_before_rad"]
        print(f"{r['robot']:12s} {r['duration_s']:5.1f} {r['wall_s']:6.3f} {r['real_time_factor']:5.1f} "
              f"{r['cpu_s']:6.3f} {r['cpu_real_time_factor']:8.1f} {1e3 * r['final_error_m']:6.3f} "
              "| "
              f"{r['before_real_time_factor']:10.1f} {r['before_cpu_real_time_factor']:8.1f} "
              f"{r['speedup_cpu_vs_before']:6.2f}x {'-' if dq is None else format(dq, '.1g'):>7s} | "
              f"{r['baseline_real_time_factor']:14.1f} {r['baseline_cpu_real_time_factor']:8.1f} "
              f"{r['cost_ratio_vs_baseline_cpu']:5.2f}")
    print(f"load average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    summary = ", ".join(f"{r['robot']} {r['real_time_factor']:.1f}x wall / {r['cpu_real_time_factor']:.1f}x cpu"
                        + (f" (before {r['before_real_time_factor']:.1f}x / {r['before_cpu_real_time_factor']:.1f}x)"
                           if old is not None else "")
                        for r in rows)
    print(f"real-time factors (2 s at 1 kHz): {summary}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"load_average_before": load0, "load_average_after": load1, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
