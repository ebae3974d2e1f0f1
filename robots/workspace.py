"""Reachable space of an arm and graspable space of an object as Gaussian mixtures over hand poses.

Report Sec. 1.2.2 (Figs. 6 and 7; Kim, Shukla & Billard, "Catching objects in flight",
IEEE T-RO 2014): instead of solving inverse kinematics, the robot keeps a density of the
hand poses it can reach (learned by motor babbling) and, per object, a density of the hand
poses that grasp it (learned from demonstrations on the static object, in the object's frame).
:mod:`robots.catch_planner` combines them along a predicted flight.

Pose representation
-------------------
A hand pose (position p, rotation R) enters the mixtures as the 9-vector

    z = (p, R e_x, R e_y)        (position, the first two columns of R)

— the "6D" rotation representation (Zhou et al., CVPR 2019). It is **continuous** and
**one-to-one** on SO(3) (the third column is R e_x × R e_y, so nothing is lost), unlike a
quaternion, whose two signs q and −q are the same rotation (a mixture on raw quaternions splits
every cluster of orientations between two antipodal copies, or meets a sign flip inside one
cluster), and unlike rotation vectors or Euler angles, which jump at ±π. Euclidean distance in
it is a smooth function of the rotation angle (‖ΔR e_x‖² + ‖ΔR e_y‖² ≤ ‖ΔR‖²_F = 4(1 − cos θ)
for a rotation by θ), and rotating the frame the pose is written in acts on it linearly:
with A = diag(R_o, R_o, R_o), z_world = A z_object + (p_o, 0, 0) — which makes the graspable
space of a flying object a mixture with closed-form transformed components
(:mod:`robots.catch_planner`). A point of R⁹ maps back to a pose by Gram–Schmidt
(:func:`features_to_poses`).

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

The module is over ~500 lines (ARCHITECTURE.md) because the pose representation, the babbling,
the grasp teacher and the two mixtures are one concept: the two spaces share the representation
and its checks, and the teacher's region is the ground truth the benchmark checks planned poses
against; splitting the teacher off is the natural cut if the module grows.
"""

from __future__ import annotations

import functools

import numpy as np
from sklearn.base import BaseEstimator

from probmp.gmm import GaussianMixture
from probmp.io import pack, register, unpack
from probmp.validation import check_array, check_fitted, check_int, check_random_state

__all__ = ["CHAINS", "WRIST_JOINTS", "GRASP_OBJECTS", "poses_to_features", "features_to_poses", "check_poses",
           "babble", "wrist_offset", "wrist_points", "bic_scores", "grasp_demonstrations", "in_grasp_region", "outside_poses",
           "ReachableSpace", "GraspableSpace"]

#: (robot, chain) -> the joints the babbling moves (the others stay at ``robot.home``).
CHAINS = {
    ("icub", "right_arm"): ("r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
                            "r_wrist_prosup", "r_wrist_pitch", "r_wrist_yaw"),
    ("icub", "right_arm_torso"): ("torso_pitch", "torso_roll", "torso_yaw", "r_shoulder_pitch",
                                  "r_shoulder_roll", "r_shoulder_yaw", "r_elbow", "r_wrist_prosup",
                                  "r_wrist_pitch", "r_wrist_yaw"),
    ("kuka_lwr4", "arm"): ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7"),
}
#: (robot, chain) -> the last joints of the chain, whose axes meet in one point (the wrist centre).
WRIST_JOINTS = {("icub", "right_arm"): 3, ("icub", "right_arm_torso"): 3, ("kuka_lwr4", "arm"): 3}
#: The objects of :mod:`robots.throws` that have a grasp teacher.
GRASP_OBJECTS = ("hammer", "racket", "bottle_empty", "bottle_half", "ball")

_DEG = np.pi / 180.0
# teacher: (kind, s_lo, s_hi, distance) of each object's graspable region
_TEACHER = {
    "hammer": ("handle", -0.10, 0.06, 0.035),
    "racket": ("handle", -0.12, 0.08, 0.035),
    "bottle_empty": ("body", -0.17, -0.04, 0.045),
    "bottle_half": ("body", -0.17, -0.04, 0.045),
    "ball": ("sphere", 0.0, 0.0, 0.05),
}


@functools.lru_cache(maxsize=4)
def _load_robot(name: str):
    from robots.plant import load

    return load(name)


