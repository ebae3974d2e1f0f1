"""Random-projection learners of kinesthetic teaching against their peers (issue 15).

Three mappings, each drawn afresh for every seed (training set 1000 points, test set 2000):

* ``planar3``: forward kinematics of a planar 3-link arm (links 0.5, 0.4, 0.3), joint angles
  uniform in [−π/2, π/2]³ → hand position (x, y); noiseless, the known answer;
* ``icub_right_arm``: the iCub's right arm (``robots.load("icub")``, batched numpy kinematics
  ``Robot.fk``), the 7 right-arm joints uniform within their limits (the other joints at
  home) → position of ``r_hand_dh_frame``;
* ``friedman1``: a UCI-like noisy regression set generated in code (scikit-learn's
  ``make_friedman1``, 10 inputs of which 5 matter, noise deviation 1); test RMSE against the
  noisy test targets.

Learners (ours): ``MLP`` (scikit-learn's ``MLPRegressor(hidden_layer_sizes=(100,),
max_iter=500)`` on standardised inputs), ``ELM`` (300 tanh units, GCV ridge), ``ELM+IP``
(300 logistic units, online IP of Triesch toward the exponential target of mean 0.3, η = 0.02,
3 epochs; chosen among means {0.1, 0.2, 0.3} × η {0.005, 0.02} × {3, 10} epochs on the sweep
of planar3 data drawn with seed 12, not the benchmark's, and confirmed on seeds 13 and 14: the
sweep's spread 0.38–0.42× the plain ELM's there, against 0.49–0.58× with mean 0.2,
η = 0.005), ``ELM+BIP`` (300 logistic
units, batch IP after Neumann & Steil), ``static RC`` (300 tanh units, spectral radius 0.9,
density 0.1, input clamped 10 steps, GCV ridge), ``static RC+IP`` (the same with logistic
units and Triesch's online IP toward the exponential target of mean 0.2, η = 0.005, 3 passes,
one step of the rule per input on the settled state: the outputs the readout sees. Batch IP
here fits every unit's threshold to the same quantile of its input — for the ELM all
hyperplanes then share one offset from the data's centre (``ELM+BIP``'s best RMSE is 17× the
plain ELM's) — and with tanh units the Gaussian target of deviation 0.3 puts every unit in
its near-linear range: the sweep's spread was 1.5× the plain ELM's). The ridge of ours is in units of the
hidden features' mean variance (:func:`probmp.regression.readout.centered_ridge`,
``relative=True``). Peers, where installed (inputs standardised as for ours, otherwise their defaults):
``hpelm`` (``ELM`` with 300 tanh neurons; it has no seed: numpy's global seed is set),
``pyrcn`` (``ELMRegressor`` with 300 tanh units, and with ``BatchIntrinsicPlasticity``),
``reservoirpy`` (``Reservoir`` and ``IPReservoir``, 300 units, spectral radius 0.9, each input
clamped for 10 steps, the final state read out by its ``Ridge`` with ridge 1e-6). A peer that
fails to import or raises is recorded with its error.

For every learner: test RMSE mean ± std over the seeds, fit time (median over seeds) and the
time to predict 10⁴ points (seed 0). Then

* the **ELM fit timing**: fit on 10⁴ samples (planar3 inputs) with 300 hidden units, our ELM
  (a given ridge, and the GCV ridge) against the peer ELMs, interleaved, best of 5 each;
  ``elm_fit_speedup`` = fastest peer ELM's time / our ELM's time with a given ridge — the
  like-for-like comparison: the peers fit their readout once with a fixed penalty (hpelm's
  ``norm`` = 50 machine epsilons, pyrcn's ``alpha`` = 1e-5) and choose none; our default,
  the penalty chosen by GCV (one more eigendecomposition of the 300 × 300 Gram matrix), is
  ``elm_fit_speedup_gcv`` beside it. Both in process CPU time (one BLAS thread: one core's
  work, little disturbed by other processes on a shared machine; the wall-clock ratio is
  printed beside); and our ELM's fit on 8000 × 300 (target ≤ 0.1 s on one core, judged on
  CPU time, wall clock and the load average printed beside);
* the **sensitivity sweep** on planar3 (500 training, 1000 test points, seed 0): hidden size
  {50, 200, 1000} × ridge {1e-8, 1e-4, 1} × input scaling {0.1, 1, 5} (27 settings; quick mode:
  hidden {50, 200}); ``sweep_spread`` = standard deviation of the test RMSE over the sweep, with
  its minimum, maximum and range beside it;
* **IP moments**: the hidden outputs' mean and variance on the training inputs after IP
  against the target's.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/learners.py [--seeds 0 1 ...] [--json PATH]``
(quick mode, ``PROBMP_QUICK=1``: 3 seeds, a smaller sweep). Timings depend on the machine's
load; the ratios are measured in one process.
"""

