"""Tests of ds.timed: the timed reach arrives at a moving target at the requested time."""

import numpy as np
import pytest

from ds.cds import CoupledDS, reach_grasp_demonstrations
from ds.timed import TimedReach, single_point_field, timed_velocity


@pytest.fixture(scope="module")
def master():
    H, F = reach_grasp_demonstrations(6, random_state=0)
    return CoupledDS.from_demonstrations(H, F, 0.01, max_iter=30, random_state=0).master


def test_single_point_field_matches_predict(master):
    X = np.random.default_rng(0).normal(size=(40, 3)) * 0.3
    for compiled in (True, False):   # the kernel and its numpy reference
        f = single_point_field(master, compiled)
        np.testing.assert_allclose(np.array([f(x) for x in X]), master.predict(X), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.array([single_point_field(master)(x) for x in X]),
                               np.array([single_point_field(master, False)(x) for x in X]), rtol=1e-13, atol=1e-15)


class _PredictOnly:
    """The master behind predict alone: TimedReach takes its Python path (the compiled step's reference)."""

    def __init__(self, base):
        self.base = base

    def predict(self, X):
        return self.base.predict(X)

    def attractor(self):
        return self.base.attractor()


@pytest.mark.parametrize("timed", [True, False])
def test_compiled_step_equals_the_python_path(master, timed):
    """TimedReach.step on a SEDS base (ds._timed_kernels.timed_step) and on the same field behind
    predict only (TimedReach.desired in numpy) give the same commands to rounding, over random
    positions, times, targets and moving targets, through the speed and acceleration clips."""
    rng = np.random.default_rng(3)
    fast, ref, numpy_path = (TimedReach(b, max_speed=1.0, max_acceleration=25.0, timed=timed, gain=4.0, tau_min=0.15,
                                        compiled=c) for b, c in ((master, True), (_PredictOnly(master), True), (master, False)))
    assert fast._mixture is not None and ref._mixture is None and numpy_path._mixture is None
    x = rng.uniform(-0.4, 0.4, 3)
    n_clipped = 0
    for k in range(400):
        t = k * 1e-3
        if k % 50 == 0:
            target, v, T = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.5, 0.5, 3), t + rng.uniform(-0.1, 0.8)
            for r in (fast, ref, numpy_path):
                r.set_target(target, T, t, v)
        before = fast.command_.copy()
        a, b = fast.step(x, t, 1e-3), ref.step(x, t, 1e-3)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(numpy_path.step(x, t, 1e-3), a, rtol=1e-12, atol=1e-14)
        n_clipped += np.isclose(np.linalg.norm(a - before), 25.0 * 1e-3, rtol=1e-9)   # the acceleration clip
        x = x + 1e-3 * a + rng.normal(scale=1e-3, size=3)   # a perturbed hand
    assert 20 < n_clipped < 380, n_clipped
    # at the target itself (zero error) both give the target's velocity, reached under the clip
    for r in (fast, ref):
        r.command_ = r.target_velocity_.copy()
    x = fast.target_at(t)
    np.testing.assert_allclose(fast.step(x, t, 1e-3), ref.step(x, t, 1e-3), rtol=1e-12, atol=1e-14)


