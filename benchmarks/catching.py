"""Catching in flight, closed loop (issue 17): success among catchable throws, failures, ablations, timing.

    python benchmarks/catching.py [--objects icub/hammer icub/racket kuka_lwr4/bottle_half]
                                  [--throws N] [--no-ablations] [--seed S] [--json PATH]
                                  [--jobs N] [--scheduler ADDRESS] [--compare-serial]

Per ``robot/object``: ``N`` throws aimed at the robot from 3 m (:func:`robots.throws.throws_toward`
into the box of :func:`robots.catch_setup.build_system`); each throw is called **catchable** when the
IK catch search reaches a demonstrated grasp along its true flight that the object comes into without
crossing the palm of a hand held still there (:func:`robots.catch_setup.ground_truth_catchable`, the
judge's ``fingers_hit`` test); the rates among the throws the IK search reaches with any grasp (the
truth before the palm condition) are printed beside (``success_rate_ik_reachable``); every throw runs through the full closed loop
(:class:`robots.catching.CatchingSystem`), and the success rate is counted among the catchable
throws, with the failure causes of the others. The ablations run on the same throws (same
sensor noise): ``ballistic`` (gravity-only flight prediction), ``ik_planner`` (the IK catch
search instead of the GMM planner), ``untimed`` (the plain DS, no timing) and ``uncoupled``
(fingers closing on a timer). Timing, one BLAS thread: per sensor frame the tracker +
prediction + planner; per control step the DS and finger update plus one damped-least-squares
IK step (:func:`robots.ik.dls_velocity`, the controller's computation) measured apart, once per
robot/object (in the job of its first throw); the real
time factor of the 1 kHz Drake simulation (simulated / wall seconds). ``--seed S`` fits the
models with ``random_state=S`` and draws the throws with ``S + 1`` (the settings were tuned on
seed 0: another seed is a held-out check).

Each throw (its ground truth, the full loop and the ablations) is one job of
:func:`probmp.parallel.run_jobs` (``--jobs``, ``--scheduler``), the system built once per worker;
the timings of a parallel run share the machine with the other workers.

``hold_rate`` (the contact-simulation check of issue 17): the fraction of the full system's
successful catches whose grasp holds 0.5 s in Drake's contact simulation
(:func:`robots.catch_hold.catch_holds`: the object a free body released at its tracked state
at the last sensor frame at least 50 ms before the fingers closed, the hand compliant on the arm's
impedance following its recorded motion; null when no throw was caught).
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from probmp import quick_mode  # noqa: E402
from probmp.parallel import Job, add_parallel_arguments, compare_to_serial, parallel_options, run_jobs, worker_local  # noqa: E402,E501
from robots.catch_hold import catch_holds  # noqa: E402
from robots.catch_setup import build_system, ground_truth_catchable  # noqa: E402
from robots.catch_settings import FAILURES  # noqa: E402
from robots.throws import throws_toward  # noqa: E402

ABLATIONS = {"ballistic": {"flight": "ballistic"}, "ik_planner": {"selection": "ik"},
             "untimed": {"timed": False}, "uncoupled": {"coupled": False}}
DEFAULT = ("icub/hammer", "icub/racket", "kuka_lwr4/bottle_half")
TIMINGS = ("sensor_frame_s", "control_step_s", "real_time_factor", "ik_step_ms")  # measured, not compared with the serial run


def _rate(ok, mask):
    n = int(mask.sum())
    return float(np.asarray(ok)[mask].mean()) if n else float("nan")


def control_step_ms(system, n=300):
    """Median ms of one DLS IK step of the controller (position + orientation) at the rest posture."""
    from robots.ik import dls_velocity

    q = system.rest.copy()
    xdot = np.array([0.1, 0.2, 0.0, 0.3, -0.2, 0.1])
    dls_velocity(system.robot, q, xdot, orientation=True)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        dls_velocity(system.robot, q, xdot, orientation=True)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def world(key, n_throws, quick, seed):
    """The catching system of ``robot/object`` and its throws (built once per worker process)."""
    robot, obj = key.split("/")
    system, (lo, hi, front) = build_system(robot, obj, quick=quick, with_ik=True, random_state=seed)
    return system, throws_toward(obj, n_throws, lo, hi, front, rate=1000.0, random_state=seed + 1)


def throw_job(key, i, n_throws, ablations, quick, seed):
    """One throw of one robot/object: its ground truth, the full loop's outcome and the ablations' (if catchable)."""
    system, throws = worker_local(world, key, n_throws, quick, seed)
    throw = throws[i]
    reachable = bool(ground_truth_catchable(system, throw, system.ik_search, into_palm=False))
    catchable = reachable and bool(ground_truth_catchable(system, throw, system.ik_search))
    o = system.run(throw, random_state=seed + 100 + i)
    abl = {name: bool(system.with_settings(**ABLATIONS[name]).run(throw, random_state=seed + 100 + i).success)
           for name in ablations} if catchable else {}
    held = catch_holds(system, o) if o.success else None
    return {"catchable": catchable, "ik_reachable": reachable, "success": bool(o.success), "cause": o.cause, "ablations": abl,
            "held": None if held is None else bool(held.held),
            "penetration": None if held is None else float(held.penetration),
            "sensor_frame_s": o.sensor_frame_s, "control_step_s": o.control_step_s,
            "real_time_factor": float(o.real_time_factor),
            "ik_step_ms": control_step_ms(system) if i == 0 else None}   # timed once per robot/object


def summarize(key, rows, n_throws, ablations):
    """The success rate among catchable throws, failures and ablations of one robot/object; its timings."""
    catchable = np.array([r["catchable"] for r in rows], dtype=bool)
    reachable = np.array([r["ik_reachable"] for r in rows], dtype=bool)
    ok = np.array([r["success"] for r in rows], dtype=bool)
    failures = {c: 0 for c in FAILURES}
    for r in rows:
        if r["catchable"] and not r["success"]:
            failures[r["cause"]] += 1
    result = {"success_rate": _rate(ok, catchable), "catchable_fraction": float(catchable.mean()),
              "n_throws": int(n_throws), "n_catchable": int(catchable.sum()),
              "caught_not_catchable": int((ok & ~catchable).sum()), "failures": failures,
              "success_rate_ik_reachable": _rate(ok, reachable), "ik_reachable_fraction": float(reachable.mean()),
              "n_ik_reachable": int(reachable.sum()),
              "ablations": {}}
    held = [r["held"] for r in rows if r["success"] and r["held"] is not None]
    result["hold_rate"] = float(np.mean(held)) if held else None
    result["n_hold_checked"] = len(held)
    result["n_fingers_in_object_at_release"] = sum(r["penetration"] > 0.005 for r in rows
                                                   if r["success"] and r["penetration"] is not None)
    print(f"{key}: {int((ok & catchable).sum())}/{int(catchable.sum())} catchable throws caught "
          f"({100 * result['success_rate']:.0f} %), catchable fraction {result['catchable_fraction']:.2f}, "
          f"failures {failures}")
    print(f"  among the throws the IK reaches with any grasp (the object into the palm or not): "
          f"{int((ok & reachable).sum())}/{int(reachable.sum())} caught ({100 * result['success_rate_ik_reachable']:.0f} %)")
    print(f"  hold 0.5 s in the contact simulation: {sum(held)}/{len(held)} successful catches "
          f"({result['n_fingers_in_object_at_release']} with the fingers more than 5 mm in the object at the release)")
    for name in ablations:
        ok_a = [r["ablations"][name] for r in rows if r["catchable"]]
        result["ablations"][name] = float(np.mean(ok_a)) if ok_a else float("nan")
        print(f"  ablation {name:10s}: {100 * result['ablations'][name]:.0f} % of the catchable throws")
    frame = np.concatenate([r["sensor_frame_s"] for r in rows if len(r["sensor_frame_s"])])
    step = np.concatenate([r["control_step_s"] for r in rows if len(r["control_step_s"])])
    timing = {"sensor_frame_ms": 1e3 * float(np.median(frame)),
              "ds_step_ms": 1e3 * float(np.median(step)),
              "ik_step_ms": float(np.median([r["ik_step_ms"] for r in rows if r["ik_step_ms"] is not None])),
              "realtime_factor": float(np.median([r["real_time_factor"] for r in rows]))}
    timing["control_step_ms"] = timing["ds_step_ms"] + timing["ik_step_ms"]
    print(f"  timing: sensor frame {timing['sensor_frame_ms']:.2f} ms, control step {timing['control_step_ms']:.3f} ms "
          f"(DS {timing['ds_step_ms']:.3f} + IK {timing['ik_step_ms']:.3f}), real-time factor {timing['realtime_factor']:.2f}")
    return result, timing


def main(argv=None):
    quick = quick_mode()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(DEFAULT))
    ap.add_argument("--throws", type=int, default=4 if quick else 100)
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    add_parallel_arguments(ap)
    args = ap.parse_args(argv)
    ablations = () if args.no_ablations else tuple(ABLATIONS)
    jobs = [Job((key, i), (key, i, args.throws, ablations, quick, args.seed))
            for key in args.objects for i in range(args.throws)]
    options = parallel_options(args)
    out, timings = {}, []
    if args.compare_serial:
        rows, record = compare_to_serial(throw_job, jobs, desc="throws", ignore=TIMINGS, **options)
        out["parallel"] = record
        print(f"grid of {len(jobs)} throws, serial {record['serial_s']:.1f} s, parallel {record['parallel_s']:.1f} s: "
              f"speed-up {record['speedup']:.2f}x with {record['n_jobs']} workers, identical: {record['identical']}")
    else:
        rows = run_jobs(throw_job, jobs, desc="throws", **options)
    for j, key in enumerate(args.objects):
        res, timing = summarize(key, rows[j * args.throws:(j + 1) * args.throws], args.throws, ablations)
        out[key] = res
        timings.append(timing)
    out["timing"] = {k: float(np.median([t[k] for t in timings])) for k in timings[0]}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    rates = ", ".join(f"{k} {100 * out[k]['success_rate']:.0f} %" for k in args.objects)
    print(f"catching: success among catchable throws {rates}; sensor frame {out['timing']['sensor_frame_ms']:.1f} ms, "
          f"control step {out['timing']['control_step_ms']:.2f} ms, real-time factor {out['timing']['realtime_factor']:.2f}")
    return out


if __name__ == "__main__":
    main()