from __future__ import annotations

import argparse
import json
import time
import traceback
import warnings

import numpy as np

from probmp import quick_mode
from probmp.regression.elm import ELM
from probmp.regression.plasticity import target_moments
from probmp.regression.static_reservoir import StaticReservoir

N_TRAIN, N_TEST, N_HIDDEN, N_STEPS = 1000, 2000, 300, 10


# ------------------------------------------------------------------ mappings
def planar3(n, rng):
    Q = rng.uniform(-np.pi / 2, np.pi / 2, (n, 3))
    a = np.cumsum(Q, axis=1)
    L = np.array([0.5, 0.4, 0.3])
    return Q, np.c_[(np.cos(a) * L).sum(1), (np.sin(a) * L).sum(1)]


_ICUB = {}


def icub_right_arm(n, rng):
    if not _ICUB:
        import robots

        robot = robots.load("icub")
        idx = [i for i, name in enumerate(robot.joint_names) if name.startswith("r_")]
        _ICUB.update(robot=robot, idx=idx)
    robot, idx = _ICUB["robot"], _ICUB["idx"]
    Q = np.tile(np.asarray(robot.home, dtype=float), (n, 1))
    Q[:, idx] = rng.uniform(np.asarray(robot.lower)[idx], np.asarray(robot.upper)[idx], (n, len(idx)))
    return Q[:, idx], robot.fk(Q)[:, :3, 3]


def friedman1(n, rng):
    from sklearn.datasets import make_friedman1

    X, y = make_friedman1(n, n_features=10, noise=1.0, random_state=int(rng.integers(2 ** 31)))
    return X, y[:, None]


MAPPINGS = {"planar3": planar3, "icub_right_arm": icub_right_arm, "friedman1": friedman1}


# ------------------------------------------------------------------ learners
class Standardised:
    """A peer model on standardised inputs (the same preprocessing as ours)."""

    def __init__(self, fit, predict):
        self._fit, self._predict = fit, predict

    def fit(self, X, Y):
        self.mu, self.sd = X.mean(0), np.where(X.std(0) > 0, X.std(0), 1.0)
        self.model = self._fit((X - self.mu) / self.sd, Y)
        return self

    def predict(self, X):
        return np.asarray(self._predict(self.model, (X - self.mu) / self.sd)).reshape(len(X), -1)


def mlp(seed):
    from sklearn.neural_network import MLPRegressor

    def fit(U, Y):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return MLPRegressor(hidden_layer_sizes=(100,), max_iter=500, random_state=seed).fit(U, Y if Y.shape[1] > 1 else Y[:, 0])
    return Standardised(fit, lambda m, U: m.predict(U))


OURS = {
    "MLP": mlp,
    "ELM": lambda seed, **kw: ELM(N_HIDDEN, random_state=seed, **kw),
    "ELM+IP": lambda seed, **kw: ELM(N_HIDDEN, activation="logistic", ip="online", ip_mean=0.3, ip_learning_rate=0.02,
                                     ip_epochs=3, random_state=seed, **kw),
    "ELM+BIP": lambda seed, **kw: ELM(N_HIDDEN, activation="logistic", ip="batch", random_state=seed, **kw),
    "static RC": lambda seed, **kw: StaticReservoir(N_HIDDEN, n_steps=N_STEPS, random_state=seed, **kw),
    "static RC+IP": lambda seed, **kw: StaticReservoir(N_HIDDEN, n_steps=N_STEPS, activation="logistic", ip="online",
                                                       ip_learning_rate=0.005, ip_epochs=3, random_state=seed, **kw),
}


def hpelm_elm(seed, n_hidden=N_HIDDEN):
    import hpelm

    def fit(U, Y):
        np.random.seed(seed)
        m = hpelm.ELM(U.shape[1], Y.shape[1])
        m.add_neurons(n_hidden, "tanh")
        m.train(U, Y)
        return m
    return Standardised(fit, lambda m, U: m.predict(U))


def pyrcn_elm(seed, bip=False, n_hidden=N_HIDDEN):
    from pyrcn.base.blocks import BatchIntrinsicPlasticity, InputToNode
    from pyrcn.extreme_learning_machine import ELMRegressor

    def fit(U, Y):
        node = (BatchIntrinsicPlasticity(hidden_layer_size=n_hidden, input_activation="tanh", random_state=seed) if bip
                else InputToNode(hidden_layer_size=n_hidden, input_activation="tanh", random_state=seed))
        return ELMRegressor(input_to_node=node).fit(U, Y)
    return Standardised(fit, lambda m, U: m.predict(U))


