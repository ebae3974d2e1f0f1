"""Tests of robots.placing: the WAM plate-then-bucket experiment."""

import numpy as np
import pytest

from robots import placing, placing_scene
from robots.placing_scene import Scene


def test_scene_criteria():
    # the world lives in robots.placing_scene; the protocol module re-exports it
    assert (placing.Scene, placing.bezier_path, placing.teacher_velocity) == (
        Scene, placing_scene.bezier_path, placing_scene.teacher_velocity)
    sc = Scene()
    T = sc.target
    s = np.linspace(0, 1, 200)[:, None]
    side = (1 - s) * (T + [0.0, 0.4, 0.0]) + s * T  # low, from the side: through the wall
    assert sc.reaches_target(side) and not sc.ends_in_bucket(side)
    up = (1 - s) * (T + [0.0, 0.4, 0.3]) + s * (T + [0.0, 0.0, 0.3])
    top = np.vstack([up, (1 - s) * (T + [0.0, 0.0, 0.3]) + s * T])  # over the rim, then down
    assert sc.ends_in_bucket(top)
    short = top[:-60]
    assert not sc.reaches_target(short) and not sc.ends_in_bucket(short)
    assert sc.in_wall_zone(T + [sc.bucket_radius + 0.01, 0.0, 0.05])
    assert not sc.in_wall_zone(T + [sc.bucket_radius - 0.01, 0.0, 0.05])
    assert not sc.in_wall_zone(T + [sc.bucket_radius + 0.01, 0.0, sc.rim_height + sc.clearance + 0.01])


def test_teaching_starts_cover_the_start_box():
    sc = Scene()
    S = sc.teaching_starts(6, random_state=0)
    lo, hi = sc.start_centre - sc.start_halfwidth, sc.start_centre + sc.start_halfwidth
    assert S.shape == (6, 3) and np.all((S >= lo - 1e-12) & (S <= hi + 1e-12))
    corners = {tuple(np.sign(np.round(p[:2] - sc.start_centre[:2], 9))) for p in S[:4]}
    assert corners == {(-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)}


def test_bezier_path():
    a, b, c = np.array([0.4, 0.3, 0.3]), np.array([0.6, 0.0, 0.1]), np.array([0.6, -0.25, 0.1])
    path = placing.bezier_path(a, b, c, 2.0)
    np.testing.assert_allclose(path(0.0), a)
    np.testing.assert_allclose(path(2.0), c)
    np.testing.assert_allclose(path.velocity(0.0), 0.0, atol=1e-12)
    np.testing.assert_allclose(path.velocity(2.0), 0.0, atol=1e-12)
    for t in (0.3, 1.0, 1.7):
        fd = (path(t + 1e-6) - path(t - 1e-6)) / 2e-6
        np.testing.assert_allclose(path.velocity(t), fd, rtol=1e-6, atol=1e-9)


def test_teacher_velocity():
    sc = Scene()
    rng = np.random.default_rng(0)
    X = sc.target + rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.4], (2000, 3))
    v, beta = placing.teacher_velocity(sc, X)
    assert v.shape == X.shape and beta.shape == (2000,)
    assert np.all(np.linalg.norm(v, axis=1) <= sc.teacher_speed + 1e-12)
    assert np.all((beta >= 0) & (beta <= sc.teacher_strength))
    d = sc.horizontal_distance(X)
    assert np.all(beta[d > sc.teach_radius + sc.teach_ramp] == 0)
    assert np.all(beta[d < sc.teach_radius] == sc.teacher_strength)
    # below the rim and outside the opening the teacher lifts the orange
    low = (d > sc.bucket_radius) & (X[:, 2] < sc.target[2] + sc.rim_height)
    assert np.all(v[low, 2] > 0)


@pytest.fixture(scope="module")
def task_experiment():
    return placing.run_experiment(mode="task", n_teach=8, n_test=10, random_state=0)


