"""Tests of robots.catching: the closed loop on the iCub in Drake, its judging, and bad input."""

from dataclasses import replace

import numpy as np
import pytest

from robots.throws import throws_toward
from robots.catch_setup import build_system
from robots.catch_judge import object_poses
from robots.catch_settings import FAILURES
from robots.catching import CatchingSystem
from robots.hand import HANDS, hand_for
from robots.throws import simulate_throws


@pytest.fixture(scope="module")
def icub():
    return build_system("icub", "hammer", quick=True)


def test_hand_models():
    for hand in HANDS.values():
        assert hand.step(0.0, 100.0, 0.01) == pytest.approx(hand.max_rate * 0.01)   # speed limit
        assert hand.step(0.99, 100.0, 0.1) == 1.0 and hand.step(0.01, -100.0, 0.1) == 0.0
        c = hand.blocking_closure(0.03)
        assert hand.aperture(c) == pytest.approx(0.03)
        assert hand.joint_angles([0.0, 1.0]).shape == (2, len(hand.finger_joints))
    with pytest.raises(ValueError, match="robot"):
        hand_for("barrett_wam")


def test_closed_loop_runs_and_judges_honestly(icub):
    system, (lo, hi, front) = icub
    throw = throws_toward("hammer", 1, lo, hi, front, rate=1000.0, random_state=3)[0]
    out = system.run(throw, random_state=0)
    assert out.success or out.cause in FAILURES
    assert len(out.t) == len(out.X) == len(out.closure) > 900
    # the success judgement agrees with the object's true pose at the closing step
    inside, _ = system.judge.grasp_state(throw, out.t, out.X)
    k = np.flatnonzero(out.closure >= system.close_at)
    if out.success:
        assert k.size and inside[k[0]]
    assert np.all(np.diff(out.closure) <= system.hand.max_rate * 1e-3 + 1e-12)   # the finger actuator's limit
    assert np.isfinite(out.real_time_factor) and out.sensor_frame_s.size > 0
    if np.isfinite(out.plan_time):
        # the committed catch is carried along the improving prediction up to the freeze before T
        # (it was once left at the first plan's stale pose)
        st = system.settings
        assert out.targets[-1, 0] >= out.plan_time - st.freeze_before - 2.0 / st.sensor_rate


def test_not_catchable_throw_goes_to_rest(icub):
    """A throw that never comes near the robot: the planner says not catchable, the arm goes to rest."""
    system = icub[0]
    x0 = np.array([[3.0, 3.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0]])
    throw = simulate_throws("hammer", 1, duration=0.45, rate=1000.0, initial_state=x0, random_state=0)[0]
    out = system.run(throw, random_state=0)
    assert not out.success and out.cause == "not_catchable"
    rest = system.robot.fk(system.rest)[:3, 3]
    assert np.linalg.norm(out.X[-1, :3, 3] - rest) < 0.02


def test_grasp_state_on_true_poses(icub):
    """A hand placed at the object's demonstrated grasp is inside; 10 cm off it is not."""
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    throw = simulate_throws("hammer", 1, duration=0.2, rate=1000.0, random_state=1)[0]
    O = object_poses(throw)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    X = O @ G
    inside, among = system.judge.grasp_state(throw, throw.t, X)
    assert inside.mean() > 0.9 and among.all()
    X[:, :3, 3] += 0.1
    assert not system.judge.grasp_state(throw, throw.t, X)[0].any()


def test_palm_crossings_see_an_object_coming_through_the_palm(icub):
    """The hand at the demonstrated grasp of the flying hammer, shifted along its approach axis
    over the flight: moving the hand so that the object arrives from behind the palm is a
    crossing; arriving through the opening (from in front) or passing beside the palm is not."""
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    throw = simulate_throws("hammer", 1, duration=0.2, rate=1000.0, random_state=1)[0]
    O = object_poses(throw)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    s = np.linspace(-0.15, 0.0, len(throw.t))          # the hand's offset along its own z, to the grasp

    def hand_path(sign, lateral=0.0):
        shift = np.eye(4)[None].repeat(len(s), axis=0)
        shift[:, 2, 3] = sign * s
        shift[:, 1, 3] = lateral
        return O @ G @ shift

    # the object at +z ≈ 3.5 cm in the hand; the hand moved by −0.15 → 0 along its z puts the object
    # at 18.5 → 3.5 cm (in front: through the opening); +0.15 → 0 at −11.5 → 3.5 cm (through the palm)
    assert not system.judge.palm_crossings(throw, throw.t, hand_path(+1.0)).any()
    hits = system.judge.palm_crossings(throw, throw.t, hand_path(-1.0))
    assert hits.sum() >= 1 and not hits[0]
    assert not system.judge.palm_crossings(throw, throw.t, hand_path(-1.0, lateral=0.3)).any()