def test_reaches_moving_target_at_requested_time_within_1cm(master):
    """Property over random starts, targets, target velocities and feasible times."""
    rng = np.random.default_rng(1)
    reach = TimedReach(master, max_speed=1.5, max_acceleration=25.0)
    errors = []
    for _ in range(8):
        x0, target, v = rng.uniform(-0.4, 0.4, 3), rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.2, 0.2, 3)
        # feasible: the peak of the closing law's speed stays under the limit
        T = max(rng.uniform(0.4, 1.0), 2.5 * np.linalg.norm(x0 - target) / 1.5 + 0.1)
        reach.reset()
        reach.set_target(target, T, 0.0, v)
        path = reach.rollout(x0, 0.0, 1e-3, int(round(T / 1e-3)))
        errors.append(np.linalg.norm(path[-1] - reach.target_at(T)))
        assert np.linalg.norm(path[len(path) // 3] - reach.target_at(T / 3)) > 0.01 or np.linalg.norm(x0 - target) < 0.05
    assert max(errors) < 0.01, errors


def test_remaining_fraction_is_the_closing_law_integrated(master):
    """d‖e‖/dt = −c‖e‖/max(τ, τ_min) integrated numerically from τ to 0 leaves remaining_fraction(τ)."""
    for c, tau_min in ((2.0, 0.15), (3.0, 0.05)):
        reach = TimedReach(master, exponent=c, tau_min=tau_min)
        for tau0 in (0.0, 0.5 * tau_min, tau_min, 0.4, 1.2):
            n = 200_000
            taus = np.linspace(tau0, 0.0, n + 1)
            mid = 0.5 * (taus[:-1] + taus[1:])
            log_e = -np.sum(c / np.maximum(mid, tau_min)) * tau0 / n     # midpoint rule on d ln‖e‖/dt
            np.testing.assert_allclose(reach.remaining_fraction(tau0), np.exp(log_e), rtol=1e-6)
        assert reach.remaining_fraction(-0.3) == 1.0
    assert TimedReach(master, timed=False).remaining_fraction(0.4) == 1.0


def test_untimed_reach_is_late(master):
    """The plain DS (the ablation) has not arrived at T where the timed reach has."""
    x0, target, T = np.array([0.4, 0.1, -0.2]), np.zeros(3), 0.5
    out = {}
    for timed in (True, False):
        reach = TimedReach(master, timed=timed)
        reach.set_target(target, T, 0.0)
        out[timed] = np.linalg.norm(reach.rollout(x0, 0.0, 1e-3, 500)[-1] - target)
    assert out[True] < 0.01 < out[False]


def test_replacing_target_never_jumps_the_command(master):
    reach = TimedReach(master, max_acceleration=25.0)
    reach.set_target(np.zeros(3), 0.6, 0.0)
    x, cmds = np.array([0.3, 0.0, 0.1]), []
    for k in range(600):
        t = k * 1e-3
        if k == 300:
            reach.set_target(np.array([0.1, 0.15, 0.0]), 0.7, t)   # the catch point re-planned
        v = reach.step(x, t, 1e-3)
        x = x + 1e-3 * v
        cmds.append(v)
    jumps = np.linalg.norm(np.diff(np.array(cmds), axis=0), axis=1)
    assert jumps.max() <= 25.0 * 1e-3 + 1e-12


def test_same_attractor_and_shape(master):
    e = np.random.default_rng(2).normal(size=(30, 3)) * 0.2
    v = timed_velocity(master, e, 0.5)
    assert np.all(np.sum(v * e, axis=1) < 0)                     # always closing in
    np.testing.assert_array_equal(timed_velocity(master, np.zeros((1, 3)), 0.5), 0.0)
    f = master.predict(e)
    cos = np.sum(v * f, 1) / np.linalg.norm(v, axis=1) / np.linalg.norm(f, axis=1)
    straight = np.sum(-e * f, 1) / np.linalg.norm(e, axis=1) / np.linalg.norm(f, axis=1) >= 0.7
    np.testing.assert_allclose(cos[straight], 1.0, atol=1e-12)   # the learned direction kept where it heads in


def test_bad_input(master):
    with pytest.raises(ValueError, match="e"):
        timed_velocity(master, np.full(3, np.nan), 0.5)
    with pytest.raises(ValueError, match="time_left"):
        timed_velocity(master, np.ones(3), np.nan)
    reach = TimedReach(master)
    with pytest.raises(ValueError, match="target"):
        reach.set_target([np.nan, 0, 0], 1.0, 0.0)
    with pytest.raises(ValueError, match="max_speed"):
        TimedReach(master, max_speed=-1.0)