def reservoirpy_rc(seed, ip=False):
    from reservoirpy.nodes import IPReservoir, Reservoir, Ridge


    def clamp(U):
        return np.repeat(U[:, None, :], N_STEPS, axis=1)

    def states(res, U):
        return np.asarray(res.run(clamp(U)))[:, -1, :]

    def fit(U, Y):
        if ip:
            res = IPReservoir(N_HIDDEN, sr=0.9, seed=seed)
            res.fit(clamp(U))
        else:
            res = Reservoir(N_HIDDEN, sr=0.9, seed=seed)
        readout = Ridge(ridge=1e-6).fit(states(res, U), Y)
        return res, readout
    return Standardised(fit, lambda m, U: m[1].run(states(m[0], U)))


PEERS = {
    "hpelm": lambda seed: hpelm_elm(seed),
    "pyrcn ELM": lambda seed: pyrcn_elm(seed),
    "pyrcn ELM+BIP": lambda seed: pyrcn_elm(seed, bip=True),
    "reservoirpy Reservoir": lambda seed: reservoirpy_rc(seed),
    "reservoirpy IPReservoir": lambda seed: reservoirpy_rc(seed, ip=True),
}
PACKAGE = {"hpelm": "hpelm", "pyrcn ELM": "pyrcn", "pyrcn ELM+BIP": "pyrcn", "reservoirpy Reservoir": "reservoirpy",
           "reservoirpy IPReservoir": "reservoirpy"}


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a).reshape(b.shape) - b) ** 2)))


def timed(f):
    t = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t


def timed_cpu(f):
    """``(wall, cpu)`` seconds of ``f()``: the process's CPU time is one core's work when BLAS
    runs one thread, and on a shared machine it is far less disturbed by other processes than
    the wall clock."""
    t, c = time.perf_counter(), time.process_time()
    f()
    return time.perf_counter() - t, time.process_time() - c