def test_bad_input(icub):
    system = icub[0]
    with pytest.raises(TypeError, match="throw"):
        system.run("not a throw")
    coarse = simulate_throws("hammer", 1, duration=0.2, rate=100.0, random_state=0)[0]
    with pytest.raises(ValueError, match="throw"):
        system.run(coarse)
    with pytest.raises(ValueError, match="obj"):
        CatchingSystem(system.robot, "anvil", system.planner, system.flight_models, system.cds, system.hand)
    with pytest.raises(ValueError, match="flight"):
        system.with_settings(flight="gp").run(simulate_throws("hammer", 1, duration=0.2, rate=1000.0, random_state=0)[0])
    with pytest.raises(ValueError, match="robot_name"):
        build_system("wam", "hammer")
    # the judge's geometric checks name their arguments
    t = np.linspace(0.0, 0.1, 5)
    X = np.broadcast_to(np.eye(4), (5, 4, 4)).copy()
    with pytest.raises(ValueError, match="X"):
        system.judge.palm_crossings(coarse, t, X[:4])
    with pytest.raises(ValueError, match="X"):
        system.judge.grasp_state(coarse, t, X[:, :3])
    with pytest.raises(ValueError, match="t"):
        system.judge.palm_crossings(coarse, t[:, None], X)
    with pytest.raises(TypeError, match="throw"):
        system.judge.grasp_state("not a throw", t, X)



def _handle_in_hand(hand_R, obj="hammer", offset=(0.0, 0.0, 0.0)):
    """Hand pose (4, 4) and the object's flight state (13,) with the grasp segment's middle at the palm's
    grasp point (the object's axis along the hand's x), at rest, shifted by ``offset`` (3,) [m] in the
    hand frame."""
    from pydrake.math import RotationMatrix

    from robots.catch_hold import grasp_geometry

    dist, (lo, hi) = grasp_geometry(obj)
    R = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])   # object axis z = hand x
    p = np.array([0.0, 0.0, dist]) + np.asarray(offset) - R @ np.array([0.0, 0.0, 0.5 * (lo + hi)])
    H = np.eye(4)
    H[:3, :3] = hand_R
    q = RotationMatrix(hand_R @ R).ToQuaternion().wxyz()
    return H, np.concatenate([hand_R @ p, q, np.zeros(6)]), dist, (lo, hi)


@pytest.mark.parametrize("robot, obj", [("icub", "hammer"), ("kuka_lwr4", "bottle_half")])
def test_contact_check_holds_a_handle_and_drops_what_is_not_in_the_hand(robot, obj):
    """Drake's contact simulation: the closing fingers hold an object lying in the palm, its axis
    horizontal or vertical, for 0.5 s (a vertical bottle slips about 2 cm before the grip holds it);
    the same object 30 cm beside the hand falls."""
    from pydrake.math import RollPitchYaw, RotationMatrix

    from robots.catch_hold import grasp_holds

    hand = hand_for(robot)
    closing = lambda t: min(0.3 + hand.max_rate * t, 1.0)   # noqa: E731
    for R in (np.eye(3), RotationMatrix(RollPitchYaw(0.0, -np.pi / 2, 0.0)).matrix()):
        H, x, dist, seg = _handle_in_hand(R, obj)
        res = grasp_holds(obj, hand, H, x, closing, dist, seg, duration=0.5, close_after=0.03)
        assert res.held and res.gap.max() < 0.03 and res.speed[-1] < 0.05
        assert np.ptp(res.gap[-20:]) < 1e-3   # settled in the grip: no slip over the last 0.1 s
    H, x, dist, seg = _handle_in_hand(np.eye(3), obj, offset=(0.0, 0.3, 0.0))
    res = grasp_holds(obj, hand, H, x, closing, dist, seg, duration=0.5, close_after=0.03)
    assert not res.held and res.speed[-1] > 2.0   # in free fall


