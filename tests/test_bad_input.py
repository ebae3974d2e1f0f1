"""Property-based bad-input tests: every exported class and function refuses bad input (issue 13).

:func:`exports` walks ``probmp``, ``ds`` and ``robots`` and every public module below them and
lists each class and function named in an ``__all__`` (constants aside). :data:`CASES` maps each
export, by its defining module and qualified name, to cases: a call with one argument made bad
by a hypothesis strategy — NaN/inf, a wrong shape or ndim, empty or single samples, strings,
bools or floats for ints, zero, negative or huge sizes, an unfitted model — and the error it
must raise: ``ValueError`` or ``TypeError`` whose message names the argument
(``sklearn.exceptions.NotFittedError`` for an unfitted model). :data:`NO_INPUT` lists the
exports that take no input at all, each with the reason. :func:`test_every_export_has_a_case`
fails for an export in neither, so a new export needs a case.

Cases that need Drake are marked ``robots``; small fitted models are built once per process
(:func:`fixture`, outside the call's time limit). Hypothesis runs few examples per case (``MAX_EXAMPLES``): the module
runs in well under a minute.
"""

from __future__ import annotations

import contextlib
import functools
import signal
import importlib
import inspect
import pkgutil
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from sklearn.exceptions import NotFittedError

import ds
import probmp
import robots
import ds.cds  # noqa: F401
import ds.scaled  # noqa: F401
import ds.timed  # noqa: F401
import probmp.regression.elm  # noqa: F401
import probmp.regression.plasticity  # noqa: F401
import probmp.regression.readout  # noqa: F401
import probmp.regression.static_reservoir  # noqa: F401
import robots.catch_hold  # noqa: F401
import robots.catch_planner  # noqa: F401
import robots.ik_catch_search  # noqa: F401
import robots.catch_choice  # noqa: F401
import robots.catch_judge  # noqa: F401
import robots.catch_settings  # noqa: F401
import robots.catching  # noqa: F401
import robots.catch_setup  # noqa: F401
import robots.hand  # noqa: F401
import robots.ik_reference  # noqa: F401
import robots.workspace  # noqa: F401

MAX_EXAMPLES = 10
#: seconds one call may take: a bad size that is not refused must not hang the suite. Generous,
#: because on a fresh checkout (no numba cache) a call may compile its kernels first — 5-10 s on
#: a loaded machine — and an alarm that interrupts numba's compiler can leave the process unable
#: to compile again (seen as a crashed worker in CI).
CALL_LIMIT = 60
BAD = (ValueError, TypeError)


# ------------------------------------------------------------------ the exports
def _public_modules():
    for pkg in (probmp, ds, robots):
        yield pkg
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if any(part.startswith("_") for part in info.name.split(".")):
                continue  # private modules (compiled kernels) are not the public API
            yield importlib.import_module(info.name)


def exports() -> dict[str, list[str]]:
    """``"module.qualname"`` of every exported class and function -> the names it is exported as."""
    found: dict[str, list[str]] = {}
    for module in _public_modules():
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if not callable(obj) or inspect.ismodule(obj):
                continue  # constants, tables, modules
            key = f"{getattr(obj, '__module__', module.__name__)}.{getattr(obj, '__qualname__', name)}"
            found.setdefault(key, []).append(f"{module.__name__}.{name}")
    return found


#: every public module, imported here so that the cases reach them as attributes of the packages
PUBLIC_MODULES = list(_public_modules())


# ------------------------------------------------------------------ strategies
def nonfinite(*shape):
    """Float arrays of ``shape`` with at least one NaN, inf or -inf."""
    n = int(np.prod(shape))
    return st.tuples(hnp.arrays(float, shape, elements=st.floats(-2, 2)), st.integers(0, max(n - 1, 0)),
                     st.sampled_from([np.nan, np.inf, -np.inf])).map(_poison)


def _poison(t):
    a, i, v = t
    a = a.copy()
    a.flat[i] = v
    return a


def finite(*shape):
    return hnp.arrays(float, shape, elements=st.floats(-2, 2))


def wrong_shape(*good):
    """Float arrays whose shape differs from ``good`` (other ndim, or another size on an axis)."""
    good = tuple(good)
    shapes = st.lists(st.integers(0, 4), min_size=0, max_size=3).map(tuple).filter(lambda s: s != good)
    return shapes.flatmap(lambda s: hnp.arrays(float, s, elements=st.floats(-2, 2)))


def bad_count(minimum=1, huge=True):
    """Not a count >= ``minimum``: strings, bools, non-integral floats, too small (or huge) ints."""
    options = [st.text(min_size=1, max_size=3), st.booleans(),
               st.floats(0.1, 50.0).filter(lambda v: v != int(v)), st.integers(-10**6, minimum - 1)]
    if huge:
        options.append(st.sampled_from([2**62, 10**18]))
    return st.one_of(options)


def bad_positive(strict=True):
    """Not a finite number > 0 (>= 0): negative (zero), NaN, inf, strings."""
    neg = st.floats(max_value=0.0 if strict else -1e-3, allow_nan=False, allow_infinity=False)
    return st.one_of(neg, st.sampled_from([np.nan, np.inf, -np.inf]), st.text(min_size=1, max_size=4),
                     st.none())


def nonfinite_scalar():
    return st.sampled_from([np.nan, np.inf, -np.inf])


def strings():
    return st.text(min_size=1, max_size=6).filter(lambda s: s.strip() != "")


def not_callable():
    return st.one_of(st.integers(), st.text(max_size=4), st.none())


# ------------------------------------------------------------------ cases
@dataclass
class Case:
    """``call(**drawn)`` must raise ``exc`` whose message contains ``arg``."""
    arg: str | None
    call: Callable
    strategies: dict = field(default_factory=dict)
    exc: tuple = BAD
    robots: bool = False


def C(arg, call, exc=BAD, robots=False, **strategies):
    return Case(arg, call, strategies, exc if isinstance(exc, tuple) else (exc,), robots)


def unfitted(call, robots=False):
    """``call()`` on an unfitted model raises NotFittedError."""
    return Case(None, call, {}, (NotFittedError,), robots)


def fixture(build):
    """A cached model for the cases, built outside the call's time limit.

    The limit is meant for the call under test; a first build (a fit, a numba
    compile on a cold cache) pauses the alarm and restarts it afterwards.
    """
    cached = functools.cache(build)

    @functools.wraps(build)
    def get():
        remaining = signal.alarm(0)
        try:
            return cached()
        finally:
            if remaining:
                signal.alarm(remaining)
    return get


# small models, built once
@fixture
def lin_dynamics():
    from probmp.dynamics import LinearGaussianDynamics
    return LinearGaussianDynamics.from_matrices(np.array([[1.0, 0.01], [0.0, 1.0]]), np.array([[0.0], [0.01]]),
                                                noise_cov=1e-4 * np.eye(2))


@fixture
def viapoint_task():
    from probmp.tasks import ViaPointTask
    return ViaPointTask()


@fixture
def balancing_task():
    from probmp.tasks import BalancingTask
    return BalancingTask()


@fixture
def viapoint_pmp():
    from probmp.experiments.viapoint import optimal_pmp
    return optimal_pmp(viapoint_task())


@fixture
def gmm():
    from probmp.gmm import GaussianMixture
    rng = np.random.default_rng(0)
    return GaussianMixture(2, random_state=0).fit(np.vstack([rng.normal(c, 1.0, (30, 3)) for c in (0.0, 4.0)]))


@fixture
def lwpr():
    from probmp.regression import LWPR
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (60, 2))
    return LWPR(init_D=5.0).fit(X, np.sin(X[:, :1]))


@fixture
def esn():
    from probmp.regression import EchoStateNetwork
    rng = np.random.default_rng(0)
    X = rng.standard_normal((40, 2))
    return EchoStateNetwork(n_reservoir=20, random_state=0).fit(X, np.tanh(X))


@fixture
def demos2d():
    """Three 2-D demonstrations ending at the origin, their velocities."""
    t = np.linspace(0, 1, 30)[:, None]
    X = [(1 - t) ** 2 * np.array([[a, 1.0]]) for a in (1.0, 0.5, -0.5)]
    V = [np.gradient(x, t[:, 0], axis=0) for x in X]
    return X, V


@fixture
def seds():
    from ds.seds import SEDS
    X, V = demos2d()
    return SEDS(n_components=2, refine=False, random_state=0).fit(X, V)


@fixture
def gmr_dynamics():
    from ds.incremental import GMRDynamics
    X, V = demos2d()
    return GMRDynamics(n_components=2, random_state=0).fit(X, V)


@fixture
def throws_and_frames():
    from robots.throws import make_dataset
    return make_dataset("ball", 2, duration=0.3, random_state=0)


@fixture
def flight_model():
    from ds.flight import FlightDynamics
    return FlightDynamics("ballistic").fit(throws_and_frames()[0])


@fixture
def wam():
    return robots.load("barrett_wam")


def _lin_field(X):
    return -np.asarray(X)


class _Linear(ds.DynamicalSystem):
    """ẋ = -x: the smallest DynamicalSystem."""

    def predict(self, X):
        return -np.asarray(X, dtype=float)

    def attractor(self):
        return np.zeros(2)


def _flight_state():
    th = throws_and_frames()[0][0]
    return th.state[0]


_EKF_MODEL = (lambda x, dt: x, lambda x, dt: np.eye(len(x)))


def _acc_batch(q, v, w, *flags):
    """Zero accelerations (p̈, ω̇) of states given as (q, v, w) rows."""
    return np.zeros((len(q), 3)), np.zeros((len(q), 3))


def _acc_scalar(q, v, w):
    return (0.0,) * 6


def _packed():
    return ds.flight.features.FeatureScaling.identity().packed()


def _call_method(obj_factory, method, *args, **kwargs):
    return getattr(obj_factory(), method)(*args, **kwargs)


Q = np.array([1.0, 0.0, 0.0, 0.0])

