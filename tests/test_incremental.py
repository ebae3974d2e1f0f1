"""Tests of ds.incremental: GMRDynamics and the GMR + LWPR + stabilizer DS (Eq. 8)."""

import numpy as np
import pytest

from ds.incremental import GMRDynamics, IncrementalDS
from ds.stabilizer import Stabilized
from probmp import io


def demos_2d(rng, n=5, T=120):
    """Curved demonstrations ending at the origin, with velocities."""
    X, V = [], []
    t = np.linspace(0, 1, T)[:, None]
    for _ in range(n):
        start = np.array([-1.0, 0.6]) + rng.normal(0, 0.08, 2)
        via = np.array([-0.3, 0.9]) + rng.normal(0, 0.05, 2)
        path = (1 - t) ** 2 * start + 2 * (1 - t) * t * via  # quadratic Bezier to (0, 0)
        X.append(path)
        V.append(np.gradient(path, t[:, 0], axis=0) / 2.0)  # traversed in 2 s
    return X, V


@pytest.fixture(scope="module")
def gmr():
    rng = np.random.default_rng(0)
    X, V = demos_2d(rng)
    return GMRDynamics(n_components=5, random_state=0).fit(X, V), X, V


def test_gmr_dynamics_fits_demonstrations(gmr):
    model, X, V = gmr
    P = np.concatenate(X)
    err = np.linalg.norm(model.predict(P) - np.concatenate(V), axis=1)
    assert np.median(err) < 0.1 * np.median(np.linalg.norm(np.concatenate(V), axis=1))
    np.testing.assert_allclose(model.target_, 0.0, atol=1e-12)


def random_field(rng):
    c = rng.uniform(-2, 2, (5, 2))
    W = rng.normal(0, 2.0, (5, 2))
    A = rng.normal(size=(2, 2))

    def f(X):
        return X @ A.T + np.exp(-((X[:, None] - c) ** 2).sum(-1)) @ W

    return f


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_stable_with_any_trained_correction(seed):
    rng = np.random.default_rng(seed)
    dt = 0.02
    ds = IncrementalDS(random_field(rng), target=np.zeros(2), kappa_xi=0.5, kappa_xidot=0.5, sigma_xi=0.3, tau=5.0,
                       lwpr_params={"init_D": 4.0, "w_gen": 0.2})
    # corrections that push away from the target, and random ones
    Xc = rng.uniform(-2, 2, (400, 2))
    ds.partial_fit(Xc, 3.0 * Xc + rng.normal(0, 2.0, Xc.shape), context="away")
    ds.partial_fit(Xc, rng.normal(0, 3.0, Xc.shape), context="random")
    X = rng.uniform(-3, 3, (10_000, 2))
    for ctx in ("away", "random", None):
        assert np.all(ds.lyapunov_derivative(X, context=ctx) < 0)
    starts = rng.uniform(-2, 2, (100, 2))
    for ctx in ("away", "random")[: 1 if seed > 1 else 2]:
        traj = ds.rollout(starts, dt=dt, n_steps=1250, context=ctx)
        # F is discontinuous at ξ* (module docstring of ds.stabilizer): Euler steps end in a
        # chattering band of width ~dt·‖F‖ around the target
        ball = rng.normal(size=(2000, 2))
        ball *= 0.05 * rng.uniform(0, 1, (2000, 1)) / np.linalg.norm(ball, axis=1, keepdims=True)
        band = 2 * dt * np.linalg.norm(ds.predict(ball, ctx), axis=1).max()
        assert np.all(np.linalg.norm(traj[:, -1], axis=1) < band), ctx


def test_correction_reproduces_imposed_motion_locally(gmr):
    model, _, _ = gmr
    ds = IncrementalDS(model, kappa_xi=0.05, lwpr_params={"init_D": 400.0, "w_gen": 0.2})
    rng = np.random.default_rng(4)
    region = np.array([-0.6, 0.75])
    imposed = np.array([0.2, 0.4])  # upwards, where the demonstrations go right and down
    for _ in range(5):
        Xc = region + rng.uniform(-0.08, 0.08, (200, 2))
        ds.partial_fit(Xc, np.tile(imposed, (200, 1)), context="bucket")
    Xin = region + rng.uniform(-0.04, 0.04, (50, 2))
    f = ds.unstabilized(Xin, "bucket")
    assert np.median(np.linalg.norm(f - imposed, axis=1)) < 0.05
    far = np.array([[0.8, -0.8], [-1.5, -1.0]])
    np.testing.assert_array_equal(ds.correction(far, "bucket"), 0.0)
    np.testing.assert_array_equal(ds.predict(far, "bucket"), ds.predict(far, None))


