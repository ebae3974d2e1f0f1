"""Flight-prediction benchmark: learned dynamics vs ballistic baselines, EKF and prediction speed.

For each object (ball, bottle_half, bottle_empty, hammer, racket):

1. simulate ``--n-train`` training throws (120 Hz mocap, 1 mm / 0.5° noise) and fit every
   model: the learned regressors (GMR, Gaussian-process regression, SVR, LWPR, echo-state
   network — the original study's fifth method was genetic programming) and the physical
   baselines ``ballistic`` (gravity only) and ``drag`` (gravity + fitted quadratic drag);
2. simulate ``--n-test`` new throws, track each with the factor-graph EKF
   (:class:`ds.flight.FlightTracker` running the ESN model) and, from the filtered states
   at several start frames, predict 0.8 s ahead with every model;
3. report the median grasp-point position error (m) and orientation error (deg) at
   horizons 0.1 ... 0.8 s, and training and prediction times.

The settings (objects, models, regressor options, horizons, numbers of throws) are
:mod:`ds.flight.experiment`'s, shared with the figure and the notebook.

Speed: ``ekf_step_us`` is one tracker step (the ESN model's analytic linearisation, in
numba-compiled kernels, + factor-graph predict and update, gtsam backend; issue 7 asks for
<= 100 us): the median per-step time of a pass over
the test throws of the hammer, the smallest of ``--timing-passes`` passes (on a shared
machine other jobs inflate some passes); ``ekf_step_fd_us`` the same with the previous
linearisation (forward differences: one batch of 14 states through the transition),
in passes interleaved with those of ``ekf_step_us`` — the same-process baseline (given to
the tracker through its public ``linearization`` argument). ``linearize_us`` is the model's
public ``linearize`` alone (ESN, hammer states; ``linearize_fd_us`` the finite-difference
baseline).
``ekf_filter_only_us`` is the factor-graph predict + update alone (given the
linearisation), for the gtsam and the numpy backend. ``predict_ms`` is a single 0.8 s
trajectory prediction (dt = 0.025 s) with the ESN model (the best learned model of the
headline numbers) and the explicit midpoint rule used for the error tables;
``predict_ms_ab2`` the same with the cheaper Adams-Bashforth-2 rule, and
``predict_ms_batched_midpoint`` the same prediction through the batched numpy reference
(two copies of the state, so that ``rollout`` takes its batched path; baseline). Each rule's integration error at 0.5 s
against a 12x finer midpoint reference is printed. ``predict_ms_per_model`` has every
model's times. All timings are CPU time of this process (``time.process_time``); the load
average when the timings were taken is printed and stored.

Usage: ``python benchmarks/flight.py [--quick] [--json PATH] [--jobs N | --scheduler tcp://HOST:8786]
[--compare-serial]`` (one job per object through ``probmp.parallel``; the numba kernels are
compiled once before the objects fan out; timings taken beside other jobs are inflated).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from ds.flight import STATE_DIM, FlightDynamics, FlightTracker, evaluate_predictions
from ds.flight.experiment import DT, DURATION, HORIZONS, LEARNED, MODELS, OBJECT_NAMES, RATE, fit_models, n_throws
from robots.throws import OBJECTS, make_dataset
from probmp.filtering import FactorGraphEKF
from probmp import quick_mode

N_AHEAD = int(round(HORIZONS[-1] / DT))  # integration steps of the longest horizon


def _time_call(fn, repeats: int) -> float:
    """Median CPU time of ``fn()`` in seconds (see the module docstring)."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return float(np.median(times))


