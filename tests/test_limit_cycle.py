"""ds.limit_cycle: the learned limit cycle reproduces the demonstrated cycle and attracts at rate γ."""

import numpy as np
import pytest

from ds.limit_cycle import LimitCycleDS
from probmp import io


def _ellipse(n_cycles=4, period=2.0, noise=0.0, seed=0):
    t = np.arange(0.0, n_cycles * period, 0.01)
    w = 2 * np.pi / period
    X = np.c_[0.3 + 0.06 * np.cos(w * t), 0.04 * np.sin(w * t), 0.1 + 0.01 * np.sin(2 * w * t)]
    X += noise * np.random.default_rng(seed).standard_normal(X.shape)
    return t, X, np.gradient(X, t, axis=0)


def test_the_cycle_is_the_demonstrated_one():
    _, X, V = _ellipse(noise=2e-4)
    m = LimitCycleDS(n_harmonics=6).fit(X, V)
    assert m.period_ == pytest.approx(2.0, rel=0.02)
    C = m.cycle(400)
    truth = _ellipse(1, 2.0)[1]
    d = np.min(np.linalg.norm(C[:, None] - truth[None], axis=2), axis=1)
    assert d.max() < 1e-3                      # within 1 mm of the true ellipse
    assert np.max(m.distance_to_cycle(truth)) < 1e-3


def test_rollouts_converge_to_the_cycle_at_the_rate_gamma():
    _, X, V = _ellipse()
    m = LimitCycleDS(gain=3.0).fit(X, V)
    x0 = m.center_ + np.random.default_rng(1).normal(0, 0.05, (8, 3))
    path = m.rollout(x0, 0.005, 400)             # 2 s
    d0, d1 = m.distance_to_cycle(x0), m.distance_to_cycle(path[:, -1])
    np.testing.assert_allclose(d1 / d0, np.exp(-3.0 * 2.0), rtol=1e-3)
    # and the phase keeps advancing: the motion does not stop on the cycle
    assert np.all(np.linalg.norm(m.predict(path[:, -1]), axis=1) > 0.05)


def test_model_file_round_trip(tmp_path):
    _, X, V = _ellipse()
    m = LimitCycleDS().fit(X, V)
    back = io.load(io.save(m, tmp_path / "lc.npz"))
    Y = X[::37] + 0.01
    np.testing.assert_array_equal(back.predict(Y), m.predict(Y))


def test_bad_input():
    _, X, V = _ellipse()
    line = np.c_[np.linspace(0, 1, 100), np.zeros(100), np.zeros(100)]
    with pytest.raises(ValueError, match="plane"):
        LimitCycleDS().fit(line, np.ones_like(line))
    with pytest.raises(ValueError, match="Xdot"):
        LimitCycleDS().fit(X, V[:-1])
    with pytest.raises(ValueError, match="gain"):
        LimitCycleDS(gain=0.0).fit(X, V)
    with pytest.raises(ValueError, match="X"):
        LimitCycleDS().fit(X[:, :1], V[:, :1])