def test_base_behaviour_retrieved_and_contexts_independent(gmr):
    model, _, _ = gmr
    ds = IncrementalDS(model, lwpr_params={"init_D": 100.0})
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 0.2, (300, 2))
    base = Stabilized(model, model.target_, kappa_xi=0.1, kappa_xidot=0.1, sigma_xi=1.0, sigma_xidot=1.0, tau=10.0)
    np.testing.assert_array_equal(ds.predict(X, context=None), base(X))
    ds.partial_fit(X[:100], rng.normal(size=(100, 2)), context="a")
    before_b = ds.predict(X, "b")
    ds.partial_fit(X[100:200], rng.normal(size=(100, 2)), context="b")
    np.testing.assert_array_equal(ds.predict(X, context=None), base(X))
    np.testing.assert_array_equal(ds.predict(X, "a", use_correction=False), base(X))
    assert ds.corrections == ["a", "b"]
    assert not np.allclose(ds.predict(X, "b"), before_b)
    ds_a_only = IncrementalDS(model, lwpr_params={"init_D": 100.0}).partial_fit(X[:100], np.zeros((100, 2)), "a")
    assert ds_a_only.corrections == ["a"]
    ds.remove_correction("b")
    assert ds.corrections == ["a"]


def test_partial_fit_row_by_row_equals_batch_and_fit_starts_afresh(gmr):
    model, _, _ = gmr
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 0, (50, 2))
    V = rng.normal(size=(50, 2))
    a = IncrementalDS(model).partial_fit(X, V)
    b = IncrementalDS(model)
    for x, v in zip(X, V):
        assert b.partial_fit(x, v) is b
    G = rng.uniform(-1, 0, (40, 2))
    # g(X) in one batch or row by row differs only by floating-point rounding
    np.testing.assert_allclose(a.predict(G), b.predict(G), rtol=1e-9, atol=1e-12)
    # the correction is LWPR trained on the residual Xdot − g(X), in order
    from probmp.regression.lwpr import LWPR

    ref = LWPR(init_D=25.0, w_gen=0.2, init_alpha=100.0, diag_only=True).partial_fit(X, V - model.predict(X))
    np.testing.assert_array_equal(a.correction_model().predict(G), ref.predict(G))
    # partial_fit continues, fit starts the context afresh and leaves the others alone
    a.partial_fit(X[:10], V[:10], context="other")
    more = IncrementalDS(model).partial_fit(X, V).partial_fit(X[:20], -V[:20])
    a.partial_fit(X[:20], -V[:20])
    np.testing.assert_array_equal(a.predict(G), more.predict(G))
    fresh = IncrementalDS(model).fit(X[:20], -V[:20])
    assert a.fit(X[:20], -V[:20]) is a
    np.testing.assert_array_equal(a.predict(G), fresh.predict(G))
    assert a.corrections == ["default", "other"]
    assert a.correction_model("other").n_data == 10