def run_object(name: str, models: list[str], n_train: int, n_test: int, quick: bool, seed: int, n_passes: int = 5):
    _, train = make_dataset(name, n_train, duration=DURATION, random_state=seed)
    test_throws, test_meas = make_dataset(name, n_test, duration=DURATION, random_state=seed + 1000)
    fitted, fit_s = fit_models(train, models, quick, random_state=seed)
    tracker_model = fitted["esn"] if "esn" in fitted else FlightDynamics("esn", random_state=seed).fit(train)
    ev = evaluate_predictions(fitted, tracker_model, test_throws, test_meas, HORIZONS, DT)
    starts = np.array([ev["predictions"]["ballistic"][i, 0] for i in range(len(ev["starts"]))])
    errors, orient, predict_ms = {}, {}, {}
    for m in models:
        errors[m] = {f"{h:.1f}": float(np.median(ev["position"][m][:, j])) for j, h in enumerate(HORIZONS)}
        orient[m] = {f"{h:.1f}": float(np.degrees(np.median(ev["orientation"][m][:, j]))) for j, h in enumerate(HORIZONS)}
        reps = 3 if m in ("svr", "lwpr", "gpr") else 15
        predict_ms[m] = {meth: 1e3 * _time_call(lambda: fitted[m].rollout(starts[0], DT, N_AHEAD, method=meth), reps)
                         for meth in ("midpoint", "ab2")}
    # integration error of each scheme at 0.5 s against a fine midpoint reference (ESN model)
    ref_model = fitted.get("esn", fitted["ballistic"])
    ref = ref_model.rollout(starts, DT / 12, int(round(0.5 / (DT / 12))))
    integration_error = {}
    for meth in ("midpoint", "ab2"):
        p = ref_model.rollout(starts, DT, int(round(0.5 / DT)), method=meth)
        integration_error[meth] = float(np.median(np.linalg.norm(p[:, -1, :3] - ref[:, -1, :3], axis=1)))
    step_times = ev["tracker_step_s"]
    res = {"errors": errors, "orientation_errors_deg": orient, "fit_s": fit_s, "predict_ms": predict_ms,
           "n_predictions": len(starts), "integration_error_0.5": integration_error,
           "tracker_step_us": 1e6 * float(np.median(step_times))}
    if name == "hammer" and "esn" in fitted:  # the speed measurements, with their baselines
        res["load_average"] = os.getloadavg()
        res["step_us"] = tracker_step_us(fitted["esn"], test_meas[:2], n_passes)
        res["linearize_us"] = linearize_us(fitted["esn"], starts, n_passes)
        x0 = starts[0]
        x2 = np.vstack([x0, x0])
        res["predict_speed_ms"] = {
            "midpoint": 1e3 * _time_call(lambda: fitted["esn"].rollout(x0, DT, N_AHEAD), 25),
            "ab2": 1e3 * _time_call(lambda: fitted["esn"].rollout(x0, DT, N_AHEAD, method="ab2"), 25),
            "batched_midpoint": 1e3 * _time_call(lambda: fitted["esn"].rollout(x2, DT, N_AHEAD), 25)}
    return res


def _fd_linearize(model):
    """The previous linearisation (baseline): forward differences, one batch of 14 states
    through the model's (batched) transition."""
    eye = 1e-6 * np.eye(STATE_DIM)

    def linearize(x, dt):
        y = model.transition(np.vstack([x[None], x + eye]), float(dt))
        return y[0], ((y[1:] - y[0]) / 1e-6).T
    return linearize


def linearize_us(model, states, n_passes: int = 5) -> dict:
    """Median CPU time (us) of the model's public ``linearize`` at ``states`` (n, 13) (the
    smallest median of ``n_passes`` passes), and of the finite-difference baseline."""
    fd = _fd_linearize(model)
    out = {"analytic": [], "fd": []}
    for _ in range(n_passes):
        for kind, fn in (("analytic", model.linearize), ("fd", fd)):
            times = []
            for x in states:
                start = time.process_time()
                fn(x, 1 / RATE)
                times.append(time.process_time() - start)
            out[kind].append(1e6 * float(np.median(times)))
    return out


def tracker_step_us(model, measurements, n_passes: int = 5) -> dict:
    """Median per-step CPU time (us) of FlightTracker passes over ``measurements``, with
    the analytic linearisation and, interleaved, the finite-difference baseline."""
    frames = [(m.z, m.t) for m in measurements]
    medians = {"analytic": [], "fd": []}
    for _ in range(n_passes):
        for kind in ("analytic", "fd"):
            steps = []
            for z, t in frames:
                tracker = FlightTracker(model, linearization=_fd_linearize(model) if kind == "fd" else None)
                for k in range(len(t)):
                    start = time.process_time()
                    tracker.update(z[k], t[k])
                    steps.append(time.process_time() - start)
            medians[kind].append(1e6 * float(np.median(steps)))
    return medians


