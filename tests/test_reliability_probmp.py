"""Issue 13 for probmp: bad input refused naming the argument, atomic failures, far-query
numerics (GMR, the EKF gates), model files with non-finite arrays or damaged containers."""

import copy
import io as pyio
import pickle
import zipfile

import numpy as np
import sklearn.base
import pytest

from probmp import io
from probmp.dmp import DMP
from probmp.dynamics import LinearGaussianDynamics, LocallyLinearDynamics
from probmp.feedback import LinearFeedbackPolicy
from probmp.filtering import FactorGraphEKF
from probmp.gmm import GaussianMixture
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask
from probmp.validation import check_array, check_float, check_output

# --------------------------------------------------------------------------- helpers


def _gmm():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal([0.0, 0.0], 0.3, (60, 2)), rng.normal([3.0, 5.0], 0.3, (60, 2))])
    X[:, 1] += X[:, 0]
    return GaussianMixture(n_components=2, random_state=0).fit(X)


def _state(model):
    """Everything a failed call must leave alone: parameters and fitted arrays, copied."""
    params = {k: _copy(v) for k, v in model.get_params(deep=False).items()}
    fitted = {k: _copy(v) for k, v in vars(model).items() if k.endswith("_") and not k.startswith("_")}
    return params, fitted


def _copy(value):
    try:
        return copy.deepcopy(value)
    except TypeError:  # holds a gtsam object (a plan's Bayes net): compared by identity
        return value


def _assert_same(a, b):
    (pa, fa), (pb, fb) = a, b
    assert pa.keys() == pb.keys() and fa.keys() == fb.keys()
    for k in pa:
        assert repr(pa[k]) == repr(pb[k]), k
    for k in fa:
        x, y = fa[k], fb[k]
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=k)
        elif hasattr(x, "get_params"):
            _assert_same(_state(x), _state(y))
        else:
            assert repr(x) == repr(y), k


def _pmp():
    task = ViaPointTask(noise_std=1.0, dt=0.01, duration=0.5)
    vias = [ViaPoint(0.3, [0.5], 1e4, indices=[0]), ViaPoint(0.5, [1.0, 0.0], [1e4, 1e2])]
    return PlanningMovementPrimitive(task.true_dynamics(), vias, control_cost=1e-4, dt=0.01, horizon=50)


def _ekf(backend, **kw):
    def f(x, dt):
        return np.array([x[0] + dt * x[1], x[1]])

    def jac(x, dt):
        return np.array([[1.0, dt], [0.0, 1.0]])

    return FactorGraphEKF((f, jac), np.diag([1e-4, 1e-2]), np.array([[1e-2]]), backend=backend, **kw)


# --------------------------------------------------------------------------- validation helpers


def test_validation_refuses_strings_and_names_the_argument():
    for bad in ("abc", "1.5", ["1", "2"], np.array(["a"]), 1j):
        with pytest.raises(TypeError, match="thing"):
            check_array(bad, "thing")
    with pytest.raises(TypeError, match="step"):
        check_float("0.1", "step")
    with pytest.raises(ValueError, match="step"):
        check_float(np.nan, "step")
    with pytest.raises(ValueError, match="model.f returned shape"):
        check_output(np.zeros(3), "model.f", (2,))
    with pytest.raises(ValueError, match="model.f returned NaN"):
        check_output([np.nan, 0.0], "model.f", (2,))


# --------------------------------------------------------------------------- the issue's examples


@pytest.mark.parametrize("dt", [0.0, -0.1, np.nan, np.inf])
def test_linear_feedback_policy_refuses_a_time_step_that_is_not_positive(dt):
    with pytest.raises(ValueError, match="dt must be > 0"):
        LinearFeedbackPolicy(np.zeros((3, 1, 2)), np.zeros((3, 1)), dt)


