"""Graspable space of an object: a Gaussian mixture over the hand poses that grasp it, in its frame (Fig. 7).

Report Sec. 1.2.2 (Fig. 7; Kim, Shukla & Billard, IEEE T-RO 2014): per object, a density of
the hand poses that grasp it, learned from demonstrations on the static object, over the pose
features of :mod:`robots.pose_features` in the object's frame.

Grasp demonstrations (the teacher, never seen by the learner)
-------------------------------------------------------------
:func:`grasp_demonstrations` simulates what kinesthetic teaching on the static object gives:
a teacher places the robot's hand frame (approach axis = the hand frame's z, the closing
direction of the fingers its y) at grasp poses in the object frame of :mod:`robots.throws`
(origin at the object's point of interest, axes of the object; handle and bottle axis = z):

* **hammer** and **racket** (handle along z): a point on the handle axis at height
  s ~ U(s_lo, s_hi) (hammer −0.10..0.06 m, racket −0.12..0.08 m around the point of interest),
  approach from the side at azimuth φ ~ N(0, 35°) clipped to ±80° about the handle (the
  hammer's claw and the racket's face are avoided), the fingers closing around the handle
  (hand x along the handle), hand frame 3.5 cm from the axis (palm thickness + handle radius);
* **bottle_empty**, **bottle_half** (axis z): the body below the neck, s ~ U(−0.17, −0.04) m
  (point of interest at the neck), azimuth φ ~ U(−π, π) (the bottle is round), 4.5 cm from the
  axis;
* **ball**: approach direction uniform on the sphere, roll about it uniform, hand frame 5 cm
  from the centre;

and human-like variability on top: the hand's x tilted off the axis by N(0, 6°), a roll about
the approach axis N(0, 8°), the distance ±N(0, 5 mm) and a position jitter N(0, 3 mm) per axis.
:func:`in_grasp_region` tests a pose against the same region (the benchmark's check of a
planned pose); the mixtures only ever see the sampled poses.
"""

from __future__ import annotations

import numpy as np

from probmp.io import register
from probmp.validation import check_int, check_random_state
from robots.pose_features import PoseMixture, check_poses, poses_to_features

__all__ = ["GRASP_OBJECTS", "grasp_demonstrations", "grasp_region", "in_grasp_region", "GraspableSpace"]

#: The objects of :mod:`robots.throws` that have a grasp teacher.
GRASP_OBJECTS = ("hammer", "racket", "bottle_empty", "bottle_half", "ball")

_DEG = np.pi / 180.0
#: the handles' grasp region about their axis: azimuth within ±80° [rad]
_HANDLE_ARC = 80 * _DEG
# teacher: (kind, s_lo, s_hi, distance) of each object's graspable region
_TEACHER = {
    "hammer": ("handle", -0.10, 0.06, 0.035),
    "racket": ("handle", -0.12, 0.08, 0.035),
    "bottle_empty": ("body", -0.17, -0.04, 0.045),
    "bottle_half": ("body", -0.17, -0.04, 0.045),
    "ball": ("sphere", 0.0, 0.0, 0.05),
}


