"""Model files: every estimator is registered, and files of the previous layout still load.

``tests/data/v1/`` holds model files written by commit 84c22ba (model-file format 1, the layout
before the restructuring of issue 11) together with the outputs the old code computed from them
at fixed query points (``<name>_expected.npz``, plain arrays) and ``manifest.json`` (per file the
class, and per call the old method, its arguments and output names). They were written by
``tests/data/v1/make_v1_files.py``, which ran on 84c22ba and cannot run on newer code.

Here the current code loads each file, calls the method that replaced the old one (the mapping
old API -> new API is :data:`NEW_API`, one entry per renamed or reshaped method; a method not
listed is called unchanged) and must reproduce the old outputs bit for bit. The loaded model is
also saved again in the current format and reloaded, and must give the same outputs.
"""

from __future__ import annotations

import importlib
import inspect
import json
import math
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import ds
import probmp
import robots
from probmp import io

DATA = Path(__file__).parent / "data" / "v1"
MANIFEST = json.loads((DATA / "manifest.json").read_text())
FILES = MANIFEST["files"]


# ------------------------------------------------------ every estimator is registered
def _estimators():
    for pkg in (probmp, ds, robots):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            module = importlib.import_module(info.name)
            for name, cls in inspect.getmembers(module, inspect.isclass):
                # a classmethod fit is an alternative constructor, not an estimator's fit
                if (cls.__module__ == info.name and not name.startswith("_") and callable(getattr(cls, "fit", None))
                        and not isinstance(inspect.getattr_static(cls, "fit"), classmethod)):
                    yield f"{info.name}.{name}", cls


ESTIMATORS = dict(_estimators())


def test_the_library_has_estimators():
    assert {"probmp.gmm.GaussianMixture", "ds.seds.SEDS", "probmp.regression.lwpr.LWPR"} <= set(ESTIMATORS)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_estimator_is_registered_for_model_files(name):
    assert io._REGISTRY.get(name) is ESTIMATORS[name], f"{name} has fit() but is not registered with probmp.io"


# ------------------------------------------------------------- the old API -> the new
def _flight_rollout(model, state, horizon, dt=0.025, method="midpoint"):
    """Old ``FlightDynamics.predict_trajectory(state, horizon, dt, method) -> (t, X)``; now
    ``rollout(x0, dt, n_steps, method) -> X`` (ds.base protocol), with n_steps = ⌈horizon/dt⌉ as
    the old method computed it. The old t was dt * arange(n_steps + 1)."""
    n_steps = int(np.ceil(horizon / dt - 1e-9))
    X = model.rollout(state, dt, n_steps=n_steps, method=method)
    return dt * np.arange(n_steps + 1), X


def _lwpr_update_rows(model, Xc, Yc, X):
    """Old ``LWPR.update(x, y)`` row by row, then ``predict(X)``; now ``partial_fit`` (a row
    (n_in,) at a time: the same update sequence as the old loop)."""
    for x, y in zip(Xc, Yc):
        model.partial_fit(x, y)
    return model.predict(X)


def _incremental_add_correction(model, Xc, Vc, context, X):
    """Old ``IncrementalDS.add_correction(X, V, context)`` (continues that context's LWPR on a
    batch); now ``partial_fit(X, Xdot, context=...)`` — ``fit`` would retrain it afresh."""
    model.partial_fit(Xc, Vc, context=context)
    return model.predict(X, context=context)


def _incremental_predict(model, X, context="default"):
    """Old ``predict(X, context)``, where ``context=None`` retrieved the base behaviour (g
    stabilised, without correction); the keyword is kept."""
    return model.predict(X, context=context)


def _incremental_rollout(model, x0, dt=0.01, n_steps=1000, context="default"):
    """Old ``rollout(x0, dt, n_steps, context)``: explicit Euler, fixed length — IncrementalDS's
    class default method under the ds.base protocol is "euler" and tol=0 never stops early."""
    return model.rollout(x0, dt, n_steps=n_steps, method="euler", context=context)


def _seds_rollout(model, x0, dt, n_steps=None, tol=None, method="rk4"):
    """Old ``SEDS.rollout(x0, dt, n_steps, tol=None, method="rk4")``; tol=None (no early stop)
    is tol=0.0 now."""
    return model.rollout(x0, dt, n_steps=n_steps, method=method, tol=0.0 if tol is None else tol)


