"""Reachable space of an arm: a Gaussian mixture over the hand poses motor babbling reaches (Fig. 6).

Report Sec. 1.2.2 (Fig. 6; Kim, Shukla & Billard, "Catching objects in flight", IEEE T-RO
2014): instead of solving inverse kinematics, the robot keeps a density of the hand poses it
can reach, learned by motor babbling (joints uniform in their limits, batched forward
kinematics), over the pose features of :mod:`robots.pose_features`, together with a 3-D
mixture of the wrist centres (:class:`ReachableSpace`'s Notes). :mod:`robots.catch_planner`
combines it with the object's :mod:`robots.graspable_space` along a predicted flight.

The module runs past 500 lines because the reachable space has three parts that share its
babbling, its held-out split and its model file: the 9-D mixture, the wrist-centre mixture
and the optional reference babbling, of poses or of arm postures with the wrist's closed-form
joint angles, optionally turned about the chain's first joint (with their numpy references,
:func:`reference_distances`, :func:`wrist_reference_distances`, :func:`wrist_violations` and
:func:`axial_rows`), and the wrist's cones that prune the compiled search (:func:`wrist_cone`).
"""

from __future__ import annotations

import functools

import numpy as np

from probmp.gmm import GaussianMixture
from probmp.io import pack, register, unpack
from probmp.validation import check_array, check_fitted, check_float, check_int, check_random_state
from robots.pose_features import PoseMixture, check_poses, features_to_poses, poses_to_features, random_rotations

__all__ = ["CHAINS", "WRIST_JOINTS", "ORIENTATION_SCALE", "babble", "wrist_offset", "wrist_points", "bic_scores",
           "outside_poses", "reference_distances", "wrist_axes", "wrist_cone", "first_axis", "axial_rows", "wrist_violations", "wrist_reference_distances",
           "ReachableSpace"]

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
#: Metres per unit of the orientation features in the distance to the babbled poses: ‖ΔR e_x‖² +
#: ‖ΔR e_y‖² is between θ² and 2θ² for a small rotation by θ, so 10° weighs as 1.7–2.5 cm.
ORIENTATION_SCALE = 0.1
#: [m] The bound of the wrist-limit reference's search when its radius is calibrated.
_WRIST_SEARCH_RADIUS = 0.05


@functools.lru_cache(maxsize=4)
def _load_robot(name: str):
    from robots.plant import load

    return load(name)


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
    T[:, :3, :3] = random_rotations(n, rng)
    T[:, :3, 3] = P
    T[:, 3, 3] = 1.0
    return T


def _scaled(Z, offset=(0.0, 0.0, 0.0)):
    """Pose features (n, 9) -> the metric of the reference check: (p + R c, s R e_x, s R e_y),
    s = ORIENTATION_SCALE, c = ``offset`` (the point of the hand frame whose position is compared)."""
    U = np.array(Z, dtype=float)
    c = np.asarray(offset, dtype=float)
    if c.any():
        ex, ey = U[:, 3:6], U[:, 6:9]
        U[:, :3] += c[0] * ex + c[1] * ey + c[2] * np.cross(ex, ey)
    U[:, 3:] *= ORIENTATION_SCALE
    return U


