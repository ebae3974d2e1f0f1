"""robots.catch_planner: the IK-free catch search, its input checks, model files, the IK baseline."""

import numpy as np
import pytest

from probmp import io
from probmp.rotations import quat_to_matrix
from robots.catch_planner import CatchPlanner
from robots.ik_catch_search import IKCatchSearch
from robots.throws import throws_toward
from robots.workspace import GraspableSpace, ReachableSpace, babble, grasp_demonstrations


@pytest.fixture(scope="module")
def planner():
    rs = ReachableSpace("icub", "right_arm_torso", n_components=22, n_samples=8000, keep=0.9, random_state=0).fit()
    gs = GraspableSpace("hammer", n_demos=1500, keep=0.95, random_state=0).fit()
    return CatchPlanner(rs, gs)


@pytest.fixture(scope="module")
def workspace_box():
    _, X = babble("icub", "right_arm_torso", 20000, random_state=4)
    P = X[:, :3, 3]
    return P.min(0), P.max(0)


def _object_at_best_grasp(planner, seed=0):
    """An object trajectory whose pose at t = 0.5 puts a demonstrated grasp at a reached pose."""
    _, X = babble("icub", "right_arm_torso", 500, random_state=seed)
    hand = X[np.argmax(planner.reachable.log_likelihood(X))]
    G = grasp_demonstrations("hammer", 1, random_state=seed)[0]
    obj = hand @ np.linalg.inv(G)  # object pose that puts the hand at `hand`
    t = np.linspace(0.35, 0.9, 50)
    poses = np.tile(obj, (50, 1, 1))
    poses[:, :3, 3] += np.outer(t - 0.5, [-4.0, 0.0, 0.5])  # passing by along x
    return t, poses, hand


