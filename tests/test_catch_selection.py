"""Tests of the catch's ground truth and of the loop's choice of a grasp the object comes into
(robots.catch_setup.ground_truth_catchable, IKCatchSearch's ``accept``, CatchChoice.facing_catch)."""

import numpy as np
import pytest

from robots.catch_setup import build_system, ground_truth_catchable
from robots.catch_judge import object_poses
from robots.throws import throws_toward


@pytest.fixture(scope="module")
def icub():
    system, aim = build_system("icub", "hammer", quick=True, with_ik=True)
    throws = throws_toward("hammer", 12, *aim, rate=1000.0, random_state=1)
    return system, throws


def _candidates(system, throw):
    k = np.linspace(0, len(throw.t) - 1, system.settings.n_candidates).round().astype(int)
    return throw.t[k], throw.state[k]


def _static_hand_crosses(system, throw, T, pose):
    """Whether the object, flying towards a hand held still at ``pose``, comes through its palm before T."""
    n = int(np.searchsorted(throw.t, T, side="right"))
    return bool(system.judge.palm_crossings(throw, throw.t[:n], np.broadcast_to(pose, (n, 4, 4))).any())


def test_ik_search_accept_refuses_reached_grasps_and_goes_on(icub):
    """``accept`` sees every reached (time, pose); refusing all makes the throw uncatchable after more IK
    solves, accepting all is the plain search; a non-callable is refused."""
    system, throws = icub
    search = system.ik_search
    th = next(th for th in throws if ground_truth_catchable(system, th, search, into_palm=False))
    t, S = _candidates(system, th)
    plain = search.search(t, S, now=0.1, time_to_reach=0.25)
    seen = []
    same = search.search(t, S, now=0.1, time_to_reach=0.25, accept=lambda T, X: seen.append((T, X)) or True)
    assert same.catchable and same.time == plain.time and same.n_solves == plain.n_solves
    assert len(seen) == 1 and seen[0][0] == plain.time
    np.testing.assert_array_equal(seen[0][1], plain.hand_pose)
    none = search.search(t, S, now=0.1, time_to_reach=0.25, accept=lambda T, X: False)
    assert not none.catchable and none.n_solves > plain.n_solves
    with pytest.raises(TypeError, match="accept"):
        search.search(t, S, now=0.1, time_to_reach=0.25, accept=3)


def test_ground_truth_counts_only_catches_the_object_comes_into(icub):
    """Catchable with ``into_palm`` implies catchable by the IK alone; among the sample throws some are
    reachable only with the object coming from behind the palm (refused), and an accepted catch has the
    object reach a still hand without crossing its palm — the judge's own test."""
    system, throws = icub
    plain = [ground_truth_catchable(system, th, system.ik_search, into_palm=False) for th in throws]
    into = [ground_truth_catchable(system, th, system.ik_search) for th in throws]
    assert all(p or not i for p, i in zip(plain, into))
    assert any(i for i in into) and any(p and not i for p, i in zip(plain, into))
    for th, p, i in zip(throws, plain, into):
        if not p:
            continue
        t, S = _candidates(system, th)
        res = system.ik_search.search(t, S, now=0.1, time_to_reach=system.settings.time_to_reach)
        crosses = _static_hand_crosses(system, th, res.time, res.hand_pose)
        if not i:
            assert crosses        # the first reached catch comes through the palm, as every other
    with pytest.raises(TypeError, match="into_palm"):
        ground_truth_catchable(system, throws[0], system.ik_search, into_palm="yes")


def test_facing_catch_finds_a_reachable_grasp_the_object_comes_into(icub):
    """facing_catch over the true flight: a demonstrated grasp at a candidate time with the time to reach
    left, the palm facing the object (cos <= max_facing), in the reachable space and reached by the IK;
    nothing when no grasp can face it (max_facing −1)."""
    system, throws = icub
    system = system.with_settings(max_facing=0.0)
    hand = system.robot.fk(system.rest)
    found = 0
    for th in throws:
        if not ground_truth_catchable(system, th, system.ik_search):
            continue
        t, S = _candidates(system, th)
        res = system.choice.facing_catch(t, S, 0.1, hand)
        if res is None:
            continue
        found += 1
        k, G = res
        W = object_poses(th)[np.searchsorted(th.t, t[k])] @ G
        v = S[k, 7:10]
        assert W[:3, 2] @ v / np.linalg.norm(v) <= 0.0
        assert t[k] - 0.1 >= system.settings.time_to_reach
        assert system.choice.reachable(W[None])[0][0] and system.choice.feasible(W)
        assert any(np.allclose(G, g) for g in system.choice.grasps)
        assert system.with_settings(max_facing=-1.0).choice.facing_catch(t, S, 0.1, hand) is None
    assert found >= 1


def test_comes_into_palm_sees_the_direction_of_approach(icub):
    """comes_into_palm on a flight state at the grasp: the object flying into the opening (against the
    hand's z) comes into the palm, the same object flying along z comes through the palm first, and one
    flying along the handle (the hand's x) passes beside it; on the sample throws' reached catches the
    test on the flown-back prediction agrees with the judge's test on the true flight."""
    from scipy.spatial.transform import Rotation

    from robots.workspace import grasp_demonstrations

    system, throws = icub
    X = system.robot.fk(system.rest)
    G = grasp_demonstrations("hammer", 1, random_state=0)[0]
    O = X @ np.linalg.inv(G)
    x, y, z, w = Rotation.from_matrix(O[:3, :3]).as_quat()

    def state(v):
        return np.concatenate([O[:3, 3], [w, x, y, z], v, np.zeros(3)])

    assert system.judge.comes_into_palm(X[None], state(-5.0 * X[:3, 2]))[0]
    assert not system.judge.comes_into_palm(X[None], state(5.0 * X[:3, 2]))[0]
    assert system.judge.comes_into_palm(X[None], state(5.0 * X[:3, 0]))[0]
    np.testing.assert_array_equal(system.judge.comes_into_palm(np.stack([X, X]), state(5.0 * X[:3, 2])), [False, False])
    agree = total = 0
    for th in throws[:8]:
        t, S = _candidates(system, th)
        reached = []
        system.ik_search.search(t, S, now=0.1, time_to_reach=0.25, accept=lambda T, P: reached.append((T, P)) and False)
        for T, P in reached:
            k = int(np.searchsorted(th.t, T))
            total += 1
            agree += system.judge.comes_into_palm(P[None], th.state[k])[0] != _static_hand_crosses(system, th, T, P)
    assert total >= 5 and agree >= 0.9 * total


def test_palm_test_and_fallback_refuse_bad_input(icub):
    """comes_into_palm and facing_catch name the argument they refuse: a state of the wrong length or
    with NaN, poses that are not 4 × 4, states that do not match the times, a NaN time."""
    system, throws = icub
    X = system.robot.fk(system.rest)
    t, S = _candidates(system, throws[0])
    with pytest.raises(ValueError, match="state"):
        system.judge.comes_into_palm(X[None], S[0, :12])
    with pytest.raises(ValueError, match="state"):
        system.judge.comes_into_palm(X[None], np.full(13, np.nan))
    with pytest.raises(ValueError, match="poses"):
        system.judge.comes_into_palm(np.zeros((2, 3, 3)), S[0])
    with pytest.raises(ValueError, match="states"):
        system.choice.facing_catch(t, S[:-1], 0.1, X)
    with pytest.raises(ValueError, match="hand_pose"):
        system.choice.facing_catch(t, S, 0.1, X[:3])
    with pytest.raises(ValueError, match="now"):
        system.choice.facing_catch(t, S, float("nan"), X)
