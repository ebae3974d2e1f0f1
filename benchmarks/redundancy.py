"""Learned redundancy resolution on the KUKA LWR 4+ (issue 18; report Sec. 2.1, Fig. 10).

Protocol (:mod:`robots.redundancy_study`): the simulated teacher explores the three taught slabs
of the default scene (an overhead cabinet by the elbow) for ``--teach`` simulated seconds under
Cartesian impedance; the learners (static reservoir with IP, ELM, MLP) fit x → q on the
recording decimated to 50 Hz; test paths (lines, circles, random smooth paths, 3 s each) run in
the taught slabs and in the two held-out slabs between them, every held-out path at least 5 cm
from every teaching sample (the spatial split). Every method — each learner's open-loop
resolution, DLS with the default posture task (``dls``), DLS with the hand-modelled obstacle
term (``dls_explicit``) — runs through the same three loops in the Drake plant at 1 kHz.
Printed and written per method: the fractions of paths that stay collision-free (Drake's signed
distance robot–obstacle > 0 at every 10 ms sample) in the held-out and taught regions, the
smallest clearance, the open-loop and closed-loop task-space errors (mm, median and max over all
samples), and the joint-space distance to the teacher's posture. ``learned`` is the learner with
the smallest held-out open-loop error among those that kept every held-out path collision-free.

Reconfiguration: the cabinet is replaced by a wall panel where the taught elbow used to swing
(:func:`robots.redundancy_scene.reconfigured_scene`); the teacher teaches again for
``--relearn`` simulated seconds, the learners refit (``relearn_s``: decimation and fit, wall
seconds), and the relearned and the stale (first) resolutions run on held-out paths of the new
scene. Training times are printed in seconds and as a ratio to a ridge regression (scikit-learn
``Ridge``) fitted on the same data in this process, one BLAS thread.

Usage: ``python benchmarks/redundancy.py [--teach S] [--relearn S] [--heldout N] [--taught N]
[--json PATH] [--jobs N] [--scheduler ADDRESS] [--compare-serial]`` (``PROBMP_QUICK=1``: 9 s of
teaching, 2 + 1 paths). The test paths are the grid: with ``--jobs``/``--scheduler`` each path
(every method on it) is one job of :func:`probmp.parallel.run_jobs`, the Drake plant and the
clearance query built once per worker; ``--compare-serial`` also runs the default scene's paths
serially and checks the numbers are identical.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from probmp import quick_mode
from probmp.parallel import Job, add_parallel_arguments, compare_to_serial, parallel_options, run_jobs, worker_local
from robots import load
from robots.redundancy import LEARNERS
from robots.redundancy_scene import Clearance, default_scene, reconfigured_scene
from robots.redundancy_study import (METHODS, fit_learners, run_paths, split_paths, study_settings, summarize,
                                     teach_and_learn, training_set)

KEYS = ("collision_free_heldout", "collision_free_taught", "clearance_min_mm_heldout", "err_open_mm_median_heldout",
        "err_open_mm_max_heldout", "err_closed_mm_median", "err_closed_mm_max", "joint_distance_median_heldout")


SCENES = {"default": default_scene, "reconfigured": reconfigured_scene}


def world(scene_name):
    """(robot, scene, clearance query) of a named scene: built once per process (Drake does not pickle)."""
    robot = load("kuka_lwr4")
    scene = SCENES[scene_name]()
    return robot, scene, Clearance(robot, scene)


def path_job(scene_name, region, kind, P, t, models, methods):
    """One job of the grid: every method on one test path (:func:`robots.redundancy_study.run_paths`)."""
    robot, scene, clearance = worker_local(world, scene_name)
    return run_paths(robot, scene, models, t, {region: [(kind, P)]}, methods=methods, clearance=clearance)


def run_grid(scene_name, models, t, paths, methods, options, compare=False):
    """All paths × methods, as jobs; the results in :func:`run_paths`'s order (and the serial record)."""
    jobs = [Job((scene_name, region, i), (scene_name, region, kind, P, t, models, tuple(methods)))
            for region, items in paths.items() for i, (kind, P) in enumerate(items)]
    record = None
    if compare:
        per_job, record = compare_to_serial(path_job, jobs, desc=f"paths ({scene_name})", **options)
        print(f"grid of {len(jobs)} paths, serial {record['serial_s']:.1f} s, parallel {record['parallel_s']:.1f} s: "
              f"speed-up {record['speedup']:.2f}x, identical: {record['identical']}")
    else:
        per_job = run_jobs(path_job, jobs, desc=f"paths ({scene_name})", **options)
    return [r for results in per_job for r in results], record


