"""Tests of probmp.regression.lwpr.LWPR."""

import numpy as np
import pytest

from probmp.regression.lwpr import LWPR, _views
from probmp import io


def cross(X):
    return np.maximum.reduce([np.exp(-10 * X[:, 0] ** 2), np.exp(-50 * X[:, 1] ** 2),
                              1.25 * np.exp(-5 * (X ** 2).sum(1))])


@pytest.fixture(scope="module")
def cross_model():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (500, 2))
    Y = cross(X) + rng.normal(0, 0.1, 500)
    model = LWPR(2, 1, init_D=50.0, init_alpha=250.0, w_gen=0.2)
    for _ in range(8):
        order = rng.permutation(500)
        model.update_batch(X[order], Y[order])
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
    model = LWPR(1, 1, init_D=4.0).update_batch(X, 2.0 * X[:, 0] - 0.3)
    Xt = rng.uniform(-0.9, 0.9, (100, 1))
    np.testing.assert_allclose(model.predict(Xt)[:, 0], 2.0 * Xt[:, 0] - 0.3, atol=1e-8)
    # two inputs, two outputs: incremental PLS with drifting local means is close, not exact
    A = np.array([[1.5, -2.0], [0.3, 0.2]])
    b = np.array([0.7, -0.2])
    X = rng.uniform(-1, 1, (400, 2))
    Y = X @ A.T + b
    model = LWPR(2, 2, init_D=4.0).fit(X, Y, n_epochs=5)
    Xt = rng.uniform(-0.8, 0.8, (200, 2))
    rmse = np.sqrt(np.mean((model.predict(Xt) - (Xt @ A.T + b)) ** 2, axis=0))
    assert np.all(rmse < 0.01 * Y.std(axis=0)), rmse


