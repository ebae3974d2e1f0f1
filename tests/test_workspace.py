"""robots.workspace: pose features, babbling, the reachable and graspable mixtures."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from probmp import io
from robots.workspace import (CHAINS, GRASP_OBJECTS, ORIENTATION_SCALE, WRIST_JOINTS, GraspableSpace, ReachableSpace, babble,
                              bic_scores, check_poses, features_to_poses, grasp_demonstrations, in_grasp_region,
                              outside_poses, poses_to_features, reference_distances, wrist_offset,
                              wrist_points)


@pytest.fixture(scope="module")
def icub_space():
    return ReachableSpace("icub", "right_arm", n_components=10, n_samples=6000, random_state=0).fit()


def _random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    from probmp.rotations import quat_to_matrix

    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = quat_to_matrix(q)
    T[:, :3, 3] = rng.standard_normal((n, 3))
    return T, q


def test_features_round_trip_and_sign_free():
    T, q = _random_poses(50)
    np.testing.assert_allclose(features_to_poses(poses_to_features(T)), T, atol=1e-12)
    # q and -q are one rotation: one feature vector (a raw quaternion would give two)
    from probmp.rotations import quat_to_matrix

    np.testing.assert_allclose(quat_to_matrix(-q), quat_to_matrix(q), atol=1e-15)


def test_check_poses_refuses_bad_input():
    T, _ = _random_poses(3)
    with pytest.raises(ValueError, match="poses"):
        check_poses(T[:, :3])
    bad = T.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="poses"):
        check_poses(bad)
    scaled = T.copy()
    scaled[:, :3, :3] *= 1.1
    with pytest.raises(ValueError, match="orthonormal"):
        check_poses(scaled)


def test_babble_keeps_other_joints_at_home():
    from robots.plant import load

    rob = load("icub")
    Q, X = babble(rob, "right_arm", 200, random_state=0)
    moved = [rob.joint_names.index(j) for j in ("r_shoulder_pitch", "r_wrist_yaw")]
    still = [rob.joint_names.index(j) for j in ("torso_pitch", "l_elbow")]
    assert np.all(Q[:, still] == rob.home[still])
    assert np.all((Q[:, moved] >= rob.lower[moved]) & (Q[:, moved] <= rob.upper[moved]))
    assert Q[:, moved].std(0).min() > 0.1
    np.testing.assert_allclose(X, rob.fk(Q))
    with pytest.raises(ValueError, match="chain"):
        babble(rob, "left_leg", 10)


def test_reachable_space_separates_reached_from_outside(icub_space):
    _, X = babble("icub", "right_arm", 40000, random_state=11)
    held = X[:3000]
    keep = icub_space.contains(held).mean()
    assert 0.97 <= keep <= 1.0  # calibrated to keep 99% of reachable poses
    out = outside_poses(X[:, :3, 3], 1000, random_state=1)
    assert icub_space.contains(out).mean() < 0.15
    assert icub_space.log_likelihood(held).mean() > icub_space.log_likelihood(out).mean() + 20


@pytest.mark.parametrize("robot,chain", [("icub", "right_arm"), ("kuka_lwr4", "arm")])
def test_wrist_centre_does_not_move_with_the_wrist_joints(robot, chain):
    from robots.plant import load

    rob = load(robot)
    c = wrist_offset(robot, chain)
    assert 0.02 < np.linalg.norm(c) < 0.2  # a point of the forearm behind the hand frame
    idx = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)]]
    wrist = idx[-WRIST_JOINTS[(robot, chain)]:]
    rng = np.random.default_rng(5)
    Q = np.tile(rob.home, (30, 1))
    Q[:, idx] = rng.uniform(rob.lower[idx], rob.upper[idx])
    Q[:, wrist] = rng.uniform(rob.lower[wrist], rob.upper[wrist], (30, len(wrist)))
    X = rob.fk(Q)
    W = wrist_points(X, c)
    assert np.abs(W - W[0]).max() < 1e-4  # the hand moves, its wrist centre does not
    assert np.ptp(X[:, :3, 3], axis=0).max() > 0.02
    with pytest.raises(ValueError, match="chain"):
        wrist_offset(robot, "tail")


def test_contains_needs_both_the_pose_and_the_wrist_centre_density(icub_space):
    _, X = babble("icub", "right_arm", 3000, random_state=13)
    out = outside_poses(X[:, :3, 3], 500, random_state=2)
    P = np.concatenate([X[:500], out])
    both = (icub_space.log_likelihood(P) >= icub_space.threshold_) & \
        (icub_space.wrist_log_likelihood(P) >= icub_space.wrist_threshold_)
    np.testing.assert_array_equal(icub_space.contains(P), both)
    # calibrated on held-out babbling: each threshold keeps ~99% of reached wrist centres / poses
    assert (icub_space.wrist_log_likelihood(X) >= icub_space.wrist_threshold_).mean() > 0.97
    assert icub_space.wrist_gmm_.n_features_in_ == 3 and icub_space.wrist_gmm_.n_components == 20


def test_orientation_given_position_is_the_gmr_of_reached_poses(icub_space):
    _, X = babble("icub", "right_arm", 20000, random_state=12)
    p = X[:, :3, 3]
    target = p[0]
    near = np.linalg.norm(p - target, axis=1) < 0.03
    cond = icub_space.orientation_given_position(target)
    assert cond.n_features_in_ == 6
    # reached orientations near that position are likelier under the conditional than random ones
    Zn = poses_to_features(X[near])[:, 3:]
    Tr, _ = _random_poses(500, seed=3)
    Zr = poses_to_features(Tr)[:, 3:]
    assert cond.log_likelihood(Zn).mean() > cond.log_likelihood(Zr).mean() + 2
    R = icub_space.mean_orientation(target[None])
    np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="position"):
        icub_space.orientation_given_position([0.0, 0.0])


def test_bic_prefers_the_true_number_of_clusters():
    rng = np.random.default_rng(0)
    Z = np.vstack([rng.normal(c, 0.1, size=(300, 3)) for c in (0.0, 3.0, 6.0)])
    scores = bic_scores(Z, [1, 3, 8], random_state=0)
    assert min(scores, key=scores.get) == 3


@pytest.mark.parametrize("obj", GRASP_OBJECTS)
def test_graspable_space_per_object(obj):
    gs = GraspableSpace(obj, n_demos=1500, random_state=0).fit()
    demos = grasp_demonstrations(obj, 400, random_state=9)
    assert in_grasp_region(obj, demos, tol_rot=np.deg2rad(30)).mean() > 0.9
    assert gs.contains(demos).mean() > 0.95
    # hand poses 10 cm off the region are not graspable
    off = demos.copy()
    off[:, :3, 3] += np.array([0.0, 0.1, 0.1]) if obj != "ball" else off[:, :3, 3] * 2.0
    assert gs.contains(off).mean() < 0.1
    assert not in_grasp_region(obj, off).any()


def test_not_fitted_and_bad_parameters():
    with pytest.raises(NotFittedError):
        ReachableSpace().log_likelihood(np.eye(4))
    with pytest.raises(ValueError, match="chain"):
        ReachableSpace("icub", "tail").fit()
    with pytest.raises(ValueError, match="obj"):
        GraspableSpace("anvil").fit()
    with pytest.raises(ValueError, match="keep"):
        GraspableSpace("ball", keep=1.5).fit()


def test_model_files_round_trip(icub_space, tmp_path):
    _, X = babble("icub", "right_arm", 100, random_state=2)
    loaded = io.load(io.save(icub_space, tmp_path / "reach"))
    np.testing.assert_array_equal(loaded.log_likelihood(X), icub_space.log_likelihood(X))
    assert loaded.threshold_ == icub_space.threshold_ and loaded.frame_ == icub_space.frame_
    np.testing.assert_array_equal(loaded.wrist_log_likelihood(X), icub_space.wrist_log_likelihood(X))
    assert loaded.wrist_threshold_ == icub_space.wrist_threshold_
    np.testing.assert_array_equal(loaded.wrist_offset_, icub_space.wrist_offset_)
    gs = GraspableSpace("hammer", n_demos=500, random_state=0).fit()
    g2 = io.load(io.save(gs, tmp_path / "grasp"))
    D = grasp_demonstrations("hammer", 20, random_state=1)
    np.testing.assert_array_equal(g2.log_likelihood(D), gs.log_likelihood(D))


def test_the_split_modules_and_files_of_the_old_module_name(icub_space, tmp_path):
    """robots.workspace re-exports the three modules; a file naming robots.workspace.* still loads."""
    import hashlib
    import json

    import robots.graspable_space as gsm
    import robots.pose_features as pf
    import robots.reachable_space as rsm
    import robots.workspace as ws

    assert ws.ReachableSpace is rsm.ReachableSpace and ws.GraspableSpace is gsm.GraspableSpace
    assert ws.poses_to_features is pf.poses_to_features and ws.grasp_demonstrations is gsm.grasp_demonstrations
    assert set(ws.__all__) >= set(rsm.__all__) | set(gsm.__all__) | set(pf.__all__)
    R = pf.random_rotations(200, random_state=0)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.tile(np.eye(3), (200, 1, 1)), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0) and abs(R[:, 2, 2].mean()) < 0.1  # no preferred axis
    # a model file of the layout before the split (class named robots.workspace.ReachableSpace)
    path = io.save(icub_space, tmp_path / "rs")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(arrays.pop("__header__").tobytes().decode())
    header.pop("sha256")
    assert header["model"]["class"] == "robots.reachable_space.ReachableSpace"
    header["model"]["class"] = "robots.workspace.ReachableSpace"
    sha = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
    for k in sorted(arrays):
        sha.update(k.encode())
        sha.update(np.ascontiguousarray(arrays[k]).tobytes())
    header["sha256"] = sha.hexdigest()
    old = tmp_path / "old.npz"
    np.savez(old, __header__=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    loaded = io.load(old)
    P = babble("icub", "right_arm", 20, random_state=1)[1]
    assert type(loaded) is ReachableSpace
    np.testing.assert_array_equal(loaded.log_likelihood(P), icub_space.log_likelihood(P))


@pytest.fixture(scope="module")
def icub_reference():
    return ReachableSpace("icub", "right_arm", n_components=10, n_samples=10000, n_reference=30000, reference_keep=0.9,
                          random_state=0).fit()


def test_reference_grid_search_agrees_with_the_kd_tree(icub_reference):
    """robots._reachable_space_kernels against reference_distances (scipy's k-d tree), near and far from the babbling."""
    rs = icub_reference
    _, X = babble("icub", "right_arm", 400, random_state=21)
    rng = np.random.default_rng(0)
    X[:200, :3, 3] += rng.normal(0.0, 0.03, (200, 3))  # positions moved off the babbling
    X[200:300, :3, :3] = X[200:300, :3, :3] @ features_to_poses(
        np.concatenate([np.zeros((100, 3)), rng.normal(size=(100, 6))], 1))[:, :3, :3]  # orientations turned
    d_grid = rs.reference_distance(X)
    d_tree = reference_distances(poses_to_features(X), rs.reference_, rs.reference_radius_, rs.wrist_offset_)
    np.testing.assert_array_equal(np.isfinite(d_grid), np.isfinite(d_tree))
    f = np.isfinite(d_tree)
    assert 0.2 < f.mean() < 0.9  # both outcomes occur
    np.testing.assert_allclose(d_grid[f], d_tree[f], atol=1e-6)  # float32 reference
    # the radius keeps reference_keep of held-out babbled poses, and fresh ones likewise
    assert np.isfinite(rs.reference_distance(babble("icub", "right_arm", 2000, random_state=22)[1])).mean() == \
        pytest.approx(0.9, abs=0.03)
    # contains adds the check to the two mixture thresholds
    both = (rs.log_likelihood(X) >= rs.threshold_) & (rs.wrist_log_likelihood(X) >= rs.wrist_threshold_)
    np.testing.assert_array_equal(rs.contains(X), both & np.isfinite(d_grid))


def test_reference_model_file_and_refit(icub_reference, tmp_path):
    rs = icub_reference
    io.save(rs, tmp_path / "r.npz")
    back = io.load(tmp_path / "r.npz")
    _, X = babble("icub", "right_arm", 50, random_state=23)
    np.testing.assert_array_equal(back.reference_distance(X), rs.reference_distance(X))
    assert back.reference_radius_ == rs.reference_radius_
    again = ReachableSpace("icub", "right_arm", n_components=10, n_samples=10000, n_reference=30000,
                           reference_keep=0.9, random_state=0).fit()
    np.testing.assert_array_equal(again.reference_, rs.reference_)  # same random_state, same reference
    again.set_params(n_reference=0).fit()
    assert not hasattr(again, "reference_")
    # a file written before the reference compared wrist centres (hand positions stored) loads in the new metric
    params, arrays = rs.to_state()
    params = dict(params)
    del params["reference_point"]
    W = rs.reference_.astype(float)
    ex, ey = W[:, 3:6] / ORIENTATION_SCALE, W[:, 6:9] / ORIENTATION_SCALE
    c = rs.wrist_offset_
    hand = W.copy()
    hand[:, :3] -= c[0] * ex + c[1] * ey + c[2] * np.cross(ex, ey)  # the same poses, hand positions
    arrays = dict(arrays, reference=hand.astype(np.float32))
    old = ReachableSpace.from_state(params, arrays)
    np.testing.assert_allclose(old.reference_distance(X), rs.reference_distance(X), atol=1e-5)
    with pytest.raises(ValueError, match="reference_point"):
        ReachableSpace.from_state(dict(params, reference_point="elbow"), arrays)
    np.testing.assert_array_equal(again.contains(X), (again.log_likelihood(X) >= again.threshold_)
                                  & (again.wrist_log_likelihood(X) >= again.wrist_threshold_))


def _wrist_rotations(axes, angles):
    """exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃]) per row of angles (n, 3), by Rodrigues."""
    out = np.tile(np.eye(3), (len(angles), 1, 1))
    for a, th in zip(axes, angles.T):
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        R = np.eye(3) + np.sin(th)[:, None, None] * K + (1.0 - np.cos(th))[:, None, None] * (K @ K)
        out = out @ R
    return out


@pytest.mark.parametrize("robot, chain", [("icub", "right_arm_torso"), ("kuka_lwr4", "arm")])
def test_wrist_violations_closed_form(robot, chain):
    """The wrist axes give the hand orientation's product of exponentials; the closed-form wrist angles
    find every rotation the wrist makes inside its limits (violation 0), none outside them by more than the
    angles' own violation, and the compiled kernel gives the same numbers."""
    from robots import _reachable_space_kernels as kern
    from robots.plant import load
    from robots.reachable_space import _perpendicular, wrist_axes, wrist_violations

    rob = load(robot)
    names = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)]]
    wrist = names[-3:]
    A = wrist_axes(robot, chain)
    rng = np.random.default_rng(0)
    Q = np.tile(rob.home, (50, 1))
    Q[:, names] = rng.uniform(rob.lower[names], rob.upper[names], (50, len(names)))
    Q0 = Q.copy()
    Q0[:, wrist] = 0.0
    R, R0 = rob.fk(Q)[:, :3, :3], rob.fk(Q0)[:, :3, :3]
    np.testing.assert_allclose(R, R0 @ _wrist_rotations(A, Q[:, wrist]), atol=1e-9)
    lo, hi = rob.lower[wrist], rob.upper[wrist]
    th = rng.uniform(lo - 0.6, hi + 0.6, (3000, 3))
    W = _wrist_rotations(A, th)
    v = wrist_violations(W, A, lo, hi)
    inside = ((th >= lo) & (th <= hi)).all(1)
    assert inside.sum() > 100 and (~inside).sum() > 100
    assert np.abs(v[inside]).max() < 1e-9
    assert (v[~inside] <= np.maximum(lo - th, th - hi).clip(0.0).max(1)[~inside] + 1e-9).all()
    if robot == "icub":  # its wrist's limits are narrow: an angle outside them leaves no other solution inside
        assert (v[~inside] > 0).all()
    perp = _perpendicular(A[2])
    np.testing.assert_allclose([kern.wrist_violation(w, A, perp, lo, hi) for w in W], v, atol=1e-12)
    # the solution's angles (wrist_angles, return_angles): they make W, inside the limits where v is 0
    v2, ang = wrist_violations(W, A, lo, hi, return_angles=True)
    np.testing.assert_array_equal(v2, v)
    ok = v == 0.0
    np.testing.assert_allclose(_wrist_rotations(A, ang[ok]), W[ok], atol=1e-9)
    assert ((ang[ok] >= lo - 1e-12) & (ang[ok] <= hi + 1e-12)).all()
    theta = np.empty(3)
    for w, a, vi in zip(W[:300], ang[:300], v[:300]):
        assert kern.wrist_angles(w, A, perp, lo, hi, theta) == pytest.approx(vi, abs=1e-12)
        if np.isfinite(vi):
            np.testing.assert_allclose(theta, a, atol=1e-9)


