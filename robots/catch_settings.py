"""The closed catching loop's settings and its result (:mod:`robots.catching`).

:class:`CatchSettings` holds every setting of the loop with its default — the full system — and,
beside each one that was tuned, what was measured for it (catchable throws caught, seeds and
throw counts), so that a later change knows what was tried. The ablations of the report are
settings too (``timed``, ``coupled``, ``flight``, ``selection``). :class:`CatchOutcome` is one
throw's result, with :data:`FAILURES` the failure causes in the order the judge checks them
(:class:`robots.catch_judge.CatchJudge`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from probmp.validation import check_float, check_int, check_positive

__all__ = ["CatchSettings", "CatchOutcome", "FAILURES"]

#: The failure causes, in the order they are checked.
FAILURES = ("tracking_lost", "not_catchable", "late", "fingers_hit", "posture_limits", "torque_limit", "missed")


@dataclass
class CatchSettings:
    """Settings of the closed loop (the defaults are the full system).

    Parameters
    ----------
    sensor_rate : float
        Mocap frames per second [Hz] (divides 1/dt).
    dt : float
        Control period and plant step [s].
    pred_dt : float
        Step of the predicted trajectory [s].
    n_candidates : int
        Candidate catch times handed to the planner.
    time_to_reach : float
        The arm's least time to reach a catch [s] (earlier candidates are excluded).
    min_frames : int
        Frames fused before the first plan.
    freeze_before : float
        No re-planning in the last ``freeze_before`` s before T [s]. 0.06; 0.1 (with an IK fallback,
        :mod:`robots.catch_choice`, "not catchable") on 100 throws: racket seed 0 25/31 → 22/31 — not kept.
    close_level : float
        Closure at which the fingers count as closed.
    coupling_speed : float
        v_ref of the coupling distance [m/s] (:mod:`robots.catching`'s docstring).
    turn_rate : float
        The hand's feasible turning speed [rad/s] for the catch selection: candidate times whose
        least rotation from the current hand (over the equivalent grasps) exceeds ``turn_rate``
        times the time left are not handed to the planner (0: every time is handed over). 4 (was 2):
        the iCub's joints turn the hand faster (with 2, on catchable hammer throws of seed 0 the planner
        said "not catchable" at most frames, 57 of 58 on one; how many of those the filter caused was
        not counted); catchable throws caught (30 throws, seeds 0 + 1) iCub
        hammer 16/28 with 2, 19/28 with 4, 19/28 with 0; the LWR with the bottle 38/48 with 2, 37/48
        with 4 (the flight model of 80 throws).
    match_speed, match_max, match_time : float
        The hand passes the catch point moving along with the object: ``match_speed`` × its speed,
        at most ``match_max`` [m/s], reached over the last ``match_time`` [s]
        (:meth:`robots.catching.CatchingSystem.reach_target`; ``match_speed=0``: the hand arrives at rest).
        0: the iCub with the hammer, seed 0, 30 throws (9 catchable), full settings: 6/9 caught with 0, 3/9
        with 0.3 and 2/9 with 0.6 (more ``late`` and ``fingers_hit``: the grasp window and the coupling's
        arrival time are those of a hand held still at the grasp).
    turn_weight : float
        The planner's score penalty per radian of turn from the current hand
        (:meth:`robots.catch_planner.CatchPlanner.plan`). 15 (was 5): on the LWR with the bottle,
        whose catch orientations spread by about ±90° around the start posture's, the turn was the
        main failure (catchable throws caught 1/8 with 5, 4/8 with 15, the benchmark's first 10
        throws, seed 0; the iCub's hammer 1/5 and racket 4/5 unchanged).
    move_weight : float
        The planner's score penalty per metre between the hand's current position and a candidate's
        (:meth:`robots.catch_planner.CatchPlanner.plan`; the loop hands it the hand's current pose, whose
        position was 0 before). 0 here; :func:`robots.catch_setup.build_system` sets 10 on the LWR: catchable
        throws caught (30 throws each) on the LWR with the bottle seed 1 15/24 → 18/24 (30: 18/24; the
        elbow-limit and reaching failures of the LWR paragraph of :mod:`robots.catching`, partly), seed 0
        22/24 → 22/24 (with 20 throws, other ones: seed 1 11/17 → 10/17, seed 0 15/20 → 16/20); on the
        iCub the hammer seed 0 9/16 → 9/16 but seed 1 9/12 → 7/12 (2 posture limits), the racket seed 1
        9/11 → 9/11.
    face_weight : float
        The grasp choice's penalty on a palm that does not face the object's incoming velocity
        (:meth:`robots.catch_choice.CatchChoice.choose_grasp`). 20: LWR with the bottle, catchable throws caught
        6/20 with 0, 9/20 with 5 or 20 (seed 0, 20 throws), and on the held-out seed 1 1/17 with 0,
        5/17 with 20; the iCub's hammer 8/16 with 0, 5 and 20 (seed 0, 30 throws).
    max_facing : float
        In [−1, 1]: the largest cosine between the hand's approach axis (its z, out of the palm through
        the fingers' opening) and the object's velocity at the catch for a grasp the loop commits to
        (:meth:`robots.catch_choice.CatchChoice.palm_faces`): larger, the object comes from behind the palm, through it,
        before the fingers close (the judge's ``fingers_hit``, :meth:`robots.catch_judge.CatchJudge.palm_crossings`).
        Checked on the grasp choice's equivalent grasps and on the committed catch as the prediction
        improves; 1 (the default) switches it off: 0.2 did not raise the success rate (:mod:`robots.catch_choice`,
        "Palm facing", for the numbers).
    into_palm : bool
        The grasp the loop commits to must have the object come into the palm by the judge's own test
        (:meth:`robots.catch_judge.CatchJudge.comes_into_palm`: the object flown back ``look_back`` s from its predicted
        state at the catch does not cross the palm of a hand held still at the grasp) — in the grasp choice,
        on the carried catch and in the fallback :meth:`robots.catch_choice.CatchChoice.facing_catch` (:mod:`robots.catch_choice`,
        "Into the palm": on the tuning seeds 46/83 → 51/83 catchable throws caught over the three objects).
    look_back : float
        [s] of the predicted approach checked by ``into_palm``.
    min_window : float
        [s]; > 0: the palm test (:meth:`robots.catch_choice.CatchChoice.palm_ok`) also asks that the object, on its predicted
        flight within ±``window_span`` of the catch, spend at least ``min_window`` in the grasp volume of a
        hand held still at the grasp (:meth:`robots.catch_judge.CatchJudge.grasp_window`; :mod:`robots.catch_choice`, "Grasp window"):
        0.005 (was 0: no such test); 0.008 refused too many (:mod:`robots.catch_choice`).
    window_span : float
        [s], the half width of the flight that :meth:`robots.catch_judge.CatchJudge.grasp_window` looks at.
    symmetric : bool
        Grasps carried by the object's symmetries (:func:`robots.catch_judge.object_symmetries`: the bottles upside
        down) count as grasps, for the choice and the judging. Off: on the LWR with the bottle
        (face_weight 20) the catchable throws caught were 9/20 with and 9/20 without (seed 0) and
        2/17 with, 5/17 without (seed 1).
    exponent, max_speed, max_acceleration : float
        Of :class:`ds.timed.TimedReach`.
    rot_exponent, max_omega : float
        The orientation DS's closing exponent and angular speed limit [rad/s]. ``max_omega`` 12 (was 4):
        with 4 the cap bound while the joints had headroom (the iCub's hand turned at 3.7 rad/s towards
        a catch 170° away and reached T 70° short); the joint speed limits are the controller's
        (uniform scaling, :func:`robots.sim.simulate`). iCub with the hammer, 40 throws, seed 0: catchable
        throws caught 7/20 with 4, 9/20 with 8, 10/20 with 12; held-out seed 2 7/15 → 8/15; the racket
        (seed 0) 9/18 with 4, 8 and 12; the LWR with the bottle 18/34 (seed 0) with 4, 8 and 12.
    tau_min : float
        The floor of the time left τ in the timed reach (:class:`ds.timed.TimedReach`) and the
        orientation DS [s]: their gains c/τ stay at most c/``tau_min``. 0.15 (was 0.05): with 0.05
        the outer loop's gain near T (2/0.05 = 40/s, and 30/s on the orientation) reached the
        bandwidth of the joint tracking (kp = 1600/s², ω = 40/s) and the hand oscillated about the
        catch pose (1–4 cm, 5–20°, 0.5–1 m/s after T); iCub with the hammer, seed 2, the first 15
        catchable throws: caught 4 with 0.05, 6 with 0.1, 7 with 0.15, 0.2 and 0.3.
    timed, coupled, flight, selection
        The ablations: ``timed=False`` the plain DS; ``coupled=False`` the fingers close on a
        timer (``timer_lead`` s before the planned T); ``flight`` is the name of the flight
        model used (a key of the system's ``flight_models``); ``selection="ik"`` the IK-based
        catch selection.
    timer_lead : float or None
        [s]; None: the timer that makes the fingers, closing from open at the hand's ``max_rate``,
        reach ``close_at`` exactly at the planned T (``close_at / max_rate``: 0.12 s on the iCub with
        the handles, 0.107 s on the LWR with the bottles; a fixed 0.12 s closed the LWR's fingers
        13 ms early, on the bottle).
    verify_ik, verify_tries, verify_exclude
        Check a planned catch pose by the IK from the rest posture (:meth:`robots.catch_choice.CatchChoice.feasible`)
        before committing to it: the best of the ``verify_tries`` (at most 1000) best equivalent grasps that passes
        is taken; when none does, the planner runs again (``replans``) without the candidate times within
        ``verify_exclude`` [s] of that catch. On the iCub with the hammer (seed 2, the first 15
        catchable throws) 3 of the 15 last plans were poses the IK did not reach from any start.
    replans : int
        When no equivalent grasp of the planned catch passes (in the reachable space, reached by the IK,
        the palm facing the object), the planner runs again, up to ``replans`` times, each time without
        the candidate times within ``verify_exclude`` of the catches rejected so far. 1: 3 was tried
        with ``max_facing`` 0.2 (:mod:`robots.catch_choice`, "Palm facing").
    ik_every : int
        The IK selection runs every ``ik_every`` frames (it is slow).
    kp : float
        Joint stiffness of the inverse-dynamics tracking [1/s²] (:func:`robots.sim.simulate`).
    joint_time : float
        The grasp choice's joint-speed check (:meth:`robots.catch_choice.CatchChoice.choose_grasp` with ``time_left``): a
        grasp whose IK posture from the rest posture (:meth:`robots.catch_choice.CatchChoice.feasible`) moves some joint j by
        more than ``joint_time`` × its velocity limit × the time since the arm started towards its first
        catch, up to T, is not taken (0: no check, as before; :mod:`robots.catching`, "Reaching errors"). 0.8: the LWR with
        the bottle, catchable throws caught 40/48 → 42/48 (30 throws, seeds 0 and 1: 22 → 23, 18 → 19; 0.5
        33/48, 1.0 40/48, 1.2 41/48, 0.8 with 3 re-plans 42/48) and on other throws (20, seeds 0 and 1)
        26/37 → 27/37 (1.0: 27/37): 66/85 → 69/85 over the four sets, the throws it turns away counted
        as ``not_catchable``; the iCub's hammer and racket (seed 1, 30 throws, 12 and 11 catchable) caught
        the same throws with 0.8 and 1.2, and seed 0 (16 and 15 catchable) with 0.8 (their joints are faster:
        the check rarely acts). With 0.8, ``verify_tries`` 12 (more equivalent grasps tried before a re-plan)
        caught 20/24 and 10/17 against 19/24 and 10/17 (the LWR, seed 1, 30 and 20 throws): not kept.
    """

    sensor_rate: float = 100.0
    dt: float = 1e-3
    pred_dt: float = 0.02
    n_candidates: int = 40
    time_to_reach: float = 0.25
    min_frames: int = 5
    freeze_before: float = 0.06
    close_level: float = 0.6
    coupling_speed: float = 1.0
    turn_rate: float = 4.0
    match_speed: float = 0.0
    tau_min: float = 0.15
    match_max: float = 1.5
    match_time: float = 0.15
    turn_weight: float = 15.0
    face_weight: float = 20.0
    move_weight: float = 0.0
    max_facing: float = 1.0
    into_palm: bool = True
    look_back: float = 0.1
    min_window: float = 0.005
    window_span: float = 0.02
    symmetric: bool = False
    exponent: float = 2.0
    max_speed: float = 1.5
    max_acceleration: float = 25.0
    rot_exponent: float = 1.5
    max_omega: float = 12.0
    timed: bool = True
    coupled: bool = True
    flight: str = "learned"
    selection: str = "planner"
    timer_lead: float | None = None
    ik_every: int = 4
    verify_ik: bool = True
    verify_tries: int = 4
    verify_exclude: float = 0.06
    replans: int = 1
    kp: float = 1600.0
    joint_time: float = 0.8

    def __post_init__(self):
        for name in ("sensor_rate", "dt", "pred_dt", "coupling_speed", "max_speed", "max_acceleration", "max_omega",
                     "kp", "close_level"):
            check_positive(getattr(self, name), name)
        if self.timer_lead is not None:
            check_positive(self.timer_lead, "timer_lead")
        check_positive(self.time_to_reach, "time_to_reach", strict=False)
        check_positive(self.turn_rate, "turn_rate", strict=False)
        check_positive(self.joint_time, "joint_time", strict=False)
        check_positive(self.turn_weight, "turn_weight", strict=False)
        check_positive(self.face_weight, "face_weight", strict=False)
        check_positive(self.move_weight, "move_weight", strict=False)
        check_float(self.max_facing, "max_facing", minimum=-1.0, maximum=1.0)
        check_float(self.look_back, "look_back", minimum=0.005, maximum=1.0)
        check_float(self.min_window, "min_window", minimum=0.0, maximum=1.0)
        check_float(self.window_span, "window_span", minimum=0.001, maximum=0.5)
        check_positive(self.match_speed, "match_speed", strict=False)
        check_positive(self.match_max, "match_max")
        check_positive(self.match_time, "match_time")
        check_positive(self.freeze_before, "freeze_before", strict=False)
        check_positive(self.verify_exclude, "verify_exclude", strict=False)
        for name in ("verify_ik", "symmetric", "into_palm"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool, got {type(getattr(self, name)).__name__}")
        check_float(self.exponent, "exponent", minimum=1.0)
        check_float(self.rot_exponent, "rot_exponent", minimum=0.1)
        check_positive(self.tau_min, "tau_min")
        for name in ("n_candidates", "min_frames", "ik_every"):
            check_int(getattr(self, name), name, minimum=1)
        check_int(self.verify_tries, "verify_tries", minimum=1, maximum=1000)   # (each try is an IK solve)
        check_int(self.replans, "replans", minimum=0, maximum=100)
        if not self.close_level <= 1.0:
            raise ValueError(f"close_level must be in (0, 1], got {self.close_level!r}")
        if self.flight not in ("learned", "ballistic") and not isinstance(self.flight, str):
            raise TypeError(f"flight must be a str naming a flight model, got {type(self.flight).__name__}")
        if self.selection not in ("planner", "ik"):
            raise ValueError(f"selection must be 'planner' or 'ik', got {self.selection!r}")


@dataclass
class CatchOutcome:
    """Result of one throw through the loop.

    Attributes
    ----------
    success : bool
    cause : str or None
        One of :data:`FAILURES` (None on success).
    close_time : float
        When the fingers closed [s] (NaN if never).
    plan_time : float
        The last planned catch time T [s] (NaN if none).
    n_plans : int
        Plans computed.
    position_error : float
        Distance of the hand to its last target at T [m].
    t, X, closure : ndarray
        Control times (n,), hand poses (n, 4, 4), finger closure (n,).
    q : ndarray (n, n_q)
    predicted : list of (t_frame, times, positions)
        Predicted grasp-point trajectories (every 5th plan).
    targets : ndarray (m, 4)
        (time, catch position) of the plans.
    sensor_frame_s, control_step_s : ndarray
        Seconds per sensor frame (tracker + prediction + planner) and per control step (DS +
        fingers; the IK's share is inside the simulator's step).
    wall_time, real_time_factor : float
    target_pose : ndarray (4, 4) or None
        The last planned hand pose.
    tracked_t, tracked : ndarray (f,), (f, 13)
        The sensor frames' times and the tracker's state estimates there (once it has one).
    """

    success: bool
    cause: str | None
    close_time: float
    plan_time: float
    n_plans: int
    position_error: float
    t: np.ndarray
    X: np.ndarray
    closure: np.ndarray
    q: np.ndarray
    predicted: list = field(default_factory=list)
    targets: np.ndarray = None
    sensor_frame_s: np.ndarray = None
    control_step_s: np.ndarray = None
    wall_time: float = math.nan
    real_time_factor: float = math.nan
    target_pose: np.ndarray = None
    tracked_t: np.ndarray = None
    tracked: np.ndarray = None
