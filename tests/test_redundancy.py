"""Learned redundancy resolution on the LWR (robots.redundancy, robots.redundancy_scene,
robots.redundancy_study; issue 18)."""

import numpy as np
import pytest

import robots
from robots import redundancy as red
from robots import redundancy_scene as rs
from robots import redundancy_study as study


@pytest.fixture(scope="module")
def lwr():
    return robots.load("kuka_lwr4")


@pytest.fixture(scope="module")
def scene():
    return rs.default_scene()


@pytest.fixture(scope="module")
def clearance(lwr, scene):
    return rs.Clearance(lwr, scene)


def _points(boxes, n, seed):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(b[0], b[1], (n, 3)) for b in boxes])


def test_elbow_target_lies_on_the_elbow_circle_towards_the_direction(lwr, scene):
    geo = rs.arm_geometry(lwr)
    W = scene.wrist_of(_points(scene.taught, 10, 0), geo)
    E = scene.elbow_target(W, geo)
    np.testing.assert_allclose(np.linalg.norm(E - geo["shoulder"], axis=1), geo["upper_arm"], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(W - E, axis=1), geo["forearm"], atol=1e-9)
    # among the points of the circle, the target is the one farthest along the direction (+y)
    u = (W - geo["shoulder"]) / np.linalg.norm(W - geo["shoulder"], axis=1, keepdims=True)
    a = (geo["upper_arm"] ** 2 - geo["forearm"] ** 2 + np.sum((W - geo["shoulder"]) ** 2, 1)) / (
        2 * np.linalg.norm(W - geo["shoulder"], axis=1))
    c = geo["shoulder"] + a[:, None] * u
    assert np.all((E - c) @ scene.elbow_direction > 0.9 * np.linalg.norm(E - c, axis=1)
                  * np.linalg.norm(scene.elbow_direction - (u @ scene.elbow_direction)[:, None] * u, axis=1))


def test_teacher_posture_realises_pose_and_elbow_and_clears_the_obstacle_dls_does_not(lwr, scene, clearance):
    from robots import ik

    X = _points(scene.heldout, 8, 1)
    Q, err = rs.teacher_posture(lwr, scene, X)
    assert err.max() < 1e-4
    T = lwr.fk(Q)
    np.testing.assert_allclose(T[:, :3, 3], X, atol=1e-4)
    np.testing.assert_allclose(T[:, :3, :3], np.broadcast_to(scene.orientation, (len(X), 3, 3)), atol=1e-3)
    geo = rs.arm_geometry(lwr)
    E = scene.elbow_target(scene.wrist_of(X, geo), geo)
    np.testing.assert_allclose(lwr.fk(Q, rs.ELBOW)[:, :3, 3], E, atol=1e-4)
    assert np.all((Q >= lwr.lower) & (Q <= lwr.upper))
    assert clearance.clearance(Q).min() > 0.03
    Q_dls = ik.solve_batch(lwr, X, q0=lwr.home, orientation=False)
    assert np.mean(clearance.clearance(Q_dls) < 0) >= 0.5  # the default resolution lifts the elbow into the cabinet
    assert isinstance(clearance.clearance(Q[0]), float)


def test_exploration_records_at_the_control_rate_and_follows_the_teacher(lwr, scene):
    ex = red.explore(lwr, scene, duration=1.2, random_state=3)
    n_per = np.bincount(ex.session)
    assert len(n_per) == 3 and np.all(n_per == n_per[0]) and n_per[0] in (400, 401)  # 0.4 s per session at 1 kHz
    assert ex.q.shape == (len(ex.t), 7) and ex.x.shape == (len(ex.t), 3)
    n_per = n_per[0]
    np.testing.assert_allclose(np.diff(ex.t[:n_per]), 1e-3, atol=1e-9)
    assert np.median(ex.elbow_error) < 0.02  # the elbow is held where the teacher wants it
    for k, box in enumerate(scene.taught):  # the flange stays in (or near) the taught box of its session
        x = ex.x_true[ex.session == k]
        assert np.all(x > box[0] - 0.03) and np.all(x < box[1] + 0.03)
    np.testing.assert_allclose(lwr.fk(ex.q_true)[:, :3, 3], ex.x_true, atol=1e-12)
    assert 0 < np.std(ex.q - ex.q_true) < 1e-3  # encoder noise