def test_plan_finds_the_pose_where_the_object_passes_through_the_workspace(planner):
    t, poses, hand = _object_at_best_grasp(planner)
    plan = planner.plan(t, poses, now=0.3, time_to_reach=0.05)
    assert plan.catchable
    assert abs(plan.time - 0.5) < 0.03
    assert np.linalg.norm(plan.hand_pose[:3, 3] - hand[:3, 3]) < 0.05
    np.testing.assert_allclose(plan.hand_pose[:3, :3] @ plan.hand_pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert plan.score == pytest.approx(plan.reach_log_likelihood + plan.grasp_log_likelihood)
    # the reach term is the 9-D density plus the wrist-centre density of the returned pose
    rs = planner.reachable
    assert plan.wrist_log_likelihood == pytest.approx(rs.wrist_log_likelihood(plan.hand_pose)[0], abs=1e-8)
    assert plan.reach_log_likelihood == pytest.approx(rs.log_likelihood(plan.hand_pose)[0] + plan.wrist_log_likelihood, abs=1e-8)
    # the seeding stage already ranks the times around 0.5 s first
    assert abs(t[np.argmax(plan.candidate_scores)] - 0.5) < 0.05


def test_time_to_reach_excludes_candidates(planner):
    t, poses, _ = _object_at_best_grasp(planner)
    late = planner.plan(t, poses, now=0.3, time_to_reach=0.4)
    assert late.time >= 0.7 - 1e-12 and np.all(np.isneginf(late.candidate_scores[t - 0.3 < 0.4]))
    assert not late.catchable  # by then the object has left the workspace
    none = planner.plan(t, poses, now=0.3, time_to_reach=5.0)
    assert not none.catchable and none.index == -1
    f = planner.plan(t, poses, now=0.3, time_to_reach=lambda p: np.full(len(p), 0.05))
    assert f.catchable


def test_object_far_away_is_not_catchable(planner):
    t, poses, _ = _object_at_best_grasp(planner)
    far = poses.copy()
    far[:, :3, 3] += [0.0, 0.0, 2.0]
    assert not planner.plan(t, far, now=0.3).catchable


def test_states_and_poses_give_the_same_plan(planner):
    t, poses, _ = _object_at_best_grasp(planner)
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()[:, [3, 0, 1, 2]]
    q[::2] *= -1  # the sign of a quaternion does not matter
    states = np.concatenate([poses[:, :3, 3], q, np.zeros((50, 6))], 1)
    a, b = planner.plan(t, poses, 0.3), planner.plan(t, states, 0.3)
    assert a.index == b.index
    np.testing.assert_allclose(a.hand_pose, b.hand_pose, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(q), poses[:, :3, :3], atol=1e-12)


def test_bad_input_names_the_argument(planner):
    t, poses, _ = _object_at_best_grasp(planner)
    with pytest.raises(ValueError, match="times"):
        planner.plan(t[::-1], poses)
    with pytest.raises(ValueError, match="times"):
        planner.plan([], poses[:0])
    with pytest.raises(ValueError, match="object_poses"):
        planner.plan(t, poses[:-1])
    bad = poses.copy()
    bad[3, 0, 3] = np.nan
    with pytest.raises(ValueError, match="object_poses"):
        planner.plan(t, bad)
    states = np.zeros((50, 13))
    states[:, 3] = 2.0  # non-unit quaternions
    with pytest.raises(ValueError, match="object_poses"):
        planner.plan(t, states)
    with pytest.raises(ValueError, match="time_to_reach"):
        planner.plan(t, poses, time_to_reach=-1.0)
    with pytest.raises(ValueError, match="now"):
        planner.plan(t, poses, now=np.nan)
    with pytest.raises(TypeError, match="graspable"):
        CatchPlanner(planner.reachable, planner.reachable)
    with pytest.raises(ValueError, match="n_times"):
        CatchPlanner(planner.reachable, planner.graspable, n_times=0)
    with pytest.raises(TypeError, match="compiled"):
        CatchPlanner(planner.reachable, planner.graspable, compiled="yes")
    with pytest.raises(ValueError, match="seed_axes"):
        CatchPlanner(planner.reachable, planner.graspable, seed_axes=-1)
    with pytest.raises(ValueError, match="n_extra"):
        CatchPlanner(planner.reachable, planner.graspable, n_extra=-1)


def test_seed_axes_spread_the_seeds_over_each_grasp_component(planner):
    """seed_axes: each component's mean and ± one standard deviation along its leading principal axes."""
    gmm = planner.graspable.gmm_
    S = CatchPlanner._seeds(gmm, 2)
    K = len(gmm.means_)
    assert S.shape == (5 * K, 9)
    np.testing.assert_array_equal(S[:K], gmm.means_)
    for k in range(K):  # the steps are principal axes: Mahalanobis length 1 each, the first the longest
        P = np.linalg.inv(gmm.covariances_[k])
        d = [S[K * i + k] - gmm.means_[k] for i in (1, 2, 3, 4)]
        np.testing.assert_allclose([v @ P @ v for v in d], 1.0, rtol=1e-6)
        np.testing.assert_allclose(d[0], -d[1])
        assert d[0] @ d[0] >= d[2] @ d[2]
    many = CatchPlanner(planner.reachable, planner.graspable, seed_axes=1)
    assert many._g_rows.shape[0] == 3 * K and CatchPlanner._seeds(gmm, 0).shape == (K, 9)


def test_model_file_round_trip(planner, tmp_path):
    t, poses, _ = _object_at_best_grasp(planner, seed=1)
    loaded = io.load(io.save(planner, tmp_path / "planner"))
    a, b = planner.plan(t, poses, 0.3), loaded.plan(t, poses, 0.3)
    assert a.catchable == b.catchable and a.index == b.index
    np.testing.assert_array_equal(a.hand_pose, b.hand_pose)


def test_planner_agrees_with_ik_on_throws(planner, workspace_box):
    from robots.plant import load

    lo, hi = workspace_box
    c, h = 0.5 * (lo + hi), 0.3 * (hi - lo)
    throws = throws_toward("hammer", 10, c - h, c + h, [-1.0, 0.0, 0.0], random_state=3)
    rob = load("icub")
    Qb, Xb = babble(rob, "right_arm_torso", 5000, random_state=3)
    # the benchmark's check of a planned pose: DLS IK, 1 cm and 10°, 4 restarts of 100 iterations
    search = IKCatchSearch(rob, grasp_demonstrations("hammer", 4, random_state=1), Qb, Xb, restarts=4, max_iter=100)
    reached = 0
    n_catchable = 0
    for th in throws:
        idx = np.linspace(40, len(th.t) - 1, 50).astype(int)
        plan = planner.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        if plan.catchable:
            n_catchable += 1
            _, info = search.reach(plan.hand_pose)
            reached += info.success
    assert n_catchable >= 4  # aimed at the middle of the workspace
    assert reached >= n_catchable - 1


def test_ik_search_reports_failure_without_raising(planner):
    from robots.plant import load

    rob = load("icub")
    t, poses, _ = _object_at_best_grasp(planner)
    far = poses.copy()
    far[:, :3, 3] += [0.0, 0.0, 3.0]
    search = IKCatchSearch(rob, grasp_demonstrations("hammer", 1, random_state=0), restarts=0, max_iter=10)
    res = search.search(t[:3], far[:3])
    assert not res.catchable and res.n_solves == 3
    plan = planner.plan(t, poses)  # the mixtures-only planner: no witness posture
    assert plan.catchable and plan.posture.shape == (rob.n_q,) and np.isnan(plan.posture).all()
    q_nan, info_nan = search.reach(plan.hand_pose, start=plan.posture)  # NaN: the usual search alone
    q, info = search.reach(plan.hand_pose)
    np.testing.assert_array_equal(q_nan, q)
    assert info_nan.success == info.success
    with pytest.raises(ValueError, match="start"):
        search.reach(plan.hand_pose, start=np.zeros(3))


def test_throws_toward_aims_at_the_box():
    th = throws_toward("ball", 5, [0.0, 0.0, 0.5], [0.1, 0.1, 0.6], [1.0, 0.0, 0.0], flight_time=(0.8, 0.8), random_state=0)
    assert len(th) == 5
    x0 = th[0].position[0]
    assert 2.8 < x0[0] < 3.2
    with pytest.raises(ValueError, match="obj"):
        throws_toward("anvil", 1, [0, 0, 0], [1, 1, 1], [1, 0, 0])


def _turned(obj, hand, degrees):
    """The hand pose turned by ``degrees`` about the object's axis (z of its frame)."""
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    return obj @ Rz @ np.linalg.inv(obj) @ hand


def _angle(Ra, Rb):
    return np.arccos(np.clip(0.5 * (np.trace(Ra.T @ Rb) - 1.0), -1.0, 1.0))


def test_turn_weight_zero_or_no_hand_pose_is_bit_identical(planner):
    t, poses, hand = _object_at_best_grasp(planner)
    a = planner.plan(t, poses, 0.3, 0.05)
    for kw in ({"hand_pose": hand, "turn_weight": 0.0}, {"hand_pose": None, "turn_weight": 5.0},
               {"hand_pose": hand, "turn_weight": 0.0, "move_weight": 0.0}, {"hand_pose": None, "move_weight": 5.0}):
        b = planner.plan(t, poses, 0.3, 0.05, **kw)
        assert (a.index, a.catchable, a.score) == (b.index, b.catchable, b.score)
        np.testing.assert_array_equal(a.hand_pose, b.hand_pose)
        np.testing.assert_array_equal(a.candidate_scores, b.candidate_scores)
    assert np.isnan(a.turn_angle)
    # with a hand pose but no weight, the angle is reported
    b = planner.plan(t, poses, 0.3, 0.05, hand_pose=hand)
    assert b.turn_angle == pytest.approx(_angle(hand[:3, :3], a.hand_pose[:3, :3]), abs=1e-9)


def test_turn_weight_keeps_the_grasp_nearest_the_current_hand(planner):
    """Grasps of the hammer's handle are equivalent up to a turn about its axis (±80°)."""
    t, poses, hand = _object_at_best_grasp(planner)
    obj = poses[np.argmin(np.abs(t - 0.5))]
    free, turned = [], []
    for deg in (0.0, 60.0, 120.0):
        H = _turned(obj, hand, deg)
        a = planner.plan(t, poses, 0.3, 0.05, hand_pose=H)
        b = planner.plan(t, poses, 0.3, 0.05, hand_pose=H, turn_weight=5.0)
        assert a.catchable and b.catchable
        assert b.turn_angle == pytest.approx(_angle(H[:3, :3], b.hand_pose[:3, :3]), abs=1e-9)
        free.append(a.turn_angle)
        turned.append(b.turn_angle)
        # the penalised pick trades at most its penalty saving in log density
        assert a.score - b.score <= 5.0 * (a.turn_angle - b.turn_angle) + 1e-9
    free, turned = np.array(free), np.array(turned)
    assert np.all(turned <= free + 1e-9)
    assert np.all(free - turned > np.deg2rad(10.0))  # 16°→5°, 76°→57°, 136°→117° at this seed


def test_move_weight_keeps_the_catch_nearest_the_current_hand(planner):
    """The object passes through the workspace along x: with the hand held away from the best
    catch, the position penalty moves the catch toward it, trading at most its saving."""
    t, poses, hand = _object_at_best_grasp(planner)
    a = planner.plan(t, poses, 0.3, 0.05)
    H = a.hand_pose.copy()
    H[:3, 3] += [-0.15, 0.0, 0.02]  # where the object is about 40 ms later
    b = planner.plan(t, poses, 0.3, 0.05, hand_pose=H, move_weight=40.0)
    assert b.catchable
    da, db = (np.linalg.norm(x.hand_pose[:3, 3] - H[:3, 3]) for x in (a, b))
    assert db < da - 0.03
    assert a.score - b.score <= 40.0 * (da - db) + 1e-9


def test_turn_arguments_are_checked(planner):
    t, poses, hand = _object_at_best_grasp(planner)
    for bad in (hand[:3], np.full((4, 4), np.nan), 2.0 * hand, "pose"):
        with pytest.raises((ValueError, TypeError), match="hand_pose"):
            planner.plan(t, poses, hand_pose=bad, turn_weight=1.0)
    for w in (-1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="turn_weight"):
            planner.plan(t, poses, hand_pose=hand, turn_weight=w)
        with pytest.raises(ValueError, match="move_weight"):
            planner.plan(t, poses, hand_pose=hand, move_weight=w)


@pytest.mark.parametrize("kw", [{}, {"n_times": 6, "n_seeds": 3, "n_refine": 2, "n_iter": 1},
                                {"n_times": 6, "n_seeds": 20, "seed_axes": 2}], ids=["all-times", "pruned", "seed-axes"])
def test_compiled_kernels_agree_with_the_numpy_reference(planner, workspace_box, kw):
    """robots._catch_planner_kernels against CatchPlanner(compiled=False), with and without the turn term."""
    lo, hi = workspace_box
    c, h = 0.5 * (lo + hi), 0.4 * (hi - lo)
    throws = throws_toward("hammer", 6, c - h, c + h, [-1.0, 0.0, 0.0], random_state=5)
    ref = CatchPlanner(planner.reachable, planner.graspable, compiled=False, **kw)
    fast = CatchPlanner(planner.reachable, planner.graspable, **kw)
    hand = babble("icub", "right_arm_torso", 1, random_state=2)[1][0]
    n_catchable = 0
    for th in throws:
        idx = np.linspace(40, len(th.t) - 1, 50).astype(int)
        for extra in ({}, {"hand_pose": hand, "turn_weight": 2.0}, {"hand_pose": hand, "turn_weight": 2.0, "move_weight": 5.0}):
            a = ref.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2, **extra)
            b = fast.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2, **extra)
            assert (a.index, a.catchable) == (b.index, b.catchable)
            np.testing.assert_allclose(b.hand_pose, a.hand_pose, atol=1e-9)
            assert b.score == pytest.approx(a.score, abs=1e-9)
            np.testing.assert_array_equal(np.isneginf(a.candidate_scores), np.isneginf(b.candidate_scores))
            f = np.isfinite(a.candidate_scores)
            np.testing.assert_allclose(b.candidate_scores[f], a.candidate_scores[f], atol=1e-9)
            n_catchable += a.catchable
    assert n_catchable >= 2
    if "n_times" in kw:  # pruned: only n_times candidate times carry a score
        assert np.isfinite(a.candidate_scores).sum() <= kw["n_times"]