def filter_only_us(backend: str, n_steps: int = 2000) -> float:
    """Factor-graph predict + update of a 13-state / 7-measurement EKF, model cost excluded."""
    rng = np.random.default_rng(0)
    F = np.eye(13) + 0.01 * rng.standard_normal((13, 13))
    x_next = np.zeros(13)

    class Linear:
        def f(self, x, dt):
            return x_next

        def jacobian(self, x, dt):
            return F

        def linearize(self, x, dt):
            return x_next, F

    ekf = FactorGraphEKF(Linear(), np.eye(13) * 0.1, np.eye(7) * 1e-4, measurement_matrix=np.eye(7, 13),
                         backend=backend).initialize(np.zeros(13), np.eye(13))
    z = 1e-3 * rng.standard_normal((n_steps, 7))
    for k in range(100):
        ekf.update(z[k], (k + 1) / RATE)
    t0 = time.process_time()
    for k in range(100, n_steps):
        ekf.update(z[k], (k + 1) / RATE)
    return 1e6 * (time.process_time() - t0) / (n_steps - 100)


#: result keys that are timings (not compared by --compare-serial)
TIMING_KEYS = {"fit_s", "predict_ms", "tracker_step_us", "load_average", "step_us", "linearize_us",
               "predict_speed_ms", "job_s"}


def object_job(name, models, n_train, n_test, quick, seed, n_passes):
    """One object of the grid (one job): :func:`run_object` and its wall time."""
    t0 = time.perf_counter()
    res = run_object(name, models, n_train, n_test, quick, seed, n_passes)
    res["job_s"] = time.perf_counter() - t0
    return res


def warm_kernels():
    """Compile (or load from numba's cache) the ESN, LWPR, linearisation and filter kernels once,
    before the objects fan out: a tiny run on 2 throws."""
    run_object("ball", ["ballistic", "esn", "lwpr"], 2, 1, True, 0, 1)


