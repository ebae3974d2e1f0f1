"""Factor-graph EKF: agreement with filterpy and the numpy EKF, missing data, gating."""

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from probmp.filtering import FactorGraphEKF

G = np.array([0.0, -9.81])
K_DRAG = 0.08


def f(x, dt):
    """Point mass with quadratic drag (x, z, vx, vz), one explicit midpoint step."""
    def acc(v):
        return G - K_DRAG * np.linalg.norm(v) * v
    v_mid = x[2:] + 0.5 * dt * acc(x[2:])
    return np.concatenate([x[:2] + dt * v_mid, x[2:] + dt * acc(v_mid)])


def jac(x, dt, eps=1e-6):
    J = np.empty((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = eps
        J[:, i] = (f(x + e, dt) - f(x - e, dt)) / (2 * eps)
    return J


def h_range(x):
    return np.array([np.hypot(x[0] + 3.0, x[1]), np.arctan2(x[1], x[0] + 3.0)])


def H_range(x):
    dx, dz = x[0] + 3.0, x[1]
    r2 = dx * dx + dz * dz
    r = np.sqrt(r2)
    return np.array([[dx / r, dz / r, 0, 0], [-dz / r2, dx / r2, 0, 0]])


def _simulate(rng, n=60, dt=0.01, noise=0.02):
    x = np.array([0.0, 1.0, 4.0, 3.0])
    xs, zs = [], []
    for _ in range(n):
        x = f(x, dt)
        xs.append(x)
        zs.append(x[:2] + noise * rng.standard_normal(2))
    return np.array(xs), np.array(zs)


Qc = np.diag([1e-6, 1e-6, 0.05, 0.05])
P0 = np.diag([1e-2, 1e-2, 1.0, 1.0])
X0 = np.array([0.0, 1.0, 3.5, 3.2])


def _measurement_model(nonlinear, truth, zs, rng):
    """Measurements, their covariance and the filter's measurement keywords: the
    simulated position measurements ``zs``, or with ``nonlinear`` range/bearing ones."""
    if not nonlinear:
        return zs, 0.02 ** 2 * np.eye(2), {}
    zs = np.array([h_range(x) for x in truth]) + np.array([0.01, 0.002]) * rng.standard_normal((len(truth), 2))
    return zs, np.diag([0.01 ** 2, 0.002 ** 2]), dict(measurement_function=h_range, measurement_jacobian=H_range)


@pytest.mark.parametrize("nonlinear", [False, True])
def test_matches_filterpy_and_numpy(nonlinear):
    rng = np.random.default_rng(0)
    truth, zs = _simulate(rng)
    dt = 0.01
    zs, R, kw = _measurement_model(nonlinear, truth, zs, rng)
    filters = [FactorGraphEKF((f, jac), Qc, R, backend=b, gate_probability=None, **kw).initialize(X0, P0) for b in ("gtsam", "numpy")]

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = f(self.x, dt)

    ref = EKF(4, 2)
    ref.x, ref.P, ref.R, ref.Q = X0.copy(), P0.copy(), R, Qc * dt
    hx = h_range if nonlinear else (lambda x: x[:2])
    Hj = H_range if nonlinear else (lambda x: np.eye(2, 4))
    for k, z in enumerate(zs):
        ref.F = jac(ref.x, dt)
        ref.predict()
        ref.update(z, Hj, hx)
        for flt in filters:
            assert flt.update(z, (k + 1) * dt)
        for flt in filters:
            np.testing.assert_allclose(flt.x_, ref.x, rtol=1e-8, atol=1e-10)
            np.testing.assert_allclose(flt.P_, ref.P, rtol=1e-6, atol=1e-7 * np.abs(ref.P).max())  # relative to the matrix scale
    assert np.linalg.norm(filters[0].x_[:2] - truth[-1][:2]) < 0.03


def test_missing_measurements_predict_only():
    rng = np.random.default_rng(1)
    _, zs = _simulate(rng, n=30)
    a = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2)).initialize(X0, P0)
    b = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2)).initialize(X0, P0)
    for k, z in enumerate(zs):
        t = (k + 1) * 0.01
        if k % 3 == 1:
            assert not a.update(np.full(2, np.nan), t)
            assert not b.update(None, t)
        else:
            assert a.update(z, t) and b.update(z, t)
    np.testing.assert_allclose(a.x_, b.x_)
    # covariance grows over a predict-only stretch
    P_before = a.P_.copy()
    for k in range(10):
        a.update(None, a.t_ + 0.01)
    assert np.trace(a.P_) > np.trace(P_before)
    # the prediction equals repeated transitions
    t, xs = a.predict(0.1, 0.01)
    assert len(t) == 11 and np.allclose(t[-1] - t[0], 0.1)
    x = a.x_
    for _ in range(10):
        x = f(x, 0.01)
    np.testing.assert_allclose(xs[-1], x)
    _, _, Ps = a.predict(0.05, 0.01, return_cov=True)
    assert np.all(np.diff([np.trace(P) for P in Ps]) > 0)