@pytest.mark.parametrize("kind, n_reference", [("pose", 60000), ("wrist", 300000), ("axial", 300000)])
def test_reference_stage_catches_only_near_babbled_poses(planner, workspace_box, kind, n_reference):
    """Stage 3: with a reference babbling, a catchable plan's pose has a babbled pose (or, for the
    wrist-limit reference, an arm posture from which the wrist reaches it) within the radius; the
    compiled and numpy paths agree; the mixtures-only planner accepts a superset of its decisions' gates.
    With a wrist-limit reference a catchable plan carries that posture (CatchPlan.posture, the same on
    both paths): inside the joint limits, its forward kinematics has the pose's orientation and its hand
    within the radius, and the DLS IK started from it reaches the pose (IKCatchSearch.reach(start=...))."""
    from robots.plant import load

    rob = load("icub")
    search = IKCatchSearch(rob, grasp_demonstrations("hammer", 1, random_state=0), restarts=0, max_iter=100)
    rs = ReachableSpace("icub", "right_arm_torso", n_components=22, n_samples=8000, keep=0.99, n_reference=n_reference,
                        reference_kind=kind, random_state=0).fit()
    assert rs.reference_radius_ > 0
    fast = CatchPlanner(rs, planner.graspable, n_times=12)
    ref = CatchPlanner(rs, planner.graspable, n_times=12, compiled=False)
    lo, hi = workspace_box
    c, h = 0.5 * (lo + hi), 0.4 * (hi - lo)
    n_yes = n_no = 0
    for th in throws_toward("hammer", 8, c - h, c + h, [-1.0, 0.0, 0.0], random_state=7):
        idx = np.linspace(40, len(th.t) - 1, 50).astype(int)
        a = fast.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        b = ref.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        assert (a.catchable, a.index) == (b.catchable, b.index)
        np.testing.assert_allclose(a.hand_pose, b.hand_pose, atol=1e-9)
        assert np.isfinite(rs.reference_distance(a.hand_pose)[0]) == a.catchable
        if a.catchable:
            assert rs.contains(a.hand_pose)[0] and planner.graspable.log_likelihood(
                np.linalg.inv(_object_pose(th.state[idx][a.index])) @ a.hand_pose)[0] >= planner.graspable.threshold_
        assert a.posture.shape == b.posture.shape == (rob.n_q,)
        if a.catchable and kind != "pose":
            np.testing.assert_allclose(a.posture, b.posture, atol=1e-9)
            assert ((a.posture >= rob.lower) & (a.posture <= rob.upper)).all()
            F = rob.fk(a.posture[None])[0]
            assert _angle(F[:3, :3], a.hand_pose[:3, :3]) < 1e-4
            assert np.linalg.norm(F[:3, 3] - a.hand_pose[:3, 3]) <= rs.reference_radius_ + 1e-5
            _, info = search.reach(a.hand_pose, start=a.posture)
            assert info.success
        else:
            assert np.isnan(a.posture).all() and np.isnan(b.posture).all()
        n_yes += a.catchable
        n_no += not a.catchable
    assert n_yes >= 1 and n_no >= 1