def test_save_load_bit_for_bit(tmp_path, gmr):
    model, _, _ = gmr
    rng = np.random.default_rng(7)
    ds = IncrementalDS(model, kappa_xi=0.2, tau=4.0, lwpr_params={"init_D": 50.0, "norm_in": np.array([1.0, 2.0])})
    empty = io.load(io.save(ds, tmp_path / "empty"))
    assert empty.corrections == [] and empty.target is None
    np.testing.assert_array_equal(empty.predict(np.zeros((3, 2)) - 0.5, None), ds.predict(np.zeros((3, 2)) - 0.5, None))
    assert not hasattr(empty, "correction_models_")
    X = rng.uniform(-1, 0.2, (200, 2))
    ds.partial_fit(X, rng.normal(size=(200, 2)), "plate")
    ds.partial_fit(X[:50], rng.normal(size=(50, 2)), "bucket")
    loaded = io.load(io.save(ds, tmp_path / "ids"))
    G = rng.uniform(-1.2, 0.4, (500, 2))
    for ctx in ("plate", "bucket", None):
        np.testing.assert_array_equal(loaded.predict(G, ctx), ds.predict(G, ctx))
    assert loaded.corrections == ["plate", "bucket"]
    # trained, then every correction removed: still fitted after loading
    ds.remove_correction("plate").remove_correction("bucket")
    none_left = io.load(io.save(ds, tmp_path / "none_left"))
    assert none_left.corrections == [] and none_left.correction_models_ == {}
    np.testing.assert_array_equal(none_left.predict(G, "plate"), ds.predict(G, "plate"))
    assert loaded.get_params(deep=False).keys() == ds.get_params(deep=False).keys()
    np.testing.assert_array_equal(loaded.lwpr_params["norm_in"], [1.0, 2.0])
    gl = io.load(io.save(model, tmp_path / "gmr"))
    np.testing.assert_array_equal(gl.predict(G), model.predict(G))


def test_bad_input(gmr):
    model, _, _ = gmr
    X2, V2 = np.zeros((3, 2)), np.zeros((3, 2))
    # __init__ stores only: the first use (predict, rollout, fit, partial_fit) names the bad argument
    with pytest.raises(ValueError, match="target"):
        IncrementalDS(lambda X: -X).predict(X2)
    with pytest.raises(ValueError, match="target"):
        IncrementalDS(lambda X: -X).rollout(np.zeros(2), dt=0.1)
    with pytest.raises(TypeError, match="base"):
        IncrementalDS(3, target=np.zeros(2)).predict(X2)
    with pytest.raises(TypeError, match="base"):
        IncrementalDS(3, target=np.zeros(2)).partial_fit(X2, V2)
    with pytest.raises(ValueError, match="n_in"):
        IncrementalDS(model, lwpr_params={"n_in": 3}).fit(X2, V2)
    with pytest.raises(ValueError, match="init_D"):
        IncrementalDS(model, lwpr_params={"init_D": -1.0}).partial_fit(X2, V2)
    with pytest.raises(ValueError, match="kappa_xi"):
        IncrementalDS(model, kappa_xi=0.0).predict(X2)
    for key, value in (("kappa_xi", 0.0), ("kappa_xidot", -1.0), ("sigma_xi", np.inf), ("sigma_xidot", 0.0),
                       ("tau", -1.0), ("fade_activation", 0.0)):
        with pytest.raises(ValueError, match=key):          # fit validates every parameter
            IncrementalDS(model, **{key: value}).fit(X2, V2)
    with pytest.raises(ValueError, match="target"):
        IncrementalDS(model, target=[np.nan, 0.0]).fit(X2, V2)
    with pytest.raises(ValueError, match="fade_activation"):
        IncrementalDS(model, fade_activation=-1.0).partial_fit(X2, V2).predict(X2)
    ds = IncrementalDS(model)
    with pytest.raises(ValueError, match="X must have shape"):
        ds.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="Xdot"):
        ds.partial_fit(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="Xdot"):
        ds.fit(np.zeros(2), np.zeros(3))
    with pytest.raises(TypeError, match="context"):
        ds.partial_fit(np.zeros((3, 2)), np.zeros((3, 2)), context=3)
    with pytest.raises(ValueError, match="no correction"):
        ds.remove_correction("nothing")
    with pytest.raises(ValueError, match="NaN"):
        ds.partial_fit(np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ValueError, match="Xdot"):
        GMRDynamics().fit([np.zeros((5, 2))], [np.zeros((5, 3))])
    assert ds.corrections == []


