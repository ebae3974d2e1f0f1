"""The iCub's eye cameras (robots.cameras): kinematics against the URDF, projection, triangulation."""

import numpy as np
import pytest

from robots.cameras import ICUB_INTRINSICS, CameraIntrinsics, StereoEyes, eye_pose

EYES = dict(torso=(0.1, 0.0, 0.0), neck=(-0.6, 0.0, 0.0), tilt=-0.2, version=0.2, vergence=np.deg2rad(10.0))


@pytest.mark.robots
def test_eye_chain_moves_with_the_urdf_head():
    """iKin's neck-yaw frame keeps one pose in the URDF's head frame (same joint signs)."""
    import robots

    robot = robots.load("icub")
    rng = np.random.default_rng(0)
    Q = np.tile(robot.home, (30, 1))
    Q[:, :6] = rng.uniform(robot.lower[:6], robot.upper[:6], (30, 6)) * 0.8
    H_head = robot.fk(Q, "head")
    H_neck = eye_pose(Q[:, :3], Q[:, 3:6], n_links=6)
    X = np.linalg.inv(H_head) @ H_neck
    assert np.abs(X[:, :3, :3] - X[0, :3, :3]).max() < 1e-6
    assert np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1).max() < 1e-2  # link lengths differ by mm
    # and the eyes sit in front of and above the neck, 68 mm apart
    L, R = eye_pose(Q[:, :3], Q[:, 3:6], eye="left"), eye_pose(Q[:, :3], Q[:, 3:6], eye="right")
    np.testing.assert_allclose(np.linalg.norm(L[:, :3, 3] - R[:, :3, 3], axis=1), 0.068, atol=1e-9)


def test_eye_frames_look_forward_left_eye_on_the_left():
    L = eye_pose(np.zeros(3), np.zeros(3), eye="left")
    R = eye_pose(np.zeros(3), np.zeros(3), eye="right")
    np.testing.assert_allclose(L[:3, 2], [-1, 0, 0], atol=1e-12)   # optical axis forward (root x is backwards)
    np.testing.assert_allclose(L[:3, 0], [0, 1, 0], atol=1e-12)    # image x to the robot's right
    assert L[1, 3] < 0 < R[1, 3]                                   # root y points to the robot's right
    # vergence turns the eyes toward each other
    Lv = eye_pose(np.zeros(3), np.zeros(3), vergence=0.2, eye="left")
    np.testing.assert_allclose(Lv[1, 2], np.sin(0.1), atol=1e-12)  # pan = +vergence/2, toward the right


def test_projection_principal_point_and_triangulation_round_trip():
    eyes = StereoEyes(**EYES)
    z = eyes.pose_left[:3, 2]
    P, vis = eyes.project(eyes.pose_left[:3, 3][None] + 0.4 * z[None])
    np.testing.assert_allclose(P[0, :2], [ICUB_INTRINSICS.cx, ICUB_INTRINSICS.cy], atol=1e-9)
    rng = np.random.default_rng(1)
    X = np.c_[rng.uniform(-0.65, -0.25, 200), rng.uniform(-0.02, 0.22, 200), rng.uniform(-0.02, 0.12, 200)]
    P, vis = eyes.project(X)
    assert vis.mean() > 0.95
    np.testing.assert_allclose(eyes.triangulate(P[vis]), X[vis], atol=1e-6)
    # the distortion is real: a plain pinhole model reprojects differently away from the centre
    m = np.array([[0.5, 0.3]])
    assert np.abs(ICUB_INTRINSICS.distort(m) - m).max() > 0.01
    np.testing.assert_allclose(ICUB_INTRINSICS.undistort(ICUB_INTRINSICS.distort(m)), m, atol=1e-9)


def test_field_of_view_and_miscalibration():
    eyes = StereoEyes(**EYES)
    P, vis = eyes.project(np.array([[0.5, 0.0, 0.3], [-0.4, 1.0, 0.0], [-0.4, 0.1, 0.05]]))
    assert not vis[0] and np.isnan(P[0]).all()                     # behind the eyes
    assert not vis[1] and vis[2]                                   # far to the side / in view
    X = np.array([[-0.45, 0.1, 0.05]])
    P, _ = eyes.project(X)
    wrong = eyes.perturbed(np.deg2rad(1.0), 1.02).triangulate(P)
    assert np.linalg.norm(wrong - X) > 0.005                       # 1 deg of vergence: centimetres of depth


@pytest.mark.parametrize("bad", [np.array([[400.0, 100, 100, 100]]), np.array([[np.nan, 1, 1, 1]]),
                                 np.zeros((3, 3)), np.array([[-1.0, 10, 10, 10]])])
def test_bad_pixels_are_refused(bad):
    eyes = StereoEyes(**EYES)
    with pytest.raises(ValueError, match="pixels"):
        eyes.triangulate(bad)


def test_bad_intrinsics_are_refused():
    with pytest.raises(ValueError, match="fx"):
        CameraIntrinsics(fx=0.0)
    with pytest.raises(ValueError, match="k1"):
        CameraIntrinsics(k1=-2.0)
    with pytest.raises(ValueError, match="eye"):
        eye_pose(np.zeros(3), np.zeros(3), eye="middle")