def test_cartesian_loop_removes_the_open_loop_error_and_keeps_the_posture(lwr, scene):
    t, paths = rs.sample_paths(scene.heldout[0], 1, duration=1.0, dt=0.01, kinds=("line",), random_state=4)
    P = paths[0][1]
    Q_T, _ = rs.teacher_posture(lwr, scene, P)
    bias = np.array([0.0, 0.03, 0.0, -0.03, 0.0, 0.0, 0.0])
    ex = red.execute(lwr, t, P, Q_T + bias)
    assert np.median(ex.err_open) > 0.01  # the biased reference misses the path by centimetres
    assert np.median(ex.err_closed) < 1e-3 and ex.err_closed.max() < 3e-3
    geo = rs.arm_geometry(lwr)
    E = scene.elbow_target(scene.wrist_of(P, geo), geo)
    assert np.max(np.linalg.norm(lwr.fk(ex.q, rs.ELBOW)[:, :3, 3] - E, axis=1)) < 0.03  # the posture stays


def test_dls_baselines_track_and_only_the_explicit_term_avoids_the_cabinet(lwr, scene, clearance):
    t, paths = rs.sample_paths(scene.heldout[1], 1, duration=2.0, dt=0.01, kinds=("circle",), random_state=5)
    P = paths[0][1]
    Q_plain = red.dls_reference(lwr, t, P)
    Q_explicit = red.dls_reference(lwr, t, P, scene=scene)
    for Q in (Q_plain, Q_explicit):
        assert np.max(np.linalg.norm(lwr.fk(Q)[:, :3, 3] - P, axis=1)) < 3e-3
    assert clearance.clearance(Q_plain[::5]).min() < 0
    assert clearance.clearance(Q_explicit[::5]).min() > 0


def test_learned_resolution_generalises_to_the_held_out_region(lwr, scene, clearance):
    # postures of the teacher in the taught boxes only (the exploration is tested above)
    X = _points(scene.taught, 150, 6)
    Q, _ = rs.teacher_posture(lwr, scene, X)
    model = red.make_learner("reservoir", random_state=0).fit(X, Q + 1e-4 * np.random.default_rng(0).standard_normal(Q.shape))
    Xh = _points(scene.heldout, 40, 7)
    Qh = red.learned_reference(lwr, model, Xh)
    err = np.linalg.norm(lwr.fk(Qh)[:, :3, 3] - Xh, axis=1)
    assert np.median(err) < 0.02
    assert clearance.clearance(Qh).min() > 0
    again = red.make_learner("reservoir", random_state=0).fit(X, Q + 1e-4 * np.random.default_rng(0).standard_normal(Q.shape))
    np.testing.assert_array_equal(again.predict(Xh), model.predict(Xh))


def test_study_pipeline_teaching_to_metrics_with_a_spatial_split(lwr, scene):
    settings = study.StudySettings(teach_seconds=6.0, n_heldout=1, n_taught=0, path_seconds=1.0, stride=10)
    ex, models, seconds = study.teach_and_learn(lwr, scene, settings.teach_seconds, settings.stride, names=("reservoir",))
    assert seconds["reservoir"] < 5.0
    t, paths = study.split_paths(scene, ex, settings, random_state=0)
    assert len(paths["heldout"]) == 1 and paths["taught"] == []
    P = paths["heldout"][0][1]
    from scipy.spatial import cKDTree

    assert cKDTree(ex.x_true).query(P)[0].min() >= settings.min_distance  # no teaching sample came near
    results = study.run_paths(lwr, scene, models, t, paths, methods=("reservoir", "dls"))
    summary = study.summarize(results)
    for key in ("collision_free_heldout", "collision_free_taught", "err_closed_mm_median", "err_open_mm_median_heldout"):
        assert key in summary["reservoir"] and key in summary["dls"]
    assert summary["dls"]["collision_free_heldout"] == 0.0
    assert summary["reservoir"]["collision_free_heldout"] == 1.0
    # six seconds of teaching leave centimetres of open-loop error; the Cartesian loop removes most
    # of it (the absolute numbers come from minutes of teaching: benchmarks/redundancy.py)
    assert summary["reservoir"]["err_closed_mm_median"] < 0.3 * summary["reservoir"]["err_open_mm_median_heldout"]
    assert summary["dls"]["err_closed_mm_median"] < 1.0
    assert summary["reservoir"]["collision_free_taught"] is None