CASES: dict[str, list[Case]] = {
    # ============================================================== probmp
    "probmp.cli.embedded_default_note": [C("stdout", lambda stdout: probmp.cli.embedded_default_note(stdout),
                                          stdout=st.one_of(st.integers(), st.none(), st.lists(st.text())))],
    "probmp.cli.find_figure_scripts": [
        C("folder", lambda folder: probmp.cli.find_figure_scripts(folder),
          folder=strings().map(lambda s: Path("/nonexistent-probmp") / s), exc=(ValueError, TypeError, FileNotFoundError)),
        C("only", lambda only: probmp.cli.find_figure_scripts(Path(__file__).parents[1] / "figures", only=only),
          only=st.lists(st.just("no_such_figure_zz"), min_size=1, max_size=2))],
    "probmp.cli.main": [C("argv", lambda argv: probmp.cli.main(argv), argv=st.one_of(st.integers(), strings()))],
    "probmp.dmp.DMP": [
        C("Y", lambda Y: probmp.DMP(n_dims=2).fit(Y), Y=nonfinite(20, 2)),
        C("n_weights_per_dim", lambda k: probmp.DMP(n_dims=1, n_weights_per_dim=k).fit(np.linspace(0, 1, 20)[:, None]),
          k=bad_count(1, huge=False)),
        C("n_steps", lambda n: probmp.DMP(n_dims=1).fit(np.linspace(0, 1, 20)[:, None]).rollout(n_steps=n),
          n=bad_count(1)),
        unfitted(lambda: probmp.DMP(n_dims=1).rollout())],
    "probmp.dmp_tracking.DMPTrackingParameters": [
        C("dmp", lambda d: probmp.dmp_tracking.DMPTrackingParameters(d, 10), d=not_callable()),
        C("n_steps", lambda n: probmp.dmp_tracking.DMPTrackingParameters(
            probmp.DMP(n_dims=1).fit(np.linspace(0, 1, 20)[:, None]), n), n=bad_count(1))],
    "probmp.dmp_tracking.TrackingPolicy": [
        C("Y", lambda Y: probmp.TrackingPolicy(Y, np.zeros((10, 1))), Y=nonfinite(10, 1)),
        C("kp", lambda kp: probmp.TrackingPolicy(np.zeros((10, 1)), np.zeros((10, 1)), kp=kp), kp=nonfinite_scalar())],
    "probmp.dynamics.LinearGaussianDynamics": [
        C("X", lambda X: probmp.LinearGaussianDynamics().fit(X, np.zeros((10, 1)), np.zeros((10, 2))), X=nonfinite(10, 2)),
        C("U", lambda U: lin_dynamics().predict(np.zeros((3, 2)), U), U=wrong_shape(3, 1)),
        C("alpha", lambda a: probmp.LinearGaussianDynamics(alpha=a).fit(np.ones((10, 2)), np.ones((10, 1)), np.ones((10, 2))),
          a=bad_positive(strict=False)),
        unfitted(lambda: probmp.LinearGaussianDynamics().predict(np.zeros((1, 2)), np.zeros((1, 1))))],
    "probmp.dynamics.LocallyLinearDynamics": [
        C("X", lambda X: probmp.LocallyLinearDynamics(2).fit(X, np.zeros((20, 1)), np.zeros((20, 2))), X=nonfinite(20, 2)),
        C("n_components", lambda k: probmp.LocallyLinearDynamics(k).fit(np.random.default_rng(0).random((20, 2)),
                                                                           np.zeros((20, 1)), np.zeros((20, 2))),
          k=bad_count(1, huge=False)),
        unfitted(lambda: probmp.LocallyLinearDynamics().predict(np.zeros((1, 2)), np.zeros((1, 1))))],
    "probmp.dynamics.transitions": [C("states", lambda s: probmp.dynamics.transitions(s, np.zeros((5, 4, 1))),
                                      s=nonfinite(5, 5, 2))],
    "probmp.elimination.Plan": [C("states", lambda s: probmp.Plan(s, np.zeros((10, 1)), np.zeros((10, 1, 2)), np.zeros((10, 1))),
                                  s=nonfinite(11, 2))],
    "probmp.elimination.closed_loop_moments": [
        C("A", lambda A: probmp.elimination.closed_loop_moments(A, np.zeros((2, 1)), np.zeros(2), np.eye(2),
                                                               np.zeros((5, 1, 2)), np.zeros((5, 1)), np.zeros(2)),
          A=nonfinite(2, 2))],
    "probmp.elimination.posterior_covariances": [
        C("T", lambda T: probmp.elimination.posterior_covariances(None, T, 2, 1), T=bad_count(1))],
    "probmp.elimination.riccati": [C("problem", lambda p: probmp.elimination.riccati(p), p=not_callable())],
    "probmp.elimination.solve": [C("problem", lambda p: probmp.solve(p), p=not_callable())],
    "probmp.experiments.balancing.BalancingDMP": [C("task", lambda t: probmp.experiments.BalancingDMP(t), t=not_callable())],
    "probmp.experiments.balancing.BalancingPMP": [
        C("dynamics", lambda d: probmp.experiments.BalancingPMP(balancing_task(), d), d=not_callable())],
    "probmp.experiments.balancing.BalancingSettings": [
        C("max_episodes", lambda n: probmp.experiments.BalancingSettings(max_episodes=n), n=bad_count(1))],
    "probmp.experiments.balancing.evaluate": [C("learned", lambda x: probmp.experiments.balancing.evaluate(x), x=not_callable())],
    "probmp.experiments.balancing.learn_balancing": [C("task", lambda t: probmp.experiments.learn_balancing(t), t=not_callable())],
    "probmp.experiments.balancing.learn_dynamics": [
        C("n_episodes", lambda n: probmp.experiments.balancing.learn_dynamics(balancing_task(), n), n=bad_count(1))],
    "probmp.experiments.balancing.objective": [C("task", lambda t: probmp.experiments.balancing.objective(t, None), t=not_callable())],
    "probmp.experiments.balancing.push_sweep": [
        C("strengths", lambda s: probmp.experiments.push_sweep(balancing_task(), lambda: None, s, n_episodes=2),
          s=nonfinite(3))],
    "probmp.experiments.comparison.ComparisonSettings": [
        C("max_episodes", lambda n: probmp.experiments.ComparisonSettings(max_episodes=n), n=bad_count(1))],
    "probmp.experiments.comparison.DMPSearchSpace": [
        C("tracking", lambda t: probmp.experiments.DMPSearchSpace(t, np.zeros(3), 0.1), t=not_callable())],
    "probmp.experiments.comparison.LearnedPrimitives": [
        C("n_explore", lambda n: probmp.experiments.LearnedPrimitives(None, None, None, None, None, n), n=bad_count(0))],
    "probmp.experiments.comparison.PMPSearchSpace": [
        C("x0", lambda x0: probmp.experiments.PMPSearchSpace(viapoint_pmp(), x0, 0.1), x0=nonfinite(2)),
        C("sigma", lambda s: probmp.experiments.PMPSearchSpace(viapoint_pmp(), np.zeros(2), s), s=bad_positive())],
    "probmp.experiments.comparison.episode_objective": [
        C("space", lambda s: probmp.experiments.episode_objective(s, lambda *a: None), s=not_callable())],
    "probmp.experiments.comparison.kind_bounds": [
        C("kinds", lambda k: probmp.experiments.comparison.kind_bounds(k, 0.01, 1.0), k=st.lists(strings(), min_size=1)
          .filter(lambda ks: any(k not in ("time", "target", "precision", "log_precision", "weight", "goal", "gain") for k in ks)))],
    "probmp.experiments.comparison.kind_sigma": [
        C("sigma", lambda s: probmp.experiments.comparison.kind_sigma(["target"], {"target": s}), s=nonfinite_scalar())],
    "probmp.experiments.comparison.learn_both": [
        C("task", lambda t: probmp.experiments.learn_both(t, None, None, None, None, 1, (0, 1)), t=not_callable())],
    "probmp.experiments.viapoint.ViaPointDMP": [C("task", lambda t: probmp.experiments.ViaPointDMP(t), t=not_callable())],
    "probmp.experiments.viapoint.ViaPointPMP": [
        C("dynamics", lambda d: probmp.experiments.ViaPointPMP(viapoint_task(), d), d=not_callable())],
    "probmp.experiments.viapoint.ViaPointSettings": [
        C("max_episodes", lambda n: probmp.experiments.ViaPointSettings(max_episodes=n), n=bad_count(1))],
    "probmp.experiments.viapoint.evaluate": [C("learned", lambda x: probmp.experiments.viapoint.evaluate(x), x=not_callable())],
    "probmp.experiments.viapoint.learn_dynamics": [
        C("n_episodes", lambda n: probmp.experiments.viapoint.learn_dynamics(viapoint_task(), n), n=bad_count(1))],
    "probmp.experiments.viapoint.learn_primitives": [C("task", lambda t: probmp.experiments.learn_primitives(t), t=not_callable())],
    "probmp.experiments.viapoint.objective": [C("task", lambda t: probmp.experiments.viapoint.objective(t, None), t=not_callable())],
    "probmp.experiments.viapoint.optimal_pmp": [C("task", lambda t: probmp.experiments.optimal_pmp(t), t=not_callable())],
    "probmp.experiments.viapoint.variance_profile": [
        C("positions", lambda p: probmp.experiments.variance_profile(p, 5), p=nonfinite(10, 20, 1)),
        C("via_step", lambda k: probmp.experiments.variance_profile(np.zeros((10, 20, 1)), k), k=bad_count(0))],
    "probmp.factorgraph.LinearQuadraticProblem": [
        C("A", lambda A: probmp.LinearQuadraticProblem(A, np.zeros((2, 1)), R=np.eye(1), x0=np.zeros(2), horizon=5), A=nonfinite(2, 2)),
        C("horizon", lambda h: probmp.LinearQuadraticProblem(np.eye(2), np.zeros((2, 1)), R=np.eye(1), x0=np.zeros(2), horizon=h),
          h=bad_count(1))],
    "probmp.factorgraph.ViaPointCost": [
        C("step", lambda s: probmp.ViaPointCost(s, np.zeros(2), 1.0), s=bad_count(0, huge=False)),
        C("target", lambda t: probmp.ViaPointCost(3, t, 1.0), t=nonfinite(2))],
    "probmp.factorgraph.WhitenedGraph": [
        C("energy_scale", lambda e: probmp.factorgraph.WhitenedGraph(None, np.eye(1), e), e=bad_positive())],
    "probmp.factorgraph.control_key": [C("t", lambda t: probmp.factorgraph.control_key(t), t=bad_count(0, huge=False))],
    "probmp.factorgraph.elimination_ordering": [C("T", lambda T: probmp.factorgraph.elimination_ordering(T), T=bad_count(1))],
    "probmp.factorgraph.state_key": [C("t", lambda t: probmp.factorgraph.state_key(t), t=bad_count(0, huge=False))],
    "probmp.feedback.BatchedFeedbackPolicy": [
        C("gains", lambda K: probmp.BatchedFeedbackPolicy(K, np.zeros((5, 3, 1))), K=nonfinite(5, 3, 1, 2))],
    "probmp.feedback.LinearFeedbackPolicy": [
        C("gains", lambda K: probmp.LinearFeedbackPolicy(K, np.zeros((5, 1)), 0.01), K=nonfinite(5, 1, 2)),
        C("dt", lambda dt: probmp.LinearFeedbackPolicy(np.zeros((5, 1, 2)), np.zeros((5, 1)), dt), dt=bad_positive())],
    "probmp.feedback.check_control_limits": [
        C("control_limits", lambda c: probmp.feedback.check_control_limits(c, 1), c=nonfinite(2))],
    "probmp.filtering.FactorGraphEKF": [
        C("t0", lambda t0: probmp.FactorGraphEKF(_EKF_MODEL, np.eye(2), np.eye(2), backend="numpy")
          .initialize(np.zeros(2), np.eye(2), t0=t0), t0=nonfinite_scalar()),
        C("x0", lambda x0: probmp.FactorGraphEKF(_EKF_MODEL, np.eye(2), np.eye(2), backend="numpy")
          .initialize(x0, np.eye(2)), x0=nonfinite(2)),
        C("process_noise", lambda Qn: probmp.FactorGraphEKF(_EKF_MODEL, Qn, np.eye(2), backend="numpy")
          .initialize(np.zeros(2), np.eye(2)), Qn=nonfinite(2, 2))],
    "probmp.gmm.ConditionalTerms": [
        C("input_means", lambda m: probmp.ConditionalTerms(m, np.ones((2, 1, 1)), np.zeros((2, 1)), np.zeros((2, 1, 1)),
                                                          np.zeros(2), np.ones((2, 1, 1))), m=nonfinite(2, 1))],
    "probmp.gmm.Ellipses": [C("widths", lambda w: probmp.gmm.Ellipses(np.zeros((2, 2)), w, np.ones(2), np.zeros(2)),
                              w=nonfinite(2))],
    "probmp.gmm.GaussianMixture": [
        C("X", lambda X: probmp.GaussianMixture(2).fit(X), X=nonfinite(20, 2)),
        C("n_samples", lambda n: gmm().sample(n), n=bad_count(0)),
        C("X", lambda X: gmm().regress(X, [0]), X=nonfinite(4, 1)),
        C("in_idx", lambda i: gmm().regress(np.zeros((2, 1)), [i]), i=st.sampled_from([3, -4, 10**9])),
        unfitted(lambda: probmp.GaussianMixture(2).log_likelihood(np.zeros((1, 2))))],
    "probmp.inference.QuadraticCost": [C("R", lambda R: probmp.QuadraticCost(R), R=nonfinite(1, 1))],
    "probmp.inference.finite_difference_jacobians": [
        C("X", lambda X: probmp.inference.finite_difference_jacobians(lambda x, u: x, X, np.zeros((3, 1))), X=nonfinite(3, 2))],
    "probmp.inference.iterative_plan": [
        C("x0", lambda x0: probmp.iterative_plan(lin_dynamics(), probmp.QuadraticCost(np.eye(1)), x0, 5), x0=nonfinite(2)),
        C("T", lambda T: probmp.iterative_plan(lin_dynamics(), probmp.QuadraticCost(np.eye(1)), np.zeros(2), T), T=bad_count(1))],
    "probmp.inference.rollout_mean": [
        C("x0", lambda x0: probmp.inference.rollout_mean(lin_dynamics(), x0, np.zeros((5, 1))), x0=nonfinite(2))],
    "probmp.io.load": [
        C("path", lambda p: probmp.io.load(p), p=strings().map(lambda s: "/nonexistent-probmp/" + s + ".npz"),
          exc=(ValueError, TypeError, FileNotFoundError)),
        C("path", lambda p: probmp.io.load(p), p=st.one_of(st.integers(), st.none()))],
    "probmp.io.pack": [C("model", lambda m: probmp.io.pack(m, "m"), m=st.one_of(st.integers(), st.text(), st.none()))],
    "probmp.io.register": [C("cls", lambda c: probmp.io.register(c), c=st.one_of(st.integers(), st.text(), st.none()))],
    "probmp.io.save": [C("model", lambda m: probmp.io.save(m, "/tmp/probmp-bad-input.npz"), m=st.one_of(st.integers(), st.text()))],
    "probmp.io.unpack": [C("entry", lambda e: probmp.io.unpack(e, {}, "m"), e=st.one_of(st.integers(), st.text(), st.none()))],
    "probmp.linalg.broadcast_time": [
        C("myx", lambda x: probmp.linalg.broadcast_time(x, "myx", 5, (2,)), x=st.one_of(nonfinite(2), wrong_shape(2).filter(
            lambda a: a.shape not in ((2,), (5, 2), (1, 2), ()))))],
    "probmp.linalg.check_indices": [C("myidx", lambda i: probmp.linalg.check_indices(i, 3, "myidx"),
                                      i=st.one_of(st.lists(st.integers(3, 100), min_size=1), st.just([0, 0]), st.just([1.5])))],
    "probmp.linalg.eig_psd": [C("myM", lambda M: probmp.linalg.eig_psd(M, "myM"), M=st.one_of(nonfinite(2, 2), wrong_shape(2, 2)))],
    "probmp.linalg.linear_rows": [C("myrows", lambda s: probmp.linalg.linear_rows(s, np.eye(2), np.ones(2), np.ones(2), "myrows"),
                                    s=nonfinite(2))],
    "probmp.linalg.psd_factor": [C("myC", lambda M: probmp.linalg.psd_factor(M, "myC"), M=st.one_of(nonfinite(2, 2), wrong_shape(2, 2)))],
    "probmp.linalg.sqrt_psd": [C("myM", lambda M: probmp.linalg.sqrt_psd(M, "myM"), M=st.one_of(nonfinite(2, 2), wrong_shape(2, 2)))],
    "probmp.pmp.PlanningMovementPrimitive": [
        C("dt", lambda dt: probmp.PlanningMovementPrimitive(lin_dynamics(), [], 1.0, dt, 10).plan(np.zeros(2)), dt=bad_positive()),
        C("horizon", lambda h: probmp.PlanningMovementPrimitive(lin_dynamics(), [], 1.0, 0.01, h).plan(np.zeros(2)),
          h=bad_count(1)),
        C("x0", lambda x0: viapoint_pmp().plan(x0), x0=st.one_of(nonfinite(2), wrong_shape(2))),
        C("theta", lambda th: viapoint_pmp().with_theta(th), th=st.sampled_from([np.nan, np.inf]).map(
            lambda v: np.where(np.arange(len(viapoint_pmp().get_theta())) == 0, v, viapoint_pmp().get_theta())))],
    "probmp.pmp.ViaPoint": [C("time", lambda t: probmp.ViaPoint(t, [0.0], 1.0), t=nonfinite_scalar()),
                            C("precision", lambda p: probmp.ViaPoint(0.3, [0.0], p), p=st.sampled_from([-1.0, np.nan, np.inf]))],
    "probmp.policy_search.PolicySearch": [
        C("x0", lambda x0: probmp.PolicySearch(lambda th: 0.0, x0, 0.1, max_episodes=10).run(), x0=nonfinite(2)),
        C("sigma0", lambda s: probmp.PolicySearch(lambda th: 0.0, np.zeros(2), s, max_episodes=10).run(), s=bad_positive()),
        C("max_episodes", lambda n: probmp.PolicySearch(lambda th: 0.0, np.zeros(2), 0.1, max_episodes=n).run(),
          n=bad_count(1, huge=False))],
    "probmp.policy_search.PolicySearchResult": [
        C("n_episodes", lambda n: probmp.policy_search.PolicySearchResult(np.zeros(2), np.zeros(2), 0.0, np.zeros((1, 2)),
                                                                          np.zeros(1), n, 1), n=bad_count(0))],
    "probmp.regression.esn.EchoStateNetwork": [
        C("X", lambda X: probmp.EchoStateNetwork(n_reservoir=10).fit(X, np.zeros((20, 1))), X=nonfinite(20, 2)),
        C("u", lambda u: esn().step(np.zeros(20), u), u=st.one_of(nonfinite(2), wrong_shape(2))),
        C("n_reservoir", lambda n: probmp.EchoStateNetwork(n_reservoir=n).fit(np.zeros((20, 2)), np.zeros((20, 1))),
          n=bad_count(1)),
        unfitted(lambda: probmp.EchoStateNetwork().predict(np.zeros((2, 2))))],
    "probmp.regression.lwpr.LWPR": [
        C("n_epochs", lambda n: probmp.LWPR().fit(np.zeros((5, 1)), np.zeros((5, 1)), n_epochs=n), n=bad_count(1)),
        C("X", lambda X: lwpr().predict(X), X=st.one_of(nonfinite(3, 2), wrong_shape(3, 2).filter(lambda a: a.shape[-1:] != (2,)))),
        C("Y", lambda Y: probmp.LWPR().partial_fit(np.zeros(2), Y), Y=nonfinite(1)),
        unfitted(lambda: probmp.LWPR().predict(np.zeros((2, 2))))],
    "probmp.regression.lwpr_reference.ReceptiveField": [
        C("c", lambda c: probmp.regression.lwpr_reference.ReceptiveField(
            c, *[np.zeros(1)] * 5, 1.0, 2, *[np.zeros(1)] * 19), c=nonfinite(2))],
    "probmp.regression.lwpr_reference.ReferenceLWPR": [
        C("init_D", lambda D: probmp.regression.lwpr_reference.ReferenceLWPR(D, np.ones((1, 1)), np.ones(1), np.ones(1)),
          D=nonfinite(1, 1))],
    "probmp.regression.lwpr_reference.new_model": [
        C("n_in", lambda n: probmp.regression.lwpr_reference.new_model(n, 1), n=bad_count(1))],
    "probmp.regression.lwpr_reference.predict": [
        C("X", lambda X: probmp.regression.lwpr_reference.predict(probmp.regression.lwpr_reference.new_model(2, 1), X),
          X=nonfinite(3, 2))],
    "probmp.regression.lwpr_reference.update": [
        C("x", lambda x: probmp.regression.lwpr_reference.update(probmp.regression.lwpr_reference.new_model(2, 1), x, np.zeros(1)),
          x=st.one_of(nonfinite(2), wrong_shape(2)))],
    "probmp.rotations.quat_angle": [C("a", lambda a: probmp.rotations.quat_angle(a, Q), a=st.one_of(nonfinite(4), wrong_shape(4).filter(lambda a: a.shape[-1:] != (4,))))],
    "probmp.rotations.quat_conjugate": [C("q", lambda q: probmp.rotations.quat_conjugate(q), q=wrong_shape(4).filter(lambda a: a.shape[-1:] != (4,)))],
    "probmp.rotations.quat_exp": [C("v", lambda v: probmp.rotations.quat_exp(v), v=st.one_of(nonfinite(3), wrong_shape(3).filter(lambda a: a.shape[-1:] != (3,))))],
    "probmp.rotations.quat_log": [C("q", lambda q: probmp.rotations.quat_log(q), q=st.one_of(nonfinite(4), st.just(np.zeros(4))))],
    "probmp.rotations.quat_multiply": [C("b", lambda b: probmp.rotations.quat_multiply(Q, b), b=st.one_of(nonfinite(4), wrong_shape(4).filter(lambda a: a.shape[-1:] != (4,))))],
    "probmp.rotations.quat_multiply_exp_scalar": [
        C("a", lambda a: probmp.rotations.quat_multiply_exp_scalar(Q, a, 0.0, 0.0), a=st.one_of(nonfinite_scalar(), strings()))],
    "probmp.rotations.quat_normalize": [C("q", lambda q: probmp.rotations.quat_normalize(q),
                                          q=st.one_of(st.just(np.zeros(4)), st.just(np.zeros((3, 4))), nonfinite(4)))],
    "probmp.rotations.quat_normalize_scalar": [C("q", lambda q: probmp.rotations.quat_normalize_scalar(q),
                                                 q=st.one_of(st.just(np.zeros(4)), nonfinite(4)))],
    "probmp.rotations.quat_to_matrix": [C("q", lambda q: probmp.rotations.quat_to_matrix(q),
                                          q=st.one_of(nonfinite(4), st.just(np.zeros(4)), wrong_shape(4).filter(lambda a: a.shape[-1:] != (4,))))],
    "probmp.rotations.quat_to_matrix_scalar": [
        C("qw", lambda w: probmp.rotations.quat_to_matrix_scalar(w, 0.0, 0.0, 0.0), w=st.one_of(nonfinite_scalar(), strings()))],
    "probmp.rotations.rotate": [C("v", lambda v: probmp.rotations.rotate(Q, v), v=st.one_of(nonfinite(3), wrong_shape(3).filter(lambda a: a.shape[-1:] != (3,))))],
    "probmp.tasks.balancing.BalancingRollouts": [
        C("states", lambda s: probmp.tasks.BalancingRollouts(s, *[np.zeros(2)] * 8), s=nonfinite(2, 3, 8))],
    "probmp.tasks.balancing.BalancingTask": [
        C("dt", lambda dt: probmp.tasks.BalancingTask(dt=dt), dt=bad_positive()),
        C("n_episodes", lambda n: balancing_task().rollout(lambda t, x: np.zeros((len(x), 4)), n), n=bad_count(1))],
    "probmp.tasks.episode_checks.check_rollout": [
        C("policy", lambda p: probmp.tasks.episode_checks.check_rollout(p, 1), p=not_callable()),
        C("n_episodes", lambda n: probmp.tasks.episode_checks.check_rollout(lambda t, x: x, n), n=bad_count(1))],
    "probmp.tasks.episode_checks.initial_states": [
        C("x0", lambda x0: probmp.tasks.episode_checks.initial_states(x0, np.zeros(2), 3, 2), x0=nonfinite(2))],
    "probmp.tasks.episode_checks.per_episode": [
        C("myvalue", lambda v: probmp.tasks.episode_checks.per_episode(v, "myvalue", 3), v=st.one_of(nonfinite(3), wrong_shape(3).filter(
            lambda a: a.shape not in ((), (1,), (3,)))))],
    "probmp.tasks.episode_checks.policy_output": [
        C("policy", lambda out: probmp.tasks.episode_checks.policy_output(lambda t, x: out, 0, np.zeros((2, 2)), 1),
          out=st.one_of(nonfinite(2, 1), wrong_shape(2, 1)))],
    "probmp.tasks.viapoint.ViaPointRollouts": [
        C("positions", lambda p: probmp.tasks.ViaPointRollouts(p, np.zeros((2, 5)), np.zeros((2, 4)), np.zeros(2), np.zeros(5)),
          p=nonfinite(2, 5))],
    "probmp.tasks.viapoint.ViaPointTask": [
        C("dt", lambda dt: probmp.tasks.ViaPointTask(dt=dt), dt=bad_positive()),
        C("n_episodes", lambda n: viapoint_task().rollout(lambda t, x: np.zeros((len(x), 1)), n), n=bad_count(1))],
    "probmp.validation.check_array": [C("myarg", lambda x: probmp.validation.check_array(x, "myarg"),
                                        x=st.one_of(nonfinite(3), strings(), st.just(np.zeros(0))))],
    "probmp.validation.check_demos": [C("mydemos", lambda d: probmp.validation.check_demos(d, "mydemos"),
                                        d=st.one_of(st.just([]), nonfinite(5, 2).map(lambda a: [a]), st.just([np.zeros((1, 2))])))],
    "probmp.validation.check_fitted": [unfitted(lambda: probmp.validation.check_fitted(probmp.GaussianMixture(), "means_"))],
    "probmp.validation.check_int": [C("myint", lambda v: probmp.validation.check_int(v, "myint", minimum=1), v=bad_count(1, huge=False))],
    "probmp.validation.check_positive": [C("mypos", lambda v: probmp.validation.check_positive(v, "mypos"), v=bad_positive())],
    "probmp.validation.check_random_state": [
        C("random_state", lambda r: probmp.validation.check_random_state(r), r=st.one_of(strings(), st.floats(), st.booleans()))],
    "probmp.validation.check_spd": [C("myS", lambda S: probmp.validation.check_spd(S, "myS"),
                                      S=st.one_of(nonfinite(2, 2), st.just(-np.eye(2)), st.just(np.array([[1.0, 2.0], [0.0, 1.0]]))))],
    # ============================================================== ds
    "ds.base.DynamicalSystem": [
        C("x0", lambda x0: _Linear().rollout(x0, 0.01, 5), x0=st.one_of(nonfinite(2), wrong_shape(2).filter(lambda a: a.shape[-1:] != (2,)))),
        C("dt", lambda dt: _Linear().rollout(np.ones(2), dt, 5), dt=bad_positive()),
        C("n_steps", lambda n: _Linear().rollout(np.ones(2), 0.01, n), n=bad_count(0)),
        C("method", lambda m: _Linear().rollout(np.ones(2), 0.01, 5, method=m), m=strings().filter(lambda s: s not in ("euler", "rk4")))],
    "ds.base.euler_step": [C("X", lambda X: ds.base.euler_step(_lin_field, X, 0.01), X=nonfinite(3, 2)),
                           C("dt", lambda dt: ds.base.euler_step(_lin_field, np.ones((3, 2)), dt), dt=bad_positive())],
    "ds.base.rk4_step": [C("X", lambda X: ds.base.rk4_step(_lin_field, X, 0.01), X=nonfinite(3, 2)),
                         C("dt", lambda dt: ds.base.rk4_step(_lin_field, np.ones((3, 2)), dt), dt=bad_positive())],
    "ds.datasets.embedded.embedded_names": [C("kind", lambda k: ds.datasets.embedded_names(k), k=strings().filter(lambda s: s not in ("all", "single", "multi")))],
    "ds.datasets.embedded.generate_demonstration": [
        C("pattern", lambda p: ds.datasets.embedded.generate_demonstration(p, np.random.default_rng(0)), p=st.one_of(strings(), st.integers()))],
    "ds.datasets.embedded.load_embedded": [C("name", lambda n: ds.load_embedded(n), n=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
    "ds.datasets.handwriting.HandwritingData": [C("source", lambda s: ds.datasets.HandwritingData(s), s=strings().filter(lambda s: s not in ("lasa", "embedded")))],
    "ds.datasets.handwriting.handwriting_data": [C("require_lasa", lambda r: ds.handwriting_data(require_lasa=r), r=st.one_of(strings(), st.integers(2, 9)))],
    "ds.datasets.lasa.LasaShape": [C("dt", lambda dt: ds.datasets.LasaShape("x", [np.zeros((5, 2))], [np.zeros((5, 2))], [np.zeros((5, 2))],
                                                                        [np.arange(5.0)], dt, (0.1,), np.zeros(2)), dt=bad_positive())],
    "ds.datasets.lasa.find_lasa_file": [C("name", lambda n: ds.datasets.find_lasa_file(n, download=False),
                                          n=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
    "ds.datasets.lasa.lasa_names": [C("kind", lambda k: ds.datasets.lasa_names(k), k=strings().filter(lambda s: s not in ("all", "single", "multi")))],
    "ds.datasets.lasa.load_lasa": [C("name", lambda n: ds.load_lasa(n, download=False), n=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
    "ds.flight.derivatives.estimate_derivatives": [
        C("position", lambda p: ds.flight.estimate_derivatives(np.arange(30) / 120, p, np.tile(Q, (30, 1))), p=st.one_of(nonfinite(30, 3), wrong_shape(30, 3))),
        C("window", lambda w: ds.flight.estimate_derivatives(np.arange(30) / 120, np.zeros((30, 3)), np.tile(Q, (30, 1)), window=w),
          w=st.one_of(bad_count(1), st.sampled_from([2, 4, 1001])))],
    "ds.flight.evaluation.evaluate_predictions": [
        C("horizons", lambda h: ds.flight.evaluate_predictions({"ballistic": flight_model()}, flight_model(), *throws_and_frames(),
                                                               horizons=h), h=st.one_of(nonfinite(2), st.just((-0.1,))))],
    "ds.flight.experiment.fit_models": [C("models", lambda m: ds.flight.experiment.fit_models(throws_and_frames()[0], models=m),
                                          m=st.lists(strings().map(lambda s: "zz" + s), min_size=1, max_size=2))],
    "ds.flight.experiment.n_throws": [C("quick", lambda q: ds.flight.experiment.n_throws(q), q=st.one_of(strings(), st.integers(2, 9), st.none()))],
    "ds.flight.experiment.regressor_options": [C("quick", lambda q: ds.flight.experiment.regressor_options(q), q=st.one_of(strings(), st.integers(2, 9), st.none()))],
    "ds.flight.features.FeatureScaling": [
        C("U", lambda U: ds.flight.features.FeatureScaling.fit(U, np.zeros((10, 6))), U=nonfinite(10, 6)),
        C("u_scale", lambda s: ds.flight.features.FeatureScaling(np.zeros(6), s, np.zeros(6), np.ones(6), np.zeros(6), np.ones(6)),
          s=st.one_of(nonfinite(6), st.just(np.zeros(6)), wrong_shape(6)))],
    "ds.flight.features.object_frame_inputs": [
        C("q", lambda q: ds.flight.features.object_frame_inputs(q, np.zeros((2, 3)), np.zeros((2, 3))), q=st.one_of(nonfinite(2, 4), wrong_shape(2, 4)))],
    "ds.flight.features.object_frame_targets": [
        C("R", lambda R: ds.flight.features.object_frame_targets(R, np.zeros((2, 6))), R=st.one_of(nonfinite(2, 3, 3), wrong_shape(2, 3, 3)))],
    "ds.flight.integration.Integrator": [C("reference", lambda r: ds.flight.integration.Integrator(r, lambda *a: None), r=not_callable())],
    "ds.flight.integration.integrate_ab2": [
        C("x0", lambda x: ds.flight.integration.integrate_ab2(_acc_batch, x, 0.01, 5), x=st.one_of(nonfinite(2, 13), wrong_shape(2, 13))),
        C("n_steps", lambda n: ds.flight.integration.integrate_ab2(_acc_batch, _flight_state()[None], 0.01, n), n=bad_count(0))],
    "ds.flight.integration.integrate_ab2_scalar": [
        C("dt", lambda dt: ds.flight.integration.integrate_ab2_scalar(_acc_scalar, _flight_state(), dt, 5), dt=bad_positive())],
    "ds.flight.integration.integrate_midpoint": [
        C("dt", lambda dt: ds.flight.integration.integrate_midpoint(_acc_batch, _flight_state()[None], dt, 5), dt=bad_positive())],
    "ds.flight.integration.integrate_midpoint_scalar": [
        C("n_steps", lambda n: ds.flight.integration.integrate_midpoint_scalar(_acc_scalar, _flight_state(), 0.01, n), n=bad_count(0))],
    "ds.flight.integration.midpoint_step": [
        C("dt", lambda dt: ds.flight.integration.midpoint_step(_acc_batch, _flight_state()[None], dt), dt=bad_positive())],
    "ds.flight.integration.symplectic_euler_step": [
        C("x", lambda x: ds.flight.integration.symplectic_euler_step(_acc_batch, x, 0.01), x=st.one_of(nonfinite(2, 13), wrong_shape(2, 13)))],
    "ds.flight.linearization.euler_linearization": [
        C("dt", lambda dt: ds.flight.linearization.euler_linearization(_flight_state(), dt, np.zeros(6), np.zeros((6, 10))), dt=bad_positive())],
    "ds.flight.linearization.model_input": [
        C("x", lambda x: ds.flight.linearization.model_input(x, _packed(), probmp.rotations.rotation_coefficients()), x=st.one_of(nonfinite(13), wrong_shape(13)))],
    "ds.flight.linearization.model_linearization": [
        C("dt", lambda dt: ds.flight.linearization.model_linearization(_flight_state(), dt, np.zeros(6), np.zeros((6, 6)), _packed(), probmp.rotations.rotation_coefficients()),
          dt=bad_positive())],
    "ds.flight.linearization.normalize_quaternion": [
        C("x", lambda x: ds.flight.linearization.normalize_quaternion(x), x=st.one_of(wrong_shape(13), st.just(np.zeros(13))))],
    "ds.flight.linearization.pose_residual": [
        C("z", lambda z: ds.flight.linearization.pose_residual(z, np.r_[np.zeros(3), Q]), z=st.one_of(nonfinite(7), wrong_shape(7)))],
    "ds.flight.model.FlightDynamics": [
        C("dt", lambda dt: flight_model().linearize(_flight_state(), dt), dt=bad_positive()),
        C("dt", lambda dt: flight_model().transition(_flight_state(), dt), dt=bad_positive()),
        C("state", lambda s: flight_model().transition(s, 0.01), s=st.one_of(nonfinite(13), wrong_shape(13))),
        C("throws", lambda t: ds.FlightDynamics("ballistic").fit(t), t=st.one_of(st.just([]), st.integers(), st.lists(st.text(), min_size=1))),
        unfitted(lambda: ds.FlightDynamics("ballistic").transition(np.r_[np.zeros(3), Q, np.zeros(6)], 0.01))],
    "ds.flight.regressors.make_regressor": [C("regressor", lambda r: ds.flight.regressors.make_regressor(r), r=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
    "ds.flight.regressors.base.FlightRegressor": [unfitted(lambda: ds.flight.regressors.BallisticRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.base.subsample": [
        C("max_samples", lambda m: ds.flight.regressors.base.subsample(np.zeros((10, 2)), np.zeros((10, 1)), m, np.random.default_rng(0)),
          m=bad_count(1, huge=False))],
    "ds.flight.regressors.learned.ESNRegressor": [
        C("X", lambda X: ds.flight.regressors.ESNRegressor(n_reservoir=10).fit(X, np.zeros((20, 6))), X=nonfinite(20, 6)),
        unfitted(lambda: ds.flight.regressors.ESNRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.learned.GMRRegressor": [
        C("X", lambda X: ds.flight.regressors.GMRRegressor(n_components=2).fit(X, np.zeros((20, 6))), X=nonfinite(20, 6)),
        unfitted(lambda: ds.flight.regressors.GMRRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.learned.GPRRegressor": [
        C("Y", lambda Y: ds.flight.regressors.GPRRegressor().fit(np.zeros((20, 6)), Y), Y=nonfinite(20, 6)),
        unfitted(lambda: ds.flight.regressors.GPRRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.learned.LWPRRegressor": [
        C("X", lambda X: ds.flight.regressors.LWPRRegressor().fit(X, np.zeros((20, 6))), X=nonfinite(20, 6)),
        unfitted(lambda: ds.flight.regressors.LWPRRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.learned.SVRRegressor": [
        C("X", lambda X: ds.flight.regressors.SVRRegressor().fit(X, np.zeros((20, 6))), X=nonfinite(20, 6)),
        unfitted(lambda: ds.flight.regressors.SVRRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.regressors.physical.BallisticRegressor": [
        C("X", lambda X: ds.flight.regressors.BallisticRegressor().fit(X, np.zeros((20, 6))), X=st.one_of(nonfinite(20, 6), wrong_shape(20, 6)))],
    "ds.flight.regressors.physical.DragRegressor": [
        C("X", lambda X: ds.flight.regressors.DragRegressor().fit(X, np.zeros((20, 6))), X=st.one_of(nonfinite(20, 6), wrong_shape(20, 6))),
        unfitted(lambda: ds.flight.regressors.DragRegressor().predict(np.zeros((1, 6))))],
    "ds.flight.tracker.FlightTracker": [
        C("model", lambda m: ds.FlightTracker(m), m=not_callable()),
        C("z", lambda z: ds.FlightTracker(flight_model(), backend="numpy").update(z, 0.0), z=st.one_of(wrong_shape(7), st.just(np.r_[np.zeros(3), np.zeros(4)]))),
        C("t", lambda t: ds.FlightTracker(flight_model(), backend="numpy").update(np.r_[np.zeros(3), Q], t), t=nonfinite_scalar())],
    "ds.incremental.GMRDynamics": [
        C("X", lambda X: ds.GMRDynamics(2).fit(X, np.zeros((20, 2))), X=nonfinite(20, 2)),
        C("X", lambda X: gmr_dynamics().predict(X), X=st.one_of(nonfinite(3, 2), wrong_shape(3, 2).filter(lambda a: a.shape[-1:] != (2,)))),
        unfitted(lambda: ds.GMRDynamics().predict(np.zeros((1, 2))))],
    "ds.incremental.IncrementalDS": [
        C("base", lambda b: ds.IncrementalDS(b, target=np.zeros(2)).predict(np.ones((1, 2))), b=st.one_of(st.integers(), st.text())),
        C("X", lambda X: ds.IncrementalDS(gmr_dynamics()).partial_fit(X, np.zeros((3, 2))), X=nonfinite(3, 2)),
        C("context", lambda c: ds.IncrementalDS(gmr_dynamics()).fit(np.ones((3, 2)), np.zeros((3, 2)), context=c),
          c=st.one_of(st.lists(st.text()), st.dictionaries(st.text(), st.integers())))],
    "ds.lyapunov.certificate": [C("A", lambda A: ds.lyapunov.certificate(A), A=st.one_of(nonfinite(2, 2), wrong_shape(2, 2).filter(lambda a: a.ndim < 2 or a.shape[-1] != a.shape[-2])))],
    "ds.lyapunov.estimate_lyapunov": [C("X", lambda X: ds.lyapunov.estimate_lyapunov(X, np.zeros((10, 2))), X=nonfinite(10, 2))],
    "ds.lyapunov.lyapunov_derivative": [C("X", lambda X: ds.lyapunov.lyapunov_derivative(_lin_field, X), X=nonfinite(3, 2))],
    "ds.lyapunov.lyapunov_margins": [C("A", lambda A: ds.lyapunov.lyapunov_margins(A), A=nonfinite(2, 2, 2))],
    "ds.lyapunov.shift_to_margin": [C("margin", lambda m: ds.lyapunov.shift_to_margin(-np.eye(2)[None], np.eye(2), m), m=bad_positive(strict=False))],
    "ds.lyapunov.solve_cvxpy": [C("problem", lambda p: ds.lyapunov.solve_cvxpy(p), p=not_callable())],
    "ds.lyapunov.stable_factors": [C("margin", lambda m: ds.lyapunov.stable_factors(-np.eye(2)[None], np.eye(2), m), m=bad_positive(strict=False))],
    "ds.lyapunov.stable_matrices": [C("margin", lambda m: ds.lyapunov.stable_matrices(np.eye(2)[None], np.zeros((1, 2, 2)), np.eye(2), m),
                                      m=bad_positive(strict=False))],
    "ds.metrics.direction_error": [C("predicted", lambda p: ds.metrics.direction_error(p, np.ones((3, 2))), p=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    "ds.metrics.dtw_distance": [C("a", lambda a: ds.metrics.dtw_distance(a, np.ones((3, 2))), a=st.one_of(nonfinite(3, 2), wrong_shape(3, 2).filter(lambda a: a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0)))],
    "ds.metrics.final_point_error": [C("target", lambda t: ds.metrics.final_point_error(np.ones((3, 2)), t), t=st.one_of(nonfinite(2), wrong_shape(2)))],
    "ds.metrics.flight_errors": [C("truth", lambda t: ds.metrics.flight_errors(np.r_[np.zeros(3), Q][None], t), t=st.one_of(nonfinite(1, 7), wrong_shape(1, 7)))],
    "ds.metrics.swept_error_area": [C("n_points", lambda n: ds.metrics.swept_error_area(np.ones((3, 2)), np.ones((3, 2)), n), n=bad_count(2))],
    "ds.metrics.velocity_rmse": [C("observed", lambda o: ds.metrics.velocity_rmse(np.ones((3, 2)), o), o=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    "ds.plotting.demo_extent": [C("demos", lambda d: ds.plotting.demo_extent(d), d=st.one_of(st.just([]), nonfinite(5, 2).map(lambda a: [a]))),
                                C("margin", lambda m: ds.plotting.demo_extent([np.ones((5, 2))], m), m=bad_positive(strict=False))],
    "ds.plotting.plot_demos_vs_reproductions": [C("demos", lambda d: ds.plotting.plot_demos_vs_reproductions(d, [np.ones((5, 2))]),
                                                  d=st.one_of(st.just([]), nonfinite(5, 2).map(lambda a: [a])))],
    "ds.plotting.plot_gmm_ellipses": [C("gmm", lambda g: ds.plotting.plot_gmm_ellipses(g), g=not_callable())],
    "ds.plotting.streamplot": [C("extent", lambda e: ds.plotting.streamplot(_lin_field, e), e=st.one_of(nonfinite(4), wrong_shape(4), st.just(np.array([1.0, 0.0, 0.0, 1.0])))),
                               C("n_grid", lambda n: ds.plotting.streamplot(_lin_field, (-1, 1, -1, 1), n_grid=n), n=bad_count(2))],
    "ds.seds.SEDS": [
        C("X", lambda X: ds.SEDS(2, refine=False).fit([X], [np.zeros((10, 2))]), X=nonfinite(10, 2)),
        C("n_components", lambda k: ds.SEDS(k, refine=False).fit(*demos2d()), k=bad_count(1)),
        C("X", lambda X: seds().predict(X), X=st.one_of(nonfinite(3, 2), wrong_shape(3, 2).filter(lambda a: a.shape[-1:] != (2,)))),
        unfitted(lambda: ds.SEDS().predict(np.zeros((1, 2))))],
    "ds.seds_mixture.log_gaussian": [C("x", lambda x: ds.seds_mixture.log_gaussian(x, np.zeros((1, 2)), np.eye(2)[None]), x=nonfinite(3, 2))],
    "ds.seds_mixture.precision_factors": [C("cov", lambda c: ds.seds_mixture.precision_factors(c), c=st.one_of(nonfinite(1, 2, 2), st.just(-np.eye(2)[None])))],
    "ds.seds_mixture.residual_covariances": [C("x", lambda x: ds.seds_mixture.residual_covariances(x, np.zeros((3, 2)), np.ones((3, 1)), -np.eye(2)[None], 1e-6),
                                               x=nonfinite(3, 2))],
    "ds.seds_mixture.responsibilities": [C("x", lambda x: ds.seds_mixture.responsibilities(x, np.zeros(1), np.zeros((1, 2)), np.eye(2)[None]), x=nonfinite(3, 2))],
    "ds.seds_refine.Packer": [C("K", lambda K: ds.seds_refine.Packer(K, 2, False), K=bad_count(1))],
    "ds.seds_refine.refine": [C("max_iter", lambda m: ds.seds_refine.refine(np.ones((3, 2)), -np.ones((3, 2)), np.eye(2), 0.05, np.ones(1), np.zeros((1, 2)),
                                                                         np.eye(2)[None], -np.eye(2)[None], None, "mse", False, m), m=bad_count(0))],
    "ds.seds_refine.refine_objective": [C("theta", lambda t: ds.seds_refine.refine_objective(t, ds.seds_refine.Packer(1, 2, False), np.ones((2, 3)),
                                                                                           -np.ones((2, 3)), np.eye(2), 0.05, "mse"), t=nonfinite(3))],
    "ds.seds_sdp.solve_stable_systems": [C("x", lambda x: ds.seds_sdp.solve_stable_systems(x, np.zeros((3, 2)), np.ones((3, 1)), np.eye(2), 0.05, "CLARABEL"),
                                           x=nonfinite(3, 2))],
    "ds.stabilizer.Stabilized": [
        C("f", lambda f: ds.Stabilized(f, np.zeros(2)).predict(np.ones((1, 2))), f=st.one_of(st.integers(), st.text())),
        C("target", lambda t: ds.Stabilized(_lin_field, t).predict(np.ones((1, 2))), t=nonfinite(2)),
        C("kappa_xi", lambda k: ds.Stabilized(_lin_field, np.zeros(2), kappa_xi=k).predict(np.ones((1, 2))), k=bad_positive(strict=False)),
        C("f", lambda out: ds.Stabilized(lambda X: out, np.zeros(2)).predict(np.ones((3, 2))), out=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    "ds.stabilizer.activation": [C("alpha", lambda a: ds.activation(a, 10.0), a=nonfinite(3)),
                                 C("tau", lambda t: ds.activation(np.zeros(3), t), t=bad_positive())],
    "ds.stabilizer.as_field": [C("myf", lambda f: ds.stabilizer.as_field(f, "myf"), f=not_callable())],
    "ds.stabilizer.check_points": [C("myX", lambda X: ds.stabilizer.check_points(X, 2, "myX"), X=st.one_of(nonfinite(3, 2), wrong_shape(3, 2).filter(lambda a: a.shape[-1:] != (2,))))],
    "ds.stabilizer.check_stabilizer_params": [C("sigma_xi", lambda s: ds.stabilizer.check_stabilizer_params(0.1, 0.1, s, 1.0, 10.0), s=bad_positive())],
    "ds.stabilizer.stabilizing_command": [
        C("fX", lambda fX: ds.stabilizing_command(np.ones((3, 2)), fX, np.zeros(2), 0.1, 0.1, 1.0, 1.0, 10.0), fX=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    # ============================================================== robots
    "robots.chain.KinematicChain": [C("ops", lambda o: robots.chain.KinematicChain(o), o=st.one_of(st.integers(), st.lists(st.integers(), min_size=1))), C("Q", lambda q: robots.chain.KinematicChain([]).evaluate(q), q=st.one_of(nonfinite(2, 7), strings()))],
    "robots.chain.rotations_about_axis": [C("axis", lambda a: robots.chain.rotations_about_axis(a, np.zeros(3)), a=st.one_of(nonfinite(3), wrong_shape(3), st.just(np.zeros(3))))],
    "robots.dh.DHTable": [C("d", lambda d: robots.dh.DHTable((0.0, 0.0), d, (0.0, 0.0), (0.0, 0.0)), d=st.one_of(st.just((0.0,)), st.just((np.nan, 0.0)), st.just(("a", "b"))))],
    "robots.dh.dh_fk": [C("table", lambda t: robots.dh.dh_fk(t, np.zeros(7)), t=st.one_of(strings().map(lambda s: "zz" + s), st.integers())),
                        C("q", lambda q: robots.dh.dh_fk("kuka_lwr4", q), q=st.one_of(nonfinite(7), wrong_shape(7)))],
    "robots.dh.dh_link_transform": [C("theta", lambda t: robots.dh.dh_link_transform(t, 0.1, 0.1, 0.0), t=st.one_of(nonfinite(3), strings()))],
    "robots.icub.adjacent_pairs": [C("plant", lambda p: robots.icub.adjacent_pairs(p, None), p=not_callable())],
    "robots.icub.icub_urdf": [C("model", lambda m: robots.icub.icub_urdf(m), m=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
    "robots.ik.IKInfo": [C("iterations", lambda n: robots.ik.IKInfo(True, 0.0, 0.0, n, 0), n=bad_count(0))],
    "robots.ik.damped_pinv_solve": [C("J", lambda J: robots.ik.damped_pinv_solve(J, np.zeros(6)), J=st.one_of(nonfinite(6, 7), wrong_shape(6, 7)))],
    "robots.ik.damped_pinv_solve_svd": [C("e", lambda e: robots.ik.damped_pinv_solve_svd(np.ones((6, 7)), e), e=st.one_of(nonfinite(6), wrong_shape(6)))],
    "robots.ik.damped_solve_xyz": [C("x", lambda x: robots.ik.damped_solve_xyz(np.ones((3, 7)), x, 0.0, 0.0), x=st.one_of(nonfinite_scalar(), strings()))],
    "robots.ik.dls_velocity": [C("xdot", lambda v: robots.ik.dls_velocity(wam(), wam().home, v), robots=True, v=st.one_of(nonfinite(3), wrong_shape(3)))],
    "robots.ik.rotation_error": [C("R", lambda R: robots.ik.rotation_error(np.eye(3), R), R=st.one_of(nonfinite(3, 3), wrong_shape(3, 3)))],
    "robots.ik.solve": [C("target", lambda t: robots.ik.solve(wam(), t), robots=True,
                          t=st.one_of(nonfinite(3), wrong_shape(3).filter(lambda a: a.shape not in ((4, 4), (3,))), st.just(2 * np.eye(4))))],
    "robots.ik.solve_drake": [C("target", lambda t: robots.ik.solve_drake(wam(), t), robots=True, t=st.one_of(nonfinite(3), wrong_shape(3).filter(lambda a: a.shape not in ((4, 4), (3,)))))],
    "robots.placing.experiment_settings": [C("name", lambda n: robots.placing.experiment_settings(n), n=st.one_of(strings().map(lambda s: "zz" + s), st.integers(), st.lists(st.text()))),
                                           C("quick", lambda q: robots.placing.experiment_settings("plate", q), q=st.one_of(strings(), st.integers(), st.none()))],
    "robots.placing.fit_base": [C("X", lambda X: robots.placing.fit_base([X], [np.zeros((10, 3))], n_components=2), X=nonfinite(10, 3)),
                                C("n_components", lambda k: robots.placing.fit_base([np.ones((10, 3))], [np.zeros((10, 3))], k), k=bad_count(1, huge=False))],
    "robots.placing.make_model": [C("base", lambda b: robots.placing.make_model(b), b=st.one_of(st.integers(), st.floats())),
                                  C("target", lambda t: robots.placing.make_model(_lin_field, t), t=st.one_of(nonfinite(3), wrong_shape(3)))],
    "robots.placing.plate_demonstrations": [
        C("scene", lambda s: robots.placing.plate_demonstrations(s, mode="task"), s=not_callable()),
        C("n_demos", lambda n: robots.placing.plate_demonstrations(robots.placing.Scene(), n, mode="task"), n=bad_count(1)),
        C("record_period", lambda p: robots.placing.plate_demonstrations(robots.placing.Scene(), 1, mode="task", record_period=p), p=bad_positive())],
    "robots.placing.reproduce": [
        C("model", lambda m: robots.placing.reproduce(m, np.zeros((1, 3)), mode="task"), m=not_callable()),
        C("starts", lambda s: robots.placing.reproduce(None, s, mode="task"), s=st.one_of(nonfinite(2, 3), wrong_shape(2, 3).filter(lambda a: a.ndim != 2 or a.shape[1] != 3 or len(a) == 0))),
        C("duration", lambda d: robots.placing.reproduce(robots.placing.make_model(_lin_field, np.zeros(3)), np.zeros((1, 3)), mode="task", duration=d), d=bad_positive())],
    "robots.placing.run_experiment": [
        C("mode", lambda m: robots.placing.run_experiment(mode=m), m=st.one_of(strings().filter(lambda s: s not in ("drake", "task")), st.integers())),
        C("n_test", lambda n: robots.placing.run_experiment(mode="task", n_test=n), n=bad_count(1)),
        C("duration", lambda d: robots.placing.run_experiment(mode="task", duration=d), d=bad_positive())],
    "robots.placing.teach_bucket": [
        C("scene", lambda s: robots.placing.teach_bucket(robots.placing.make_model(_lin_field, np.zeros(3)), s, np.zeros((1, 3)), mode="task"), s=not_callable()),
        C("context", lambda c: robots.placing.teach_bucket(robots.placing.make_model(_lin_field, np.zeros(3)), robots.placing.Scene(), np.zeros((1, 3)),
                                                           mode="task", context=c), c=st.one_of(st.integers(), st.none(), st.lists(st.text()))),
        C("control_period", lambda p: robots.placing.teach_bucket(robots.placing.make_model(_lin_field, np.zeros(3)), robots.placing.Scene(),
                                                                  np.zeros((1, 3)), mode="task", control_period=p), p=bad_positive())],
    "robots.placing_scene.Scene": [
        C("target", lambda t: robots.placing.Scene(target=t), t=st.one_of(nonfinite(3), wrong_shape(3))),
        C("bucket_radius", lambda r: robots.placing.Scene(bucket_radius=r), r=bad_positive()),
        C("n", lambda n: robots.placing.Scene().starts(n), n=bad_count(0)),
        C("X", lambda X: robots.placing.Scene().in_wall_zone(X), X=st.one_of(nonfinite(2, 3), wrong_shape(2, 3).filter(lambda a: a.ndim == 0 or a.shape[-1] != 3))),
        C("traj", lambda T: robots.placing.Scene().ends_in_bucket(T), T=st.one_of(nonfinite(4, 3), wrong_shape(4, 3).filter(lambda a: a.ndim != 2 or a.shape[1] != 3 or len(a) == 0)))],
    "robots.placing_scene.bezier_path": [C("via", lambda v: robots.placing.bezier_path(np.zeros(3), v, np.ones(3), 1.0), v=st.one_of(nonfinite(3), wrong_shape(3))),
                                         C("duration", lambda d: robots.placing.bezier_path(np.zeros(3), np.ones(3), np.ones(3), d), d=bad_positive())],
    "robots.placing_scene.teacher_velocity": [C("X", lambda X: robots.placing.teacher_velocity(robots.placing.Scene(), X),
                                                X=st.one_of(nonfinite(2, 3), wrong_shape(2, 3).filter(lambda a: a.ndim > 2 or a.shape[-1:] != (3,) or a.size == 0))),
                                              C("scene", lambda s: robots.placing.teacher_velocity(s, np.zeros((1, 3))), s=not_callable())],
    "robots.plant.Robot": [
        C("name", lambda n: robots.Robot(n, "<robot/>", "ee"), n=st.one_of(st.integers(), st.none(), st.just(""))),
        C("q", lambda q: wam().fk(q), robots=True, q=st.one_of(nonfinite(7), wrong_shape(7).filter(lambda a: a.shape[-1:] != (7,) or a.ndim > 2), strings())),
        C("frame", lambda f: wam().jacobian(wam().home, frame=f), robots=True, f=st.one_of(strings().map(lambda s: "zz" + s), st.integers())),
        C("q", lambda q: wam().bias_torques(q, np.zeros(7)), robots=True, q=st.one_of(nonfinite(7), st.just(np.zeros((2, 7))))),
        C("tau", lambda t: wam().actuation_from_torques(t), robots=True, t=st.one_of(nonfinite(7), wrong_shape(7))),
        C("n", lambda n: wam().random_configurations(n), robots=True, n=bad_count(0)),
        C("margin", lambda m: wam().random_configurations(3, margin=m), robots=True, m=st.one_of(bad_positive(strict=False), st.floats(0.5, 10))),
        C("check_limits", lambda c: wam().fk(wam().home, check_limits=c), robots=True, c=st.one_of(strings(), st.integers(2, 5)))],
    "robots.plant.load": [C("name", lambda n: robots.load(n), n=st.one_of(strings().map(lambda s: "zz" + s), st.integers(), st.lists(st.text())))],
    "robots.render.cylinders": [C("robot", lambda r: robots.render.cylinders(r), r=not_callable())],
    "robots.render.draw": [C("q", lambda q: robots.render.draw(wam(), q), robots=True, q=st.one_of(nonfinite(7), wrong_shape(7)))],
    "robots.sim.SimResult": [C("t", lambda t: robots.sim.SimResult(t, *[np.zeros((2, 7))] * 2, np.zeros((2, 4, 4)), *[np.zeros((2, 3))] * 2, 0.0, 1.0),
                               t=st.one_of(nonfinite(2), wrong_shape(2)))],
    "robots.sim.add_inverse_dynamics": [C("builder", lambda b: robots.sim.add_inverse_dynamics(b, wam(), 100.0, 10.0, None, None), robots=True, b=not_callable())],
    "robots.sim.build_diagram": [C("dt", lambda dt: robots.sim.build_diagram(wam(), robots.sim.linear_ds(np.zeros(3)), dt=dt), robots=True, dt=bad_positive())],
    "robots.sim.linear_ds": [C("target", lambda t: robots.sim.linear_ds(t), t=st.one_of(nonfinite(3), wrong_shape(3))),
                             C("gain", lambda g: robots.sim.linear_ds(np.zeros(3), g), g=bad_positive())],
    "robots.sim.simulate": [C("duration", lambda d: robots.sim.simulate(wam(), robots.sim.linear_ds(np.zeros(3)), d), robots=True, d=bad_positive())],
    "robots.teaching.Babbling": [C("X", lambda X: robots.teaching.Babbling(np.zeros((2, 7)), X, np.zeros((2, 3))), X=st.one_of(nonfinite(2, 4, 4), wrong_shape(2, 4, 4)))],
    "robots.teaching.Demonstration": [C("t", lambda t: robots.teaching.Demonstration(t, *[np.zeros((2, 7))] * 2, *[np.zeros((2, 3))] * 2, np.zeros((2, 7)),
                                                                                     np.zeros((2, 3)), np.zeros((2, 4, 4)), *[np.zeros((2, 3))] * 2),
                                        t=nonfinite(2))],
    "robots.teaching.kinesthetic_teaching": [
        C("robot", lambda r: robots.teaching.kinesthetic_teaching(r, np.zeros((2, 3)), 1.0), r=not_callable()),
        C("duration", lambda d: robots.teaching.kinesthetic_teaching(wam(), np.array([[0.6, 0.0, 0.3], [0.7, 0.0, 0.3]]), d), robots=True, d=bad_positive())],
    "robots.teaching.motor_babbling": [
        C("robot", lambda r: robots.teaching.motor_babbling(r, 10), r=not_callable()),
        C("n_samples", lambda n: robots.teaching.motor_babbling(wam(), n), robots=True, n=bad_count(1)),
        C("margin", lambda m: robots.teaching.motor_babbling(wam(), 5, margin=m), robots=True, m=st.one_of(bad_positive(strict=False), st.floats(0.5, 10)))],
    "robots.teaching.waypoint_path": [C("waypoints", lambda w: robots.teaching.waypoint_path(w, 1.0), w=st.one_of(nonfinite(3, 3), wrong_shape(3, 3).filter(lambda a: a.ndim != 2 or a.shape[1] != 3 or len(a) < 2))),
                                      C("duration", lambda d: robots.teaching.waypoint_path(np.eye(3), d), d=bad_positive())],
    "robots.throws.Measurements": [C("valid", lambda v: robots.throws.Measurements(np.zeros(2), np.zeros((2, 3)), np.zeros((2, 4)), v, np.zeros(2, bool)),
                                     v=st.one_of(wrong_shape(2), st.just(np.ones(2))))],
    "robots.throws.MocapSensor": [C("drop_rate", lambda r: robots.throws.MocapSensor(drop_rate=r), r=st.one_of(bad_positive(strict=False), st.floats(1.0, 10.0))),
                                  C("throw", lambda t: robots.throws.MocapSensor().measure(t), t=not_callable())],
    "robots.throws.ObjectSpec": [C("mass", lambda m: robots.throws.ObjectSpec("x", m, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), m=bad_positive())],
    "robots.throws.Throw": [C("position", lambda p: robots.throws.Throw("ball", np.zeros(2), p, np.tile(Q, (2, 1)), *[np.zeros((2, 3))] * 3),
                              p=st.one_of(nonfinite(2, 3), wrong_shape(2, 3)))],
    "robots.throws.make_dataset": [C("n_throws", lambda n: robots.throws.make_dataset("ball", n, duration=0.1), n=bad_count(1)),
                                   C("sensor", lambda s: robots.throws.make_dataset("ball", 1, duration=0.1, sensor=s), s=st.one_of(st.integers(), strings()))],
    "robots.throws.simulate_throws": [
        C("initial_state", lambda q: robots.throws.simulate_throws("ball", 1, duration=0.1, initial_state=np.r_[0.0, 0, 1.5, 3, 0, 2, q, 0, 0, 0][None]),
          q=st.one_of(st.just(np.zeros(4)), nonfinite(4))),
        C("duration", lambda d: robots.throws.simulate_throws("ball", 1, duration=d), d=st.one_of(bad_positive(), st.just(1e300))),
        C("n_throws", lambda n: robots.throws.simulate_throws("ball", n, duration=0.1), n=bad_count(1)),
        C("obj", lambda o: robots.throws.simulate_throws(o), o=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))],
}

#: exports that take no input: nothing to refuse (the reason for each)
NO_INPUT = {
    "probmp.quick_mode": "no arguments (reads PROBMP_QUICK, where any value is meaningful)",
    "ds.datasets.handwriting.data_required": "no arguments (reads an environment flag)",
    "ds.datasets.handwriting.LasaDataRequiredError": "an exception class: raised, not called with user input",
    "probmp.rotations.hamilton_coefficients": "no arguments (a constant table)",
    "probmp.rotations.rotation_coefficients": "no arguments (a constant table)",
}


# ------------------------------------------------------------------ exports of the wave-2 branches
# (rel-ds: ds.scaled, stabilizer.evaluate_field; learners: ELM, plasticity, readout, static reservoir;
# rel-probmp: check_float, check_output, episode checks; kinematics: chain_for, solve_batch, ...)
CASES.update({
    "ds.scaled.pow2_scale": [C("arrays", lambda a: ds.scaled.pow2_scale(a), a=st.one_of(nonfinite(3), strings()))],
    "ds.scaled.row_norms": [C("X", lambda X: ds.scaled.row_norms(X), X=st.one_of(nonfinite(3, 2), strings()))],
    "ds.scaled.row_scales": [C("X", lambda X: ds.scaled.row_scales(X), X=st.one_of(nonfinite(3, 2), strings()))],
    "ds.scaled.unit_rows": [C("X", lambda X: ds.scaled.unit_rows(X), X=st.one_of(nonfinite(3, 2), strings()))],
    "ds.stabilizer.evaluate_field": [C("myf", lambda out: ds.stabilizer.evaluate_field(lambda X: out, np.ones((3, 2)), "myf"),
                                       out=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    "probmp.regression.elm.ELM": [
        C("X", lambda X: probmp.regression.elm.ELM(n_hidden=10).fit(X, np.zeros((20, 1))), X=nonfinite(20, 2)),
        C("n_hidden", lambda n: probmp.regression.elm.ELM(n_hidden=n).fit(np.zeros((20, 2)), np.zeros((20, 1))), n=bad_count(1)),
        unfitted(lambda: probmp.regression.elm.ELM().predict(np.zeros((2, 2))))],
    "probmp.regression.plasticity.activate": [C("activation", lambda a: probmp.regression.plasticity.activate(np.zeros(3), a),
                                                a=strings().filter(lambda s: s not in ("tanh", "logistic")))],
    "probmp.regression.plasticity.activation_derivative": [
        C("activation", lambda a: probmp.regression.plasticity.activation_derivative(np.zeros(3), a), a=strings().filter(lambda s: s not in ("tanh", "logistic")))],
    "probmp.regression.plasticity.default_target": [C("std", lambda v: probmp.regression.plasticity.default_target("tanh", 0.0, v),
                                                v=bad_positive().filter(lambda v: v is not None))],  # None: the default
    "probmp.regression.plasticity.ip_batch": [C("S", lambda S: probmp.regression.plasticity.ip_batch(S, "tanh"), S=nonfinite(20, 3))],
    "probmp.regression.plasticity.ip_online": [
        C("learning_rate", lambda r: probmp.regression.plasticity.ip_online(np.zeros((20, 3)), np.ones(3), np.zeros(3), "tanh", learning_rate=r),
          r=bad_positive())],
    "probmp.regression.plasticity.ip_step": [
        C("activation", lambda a: probmp.regression.plasticity.ip_step(np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3), a, 0.0, 0.2, 1e-3),
          a=strings().filter(lambda s: s not in ("tanh", "logistic")))],
    "probmp.regression.plasticity.target_moments": [C("std", lambda v: probmp.regression.plasticity.target_moments("tanh", 0.0, v),
                                                v=bad_positive().filter(lambda v: v is not None))],  # None: the default
    "probmp.regression.plasticity.target_quantiles": [C("p", lambda p: probmp.regression.plasticity.target_quantiles(p, "tanh", 0.0, 0.2),
                                                        p=st.one_of(nonfinite(3), st.just(np.array([0.0, 0.5, 1.0]))))],
    "probmp.regression.readout.centered_ridge": [C("H", lambda H: probmp.regression.readout.centered_ridge(H, np.zeros((10, 1))), H=nonfinite(10, 3))],
    "probmp.regression.readout.centered_ridge_blocks": [
        C("blocks", lambda H: probmp.regression.readout.centered_ridge_blocks([(slice(0, 10), H)], np.zeros((10, 1))),
          H=st.one_of(nonfinite(10, 3), st.just(np.zeros((4, 3))))),
        C("Y", lambda Y: probmp.regression.readout.centered_ridge_blocks([(slice(0, 10), np.zeros((10, 3)))], Y), Y=nonfinite(10, 1))],
    "probmp.regression.readout.gcv_ridge": [C("H", lambda H: probmp.regression.readout.gcv_ridge(H, np.zeros((10, 1))), H=nonfinite(10, 3))],
    "probmp.regression.readout.ridge_solve": [C("alpha", lambda a: probmp.regression.readout.ridge_solve(np.ones((10, 3)), np.zeros((10, 1)), a),
                                                a=bad_positive(strict=False))],
    "probmp.regression.static_reservoir.StaticReservoir": [
        C("X", lambda X: probmp.regression.static_reservoir.StaticReservoir(n_hidden=10).fit(X, np.zeros((20, 1))), X=nonfinite(20, 2)),
        C("n_steps", lambda n: probmp.regression.static_reservoir.StaticReservoir(n_hidden=10, n_steps=n).fit(np.zeros((20, 2)), np.zeros((20, 1))),
          n=bad_count(1)),
        unfitted(lambda: probmp.regression.static_reservoir.StaticReservoir().predict(np.zeros((2, 2))))],
    "probmp.regression.static_reservoir.sparse_recurrent": [
        C("density", lambda d: probmp.regression.static_reservoir.sparse_recurrent(np.random.default_rng(0), 10, d, 0.9),
          d=st.one_of(bad_positive(), st.floats(1.01, 10)))],
    "probmp.tasks.episode_checks.check_episodes": [C("n_episodes", lambda n: probmp.tasks.episode_checks.check_episodes(n), n=bad_count(1))],
    "probmp.tasks.episode_checks.check_n_steps": [C("dt", lambda dt: probmp.tasks.episode_checks.check_n_steps(1.0, dt), dt=st.one_of(bad_positive(), st.just(1e-300)))],
    "probmp.validation.check_float": [C("myfloat", lambda v: probmp.validation.check_float(v, "myfloat", minimum=0.0),
                                        v=st.one_of(nonfinite_scalar(), strings(), st.floats(max_value=-1e-3, allow_nan=False, allow_infinity=False)))],
    "probmp.validation.check_output": [C("myf", lambda v: probmp.validation.check_output(v, "myf", (3, 2)), v=st.one_of(nonfinite(3, 2), wrong_shape(3, 2)))],
    "robots.chain.chain_for": [C("robot", lambda r: robots.chain.chain_for(r), r=not_callable()),
                               C("frame", lambda f: robots.chain.chain_for(wam(), f), robots=True, f=strings().map(lambda s: "zz" + s))],
    "robots.ik.IKBatchInfo": [C("success", lambda s: robots.ik.IKBatchInfo(s, np.zeros(2), np.zeros(2), np.zeros(2, int), np.zeros(2, int)),
                                s=st.one_of(wrong_shape(2), strings()))],
    "robots.ik.check_target": [C("target", lambda t: robots.ik.check_target(t), t=st.one_of(nonfinite(3), st.just(2 * np.eye(4)),
                                                                                      wrong_shape(3).filter(lambda a: a.shape not in ((3,), (4, 4)))))],
    "robots.ik.solve_batch": [C("targets", lambda t: robots.ik.solve_batch(wam(), t), robots=True, t=st.one_of(nonfinite(2, 3), st.just(np.zeros((0, 3)))))],
    "robots.ik_reference.solve_reference": [C("target", lambda t: robots.ik_reference.solve_reference(wam(), t), robots=True, t=nonfinite(3))],
})
CASES.update({
    "robots.catch_planner.CatchPlanner": [C("reachable", lambda r: robots.catch_planner.CatchPlanner(r, None), r=not_callable())],
    "robots.catch_planner.candidate_poses": [
        C("times", lambda t: robots.catch_planner.candidate_poses(t, np.tile(np.eye(4), (3, 1, 1))),
          t=st.one_of(nonfinite(3), st.just(np.array([0.2, 0.1, 0.3])), st.just(np.zeros(0)))),
        C("object_poses", lambda X: robots.catch_planner.candidate_poses([0.1, 0.2, 0.3], X),
          X=st.one_of(nonfinite(3, 4, 4), st.just(2 * np.tile(np.eye(4), (3, 1, 1))), wrong_shape(3, 4, 4))),
        C("time_to_reach", lambda r: robots.catch_planner.candidate_poses([0.1, 0.2], np.tile(np.eye(4), (2, 1, 1)),
                                                                           time_to_reach=r),
          r=st.one_of(nonfinite_scalar(), st.just(-0.1)))],
    "robots.ik_catch_search.IKCatchSearch": [C("robot", lambda r: robots.ik_catch_search.IKCatchSearch(r, np.eye(4)[None]), r=not_callable())],
    "robots.throws.throws_toward": [C("n", lambda n: robots.throws.throws_toward("ball", n, [0, 0, 0], [1, 1, 1], [1, 0, 0]),
                                             n=bad_count(1))],
    "robots.workspace.ReachableSpace": [
        C("n_samples", lambda n: robots.workspace.ReachableSpace(n_samples=n).fit(), robots=True, n=bad_count(1)),
        unfitted(lambda: robots.workspace.ReachableSpace().log_likelihood(np.eye(4)[None]))],
    "robots.workspace.GraspableSpace": [
        C("obj", lambda o: robots.workspace.GraspableSpace(obj=o).fit(), o=strings().map(lambda s: "zz" + s)),
        unfitted(lambda: robots.workspace.GraspableSpace().log_likelihood(np.eye(4)[None]))],
    "robots.workspace.babble": [C("n_samples", lambda n: robots.workspace.babble("icub", "right_arm", n), robots=True, n=bad_count(1))],
    "robots.workspace.bic_scores": [C("Z", lambda Z: robots.workspace.bic_scores(Z, [1, 2]), Z=nonfinite(20, 9))],
    "robots.workspace.check_poses": [C("poses", lambda P: robots.workspace.check_poses(P), P=st.one_of(nonfinite(2, 4, 4), wrong_shape(2, 4, 4)))],
    "robots.workspace.features_to_poses": [C("Z", lambda Z: robots.workspace.features_to_poses(Z), Z=nonfinite(2, 9))],
    "robots.workspace.poses_to_features": [C("poses", lambda P: robots.workspace.poses_to_features(P), P=nonfinite(2, 4, 4))],
    "robots.workspace.grasp_demonstrations": [C("n", lambda n: robots.workspace.grasp_demonstrations("hammer", n), n=bad_count(1))],
    "robots.workspace.in_grasp_region": [C("poses", lambda P: robots.workspace.in_grasp_region("hammer", P), P=nonfinite(2, 4, 4))],
    "robots.workspace.outside_poses": [C("positions", lambda X: robots.workspace.outside_poses(X, 5), X=nonfinite(10, 3))],
})
CASES["ds.datasets.lasa.names_of_kind"] = [C("kind", lambda k: ds.datasets.lasa.names_of_kind(k, ["a"], ["b"]),
                                                k=strings().filter(lambda s: s not in ("all", "single", "multi")))]
NO_INPUT["robots.catch_planner.CatchPlan"] = "a result record returned by CatchPlanner.plan, not built from user input"
NO_INPUT["robots.ik_catch_search.IKCatchResult"] = "a result record returned by IKCatchSearch.search, not built from user input"
CASES.update((lambda lwr, scene: {  # robots.redundancy, robots.redundancy_scene, robots.redundancy_study (issue 18)
    "robots.redundancy.explore": [C("duration", lambda d: robots.redundancy.explore(lwr(), scene(), duration=d), robots=True, d=bad_positive())],
    "robots.redundancy.execute": [C("x_des", lambda X: robots.redundancy.execute(lwr(), np.arange(5) * 0.01, X, np.zeros((5, 7))), robots=True,
                                    X=st.one_of(nonfinite(5, 3), st.just(np.tile([3.0, 0.0, 0.3], (5, 1)))))],
    "robots.redundancy.check_path": [C("x_des", lambda X: robots.redundancy.check_path(lwr(), X), robots=True,
                                       X=st.one_of(nonfinite(5, 3), wrong_shape(5, 3).filter(lambda a: a.ndim != 2 or a.shape[1] != 3 or len(a) < 2)))],
    "robots.redundancy.learned_reference": [C("x_des", lambda X: robots.redundancy.learned_reference(lwr(), None, X), robots=True, X=nonfinite(5, 3))],
    "robots.redundancy.dls_reference": [C("x_des", lambda X: robots.redundancy.dls_reference(lwr(), np.arange(5) * 0.01, X), robots=True, X=nonfinite(5, 3))],
    "robots.redundancy.make_learner": [C("name", lambda n: robots.redundancy.make_learner(n), n=strings().filter(lambda s: s not in robots.redundancy.LEARNERS))],
    "robots.redundancy_scene.RedundancyScene": [C("obstacle_size", lambda v: robots.redundancy_scene.RedundancyScene(
        [0.0, 0.0, 1.0], v, [0.0, 1.0, 0.0], scene().taught, scene().heldout), v=st.one_of(nonfinite(3), wrong_shape(3)))],
    "robots.redundancy_scene.Clearance": [C("robot", lambda r: robots.redundancy_scene.Clearance(r, scene()), r=not_callable())],
    "robots.redundancy_scene.teacher_posture": [C("X", lambda X: robots.redundancy_scene.teacher_posture(lwr(), scene(), X), robots=True, X=nonfinite(4, 3))],
    "robots.redundancy_scene.arm_geometry": [C("robot", lambda r: robots.redundancy_scene.arm_geometry(r), r=not_callable())],
    "robots.redundancy_scene.sample_paths": [C("n", lambda n: robots.redundancy_scene.sample_paths(scene().heldout[0], n), n=bad_count(1))],
    "robots.redundancy_study.StudySettings": [C("stride", lambda v: robots.redundancy_study.StudySettings(stride=v), v=bad_count(1))],
    "robots.redundancy_study.study_settings": [C("quick", lambda q: robots.redundancy_study.study_settings(q), q=st.one_of(st.integers(), strings()))],
    "robots.redundancy_study.training_set": [C("stride", lambda v: robots.redundancy_study.training_set(None, v), v=bad_count(1))],
    "robots.redundancy_study.fit_learners": [C("X", lambda X: robots.redundancy_study.fit_learners(X, np.zeros((20, 7)), ("elm",)), X=nonfinite(20, 3))],
    "robots.redundancy_study.split_paths": [C("scene", lambda v: robots.redundancy_study.split_paths(v, None, robots.redundancy_study.StudySettings()),
                                              v=not_callable())],
    "robots.redundancy_study.run_paths": [C("methods", lambda m: robots.redundancy_study.run_paths(lwr(), scene(), {}, None, {}, methods=[m]), robots=True,
                                            m=strings().filter(lambda s: s not in robots.redundancy_study.METHODS))],
    "robots.redundancy_study.summarize": [C("results", lambda r: robots.redundancy_study.summarize(r), r=not_callable())],
    "robots.redundancy_study.teach_and_learn": [C("teach_seconds", lambda v: robots.redundancy_study.teach_and_learn(lwr(), scene(), v, 10), robots=True,
                                                  v=bad_positive())],
})(fixture(lambda: robots.load("kuka_lwr4")), fixture(lambda: robots.redundancy_scene.default_scene())))
NO_INPUT.update({  # issue 18
    "robots.redundancy.Exploration": "a result record returned by robots.redundancy.explore, not built from user input",
    "robots.redundancy.Execution": "a result record returned by robots.redundancy.execute, not built from user input",
    "robots.redundancy_study.PathResult": "a result record returned by robots.redundancy_study.run_paths, not built from user input",
    "robots.redundancy_scene.default_scene": "no arguments (the default work cell)",
    "robots.redundancy_scene.reconfigured_scene": "no arguments (the work cell after the obstacle moved)",
})
NO_INPUT["robots.ik.IKError"] = "an exception class: raised by solve/solve_batch, not called with user input"
CASES.update({  # robots.cameras, robots.pointing (issue 19)
    "robots.cameras.CameraIntrinsics": [C("fx", lambda v: robots.cameras.CameraIntrinsics(fx=v), v=bad_positive())],
    "robots.cameras.eye_pose": [C("torso", lambda X: robots.cameras.eye_pose(X, np.zeros(3)), X=nonfinite(3)),
                                C("eye", lambda e: robots.cameras.eye_pose(np.zeros(3), np.zeros(3), eye=e),
                                  e=strings().filter(lambda e: e not in ("left", "right")))],
    "robots.cameras.StereoEyes": [C("neck", lambda X: robots.cameras.StereoEyes(neck=X), X=st.one_of(nonfinite(3), wrong_shape(3))),
                                  C("pixels", lambda P: robots.cameras.StereoEyes().triangulate(P), P=nonfinite(2, 4))],
    "robots.pointing.Stick": [C("length", lambda v: robots.pointing.Stick(length=v), v=bad_positive(strict=False))],
    "robots.pointing.PointingScene": [C("noise", lambda v: robots.pointing.PointingScene(noise=v), v=bad_positive(strict=False))],
    "robots.pointing.object_positions": [C("n_per_layer", lambda n: robots.pointing.object_positions("test", n_per_layer=n),
                                           n=bad_count(1))],
    "robots.pointing.learner": [C("name", lambda s: robots.pointing.learner(s),
                                  s=strings().filter(lambda s: s not in robots.pointing.LEARNERS)),
                                C("input_scaling", lambda v: robots.pointing.learner("ELM", input_scaling=v), v=bad_positive())],
})
NO_INPUT["robots.pointing.TeachingSet"] = "a result record returned by PointingScene.teach, not built from user input"
CASES.update((lambda arms: {  # robots.dual_arm, robots.bimanual*, ds.limit_cycle (issue 20)
    "robots.dual_arm.DualArm": [C("robot", lambda r: robots.dual_arm.DualArm(r), r=st.one_of(st.integers(), strings()))],
    "robots.dual_arm.Stick": [C("grip", lambda G: robots.dual_arm.Stick(G), G=st.one_of(nonfinite(4, 4), wrong_shape(4, 4), st.just(2 * np.eye(4))))],
    "robots.dual_arm.rotation_angle": [C("R", lambda R: robots.dual_arm.rotation_angle(R),
                                         R=st.one_of(nonfinite(3, 3), wrong_shape(3, 3).filter(lambda a: a.shape[-2:] != (3, 3))))],
    "ds.limit_cycle.LimitCycleDS": [C("X", lambda X: ds.limit_cycle.LimitCycleDS().fit(X, np.ones((40, 3))), X=nonfinite(40, 3)),
                                    C("n_harmonics", lambda n: ds.limit_cycle.LimitCycleDS(n_harmonics=n).fit(np.ones((40, 3)), np.ones((40, 3))),
                                      n=bad_count(0)),
                                    unfitted(lambda: ds.limit_cycle.LimitCycleDS().predict(np.zeros((2, 3))))],
    "robots.bimanual.periodicity": [C("p", lambda p: robots.bimanual.periodicity(p, 0.02), p=st.one_of(nonfinite(20, 3), wrong_shape(20, 3)))],
    "robots.bimanual.segments": [C("p", lambda p: robots.bimanual.segments(p, 0.02), p=st.one_of(nonfinite(20, 3), wrong_shape(20, 3)))],
    "robots.bimanual.analyse": [C("demo", lambda d: robots.bimanual.analyse(d, arms()), robots=True, d=st.one_of(st.integers(), strings()))],
    "robots.bimanual.Modulation": [C("speed", lambda v: robots.bimanual.Modulation(speed=v), v=bad_positive()),
                                   C("shift", lambda d: robots.bimanual.Modulation(shift=d), d=st.one_of(nonfinite(3), wrong_shape(3)))],
    "robots.bimanual_execution.Sequencer": [C("skills", lambda k: robots.bimanual_execution.Sequencer(k), k=not_callable())],
    "robots.bimanual_execution.SeparatedArchitecture": [C("arms", lambda a: robots.bimanual_execution.SeparatedArchitecture(a, None), a=not_callable())],
    "robots.bimanual_execution.HolisticArchitecture": [C("arms", lambda a: robots.bimanual_execution.HolisticArchitecture(a, {}), a=not_callable())],
    "robots.bimanual.learn_skill": [C("demos", lambda d: robots.bimanual.learn_skill(d, None), d=st.sampled_from([[], (), None, 3]))],
    "robots.bimanual.learn_redundancy": [C("demos", lambda d: robots.bimanual.learn_redundancy(d, None), d=st.sampled_from([[], (), None, 3]))],
    "robots.bimanual_execution.evaluate_execution": [C("execution", lambda e: robots.bimanual_execution.evaluate_execution(e, None, None), e=not_callable())],
    "robots.bimanual_execution.blend_poses": [C("T_to", lambda T: robots.bimanual_execution.blend_poses(np.eye(4), T, np.ones(2)), T=nonfinite(2, 4, 4))],
    "robots.bimanual_execution.simulate_in_plant": [C("execution", lambda e: robots.bimanual_execution.simulate_in_plant(e, None), e=not_callable())],
    "robots.bimanual_tutor.Tutor": [C("dt", lambda v: robots.bimanual_tutor.Tutor(dt=v), v=bad_positive())],
    "robots.bimanual_tutor.default_skill": [C("kind", lambda k: robots.bimanual_tutor.default_skill(k),
                                              k=strings().filter(lambda s: s not in robots.bimanual_tutor.SKILL_KINDS))],
    "robots.bimanual_tutor.random_skill": [C("random_state", lambda r: robots.bimanual_tutor.random_skill(r), r=st.sampled_from([-1, "a", 1.5]))],
    "robots.bimanual_experiment.teach_and_learn": [C("n_demos", lambda n: robots.bimanual_experiment.teach_and_learn(n), n=bad_count(1))],
    "robots.bimanual_experiment.draw_placement": [C("rng", lambda r: robots.bimanual_experiment.draw_placement(r), r=not_callable())],
    "robots.bimanual_experiment.reachable": [C("arms", lambda a: robots.bimanual_experiment.reachable(a, {}), a=not_callable())],
    "robots.bimanual_experiment.detection_study": [C("tutor", lambda t: robots.bimanual_experiment.detection_study(t), t=not_callable())],
    "robots.bimanual_experiment.placement_study": [C("setup", lambda k: robots.bimanual_experiment.placement_study(k), k=not_callable())],
    "robots.bimanual_experiment.figure_setup": [C("quick", lambda q: robots.bimanual_experiment.figure_setup(q), q=not_callable())],
})(fixture(lambda: robots.dual_arm.DualArm())))
NO_INPUT.update({  # issue 20: result records, built by the learning phase and the sequencer
    "robots.bimanual.Analysis": "a result record returned by analyse, not built from user input",
    "robots.bimanual.Skill": "a result record returned by learn_skill, not built from user input",
    "robots.bimanual_execution.Execution": "a result record returned by Sequencer.run, not built from user input",
    "robots.bimanual.RedundancyResolution": "a result record returned by learn_redundancy, not built from user input",
    "robots.bimanual_tutor.BimanualDemo": "a result record returned by Tutor.demonstrate, not built from user input",
})
CASES.update({  # robots.workspace wrist centre (issue 16)
    "robots.workspace.wrist_offset": [C("chain", lambda c: robots.workspace.wrist_offset("icub", c), c=strings().map(lambda s: "zz" + s))],
    "robots.workspace.wrist_points": [C("poses", lambda P: robots.workspace.wrist_points(P, np.zeros(3)), P=st.one_of(nonfinite(2, 4, 4), wrong_shape(2, 4, 4))),
                                      C("offset", lambda c: robots.workspace.wrist_points(np.eye(4)[None], c), c=st.one_of(nonfinite(3), wrong_shape(3)))],
})
CASES.update({  # probmp.parallel (issue 21)
    "probmp.parallel.Job": [C("key", lambda k: probmp.parallel.Job(k), k=st.one_of(st.just(object()), nonfinite_scalar(), st.just({"a": 1})))],
    "probmp.parallel.run_jobs": [C("n_jobs", lambda n: probmp.parallel.run_jobs(abs, [1], n_jobs=n, progress=False), n=bad_count(1, huge=False)),
                                 C("fn", lambda f: probmp.parallel.run_jobs(f, [1], progress=False), f=not_callable()),
                                 C("scheduler", lambda s: probmp.parallel.run_jobs(abs, [1], scheduler=s, progress=False),
                                   s=st.one_of(st.integers(), st.just(""), st.just("   ")))],
    "probmp.parallel.job_seed": [C("seed", lambda s: probmp.parallel.job_seed("a", s), s=bad_count(0, huge=False)),
                                 C("key", lambda k: probmp.parallel.job_seed(k), k=st.one_of(nonfinite_scalar(), st.just(object())))],
    "probmp.parallel.worker_local": [C("factory", lambda f: probmp.parallel.worker_local(f), f=not_callable())],
    "probmp.parallel.same_results": [C("ignore", lambda i: probmp.parallel.same_results(1, 1, ignore=i), i=st.one_of(st.integers(), strings()))],
    "probmp.parallel.compare_to_serial": [C("n_jobs", lambda n: probmp.parallel.compare_to_serial(abs, [1], n_jobs=n, progress=False),
                                            n=bad_count(1, huge=False))],
    "probmp.parallel.add_parallel_arguments": [C("parser", lambda p: probmp.parallel.add_parallel_arguments(p), p=not_callable())],
    "probmp.parallel.parallel_options": [C("args", lambda a: probmp.parallel.parallel_options(a), a=not_callable())],
    "probmp.parallel.fork_hazard": [C("threads", lambda t: probmp.parallel.fork_hazard(t), t=st.one_of(st.integers(), strings()))],
})
CASES.update({  # ds.cds, ds.timed, robots.hand, robots.catching (issue 17)
    "ds.cds.CoupledDS": [C("master", lambda m: ds.cds.CoupledDS(m, None, None), m=not_callable())],
    "ds.cds.reach_grasp_demonstrations": [C("n", lambda n: ds.cds.reach_grasp_demonstrations(n), n=bad_count(1))],
    "ds.timed.single_point_field": [C("base", lambda b: ds.timed.single_point_field(b), b=not_callable())],
    "ds.timed.timed_velocity": [C("e", lambda e: ds.timed.timed_velocity(seds(), e, 0.5), e=nonfinite(2))],
    "ds.timed.TimedReach": [C("max_speed", lambda v: ds.timed.TimedReach(seds(), max_speed=v), v=bad_positive()),
                            C("time_left", lambda v: ds.timed.TimedReach(seds()).remaining_fraction(v), v=nonfinite_scalar())],
    "robots.hand.Hand": [C("max_rate", lambda v: robots.hand.Hand("h", "x", ("a",), (1.0,), 0.1, v, 0.05), v=bad_positive())],
    "robots.hand.hand_for": [C("robot", lambda r: robots.hand.hand_for(r), r=strings().map(lambda s: "zz" + s))],
    "robots.catch_settings.CatchSettings": [C("sensor_rate", lambda v: robots.catch_settings.CatchSettings(sensor_rate=v), v=bad_positive())],
    "robots.catching.CatchingSystem": [C("obj", lambda o: robots.catching.CatchingSystem(None, o, None, {}, None, None),
                                         o=strings().map(lambda s: "zz" + s))],
    "robots.catch_setup.build_system": [C("robot_name", lambda r: robots.catch_setup.build_system(r, "hammer"),
                                       r=strings().map(lambda s: "zz" + s))],
    "robots.catch_judge.object_poses": [C("throw", lambda t: robots.catch_judge.object_poses(t), t=not_callable())],
    "robots.catch_setup.ground_truth_catchable": [C("system", lambda s: robots.catch_setup.ground_truth_catchable(s, None, None), s=not_callable())],
    "robots.catch_setup.demo_throw": [C("n_tries", lambda n: robots.catch_setup.demo_throw(None, None, n), n=bad_count(1))],
    "robots.catch_setup.draw_catch": [C("outcome", lambda o: robots.catch_setup.draw_catch(None, None, o), o=not_callable())],
})
NO_INPUT["robots.catch_settings.CatchOutcome"] = "a result record returned by CatchingSystem.run, not built from user input"
CASES.update({  # the catching loop's judge and grasp choice, their own modules (issue 17)
    "robots.catch_judge.CatchJudge": [C("obj", lambda o: robots.catch_judge.CatchJudge(None, o, None, None),
                                        o=strings().map(lambda s: "zz" + s))],
    "robots.catch_judge.object_frames": [C("states", lambda x: robots.catch_judge.object_frames(x), x=nonfinite(2, 13))],
    "robots.catch_choice.CatchChoice": [C("judge", lambda j: robots.catch_choice.CatchChoice(None, None, j, None),
                                          j=not_callable())],
    "robots.catch_choice.rotation_angles": [C("R", lambda R: robots.catch_choice.rotation_angles(R, np.eye(3)[None]),
                                              R=nonfinite(3, 3))],
})
CASES.update({  # the timed reach's per-step checks and the ESN's compiled form (issue 17, timing)
    "ds.timed.TimedReach": CASES["ds.timed.TimedReach"] + [
        C("target", lambda x: ds.timed.TimedReach(seds()).set_target(x, 1.0, 0.0), x=nonfinite(2)),
        C("arrival_time", lambda v: ds.timed.TimedReach(seds()).set_target(np.zeros(2), v, 0.0), v=nonfinite_scalar()),
        C("target_velocity", lambda v: ds.timed.TimedReach(seds()).set_target(np.zeros(2), 1.0, 0.0, v), v=nonfinite(2))],
    "probmp.regression.esn.EchoStateNetwork": CASES["probmp.regression.esn.EchoStateNetwork"] + [
        unfitted(lambda: probmp.EchoStateNetwork(mode="static").static_kernel())],
})
CASES.update({  # robots.sim: the controller's compiled or reference update (issue 17, timing)
    "robots.sim.build_diagram": CASES["robots.sim.build_diagram"] + [
        C("compiled", lambda c: robots.sim.build_diagram(wam(), robots.sim.linear_ds(np.zeros(3)), compiled=c), robots=True,
          c=st.one_of(strings(), st.integers()))],
})
CASES.update({  # robots.catch_setup.ready_posture (issue 17)
    "robots.catch_setup.ready_posture": [C("system", lambda s: robots.catch_setup.ready_posture(s, None), s=not_callable())],
    "robots.catch_judge.object_symmetries": [C("obj", lambda o: robots.catch_judge.object_symmetries(o), o=strings().map(lambda s: "zz" + s))],
})
CASES.update({  # robots.catch_hold: the contact check of a catch (issue 17)
    "robots.catch_hold.HoldSettings": [C("radius", lambda v: robots.catch_hold.HoldSettings((0.0,), (0.0,), v, 0.05, 1.0, 1.0, 0.1, 0.5),
                                         v=bad_positive())],
    "robots.catch_hold.grasp_holds": [C("obj", lambda o: robots.catch_hold.grasp_holds(o, None, None, None, None, 0.03, (0.0, 0.1)),
                                        o=strings().map(lambda s: "zz" + s))],
    "robots.catch_hold.finger_angle": [C("aperture", lambda a: robots.catch_hold.finger_angle(a, 0.06, 0.02, 0.007), a=nonfinite(3))],
    "robots.catch_hold.grasp_geometry": [C("obj", lambda o: robots.catch_hold.grasp_geometry(o), o=strings().map(lambda s: "zz" + s))],
    "robots.catch_hold.palm_box": [
        C("obj", lambda o: robots.catch_hold.palm_box(o, robots.hand.HANDS["icub"], 0.035), o=strings().map(lambda s: "zz" + s)),
        C("grasp_distance", lambda g: robots.catch_hold.palm_box("hammer", robots.hand.HANDS["icub"], g), g=bad_positive())],
    "robots.catch_hold.catch_holds": [C("outcome", lambda o: robots.catch_hold.catch_holds(None, o), o=not_callable())],
    "robots.catch_hold.ArmImpedance": [C("mass", lambda v: robots.catch_hold.ArmImpedance(v, 0.01, 100.0, 20.0, (1.0,) * 3, (1.0,) * 3),
                                         v=bad_positive())],
})
NO_INPUT["robots.catch_hold.HoldResult"] = "a result record returned by grasp_holds, not built from user input"
CASES.update({  # robots.workspace split into robots.pose_features, reachable_space, graspable_space (issue 16)
    **{"robots." + new + "." + name: CASES.pop("robots.workspace." + name) for new, names in {
        "pose_features": ("check_poses", "features_to_poses", "poses_to_features"),
        "reachable_space": ("ReachableSpace", "babble", "bic_scores", "outside_poses", "wrist_offset", "wrist_points"),
        "graspable_space": ("GraspableSpace", "grasp_demonstrations", "in_grasp_region")}.items() for name in names},
    "robots.pose_features.random_rotations": [C("n", lambda n: robots.workspace.random_rotations(n), n=bad_count(0))],
})

CASES.update({  # robots.reachable_space: the reference babbling's check (issue 16)
    "robots.reachable_space.reference_distances": [
        C("Z", lambda Z: robots.reachable_space.reference_distances(Z, np.zeros((5, 9)), 0.1), Z=nonfinite(3, 9)),
        C("reference", lambda R: robots.reachable_space.reference_distances(np.zeros((2, 9)), R, 0.1),
          R=nonfinite(4, 9)),
        C("radius", lambda r: robots.reachable_space.reference_distances(np.zeros((2, 9)), np.zeros((4, 9)), r),
          r=st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(np.nan)))],
})
CASES["robots.reachable_space.reference_distances"] += [  # the point of the hand frame compared (issue 16)
    C("offset", lambda c: robots.reachable_space.reference_distances(np.zeros((2, 9)), np.zeros((4, 9)), 0.1, c),
      c=nonfinite(3))]
CASES["robots.reachable_space.ReachableSpace"] += [
    C("n_reference", lambda n: robots.reachable_space.ReachableSpace(n_samples=200, n_components=2,
                                                                     n_reference=n).fit(), robots=True, n=bad_count(0)),
    C("reference_keep", lambda k: robots.reachable_space.ReachableSpace(n_samples=200, n_components=2, n_reference=50,
                                                                        reference_keep=k).fit(), robots=True,
      k=st.one_of(st.floats(max_value=0.49, allow_nan=False), st.floats(min_value=1.0, allow_infinity=False)))]


# ------------------------------------------------------------------ tests
def test_every_export_has_a_case():
    found = exports()
    missing = sorted(set(found) - set(CASES) - set(NO_INPUT))
    assert not missing, f"exports without a bad-input case in tests/test_bad_input.py: {missing}"
    stale = sorted((set(CASES) | set(NO_INPUT)) - set(found))
    assert not stale, f"cases for names that are not exported (renamed or removed?): {stale}"
    assert not set(CASES) & set(NO_INPUT)
    assert all(CASES[name] for name in CASES)


def _params():
    for name in sorted(CASES):
        for i, case in enumerate(CASES[name]):
            marks = [pytest.mark.robots] if case.robots else []
            yield pytest.param(name, i, id=f"{name}[{i}]", marks=marks)


class CallTimeout(Exception):
    """A call ran past CALL_LIMIT (e.g. a huge size that was not refused)."""


@contextlib.contextmanager
def _time_limit(seconds):
    def _raise(signum, frame):
        raise CallTimeout(f"the call ran past {seconds} s")

    old = signal.signal(signal.SIGALRM, _raise)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _names_argument(message: str, arg: str) -> bool:
    return re.search(r"(?<![A-Za-z0-9_])" + re.escape(arg) + r"(?![A-Za-z0-9_])", message) is not None


def pytest_generate_tests(metafunc):
    """Parametrise the bad-input test with every case, at collection time: after the whole module ran,
    so that a ``CASES.update`` block anywhere in the file (also after the tests) is collected."""
    if metafunc.function is test_bad_input_is_refused_naming_the_argument:
        metafunc.parametrize("name, index", list(_params()))


@settings(max_examples=MAX_EXAMPLES, deadline=None, database=None, derandomize=True,
          phases=(Phase.explicit, Phase.generate),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])
@given(data=st.data())
def test_bad_input_is_refused_naming_the_argument(name, index, data):
    import warnings

    case = CASES[name][index]
    kwargs = {key: data.draw(strategy, label=key) for key, strategy in case.strategies.items()}
    with warnings.catch_warnings(), _time_limit(CALL_LIMIT):
        warnings.simplefilter("ignore")
        try:
            result = case.call(**kwargs)
        except case.exc as err:
            if case.arg is not None:
                assert _names_argument(str(err), case.arg), (
                    f"{name}: {type(err).__name__} does not name {case.arg!r}: {err}")
            else:
                assert "fit" in str(err), f"{name}: NotFittedError should say to fit first: {err}"
            return
        except Exception as err:  # noqa: BLE001 - the wrong kind of error is the failure reported
            raise AssertionError(f"{name}: {case.arg!r} bad -> {type(err).__name__}: {err} "
                                 f"(expected {'/'.join(e.__name__ for e in case.exc)})") from err
    raise AssertionError(f"{name}: accepted a bad {case.arg!r} ({kwargs!r:.300}) and returned {result!r:.200}")
CASES.update({  # ds.clf, ds.stabilizer, ds.lyapunov (issue 22)
    "ds.clf.WSAQF": [
        C("X", lambda X: ds.WSAQF(max_iter=1).fit([X], [np.ones((10, 2))]), X=nonfinite(10, 2)),
        C("n_asymmetric", lambda k: ds.WSAQF(n_asymmetric=k).fit(*demos2d()), k=bad_count(0)),
        unfitted(lambda: ds.WSAQF().value(np.zeros((1, 2))))],
    "ds.clf.CLFDS": [
        C("X", lambda X: ds.CLFDS(2).fit([X], [np.ones((10, 2))]), X=nonfinite(10, 2)),
        C("n_components", lambda k: ds.CLFDS(k).fit(*demos2d()), k=bad_count(1)),
        C("dt", lambda dt: ds.CLFDS(2, n_init=1).fit(*demos2d(), dt=dt),
          dt=bad_positive().filter(lambda v: v is not None)),
        unfitted(lambda: ds.CLFDS().predict(np.zeros((1, 2))))],
    "ds.stabilizer.check_lyapunov": [C("mylyap", lambda v: ds.stabilizer.check_lyapunov(v, "mylyap"),
                                       v=not_callable().filter(lambda v: v is not None))],
    "ds.lyapunov.demonstration_duration": [C("dt", lambda dt: ds.lyapunov.demonstration_duration([np.ones((3, 2))], [np.ones((3, 2))], dt),
                                             dt=bad_positive().filter(lambda v: v is not None))],
    "ds.lyapunov.descending_step": [C("dt", lambda dt: ds.lyapunov.descending_step(
        ds.base.STEP_RULES["euler"], lambda X: -X, np.ones((2, 2)), dt, lambda X: (X * X).sum(1), 0.0, 4),
        dt=st.one_of(nonfinite_scalar(), st.sampled_from([0.0, -0.1])))],
})
CASES.update({  # ds.clf.CLFDS's certified rate (issue 22)
    "ds.clf.CLFDS": CASES["ds.clf.CLFDS"] + [
        C("exponent", lambda b: ds.CLFDS(2, n_init=1, exponent=b).fit(*demos2d()),
          b=st.one_of(bad_positive(), st.floats(1.01, 10.0))),
        C("tolerance", lambda t: ds.CLFDS(2, n_init=1, tolerance=t).fit(*demos2d()),
          t=st.one_of(bad_positive(), st.floats(1.0, 10.0))),
        C("horizon", lambda h: ds.CLFDS(2, n_init=1, horizon=h).fit(*demos2d()), h=bad_positive())],
    "ds.stabilizer.direction_form_field": [
        C("rate", lambda r: ds.stabilizer.direction_form_field(
            np.ones((2, 2)), np.ones((2, 2)), lambda xt, s: (np.ones(2), np.ones((2, 2))), lambda v: np.full(2, r),
            0.1, 1.0, 1.0, bare="gmr"),
          r=st.one_of(st.sampled_from([np.nan, -np.inf]), st.floats(-10.0, -0.01)))],
    "ds.seds.SEDS": CASES["ds.seds.SEDS"] + [
        C("horizon", lambda h: ds.SEDS(2, refine=False, horizon=h).fit(*demos2d()),
          h=bad_positive().filter(lambda v: v is not None))],
    "ds.stabilizer.stabilizing_command": CASES["ds.stabilizer.stabilizing_command"] + [
        C("decay", lambda r: ds.stabilizer.stabilizing_command(np.ones((2, 2)), np.ones((2, 2)), np.zeros(2), 0.1,
                                                               0.1, 1.0, 1.0, 1.0, decay=r),
          r=st.one_of(nonfinite_scalar(), st.floats(-10.0, -0.01)))],
})
CASES.update({  # the shaped certified rate shared by ds.clf.CLFDS and ds.seds.SEDS (issue 22)
    "ds.lyapunov.ShapedRate": [
        C("rho0", lambda r: ds.lyapunov.ShapedRate(r, 1.0, 0.1, 0.25, 2.0), r=bad_positive()),
        C("exponent", lambda b: ds.lyapunov.ShapedRate(1.0, 1.0, 0.1, b, 2.0),
          b=st.one_of(bad_positive(), st.floats(1.01, 10.0))),
        C("horizon", lambda h: ds.lyapunov.ShapedRate.for_horizon(h, 10.0, 1.0, 0.1, 0.25, 2.0), h=bad_positive())],
    "ds.stabilizer.decay_command": [
        C("decay", lambda r: ds.stabilizer.decay_command(np.ones((2, 2)), np.ones((2, 2)), np.ones(2), np.ones((2, 2)),
                                                         r, 0.1, 1.0, 1.0),
          r=st.one_of(st.sampled_from([np.nan, -np.inf]), st.floats(-10.0, -0.01)))],
    "ds.seds.SEDS": CASES["ds.seds.SEDS"] + [
        C("horizon_method", lambda m: ds.SEDS(2, refine=False, horizon_method=m).fit(*demos2d()), m=strings()),
        C("exponent", lambda b: ds.SEDS(2, refine=False, exponent=b).fit(*demos2d()),
          b=st.one_of(bad_positive(), st.floats(1.01, 10.0)))],
})
CASES.update({  # probmp.regression.readout (issue 15)
    "probmp.regression.readout.centered_ridge_stats": [
        C("G", lambda G: probmp.regression.readout.centered_ridge_stats(G, np.zeros((3, 1)), np.zeros(3), np.zeros(3),
                                                                        np.zeros((10, 1)), np.zeros(1)),
          G=st.one_of(nonfinite(3, 3), st.just(np.eye(3)[:2]))),
        C("HtY", lambda B: probmp.regression.readout.centered_ridge_stats(np.eye(3), B, np.zeros(3), np.zeros(3),
                                                                          np.zeros((10, 1)), np.zeros(1)),
          B=st.one_of(nonfinite(3, 1), st.just(np.zeros((2, 1))))),
        C("ridge", lambda r: probmp.regression.readout.centered_ridge_stats(np.eye(3), np.zeros((3, 1)), np.zeros(3),
                                                                            np.zeros(3), np.zeros((10, 1)), np.zeros(1), r),
          r=st.one_of(st.just("loo"), st.just(-1.0), nonfinite_scalar()))],
})
CASES["ds.incremental.IncrementalDS"] += [  # the rate of the stabilizing command (issue 22)
    C("rate", lambda r: ds.IncrementalDS(gmr_dynamics(), rate=r).predict(np.ones((1, 2)), context=None),
      r=bad_positive(strict=False))]
CASES["robots.catch_settings.CatchSettings"] += [  # the IK check of a catch and the reach's gain floor (issue 17)
    C("tau_min", lambda v: robots.catch_settings.CatchSettings(tau_min=v), v=bad_positive()),
    C("verify_tries", lambda n: robots.catch_settings.CatchSettings(verify_tries=n), n=bad_count(1)),
    C("verify_ik", lambda b: robots.catch_settings.CatchSettings(verify_ik=b), b=st.one_of(st.just(1), st.just("yes")))]
_FITTED_CDS = []


def fitted_cds():
    """A small fitted CoupledDS (fitted once)."""
    if not _FITTED_CDS:
        H, F = ds.cds.reach_grasp_demonstrations(3, random_state=0)
        _FITTED_CDS.append(ds.cds.CoupledDS.from_demonstrations(H, F, 0.01, max_iter=5, random_state=0))
    return _FITTED_CDS[0]


CASES.update({  # robots.sim.simulate's reuse of a built diagram, the per-step kernels (issue 17, timing)
    "robots.sim.simulate": CASES["robots.sim.simulate"] + [
        C("reuse", lambda r: robots.sim.simulate(wam(), robots.sim.linear_ds(np.zeros(3)), 0.01, reuse=r), robots=True,
          r=st.one_of(strings(), st.integers())),
        C("ds", lambda f: robots.sim.simulate(wam(), f, 0.01), robots=True, f=not_callable())],
    "robots.sim.timed_rotation_velocity": [
        C("R_target", lambda R: robots.sim.timed_rotation_velocity(R, np.eye(4), 0.5, 1.5, 0.15, 12.0),
          R=st.one_of(nonfinite(3, 3), wrong_shape(3, 3))),
        C("time_left", lambda v: robots.sim.timed_rotation_velocity(np.eye(3), np.eye(4), v, 1.5, 0.15, 12.0),
          v=nonfinite_scalar()),
        C("max_omega", lambda v: robots.sim.timed_rotation_velocity(np.eye(3), np.eye(4), 0.5, 1.5, 0.15, v),
          v=bad_positive())],
    "ds.cds.CoupledDS": CASES["ds.cds.CoupledDS"] + [
        C("n_grid", lambda n: fitted_cds().finger_rate_function(n_grid=n), n=bad_count(2))],
})


CASES.update({  # robots.reachable_space: the wrist-limit reference (issue 16)
    "robots.reachable_space.wrist_axes": [
        C("chain", lambda c: robots.reachable_space.wrist_axes("icub", c), c=strings().map(lambda s: "zz" + s))],
    "robots.reachable_space.wrist_violations": [
        C("W", lambda W: robots.reachable_space.wrist_violations(W, np.eye(3), -np.ones(3), np.ones(3)),
          W=nonfinite(2, 3, 3)),
        C("axes", lambda A: robots.reachable_space.wrist_violations(np.tile(np.eye(3), (2, 1, 1)), A, -np.ones(3),
                                                                     np.ones(3)), A=nonfinite(3, 3)),
        C("upper", lambda u: robots.reachable_space.wrist_violations(np.tile(np.eye(3), (2, 1, 1)), np.eye(3),
                                                                      -np.ones(3), u), u=nonfinite(3))],
    "robots.reachable_space.wrist_reference_distances": [
        C("Z", lambda Z: robots.reachable_space.wrist_reference_distances(Z, np.zeros((5, 12)), 0.1, np.eye(3),
                                                                           -np.ones(3), np.ones(3), np.zeros(3)),
          Z=nonfinite(3, 9)),
        C("reference", lambda R: robots.reachable_space.wrist_reference_distances(
            np.zeros((2, 9)), R, 0.1, np.eye(3), -np.ones(3), np.ones(3), np.zeros(3)), R=nonfinite(4, 12)),
        C("radius", lambda r: robots.reachable_space.wrist_reference_distances(
            np.zeros((2, 9)), np.zeros((4, 12)), r, np.eye(3), -np.ones(3), np.ones(3), np.zeros(3)),
          r=st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(np.nan)))],
})
CASES["robots.reachable_space.ReachableSpace"] += [
    C("reference_kind", lambda k: robots.reachable_space.ReachableSpace(n_samples=200, n_components=2, n_reference=50,
                                                                        reference_kind=k).fit(), robots=True,
      k=strings().map(lambda s: "zz" + s)),
    C("reference_tolerance", lambda t: robots.reachable_space.ReachableSpace(
        n_samples=200, n_components=2, n_reference=50, reference_kind="wrist", reference_tolerance=t).fit(),
      robots=True, t=st.one_of(st.floats(max_value=-1e-3, allow_nan=False), st.floats(min_value=0.51),
                                 nonfinite_scalar()))]


@functools.lru_cache(maxsize=1)
def _planner_spaces():
    """A small fitted reachable and graspable space (the planner's arguments), fitted once."""
    return (robots.reachable_space.ReachableSpace(n_samples=400, n_components=2, random_state=0).fit(),
            robots.graspable_space.GraspableSpace("hammer", n_components=2, random_state=0).fit())


CASES["robots.catch_planner.CatchPlanner"] += [  # the seeds along each grasp component's principal axes (issue 16)
    C("seed_axes", lambda a: robots.catch_planner.CatchPlanner(*_planner_spaces(), seed_axes=a), robots=True,
      a=bad_count(0))]
CASES["robots.catch_settings.CatchSettings"] += [  # the palm-facing check and the re-plans of the catch choice (issue 17)
    C("max_facing", lambda v: robots.catch_settings.CatchSettings(max_facing=v),
      v=st.one_of(st.just(1.5), st.just(-1.01), nonfinite_scalar(), st.just("0.2"))),
    C("replans", lambda n: robots.catch_settings.CatchSettings(replans=n), n=bad_count(0))]
CASES["robots.catch_settings.CatchSettings"] += [  # the planner's move term in the loop (issue 17)
    C("move_weight", lambda v: robots.catch_settings.CatchSettings(move_weight=v), v=bad_positive(strict=False))]


CASES.update({  # robots.reachable_space: the axial wrist-limit reference (issue 16)
    "robots.reachable_space.first_axis": [
        C("chain", lambda c: robots.reachable_space.first_axis("icub", c), c=strings().map(lambda s: "zz" + s))],
    "robots.reachable_space.axial_rows": [
        C("U", lambda U: robots.reachable_space.axial_rows(U, np.eye(4, 3)), U=nonfinite(3, 9)),
        C("frame", lambda F: robots.reachable_space.axial_rows(np.zeros((2, 9)), F), F=nonfinite(4, 3))],
})
CASES["robots.catch_settings.CatchSettings"] += [  # the judge's palm test in the catch choice (issue 17)
    C("into_palm", lambda b: robots.catch_settings.CatchSettings(into_palm=b), b=st.one_of(st.just(1), st.just("yes"))),
    C("look_back", lambda v: robots.catch_settings.CatchSettings(look_back=v),
      v=st.one_of(st.just(0.0), st.just(2.0), nonfinite_scalar(), st.just("0.1")))]
CASES["robots.ik_catch_search.IKCatchSearch"] += [  # search(accept=...), a further condition on reached catches (issue 17's truth)
    C("accept", lambda a: robots.ik_catch_search.IKCatchSearch(robots.load("icub"), np.eye(4)[None]).search(
        [0.5, 0.6], np.tile(np.eye(4), (2, 1, 1)), accept=a), robots=True, a=st.one_of(st.just(3), st.just("f")))]
CASES["robots.plant.Robot"] += [  # the welded model of the joints off a chain (issue 17, timing)
    C("joints", lambda j: wam().locked(wam().home, j), robots=True,
      j=st.one_of(strings().map(lambda s: ["zz" + s]), st.just([]), st.just("joint_1"), st.lists(st.integers(), min_size=1)))]
CASES["robots.sim.simulate"] += [  # the welded joints of a simulation (issue 17, timing)
    C("locked", lambda v: robots.sim.simulate(wam(), robots.sim.linear_ds(np.zeros(3)), 0.01, locked=v), robots=True,
      v=st.one_of(strings().map(lambda s: "zz" + s), st.integers(), st.just(["nope"])))]
CASES["robots.catch_planner.CatchPlanner"] += [  # the reference check of the kept times' other seeds (issue 16)
    C("n_extra", lambda n: robots.catch_planner.CatchPlanner(*_planner_spaces(), n_extra=n), robots=True,
      n=bad_count(0))]
CASES.update({  # robots.reachable_space: the wrist-limit cones that prune the reference search (issue 16)
    "robots.reachable_space.wrist_cone": [
        C("axes", lambda A: robots.reachable_space.wrist_cone(A, np.zeros(3), np.ones(3)), A=nonfinite(3, 3)),
        C("tol", lambda v: robots.reachable_space.wrist_cone(np.eye(3), np.zeros(3), np.ones(3), v),
          v=st.one_of(st.just(-0.1), nonfinite_scalar()))],
})
CASES["robots.catch_settings.CatchSettings"] += [  # the grasp choice's joint-speed check (issue 17)
    C("joint_time", lambda v: robots.catch_settings.CatchSettings(joint_time=v), v=bad_positive(strict=False))]
CASES["robots.ik_catch_search.IKCatchSearch"] += [  # reach(start=...), the catch planner's witness posture first (issue 16)
    C("start", lambda q: robots.ik_catch_search.IKCatchSearch(robots.load("icub"), np.eye(4)[None]).reach(np.eye(4), start=q),
      robots=True, q=st.one_of(st.just(np.zeros(3)), st.just(np.zeros((2, 2)))))]
CASES["robots.catch_settings.CatchSettings"] += [  # the grasp window of the palm test (issue 17)
    C("min_window", lambda v: robots.catch_settings.CatchSettings(min_window=v),
      v=st.one_of(st.just(-0.001), st.just(2.0), nonfinite_scalar(), st.just("0.005"))),
    C("window_span", lambda v: robots.catch_settings.CatchSettings(window_span=v),
      v=st.one_of(st.just(0.0), st.just(1.0), nonfinite_scalar(), st.just("0.02")))]
CASES.update({  # the grasp region's geometry, for the loop's compiled grasp window (issue 17)
    "robots.graspable_space.grasp_region": [
        C("obj", lambda o: robots.workspace.grasp_region(o), o=strings().map(lambda s: "zz" + s))],
})
CASES.update({  # the joints that do not move a frame (simulate's locked="still"; issue 17, timing)
    "robots.sim.still_joints": [
        C("q", lambda q: robots.sim.still_joints(wam(), q), robots=True, q=st.one_of(nonfinite(7), st.just(np.zeros(3))))],
})
_wrist_space = fixture(lambda: robots.reachable_space.ReachableSpace(  # a small wrist-limit reference
    n_samples=200, n_components=2, n_reference=2000, reference_keep=0.9, reference_kind="wrist", random_state=0).fit())
CASES["robots.reachable_space.ReachableSpace"] += [  # the reference check's witness postures (issue 16)
    C("poses", lambda P: _wrist_space().postures(P), robots=True, P=st.one_of(nonfinite(4, 4), st.just(np.zeros((2, 3))))),
    C("witness", lambda w: _wrist_space().witness_configurations(w), robots=True,
      w=st.one_of(st.just(np.zeros(4)), st.just(np.zeros((2, 6))), st.just(np.zeros((1, 2, 5)))))]
CASES["robots.sim.simulate"] += [  # simulate's own step loop or Drake's Simulator (issue 17, timing)
    C("stepping", lambda v: robots.sim.simulate(wam(), robots.sim.linear_ds(np.zeros(3)), 0.01, stepping=v), robots=True,
      v=st.one_of(strings().map(lambda s: "zz" + s), st.integers()))]