@pytest.fixture(scope="module")
def icub_wrist_reference():
    return ReachableSpace("icub", "right_arm_torso", n_components=10, n_samples=8000, n_reference=200000,
                          reference_keep=0.9, reference_kind="wrist", random_state=0).fit()


def _reference_queries():
    """300 babbled iCub poses (arm and torso): the first 100 moved by about 1 cm, the next 100 turned at
    random, the last 100 as babbled (the queries of the wrist-limit reference tests)."""
    _, X = babble("icub", "right_arm_torso", 300, random_state=21)
    rng = np.random.default_rng(0)
    X[:100, :3, 3] += rng.normal(0.0, 0.01, (100, 3))
    X[100:200, :3, :3] = X[100:200, :3, :3] @ features_to_poses(
        np.concatenate([np.zeros((100, 3)), rng.normal(size=(100, 6))], 1))[:, :3, :3]
    return X


def _grid_agrees_with_the_kd_tree(rs, *axial):
    """The compiled grid search of a wrist-limit reference against wrist_reference_distances (a k-d tree,
    ``axial``: its tolerance, first axis and limits) on :func:`_reference_queries`, and its radius keeping
    reference_keep (0.9) of fresh babbled poses; returns the grid's distances (300,)."""
    from robots.reachable_space import wrist_reference_distances

    X = _reference_queries()
    d_grid = rs.reference_distance(X)
    d_tree = wrist_reference_distances(poses_to_features(X), rs.reference_, rs.reference_radius_, rs.wrist_axes_,
                                       *rs.wrist_limits_, rs.wrist_offset_, *axial)
    np.testing.assert_array_equal(np.isfinite(d_grid), np.isfinite(d_tree))
    f = np.isfinite(d_tree)
    assert 0.2 < f.mean() < 0.9
    np.testing.assert_allclose(d_grid[f], d_tree[f], atol=1e-9)
    assert np.isfinite(rs.reference_distance(babble("icub", "right_arm_torso", 2000, random_state=22)[1])).mean() == \
        pytest.approx(0.9, abs=0.03)
    return d_grid


