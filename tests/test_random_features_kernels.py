"""The compiled hidden layer of the random-feature learners against its numpy reference, and
the ELM's one-pass readout statistics against the blocked readout of the shared base."""

import numpy as np
import pytest

from probmp.regression._random_features_kernels import hidden_block_stats, hidden_layer
from probmp.regression.elm import ELM
from probmp.regression.plasticity import activate
from probmp.regression.readout import centered_ridge, centered_ridge_blocks


@pytest.mark.parametrize("activation", ["tanh", "logistic"])
def test_hidden_layer_equals_numpy_reference(activation):
    rng = np.random.default_rng(0)
    U = rng.standard_normal((700, 4))
    W, c = 4.0 * rng.standard_normal((4, 137)), rng.standard_normal(137)   # sums up to ~±40: saturated tails
    gain, bias = rng.uniform(0.05, 6.0, 137), rng.standard_normal(137)
    U[0] = [0.0, 0.0, 0.0, 1e-300]
    U[1] = 60.0                                                             # beyond the ±80 clamp
    out = np.empty((700, 137))
    hidden_layer(U, W, c, gain, bias, activation == "logistic", out)
    ref = activate(gain * (U @ W + c) + bias, activation)
    np.testing.assert_allclose(out, ref, rtol=0, atol=2e-14)
    z = np.linspace(-30, 30, 60001)[:, None]                                # the activation alone, densely
    one = np.ones(1)
    h = np.empty_like(z)
    hidden_layer(z, one[None], np.zeros(1), one, np.zeros(1), activation == "logistic", h)
    np.testing.assert_allclose(h, activate(z.copy(), activation), rtol=0, atol=5e-16)
    U[3, 2] = np.nan
    hidden_layer(U, W, c, gain, bias, activation == "logistic", out)
    assert np.isnan(out[3]).all() and np.isfinite(np.delete(out, 3, axis=0)).all()


def test_block_stats_accumulate_the_shifted_sums():
    rng = np.random.default_rng(1)
    U, Yc = rng.standard_normal((50, 3)), rng.standard_normal((50, 2))
    W, c, g, b = rng.standard_normal((3, 20)), rng.standard_normal(20), np.ones(20), np.zeros(20)
    shift = rng.standard_normal(20)
    sums, HtY_t, out = np.ones(20), np.ones((2, 20)), np.empty((50, 20))
    given = shift.copy()
    hidden_block_stats(U, W, c, g, b, False, shift, Yc, out, sums, HtY_t, False)
    F = np.tanh(U @ W + c) - given
    np.testing.assert_array_equal(shift, given)
    np.testing.assert_allclose(out, F, atol=1e-14)
    np.testing.assert_allclose(sums, 1 + F.sum(0), atol=1e-12)
    np.testing.assert_allclose(HtY_t, 1 + Yc.T @ F, atol=1e-12)
    sums, HtY_t = np.zeros(20), np.zeros((2, 20))
    hidden_block_stats(U, W, c, g, b, False, shift, Yc, out, sums, HtY_t, True)   # the shift: the block's means
    np.testing.assert_allclose(shift, np.tanh(U @ W + c).mean(0), atol=1e-14)
    np.testing.assert_allclose(out, np.tanh(U @ W + c) - shift, atol=1e-14)
    np.testing.assert_allclose(sums, 0.0, atol=1e-12)


@pytest.mark.parametrize("kw", [{"ridge": 1e-6}, {"ridge": "gcv"}, {"activation": "logistic", "ip": "batch", "ridge": 1e-4}])
def test_elm_one_pass_readout_equals_the_blocked_and_dense_readouts(kw):
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (2500, 3))                     # three blocks of rows
    Y = np.c_[np.sin(X @ [1.0, 2.0, -1.0]), X[:, 0] * X[:, 1]]
    m = ELM(n_hidden=90, random_state=4, **kw).fit(X, Y)
    H = m.transform(X)
    blocks = ((slice(i, i + 1024), H[i:i + 1024].copy()) for i in range(0, len(H), 1024))
    coef, intercept, alpha = centered_ridge_blocks(blocks, Y, m.ridge, relative=True)
    assert alpha == pytest.approx(m.alpha_, rel=1e-12)
    np.testing.assert_allclose(m.coef_, coef, rtol=0, atol=1e-8 * max(1.0, np.abs(coef).max()))
    np.testing.assert_allclose(m.intercept_, intercept, rtol=0, atol=1e-8 * max(1.0, np.abs(coef).max()))
    coef2, intercept2, alpha2 = centered_ridge(H, Y, m.ridge, relative=True)
    assert alpha2 == pytest.approx(m.alpha_, rel=1e-10)
    # the dense readout centres exactly, the one-pass one by a shift and a rank-one correction: equal
    # up to the conditioning of the IP features' Gram matrix (~1e-9 in the outputs here)
    np.testing.assert_allclose(m.predict(X), H @ coef2 + intercept2, rtol=0, atol=1e-7)


@pytest.mark.parametrize("activation", ["tanh", "logistic"])
def test_activate_affine_equals_numpy_reference(activation):
    from probmp.regression._random_features_kernels import activate_affine

    rng = np.random.default_rng(5)
    S = 10.0 * rng.standard_normal((300, 41))
    gain, bias = rng.uniform(0.05, 6.0, 41), rng.standard_normal(41)
    ref = activate(gain * S + bias, activation)
    activate_affine(S, gain, bias, activation == "logistic")
    np.testing.assert_allclose(S, ref, rtol=0, atol=2e-15)
