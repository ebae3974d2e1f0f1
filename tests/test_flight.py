"""Flight dynamics: derivative estimates, physical baselines, learned models, invariances,
filter interface, model files, and tracking under dropped frames and outliers."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from probmp import io
from probmp.rotations import quat_exp, quat_multiply
from ds.flight import FlightDynamics, FlightTracker, REGRESSORS, estimate_derivatives
from ds.flight import _kernels, linearization
from ds.flight.features import ROTATION_COEFFICIENTS, FeatureScaling
from ds.flight.integration import INTEGRATORS
from ds.flight.regressors import DragRegressor, ESNRegressor, FlightRegressor, GMRRegressor
from ds.metrics import flight_errors
from robots.throws import GRAVITY, OBJECTS, MocapSensor, make_dataset, simulate_throws

DATA = Path(__file__).parent / "data" / "flight_v1"


@pytest.fixture(scope="module")
def hammer():
    _, train = make_dataset("hammer", 25, duration=0.9, random_state=0)
    test_throws, clean = make_dataset("hammer", 8, duration=0.9, random_state=1)
    _, dirty = make_dataset("hammer", 8, duration=0.9, random_state=1,
                            sensor=MocapSensor(drop_rate=0.3, outlier_rate=0.02))
    return train, test_throws, clean, dirty


@pytest.fixture(scope="module")
def esn(hammer):
    return FlightDynamics("esn", random_state=0).fit(hammer[0])


def _predict(model, state, horizon, dt=0.025, method="midpoint"):
    """``(t, states)`` of a ``horizon``-second rollout (the old predict_trajectory)."""
    n_steps = int(np.ceil(horizon / dt - 1e-9))
    return dt * np.arange(n_steps + 1), model.rollout(state, dt, n_steps, method=method)


def _random_states(rng, n):
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.concatenate([rng.uniform(-1, 1, (n, 3)), q, rng.uniform(-3, 3, (n, 3)), rng.uniform(-8, 8, (n, 3))], axis=1)


def test_derivative_estimates_match_truth():
    th = simulate_throws("racket", 1, duration=0.8, rate=120, random_state=3)[0]
    states, acc = estimate_derivatives(th.t, th.position, th.quaternion)
    idx = np.arange(6, 6 + len(states))
    assert np.median(np.linalg.norm(states[:, 7:10] - th.velocity[idx], axis=1)) < 1e-3
    assert np.median(np.linalg.norm(states[:, 10:] - th.omega[idx], axis=1)) < 1e-2
    fine = simulate_throws("racket", 1, duration=0.8, rate=960, substeps=1, random_state=3)[0]
    acc_true = np.gradient(fine.velocity, fine.t, axis=0)[::8][idx]
    wdot_true = np.gradient(fine.omega, fine.t, axis=0)[::8][idx]
    assert np.median(np.linalg.norm(acc[:, :3] - acc_true, axis=1)) < 0.05 * np.median(np.linalg.norm(acc_true, axis=1))
    assert np.median(np.linalg.norm(acc[:, 3:] - wdot_true, axis=1)) < 0.05 * np.median(np.linalg.norm(wdot_true, axis=1)) + 0.1
    # dropped frames split the throw into segments
    pos = th.position.copy()
    pos[40:43] = np.nan
    s2, _ = estimate_derivatives(th.t, pos, th.quaternion)
    assert len(s2) < len(states)


def test_ballistic_model_is_exact_parabola_with_constant_spin():
    rng = np.random.default_rng(0)
    model = FlightDynamics("ballistic").fit([(th.t, th.position, th.quaternion) for th in simulate_throws("ball", 1, duration=0.3)])
    x0 = _random_states(rng, 7)
    t, xs = _predict(model, x0, 0.6, dt=0.02)
    p = x0[:, None, :3] + x0[:, None, 7:10] * t[:, None] + 0.5 * GRAVITY * t[:, None] ** 2
    np.testing.assert_allclose(xs[..., :3], p, atol=1e-12)
    q = quat_multiply(x0[:, None, 3:7], quat_exp(x0[:, None, 10:] * t[:, None]))
    np.testing.assert_allclose(xs[..., 3:7], q, atol=1e-10)


def test_drag_fit_recovers_the_ball_drag():
    _, ms = make_dataset("ball", 6, duration=0.8, random_state=2)
    spec = OBJECTS["ball"]
    k_true = 0.5 * 1.2 * spec.drag_area[0] / spec.mass
    model = FlightDynamics("drag").fit(ms)
    assert abs(model.regressor_.drag_ - k_true) < 0.15 * k_true


def test_learned_models_beat_gravity_only_on_the_hammer(hammer, esn):
    """A grasp point off the COM of a spinning hammer: learned f from (orientation,
    angular velocity) predicts 0.5 s ahead far better than gravity-only ballistics."""
    train, test_throws, _, _ = hammer
    S0 = np.array([th.state[i] for th in test_throws for i in (20, 30)])
    truth = np.array([th.state[i + 60] for th in test_throws for i in (20, 30)])
    ballistic = FlightDynamics("ballistic").fit(train)
    errors = {}
    for name, model in [("ballistic", ballistic), ("esn", esn), ("gmr", FlightDynamics("gmr", {"n_components": 8}, random_state=0).fit(train))]:
        _, pred = _predict(model, S0, 0.5)
        errors[name] = np.median(flight_errors(pred[:, -1], truth)[0])
    assert errors["esn"] < 0.5 * errors["ballistic"]
    assert errors["gmr"] < 0.5 * errors["ballistic"]


@pytest.mark.parametrize("name", ["svr", "gpr"])
def test_sklearn_regressors_run_and_learn(hammer, name, tmp_path):
    train, test_throws, _, _ = hammer
    model = FlightDynamics(name, {"max_samples": 250}, random_state=0).fit(train)
    S0 = np.array([th.state[25] for th in test_throws])
    truth = np.array([th.state[25 + 24] for th in test_throws])
    _, pred = _predict(model, S0, 0.2)
    _, base = _predict(FlightDynamics("ballistic").fit(train), S0, 0.2)
    assert np.median(flight_errors(pred[:, -1], truth)[0]) < np.median(flight_errors(base[:, -1], truth)[0])
    # saved with named fields (no pickle), loaded bit for bit
    loaded = io.load(io.save(model, tmp_path / name))
    np.testing.assert_array_equal(_predict(loaded, S0, 0.2)[1], pred)
    x = _random_states(np.random.default_rng(3), 4)
    np.testing.assert_array_equal(loaded.linearize(x[0], 1 / 120)[1], model.linearize(x[0], 1 / 120)[1])


@pytest.mark.skipif(importlib.util.find_spec("probmp.regression.lwpr") is None, reason="probmp.regression.lwpr not available")
def test_lwpr_regressor(hammer, tmp_path):
    train, test_throws, _, _ = hammer
    model = FlightDynamics("lwpr", {"max_samples": 300, "n_epochs": 1}, random_state=0).fit(train)
    S0 = np.array([th.state[25] for th in test_throws])
    _, pred = _predict(model, S0, 0.2)
    assert np.all(np.isfinite(pred))
    loaded = io.load(io.save(model, tmp_path / "lwpr"))
    np.testing.assert_array_equal(_predict(loaded, S0, 0.2)[1], pred)


def test_translation_invariance_and_yaw_equivariance(esn):
    rng = np.random.default_rng(4)
    x = _random_states(rng, 20)
    a = esn.acceleration(x)
    shifted = x.copy()
    shifted[:, :3] += rng.uniform(-5, 5, (20, 3))
    np.testing.assert_allclose(esn.acceleration(shifted), a, atol=1e-12)
    for yaw in rng.uniform(-np.pi, np.pi, 3):
        qz = quat_exp(np.array([0.0, 0.0, yaw]))
        Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        rot = x.copy()
        rot[:, :3] = x[:, :3] @ Rz.T
        rot[:, 3:7] = quat_multiply(qz, x[:, 3:7])
        rot[:, 7:10] = x[:, 7:10] @ Rz.T
        b = esn.acceleration(rot)
        np.testing.assert_allclose(b[:, :3] - GRAVITY, (a[:, :3] - GRAVITY) @ Rz.T, atol=1e-9)
        np.testing.assert_allclose(b[:, 3:], a[:, 3:], atol=1e-9)


def test_vectorised_prediction_and_filter_interface(esn):
    rng = np.random.default_rng(5)
    x = _random_states(rng, 4)
    _, batch = _predict(esn, x, 0.3)
    for i in range(4):
        _, single = _predict(esn, x[i], 0.3)
        np.testing.assert_allclose(single, batch[i], atol=1e-12)
    assert np.allclose(np.linalg.norm(batch[..., 3:7], axis=-1), 1.0)
    x_next, F = esn.linearize(x[0], 1 / 120)
    np.testing.assert_allclose(x_next, esn.transition(x[0], 1 / 120))
    np.testing.assert_allclose(F, esn.transition_jacobian(x[0], 1 / 120), atol=1e-4 * np.abs(F).max())
    # the transition agrees with the prediction to first order over one sensor frame
    _, pred = _predict(esn, x[0], 1 / 120, dt=1 / 120)
    assert np.linalg.norm(pred[-1, :3] - x_next[:3]) < 1e-3


@pytest.mark.parametrize("name", ["esn", "gmr", "drag", "ballistic"])
def test_analytic_jacobian_matches_finite_differences(hammer, esn, name):
    """linearize's analytic Jacobian (regressor input Jacobian chained with the feature
    map, the quaternion normalisation and the Euler step) equals central differences of
    the transition, at measured states and at non-unit quaternions."""
    train, test_throws, _, _ = hammer
    model = esn if name == "esn" else FlightDynamics(name, {"n_components": 4} if name == "gmr" else None,
                                                      random_state=0).fit(train[:6])
    rng = np.random.default_rng(8)
    for th in test_throws[:3]:
        for i in rng.integers(5, len(th.t) - 5, 3):
            x = th.state[i].copy()
            x[3:7] *= rng.uniform(0.9, 1.1)
            for dt in (1 / 120, 0.02):
                x_next, F = model.linearize(x, dt)
                np.testing.assert_allclose(x_next, model.transition(x, dt), rtol=0, atol=1e-13)
                F_fd = model.transition_jacobian(x, dt)
                np.testing.assert_allclose(F, F_fd, rtol=0, atol=1e-6 * np.abs(F_fd).max())
                np.testing.assert_array_equal(model.jacobian(x, dt), F)
    with pytest.raises(ValueError, match="shape"):
        model.linearize(np.zeros(12), 0.01)


@pytest.mark.parametrize("name", ["esn", "svr", "lwpr"])
def test_compiled_linearization_at_clipped_inputs(hammer, esn, name):
    """The compiled linearisation equals central differences of the (batched numpy)
    transition at random states, most of whose regressor inputs lie outside the
    training range (clipped: zero slope), for the analytic ESN Jacobian and for
    regressors differentiated by central differences in their inputs."""
    train = hammer[0]
    model = esn if name == "esn" else FlightDynamics(name, {"max_samples": 200, "n_epochs": 1} if name == "lwpr"
                                                     else {"max_samples": 200}, random_state=0).fit(train[:6])
    rng = np.random.default_rng(10)
    x = _random_states(rng, 12)
    x[:, 3:7] *= rng.uniform(0.9, 1.1, (12, 1))
    x[:, 7:] *= rng.uniform(1.0, 4.0, (12, 1))  # beyond the throws' speeds and spins
    n_clipped = 0
    for xi in x:
        u = model.regressor_input(xi)
        n_clipped += np.sum((u == model.scaling_.u_low) | (u == model.scaling_.u_high))
        for dt in (1 / 120, 0.02):
            x_next, F = model.linearize(xi, dt)
            np.testing.assert_allclose(x_next, model.transition(xi, dt), rtol=0, atol=1e-13)
            F_fd = model.transition_jacobian(xi, dt)
            np.testing.assert_allclose(F, F_fd, rtol=0, atol=1e-6 * np.abs(F_fd).max())
    assert n_clipped > 12, n_clipped


@pytest.mark.parametrize("method", ["midpoint", "ab2"])
def test_single_state_integration_equals_the_batched_path(hammer, esn, method):
    train = hammer[0]
    rng = np.random.default_rng(9)
    x = np.vstack([np.array([th.state[25] for th in hammer[1]]), _random_states(rng, 3)])
    for model in (esn, FlightDynamics("drag").fit(train[:3]), FlightDynamics("gmr", {"n_components": 4}, random_state=0).fit(train[:4])):
        _, batch = _predict(model, x, 0.5, method=method)
        for i in range(len(x)):
            _, one = _predict(model, x[i], 0.5, method=method)
            np.testing.assert_allclose(one, batch[i], rtol=0, atol=1e-10)
        assert _predict(model, x[:1], 0.5, method=method)[1].shape == batch[:1].shape


def test_compiled_rollout_equals_the_scalar_path(hammer, esn):
    """ds.flight._kernels.midpoint_rollout (a single state, a regressor with a compiled form) follows
    the scalar midpoint path's arithmetic: the same numbers bit for bit, from tracked and random
    states (inputs clipped, quaternions not unit); the batched numpy reference to rounding."""
    from ds.flight.integration import integrate_midpoint, integrate_midpoint_scalar

    rng = np.random.default_rng(13)
    x = np.vstack([np.array([th.state[25] for th in hammer[1]]), _random_states(rng, 4)])
    x[-2:, 3:7] *= 1.7
    assert esn.regressor_.compiled_predict_one() is not None
    for xi in x:
        for dt, n in ((0.02, 40), (1 / 120, 7), (0.05, 0)):
            out = esn.rollout(xi, dt, n)
            np.testing.assert_array_equal(out, integrate_midpoint_scalar(esn._acc_floats, xi, dt, n))
            np.testing.assert_array_equal(out, esn.rollout(xi, dt, n, compiled=False))
            np.testing.assert_allclose(out, integrate_midpoint(esn._acc_parts, xi[None], dt, n)[0], rtol=0, atol=1e-11)
    # the other regressors have no compiled form (the scalar path)
    for name in ("ballistic", "drag"):
        assert FlightDynamics(name).fit(hammer[0][:2]).regressor_.compiled_predict_one() is None


def test_integrators_converge_to_a_fine_reference(esn, hammer):
    S0 = np.array([th.state[25] for th in hammer[1]])
    _, ref = _predict(esn, S0, 0.5, dt=0.5 / 240)
    errors = {}
    for method in ("midpoint", "ab2"):
        for dt in (0.05, 0.025):
            _, p = _predict(esn, S0, 0.5, dt=dt, method=method)
            errors[method, dt] = np.median(np.linalg.norm(p[:, -1, :3] - ref[:, -1, :3], axis=1))
        # second order: halving dt cuts the error by about 4 (at least 2.5)
        assert errors[method, 0.025] < errors[method, 0.05] / 2.5
    assert errors["midpoint", 0.025] < 0.02 and errors["ab2", 0.025] < 0.05
    with pytest.raises(ValueError, match="method"):
        esn.rollout(S0, 0.025, 20, method="rk4")


@pytest.mark.parametrize("name", ["esn", "gmr", "drag", "ballistic", "gpr", "svr", "lwpr"])
def test_save_load_reproduces_predictions(hammer, tmp_path, name):
    options = {"gmr": {"n_components": 4}, "gpr": {"max_samples": 120}, "svr": {"max_samples": 150},
               "lwpr": {"max_samples": 150, "n_epochs": 1}}.get(name)
    model = FlightDynamics(name, options, random_state=0).fit(hammer[0][:4])
    loaded = io.load(io.save(model, tmp_path / name))
    assert type(loaded.regressor_) is type(model.regressor_)
    assert loaded.get_params() == model.get_params()
    x = _random_states(np.random.default_rng(6), 5)
    for method in ("midpoint", "ab2"):
        np.testing.assert_array_equal(_predict(loaded, x, 0.4, method=method)[1], _predict(model, x, 0.4, method=method)[1])
        np.testing.assert_array_equal(_predict(loaded, x[0], 0.4, method=method)[1], _predict(model, x[0], 0.4, method=method)[1])
    np.testing.assert_array_equal(loaded.linearize(x[1], 1 / 120)[1], model.linearize(x[1], 1 / 120)[1])


@pytest.mark.parametrize("name", ["ballistic", "drag", "gmr", "esn", "lwpr"])
def test_files_of_the_previous_layout_load_and_predict_the_same(name):
    """Files written by commit 84c22ba (layout 1: baselines special-cased by string, the
    adapter's state under ``reg/``; made by tests/data/flight_v1/make_files.py) load as
    layout 2 and predict what the old code predicted."""
    model = io.load(DATA / f"flight_{name}.npz")
    assert isinstance(model, FlightDynamics) and type(model.regressor_) is REGRESSORS[name]
    expected = np.load(DATA / "expected.npz")
    S = expected["states"]
    exact = name != "drag"  # drag: the coefficient now acts in the object frame (equal to rounding)
    check = np.testing.assert_array_equal if exact else (lambda a, b: np.testing.assert_allclose(a, b, rtol=0, atol=1e-12))
    check(_predict(model, S, 0.3)[1], expected[f"{name}/rollout"])
    check(_predict(model, S[0], 0.3, method="ab2")[1], expected[f"{name}/rollout_one"])
    check(model.linearize(S[1], 1 / 120)[1], expected[f"{name}/linearize_F"])


def test_estimator_protocol_and_regressor_objects(hammer):
    """get_params/set_params/clone, NotFittedError, and a regressor given as an object
    (cloned by fit) equal to the same regressor given by name."""
    model = FlightDynamics("gmr", {"n_components": 4}, random_state=0)
    assert clone(model).get_params() == model.get_params()
    with pytest.raises(NotFittedError):
        model.rollout(np.r_[np.zeros(3), 1, np.zeros(9)], 0.01, 3)
    with pytest.raises(NotFittedError):
        model.linearize(np.r_[np.zeros(3), 1, np.zeros(9)], 0.01)
    by_name = model.fit(hammer[0][:4])
    assert clone(by_name).get_params() == by_name.get_params() and not hasattr(clone(by_name), "regressor_")
    reg = GMRRegressor(n_components=4)
    by_object = FlightDynamics(reg, random_state=0).fit(hammer[0][:4])
    assert not hasattr(reg, "gmm_")  # the object given is not fitted itself
    x = _random_states(np.random.default_rng(2), 3)
    np.testing.assert_array_equal(by_object.rollout(x, 0.025, 8), by_name.rollout(x, 0.025, 8))
    assert by_object.rollout(x, 0.025, 8).shape == (3, 9, 13) and by_object.rollout(x[0], 0.025, 8).shape == (9, 13)
    # the DS protocol's derivative: (ṗ, q̇, p̈, ω̇)
    d = by_name.predict(x)
    np.testing.assert_array_equal(d[:, :3], x[:, 7:10])
    np.testing.assert_allclose(d[:, 7:], by_name.acceleration(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[:, 3:7], 0.5 * quat_multiply(x[:, 3:7], np.c_[np.zeros(3), x[:, 10:]]), atol=1e-15)
    # regressors follow the protocol themselves
    for r in (ESNRegressor(n_reservoir=20, random_state=0), DragRegressor()):
        with pytest.raises(NotFittedError):
            r.predict(np.zeros((2, 6)))
        rng = np.random.default_rng(0)
        X, Y = rng.standard_normal((50, 6)), rng.standard_normal((50, 6))
        assert r.fit(X, Y) is r and r.n_features_in_ == 6 and r.n_outputs_ == 6
        assert r.predict(X).shape == (50, 6) and r.jacobian(X[:3]).shape == (3, 6, 6)
        Yj, J = r.predict_with_jacobian(X[:3])
        fd = FlightRegressor.predict_with_jacobian(r, X[:3])[1]  # the base class's central differences
        np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(r.predict_one(X[0]), r.predict(X[:1])[0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="regressor_options"):
        FlightDynamics("gpr", {"n_components": 3}).fit(hammer[0][:2])


def _tracked_prediction_errors(model, throws, measurements, starts=(20, 28, 36, 44), horizon=0.5):
    errors = []
    for th, m in zip(throws, measurements):
        est = FlightTracker(model).track(m.t, m.z)
        for i in starts:
            _, pred = _predict(model, est[i], horizon)
            errors.append(flight_errors(pred[-1], th.state[i + int(round(horizon * 120))])[0])
    return np.median(errors)


def test_tracking_with_dropped_frames_and_outliers(hammer, esn):
    """30 % dropped frames and 2 % gross outliers grow the 0.5 s prediction error by < 20 %."""
    _, test_throws, clean, dirty = hammer
    assert 0.2 < 1 - np.mean(np.concatenate([m.valid for m in dirty])) < 0.4
    assert np.sum([m.outlier.sum() for m in dirty]) > 0
    e_clean = _tracked_prediction_errors(esn, test_throws, clean)
    e_dirty = _tracked_prediction_errors(esn, test_throws, dirty)
    assert e_dirty < 1.2 * e_clean
    # and the tracked predictions still beat gravity-only ballistics from the same states
    ballistic = FlightDynamics("ballistic").fit(hammer[0][:1])
    est = FlightTracker(esn).track(dirty[0].t, dirty[0].z)
    _, b = _predict(ballistic, est[40], 0.5)
    _, e = _predict(esn, est[40], 0.5)
    truth = test_throws[0].state[100]
    assert flight_errors(e[-1], truth)[0] < flight_errors(b[-1], truth)[0]


def test_tracker_rejects_outliers_and_restarts():
    th = simulate_throws("racket", 1, duration=0.6, random_state=7)[0]
    m = MocapSensor(random_state=0).measure(th)
    model = FlightDynamics("drag").fit([m])
    z = m.z.copy()
    z[30, :3] += 0.5
    tracker = FlightTracker(model, acceleration_noise=20.0, angular_acceleration_noise=100.0)
    est = tracker.track(m.t, z)
    assert tracker.ekf.n_rejected_ >= 1
    assert np.linalg.norm(est[30, :3] - th.position[30]) < 0.02
    # a permanent jump (another object) makes the tracker restart
    z[40:, :3] += 1.0
    tracker = FlightTracker(model, acceleration_noise=20.0, angular_acceleration_noise=100.0)
    est = tracker.track(m.t, z)
    assert tracker.n_restarts_ >= 1
    assert np.linalg.norm(est[-1, :3] - (th.position[-1] + 1.0)) < 0.05


def test_bad_input(hammer):
    with pytest.raises(ValueError, match="regressor"):
        FlightDynamics("neural").fit(hammer[0])
    with pytest.raises(ValueError, match="throws"):
        FlightDynamics().fit([])
    with pytest.raises(TypeError, match="throws\\[0\\]"):
        FlightDynamics().fit([np.zeros((3, 3))])
    with pytest.raises(ValueError, match="not fitted"):
        FlightDynamics().rollout(np.zeros(13), 0.025, 4)
    model = FlightDynamics("ballistic").fit(hammer[0][:1])
    with pytest.raises(ValueError, match="x0"):
        model.rollout(np.zeros(12), 0.025, 4)
    with pytest.raises(ValueError, match="quaternion"):
        model.rollout(np.zeros(13), 0.025, 4)
    x0 = np.r_[np.zeros(3), 1, np.zeros(9)]
    with pytest.raises(ValueError, match="dt"):
        model.rollout(x0, -1.0, 4)
    with pytest.raises(ValueError, match="n_steps"):
        model.rollout(x0, 0.025, -1)
    with pytest.raises(ValueError, match="tol"):
        model.rollout(x0, 0.025, 4, tol=1e-3)
    with pytest.raises(TypeError, match="regressor"):
        FlightDynamics(object()).fit(hammer[0][:1])
    with pytest.raises(TypeError, match="linearization"):
        FlightTracker(model, linearization="fd")
    with pytest.raises(ValueError, match="window"):
        estimate_derivatives(np.arange(20) / 100, np.zeros((20, 3)), np.tile([1.0, 0, 0, 0], (20, 1)), window=4)
    with pytest.raises(ValueError, match="uniformly"):
        estimate_derivatives(np.r_[0, np.cumsum(np.arange(1, 20))] / 100, np.zeros((20, 3)), np.tile([1.0, 0, 0, 0], (20, 1)))
    with pytest.raises(TypeError, match="FlightDynamics"):
        FlightTracker("model")
    with pytest.raises(ValueError, match="z must"):
        FlightTracker(model).update(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="shape"):
        flight_errors(np.zeros((2, 13)), np.zeros((3, 13)))
    assert set(REGRESSORS) == {"gmr", "gpr", "svr", "lwpr", "esn", "ballistic", "drag"}


def test_compiled_kernels_equal_their_numpy_references():
    """ds/flight/_kernels.py against ds.flight.linearization on random states, regressor
    outputs and Jacobians, with some inputs clipped and some quaternions not unit."""
    rng = np.random.default_rng(11)
    B = ROTATION_COEFFICIENTS
    U = rng.standard_normal((200, 6)) * [2, 2, 2, 5, 5, 5]
    scaling = FeatureScaling.fit(U, rng.standard_normal((200, 6)))
    for c in (scaling.packed(), FeatureScaling.identity().packed()):
        x = _random_states(rng, 30)
        x[:, 3:7] *= rng.uniform(0.8, 1.2, (30, 1))
        x[:, 7:] *= rng.uniform(0.5, 3.0, (30, 1))
        x[0, 10:] = 0.0  # zero rotation of the step (the series branch of exp's derivative)
        n_clipped = 0
        for xi in x:
            u = _kernels.model_input(xi, c, B)
            np.testing.assert_allclose(u, linearization.model_input(xi, c, B), rtol=0, atol=1e-12)
            n_clipped += np.sum((u == c[12:18]) | (u == c[18:24]))
            yn, Jn = rng.standard_normal(6), rng.standard_normal((6, 6))
            for dt in (1 / 120, 0.05):
                xk, Fk = _kernels.model_linearization(xi, dt, yn, Jn, c, B)
                xr, Fr = linearization.model_linearization(xi, dt, yn, Jn, c, B)
                np.testing.assert_allclose(xk, xr, rtol=0, atol=1e-12)
                np.testing.assert_allclose(Fk, Fr, rtol=0, atol=1e-12 * np.abs(Fr).max())
                acc, A = rng.standard_normal(6), rng.standard_normal((6, 10))
                xk, Fk = _kernels.euler_linearization(xi, dt, acc, A)
                xr, Fr = linearization.euler_linearization(xi, dt, acc, A)
                np.testing.assert_allclose(xk, xr, rtol=0, atol=1e-12)
                np.testing.assert_allclose(Fk, Fr, rtol=0, atol=1e-12 * np.abs(Fr).max())
            z, z_pred = rng.standard_normal(7), rng.standard_normal(7)
            np.testing.assert_array_equal(_kernels.pose_residual(z, z_pred), linearization.pose_residual(z, z_pred))
            np.testing.assert_allclose(_kernels.normalize_quaternion(xi), linearization.normalize_quaternion(xi),
                                       rtol=0, atol=1e-15)
        if np.isfinite(c[12]):
            assert n_clipped > 10, n_clipped


@pytest.mark.parametrize("method", sorted(INTEGRATORS))
def test_integration_reference_and_fast_path_agree_on_a_known_field(method):
    """Each rule's batched numpy reference and its scalar fast path on an analytic field
    (drag, a spin-dependent torque-free precession), started from random states."""
    k = 0.05

    def batched(q, v, w, unit):
        return GRAVITY - k * np.linalg.norm(v, axis=1, keepdims=True) * v, np.cross(w, [0.0, 0.3, 1.0])

    def scalar(q, v, w):
        a, wd = batched(np.array([q]), np.array([v]), np.array([w]), False)
        return (*a[0].tolist(), *wd[0].tolist())

    rule = INTEGRATORS[method]
    x = _random_states(np.random.default_rng(12), 4)
    x[:, 3:7] *= 1.3
    ref = rule.reference(batched, x, 0.02, 25)
    assert ref.shape == (4, 26, 13)
    np.testing.assert_allclose(np.linalg.norm(ref[..., 3:7], axis=-1), 1.0, atol=1e-14)
    for i in range(4):
        np.testing.assert_allclose(rule.scalar(scalar, x[i], 0.02, 25), ref[i], rtol=0, atol=1e-12)


def test_tracker_takes_another_linearization(hammer, esn):
    """FlightTracker(linearization=...): the EKF uses the given linearisation (here the
    finite-difference Jacobian of the transition): estimates close to the analytic one's."""
    _, test_throws, clean, _ = hammer
    m = clean[0]
    calls = []

    def fd(x, dt):
        calls.append(1)
        return esn.transition(x, dt), esn.transition_jacobian(x, dt)

    a = FlightTracker(esn).track(m.t[:30], m.z[:30])
    b = FlightTracker(esn, linearization=fd).track(m.t[:30], m.z[:30])
    assert len(calls) >= 25
    ok = np.isfinite(a[:, 0])
    np.testing.assert_allclose(b[ok], a[ok], rtol=0, atol=1e-6)


def test_compiled_filter_backend_tracks_as_the_numpy_backend(hammer, esn):
    """FlightTracker(backend="compiled") — the EKF's covariance-form step in one compiled call, the catching
    loop's — gives the estimates of backend="numpy" to rounding over throws with dropped frames and outliers,
    fusing and rejecting the same frames."""
    _, _, _, dirty = hammer
    for m in dirty[:3]:
        a, b = FlightTracker(esn, backend="compiled"), FlightTracker(esn, backend="numpy")
        for k in range(len(m.t)):
            assert a.update(m.z[k], m.t[k]) == b.update(m.z[k], m.t[k])
            assert a.initialized == b.initialized
            if b.initialized:
                np.testing.assert_allclose(a.state_, b.state_, rtol=1e-9, atol=1e-11)
                np.testing.assert_allclose(a.ekf.P_, b.ekf.P_, rtol=1e-8, atol=1e-12)
        assert a.ekf.n_rejected_ == b.ekf.n_rejected_ and a.n_restarts_ == b.n_restarts_


def test_compiled_ab2_rollout_equals_the_scalar_path(hammer, esn):
    """ds.flight._kernels.ab2_rollout (one state, the ESN's compiled form) follows the scalar Adams-Bashforth
    path's arithmetic bit for bit (start-up midpoint step included), from tracked and random states; the
    batched numpy reference to rounding; the tracker predicts with either rule."""
    from ds.flight.integration import integrate_ab2, integrate_ab2_scalar

    rng = np.random.default_rng(14)
    x = np.vstack([np.array([th.state[25] for th in hammer[1]]), _random_states(rng, 4)])
    x[-2:, 3:7] *= 1.7
    for xi in x:
        for dt, n in ((0.02, 40), (1 / 120, 7), (0.05, 1), (0.05, 0)):
            out = esn.rollout(xi, dt, n, method="ab2")
            np.testing.assert_array_equal(out, integrate_ab2_scalar(esn._acc_floats, xi, dt, n))
            np.testing.assert_array_equal(out, esn.rollout(xi, dt, n, method="ab2", compiled=False))
            np.testing.assert_allclose(out, integrate_ab2(esn._acc_parts, xi[None], dt, n)[0], rtol=0, atol=1e-11)
    m = hammer[2][0]
    tracker = FlightTracker(esn)
    for k in range(20):
        tracker.update(m.z[k], m.t[k])
    t, S = tracker.predict(0.4, 0.02, method="ab2")
    np.testing.assert_array_equal(S, esn.rollout(tracker.state_, 0.02, 20, method="ab2"))
    # the two second-order rules 0.4 s ahead at 0.02 s steps: about 1 cm apart (1.1 cm on this throw)
    assert np.abs(S[-1, :3] - tracker.predict(0.4, 0.02)[1][-1, :3]).max() < 0.02