def test_wrist_reference_grid_agrees_with_the_kd_tree(icub_wrist_reference):
    """The wrist-limit reference: the compiled grid search against wrist_reference_distances (a k-d
    tree), near and far from the babbling and with orientations turned; the radius keeps reference_keep
    of fresh babbled poses."""
    rs = icub_wrist_reference
    assert rs.reference_.shape == (200000, 12) and 0 < rs.reference_radius_ < 0.05
    d_grid = _grid_agrees_with_the_kd_tree(rs)
    assert np.isfinite(d_grid[100:200]).mean() < 0.3  # turned orientations: mostly beyond the wrist's limits


def test_wrist_reference_model_file(icub_wrist_reference, tmp_path):
    rs = icub_wrist_reference
    io.save(rs, tmp_path / "w.npz")
    back = io.load(tmp_path / "w.npz")
    _, X = babble("icub", "right_arm_torso", 50, random_state=23)
    np.testing.assert_array_equal(back.reference_distance(X), rs.reference_distance(X))
    assert back.reference_kind == "wrist" and back.reference_radius_ == rs.reference_radius_
    with pytest.raises(ValueError, match="reference_kind"):
        ReachableSpace("icub", "right_arm", n_components=2, n_samples=200, n_reference=100, reference_kind="elbow").fit()