def _pmp_theta(model):
    """Old ``PlanningMovementPrimitive.get_params()`` (the flat θ); now ``get_theta()``
    (``get_params`` is scikit-learn's)."""
    return model.get_theta()


def _dmp_rollout(model, **kwargs):
    """Old ``DMP.rollout(...) -> (t, Y, Yd, Ydd)``; a named result with these fields, or the
    same 4-tuple, is accepted."""
    out = model.rollout(**kwargs)
    if all(hasattr(out, a) for a in ("t", "Y", "Yd", "Ydd")):
        return out.t, out.Y, out.Yd, out.Ydd
    return out


#: (class name, old method) -> callable(model, *args, **kwargs) computing the old outputs with
#: the current API. Methods not listed are called unchanged.
NEW_API = {
    ("FlightDynamics", "predict_trajectory"): _flight_rollout,
    ("LWPR", "update"): _lwpr_update_rows,
    ("IncrementalDS", "add_correction"): _incremental_add_correction,
    ("IncrementalDS", "predict"): _incremental_predict,
    ("IncrementalDS", "rollout"): _incremental_rollout,
    ("SEDS", "rollout"): _seds_rollout,
    ("PlanningMovementPrimitive", "get_params"): _pmp_theta,
    ("DMP", "rollout"): _dmp_rollout,
}

#: (file, call key) -> tolerance, relative to the largest magnitude of the expected array
#: (|new - old| <= tol * max|old|), where the computation order legitimately changed; each with
#: its reason. Everything else must be bit for bit.
_GTSAM_KEYS = 1e-12
_DRAG_FRAME = 1e-12
# Issue 11 item 6: the PMP's factor graph names x_t, u_t by gtsam.symbol_shorthand X(t), U(t)
# instead of integers 2t, 2t + 1. The elimination ordering is the same (x_T, u_{T-1}, ..., x_0),
# but gtsam sorts the keys inside each factor, and 'u' < 'x' puts u_t before x_t (before: x_t
# before u_t), so the columns of every factor's QR are permuted: the same solve, rounded
# differently (measured: gains 7e-16, controls 1.5e-13 of the largest entry).
TOLERANCE: dict[tuple[str, str], float] = {
    ("pmp_linear", "plan"): _GTSAM_KEYS,
    ("pmp_linear", "plan_x1"): _GTSAM_KEYS,
    ("pmp_linear", "policy"): _GTSAM_KEYS,
    # iLQR: every iteration solves the same graph; the rounding difference does not grow
    # beyond the linear case's (the iterations converge to tol=1e-6 on the cost, in the same
    # number of steps)
    ("pmp_pendulum", "plan"): _GTSAM_KEYS,
    # Issue 11 item 2: the drag baseline is a regressor like the learned ones, so it works in the
    # object frame: p̈ = g + R (-k |Rᵀṗ| Rᵀṗ) instead of g - k |ṗ| ṗ (equal in exact arithmetic,
    # R orthogonal; R and Rᵀṗ carry rounding). Measured: 4.4e-16 absolute, 2.6e-15 relative.
    **{("flight_drag", key): _DRAG_FRAME for key in (
        "trajectory", "trajectory_ab2", "trajectory_one", "trajectory_one_ab2", "acceleration", "linearize")},
}


def _call(model, method, args, kwargs, returns):
    if returns == "attribute":
        return [getattr(model, method)]
    new = NEW_API.get((type(model).__name__, method))
    if new is not None:
        out = new(model, *args, **kwargs)
    else:
        out = getattr(model, method)(*args, **kwargs)
    if returns in ("array", "float"):
        return [out]
    if returns.startswith("tuple:"):
        assert len(out) == int(returns[6:]), f"{method} returned {len(out)} values, the old one {returns[6:]}"
        return list(out)
    if returns == "plan":
        return [out.controls, out.states]
    if returns == "policy":
        return [out.gains, out.offsets]
    raise AssertionError(f"unknown return kind {returns!r}")


def _outputs(model, call, queries):
    def resolve(v):
        return queries[v[1:]] if isinstance(v, str) and v.startswith("@") else v

    args = [resolve(v) for v in (call["args"] or [])]
    kwargs = {k: resolve(v) for k, v in call["kwargs"].items()}
    return dict(zip(call["outputs"], _call(model, call["method"], args, kwargs, call["returns"])))


