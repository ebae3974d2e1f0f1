"""Echo-state network: learning, memory, reproducibility, closed-loop API, model files."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from probmp import io
from probmp.regression.esn import EchoStateNetwork


def _r2(y, yhat):
    return 1.0 - np.sum((y - yhat) ** 2) / np.sum((y - y.mean(axis=0)) ** 2)


def test_static_mode_learns_nonlinear_function_better_than_linear():
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, size=(600, 2))
    y = np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], X[:, 0] ** 2])
    Xt = rng.uniform(-2, 2, size=(300, 2))
    yt = np.column_stack([np.sin(2 * Xt[:, 0]) * Xt[:, 1], Xt[:, 0] ** 2])
    esn = EchoStateNetwork(n_reservoir=150, mode="static", leak_rate=1.0, input_scaling=1.0, ridge=1e-8, random_state=1).fit(X, y)
    lin = np.linalg.lstsq(np.column_stack([np.ones(600), X]), y, rcond=None)[0]
    r2_lin = _r2(yt, np.column_stack([np.ones(300), Xt]) @ lin)
    r2_esn = _r2(yt, esn.predict(Xt))
    assert r2_esn > 0.95 and r2_esn > r2_lin + 0.5
    assert esn.predict(Xt).shape == (300, 2)


def test_sequence_mode_has_memory():
    """Recalling the input 3 steps back needs the recurrent state."""
    rng = np.random.default_rng(2)
    u = [rng.uniform(-1, 1, size=(300, 1)) for _ in range(3)]
    y = [np.concatenate([np.zeros((3, 1)), s[:-3]]) for s in u]
    esn = EchoStateNetwork(n_reservoir=100, spectral_radius=0.9, leak_rate=1.0, washout=20, random_state=0).fit(u[:2], y[:2])
    pred = esn.predict(u[2])
    assert _r2(y[2][20:], pred[20:]) > 0.9
    static = EchoStateNetwork(n_reservoir=100, mode="static", random_state=0).fit(np.vstack(u[:2]), np.vstack(y[:2]))
    assert _r2(y[2][20:], static.predict(u[2])[20:]) < 0.2


def test_spectral_radius_reproducibility_and_seeds():
    a = EchoStateNetwork(n_reservoir=60, spectral_radius=0.7, random_state=3).fit(np.zeros((20, 2)) + np.arange(20)[:, None], np.arange(20.0))
    b = EchoStateNetwork(n_reservoir=60, spectral_radius=0.7, random_state=3).fit(np.zeros((20, 2)) + np.arange(20)[:, None], np.arange(20.0))
    c = EchoStateNetwork(n_reservoir=60, spectral_radius=0.7, random_state=4).fit(np.zeros((20, 2)) + np.arange(20)[:, None], np.arange(20.0))
    assert abs(np.max(np.abs(np.linalg.eigvals(a.W_))) - 0.7) < 1e-9
    np.testing.assert_array_equal(a.W_, b.W_)
    assert not np.allclose(a.W_, c.W_)
    assert a.predict(np.ones((4, 2))).shape == (4,)


def test_step_and_readout_reproduce_predict():
    rng = np.random.default_rng(5)
    u = rng.standard_normal((80, 3))
    y = np.cumsum(u, axis=0)[:, :2] * 0.1
    esn = EchoStateNetwork(n_reservoir=40, random_state=0).fit(u, y)
    h = np.zeros((1, 40))
    out = []
    for t in range(80):
        h = esn.step(h, u[t:t + 1])
        out.append(esn.readout(h, u[t:t + 1])[0])
    np.testing.assert_allclose(np.array(out), esn.predict(u), atol=1e-12)
    np.testing.assert_allclose(esn.transform(u)[-1], h[0], atol=1e-12)


@pytest.mark.parametrize("mode", ["static", "sequence"])
def test_save_load_roundtrip(tmp_path, mode):
    rng = np.random.default_rng(1)
    X = rng.standard_normal((50, 2))
    y = np.tanh(X)
    esn = EchoStateNetwork(n_reservoir=30, mode=mode, random_state=2).fit(X, y)
    loaded = io.load(io.save(esn, tmp_path / "esn"))
    np.testing.assert_array_equal(loaded.predict(X), esn.predict(X))


@pytest.mark.parametrize("leak, n_settle", [(1.0, 1), (1.0, 2), (0.4, 3)])
def test_static_jacobian_matches_finite_differences(leak, n_settle):
    rng = np.random.default_rng(7)
    X = rng.standard_normal((60, 3)) * [1.0, 3.0, 0.2] + [0.5, -1.0, 2.0]
    y = np.column_stack([np.sin(X[:, 0]) * X[:, 1], X[:, 2] ** 2, X[:, 0] * X[:, 2]])
    esn = EchoStateNetwork(n_reservoir=40, mode="static", leak_rate=leak, n_settle=n_settle, random_state=3).fit(X, y)
    Xq = X[:5]
    # the folded static path equals the unfolded reservoir + readout
    np.testing.assert_allclose(esn.predict(Xq), esn.readout(esn.transform(Xq), Xq), rtol=1e-12, atol=1e-12)
    Y, J = esn.jacobian(Xq)
    np.testing.assert_allclose(Y, esn.predict(Xq), rtol=1e-12, atol=1e-12)
    eps = 1e-6
    for k in range(3):
        E = np.zeros(3)
        E[k] = eps
        fd = (esn.predict(Xq + E) - esn.predict(Xq - E)) / (2 * eps)
        np.testing.assert_allclose(J[:, :, k], fd, rtol=1e-6, atol=1e-7 * np.abs(J).max())
    for i in range(len(Xq)):  # the single-input path used by filters
        y1, J1 = esn.evaluate_static_one(Xq[i])
        np.testing.assert_allclose(y1, Y[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J1, J[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(esn.evaluate_static_one(Xq[i], jacobian=False), Y[i], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="static"):
        EchoStateNetwork(n_reservoir=10, random_state=0).fit(X, y).jacobian(Xq)


def test_bad_input():
    X = np.zeros((10, 2))
    with pytest.raises(ValueError, match="leak_rate"):
        EchoStateNetwork(leak_rate=1.5).fit(X, X)
    with pytest.raises(ValueError, match="mode"):
        EchoStateNetwork(mode="batch").fit(X, X)
    with pytest.raises(ValueError, match="n_reservoir"):
        EchoStateNetwork(n_reservoir=0).fit(X, X)
    with pytest.raises(ValueError, match="Y"):
        EchoStateNetwork().fit(X, np.zeros((9, 1)))
    with pytest.raises(ValueError, match="NaN"):
        EchoStateNetwork().fit(np.full((10, 2), np.nan), X)
    with pytest.raises(NotFittedError, match="not fitted"):
        EchoStateNetwork().predict(X)
    esn = EchoStateNetwork(n_reservoir=10, random_state=0).fit(X + np.arange(10)[:, None], X)
    with pytest.raises(ValueError, match="feature"):
        esn.predict(np.zeros((3, 5)))


@pytest.mark.parametrize("n_in, density, leak, n_settle, seed", [
    (6, 0.1, 1.0, 2, 11), (9, 0.3, 0.5, 3, 11), (17, 1.0, 1.0, 2, 11),
    (1, 0.2, 0.7, 4, 12),    # one input: one block, seven padding columns
    (7, 0.2, 0.3, 5, 13),    # 1 + 7 columns: exactly one full block
    (8, 0.5, 1.0, 3, 14),    # 1 + 8 columns: a second block holding one column
    (15, 0.05, 0.9, 6, 15),  # 1 + 15: two full blocks, a very sparse W
    (23, 0.2, 0.6, 1, 16),   # n_settle = 1: no recurrent step at all
])
def test_compiled_single_input_path_equals_the_batched_path(n_in, density, leak, n_settle, seed):
    """The compiled single-input kernel (sparse recurrent product, h and dh/dx in blocks
    of 8 columns, hand-unrolled: 1, 2 and 3 blocks here) equals the vectorised numpy
    reference ``evaluate_static`` on random networks and inputs."""
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((80, n_in))
    y = np.column_stack([np.sin(X[:, 0]) * X[:, -1], X[:, min(1, n_in - 1)] ** 2, np.tanh(X.sum(axis=1))])
    esn = EchoStateNetwork(n_reservoir=60, density=density, leak_rate=leak, n_settle=n_settle, input_scaling=0.3,
                           mode="static", random_state=4).fit(X, y)
    Xq = 1.5 * rng.standard_normal((6, n_in))
    Y, J = esn.jacobian(Xq)
    for i in range(len(Xq)):
        y1, J1 = esn.evaluate_static_one(Xq[i])
        scale = np.abs(esn.W_out_).max() * np.abs(esn.y_scale_).max()
        np.testing.assert_allclose(y1, Y[i], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(J1, J[i], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(esn.evaluate_static_one(Xq[i], jacobian=False), Y[i], rtol=0, atol=1e-12 * scale)
        f, args = esn.static_kernel()   # the form compiled callers take: the same numbers
        np.testing.assert_array_equal(f(np.ascontiguousarray(Xq[i]), args), esn.evaluate_static_one(Xq[i], jacobian=False))
    # the reference without the Jacobian gives the same outputs
    np.testing.assert_allclose(esn.evaluate_static(Xq), Y, rtol=0, atol=1e-12 * scale)


def test_estimator_protocol():
    esn = EchoStateNetwork(n_reservoir=20, mode="static", leak_rate=0.5, random_state=3)
    params = esn.get_params()
    assert params["n_reservoir"] == 20 and params["mode"] == "static" and params["random_state"] == 3
    assert not [k for k in vars(esn) if k not in params]          # __init__ only stores
    for method in (esn.predict, esn.transform, esn.jacobian):
        with pytest.raises(NotFittedError):
            method(np.zeros((3, 2)))
    rng = np.random.default_rng(0)
    X = rng.standard_normal((40, 2))
    Y = np.tanh(X)
    assert esn.fit(X, Y) is esn
    twin = clone(esn)
    assert twin.get_params() == params and not hasattr(twin, "W_out_")
    np.testing.assert_array_equal(twin.fit(X, Y).predict(X), esn.predict(X))
    assert esn.set_params(ridge=1e-3) is esn and esn.ridge == 1e-3
    with pytest.raises(ValueError, match="ridge"):
        esn.set_params(ridge=-1.0).fit(X, Y)


def test_step_and_readout_refuse_bad_input():
    """Issue 13: ``step`` refuses a NaN input; state and input shapes are checked."""
    rng = np.random.default_rng(6)
    u = rng.standard_normal((40, 2))
    esn = EchoStateNetwork(n_reservoir=15, random_state=0).fit(u, u[:, :1])
    h = np.zeros((1, 15))
    for bad_u in (np.array([[np.nan, 0.0]]), np.array([[np.inf, 0.0]])):
        with pytest.raises(ValueError, match="u"):
            esn.step(h, bad_u)
        with pytest.raises(ValueError, match="u"):
            esn.readout(h, bad_u)
    with pytest.raises(ValueError, match="state"):
        esn.step(np.full((1, 15), np.nan), u[:1])
    with pytest.raises(ValueError, match="state"):
        esn.step(np.zeros((1, 14)), u[:1])
    with pytest.raises(ValueError, match="u"):
        esn.step(h, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="row"):
        esn.step(np.zeros((2, 15)), u[:3])
    with pytest.raises(TypeError, match="u"):
        esn.step(h, [["a", "b"]])
    with pytest.raises(NotFittedError):
        EchoStateNetwork().step(h, u[:1])
    # single rows as 1-D arrays still work
    np.testing.assert_array_equal(esn.step(h[0], u[0]), esn.step(h, u[:1]))


@pytest.mark.parametrize("mode", ["static", "sequence"])
def test_failed_fit_changes_nothing(mode):
    """Issue 13: a fit that raises leaves the fitted network exactly as it was."""
    rng = np.random.default_rng(8)
    X = rng.standard_normal((40, 2))
    esn = EchoStateNetwork(n_reservoir=12, mode=mode, random_state=1).fit(X, np.tanh(X))
    before = {k: (np.array(v, copy=True) if isinstance(v, np.ndarray) else v) for k, v in vars(esn).items()}
    params = esn.get_params()
    for args in ((np.full_like(X, np.nan), X), (X, X[:-1]), (X[:, :, None], X)):
        with pytest.raises(ValueError):
            esn.fit(*args)
    esn.set_params(leak_rate=2.0)
    with pytest.raises(ValueError, match="leak_rate"):
        esn.fit(X, X)
    esn.set_params(leak_rate=params["leak_rate"])
    assert esn.get_params() == params
    assert set(vars(esn)) == set(before)
    for k, v in before.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(vars(esn)[k], v)
    np.testing.assert_array_equal(esn.predict(X), EchoStateNetwork(n_reservoir=12, mode=mode, random_state=1).fit(X, np.tanh(X)).predict(X))


def test_transform_and_jacobian_refuse_bad_input():
    X = np.random.default_rng(9).standard_normal((30, 2))
    esn = EchoStateNetwork(n_reservoir=10, mode="static", random_state=0).fit(X, X)
    for method in (esn.transform, esn.predict, esn.jacobian):
        with pytest.raises(ValueError, match="X"):
            method(np.full((3, 2), np.nan))
        with pytest.raises(ValueError, match="feature"):
            method(np.zeros((3, 4)))
