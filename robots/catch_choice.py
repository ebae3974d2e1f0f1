"""The catch the closed loop commits to: which grasp, at which time (:mod:`robots.catching`).

:class:`CatchChoice` turns the planner's catch (:class:`robots.catch_planner.CatchPlanner`) into the
grasp the loop commits to: among the grasps equivalent to the planned one, the one the hand turns to
least that the reachable space contains, the damped-least-squares IK reaches in time and the object
comes into (the judge's palm test on the prediction, :class:`robots.catch_judge.CatchJudge`); and,
when none of those passes, the best demonstrated grasp at any candidate time that does
(:meth:`CatchChoice.facing_catch`). What was measured for each of these choices:

Catch selection. Grasps equivalent up to a rotation about the object's axis are the same
catch for the grasp region; the hand turns at a limited speed (joint speed limits). So the
candidate times handed to the planner are those whose least turn from the current hand
(:meth:`CatchChoice.least_turn`) fits ``turn_rate`` × the time left, and the planned grasp is
replaced by its equivalent that the hand turns to least among those in the reachable space
(:meth:`CatchChoice.choose_grasp`), the best of its few best that the damped-least-squares IK
reaches from the rest posture (:meth:`CatchChoice.feasible`; the density accepts some poses
beyond the joint limits) with joint moves the joints' speed allows in the time (``joint_time``). The committed catch is carried along the improving
prediction at exactly its time T (the predicted state interpolated at T); when the carried pose
leaves the reachable space the planner runs again over the whole remaining flight (before, only
over the times up to T: a catch committed too early on the first, noisiest predictions could only
move earlier, and the hand stayed 0.4–0.7 m short of a target out of reach). The equivalent grasps
rotated about the object's axis are those that stay in the grasp region as tightly as the planned
one (the tightest of 5 mm / 5°, 1 cm / 10°, 2 cm / 20° it passes; the bottles' round bodies keep
every rotation — with a fixed 5 mm / 5°, a planned grasp 6 mm off kept none but itself). The start
posture faces the palm to the incoming object as the loop's choice does
(:func:`robots.catch_setup.ready_posture`). The LWR with the bottle, seed 1, 16 throws (15
catchable): 3 caught before these changes, 4 with the re-plan over the whole flight, 6 with the start
posture, 4 with the grasp rotations too; on 30 throws the grasp rotations took seed 0 18/24 → 21/24
and seed 1 4/24 → 8/24 (with the flight model's 20 training throws of that time).

Palm facing (measured, off by default: ``max_facing`` 1). The through-the-palm failures
(``fingers_hit`` by :meth:`robots.catch_judge.CatchJudge.palm_crossings`) are committed grasps with the palm facing
away from the incoming object: iCub with the hammer, 30 throws, seeds 0 and 1 (28 catchable), the
cosine of the hand's approach axis (z) and the object's velocity relative to the hand at the closing
step was +0.36 … +0.85 on the 5 such failures (the object crossed the palm plane 6–15 ms before the
closure, at 5–8 m/s), −0.72 … +0.12 on the 18 catches; the planned grasp on the true flight at T agreed
within 0.1 (+0.29 … +0.81). A real palm stops such an object: a physical failure, not the judge's.
Filtering the candidate times by whether some demonstrated grasp faces the object would not act:
the hammer's demonstrated orientations span about 170° about the handle, and a sample of 96 has one
with cosine ≤ 0.2 at 99.5 % of the predicted times of 30 throws (hammer; 100 % racket, bottle); what
faces away is the planned grasp and its equivalents that stay in the region as tightly, in the
reachable space and reached by the IK. So the check is on those (:meth:`CatchChoice.palm_faces`
in :meth:`CatchChoice.choose_grasp` and on the carried catch, re-planning up to ``replans`` times
without the rejected times). With ``max_facing`` 0.2 and 3 re-plans, catchable throws caught (30
throws each): hammer seed 0 9/16 → 10/16 (0.0: 10/16), seed 1 9/12 → 9/12; racket seed 1 9/11 →
6/11 (2 throws turned not catchable); the LWR with the bottle
seed 1 15/24 → 16/24; with 0.4 the hammer (seed 0) 9/16 and the racket (seed 1) 9/11 (the same 2
not catchable, its other failures caught) — not adopted. Of the hammer's through-palm failures on
seed 0 two were left (+0.18 and +0.21 on the truth at T, near the bound); with 0.0 one of them
turned not catchable and the other stayed, +0.41 on the truth though within 0 on the prediction:
the spinning hammer's predicted orientation at T is that far off, which no choice on the prediction
removes.

Into the palm (``into_palm``, on by default). What ``max_facing`` measures by a cosine, the judge measures
geometrically: the object's grasp segment crossing the palm's box (:meth:`robots.catch_judge.CatchJudge.palm_crossings`).
On held-out seed 2 (iCub, hammer, 100 throws) all 13 ``fingers_hit`` failures among the throws the ground
truth calls catchable were such crossings with the hand on its planned pose (0.2–1.2 cm off), the committed
grasp's palm turned away from the object on its true flight (cosine +0.08 … +0.94), while the truth's
own search had found a grasp the object comes into. The same test on the prediction —
:meth:`robots.catch_judge.CatchJudge.comes_into_palm`, the object flown back ``look_back`` s from its predicted state at
the catch towards a hand held still at the grasp — filters the grasp choice and the carried catch, and when
no grasp equivalent to the planner's catch passes, :meth:`CatchChoice.facing_catch` takes the best
demonstrated grasp over all candidate times that does. Catchable throws caught, tuning seeds (the truth
before its palm condition, :func:`robots.catch_setup.ground_truth_catchable`), off → on: hammer seed 0
(40 throws) 13/20 → 15/20, seed 1 (60) 6/19 → 7/19; racket seed 1 (60) 9/20 → 11/20 (its ``fingers_hit``
5 → 0, ``late`` and ``posture_limits`` 2 → 4); the LWR with the bottle seed 1 (30) 18/24 → 18/24 (with all 96 grasps in the fallback; it takes a third
of them since, which found a catch on the same 5 of 12 sample throws, 1.6 against 7.4 ms a call). The
cosine alone (``max_facing`` 0 with the fallback, ``into_palm`` off): hammer seed 0 14/20, seed 1 8/19 —
it also refuses grasps the object reaches beside the palm (the truth's accepted grasps had cosines up
to +0.30).

Grasp window (``min_window``). The iCub's ``fingers_hit`` and ``late`` failures with the hand on its planned
pose (within 2 cm and 5°) are closures outside a short passage: the judge's grasp volume asks the approach
axis within 20° of the direction to the handle from the palm, which an object passing obliquely holds for
only a few ms (hammer seed 1, the truth's flight at the committed pose: 0, 6 and 15 ms on the 3 failures,
4–26 ms on the catches; the racket seed 0's 2 ``late``: the orientation within 20° for 4–6 ms, the fingers
closing 3–6 ms after). :meth:`robots.catch_judge.CatchJudge.grasp_window` is that passage's length on the prediction, the
object flown ±``window_span`` from its predicted state at the catch past a hand held still at the grasp;
the palm test asks for ``min_window``. Catchable throws caught (into-palm truth, full settings, 30 throws
each) 0 → 0.005 s: hammer seed 0 6/9 → 6/9, seed 1 7/12 → 8/12; racket seed 0 11/13 → 12/13; the LWR with
the bottle seed 1 21/27 → 22/27 (the 3 changed outcomes failures turned catches, none the other way);
confirmed after the choice on racket seed 1 7/9 → 8/9 and the bottle seed 0 25/28 → 25/28; 0.004
the same as 0.005 on hammer seed 0; 0.008: hammer seed 1 7/12, racket seed 0 7/13 (throws turned
``not_catchable``). Also measured, not kept: the fingers' arrival in the freeze set to the middle of the
newest prediction's passage instead of the first-order shift (hammer seed 0, bottle seed 1: the same
outcomes). Held-out seed 2 (100 throws, full settings, after the choice): hammer 23/40 →
23/40, racket 12/19 → 13/19, the bottle 77/90 → 77/90. Its cost, on each sensor frame that carries a catch
and in the grasp choice: one compiled call (:func:`robots._catching_kernels.grasp_window`), 0.05 ms for one
pose and 0.14 ms for 72 (CPU; the numpy reference, ``compiled=False``, 0.33 and 4.5 ms).

The iCub's ``not_catchable`` throws (into-palm truth; full settings, 30 throws: hammer seeds 0 and 1, 1 and
2 of 9 and 12 catchable, racket seed 0 none of 13) are throws whose truth's grasp lies outside the reachable
space's density (hammer seed 0, throw 20: its 9-D log density −4.8 against the threshold −1.9, while the IK
from the rest posture reaches it): the planner refuses them on the true flight too. Measured, not kept: the
IK search (the ``ik_planner`` ablation's) as the loop's fallback while it has no catch and the planner says
"not catchable" (every ``ik_every`` frames, the first grasp that :meth:`CatchChoice.feasible` reaches in
time and the object comes into): hammer seed 1 7/12 → 7/12 (its 2 ``not_catchable`` became ``fingers_hit``
and ``posture_limits``), racket seed 0 11/13 → 11/13; ``turn_rate`` 0: hammer seed 0 6/9 → 7/9, seed 1
7/12 → 7/12, racket seed 0 11/13 → 11/13 (with 2, 4 and 0 measured before, ``turn_rate``).
Why those catches failed: the IK's catch lies outside the density, so at the next frame the carried catch
failed the reachable space's check, and the loop re-planned with the planner, which found nothing (the
stale catch carried) or a catch at another time (a late jump). Per throw, the ``ik_planner`` ablation
against the full loop (full settings, 30 throws, the same throws and noise): hammer seed 0 8/9 against 6/9
(throw 20 the planner's ``not_catchable``; throw 0 a catch at 0.94 s, late in the flight, that the noisy
prediction moved out of reach, the hand 15 cm off at T, where the IK took the earliest, 0.89 s), seed 1
7/12 against 8/12, racket seed 0 9/13 against 12/13. Measured, not kept (stop 32): a fallback that carries
a catch of the IK search while the IK reaches it (in place of the density) and asks the search again
whenever the planner finds nothing, committed or not — on 30 throws hammer seed 1 8/12 → 10/12 (throws 18
and 21 caught), seed 0, racket seeds 0 and 1 unchanged, the LWR with the bottle seed 1 22/27 → 21/27; on 100
throws per seed (``benchmarks/catching.py --throws 100 --no-ablations``) hammer seed 0 23/30 → 23/30, seed 1
26/38 → 25/38, racket seed 0 24/31 → 25/31, seed 1 23/28 → 22/28 (96/127 → 95/127); with ``freeze_before``
0.1 as well, racket seed 0 25/31 → 22/31, and on seed 2 hammer 23/40 → 21/40, racket 13/19 → 14/19. Its
cost: the IK search over every candidate on a throw that never comes into reach took 15 s of CPU in one
frame (quick mode). Differences of one to three throws in 30 are noise on the iCub: tune on 100.

Earlier catches (measured, not kept, stop 32). The per-throw diagnosis above has the full loop commit to a
catch late in the flight (0.94 s) where the IK search takes the earliest feasible time (0.89 s). The planner
was handed the candidate times in consecutive windows of ``w`` s from the first the arm reaches in time,
earliest first, the loop committing to the first window that gives a catch (plan, re-plans and
:meth:`CatchChoice.facing_catch` within the window; the carried catch unchanged). Catchable throws caught, full
settings, 100 throws per tuning seed (``benchmarks/catching.py --objects icub/hammer icub/racket --throws 100
--no-ablations``), hammer seeds 0, 1 and racket seeds 0, 1 against 23/30, 26/38, 24/31, 23/28 (96/127) without:
``w`` 0.08 21/30, 27/38, 24/31, 20/28 (92/127); 0.15 22/30, 27/38, 24/31, 23/28 (96/127); 0.3 23/30, 25/38,
24/31, 23/28 (95/127) — no gain (up to one planner call per window and frame).

"""