def test_not_fitted_and_clone():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    g = GMRDynamics(n_components=3, random_state=1)
    for call in (lambda: g.predict(np.zeros((1, 2))), lambda: g.rollout(np.zeros(2), dt=0.1), g.attractor,
                 g.to_state):
        with pytest.raises(NotFittedError):
            call()
    # before any correction is trained, a context's correction is not available; the base behaviour is
    fitted_base = GMRDynamics(n_components=3, random_state=1).fit(*demos_2d(np.random.default_rng(3), n=3))
    fresh = IncrementalDS(fitted_base, kappa_xi=0.2)
    P = np.random.default_rng(4).uniform(-1, 0.2, (5, 2))
    for call in (lambda: fresh.predict(P), lambda: fresh.predict(P, "bucket"), lambda: fresh.correction(P),
                 lambda: fresh.rollout(P, dt=0.1, n_steps=3, context="bucket"), lambda: fresh.lyapunov_derivative(P)):
        with pytest.raises(NotFittedError, match="partial_fit"):
            call()
    base_only = Stabilized(fitted_base, fitted_base.target_, kappa_xi=0.2)
    np.testing.assert_array_equal(fresh.predict(P, context=None), base_only.predict(P))
    np.testing.assert_array_equal(fresh.predict(P, "bucket", use_correction=False), base_only.predict(P))
    np.testing.assert_array_equal(fresh.rollout(P, dt=0.1, n_steps=3, context=None),
                                  base_only.rollout(P, dt=0.1, n_steps=3))
    # once fitted, a context without data has no correction (l = 0)
    fresh.partial_fit(P, np.ones((5, 2)), context="plate")
    np.testing.assert_array_equal(fresh.predict(P, "bucket"), base_only.predict(P))
    # an incremental DS around an unfitted base is not fitted either
    ids = IncrementalDS(g, target=np.zeros(2))
    for call in (lambda: ids.predict(np.zeros((1, 2))), lambda: ids.rollout(np.zeros(2), dt=0.1),
                 lambda: ids.partial_fit(np.zeros((1, 2)), np.zeros((1, 2)))):
        with pytest.raises(NotFittedError):
            call()
    with pytest.raises(NotFittedError):
        IncrementalDS(g).predict(np.zeros((1, 2)))    # the target comes from the unfitted base
    rng = np.random.default_rng(2)
    X, V = demos_2d(rng, n=3)
    g.fit(X, V)
    assert g.get_params() == {"n_components": 3, "reg_covar": 1e-6, "max_iter": 200, "n_init": 1, "random_state": 1}
    G = rng.uniform(-1, 0.2, (30, 2))
    g2 = clone(g)
    assert not hasattr(g2, "gmm_")
    np.testing.assert_array_equal(g2.fit(X, V).predict(G), g.predict(G))
    ids = IncrementalDS(g, kappa_xi=0.2, lwpr_params={"init_D": 50.0})
    ids.partial_fit(X[0][20:60], V[0][20:60] + 0.3, context="c")
    params = ids.get_params(deep=False)
    assert params["base"] is g and params["target"] is None and params["kappa_xi"] == 0.2
    assert ids.get_params()["base__n_components"] == 3
    twin = clone(ids)
    assert twin.corrections == [] and twin.kappa_xi == 0.2 and not hasattr(twin.base, "gmm_")
    twin.base.fit(X, V)
    twin.partial_fit(X[0][20:60], V[0][20:60] + 0.3, context="c")
    np.testing.assert_array_equal(twin.predict(G, "c"), ids.predict(G, "c"))


def test_rollout_follows_the_protocol(gmr):
    model, X, _ = gmr
    ds = IncrementalDS(model, kappa_xi=0.2)
    rng = np.random.default_rng(9)
    ds.partial_fit(X[0][30:80], rng.normal(size=(50, 2)), context="c")
    starts = np.stack([x[0] for x in X[:3]])
    traj = ds.rollout(starts, dt=0.02, n_steps=40, context="c")
    assert traj.shape == (3, 41, 2)
    Y = starts
    for k in range(40):
        Y = Y + 0.02 * ds.predict(Y, "c")
        np.testing.assert_array_equal(traj[:, k + 1], Y)
    base = ds.rollout(starts, dt=0.02, n_steps=40, context="c", use_correction=False)
    np.testing.assert_array_equal(base, ds.rollout(starts, dt=0.02, n_steps=40, context=None))
    assert not np.array_equal(base, traj)
    # the base model is a DS too: explicit Euler by default
    g = model.rollout(starts, dt=0.02, n_steps=10)
    np.testing.assert_array_equal(g[:, 1], starts + 0.02 * model.predict(starts))
    assert model.rollout(starts[0], dt=0.02, n_steps=3000, tol=0.05).shape[0] < 3001