@pytest.mark.parametrize("robot, chain", [("icub", "right_arm_torso"), ("kuka_lwr4", "arm")])
def test_first_axis_turns_the_whole_arm(robot, chain):
    """Turning the chain's first joint by φ moves every hand pose by the rotation about first_axis by φ,
    whatever the other joints; axial_rows of a posture then differ only in the azimuth, by φ."""
    from robots.plant import load
    from robots.reachable_space import CHAINS, axial_rows, first_axis, wrist_offset, wrist_points

    rob = load(robot)
    (p0, a, e1, e2), (lo, hi) = first_axis(robot, chain)
    assert abs(a @ e1) < 1e-12 and np.allclose(np.cross(a, e1), e2)
    j = rob.joint_names.index(CHAINS[(robot, chain)][0])
    assert (lo, hi) == (rob.lower[j], rob.upper[j])
    Q, X = babble(robot, chain, 50, random_state=31)
    phi = np.random.default_rng(1).uniform(-0.5, 0.5, 50)
    Q2 = Q.copy()
    Q2[:, j] += phi
    X2 = rob.fk(Q2)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    for x, x2, f in zip(X, X2, phi):
        G = np.eye(3) + np.sin(f) * K + (1 - np.cos(f)) * K @ K
        np.testing.assert_allclose(x2[:3, :3], G @ x[:3, :3], atol=1e-12)
        np.testing.assert_allclose(x2[:3, 3], p0 + G @ (x[:3, 3] - p0), atol=1e-12)
    c = wrist_offset(robot, chain)
    A, A2 = (axial_rows(np.concatenate([wrist_points(P, c), P[:, :3, 0], P[:, :3, 1]], 1), first_axis(robot, chain)[0])
             for P in (X, X2))
    np.testing.assert_allclose(A2[:, :9], A[:, :9], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (A2[:, 9] - A[:, 9] - phi))), 0.0, atol=1e-9)