def _object_pose(state):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = quat_to_matrix(state[None, 3:7])[0], state[:3]
    return X


def test_object_frames_kernel_agrees_with_candidate_poses():
    """robots._catch_planner_kernels.object_frames (the compiled plan's input stage) against
    candidate_poses, on states and on poses; it reports the inputs candidate_poses refuses."""
    from robots import _catch_planner_kernels as kern
    from robots.catch_planner import candidate_poses

    th = throws_toward("racket", 1, [-0.4, 0.0, 0.3], [-0.2, 0.3, 0.6], [-1.0, 0.0, 0.0], random_state=3)[0]
    idx = np.linspace(40, len(th.t) - 1, 50).astype(int)
    t, S = th.t[idx], th.state[idx]
    P = np.tile(np.eye(4), (50, 1, 1))
    P[:, :3, :3], P[:, :3, 3] = quat_to_matrix(S[:, 3:7]), S[:, :3]
    for X in (S, P):
        R, p, f = np.empty((50, 3, 3)), np.empty((50, 3)), np.empty(50, bool)
        assert kern.object_frames(t, np.ascontiguousarray(X), 0.3, 0.2, R, p, f) == 0
        t0, R0, p0, f0 = candidate_poses(t, X, 0.3, 0.2)
        np.testing.assert_allclose(R, R0, atol=1e-12)
        np.testing.assert_allclose(p, p0, atol=1e-12)
        np.testing.assert_array_equal(f, f0)
    bad_t = t.copy()
    bad_t[5] = bad_t[4]
    S_nan, S_long = S.copy(), S.copy()
    S_nan[3, 0] = np.nan
    S_long[7, 3:7] *= 1.01
    P_skew = P.copy()
    P_skew[2, 0, 1] += 1e-3
    for tt, X in ((bad_t, S), (t, S_nan), (t, S_long), (t, P_skew)):
        R, p, f = np.empty((50, 3, 3)), np.empty((50, 3)), np.empty(50, bool)
        assert kern.object_frames(tt, X, 0.3, 0.2, R, p, f) == 1
        with pytest.raises(ValueError):
            candidate_poses(tt, X, 0.3, 0.2)


