"""The work cell of the learned redundancy resolution (report Sec. 2.1, Fig. 10): the KUKA LWR 4+,
an obstacle by its elbow, the teacher's elbow policy, Drake's clearance queries and test paths.

The scene (:class:`RedundancyScene`)
------------------------------------
The LWR stands at the origin; its work region is a box in front of it (−x, where its home
posture points). A permanent obstacle — by default a shelf board above the work region, at the
height of the elbow — is an axis-aligned box, registered as collision geometry in a Drake
``SceneGraph`` beside the robot's collision cylinders (:class:`Clearance`). The library's default
redundancy resolution (damped least squares with the posture task towards ``robot.home``) lifts
the elbow into the board over much of the region; the posture the teacher wants swings the
elbow sideways, under the board.

The teacher's policy (written down; the learner never sees it, nor the obstacle)
------------------------------------------------------------------------------
The end effector keeps the fixed orientation ``scene.orientation`` (the exploration's Cartesian
impedance holds it). With position and orientation fixed the wrist centre is fixed too,
w = x − d₇ R z (d₇ the flange offset), so the elbow lies on the circle of radius
r = √(L₁² − a²) around c = s + a u, u = (w − s)/‖w − s‖, a = (L₁² − L₂² + ‖w − s‖²)/(2‖w − s‖),
with s the shoulder and L₁, L₂ the upper- and forearm lengths. The teacher wants the elbow at
the point of that circle in the direction ``scene.elbow_direction`` (projected orthogonally to
u): :meth:`RedundancyScene.elbow_target`. :func:`teacher_posture` is the joint configuration
that realises it (the posture the teacher would put the arm in), used to start the exploration
and to score the learned postures.

Spatial split
-------------
The teacher explores ``scene.taught`` (boxes); the held-out boxes ``scene.heldout`` lie between
them, and :func:`sample_paths` keeps only paths whose every point is at least ``min_distance``
from every teaching sample (the split is checked against the recorded data, not assumed).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from probmp.validation import check_array, check_int, check_positive, check_random_state

__all__ = ["RedundancyScene", "default_scene", "reconfigured_scene", "Clearance", "teacher_posture",
           "arm_geometry", "sample_paths"]

#: frames of the LWR model used by the scene: shoulder, elbow, wrist centre, flange
SHOULDER, ELBOW, WRIST, FLANGE = "link_2", "link_4", "link_6", "ee"

_DOWN = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])  # flange z pointing down


def _box(lo, hi, name):
    lo = check_array(lo, f"{name} lower corner", shape=(3,))
    hi = check_array(hi, f"{name} upper corner", shape=(3,))
    if np.any(hi <= lo):
        raise ValueError(f"{name} must have lower < upper on every axis, got {lo} and {hi}")
    return np.stack([lo, hi])


@dataclass
class RedundancyScene:
    """The work cell: obstacle box, the teacher's elbow policy, the taught and held-out regions.

    Attributes
    ----------
    obstacle_center, obstacle_size : ndarray (3,)
        Centre [m] and full extents [m] of the axis-aligned obstacle box.
    elbow_direction : ndarray (3,)
        The teacher's preferred elbow direction (unit vector; see the module docstring).
    orientation : ndarray (3, 3)
        The end effector's orientation held during teaching and in the teacher's posture.
    taught, heldout : ndarray (k, 2, 3)
        Boxes (lower and upper corners) of the taught and held-out regions.
    name : str
    """

    obstacle_center: np.ndarray
    obstacle_size: np.ndarray
    elbow_direction: np.ndarray
    taught: np.ndarray
    heldout: np.ndarray
    orientation: np.ndarray = field(default_factory=lambda: _DOWN.copy())
    name: str = "scene"

    def __post_init__(self):
        self.obstacle_center = check_array(self.obstacle_center, "obstacle_center", shape=(3,))
        self.obstacle_size = check_array(self.obstacle_size, "obstacle_size", shape=(3,))
        if np.any(self.obstacle_size <= 0):
            raise ValueError(f"obstacle_size must be positive, got {self.obstacle_size}")
        d = check_array(self.elbow_direction, "elbow_direction", shape=(3,))
        if np.linalg.norm(d) < 1e-9:
            raise ValueError("elbow_direction must not be zero")
        self.elbow_direction = d / np.linalg.norm(d)
        R = check_array(self.orientation, "orientation", shape=(3, 3))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("orientation must be a rotation matrix")
        self.orientation = R
        for name in ("taught", "heldout"):
            B = check_array(getattr(self, name), name, ndim=3)
            if B.shape[1:] != (2, 3) or len(B) == 0:
                raise ValueError(f"{name} must have shape (k, 2, 3) with k >= 1, got {B.shape}")
            setattr(self, name, np.stack([_box(b[0], b[1], name) for b in B]))

    @property
    def obstacle_box(self) -> np.ndarray:
        """Lower and upper corners (2, 3) of the obstacle."""
        return np.stack([self.obstacle_center - 0.5 * self.obstacle_size, self.obstacle_center + 0.5 * self.obstacle_size])

    def wrist_of(self, X, geometry) -> np.ndarray:
        """Wrist centres (m, 3) of end-effector positions X (m, 3) at :attr:`orientation`."""
        return X - geometry["flange_offset"] * self.orientation[:, 2]

    def elbow_target(self, W, geometry) -> np.ndarray:
        """The teacher's elbow point (m, 3) for wrist centres W (m, 3) (module docstring).

        Parameters
        ----------
        W : ndarray (m, 3)
        geometry : dict
            :func:`arm_geometry` of the robot.

        Returns
        -------
        ndarray (m, 3)
        """
        s, L1, L2 = geometry["shoulder"], geometry["upper_arm"], geometry["forearm"]
        v = W - s
        dist = np.linalg.norm(v, axis=1, keepdims=True)
        dist = np.clip(dist, abs(L1 - L2) + 1e-6, L1 + L2 - 1e-6)
        u = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        a = (L1**2 - L2**2 + dist**2) / (2 * dist)
        r = np.sqrt(np.maximum(L1**2 - a**2, 0.0))
        d = self.elbow_direction
        dp = d - (u @ d)[:, None] * u
        dp /= np.maximum(np.linalg.norm(dp, axis=1, keepdims=True), 1e-12)
        return s + a * u + r * dp


def default_scene() -> RedundancyScene:
    """The default work cell: a shelf board above the work region, the elbow taught sideways.

    Work region x ∈ [−0.62, −0.38], y ∈ [−0.3, 0.3], z ∈ [0.2, 0.42] m; the taught boxes are
    three slabs across y (y ∈ [−0.3, −0.22], [−0.04, 0.04], [0.22, 0.3]), the held-out boxes the
    two slabs between them (y ∈ [−0.17, −0.09] and [0.09, 0.17]), 5 cm from the taught ones.
    The overhead cabinet spans x ∈ [−0.5, 0.1], y ∈ [−0.6, 0.6], z ∈ [0.63, 1.03]; the teacher swings the
    elbow to +y (the robot's left).
    """
    x, z = (-0.62, -0.38), (0.2, 0.42)
    slabs = [(-0.3, -0.22), (-0.04, 0.04), (0.22, 0.3)]
    held = [(-0.17, -0.09), (0.09, 0.17)]
    box = lambda y: [[x[0], y[0], z[0]], [x[1], y[1], z[1]]]  # noqa: E731
    return RedundancyScene(obstacle_center=np.array([-0.2, 0.0, 0.83]), obstacle_size=np.array([0.6, 1.2, 0.4]),
                           elbow_direction=np.array([0.0, 1.0, 0.0]), taught=np.array([box(y) for y in slabs]),
                           heldout=np.array([box(y) for y in held]), name="shelf")


def reconfigured_scene() -> RedundancyScene:
    """The work cell after the obstacle moved: a wall panel at the robot's left, by the taught elbow.

    The board is gone; a panel x ∈ [−0.5, 0.1], y ∈ [0.4, 0.44], z ∈ [0.0, 0.8] m stands where
    the elbow of the first teaching swung, and the teacher now lifts the elbow up and to the right
    (direction (0, −1, 1)/√2). The regions are those of :func:`default_scene`.
    """
    base = default_scene()
    return RedundancyScene(obstacle_center=np.array([-0.2, 0.42, 0.4]), obstacle_size=np.array([0.6, 0.04, 0.8]),
                           elbow_direction=np.array([0.0, -1.0, 1.0]), taught=base.taught, heldout=base.heldout,
                           name="wall")


_GEOMETRY: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # robot -> its arm geometry


def arm_geometry(robot) -> dict:
    """Shoulder position, upper-arm and forearm lengths and flange offset of the LWR (from its model).

    Parameters
    ----------
    robot : robots.plant.Robot
        The ``kuka_lwr4``.

    Returns
    -------
    dict
        ``shoulder`` (3,), ``upper_arm``, ``forearm``, ``flange_offset`` [m].
    """
    _check_lwr(robot)
    geo = _GEOMETRY.get(robot)
    if geo is None:
        q = robot.home
        P = {f: robot.fk(q, f)[:3, 3] for f in (SHOULDER, ELBOW, WRIST, FLANGE)}
        geo = _GEOMETRY[robot] = {"shoulder": P[SHOULDER], "upper_arm": float(np.linalg.norm(P[ELBOW] - P[SHOULDER])),
                                  "forearm": float(np.linalg.norm(P[WRIST] - P[ELBOW])),
                                  "flange_offset": float(np.linalg.norm(P[FLANGE] - P[WRIST]))}
        geo["shoulder"].flags.writeable = False
    return dict(geo)


def _check_lwr(robot):
    from robots.plant import Robot

    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a robots.plant.Robot (robots.load('kuka_lwr4')), got {type(robot).__name__}")
    if robot.name != "kuka_lwr4":
        raise ValueError(f"robot must be the kuka_lwr4 (the scene's frames are the LWR's), got {robot.name!r}")


def _orientation_error(R_target, R):
    """Batched ½ Σ_i r_i × r*_i (m, 3): the rotation vector to R_target for moderate errors."""
    return 0.5 * np.cross(R.transpose(0, 2, 1), R_target.T[None], axis=2).sum(axis=1)


def teacher_posture(robot, scene: RedundancyScene, X, q_seed=None, n_iter: int = 80, tol: float = 1e-5):
    """The teacher's posture at end-effector positions X: pose (X, orientation) with the elbow on target.

    Batched Gauss–Newton on the stacked task [flange orientation; flange position; elbow
    position] (the elbow target of :meth:`RedundancyScene.elbow_target` is consistent with the
    pose, so the stacked task has an exact solution), damped, joints clipped to the limits.

    Parameters
    ----------
    robot : robots.plant.Robot
    scene : RedundancyScene
    X : array_like (m, 3)
    q_seed : array_like (n_q,) or (m, n_q), optional
        Start (default ``robot.home``).
    n_iter : int
    tol : float
        [m] stop once every row's pose and elbow errors are below it.

    Returns
    -------
    Q : ndarray (m, n_q)
    err : ndarray (m,)
        Final stacked task error norm [m, rad].
    """
    _check_lwr(robot)
    X = check_array(X, "X", ndim=2)
    if X.shape[1] != 3:
        raise ValueError(f"X must have shape (m, 3), got {X.shape}")
    n_iter = check_int(n_iter, "n_iter", minimum=1, maximum=10_000)
    tol = check_positive(tol, "tol")
    geo = arm_geometry(robot)
    m = len(X)
    Q = np.tile(robot.home, (m, 1)) if q_seed is None else np.broadcast_to(
        robot.check_q(q_seed, "q_seed"), (m, robot.n_q)).copy()
    E_target = scene.elbow_target(scene.wrist_of(X, geo), geo)
    R0 = scene.orientation
    err = np.full(m, np.inf)
    lam = 1e-4
    for _ in range(n_iter):
        J, T = robot.jacobian(Q, FLANGE, return_pose=True)
        Je, Te = robot.jacobian(Q, ELBOW, return_pose=True)
        e = np.concatenate([_orientation_error(R0, T[:, :3, :3]), X - T[:, :3, 3], E_target - Te[:, :3, 3]], axis=1)
        err = np.linalg.norm(e, axis=1)
        if np.all(err < tol):
            break
        A = np.concatenate([J, Je[:, 3:]], axis=1)  # (m, 9, n)
        AtA = np.einsum("mki,mkj->mij", A, A) + lam * np.eye(robot.n_q)
        dq = np.linalg.solve(AtA, np.einsum("mki,mk->mi", A, e)[..., None])[..., 0]
        step = np.max(np.abs(dq), axis=1, keepdims=True)
        dq *= np.minimum(1.0, 0.3 / np.maximum(step, 1e-12))
        Q = np.clip(Q + dq, robot.lower, robot.upper)
    return Q, err


class Clearance:
    """Drake's geometry queries between the robot's collision cylinders and the obstacle box.

    A ``MultibodyPlant`` with a ``SceneGraph`` holds the robot (its URDF collision geometry) and
    the obstacle, welded to the world; collisions among the robot's own bodies are filtered out,
    so each query returns the robot–obstacle pairs only.

    Parameters
    ----------
    robot : robots.plant.Robot
    scene : RedundancyScene
    max_distance : float
        Pairs farther apart than this [m] are not reported (their clearance reads as this).
    """

    def __init__(self, robot, scene: RedundancyScene, max_distance: float = 1.0):
        _check_lwr(robot)
        if not isinstance(scene, RedundancyScene):
            raise TypeError(f"scene must be a RedundancyScene, got {type(scene).__name__}")
        self.max_distance = check_positive(max_distance, "max_distance")
        from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet
        from pydrake.math import RigidTransform
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
        from pydrake.systems.framework import DiagramBuilder

        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        instance = robot.add_to_plant(plant)
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(scene.obstacle_center), Box(*scene.obstacle_size),
                                        "obstacle", CoulombFriction(0.5, 0.5))
        plant.Finalize()
        ids = []
        for b in plant.GetBodyIndices(instance):
            ids += plant.GetCollisionGeometriesForBody(plant.get_body(b))
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
        self.diagram = builder.Build()
        self.plant = plant
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.robot = robot
        self.n_geometries = len(ids)

    def clearance(self, Q) -> np.ndarray:
        """Smallest signed distance (m,) [m] between the robot and the obstacle (negative: penetration).

        Parameters
        ----------
        Q : array_like (n_q,) or (m, n_q)

        Returns
        -------
        ndarray (m,) (or a float for one configuration)
        """
        Q = self.robot.check_q(Q, "Q")
        single = Q.ndim == 1
        out = np.empty(1 if single else len(Q))
        port = self.plant.get_geometry_query_input_port()
        for i, q in enumerate(np.atleast_2d(Q)):
            self.plant.SetPositions(self.plant_context, q)
            pairs = port.Eval(self.plant_context).ComputeSignedDistancePairwiseClosestPoints(self.max_distance)
            out[i] = min((p.distance for p in pairs), default=self.max_distance)
        return float(out[0]) if single else out


def _smooth_random(rng, box, n_knots):
    """Knots of a random smooth path inside ``box`` (n_knots, 3)."""
    lo, hi = box
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, size=(n_knots, 3))


def sample_paths(box, n: int, duration: float = 4.0, dt: float = 0.01, kinds=("line", "circle", "random"),
                 avoid=None, min_distance: float = 0.05, random_state=None):
    """Test trajectories in one region box: straight lines, circles and random smooth paths.

    Each path runs ``duration`` seconds with a minimum-jerk time law (it starts and ends at rest);
    the kinds cycle through ``kinds``. Lines join two random points of the box at least 40 % of
    its diagonal apart; circles (radius 3–6 cm, in a random plane) fit in the box; random paths
    are cubic interpolations through four random knots.

    Parameters
    ----------
    box : array_like (2, 3)
        Lower and upper corners [m].
    n : int
    duration, dt : float
        [s]; positions are sampled every ``dt``.
    kinds : sequence of {"line", "circle", "random"}
    avoid : array_like (m, 3), optional
        Points (the teaching samples) that no path may come nearer to than ``min_distance``:
        a path that does is drawn again (at most 200 times, then ``ValueError``).
    min_distance : float
        [m]
    random_state : None, int or Generator

    Returns
    -------
    t : ndarray (k,)
    paths : list of (kind, ndarray (k, 3))
    """
    box = _box(*check_array(box, "box", shape=(2, 3)), "box")
    n = check_int(n, "n", minimum=1, maximum=100_000)
    duration, dt = check_positive(duration, "duration"), check_positive(dt, "dt")
    if duration / dt > 1e6:
        raise ValueError(f"duration / dt must be <= 1e6 samples, got {duration / dt:.3g}")
    for k in kinds:
        if k not in ("line", "circle", "random"):
            raise ValueError(f"kinds must hold 'line', 'circle' or 'random', got {k!r}")
    rng = check_random_state(random_state)
    min_distance = check_positive(min_distance, "min_distance", strict=False)
    tree = None
    if avoid is not None:
        from scipy.spatial import cKDTree

        A = check_array(avoid, "avoid", ndim=2)
        if A.shape[1] != 3:
            raise ValueError(f"avoid must have shape (m, 3), got {A.shape}")
        tree = cKDTree(A)
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    tau = t / duration
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    lo, hi = box
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        for _ in range(200):
            P = _one_path(rng, kind, lo, hi, s)
            if tree is None or tree.query(P[::10] if len(P) > 20 else P)[0].min() >= min_distance:
                break
        else:
            raise ValueError(f"no {kind} path in the box keeps min_distance={min_distance} from avoid")
        out.append((kind, P))
    return t, out


def _one_path(rng, kind, lo, hi, s):
    """One path of ``kind`` in the box [lo, hi] at the arc parameters s (k,)."""
    if kind == "line":
        while True:
            a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
            if np.linalg.norm(b - a) >= 0.4 * np.linalg.norm(hi - lo):
                break
        P = a + s[:, None] * (b - a)
    elif kind == "circle":
        half = 0.5 * (hi - lo)
        radius = rng.uniform(0.03, min(0.06, 0.95 * half.min() if half.min() > 0.03 else 0.03))
        n_vec = rng.standard_normal(3)
        n_vec /= np.linalg.norm(n_vec)
        e1 = np.cross(n_vec, [1.0, 0.0, 0.0] if abs(n_vec[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n_vec, e1)
        reach = radius * np.sqrt(e1**2 + e2**2)
        c = rng.uniform(lo + reach, np.maximum(hi - reach, lo + reach))
        phi = 2 * np.pi * s
        P = c + radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    else:
        K = _smooth_random(rng, (lo, hi), 4)
        P = CubicSpline(np.linspace(0, 1, 4), K, bc_type="natural")(s)
        P = np.clip(P, lo, hi)
    return P
