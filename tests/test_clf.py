"""Tests of ds.clf: the learned Lyapunov function (WSAQF) and CLFDS (issue 22)."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from ds.clf import CLFDS, WSAQF
from ds.datasets.lasa import load_lasa
from ds.stabilizer import Stabilized, stabilizing_command


def lasa(name, step=4):
    shape = load_lasa(name)
    X = [p[::step] for p in shape.positions]
    V = [v[::step] for v in shape.velocities]
    return X, V, float(shape.dt) * step


@pytest.fixture(scope="module")
def bended():
    X, V, dt = lasa("BendedLine")
    model = CLFDS(n_components=8, n_init=1, random_state=0).fit(X[:4], V[:4], dt=dt)
    return model, X, V, dt


def random_wsaqf(rng, d, L=3):
    """A fitted-looking WSAQF with random parameters (P₀ ≻ 0, P_l ⪰ 0)."""
    v = WSAQF(n_asymmetric=L)
    A = rng.normal(size=(d, d))
    v.P0_ = A @ A.T + 0.1 * np.eye(d)
    B = rng.normal(size=(L, d, d))
    v.P_ = B @ np.swapaxes(B, 1, 2)
    v.c_ = np.einsum("lij,lj->li", v.P_, rng.normal(size=(L, d)))     # c_l = P_l μ_l
    v.target_ = rng.normal(size=d)
    v.n_features_in_ = d
    v.violation_ = v.objective_ = 0.0
    return v


@pytest.mark.parametrize("d", [2, 3])
def test_wsaqf_gradient_is_the_derivative_and_v_is_positive_definite(d):
    rng = np.random.default_rng(d)
    for _ in range(3):
        V = random_wsaqf(rng, d)
        X = V.target_ + rng.normal(size=(200, d)) * 3
        h = 1e-6
        num = np.stack([(V.value(X + h * e) - V.value(X - h * e)) / (2 * h) for e in np.eye(d)], axis=1)
        np.testing.assert_allclose(V.gradient(X), num, rtol=1e-5, atol=1e-5 * np.abs(num).max())
        # positive definite, radially unbounded, gradient zero only at the target (module docstring)
        dense = V.target_ + rng.uniform(-10, 10, (20_000, d))
        x = dense - V.target_
        r2 = np.sum(x * x, axis=1)
        lam = V.lower_bound()
        assert lam > 0
        assert np.all(V.value(dense) >= lam * r2 * (1 - 1e-12))
        assert np.all(np.einsum("ij,ij->i", V.gradient(dense), x) >= 2 * lam * r2 * (1 - 1e-12))
        assert V.value(V.target_[None])[0] == 0.0
        # xᵀ∇V ≥ 2V, so the command's V̇ ≤ −λ‖∇V‖‖x‖ gives V̇ ≤ −2λV (the rate in time units)
        assert np.all(np.einsum("ij,ij->i", V.gradient(dense), x) >= 2 * V.value(dense) * (1 - 1e-12))


@pytest.mark.lasa
def test_learned_v_decreases_along_demos_where_a_quadratic_cannot():
    from ds.lyapunov import estimate_lyapunov

    X, V, _ = lasa("BendedLine")
    v = WSAQF(n_init=1, random_state=0).fit(X[:4], V[:4])
    x, xd = np.concatenate(X[:4]) - v.target_, np.concatenate(V[:4])
    P = estimate_lyapunov(x, xd)
    quad_violation = np.mean(np.einsum("ij,jk,ik->i", x, P, xd) > 0)
    assert v.violation_ < 0.5 * quad_violation, (v.violation_, quad_violation)
    assert v.lower_bound() > 0
    # same random_state, same V, bit for bit
    w = WSAQF(n_init=1, random_state=0).fit(X[:4], V[:4])
    np.testing.assert_array_equal(w.P_, v.P_)


def test_generalised_stabilizer_decreases_any_v():
    rng = np.random.default_rng(5)
    A = np.array([[0.3, 2.0], [-2.0, 0.3]])          # an unstable spiral
    for _ in range(3):
        V = random_wsaqf(rng, 2)
        target = V.target_

        def f(X):
            return (X - target) @ A.T + np.sin(X)

        F = Stabilized(f, target, kappa_xi=0.2, tau=5.0, lyapunov=V)
        X = target + rng.uniform(-20, 20, (10_000, 2))
        assert np.all(F.lyapunov_derivative(X) < 0)
        # zero wherever f already decreases V with the margin π/τ along the unit gradient
        g = V.gradient(X)
        alpha = np.einsum("ij,ij->i", g / np.linalg.norm(g, axis=1, keepdims=True), f(X))
        keep = alpha < -np.pi / 5.0
        assert keep.sum() > 100
        np.testing.assert_array_equal(F.predict(X)[keep], f(X)[keep])
        # the rate term: V̇ ≤ −λ‖∇V‖‖ξ − ξ*‖
        u, _ = stabilizing_command(X, f(X), target, 0.2, 0.0, 1.0, 1.0, 5.0, gradient=g, rate=0.7)
        vdot = np.einsum("ij,ij->i", g, f(X) + u)
        bound = -0.7 * np.linalg.norm(g, axis=1) * np.linalg.norm(X - target, axis=1)
        assert np.all(vdot <= bound * (1 - 1e-9))
        # the decay term: V̇ ≤ −ρV, ρ one value per row
        v = V.value(X)
        rho = rng.uniform(0.1, 3.0, len(X))
        u, _ = stabilizing_command(X, f(X), target, 0.2, 0.0, 1.0, 1.0, 5.0, gradient=g, value=v, decay=rho)
        assert np.all(np.einsum("ij,ij->i", g, f(X) + u) <= -rho * v * (1 - 1e-9))
        with pytest.raises(ValueError, match="value"):
            stabilizing_command(X, f(X), target, 0.2, 0.0, 1.0, 1.0, 5.0, gradient=g, decay=1.0)
        # V is convex: its maximum over a box is at a corner
        lo, hi = target - rng.uniform(1, 5, 2), target + rng.uniform(1, 5, 2)
        inside = lo + rng.uniform(size=(5000, 2)) * (hi - lo)
        top = V.box_maximum(lo, hi)
        assert np.all(V.value(inside) <= top * (1 + 1e-12))
        assert top == pytest.approx(max(V.value(np.array([[a, b] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])]))))


def test_quadratic_v_is_the_reports_command_bit_for_bit():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(500, 3)) * 4
    fX = rng.normal(size=(500, 3)) * 2
    target = np.array([0.5, -1.0, 2.0])
    a = stabilizing_command(X, fX, target, 0.3, 0.2, 1.0, 0.5, 4.0)
    b = stabilizing_command(X, fX, target, 0.3, 0.2, 1.0, 0.5, 4.0, gradient=X - target)
    np.testing.assert_array_equal(a[0], b[0])
    with pytest.raises(TypeError, match="lyapunov"):
        Stabilized(lambda X: -X, np.zeros(2), lyapunov="V").predict(np.ones((1, 2)))


@pytest.mark.lasa
def test_clfds_is_stable_far_away_and_agrees_with_the_stabilizer(bended):
    model, X, V, dt = bended
    rng = np.random.default_rng(0)
    extent = model.extent_
    far = model.target_ + rng.uniform(-5, 5, (10_000, 2)) * extent
    assert np.all(model.lyapunov_derivative(far) < 0)
    # the lean command of CLFDS is the generalised stabilizing command with the decay ρ(V)
    Q = np.concatenate([far[:300], np.concatenate(X)[::7]])
    p = model.stabilizer_params_
    u, _ = stabilizing_command(Q, model.gmr(Q), model.target_, p["kappa_xi"], 0.0, p["sigma_xi"], 1.0, p["tau"],
                               gradient=model.lyapunov_.gradient(Q), value=model.lyapunov_.value(Q),
                               decay=model.decay(Q))
    np.testing.assert_allclose(model.predict(Q), model.gmr(Q) + u, rtol=1e-9, atol=1e-9 * np.abs(u).max())
    np.testing.assert_allclose(model.command(Q), u, rtol=1e-9, atol=1e-9 * np.abs(u).max())
    np.testing.assert_array_equal(model.predict(model.target_), np.zeros((1, 2)))


def _box_points(model, rng, n):
    lo, hi = model.box_
    return lo + rng.uniform(size=(n, len(lo))) * (hi - lo)


@pytest.mark.lasa
def test_clfds_rate_bounds_and_the_certified_decrease(bended):
    """V̇ ≤ −ρ(V)V with ρ(V) ≥ ρ₀ in the box, the rate meets the horizon, and the bounds the claim uses."""
    model, X, V, dt = bended
    rng = np.random.default_rng(3)
    lyap, b = model.lyapunov_, model.lyapunov_bounds_
    Q = np.concatenate([_box_points(model, rng, 20_000), np.concatenate(X)])
    v = lyap.value(Q)
    # V̄ is the maximum of V over the box (attained at a corner) and c₁ its quadratic lower bound
    assert np.all(v <= b["vbar"] * (1 + 1e-12))
    assert np.all(v >= b["c1"] * np.sum((Q - model.target_) ** 2, axis=1) * (1 - 1e-12))
    assert b["v_eps"] == pytest.approx(b["c1"] * (0.01 * model.extent_) ** 2)
    rho = model.decay(Q)
    assert np.all(rho >= model.decay_rate_ * (1 - 1e-12)) and model.decay_rate_ > 0
    # ρ₀ meets the horizon: the time-to-go G(V̄) = ∫_{V_ε}^{V̄} dW/(ρ(W)W) is 3 T (numerical quadrature)
    w = np.geomspace(b["v_eps"], b["vbar"], 4001)
    s = np.log(w)
    g = 1.0 / model.rate_at_value(w)
    G = float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(s)))
    assert G == pytest.approx(3 * model.duration_, rel=1e-4)
    assert b["v_data"] == pytest.approx(lyap.value(np.concatenate(X[:4])).max())
    vdot = model.lyapunov_derivative(Q)
    assert np.all(vdot <= -rho * v * (1 - 1e-9))
    # the bound is tight where the command acts: somewhere GMR alone is slower than ρ(V)
    assert np.any(np.einsum("ij,ij->i", lyap.gradient(Q), model.gmr(Q)) > -rho * v)


@pytest.mark.lasa
def test_clfds_accuracy_on_the_demos_is_that_of_gmr(bended):
    from ds.metrics import velocity_rmse

    model, X, V, _ = bended
    x, v = np.concatenate(X[4:]), np.concatenate(V[4:])
    ours, gmr = velocity_rmse(model.predict(x), v), velocity_rmse(model.gmr(x), v)
    assert ours <= 1.1 * gmr, (ours, gmr)


@pytest.mark.lasa
def test_clfds_contract_and_model_file(tmp_path):
    from probmp import io

    X, V, dt = lasa("Angle", step=8)
    with pytest.raises(NotFittedError):
        CLFDS().predict(np.zeros((1, 2)))
    a = CLFDS(n_components=4, n_init=1, random_state=3).fit(X[:3], V[:3], dt=dt)
    b = CLFDS(n_components=4, n_init=1, random_state=3).fit(X[:3], V[:3], dt=dt)
    Q = np.concatenate(X)[::5]
    np.testing.assert_array_equal(a.predict(Q), b.predict(Q))
    io.save(a, tmp_path / "clf.npz")
    c = io.load(tmp_path / "clf.npz")
    np.testing.assert_allclose(c.predict(Q), a.predict(Q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.lyapunov_.value(Q), a.lyapunov_.value(Q), rtol=1e-12)
    with pytest.raises(ValueError, match="common point"):
        CLFDS(n_components=2).fit([X[0], X[1][:-20]], [V[0], V[1][:-20]])


def test_wsaqf_file_of_layout_1_is_upgraded():
    # layout 1 stored the centres μ_l; V(x) = xᵀP₀x + Σ max(xᵀP_l(x − μ_l), 0)² is the same V
    rng = np.random.default_rng(2)
    v = random_wsaqf(rng, 2)
    mu = rng.normal(size=(3, 2))
    v.c_ = np.einsum("lij,lj->li", v.P_, mu)
    params, arrays = v.to_state()
    old = {k: a for k, a in arrays.items() if k != "c"}
    old["mu"] = mu
    w = WSAQF.from_state(*WSAQF.upgrade_state(1, params, old))
    X = v.target_ + rng.normal(size=(100, 2)) * 3
    x = X - v.target_
    direct = np.einsum("ni,ij,nj->n", x, v.P0_, x) + sum(
        np.maximum(np.einsum("ni,ij,nj->n", x, P, x - m), 0.0) ** 2 for P, m in zip(v.P_, mu))
    np.testing.assert_allclose(w.value(X), direct, rtol=1e-12)


@pytest.mark.lasa
@pytest.mark.parametrize("name", ["BendedLine", "Line", "Saeghe"])
def test_clfds_rollouts_from_the_box_corners_reach_one_percent_within_three_durations(name):
    """Issue 22: Line and Saeghe stalled in a narrow valley of V with only V̇ < 0 checked."""
    X, V, dt = lasa(name, step=2)
    model = CLFDS(n_components=8, n_init=1, random_state=0).fit(X[:4], V[:4], dt=dt)
    lo, hi = model.box_
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    n = int(np.ceil(3 * model.duration_ / dt))
    end = model.rollout(corners, dt, n)[:, -1]
    dist = np.linalg.norm(end - model.target_, axis=1)
    assert np.all(dist <= 0.01 * model.extent_), (np.sum(dist > 0.01 * model.extent_), dist.max() / model.extent_)


@pytest.mark.lasa
def test_clfds_rollout_from_far_starts_where_the_rate_is_stiff_stays_finite_and_descends():
    """Zshape with random_state 2: the rate at the box's corners is ρ(V̄)·dt ≈ 10²; a plain
    explicit step overflowed there (a NaN reached GMR: ValueError) before dt was split."""
    X, V, dt = lasa("Zshape", step=2)
    model = CLFDS(random_state=2).fit(X[:4], V[:4], dt=dt)
    lo, hi = model.box_
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    assert model.decay(corners).max() * dt > 10.0   # the stiff case this test is about
    path = model.rollout(corners, dt, 20)
    assert np.isfinite(path).all()
    v = np.stack([model.lyapunov_.value(path[:, k]) for k in range(path.shape[1])], axis=1)
    assert np.all(np.diff(v, axis=1) < 0)


@pytest.mark.lasa
def test_clfds_predict_at_extreme_scales():
    """Within 1e-300 of the target ‖ξ − ξ*‖² and V underflow: the command is computed on each row's
    direction (V = s²Ṽ), so such points get the limit velocity, which decreases V, not 0 (before
    the fix: 0 below about 1e-160); so far out that the certified decay leaves the float range, a
    clear error (before: NaN at 1e100, 'decay must be >= 0' at 1e200)."""
    X, V, dt = lasa("Angle", step=8)
    model = CLFDS(n_components=4, n_init=1, random_state=3).fit(X[:3], V[:3], target=np.zeros(2), dt=dt)
    D = np.array([[1.0, -2.0], [3.0, 1.0], [-1.0, 0.5], [0.2, 0.7]])
    ref = model.predict(D * 1e-100)             # V and ‖x‖² are normal numbers here
    g = model.lyapunov_.gradient(D * 1e-100)
    assert np.all(np.einsum("ij,ij->i", g, ref) < 0)
    for scale in (1e-200, 1e-300, 1e-310):
        F = model.predict(D * scale)
        np.testing.assert_allclose(F, ref, rtol=1e-12)
    np.testing.assert_array_equal(model.predict(np.zeros(2)), np.zeros((1, 2)))
    # at ordinary scales the direction form is the plain formula (agreement with the stabilizer: above)
    Q = D * 3.0
    f = model.gmr(Q)
    p = model.stabilizer_params_
    from ds.stabilizer import decay_command
    v, gq = model.lyapunov_.value(Q), model.lyapunov_.gradient(Q)
    plain = f + decay_command(f, Q, v, gq, model.decay(Q), p["kappa_xi"], p["sigma_xi"], p["tau"])
    np.testing.assert_allclose(model.predict(Q), plain, rtol=1e-12, atol=1e-12 * np.abs(plain).max())
    with pytest.raises(ValueError, match="float range"):
        model.predict(D * 1e200)


@pytest.mark.lasa
@pytest.mark.parametrize("name, seed", [("BendedLine", 0), ("Sine", 3), ("Angle", 1)])
def test_compiled_field_is_the_numpy_reference(name, seed):
    """CLFDS.predict (the compiled kernel of ds._clf_kernels) equals field_reference (numpy) to
    rounding, from the target's neighbourhood to far beyond the demonstrations, the target itself
    included; rows the kernel leaves (far GMR queries) are the reference's."""
    X, V, dt = lasa(name)
    model = CLFDS(n_components=6, n_init=1, random_state=seed).fit(X[:4], V[:4], dt=dt)
    rng = np.random.default_rng(seed)
    Q = np.concatenate([model.target_ + rng.uniform(-1, 1, (200, 2)) * model.extent_ * scale
                        for scale in (1e-250, 1e-6, 0.1, 1.0, 3.0, 100.0, 1e6)] + [model.target_[None]])
    ref = model.field_reference(Q)
    F = model.predict(Q)
    row_scale = np.maximum(np.abs(ref).max(axis=1, keepdims=True), 1e-300)
    assert np.max(np.abs(F - ref) / row_scale) < 1e-11
    np.testing.assert_array_equal(F[-1], np.zeros(2))
    # a refit is seen (the kernel's arguments are rebuilt per fit)
    model.fit(X[1:4], V[1:4], dt=dt)
    np.testing.assert_allclose(model.predict(Q[:50]), model.field_reference(Q[:50]), rtol=1e-11, atol=1e-12)