@pytest.mark.parametrize("backend", ["gtsam", "numpy"])
def test_gating_rejects_gross_outliers(backend):
    rng = np.random.default_rng(2)
    truth, zs = _simulate(rng, n=80)
    bad = zs.copy()
    idx = rng.choice(np.arange(10, 80), size=6, replace=False)
    bad[idx] += rng.choice([-1, 1], size=(6, 2)) * 0.5
    gated = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2), backend=backend).initialize(X0, P0)
    skipped = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2), backend=backend).initialize(X0, P0)
    ungated = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2), backend=backend, gate_probability=None).initialize(X0, P0)
    accepted = []
    for k in range(80):
        t = (k + 1) * 0.01
        accepted.append(gated.update(bad[k], t))
        skipped.update(None if k in idx else bad[k], t)
        ungated.update(bad[k], t)
    accepted = np.array(accepted)
    assert not np.any(accepted[idx])
    assert accepted.mean() > 0.9
    np.testing.assert_allclose(gated.x_, skipped.x_, atol=1e-9)
    assert np.linalg.norm(gated.x_[:2] - truth[-1, :2]) < np.linalg.norm(ungated.x_[:2] - truth[-1, :2])


def test_normalize_hook_and_zero_dt():
    def norm(x):
        return np.concatenate([x[:2] / max(1.0, np.linalg.norm(x[:2])), x[2:]])
    flt = FactorGraphEKF((f, jac), Qc, 4e-4 * np.eye(2), normalize=norm).initialize(np.array([3.0, 4.0, 0, 0]), P0)
    flt.update(np.array([3.0, 4.0]), 0.0)  # same time: update without a motion step
    assert np.linalg.norm(flt.x_[:2]) <= 1.0 + 1e-12
    assert flt.t_ == 0.0


def test_bad_input():
    R = 4e-4 * np.eye(2)
    with pytest.raises(TypeError, match="model"):
        FactorGraphEKF(f, Qc, R)
    with pytest.raises(ValueError, match="process_noise"):
        FactorGraphEKF((f, jac), -Qc, R)
    with pytest.raises(ValueError, match="measurement_noise"):
        FactorGraphEKF((f, jac), Qc, np.ones((2, 2)))
    with pytest.raises(ValueError, match="measurement_matrix"):
        FactorGraphEKF((f, jac), Qc, R, measurement_matrix=np.eye(3))
    with pytest.raises(ValueError, match="together"):
        FactorGraphEKF((f, jac), Qc, R, measurement_function=h_range)
    with pytest.raises(ValueError, match="backend"):
        FactorGraphEKF((f, jac), Qc, R, backend="torch")
    with pytest.raises(ValueError, match="gate_probability"):
        FactorGraphEKF((f, jac), Qc, R, gate_probability=1.5)
    flt = FactorGraphEKF((f, jac), Qc, R)
    with pytest.raises(ValueError, match="initialize"):
        flt.update(np.zeros(2), 0.1)
    flt.initialize(X0, P0)
    with pytest.raises(ValueError, match="P0"):
        FactorGraphEKF((f, jac), Qc, R).initialize(X0, np.eye(3))
    with pytest.raises(ValueError, match="z must have shape"):
        flt.update(np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="t must"):
        flt.update(np.zeros(2), -1.0)


