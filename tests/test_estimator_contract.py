"""The estimator contract (ARCHITECTURE.md, "Estimators"), checked the way scikit-learn's
``check_estimator`` does, for every estimator class that probmp, ds and robots export.

An estimator is a public class with a ``fit`` method, defined in a public module of one of the
three packages (the walk below finds it). Each must have an entry in :data:`RECIPES` — how to
build a small instance, fit it and query it, and which bad inputs ``fit`` must refuse — and
:func:`test_every_estimator_has_a_recipe` fails for a new estimator without one. For every
recipe the tests check:

* it subclasses :class:`sklearn.base.BaseEstimator`;
* ``__init__`` only stores its arguments, unchanged (the same objects) under the same names —
  no validation, no derived state: an invalid value is accepted by ``__init__`` and refused by
  ``fit`` with a ``ValueError`` naming it;
* ``get_params``/``set_params`` round-trip, and :func:`sklearn.base.clone` gives an unfitted
  copy with equal parameters;
* ``fit`` returns ``self``, and what it adds to the instance is a fitted attribute ending in
  ``_`` (private caches starting with ``_`` aside);
* the query method raises :class:`sklearn.exceptions.NotFittedError` before ``fit``;
* bad input to ``fit`` (NaN, wrong ndim, wrong shape) raises ``ValueError`` naming the argument;
* a ``probmp.io`` round trip reproduces the predictions bit for bit;
* the same ``random_state`` gives the same model whatever ran before (global RNGs consumed in
  between).
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import random
import subprocess
import sys
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError

import ds
import probmp
import robots
from probmp import io


# ------------------------------------------------------------------- discovery
def _public_modules():
    for pkg in (probmp, ds, robots):
        yield pkg
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if any(part.startswith("_") for part in info.name.split(".")):
                continue  # private modules (compiled kernels) export nothing
            yield importlib.import_module(info.name)


def _discover():
    found = {}
    for module in _public_modules():
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if (cls.__module__ == module.__name__ and not name.startswith("_")
                    and callable(getattr(cls, "fit", None)) and not inspect.isabstract(cls)
                    and not isinstance(inspect.getattr_static(cls, "fit"), classmethod)):
                found[f"{cls.__module__}.{cls.__qualname__}"] = cls
    return found


DISCOVERED = _discover()

#: Public classes with ``fit`` that are not estimators, with the reason (keep it empty). A class
#: whose ``fit`` is a classmethod (an alternative constructor, e.g. scaling constants computed
#: from data) is not an estimator and is not discovered.
NOT_ESTIMATORS: dict[str, str] = {}


# -------------------------------------------------------------------- recipes
@dataclass
class BadInput:
    """``fit(*args, **kwargs)`` must raise ValueError whose message names ``argument``."""
    what: str
    argument: str
    args: tuple
    kwargs: dict = field(default_factory=dict)


@dataclass
class Recipe:
    """How to exercise one estimator class.

    make : () -> unfitted estimator (built fresh on each call)
    data : () -> (args, kwargs) of ``fit``
    query : (fitted estimator) -> array or tuple of arrays (its main query: predict, ...)
    bad : (args, kwargs) -> list of BadInput
    invalid_param : (name, value) that ``__init__`` must accept and ``fit`` must refuse
    """
    make: Callable[[], Any]
    data: Callable[[], tuple]
    query: Callable[[Any], Any]
    bad: Callable[[tuple, dict], list] = lambda args, kwargs: []
    invalid_param: tuple | None = None


def _cls(short):
    """The exported estimator class of that name (wherever its module is)."""
    found = [c for n, c in DISCOVERED.items() if n.rsplit(".", 1)[1] == short]
    assert len(found) == 1, f"{len(found)} exported estimators are named {short}"
    return found[0]


def _nan(a, index=(0, 0)):
    a = np.array(a, dtype=float, copy=True)
    a[index] = np.nan
    return a


def _rows(seed, n, d, scale=1.0):
    return np.random.default_rng(seed).standard_normal((n, d)) * scale


# -- probmp
def _gmm_data():
    rng = np.random.default_rng(0)
    return (np.vstack([rng.normal(loc=c, size=(40, 3)) for c in (0.0, 4.0)]),), {}


def _lin_data(seed=0, n=80):
    rng = np.random.default_rng(seed)
    X, U = rng.standard_normal((n, 2)), rng.standard_normal((n, 1))
    Xn = X @ np.array([[1.0, 0.1], [-0.2, 0.9]]).T + U @ np.array([[0.0, 0.5]]) + 0.01 * rng.standard_normal((n, 2))
    return (X, U, Xn), {}


def _dynamics_bad(args, kwargs):
    X, U, Xn = args
    return [BadInput("NaN in X", "X", (_nan(X), U, Xn)),
            BadInput("NaN in U", "U", (X, _nan(U), Xn)),
            BadInput("X 1-D", "X", (X[:, 0], U, Xn)),
            BadInput("Xnext with fewer rows", "Xnext", (X, U, Xn[:-1]))]


def _dmp_data():
    t = np.linspace(0, 1, 41)
    return (np.c_[t ** 2, np.sin(t)], t), {}


def _esn_data():
    X = _rows(1, 40, 2)
    return (X, np.tanh(X)), {}


def _xy_bad(xname, yname):
    def bad(args, kwargs):
        X, Y = args[:2]
        rest = args[2:]
        return [BadInput(f"NaN in {xname}", xname, (_nan(X), Y, *rest), kwargs),
                BadInput(f"NaN in {yname}", yname, (X, _nan(Y), *rest), kwargs),
                BadInput(f"{xname} 3-D", xname, (X[:, :, None], Y, *rest), kwargs),
                BadInput(f"{yname} with fewer rows", yname, (X, Y[:-1], *rest), kwargs)]
    return bad


def _lwpr_data():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (120, 2))
    return (X, np.sin(2 * X[:, :1]) + 0.3 * X[:, 1:]), {}


# -- ds
def _demos(seed=0, n=3, T=50):
    rng = np.random.default_rng(seed)
    X, V = [], []
    t = np.linspace(0, 1, T)[:, None]
    for _ in range(n):
        start = np.array([-1.0, 0.6]) + rng.normal(0, 0.08, 2)
        via = np.array([-0.3, 0.9]) + rng.normal(0, 0.05, 2)
        path = (1 - t) ** 2 * start + 2 * (1 - t) * t * via  # quadratic Bezier ending at 0
        X.append(path)
        V.append(np.gradient(path, t[:, 0], axis=0) / 2.0)
    return X, V


def _demos_bad(args, kwargs):
    X, V = args[:2]
    return [BadInput("NaN in X", "X", ([_nan(X[0])] + X[1:], V), kwargs),
            BadInput("NaN in Xdot", "Xdot", (X, [_nan(V[0])] + V[1:]), kwargs),
            BadInput("X 3-D", "X", ([x[:, :, None] for x in X], V), kwargs),
            BadInput("Xdot of another shape", "Xdot", (X, [v[:-1] for v in V]), kwargs)]


def _gmr_base():
    X, V = _demos()
    return _cls("GMRDynamics")(n_components=2, random_state=0).fit(X, V)


def _incremental_data():
    rng = np.random.default_rng(7)
    X = rng.uniform(-1, 0.2, (60, 2))
    return (X, rng.normal(size=(60, 2))), {"context": "plate"}


def _throws():
    try:  # robots.throws after the flight split (PLAN.md), ds.throws before it
        from robots.throws import make_dataset
    except ImportError:
        from ds.throws import make_dataset
    return make_dataset("hammer", 3, duration=0.6, random_state=0)[1]


def _flight_states(n=3):
    rng = np.random.default_rng(6)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([rng.uniform(-1, 1, (n, 3)), q, rng.uniform(-3, 3, (n, 3)), rng.uniform(-8, 8, (n, 3))], axis=1)


def _flight_query(model):
    return model.rollout(_flight_states(), 0.025, n_steps=6, method="midpoint")


def _flight_bad(args, kwargs):
    (throws,) = args
    t, pos, quat = throws[0].t, throws[0].position, throws[0].quaternion
    return [BadInput("no throws", "throws", ([],)),
            BadInput("position 1-D", "position", ([(t, pos[:, 0], quat)],)),
            BadInput("quaternion with fewer rows", "quaternion", ([(t, pos, quat[:-1])],))]


def _flight(regressor, options=None):
    def make():
        return _cls("FlightDynamics")(regressor, options, max_samples=120, random_state=0)
    return Recipe(make, lambda: ((_throws(),), {}), _flight_query, _flight_bad, ("max_samples", 0))


def _flight_xy():
    rng = np.random.default_rng(8)
    X = rng.standard_normal((60, 6))
    Y = np.column_stack([np.tanh(X[:, :3]) * X[:, 3:], 0.1 * X[:, :3] ** 2])
    return (X, Y), {}


def _flight_regressor(cls_name, invalid=None, **params):
    def make():
        return _cls(cls_name)(**params)
    return Recipe(make, _flight_xy, lambda m: m.predict(_rows(9, 7, 6)), _xy_bad("X", "Y"), invalid)


def _seds_data():
    X, V = _demos(n=2, T=40)
    return (X, V), {}


# -- robots.workspace (issue 16)
def _hand_poses(seed=0, n=120):
    """Hand poses (n, 4, 4) with orientations spread around two clusters (no robot needed)."""
    from robots.workspace import features_to_poses

    rng = np.random.default_rng(seed)
    Z = np.concatenate([rng.normal(0.0, 0.1, (n, 3)), rng.normal([1.0, 0, 0, 0, 1.0, 0], 0.2, (n, 6))], 1)
    Z[n // 2:, :3] += 0.5
    return features_to_poses(Z)


def _poses_bad(args, kwargs):
    X = args[0]
    scaled = X.copy()
    scaled[:, :3, :3] *= 1.2
    return [BadInput("NaN in X", "X", (_nan(X, (0, 0, 3)),)), BadInput("X (n, 4)", "X", (X[:, 0],)),
            BadInput("non-unit orientations", "X", (scaled,))]


#: Class name -> its recipes (several where one class has variants that must all hold).
RECIPES: dict[str, list[Recipe]] = {
    "probmp.gmm.GaussianMixture": [Recipe(
        lambda: _cls("GaussianMixture")(2, random_state=0),
        _gmm_data, lambda m: m.log_likelihood(_rows(5, 10, 3) + 2),
        lambda args, kw: [BadInput("NaN in X", "X", (_nan(args[0]),)),
                          BadInput("X 1-D", "X", (args[0][:, 0],)),
                          BadInput("X 3-D", "X", (args[0][:, :, None],))],
        ("n_components", 0))],
    "probmp.dynamics.LinearGaussianDynamics": [Recipe(
        lambda: _cls("LinearGaussianDynamics")(alpha=1e-3),
        _lin_data, lambda m: m.predict(_rows(5, 6, 2), _rows(6, 6, 1)), _dynamics_bad, ("alpha", -1.0))],
    "probmp.dynamics.LocallyLinearDynamics": [Recipe(
        lambda: _cls("LocallyLinearDynamics")(n_components=2, random_state=0),
        _lin_data, lambda m: m.predict(_rows(5, 6, 2), _rows(6, 6, 1)), _dynamics_bad, ("n_components", 0))],
    "probmp.dmp.DMP": [Recipe(
        lambda: _cls("DMP")(2, n_weights_per_dim=6),
        _dmp_data, lambda m: m.rollout(goal=[1.0, 2.0]),
        lambda args, kw: [BadInput("NaN in Y", "Y", (_nan(args[0]), args[1])),
                          BadInput("Y 1-D", "Y", (args[0][:, 0], args[1])),
                          BadInput("t shorter than Y", "t", (args[0], args[1][:-1]))],
        ("n_weights_per_dim", 1))],
    "probmp.regression.esn.EchoStateNetwork": [Recipe(
        lambda mode=mode: _cls("EchoStateNetwork")(n_reservoir=20, mode=mode, random_state=0),
        _esn_data, lambda m: m.predict(_rows(2, 8, 2)), _xy_bad("X", "Y"), ("n_reservoir", 0))
        for mode in ("static", "sequence")],
    "probmp.regression.elm.ELM": [Recipe(
        lambda act=act, ip=ip: _cls("ELM")(n_hidden=20, activation=act, ip=ip, random_state=0),
        _esn_data, lambda m: m.predict(_rows(2, 8, 2)), _xy_bad("X", "Y"), ("n_hidden", 0))
        for act, ip in (("tanh", None), ("logistic", "batch"), ("tanh", "online"))],
    "probmp.regression.static_reservoir.StaticReservoir": [Recipe(
        lambda ip=ip, tol=tol: _cls("StaticReservoir")(n_hidden=20, ip=ip, tol=tol, random_state=0),
        _esn_data, lambda m: m.predict(_rows(2, 8, 2)), _xy_bad("X", "Y"), ("spectral_radius", -1.0))
        for ip, tol in ((None, 0.0), ("batch", 1e-6), ("online", 0.0))],
    "probmp.regression.lwpr.LWPR": [Recipe(
        lambda: _cls("LWPR")(init_D=10.0, w_gen=0.2),
        _lwpr_data, lambda m: m.predict(np.random.default_rng(4).uniform(-1, 1, (10, 2))),
        _xy_bad("X", "Y"), ("init_D", -1.0))],
    "ds.incremental.GMRDynamics": [Recipe(
        lambda: _cls("GMRDynamics")(n_components=2, random_state=0),
        lambda: (_demos(), {}), lambda m: m.predict(_rows(3, 10, 2, 0.5)), _demos_bad, ("n_components", 0))],
    "ds.incremental.IncrementalDS": [Recipe(
        lambda: _cls("IncrementalDS")(_gmr_base(), target=np.zeros(2), kappa_xi=0.2),
        _incremental_data, lambda m: m.predict(_rows(3, 10, 2, 0.5), context="plate"),
        lambda args, kw: [BadInput("NaN in X", "X", (_nan(args[0]), args[1]), kw),
                          BadInput("NaN in Xdot", "Xdot", (args[0], _nan(args[1])), kw),
                          BadInput("X 3-D", "X", (args[0][:, :, None], args[1]), kw),
                          BadInput("Xdot with fewer rows", "Xdot", (args[0], args[1][:-1]), kw)],
        ("tau", -1.0))],
    "ds.seds.SEDS": [Recipe(
        lambda: _cls("SEDS")(n_components=2, max_iter=15, random_state=0),
        _seds_data, lambda m: m.predict(_rows(3, 10, 2, 0.5)), _demos_bad, ("n_components", 0))],
    "ds.clf.WSAQF": [Recipe(
        lambda: _cls("WSAQF")(n_asymmetric=2, n_init=1, max_iter=20, random_state=0),
        _seds_data, lambda m: m.gradient(_rows(3, 10, 2, 0.5)), _demos_bad, ("n_asymmetric", -1))],
    "ds.clf.CLFDS": [Recipe(
        lambda: _cls("CLFDS")(n_components=2, n_init=1, random_state=0),
        _seds_data, lambda m: m.predict(_rows(3, 10, 2, 0.5)), _demos_bad, ("n_components", 0))],
    "ds.flight.model.FlightDynamics": [_flight(r, o) for r, o in (
        ("gmr", {"n_components": 2}), ("lwpr", {"max_samples": 60, "n_epochs": 1}), ("esn", {"n_reservoir": 20}),
        ("gpr", {"max_samples": 40}), ("svr", {"max_samples": 60}), ("ballistic", None), ("drag", None))],
    # the regressors of the flight models (ds.flight.regressors), physical laws included
    "ds.flight.regressors.GMRRegressor": [_flight_regressor("GMRRegressor", ("n_components", 0), n_components=2, random_state=0)],
    "ds.flight.regressors.GPRRegressor": [_flight_regressor("GPRRegressor", ("max_samples", 0), max_samples=40, random_state=0)],
    "ds.flight.regressors.SVRRegressor": [_flight_regressor("SVRRegressor", ("C", -1.0), max_samples=50, random_state=0)],
    "ds.flight.regressors.LWPRRegressor": [_flight_regressor("LWPRRegressor", ("init_D", -1.0), n_epochs=1, max_samples=50, random_state=0)],
    "ds.flight.regressors.ESNRegressor": [_flight_regressor("ESNRegressor", ("n_reservoir", 0), n_reservoir=20, random_state=0)],
    "ds.flight.regressors.BallisticRegressor": [_flight_regressor("BallisticRegressor")],
    "ds.flight.regressors.DragRegressor": [_flight_regressor("DragRegressor")],
    "robots.workspace.ReachableSpace": [Recipe(
        lambda: _cls("ReachableSpace")("icub", "right_arm", n_components=2, random_state=0),
        lambda: ((_hand_poses(),), {}), lambda m: m.log_likelihood(_hand_poses(seed=3, n=10)),
        _poses_bad, ("n_components", 0))],
    "robots.workspace.GraspableSpace": [Recipe(
        lambda: _cls("GraspableSpace")("hammer", n_components=2, random_state=0),
        lambda: ((_hand_poses(seed=1),), {}), lambda m: m.log_likelihood(_hand_poses(seed=4, n=10)),
        _poses_bad, ("keep", 2.0))],
}


# -- ds.limit_cycle (issue 20)
def _limit_cycle_data():
    t = np.arange(0.0, 6.0, 0.02)
    X = np.c_[0.05 * np.cos(3 * t), 0.03 * np.sin(3 * t), 0.005 * np.sin(6 * t)]
    return (X, np.gradient(X, t, axis=0)), {}


RECIPES["ds.limit_cycle.LimitCycleDS"] = [Recipe(
    lambda: _cls("LimitCycleDS")(n_harmonics=3),
    _limit_cycle_data, lambda m: m.predict(_rows(3, 10, 3, 0.03)),
    lambda args, kw: [BadInput("NaN in X", "X", (_nan(args[0]), args[1])),
                      BadInput("X 1-D", "X", (args[0][:, 0], args[1])),
                      BadInput("Xdot with fewer rows", "Xdot", (args[0], args[1][:-1]))],
    ("gain", -1.0))]


def _recipe_for(name):
    """The recipes of a discovered class: by its full name, else by its class name alone when
    that is unique among the recipes (a class that moved module keeps its recipe)."""
    if name in RECIPES:
        return RECIPES[name]
    short = name.rsplit(".", 1)[1]
    matches = [k for k in RECIPES if k.rsplit(".", 1)[1] == short]
    return RECIPES[matches[0]] if len(matches) == 1 else None


# classes without a recipe fail test_every_estimator_has_a_recipe only
CASES = [(name, i) for name in sorted(DISCOVERED) if name not in NOT_ESTIMATORS
         for i in range(len(_recipe_for(name) or []))]
IDS = [f"{name.rsplit('.', 1)[1]}-{i}" for name, i in CASES]


def _case(name, i):
    recipes = _recipe_for(name)
    if recipes is None:
        pytest.fail(f"{name} has no recipe in RECIPES (test_estimator_contract.py)")
    return recipes[i]


def test_discovery_finds_the_estimators():
    assert {"GaussianMixture", "SEDS", "LWPR", "FlightDynamics"} <= {n.rsplit(".", 1)[1] for n in DISCOVERED}


@pytest.mark.parametrize("name", sorted(DISCOVERED))
def test_every_estimator_has_a_recipe(name):
    assert name in NOT_ESTIMATORS or _recipe_for(name) is not None, (
        f"{name} has fit() but no recipe in RECIPES of tests/test_estimator_contract.py: add one")


def test_every_recipe_names_an_exported_estimator():
    shorts = {n.rsplit(".", 1)[1] for n in DISCOVERED}
    stale = [k for k in RECIPES if k not in DISCOVERED and k.rsplit(".", 1)[1] not in shorts]
    assert not stale, f"recipes for classes that are not exported (renamed or removed?): {stale}"


# ---------------------------------------------------------------------- checks
def _as_list(out):
    if isinstance(out, tuple):
        return [np.asarray(o) for o in out]
    if all(hasattr(out, a) for a in ("_fields", "_asdict")):
        return [np.asarray(o) for o in out]
    return [np.asarray(out)]


def _assert_same_outputs(a, b, what):
    a, b = _as_list(a), _as_list(b)
    assert len(a) == len(b), what
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y, err_msg=what)


def _init_params(cls):
    return [p for p in inspect.signature(cls.__init__).parameters.values()
            if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _fitted(recipe):
    args, kwargs = recipe.data()
    return recipe.make().fit(*args, **kwargs)


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_is_a_base_estimator(name, i):
    _case(name, i)
    assert issubclass(DISCOVERED[name], BaseEstimator)


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_init_only_stores_its_arguments(name, i):
    recipe = _case(name, i)
    est = recipe.make()
    cls = type(est)
    params = _init_params(cls)
    assert all(p.kind != p.VAR_POSITIONAL for p in inspect.signature(cls.__init__).parameters.values()), \
        f"{cls.__name__}.__init__ takes *args: scikit-learn's get_params cannot see them"
    assert set(vars(est)) == {p.name for p in params}, (
        f"{cls.__name__}.__init__ sets {sorted(set(vars(est)) - {p.name for p in params})} "
        f"and/or misses {sorted({p.name for p in params} - set(vars(est)))}: it must store exactly its arguments")
    # defaults are stored as the same objects
    for p in params:
        if p.default is not p.empty and not isinstance(p.default, np.ndarray):
            fresh = cls(**{q.name: getattr(est, q.name) for q in params if q.default is q.empty})
            assert getattr(fresh, p.name) is p.default, f"{cls.__name__}.__init__ changes the default of {p.name}"
    # given values are stored as the same objects (no copies, no conversion)
    given = {p.name: getattr(est, p.name) for p in params}
    again = cls(**given)
    for k, v in given.items():
        assert getattr(again, k) is v, f"{cls.__name__}.__init__ does not store {k} unchanged"
    # no validation in __init__: an invalid value is accepted, and fit refuses it naming it
    if recipe.invalid_param is not None:
        key, value = recipe.invalid_param
        bad = cls(**(given | {key: value}))
        assert getattr(bad, key) is value
        args, kwargs = recipe.data()
        with pytest.raises((ValueError, TypeError), match=key):
            bad.fit(*args, **kwargs)


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_get_set_params_and_clone(name, i):
    recipe = _case(name, i)
    est = recipe.make()
    params = est.get_params(deep=False)
    assert set(params) == {p.name for p in _init_params(type(est))}
    assert est.set_params(**params) is est
    assert all(est.get_params(deep=False)[k] is v for k, v in params.items())
    # set_params changes what get_params reports
    for key in sorted(params)[-1:]:
        marker = object()
        est.set_params(**{key: marker})
        assert est.get_params(deep=False)[key] is marker
        est.set_params(**{key: params[key]})
    # clone of a fitted estimator: unfitted, equal parameters
    fitted = _fitted(recipe)
    copy = clone(fitted)
    assert type(copy) is type(fitted) and copy is not fitted
    for k, v in fitted.get_params(deep=False).items():
        w = copy.get_params(deep=False)[k]
        if isinstance(v, BaseEstimator):
            assert type(w) is type(v) and w.get_params(deep=False).keys() == v.get_params(deep=False).keys()
        elif isinstance(v, np.ndarray):
            np.testing.assert_array_equal(w, v)
        else:
            assert w == v or w is v, f"clone changed {k}: {v!r} -> {w!r}"
    fitted_attrs = [a for a in vars(copy) if a.endswith("_") and not a.startswith("_")]
    assert not fitted_attrs, f"clone is fitted ({fitted_attrs})"
    with pytest.raises(NotFittedError):
        recipe.query(copy)


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_fit_returns_self_and_sets_fitted_attributes(name, i):
    recipe = _case(name, i)
    est = recipe.make()
    before = set(vars(est))
    args, kwargs = recipe.data()
    assert est.fit(*args, **kwargs) is est
    added = set(vars(est)) - before
    public = sorted(a for a in added if not a.startswith("_"))
    assert public, f"{type(est).__name__}.fit sets no fitted attribute"
    wrong = [a for a in public if not a.endswith("_")]
    assert not wrong, f"{type(est).__name__}.fit sets attributes not ending in '_': {wrong}"
    recipe.query(est)


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_not_fitted_error_before_fit(name, i):
    recipe = _case(name, i)
    with pytest.raises(NotFittedError):
        recipe.query(recipe.make())


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_bad_input_to_fit_names_the_argument(name, i):
    recipe = _case(name, i)
    args, kwargs = recipe.data()
    cases = recipe.bad(args, kwargs)
    assert cases, "a recipe lists the bad inputs its fit must refuse"
    for case in cases:
        with pytest.raises(ValueError) as info:
            recipe.make().fit(*case.args, **case.kwargs)
        assert case.argument in str(info.value), (
            f"{type(recipe.make()).__name__}.fit({case.what}) raised {info.value!r}, which does not name {case.argument!r}")


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_model_file_round_trip_is_bit_for_bit(name, i, tmp_path):
    recipe = _case(name, i)
    est = _fitted(recipe)
    loaded = io.load(io.save(est, tmp_path / "model"))
    assert type(loaded) is type(est)
    _assert_same_outputs(recipe.query(loaded), recipe.query(est), f"{name}: query after load")
    # the hyperparameters survive too (random_state aside: it only seeds a new fit, and a
    # Generator cannot be stored; the fitted state it produced is what the file holds)
    for p in _init_params(type(est)):
        if p.name == "random_state":
            continue
        v, w = getattr(est, p.name), getattr(loaded, p.name)
        if hasattr(v, "fit") or (callable(v) and not isinstance(v, type)):
            continue  # nested models: checked through the query
        same = (type(w) is type(v) and np.array_equal(w, v)) if isinstance(v, np.ndarray) or isinstance(w, np.ndarray) \
            else w == v
        assert same, f"{name}: parameter {p.name} is {w!r} after load, {v!r} before"


def _fresh_process_queries(out_path):
    """In a new interpreter, fit every recipe once (in CASES order) and store its query."""
    arrays = {}
    for (name, i), case_id in zip(CASES, IDS):
        recipe = _case(name, i)
        try:
            outputs = _as_list(recipe.query(_fitted(recipe)))
        except Exception:  # the in-process tests report it
            continue
        for k, a in enumerate(outputs):
            arrays[f"{case_id}/{k}"] = a
    np.savez(out_path, **arrays)


@pytest.fixture(scope="module")
def fresh_queries(tmp_path_factory):
    out = tmp_path_factory.mktemp("fresh") / "queries.npz"
    here = Path(__file__).resolve()
    code = (f"import sys; sys.path.insert(0, {str(here.parent)!r}); import {here.stem} as t; "
            f"t._fresh_process_queries({str(out)!r})")
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ.copy(), cwd=str(here.parents[1]), timeout=900)
    with np.load(out, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_same_model_as_in_a_fresh_process(name, i, fresh_queries):
    """What ran before in this process (the other tests: cached solver problems, compiled
    kernels, global RNGs) does not change a fit: the query equals that of a fresh interpreter."""
    recipe = _case(name, i)
    case_id = IDS[CASES.index((name, i))]
    keys = sorted((k for k in fresh_queries if k.rsplit("/", 1)[0] == case_id), key=lambda k: int(k.rsplit("/", 1)[1]))
    assert keys, f"{name}: the fresh process could not fit and query it"
    here = _as_list(recipe.query(_fitted(recipe)))
    assert len(here) == len(keys)
    for a, k in zip(here, keys):
        np.testing.assert_array_equal(a, fresh_queries[k], err_msg=f"{name}: fit in this process vs a fresh one")


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_same_random_state_same_model(name, i, tmp_path):
    recipe = _case(name, i)
    np.random.seed(0)
    random.seed(0)
    a = _fitted(recipe)
    # consume the global generators (and fit something else), then fit again: nothing may
    # depend on them
    np.random.seed(12345)
    np.random.standard_normal(1000)
    random.seed(54321)
    random.random()
    _fitted(RECIPES["probmp.gmm.GaussianMixture"][0])
    b = _fitted(recipe)
    _assert_same_outputs(recipe.query(b), recipe.query(a), f"{name}: refit after consuming global RNGs")
    # the whole fitted state, not only the query
    (_, arrays_a), (_, arrays_b) = a.to_state(), b.to_state()
    assert arrays_a.keys() == arrays_b.keys()
    for key in arrays_a:
        np.testing.assert_array_equal(arrays_b[key], arrays_a[key], err_msg=f"{name}: fitted array {key}")


@pytest.mark.parametrize("name, i", CASES, ids=IDS)
def test_online_learning_is_partial_fit_returning_self(name, i):
    """Online learners have ``partial_fit(...) -> self``; no ``update``-style methods that
    return predictions or flags (ARCHITECTURE.md, "Estimators")."""
    recipe = _case(name, i)
    cls = DISCOVERED[name]
    old = [m for m in ("update", "update_batch", "add_correction") if callable(getattr(cls, m, None))]
    assert not old, f"{cls.__name__} has {old}: online learning is partial_fit(...) -> self"
    if callable(getattr(cls, "partial_fit", None)):
        args, kwargs = recipe.data()
        est = recipe.make()
        assert est.partial_fit(*args, **kwargs) is est
        assert est.partial_fit(*args, **kwargs) is est
        recipe.query(est)
