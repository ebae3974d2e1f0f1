"""Catching in flight, closed loop (issue 17): success among catchable throws, failures, ablations, timing.

    python benchmarks/catching.py [--objects icub/hammer icub/racket kuka_lwr4/bottle_half]
                                  [--throws N] [--no-ablations] [--seed S] [--json PATH]

Per ``robot/object``: ``N`` throws aimed at the robot from 3 m (:func:`robots.throws.throws_toward`
into the box of :func:`robots.catching.build_system`); each throw is called **catchable** when the
IK catch search reaches a demonstrated grasp along its true flight
(:func:`robots.catching.ground_truth_catchable`); every throw runs through the full closed loop
(:class:`robots.catching.CatchingSystem`), and the success rate is counted among the catchable
throws, with the failure causes of the others. The ablations run on the same throws (same
sensor noise): ``ballistic`` (gravity-only flight prediction), ``ik_planner`` (the IK catch
search instead of the GMM planner), ``untimed`` (the plain DS, no timing) and ``uncoupled``
(fingers closing on a timer). Timing, one BLAS thread: per sensor frame the tracker +
prediction + planner; per control step the DS and finger update plus one damped-least-squares
IK step (:func:`robots.ik.dls_velocity`, the controller's computation) measured apart; the real
time factor of the 1 kHz Drake simulation (simulated / wall seconds). ``--seed S`` fits the
models with ``random_state=S`` and draws the throws with ``S + 1`` (the settings were tuned on
seed 0: another seed is a held-out check).

``hold_rate`` (the contact-simulation check of issue 17) is not implemented: the JSON holds
null and the script says so.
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
from robots.throws import throws_toward  # noqa: E402
from robots.catching import FAILURES, build_system, ground_truth_catchable  # noqa: E402

ABLATIONS = {"ballistic": {"flight": "ballistic"}, "ik_planner": {"selection": "ik"},
             "untimed": {"timed": False}, "uncoupled": {"coupled": False}}
DEFAULT = ("icub/hammer", "icub/racket", "kuka_lwr4/bottle_half")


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


def run_pair(key, n_throws, ablations, quick, seed=0):
    robot, obj = key.split("/")
    system, (lo, hi, front) = build_system(robot, obj, quick=quick, with_ik=True, random_state=seed)
    throws = throws_toward(obj, n_throws, lo, hi, front, rate=1000.0, random_state=seed + 1)
    catchable = np.array([ground_truth_catchable(system, th, system.ik_search) for th in throws])
    outcomes = [system.run(th, random_state=seed + 100 + i) for i, th in enumerate(throws)]
    ok = np.array([o.success for o in outcomes])
    failures = {c: 0 for c in FAILURES}
    for o, c in zip(outcomes, catchable):
        if c and not o.success:
            failures[o.cause] += 1
    result = {"success_rate": _rate(ok, catchable), "catchable_fraction": float(catchable.mean()),
              "n_throws": int(n_throws), "n_catchable": int(catchable.sum()),
              "caught_not_catchable": int((ok & ~catchable).sum()), "failures": failures,
              "ablations": {}, "hold_rate": None}
    print(f"{key}: {int((ok & catchable).sum())}/{int(catchable.sum())} catchable throws caught "
          f"({100 * result['success_rate']:.0f} %), catchable fraction {result['catchable_fraction']:.2f}, "
          f"failures {failures}")
    for name in ablations:
        variant = system.with_settings(**ABLATIONS[name])
        sel = np.flatnonzero(catchable)
        ok_a = np.array([variant.run(throws[i], random_state=seed + 100 + i).success for i in sel], dtype=bool)
        result["ablations"][name] = float(ok_a.mean()) if len(sel) else float("nan")
        print(f"  ablation {name:10s}: {100 * result['ablations'][name]:.0f} % of the catchable throws")
    frame = np.concatenate([o.sensor_frame_s for o in outcomes if len(o.sensor_frame_s)])
    step = np.concatenate([o.control_step_s for o in outcomes if len(o.control_step_s)])
    timing = {"sensor_frame_ms": 1e3 * float(np.median(frame)),
              "ds_step_ms": 1e3 * float(np.median(step)),
              "ik_step_ms": control_step_ms(system),
              "realtime_factor": float(np.median([o.real_time_factor for o in outcomes]))}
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
    args = ap.parse_args(argv)
    out, timings = {}, []
    for key in args.objects:
        res, timing = run_pair(key, args.throws, [] if args.no_ablations else list(ABLATIONS), quick, seed=args.seed)
        out[key] = res
        timings.append(timing)
    out["timing"] = {k: float(np.median([t[k] for t in timings])) for k in timings[0]}
    print("hold_rate: not measured (the Drake contact-hold check is not implemented)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    rates = ", ".join(f"{k} {100 * v['success_rate']:.0f} %" for k, v in out.items() if k != "timing")
    print(f"catching: success among catchable throws {rates}; sensor frame {out['timing']['sensor_frame_ms']:.1f} ms, "
          f"control step {out['timing']['control_step_ms']:.2f} ms, real-time factor {out['timing']['realtime_factor']:.2f}")
    return out


if __name__ == "__main__":
    main()