def test_linear_feedback_policy_with_a_nan_gain_is_refused():
    K = np.zeros((3, 1, 2))
    K[1, 0, 1] = np.nan
    with pytest.raises(ValueError, match="gains contains NaN"):   # refused at construction
        LinearFeedbackPolicy(K, np.zeros((3, 1)), 0.1)
    good = LinearFeedbackPolicy(np.zeros((3, 1, 2)), np.zeros((3, 1)), 0.1)
    policy = sklearn.base.clone(good).set_params(gains=K)             # and when set later
    with pytest.raises(ValueError, match="gains contains NaN"):
        policy(0, np.zeros(2))
    with pytest.raises(ValueError, match="gains"):
        policy.to_state()
    with pytest.raises(ValueError, match="X contains NaN"):
        good(0, np.array([np.nan, 0.0]))
    with pytest.raises(TypeError, match="X"):
        good(0, "ab")


@pytest.mark.parametrize("backend", ["gtsam", "numpy"])
def test_ekf_initialize_refuses_a_nan_time_and_changes_nothing(backend):
    ekf = _ekf(backend)
    with pytest.raises(ValueError, match="t0"):
        ekf.initialize(np.zeros(2), np.eye(2), t0=np.nan)
    assert not hasattr(ekf, "x_")
    ekf.initialize(np.array([1.0, 2.0]), np.eye(2), t0=0.5)
    before = (ekf.x_.copy(), ekf.t_, ekf.P_.copy())
    for kwargs, name in ((dict(t0=np.inf), "t0"), (dict(t0="1"), "t0"), (dict(t0=0.0, P0=-np.eye(2)), "P0")):
        args = {"x0": np.zeros(2), "P0": np.eye(2), **kwargs}
        with pytest.raises((ValueError, TypeError), match=name):
            ekf.initialize(**args)
        np.testing.assert_array_equal(ekf.x_, before[0])
        assert ekf.t_ == before[1]
        np.testing.assert_array_equal(ekf.P_, before[2])


@pytest.mark.parametrize("backend", ["gtsam", "numpy"])
def test_ekf_update_that_raises_changes_nothing(backend):
    calls = {"n": 0}

    def f(x, dt):
        calls["n"] += 1
        return np.array([x[0] + dt * x[1], x[1]]) if calls["n"] < 3 else np.array([np.nan, 0.0])

    ekf = FactorGraphEKF((f, lambda x, dt: np.array([[1.0, dt], [0.0, 1.0]])), np.diag([1e-4, 1e-2]),
                         np.array([[1e-2]]), backend=backend).initialize(np.zeros(2), np.eye(2))
    ekf.update([0.1], 0.1)
    ekf.update([0.2], 0.2)
    before = (ekf.x_.copy(), ekf.t_, ekf.P_.copy(), ekf.n_rejected_, ekf.mahalanobis_)
    with pytest.raises(ValueError, match="non-finite"):
        ekf.update([0.3], 0.3)
    with pytest.raises(ValueError, match="t must be finite"):
        ekf.update([0.3], np.nan)
    with pytest.raises(TypeError, match="z"):
        ekf.update("0.3", 0.3)
    with pytest.raises(ValueError, match="z contains inf"):
        ekf.update([np.inf], 0.3)
    np.testing.assert_array_equal(ekf.x_, before[0])
    assert (ekf.t_, ekf.n_rejected_) == (before[1], before[3])
    np.testing.assert_array_equal(ekf.P_, before[2])
    np.testing.assert_array_equal(ekf.mahalanobis_, before[4])


def test_ekf_measurement_callables_are_checked():
    ekf = FactorGraphEKF((lambda x, dt: x, lambda x, dt: np.eye(2)), np.eye(2), np.eye(1),
                         measurement_function=lambda x: np.array([np.nan]),
                         measurement_jacobian=lambda x: np.ones((1, 2))).initialize(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="measurement_function returned NaN"):
        ekf.update([0.0], 1.0)
    ekf = FactorGraphEKF((lambda x, dt: x, lambda x, dt: np.eye(2)), np.eye(2), np.eye(1),
                         measurement_function=lambda x: x[:1],
                         measurement_jacobian=lambda x: np.ones((2, 2))).initialize(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match=r"measurement_jacobian returned shape \(2, 2\)"):
        ekf.update([0.0], 1.0)
    ekf = FactorGraphEKF((lambda x, dt: x[:1], lambda x, dt: np.eye(2)), np.eye(2), np.eye(1)).initialize(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match=r"f returned shape \(1,\)"):
        ekf.predict(1.0, 0.5)