def _axis_angle(axis, angle):
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    K = np.zeros(axis.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -axis[..., 2], axis[..., 1], -axis[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


# ---------------------------------------------------------------- grasp teacher
def grasp_demonstrations(obj: str, n: int, random_state=None) -> np.ndarray:
    """Simulated grasp demonstrations on the static object: hand poses in the object frame.

    The teacher model is in the module docstring.

    Parameters
    ----------
    obj : str
        One of :data:`GRASP_OBJECTS`.
    n : int
    random_state : None, int or Generator

    Returns
    -------
    ndarray (n, 4, 4)
        Hand poses in the object frame (hand -> object).
    """
    if obj not in _TEACHER:
        raise ValueError(f"obj must be one of {GRASP_OBJECTS}, got {obj!r}")
    n = check_int(n, "n", minimum=1, maximum=10**7)
    rng = check_random_state(random_state)
    kind, s_lo, s_hi, dist = _TEACHER[obj]
    dist = dist + 0.005 * rng.standard_normal(n)
    if kind == "sphere":
        approach = rng.standard_normal((n, 3))
        approach /= np.linalg.norm(approach, axis=1, keepdims=True)
        helper = rng.standard_normal((n, 3))
        x = np.cross(helper, approach)
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        centre = np.zeros((n, 3))
    else:
        if kind == "handle":
            phi = np.clip(35 * _DEG * rng.standard_normal(n), -_HANDLE_ARC, _HANDLE_ARC)
        else:
            phi = rng.uniform(-np.pi, np.pi, n)
        s = rng.uniform(s_lo, s_hi, n)
        radial = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], 1)
        approach = -radial  # towards the axis
        x = np.tile([0.0, 0.0, 1.0], (n, 1))
        # tilt the hand's x off the axis (about the radial direction)
        x = np.einsum("nij,nj->ni", _axis_angle(radial, 6 * _DEG * rng.standard_normal(n)), x)
        approach = approach - np.sum(approach * x, 1, keepdims=True) * x
        approach /= np.linalg.norm(approach, axis=1, keepdims=True)
        centre = np.stack([np.zeros(n), np.zeros(n), s], 1)
    # roll about the approach axis
    x = np.einsum("nij,nj->ni", _axis_angle(approach, 8 * _DEG * rng.standard_normal(n)), x)
    x -= np.sum(x * approach, 1, keepdims=True) * approach
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(approach, x)
    T = np.zeros((n, 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, y, approach
    T[:, :3, 3] = centre - dist[:, None] * approach + 0.003 * rng.standard_normal((n, 3))
    T[:, 3, 3] = 1.0
    return T


def grasp_region(obj: str) -> tuple:
    """The geometry of an object's grasp region, the one :func:`in_grasp_region` tests.

    Parameters
    ----------
    obj : str
        One of :data:`GRASP_OBJECTS`.

    Returns
    -------
    kind : str
        ``"handle"``, ``"body"`` or ``"sphere"``.
    s_lo, s_hi : float
        [m], the region's extent along the object's z axis (0 for the sphere).
    dist : float
        [m], the palm's distance from the axis (from the centre for the sphere).
    arc : float
        [rad], the handle's region about its axis: azimuth within ±``arc`` (π: all around, for the
        body and the sphere).
    """
    if obj not in _TEACHER:
        raise ValueError(f"obj must be one of {GRASP_OBJECTS}, got {obj!r}")
    kind = _TEACHER[obj][0]
    return (*_TEACHER[obj], _HANDLE_ARC if kind == "handle" else np.pi)


def in_grasp_region(obj: str, poses, tol_pos: float = 0.015, tol_rot: float = 20 * _DEG) -> np.ndarray:
    """Whether hand poses in the object frame lie in the teacher's grasp region (with tolerances).

    The region of the module docstring without its variability: the hand's approach axis
    within ``tol_rot`` of pointing at the axis (centre) from its distance, the hand's x within
    ``tol_rot`` of the handle axis (not for the ball), the position within ``tol_pos`` of the
    region.

    Parameters
    ----------
    obj : str
    poses : array_like (n, 4, 4) or (4, 4)
        Hand poses in the object frame.
    tol_pos, tol_rot : float
        [m], [rad]

    Returns
    -------
    ndarray (n,) of bool
    """
    kind, s_lo, s_hi, dist, arc = grasp_region(obj)
    P = check_poses(poses, "poses", tol=1e-4)
    p, x, a = P[:, :3, 3], P[:, :3, 0], P[:, :3, 2]
    if kind == "sphere":
        d = np.linalg.norm(p, axis=1)
        ok = np.abs(d - dist) < tol_pos
        cos = np.sum(-p * a, 1) / np.maximum(d, 1e-9)
        return ok & (cos > np.cos(tol_rot))
    s = p[:, 2]
    r = np.linalg.norm(p[:, :2], axis=1)
    ok = (s > s_lo - tol_pos) & (s < s_hi + tol_pos) & (np.abs(r - dist) < tol_pos)
    radial = np.column_stack([p[:, :2], np.zeros(len(p))]) / np.maximum(r, 1e-9)[:, None]
    ok &= np.sum(-radial * a, 1) > np.cos(tol_rot)
    ok &= x[:, 2] > np.cos(tol_rot)
    if kind == "handle":
        phi = np.arctan2(p[:, 1], p[:, 0])
        ok &= np.abs(phi) < arc + tol_rot
    return ok


@register
class GraspableSpace(PoseMixture):
    """Gaussian mixture of the hand poses that grasp one object, in the object's frame (Fig. 7).

    Parameters
    ----------
    obj : str
        One of :data:`GRASP_OBJECTS` (the objects of :mod:`robots.throws`).
    n_components : int
    n_demos : int
        Simulated grasp demonstrations (:func:`grasp_demonstrations`) when ``fit`` is given none.
    holdout, keep, covariance_type, reg_covar, max_iter, random_state
        As :class:`ReachableSpace`.

    Attributes
    ----------
    gmm_ : probmp.gmm.GaussianMixture
        Over the hand's features z (9,) in the object frame.
    threshold_, holdout_log_likelihood_, n_train_
        As :class:`ReachableSpace`.
    """

    def __init__(self, obj="hammer", n_components=12, n_demos=3000, holdout=0.2, keep=0.99,
                 covariance_type="full", reg_covar=1e-4, max_iter=200, random_state=None):
        self.obj = obj
        self.n_components = n_components
        self.n_demos = n_demos
        self.holdout = holdout
        self.keep = keep
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.random_state = random_state

    def fit(self, X=None) -> "GraspableSpace":
        """Learn the mixture from demonstrated grasps (hand poses in the object frame).

        Parameters
        ----------
        X : array_like (n, 4, 4), optional
            Demonstrated hand poses in the object frame; None: ``n_demos`` simulated ones.

        Returns
        -------
        self
        """
        if self.obj not in GRASP_OBJECTS:
            raise ValueError(f"obj must be one of {GRASP_OBJECTS}, got {self.obj!r}")
        rng = check_random_state(self.random_state)
        if X is None:
            check_int(self.n_demos, "n_demos", minimum=10)
            X = grasp_demonstrations(self.obj, self.n_demos, random_state=rng)
        X = check_poses(X, "X", tol=1e-4)
        return self.fit_features(poses_to_features(X), rng)

    def to_state(self):
        return self.mixture_state({})

    @classmethod
    def from_state(cls, params, arrays):
        return cls.from_mixture_state(params, arrays, [])
