"""Write the previous-layout ("v1") model files of tests/data/v1/ — a record, not library code.

This script ran ONCE on commit 84c22ba (the last commit before the restructuring of issue 11,
model-file format 1, LWPR stored as packed kernel rows, the ESN and LWPR under ``ds.``):

    git -C <repo> worktree add /tmp/v1src 84c22ba
    PYTHONPATH=/tmp/v1src OPENBLAS_NUM_THREADS=1 python tests/data/v1/make_v1_files.py

It CANNOT be rerun on newer code: it calls the API of that commit (``LWPR(n_in, n_out)``,
``LWPR.update``, ``IncrementalDS.add_correction``, ``FlightDynamics.predict_trajectory``,
``PlanningMovementPrimitive.get_params`` as the θ vector, ...), and the point of the files is
that they were written by the old code. tests/test_model_files.py loads them with the current
code and compares its predictions with the ones stored here.

For every class registered with ``probmp.io`` at 84c22ba it fits a small instance with fixed
seeds and writes

* ``<name>.npz``: the model, saved with ``probmp.io.save`` (format 1);
* ``<name>_expected.npz``: plain arrays (no pickle): the query points ``query/<q>`` and the
  outputs ``out/<call>/<k>`` of the old model's methods at them;
* ``manifest.json``: per file the class, and per call the old method, its arguments (query
  names or JSON literals) and the names of its outputs.

The expected outputs are computed on the model *loaded back* from its file by the old code,
and checked to equal those of the freshly fitted model, so they are what a user of the old
code got from the file. FlightDynamics with the GPR or SVR regressor could not be saved by
the old code (TypeError), so there are no v1 files for them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import probmp
from probmp import io

HERE = Path(__file__).resolve().parent
try:  # the old layout: the learners still lived in ds
    from ds.lwpr import LWPR
    from ds.reservoir import EchoStateNetwork
except ImportError:  # pragma: no cover - only the old code can write these files
    sys.exit("make_v1_files.py runs on commit 84c22ba only (ds.lwpr / ds.reservoir not found)")

from ds.flight import FlightDynamics
from ds.incremental import GMRDynamics, IncrementalDS
from ds.seds import SEDS
from ds.throws import make_dataset
from probmp.dmp import DMP
from probmp.dynamics import LinearGaussianDynamics, LocallyLinearDynamics
from probmp.gmm import GaussianMixture
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask


# ------------------------------------------------------------------ data
def _pendulum(seed, N):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-1, 4, N), rng.uniform(-5, 5, N)])
    U = rng.uniform(-8, 8, (N, 1))
    dt = 0.05
    om = X[:, 1] + dt * (-9.81 * np.sin(X[:, 0]) - 0.2 * X[:, 1] + U[:, 0])
    Xn = np.column_stack([X[:, 0] + dt * om, om]) + 1e-3 * rng.standard_normal((N, 2))
    return X, U, Xn


def _linear(seed, N=300, n=3, m=2):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    a = rng.standard_normal(n)
    X = rng.standard_normal((N, n))
    U = rng.standard_normal((N, m))
    Xn = X @ A.T + U @ B.T + a + 0.05 * rng.standard_normal((N, n))
    return X, U, Xn


def _seds_demos(d=2, n_demos=3, n_steps=60, seed=4):
    rng = np.random.default_rng(seed)
    target = rng.normal(size=d)
    B = rng.normal(size=(d, d))
    rot = 2.0 * (B - B.T)
    X, V = [], []
    for start in rng.normal(size=(n_demos, d)) * 3:
        x = (target + start)[None]
        xs, vs = [], []
        for _ in range(n_steps):
            e = x - target
            v = -(e + 0.3 * e ** 3 / (1 + e ** 2)) @ (np.eye(d) + 0.2 * rot).T
            xs.append(x[0])
            vs.append(v[0])
            x = x + 0.05 * v
        xs.append(target.copy())
        vs.append(np.zeros(d))
        X.append(np.array(xs))
        V.append(np.array(vs))
    return X, V


def _bezier_demos(seed=0, n=4, T=80):
    rng = np.random.default_rng(seed)
    X, V = [], []
    t = np.linspace(0, 1, T)[:, None]
    for _ in range(n):
        start = np.array([-1.0, 0.6]) + rng.normal(0, 0.08, 2)
        via = np.array([-0.3, 0.9]) + rng.normal(0, 0.05, 2)
        path = (1 - t) ** 2 * start + 2 * (1 - t) * t * via
        X.append(path)
        V.append(np.gradient(path, t[:, 0], axis=0) / 2.0)
    return X, V


def _lwpr_stream(n_in, n_out, n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, n_in))
    Y = np.sin(2.0 * X @ np.linspace(1.0, -0.5, n_in))[:, None] + 0.3 * X[:, :1] * np.arange(1, n_out + 1)
    return X, Y + rng.normal(0, 0.05, Y.shape)


def _flight_states(seed, n):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([rng.uniform(-1, 1, (n, 3)), q, rng.uniform(-3, 3, (n, 3)),
                           rng.uniform(-8, 8, (n, 3))], axis=1)


_THROWS = None


def _throws():
    global _THROWS
    if _THROWS is None:
        _THROWS = make_dataset("hammer", 4, duration=0.9, random_state=0)[1]
    return _THROWS


def _point_mass():
    return ViaPointTask(start=[0.0, 0.0], goal=[1.0, 0.0], via_position=[0.5, 0.2], noise_std=0.5,
                        dt=0.01, duration=0.5).true_dynamics()


# ----------------------------------------------------------------- cases
# name -> (build() -> (model, queries), calls); a call is
# (key, method, args, kwargs, returns) with args/kwargs values "@q" naming query q, and
# returns: "array", "tuple:<n>" (n arrays), "plan" (states, controls), "policy" (gains, offsets)
# or "float".
def _gmm():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(loc=c, size=(60, 3)) for c in (0.0, 4.0)])
    q = np.random.default_rng(1).normal(size=(20, 3)) * 2 + 2
    return GaussianMixture(2, random_state=0).fit(X), {"X": q, "X2": q[:, :2]}


def _lgd():
    X, U, Xn = _linear(2)
    return LinearGaussianDynamics().fit(X, U, Xn), {"X": X[:15] + 0.1, "U": U[:15] - 0.1}


def _lld():
    X, U, Xn = _pendulum(0, 400)
    return LocallyLinearDynamics(n_components=3, random_state=0).fit(X, U, Xn), {"X": X[:15] + 0.05, "U": U[:15]}


def _dmp():
    t = np.linspace(0, 1, 51)
    demo = np.c_[t ** 2, np.sin(t)]
    model = DMP(2, smooth_scaling=True, integrator="rk4", dt=0.02, n_weights_per_dim=7).fit(demo, t)
    return model, {"t": np.linspace(0, 1.2, 13), "goal": np.array([1.0, 2.0])}


def _dmp_euler():
    t = np.linspace(0, 1, 101)
    demo = (np.sin(np.pi * t / 2) + 0.3 * np.sin(3 * np.pi * t))[:, None]
    return DMP(1, n_weights_per_dim=15).fit(demo, t), {"t": np.linspace(0, 1, 11), "goal": np.array([2.0])}


def _pmp_linear():
    vias = [ViaPoint(0.1, [0.5, 0.2], 1e4, indices=[0, 1]),
            ViaPoint(0.2, [1.0, 0.0, 0.0, 0.0], [1e4, 1e4, 1e2, 1e2])]
    pmp = PlanningMovementPrimitive(_point_mass(), vias, control_cost=1e-4, dt=0.01, horizon=20,
                                    state_cost=np.diag([0, 0, 1e-3, 1e-3]), control_limits=50.0)
    return pmp, {"x0": np.zeros(4), "x1": np.array([0.1, -0.2, 0.3, 0.0])}


def _pmp_pendulum():
    X, U, Xn = _pendulum(0, 600)
    model = LocallyLinearDynamics(n_components=3, random_state=0).fit(X, U, Xn)
    pmp = PlanningMovementPrimitive(model, [ViaPoint(1.0, [np.pi, 0.0], 100.0)], control_cost=0.01,
                                    dt=0.05, horizon=20)
    return pmp, {"x0": np.zeros(2)}


def _policy():
    pmp, q = _pmp_linear()
    pol = pmp.policy(np.zeros(4))
    X = np.random.default_rng(0).standard_normal((5, 4))
    return pol, {"X": X, "x": X[0]}


def _seds():
    X, V = _seds_demos()
    model = SEDS(n_components=2, random_state=0, max_iter=30).fit(X, V)
    Q = np.concatenate(X)[::6]
    return model, {"X": Q, "x0": Q[:4], "x": Q[0]}


def _gmr_dynamics():
    X, V = _bezier_demos()
    Q = np.random.default_rng(5).uniform(-1.2, 0.4, (30, 2))
    return GMRDynamics(n_components=3, random_state=0).fit(X, V), {"X": Q, "x0": Q[:3]}


def _incremental():
    X, V = _bezier_demos()
    base = GMRDynamics(n_components=3, random_state=0).fit(X, V)
    rng = np.random.default_rng(7)
    model = IncrementalDS(base, kappa_xi=0.2, tau=4.0,
                          lwpr_params={"init_D": 50.0, "norm_in": np.array([1.0, 2.0])})
    Xc = rng.uniform(-1, 0.2, (120, 2))
    model.add_correction(Xc, rng.normal(size=(120, 2)), "plate")
    model.add_correction(Xc[:40], rng.normal(size=(40, 2)), "bucket")
    G = rng.uniform(-1.2, 0.4, (40, 2))
    return model, {"X": G, "x0": G[:3], "Xc": rng.uniform(-1, 0.2, (20, 2)), "Vc": rng.normal(size=(20, 2))}


def _esn(mode):
    def build():
        rng = np.random.default_rng(1)
        X = rng.standard_normal((50, 2))
        y = np.tanh(X)
        model = EchoStateNetwork(n_reservoir=30, mode=mode, random_state=2).fit(X, y)
        return model, {"X": X, "Xq": np.random.default_rng(3).standard_normal((12, 2))}
    return build


def _lwpr(n_in, n_out, kw, seed):
    def build():
        X, Y = _lwpr_stream(n_in, n_out, 260, seed)
        model = LWPR(n_in, n_out, **kw).update_batch(X[:200], Y[:200])
        G = np.random.default_rng(seed + 1).uniform(-1.1, 1.1, (40, n_in))
        return model, {"X": G, "Xc": X[200:], "Yc": Y[200:]}
    return build


def _flight(regressor, options):
    def build():
        model = FlightDynamics(regressor, options, max_samples=300, random_state=0).fit(_throws())
        x = _flight_states(6, 4)
        return model, {"X": x, "x": x[0], "dt": np.array(1.0 / 120)}
    return build


LWPR_CASES = {
    "lwpr": (2, 1, dict(init_D=100.0, init_alpha=250.0, w_gen=0.2, meta=True, penalty=1e-8), 13),
    "lwpr_full_metric": (3, 1, dict(init_D=2.0, diag_only=False, meta=True), 14),
    "lwpr_bisquare_2out": (2, 2, dict(init_D=5.0, w_gen=0.5, w_prune=0.6, kernel="bisquare",
                                      norm_in=np.array([2.0, 0.5]), norm_out=np.array([3.0, 0.2])), 15),
}

_LWPR_CALLS = [
    ("predict", "predict", ["@X"], {}, "array"),
    ("predict_std", "predict", ["@X"], {"return_std": True, "return_max_activation": True}, "tuple:3"),
    # continued learning of the loaded model: update row by row, then predict
    ("update_then_predict", "update", ["@Xc", "@Yc", "@X"], {}, "array"),
]

_FLIGHT_CALLS = [
    ("trajectory", "predict_trajectory", ["@X", 0.4], {}, "tuple:2"),
    ("trajectory_ab2", "predict_trajectory", ["@X", 0.4], {"method": "ab2"}, "tuple:2"),
    ("trajectory_one", "predict_trajectory", ["@x", 0.4], {}, "tuple:2"),
    ("trajectory_one_ab2", "predict_trajectory", ["@x", 0.4], {"dt": 0.02, "method": "ab2"}, "tuple:2"),
    ("acceleration", "acceleration", ["@X"], {}, "array"),
    ("linearize", "linearize", ["@x", "@dt"], {}, "tuple:2"),
]

_DS_CALLS = [("predict", "predict", ["@X"], {}, "array")]

CASES = {
    "gaussian_mixture": (_gmm, [
        ("log_likelihood", "log_likelihood", ["@X"], {}, "array"),
        ("responsibilities", "responsibilities", ["@X"], {}, "array"),
        ("regress", "regress", ["@X2", [0, 2]], {}, "array"),
        ("regress_cov", "regress", ["@X2", [0, 2], [1]], {"return_cov": True}, "tuple:2"),
        ("sample", "sample", [7], {"random_state": 0}, "array"),
    ]),
    "linear_gaussian_dynamics": (_lgd, [
        ("predict", "predict", ["@X", "@U"], {}, "array"),
        ("linearize", "linearize", ["@X", "@U"], {}, "tuple:3"),
        ("transition_cov", "transition_cov", ["@X", "@U"], {}, "array"),
        ("sample", "sample", ["@X", "@U"], {"random_state": 0}, "array"),
    ]),
    "locally_linear_dynamics": (_lld, [
        ("predict", "predict", ["@X", "@U"], {}, "array"),
        ("linearize", "linearize", ["@X", "@U"], {}, "tuple:3"),
        ("transition_cov", "transition_cov", ["@X", "@U"], {}, "array"),
        ("sample", "sample", ["@X", "@U"], {"random_state": 0}, "array"),
    ]),
    "dmp": (_dmp, [
        ("rollout", "rollout", [], {"goal": "@goal"}, "tuple:4"),
        ("rollout_default", "rollout", [], {}, "tuple:4"),
        ("features", "features", ["@t"], {}, "array"),
        ("phase", "phase", ["@t"], {}, "array"),
    ]),
    "dmp_euler": (_dmp_euler, [
        ("rollout", "rollout", [], {"goal": "@goal"}, "tuple:4"),
        ("rollout_default", "rollout", [], {}, "tuple:4"),
    ]),
    "linear_feedback_policy": (_policy, [
        ("call_0", "__call__", [0, "@X"], {}, "array"),
        ("call_7", "__call__", [7, "@X"], {}, "array"),
        ("call_one", "__call__", [19, "@x"], {}, "array"),
        ("gains", "gains", None, {}, "attribute"),
        ("offsets", "offsets", None, {}, "attribute"),
    ]),
    "pmp_linear": (_pmp_linear, [
        ("theta", "get_params", [], {}, "array"),
        ("plan", "plan", ["@x0"], {}, "plan"),
        ("plan_x1", "plan", ["@x1"], {}, "plan"),
        ("policy", "policy", ["@x0"], {}, "policy"),
    ]),
    "pmp_pendulum": (_pmp_pendulum, [
        ("theta", "get_params", [], {}, "array"),
        ("plan", "plan", ["@x0"], {}, "plan"),
    ]),
    "seds": (_seds, [
        ("predict", "predict", ["@X"], {}, "array"),
        ("rollout", "rollout", ["@x0"], {"dt": 0.05, "n_steps": 20}, "array"),
        ("rollout_one", "rollout", ["@x"], {"dt": 0.05, "n_steps": 20}, "array"),
        ("lyapunov_function", "lyapunov_function", ["@X"], {}, "array"),
        ("responsibilities", "responsibilities", ["@X"], {}, "array"),
        ("certificate", "certificate", [], {}, "float"),
    ]),
    "gmr_dynamics": (_gmr_dynamics, _DS_CALLS),
    "incremental_ds": (_incremental, [
        ("predict_plate", "predict", ["@X", "plate"], {}, "array"),
        ("predict_bucket", "predict", ["@X", "bucket"], {}, "array"),
        ("predict_base", "predict", ["@X", None], {}, "array"),
        ("predict_default", "predict", ["@X"], {}, "array"),
        ("rollout_plate", "rollout", ["@x0"], {"dt": 0.01, "n_steps": 30, "context": "plate"}, "array"),
        # continued learning of the loaded model (old add_correction, row order as given)
        ("add_correction_then_predict", "add_correction", ["@Xc", "@Vc", "plate", "@X"], {}, "array"),
    ]),
    "esn_static": (_esn("static"), [
        ("predict", "predict", ["@X"], {}, "array"),
        ("predict_q", "predict", ["@Xq"], {}, "array"),
        ("jacobian", "jacobian", ["@Xq"], {}, "tuple:2"),
    ]),
    "esn_sequence": (_esn("sequence"), [
        ("predict", "predict", ["@X"], {}, "array"),
        ("transform", "transform", ["@Xq"], {}, "array"),
    ]),
    **{name: (_lwpr(*spec), _LWPR_CALLS) for name, spec in LWPR_CASES.items()},
    "flight_gmr": (_flight("gmr", {"n_components": 3}), _FLIGHT_CALLS),
    "flight_lwpr": (_flight("lwpr", {"max_samples": 150, "n_epochs": 1, "init_D": 0.3, "w_gen": 0.1}), _FLIGHT_CALLS),
    "flight_esn": (_flight("esn", {"n_reservoir": 40}), _FLIGHT_CALLS),
    "flight_ballistic": (_flight("ballistic", None), _FLIGHT_CALLS),
    "flight_drag": (_flight("drag", None), _FLIGHT_CALLS),
}


# -------------------------------------------------------------- evaluation
def _resolve(value, queries):
    if isinstance(value, str) and value.startswith("@"):
        return queries[value[1:]]
    return value


def evaluate(model, key, method, args, kwargs, returns, queries):
    """Outputs {name: array} of one call of the OLD API (and the continued-learning calls)."""
    a = [_resolve(v, queries) for v in (args or [])]
    kw = {k: _resolve(v, queries) for k, v in kwargs.items()}
    if returns == "attribute":
        return {"0": np.asarray(getattr(model, method))}
    if method == "update":  # LWPR: one row at a time, then predict at the last argument
        Xc, Yc, X = a
        for x, y in zip(Xc, Yc):
            model.update(x, y)
        return {"0": model.predict(X)}
    if method == "add_correction":  # IncrementalDS: train a context further, then predict
        Xc, Vc, ctx, X = a
        model.add_correction(Xc, Vc, ctx)
        return {"0": model.predict(X, ctx)}
    out = getattr(model, method)(*a, **kw)
    if returns == "array":
        return {"0": np.asarray(out)}
    if returns == "float":
        return {"0": np.asarray(float(out))}
    if returns.startswith("tuple:"):
        assert len(out) == int(returns[6:])
        return {str(i): np.asarray(o) for i, o in enumerate(out)}
    if returns == "plan":
        return {"states": np.asarray(out.states), "controls": np.asarray(out.controls)}
    if returns == "policy":
        return {"gains": np.asarray(out.gains), "offsets": np.asarray(out.offsets)}
    raise ValueError(returns)


def main():
    manifest = {"written_by": "84c22ba", "probmp_io_version": io.VERSION, "files": {}}
    for name, (build, calls) in CASES.items():
        model, queries = build()
        path = io.save(model, HERE / f"{name}.npz")
        entry = {"class": f"{type(model).__module__}.{type(model).__qualname__}", "file": path.name,
                 "expected": f"{name}_expected.npz", "queries": sorted(queries), "calls": []}
        expected = {f"query/{k}": np.asarray(v) for k, v in queries.items()}
        for key, method, args, kwargs, returns in calls:
            # the stored outputs are those of the model loaded back by the old code; a fresh load
            # per call, so calls that train further (update, add_correction) do not interact
            got = evaluate(io.load(path), key, method, args, kwargs, returns, queries)
            ref = evaluate(build()[0] if method in ("update", "add_correction", "plan") else model,
                           key, method, args, kwargs, returns, queries)
            for k in got:
                np.testing.assert_array_equal(got[k], ref[k], err_msg=f"{name}.{key}[{k}]")
                expected[f"out/{key}/{k}"] = got[k]
            entry["calls"].append({"key": key, "method": method, "args": args, "kwargs": kwargs,
                                   "returns": returns, "outputs": sorted(got)})
        np.savez(HERE / f"{name}_expected.npz", **expected)
        manifest["files"][name] = entry
        size = path.stat().st_size + (HERE / f"{name}_expected.npz").stat().st_size
        print(f"{name:26s} {entry['class']:45s} {size / 1024:7.1f} KB")
    (HERE / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")


if __name__ == "__main__":
    main()
