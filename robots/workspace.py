"""Reachable and graspable spaces: the names of :mod:`robots.reachable_space`,
:mod:`robots.graspable_space` and :mod:`robots.pose_features` in one place.

Reachable space of an arm and graspable space of an object as Gaussian mixtures over hand poses.

Report Sec. 1.2.2 (Figs. 6 and 7; Kim, Shukla & Billard, "Catching objects in flight",
IEEE T-RO 2014): instead of solving inverse kinematics, the robot keeps a density of the
hand poses it can reach (learned by motor babbling) and, per object, a density of the hand
poses that grasp it (learned from demonstrations on the static object, in the object's frame).
:mod:`robots.catch_planner` combines them along a predicted flight.

The code lives in three modules: the pose features and the mixtures' shared base
(:mod:`robots.pose_features`), the arm's reachable space and its babbling
(:mod:`robots.reachable_space`), the objects' graspable spaces and the grasp teacher
(:mod:`robots.graspable_space`). This module keeps ``robots.workspace`` imports working; model
files written when the classes lived here load through :data:`probmp.io.MOVED_CLASSES`.
"""

from __future__ import annotations

from robots.graspable_space import GRASP_OBJECTS, GraspableSpace, grasp_demonstrations, grasp_region, in_grasp_region
from robots.pose_features import check_poses, features_to_poses, poses_to_features, random_rotations
from robots.reachable_space import (CHAINS, ORIENTATION_SCALE, WRIST_JOINTS, ReachableSpace, axial_rows, babble,
                                    bic_scores, first_axis, outside_poses, reference_distances, wrist_axes, wrist_cone, wrist_offset,
                                    wrist_points,
                                    wrist_reference_distances, wrist_violations)

__all__ = ["CHAINS", "WRIST_JOINTS", "GRASP_OBJECTS", "poses_to_features", "features_to_poses", "check_poses",
           "random_rotations", "babble", "wrist_offset", "wrist_points", "bic_scores", "grasp_demonstrations",
           "grasp_region", "in_grasp_region", "outside_poses", "ORIENTATION_SCALE", "reference_distances", "wrist_axes", "wrist_cone",
           "wrist_violations", "wrist_reference_distances", "first_axis", "axial_rows", "ReachableSpace",
           "GraspableSpace"]
