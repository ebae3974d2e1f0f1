"""Tests of probmp.regression.lwpr.LWPR."""

import numpy as np
import pytest

from probmp.regression._lwpr_kernels import FIELDS, views
from probmp.regression.lwpr import LWPR
from probmp import io


def cross(X):
    return np.maximum.reduce([np.exp(-10 * X[:, 0] ** 2), np.exp(-50 * X[:, 1] ** 2),
                              1.25 * np.exp(-5 * (X ** 2).sum(1))])


@pytest.fixture(scope="module")
def cross_model():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (500, 2))
    Y = cross(X) + rng.normal(0, 0.1, 500)
    model = LWPR(init_D=50.0, init_alpha=250.0, w_gen=0.2)
    for _ in range(8):
        order = rng.permutation(500)
        model.partial_fit(X[order], Y[order])
    return model


def test_cross_nmse(cross_model):
    g = np.linspace(-1, 1, 41)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    T = cross(G)
    P = cross_model.predict(G)[:, 0]
    nmse = np.mean((P - T) ** 2) / np.var(T)
    # 8 epochs with the library demo's settings; benchmarks/lwpr.py (tuned settings, 60 epochs)
    # reaches 0.014-0.026 over ten data draws
    assert nmse < 0.075, nmse
    assert 20 <= cross_model.n_receptive_fields <= 120


def test_confidence(cross_model):
    Y, S = cross_model.predict(np.array([[0.0, 0.0], [0.5, -0.5], [30.0, 30.0]]), return_std=True)
    assert Y.shape == S.shape == (3, 1)
    assert np.all(np.isfinite(S[:2])) and np.all(S[:2] > 0)
    assert S[2, 0] == np.inf and Y[2, 0] == 0.0  # no receptive field out there


def test_linear_function():
    rng = np.random.default_rng(1)
    # one input: one PLS projection is weighted least squares, exact on a line
    X = rng.uniform(-1, 1, (300, 1))
    model = LWPR(init_D=4.0).partial_fit(X, 2.0 * X[:, 0] - 0.3)
    Xt = rng.uniform(-0.9, 0.9, (100, 1))
    np.testing.assert_allclose(model.predict(Xt)[:, 0], 2.0 * Xt[:, 0] - 0.3, atol=1e-8)
    # two inputs, two outputs: incremental PLS with drifting local means is close, not exact
    A = np.array([[1.5, -2.0], [0.3, 0.2]])
    b = np.array([0.7, -0.2])
    X = rng.uniform(-1, 1, (400, 2))
    Y = X @ A.T + b
    model = LWPR(init_D=4.0).fit(X, Y, n_epochs=5)
    Xt = rng.uniform(-0.8, 0.8, (200, 2))
    rmse = np.sqrt(np.mean((model.predict(Xt) - (Xt @ A.T + b)) ** 2, axis=0))
    assert np.all(rmse < 0.01 * Y.std(axis=0)), rmse