def test_update_prediction_matches_predict():
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (300, 2))
    Y = np.sin(3 * X[:, :1]) * X[:, 1:]
    model = LWPR(2, 1, init_D=10.0, update_D=False, w_prune=10.0)
    model.update_batch(X, Y)
    model.update_batch(X, Y)
    for i in range(20):
        x = rng.uniform(-0.9, 0.9, 2)
        n_before = model.n_receptive_fields
        yp = model.update(x, np.sin(3 * x[:1]) * x[1:])
        if model.n_receptive_fields == n_before:
            np.testing.assert_allclose(yp, model.predict(x)[0], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("meta", [False, True])
def test_diagonal_path_matches_full_matrix_path(meta):
    """The diagonal shortcut of the metric update equals the general upper-triangular code."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (600, 2))
    Y = cross(X)[:, None]
    a = LWPR(2, 1, init_D=30.0, init_alpha=100.0, meta=meta)
    b = LWPR(2, 1, init_D=30.0, init_alpha=100.0, meta=meta)
    b._setup()
    b.diag_only = False  # keeps the diagonal mask of the set-up: general code, diagonal metric
    a.update_batch(X, Y)
    b.update_batch(X, Y)
    assert a.n_receptive_fields == b.n_receptive_fields
    G = rng.uniform(-1, 1, (100, 2))
    np.testing.assert_allclose(a.predict(G), b.predict(G), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(a.receptive_fields()[1], b.receptive_fields()[1], rtol=1e-7)


def test_projections_added_in_higher_dimensions():
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (1500, 4))
    Y = (X @ np.array([1.0, -1.0, 0.5, 2.0]))[:, None] + 0.3 * np.sin(4 * X[:, :1])
    model = LWPR(4, 1, init_D=2.0, diag_only=False)
    model.update_batch(X, Y)
    nreg = _views(model._states[0][: model.n_receptive_fields], model._layout)["nreg"]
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
        model = LWPR(2, 1, init_D=50.0, init_alpha=250.0, w_gen=0.2, update_D=update_D)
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
    a = LWPR(2, 1, init_D=10.0).update_batch(X, Y)
    b = LWPR(2, 1, init_D=10.0, norm_in=np.array([10.0, 0.1]), norm_out=np.array([5.0]))
    b.update_batch(X * [10.0, 0.1], Y * 5.0)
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
    a.update_batch(X, Y)
    b.update_batch(X, Y)
    np.testing.assert_array_equal(a.predict(G), b.predict(G))
    assert loaded.n_receptive_fields == cross_model.n_receptive_fields


def test_bad_input():
    with pytest.raises(ValueError, match="n_in"):
        LWPR(0, 1).update(np.zeros(0), np.zeros(1))
    with pytest.raises(ValueError, match="init_D"):
        LWPR(2, 1, init_D=np.array([[1.0, 2.0], [2.0, 1.0]]), diag_only=False).update(np.zeros(2), [0.0])
    with pytest.raises(ValueError, match="diagonal"):
        LWPR(2, 1, init_D=np.array([[2.0, 0.5], [0.5, 2.0]])).update(np.zeros(2), [0.0])
    with pytest.raises(ValueError, match="kernel"):
        LWPR(2, 1, kernel="box").predict(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="w_gen"):
        LWPR(2, 1, w_gen=-0.1).predict(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="norm_in must be > 0"):
        LWPR(2, 1, norm_in=[1.0, 0.0]).predict(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="norm_out must be > 0"):
        LWPR(2, 2, norm_out=[1.0, -2.0]).predict(np.zeros((1, 2)))
    model = LWPR(2, 1)
    with pytest.raises(ValueError, match="x"):
        model.update(np.zeros(3), [0.0])
    with pytest.raises(ValueError, match="x contains NaN"):
        model.update(np.array([np.nan, 0.0]), [0.0])
    with pytest.raises(ValueError, match="y"):
        model.update(np.zeros(2), [0.0, 1.0])
    with pytest.raises(ValueError, match="y contains NaN"):
        model.update(np.zeros(2), [np.inf])
    with pytest.raises(ValueError, match="X must have shape"):
        model.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="Y must have shape"):
        model.update_batch(np.zeros((4, 2)), np.zeros((3, 1)))


def test_bisquare_kernel_runs():
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (300, 1))
    model = LWPR(1, 1, init_D=20.0, kernel="bisquare").update_batch(X, np.sin(3 * X))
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
    both = LWPR(2, 2, **kw).update_batch(X, Y)
    G = rng.uniform(-1, 1, (200, 2))
    for o in range(2):
        single = LWPR(2, 1, **kw).update_batch(X, Y[:, o])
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
    for o in range(int(a.n_out)):
        R = a._n_rfs[o]
        np.testing.assert_array_equal(a._states[o][:R], b._states[o][:R])
    np.testing.assert_array_equal(a._mean_x, b._mean_x)
    np.testing.assert_array_equal(a._var_x, b._var_x)


@pytest.mark.parametrize("config", sorted(_CONFIGS))
def test_update_batch_equals_repeated_update(config):
    n_in, n_out, kw = _CONFIGS[config]
    X, Y = _stream(n_in, n_out, 400, 10)
    a = LWPR(n_in, n_out, **kw).update_batch(X, Y)
    b = LWPR(n_in, n_out, **kw)
    preds = np.array([b.update(x, y) for x, y in zip(X, Y)])
    _assert_same_model(a, b)
    assert preds.shape == (400, n_out) and np.all(np.isfinite(preds))
    G = np.random.default_rng(11).uniform(-1, 1, (100, n_in))
    np.testing.assert_array_equal(a.predict(G, return_std=True)[1], b.predict(G, return_std=True)[1])
    if config == "bisquare-prune-2out":
        assert min(a._n_pruned) > 0  # the pruning path ran


def test_update_accepts_any_memory_layout():
    """Non-contiguous rows, integer arrays and lists give the same model as contiguous floats."""
    X, Y = _stream(3, 1, 150, 12)
    a = LWPR(3, 1, init_D=2.0, diag_only=False).update_batch(X, Y)
    b = LWPR(3, 1, init_D=2.0, diag_only=False)
    XT = np.asfortranarray(X)  # rows are strided
    for i in range(len(X)):
        b.update(XT[i], float(Y[i, 0]))
    _assert_same_model(a, b)
    c = LWPR(2, 1, init_D=5.0)
    d = LWPR(2, 1, init_D=5.0)
    for x in ([0, 1], [1, 0], [1, 1], [0, 0]):
        c.update(x, [x[0] - x[1]])
        d.update(np.array(x, dtype=float), np.array([x[0] - x[1]], dtype=float))
    _assert_same_model(c, d)


@pytest.mark.parametrize("config", sorted(_CONFIGS))
def test_loaded_model_keeps_learning_identically(tmp_path, config):
    n_in, n_out, kw = _CONFIGS[config]
    X, Y = _stream(n_in, n_out, 300, 13)
    model = LWPR(n_in, n_out, **kw).update_batch(X[:200], Y[:200])
    loaded = io.load(io.save(model, tmp_path / "m"))
    _assert_same_model(model, loaded)
    for x, y in zip(X[200:], Y[200:]):
        np.testing.assert_array_equal(model.update(x, y), loaded.update(x, y))
    _assert_same_model(model, loaded)


def test_full_metric_meta_learning_invariants():
    """The upper-triangular metric path with meta learning: M stays upper triangular with
    adapted off-diagonal entries, D = MᵀM is positive definite, and the learning rates
    α = exp(b) stay within the library's bounds e^±10."""
    X, Y = _stream(3, 1, 1200, 14)
    model = LWPR(3, 1, init_D=4.0, init_alpha=20.0, diag_only=False, meta=True).update_batch(X, Y)
    v = _views(model._states[0][: model.n_receptive_fields], model._layout)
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
    model = LWPR(2, 1, init_D=40.0, init_alpha=100.0, meta=True, meta_rate=100.0, penalty=1e-8, w_gen=0.45,
                 init_lambda=0.993, guard_metric=guard_metric)
    order = np.random.default_rng(1)
    worst = np.inf
    for _ in range(epochs):
        for i in order.permutation(500):
            before = np.diagonal(model.receptive_fields(0)[1], axis1=1, axis2=2) if model.n_receptive_fields else None
            model.update(X[i], Y[i:i + 1])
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