def main(argv=None) -> dict:
    from probmp.parallel import Job, add_parallel_arguments, compare_to_serial, parallel_options, run_jobs

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small datasets (CI)")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument("--objects", nargs="+", default=list(OBJECT_NAMES), choices=sorted(OBJECTS))
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--n-train", type=int, default=None)
    parser.add_argument("--n-test", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timing-passes", type=int, default=5, help="passes of the EKF step timing (smallest median reported)")
    add_parallel_arguments(parser)
    args = parser.parse_args(argv)
    quick = args.quick or quick_mode()
    n_train = args.n_train or n_throws(quick)[0]
    n_test = args.n_test or n_throws(quick)[1]
    models = list(dict.fromkeys(["ballistic"] + args.models))
    results = {"config": {"quick": quick, "n_train": n_train, "n_test": n_test, "rate_hz": RATE, "dt": DT,
                          "models": models, "horizons": [f"{h:.1f}" for h in HORIZONS],
                          "note": "states filtered by the factor-graph EKF with the ESN model; median over "
                                  "start frames every 33 ms from 0.1 s; GP = Gaussian-process regression (the original "
                                  "study's fifth method was genetic programming)"},
               "errors": {}, "orientation_errors_deg": {}, "fit_s": {}, "predict_ms_per_model": {},
               "tracker_step_us": {}, "integration_error_0.5": {}}
    speed = None
    jobs = [Job(name, (name, models, n_train, n_test, quick, args.seed, args.timing_passes)) for name in args.objects]
    options = dict(parallel_options(args), desc="flight objects", warmup=warm_kernels)
    if args.compare_serial:
        rows, record = compare_to_serial(object_job, jobs, ignore=TIMING_KEYS, **options)
        results["parallel"] = record
        print(f"serial {record['serial_s']:.1f} s, parallel {record['parallel_s']:.1f} s: speed-up "
              f"{record['speedup']:.2f}x, numbers identical: {record['identical']} (load average "
              f"{' '.join(f'{v:.2f}' for v in record['load_average_before'])} before)")
    else:
        rows = run_jobs(object_job, jobs, **options)
    results["config"].update(jobs=args.jobs, scheduler=args.scheduler)
    if args.jobs > 1 or args.scheduler:
        print(f"(objects run in parallel: {args.jobs} jobs{' on ' + args.scheduler if args.scheduler else ''}; "
              "the timings are taken beside the other jobs)")
    for name, res in zip(args.objects, rows):
        if "step_us" in res:
            speed = res
        results["errors"][name] = res["errors"]
        results["orientation_errors_deg"][name] = res["orientation_errors_deg"]
        results["fit_s"][name] = res["fit_s"]
        results["predict_ms_per_model"][name] = res["predict_ms"]
        results["tracker_step_us"][name] = res["tracker_step_us"]
        results["integration_error_0.5"][name] = res["integration_error_0.5"]
        print(f"\n== {name}  ({res['n_predictions']} predictions from filtered states, {res['job_s']:.1f} s)")
        print(f"{'model':10s} " + " ".join(f"{h:>6.1f}s" for h in HORIZONS) + "   orient@0.5  fit_s  pred0.8_ms midpoint / ab2")
        for m in models:
            e = res["errors"][m]
            print(f"{m:10s} " + " ".join(f"{e[f'{h:.1f}']:7.3f}" for h in HORIZONS)
                  + f"   {res['orientation_errors_deg'][m]['0.5']:7.1f}deg {res['fit_s'][m]:6.2f} "
                  f"{res['predict_ms'][m]['midpoint']:7.2f} / {res['predict_ms'][m]['ab2']:.2f}")
        print(f"integration error at 0.5 s (esn, dt={DT}): midpoint {1e3 * res['integration_error_0.5']['midpoint']:.1f} mm, "
              f"ab2 {1e3 * res['integration_error_0.5']['ab2']:.1f} mm")
    results["ekf_filter_only_us"] = {b: filter_only_us(b) for b in ("gtsam", "numpy")}
    learned = [m for m in models if m in LEARNED]
    if speed is not None:
        su, ps = speed["step_us"], speed["predict_speed_ms"]
        results["ekf_step_us"] = min(su["analytic"])
        results["ekf_step_fd_us"] = min(su["fd"])
        results["ekf_step_us_passes"] = su
        results["linearize_us"] = min(speed["linearize_us"]["analytic"])
        results["linearize_fd_us"] = min(speed["linearize_us"]["fd"])
        results["predict_ms"] = ps["midpoint"]
        results["predict_ms_ab2"] = ps["ab2"]
        results["predict_ms_batched_midpoint"] = ps["batched_midpoint"]
        results["predict_ms_model"] = "esn"
        results["load_average_at_timing"] = speed["load_average"]
        print(f"\nload average at the timings: {' '.join(f'{v:.2f}' for v in speed['load_average'])}")
        print(f"EKF step (ESN analytic linearisation + gtsam predict/update, hammer): {results['ekf_step_us']:.0f} us "
              f"(passes: {' '.join(f'{v:.0f}' for v in su['analytic'])}); previous finite-difference linearisation "
              f"{results['ekf_step_fd_us']:.0f} us (passes: {' '.join(f'{v:.0f}' for v in su['fd'])}) -> "
              f"{results['ekf_step_fd_us'] / results['ekf_step_us']:.2f}x")
        print(f"model.linearize alone (ESN, analytic): {results['linearize_us']:.1f} us; "
              f"finite differences {results['linearize_fd_us']:.1f} us")
        print(f"factor-graph predict+update alone: gtsam {results['ekf_filter_only_us']['gtsam']:.0f} us, "
              f"numpy {results['ekf_filter_only_us']['numpy']:.0f} us")
        print(f"0.8 s prediction (esn, dt={DT}, CPU): midpoint {ps['midpoint']:.2f} ms (the error tables' rule), "
              f"ab2 {ps['ab2']:.2f} ms; batched numpy reference midpoint {ps['batched_midpoint']:.2f} ms -> "
              f"{ps['batched_midpoint'] / ps['midpoint']:.1f}x")
    else:
        print("\n(speed timings need the hammer and the esn model)")
    ratios = {}
    for name in ("hammer", "racket"):
        if name in results["errors"] and learned:
            e = results["errors"][name]
            best = min(learned, key=lambda m: e[m]["0.5"])
            ratios[name] = (best, e["ballistic"]["0.5"] / e[best]["0.5"])
            print(f"{name}: best learned model at 0.5 s = {best} ({e[best]['0.5']:.3f} m) vs gravity-only "
                  f"{e['ballistic']['0.5']:.3f} m -> {ratios[name][1]:.1f}x")
    results["best_vs_ballistic_0.5"] = {k: {"model": v[0], "ratio": v[1]} for k, v in ratios.items()}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    summary = ", ".join(f"{k} {v[1]:.1f}x ({v[0]})" for k, v in ratios.items())
    speed_txt = (f"EKF step {results['ekf_step_us']:.0f} us (finite differences {results['ekf_step_fd_us']:.0f} us; "
                 f"filter alone {results['ekf_filter_only_us']['gtsam']:.0f} us); 0.8 s prediction "
                 f"{results['predict_ms']:.2f} ms (esn, midpoint; ab2 {results['predict_ms_ab2']:.2f} ms)"
                 if speed is not None else "no speed timings")
    print(f"SUMMARY flight: best learned vs gravity-only at 0.5 s: {summary}; {speed_txt}")
    return results


if __name__ == "__main__":
    main()