def _check(name, model, expected, queries, calls=None):
    for call in FILES[name]["calls"]:
        if calls is not None and call["key"] not in calls:
            continue
        got = _outputs(model, call, queries)
        tol = TOLERANCE.get((name, call["key"]))
        for k in call["outputs"]:
            want = expected[f"out/{call['key']}/{k}"]
            have = np.asarray(got[k])
            msg = f"{name}: {FILES[name]['class']}.{call['method']} ({call['key']}[{k}])"
            assert have.shape == want.shape, f"{msg}: shape {have.shape}, the old code gave {want.shape}"
            if tol is None:
                np.testing.assert_array_equal(have, want, err_msg=msg)
            else:
                np.testing.assert_allclose(have, want, rtol=0, atol=tol * np.abs(want).max(), err_msg=msg)


def _expected(name):
    with np.load(DATA / FILES[name]["expected"], allow_pickle=False) as npz:
        expected = {k: npz[k] for k in npz.files}
    queries = {k[len("query/"):]: v for k, v in expected.items() if k.startswith("query/")}
    # 0-d queries (a time step) are passed as Python floats, as the old script did not
    queries = {k: (float(v) if v.ndim == 0 else v) for k, v in queries.items()}
    return expected, queries


def test_the_v1_files_cover_every_class_registered_then():
    """The classes registered with probmp.io at 84c22ba, FlightDynamics with each regressor that
    could be saved then (GPR and SVR could not), the ESN in both modes."""
    classes = {entry["class"] for entry in FILES.values()}
    assert classes == {
        "probmp.gmm.GaussianMixture", "probmp.dynamics.LinearGaussianDynamics",
        "probmp.dynamics.LocallyLinearDynamics", "probmp.dmp.DMP", "probmp.pmp.LinearFeedbackPolicy",
        "probmp.pmp.PlanningMovementPrimitive", "ds.seds.SEDS", "ds.incremental.GMRDynamics",
        "ds.incremental.IncrementalDS", "ds.reservoir.EchoStateNetwork", "ds.lwpr.LWPR",
        "ds.flight.FlightDynamics"}
    assert {n for n in FILES if n.startswith("flight_")} == {f"flight_{r}" for r in ("gmr", "lwpr", "esn", "ballistic", "drag")}
    assert {"esn_static", "esn_sequence"} <= set(FILES)
    for name in FILES:
        with np.load(DATA / f"{name}.npz", allow_pickle=False) as npz:
            header = json.loads(npz["__header__"].tobytes())
        assert header["version"] == 1 and header["model"]["class"] == FILES[name]["class"]
    assert sum(p.stat().st_size for p in DATA.iterdir()) < 2_000_000


CALLS = [(name, call["key"]) for name in sorted(FILES) for call in FILES[name]["calls"]]


@pytest.mark.parametrize("name, key", CALLS, ids=[f"{n}.{k}" for n, k in CALLS])
def test_previous_layout_file_loads_and_predicts_the_same(name, key):
    """One call per test (a fresh load each: some calls train the model further)."""
    old_class = FILES[name]["class"]
    model = io.load(DATA / FILES[name]["file"])
    # the class it loads as: the same short name, found under its current module
    assert type(model).__name__ == old_class.rsplit(".", 1)[1]
    now = io.MOVED_CLASSES.get(old_class, old_class)
    assert f"{type(model).__module__}.{type(model).__qualname__}" == now, (
        f"{old_class} now lives in {type(model).__module__}: probmp.io.MOVED_CLASSES needs "
        f"{old_class!r}: '{type(model).__module__}.{type(model).__qualname__}'")
    expected, queries = _expected(name)
    _check(name, model, expected, queries, calls={key})


@pytest.mark.parametrize("name", sorted(FILES))
def test_previous_layout_file_saves_in_the_current_format(name, tmp_path):
    model = io.load(DATA / FILES[name]["file"])
    path = io.save(model, tmp_path / name)
    with np.load(path, allow_pickle=False) as npz:
        assert json.loads(npz["__header__"].tobytes())["version"] == io.VERSION
    expected, queries = _expected(name)
    _check(name, io.load(path), expected, queries)


def test_flight_time_grid_was_the_old_one():
    """The old predict_trajectory's t is what _flight_rollout rebuilds (so the mapping is exact)."""
    expected, _ = _expected("flight_ballistic")
    t = expected["out/trajectory/0"]
    n = int(math.ceil(0.4 / 0.025 - 1e-9))
    np.testing.assert_array_equal(t, 0.025 * np.arange(n + 1))