def test_ekf_predict_bounds_its_horizon():
    ekf = _ekf("numpy").initialize(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="horizon"):
        ekf.predict(1e300, 0.01)
    with pytest.raises(ValueError, match="horizon"):
        ekf.predict(np.nan, 0.01)


@pytest.mark.parametrize("gate_probability", [0.999, None])
def test_ekf_backends_gate_alike_at_every_scale(gate_probability):
    """The gtsam backend used to fuse measurements at 1e160-1e300 with distance 0."""
    for z in [0.05, 1.0, 1e3, 1e10, 1e100, 1e150, 1e154, 1e155, 1e160, 1e200, 1e300, 1.7e308, -1e300]:
        out = []
        for backend in ("gtsam", "numpy"):
            ekf = _ekf(backend, gate_probability=gate_probability).initialize(np.zeros(2), np.eye(2))
            accepted = ekf.update(np.array([z]), 0.1)
            out.append((accepted, ekf.mahalanobis_, ekf.x_.copy(), ekf.P_.copy()))
        (a_acc, a_d, a_x, a_P), (b_acc, b_d, b_x, b_P) = out
        assert a_acc == b_acc, z
        assert a_d > 0 and b_d > 0, z
        np.testing.assert_allclose(a_d, b_d, rtol=1e-9, err_msg=str(z))
        np.testing.assert_allclose(a_x, b_x, rtol=1e-9, atol=1e-12, err_msg=str(z))
        np.testing.assert_allclose(a_P, b_P, rtol=1e-9, atol=1e-12, err_msg=str(z))
        if gate_probability is not None and abs(z) >= 1e3:
            assert not a_acc, z
        if abs(z) >= 1e160:
            assert a_d == np.inf, z


def test_pmp_set_theta_on_a_bad_vector_raises_and_leaves_the_primitive_as_it_was():
    pmp = _pmp()
    theta = pmp.get_theta()
    pmp.plan(np.zeros(2))
    before = _state(pmp)
    names = pmp.theta_names()
    plan = pmp.plan_
    for bad in (np.full_like(theta, 1e3),                       # exp overflows: infinite precision
                np.where(np.arange(theta.size) == names.index("log_control_cost"), 800.0, theta),
                np.full_like(theta, np.nan), theta[:-1], "abc"):
        with pytest.raises((ValueError, TypeError), match="theta"):
            pmp.set_theta(bad)
        _assert_same(_state(pmp), before)
        np.testing.assert_array_equal(pmp.get_theta(), theta)
        assert pmp.plan_ is plan
    pmp.set_theta(theta + 0.01)  # a good vector still works afterwards
    assert pmp.plan_ is None


def test_pmp_horizon_bounded_and_no_warm_start_between_plans():
    with pytest.raises(ValueError, match="horizon"):
        PlanningMovementPrimitive(_pmp().dynamics, [], 1e-4, 0.01, 10**300).plan(np.zeros(2))
    with pytest.raises(TypeError, match="horizon"):
        PlanningMovementPrimitive(_pmp().dynamics, [], 1e-4, 0.01, 1e300).plan(np.zeros(2))


def test_iterative_pmp_plan_does_not_depend_on_the_previous_plan():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (400, 2))
    U = rng.uniform(-1, 1, (400, 1))
    Xn = np.column_stack([X[:, 0] + 0.1 * X[:, 1], X[:, 1] + 0.1 * (np.sin(X[:, 0]) + U[:, 0])])
    model = LocallyLinearDynamics(n_components=3, random_state=0).fit(X, U, Xn)
    make = lambda: PlanningMovementPrimitive(model, [ViaPoint(1.0, [0.5, 0.0], 100.0)], 0.01, 0.1, 10)  # noqa: E731
    fresh = make().plan(np.zeros(2))
    used = make()
    used.plan(np.array([0.3, -0.2]))
    again = used.plan(np.zeros(2))
    np.testing.assert_array_equal(again.controls, fresh.controls)
    np.testing.assert_array_equal(again.gains, fresh.gains)