def test_extra_seeds_check_only_where_the_best_candidates_fail(workspace_box):
    """n_extra: where no stage-3 candidate passes the reference, the kept times' other seeds are checked
    (compiled and numpy paths agree); a plan that was catchable is unchanged, the extras only add catches,
    and each added catch passes the three gates and the reference check."""
    rs = ReachableSpace("icub", "right_arm_torso", n_components=22, n_samples=8000, keep=0.999, n_reference=300000,
                        reference_kind="axial", reference_keep=0.999, random_state=0).fit()
    gs = GraspableSpace("hammer", n_demos=1500, keep=0.95, random_state=0).fit()
    kw = dict(n_times=12, n_check=8, n_seeds=4, seed_axes=1)
    base = CatchPlanner(rs, gs, **kw)
    fast = CatchPlanner(rs, gs, n_extra=200, **kw)
    ref = CatchPlanner(rs, gs, n_extra=200, compiled=False, **kw)
    lo, hi = workspace_box
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    added = 0
    for th in throws_toward("hammer", 20, c - h, c + h, [-1.0, 0.0, 0.0], random_state=11):
        idx = np.linspace(40, len(th.t) - 1, 50).astype(int)
        a0 = base.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        a = fast.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        b = ref.plan(th.t[idx], th.state[idx], now=0.3, time_to_reach=0.2)
        assert (a.catchable, a.index) == (b.catchable, b.index)
        np.testing.assert_allclose(a.hand_pose, b.hand_pose, atol=1e-9)
        assert a.score == pytest.approx(b.score, abs=1e-9)
        if a0.catchable:
            assert a.catchable and a.index == a0.index
            np.testing.assert_array_equal(a.hand_pose, a0.hand_pose)
        elif a.catchable:
            added += 1
            assert rs.contains(a.hand_pose)[0]
            G = np.linalg.inv(_object_pose(th.state[idx][a.index])) @ a.hand_pose
            assert gs.log_likelihood(G)[0] >= gs.threshold_
            assert a.reach_log_likelihood == pytest.approx(rs.log_likelihood(a.hand_pose)[0]
                                                           + rs.wrist_log_likelihood(a.hand_pose)[0], abs=1e-6)
    assert added >= 1