# ---------------------------------------------------------------- representation
def check_poses(poses, name: str = "poses", tol: float = 1e-6) -> np.ndarray:
    """Validate homogeneous poses (n, 4, 4) (or one (4, 4)): finite, rotation blocks orthonormal.

    Parameters
    ----------
    poses : array_like (n, 4, 4) or (4, 4)
    name : str
        The argument's name in error messages.
    tol : float
        Largest |RᵀR − I| entry and |det R − 1| accepted.

    Returns
    -------
    ndarray (n, 4, 4)
    """
    P = check_array(poses, name)
    if P.ndim == 2:
        P = P[None]
    if P.ndim != 3 or P.shape[1:] != (4, 4) or len(P) == 0:
        raise ValueError(f"{name} must have shape (n, 4, 4) or (4, 4), got {np.shape(poses)}")
    R = P[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max()
    if err > tol or np.abs(np.linalg.det(R) - 1.0).max() > tol:
        raise ValueError(f"{name}: rotation blocks are not orthonormal (unit orientations required)")
    return P


def poses_to_features(poses) -> np.ndarray:
    """Hand poses (n, 4, 4) -> features (n, 9) = (p, R e_x, R e_y).

    Only shape and finiteness are checked (orthonormality is :func:`check_poses`'s job).

    Parameters
    ----------
    poses : ndarray (n, 4, 4)

    Returns
    -------
    ndarray (n, 9)
    """
    P = check_array(poses, "poses", shape=(None, 4, 4))
    return np.concatenate([P[:, :3, 3], P[:, :3, 0], P[:, :3, 1]], axis=1)


def features_to_poses(Z) -> np.ndarray:
    """Features (n, 9) -> poses (n, 4, 4), the rotation by Gram–Schmidt of (R e_x, R e_y).

    Parameters
    ----------
    Z : ndarray (n, 9)

    Returns
    -------
    ndarray (n, 4, 4)

    Raises
    ------
    ValueError
        If ``Z`` is not a finite (n, 9) array, or a row's two directions are zero or parallel.
    """
    Z = check_array(Z, "Z", shape=(None, 9))
    na = np.linalg.norm(Z[:, 3:6], axis=1, keepdims=True)
    if np.any(na == 0) or not np.all(np.isfinite(na)):
        raise ValueError("Z: the direction Z[:, 3:6] must be nonzero (and finite) in every row")
    a = Z[:, 3:6] / na
    b = Z[:, 6:9] - np.sum(a * Z[:, 6:9], axis=1, keepdims=True) * a
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    if np.any(nb == 0) or not np.all(np.isfinite(nb)):
        raise ValueError("Z: the directions Z[:, 3:6] and Z[:, 6:9] must not be parallel")
    b /= nb
    T = np.zeros((len(Z), 4, 4))
    T[:, :3, 0], T[:, :3, 1] = a, b
    T[:, 0, 2] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    T[:, 1, 2] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    T[:, 2, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    T[:, :3, 3] = Z[:, :3]
    T[:, 3, 3] = 1.0
    return T


def _rotations(n, rng):
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def _axis_angle(axis, angle):
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    K = np.zeros(axis.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -axis[..., 2], axis[..., 1], -axis[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


# ---------------------------------------------------------------- babbling
def babble(robot, chain: str, n_samples: int, random_state=None):
    """Motor babbling: joints of ``chain`` uniform within their limits, the others at home.

    Parameters
    ----------
    robot : str or robots.plant.Robot
        ``"icub"`` or ``"kuka_lwr4"`` (or a loaded robot of that name).
    chain : str
        A chain of :data:`CHAINS` for that robot.
    n_samples : int
    random_state : None, int or Generator

    Returns
    -------
    Q : ndarray (n_samples, n_q)
        Configurations.
    poses : ndarray (n_samples, 4, 4)
        Hand poses (the robot's default frame) by batched forward kinematics.
    """
    rob = _load_robot(robot) if isinstance(robot, str) else robot
    if (rob.name, chain) not in CHAINS:
        raise ValueError(f"chain must be one of {[c for r, c in CHAINS if r == rob.name]} for {rob.name}, got {chain!r}")
    n_samples = check_int(n_samples, "n_samples", minimum=1, maximum=10**7)
    rng = check_random_state(random_state)
    idx = [rob.joint_names.index(j) for j in CHAINS[(rob.name, chain)]]
    Q = np.tile(rob.home, (n_samples, 1))
    Q[:, idx] = rng.uniform(rob.lower[idx], rob.upper[idx], size=(n_samples, len(idx)))
    return Q, rob.fk(Q)


@functools.lru_cache(maxsize=8)
def _wrist_offset(robot: str, chain: str) -> tuple:
    rob = _load_robot(robot)
    idx = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)]]
    wrist = idx[-WRIST_JOINTS[(robot, chain)]:]
    rng = np.random.default_rng(0)
    rows, rhs = [], []
    for _ in range(4):  # four arm postures, the wrist moved through 50 configurations each
        Q = np.tile(rob.home, (50, 1))
        Q[:, idx] = rng.uniform(rob.lower[idx], rob.upper[idx])
        Q[:, wrist] = rng.uniform(rob.lower[wrist], rob.upper[wrist], (50, len(wrist)))
        X = rob.fk(Q)
        # p_i + R_i c = w (one w per posture):  [R_i, -I] (c, w) = -p_i
        A = np.zeros((50, 3, 3 + 12))
        A[:, :, :3] = X[:, :3, :3]
        A[:, :, 3 + 3 * len(rows):6 + 3 * len(rows)] = -np.eye(3)
        rows.append(A.reshape(-1, 15))
        rhs.append(-X[:, :3, 3].reshape(-1))
    A, b = np.concatenate(rows), np.concatenate(rhs)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    resid = np.abs(A @ sol - b).max()
    if resid > 1e-4:
        raise ValueError(f"the wrist joints of {robot}'s {chain} do not meet in one point (residual {resid:.2g} m)")
    return tuple(float(v) for v in sol[:3])


def wrist_offset(robot: str, chain: str) -> np.ndarray:
    """The wrist centre in the hand frame: the point of the hand that the wrist joints do not move.

    The last :data:`WRIST_JOINTS` joints of the chain have axes that meet in one point (a
    spherical wrist: the LWR 4+'s joints 5–7, the iCub's prosupination, pitch and yaw); that
    point c (hand frame) is found by least squares over wrist motions at four arm postures
    (ValueError when the axes do not meet within 0.1 mm; the iCub's meet within 5 µm).

    Parameters
    ----------
    robot : {"icub", "kuka_lwr4"}
    chain : str
        A chain of :data:`CHAINS`.

    Returns
    -------
    ndarray (3,)
        c [m], in the robot's default hand frame.
    """
    if (robot, chain) not in CHAINS:
        raise ValueError(f"robot and chain must be one of {sorted(CHAINS)}, got {(robot, chain)!r}")
    return np.array(_wrist_offset(robot, chain))


def wrist_points(poses, offset) -> np.ndarray:
    """Wrist centres w = p + R c of hand poses.

    Parameters
    ----------
    poses : array_like (n, 4, 4)
        Finite homogeneous poses (the rotation blocks are not checked for orthonormality).
    offset : array_like (3,)
        c, the wrist centre in the hand frame (:func:`wrist_offset`).

    Returns
    -------
    ndarray (n, 3)
    """
    P = check_array(poses, "poses", ndim=3)
    if P.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (n, 4, 4), got {P.shape}")
    c = check_array(offset, "offset", shape=(3,))
    return P[:, :3, 3] + P[:, :3, :3] @ c


def bic_scores(Z, candidates, covariance_type: str = "full", reg_covar: float = 1e-4, random_state=None) -> dict:
    """Bayesian information criterion of mixtures of each size in ``candidates`` on features Z.

    BIC = −2 Σ log p(z_i) + n_params log n, n_params = (K − 1) + K D + K D (D + 1) / 2.

    Parameters
    ----------
    Z : array_like (n, D)
    candidates : sequence of int
    covariance_type, reg_covar, random_state
        As :class:`probmp.gmm.GaussianMixture`.

    Returns
    -------
    dict
        K -> BIC (the best K is ``min(scores, key=scores.get)``).
    """
    Z = check_array(Z, "Z", ndim=2)
    n, D = Z.shape
    out = {}
    for K in candidates:
        K = check_int(K, "candidates", minimum=1)
        gmm = GaussianMixture(K, covariance_type=covariance_type, reg_covar=reg_covar, max_iter=200,
                              random_state=random_state).fit(Z)
        n_params = (K - 1) + K * D + K * D * (D + 1) / 2
        out[K] = float(-2.0 * gmm.log_likelihood(Z).sum() + n_params * np.log(n))
    return out


def outside_poses(positions, n: int, margin: float = 0.05, random_state=None) -> np.ndarray:
    """Poses truly outside a workspace: uniform positions in the reached box enlarged by 30%,
    kept when farther than ``margin`` from every reached position, with uniform orientations.

    Parameters
    ----------
    positions : array_like (m, 3)
        Reached hand positions (a dense babbling).
    n : int
    margin : float
        [m]
    random_state : None, int or Generator

    Returns
    -------
    ndarray (n, 4, 4)
    """
    from scipy.spatial import cKDTree

    X = check_array(positions, "positions", shape=(None, 3))
    n = check_int(n, "n", minimum=1)
    rng = check_random_state(random_state)
    lo, hi = X.min(0), X.max(0)
    c, h = 0.5 * (lo + hi), 0.65 * (hi - lo)
    tree = cKDTree(X)
    kept = []
    while sum(len(k) for k in kept) < n:
        P = rng.uniform(c - h, c + h, size=(4 * n, 3))
        d, _ = tree.query(P)
        kept.append(P[d > margin])
    P = np.concatenate(kept)[:n]
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = _rotations(n, rng)
    T[:, :3, 3] = P
    T[:, 3, 3] = 1.0
    return T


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
            phi = np.clip(35 * _DEG * rng.standard_normal(n), -80 * _DEG, 80 * _DEG)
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
    if obj not in _TEACHER:
        raise ValueError(f"obj must be one of {GRASP_OBJECTS}, got {obj!r}")
    P = check_poses(poses, "poses", tol=1e-4)
    kind, s_lo, s_hi, dist = _TEACHER[obj]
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
        ok &= np.abs(phi) < 80 * _DEG + tol_rot
    return ok


# ---------------------------------------------------------------- the two spaces
class _PoseMixture(BaseEstimator):
    """Shared fitting, queries and model-file state of the two pose mixtures."""

    def _split(self, n, rng):
        check_int(self.n_components, "n_components", minimum=1)
        if not 0.0 < self.holdout < 0.9:
            raise ValueError(f"holdout must be in (0, 0.9), got {self.holdout!r}")
        if not 0.5 <= self.keep < 1.0:
            raise ValueError(f"keep must be in [0.5, 1), got {self.keep!r}")
        perm = rng.permutation(n)
        n_hold = max(1, int(round(self.holdout * n)))
        return perm[n_hold:], perm[:n_hold]

    def _fit_features(self, Z, rng, split=None):
        train_idx, hold_idx = self._split(len(Z), rng) if split is None else split
        hold, train = Z[hold_idx], Z[train_idx]
        if len(train) < self.n_components:
            raise ValueError(f"n_components={self.n_components} is larger than the training poses ({len(train)})")
        self.gmm_ = GaussianMixture(self.n_components, covariance_type=self.covariance_type,
                                    reg_covar=self.reg_covar, max_iter=self.max_iter,
                                    random_state=rng).fit(train)
        ll = self.gmm_.log_likelihood(hold)
        self.threshold_ = float(np.quantile(ll, 1.0 - self.keep))
        self.holdout_log_likelihood_ = float(ll.mean())
        self.n_train_ = int(len(train))
        return self

    def _features(self, poses, name="poses"):
        check_fitted(self, "gmm_")
        return poses_to_features(check_poses(poses, name, tol=1e-4))

    def log_likelihood(self, poses) -> np.ndarray:
        """Log density of hand poses under the mixture (on the features z).

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,)
        """
        Z = self._features(poses)
        return self.gmm_.log_likelihood(Z)

    def contains(self, poses) -> np.ndarray:
        """Whether each pose's log density reaches :attr:`threshold_`.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,) of bool
        """
        return self.log_likelihood(poses) >= self.threshold_

    def _state(self, extra):
        check_fitted(self, "gmm_")
        seed = self.random_state if isinstance(self.random_state, (int, type(None))) else None
        params = {k: getattr(self, k) for k in self.get_params(deep=False) if k != "random_state"}
        params["random_state"] = seed
        params |= {"threshold": self.threshold_, "holdout_log_likelihood": self.holdout_log_likelihood_,
                   "n_train": self.n_train_} | extra
        entry, arrays = pack(self.gmm_, "gmm")
        params["gmm"] = entry
        return params, arrays

    @classmethod
    def _from(cls, params, arrays, names):
        params = dict(params)
        fitted = {k: params.pop(k) for k in ["threshold", "holdout_log_likelihood", "n_train"] + names}
        gmm = unpack(params.pop("gmm"), arrays, "gmm")
        if not isinstance(gmm, GaussianMixture) or gmm.n_features_in_ != 9:
            raise ValueError("model file: the mixture must be a GaussianMixture over the 9 pose features")
        model = cls(**params)
        model.gmm_ = gmm
        model.threshold_ = float(fitted.pop("threshold"))
        model.holdout_log_likelihood_ = float(fitted.pop("holdout_log_likelihood"))
        model.n_train_ = int(fitted.pop("n_train"))
        for k, v in fitted.items():
            setattr(model, k + "_", v)
        return model


@register
class ReachableSpace(_PoseMixture):
    """Gaussian mixture of the hand poses an arm reaches, learned by motor babbling (Fig. 6).

    Parameters
    ----------
    robot : {"icub", "kuka_lwr4"}
    chain : str
        A chain of :data:`CHAINS`: ``"right_arm"`` or ``"right_arm_torso"`` (iCub), ``"arm"`` (LWR).
    n_components : int
        Gaussians of the mixture (10 as in Fig. 6; :func:`bic_scores` gives BIC's choice).
    n_samples : int
        Babbled configurations when ``fit`` is given no poses.
    holdout : float in (0, 0.9)
        Fraction of the poses held out to calibrate :attr:`threshold_`.
    keep : float in [0.5, 1)
        The threshold keeps this fraction of the held-out (reachable) poses.
    covariance_type, reg_covar, max_iter
        As :class:`probmp.gmm.GaussianMixture`.
    random_state : None, int or Generator
    wrist_components : int
        Gaussians of the wrist-centre mixture (see Notes).

    Attributes
    ----------
    gmm_ : probmp.gmm.GaussianMixture
        The mixture over z = (p, R e_x, R e_y) (9,) (module docstring).
    threshold_ : float
        Log-density level of reachability (the held-out (1 − keep)-quantile).
    holdout_log_likelihood_ : float
        Mean log density of the held-out poses.
    n_train_ : int
    frame_ : str
        The hand frame of the poses.
    wrist_offset_ : ndarray (3,)
        The wrist centre c in the hand frame (:func:`wrist_offset`).
    wrist_gmm_ : probmp.gmm.GaussianMixture
        The mixture over wrist centres w = p + R c (3,).
    wrist_threshold_ : float
        Its held-out (1 − keep)-quantile.

    Notes
    -----
    **Why a second mixture over the wrist centre.** Measured on grasp poses along simulated
    throws, labelled by DLS IK (the benchmark's targets), the 9-D mixture separates reachable
    from unreachable poses barely better than chance (ROC AUC 0.68–0.72 for the LWR 4+ with 10
    to 100 Gaussians; a random forest on 2000 labelled poses does no better): near the edge
    of the workspace, whether a pose is reached depends on where its *wrist centre* is, and in
    the 9-D features that is a thin, orientation-dependent shell that smooth Gaussians spread
    over. Both arms have a spherical wrist (the axes of the last three joints meet in one
    point c of the hand frame), so the set of wrist centres w = p + R c is fixed by the joints
    before the wrist, whatever the hand's orientation: a 3-D mixture of the babbled wrist
    centres scores the same poses with AUC 0.83–0.90. The two are kept together: a pose is
    reachable (:meth:`contains`) when both its 9-D density (orientation given position,
    Fig. 6g) and its wrist-centre density reach their thresholds, and the catch planner adds
    the two log densities. w transforms like a position under a change of frame, so the
    planner carries it along a flight in closed form.
    """

    def __init__(self, robot="icub", chain="right_arm", n_components=10, n_samples=20000, holdout=0.2,
                 keep=0.99, covariance_type="full", reg_covar=1e-4, max_iter=200, random_state=None,
                 wrist_components=20):
        self.robot = robot
        self.chain = chain
        self.n_components = n_components
        self.n_samples = n_samples
        self.holdout = holdout
        self.keep = keep
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.random_state = random_state
        self.wrist_components = wrist_components

    def fit(self, X=None) -> "ReachableSpace":
        """Learn the mixture from hand poses, by default from a fresh motor babbling.

        Parameters
        ----------
        X : array_like (n, 4, 4), optional
            Reached hand poses in the robot's world frame; None: :func:`babble` ``n_samples``
            configurations of ``chain`` (uniform in the joint limits) and take their poses.

        Returns
        -------
        self
        """
        if (self.robot, self.chain) not in CHAINS:
            raise ValueError(f"robot and chain must be one of {sorted(CHAINS)}, got {(self.robot, self.chain)!r}")
        rng = check_random_state(self.random_state)
        if X is None:
            check_int(self.n_samples, "n_samples", minimum=10)
            _, X = babble(self.robot, self.chain, self.n_samples, random_state=rng)
        X = check_poses(X, "X", tol=1e-4)
        Kw = check_int(self.wrist_components, "wrist_components", minimum=1)
        self.frame_ = _load_robot(self.robot).default_frame if self.robot in ("icub", "kuka_lwr4") else ""
        train, hold = split = self._split(len(X), rng)
        self._fit_features(poses_to_features(X), rng, split)
        self.wrist_offset_ = wrist_offset(self.robot, self.chain)
        W = wrist_points(X, self.wrist_offset_)
        if len(train) < Kw:
            raise ValueError(f"wrist_components={Kw} is larger than the training poses ({len(train)})")
        self.wrist_gmm_ = GaussianMixture(Kw, covariance_type=self.covariance_type, reg_covar=0.1 * self.reg_covar,
                                          max_iter=self.max_iter, random_state=rng).fit(W[train])
        self.wrist_threshold_ = float(np.quantile(self.wrist_gmm_.log_likelihood(W[hold]), 1.0 - self.keep))
        return self

    def wrist_log_likelihood(self, poses) -> np.ndarray:
        """Log density of the poses' wrist centres w = p + R c under :attr:`wrist_gmm_`.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,)
        """
        check_fitted(self, "wrist_gmm_")
        P = check_poses(poses, "poses", tol=1e-4)
        return self.wrist_gmm_.log_likelihood(wrist_points(P, self.wrist_offset_))

    def contains(self, poses) -> np.ndarray:
        """Whether each pose passes both thresholds: the 9-D density and the wrist-centre density.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,) of bool
        """
        return (self.log_likelihood(poses) >= self.threshold_) & (self.wrist_log_likelihood(poses) >= self.wrist_threshold_)

    def orientation_given_position(self, position) -> GaussianMixture:
        """p(R e_x, R e_y | p): the mixture over the 6 orientation features at one position (GMR).

        Parameters
        ----------
        position : array_like (3,)

        Returns
        -------
        probmp.gmm.GaussianMixture
            Over 6 dimensions.
        """
        check_fitted(self, "gmm_")
        x = check_array(position, "position", shape=(3,))
        return self.gmm_.condition([0, 1, 2], x)

    def mean_orientation(self, positions) -> np.ndarray:
        """The GMR orientation E[(R e_x, R e_y) | p], made a rotation (Gram–Schmidt), per position.

        Parameters
        ----------
        positions : array_like (n, 3)

        Returns
        -------
        ndarray (n, 3, 3)
        """
        check_fitted(self, "gmm_")
        P = check_array(positions, "positions", shape=(None, 3))
        mean = self.gmm_.regress(P, [0, 1, 2])
        return features_to_poses(np.concatenate([P, mean], 1))[:, :3, :3]

    def position_log_likelihood(self, positions) -> np.ndarray:
        """Log density of the position marginal (any orientation).

        Parameters
        ----------
        positions : array_like (n, 3)

        Returns
        -------
        ndarray (n,)
        """
        check_fitted(self, "gmm_")
        return self.gmm_.marginal([0, 1, 2]).log_likelihood(check_array(positions, "positions", shape=(None, 3)))

    def to_state(self):
        check_fitted(self, "wrist_gmm_")
        params, arrays = self._state({"frame": self.frame_, "wrist_offset": [float(v) for v in self.wrist_offset_],
                                      "wrist_threshold": self.wrist_threshold_})
        entry, more = pack(self.wrist_gmm_, "wrist_gmm")
        params["wrist_gmm"] = entry
        return params, arrays | more

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        wrist = unpack(params.pop("wrist_gmm"), arrays, "wrist_gmm")
        if not isinstance(wrist, GaussianMixture) or wrist.n_features_in_ != 3:
            raise ValueError("model file: the wrist mixture must be a GaussianMixture over 3 coordinates")
        model = cls._from(params, arrays, ["frame", "wrist_offset", "wrist_threshold"])
        model.wrist_gmm_ = wrist
        model.wrist_offset_ = np.array(model.wrist_offset_, float)
        model.wrist_threshold_ = float(model.wrist_threshold_)
        return model


@register
class GraspableSpace(_PoseMixture):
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
        return self._fit_features(poses_to_features(X), rng)

    def to_state(self):
        return self._state({})

    @classmethod
    def from_state(cls, params, arrays):
        return cls._from(params, arrays, [])