# --------------------------------------------------------------------------- GMR far out


@pytest.mark.parametrize("x", [1e160, 1e200, 1e300, -1e300, 1e308])
def test_gmr_far_queries_return_the_nearest_components_conditional_mean(x):
    gmm = _gmm()
    terms = gmm.conditional_terms([0])
    # nearest in the Mahalanobis sense: the component of largest input variance for |x| huge
    k = int(np.argmin(np.abs(terms.maps[:, 0, 0])))
    W = terms.maps[k, 0, 1]
    expected = terms.output_means[k, 0] + W * x * (1.0 - terms.input_means[k, 0] / x)
    mean, cov = gmm.regress([[x]], [0], return_cov=True)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
    np.testing.assert_allclose(mean[0, 0], expected, rtol=1e-13)
    np.testing.assert_allclose(cov[0], terms.covariances[k], rtol=1e-12)
    h = gmm.responsibilities([[x, W * x]])
    np.testing.assert_array_equal(h.sum(1), 1.0)
    assert np.all(np.isfinite(gmm.log_likelihood([[x, W * x]])) | (gmm.log_likelihood([[x, W * x]]) == -np.inf))


def test_gmr_near_queries_unchanged_and_mixed_batches():
    gmm = _gmm()
    X = np.array([[0.1], [1.5], [2.9], [1e300], [0.2]])
    mean = gmm.regress(X, [0])
    np.testing.assert_array_equal(mean[[0, 1, 2, 4]], gmm.regress(X[[0, 1, 2, 4]], [0]))
    assert np.isfinite(mean[3, 0])
    # far but finite distances (1e10): covariance = the nearest component's conditional one,
    # not the cancelled difference of second moments (which gave 0)
    _, cov = gmm.regress([[1e10]], [0], return_cov=True)
    k = int(np.argmin(np.abs(gmm.conditional_terms([0]).maps[:, 0, 0])))
    np.testing.assert_allclose(cov[0], gmm.conditional_terms([0]).covariances[k], rtol=1e-6)


def test_gaussian_mixture_sizes_and_counts():
    gmm = _gmm()
    with pytest.raises(ValueError, match="n_samples"):
        gmm.sample(2**62)
    with pytest.raises(ValueError, match="n_samples"):
        gmm.sample(2.5)
    with pytest.raises(ValueError, match="n_samples"):
        gmm.sample(-1)
    assert gmm.sample(0).shape == (0, 2)
    X = np.random.default_rng(0).normal(size=(20, 2))
    for name, value, err in (("max_iter", 2.5, TypeError), ("max_iter", 0, ValueError),
                             ("n_init", "3", TypeError), ("tol", np.nan, ValueError),
                             ("reg_covar", "x", ValueError), ("n_components", True, ValueError)):
        with pytest.raises(err, match=name):
            GaussianMixture(**{name: value}).fit(X)
    with pytest.raises(TypeError, match="X"):
        GaussianMixture().fit([["a", "b"]])
    with pytest.raises(ValueError, match="n_std"):
        gmm.ellipses(n_std=np.inf)


# --------------------------------------------------------------------------- atomic fits


def _transitions(seed=0, n=200):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 2))
    U = rng.normal(size=(n, 1))
    Xn = X @ np.array([[1.0, 0.1], [0.0, 1.0]]).T + U @ np.array([[0.0, 0.1]]) + 0.01 * rng.normal(size=(n, 2))
    return X, U, Xn


@pytest.mark.parametrize("make", [lambda: LinearGaussianDynamics(),
                                  lambda: LocallyLinearDynamics(n_components=2, random_state=0)])