def test_finger_angle_touches_the_aperture_cylinder():
    """The finger line at the computed hinge angle is tangent to the cylinder of the aperture: its
    distance to the axis is aperture/2 + the finger radius; wider apertures open the fingers."""
    from robots.catch_hold import finger_angle

    a = np.linspace(0.0, 0.1, 11)
    th = finger_angle(a, 0.057, 0.018, 0.007)
    p, u = np.array([0.057, -0.018]), np.stack([-np.sin(th), np.cos(th)], 1)   # pivot rel. axis; finger direction
    dist = np.abs(p[0] * u[:, 1] - p[1] * u[:, 0])
    np.testing.assert_allclose(dist, 0.5 * a + 0.007, atol=1e-12)
    assert np.all(np.diff(th) < 0)
    with pytest.raises(ValueError, match="aperture"):
        finger_angle(0.2, 0.057, 0.018, 0.007)


def test_fast_reachable_check_and_least_turn_match_their_references(icub):
    """The sensor frame's fast paths agree with the library's: the mixture log density with
    GaussianMixture.log_likelihood, the reachable check with ReachableSpace.contains, the least turn
    with the angle of every rotation product."""
    from probmp.rotations import quat_exp, quat_to_matrix
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    reach = system.planner.reachable
    rng = np.random.default_rng(0)
    rest = system.robot.fk(system.rest)
    P = np.tile(rest, (40, 1, 1))
    P[:, :3, 3] += 0.15 * rng.standard_normal((40, 3))
    P[:, :3, :3] = quat_to_matrix(quat_exp(0.6 * rng.standard_normal((40, 3)))) @ rest[:3, :3]
    ok, ll, wl = system.choice.reachable(P)
    np.testing.assert_allclose(ll, reach.log_likelihood(P), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(wl, reach.wrist_log_likelihood(P), rtol=1e-9, atol=1e-9)
    assert np.array_equal(ok, reach.contains(P)) and 0 < ok.sum() < len(ok)   # both outcomes occur
    q = quat_exp(rng.standard_normal((25, 3)))
    M = np.einsum("kab,jbc->kjac", quat_to_matrix(q), grasp_demonstrations("hammer", 96, random_state=7)[:, :3, :3])
    angles = np.arccos(np.clip(0.5 * (np.einsum("ab,kjab->kj", rest[:3, :3], M) - 1.0), -1.0, 1.0))
    np.testing.assert_allclose(system.choice.least_turn(rest[:3, :3], q), angles.min(axis=1), atol=1e-7)


def test_bottle_grasped_upside_down_is_a_grasp_and_the_hammer_is_not_symmetric(icub):
    """object_symmetries: the bottle's half turn maps its grasp segment onto itself, so a demonstrated
    grasp carried by it (the hand's x against the bottle's axis) is judged inside the grasp volume,
    though outside the demonstrated region itself; the hammer has no such symmetry."""
    from robots.catch_judge import object_symmetries
    from robots.workspace import grasp_demonstrations, in_grasp_region

    system = icub[0]
    assert len(object_symmetries("hammer")) == 1 and len(object_symmetries("racket")) == 1
    bottle = CatchingSystem(system.robot, "bottle_half", system.planner, system.flight_models, system.cds, system.hand,
                            replace(system.settings, symmetric=True))
    (I, F), = [object_symmetries("bottle_half")]
    np.testing.assert_array_equal(I, np.eye(4))
    np.testing.assert_allclose(F @ F, np.eye(4), atol=1e-12)
    G = grasp_demonstrations("bottle_half", 50, random_state=3)
    flipped = F @ G
    assert not in_grasp_region("bottle_half", flipped, tol_pos=0.02, tol_rot=np.deg2rad(20)).any()
    z = G[:, 2, 3]
    np.testing.assert_allclose(flipped[:, 2, 3], F[2, 3] - z, atol=1e-12)
    assert abs(F[2, 3] - (z.min() + z.max())) < 0.01   # the segment onto itself
    throw = simulate_throws("bottle_half", 1, duration=0.05, rate=1000.0, random_state=1)[0]
    O = object_poses(throw)[0]
    t = np.zeros(len(G))
    assert bottle.judge.grasp_state(throw, t, O @ flipped)[0].mean() > 0.9
    assert system.judge.grasp_state(throw, t, O @ flipped)[0].sum() == 0   # the hammer's judge: no flip


def test_catch_pose_check_by_ik_and_feasible_grasp_choice(icub):
    """CatchChoice.feasible: a pose the arm holds (the FK of a configuration near the rest) passes, a pose a
    metre beyond the arm fails; choose_grasp(feasible=True) returns a grasp whose world pose passes, or None
    when the object is out of reach (never an unreachable pose to commit to)."""
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    robot = system.robot
    q = system.rest.copy()
    q[9] = np.clip(q[9] - 0.2, robot.lower[9], robot.upper[9])   # the elbow moved a little
    X = robot.fk(q)
    assert system.choice.feasible(X)
    far = X.copy()
    far[:3, 3] += [1.0, 0.0, 0.0]
    assert not system.choice.feasible(far)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    O = X @ np.linalg.inv(G)                    # the object where the hand at X grasps it
    chosen = system.choice.choose_grasp(G, O, X[:3, :3], feasible=True)
    assert chosen is not None and system.choice.feasible(O @ chosen)
    O_far = O.copy()
    O_far[:3, 3] += [1.0, 0.0, 0.0]
    assert system.choice.choose_grasp(G, O_far, X[:3, :3], feasible=True) is None
    assert system.choice.choose_grasp(G, O_far, X[:3, :3]) is not None   # without the check: the old behaviour


def test_grasp_choice_keeps_the_object_coming_into_the_palm(icub):
    """choose_grasp with the object's velocity: the chosen grasp has the object come into the palm
    (cos(hand z, velocity) <= max_facing); an object coming from behind every equivalent grasp's palm gives
    no grasp (the loop plans another time); max_facing=1 (the default) switches the check off."""
    from robots.workspace import grasp_demonstrations

    system = icub[0].with_settings(max_facing=0.2)
    q = system.rest.copy()
    X = system.robot.fk(q)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    O = X @ np.linalg.inv(G)
    into = -5.0 * X[:3, 2]                      # straight into the palm of the demonstrated grasp
    chosen = system.choice.choose_grasp(G, O, X[:3, :3], velocity=into, feasible=True)
    assert chosen is not None and (O @ chosen)[:3, 2] @ into / 5.0 <= system.settings.max_facing
    # from behind the palm: the hammer's equivalent grasps (a few degrees about the handle) all face away
    assert system.choice.choose_grasp(G, O, X[:3, :3], velocity=-into, feasible=True) is None
    off = system.with_settings(max_facing=1.0)
    assert off.choice.choose_grasp(G, O, X[:3, :3], velocity=-into, feasible=True) is not None
    # the check itself, on one pose and on a stack, and a zero velocity (no direction) passes
    assert system.choice.palm_faces(X, into) and not system.choice.palm_faces(X, -into)
    np.testing.assert_array_equal(system.choice.palm_faces(np.stack([X, X]), -into), [False, False])
    assert system.choice.palm_faces(X, np.zeros(3)) and off.choice.palm_faces(X, -into)


def test_planner_gets_the_hand_pose_and_the_move_weight(icub):
    """The loop hands the planner the hand's current pose (its position too, for ``move_weight``): at the
    first plan the start posture's, later the logged hand's, never a pose at the origin."""
    system, (lo, hi, front) = icub
    calls = []

    class Recording:
        def __init__(self, planner):
            self.planner = planner

        def __getattr__(self, name):
            return getattr(self.planner, name)

        def plan(self, times, S, **kw):
            calls.append((kw["hand_pose"].copy(), kw["move_weight"]))
            return self.planner.plan(times, S, **kw)

    s = replace(system.settings, move_weight=10.0)
    recorded = CatchingSystem(system.robot, system.obj, Recording(system.planner), system.flight_models,
                              system.cds, system.hand, s, system.ik_search, system.rest)
    throw = throws_toward("hammer", 1, lo, hi, front, rate=1000.0, random_state=3)[0]
    out = recorded.run(throw, random_state=0)
    assert calls and all(w == 10.0 for _, w in calls)
    start = system.robot.fk(system.rest)
    H0 = calls[0][0]
    assert np.linalg.norm(H0[:3, 3] - start[:3, 3]) < 0.05          # the hand near its start, not at 0
    dist = [np.min(np.linalg.norm(out.X[:, :3, 3] - H[:3, 3], axis=1)) for H, _ in calls]
    assert max(dist) < 1e-9                                          # each one a logged hand pose


def test_build_system_sets_the_move_term_on_the_lwr_only(icub):
    """build_system's default settings: the planner's move term on the LWR (10 per metre), none on the
    iCub; settings given explicitly are kept as they are."""
    from robots.catch_settings import CatchSettings

    assert icub[0].settings.move_weight == 0.0
    lwr, _ = build_system("kuka_lwr4", "bottle_half", quick=True)
    assert lwr.settings.move_weight == 10.0
    assert replace(lwr.settings, move_weight=0.0) == CatchSettings()
    mine, _ = build_system("kuka_lwr4", "bottle_half", quick=True, settings=CatchSettings(move_weight=2.0))
    assert mine.settings.move_weight == 2.0


def test_joint_time_check_rejects_a_pose_the_joints_cannot_reach_in_time(icub):
    """``joint_time``: a pose the IK reaches passes the feasibility check only when its posture's largest joint
    move from the rest, in units of the joint's velocity limit, fits ``joint_time`` × the time left; without
    ``time_left`` or with ``joint_time`` 0 the check is the IK's alone; choose_grasp passes the time on."""
    from robots.ik import solve
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    robot = system.robot
    q = system.rest.copy()
    q[9] = np.clip(q[9] - 0.6, robot.lower[9], robot.upper[9])   # the elbow moved
    X = robot.fk(q)
    q_ik, _ = solve(robot, X, q0=system.rest, posture=system.rest, restarts=0, max_iter=60, return_info=True)
    need = float(np.max(np.abs(q_ik - system.rest) / robot.velocity_limits))   # [s] at the joints' limits
    assert need > 0.05
    timed = system.with_settings(joint_time=0.8)
    assert system.settings.joint_time == 0.8                      # the default
    assert system.with_settings(joint_time=0.0).choice.feasible(X, time_left=1e-3)   # 0: the IK's check alone
    assert timed.choice.feasible(X) and timed.choice.feasible(X, time_left=1.01 * need / 0.8)
    assert not timed.choice.feasible(X, time_left=0.99 * need / 0.8)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    O = X @ np.linalg.inv(G)
    assert timed.choice.choose_grasp(G, O, X[:3, :3], feasible=True, time_left=10.0) is not None
    assert timed.choice.choose_grasp(G, O, X[:3, :3], feasible=True, time_left=1e-3) is None


def test_grasp_window_is_the_time_the_object_spends_in_the_grasp_volume(icub):
    """grasp_window: an object flying straight into the palm of a hand held at a demonstrated grasp is in the
    grasp volume (2 cm) for about 4 cm / its speed; across the palm for less; a metre away never; with
    ``min_window`` the palm test refuses a pose whose window is shorter; bad shapes raise."""
    from robots.workspace import grasp_demonstrations

    system = icub[0]
    O = np.eye(4)                               # the object's frame (unit quaternion) at the rest hand
    O[:3, 3] = system.robot.fk(system.rest)[:3, 3]
    X = O @ grasp_demonstrations("hammer", 1, random_state=0)[0]

    def state(velocity, shift=np.zeros(3)):
        return np.concatenate([O[:3, 3] + shift, [1.0, 0.0, 0.0, 0.0], velocity, np.zeros(3)])

    head_on = system.judge.grasp_window(X[None], state(-5.0 * X[:3, 2]))[0]
    across = system.judge.grasp_window(X[None], state(5.0 * X[:3, 1]))[0]
    assert 0.006 <= head_on <= 0.010
    assert across < head_on
    assert system.judge.grasp_window(X[None], state(-5.0 * X[:3, 2], np.array([1.0, 0.0, 0.0])))[0] == 0.0
    strict = system.with_settings(min_window=0.5 * (head_on + across), into_palm=False)
    np.testing.assert_array_equal(strict.choice.palm_ok(X[None], state(-5.0 * X[:3, 2])), [True])
    np.testing.assert_array_equal(strict.choice.palm_ok(X[None], state(5.0 * X[:3, 1])), [False])
    with pytest.raises(ValueError, match="poses"):
        system.judge.grasp_window(X, state(-5.0 * X[:3, 2]))
    with pytest.raises(ValueError, match="min_window"):
        system.with_settings(min_window=-0.1)