# ---------------------------------------------------------------- the study
def compare(seeds):
    results = {}
    for mname, draw in MAPPINGS.items():
        rows = {}
        for lname, make in list(OURS.items()) + list(PEERS.items()):
            rec = {"rmse": [], "fit_s": [], "error": None}
            for seed in seeds:
                rng = np.random.default_rng(1000 + seed)
                X, Y = draw(N_TRAIN, rng)
                Xt, Yt = draw(N_TEST, rng)
                try:
                    model, t_fit = timed(lambda: make(seed).fit(X, Y))
                    rec["rmse"].append(rmse(model.predict(Xt), Yt))
                    rec["fit_s"].append(t_fit)
                    if seed == seeds[0]:
                        Xp, _ = draw(10_000, np.random.default_rng(7))
                        rec["predict_s_1e4"] = timed(lambda: model.predict(Xp))[1]
                except Exception as exc:  # a peer's failure is a result
                    rec["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
                    rec["traceback_tail"] = traceback.format_exc().splitlines()[-3:]
                    break
            key = lname if lname in OURS else f"{PACKAGE[lname]}:{lname}"
            if rec["rmse"] and rec["error"] is None:
                rows[key] = {"rmse_mean": float(np.mean(rec["rmse"])), "rmse_std": float(np.std(rec["rmse"])),
                             "fit_s": float(np.median(rec["fit_s"])), "predict_s_1e4": rec["predict_s_1e4"],
                             "rmse_per_seed": rec["rmse"]}
                r = rows[key]
                print(f"  {mname:15s} {key:38s} RMSE {r['rmse_mean']:.3e} ± {r['rmse_std']:.1e}  "
                      f"fit {r['fit_s']:.3f} s  predict(1e4) {r['predict_s_1e4']:.3f} s", flush=True)
            else:
                rows[key] = {"error": rec["error"], "traceback_tail": rec.get("traceback_tail")}
                print(f"  {mname:15s} {key:38s} FAILED: {rec['error']}", flush=True)
        results[mname] = rows
    return results


def fit_timing():
    rng = np.random.default_rng(3)
    X, Y = planar3(10_000, rng)
    candidates = {"ours ELM (GCV ridge)": lambda: ELM(N_HIDDEN, random_state=0),
                  "ours ELM (ridge 1e-6)": lambda: ELM(N_HIDDEN, ridge=1e-6, random_state=0),
                  "hpelm": lambda: hpelm_elm(0), "pyrcn ELM": lambda: pyrcn_elm(0)}
    best = {k: np.inf for k in candidates}
    best_cpu = {k: np.inf for k in candidates}
    errors = {}
    for _ in range(5):
        for k, make in candidates.items():
            if k in errors:
                continue
            try:
                wall, cpu = timed_cpu(lambda: make().fit(X, Y))
                best[k], best_cpu[k] = min(best[k], wall), min(best_cpu[k], cpu)
            except Exception as exc:
                errors[k] = f"{type(exc).__name__}: {exc}"[:300]
    X8, Y8 = X[:8000], Y[:8000]
    t8, t8_cpu = {}, {}
    for k, kw in (("gcv", {}), ("ridge_1e-6", {"ridge": 1e-6})):
        runs = [timed_cpu(lambda: ELM(N_HIDDEN, random_state=0, **kw).fit(X8, Y8)) for _ in range(7)]
        t8[k], t8_cpu[k] = min(r[0] for r in runs), min(r[1] for r in runs)
    fin = lambda d: {k: (v if np.isfinite(v) else None) for k, v in d.items()}
    peer_keys = [k for k in ("hpelm", "pyrcn ELM") if np.isfinite(best[k])]
    out = {"fit_s_1e4x300": fin(best), "fit_cpu_s_1e4x300": fin(best_cpu), "errors": errors,
           "fit_s_8000x300": t8, "fit_cpu_s_8000x300": t8_cpu, "uptime": _uptime(),
           "speedup_clock": "process CPU time (one BLAS thread), best of 5 interleaved; wall-clock ratios beside"}
    if peer_keys:
        fastest = min(best_cpu[k] for k in peer_keys)
        out["elm_fit_speedup"] = float(fastest / best_cpu["ours ELM (ridge 1e-6)"])
        out["elm_fit_speedup_gcv"] = float(fastest / best_cpu["ours ELM (GCV ridge)"])
        out["elm_fit_speedup_wall"] = float(min(best[k] for k in peer_keys) / best["ours ELM (ridge 1e-6)"])
        out["fastest_peer_elm"] = min(peer_keys, key=lambda k: best_cpu[k])
    else:
        out["elm_fit_speedup"] = out["elm_fit_speedup_gcv"] = out["elm_fit_speedup_wall"] = None
    for k, v in best.items():
        print(f"  fit 1e4 x 300: {k:24s} wall {v:.3f} s, CPU {best_cpu[k]:.3f} s" if np.isfinite(v)
              else f"  fit 1e4 x 300: {k:24s} FAILED {errors.get(k)}")
    print(f"  elm_fit_speedup (fastest peer / ours, given ridge, CPU time) = {out['elm_fit_speedup']}  (GCV ridge: "
          f"{out['elm_fit_speedup_gcv']}; wall clock, given ridge: {out['elm_fit_speedup_wall']})  [{out['uptime']}]")
    print(f"  fit 8000 x 300: GCV CPU {t8_cpu['gcv']:.3f} s (wall {t8['gcv']:.3f} s), given ridge CPU "
          f"{t8_cpu['ridge_1e-6']:.3f} s (wall {t8['ridge_1e-6']:.3f} s) (target <= 0.1 s)")
    return out


def _uptime():
    try:
        with open("/proc/loadavg") as fh:
            return "load average " + " ".join(fh.read().split()[:3])
    except OSError:
        return "load average unknown"


def sweep(hidden):
    rng = np.random.default_rng(11)
    X, Y = planar3(500, rng)
    Xt, Yt = planar3(1000, rng)
    grid = [(h, r, s) for h in hidden for r in (1e-8, 1e-4, 1.0) for s in (0.1, 1.0, 5.0)]
    out = {}
    for name in ("ELM", "ELM+IP", "ELM+BIP", "static RC", "static RC+IP"):
        errs = []
        for h, r, s in grid:
            model = OURS[name](0, ridge=r, input_scaling=s).set_params(n_hidden=h)
            errs.append(rmse(model.fit(X, Y).predict(Xt), Yt))
        errs = np.array(errs)
        out[name] = {"spread_std": float(errs.std()), "min": float(errs.min()), "max": float(errs.max()),
                     "range": float(errs.max() - errs.min()), "rmse": errs.tolist()}
        print(f"  sweep {name:13s} spread(std) {errs.std():.3e}  best {errs.min():.3e}  worst {errs.max():.3e}", flush=True)
    return out, grid


def ip_moments():
    X, Y = planar3(N_TRAIN, np.random.default_rng(5))
    out = {}
    for name in ("ELM+IP", "ELM+BIP", "static RC+IP"):
        m = OURS[name](0).fit(X, Y)
        H = m.transform(X)
        mean, var = target_moments(m.activation, m.ip_mean, m.ip_std)
        out[name] = {"hidden_mean": float(H.mean()), "hidden_var": float(H.var()), "target_mean": mean,
                     "target_var": var, "mean_rel_err": abs(H.mean() - mean) / np.sqrt(var),
                     "var_rel_err": abs(H.var() - var) / var}
        print(f"  IP {name:13s} hidden mean {H.mean():.4f} (target {mean:.4f}), var {H.var():.5f} (target {var:.5f}): "
              f"|Δmean|/σ {out[name]['mean_rel_err']:.3f}, |Δvar|/var {out[name]['var_rel_err']:.3f}")
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2] if quick_mode() else list(range(10)))
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args()
    print(f"mappings ({len(args.seeds)} seeds, {N_TRAIN} training / {N_TEST} test points):")
    mappings = compare(args.seeds)
    print("ELM fit timing:")
    timing = fit_timing()
    hidden = (50, 200) if quick_mode() else (50, 200, 1000)
    print(f"sensitivity sweep (hidden {hidden} x ridge (1e-8, 1e-4, 1) x input scaling (0.1, 1, 5)):")
    sweep_out, grid = sweep(hidden)
    print("IP moments on the training inputs:")
    moments = ip_moments()

    print("must show:")
    ours = [k for k in OURS]
    for mname, rows in mappings.items():
        best_ours = min((rows[k]["rmse_mean"], k) for k in ours if "rmse_mean" in rows[k])
        peer_rows = [(v["rmse_mean"], k) for k, v in rows.items() if k not in OURS and "rmse_mean" in v]
        if peer_rows:
            best_peer = min(peer_rows)
            print(f"  {mname}: our best {best_ours[1]} {best_ours[0]:.3e} vs best peer {best_peer[1]} {best_peer[0]:.3e}: "
                  f"{'met' if best_ours[0] <= best_peer[0] else 'MISSED'}")
    base = sweep_out["ELM"]
    for name in ("ELM+IP", "ELM+BIP", "static RC+IP"):
        s = sweep_out[name]
        ok = s["spread_std"] <= 0.5 * base["spread_std"] and s["min"] <= base["min"]
        print(f"  sweep {name}: spread {s['spread_std']:.3e} vs ELM {base['spread_std']:.3e} (ratio "
              f"{s['spread_std'] / base['spread_std']:.2f}, need <= 0.5), best {s['min']:.3e} vs {base['min']:.3e}: "
              f"{'met' if ok else 'MISSED'}")
    sp = timing["elm_fit_speedup"]
    spg = timing["elm_fit_speedup_gcv"]
    print(f"  ELM fit speedup vs fastest peer ELM ({timing.get('fastest_peer_elm')}), 1e4 x 300: {sp} (need >= 2): "
          f"{'met' if sp and sp >= 2 else 'MISSED'} with a given ridge (like for like: the peers fit a fixed penalty "
          f"once); with our default GCV choice of the ridge {spg}: {'met' if spg and spg >= 2 else 'MISSED'}")
    t8, t8w = timing["fit_cpu_s_8000x300"], timing["fit_s_8000x300"]
    print(f"  fit 8000 x 300 (one core, CPU time): {t8['gcv']:.3f} s (GCV), {t8['ridge_1e-6']:.3f} s (given ridge), "
          f"need <= 0.1 s: {'met' if t8['ridge_1e-6'] <= 0.1 else 'MISSED'} (given ridge), "
          f"{'met' if t8['gcv'] <= 0.1 else 'MISSED'} (GCV); wall clock {t8w['gcv']:.3f} / {t8w['ridge_1e-6']:.3f} s "
          f"at {timing['uptime']}")
    for name, m in moments.items():
        print(f"  IP moments {name}: {'met' if m['mean_rel_err'] <= 0.1 and m['var_rel_err'] <= 0.1 else 'MISSED'}")

    if args.json:
        out = {"mappings": mappings, "sweep_spread": {k: v["spread_std"] for k, v in sweep_out.items()},
               "sweep": {"grid": [list(g) for g in grid], "learners": sweep_out,
                         "spread": "standard deviation of the test RMSE over the grid (RMSE units)"},
               "elm_fit_speedup": timing["elm_fit_speedup"], "elm_fit_speedup_gcv": timing["elm_fit_speedup_gcv"],
               "timing": timing, "ip_moments": moments,
               "seeds": args.seeds}
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