def test_dynamics_fit_that_raises_changes_nothing(make):
    X, U, Xn = _transitions()
    model = make().fit(X, U, Xn)
    before = _state(model)
    prediction = model.predict(X[:5], U[:5])
    bad_inputs = [(X, U, np.where(np.arange(len(X))[:, None] == 3, np.nan, Xn)),
                  (X, U[:-1], Xn), (X * 1e200, U, Xn * 1e200), ("abc", U, Xn)]
    for args in bad_inputs:
        with pytest.raises((ValueError, TypeError)):
            model.fit(*args)
        _assert_same(_state(model), before)
        np.testing.assert_array_equal(model.predict(X[:5], U[:5]), prediction)


def test_gaussian_mixture_fit_that_raises_changes_nothing():
    gmm = _gmm()
    before = _state(gmm)
    mean = gmm.regress([[0.5]], [0])
    for bad in ([[np.nan, 0.0]] * 5, np.zeros((1, 2)), "abc", np.zeros((10, 3))[:, :0]):
        with pytest.raises((ValueError, TypeError)):
            gmm.fit(bad)
        _assert_same(_state(gmm), before)
        np.testing.assert_array_equal(gmm.regress([[0.5]], [0]), mean)


def test_dmp_fit_and_rollout_that_raise_change_nothing():
    t = np.linspace(0, 1, 50)
    Y = np.column_stack([np.sin(t), t ** 2 + t])
    dmp = DMP(n_dims=2, dt=0.02).fit(Y)
    before = _state(dmp)
    for bad in (Y * 1e307, Y[:2], np.where(t[:, None] > 0.5, np.nan, Y)):
        with pytest.raises(ValueError, match="Y"):
            dmp.fit(bad)
        _assert_same(_state(dmp), before)
    with pytest.raises(ValueError, match="n_steps"):
        dmp.rollout(n_steps=10**12)
    with pytest.raises(TypeError, match="n_steps"):
        dmp.rollout(n_steps=1e300)
    with pytest.raises(ValueError, match="t_start"):
        dmp.rollout(t_start=np.nan)
    with pytest.raises(TypeError, match="t"):
        dmp.step("0", Y[0], np.zeros(2))
    with pytest.raises(ValueError, match="t"):
        dmp.phase([np.nan])
    _assert_same(_state(dmp), before)


def test_tasks_bound_their_sizes():
    with pytest.raises(ValueError, match="duration / dt"):
        ViaPointTask(duration=1e300, via_time=0.3)
    task = ViaPointTask()
    with pytest.raises(ValueError, match="n_episodes"):
        task.rollout(lambda t, x: np.zeros((len(x), 1)), 2**62)
    with pytest.raises(TypeError, match="n_episodes"):
        task.transitions(1e300)


# --------------------------------------------------------------------------- model files


class _InfHolder:
    """A registered test model whose ``bounds`` may hold inf (and ``values`` may not)."""

    nonfinite_arrays = ("bounds",)

    def __init__(self, values, bounds):
        self.values, self.bounds = np.asarray(values, float), np.asarray(bounds, float)

    def to_state(self):
        return {}, {"values": self.values, "bounds": self.bounds}

    @classmethod
    def from_state(cls, params, arrays):
        return cls(arrays["values"], arrays["bounds"])


_InfHolder.__module__ = "probmp.test_models"  # io.load trusts probmp's own names only
io.register(_InfHolder)


