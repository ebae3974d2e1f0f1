"""The contact-simulation check of a catch (robots.catch_hold, issue 17): the compliant hand on the
arm's impedance, following its recorded motion; an object in the closed hand stays, one outside falls,
one arriving slowly into the palm is caught, one flying through along its axis is not."""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from robots.catch_hold import ArmImpedance, grasp_geometry, grasp_holds  # noqa: E402
from robots.hand import hand_for  # noqa: E402
from robots.throws import OBJECTS  # noqa: E402

#: an iCub-like arm at the catch (the values ArmImpedance.of_robot gives there, rounded)
ARM = ArmImpedance(1.4, 0.017, 1600.0, 80.0, (250.0, 250.0, 250.0), (50.0, 50.0, 50.0))
ROBOT = {"hammer": "icub", "bottle_half": "kuka_lwr4"}


def _in_hand(obj, offset=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0)):
    """Hand pose (4, 4, the identity) and the object's flight state (13,) with the grasp segment's middle at
    the palm's grasp point shifted by ``offset`` (3,) [m], its axis along the hand's x, moving at
    ``velocity`` (3,) [m/s]."""
    from pydrake.math import RotationMatrix

    dist, (lo, hi) = grasp_geometry(obj)
    R = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])   # object axis z = hand x
    p = np.array([0.0, 0.0, dist]) + np.asarray(offset) - R @ np.array([0.0, 0.0, 0.5 * (lo + hi)])
    q = RotationMatrix(R).ToQuaternion().wxyz()
    return np.eye(4), np.concatenate([p, q, velocity, np.zeros(3)]), dist, (lo, hi)


def _closing(hand, c0=0.3):
    return lambda t: min(c0 + hand.max_rate * t, 1.0)


@pytest.mark.parametrize("obj", ["hammer", "bottle_half"])
def test_object_at_rest_in_the_closed_compliant_hand_stays_and_the_arm_gives_by_its_weight(obj):
    """An object lying in the palm of the hand on the arm's impedance is held 0.5 s, settled; the hand
    sags under its weight by about m g / (M k_p) (the arm's controller does not know the object)."""
    hand = hand_for(ROBOT[obj])
    H, x, dist, seg = _in_hand(obj)
    res = grasp_holds(obj, hand, H, x, _closing(hand), dist, seg, duration=0.5, close_after=0.03, arm=ARM)
    assert res.held and res.gap.max() < 0.03 and res.speed[-1] < 0.05
    assert np.ptp(res.gap[-20:]) < 1e-3 and np.abs(res.approach).max() < 1e-9
    sag = OBJECTS[obj].mass * 9.81 / (ARM.mass * ARM.kp)
    assert 0.5 * sag < res.hand_shift < 3.0 * sag + 2e-3


def test_object_outside_the_grasp_volume_falls():
    """The same object 30 cm beside the hand is not held: it falls freely."""
    hand = hand_for("icub")
    H, x, dist, seg = _in_hand("hammer", offset=(0.0, 0.3, 0.0))
    res = grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, duration=0.5, close_after=0.03, arm=ARM)
    assert not res.held and res.speed[-1] > 2.0 and res.penetration == 0.0


def test_hand_follows_its_recorded_motion():
    """With nothing in it, the compliant hand tracks a recorded motion (0.3 m/s, then at rest) within a few
    mm, and an object it carries along in its grip stays held while the hand moves."""
    hand = hand_for("icub")
    t = np.arange(0.0, 0.3, 1e-3)
    P = np.tile(np.eye(4), (len(t), 1, 1))
    P[:, 1, 3] = 0.3 * np.minimum(t, 0.2)
    H, x, dist, seg = _in_hand("hammer", offset=(0.0, 0.3, 0.0))
    res = grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, duration=0.3, close_after=0.0,
                      hand_motion=(t, P), arm=ARM)
    assert res.hand_shift < 0.005
    H, x, dist, seg = _in_hand("hammer")
    res = grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, duration=0.5, close_after=0.03,
                      hand_motion=(t, P), arm=ARM)
    assert res.held and res.gap.max() < 0.03