def test_task_space_experiment(task_experiment):
    r = task_experiment
    n = r["n_test"]
    assert len(r["demos"][0]) == 7 and r["base"].gmm_.n_components == 7
    assert r["base_plate"] == n  # the base DS places on the plate ...
    assert r["base_bucket"] == 0  # ... but sweeps through the bucket's wall
    assert r["corrected_bucket"] >= 0.9 * n  # corrected, from starts not used in teaching
    assert r["plate_again_reached"] == n  # correction off: the plate behaviour is back
    assert r["teach_X"].shape == r["teach_V"].shape and len(r["teach_X"]) > 100
    # the correction is local: far from the teaching data the corrected DS is the base DS
    sc = r["scene"]
    far = sc.target + np.array([[0.0, 0.55, 0.2], [-0.3, 0.5, 0.25], [0.2, 0.6, 0.0]])
    assert np.all(sc.horizontal_distance(far) > sc.teach_radius + sc.teach_ramp + 0.12)
    np.testing.assert_array_equal(r["model"].predict(far, "bucket"), r["model"].predict(far, None))


def test_bad_input():
    with pytest.raises(ValueError, match="mode"):
        placing.run_experiment(mode="real")
    with pytest.raises(ValueError, match="starts"):
        placing.reproduce(None, np.zeros((2, 2)), mode="task")
    with pytest.raises(ValueError, match="duration"):
        placing.bezier_path(np.zeros(3), np.ones(3), np.zeros(3), 0.0)


def test_experiment_settings_are_the_figures_runs():
    import importlib.util
    import inspect

    have_drake = importlib.util.find_spec("pydrake") is not None
    params = set(inspect.signature(placing.run_experiment).parameters)
    for name in ("plate", "bucket"):
        full, quick = placing.experiment_settings(name), placing.experiment_settings(name, quick=True)
        assert set(full) <= params and set(full) == set(quick)
        assert full == {**placing.EXPERIMENTS[name], "mode": "drake" if have_drake else "task"}
        assert quick["n_test"] == placing.QUICK_N_TEST[name] < full["n_test"]
        assert {**quick, "n_test": full["n_test"], "mode": full["mode"]} == full  # only n_test (and mode) differ
        full["n_test"] = 1  # a new dict each time
        assert placing.experiment_settings(name)["n_test"] == placing.EXPERIMENTS[name]["n_test"]
    assert placing.experiment_settings("bucket", quick=True)["mode"] == "task"
    assert placing.experiment_settings("plate", quick=True)["mode"] == ("drake" if have_drake else "task")
    assert placing.EXPERIMENTS["bucket"]["teach"] and not placing.EXPERIMENTS["plate"]["teach"]
    with pytest.raises(ValueError, match="name"):
        placing.experiment_settings("cup")


def test_quick_bucket_run_in_task_space(task_experiment):
    """The quick run of the notebook (experiment_settings("bucket", quick) in task space) is the
    fixture's run with fewer test starts: the same starts, the same trajectories."""
    settings = {**placing.experiment_settings("bucket", quick=True), "mode": "task"}
    r = placing.run_experiment(**settings)
    n = r["n_test"]
    assert n == placing.QUICK_N_TEST["bucket"] < task_experiment["n_test"]
    np.testing.assert_array_equal(r["test_starts"], task_experiment["test_starts"][:n])
    for key in ("base_trajectories", "corrected", "plate_again"):
        for a, b in zip(r[key], task_experiment[key][:n]):
            np.testing.assert_array_equal(a, b)


@pytest.mark.robots
def test_drake_closed_loop_smoke():
    import robots

    sc = Scene()
    robot = robots.load("barrett_wam")
    X, V, starts = placing.plate_demonstrations(sc, n_demos=2, mode="drake", robot=robot, duration=2.0, settle=0.3,
                                                random_state=1)
    assert len(X) == 2 and X[0].shape[1] == 3 and X[0].shape == V[0].shape
    assert np.linalg.norm(X[0][0] - starts[0]) < 0.02 and np.linalg.norm(X[0][-1] - sc.target) < 0.02
    base = placing.fit_base(X, V, n_components=3)
    model = placing.make_model(base, sc.target)
    traj = placing.reproduce(model, starts[:1], None, mode="drake", robot=robot, duration=2.5)[0]
    assert np.linalg.norm(traj[-1] - sc.target) < np.linalg.norm(traj[0] - sc.target) - 0.2