@pytest.mark.parametrize("nonlinear", [False, True])
def test_gtsam_step_equals_the_covariance_form(nonlinear):
    """The factor-graph step (one JacobianFactor, compiled glue) gives the covariance-form
    EKF's Mahalanobis distance, mean and covariance at every step, with dropped frames,
    gated outliers and zero-length steps; its square-root information is upper
    triangular with (RᵀR)⁻¹ = P."""
    rng = np.random.default_rng(3)
    truth, zs = _simulate(rng, n=50)
    zs, R, kw = _measurement_model(nonlinear, truth, zs, rng)
    bad = rng.choice(np.arange(5, 50), size=4, replace=False)
    zs[bad] += 0.5
    zs[rng.choice(np.arange(5, 50), size=6, replace=False)] = np.nan
    a, b = (FactorGraphEKF((f, jac), Qc, R, backend=backend, gate_probability=0.999, **kw).initialize(X0, P0)
            for backend in ("gtsam", "numpy"))
    t = 0.0
    for k, z in enumerate(zs):
        t = t if k % 7 == 3 else t + 0.01  # some zero-length steps
        assert a.update(z, t) == b.update(z, t)
        if np.isnan(b.mahalanobis_):
            assert np.isnan(a.mahalanobis_)
        else:
            np.testing.assert_allclose(a.mahalanobis_, b.mahalanobis_, rtol=1e-6, atol=1e-9)
        # (the covariance form loses ~1e-8 to the ill-conditioned Qc: 1e-6 next to 0.05)
        np.testing.assert_allclose(a.x_, b.x_, rtol=1e-7, atol=1e-9)
        Ri = a.sqrt_information_
        np.testing.assert_array_equal(Ri, np.triu(Ri))
        np.testing.assert_allclose(np.linalg.inv(Ri.T @ Ri), b.P_, rtol=1e-6, atol=1e-7 * np.abs(b.P_).max())
    assert a.n_rejected_ == b.n_rejected_ >= 3
    a.update(None, t)  # nothing elapsed, nothing measured: the estimate stays
    np.testing.assert_allclose(a.x_, b.x_, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(a.P_, b.P_, rtol=1e-6, atol=1e-7 * np.abs(b.P_).max())


@pytest.mark.parametrize("backend", ["gtsam", "numpy"])
def test_model_output_is_checked(backend):
    def nan_f(x, dt):
        return np.full(4, np.nan)

    flt = FactorGraphEKF((nan_f, jac), Qc, 4e-4 * np.eye(2), backend=backend).initialize(X0, P0)
    with pytest.raises(ValueError, match="non-finite"):
        flt.update(np.zeros(2), 0.01)
    flt = FactorGraphEKF((f, lambda x, dt: np.eye(3)), Qc, 4e-4 * np.eye(2), backend=backend).initialize(X0, P0)
    with pytest.raises(ValueError, match="Jacobian"):
        flt.update(np.zeros(2), 0.01)


@pytest.mark.parametrize("n, m, seed", [(1, 1, 0), (4, 2, 1), (13, 7, 2)])
def test_compiled_step_kernels_equal_their_numpy_expressions(n, m, seed):
    from scipy.linalg import solve_triangular

    from probmp._filtering_kernels import all_finite, fill_step_blocks, gate_and_solve

    rng = np.random.default_rng(seed)
    R = np.triu(rng.standard_normal((n, n))) + 3 * np.eye(n)
    nWq, F, Wz = rng.standard_normal((n, n)), rng.standard_normal((n, n)), rng.standard_normal((m, m))
    y = rng.standard_normal(m)
    A0 = np.full((2 * n + m, n), 7.0)
    b = np.empty(m)
    fill_step_blocks(A0, R, nWq, F, b, Wz, y)
    np.testing.assert_allclose(A0[:n], R, rtol=0, atol=0)
    np.testing.assert_allclose(A0[n:2 * n], nWq @ F, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(A0[2 * n:], 7.0)                   # measurement rows untouched
    np.testing.assert_allclose(b, Wz @ y, rtol=1e-13, atol=1e-13)
    fill_step_blocks(A0, R, nWq, F, np.empty(0), Wz, y[:0])          # no measurement: no b
    x = rng.standard_normal(n)
    assert all_finite(x, F) == (np.isfinite(x).all() and np.isfinite(F).all())
    for bad in (np.nan, np.inf):
        Fb = F.copy()
        Fb[n - 1, 0] = bad
        assert not all_finite(x, Fb)
        xb = x.copy()
        xb[0] = bad
        assert not all_finite(xb, F)
    bb, d0, d = 3 * rng.standard_normal(m + n), rng.standard_normal(n), rng.standard_normal(n)
    dist, x_new, status = gate_and_solve(bb, d0, R, d, x, np.inf)
    assert status == 1
    assert dist == pytest.approx(max(0.0, bb @ bb - d0 @ d0 - d @ d), rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(x_new, x + solve_triangular(R, d), rtol=1e-12, atol=1e-12)
    dist, x_new, status = gate_and_solve(bb, d0, R, d, x, -1.0)       # gated out
    assert status == 0
    np.testing.assert_array_equal(x_new, x)
    Rs = R.copy()
    Rs[n - 1, n - 1] = 0.0
    assert gate_and_solve(bb, d0, Rs, d, x, np.inf)[2] == -1          # singular R


@pytest.mark.parametrize("nonlinear", [False, True])
def test_compiled_backend_equals_the_numpy_backend(nonlinear):
    """backend="compiled" (the covariance-form step in one compiled call, probmp._filtering_kernels.covariance_step)
    follows backend="numpy" (its reference) to rounding at every step: dropped frames, gated outliers,
    zero-length steps and innovations far out (scaled by a power of two, 1e200) included; the same frames
    fused and rejected."""
    rng = np.random.default_rng(4)
    truth, zs = _simulate(rng, n=50)
    zs, R, kw = _measurement_model(nonlinear, truth, zs, rng)
    zs[rng.choice(np.arange(5, 50), size=4, replace=False)] += 0.5
    zs[rng.choice(np.arange(5, 50), size=6, replace=False)] = np.nan
    zs[[11, 29]] = 1e200
    a, b = (FactorGraphEKF((f, jac), Qc, R, backend=backend, gate_probability=0.999, **kw).initialize(X0, P0)
            for backend in ("compiled", "numpy"))
    t, accepted = 0.0, 0
    for k, z in enumerate(zs):
        t = t if k % 7 == 3 else t + 0.01
        ok = a.update(z, t)
        assert ok == b.update(z, t)
        accepted += ok
        if np.isnan(b.mahalanobis_) or np.isinf(b.mahalanobis_):
            assert a.mahalanobis_ == b.mahalanobis_ or (np.isnan(a.mahalanobis_) and np.isnan(b.mahalanobis_))
        else:
            np.testing.assert_allclose(a.mahalanobis_, b.mahalanobis_, rtol=1e-10)
        np.testing.assert_allclose(a.x_, b.x_, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(a.P_, b.P_, rtol=1e-10, atol=1e-13 * np.abs(b.P_).max())
    assert a.n_rejected_ == b.n_rejected_ >= 5 and accepted > 30
    with pytest.raises(ValueError, match="backend"):
        FactorGraphEKF((f, jac), Qc, R, backend="numba")