from __future__ import annotations

import numpy as np

from probmp.rotations import quat_to_matrix
from probmp.validation import check_array, check_float
from robots.catch_judge import CatchJudge, object_frames
from robots.workspace import in_grasp_region

__all__ = ["CatchChoice", "rotation_angles"]


def rotation_angles(R, M) -> np.ndarray:
    """Angles [rad] (...) between one rotation R (3, 3) and rotations M (..., 3, 3)."""
    R = check_array(R, "R", shape=(3, 3))
    M = check_array(M, "M")
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"M must be (..., 3, 3) rotations, got shape {M.shape}")
    tr = np.einsum("ab,...ab->...", R, M)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


class CatchChoice:
    """The loop's grasp choice for one robot and object (module docstring).

    Parameters
    ----------
    robot : robots.plant.Robot
    planner : robots.catch_planner.CatchPlanner
        Its reachable space scores and bounds the candidate poses.
    judge : robots.catch_judge.CatchJudge
        The palm test on the prediction and the object's symmetries.
    rest : ndarray (n_q,)
        The rest posture, the IK's start (:meth:`feasible`).

    Attributes
    ----------
    grasps : ndarray (n, 4, 4)
        The sample of demonstrated grasps (hand in the object frame, 96) and their images under the
        judge's symmetries.
    """

    def __init__(self, robot, planner, judge, rest):
        from robots.workspace import grasp_demonstrations

        if not isinstance(judge, CatchJudge):
            raise TypeError(f"judge must be a CatchJudge, got {type(judge).__name__}")
        self.robot, self.planner, self.judge = robot, planner, judge
        self.obj, self.settings = judge.obj, judge.settings
        self.rest = robot.check_q(rest, "rest", check_limits=True)
        G = grasp_demonstrations(self.obj, 96, random_state=7)
        self.grasps = np.concatenate([F @ G for F in judge.symmetries])
        self._grasp_R = np.ascontiguousarray(self.grasps[:, :3, :3])
        reach = planner.reachable
        self._reach_ll, self._wrist_ll = reach.gmm_.log_likelihood_function(), reach.wrist_gmm_.log_likelihood_function()

    def reachable(self, poses):
        """The reachable space's check of world hand poses (n, 4, 4) — its 9-D and wrist-centre log
        densities against its thresholds (:meth:`robots.reachable_space.ReachableSpace.contains`) —
        on the fast evaluators of
        :meth:`probmp.gmm.GaussianMixture.log_likelihood_function`.

        Returns
        -------
        (ndarray (n,) of bool, ndarray (n,), ndarray (n,))
            Contained; the two log densities.
        """
        from robots.pose_features import poses_to_features
        from robots.reachable_space import wrist_points

        reach = self.planner.reachable
        P = np.asarray(poses, float).reshape(-1, 4, 4)
        ll, wl = self._reach_ll(poses_to_features(P)), self._wrist_ll(wrist_points(P, reach.wrist_offset_))
        return (ll >= reach.threshold_) & (wl >= reach.wrist_threshold_), ll, wl

    def least_turn(self, R_hand, quaternions) -> np.ndarray:
        """The least rotation [rad] from the hand orientation to a demonstrated grasp of the object at
        each predicted orientation (a sample of 96 demonstrated grasps and their images under the
        object's symmetries; a lower bound of the turn a catch at that time asks for).

        Parameters
        ----------
        R_hand : ndarray (3, 3)
        quaternions : ndarray (n, 4)
            The object's predicted unit quaternions (w, x, y, z).

        Returns
        -------
        ndarray (n,)
        """
        # tr(Rᵀ Q_k G_j) = Σ_ab (Rᵀ Q_k)_ab (G_j)_ba: one (n, 9) × (9, 96) product
        A = np.einsum("ba,kbc->kac", np.asarray(R_hand, float), quat_to_matrix(quaternions)).reshape(-1, 9)
        tr = A @ self._grasp_R.transpose(0, 2, 1).reshape(-1, 9).T
        return np.arccos(np.clip(0.5 * (tr.max(axis=1) - 1.0), -1.0, 1.0))

    def palm_faces(self, poses, velocity):
        """Whether world hand poses have the object come into the palm, not from behind it.

        cos(hand z, velocity) ≤ ``max_facing``: the hand's z is its approach axis, out of the palm through
        the fingers' opening, and an object moving along +z passes the palm before it reaches the fingers
        (:meth:`robots.catch_judge.CatchJudge.palm_crossings` judges that a failure). The object's full velocity is used: the hand is
        nearly at rest at the catch (``match_speed`` 0).

        Parameters
        ----------
        poses : ndarray (4, 4) or (n, 4, 4)
        velocity : ndarray (3,)
            The object's velocity at the catch (world frame).

        Returns
        -------
        bool or ndarray (n,) of bool
            True everywhere for ``max_facing`` 1 or a zero velocity.
        """
        v = np.asarray(velocity, float)
        speed = float(np.linalg.norm(v))
        z = np.asarray(poses, float)[..., :3, 2]
        if speed <= 1e-9 or self.settings.max_facing >= 1.0:
            return np.ones(z.shape[:-1], dtype=bool)
        return z @ (v / speed) <= self.settings.max_facing

    def palm_ok(self, poses, state) -> np.ndarray:
        """The loop's palm test of world hand poses (n, 4, 4) for a catch at the predicted flight state
        ``state`` (13,): :meth:`palm_faces` (``max_facing``), with ``into_palm`` :meth:`robots.catch_judge.CatchJudge.comes_into_palm`, and with
        ``min_window`` > 0 a :meth:`robots.catch_judge.CatchJudge.grasp_window` of at least ``min_window``."""
        poses = np.asarray(poses, float).reshape(-1, 4, 4)
        ok = np.atleast_1d(self.palm_faces(poses, state[7:10]))
        if self.settings.into_palm and ok.any():
            ok[ok] = self.judge.comes_into_palm(poses[ok], state)
        if self.settings.min_window > 0 and ok.any():
            ok[ok] = self.judge.grasp_window(poses[ok], state) >= self.settings.min_window
        return ok

    def facing_catch(self, times, states, now: float, hand_pose, start=None):
        """The best catch over the demonstrated grasps that face the object, at any candidate time.

        Every third grasp of :attr:`grasps` (32 of the 96 demonstrated; all of them took 17–24 ms a call on
        the iCub with the hammer) carried to every predicted object pose (K × G world poses), kept
        where the time left is at least ``time_to_reach``, the hand can turn to it in time
        (``turn_rate``), the object comes into the palm (:meth:`palm_ok`) and the reachable space contains it; scored as :meth:`choose_grasp` scores (the reachable space's log densities less
        ``turn_weight`` × the turn and ``move_weight`` × the distance from the hand); the best of the
        ``verify_tries`` best that the arm reaches (:meth:`feasible`). The loop's fallback when every
        grasp equivalent to the planner's catch has the object come from behind the palm: the planner
        scores poses without the object's velocity, so its best catch can face away while another
        time and grasp faces the object.

        Parameters
        ----------
        times : ndarray (K,)
            Candidate times [s].
        states : ndarray (K, 13)
            The predicted flight states there (position, unit quaternion, velocity, ω).
        now : float
            [s]
        hand_pose : ndarray (4, 4)
            The hand's current pose.
        start : float, optional
            When the arm started towards its first catch [s] (default ``now``): :meth:`feasible`'s joint-speed
            check (``joint_time``) allows the time from then to the candidate time.

        Returns
        -------
        (int, ndarray (4, 4)) or None
            The index into ``times`` and the grasp (hand in the object frame); None when none qualifies.
        """
        s = self.settings
        times = check_array(times, "times", ndim=1)
        states = check_array(states, "states", shape=(len(times), 13))
        hand_pose = check_array(hand_pose, "hand_pose", shape=(4, 4))
        now = check_float(now, "now")
        if start is not None:
            start = check_float(start, "start")
        P = object_frames(states)
        grasps = self.grasps[::3]     # a third of the sample: the densities cost ~1 ms per 1000 poses
        W = np.matmul(P[:, None], grasps[None])                            # (K, G, 4, 4)
        left = times - now
        turn = rotation_angles(hand_pose[:3, :3], W[..., :3, :3])
        ok = np.repeat((left >= s.time_to_reach)[:, None], W.shape[1], axis=1)
        if s.turn_rate > 0:
            ok &= turn <= s.turn_rate * left[:, None]
        k, j = np.nonzero(ok)
        if k.size == 0:
            return None
        inside, ll, wl = self.reachable(W[k, j])
        for kk in np.unique(k[inside]):   # the loop's palm test on the reachable ones, per time
            m = inside & (k == kk)
            inside[m] = self.palm_ok(W[kk, j[m]], states[kk])
        score = ll + wl - s.turn_weight * turn[k, j] - s.move_weight * np.linalg.norm(
            W[k, j, :3, 3] - hand_pose[:3, 3], axis=1)
        left = times[k] - (now if start is None else start)
        i = self._best_feasible(W[k, j], score, inside, left)
        return None if i is None else (int(k[i]), grasps[j[i]])

    def _best_feasible(self, poses, score, ok, time_left):
        """Index of the best-scored of the ``verify_tries`` best poses (n, 4, 4) among ``ok`` (n,) that the arm
        reaches (:meth:`feasible`, with ``time_left`` [s], a number or one per pose), or None."""
        time_left = np.broadcast_to(np.asarray(np.nan if time_left is None else time_left, float), len(poses))
        for i in np.argsort(-np.where(ok, score, -np.inf))[:min(self.settings.verify_tries, int(ok.sum()))]:
            if self.feasible(poses[i], None if np.isnan(time_left[i]) else float(time_left[i])):
                return int(i)
        return None

    def feasible(self, pose, time_left=None) -> bool:
        """Whether the arm reaches a world hand pose (4, 4): the damped-least-squares IK
        (:func:`robots.ik.solve`, no restarts) from the rest posture, with the rest posture in the null
        space — the path the controller's own DLS takes from its start — converges within 5 mm and
        0.05 rad (``verify_ik``: the reachable space's density accepts some poses beyond the joint
        limits; about 0.2 ms). With ``time_left`` [s] and ``joint_time`` > 0, also whether the IK posture's
        largest joint move from the rest, over the joint's velocity limit, is at most ``joint_time`` ×
        ``time_left`` (the joints reach it in time)."""
        from robots.ik import solve

        q, info = solve(self.robot, np.asarray(pose, float), q0=self.rest, posture=self.rest, restarts=0,
                        max_iter=60, return_info=True)
        ok = bool(info.pos_error < 0.005 and info.rot_error < 0.05)
        if ok and time_left is not None and self.settings.joint_time > 0:
            # and the joints can move there in the time (``joint_time``)
            need = float(np.max(np.abs(q - self.rest) / self.robot.velocity_limits))
            ok = need <= self.settings.joint_time * max(float(time_left), 0.0)
        return ok

    def choose_grasp(self, grasp, object_pose, R_hand, n: int = 72, velocity=None, feasible: bool = False,
                     state=None, time_left=None):
        """Among the grasps equivalent to ``grasp`` — rotations about the object's axis (its z), which
        the grasp region treats alike, and their images under the object's symmetries
        (:func:`robots.catch_judge.object_symmetries`: the bottle's body grasped upside down) — the best by the reachable space's log densities (pose and
        wrist centre: postures away from the joint limits) less ``turn_weight`` × the turn from the
        hand, less ``face_weight`` × (1 − cos) of the angle between the palm's normal (the approach
        axis, reversed) and the object's incoming velocity across its axis (the object flies into the
        palm, not across the fingers), among those whose world pose the reachable space contains
        (``grasp`` itself when none qualifies).

        Parameters
        ----------
        grasp : ndarray (4, 4)
            The planned hand pose in the object's frame.
        object_pose : ndarray (4, 4)
            The object's frame at the catch.
        R_hand : ndarray (3, 3)
            The hand's current orientation.
        n : int
            Rotations tried (a grid over the full turn).
        velocity : ndarray (3,), optional
            The object's velocity at the catch (world frame); without it no facing term.

        feasible : bool
            Return the best of the ``verify_tries`` best-scored grasps that the arm reaches
            (:meth:`feasible`), or None when none of them does (and when the reachable space
            contains none).
        state : ndarray (13,), optional
            The object's predicted flight state at the catch, for ``into_palm`` (:meth:`robots.catch_judge.CatchJudge.comes_into_palm`).
        time_left : float, optional
            The arm's time to the catch [s], for :meth:`feasible`'s joint-speed check (``joint_time``).

        Returns
        -------
        ndarray (4, 4) or None
            The chosen hand pose in the object's frame.
        """
        a = np.linspace(-np.pi, np.pi, n, endpoint=False)
        Rz = np.zeros((n, 4, 4))
        Rz[:, 0, 0] = Rz[:, 1, 1] = np.cos(a)
        Rz[:, 1, 0], Rz[:, 0, 1] = np.sin(a), -np.sin(a)
        Rz[:, 2, 2] = Rz[:, 3, 3] = 1.0
        G = Rz @ grasp
        # the rotations that keep the pose in the grasp region as tightly as the planned grasp itself is
        # (the tightest of 5 mm / 5°, 1 cm / 10°, 2 cm / 20° it passes): all of them for the bottles' bodies,
        # whose region is round; with a fixed 5 mm / 5° a planned grasp 6 mm off kept none but itself
        ok = np.abs(a) < 1e-12
        for tol_pos, tol_deg in ((0.005, 5.0), (0.01, 10.0), (0.02, 20.0)):
            inside = in_grasp_region(self.obj, G, tol_pos=tol_pos, tol_rot=np.deg2rad(tol_deg))
            if inside[ok].all():
                ok = ok | inside
                break
        G = np.concatenate([F @ G[ok] for F in self.judge.symmetries])   # and their images under the symmetries
        ok = np.ones(len(G), dtype=bool)
        W = object_pose @ G[ok]
        ok_reach, ll, wl = self.reachable(W)
        if not ok_reach.any():
            return None if feasible else grasp
        turn = rotation_angles(np.asarray(R_hand, float), W[:, :3, :3])
        score = ll + wl - self.settings.turn_weight * turn
        if velocity is not None and self.settings.face_weight > 0:
            axis = object_pose[:3, 2]
            v = np.asarray(velocity, float)
            v = v - (v @ axis) * axis
            speed = float(np.linalg.norm(v))
            if speed > 1e-9:
                score = score - self.settings.face_weight * (1.0 + W[:, :3, 2] @ (v / speed))
        if velocity is not None:
            # the object must not come from behind the palm
            if state is None:
                ok_reach &= self.palm_faces(W, velocity)
            elif ok_reach.any():
                ok_reach[ok_reach] = self.palm_ok(W[ok_reach], state)
            if not ok_reach.any():
                return None if feasible else grasp
        score = np.where(ok_reach, score, -np.inf)
        if not feasible:
            return G[ok][int(np.argmax(score))]
        j = self._best_feasible(W, score, ok_reach, time_left)
        return None if j is None else G[ok][j]
