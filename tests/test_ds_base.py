"""Tests of the dynamical-system protocol (ds.base): the one rollout, its rules and its checks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from ds.base import STEP_RULES, DynamicalSystem, euler_step, rk4_step


class LinearDS(DynamicalSystem):
    """ξ̇ = A (ξ − ξ*), the test system with an exact solution ξ(t) = ξ* + exp(tA)(ξ0 − ξ*)."""

    def __init__(self, A, target, method="euler"):
        self.A = A
        self.target = target
        self.method = method

    @property
    def rollout_method(self):
        return self.method

    def attractor(self):
        return np.asarray(self.target, dtype=float)

    def predict(self, X, scale=1.0):
        X = np.atleast_2d(X)
        return scale * (X - self.target) @ np.asarray(self.A).T


def _stable_matrix(rng, d):
    S = rng.normal(size=(d, d))
    return (S - S.T) - np.diag(rng.uniform(0.5, 2.0, d))   # eigenvalues with real part < 0


@settings(max_examples=25, deadline=None)
@given(d=st.integers(1, 4), m=st.integers(1, 5), seed=st.integers(0, 2**32 - 1),
       method=st.sampled_from(["euler", "rk4"]))
def test_rollout_matches_exact_linear_solution(d, m, seed, method):
    """Global error of Euler is O(dt), of RK4 O(dt⁴): halving dt divides it by ~2 resp. ~16."""
    rng = np.random.default_rng(seed)
    A = _stable_matrix(rng, d)
    target = rng.normal(size=d)
    ds = LinearDS(A, target)
    x0 = target + rng.normal(size=(m, d))
    T = 1.0
    exact = target + (x0 - target) @ expm(T * A).T
    errors = []
    for n in (40, 80):
        paths = ds.rollout(x0, dt=T / n, n_steps=n, method=method)
        assert paths.shape == (m, n + 1, d)
        np.testing.assert_array_equal(paths[:, 0], x0)
        errors.append(np.abs(paths[:, -1] - exact).max())
    size = np.abs(x0 - target).max()
    if method == "euler":
        assert errors[1] <= 0.1 * size
        assert errors[1] <= 0.65 * errors[0] + 1e-13
    else:
        assert errors[1] <= 1e-4 * size
        assert errors[1] <= 0.1 * errors[0] + 1e-13


def test_one_step_rules_are_the_textbook_formulas():
    rng = np.random.default_rng(0)
    A = _stable_matrix(rng, 3)
    f = lambda X: X @ A.T  # noqa: E731
    X = rng.normal(size=(4, 3))
    dt = 0.1
    np.testing.assert_array_equal(euler_step(f, X, dt), X + dt * f(X))
    k1 = f(X)
    k2 = f(X + dt / 2 * k1)
    k3 = f(X + dt / 2 * k2)
    k4 = f(X + dt * k3)
    np.testing.assert_allclose(rk4_step(f, X, dt), X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-15)
    # RK4 of a linear system is the 4th-order Taylor polynomial of exp(dt A)
    M = np.eye(3) + dt * A + (dt * A) @ (dt * A) / 2 + np.linalg.matrix_power(dt * A, 3) / 6 \
        + np.linalg.matrix_power(dt * A, 4) / 24
    np.testing.assert_allclose(rk4_step(f, X, dt), X @ M.T, rtol=1e-13, atol=1e-15)
    assert set(STEP_RULES) == {"euler", "rk4"}   # the same rules, unchecked
    np.testing.assert_array_equal(STEP_RULES["euler"](f, X, dt), euler_step(f, X, dt))
    np.testing.assert_array_equal(STEP_RULES["rk4"](f, X, dt), rk4_step(f, X, dt))
    with pytest.raises(ValueError, match="f returned shape"):   # the checked forms check f
        rk4_step(lambda Y: Y[:, :1], X, dt)
    with pytest.raises(ValueError, match="f returned NaN"):
        euler_step(lambda Y: np.full_like(Y, np.nan), X, dt)


def test_shapes_default_method_and_predict_params():
    rng = np.random.default_rng(1)
    ds = LinearDS(_stable_matrix(rng, 2), np.zeros(2), method="rk4")
    one = ds.rollout(np.ones(2), dt=0.01)
    assert one.shape == (1001, 2)
    np.testing.assert_array_equal(one, ds.rollout(np.ones(2), dt=0.01, n_steps=1000, method="rk4", tol=0.0))
    assert not np.array_equal(one, ds.rollout(np.ones(2), dt=0.01, method="euler"))
    many = ds.rollout(np.ones((3, 2)), dt=0.01, n_steps=7)
    assert many.shape == (3, 8, 2)
    np.testing.assert_array_equal(many[0], ds.rollout(np.ones(2), dt=0.01, n_steps=7))
    assert ds.rollout(np.ones(2), dt=0.01, n_steps=0).shape == (1, 2)
    # extra keyword arguments reach predict: scale=2 with dt is scale=1 with 2 dt
    np.testing.assert_allclose(ds.rollout(np.ones(2), dt=0.01, n_steps=5, scale=2.0),
                               ds.rollout(np.ones(2), dt=0.02, n_steps=5), rtol=1e-14)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_tol_stops_once_every_path_is_within_tol(method):
    ds = LinearDS(-np.eye(2), np.array([1.0, -1.0]))
    x0 = np.array([[2.0, -1.0], [1.0, 3.0]])          # distances 1 and 4 from the target
    tol, dt = 0.05, 0.01
    paths = ds.rollout(x0, dt=dt, n_steps=5000, tol=tol, method=method)
    dist = np.linalg.norm(paths - ds.target, axis=2)
    k = paths.shape[1] - 1
    assert k < 5000
    assert np.all(dist[:, -1] <= tol)                   # stopped with every path inside
    assert np.any(dist[:, -2] > tol)                    # and not a step later than needed
    # the near path kept being integrated after it entered: same as without tol
    np.testing.assert_array_equal(paths, ds.rollout(x0, dt=dt, n_steps=k, method=method))
    # ξ(t) = ξ* + e^{-t}(ξ0 − ξ*): the far path enters at t = ln(4 / tol)
    assert k * dt == pytest.approx(np.log(4.0 / tol), abs=0.02)
    # a start already within tol: no step at all
    assert ds.rollout(ds.target + 0.01, dt=dt, tol=tol).shape == (1, 2)


def test_bad_arguments_name_the_argument():
    ds = LinearDS(-np.eye(2), np.zeros(2))
    for kwargs, name in ((dict(x0=np.zeros(3), dt=0.1), "x0"), (dict(x0=np.zeros((2, 3)), dt=0.1), "x0"),
                         (dict(x0=np.zeros((1, 1, 2)), dt=0.1), "x0"), (dict(x0=[np.nan, 0.0], dt=0.1), "x0"),
                         (dict(x0=np.zeros((0, 2)), dt=0.1), "x0"),
                         (dict(x0=np.zeros(2), dt=0.0), "dt"), (dict(x0=np.zeros(2), dt=-1.0), "dt"),
                         (dict(x0=np.zeros(2), dt=np.inf), "dt"),
                         (dict(x0=np.zeros(2), dt=0.1, n_steps=-1), "n_steps"),
                         (dict(x0=np.zeros(2), dt=0.1, n_steps=2.5), "n_steps"),
                         (dict(x0=np.zeros(2), dt=0.1, n_steps=True), "n_steps"),
                         (dict(x0=np.zeros(2), dt=0.1, method="leapfrog"), "method"),
                         (dict(x0=np.zeros(2), dt=0.1, tol=-1e-3), "tol"),
                         (dict(x0=np.zeros(2), dt=0.1, tol=np.nan), "tol")):
        with pytest.raises(ValueError, match=name):
            ds.rollout(**kwargs)


def test_protocol_is_abstract():
    class NoAttractor(DynamicalSystem):
        def predict(self, X):
            return -X

    with pytest.raises(TypeError):
        NoAttractor()
