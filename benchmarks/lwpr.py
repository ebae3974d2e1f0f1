"""LWPR on the CROSS function of Vijayakumar & Schaal, next to batch scikit-learn regressors.

y = max(exp(−10 x₁²), exp(−50 x₂²), 1.25 exp(−5 (x₁² + x₂²))) + N(0, 0.1²), 500 random
training points in [−1, 1]², presented in random order for ``--epochs`` epochs. For each
data draw (``--seeds``: training sets drawn with those seeds) it reports the normalised
MSE on the noiseless 41×41 grid (MSE / variance of the grid targets), the number of
receptive fields and the median and 90th-percentile time of one ``LWPR.partial_fit``
with one sample (measured during the last epoch); the same with the library's metric-step rule
(``guard_metric=False``); and, for context, the fit time and nMSE of batch regressors
trained on the same 500 points (Gaussian-process regression with a fitted anisotropic
RBF + white-noise kernel, and k-nearest neighbours). The summary gives the mean, median
and worst nMSE over the draws and how many are <= 0.02.

With ``--baseline REV`` (a git revision, e.g. ``97e0c2e``) the LWPR of that revision
(``probmp/regression/lwpr.py`` read with ``git show``, imported as a temporary module) is
run on the same draws in the same process, interleaved with the current one, and its
median update time and nMSE are reported beside the current ones (a revision before the
estimator protocol, whose ``LWPR(n_in, n_out)`` learns with ``update(x, y)``).

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/lwpr.py [--epochs 60] [--seeds 0 1 ...]
[--baseline 97e0c2e] [--json out.json] [--jobs N | --scheduler tcp://HOST:8786] [--compare-serial]``
(one job per draw through ``probmp.parallel``; LWPR's numba kernels are compiled once before
the draws fan out). Timings depend on the machine's load; they are
measured in one process.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from probmp.regression.lwpr import LWPR
from probmp import quick_mode

# Settings chosen by a random search over init_D, init_alpha, meta_rate, penalty, w_gen,
# init_lambda and tau_lambda (meta learning and guard_metric on; 60 epochs) on other draws
# of this task — data seeds 10–19, never the reported seeds 0–9 — taking the settings
# with the smallest worst-case nMSE over those ten draws (0.0208; mean 0.0176), rounded.
# The reference library's CROSS demos (init_D 25–50, init_alpha 250, w_gen 0.2) level off
# at nMSE ~0.022–0.05 here; stronger initial forgetting (init_lambda 0.995 instead of
# 0.999, slowly annealed) and more overlap (w_gen 0.29) are what the search found.
CROSS_PARAMS = dict(init_D=65.0, init_alpha=80.0, meta=True, meta_rate=650.0, penalty=1e-7, w_gen=0.29,
                    init_lambda=0.995, tau_lambda=0.9999, guard_metric=True)


def cross(X):
    """The CROSS function, X (n, 2) -> (n,)."""
    return np.maximum.reduce([np.exp(-10 * X[:, 0] ** 2), np.exp(-50 * X[:, 1] ** 2),
                              1.25 * np.exp(-5 * (X ** 2).sum(1))])


def cross_data(seed=0, n=500, noise=0.1):
    """Training set (n, 2), (n,) and the noiseless 41×41 test grid (1681, 2), (1681,)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 2))
    Y = cross(X) + rng.normal(0, noise, n)
    g = np.linspace(-1, 1, 41)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    return X, Y, G, cross(G)


def nmse(pred, target):
    return float(np.mean((pred - target) ** 2) / np.var(target))


