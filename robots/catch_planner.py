"""Catch configuration without inverse kinematics: the reachable × graspable likelihood along a flight.

Report Sec. 1.2.2 (Kim, Shukla & Billard, T-RO 2014). Given a predicted trajectory of the
object (its point of interest p_t and orientation R_t at candidate times t), a hand pose with
features z (:mod:`robots.workspace`) scores

    s_t(z) = log p_R(z) + log p_W(w(z)) + log p_G(A_tᵀ (z − b_t)),
    A_t = diag(R_t, R_t, R_t), b_t = (p_t, 0, 0),

the reachable-space density of the pose, the density of its wrist centre w = p + R c (the
second mixture of :class:`robots.workspace.ReachableSpace`, which carries most of the
reachability near the workspace's edge), and the graspable-space density of the same pose in
the object's frame at t (A_t is orthogonal, so the transformed graspable components are the
Gaussians N(A_t μ_j + b_t, A_t Σ_j A_tᵀ) — closed form). :meth:`CatchPlanner.plan` finds the
best pose per candidate time in two vectorised stages, without IK and without a generic
optimiser:

1. **seeds**, for all candidate times at once: every graspable component mean, made a pose
   in the object frame once, carried to the world at t (rotation and wrist centre by one
   batched product; its graspable term is precomputed); the ``n_times`` best times by their
   best seed's largest wrist-component term (max_k log π_k N(w; μ_k, Σ_k): no exponential)
   + graspable term are kept (the cheap 3-D term prunes before any 9-D evaluation); the wrist
   log density of the kept times' seeds and the 9-D term of the ``n_seeds`` best of them
   (wrist + graspable); the best seed of each kept time scores it;
2. **refinement** of the ``n_refine`` best times by ``n_iter`` fixed-point (mean-shift) steps
   of the product of the three mixtures, z ← (Σ_k γ_k Λ_k)⁻¹ Σ_k γ_k Λ_k μ_k over the
   reachable components, the wrist components (linear in z once the approach axis is frozen
   for the step) and the transformed graspable ones (γ the responsibilities), each step
   followed by the Gram–Schmidt projection back onto poses (the seed is kept where the
   projected steps did not improve it);
3. only when the reachable space keeps a reference babbling (``n_reference`` > 0, its Notes
   say why): the ``n_check`` best of the refined poses and the evaluated seeds that pass the
   three thresholds, best first, against the babbled poses (a grid search for one within
   ``reference_radius_``, :mod:`robots._reachable_space_kernels`; with ``reference_kind``
   "wrist" (or "axial", its postures turned about the first joint), for a babbled arm posture
   whose wrist centre lies within the radius and from which the wrist's closed-form angles to the
   candidate's orientation lie inside its joint limits);
   the first that has one is the catch; where none has one and ``n_extra`` > 0, the kept times'
   other seeds (those whose 9-D term stage 1 did not evaluate) that pass the wrist-centre and
   graspable gates are checked the same way, best by those two terms first (the 9-D gate then
   checked for the one that passes); without one the object is not catchable. No IK either: the
   babbling is the reachable set. With a wrist-limit reference the catch also carries its witness,
   the configuration of the posture the check found (:attr:`CatchPlan.posture`,
   :meth:`robots.reachable_space.ReachableSpace.postures`: the hand at the pose's orientation and
   within the radius of its position), a warm start for IK.

All stages, with the input checks of :func:`candidate_poses` and the pick of the catch, run in
one compiled call (:func:`robots._catch_planner_kernels.plan`, loops over scalars: a plan costs
one call's overhead instead of a few hundred numpy calls'); ``compiled=False`` runs the numpy
reference written here, which the tests compare them with.

The best refined pose is the catch; the object is **catchable** when that pose passes the
three calibrated thresholds (pose, wrist centre, grasp) and its time is reachable in time:
candidate times t with t − now < ``time_to_reach`` (seconds, or a function of the object's
position at t, a placeholder for the arm's DS of the next issue) are excluded before anything
is evaluated.

The module runs past 500 lines because the numpy reference of all three stages, which the
compiled kernels are tested against, lives beside the planner it defines.

:class:`robots.ik_catch_search.IKCatchSearch` is the baseline: damped-least-squares IK
(:func:`robots.ik.solve`) at demonstrated grasp poses carried along the same candidate times
(:func:`candidate_poses`) — the ground truth of the decision and the reference for its speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from probmp.io import pack, register, unpack
from probmp.rotations import quat_to_matrix
from probmp.validation import check_array, check_fitted, check_float, check_int
from robots.workspace import (GraspableSpace, ReachableSpace, check_poses, features_to_poses, poses_to_features,
                              reference_distances, wrist_reference_distances)

__all__ = ["CatchPlan", "CatchPlanner", "candidate_poses"]

_LOG_2PI = np.log(2.0 * np.pi)


def candidate_poses(times, object_poses, now: float = 0.0, time_to_reach=0.0):
    """The checked candidates of a catch search: times, object poses and which times are in reach.

    Shared by :meth:`CatchPlanner.plan` and its IK baseline
    (:class:`robots.ik_catch_search.IKCatchSearch`), so both search the same candidates.

    Parameters
    ----------
    times : array_like (T,)
        Strictly increasing candidate times [s].
    object_poses : array_like (T, 4, 4) or (T, >=7)
        The predicted object poses, or states (position, unit quaternion w x y z, ...).
    now : float
        The current time [s].
    time_to_reach : float >= 0 or callable
        Seconds the arm needs, or a function of the object positions (T, 3) returning (T,) seconds.

    Returns
    -------
    t : ndarray (T,)
    R : ndarray (T, 3, 3)
    p : ndarray (T, 3)
    feasible : ndarray (T,) of bool
        ``t - now >= time_to_reach``.
    """
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"times must be a non-empty 1-D array, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise ValueError("times contains NaN or inf")
    if t.size > 1 and not (np.diff(t) > 0).all():
        raise ValueError("times must be strictly increasing")
    X = np.asarray(object_poses, dtype=float)
    if X.shape == (t.size, 4, 4):
        if not np.isfinite(X).all():
            raise ValueError("object_poses contains NaN or inf")
        R, p = check_poses(X, "object_poses", tol=1e-4)[:, :3, :3], X[:, :3, 3]
    elif X.ndim == 2 and X.shape[0] == t.size and X.shape[1] >= 7:
        if not np.isfinite(X[:, :7]).all():
            raise ValueError("object_poses contains NaN or inf")
        q = X[:, 3:7]
        n = np.sqrt(np.einsum("ij,ij->i", q, q))
        if np.abs(n - 1.0).max() > 1e-3:
            raise ValueError("object_poses: orientations must be unit quaternions (|q| = 1 within 1e-3)")
        R, p = quat_to_matrix(q / n[:, None], check=False), X[:, :3]  # finite, unit: checked above
    else:
        raise ValueError(f"object_poses must be ({t.size}, 4, 4) poses or ({t.size}, >=7) states "
                         f"(position, quaternion w x y z, ...), got shape {X.shape}")
    now = float(now)
    if not np.isfinite(now):
        raise ValueError("now must be finite")
    if callable(time_to_reach):
        ttr = np.asarray(time_to_reach(p), dtype=float)
        if ttr.shape != t.shape or not np.isfinite(ttr).all():
            raise ValueError(f"time_to_reach(positions) must return {t.shape} finite seconds, got {ttr.shape}")
    else:
        ttr = float(time_to_reach)
        if not np.isfinite(ttr) or ttr < 0:
            raise ValueError(f"time_to_reach must be a number >= 0 or a callable, got {time_to_reach!r}")
    return t, R, p, (t - now) >= ttr


@dataclass
class CatchPlan:
    """Outcome of :meth:`CatchPlanner.plan`.

    Attributes
    ----------
    catchable : bool
    index : int
        Index of the catch in ``times`` (−1 when no candidate time is feasible).
    time : float
    hand_pose : ndarray (4, 4)
        The hand pose in the world (NaN when no candidate time is feasible).
    score : float
        log p_R + log p_W + log p_G of the pose (−inf when no candidate is feasible).
    reach_log_likelihood : float
        log p_R + log p_W: the reachable space's 9-D and wrist-centre log densities.
    grasp_log_likelihood : float
    candidate_scores : ndarray (T,)
        The best seed score per candidate time (−inf where excluded by the time to reach or
        pruned by ``n_times``).
    wrist_log_likelihood : float
        log p_W alone.
    turn_angle : float
        Rotation angle [rad] between the current hand orientation (``plan``'s ``hand_pose``)
        and the catch's; NaN when no hand pose was given or no candidate is feasible.
    posture : ndarray (n_q,)
        For a catchable plan whose pose passed a wrist-limit reference (stage 3): the witness
        configuration of :meth:`robots.reachable_space.ReachableSpace.postures` (its forward
        kinematics has the pose's orientation and its wrist centre within the reference radius,
        inside the joint limits; a warm start for IK); NaN otherwise (not catchable, no stage 3,
        a pose-metric reference or one without stored joint angles); None in a record built
        without it.
    """

    catchable: bool
    index: int
    time: float
    hand_pose: np.ndarray
    score: float
    reach_log_likelihood: float
    grasp_log_likelihood: float
    candidate_scores: np.ndarray
    wrist_log_likelihood: float = float("nan")
    turn_angle: float = float("nan")
    posture: np.ndarray | None = None


def _turn_angles(R_hand, ex, ey):
    """Rotation angles [rad] between R_hand (3, 3) and the frames with axes ex, ey (…, 3) (ez = ex × ey).

    trace(R_handᵀ R) = Σ_i e_i^hand · e_i, angle = arccos((trace − 1) / 2).
    """
    ez = np.cross(ex, ey)
    tr = ex @ R_hand[:, 0] + ey @ R_hand[:, 1] + ez @ R_hand[:, 2]
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def _motion(H, w_turn, w_move, Z, ang=None):
    """w_turn × rotation angle + w_move × distance [m] between the hand pose H (4, 4) and feature rows Z (m, 9)."""
    if ang is None:
        ang = _turn_angles(H[:3, :3], Z[:, 3:6], Z[:, 6:9])
    out = w_turn * ang
    if w_move > 0:
        out = out + w_move * np.sqrt(((Z[:, :3] - H[:3, 3]) ** 2).sum(1))
    return out


class _Mixture:
    """Whitened Gaussians of a fitted mixture over d features (precomputed once)."""

    def __init__(self, gmm):
        self.means = np.ascontiguousarray(gmm.means_)
        K, d = self.means.shape
        L = np.linalg.cholesky(gmm.covariances_)
        Linv = np.linalg.inv(L)
        if d not in (3, 9):
            raise ValueError(f"the planner's mixtures are over 3 or 9 features, got {d}")
        # the compiled kernels' layout: component index last; the lower triangle of L⁻¹ row by row
        self.means_t = np.ascontiguousarray(self.means.T)
        self.tri_t = np.ascontiguousarray(np.stack([Linv[:, i, j] for i in range(d) for j in range(i + 1)]))
        # all whitening maps stacked: L_k⁻¹ (z − μ_k) = (z @ Wᵀ)_k − L_k⁻¹ μ_k, one GEMM for all k
        self.white_stack_T = np.ascontiguousarray(Linv.reshape(K * d, d).T)  # (d, K·d)
        self.white_offsets = np.einsum("kij,kj->ki", Linv, self.means).reshape(K * d)
        # −½ × the block sums of the squared whitened coordinates, as one more GEMM (a numpy
        # reduction over a short last axis is several times slower)
        self.block_sum = np.kron(np.eye(K), np.full((d, 1), -0.5))  # (K·d, K)
        self.precisions = np.ascontiguousarray(np.einsum("kji,kjl->kil", Linv, Linv))
        self.precisions_flat = np.ascontiguousarray(self.precisions.reshape(K, d * d))
        self.prec_means = np.ascontiguousarray(np.einsum("kij,kj->ki", self.precisions, self.means))
        self.log_c = np.log(gmm.weights_) - np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * d * _LOG_2PI

    def log_terms(self, Z):
        """(N, d) -> (N, K) log π_k N(z; μ_k, Σ_k)."""
        w = Z @ self.white_stack_T
        w -= self.white_offsets
        w *= w
        out = w @ self.block_sum
        out += self.log_c
        return out

    def log_density(self, Z):
        t = self.log_terms(Z)
        m = t.max(1)
        t -= m[:, None]
        np.exp(t, out=t)
        return m + np.log(t.sum(1))

    def responsibilities(self, Z):
        t = self.log_terms(Z)
        m = t.max(1)
        e = np.exp(t - m[:, None])
        s = e.sum(1)
        return e / s[:, None], m + np.log(s)


@register
class CatchPlanner:
    """Best catch along a predicted object trajectory from a reachable and a graspable space.

    Parameters
    ----------
    reachable : robots.workspace.ReachableSpace
        Fitted.
    graspable : robots.workspace.GraspableSpace
        Fitted, for the thrown object.
    n_refine : int
        Candidate times refined after the seeding stage.
    n_iter : int
        Fixed-point steps of the refinement.
    n_seeds : int
        Seeds per candidate time whose 9-D reachable density is evaluated: the best by the
        wrist-centre and graspable terms (all of them when ``n_seeds`` ≥ the graspable
        components).
    n_times : int or None
        Candidate times whose 9-D term is evaluated: the best by their best seed's largest
        wrist-centre component term and graspable term (None: all). The others keep ``candidate_scores`` −inf.
    compiled : bool
        Run the compiled kernels (default) or the numpy reference (same results to ~1e-12; its
        stage 3 builds a k-d tree of the reference babbling at every plan: slow, for checking).
    n_check : int
        With a reachable space that keeps a reference babbling (``n_reference`` > 0): the
        candidates checked against it (stage 3), the best by score among those that pass the
        three thresholds — the refined poses and the evaluated seeds of the kept times. The
        first with a babbled pose within ``reference_radius_`` is the catch; none: not
        catchable. Without a reference this stage does not run.
    n_extra : int
        With a reference babbling: when none of the ``n_check`` candidates passes, up to
        ``n_extra`` of the kept times' other seeds (those stage 1 did not evaluate the 9-D term
        of: not among the ``n_seeds`` best) that pass the wrist-centre and graspable gates are
        checked against the reference, best by those two terms first; the first that passes it
        and the 9-D gate is the catch (0, default: none; the plans of catchable objects are
        unchanged by it).
    seed_axes : int
        Seeds per graspable component besides its mean: the mean ± one standard deviation along
        each of the ``seed_axes`` leading principal axes of its covariance (made poses), so that
        the candidates spread over the demonstrated grasps (0: the means only).

    Notes
    -----
    Not an estimator (nothing to fit): it combines two fitted models; the module docstring
    gives the method.
    """

    def __init__(self, reachable, graspable, n_refine: int = 3, n_iter: int = 2, n_seeds: int = 12,
                 n_times: int | None = None, compiled: bool = True, n_check: int = 16, seed_axes: int = 0,
                 n_extra: int = 0):
        if not isinstance(reachable, ReachableSpace):
            raise TypeError(f"reachable must be a ReachableSpace, got {type(reachable).__name__}")
        if not isinstance(graspable, GraspableSpace):
            raise TypeError(f"graspable must be a GraspableSpace, got {type(graspable).__name__}")
        check_fitted(reachable, "gmm_")
        check_fitted(graspable, "gmm_")
        self.reachable = reachable
        self.graspable = graspable
        self.n_refine = check_int(n_refine, "n_refine", minimum=1)
        self.n_iter = check_int(n_iter, "n_iter", minimum=0)
        self.n_seeds = check_int(n_seeds, "n_seeds", minimum=1)
        self.n_times = None if n_times is None else check_int(n_times, "n_times", minimum=1)
        if not isinstance(compiled, (bool, np.bool_)):
            raise TypeError(f"compiled must be a bool, got {type(compiled).__name__}")
        self.compiled = bool(compiled)
        self.n_check = check_int(n_check, "n_check", minimum=1)
        self.seed_axes = check_int(seed_axes, "seed_axes", minimum=0, maximum=9)
        self.n_extra = check_int(n_extra, "n_extra", minimum=0, maximum=10**6)
        self._ref = reachable.reference_grid  # the stage-3 check's arguments, None without a reference
        # the compiled plan's reference arguments (an empty grid without a reference: n_check 0 skips it)
        self._ref_args = self._ref or (0, 0.1, np.zeros((0, 9), np.float32), np.zeros(1, np.int64), np.zeros(3), 1.0,
                                       np.ones(3, np.int64), 1.0, np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.0,
                                       np.array([1.0, 0.0, 0.0, -2.0, 1.0, 0.0, 0.0, -2.0]), np.zeros((4, 3)), np.zeros(2))
        self._eye4 = np.eye(4)
        self._no_posture = np.full(reachable.n_joints, np.nan)  # CatchPlan.posture without a witness
        self._witness = self._ref is not None and self._ref[0] >= 1  # a wrist-limit reference: stage 3 finds one
        self._r = _Mixture(reachable.gmm_)
        self._w = _Mixture(reachable.wrist_gmm_)
        self._c = np.array(reachable.wrist_offset_, float)
        self._g = _Mixture(graspable.gmm_)
        # the graspable means made poses (object frame); rows p, R e_x, R e_y and the wrist
        # centre p + R c, each carried to the world at t by R_t (· + p_t for p and w)
        G = features_to_poses(self._seeds(graspable.gmm_, self.seed_axes))
        self._g_rows = np.ascontiguousarray(np.stack([G[:, :3, 3], G[:, :3, 0], G[:, :3, 1],
                                                      G[:, :3, 3] + G[:, :3, :3] @ self._c], 1))  # (Kg, 4, 3)
        self._g_rows_flat = self._g_rows.reshape(-1, 3)
        self._g_at_own = self._g.log_density(poses_to_features(G))
        # w = M z + c_z (R e_z): the linear part M (3, 9) of the wrist centre in the features
        self._M = np.concatenate([np.eye(3), self._c[0] * np.eye(3), self._c[1] * np.eye(3)], 1)

    @staticmethod
    def _seeds(gmm, n_axes):
        """(K (1 + 2 n_axes), 9) seed features: each component's mean, then ± one standard deviation
        along each of its n_axes leading principal axes."""
        rows = [gmm.means_]
        if n_axes:
            lam, V = np.linalg.eigh(gmm.covariances_)  # ascending
            for a in range(1, n_axes + 1):
                step = np.sqrt(lam[:, -a])[:, None] * V[:, :, -a]
                rows += [gmm.means_ + step, gmm.means_ - step]
        return np.concatenate(rows)

    # ------------------------------------------------------------ input checks
    @staticmethod
    def _check_turn(hand_pose, turn_weight, move_weight):
        """(H (4, 4) or None, turn_weight, move_weight): H None when the motion term is off."""
        if hand_pose is None and type(turn_weight) is float and turn_weight == 0.0 and \
                type(move_weight) is float and move_weight == 0.0:
            return None, 0.0, 0.0  # the default, valid: the plan's common path skips the checks
        w = check_float(turn_weight, "turn_weight", minimum=0.0)
        wm = check_float(move_weight, "move_weight", minimum=0.0)
        if hand_pose is None:
            return None, w, wm
        H = check_array(hand_pose, "hand_pose")
        if H.shape != (4, 4):
            raise ValueError(f"hand_pose must be one (4, 4) homogeneous pose or None, got shape {H.shape}")
        H = check_poses(H, "hand_pose", tol=1e-4)[0]
        return (H if w > 0 or wm > 0 else None), w, wm

    # ------------------------------------------------------------ the planner
    def plan(self, times, object_poses, now: float = 0.0, time_to_reach=0.0, hand_pose=None,
             turn_weight: float = 0.0, move_weight: float = 0.0) -> CatchPlan:
        """Best catch (time, hand pose, score) along a predicted trajectory, and whether it is catchable.

        Parameters
        ----------
        times : array_like (T,)
            Candidate catch times, strictly increasing [s].
        object_poses : array_like (T, 4, 4) or (T, >=7)
            The object's predicted pose at each time: homogeneous poses of its frame (origin at
            the point of interest), or flight states whose first 7 columns are the position and
            the unit quaternion (w, x, y, z) (:mod:`ds.flight.features`, e.g. a
            ``FlightDynamics.rollout``).
        now : float
            Current time [s].
        time_to_reach : float or callable
            Seconds the arm needs to get there: a number, or ``f(positions (T, 3)) -> (T,)``;
            candidate times t with t − now < time_to_reach are excluded.
        hand_pose : array_like (4, 4), optional
            The hand's current pose in the world (closed-loop re-planning). With
            ``turn_weight`` > 0, candidates are penalised by how far the hand must turn.
        turn_weight : float
            Score penalty per radian of rotation angle between ``hand_pose``'s orientation and
            a candidate's (≥ 0), subtracted in the choice of each time's seed, in the ranking
            of the times to refine, in the refinement's seed-or-step choice and in the final
            pick. Many grasps are equivalent up to a turn about the object's axis; the penalty
            makes re-planning keep the one nearest the hand. 0 or ``hand_pose`` None: no
            penalty (the plan is bit-identical to one without these arguments). The reported
            scores (``score``, ``candidate_scores``) stay the log densities, without the penalty.
        move_weight : float
            Score penalty per metre between ``hand_pose``'s position and a candidate's (≥ 0),
            added to the turn penalty wherever that applies. Neighbouring candidate times often
            score alike; the penalty makes re-planning keep the catch nearest the hand. 0 or
            ``hand_pose`` None: no penalty.

        Returns
        -------
        CatchPlan
        """
        if not self.compiled:
            return self._plan_reference(times, object_poses, now, time_to_reach, hand_pose, turn_weight, move_weight)
        from robots import _catch_planner_kernels as kern

        t, R, p, feasible = self._frames(times, object_poses, now, time_to_reach)
        R_hand, w_turn, w_move = self._check_turn(hand_pose, turn_weight, move_weight)
        use_turn = R_hand is not None
        r, w, g = self._r, self._w, self._g
        scores, out = np.empty(t.size), np.empty(18)
        thr = np.array([self.reachable.threshold_, self.reachable.wrist_threshold_, self.graspable.threshold_])
        ok, k = kern.plan(R, p, feasible, self._g_rows, self._g_at_own, self._c, r.means_t, r.tri_t, r.log_c,
                          r.precisions, r.prec_means, w.means_t, w.tri_t, w.log_c, w.precisions, w.prec_means,
                          g.means_t, g.tri_t, g.log_c, g.precisions, g.prec_means, thr, self.n_times or t.size,
                          self.n_seeds, self.n_refine, self.n_iter, R_hand if use_turn else self._eye4, w_turn,
                          use_turn, w_move, 0 if self._ref is None else self.n_check, self.n_extra, *self._ref_args,
                          scores, out)
        if k < 0:
            nan = np.full((4, 4), np.nan)
            return CatchPlan(False, -1, float("nan"), nan, -np.inf, -np.inf, -np.inf, scores,
                             posture=self._no_posture.copy())
        pose = self._pose(out[:9])
        angle = float("nan")
        if hand_pose is not None:
            H = np.asarray(hand_pose, float)[:3, :3]
            angle = float(_turn_angles(H, pose[None, :3, 0], pose[None, :3, 1])[0])
        if ok and self._witness and out[13] == out[13]:  # the reference point stage 3 found (not NaN)
            posture = self.reachable.witness_configurations(out[13:18])
        else:
            posture = self._no_posture.copy()
        return CatchPlan(bool(ok), int(k), float(t[k]), pose, float(out[9]), float(out[10] + out[11]),
                         float(out[12]), scores, float(out[11]), angle, posture)

    @staticmethod
    def _pose(z):
        """Features (9,) of a pose -> the (4, 4) pose."""
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 3] = z[3:6], z[6:9], z[:3]
        pose[:3, 2] = (z[4] * z[8] - z[5] * z[7], z[5] * z[6] - z[3] * z[8], z[3] * z[7] - z[4] * z[6])
        return pose

    @staticmethod
    def _frames(times, object_poses, now, time_to_reach):
        """:func:`candidate_poses` by :func:`robots._catch_planner_kernels.object_frames` where the time
        to reach is a number (candidate_poses itself for a callable or any input it refuses)."""
        from robots import _catch_planner_kernels as kern

        t = np.ascontiguousarray(times, dtype=float)
        X = np.ascontiguousarray(object_poses, dtype=float)
        n = t.size
        if (t.ndim == 1 and n and isinstance(time_to_reach, (int, float, np.number)) and isinstance(now, (int, float, np.number))
                and (X.shape == (n, 4, 4) or (X.ndim == 2 and X.shape[0] == n and X.shape[1] >= 7))):
            ttr, now_f = float(time_to_reach), float(now)
            if math.isfinite(ttr) and ttr >= 0 and math.isfinite(now_f):
                R, p, feasible = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty(n, bool)
                if kern.object_frames(t, X, now_f, ttr, R, p, feasible) == 0:
                    return t, R, p, feasible
        return candidate_poses(times, object_poses, now, time_to_reach)

    def _plan_reference(self, times, object_poses, now, time_to_reach, hand_pose, turn_weight, move_weight):
        """:meth:`plan` in numpy (``compiled=False``): the reference of :func:`robots._catch_planner_kernels.plan`."""
        t, R, p, feasible = candidate_poses(times, object_poses, now, time_to_reach)
        R_hand, w_turn, w_move = self._check_turn(hand_pose, turn_weight, move_weight)
        scores = np.full(t.size, -np.inf)
        idx = np.flatnonzero(feasible)
        if idx.size == 0:
            nan = np.full((4, 4), np.nan)
            return CatchPlan(False, -1, float("nan"), nan, -np.inf, -np.inf, -np.inf, scores,
                             posture=self._no_posture.copy())
        R, p = R[idx], p[idx]
        keep, sc, rank, Zs, sZ, sT, sR, rest = self._seed_stage(R, p, R_hand, w_turn, w_move)
        idx, R, p = idx[keep], R[keep], p[keep]
        scores[idx] = sc
        # stage 2: refine the best times
        top = np.argsort(-rank, kind="stable")[:min(self.n_refine, idx.size)]
        Z, lr, lw, lg = self._refine(Zs[top], R[top], p[top], R_hand, w_turn, w_move)
        total = lr + lw + lg
        ang = _turn_angles(R_hand[:3, :3], Z[:, 3:6], Z[:, 6:9]) if R_hand is not None else None
        sel = total - _motion(R_hand, w_turn, w_move, Z, ang) if ang is not None else total
        ok = (lr >= self.reachable.threshold_) & (lw >= self.reachable.wrist_threshold_) & (lg >= self.graspable.threshold_)
        pick = int(np.argmax(np.where(ok, sel, -np.inf))) if ok.any() else int(np.argmax(sel))
        tim = top
        if self._ref is not None:  # stage 3: the best candidates that pass the gates, against the babbled poses
            tim = np.concatenate([top, np.repeat(np.arange(idx.size), sZ.shape[1])])
            Z, sel = np.concatenate([Z, sZ.reshape(-1, 9)]), np.concatenate([sel, sR.ravel()])
            lr, lw, lg = (np.concatenate([v, sT[..., i].ravel()]) for i, v in enumerate((lr, lw, lg)))
            total, ang = lr + lw + lg, None
            ok = (lr >= self.reachable.threshold_) & (lw >= self.reachable.wrist_threshold_) & (lg >= self.graspable.threshold_)
            cand = np.flatnonzero(ok)
            order = cand[np.argsort(-sel[cand], kind="stable")[:self.n_check]]
            near = self._reached(Z[order])
            hit = int(order[np.argmax(near)]) if near.any() else -1
            ok[:] = False
            if hit < 0 and self.n_extra:  # the kept times' other seeds, best by their wrist and grasp terms
                Z2, t2, lw2, lg2, sel2 = rest
                gate = (lw2 >= self.reachable.wrist_threshold_) & (lg2 >= self.graspable.threshold_)
                o2 = np.flatnonzero(gate)[np.argsort(-sel2[gate], kind="stable")[:self.n_extra]]
                lr2 = self._r.log_density(Z2[o2]) if o2.size else np.zeros(0)
                good = self._reached(Z2[o2]) & (lr2 >= self.reachable.threshold_)
                Z, tim, sel = np.concatenate([Z, Z2[o2]]), np.concatenate([tim, t2[o2]]), np.concatenate([sel, sel2[o2]])
                lr, lw, lg = np.concatenate([lr, lr2]), np.concatenate([lw, lw2[o2]]), np.concatenate([lg, lg2[o2]])
                total, ok = lr + lw + lg, np.zeros(len(Z), bool)
                hit = len(Z) - o2.size + int(np.argmax(good)) if good.any() else -1
            if hit >= 0:
                pick, ok[hit] = hit, True
        k = int(idx[tim[pick]])
        pose = self._pose(Z[pick])  # already a pose's features (projected)
        if hand_pose is None:
            angle = float("nan")
        elif ang is not None:
            angle = float(ang[pick])
        else:
            H = np.asarray(hand_pose, float)[:3, :3]
            angle = float(_turn_angles(H, pose[None, :3, 0], pose[None, :3, 1])[0])
        posture = self._no_posture.copy()
        if ok[pick] and self._witness:
            posture = self.reachable.postures(pose, compiled=False)[0]
        return CatchPlan(bool(ok[pick]), k, float(t[k]), pose, float(total[pick]), float(lr[pick] + lw[pick]),
                         float(lg[pick]), scores, float(lw[pick]), angle, posture)

    def _reached(self, Z):
        """Whether each pose (feature rows (m, 9)) passes the reference check (scipy's k-d tree over the
        reference's metric: wrist centres and scaled orientations, or wrist centres and the wrist's limits)."""
        rs = self.reachable
        if len(Z) == 0:
            return np.zeros(0, bool)
        if self._ref[0] >= 1:
            axial = self._ref[0] == 2
            return np.isfinite(wrist_reference_distances(Z, rs.reference_, rs.reference_radius_, rs.wrist_axes_,
                                                         *rs.wrist_limits_, self._c, rs.reference_tolerance,
                                                         rs.first_axis_ if axial else None,
                                                         rs.first_limits_ if axial else None))
        return np.isfinite(reference_distances(Z, rs.reference_, rs.reference_radius_, self._c))

    def _seed_stage(self, R, p, R_hand, w_turn, w_move=0.0):
        """Stage 1 (numpy reference of :func:`robots._catch_planner_kernels.seed_stage`).

        Returns the kept times (ascending indices into R, p), their best seed's score, its
        score minus the turn penalty, its features (n_kept, 9), and the evaluated seeds of the
        kept times: features (n_kept, k, 9), terms log p_R, log p_W, log p_G (n_kept, k, 3) and
        their sum minus the turn penalty (n_kept, k); and the kept times' other seeds, flattened time
        by time, best first within each time: features (r, 9), their time (index into the kept
        times) (r,), log p_W, log p_G and their sum minus the turn penalty (r,).
        """
        n, Kg = len(R), len(self._g_rows)
        # the graspable means carried to the world at every candidate time: rows
        # (p, R e_x, R e_y, w) of every mean, rotated by R_t in one batched product
        A = np.matmul(self._g_rows_flat, R.transpose(0, 2, 1)).reshape(n, Kg, 4, 3)
        A[:, :, 0] += p[:, None]
        A[:, :, 3] += p[:, None]
        A = A.reshape(n * Kg, 12)
        turn = np.zeros((n, Kg))
        if R_hand is not None:  # the turn (and move) penalty of every seed
            turn = _motion(R_hand, w_turn, w_move, A[:, :9]).reshape(n, Kg)
        # prune the times by their best seed's largest wrist-component term + grasp term (no
        # exponential, no 9-D evaluation yet)
        keep = np.arange(n)
        if self.n_times is not None and self.n_times < n:
            hard = self._w.log_terms(A[:, 9:]).max(1).reshape(n, Kg) + self._g_at_own - turn
            keep = np.sort(np.argsort(-hard.max(1), kind="stable")[:self.n_times])
        A = A.reshape(n, Kg, 12)[keep]
        turn, n = turn[keep], keep.size
        pre = self._w.log_density(A[:, :, 9:].reshape(-1, 3)).reshape(n, Kg) + self._g_at_own
        pre_sel = pre - turn
        # the 9-D term for the best seeds of each kept time by the wrist and grasp terms
        k = min(self.n_seeds, Kg)
        order = np.argsort(-pre_sel, axis=1, kind="stable")
        cols, other = order[:, :k], order[:, k:]
        rows = np.arange(n)[:, None]
        seed_Z = A[rows, cols, :9]
        lr = self._r.log_density(seed_Z.reshape(-1, 9)).reshape(n, k)
        sA = lr + pre[rows, cols]
        sP = sA - turn[rows, cols]
        jA = sP.argmax(1)
        i = np.arange(n)
        g = np.broadcast_to(self._g_at_own[cols], (n, k))
        terms = np.stack([lr, pre[rows, cols] - g, g], -1)
        g_other = self._g_at_own[other]
        rest = (A[rows, other, :9].reshape(-1, 9), np.repeat(np.arange(n), Kg - k), (pre[rows, other] - g_other).ravel(),
                g_other.ravel(), pre_sel[rows, other].ravel())
        return keep, sA[i, jA], sP[i, jA], A[i, cols[i, jA], :9], seed_Z, terms, sP, rest

    @staticmethod
    def _project(Z):
        """Feature rows (m, 9) -> the feature rows of the nearest poses (Gram–Schmidt), and e_z."""
        a = Z[:, 3:6] / np.sqrt(np.einsum("ij,ij->i", Z[:, 3:6], Z[:, 3:6]))[:, None]
        b = Z[:, 6:9] - np.einsum("ij,ij->i", a, Z[:, 6:9])[:, None] * a
        b /= np.sqrt(np.einsum("ij,ij->i", b, b))[:, None]
        out = np.empty_like(Z)
        out[:, :3], out[:, 3:6], out[:, 6:9] = Z[:, :3], a, b
        ez = np.empty_like(a)
        ez[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
        ez[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
        ez[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        return out, ez

    def _to_object(self, Z, R, p):
        rows = Z.reshape(-1, 3, 3).copy()
        rows[:, 0] -= p
        return np.matmul(rows, R).reshape(-1, 9)

    def _refine(self, Z, R, p, R_hand=None, w_turn=0.0, w_move=0.0):
        """Fixed-point steps of the product density at times with object frames (R, p); projected.

        Per step, with the hand's approach axis e_z = e_x × e_y frozen, the wrist centre
        w = M z + c_z e_z is linear in z (M = [I, c_x I, c_y I]), so each of the three mixtures
        contributes precisions and precision-weighted means in z, and
        z ← (Σ γ Λ)⁻¹ Σ γ Λ μ over all of their components (γ the responsibilities), followed
        by the projection back onto poses.
        """
        r, wm, g = self._r, self._w, self._g
        m = len(Z)
        a = np.array([1.0, self._c[0], self._c[1]])
        aa = np.outer(a, a)[None, :, None, :, None]
        B = np.zeros((m, 9, 9))  # diag(R, R, R): the object frame's action on the features
        B[:, 0:3, 0:3] = B[:, 3:6, 3:6] = B[:, 6:9, 6:9] = R
        b = np.zeros((m, 9))
        b[:, :3] = p
        Z0, ez = Z, None
        Z, ez = self._project(Z)
        Z0 = Z
        for _ in range(self.n_iter):
            gr, _ = r.responsibilities(Z)
            gw, _ = wm.responsibilities(Z[:, :3] + self._c[0] * Z[:, 3:6] + self._c[1] * Z[:, 6:9] + self._c[2] * ez)
            Zo = np.matmul((Z - b)[:, None, :], B)[:, 0]
            gg, _ = g.responsibilities(Zo)
            H = (gr @ r.precisions_flat).reshape(m, 9, 9)
            h = gr @ r.prec_means
            H3 = (gw @ wm.precisions_flat).reshape(m, 3, 3)
            h3 = gw @ wm.prec_means - np.matmul(H3, (self._c[2] * ez)[..., None])[..., 0]
            H += (aa * H3[:, None, :, None, :]).reshape(m, 9, 9)
            h += (a[None, :, None] * h3[:, None, :]).reshape(m, 9)
            Hg = np.matmul(np.matmul(B, (gg @ g.precisions_flat).reshape(m, 9, 9)), B.transpose(0, 2, 1))
            h += np.matmul(B, (gg @ g.prec_means)[..., None])[..., 0] + np.matmul(Hg, b[..., None])[..., 0]
            Z, ez = self._project(np.linalg.solve(H + Hg, h[..., None])[..., 0])
        # keep the seed where the projected steps did not improve it
        Zb = np.concatenate([Z0, Z])
        Rb, pb = np.concatenate([R, R]), np.concatenate([p, p])
        lr, lw, lg = self._scores(Zb, Rb, pb)
        tot = lr + lw + lg
        if R_hand is not None:
            tot = tot - _motion(R_hand, w_turn, w_move, Zb)
        better = tot[m:] >= tot[:m]
        pick = np.where(better, np.arange(m, 2 * m), np.arange(m))
        return Zb[pick], lr[pick], lw[pick], lg[pick]

    def _wrist(self, Z):
        """Wrist centres (m, 3) of feature rows that are poses."""
        ex, ey = Z[:, 3:6], Z[:, 6:9]
        ez = np.empty_like(ex)  # ex × ey (np.cross costs several times more on a few rows)
        ez[:, 0] = ex[:, 1] * ey[:, 2] - ex[:, 2] * ey[:, 1]
        ez[:, 1] = ex[:, 2] * ey[:, 0] - ex[:, 0] * ey[:, 2]
        ez[:, 2] = ex[:, 0] * ey[:, 1] - ex[:, 1] * ey[:, 0]
        return Z[:, :3] + self._c[0] * ex + self._c[1] * ey + self._c[2] * ez

    def _scores(self, Z, R, p):
        return (self._r.log_density(Z), self._w.log_density(self._wrist(Z)),
                self._g.log_density(self._to_object(Z, R, p)))

    # ------------------------------------------------------------ model files
    def to_state(self):
        er, ar = pack(self.reachable, "reachable")
        eg, ag = pack(self.graspable, "graspable")
        return {"reachable": er, "graspable": eg, "n_refine": self.n_refine, "n_iter": self.n_iter,
                "n_seeds": self.n_seeds, "n_times": self.n_times, "compiled": self.compiled,
                "n_check": self.n_check, "seed_axes": self.seed_axes, "n_extra": self.n_extra}, ar | ag

    @classmethod
    def from_state(cls, params, arrays):
        return cls(unpack(params["reachable"], arrays, "reachable"), unpack(params["graspable"], arrays, "graspable"),
                   n_refine=params["n_refine"], n_iter=params["n_iter"], n_seeds=params.get("n_seeds", 12),
                   n_times=params.get("n_times"), compiled=params.get("compiled", True),
                   n_check=params.get("n_check", 16), seed_axes=params.get("seed_axes", 0),
                   n_extra=params.get("n_extra", 0))
