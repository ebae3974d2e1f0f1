"""The IK-in-the-loop catch search: the catch planner's baseline and ground truth.

:class:`IKCatchSearch` hands demonstrated grasp poses, carried along the predicted flight at
the candidate times of :func:`robots.catch_planner.candidate_poses`, to the damped-least-squares
IK (:func:`robots.ik.solve`) until one is reached — what :class:`robots.catch_planner.CatchPlanner`
decides without IK (report Sec. 1.2.2), and the reference for its speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probmp.validation import check_array, check_int, check_positive
from robots.catch_planner import candidate_poses
from robots.pose_features import check_poses, poses_to_features

__all__ = ["IKCatchResult", "IKCatchSearch"]


@dataclass
class IKCatchResult:
    """Outcome of :meth:`IKCatchSearch.search`.

    Attributes
    ----------
    catchable : bool
    index : int
        Index in ``times`` of the first reachable grasp (−1 if none).
    time : float
    hand_pose : ndarray (4, 4) or None
    q : ndarray (n_q,) or None
    n_solves : int
        IK problems solved.
    """

    catchable: bool
    index: int
    time: float
    hand_pose: np.ndarray | None
    q: np.ndarray | None
    n_solves: int


class IKCatchSearch:
    """IK-in-the-loop baseline: DLS IK at demonstrated grasps along the candidate times.

    For each feasible candidate time in order and each grasp pose G (hand in the object frame),
    the target X_t G is handed to :func:`robots.ik.solve` (``return_info=True``; a target
    whose position is farther than ``reach_margin`` from every babbled hand position is skipped); the first success (``info.success``: within ``tol_pos``, ``tol_rot``, inside the joint
    limits) makes the object catchable.

    Parameters
    ----------
    robot : robots.plant.Robot
    grasps : array_like (G, 4, 4)
        Hand poses in the object frame (demonstrations).
    seed_configurations, seed_poses : array_like (m, n_q), (m, 4, 4), optional
        A babbling: each IK starts from the configuration whose pose is nearest the target
        (in the pose features); default ``robot.home``.
    reach_positions : array_like (m, 3), optional
        Hand positions of a dense babbling: a target farther than ``reach_margin`` from all of
        them is skipped without IK (no configuration reaches it).
    reach_margin : float
        [m]
    tol_pos, tol_rot : float
        IK success [m], [rad].
    restarts, max_iter : int
        Of :func:`robots.ik.solve`.
    random_state : None, int or Generator
    """

    def __init__(self, robot, grasps, seed_configurations=None, seed_poses=None, reach_positions=None,
                 reach_margin=0.03, tol_pos=0.01, tol_rot=np.deg2rad(10.0), restarts=2, max_iter=60,
                 random_state=0):
        from scipy.spatial import cKDTree

        if not (callable(getattr(robot, "fk", None)) and callable(getattr(robot, "check_q", None))):
            raise TypeError(f"robot must be a robots.plant.Robot (with fk and check_q), got {type(robot).__name__}")
        self.robot = robot
        self.grasps = check_poses(grasps, "grasps", tol=1e-4)
        self.tree = None
        if seed_configurations is not None:
            self.seed_q = robot.check_q(seed_configurations, "seed_configurations")
            self.tree = cKDTree(poses_to_features(check_poses(seed_poses, "seed_poses", tol=1e-4)))
        self.reach_tree = None
        if reach_positions is not None:
            self.reach_tree = cKDTree(check_array(reach_positions, "reach_positions", shape=(None, 3)))
        self.reach_margin = check_positive(reach_margin, "reach_margin", strict=False)
        self.tol_pos, self.tol_rot = check_positive(tol_pos, "tol_pos"), check_positive(tol_rot, "tol_rot")
        self.restarts = check_int(restarts, "restarts", minimum=0, maximum=10**4)
        self.max_iter = check_int(max_iter, "max_iter", minimum=1, maximum=10**7)
        self.random_state = random_state

    def reach(self, target, start=None):
        """IK towards one world pose (4, 4): ``(q, info)`` of :func:`robots.ik.solve`.

        Parameters
        ----------
        target : ndarray (4, 4)
        start : array_like (n_q,), optional
            A configuration to try first (one attempt of ``max_iter`` iterations, e.g. the catch
            planner's witness posture, :attr:`robots.catch_planner.CatchPlan.posture`); where it
            does not converge (or holds NaN), the usual search: from the nearest babbled
            configuration with ``restarts`` restarts.
        """
        from robots import ik

        opts = dict(tol_pos=self.tol_pos, tol_rot=self.tol_rot, max_iter=self.max_iter, return_info=True)
        if start is not None:
            start = np.asarray(start, dtype=float)
            if start.shape != (self.robot.n_q,):
                raise ValueError(f"start must be one configuration ({self.robot.n_q},) or None, got shape {start.shape}")
            if np.isfinite(start).all():
                q, info = ik.solve(self.robot, target, q0=start, restarts=0, **opts)
                if info.success:
                    return q, info
        q0 = None
        if self.tree is not None:
            _, j = self.tree.query(poses_to_features(target[None])[0])
            q0 = self.seed_q[j]
        return ik.solve(self.robot, target, q0=q0, restarts=self.restarts, random_state=self.random_state, **opts)

    def search(self, times, object_poses, now: float = 0.0, time_to_reach=0.0, accept=None) -> IKCatchResult:
        """The first (time, grasp) the IK reaches, over the same candidates as :meth:`robots.catch_planner.CatchPlanner.plan`.

        Parameters
        ----------
        times, object_poses, now, time_to_reach
            As :meth:`CatchPlanner.plan`.
        accept : callable, optional
            ``accept(time, hand_pose) -> bool``: a further condition on a catch the IK reaches (the
            search goes on past a reached grasp it refuses; e.g. the object must come into the palm,
            :func:`robots.catch_setup.ground_truth_catchable`). Default: every reached grasp counts.

        Returns
        -------
        IKCatchResult
        """
        if accept is not None and not callable(accept):
            raise TypeError(f"accept must be callable or None, got {type(accept).__name__}")
        t, R, p, feasible = candidate_poses(times, object_poses, now, time_to_reach)
        n_solves = 0
        for k in np.flatnonzero(feasible):
            X = np.eye(4)
            X[:3, :3], X[:3, 3] = R[k], p[k]
            targets = X @ self.grasps
            if self.reach_tree is not None:
                d, _ = self.reach_tree.query(targets[:, :3, 3], distance_upper_bound=self.reach_margin)
                targets = targets[np.isfinite(d)]
            for target in targets:
                q, info = self.reach(target)
                n_solves += 1
                if info.success and (accept is None or accept(float(t[k]), target)):
                    return IKCatchResult(True, int(k), float(t[k]), target, q, n_solves)
        return IKCatchResult(False, -1, float("nan"), None, None, n_solves)