def test_bad_input_is_refused_or_saturated(lwr, scene):
    P = np.tile([-0.5, 0.0, 0.3], (5, 1))
    for bad in (np.full((5, 3), np.nan), np.zeros((5, 2)), np.tile([3.0, 0.0, 0.3], (5, 1))):
        with pytest.raises(ValueError, match="x_des"):
            red.check_path(lwr, bad)
    with pytest.raises(ValueError, match="reachable"):
        red.learned_reference(lwr, None, np.tile([0.0, 2.0, 0.3], (3, 1)))
    with pytest.raises(ValueError, match="q_des"):
        red.execute(lwr, np.arange(5) * 0.01, P, np.zeros((4, 7)))
    with pytest.raises(ValueError, match="name"):
        red.make_learner("svm")
    with pytest.raises(ValueError, match="obstacle_size"):
        rs.RedundancyScene([0, 0, 1], [0.1, -1, 0.1], [0, 1, 0], scene.taught, scene.heldout)
    with pytest.raises(ValueError, match="kuka_lwr4"):
        rs.arm_geometry(robots.load("barrett_wam"))

    class Wild:
        def predict(self, X):
            return np.full((len(X), 7), 10.0)

    Q = red.learned_reference(lwr, Wild(), P)  # a documented saturation: clipped to the joint limits
    np.testing.assert_array_equal(Q, np.broadcast_to(lwr.upper, Q.shape))


def test_sample_paths_stay_in_the_box_and_keep_away_from_the_teaching_samples(scene):
    box = scene.heldout[0]
    t, paths = rs.sample_paths(box, 6, duration=1.0, dt=0.01, random_state=8)
    assert [k for k, _ in paths] == ["line", "circle", "random"] * 2 and len(t) == 101
    for kind, P in paths:
        assert P.shape == (101, 3)
        slack = 1e-9 if kind != "circle" else 0.01  # a circle may bulge out of a thin box by its radius' projection
        assert np.all(P >= box[0] - slack) and np.all(P <= box[1] + slack)
        np.testing.assert_allclose(np.linalg.norm(np.diff(P[[0, 1]], axis=0)), 0.0, atol=1e-4)  # starts at rest
    near = np.array([[box[0, 0], 0.5 * (box[0, 1] + box[1, 1]), box[0, 2]]])
    _, far = rs.sample_paths(box, 3, duration=1.0, avoid=near, min_distance=0.05, random_state=9)
    assert all(np.linalg.norm(P - near, axis=1).min() >= 0.05 for _, P in far)
    with pytest.raises(ValueError, match="min_distance"):
        rs.sample_paths(box, 1, avoid=np.array([box.mean(0)]), min_distance=1.0, random_state=0)


def test_relearning_after_the_obstacle_moved_keeps_the_new_constraint(lwr):
    old, new = rs.default_scene(), rs.reconfigured_scene()
    X = _points(new.taught, 100, 10)
    models = {}
    for name, sc in (("stale", old), ("relearned", new)):
        Q, _ = rs.teacher_posture(lwr, sc, X)
        models[name] = red.make_learner("reservoir", random_state=0).fit(X, Q)
    Xh = _points(new.heldout, 40, 11)
    wall = rs.Clearance(lwr, new)
    stale = wall.clearance(red.learned_reference(lwr, models["stale"], Xh))
    relearned = wall.clearance(red.learned_reference(lwr, models["relearned"], Xh))
    assert np.mean(stale < 0) > 0.2  # the old resolution swings the elbow into the new wall
    assert relearned.min() > 0