@pytest.fixture(scope="module")
def icub_axial_reference():
    return ReachableSpace("icub", "right_arm_torso", n_components=10, n_samples=8000, n_reference=200000,
                          reference_keep=0.9, reference_kind="axial", random_state=0).fit()


def test_axial_reference_grid_agrees_with_the_kd_tree(icub_axial_reference, icub_wrist_reference, tmp_path):
    """The axial wrist-limit reference (postures at the first joint's zero, turned about its axis): the
    compiled grid search and axial_queries against wrist_reference_distances and axial_rows (numpy); a
    smaller radius than the wrist-limit reference's with as many postures; the model file keeps it."""
    from robots import _reachable_space_kernels as kern
    from robots.reachable_space import axial_rows, wrist_reference_distances

    rs = icub_axial_reference
    assert rs.reference_.shape == (200000, 13) and 0 < rs.reference_radius_ < 0.05
    U = np.random.default_rng(2).normal(size=(100, 9))
    np.testing.assert_allclose(kern.axial_queries(U, rs.first_axis_), axial_rows(U, rs.first_axis_), atol=1e-12)
    X, d_grid = _reference_queries(), _grid_agrees_with_the_kd_tree(rs, 0.0, rs.first_axis_, rs.first_limits_)
    assert rs.reference_radius_ < 0.7 * icub_wrist_reference.reference_radius_
    io.save(rs, tmp_path / "a.npz")
    back = io.load(tmp_path / "a.npz")
    np.testing.assert_array_equal(back.reference_distance(X), d_grid)
    assert back.reference_kind == "axial"
    with pytest.raises(ValueError, match="13 with frame"):
        wrist_reference_distances(poses_to_features(X), rs.reference_, 0.01, rs.wrist_axes_, *rs.wrist_limits_,
                                  rs.wrist_offset_)