def test_update_prediction_matches_predict():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (300, 2))
    Y = np.sin(3 * X[:, :1]) * X[:, 1:]
    model = LWPR(init_D=10.0, update_D=False, w_prune=10.0)
    model.partial_fit(X, Y)
    model.partial_fit(X, Y)
    for i in range(20):
        x = rng.uniform(-0.9, 0.9, 2)
        n_before = model.n_receptive_fields
        yp = model._update(x, np.sin(3 * x[:1]) * x[1:])  # the prediction the compiled update makes
        if model.n_receptive_fields == n_before:
            np.testing.assert_allclose(yp, model.predict(x)[0], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("meta", [False, True])
def test_diagonal_path_matches_full_matrix_path(meta):
    """The diagonal shortcut of the metric update equals the general upper-triangular code."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (600, 2))
    Y = cross(X)[:, None]
    a = LWPR(init_D=30.0, init_alpha=100.0, meta=meta)
    b = LWPR(init_D=30.0, init_alpha=100.0, meta=meta)
    b._setup(2, 1)
    b.diag_only = False  # keeps the diagonal mask of the set-up: general code, diagonal metric
    a.partial_fit(X, Y)
    b.partial_fit(X, Y)
    assert a.n_receptive_fields == b.n_receptive_fields
    G = rng.uniform(-1, 1, (100, 2))
    np.testing.assert_allclose(a.predict(G), b.predict(G), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(a.receptive_fields()[1], b.receptive_fields()[1], rtol=1e-7)


def test_projections_added_in_higher_dimensions():
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (1500, 4))
    Y = (X @ np.array([1.0, -1.0, 0.5, 2.0]))[:, None] + 0.3 * np.sin(4 * X[:, :1])
    model = LWPR(init_D=2.0, diag_only=False)
    model.partial_fit(X, Y)
    nreg = views(model._states[0][: model.n_receptive_fields], model._layout)["nreg"]
    assert max(nreg) > 2  # PLS grew beyond the initial two projections
    err = model.predict(X[:200]) - Y[:200]
    assert np.sqrt(np.mean(err ** 2)) < 0.3


def test_distance_metric_adaptation_helps():
    """On low-noise CROSS data, adapting D beats the fixed initial metric, and narrows the RFs."""
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (1000, 2))
    Y = cross(X) + rng.uniform(-0.05, 0.05, 1000)
    g = np.linspace(-1, 1, 41)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    err = {}
    for update_D in (True, False):
        model = LWPR(init_D=50.0, init_alpha=250.0, w_gen=0.2, update_D=update_D)
        model.fit(X, Y, n_epochs=5)
        err[update_D] = np.mean((model.predict(G)[:, 0] - cross(G)) ** 2) / np.var(cross(G))
        if update_D:
            _, D = model.receptive_fields()
            assert D[:, 1, 1].max() > 1.5 * 50.0  # the narrow ridge along x2 needs narrower RFs
    assert err[True] < 0.75 * err[False], err


def test_normalisation_is_equivalent_to_scaled_problem():
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 1, (300, 2))
    Y = np.sin(2 * X[:, :1]) + X[:, 1:]
    a = LWPR(init_D=10.0).partial_fit(X, Y)
    b = LWPR(init_D=10.0, norm_in=np.array([10.0, 0.1]), norm_out=np.array([5.0]))
    b.partial_fit(X * [10.0, 0.1], Y * 5.0)
    G = rng.uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(b.predict(G * [10.0, 0.1]) / 5.0, a.predict(G), rtol=1e-8, atol=1e-10)


def test_save_load_bit_for_bit(tmp_path, cross_model):
    path = io.save(cross_model, tmp_path / "lwpr")
    loaded = io.load(path)
    G = np.random.default_rng(7).uniform(-1, 1, (300, 2))
    y1, s1 = cross_model.predict(G, return_std=True)
    y2, s2 = loaded.predict(G, return_std=True)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(s1, s2)
    # learning continues identically
    a = io.load(path)
    b = io.load(path)
    X = G[:50]
    Y = cross(X)
    a.partial_fit(X, Y)
    b.partial_fit(X, Y)
    np.testing.assert_array_equal(a.predict(G), b.predict(G))
    assert loaded.n_receptive_fields == cross_model.n_receptive_fields


def test_bad_input():
    with pytest.raises(ValueError, match="X must have shape"):
        LWPR().partial_fit(np.zeros(0), np.zeros(1))
    with pytest.raises(ValueError, match="X must have at least one column"):
        LWPR().fit(np.zeros((3, 0)), np.zeros(3))
    with pytest.raises(ValueError, match="init_D"):
        LWPR(init_D=np.array([[1.0, 2.0], [2.0, 1.0]]), diag_only=False).partial_fit(np.zeros(2), [0.0])
    with pytest.raises(ValueError, match="diagonal"):
        LWPR(init_D=np.array([[2.0, 0.5], [0.5, 2.0]])).partial_fit(np.zeros(2), [0.0])
    with pytest.raises(ValueError, match="init_D must be a scalar"):
        LWPR(init_D=np.ones(3)).fit(np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="kernel"):
        LWPR(kernel="box").fit(np.zeros((1, 2)), [0.0])
    with pytest.raises(ValueError, match="w_gen"):
        LWPR(w_gen=-0.1).fit(np.zeros((1, 2)), [0.0])
    with pytest.raises(ValueError, match="norm_in must be > 0"):
        LWPR(norm_in=[1.0, 0.0]).fit(np.zeros((1, 2)), [0.0])
    with pytest.raises(ValueError, match="norm_out must be > 0"):
        LWPR(norm_out=[1.0, -2.0]).fit(np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="norm_out must have shape"):
        LWPR(norm_out=[1.0, 2.0]).partial_fit(np.zeros(2), [0.0])
    with pytest.raises(ValueError, match="X contains NaN"):
        LWPR().partial_fit(np.array([np.nan, 0.0]), [0.0])
    with pytest.raises(ValueError, match="Y contains NaN"):
        LWPR().partial_fit(np.zeros(2), [np.nan])
    with pytest.raises(ValueError, match="Y must have shape"):
        LWPR().fit(np.zeros((4, 2)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="X must have 2 dimension"):
        LWPR().fit(np.zeros(4), np.zeros(4))
    with pytest.raises(TypeError, match="X must be a numeric array"):
        LWPR().partial_fit(["a", "b"], [0.0])
    model = LWPR().partial_fit(np.zeros(2), [0.0])  # two inputs, one output from now on
    with pytest.raises(ValueError, match="X must have shape"):
        model.partial_fit(np.zeros(3), [0.0])
    with pytest.raises(ValueError, match="X contains NaN"):
        model.partial_fit(np.array([np.nan, 0.0]), [0.0])
    with pytest.raises(ValueError, match="Y must have shape"):
        model.partial_fit(np.zeros(2), [0.0, 1.0])
    with pytest.raises(ValueError, match="Y contains NaN"):
        model.partial_fit(np.zeros(2), [np.inf])
    with pytest.raises(ValueError, match="X must have shape"):
        model.partial_fit(np.zeros((4, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="Y must have shape"):
        model.partial_fit(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="Y must have shape"):
        model.partial_fit(np.zeros((4, 2)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="X contains NaN"):
        model.partial_fit(np.full((4, 2), np.inf), np.zeros(4))
    with pytest.raises(ValueError, match="X must have shape"):
        model.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="output must be <= 0"):
        model.receptive_fields(1)
    assert model.n_data == 1  # the rejected samples left the model as it was


def test_bisquare_kernel_runs():
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (300, 1))
    model = LWPR(init_D=20.0, kernel="bisquare").partial_fit(X, np.sin(3 * X))
    err = model.predict(X) - np.sin(3 * X)
    assert np.sqrt(np.mean(err ** 2)) < 0.1


@pytest.mark.parametrize("meta", [False, True])
def test_outputs_learn_independently(meta):
    """Each output has its own RFs: a two-output model equals two one-output models bit for bit
    (the compiled update reuses its work buffers across receptive fields)."""
    rng = np.random.default_rng(9)
    X = rng.uniform(-1, 1, (400, 2))
    Y = np.c_[cross(X), np.sin(3 * X[:, 0]) * X[:, 1]]
    kw = dict(init_D=40.0, init_alpha=100.0, meta=meta)
    both = LWPR(**kw).partial_fit(X, Y)
    G = rng.uniform(-1, 1, (200, 2))
    for o in range(2):
        single = LWPR(**kw).partial_fit(X, Y[:, o])
        assert single.n_receptive_fields == both.n_receptive_fields_per_output[o]
        np.testing.assert_array_equal(single.predict(G)[:, 0], both.predict(G)[:, o])


# ---------------------------------------------------------------- the compiled update
_CONFIGS = {
    "cross-meta": (2, 1, dict(init_D=100.0, init_alpha=250.0, w_gen=0.2, meta=True, penalty=1e-8)),
    "full-metric-meta-3d": (3, 1, dict(init_D=2.0, diag_only=False, meta=True)),
    "bisquare-prune-2out": (2, 2, dict(init_D=5.0, w_gen=0.5, w_prune=0.6, kernel="bisquare",
                                       norm_in=np.array([2.0, 0.5]), norm_out=np.array([3.0, 0.2]))),
}


def _stream(n_in, n_out, n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, n_in))
    Y = np.sin(2.0 * X @ np.linspace(1.0, -0.5, n_in))[:, None] + 0.3 * X[:, :1] * np.arange(1, n_out + 1)
    return X, Y + rng.normal(0, 0.05, Y.shape)


def _assert_same_model(a, b):
    assert a.n_receptive_fields_per_output == b.n_receptive_fields_per_output
    assert a._n_pruned == b._n_pruned and a.n_data == b.n_data
    assert a.n_features_in_ == b.n_features_in_ and a.n_outputs_ == b.n_outputs_
    for o in range(a.n_outputs_):
        R = a._n_rfs[o]
        np.testing.assert_array_equal(a._states[o][:R], b._states[o][:R])
    np.testing.assert_array_equal(a._mean_x, b._mean_x)
    np.testing.assert_array_equal(a._var_x, b._var_x)


@pytest.mark.parametrize("config", sorted(_CONFIGS))
def test_update_batch_equals_repeated_update(config):
    n_in, n_out, kw = _CONFIGS[config]
    X, Y = _stream(n_in, n_out, 400, 10)
    a = LWPR(**kw).partial_fit(X, Y)
    b = LWPR(**kw)
    for x, y in zip(X, Y):
        assert b.partial_fit(x, y) is b
    _assert_same_model(a, b)
    G = np.random.default_rng(11).uniform(-1, 1, (100, n_in))
    np.testing.assert_array_equal(a.predict(G, return_std=True)[1], b.predict(G, return_std=True)[1])
    if config == "bisquare-prune-2out":
        assert min(a._n_pruned) > 0  # the pruning path ran


def test_update_accepts_any_memory_layout():
    """Non-contiguous rows, integer arrays and lists give the same model as contiguous floats."""
    X, Y = _stream(3, 1, 150, 12)
    a = LWPR(init_D=2.0, diag_only=False).partial_fit(X, Y)
    b = LWPR(init_D=2.0, diag_only=False)
    XT = np.asfortranarray(X)  # rows are strided
    for i in range(len(X)):
        b.partial_fit(XT[i], float(Y[i, 0]))
    _assert_same_model(a, b)
    c = LWPR(init_D=5.0)
    d = LWPR(init_D=5.0)
    for x in ([0, 1], [1, 0], [1, 1], [0, 0]):
        c.partial_fit(x, [x[0] - x[1]])
        d.partial_fit(np.array(x, dtype=float), np.array([x[0] - x[1]], dtype=float))
    _assert_same_model(c, d)


@pytest.mark.parametrize("config", sorted(_CONFIGS))
def test_loaded_model_keeps_learning_identically(tmp_path, config):
    n_in, n_out, kw = _CONFIGS[config]
    X, Y = _stream(n_in, n_out, 300, 13)
    model = LWPR(**kw).partial_fit(X[:200], Y[:200])
    loaded = io.load(io.save(model, tmp_path / "m"))
    _assert_same_model(model, loaded)
    for x, y in zip(X[200:], Y[200:]):
        model.partial_fit(x, y)
        loaded.partial_fit(x, y)
    _assert_same_model(model, loaded)


def test_full_metric_meta_learning_invariants():
    """The upper-triangular metric path with meta learning: M stays upper triangular with
    adapted off-diagonal entries, D = MᵀM is positive definite, and the learning rates
    α = exp(b) stay within the library's bounds e^±10."""
    X, Y = _stream(3, 1, 1200, 14)
    model = LWPR(init_D=4.0, init_alpha=20.0, diag_only=False, meta=True).partial_fit(X, Y)
    v = views(model._states[0][: model.n_receptive_fields], model._layout)
    M, D, alpha, b = v["M"], v["D"], v["alpha"], v["b"]
    lower = np.tril(np.ones((3, 3)), -1).astype(bool)
    assert np.all(M[:, lower] == 0) and np.all(alpha[:, lower] == 0)
    assert np.max(np.abs(M[:, ~lower & ~np.eye(3, dtype=bool)])) > 1e-3  # off-diagonal entries moved
    np.testing.assert_allclose(D, np.swapaxes(M, 1, 2) @ M, rtol=1e-12, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(D) > 0)
    upper = ~lower
    assert np.all(np.abs(b[:, upper]) <= 10.0)
    # α = exp(b) except where a too-large step halved it: then α = exp(b) / 2^k
    k = np.log2(np.exp(b[:, upper]) / alpha[:, upper])
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert np.all(np.round(k) >= 0)
    # the metric changed from the initial one, and the rates were meta-learned
    assert np.max(np.abs(D - 4.0 * np.eye(3))) > 0.1
    assert np.ptp(alpha[:, upper]) > 1.0


def _largest_diagonal_shrink(guard_metric, epochs=6):
    """Smallest per-update ratio new/old of any RF's metric diagonal D_ii, on CROSS data with
    aggressive settings (large, meta-learned rates; strong forgetting)."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (500, 2))
    Y = cross(X) + rng.normal(0, 0.1, 500)
    model = LWPR(init_D=40.0, init_alpha=100.0, meta=True, meta_rate=100.0, penalty=1e-8, w_gen=0.45,
                 init_lambda=0.993, guard_metric=guard_metric)
    order = np.random.default_rng(1)
    worst = np.inf
    for _ in range(epochs):
        for i in order.permutation(500):
            before = np.diagonal(model.receptive_fields(0)[1], axis1=1, axis2=2) if model.n_receptive_fields else None
            model.partial_fit(X[i], Y[i:i + 1])
            if before is not None:
                after = np.diagonal(model.receptive_fields(0)[1], axis1=1, axis2=2)[: len(before)]
                worst = min(worst, float((after / before).min()))
    return worst, np.diagonal(model.receptive_fields(0)[1], axis1=1, axis2=2).min()


def test_guard_metric_bounds_the_shrinking_of_the_metric():
    # the library's rule bounds a step by 10% of the largest |M_ij|: a small diagonal entry
    # can collapse in one step (D_ii -> ~0: the RF becomes unbounded along that axis)
    ratio_lib, min_d_lib = _largest_diagonal_shrink(False)
    assert ratio_lib < 0.1 and min_d_lib < 1.0, (ratio_lib, min_d_lib)
    # guarded: M_ii shrinks by at most 10% an update, so D_ii = M_ii² by at most 19%
    ratio, min_d = _largest_diagonal_shrink(True)
    assert ratio >= 0.81 - 1e-12, ratio
    assert min_d > 1.0, min_d


# ---------------------------------------------------------------- the estimator protocol
def test_estimator_protocol():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    model = LWPR(init_D=np.array([4.0, 9.0]), w_gen=0.3, meta=True)
    assert model.get_params()["w_gen"] == 0.3 and "n_in" not in model.get_params()
    with pytest.raises(NotFittedError):
        model.predict(np.zeros((1, 2)))
    with pytest.raises(NotFittedError):
        model.receptive_fields()
    with pytest.raises(NotFittedError):
        model.to_state()
    assert model.n_receptive_fields == 0 and model.n_receptive_fields_per_output == [] and model.n_data == 0
    X, Y = _stream(2, 3, 200, 20)
    assert model.fit(X, Y, n_epochs=2) is model
    assert (model.n_features_in_, model.n_outputs_, model.n_data) == (2, 3, 400)
    assert model.predict(X[:5]).shape == (5, 3)
    twin = clone(model)
    assert not hasattr(twin, "n_features_in_")
    assert twin.get_params()["init_D"] is not model.init_D
    np.testing.assert_array_equal(twin.get_params()["init_D"], model.init_D)
    twin.set_params(w_gen=0.3).fit(X, Y, n_epochs=2)
    np.testing.assert_array_equal(twin.predict(X), model.predict(X))
    # fit starts afresh (and may change the shapes); partial_fit continues
    model.set_params(init_D=np.array([4.0])).fit(X[:, :1], Y[:, 0])
    assert (model.n_features_in_, model.n_outputs_, model.n_data) == (1, 1, 200)
    fresh = LWPR(init_D=np.array([4.0]), w_gen=0.3, meta=True).fit(X[:, :1], Y[:, 0])
    np.testing.assert_array_equal(model.predict(X[:, :1]), fresh.predict(X[:, :1]))
    for n_epochs in (2.5, -1, 0, True, "2"):
        with pytest.raises((TypeError, ValueError), match="n_epochs"):
            LWPR().fit(X, Y, n_epochs=n_epochs)


def test_partial_fit_rows_and_single_samples():
    """partial_fit with rows equals partial_fit sample by sample (1-D X is one sample), also
    in pieces; fit(n_epochs=2) equals two passes of partial_fit."""
    X, Y = _stream(3, 2, 150, 21)
    kw = dict(init_D=3.0, diag_only=False)
    rows = LWPR(**kw).partial_fit(X, Y)
    single = LWPR(**kw)
    for x, y in zip(X, Y):
        single.partial_fit(x, y)
    pieces = LWPR(**kw).partial_fit(X[:1], Y[:1]).partial_fit(X[1:70], Y[1:70]).partial_fit(X[70:], Y[70:])
    _assert_same_model(rows, single)
    _assert_same_model(rows, pieces)
    two = LWPR(**kw).fit(X, Y, n_epochs=2)
    _assert_same_model(two, LWPR(**kw).partial_fit(X, Y).partial_fit(X, Y))
    # one output: a scalar y, a (1,) y and a column give the same model
    a = LWPR(init_D=5.0)
    b = LWPR(init_D=5.0)
    for x, y in zip(X[:, :2], Y[:, 0]):
        a.partial_fit(x, y)
        b.partial_fit(x, [y])
    _assert_same_model(a, b)
    _assert_same_model(a, LWPR(init_D=5.0).partial_fit(X[:, :2], Y[:, :1]))


# ---------------------------------------------------------------- kernel == numpy reference
def _reference_configs():
    for diag_only in (True, False):
        for meta in (False, True):
            for kernel in ("gaussian", "bisquare"):
                for update_D in (True, False):
                    yield dict(init_D=4.0, init_alpha=100.0, init_lambda=0.99, w_gen=0.3, penalty=1e-7,
                               w_prune=0.7 if kernel == "bisquare" else 1.0, diag_only=diag_only, meta=meta,
                               kernel=kernel, update_D=update_D)


@pytest.mark.parametrize("kw", list(_reference_configs()),
                         ids=lambda kw: "-".join(f"{k}={kw[k]}" for k in ("diag_only", "meta", "kernel", "update_D")))
def test_kernels_agree_with_numpy_reference(kw):
    """The compiled update and prediction equal the readable numpy version of
    probmp.regression.lwpr_reference, sample by sample over 300 samples: the number of RFs
    and projections exactly, centres, metrics, rates and the PLS model to 1e-10 relative,
    predictions and confidence bounds likewise, as |kernel − reference| / (1 + |reference|).
    (Measured: <= 1e-15 for diagonal metrics, ~1e-12 for full metrics, where numpy's
    matrix products round differently from the kernel's loops; over 2000 samples the
    largest difference seen was 5e-11, full metric with the bisquare kernel.)"""
    from probmp.regression import lwpr_reference as ref

    n_in = 2 if kw["diag_only"] else 3
    X, Y = _stream(n_in, 2, 300, 22)
    Y[:, 1] *= 3.0
    kw = dict(kw, norm_in=np.linspace(1.0, 2.0, n_in), norm_out=np.array([1.0, 3.0]))
    model = LWPR(**kw)
    slow = ref.new_model(n_in, 2, **kw)
    G = np.random.default_rng(23).uniform(-1, 1, (40, n_in))

    def rel(a, b):  # largest |a − b| / (1 + |b|); infinite entries (no RF active) must be equal
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape
        fin = np.isfinite(b)
        np.testing.assert_array_equal(a[~fin], b[~fin])
        return np.max(np.abs(a[fin] - b[fin]) / (1.0 + np.abs(b[fin])), initial=0.0)

    worst = 0.0
    for t, (x, y) in enumerate(zip(X, Y)):
        model.partial_fit(x, y)
        ref.update(slow, x, y)
        _, arrays = model.to_state()
        for o in range(2):
            rfs = slow.rfs[o]
            assert len(rfs) == model.n_receptive_fields_per_output[o], t
            np.testing.assert_array_equal(arrays[f"out{o}/nreg"], [rf.nreg for rf in rfs])
            np.testing.assert_array_equal(arrays[f"out{o}/trust"], [rf.trust for rf in rfs])
            for name in FIELDS:  # every field of every RF, by name
                if name in ("nreg", "trust"):
                    continue
                worst = max(worst, rel(arrays[f"out{o}/{name}"], np.array([getattr(rf, name) for rf in rfs])))
            c, D = model.receptive_fields(o)
            worst = max(worst, rel(c, np.array([rf.c for rf in rfs]) * kw["norm_in"]))
        if t % 60 == 59:
            for a, b in zip(model.predict(G, return_std=True), ref.predict(slow, G, return_std=True)):
                worst = max(worst, rel(a, b))
        assert worst < 1e-10, (t, worst)
    assert slow.n_pruned == model._n_pruned
    # the stream exercised what it should
    moved = any(np.max(np.abs(rf.D - 4.0 * np.eye(n_in))) > 1e-3 for rf in slow.rfs[0])
    assert moved == kw["update_D"]
    if kw["kernel"] == "bisquare":
        assert sum(slow.n_pruned) > 0
    if kw["meta"] and kw["update_D"]:
        assert max(np.ptp(rf.alpha[slow.mask]) for rf in slow.rfs[0]) > 1.0


def test_reference_prediction_is_the_updates_prediction():
    from probmp.regression import lwpr_reference as ref

    X, Y = _stream(2, 1, 200, 24)
    slow = ref.new_model(2, 1, init_D=10.0, update_D=False, w_prune=10.0)
    for x, y in zip(X, Y):
        ref.update(slow, x, y)
    x = np.array([0.1, -0.2])
    n_rf = len(slow.rfs[0])
    yp = ref.update(slow, x, np.sin(0.3))
    assert len(slow.rfs[0]) == n_rf
    np.testing.assert_allclose(yp, ref.predict(slow, x)[0], rtol=1e-12)


# ---------------------------------------------------------------- model files
def test_state_has_named_fields():
    X, Y = _stream(3, 2, 200, 25)
    model = LWPR(init_D=2.0, diag_only=False).fit(X, Y)
    params, arrays = model.to_state()
    assert LWPR.state_version == 2
    assert params["n_features_in"] == 3 and params["n_outputs"] == 2 and "n_in" not in params
    R = model.n_receptive_fields_per_output
    assert arrays["out0/c"].shape == (R[0], 3) and arrays["out1/M"].shape == (R[1], 3, 3)
    assert arrays["out0/beta"].shape == (R[0], 3) and arrays["out0/nreg"].dtype == np.int64
    assert arrays["out1/trust"].dtype == np.bool_
    c, D = model.receptive_fields(1)
    np.testing.assert_array_equal(arrays["out1/c"], c)
    np.testing.assert_array_equal(arrays["out1/D"], D)
    assert not any(k.startswith("rf") for k in arrays)
    assert params["init_D"] == 2.0 and params["norm_in"] is None and "params/init_D" not in arrays
    # the hyperparameters come back as they were given
    for kw in (dict(init_D=np.array([2.0, 3.0, 4.0]), norm_out=[1.0, 2.0]), dict(init_alpha=np.full((3, 3), 7.0))):
        model = LWPR(**kw).fit(X, Y)
        loaded = LWPR.from_state(*model.to_state())
        for name, value in kw.items():
            got = loaded.get_params()[name]
            assert type(got) is type(value)
            np.testing.assert_array_equal(got, value)
    bad = dict(arrays, **{"out0/M": arrays["out0/M"][:, :2]})
    with pytest.raises(ValueError, match="out0/M has shape"):
        LWPR.from_state(params, bad)


def _v1_state(model):
    """The state as commit 84c22ba's ``LWPR._to_state`` wrote it: the packed rows
    ``rf{o}`` (R, n_state) of the layout of that commit, and n_in / n_out."""
    params, arrays = model.to_state()
    params = dict(params)
    n, n_out = params.pop("n_features_in"), params.pop("n_outputs")
    params = {"n_in": n, "n_out": n_out, **params}
    groups = [((), ("beta0", "sum_e2", "SSp", "trust", "nreg")), ((n,), ("c", "mean_x", "var_x")),
              ((n, n), ("M", "D", "alpha", "b", "hm")),
              ((n,), ("beta", "SSs2", "SSY", "sum_w", "H", "r", "sum_ecv2", "n_data", "lam", "s")),
              ((n, n), ("SXY", "SSX", "U", "P"))]
    # version 1 held the array hyperparameters validated: init_D and init_alpha (n, n)
    # (init_alpha 1 outside the adapted entries), norm_in (n,), norm_out (n_out,)
    out = {k: v for k, v in arrays.items() if "/" not in k}
    assert np.ndim(model.init_D) == np.ndim(model.init_alpha) == 0 and model.norm_in is None
    out.update(init_D=np.eye(n) * model.init_D, init_alpha=np.full((n, n), float(model.init_alpha)),
               norm_in=np.ones(n), norm_out=np.asarray(model.norm_out, dtype=float))
    for name in ("init_D", "init_alpha", "norm_in", "norm_out"):
        params.pop(name, None)
    for o in range(n_out):
        R = arrays[f"out{o}/c"].shape[0]
        out[f"rf{o}"] = np.concatenate([arrays[f"out{o}/{name}"].astype(float).reshape(R, -1)
                                        for _, names in groups for name in names], axis=1)
    return params, out


def test_upgrade_from_version_1(tmp_path):
    """A version-1 state (packed rows) upgrades to named fields and predicts bit for bit."""
    X, Y = _stream(2, 2, 300, 26)
    model = LWPR(init_D=5.0, meta=True, norm_out=np.array([1.0, 2.0])).fit(X, Y)
    params, arrays = LWPR.upgrade_state(1, *_v1_state(model))
    loaded = LWPR.from_state(params, arrays)
    _assert_same_model(model, loaded)
    with pytest.raises(ValueError, match="rows of"):
        p1, a1 = _v1_state(model)
        LWPR.upgrade_state(1, p1, dict(a1, rf0=a1["rf0"][:, :-1]))


@pytest.fixture(scope="module")
def v1_files(tmp_path_factory):
    """Model files written by the code of commit 84c22ba (ds.lwpr, file format 1), with the
    predictions that code made, for three settings; skipped without git history."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if shutil.which("git") is None:
        pytest.skip("git not available")
    tmp = tmp_path_factory.mktemp("lwpr_v1")
    old = tmp / "src"
    for path in ("probmp/__init__.py", "probmp/io.py", "probmp/validation.py", "ds/__init__.py", "ds/lwpr.py"):
        res = subprocess.run(["git", "-C", str(root), "show", f"84c22ba:{path}"], capture_output=True)
        if res.returncode != 0:
            pytest.skip("commit 84c22ba is not in this checkout")
        (old / path).parent.mkdir(parents=True, exist_ok=True)
        (old / path).write_bytes(res.stdout)
    script = '''
import sys, numpy as np
from ds.lwpr import LWPR
from probmp import io
out = sys.argv[1]
configs = {"diag": (2, 2, dict(init_D=5.0, meta=True, norm_out=np.array([1.0, 2.0]))),
           "full": (3, 1, dict(init_D=2.0, diag_only=False, meta=True, init_alpha=20.0)),
           "bisquare": (2, 1, dict(init_D=5.0, w_gen=0.5, w_prune=0.6, kernel="bisquare", guard_metric=True))}
rng = np.random.default_rng(27)
for name, (n_in, n_out, kw) in configs.items():
    X = rng.uniform(-1, 1, (400, n_in))
    Y = np.sin(2 * X @ np.linspace(1, -0.5, n_in))[:, None] * np.arange(1, n_out + 1)
    Y = Y + rng.normal(0, 0.05, (400, n_out))
    model = LWPR(n_in, n_out, **kw).update_batch(X[:300], Y[:300])
    io.save(model, f"{out}/{name}.npz")
    G = rng.uniform(-1, 1, (200, n_in))
    Yp, S = model.predict(G, return_std=True)
    after = LWPR(n_in, n_out, **kw).update_batch(X[:300], Y[:300]).update_batch(X[300:], Y[300:]).predict(G)
    np.savez(f"{out}/{name}_expected.npz", G=G, Y=Yp, S=S, X=X[300:], Yrest=Y[300:], after=after)
'''
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(old)
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba")
    res = subprocess.run([sys.executable, "-c", script, str(tmp)], env=env, capture_output=True, text=True,
                         cwd=str(tmp))
    assert res.returncode == 0, res.stderr
    return tmp


@pytest.mark.parametrize("name", ["diag", "full", "bisquare"])
def test_version_1_files_load_and_predict_the_same(v1_files, name, tmp_path):
    import json
    import zipfile

    path = v1_files / f"{name}.npz"
    with zipfile.ZipFile(path) as zf:  # written by the old code: file format 1, ds.lwpr.LWPR
        header = json.loads(np.lib.format.read_array(zf.open("__header__.npy")).tobytes().decode())
    assert header["version"] == 1 and header["model"]["class"] == "ds.lwpr.LWPR"
    assert "model/rf0" in header["arrays"] and "model/out0/c" not in header["arrays"]  # the packed rows
    expected = np.load(v1_files / f"{name}_expected.npz")
    model = io.load(path)
    assert isinstance(model, LWPR)
    Y, S = model.predict(expected["G"], return_std=True)
    np.testing.assert_array_equal(Y, expected["Y"])
    np.testing.assert_array_equal(S, expected["S"])
    # it keeps learning as the old code did, and a version-2 round trip is bit for bit
    again = io.load(io.save(model, tmp_path / "v2"))
    _assert_same_model(model, again)
    model.partial_fit(expected["X"], expected["Yrest"])
    np.testing.assert_array_equal(model.predict(expected["G"]), expected["after"])


def test_failed_calls_change_nothing():
    """Issue 13: fit, partial_fit and predict that raise leave a fitted model exactly as it was."""
    rng = np.random.default_rng(21)
    X = rng.uniform(-1, 1, (80, 2))
    Y = np.sin(2 * X[:, :1]) + 0.3 * X[:, 1:]
    model = LWPR(init_D=10.0, w_gen=0.2).fit(X, Y)
    params = model.get_params()
    state = model.to_state()
    pred = model.predict(X)
    bad_calls = [
        lambda: model.fit(np.full_like(X, np.nan), Y), lambda: model.fit(X, Y[:-1]),
        lambda: model.fit(X, Y, n_epochs=-1), lambda: model.fit(X, Y, n_epochs=2.5),
        lambda: model.partial_fit(np.r_[X[:5], [[np.nan, 0.0]]], np.r_[Y[:5], [[0.0]]]),
        lambda: model.partial_fit(X[:3, :1], Y[:3]), lambda: model.partial_fit(X[0], [np.nan]),
        lambda: model.partial_fit([np.inf, 0.0], [1.0]), lambda: model.partial_fit(X[0], [1.0, 2.0]),
        lambda: model.predict(np.full((2, 2), np.nan)), lambda: model.predict(np.zeros((2, 3))),
        lambda: model.receptive_fields(output=1), lambda: model.receptive_fields(output=0.5),
        lambda: model.predict(X, return_std="yes"), lambda: model.predict(X, return_max_activation=1),
    ]
    for call in bad_calls:
        with pytest.raises((ValueError, TypeError)):
            call()
    for name, value in (("init_D", -1.0), ("w_gen", 0.0), ("kernel", "box"), ("init_lambda", 1.5),
                        ("norm_in", [1.0, -1.0])):
        model.set_params(**{name: value})
        with pytest.raises((ValueError, TypeError), match=name):
            model.fit(X, Y)
        model.set_params(**{name: params[name]})
    assert model.get_params() == params
    after = model.to_state()
    assert after[0] == state[0] and set(after[1]) == set(state[1])
    for k, v in state[1].items():
        np.testing.assert_array_equal(after[1][k], v)
    np.testing.assert_array_equal(model.predict(X), pred)