def reference_distances(Z, reference, radius, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Distance of each pose to its nearest babbled pose, inf beyond ``radius`` (numpy reference).

    The metric is Euclidean on (p + R c, s R e_x, s R e_y) with s = :data:`ORIENTATION_SCALE`
    and c = ``offset`` (:class:`ReachableSpace` compares wrist centres, c = ``wrist_offset_``); a
    k-d tree (``scipy.spatial.cKDTree``) answers it. :meth:`ReachableSpace.reference_distance` is
    the compiled grid search of :mod:`robots._reachable_space_kernels` over the same metric.

    Parameters
    ----------
    Z : array_like (m, 9)
        Pose features (:func:`robots.pose_features.poses_to_features`).
    reference : array_like (n, 9)
        Babbled poses already in the metric (:func:`_scaled` with the same ``offset``).
    radius : float
        [m]
    offset : array_like (3,)
        c, the point of the hand frame whose position is compared (default the hand frame's origin).

    Returns
    -------
    ndarray (m,)
    """
    from scipy.spatial import cKDTree

    Z = check_array(Z, "Z", shape=(None, 9))
    ref = check_array(reference, "reference", shape=(None, 9))
    c = check_array(offset, "offset", shape=(3,))
    r = float(radius)
    if not r > 0:
        raise ValueError(f"radius must be > 0 (inf: no bound), got {radius!r}")
    d, _ = cKDTree(ref).query(_scaled(Z, c), distance_upper_bound=r)
    return d



@functools.lru_cache(maxsize=8)
def _wrist_axes(robot: str, chain: str) -> tuple:
    rob = _load_robot(robot)
    idx = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)]]
    wrist = idx[-WRIST_JOINTS[(robot, chain)]:]
    q = np.clip(np.zeros(rob.n_q), rob.lower, rob.upper)
    q[wrist] = 0.0
    R0 = rob.fk(q[None])[0, :3, :3]
    axes = []
    for j in wrist:  # the rotation of the hand frame by a small turn of one joint: exp(ε [a]) = R0ᵀ R(ε)
        qe = q.copy()
        qe[j] = 1e-6
        W = R0.T @ rob.fk(qe[None])[0, :3, :3]
        axes.append(np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2e-6)
    A = np.array(axes)
    return tuple(map(tuple, A / np.linalg.norm(A, axis=1)[:, None]))


def wrist_axes(robot: str, chain: str) -> np.ndarray:
    """The wrist joints' axes in the hand frame at zero wrist angles (the product of exponentials).

    For the spherical wrist of :func:`wrist_offset`, the hand orientation at arm joints q_a and
    wrist angles (θ₁, θ₂, θ₃) is R(q_a, θ) = R(q_a, 0) exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃]),
    the a_i fixed unit axes (the body-frame product of exponentials: the joints after the first
    wrist joint move with it). Found by turning each joint by 10⁻⁶ rad.

    Parameters
    ----------
    robot : {"icub", "kuka_lwr4"}
    chain : str
        A chain of :data:`CHAINS`.

    Returns
    -------
    ndarray (3, 3)
        a₁, a₂, a₃ (rows).
    """
    if (robot, chain) not in CHAINS:
        raise ValueError(f"robot and chain must be one of {sorted(CHAINS)}, got {(robot, chain)!r}")
    return np.array(_wrist_axes(robot, chain))


def _perpendicular(a):
    """A unit vector ⊥ a (3,) (the reference vector of the last wrist angle)."""
    p = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    return p / np.linalg.norm(p)


def _angles_about(w, u, v):
    """Angles θ (n,) of the rotations about the unit axis w taking u's projection ⊥ w to v's (subproblem 1)."""
    u = u - (u @ w)[..., None] * w
    v = v - (v @ w)[..., None] * w
    return np.arctan2(np.cross(u, v) @ w, np.einsum("...i,...i->...", u, v))


def _unrotated(w, th, x):
    """rot(w, −θ) x (Rodrigues), rows x (n, 3)."""
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    return x * c - np.cross(w, x) * s + w * ((x @ w)[:, None] * (1.0 - c))


def _turned(th, lo, hi):
    """Angles θ + 2πk (k = −1, 0, 1) nearest [lo, hi] (the first of ties), and how far [rad] they lie outside."""
    x = th[..., None] + 2.0 * np.pi * np.array([-1.0, 0.0, 1.0])
    v = np.maximum(np.maximum(lo - x, x - hi), 0.0)
    k = v.argmin(-1)[..., None]
    return np.take_along_axis(x, k, -1)[..., 0], np.take_along_axis(v, k, -1)[..., 0]


def _outside(th, lo, hi):
    """How far [rad] angles θ lie outside [lo, hi] at their nearest turn (k = −1, 0, 1)."""
    return _turned(th, lo, hi)[1]


def wrist_violations(W, axes, lower, upper, return_angles: bool = False):
    """How far [rad] the wrist joints must leave their limits to turn the hand by W (numpy reference).

    W = exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃]) (:func:`wrist_axes`) in closed form: W a₃ =
    exp(θ₁ [a₁]) exp(θ₂ [a₂]) a₃ gives θ₁, θ₂ (Paden–Kahan subproblem 2: two solutions, none when
    the axes cannot reach W a₃), then θ₃ from exp(θ₃ [a₃]) = exp(−θ₂ [a₂]) exp(−θ₁ [a₁]) W (subproblem 1).
    :func:`robots._reachable_space_kernels.wrist_violation` is the compiled twin.

    Parameters
    ----------
    W : array_like (n, 3, 3)
        Wrist rotations R(q_a, 0)ᵀ R, R the hand orientation wanted.
    axes : array_like (3, 3)
    lower, upper : array_like (3,)
        The wrist joints' limits [rad].

    return_angles : bool
        Also return that solution's angles.

    Returns
    -------
    ndarray (n,)
        The smaller over the two solutions of the largest joint's distance outside its limits
        (any turn of 2π): 0 where the wrist reaches W inside its limits, inf where it cannot at all.
    angles : ndarray (n, 3), only with ``return_angles``
        (θ₁, θ₂, θ₃) of that solution, each at its turn nearest its limits (NaN without a solution).
    """
    W = check_array(W, "W", shape=(None, 3, 3))
    w1, w2, w3 = A = check_array(axes, "axes", shape=(3, 3))
    if np.abs(np.sqrt((A * A).sum(1)) - 1.0).max() > 1e-6 or abs(w1 @ w2) > 1.0 - 1e-6:
        raise ValueError("axes must be unit vectors, the first two not parallel")
    lo, hi = check_array(lower, "lower", shape=(3,)), check_array(upper, "upper", shape=(3,))
    perp = _perpendicular(w3)
    q = W @ w3
    c12, c23 = w1 @ w2, w2 @ w3
    n12 = np.cross(w1, w2)
    den = c12 * c12 - 1.0
    a = (c12 * c23 - q @ w1) / den
    b = (c12 * (q @ w1) - c23) / den
    g2 = (1.0 - a * a - b * b - 2.0 * a * b * c12) / (n12 @ n12)
    g = np.sqrt(np.maximum(g2, 0.0))
    best, angles = np.full(len(W), np.inf), np.full((len(W), 3), np.nan)
    for sgn in (1.0, -1.0):
        z = a[:, None] * w1 + b[:, None] * w2 + sgn * g[:, None] * n12
        t2 = _angles_about(w2, np.broadcast_to(w3, z.shape), z)
        t1 = _angles_about(w1, z, q)
        x = _unrotated(w2, t2, _unrotated(w1, t1, W @ perp))
        t3 = _angles_about(w3, np.broadcast_to(perp, x.shape), x)
        (t1, v1), (t2, v2), (t3, v3) = _turned(t1, lo[0], hi[0]), _turned(t2, lo[1], hi[1]), _turned(t3, lo[2], hi[2])
        v = np.maximum(np.maximum(v1, v2), v3)
        angles = np.where((v < best)[:, None], np.stack([t1, t2, t3], 1), angles)
        best = np.minimum(best, v)
    none = g2 < -1e-9
    best = np.where(none, np.inf, best)
    if return_angles:
        return best, np.where(none[:, None], np.nan, angles)
    return best


def wrist_cone(axes, lower, upper, tol: float = 0.0, step: float = np.radians(0.5)) -> np.ndarray:
    """Two cones that every wrist rotation inside the limits (± ``tol``) satisfies: a necessary condition
    of :func:`wrist_violations` ≤ ``tol``, tested before the closed form.

    For W = exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃]): W a₃ = exp(θ₁ [a₁]) exp(θ₂ [a₂]) a₃ depends on
    (θ₁, θ₂) alone and Wᵀ a₁ = exp(−θ₃ [a₃]) exp(−θ₂ [a₂]) a₁ on (θ₂, θ₃) alone, so a rotation W with
    W a₃ · d₀ < cos α or Wᵀ a₁ · d₁ < cos β has no solution inside the limits; the compiled reference
    search (:mod:`robots._reachable_space_kernels`) skips those postures. Each axis d is the
    normalised mean of the directions on a grid of the two angles with spacing ≤ ``step``, its
    angle their largest from d plus ``step`` (a turn by δ about a unit axis moves a direction by at
    most δ, so no direction between the grid points lies farther out).

    Parameters
    ----------
    axes : array_like (3, 3)
        :func:`wrist_axes`.
    lower, upper : array_like (3,)
        The wrist joints' limits [rad].
    tol : float
        [rad], as :func:`wrist_violations`' threshold.
    step : float
        [rad]

    Returns
    -------
    ndarray (8,)
        (d₀, cos α, d₁, cos β); a cosine −2 (no test) where its angle reaches π.
    """
    w1, w2, w3 = check_array(axes, "axes", shape=(3, 3))
    lo, hi = check_array(lower, "lower", shape=(3,)), check_array(upper, "upper", shape=(3,))
    tol = check_float(tol, "tol", minimum=0.0)
    step = check_float(step, "step", minimum=1e-4, maximum=0.1)
    out = []
    for (i, j), (u, v), x, sgn in (((0, 1), (w1, w2), w3, 1.0), ((1, 2), (w2, w3), w1, -1.0)):
        span = np.array([hi[i] - lo[i], hi[j] - lo[j]]) + 2.0 * tol
        if (span >= 2.0 * np.pi).any():
            out += [1.0, 0.0, 0.0, -2.0]
            continue
        ti, tj = (np.linspace(lo[k] - tol, hi[k] + tol, int(np.ceil(sp / step)) + 1) for k, sp in zip((i, j), span))
        Ti, Tj = (t.ravel() for t in np.meshgrid(ti, tj))
        X = np.broadcast_to(x, (Ti.size, 3)).copy()
        # W a₃ = rot(a₁, θ₁) rot(a₂, θ₂) a₃;  Wᵀ a₁ = rot(a₃, −θ₃) rot(a₂, −θ₂) a₁
        D = _unrotated(u, -Ti, _unrotated(v, -Tj, X)) if sgn > 0 else _unrotated(v, Tj, _unrotated(u, Ti, X))
        d = D.mean(0)
        d /= np.linalg.norm(d)
        ang = np.arccos(np.clip(D @ d, -1.0, 1.0)).max() + step + 1e-9
        out += [*d, np.cos(ang) if ang < np.pi else -2.0]
    return np.array(out)


@functools.lru_cache(maxsize=8)
def _cone(axes: tuple, lower: tuple, upper: tuple, tol: float) -> np.ndarray:
    """:func:`wrist_cone` of hashable arguments, computed once per reference (read-only)."""
    out = wrist_cone(np.reshape(axes, (3, 3)), lower, upper, tol)
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=8)
def _first_axis(robot: str, chain: str) -> tuple:
    rob = _load_robot(robot)
    idx = [rob.joint_names.index(j) for j in CHAINS[(robot, chain)]]
    rng = np.random.default_rng(0)
    Q = np.tile(rob.home, (20, 1))
    Q[:, idx] = rng.uniform(rob.lower[idx], rob.upper[idx], (20, len(idx)))
    Q2 = Q.copy()
    Q2[:, idx[0]] += 0.3
    G = rob.fk(Q2) @ np.linalg.inv(rob.fk(Q))  # the first joint's turn as a motion of the world frame
    R, t = G[0, :3, :3], G[0, :3, 3]
    a = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    a /= np.linalg.norm(a)
    p0 = np.linalg.lstsq(np.eye(3) - R, t, rcond=None)[0]
    e1 = _perpendicular(a)
    resid = max(np.abs(G - G[0]).max(), abs(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)) - 0.3), abs(t @ a))
    if resid > 1e-9:
        raise ValueError(f"the first joint of {robot}'s {chain} is not a revolute joint fixed to the base (residual {resid:.2g})")
    return tuple(map(tuple, (p0, a, e1, np.cross(a, e1)))), (float(rob.lower[idx[0]]), float(rob.upper[idx[0]]))


def first_axis(robot: str, chain: str):
    """The chain's first joint axis, a revolute joint fixed to the base (the iCub's torso pitch, the LWR's joint 1).

    Turning it turns the whole arm rigidly, so a posture babbled at one angle of it stands for the
    one-parameter family of its turns within the joint's limits (``reference_kind="axial"``). Found
    from the motion of the hand frame when the joint turns by 0.3 rad at 20 random postures
    (ValueError when that motion depends on the other joints or is no pure rotation).

    Parameters
    ----------
    robot : {"icub", "kuka_lwr4"}
    chain : str
        A chain of :data:`CHAINS`.

    Returns
    -------
    frame : ndarray (4, 3)
        Rows: a point p₀ of the axis, its unit direction a (the joint's positive sense), e₁ ⊥ a
        and e₂ = a × e₁ (the azimuth's reference).
    limits : ndarray (2,)
        The joint's lower and upper limits [rad].
    """
    if (robot, chain) not in CHAINS:
        raise ValueError(f"robot and chain must be one of {sorted(CHAINS)}, got {(robot, chain)!r}")
    frame, lim = _first_axis(robot, chain)
    return np.array(frame), np.array(lim)


def axial_rows(U, frame) -> np.ndarray:
    """Rows (wrist centre, e_x, e_y) (m, 9) turned about the first joint's axis to azimuth 0, the azimuth
    ψ appended (m, 10) (numpy reference of :func:`robots._reachable_space_kernels.axial_queries`).

    ψ = atan2(v·e₂, v·e₁), v the wrist centre's offset from p₀ perpendicular to a (:func:`first_axis`);
    the wrist centre becomes p₀ + h a + ρ e₁ (h its height along a, ρ its distance from the axis, both
    unchanged by the joint) and e_x, e_y are turned by −ψ about a.
    """
    U = check_array(U, "U", shape=(None, 9))
    p0, a, e1, e2 = check_array(frame, "frame", shape=(4, 3))
    d = U[:, :3] - p0
    h, psi = d @ a, np.arctan2(d @ e2, d @ e1)
    out = np.empty((len(U), 10))
    out[:, :3] = p0 + h[:, None] * a + np.hypot(d @ e1, d @ e2)[:, None] * e1
    out[:, 3:6], out[:, 6:9] = _unrotated(a, psi, U[:, 3:6]), _unrotated(a, psi, U[:, 6:9])
    out[:, 9] = psi
    return out


def wrist_reference_distances(Z, reference, radius, axes, lower, upper, offset, tol: float = 0.0,
                              frame=None, axis_limits=None, return_witness: bool = False):
    """Distance of each pose's wrist centre to the nearest babbled arm posture that reaches it within
    the wrist's limits, inf beyond ``radius`` (numpy reference of the ``"wrist"`` reference check).

    A babbled posture j of the joints before the wrist (:class:`ReachableSpace`'s Notes) has a
    wrist centre w_j and the hand orientation R_j at zero wrist angles; pose (p, R) counts it when
    ‖p + R c − w_j‖ ≤ ``radius`` and :func:`wrist_violations` of R_jᵀ R is ≤ ``tol``. A k-d tree
    (``scipy.spatial.cKDTree``) over the w_j; :meth:`ReachableSpace.reference_distance` is the
    compiled grid search (:mod:`robots._reachable_space_kernels`).

    Parameters
    ----------
    Z : array_like (m, 9)
        Pose features (:func:`robots.pose_features.poses_to_features`).
    reference : array_like (n, 12) or (n, 13)
        Rows (w_j, R_j row by row); or the axial reference (``reference_kind="axial"``): each
        posture turned about the first joint's axis to azimuth 0, its azimuth ψ_j appended; a
        pose then counts posture j when, turned the same way (:func:`axial_rows`), it passes the
        test above and the first joint's turn ψ − ψ_j lies within ``axis_limits``.
    radius : float
        [m]
    axes : array_like (3, 3)
        :func:`wrist_axes`.
    lower, upper : array_like (3,)
        The wrist joints' limits [rad].
    offset : array_like (3,)
        c, the wrist centre in the hand frame (:func:`wrist_offset`).
    tol : float
        [rad]
    frame, axis_limits : array_like (4, 3) and (2,), optional
        :func:`first_axis`, with the axial reference.
    return_witness : bool
        Also return the counted posture of the smallest row (the one the compiled grid search finds
        first, its reference sorted by cell: :func:`robots._reachable_space_kernels.first_wrist_witness`).

    Returns
    -------
    ndarray (m,)
    witness : ndarray (m, 5), only with ``return_witness``
        Its row in ``reference``, the wrist angles θ₁, θ₂, θ₃ from it to the pose's orientation
        (:func:`wrist_violations`) and, with the axial reference, the first joint's turn ψ − ψ_j
        (NaN without); NaN rows where none lies within ``radius``.
    """
    from scipy.spatial import cKDTree

    Z = check_array(Z, "Z", shape=(None, 9))
    ref = check_array(reference, "reference", shape=(None, None))
    if ref.shape[1] not in (12, 13) or (ref.shape[1] == 13) != (frame is not None and axis_limits is not None):
        raise ValueError(f"reference must have 12 columns, or 13 with frame and axis_limits, got {ref.shape[1]}")
    c = check_array(offset, "offset", shape=(3,))
    r = float(radius)
    if not r > 0:
        raise ValueError(f"radius must be > 0 (inf: no bound), got {radius!r}")
    P = features_to_poses(Z)
    w = P[:, :3, 3] + P[:, :3, :3] @ c
    if ref.shape[1] == 13:
        A = axial_rows(np.concatenate([w, Z[:, 3:]], 1), frame)
        P, w, psi = features_to_poses(np.concatenate([A[:, :3], A[:, 3:9]], 1)), A[:, :3], A[:, 9]
        alo, ahi = check_array(axis_limits, "axis_limits", shape=(2,))
    out, witness = np.full(len(Z), np.inf), np.full((len(Z), 5), np.nan)
    for i, js in enumerate(cKDTree(ref[:, :3]).query_ball_point(w, r) if np.isfinite(r) else
                           [np.arange(len(ref))] * len(Z)):
        js = np.asarray(js, dtype=int)
        if ref.shape[1] == 13:
            js = js[_outside(psi[i] - ref[js, 12], alo, ahi) <= 0.0]
        if js.size == 0:
            continue
        W = np.einsum("nji,jk->nik", ref[js, 3:12].reshape(-1, 3, 3), P[i, :3, :3])
        v, angles = wrist_violations(W, axes, lower, upper, return_angles=True)
        ok = v <= tol
        if ok.any():
            out[i] = np.sqrt(((ref[js[ok], :3] - w[i]) ** 2).sum(1)).min()
            j = int(np.argmin(js[ok]))
            witness[i, :4] = js[ok][j], *angles[ok][j]
            if ref.shape[1] == 13:
                witness[i, 4] = _turned(psi[i] - ref[js[ok][j], 12], alo, ahi)[0]
    return (out, witness) if return_witness else out


@register
class ReachableSpace(PoseMixture):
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
    n_reference : int
        Poses of a second, dense babbling kept as the non-parametric reachability check (see
        Notes); 0 (default): none, :meth:`contains` and the catch planner use the mixtures only.
    reference_keep : float in [0.5, 1)
        The check's radius keeps this fraction of the held-out poses (their distance to the
        nearest reference pose).
    reference_kind : {"pose", "wrist", "axial"}
        What the reference babbling keeps (see Notes): ``"pose"`` (default) the babbled hand
        poses, compared in the metric (w, s R e_x, s R e_y); ``"wrist"`` the postures of the
        joints before the wrist, a pose counting one when its wrist centre lies within the
        radius and the wrist turns the hand from that posture to the pose's orientation inside
        the wrist joints' limits (closed form, :func:`wrist_violations`); ``"axial"`` the same,
        each posture standing for all its turns about the chain's first joint within that
        joint's limits (:func:`first_axis`).
    reference_tolerance : float in [0, 0.5]
        With ``reference_kind`` "wrist" or "axial": how far [rad] the wrist angles may leave their limits
        (the hand then turns short of the pose by at most about that angle).

    Attributes
    ----------
    gmm_ : probmp.gmm.GaussianMixture
        The mixture over z = (p, R e_x, R e_y) (9,) (:mod:`robots.pose_features`).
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
    reference_ : ndarray (n_reference, 9), (n_reference, 12) or (n_reference, 13) float32
        With ``n_reference`` > 0: the reference poses as (w, s R e_x, s R e_y), w = p + R c their
        wrist centres, s = :data:`ORIENTATION_SCALE` (``reference_kind`` "pose"); or the arm
        postures as (w, R₀ row by row), R₀ the hand orientation at zero wrist angles ("wrist");
        or those postures (the first joint at zero) turned about its axis to azimuth 0, their
        azimuth ψ appended ("axial", :func:`axial_rows`).
    wrist_axes_ : ndarray (3, 3)
        :func:`wrist_axes` (with ``reference_kind`` "wrist").
    wrist_limits_ : ndarray (2, 3)
        The wrist joints' lower and upper limits [rad] (with ``reference_kind`` "wrist").
    reference_radius_ : float
        The radius [m] of the check (the held-out ``reference_keep``-quantile of the distances).
    first_axis_ : ndarray (4, 3)
        :func:`first_axis`'s frame (with ``reference_kind`` "axial").
    first_limits_ : ndarray (2,)
        The first joint's limits [rad] (with ``reference_kind`` "axial").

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

    **Why a non-parametric check beside the mixtures.** For the iCub's arm with the torso
    (10 joints) neither mixture resolves which *orientations* are reached at a position near
    the edge of the workspace: on the planner's candidate grasp poses along throws (labelled
    by DLS IK) the gates that keep 90% of the reachable poses accept unreachable ones in
    7–30% of the throws the planner calls catchable. With ``n_reference`` > 0 a pose is also
    required to have a babbled pose within ``reference_radius_`` in the metric
    (w, s R e_x, s R e_y), w = p + R c the wrist centre (:func:`reference_distances`; a grid
    search, no IK): the babbling itself is the reachable set, and a pose that close to a
    reached one is reached. The wrist centre, not the hand position, enters because the
    position the arm must reach is the wrist's (the hand position also moves with the
    orientation): on 3805 grasp poses along 200 throws toward the iCub (labelled by DLS IK, 4
    restarts; 5·10⁶ reference poses), accepting 60% (70%) of the reachable ones, the check is
    right on 96.2% (93.8%) of the poses it accepts with wrist centres, 93.3% (89.5%) with hand
    positions. The
    mixtures still rank the candidates and discard most of them cheaply; the planner checks
    the few best that pass them.

    **The wrist-limit reference** (``reference_kind="wrist"``). The pose metric above needs a
    babbled pose near the wanted one in all six dimensions, and its radius (3.3 cm for the iCub
    with 5·10⁶ poses) is coarse exactly where the wrist's joint limits decide. With a spherical
    wrist the hand orientation is R = R₀(q_a) exp(θ₁ [a₁]) exp(θ₂ [a₂]) exp(θ₃ [a₃])
    (:func:`wrist_axes`), R₀ that of the joints q_a before the wrist, and the wrist centre
    depends on q_a alone: so the reference babbles q_a only (the wrist at zero), keeps
    (w, R₀) per posture — a 3-D set, dense at a fraction of the radius — and a pose is reached
    when a posture's wrist centre lies within the radius of its own and the wrist angles that
    turn R₀ into R, solved in closed form, lie inside the limits. The orientation is then
    reached exactly from that posture, the position within the radius; the radius is the
    held-out ``reference_keep`` quantile of the same distance for babbled poses.

    **The axial reference** (``reference_kind="axial"``). The chain's first joint (the iCub's
    torso pitch, the LWR's joint 1) is a revolute joint fixed to the base, so turning it by φ
    turns the whole arm rigidly about its axis (:func:`first_axis`): the wrist centre's height
    h along the axis and its distance ρ from it do not change, its azimuth ψ grows by φ, and R₀
    is turned by rot(a, φ). The reference babbles the other joints before the wrist (the first
    at zero) and keeps each posture turned to azimuth 0, with its azimuth ψ_j; a pose is turned
    the same way (its own azimuth ψ) and counts posture j when the first joint's turn ψ − ψ_j
    lies inside its limits and the test above holds. Each stored posture so stands for a
    one-parameter family, and the search runs in (ρ, h): with 5·10⁶ postures the iCub's radius
    (the held-out 99.5% quantile) is 3.1 mm instead of 12.8 mm.
    """

    def __init__(self, robot="icub", chain="right_arm", n_components=10, n_samples=20000, holdout=0.2,
                 keep=0.99, covariance_type="full", reg_covar=1e-4, max_iter=200, random_state=None,
                 wrist_components=20, n_reference=0, reference_keep=0.95, reference_kind="pose",
                 reference_tolerance=0.0):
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
        self.n_reference = n_reference
        self.reference_keep = reference_keep
        self.reference_kind = reference_kind
        self.reference_tolerance = reference_tolerance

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
        train, hold = split = self.split_holdout(len(X), rng)
        self.fit_features(poses_to_features(X), rng, split)
        self.wrist_offset_ = wrist_offset(self.robot, self.chain)
        W = wrist_points(X, self.wrist_offset_)
        if len(train) < Kw:
            raise ValueError(f"wrist_components={Kw} is larger than the training poses ({len(train)})")
        self.wrist_gmm_ = GaussianMixture(Kw, covariance_type=self.covariance_type, reg_covar=0.1 * self.reg_covar,
                                          max_iter=self.max_iter, random_state=rng).fit(W[train])
        self.wrist_threshold_ = float(np.quantile(self.wrist_gmm_.log_likelihood(W[hold]), 1.0 - self.keep))
        n_ref = check_int(self.n_reference, "n_reference", minimum=0, maximum=10**7)
        if n_ref:
            if not 0.5 <= self.reference_keep < 1.0:
                raise ValueError(f"reference_keep must be in [0.5, 1), got {self.reference_keep!r}")
            c = self.wrist_offset_
            if self.reference_kind in ("wrist", "axial"):
                check_float(self.reference_tolerance, "reference_tolerance", minimum=0.0, maximum=0.5)
                self._set_wrist_limits()
                ref, joints = self._arm_postures(n_ref, rng)
                self._set_reference(ref, np.inf)  # the grid of the distances' search
                d = self.reference_distance(X[hold], radius=_WRIST_SEARCH_RADIUS)
                if not np.isfinite(np.quantile(d, self.reference_keep)):
                    raise ValueError(f"n_reference={n_ref} arm postures leave more than 1 - reference_keep of the "
                                     f"held-out poses farther than {_WRIST_SEARCH_RADIUS} m: babble more")
                self._set_reference(ref, float(np.quantile(d, self.reference_keep)), joints)
            elif self.reference_kind == "pose":
                ref = _scaled(poses_to_features(babble(self.robot, self.chain, n_ref, random_state=rng)[1]), c)
                d = reference_distances(poses_to_features(X[hold]), ref, np.inf, c)
                self._set_reference(ref, float(np.quantile(d, self.reference_keep)))
            else:
                raise ValueError(f"reference_kind must be 'pose', 'wrist' or 'axial', got {self.reference_kind!r}")
        else:
            for name in ("reference_", "reference_radius_", "_grid", "wrist_axes_", "wrist_limits_", "first_axis_",
                         "first_limits_", "reference_joints_", "_layout"):
                self.__dict__.pop(name, None)
        return self

    def _set_wrist_limits(self):
        rob = _load_robot(self.robot)
        wrist = [rob.joint_names.index(j) for j in CHAINS[(self.robot, self.chain)][-WRIST_JOINTS[(self.robot, self.chain)]:]]
        self.wrist_axes_ = wrist_axes(self.robot, self.chain)
        self.wrist_limits_ = np.array([rob.lower[wrist], rob.upper[wrist]])
        if self.reference_kind == "axial":
            self.first_axis_, self.first_limits_ = first_axis(self.robot, self.chain)

    def _arm_postures(self, n, rng):
        """(n, 12) rows (w, R₀ row by row) of babbled postures of the joints before the wrist (the wrist at zero);
        axial (n, 13): the first joint at zero, each row turned about its axis to azimuth 0 (:func:`axial_rows`);
        and their joint angles (n, n_arm) float32 (:meth:`postures`; axial: without the first joint)."""
        rob = _load_robot(self.robot)
        names = CHAINS[(self.robot, self.chain)]
        arm = [rob.joint_names.index(j) for j in names[:-WRIST_JOINTS[(self.robot, self.chain)]]]
        wrist = [rob.joint_names.index(j) for j in names[-WRIST_JOINTS[(self.robot, self.chain)]:]]
        axial = self.reference_kind == "axial"
        if axial:
            arm, wrist = arm[1:], wrist + arm[:1]
        out, joints = np.empty((n, 13 if axial else 12)), np.empty((n, len(arm)), np.float32)
        for s in range(0, n, 500000):  # batched forward kinematics in chunks (memory)
            m = min(500000, n - s)
            Q = np.tile(rob.home, (m, 1))
            Q[:, arm] = rng.uniform(rob.lower[arm], rob.upper[arm], size=(m, len(arm)))
            Q[:, arm] = joints[s:s + m] = Q[:, arm]  # the stored (float32) angles are the posture's
            Q[:, wrist] = 0.0
            X = rob.fk(Q)
            out[s:s + m, :3] = X[:, :3, 3] + X[:, :3, :3] @ self.wrist_offset_
            out[s:s + m, 3:12] = X[:, :3, :3].reshape(m, 9)
            if axial:  # the rows of R₀ are turned as its columns e_x, e_y, e_z: transpose, turn, transpose back
                Rt = X[:, :3, :3]
                A = axial_rows(np.concatenate([out[s:s + m, :3], Rt[:, :, 0], Rt[:, :, 1]], 1), self.first_axis_)
                ez = np.cross(A[:, 3:6], A[:, 6:9])
                out[s:s + m, :3] = A[:, :3]
                out[s:s + m, 3:12] = np.stack([A[:, 3:6], A[:, 6:9], ez], 2).reshape(m, 9)
                out[s:s + m, 12] = A[:, 9]
        return out, joints

    def _set_reference(self, ref, radius, joints=None):
        """Sort the reference by the cells of a position grid of side ``radius`` / 2 (the kernels' layout;
        a query visits the 5³ cells around its own, 15.6 r³ of positions instead of 27 r³ with cells of side r).
        The wrist-limit reference (12 columns), whose radius is a few millimetres, takes cells of side r (fewer
        cells: its grid's offsets would otherwise outweigh the points), and of :data:`_WRIST_SEARCH_RADIUS` for an
        infinite radius (the calibration's search). ``joints`` (n, n_arm), optional: the postures' joint angles
        (:meth:`postures`), sorted the same way."""
        from robots import _reachable_space_kernels as kern

        ref = np.asarray(ref, np.float64)
        cell = 0.5 * radius if ref.shape[1] == 9 else (radius if np.isfinite(radius) else _WRIST_SEARCH_RADIUS)
        lo = ref[:, :3].min(0)
        dims = (np.floor((ref[:, :3].max(0) - lo) / cell) + 1).astype(np.int64)
        ids = kern.cell_ids(ref, lo, cell, dims)
        order = np.argsort(ids, kind="stable")
        self.reference_ = np.ascontiguousarray(ref[order], dtype=np.float32)
        self.reference_radius_ = radius
        # the wrist-limit references' postures' joint angles, in the same order (None: not kept, e.g. older files)
        self.reference_joints_ = None if joints is None else np.ascontiguousarray(joints[order], dtype=np.float32)
        # witness_configurations' layout: home, the stored joints' indices, the wrist's, the axial first joint's (-1)
        rob = _load_robot(self.robot)
        idx = np.array([rob.joint_names.index(n) for n in CHAINS[(self.robot, self.chain)]], np.int64)
        nw = WRIST_JOINTS[(self.robot, self.chain)]
        axial = ref.shape[1] == 13
        self._layout = (rob.home.astype(float), idx[1 if axial else 0:-nw], idx[-nw:] if ref.shape[1] >= 12 else None,
                        int(idx[0]) if axial else -1)
        self._grid = (np.searchsorted(ids[order], np.arange(int(np.prod(dims)) + 1)), lo, cell, dims)

    @property
    def reference_grid(self):
        """The reference check's arguments of :mod:`robots._reachable_space_kernels`:
        (kind, scale, points, starts, lo, cell, dims, radius, axes, perp, lower, upper, tolerance, cone, frame,
        axis limits), kind 0 for the pose metric (the last eight unused), 1 for the wrist limits, 2 for the
        axial reference (cone: :func:`wrist_cone`); None without a reference."""
        if getattr(self, "reference_", None) is None:
            return None
        starts, lo, cell, dims = self._grid
        if self.reference_.shape[1] >= 12:
            A, (wlo, whi) = self.wrist_axes_, self.wrist_limits_
            axial = self.reference_.shape[1] == 13
            tol = float(self.reference_tolerance)
            return (2 if axial else 1, 1.0, self.reference_, starts, lo, cell, dims, self.reference_radius_, A,
                    _perpendicular(A[2]), wlo, whi, tol, _cone(tuple(A.ravel()), tuple(wlo), tuple(whi), tol),
                    self.first_axis_ if axial else np.zeros((4, 3)), self.first_limits_ if axial else np.zeros(2))
        return (0, ORIENTATION_SCALE, self.reference_, starts, lo, cell, dims, self.reference_radius_, np.eye(3),
                np.zeros(3), np.zeros(3), np.zeros(3), 0.0, np.array([1.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, -2.0]), np.zeros((4, 3)),
                np.zeros(2))

    def reference_distance(self, poses, radius=None) -> np.ndarray:
        """Distance [m] of each pose to its nearest reference (babbled) pose, inf beyond ``reference_radius_``.

        With ``reference_kind`` "wrist": of its wrist centre to the nearest reference arm
        posture's from which the wrist reaches its orientation inside the limits.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)
        radius : float, optional
            The bound [m] instead of ``reference_radius_``.

        Returns
        -------
        ndarray (n,)
        """
        from robots import _reachable_space_kernels as kern

        check_fitted(self, "reference_")
        kind, s, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone, frame, alim = self.reference_grid
        r = r if radius is None else float(radius)
        Z = self.features(poses)
        U = _scaled(Z, self.wrist_offset_)
        U[:, 3:] = Z[:, 3:]  # the kernels scale the orientation features themselves
        if kind == 2:
            return kern.nearest_wrist_within(kern.axial_queries(U, frame), pts, starts, lo, cell, dims, r, A, perp,
                                             wlo, whi, tol, cone, alim[0], alim[1])
        if kind == 1:
            return kern.nearest_wrist_within(U, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone)
        return kern.nearest_within(U, s, pts, starts, lo, cell, dims, r)

    def postures(self, poses, compiled: bool = True) -> np.ndarray:
        """A witness of each pose's reference check: the robot's configuration from a counted posture.

        With ``reference_kind`` "wrist" or "axial": the first stored posture (in the reference's order)
        of the joints before the wrist whose wrist centre lies within ``reference_radius_`` of the pose's
        and from which the wrist reaches its orientation inside the limits (:meth:`reference_distance`;
        the one the catch planner's stage 3 finds), with the first joint turned by ψ − ψ_j (axial) and the
        wrist at its closed-form angles (:func:`wrist_violations`): :meth:`witness_configurations`. Its
        forward kinematics gives the pose's orientation and its wrist centre within the radius, inside
        the joint limits (``reference_tolerance`` 0): a start for IK, the evidence that the check found.

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)
        compiled : bool
            The compiled grid search (:func:`robots._reachable_space_kernels.first_wrist_witness`) or
            the numpy reference (:func:`wrist_reference_distances`, a k-d tree).

        Returns
        -------
        ndarray (n, n_q)
            NaN rows where no posture passes (all NaN when the reference keeps no joint angles).
        """
        from robots import _reachable_space_kernels as kern

        check_fitted(self, "reference_")
        if self.reference_.shape[1] < 12:
            raise ValueError("postures needs a wrist-limit reference (reference_kind 'wrist' or 'axial')")
        Z = self.features(poses)
        kind, _, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone, frame, alim = self.reference_grid
        if compiled:
            U = _scaled(Z, self.wrist_offset_)
            U[:, 3:] = Z[:, 3:]  # rows (wrist centre, e_x, e_y)
            if kind == 2:
                U = kern.axial_queries(U, frame)
            W = kern.first_wrist_witness(U, pts, starts, lo, cell, dims, r, A, perp, wlo, whi, tol, cone, alim[0],
                                         alim[1])
        else:
            _, W = wrist_reference_distances(Z, pts, r, A, wlo, whi, self.wrist_offset_, tol,
                                             frame if kind == 2 else None, alim if kind == 2 else None,
                                             return_witness=True)
        return self.witness_configurations(W)

    def witness_configurations(self, witness) -> np.ndarray:
        """Configurations (n, n_q) of reference points: rows (index into ``reference_``, wrist angles θ₁, θ₂, θ₃,
        first-joint angle or NaN) (n, 5) as :func:`wrist_reference_distances` (``return_witness``) gives them;
        one row (5,) gives one configuration (n_q,).

        ``home`` with the joints before the wrist at the point's stored angles, the wrist at θ and, with the
        axial reference, the chain's first joint at the given angle; NaN rows where the index is NaN, all NaN
        when the reference keeps no joint angles (model files before them).
        """
        check_fitted(self, "reference_")
        home, arm, wrist, first = self._layout  # set with the reference (_set_reference)
        joints = self.reference_joints_
        shape = np.shape(witness)
        if len(shape) not in (1, 2) or shape[-1] != 5:
            raise ValueError(f"witness must be (5,) or (n, 5) reference-point rows, got shape {shape}")
        single = len(shape) == 1
        if single and joints is not None and wrist is not None and witness[0] == witness[0]:
            q = home.copy()  # one row (the catch planner's): the same, without the batch's overhead
            q[arm] = joints[int(witness[0])]
            q[wrist] = witness[1:4]
            if first >= 0:
                q[first] = witness[4]
            return q
        W = np.asarray(witness, dtype=float).reshape(-1, 5)
        out = np.full((len(W), home.size), np.nan)
        hit = np.flatnonzero(W[:, 0] == W[:, 0])  # not NaN
        if joints is not None and hit.size and wrist is not None:
            Q = np.tile(home, (hit.size, 1))
            Q[:, arm] = joints[W[hit, 0].astype(np.int64)]
            Q[:, wrist] = W[hit, 1:4]
            if first >= 0:
                Q[:, first] = W[hit, 4]
            out[hit] = Q
        return out[0] if single else out

    @property
    def n_joints(self) -> int:
        """Joints of the robot's configuration (the width of :meth:`postures`)."""
        return int(_load_robot(self.robot).n_q)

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
        """Whether each pose passes both thresholds: the 9-D density and the wrist-centre density
        (and, with ``n_reference`` > 0, has a reference pose within ``reference_radius_``).

        Parameters
        ----------
        poses : array_like (n, 4, 4) or (4, 4)

        Returns
        -------
        ndarray (n,) of bool
        """
        ok = (self.log_likelihood(poses) >= self.threshold_) & (self.wrist_log_likelihood(poses) >= self.wrist_threshold_)
        if getattr(self, "reference_", None) is not None:
            ok &= np.isfinite(self.reference_distance(poses))
        return ok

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
        params, arrays = self.mixture_state({"frame": self.frame_, "wrist_offset": [float(v) for v in self.wrist_offset_],
                                      "wrist_threshold": self.wrist_threshold_})
        entry, more = pack(self.wrist_gmm_, "wrist_gmm")
        params["wrist_gmm"] = entry
        if getattr(self, "reference_", None) is not None:
            params["reference_radius"] = self.reference_radius_
            params["reference_point"] = "wrist_centre"
            more["reference"] = self.reference_
            if self.reference_.shape[1] >= 12:
                more["wrist_axes"], more["wrist_limits"] = self.wrist_axes_, self.wrist_limits_
            if self.reference_.shape[1] == 13:
                more["first_axis"], more["first_limits"] = self.first_axis_, self.first_limits_
            if getattr(self, "reference_joints_", None) is not None:
                more["reference_joints"] = self.reference_joints_
        return params, arrays | more

    @classmethod
    def from_state(cls, params, arrays):
        params = dict(params)
        wrist = unpack(params.pop("wrist_gmm"), arrays, "wrist_gmm")
        radius = params.pop("reference_radius", None)
        point = params.pop("reference_point", "hand")  # files before the wrist-centre metric compared hand positions
        if not isinstance(wrist, GaussianMixture) or wrist.n_features_in_ != 3:
            raise ValueError("model file: the wrist mixture must be a GaussianMixture over 3 coordinates")
        model = cls.from_mixture_state(params, arrays, ["frame", "wrist_offset", "wrist_threshold"])
        model.wrist_gmm_ = wrist
        model.wrist_offset_ = np.array(model.wrist_offset_, float)
        model.wrist_threshold_ = float(model.wrist_threshold_)
        if radius is not None:
            ref = np.asarray(arrays["reference"])
            width = {"wrist": 12, "axial": 13}.get(model.reference_kind, 9)
            if ref.ndim != 2 or ref.shape[1] != width or not np.isfinite(ref).all() or not radius > 0:
                raise ValueError(f"model file: the reference must be finite (n, {width}) with a radius > 0")
            if width >= 12:
                model.wrist_axes_ = np.asarray(arrays["wrist_axes"], float).reshape(3, 3)
                model.wrist_limits_ = np.asarray(arrays["wrist_limits"], float).reshape(2, 3)
            if width == 13:
                model.first_axis_ = np.asarray(arrays["first_axis"], float).reshape(4, 3)
                model.first_limits_ = np.asarray(arrays["first_limits"], float).reshape(2)
            elif point == "hand":  # carry the stored hand positions to the wrist centres (same poses, same radius)
                F = np.array(ref, dtype=float)
                F[:, 3:] /= ORIENTATION_SCALE
                ref = _scaled(F, model.wrist_offset_)
            elif point != "wrist_centre":
                raise ValueError(f"model file: reference_point must be 'hand' or 'wrist_centre', got {point!r}")
            joints = None
            if width >= 12 and "reference_joints" in arrays:  # files before the witness postures have none
                joints = np.asarray(arrays["reference_joints"])
                if joints.ndim != 2 or len(joints) != len(ref) or not np.isfinite(joints).all():
                    raise ValueError(f"model file: the reference's joint angles must be finite ({len(ref)}, n_arm)")
            model._set_reference(ref, float(radius), joints)  # stored sorted: the stable sort keeps rows and joints
        return model