@pytest.mark.parametrize("robot, chain, tol", [("icub", "right_arm_torso", 0.0), ("icub", "right_arm_torso", 0.05),
                                               ("kuka_lwr4", "arm", 0.0)])
def test_wrist_cone_holds_every_rotation_inside_the_limits(robot, chain, tol):
    """wrist_cone: every wrist rotation with angles inside the limits (± tol) satisfies both cones, and on the
    iCub's narrow wrist the cones reject most random rotations (they prune the reference search)."""
    from robots.plant import load
    from robots.reachable_space import wrist_axes, wrist_cone

    rob = load(robot)
    wrist = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)][-3:]]
    A, lo, hi = wrist_axes(robot, chain), rob.lower[wrist], rob.upper[wrist]
    cone = wrist_cone(A, lo, hi, tol)
    th = np.random.default_rng(0).uniform(lo - tol, hi + tol, (20000, 3))
    th[:8] = np.array(np.meshgrid(*zip(lo - tol, hi + tol))).reshape(3, -1).T  # the corners
    W = _wrist_rotations(A, th)
    assert ((W @ A[2]) @ cone[:3] >= cone[3] - 1e-12).all()
    assert ((np.swapaxes(W, 1, 2) @ A[0]) @ cone[4:7] >= cone[7] - 1e-12).all()
    if robot == "icub":
        from robots.pose_features import random_rotations

        R = random_rotations(20000, np.random.default_rng(1))
        passed = ((R @ A[2]) @ cone[:3] >= cone[3]) & ((np.swapaxes(R, 1, 2) @ A[0]) @ cone[4:7] >= cone[7])
        assert passed.mean() < 0.3