def test_learned_lyapunov_function_inside_incremental_ds(tmp_path):
    """IncrementalDS with a WSAQF: V̇ < 0 with any correction, and demos that move away from
    the target (Euclidean) keep their GMR where the quadratic V bends them (issue 22); with a
    rate λ, V decays at least as e^{−2λt} from any start, corrections included."""
    from ds.clf import WSAQF

    rng = np.random.default_rng(3)
    X, V = [], []
    t = np.linspace(0, 1, 120)[:, None]
    s = 3 * t**2 - 2 * t**3     # the demos start and end at rest
    for _ in range(4):        # up and over: ‖ξ‖ grows over the first third of every demo
        start = np.array([-1.0, 0.3]) + rng.normal(0, 0.05, 2)
        via = np.array([-0.6, 2.0]) + rng.normal(0, 0.05, 2)
        path = (1 - s) ** 2 * start + 2 * (1 - s) * s * via
        X.append(path)
        V.append(np.gradient(path, t[:, 0], axis=0) / 2.0)      # 2 s per demo
    base = GMRDynamics(n_components=6, random_state=0).fit(X, V)
    lyap = WSAQF(n_init=1, random_state=0).fit(X, V, target=np.zeros(2))
    learned = IncrementalDS(base, target=np.zeros(2), kappa_xi=0.2, lyapunov=lyap)
    euclid = IncrementalDS(base, target=np.zeros(2), kappa_xi=0.2)
    P, Vd = np.concatenate(X), np.concatenate(V)
    away = np.einsum("ij,ij->i", P, Vd) > 0
    assert away.mean() > 0.2
    err_l = np.linalg.norm(learned.predict(P, context=None) - base.predict(P), axis=1)[away]
    err_e = np.linalg.norm(euclid.predict(P, context=None) - base.predict(P), axis=1)[away]
    assert np.mean(err_l) < 0.5 * np.mean(err_e), (np.mean(err_l), np.mean(err_e))
    # a teacher's correction that pushes straight away from the target, trained online
    Q = rng.uniform(-1.5, 1.5, (300, 2))
    learned.partial_fit(Q, base.predict(Q) + 3.0 * Q)
    far = rng.uniform(-20, 20, (5000, 2))
    assert np.all(learned.lyapunov_derivative(far) < 0)
    assert np.all(learned.lyapunov_derivative(Q) < 0)
    # the rate: V̇ ≤ −λ‖∇V‖‖ξ − ξ*‖ ≤ −2λV at every point, so from starts around the data V
    # falls by e^{−2λt}; without it the far starts crawl at κ_ξ exp(−σ_ξ‖ξ − ξ*‖)
    learned.set_params(rate=0.5)
    pts = np.concatenate([far, Q])
    g = lyap.gradient(pts)
    bound = -0.5 * np.linalg.norm(g, axis=1) * np.linalg.norm(pts, axis=1)
    assert np.all(learned.lyapunov_derivative(pts) <= bound * (1 - 1e-9))
    assert np.all(bound <= -2 * 0.5 * lyap.value(pts) * (1 - 1e-9))
    starts = rng.uniform(-2, 2, (40, 2))
    paths = learned.rollout(starts, 0.01, 1000)                # 10 s, 5 demo durations
    v0, v_end = lyap.value(starts), lyap.value(paths[:, -1])
    assert np.all(v_end <= np.maximum(v0 * np.exp(-2 * 0.5 * 10.0) * 1.05, lyap.value(np.full((1, 2), 0.02))))
    assert np.all(np.linalg.norm(paths[:, -1], axis=1) < 0.02)
    io.save(learned, tmp_path / "inc.npz")
    back = io.load(tmp_path / "inc.npz")
    assert back.rate == 0.5
    np.testing.assert_allclose(back.predict(Q), learned.predict(Q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(back.lyapunov_derivative(Q), learned.lyapunov_derivative(Q), rtol=1e-12)