def _rewrite(path, out, change):
    """Copy the model file ``path`` to ``out`` with ``change(arrays)`` applied and a valid checksum."""
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    import json
    header = json.loads(arrays.pop("__header__").tobytes())
    change(arrays)
    header.pop("sha256")
    header["arrays"] = {k: {"shape": list(a.shape), "dtype": a.dtype.str} for k, a in arrays.items()}
    header["sha256"] = io._digest(header, arrays)  # noqa: SLF001 - the test forges a valid checksum
    np.savez(out, __header__=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    return out


def test_load_refuses_non_finite_arrays_naming_them(tmp_path):
    gmm = _gmm()
    path = io.save(gmm, tmp_path / "gmm")

    def poison(arrays):
        arrays["model/means"] = arrays["model/means"].copy()
        arrays["model/means"][1, 0] = np.inf

    bad = _rewrite(path, tmp_path / "bad.npz", poison)
    with pytest.raises(ValueError, match="'model/means' holds NaN or inf"):
        io.load(bad)
    # nested: a PMP's dynamics
    pmp = _pmp()
    path = io.save(pmp, tmp_path / "pmp")

    def poison_nested(arrays):
        arrays["model/dynamics/A"] = np.full_like(arrays["model/dynamics/A"], np.nan)

    with pytest.raises(ValueError, match="'model/dynamics/A' holds NaN"):
        io.load(_rewrite(path, tmp_path / "bad_pmp.npz", poison_nested))

    def poison_own(arrays):
        arrays["model/via0/target"] = np.array([np.nan])

    with pytest.raises(ValueError, match="'model/via0/target' holds NaN"):
        io.load(_rewrite(path, tmp_path / "bad_pmp2.npz", poison_own))
    np.testing.assert_array_equal(io.load(path).get_theta(), pmp.get_theta())


def test_load_allows_non_finite_entries_where_the_class_declares_them(tmp_path):
    path = io.save(_InfHolder([1.0, 2.0], [-np.inf, np.inf]), tmp_path / "holder")
    model = io.load(path)
    np.testing.assert_array_equal(model.bounds, [-np.inf, np.inf])
    bad = io.save(_InfHolder([np.nan, 2.0], [0.0, 1.0]), tmp_path / "holder_bad")
    with pytest.raises(ValueError, match="'model/values' holds NaN or inf"):
        io.load(bad)


def test_load_says_what_is_wrong_with_a_file(tmp_path):
    good = io.save(_gmm(), tmp_path / "good")
    data = good.read_bytes()
    cases = {}
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    cases["truncated.npz"] = "truncated or damaged"
    (tmp_path / "text.npz").write_text("weights: 0.5 0.5\nmeans: 0 0\n")
    cases["text.npz"] = "plain text file"
    (tmp_path / "empty.npz").write_bytes(b"")
    cases["empty.npz"] = "empty file"
    np.save(tmp_path / "single.npy", np.zeros(3))
    (tmp_path / "single.npz").write_bytes((tmp_path / "single.npy").read_bytes())
    cases["single.npz"] = "single .npy array"
    (tmp_path / "pickle.npz").write_bytes(pickle.dumps({"a": 1}))
    cases["pickle.npz"] = "a pickle file"
    np.savez(tmp_path / "plain.npz", a=np.zeros(2))
    cases["plain.npz"] = "without the __header__ member"
    np.savez(tmp_path / "objects.npz", __header__=np.zeros(2, np.uint8), a=np.array([{"x": 1}], dtype=object))
    cases["objects.npz"] = "'a' holds pickled Python objects"
    buf = pyio.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("notes.txt", "hello")
    (tmp_path / "zip.npz").write_bytes(buf.getvalue())
    cases["zip.npz"] = "'notes.txt' is not a numpy array"
    for name, message in cases.items():
        with pytest.raises(ValueError, match=message) as info:
            io.load(tmp_path / name)
        if name != "objects.npz" and name != "pickle.npz":
            assert "pickled" not in str(info.value), name
    # a damaged member (flipped byte inside the data): CRC or checksum, never "pickled"
    damaged = bytearray(data)
    damaged[len(damaged) // 3] ^= 0xFF
    (tmp_path / "damaged.npz").write_bytes(bytes(damaged))
    with pytest.raises(ValueError) as info:
        io.load(tmp_path / "damaged.npz")
    assert "pickled" not in str(info.value)


# --------------------------------------------------------------------------- determinism


def test_policy_search_depends_only_on_its_seed_not_on_the_global_random_state():
    from probmp.policy_search import PolicySearch

    def objective(thetas, n, rng):
        return (thetas ** 2).sum(1) + 0.1 * rng.standard_normal(len(thetas))

    results = []
    for seed in (1, 2):
        np.random.seed(seed)
        np.random.random(7 * seed)
        results.append(PolicySearch(objective, [1.0, 2.0, 3.0], 0.5, max_episodes=200, random_state=0,
                                    bounds=([-5.0] * 3, [5.0] * 3)).run())
    np.testing.assert_array_equal(results[0].params, results[1].params)
    np.testing.assert_array_equal(results[0].costs, results[1].costs)


def test_policy_search_refuses_bad_settings_naming_them():
    from probmp.policy_search import PolicySearch

    def objective(thetas, n, rng):
        return np.zeros(len(thetas))

    for kwargs, name, err in ((dict(sigma0="0.5"), "sigma0", TypeError), (dict(sigma0=np.nan), "sigma0", ValueError),
                              (dict(popsize=2**62), "popsize", ValueError), (dict(popsize=2.5), "popsize", TypeError),
                              (dict(max_episodes=1e300), "max_episodes", TypeError)):
        args = {"objective": objective, "x0": [0.0, 0.0], "sigma0": 1.0, **kwargs}
        with pytest.raises(err, match=name):
            PolicySearch(**args).run()
    with pytest.raises(ValueError, match="NaN costs"):
        PolicySearch(lambda th, n, rng: np.full(len(th), np.nan), [0.0, 0.0], 1.0, max_episodes=100).run()


def test_quat_normalize_refuses_zero_and_survives_huge_quaternions():
    from probmp.rotations import quat_normalize, quat_normalize_scalar

    with pytest.raises(ValueError, match="q holds a zero quaternion"):
        quat_normalize([[1.0, 0, 0, 0], [0.0, 0, 0, 0]])
    with pytest.raises(ValueError, match="q is a zero quaternion"):
        quat_normalize_scalar((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\)"):
        quat_normalize([1.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="q"):
        quat_normalize("abcd")
    s = np.sqrt(0.5)
    np.testing.assert_allclose(quat_normalize([1e300, 1e300, 0.0, 0.0]), [s, s, 0, 0], rtol=1e-15)
    np.testing.assert_allclose(quat_normalize_scalar((1e300, -1e300, 0.0, 0.0)), (s, -s, 0, 0), rtol=1e-15)
    q = np.random.default_rng(0).normal(size=(5, 4))
    np.testing.assert_array_equal(quat_normalize(q), q / np.linalg.norm(q, axis=-1, keepdims=True))


@pytest.mark.parametrize("kind", ["linear_dynamics", "lwpr"])
def test_load_refuses_the_issues_non_finite_files(tmp_path, kind):
    """LWPR and LinearGaussianDynamics files with a valid checksum but a NaN array loaded
    silently and predicted NaN."""
    X, U, Xn = _transitions()
    if kind == "lwpr":
        from probmp.regression.lwpr import LWPR

        model = LWPR().fit(X, Xn)
    else:
        model = LinearGaussianDynamics().fit(X, U, Xn)
    path = io.save(model, tmp_path / kind)
    with np.load(path) as npz:
        name = next(k for k in npz.files if k != "__header__" and npz[k].dtype.kind == "f" and npz[k].size)

    def poison(arrays):
        arrays[name] = np.full_like(arrays[name], np.nan)

    with pytest.raises(ValueError, match=f"'{name}' holds NaN or inf"):
        io.load(_rewrite(path, tmp_path / "bad.npz", poison))
    assert type(io.load(path)) is type(model)


def test_rotations_and_random_states_name_bad_arguments():
    from probmp import rotations as rot
    from probmp.validation import check_random_state

    for f, arg, name in ((rot.quat_multiply, ([1.0, 0, 0], [1.0, 0, 0, 0]), "a"),
                         (rot.quat_multiply, ([1.0, 0, 0, 0], "abcd"), "b"),
                         (rot.quat_exp, (np.nan,), "v"), (rot.quat_log, ([[1.0, 0.0]],), "q"),
                         (rot.quat_to_matrix, ((),), "q"), (rot.rotate, ([1.0, 0, 0, 0], [1.0]), "v"),
                         (rot.quat_angle, (None, [1.0, 0, 0, 0]), "a"), (rot.quat_conjugate, ("q",), "q")):
        with pytest.raises((TypeError, ValueError), match=name):
            f(*arg)
    for bad, err in ((-1, ValueError), (True, TypeError), ("1", TypeError), (1.5, TypeError)):
        with pytest.raises(err, match="random_state"):
            check_random_state(bad)
