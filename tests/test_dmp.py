"""DMP baseline: cross-check against movement_primitives, convergence, imitation, files."""

import numpy as np
import pytest

from probmp import io
from probmp.dmp import DMP
from probmp.dmp_tracking import DMPTrackingParameters, TrackingPolicy


def _mp_dmp(step_function=None):
    try:
        from movement_primitives.dmp import DMP as MPDMP
        from movement_primitives.dmp._dmp import DMP_STEP_FUNCTIONS
    except ImportError as exc:  # pragma: no cover - depends on the test extra
        pytest.skip(f"movement_primitives not importable: {exc}")
    if step_function is not None and step_function not in DMP_STEP_FUNCTIONS:  # pragma: no cover
        pytest.skip(f"movement_primitives was built without {step_function!r}")
    return MPDMP


def _random_problem(seed, n_dims=2):
    rng = np.random.default_rng(seed)
    return (rng.normal(0.0, 300.0, (n_dims, 10)), rng.uniform(-1, 1, n_dims), rng.uniform(-1, 1, n_dims))


def _reference(step_function, w, y0, g):
    """movement_primitives' DMP with weights w (d, 10), start y0 and goal g, and its open-loop rollout."""
    ref = _mp_dmp(step_function)(len(w), execution_time=1.0, dt=0.01, n_weights_per_dim=10)
    ref.configure(start_y=y0, goal_y=g)
    ref.set_weights(w.ravel().copy())
    T, Y_ref = ref.open_loop(step_function=step_function)
    return ref, T, Y_ref


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("step_function", ["euler", "euler-cython"])
def test_euler_matches_movement_primitives(seed, step_function):
    w, y0, g = _random_problem(seed)
    _, T, Y_ref = _reference(step_function, w, y0, g)
    dmp = DMP.from_weights(w, y0, g, forcing_scale="none", integrator="euler", execution_time=1.0)
    t, Y, _, _ = dmp.rollout(n_steps=len(T))
    np.testing.assert_allclose(t, T, atol=1e-12)
    np.testing.assert_allclose(Y, Y_ref, atol=1e-8, rtol=0)


@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("step_function", ["rk4", "rk4-cython"])
def test_rk4_matches_movement_primitives_with_one_step_phase_lead(seed, step_function):
    # their RK4 step evaluates the forcing term one step ahead (see the module docstring)
    w, y0, g = _random_problem(seed)
    ref, T, Y_ref = _reference(step_function, w, y0, g)
    dmp = DMP.from_weights(w, y0, g, forcing_scale="none", integrator="rk4", execution_time=1.0)
    _, Y, _, _ = dmp.rollout(n_steps=len(T), t_start=0.01)
    np.testing.assert_allclose(Y, Y_ref, atol=1e-8, rtol=0)
    # without forcing term the phase plays no role and both agree from t = 0
    ref.set_weights(np.zeros(20))
    _, Y0_ref = ref.open_loop(step_function=step_function)
    _, Y0, _, _ = DMP.from_weights(np.zeros((2, 10)), y0, g, integrator="rk4").rollout(n_steps=len(T))
    np.testing.assert_allclose(Y0, Y0_ref, atol=1e-8, rtol=0)
    # and our RK4 from t = 0 differs from theirs by the one-step lead
    _, Y_ours, _, _ = dmp.rollout(n_steps=len(T))
    assert np.max(np.abs(Y_ours - Y_ref)) > 1e-4


def test_imitation_weights_match_movement_primitives_and_amplitude_scaling():
    MPDMP = _mp_dmp()
    t = np.linspace(0.0, 1.0, 101)
    demo = np.c_[np.sin(3 * t) + 0.2, t ** 2 - 0.3 * np.cos(5 * t)]
    ref = MPDMP(2, execution_time=1.0, dt=0.01, n_weights_per_dim=10)
    ref.imitate(t, demo)
    ours = DMP(2, forcing_scale="none").fit(demo, t)
    w_ref = ref.forcing_term.weights_
    np.testing.assert_allclose(ours.weights_, w_ref, rtol=1e-8, atol=1e-8 * np.abs(w_ref).max())
    scaled = DMP(2).fit(demo, t)
    np.testing.assert_allclose(scaled.weights_ * (demo[-1] - demo[0])[:, None], ours.weights_,
                               rtol=1e-8, atol=1e-8 * np.abs(w_ref).max())
    # same trajectories for the demonstrated goal
    np.testing.assert_allclose(scaled.rollout()[1], ours.rollout()[1], atol=1e-10)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_reaches_goal_from_random_weights(integrator):
    rng = np.random.default_rng(5)
    for _ in range(5):
        w = rng.normal(0, 100, (3, 8))
        y0, g = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        dmp = DMP.from_weights(w, y0, g, execution_time=0.8, dt=0.01, integrator=integrator)
        _, Y, Yd, _ = dmp.rollout(n_steps=241)          # 3 tau
        np.testing.assert_allclose(Y[-1], g, atol=1e-3 * (1 + np.abs(g - y0).max()))
        assert np.all(np.abs(Yd[-1]) < 1e-2)
        np.testing.assert_array_equal(Y[0], y0)