def load_baseline(rev, path="probmp/regression/lwpr.py"):
    """The module ``path`` of git revision ``rev``, imported under a temporary name."""
    root = Path(__file__).resolve().parents[1]
    src = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{path}"], check=True, capture_output=True).stdout
    tmp = Path(tempfile.mkdtemp(prefix="lwpr_baseline_")) / f"lwpr_{rev}.py"
    tmp.write_bytes(src)
    spec = importlib.util.spec_from_file_location(f"lwpr_baseline_{rev}", tmp)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def run_lwpr(X, Y, G, T, epochs, seed=1, params=None, baseline=None):
    """Train on (X, Y) for ``epochs`` epochs in random order, one sample per call; with
    ``baseline`` (a module from :func:`load_baseline`) its LWPR, learning with ``update``."""
    if baseline is None:
        model = LWPR(**(params or CROSS_PARAMS))
        step = model.partial_fit
    else:
        model = baseline.LWPR(2, 1, **(params or CROSS_PARAMS))
        step = model.update
    rng = np.random.default_rng(seed)
    times = []
    for ep in range(epochs):
        order = rng.permutation(len(X))
        last = ep == epochs - 1
        for i in order:
            if last:
                t0 = time.perf_counter()
                step(X[i], Y[i:i + 1])
                times.append(time.perf_counter() - t0)
            else:
                step(X[i], Y[i:i + 1])
    t0 = time.perf_counter()
    P = model.predict(G)[:, 0]
    t_pred = time.perf_counter() - t0
    times = np.array(times) * 1e6
    return dict(model=model, nmse=nmse(P, T), n_rf=model.n_receptive_fields,
                update_us_median=float(np.median(times)), update_us_p90=float(np.percentile(times, 90)),
                predict_ms=1e3 * t_pred)


def run_sklearn(X, Y, G, T):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.neighbors import KNeighborsRegressor

    rows = []
    gp = GaussianProcessRegressor(ConstantKernel(1.0) * RBF([0.3, 0.3]) + WhiteKernel(0.01),
                                  normalize_y=True, random_state=0)
    knn = KNeighborsRegressor(n_neighbors=10, weights="distance")
    for name, est in (("sklearn GaussianProcessRegressor (batch)", gp), ("sklearn KNeighborsRegressor k=10 (batch)", knn)):
        t0 = time.perf_counter()
        est.fit(X, Y)
        t_fit = time.perf_counter() - t0
        rows.append(dict(name=name, nmse=nmse(est.predict(G), T), fit_s=t_fit,
                         fit_us_per_sample=1e6 * t_fit / len(X)))
    return rows


def run_seed(k, seed, epochs, baseline_rev=None):
    """One data draw (one job of the seed grid): the current LWPR, the library rule, the batch
    regressors and, with ``baseline_rev``, the LWPR of that revision (loaded once per process,
    run before the current one on even ``k`` and after it on odd ``k``)."""
    from probmp.parallel import worker_local

    baseline = worker_local(load_baseline, baseline_rev) if baseline_rev else None
    library_rule = dict(CROSS_PARAMS, guard_metric=False)
    X, Y, G, T = cross_data(seed)
    if baseline is not None and k % 2 == 0:  # the two versions run back to back, in alternating order
        old = run_lwpr(X, Y, G, T, epochs, baseline=baseline)
    res = run_lwpr(X, Y, G, T, epochs)
    if baseline is not None and k % 2 == 1:
        old = run_lwpr(X, Y, G, T, epochs, baseline=baseline)
    lib = run_lwpr(X, Y, G, T, epochs, params=library_rule)
    base = run_sklearn(X, Y, G, T)
    row = dict(seed=seed, lwpr={k: v for k, v in res.items() if k != "model"},
               library_rule={k: v for k, v in lib.items() if k != "model"}, sklearn=base)
    if baseline is not None:
        row["baseline"] = {k: v for k, v in old.items() if k != "model"}
    return row


def warm_kernels():
    """Compile (or load from numba's cache) LWPR's kernels once, before the draws fan out."""
    X, Y, G, T = cross_data(0, n=20)
    run_lwpr(X, Y, G[:5], T[:5], 1)