def test_slow_object_is_caught_a_fast_one_bounces_off_a_resting_hand_not_a_hand_moving_with_it():
    """An object coming into the palm at 1 m/s while the fingers close is held; at 6 m/s into the hand at
    rest it bounces off (it was in the grasp volume at the closing step: the check judges the motion,
    not only the pose then); the same 6 m/s object into a hand that moves with it at 5 m/s and then
    slows down over 0.2 s (the reference of the compliant hand) is held (over 0.1 s the hammer's head,
    15 cm from the grip, turns it out of the fingers)."""
    hand = hand_for("icub")
    T = 0.03
    for speed, held in ((1.0, True), (6.0, False)):
        H, x, dist, seg = _in_hand("hammer", offset=(0.0, 0.0, speed * T), velocity=(0.0, 0.0, -speed))
        res = grasp_holds("hammer", hand, H, x, _closing(hand, 0.45), dist, seg, duration=0.5, close_after=T, arm=ARM)
        assert res.penetration == 0.0 and res.held == held
        np.testing.assert_allclose(res.approach, [0.0, 0.0, -speed], atol=1e-9)   # into the palm
        assert res.gap[np.argmin(np.abs(res.t - T))] < 0.02   # in the grasp volume at the closing step
    t = np.arange(0.0, 0.3, 1e-3)
    P = np.tile(np.eye(4), (len(t), 1, 1))
    tc = np.minimum(t, 0.2)
    P[:, 2, 3] = -(5.0 * tc - 12.5 * tc ** 2)   # along the object's flight at 5 m/s, at rest after 0.2 s
    H, x, dist, seg = _in_hand("hammer", offset=(0.0, 0.0, 0.03), velocity=(0.0, 0.0, -6.0))
    res = grasp_holds("hammer", hand, H, x, _closing(hand, 0.45), dist, seg, duration=0.5, close_after=T,
                      hand_motion=(t, P), arm=ARM)
    assert res.held and res.approach[2] == pytest.approx(-1.0, abs=0.03)   # 6 m/s against the hand's 5 m/s


def test_arm_impedance_matches_the_robots_forward_dynamics():
    """ArmImpedance.of_robot: a force F along u at the hand frame of the resting arm accelerates it along u
    by F / mass (Drake's forward dynamics, gravity's share subtracted); at the force limit along a world
    axis one joint is at its effort limit."""
    from robots.plant import load

    robot = load("icub")
    q = robot.home
    u = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    arm = ArmImpedance.of_robot(robot, q, 1600.0, direction=u)
    J = robot.jacobian(q)
    v0 = np.zeros(robot.n_q)
    a0 = robot.forward_dynamics(q, v0, np.zeros(robot.n_q))
    a1 = robot.forward_dynamics(q, v0, J[3:].T @ (10.0 * u))
    assert u @ (J[3:] @ (a1 - a0)) == pytest.approx(10.0 / arm.mass, rel=1e-6)
    assert arm.kd == pytest.approx(80.0)
    for i in range(3):
        ratio = np.abs(J[3:].T @ (arm.force[i] * np.eye(3)[i])) / robot.effort_limits
        assert ratio.max() == pytest.approx(1.0)


def test_bad_arm_and_motion():
    hand = hand_for("icub")
    H, x, dist, seg = _in_hand("hammer")
    with pytest.raises(ValueError, match="hand_motion"):
        grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, hand_motion=(np.zeros(1), H[None]))
    with pytest.raises(TypeError, match="arm"):
        grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, arm="stiff")
    with pytest.raises(ValueError, match="increase"):
        grasp_holds("hammer", hand, H, x, _closing(hand), dist, seg, hand_motion=(np.zeros(2), np.stack([H, H])), arm=ARM)
    with pytest.raises(ValueError, match="force"):
        ArmImpedance(1.0, 0.01, 100.0, 20.0, (1.0, -1.0, 1.0), (1.0, 1.0, 1.0))