def test_imitation_reproduces_demonstration():
    # a demonstration that starts and ends at rest, as a DMP does
    t = np.linspace(0.0, 1.5, 151)
    s = t / 1.5
    minjerk = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    demo = np.c_[minjerk + 0.3 * np.sin(np.pi * s) ** 2 * np.sin(2 * np.pi * s), -0.5 * minjerk + 0.2 * np.sin(np.pi * s) ** 2]
    dmp = DMP(2, n_weights_per_dim=30, dt=0.01, integrator="rk4").fit(demo, t)
    _, Y, _, _ = dmp.rollout()
    assert Y.shape == demo.shape
    err = np.abs(Y - demo).max()
    assert err < 0.02 * np.ptp(demo, axis=0).min()
    # more basis functions imitate better
    coarse = DMP(2, n_weights_per_dim=5, dt=0.01, integrator="rk4").fit(demo, t)
    assert np.abs(coarse.rollout()[1] - demo).max() > err


def test_vectorised_rollout_equals_single_rollouts():
    rng = np.random.default_rng(2)
    w, y0, g = _random_problem(7, n_dims=2)
    dmp = DMP.from_weights(w, y0, g, execution_time=0.5)
    goals = rng.uniform(-1, 1, (4, 2))
    weights = rng.normal(0, 100, (4, 2, 10))
    _, Yb, Ydb, Yddb = dmp.rollout(goal=goals, weights=weights)
    for i in range(4):
        _, Y, Yd, Ydd = dmp.rollout(goal=goals[i], weights=weights[i])
        np.testing.assert_allclose(Yb[i], Y, atol=1e-12)
        np.testing.assert_allclose(Yddb[i], Ydd, atol=1e-9)
    # step() continues a rollout
    y, yd = dmp.step(0.0, goals[:, :] * 0 + y0, np.zeros((4, 2)), goal=goals, weights=weights)
    np.testing.assert_allclose(y, Yb[:, 1], atol=1e-12)
    np.testing.assert_allclose(yd, Ydb[:, 1], atol=1e-12)


def test_goal_generalisation_scales_with_amplitude():
    # with amplitude scaling, doubling (g - y0) doubles the displacement
    t = np.linspace(0, 1, 101)
    demo = (np.sin(np.pi * t / 2) + 0.3 * np.sin(3 * np.pi * t))[:, None]
    dmp = DMP(1, n_weights_per_dim=15).fit(demo, t)
    _, Y1, _, _ = dmp.rollout()
    _, Y2, _, _ = dmp.rollout(goal=2 * dmp.goal_ - dmp.y0_)
    np.testing.assert_allclose(Y2 - dmp.y0_, 2 * (Y1 - dmp.y0_), atol=1e-10)


def test_model_file_round_trip(tmp_path):
    t = np.linspace(0, 1, 51)
    demo = np.c_[t ** 2, np.sin(t)]
    dmp = DMP(2, smooth_scaling=True, integrator="rk4", dt=0.02, n_weights_per_dim=7).fit(demo, t)
    path = io.save(dmp, tmp_path / "dmp")
    back = io.load(path)
    assert isinstance(back, DMP) and back.execution_time_ == dmp.execution_time_
    np.testing.assert_array_equal(back.rollout(goal=[1.0, 2.0])[1], dmp.rollout(goal=[1.0, 2.0])[1])