def test_scene_and_entry_points_validate_their_input():
    with pytest.raises(ValueError, match="target"):
        Scene(target=np.array([0.6, np.nan, 0.1]))
    with pytest.raises(ValueError, match="start_halfwidth"):
        Scene(start_halfwidth=np.array([0.05, -0.06, 0.04]))
    with pytest.raises(ValueError, match="bucket_radius"):
        Scene(bucket_radius=0.0)
    with pytest.raises(ValueError, match="teacher_strength"):
        Scene(teacher_strength=1.5)
    sc = Scene()
    with pytest.raises(TypeError, match="n"):
        sc.starts(2.5)
    with pytest.raises(TypeError, match="n"):
        sc.teaching_starts(True)
    with pytest.raises(ValueError, match="n"):
        sc.starts(10**12)
    with pytest.raises(ValueError, match="X"):
        sc.horizontal_distance(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="X"):
        sc.in_wall_zone([np.inf, 0.0, 0.0])
    with pytest.raises(ValueError, match="traj"):
        sc.ends_in_bucket(np.zeros((0, 3)))
    with pytest.raises(TypeError, match="scene"):
        placing.teacher_velocity("scene", np.zeros((1, 3)))
    with pytest.raises(ValueError, match="X"):
        placing.teacher_velocity(sc, np.zeros((2, 4)))
    with pytest.raises(TypeError, match="n_demos"):
        placing.plate_demonstrations(sc, n_demos=2.0, mode="task")
    with pytest.raises(ValueError, match="record_period"):
        placing.plate_demonstrations(sc, n_demos=1, mode="task", record_period=1e-12)
    with pytest.raises(TypeError, match="scene"):
        placing.plate_demonstrations(None, mode="task")
    with pytest.raises(TypeError, match="n_components"):
        placing.fit_base(np.zeros((10, 3)), np.zeros((10, 3)), n_components="7")
    with pytest.raises(TypeError, match="base"):
        placing.make_model(3.0)
    with pytest.raises(ValueError, match="target"):
        placing.make_model(lambda X: -X, target=np.zeros(2))
    with pytest.raises(TypeError, match="n_test"):
        placing.run_experiment(mode="task", n_test=None)
    with pytest.raises(TypeError, match="teach"):
        placing.run_experiment(mode="task", teach="yes")
    with pytest.raises(ValueError, match="duration"):
        placing.run_experiment(mode="task", duration=float("inf"))
    with pytest.raises(ValueError, match="name"):
        placing.experiment_settings(["plate"])
    with pytest.raises(TypeError, match="quick"):
        placing.experiment_settings("plate", quick=1)


def test_failed_teaching_or_reproduction_changes_nothing(task_experiment):
    """Arguments are checked before the first episode: a refused call trains no correction."""
    model = placing.make_model(task_experiment["base"], target=task_experiment["scene"].target)
    sc = task_experiment["scene"]
    starts = sc.starts(2, random_state=1)
    before = model.predict(starts, None)
    for call, match, exc in (
            (lambda: placing.teach_bucket(model, sc, starts, mode="task", duration=-1.0), "duration", ValueError),
            (lambda: placing.teach_bucket(model, sc, starts, mode="task", context=3), "context", TypeError),
            (lambda: placing.teach_bucket(model, "scene", starts, mode="task"), "scene", TypeError),
            (lambda: placing.teach_bucket(model, sc, starts, mode="task", control_period=0.0), "control_period", ValueError),
            (lambda: placing.teach_bucket(model, sc, np.vstack([starts, [np.nan] * 3]), mode="task"), "starts", ValueError),
            (lambda: placing.reproduce(model, starts, context=["bucket"], mode="task"), "context", TypeError),
            (lambda: placing.reproduce("model", starts, mode="task"), "model", TypeError),
            (lambda: placing.reproduce(model, starts, mode="task", duration=1e300), "control_period", ValueError)):
        with pytest.raises(exc, match=match):
            call()
        assert list(model.corrections) == []
    np.testing.assert_array_equal(model.predict(starts, None), before)