def test_wrist_cone_leaves_the_reference_search_unchanged(icub_axial_reference):
    """The compiled search with the cones (the reference grid's) and without them (cosines −2) gives the same
    distances, on poses near the babbling and with random orientations."""
    from robots import _reachable_space_kernels as kern
    from robots.pose_features import random_rotations
    from robots.reachable_space import _scaled

    rs = icub_axial_reference
    g = rs.reference_grid
    _, X = babble("icub", "right_arm_torso", 400, random_state=23)
    X[200:, :3, :3] = random_rotations(200, np.random.default_rng(4))
    Z = rs.features(X)
    U = _scaled(Z, rs.wrist_offset_)
    U[:, 3:] = Z[:, 3:]
    Q = kern.axial_queries(U, g[14])
    off = np.array([1.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, -2.0])
    a, b = (kern.nearest_wrist_within(Q, *g[2:13], cone, g[15][0], g[15][1]) for cone in (g[13], off))
    np.testing.assert_array_equal(a, b)
    assert 0.1 < np.isfinite(a).mean() < 0.9
    np.testing.assert_array_equal(a, rs.reference_distance(X))


@pytest.fixture(scope="module")
def lwr_wrist_reference():
    return ReachableSpace("kuka_lwr4", "arm", n_components=10, n_samples=8000, n_reference=100000,
                          reference_keep=0.9, reference_kind="wrist", random_state=0).fit()


@pytest.mark.parametrize("which", ["icub_wrist_reference", "icub_axial_reference", "lwr_wrist_reference"])
def test_witness_postures_reach_the_pose(which, request, tmp_path):
    """ReachableSpace.postures: the first counted posture as a configuration. Where the reference check
    passes, its forward kinematics has the pose's orientation (the closed-form wrist) and its wrist centre
    within the radius (no nearer than the check's distance), inside the joint limits, the other joints at home; NaN
    where the check fails; the compiled kernel and the numpy reference (a k-d tree) agree; the model file
    keeps the joint angles."""
    from robots.plant import load

    rs = request.getfixturevalue(which)
    rob = load(rs.robot)
    X = _reference_queries() if rs.robot == "icub" else babble(rs.robot, rs.chain, 200, random_state=21)[1]
    if rs.robot != "icub":
        X[:100, :3, 3] += np.random.default_rng(0).normal(0.0, 0.01, (100, 3))
    d = rs.reference_distance(X)
    Q, Q_ref = rs.postures(X), rs.postures(X, compiled=False)
    ok = np.isfinite(d)
    assert 0.2 < ok.mean() < 1.0
    np.testing.assert_array_equal(np.isfinite(Q).all(1), ok)
    assert np.isnan(Q[~ok]).all()
    np.testing.assert_allclose(Q[ok], Q_ref[ok], atol=1e-9)
    assert ((Q[ok] >= rob.lower) & (Q[ok] <= rob.upper)).all()
    chain = [rob.joint_names.index(j) for j in CHAINS[(rs.robot, rs.chain)]]
    others = np.setdiff1d(np.arange(rob.n_q), chain)
    np.testing.assert_array_equal(Q[ok][:, others], np.broadcast_to(rob.home[others], (ok.sum(), others.size)))
    F = rob.fk(Q[ok])
    R = np.einsum("nji,njk->nik", F[:, :3, :3], X[ok, :3, :3])
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    assert angle.max() < 1e-5  # float32 storage of the postures
    dw = np.linalg.norm(wrist_points(F, rs.wrist_offset_) - wrist_points(X[ok], rs.wrist_offset_), axis=1)
    assert (dw >= d[ok] - 1e-5).all() and dw.max() <= rs.reference_radius_ + 1e-5  # a counted posture, not the nearest
    np.testing.assert_array_equal(rs.postures(X[0]), Q[:1])
    from robots import _reachable_space_kernels as kern

    U = poses_to_features(X)  # the witness rows of the grid search: one row gives the batch's configuration
    U[:, :3] = wrist_points(X, rs.wrist_offset_)
    if rs.reference_kind == "axial":
        U = kern.axial_queries(U, rs.first_axis_)
    kind, _, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone, frame, alim = rs.reference_grid
    W = kern.first_wrist_witness(U, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone, alim[0], alim[1])
    for i in (int(np.flatnonzero(ok)[0]), int(np.flatnonzero(~ok)[0])):
        np.testing.assert_array_equal(rs.witness_configurations(W[i]), Q[i])
    io.save(rs, tmp_path / "r.npz")
    back = io.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.postures(X), Q)
    back.reference_joints_ = None  # a model file before the joint angles: no witness
    assert back.witness_configurations(W[0]).shape == (rob.n_q,) and np.isnan(back.postures(X)).all()