def main(argv=None):
    from probmp.parallel import Job, add_parallel_arguments, compare_to_serial, parallel_options, run_jobs

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=20 if quick_mode() else 60)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2] if quick_mode() else list(range(10)),
                        help="data seeds of the training sets")
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    parser.add_argument("--baseline", default=None, metavar="REV",
                        help="also run the LWPR of this git revision (before the estimator protocol)")
    add_parallel_arguments(parser)
    args = parser.parse_args(argv)
    if args.baseline:
        load_baseline(args.baseline)  # a bad revision fails here, before the grid
    jobs = [Job(seed, (k, seed, args.epochs, args.baseline)) for k, seed in enumerate(args.seeds)]
    options = dict(parallel_options(args), desc="LWPR draws", warmup=warm_kernels)
    if args.compare_serial:
        rows, record = compare_to_serial(run_seed, jobs, ignore={"update_us_median", "update_us_p90", "predict_ms",
                                                                  "fit_s", "fit_us_per_sample"}, **options)
    else:
        rows, record = run_jobs(run_seed, jobs, **options), None
    print(f"CROSS 2-D, 500 noisy points (sigma 0.1), {args.epochs} epochs, 41x41 noiseless grid")
    if args.jobs > 1 or args.scheduler:
        print(f"(draws run in parallel: {args.jobs} jobs{' on ' + args.scheduler if args.scheduler else ''}; "
              "the update timings are taken beside the other jobs)")
    print(f"{'seed':>4s} {'LWPR nMSE':>10s} {'#RF':>5s} {'us/update':>10s} {'p90':>7s} {'library rule':>13s} "
          f"{'GPR nMSE':>9s} {'GPR fit s':>9s} {'kNN nMSE':>9s}")
    for row in rows:
        seed, res, lib, base = row["seed"], row["lwpr"], row["library_rule"], row["sklearn"]
        print(f"{seed:4d} {res['nmse']:10.4f} {res['n_rf']:5d} {res['update_us_median']:10.1f} "
              f"{res['update_us_p90']:7.1f} {lib['nmse']:13.4f} {base[0]['nmse']:9.4f} {base[0]['fit_s']:9.2f} "
              f"{base[1]['nmse']:9.4f}")
        if "baseline" in row:
            old = row["baseline"]
            print(f"     baseline {args.baseline}: nMSE {old['nmse']:.4f} (difference "
                  f"{res['nmse'] - old['nmse']:.1e}), {old['n_rf']} RFs, {old['update_us_median']:.1f} us/update "
                  f"(p90 {old['update_us_p90']:.1f})")
    if record is not None:
        print(f"serial {record['serial_s']:.1f} s, parallel {record['parallel_s']:.1f} s: speed-up "
              f"{record['speedup']:.2f}x, numbers identical: {record['identical']} (load average "
              f"{' '.join(f'{v:.2f}' for v in record['load_average_before'])} before)")
    baseline = args.baseline
    nm = np.array([r["lwpr"]["nmse"] for r in rows])
    nm_lib = np.array([r["library_rule"]["nmse"] for r in rows])
    gp = np.array([r["sklearn"][0]["nmse"] for r in rows])
    us = float(np.median([r["lwpr"]["update_us_median"] for r in rows]))
    n_rf = int(np.median([r["lwpr"]["n_rf"] for r in rows]))
    summary = dict(nmse_mean=float(nm.mean()), nmse_median=float(np.median(nm)), nmse_max=float(nm.max()),
                   n_at_most_0_02=int((nm <= 0.02).sum()), n_seeds=len(nm), library_rule_nmse_mean=float(nm_lib.mean()),
                   library_rule_nmse_max=float(nm_lib.max()), gpr_nmse_mean=float(gp.mean()), update_us_median=us,
                   n_rf_median=n_rf)
    if baseline is not None:
        nm_old = np.array([r["baseline"]["nmse"] for r in rows])
        us_old = float(np.median([r["baseline"]["update_us_median"] for r in rows]))
        summary.update(baseline=args.baseline, baseline_update_us_median=us_old,
                       baseline_nmse_max_abs_diff=float(np.max(np.abs(nm - nm_old))))
        print(f"baseline {args.baseline}: median update {us_old:.1f} us (now {us:.1f} us, ratio now/baseline "
              f"{us / us_old:.3f}); largest nMSE difference {np.max(np.abs(nm - nm_old)):.1e}")
    print(f"LWPR nMSE over {len(nm)} draws: mean {nm.mean():.4f}, median {np.median(nm):.4f}, worst {nm.max():.4f}; "
          f"<= 0.02 in {int((nm <= 0.02).sum())}/{len(nm)}")
    print(f"library metric-step rule (guard_metric=False): mean {nm_lib.mean():.4f}, worst {nm_lib.max():.4f}")
    print(f"scikit-learn GPR (batch): mean nMSE {gp.mean():.4f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(epochs=args.epochs, params=CROSS_PARAMS, seeds=rows, summary=summary, jobs=args.jobs,
                           scheduler=args.scheduler, parallel=record), fh, indent=2)
    print(f"lwpr: nMSE mean {nm.mean():.4f} / median {np.median(nm):.4f} / worst {nm.max():.4f} over {len(nm)} draws "
          f"({int((nm <= 0.02).sum())} <= 0.02), median {n_rf} RFs, median update {us:.1f} us; GPR mean nMSE {gp.mean():.4f}")


if __name__ == "__main__":
    main()