def ridge_seconds(X, Q):
    from sklearn.linear_model import Ridge

    start = time.perf_counter()
    Ridge(alpha=1e-6).fit(X, Q)
    return time.perf_counter() - start


def table(summary, title):
    print(f"\n{title}")
    print(f"{'method':14s} {'free held':>9s} {'free taught':>11s} {'clear mm':>9s} {'open med':>9s} {'open max':>9s} "
          f"{'closed med':>10s} {'closed max':>10s} {'|q-q_T|':>8s}")
    for m, s in summary.items():
        ft = "-" if s["collision_free_taught"] is None else f"{s['collision_free_taught']:.2f}"
        fh = "-" if s["collision_free_heldout"] is None else f"{s['collision_free_heldout']:.2f}"
        print(f"{m:14s} {fh:>9s} {ft:>11s} {s['clearance_min_mm_heldout']:9.1f} {s['err_open_mm_median_heldout']:9.2f} "
              f"{s['err_open_mm_max_heldout']:9.2f} {s['err_closed_mm_median']:10.3f} {s['err_closed_mm_max']:10.3f} "
              f"{s['joint_distance_median_heldout']:8.3f}")


def best_learner(summary):
    ok = [m for m in LEARNERS if m in summary and summary[m]["collision_free_heldout"] == 1.0]
    pool = ok or [m for m in LEARNERS if m in summary]
    return min(pool, key=lambda m: summary[m]["err_open_mm_median_heldout"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--teach", type=float, default=None, help="simulated teaching seconds (default 120; quick 9)")
    parser.add_argument("--relearn", type=float, default=None, help="teaching seconds after the obstacle moved (default 45)")
    parser.add_argument("--heldout", type=int, default=None, help="held-out test paths (default 20)")
    parser.add_argument("--taught", type=int, default=None, help="taught-region test paths (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="PATH")
    add_parallel_arguments(parser)
    args = parser.parse_args(argv)
    options = parallel_options(args)
    quick = quick_mode()
    settings = study_settings(quick)
    if not quick:
        settings.teach_seconds, settings.relearn_seconds, settings.n_heldout, settings.n_taught = 120.0, 45.0, 20, 10
    for attr, val in (("teach_seconds", args.teach), ("relearn_seconds", args.relearn), ("n_heldout", args.heldout),
                      ("n_taught", args.taught)):
        if val is not None:
            setattr(settings, attr, val)
    print(f"settings: {settings}")
    robot, scene, _ = worker_local(world, "default")
    start = time.perf_counter()
    exploration, models, fit_s = teach_and_learn(robot, scene, settings.teach_seconds, settings.stride, random_state=args.seed)
    X, Q = training_set(exploration, settings.stride)
    base_s = ridge_seconds(X, Q)
    print(f"teaching: {settings.teach_seconds:.0f} s simulated in {exploration.wall_seconds:.1f} s wall, {len(exploration.t)} "
          f"samples at 1 kHz, {len(X)} for training; elbow off the teacher's point: median "
          f"{np.median(exploration.elbow_error) * 1e3:.1f} mm")
    for m in LEARNERS:
        print(f"train {m:10s} {fit_s[m]:.3f} s ({fit_s[m] / base_s:.0f}x a ridge regression on the same data)")
    t, paths = split_paths(scene, exploration, settings, random_state=args.seed + 1)
    print(f"paths: {len(paths['heldout'])} held-out (>= {settings.min_distance * 100:.0f} cm from every teaching sample), "
          f"{len(paths['taught'])} taught, {settings.path_seconds:.1f} s each")
    results, parallel = run_grid("default", models, t, paths, METHODS, options, compare=args.compare_serial)
    summary = summarize(results, METHODS)
    table(summary, "default scene (overhead cabinet)")
    best = best_learner(summary)
    print(f"learned = {best}")

    # ------------------------------------------------------------------ reconfiguration
    new_scene = worker_local(world, "reconfigured")[1]
    t_r0 = time.perf_counter()
    from robots.redundancy import explore

    new_ex = explore(robot, new_scene, duration=settings.relearn_seconds, random_state=args.seed + 10)
    start_fit = time.perf_counter()
    Xn, Qn = training_set(new_ex, settings.stride)
    prep_s = time.perf_counter() - start_fit
    new_models, new_fit_s = fit_learners(Xn, Qn, LEARNERS, random_state=args.seed)
    relearn_s = {m: prep_s + new_fit_s[m] for m in LEARNERS}  # decimation + fit of each learner
    print(f"\nreconfiguration: obstacle moved to a wall panel by the taught elbow; {settings.relearn_seconds:.0f} s of "
          f"teaching simulated in {new_ex.wall_seconds:.1f} s wall; relearning "
          + ", ".join(f"{m} {relearn_s[m]:.2f} s" for m in LEARNERS))
    settings_re = study_settings(quick)
    settings_re.n_heldout, settings_re.n_taught = max(settings.n_heldout // 2, 1), max(settings.n_taught // 2, 0)
    t2, paths2 = split_paths(new_scene, new_ex, settings_re, random_state=args.seed + 2)
    stale = {f"{best}_stale": models[best]}
    re_models = {best: new_models[best]}
    res_new = run_grid("reconfigured", re_models, t2, paths2, (best, "dls"), options)[0]
    from robots.redundancy_study import PathResult

    res_stale = [PathResult(f"{best}_stale", r.region, r.kind, r.clearance, r.err_open, r.err_closed, r.joint_distance,
                            r.execution) for r in run_grid("reconfigured", {best: stale[f"{best}_stale"]}, t2, paths2,
                                                           (best,), options)[0]]
    re_summary = summarize(res_new + res_stale)
    table(re_summary, "reconfigured scene (wall panel), relearned vs stale")
    print(f"reconfiguration wall time (teaching simulation + relearning): {time.perf_counter() - t_r0:.1f} s")

    out = {"settings": settings.__dict__, "split": "three taught slabs across y, two held-out slabs between them; "
           f"held-out paths >= {settings.min_distance} m from every teaching sample",
           "train_s": fit_s, "ridge_baseline_s": base_s, "learned_learner": best,
           "elbow_error_mm_median": float(np.median(exploration.elbow_error) * 1e3), "parallel": parallel}
    for m in METHODS:
        out[m] = dict(summary[m])
        out[m]["relearn_s"] = relearn_s.get(m)  # None for the DLS baselines: nothing to learn (dls_explicit: re-model by hand)
    out["learned"] = dict(summary[best], learner=best, relearn_s=relearn_s[best])
    out["reconfigured"] = {"relearned": re_summary[best], "stale": re_summary[f"{best}_stale"], "dls": re_summary["dls"],
                           "relearn_s": relearn_s, "teach_seconds": settings.relearn_seconds}
    print(f"\nwall time {time.perf_counter() - start:.0f} s")
    lr = out["learned"]
    print(f"summary: learned ({best}) keeps {lr['collision_free_heldout']:.0%} of held-out paths collision-free vs DLS "
          f"{summary['dls']['collision_free_heldout']:.0%}; closed-loop error median {lr['err_closed_mm_median']:.2f} mm; open "
          f"loop held-out median {lr['err_open_mm_median_heldout']:.1f} mm; relearning {relearn_s[best]:.2f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