def test_bad_input():
    t = np.linspace(0, 1, 21)
    with pytest.raises(ValueError, match="Y must have shape"):
        DMP(2).fit(t[:, None], t)
    with pytest.raises(ValueError, match="NaN"):
        DMP(1).fit(np.full((10, 1), np.nan))
    with pytest.raises(ValueError, match="strictly increasing"):
        DMP(1).fit(t[:, None], t[::-1])
    with pytest.raises(ValueError, match="amplitude"):
        DMP(1).fit(np.sin(2 * np.pi * t)[:, None], t)
    with pytest.raises(ValueError, match="n_weights_per_dim"):
        DMP(1, n_weights_per_dim=1).fit(t[:, None], t)
    with pytest.raises(ValueError, match="integrator"):
        DMP(1, integrator="leapfrog").fit(t[:, None], t)
    with pytest.raises(ValueError, match="overlap"):
        DMP(1, overlap=1.5).fit(t[:, None], t)
    with pytest.raises(ValueError, match="no weights"):
        DMP(1).rollout()
    dmp = DMP(1).fit(t[:, None], t)
    with pytest.raises(ValueError, match="goal must have shape"):
        dmp.rollout(goal=[1.0, 2.0])
    with pytest.raises(ValueError, match="disagree on the number of episodes"):
        dmp.rollout(goal=np.ones((3, 1)), weights=np.zeros((2, 1, 10)))
    with pytest.raises(ValueError, match="n_steps"):
        dmp.rollout(n_steps=0)


def test_bad_input_of_tracking_and_parameters():
    Y = np.zeros((10, 2))
    with pytest.raises(ValueError, match="kp must be >= 0"):
        TrackingPolicy(Y, Y, kp=-1.0)
    with pytest.raises(ValueError, match="kd must be a scalar"):
        TrackingPolicy(Y[None].repeat(3, 0), Y[None].repeat(3, 0), kd=np.ones((2, 2)))
    with pytest.raises(ValueError, match="Yd must have shape"):
        TrackingPolicy(Y, Y[:-1])
    with pytest.raises(ValueError, match="Y contains NaN"):
        TrackingPolicy(Y * np.nan, Y)
    policy = TrackingPolicy(Y, Y, kp=2.0, kd=1.0)
    with pytest.raises(ValueError, match="t_index"):
        policy(10, np.zeros((1, 4)))
    with pytest.raises(ValueError, match="X must have shape"):
        policy(0, np.zeros((1, 3)))
    dmp = DMP.from_weights(np.zeros((2, 5)), [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(TypeError, match="DMP"):
        DMPTrackingParameters("dmp", 10)
    with pytest.raises(ValueError, match="n_steps"):
        DMPTrackingParameters(dmp, 0)
    with pytest.raises(TypeError, match="feedforward"):
        DMPTrackingParameters(dmp, 10, feedforward="yes")
    params = DMPTrackingParameters(dmp, 10)
    with pytest.raises(ValueError, match="goal must be a scalar or have shape"):
        params.pack(np.zeros((2, 5)), np.ones(3), 1.0, 1.0)
    with pytest.raises(ValueError, match="weights must have shape"):
        params.pack(np.zeros((2, 4)), 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="repeat"):
        params.policy(params.pack(np.zeros((2, 5)), 1.0, 1.0, 1.0), repeat=0)
    with pytest.raises(ValueError, match="execution_time"):
        DMP.from_weights(np.zeros((2, 5)), [0.0, 0.0], [1.0, 1.0], execution_time=-1.0)
    with pytest.raises(ValueError, match="y0 contains NaN"):
        DMP.from_weights(np.zeros((2, 5)), [np.nan, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="t must be finite"):
        dmp.step(np.nan, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="forcing_scale"):
        DMP(1, forcing_scale="goal").fit(np.linspace(0, 1, 10)[:, None])
    with pytest.raises(ValueError, match="no weights"):
        DMP(1).phase(0.5)


def test_estimator_protocol():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    dmp = DMP(n_dims=2, n_weights_per_dim=6, integrator="rk4", regularization=1e-6)
    params = dmp.get_params()
    assert params["n_weights_per_dim"] == 6 and params["integrator"] == "rk4" and params["alpha_x"] is None
    assert not [k for k in vars(dmp) if k not in params]          # __init__ only stores
    for call in (dmp.rollout, lambda: dmp.step(0.0, np.zeros(2), np.zeros(2)), lambda: dmp.phase(0.1),
                 dmp.to_state, lambda: DMPTrackingParameters(dmp, 5)):
        with pytest.raises(NotFittedError):
            call()
    t = np.linspace(0, 1, 101)
    Y = np.column_stack([np.sin(t), t ** 2])
    assert dmp.fit(Y, t) is dmp
    twin = clone(dmp)
    assert twin.get_params() == params and not hasattr(twin, "weights_")
    np.testing.assert_array_equal(twin.fit(Y, t).rollout()[1], dmp.rollout()[1])
    with pytest.raises(ValueError, match="integrator"):
        dmp.set_params(integrator="leapfrog").fit(Y, t)
