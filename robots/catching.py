"""Catching in flight, closed loop: sensor → tracker → prediction → planner → coupled timed DS → DLS IK → Drake.

Report Sec. 1.2.3 (Kim, Shukla & Billard, T-RO 2014). One throw of :mod:`robots.throws`
(ground truth sampled at the control rate) runs through

1. the motion-capture sensor (:class:`robots.throws.MocapSensor`, ``sensor_rate``);
2. the :class:`ds.flight.FlightTracker` with a fitted :class:`ds.flight.FlightDynamics`
   (learned, or the ballistic law for the ablation), and its predicted trajectory (the two-step
   Adams–Bashforth rule, ``method="ab2"``: 0.85 → 0.57 ms a frame for tracker and prediction; catchable
   throws caught on tuning seeds 36/79 with the midpoint rule, 40/79 with it, 89 of 100 outcomes the same);
3. the :class:`robots.catch_planner.CatchPlanner` (or, for the ablation, the IK-based
   :class:`robots.ik_catch_search.IKCatchSearch`) over the predicted trajectory: the catch time
   T and the hand pose, re-planned at every sensor frame until ``freeze_before`` s before T;
4. at the control rate (1 kHz), the **timed reach** (:class:`ds.timed.TimedReach` on the
   master DS of a :class:`ds.cds.CoupledDS`, or the plain DS for the ablation) towards the
   catch position, a timed linear DS on the rotation group for the orientation
   (ω = c θ u / max(T − t, τ_min), its own DS, not a slave of the CDS), and the **fingers**
   (:mod:`robots.hand`) driven by the CDS's slave through the coupling on the distance
   (or closing on a timer for the ablation);
5. :func:`robots.sim.simulate`: damped-least-squares IK of the task velocity, inverse
   dynamics and the discrete Drake plant at 1 kHz, the joints that do not move the hand (the iCub's
   head and left arm) welded at the rest posture (``locked="still"``: the plant's step 1.2–1.3× faster;
   on the whole plant those PD-held joints swung by up to 0.19 rad during a catch; the same outcomes on
   80 iCub tuning throws).

Coupling distance. The CDS couples the fingers to the distance Φ of the hand to its target;
in catching the target of the grasp is the object, which comes to the hand: Φ = v_ref (τ − L)⁺
with τ = T_a − t + g(T − t) (x − x*(t))·w/‖w‖² the time until the object's grasp point reaches the
hand: its arrival T_a at the planned catch (T, and in the last ``freeze_before``, when the catch
no longer moves, T shifted by the newest prediction of the object at T), shifted by the part of
the hand's deviation from its target x*(t) along the relative velocity w of object and hand at
the catch that the timed reach's own law leaves at T (g = (τ_min/τ)^c e^{−c} above τ_min,
e^{−cτ/τ_min} below; 1 for the plain-DS ablation). With g = 1 (the hand's deviation as if it
stayed where it is) the fingers closed up to 14 ms early on the iCub while the hand was still
coming (hammer, seed 2, the first 15 catchable throws: 7 caught with g = 1, 8 with the law's g;
the newest-prediction T_a changed none of these nor of 20 on the LWR with the bottle: 11 caught either way). v_ref τ is the object's distance to the
hand at the speed ``coupling_speed`` of the human demonstrations' reach, so the fingers close
on the predicted intercept, corrected by where the hand really is. L is the finger loop's
lag, calibrated once (:meth:`CatchingSystem.closure_lag`): with the hand on the object's path
the fingers close (reach ``close_at``) at contact.

Catch selection. Grasps equivalent up to a rotation about the object's axis are the same
catch for the grasp region; the hand turns at a limited speed (joint speed limits). So the
candidate times handed to the planner are those whose least turn from the current hand
(:meth:`CatchingSystem.least_turn`) fits ``turn_rate`` × the time left, and the planned grasp is
replaced by its equivalent that the hand turns to least among those in the reachable space
(:meth:`CatchingSystem.choose_grasp`), the best of its few best that the damped-least-squares IK
reaches from the rest posture (:meth:`CatchingSystem.feasible`; the density accepts some poses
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
(``fingers_hit`` by :meth:`CatchingSystem.palm_crossings`) are committed grasps with the palm facing
away from the incoming object: iCub with the hammer, 30 throws, seeds 0 and 1 (28 catchable), the
cosine of the hand's approach axis (z) and the object's velocity relative to the hand at the closing
step was +0.36 … +0.85 on the 5 such failures (the object crossed the palm plane 6–15 ms before the
closure, at 5–8 m/s), −0.72 … +0.12 on the 18 catches; the planned grasp on the true flight at T agreed
within 0.1 (+0.29 … +0.81). A real palm stops such an object: a physical failure, not the judge's.
Filtering the candidate times by whether some demonstrated grasp faces the object would not act:
the hammer's demonstrated orientations span about 170° about the handle, and a sample of 96 has one
with cosine ≤ 0.2 at 99.5 % of the predicted times of 30 throws (hammer; 100 % racket, bottle); what
faces away is the planned grasp and its equivalents that stay in the region as tightly, in the
reachable space and reached by the IK. So the check is on those (:meth:`CatchingSystem.palm_faces`
in :meth:`CatchingSystem.choose_grasp` and on the carried catch, re-planning up to ``replans`` times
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
geometrically: the object's grasp segment crossing the palm's box (:meth:`CatchingSystem.palm_crossings`).
On held-out seed 2 (iCub, hammer, 100 throws) all 13 ``fingers_hit`` failures among the throws the ground
truth calls catchable were such crossings with the hand on its planned pose (0.2–1.2 cm off), the committed
grasp's palm turned away from the object on its true flight (cosine +0.08 … +0.94), while the truth's
own search had found a grasp the object comes into. The same test on the prediction —
:meth:`CatchingSystem.comes_into_palm`, the object flown back ``look_back`` s from its predicted state at
the catch towards a hand held still at the grasp — filters the grasp choice and the carried catch, and when
no grasp equivalent to the planner's catch passes, :meth:`CatchingSystem.facing_catch` takes the best
demonstrated grasp over all candidate times that does. Catchable throws caught, tuning seeds (the truth
before its palm condition, :func:`robots.catch_setup.ground_truth_catchable`), off → on: hammer seed 0
(40 throws) 13/20 → 15/20, seed 1 (60) 6/19 → 7/19; racket seed 1 (60) 9/20 → 11/20 (its ``fingers_hit``
5 → 0, ``late`` and ``posture_limits`` 2 → 4); the LWR with the bottle seed 1 (30) 18/24 → 18/24 (with all 96 grasps in the fallback; it takes a third
of them since, which found a catch on the same 5 of 12 sample throws, 1.6 against 7.4 ms a call). The
cosine alone (``max_facing`` 0 with the fallback, ``into_palm`` off): hammer seed 0 14/20, seed 1 8/19 —
it also refuses grasps the object reaches beside the palm (the truth's accepted grasps had cosines up
to +0.30).

The LWR's ``posture_limits`` (with the bottle, seed 1, 30 throws: 3 of 24 catchable): the elbow A4 on
its lower limit at T on two (one with A6 on its limit too), 20 and 19 cm short; the third 4.8 cm short
with A7 at 1.14× its speed limit. The IK from the rest posture reaches all three targets (A4 at 0.08–0.21
of its range): it is the closed loop's DLS path that runs the elbow into its limit, from a rest
posture with A4 at 0.04 of its range. A null-space posture with each joint at least 15 % of its range
from its limits changed none of the 24 outcomes — not kept. The 4 ``fingers_hit`` there had the hand
2.7–4.3 cm off its planned pose at T, the object among the fingers but out of the grasp volume at the
closure (coming into the palm, cosine −0.05 … −0.96): reaching errors, classified before
``posture_limits`` by the order of the checks. (These numbers without the planner's move term,
``move_weight`` 0; with it, 6 of the 9 failures of that run remain — ``CatchSettings.move_weight``.)

Reaching errors (per-throw diagnosis: the LWR with the bottle, seed 1, 30 throws, 24 catchable; the iCub's
hammer and racket, seed 1, 30 throws each, 12 and 11 catchable). The joint reference is tracked: the hand of
the reference posture q_d at T lies 0.01–0.85 cm from the measured hand (|q − q_d| ≤ 0.024 rad on the LWR,
up to 0.1 rad on one iCub joint), and the planned pose is as far from fk(q_d) as from the hand (within
3.5 mm) — the error at T is the reference's own, which no velocity or acceleration feed-forward into
the inverse dynamics removes. The committed catch moved 0.7–4.7 cm in the last 200 ms before T, its last
jump over 5 mm 60–140 ms before T (5–15 mm), alike on catches and failures. What separates the LWR's
failures is the hand's distance 200 ms before T (6–24 cm, median 12; catches 0.7–16, median 3.3): the
damped step sat at the joints' velocity limits for most of the reach, and where the turn asked 5–12 rad/s
(A7 at its limit, 2.3–3.5 rad/s realised) the uniform scaling cut the hand to 0.3–0.8 m/s of the
1.1–1.5 commanded. Measured on the same throws (the LWR with the bottle, seeds 0 and 1, 30 throws each,
48 catchable; 40 caught before): the velocity limits shortening the step's angular part first (the
position task keeping its speed; tried as an option of :func:`robots._chain_kernels.limit_aware_velocity`
and :func:`robots.sim.simulate`, removed) 34/48 — the hand then reached within 2 mm where it had been 6.5 and 19 cm
off, but the orientation did not: the turn, not the reach, is what the time does not allow (not kept); a
filter of the candidate times by the object's distance from the hand over the time left, at 0.8 or
0.6 m/s, 40/48 (not kept); the reach's ``exponent`` 1.5 41/48, 1.7 40/48; ``rot_exponent`` 1.0 38/48
(with ``exponent`` 1.5 38/48); ``turn_weight`` 25 17/24 and ``turn_rate`` 2.5 18/24 against 18/24 (seed
1) — none kept. The fingers' timing is not it either: they closed 0.5 and 1.75 ms (medians; the LWR with
the bottle seed 1, the iCub's hammer seed 0, 31 passages) after the middle of the object's passage through
the grasp volume (4–34 ms long), and closing them 1.5 ms earlier changed none of 40 catchable throws there,
3 ms earlier lost one catch on each. What helped a little is refusing, in the grasp choice, the grasps
whose IK posture the joints cannot reach at their speed in the time (``joint_time``).

Grasp window (``min_window``). The iCub's ``fingers_hit`` and ``late`` failures with the hand on its planned
pose (within 2 cm and 5°) are closures outside a short passage: the judge's grasp volume asks the approach
axis within 20° of the direction to the handle from the palm, which an object passing obliquely holds for
only a few ms (hammer seed 1, the truth's flight at the committed pose: 0, 6 and 15 ms on the 3 failures,
4–26 ms on the catches; the racket seed 0's 2 ``late``: the orientation within 20° for 4–6 ms, the fingers
closing 3–6 ms after). :meth:`CatchingSystem.grasp_window` is that passage's length on the prediction, the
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
"not catchable" (every ``ik_every`` frames, the first grasp that :meth:`CatchingSystem.feasible` reaches in
time and the object comes into): hammer seed 1 7/12 → 7/12 (its 2 ``not_catchable`` became ``fingers_hit``
and ``posture_limits``), racket seed 0 11/13 → 11/13; ``turn_rate`` 0: hammer seed 0 6/9 → 7/9, seed 1
7/12 → 7/12, racket seed 0 11/13 → 11/13 (with 2, 4 and 0 measured before, ``turn_rate``).

Outcome (:class:`CatchOutcome`). The fingers **close** at the first control step where the
closure reaches ``close_at`` = min(``close_level``, the blocking closure of the object's width
:data:`robots.hand.OBJECT_WIDTH`): a handle narrower than the closed aperture is trapped at
``close_level``; a wider object (the bottles on the LWR's hand) stops the fingers where the
aperture equals its width, so the fingers are on it at that closure and cannot close further.
The catch succeeds when, at that step, the hand pose in the object's (true) frame lies in the
object's grasp region (:func:`robots.workspace.in_grasp_region` with 2 cm and 20°: the object's
grasp segment within 2 cm of the palm's grasp point, the hand within 20° of a demonstrated grasp
orientation) and the object has not come through the palm before, in the object's frame or, with ``symmetric``, in one of its symmetric images
(:func:`object_symmetries`: the bottles' body grasped upside down). A failure gets one cause, checked in this order: ``tracking_lost`` (the tracker
never had an estimate), ``not_catchable`` (the planner never found a catch), ``late`` (the
object was in the grasp volume before the fingers closed, or they never closed),
``fingers_hit`` (the object came through the palm before the fingers closed —
:meth:`CatchingSystem.palm_crossings` — or the fingers closed on it among them — the region with
``finger_length`` and 45° — but out of the grasp volume), ``posture_limits`` (the catch posture was not reached at
T — more than 2 cm or 20° from the planned hand pose: too far from the start for the time left,
or beyond the joint limits), ``torque_limit`` (the inverse dynamics asked for more
than a joint's effort limit, estimated every 10 ms from the logged motion), ``missed`` (the
hand closed where the object was not: prediction or tracking error). On a throw the planner calls not catchable, or
on bad input, the arm goes to its rest posture, with no exception in the loop.

:func:`robots.catch_setup.build_system` assembles a system from its learned parts. The module
is longer than the usual 500 lines: the settings (each documented), the loop at two rates and
its judge are one concept, the closed loop of one catch.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ds.cds import CoupledDS
from ds.flight import FlightDynamics, FlightTracker
from ds.timed import TimedReach
from probmp.rotations import quat_to_matrix
from probmp.validation import check_array, check_float, check_int, check_positive
from robots.hand import OBJECT_WIDTH, Hand
from robots.ik import rotation_error
from robots.throws import GRAVITY, MocapSensor, Throw
from robots.workspace import grasp_region, in_grasp_region

__all__ = ["CatchSettings", "CatchOutcome", "CatchingSystem", "FAILURES", "object_poses",
           "object_symmetries"]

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
        No re-planning in the last ``freeze_before`` s before T [s].
    close_level : float
        Closure at which the fingers count as closed.
    coupling_speed : float
        v_ref of the coupling distance [m/s] (module docstring).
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
        (:meth:`CatchingSystem.reach_target`; ``match_speed=0``: the hand arrives at rest).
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
        elbow-limit and reaching failures of the module docstring's LWR paragraph, partly), seed 0
        22/24 → 22/24 (with 20 throws, other ones: seed 1 11/17 → 10/17, seed 0 15/20 → 16/20); on the
        iCub the hammer seed 0 9/16 → 9/16 but seed 1 9/12 → 7/12 (2 posture limits), the racket seed 1
        9/11 → 9/11.
    face_weight : float
        The grasp choice's penalty on a palm that does not face the object's incoming velocity
        (:meth:`CatchingSystem.choose_grasp`). 20: LWR with the bottle, catchable throws caught
        6/20 with 0, 9/20 with 5 or 20 (seed 0, 20 throws), and on the held-out seed 1 1/17 with 0,
        5/17 with 20; the iCub's hammer 8/16 with 0, 5 and 20 (seed 0, 30 throws).
    max_facing : float
        In [−1, 1]: the largest cosine between the hand's approach axis (its z, out of the palm through
        the fingers' opening) and the object's velocity at the catch for a grasp the loop commits to
        (:meth:`CatchingSystem.palm_faces`): larger, the object comes from behind the palm, through it,
        before the fingers close (the judge's ``fingers_hit``, :meth:`CatchingSystem.palm_crossings`).
        Checked on the grasp choice's equivalent grasps and on the committed catch as the prediction
        improves; 1 (the default) switches it off: 0.2 did not raise the success rate (module docstring,
        "Palm facing", for the numbers).
    into_palm : bool
        The grasp the loop commits to must have the object come into the palm by the judge's own test
        (:meth:`CatchingSystem.comes_into_palm`: the object flown back ``look_back`` s from its predicted
        state at the catch does not cross the palm of a hand held still at the grasp) — in the grasp choice,
        on the carried catch and in the fallback :meth:`CatchingSystem.facing_catch` (module docstring,
        "Into the palm": on the tuning seeds 46/83 → 51/83 catchable throws caught over the three objects).
    look_back : float
        [s] of the predicted approach checked by ``into_palm``.
    min_window : float
        [s]; > 0: the palm test (:meth:`CatchingSystem.palm_ok`) also asks that the object, on its predicted
        flight within ±``window_span`` of the catch, spend at least ``min_window`` in the grasp volume of a
        hand held still at the grasp (:meth:`CatchingSystem.grasp_window`; module docstring, "Grasp window"):
        0.005 (was 0: no such test); 0.008 refused too many (module docstring).
    window_span : float
        [s], the half width of the flight that :meth:`CatchingSystem.grasp_window` looks at.
    symmetric : bool
        Grasps carried by the object's symmetries (:func:`object_symmetries`: the bottles upside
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
        Check a planned catch pose by the IK from the rest posture (:meth:`CatchingSystem.feasible`)
        before committing to it: the best of the ``verify_tries`` (at most 1000) best equivalent grasps that passes
        is taken; when none does, the planner runs again (``replans``) without the candidate times within
        ``verify_exclude`` [s] of that catch. On the iCub with the hammer (seed 2, the first 15
        catchable throws) 3 of the 15 last plans were poses the IK did not reach from any start.
    replans : int
        When no equivalent grasp of the planned catch passes (in the reachable space, reached by the IK,
        the palm facing the object), the planner runs again, up to ``replans`` times, each time without
        the candidate times within ``verify_exclude`` of the catches rejected so far. 1: 3 was tried
        with ``max_facing`` 0.2 (module docstring, "Palm facing").
    ik_every : int
        The IK selection runs every ``ik_every`` frames (it is slow).
    kp : float
        Joint stiffness of the inverse-dynamics tracking [1/s²] (:func:`robots.sim.simulate`).
    joint_time : float
        The grasp choice's joint-speed check (:meth:`CatchingSystem.choose_grasp` with ``time_left``): a
        grasp whose IK posture from the rest posture (:meth:`CatchingSystem.feasible`) moves some joint j by
        more than ``joint_time`` × its velocity limit × the time since the arm started towards its first
        catch, up to T, is not taken (0: no check, as before; module docstring, "Reaching errors"). 0.8: the LWR with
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


def object_poses(throw: Throw) -> np.ndarray:
    """World poses (T, 4, 4) of the object's frame (origin at the grasp point) along a throw."""
    if not isinstance(throw, Throw):
        raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
    return _poses_of(throw.position, throw.quaternion)


def _poses_of(positions, quaternions):
    """Homogeneous poses (n, 4, 4) of positions (n, 3) and unit quaternions (n, 4)."""
    P = np.tile(np.eye(4), (len(positions), 1, 1))
    P[:, :3, :3], P[:, :3, 3] = quat_to_matrix(quaternions), positions
    return P



def _state_at(times, S, T):
    """The predicted flight state (13,) at time T: rows of S (n, 13) interpolated linearly between the
    two neighbouring times (the quaternion on the same hemisphere, renormalised)."""
    j = int(np.clip(np.searchsorted(times, T) - 1, 0, len(times) - 2))
    w = min(max((T - times[j]) / (times[j + 1] - times[j]), 0.0), 1.0)
    a, b = S[j], S[j + 1].copy()
    if a[3:7] @ b[3:7] < 0.0:
        b[3:7] = -b[3:7]
    x = (1.0 - w) * a + w * b
    x[3:7] /= np.linalg.norm(x[3:7])
    return x


def _pose_of_state(x):
    """The object's frame (4, 4) of a flight state (position, unit quaternion, ...)."""
    O = np.eye(4)
    O[:3, :3], O[:3, 3] = quat_to_matrix(x[3:7]), x[:3]
    return O


def object_symmetries(obj: str) -> list:
    """The rigid motions F (4, 4) of the object's frame that map its grasped part onto itself, so that a
    hand pose X grasps the object in the frame O when it grasps it in O F: the identity, and for the
    bottles the half turn about the object's x through the middle of the grasp segment (the body,
    a cylinder, grasped upside down: the hand's x against the bottle's axis). The hammer's and the
    racket's handles are not symmetric (their grasp region faces away from the head).

    Parameters
    ----------
    obj : str

    Returns
    -------
    list of ndarray (4, 4)
    """
    from robots.catch_hold import grasp_geometry

    if obj not in OBJECT_WIDTH:
        raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
    out = [np.eye(4)]
    if obj.startswith("bottle"):
        _, (lo, hi) = grasp_geometry(obj)
        F = np.diag([1.0, -1.0, -1.0, 1.0])
        F[2, 3] = lo + hi        # z -> (lo + hi) - z: the segment's middle fixed
        out.append(F)
    return out


def _rotation_angles(R, M):
    """Angles [rad] between one rotation R (3, 3) and rotations M (..., 3, 3)."""
    tr = np.einsum("ab,...ab->...", R, M)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def _poses_and_state(poses, state):
    """Checked hand poses (n, 4, 4) and flight state (13,) of the palm test and the grasp window."""
    x = check_array(state, "state", shape=(13,))
    X = check_array(poses, "poses")
    if X.ndim != 3 or X.shape[-2:] != (4, 4):
        raise ValueError(f"poses must be (n, 4, 4) hand poses, got shape {X.shape}")
    return X, x


def _flown(x, tau):
    """The object's frames (k, 4, 4) flown from the flight state x (13,) by tau (k, 1) seconds (negative: back):
    p + v τ + ½ g τ², q ⊗ exp(ω τ) (ω in the object frame)."""
    from probmp.rotations import quat_exp, quat_multiply

    O = np.tile(np.eye(4), (len(tau), 1, 1))
    O[:, :3, 3] = x[:3] + x[7:10] * tau + 0.5 * GRAVITY * tau ** 2
    O[:, :3, :3] = quat_to_matrix(quat_multiply(x[3:7], quat_exp(x[10:13] * tau)))
    return O


class CatchingSystem:
    """The closed catching loop of one robot and one object (module docstring).

    Parameters
    ----------
    robot : robots.plant.Robot
    obj : str
        Object name of :mod:`robots.throws`.
    planner : robots.catch_planner.CatchPlanner
    flight_models : dict of str -> FlightDynamics
        Fitted; ``"learned"`` and, for the ablation, ``"ballistic"``.
    cds : ds.cds.CoupledDS
    hand : robots.hand.Hand
    settings : CatchSettings, optional
    ik_search : robots.ik_catch_search.IKCatchSearch, optional
        For ``selection="ik"``.
    rest : array_like (n_q,), optional
        The start and safe posture (default ``robot.home``).
    """

    def __init__(self, robot, obj, planner, flight_models, cds, hand, settings=None, ik_search=None, rest=None):
        if obj not in OBJECT_WIDTH:
            raise ValueError(f"obj must be one of {sorted(OBJECT_WIDTH)}, got {obj!r}")
        if not isinstance(cds, CoupledDS):
            raise TypeError(f"cds must be a CoupledDS, got {type(cds).__name__}")
        if not isinstance(hand, Hand):
            raise TypeError(f"hand must be a robots.hand.Hand, got {type(hand).__name__}")
        if not isinstance(flight_models, dict) or not all(isinstance(m, FlightDynamics) for m in flight_models.values()):
            raise TypeError("flight_models must be a dict of fitted FlightDynamics")
        self.robot, self.obj, self.planner, self.flight_models = robot, obj, planner, flight_models
        self.cds, self.hand, self.ik_search = cds, hand, ik_search
        self.settings = CatchSettings() if settings is None else settings
        self.rest = robot.home.copy() if rest is None else robot.check_q(rest, "rest", check_limits=True)
        self.width = OBJECT_WIDTH[obj]
        #: the closure at which the fingers count as closed (module docstring)
        self.close_at = min(self.hand.blocking_closure(self.width), self.settings.close_level)
        from robots.workspace import grasp_demonstrations

        # a sample of the demonstrated grasp orientations (the object frame), for the least turn
        #: the object's symmetries used by the grasp choice and the judging (the identity alone unless
        #: ``settings.symmetric``)
        self.symmetries = object_symmetries(obj) if self.settings.symmetric else [np.eye(4)]
        G = grasp_demonstrations(obj, 96, random_state=7)
        #: the sample of demonstrated grasps (hand in the object frame) and their symmetric images (n, 4, 4)
        self.grasps = np.concatenate([F @ G for F in self.symmetries])
        self._grasp_R = np.ascontiguousarray(self.grasps[:, :3, :3])
        self._palm = self._palm_geometry()
        self._window = self._window_constants()
        # the fingers' rate through the coupling tabulated on [0, 1] m, built once (one compiled call per step)
        self._finger_rate = cds.finger_rate_function(phi_max=1.0, n_grid=401)
        self.close_lag_ = self.closure_lag()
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

    def with_rest(self, rest) -> "CatchingSystem":
        """A copy of the system with another start and safe posture ``rest`` (n_q,)."""
        return CatchingSystem(self.robot, self.obj, self.planner, self.flight_models, self.cds, self.hand,
                              self.settings, self.ik_search, rest)

    def with_settings(self, **changes) -> "CatchingSystem":
        """A copy of the system with some settings changed (the ablations)."""
        return CatchingSystem(self.robot, self.obj, self.planner, self.flight_models, self.cds, self.hand,
                              replace(self.settings, **changes), self.ik_search, self.rest)

    # ------------------------------------------------------------ the loop
    def run(self, throw: Throw, random_state=None, sensor: MocapSensor | None = None) -> CatchOutcome:
        """Run one throw through the closed loop (module docstring).

        Parameters
        ----------
        throw : robots.throws.Throw
            Sampled at 1/dt.
        random_state : None, int or Generator
            The sensor's noise.
        sensor : MocapSensor, optional
            Default 1 mm / 0.5°, no drops, at ``sensor_rate``.

        Returns
        -------
        CatchOutcome
        """
        from robots.sim import simulate, timed_rotation_velocity

        s = self.settings
        if not isinstance(throw, Throw):
            raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
        dt = check_positive(s.dt, "dt")
        if abs((throw.t[1] - throw.t[0]) - dt) > 1e-9:
            raise ValueError(f"throw must be sampled at the control period dt={dt}, got {throw.t[1] - throw.t[0]}")
        if s.flight not in self.flight_models:
            raise ValueError(f"settings.flight must be one of {sorted(self.flight_models)}, got {s.flight!r}")
        if s.selection == "ik" and self.ik_search is None:
            raise ValueError("selection='ik' needs an ik_search")
        sensor = MocapSensor(rate=s.sensor_rate, random_state=random_state) if sensor is None else sensor
        meas = sensor.measure(throw)
        per_frame = int(round(1.0 / (s.sensor_rate * dt)))
        tracker = FlightTracker(self.flight_models[s.flight], backend="compiled")
        reach = TimedReach(self.cds.master, exponent=s.exponent, max_speed=s.max_speed,
                           max_acceleration=s.max_acceleration, timed=s.timed, gain=4.0, tau_min=s.tau_min)
        rest_pose = self.robot.fk(self.rest)
        st = {"plan": None, "T": math.nan, "R": None, "c": 0.3, "n_frames": 0, "n_plans": 0, "tracking": True,
              "grasp": None, "safe": False, "c_log": [], "t_log": [], "X_log": [], "frame_s": [], "step_s": [],
              "predicted": [], "targets": [], "ever_tracked": False, "trk_t": [], "trk_x": [],
              "checked": None, "T_arr": math.nan}
        duration = float(throw.t[-1])

        def safe(t):
            """Go to the rest posture (planner says not catchable, or bad input)."""
            reach.set_target(rest_pose[:3, 3], t + 0.6, t)
            st["R"], st["T"], st["safe"] = rest_pose[:3, :3], t + 0.6, True

        def sensor_frame(t, i):
            t0 = time.perf_counter()
            tracker.update(meas.z[i], float(meas.t[i]))
            st["n_frames"] += tracker.initialized
            if not tracker.initialized:
                st["tracking"] = False
                return
            st["tracking"] = st["ever_tracked"] = True
            st["trk_t"].append(float(meas.t[i]))
            st["trk_x"].append(tracker.state_)
            if st["plan"] is not None and not st["safe"] and st["T"] - t < s.freeze_before:
                # the catch is frozen; the fingers' arrival time still follows the prediction
                if st["T"] > t:
                    times, S = tracker.predict(st["T"] - t + 1.5 * s.pred_dt, s.pred_dt, method="ab2")
                    self._arrival(st, _state_at(times, S, st["T"]))
                st["frame_s"].append(time.perf_counter() - t0)
                return
            if st["n_frames"] < s.min_frames or st["safe"]:
                return
            horizon = duration - t
            if horizon <= s.time_to_reach:
                return

            def predicted(h):
                """The predicted flight over the next h s: at most n_candidates states after now."""
                times, S = tracker.predict(h, s.pred_dt, method="ab2")
                times, S = times[1:].copy(), S[1:].copy()
                if len(times) > s.n_candidates:
                    idx = np.linspace(0, len(times) - 1, s.n_candidates).round().astype(int)
                    times, S = times[idx], S[idx]
                S[:, 3:7] /= np.linalg.norm(S[:, 3:7], axis=1, keepdims=True)
                return times, S

            # committed: the prediction only up to the catch, to carry it; the whole flight to re-plan
            short = st["plan"] is not None and st["T"] - t + 1.5 * s.pred_dt < horizon
            times, S = predicted(st["T"] - t + 1.5 * s.pred_dt if short else horizon)
            R_hand = st["X_log"][-1][:3, :3] if st["X_log"] else rest_pose[:3, :3]
            carried = None
            if st["plan"] is not None:
                # committed to a catch (time T, grasp G = the hand in the object's frame): carry the
                # grasp along the improved prediction of the object's pose at exactly T (interpolated);
                # re-plan only when the carried pose leaves the reachable space
                T = st["T"]
                if times[0] <= T <= times[-1]:
                    x_T = _state_at(times, S, T)
                    pose = _pose_of_state(x_T) @ st["grasp"]
                    # the reachable space's check (a few ms) only once the pose moved 3 cm / 0.2 rad
                    # from the last pose it accepted
                    ref = st["checked"]
                    near = ref is not None and np.linalg.norm(pose[:3, 3] - ref[:3, 3]) < 0.03 and \
                        _rotation_angles(pose[:3, :3], ref[None, :3, :3])[0] < 0.2
                    # and only while the object still comes into the palm (the prediction of its turn improves)
                    facing = self.palm_ok(pose[None], x_T)[0]
                    if facing and (near or (self.reachable(pose[None])[0][0]
                                            and (not s.verify_ik or self.feasible(pose)))):
                        if not near:
                            st["checked"] = pose
                        self._commit(st, reach, pose, T, t, st["grasp"], x_T[7:10])
                        st["frame_s"].append(time.perf_counter() - t0)
                        return
                    carried = (pose, T, x_T[7:10])
                if short:
                    # the carried catch left the reachable space: re-plan over the whole remaining flight,
                    # later times included (the first, noisiest predictions may have committed too early)
                    times, S = predicted(horizon)
            # the candidate times the hand can turn to in time (over the equivalent grasps)
            if s.turn_rate > 0:
                ok = self.least_turn(R_hand, S[:, 3:7]) <= s.turn_rate * (times - t)
                if ok.sum() >= 2:
                    times, S = times[ok], S[ok]
            if s.selection == "ik":
                catchable = False
                if st["n_plans"] % s.ik_every == 0 or st["plan"] is None:
                    res = self.ik_search.search(times, S, now=t, time_to_reach=s.time_to_reach)
                    catchable, T, pose, k_plan = res.catchable, res.time, res.hand_pose, res.index
            else:
                H = st["X_log"][-1].copy() if st["X_log"] else rest_pose.copy()   # the hand now
                plan = self.planner.plan(times, S, now=t, time_to_reach=s.time_to_reach, hand_pose=H,
                                         turn_weight=s.turn_weight, move_weight=s.move_weight)
                catchable, T, pose, k_plan = plan.catchable, plan.time, plan.hand_pose, plan.index
            st["n_plans"] += 1
            grasp = None
            if catchable:
                far = np.ones(len(times), dtype=bool)
                for attempt in range(1 + (s.replans if s.selection == "planner" else 0)):
                    if attempt:
                        # no equivalent grasp the arm reaches with the palm facing the object: plan again
                        # without the times near the rejected catches
                        far &= np.abs(times - T) > s.verify_exclude
                        if far.sum() < 2:
                            break
                        plan = self.planner.plan(times[far], S[far], now=t, time_to_reach=s.time_to_reach,
                                                 hand_pose=H, turn_weight=s.turn_weight, move_weight=s.move_weight)
                        if not plan.catchable:
                            break
                        T, pose, k_plan = plan.time, plan.hand_pose, int(np.flatnonzero(far)[plan.index])
                    O = _pose_of_state(S[k_plan])
                    grasp = self.choose_grasp(np.linalg.solve(O, pose), O, R_hand, velocity=S[k_plan, 7:10],
                                              time_left=T - st.get("t_start", t),
                                              feasible=s.verify_ik or attempt > 0, state=S[k_plan])
                    if grasp is not None:
                        break
            if grasp is None and catchable and (s.max_facing < 1.0 or s.into_palm):
                # the planned catch's grasps all have the object come from behind the palm: the best
                # demonstrated grasp at any candidate time that faces it
                found = self.facing_catch(times, S, t, st["X_log"][-1] if st["X_log"] else rest_pose,
                                          start=st.get("t_start", t))
                if found is not None:
                    k_plan, grasp = found
                    T, O = float(times[k_plan]), _pose_of_state(S[k_plan])
            if grasp is not None:
                self._commit(st, reach, O @ grasp, T, t, grasp, S[k_plan, 7:10])
                st["checked"] = st["plan"]
            elif carried is not None:
                # no catch in the reachable space any more: the committed catch is still carried along
                # the prediction (the hand gets as near as it can), never left at a stale pose
                self._commit(st, reach, carried[0], carried[1], t, st["grasp"], carried[2])
            if st["n_plans"] % 5 == 1:
                st["predicted"].append((t, times.copy(), S[:, :3].copy()))
            st["frame_s"].append(time.perf_counter() - t0)

        hand = self.hand
        finger_rate = self._finger_rate
        lag = self.close_lag_
        timer_lead = self.close_at / hand.max_rate if s.timer_lead is None else s.timer_lead
        last = {"k": -1}

        def ds(t, x):
            k = int(round(t / dt))
            if k == last["k"]:
                return np.asarray(reach.command_)[None]
            last["k"] = k
            if k % per_frame == 0 and k // per_frame < len(meas.t):
                try:
                    sensor_frame(t, k // per_frame)
                except (ValueError, np.linalg.LinAlgError):  # a defined behaviour, never an exception in the loop
                    if not st["safe"]:
                        safe(t)
            t0 = time.perf_counter()
            p = x[0]
            if st["plan"] is None and not st["safe"]:
                if t > duration - s.time_to_reach:
                    safe(t)
            T = st["T"]
            c = st["c"]
            if st["plan"] is not None and not st["safe"]:
                vT = st["vT"]
                if 0.0 <= T - t < s.match_time + dt:
                    x_star, v_star = self.reach_target(st["plan"][:3, 3], vT, T, t)
                    reach.set_target(x_star, T, t, v_star)
                if s.coupled:
                    # the time until the object's grasp point reaches the hand: T on the planned motion,
                    # shifted by the hand's deviation from it along the relative velocity at T
                    w = st["w"]
                    g = reach.remaining_fraction(T - t)   # the part of the deviation the reach leaves at T
                    tau = st["T_arr"] - t + g * float((p - reach.target_at(t)) @ w) / max(float(w @ w), 1e-9)
                    rate = finger_rate(c, s.coupling_speed * max(tau - lag, 0.0))
                else:
                    rate = hand.max_rate if t >= T - timer_lead else -hand.max_rate
            else:
                rate = -hand.max_rate if c > 0.0 else 0.0
            st["c"] = hand.step(c, rate, dt)
            v = reach.step(p, t, dt) if reach.target_ is not None else reach.command_
            st["c_log"].append(st["c"])
            st["t_log"].append(t)
            st["step_s"].append(time.perf_counter() - t0)
            return np.asarray(v)[None]

        def orientation(t, X):
            st["X_log"].append(X)
            if st["R"] is None:
                return np.zeros(3)
            # ω = c log(R* Rᵀ) / max(T − t, τ_min), clipped (both rotations come from the loop: unchecked)
            return timed_rotation_velocity(st["R"], X, st["T"] - t, s.rot_exponent, s.tau_min, s.max_omega, check=False)

        # the joints that do not move the hand (the iCub's head and left arm) welded at the rest posture
        res = simulate(self.robot, ds, duration, q0=self.rest, dt=dt, time_varying=True, orientation=orientation,
                       max_speed=s.max_speed + 0.5, null_gain=0.5, posture=self.rest, kp=s.kp, locked="still")
        t_log = np.asarray(st["t_log"])
        X_log = np.asarray(st["X_log"])
        c_log = np.asarray(st["c_log"])
        out = self._judge(throw, t_log, X_log, c_log, res, st)
        out.sensor_frame_s = np.asarray(st["frame_s"])
        out.control_step_s = np.asarray(st["step_s"])
        out.wall_time, out.real_time_factor = res.wall_time, res.real_time_factor
        out.predicted = st["predicted"]
        out.targets = np.asarray(st["targets"]).reshape(-1, 4)
        out.target_pose = None if st["plan"] is None else np.array(st["plan"])
        out.tracked_t, out.tracked = np.asarray(st["trk_t"]), np.asarray(st["trk_x"]).reshape(-1, 13)
        return out

    def _commit(self, st, reach, pose, T, t, grasp, velocity):
        """Commit to a catch: its pose, time, grasp (the object frame) and the object's velocity at T."""
        st["plan"], st["T"], st["R"], st["grasp"] = pose, T, pose[:3, :3], grasp
        st["vT"] = np.asarray(velocity, dtype=float).copy()
        x_star, v_star = self.reach_target(pose[:3, 3], st["vT"], T, t)
        reach.set_target(x_star, T, t, v_star)
        st["w"] = st["vT"] - self.reach_target(pose[:3, 3], st["vT"], T, T)[1]   # the relative velocity at T
        st["targets"].append([t, *pose[:3, 3]])
        st["T_arr"] = T
        st.setdefault("t_start", t)   # the arm starts towards its first catch

    def _arrival(self, st, x_T):
        """The object's arrival time at the frozen catch from a newer prediction x_T (13,) of its state at T:
        T − (d · w)/‖w‖², d the shift of the grasp's hand position (the object's frame at x_T times the
        grasp) from the committed one, w the relative velocity at T (first order, as the coupling's τ)."""
        w = st["w"]
        d = (_pose_of_state(x_T) @ st["grasp"])[:3, 3] - st["plan"][:3, 3]
        st["T_arr"] = st["T"] - float(d @ w) / max(float(w @ w), 1e-9)

    def reach_target(self, position, velocity, T: float, t: float):
        """The reach's target x*(t) and its velocity ẋ*(t): the catch position, approached along the
        object's path in the last ``match_time`` before T so that the hand passes it at T moving with
        ``match_speed`` × the object's velocity (at most ``match_max``), which lengthens the time the
        object stays in the grasp volume.

        With u the hand's velocity at T and τ = min((T − t)⁺, τ_m): ẋ* = u (1 − τ/τ_m) and
        x* = p − u (τ − τ²/(2τ_m)) (x* = p − u τ_m / 2, at rest, until the last τ_m).

        Parameters
        ----------
        position, velocity : ndarray (3,)
            The catch position p and the object's velocity there.
        T, t : float
            The catch time and now [s].

        Returns
        -------
        (ndarray (3,), ndarray (3,))
        """
        s = self.settings
        speed = float(np.linalg.norm(velocity))
        if s.match_speed <= 0.0 or speed == 0.0:
            return position, np.zeros(3)
        u = velocity * (min(s.match_speed * speed, s.match_max) / speed)
        tau = min(max(T - t, 0.0), s.match_time)
        return position - u * (tau - tau * tau / (2.0 * s.match_time)), u * (1.0 - tau / s.match_time)

    # ------------------------------------------------------------ grasp choice and finger timing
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
        (:meth:`palm_crossings` judges that a failure). The object's full velocity is used: the hand is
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
        ``state`` (13,): :meth:`palm_faces` (``max_facing``), with ``into_palm`` :meth:`comes_into_palm`, and with
        ``min_window`` > 0 a :meth:`grasp_window` of at least ``min_window``."""
        poses = np.asarray(poses, float).reshape(-1, 4, 4)
        ok = np.atleast_1d(self.palm_faces(poses, state[7:10]))
        if self.settings.into_palm and ok.any():
            ok[ok] = self.comes_into_palm(poses[ok], state)
        if self.settings.min_window > 0 and ok.any():
            ok[ok] = self.grasp_window(poses[ok], state) >= self.settings.min_window
        return ok

    def grasp_window(self, poses, state, compiled: bool = True) -> np.ndarray:
        """How long [s] the object, on its predicted flight around the catch, is in the grasp volume of a hand
        held still at each world pose: the object flown from its predicted state at the catch over
        ±``window_span`` (p + v τ + ½ g τ², q ⊗ exp(ω τ), steps of ``dt``) and the judge's grasp-volume test
        (2 cm, 20°, :meth:`grasp_state`) on each step; the time the fingers' closure has to fall in.

        Parameters
        ----------
        poses : ndarray (n, 4, 4)
        state : ndarray (13,)
            Position, unit quaternion, velocity, ω at the catch.
        compiled : bool
            One compiled call (:func:`robots._catching_kernels.grasp_window`, default); False: this method's
            numpy code, its reference (the same answers; tests/test_catching_kernels.py).

        Returns
        -------
        ndarray (n,)
        """
        X, x = _poses_and_state(poses, state)
        s = self.settings
        tau = np.arange(-s.window_span, s.window_span + 0.5 * s.dt, s.dt)[:, None]
        if compiled:
            from robots._catching_kernels import grasp_window

            return grasp_window(x, np.ascontiguousarray(X), np.ascontiguousarray(tau[:, 0]), GRAVITY,
                                *self._window) * s.dt
        rel = np.linalg.solve(_flown(x, tau)[None], X[:, None])          # (n, m, 4, 4): the hand in the object frame
        return self._in_region(rel, 0.02, 20.0).sum(axis=1) * s.dt

    def comes_into_palm(self, poses, state, compiled: bool = True) -> np.ndarray:
        """Whether the object reaches a hand held still at each world pose without coming through its palm.

        The object's frames over the last ``look_back`` s before the catch, flown back from its predicted
        state there — p(T − τ) = p − v τ + ½ g τ², the orientation q ⊗ exp(−ω τ) (ω in the object frame,
        as the flight state holds it), 21 steps — and the judge's palm-crossing test on them
        (:meth:`palm_crossings`' geometry): the loop's prediction of a ``fingers_hit`` through the palm.

        Parameters
        ----------
        poses : ndarray (n, 4, 4)
        state : ndarray (13,)
            Position, unit quaternion, velocity, ω at the catch.
        compiled : bool
            One compiled call (:func:`robots._catching_kernels.comes_into_palm`, default); False: this
            method's numpy code, its reference (the same answers; tests/test_catching_kernels.py).

        Returns
        -------
        ndarray (n,) of bool
        """
        X, x = _poses_and_state(poses, state)
        if compiled:
            from robots._catching_kernels import comes_into_palm

            return comes_into_palm(x, np.ascontiguousarray(X), float(self.settings.look_back), GRAVITY, *self._palm)
        O = _flown(x, -np.linspace(self.settings.look_back, 0.0, 21)[:, None])
        return ~self._crossings(O[None], X.reshape(-1, 1, 4, 4)).any(axis=-1)

    def _palm_geometry(self):
        """The palm test's constants: the grasp segment's points along the object's z (m,), the palm's
        mid-plane z and the half sizes of its footprint widened by the object's radius [m]."""
        from robots.catch_hold import grasp_geometry, palm_box

        dist, (lo, hi) = grasp_geometry(self.obj)
        (sx, sy, _), z_mid = palm_box(self.obj, self.hand, dist)
        r = 0.5 * OBJECT_WIDTH[self.obj]
        z = np.zeros(1) if self.obj == "ball" else np.linspace(lo, hi, 9)
        return z, z_mid, 0.5 * sx + r, 0.5 * sy + r

    def _window_constants(self):
        """The grasp window kernel's constants after the flight: the symmetries' inverses (f, 4, 4) and the
        judge's grasp volume (2 cm, 20°) as :func:`robots._catching_kernels.grasp_window` takes it."""
        kind, s_lo, s_hi, dist, arc = grasp_region(self.obj)
        tol = np.deg2rad(20.0)
        return (np.ascontiguousarray(np.linalg.inv(np.asarray(self.symmetries, float))),
                ("handle", "body", "sphere").index(kind), s_lo, s_hi, dist, 0.02, np.cos(tol), arc + tol)

    def _crossings(self, O, X):
        """Per step: the object's grasp segment through the palm since the step before, for object frames O
        (..., n, 4, 4) and hand poses X broadcast against them (the core of :meth:`palm_crossings`)."""
        z, z_mid, hx, hy = self._palm
        R, p = X[..., :3, :3], X[..., :3, 3]
        rel_R = np.einsum("...ji,...jk->...ik", R, O[..., :3, :3])                   # object in the hand frame
        rel_p = np.einsum("...ji,...j->...i", R, O[..., :3, 3] - p)
        pts = rel_R[..., None, :, 2] * z[:, None] + rel_p[..., None, :]                 # (..., n, m, 3)
        h = pts[..., 2] - z_mid
        crossed = h[..., :-1, :] * h[..., 1:, :] < 0.0
        f = np.where(crossed, h[..., :-1, :] / np.where(crossed, h[..., :-1, :] - h[..., 1:, :], 1.0), 0.0)[..., None]
        at = pts[..., :-1, :, :2] + f * (pts[..., 1:, :, :2] - pts[..., :-1, :, :2])
        within = (np.abs(at[..., 0]) <= hx) & (np.abs(at[..., 1]) <= hy)
        hit = np.any(crossed & within, axis=-1)
        return np.concatenate([np.zeros(hit.shape[:-1] + (1,), bool), hit], axis=-1)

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
        P = _poses_of(states[:, :3], states[:, 3:7])
        grasps = self.grasps[::3]     # a third of the sample: the densities cost ~1 ms per 1000 poses
        W = np.matmul(P[:, None], grasps[None])                            # (K, G, 4, 4)
        left = times - now
        turn = _rotation_angles(hand_pose[:3, :3], W[..., :3, :3])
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
        (:func:`object_symmetries`: the bottle's body grasped upside down) — the best by the reachable space's log densities (pose and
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
            The object's predicted flight state at the catch, for ``into_palm`` (:meth:`comes_into_palm`).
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
        G = np.concatenate([F @ G[ok] for F in self.symmetries])   # and their images under the symmetries
        ok = np.ones(len(G), dtype=bool)
        W = object_pose @ G[ok]
        ok_reach, ll, wl = self.reachable(W)
        if not ok_reach.any():
            return None if feasible else grasp
        turn = _rotation_angles(np.asarray(R_hand, float), W[:, :3, :3])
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

    def closure_lag(self) -> float:
        """The calibrated lag L [s] of the finger loop: with the hand on the object's path, the
        fingers (CDS slave through the coupling Φ = v_ref (τ − L)⁺, from rest) reach ``close_at``
        at the contact time τ = 0 (module docstring)."""
        s, dt = self.settings, self.settings.dt
        rate = self._finger_rate   # the loop's
        T, c = 0.8, 0.3
        for k in range(int(1.6 / dt)):
            t = k * dt
            c = self.hand.step(c, rate(c, s.coupling_speed * max(T - t, 0.0)), dt)
            if c >= self.close_at:
                return t - T
        raise ValueError("the fingers of this coupled DS never reach close_level with the hand on target")

    # ------------------------------------------------------------ judging
    def _object_frames(self, throw: Throw, t, X):
        """The object's true frames (n, 4, 4) at the loop's times t (n,) (the throw's nearest samples),
        and the hand poses X checked to be (n, 4, 4) (not for finiteness: a diverged run's poses judge as
        no catch, they do not raise)."""
        if not isinstance(throw, Throw):
            raise TypeError(f"throw must be a robots.throws.Throw, got {type(throw).__name__}")
        t = check_array(t, "t", ndim=1)
        X = check_array(X, "X", shape=(len(t), 4, 4), finite=False)
        k = np.clip(np.round(t / self.settings.dt).astype(int), 0, len(throw.t) - 1)
        return object_poses(throw)[k], X

    def grasp_state(self, throw: Throw, t, X):
        """Per control step: (in the grasp volume, among the fingers) of the hand poses X (n, 4, 4) at times t."""
        O, X = self._object_frames(throw, t, X)
        rel = np.linalg.solve(O, X)  # hand in the object frame
        return self._in_region(rel, 0.02, 20.0), self._in_region(rel, self.hand.finger_length, 45.0)

    def _in_region(self, rel, tol_pos, tol_deg):
        """Whether hand poses in the object frame rel (..., 4, 4) lie in the grasp region (``in_grasp_region``
        with ``tol_pos`` [m] and ``tol_deg`` [°]) of some equivalent object frame O F (:attr:`symmetries`)."""
        rel = rel.copy()
        rel[..., 3, :] = [0.0, 0.0, 0.0, 1.0]
        flat = rel.reshape(-1, 4, 4)
        inside = np.zeros(len(flat), dtype=bool)
        for F in self.symmetries:
            inside |= in_grasp_region(self.obj, np.linalg.solve(F, flat), tol_pos=tol_pos, tol_rot=np.deg2rad(tol_deg))
        return inside.reshape(rel.shape[:-2])

    def palm_crossings(self, throw: Throw, t, X) -> np.ndarray:
        """Per control step: whether the object's grasp segment went through the palm since the step before.

        The palm is the contact check's box (:func:`robots.catch_hold.palm_box`, in the hand frame);
        a crossing is a point of the segment (9 points; the ball's centre) passing its mid-plane
        between two steps within its footprint widened by the object's radius — the object came
        through the hand, which a real palm stops. (A lateral pass through the fingers is not judged.)

        Parameters
        ----------
        throw : Throw
        t : ndarray (n,)
        X : ndarray (n, 4, 4)
            The hand poses at the times t.

        Returns
        -------
        ndarray (n,) of bool
            False at the first step.
        """
        O, X = self._object_frames(throw, t, X)
        return self._crossings(O, X)

    def _judge(self, throw, t, X, c, res, st) -> CatchOutcome:
        n = min(len(t), len(X), len(c))
        t, X, c = t[:n], X[:n], c[:n]
        # orthonormalise the logged rotations (they are exact FK; guards rounding)
        inside, among = self.grasp_state(throw, t, X)
        closed = np.flatnonzero(c >= self.close_at)
        k_close = int(closed[0]) if closed.size else -1
        T = st["T"] if st["plan"] is not None else math.nan
        pos_err = rot_err = math.nan
        if st["plan"] is not None and np.isfinite(T):
            kT = int(np.clip(np.searchsorted(t, T), 0, n - 1))
            pos_err = float(np.linalg.norm(X[kT, :3, 3] - st["plan"][:3, 3]))
            rot_err = float(np.linalg.norm(rotation_error(st["plan"][:3, :3], X[kT, :3, :3])))
        base = dict(close_time=float(t[k_close]) if k_close >= 0 else math.nan, plan_time=float(T),
                    n_plans=st["n_plans"], position_error=pos_err, t=t, X=X, closure=c, q=res.q[:n])
        through_palm = self.palm_crossings(throw, t, X)[:k_close + 1 if k_close >= 0 else n].any()
        if k_close >= 0 and inside[k_close] and not through_palm and st["plan"] is not None and not st["safe"]:
            return CatchOutcome(True, None, **base)
        # failure causes, in order
        was_inside = inside[:k_close].any() if k_close >= 0 else inside.any()
        if not st["ever_tracked"]:
            cause = "tracking_lost"
        elif st["plan"] is None or st["safe"]:
            cause = "not_catchable"
        elif through_palm:
            cause = "fingers_hit"
        elif was_inside:
            cause = "late"
        elif k_close >= 0 and among[k_close]:
            cause = "fingers_hit"
        elif pos_err > 0.02 or rot_err > np.deg2rad(20.0):
            cause = "posture_limits"
        elif self._over_torque(res, T):
            cause = "torque_limit"
        elif k_close < 0:
            cause = "late"
        else:
            cause = "missed"
        return CatchOutcome(False, cause, **base)

    def torque_ratios(self, res, T, step: int = 10) -> np.ndarray:
        """max_j |τ_j| / effort_limit_j of the inverse-dynamics torque τ = M(q) q̈ + C(q, q̇) q̇ + τ_g(q)
        at the logged states every ``step`` ms up to T (q̈ by central differences), one per sample."""
        r = self.robot
        if not np.isfinite(T):
            return np.zeros(0)
        kT = int(np.clip(np.searchsorted(res.t, T), 1, len(res.t) - 2))
        out = []
        for k in range(step, kT, step):
            qdd = (res.v[k + 1] - res.v[k - 1]) / (res.t[k + 1] - res.t[k - 1])
            tau = r.mass_matrix(res.q[k]) @ qdd + r.bias_torques(res.q[k], res.v[k])
            out.append(float(np.max(np.abs(tau) / r.effort_limits)))
        return np.asarray(out)

    def _over_torque(self, res, T) -> bool:
        """Whether the inverse-dynamics torque at the logged states (every 10 ms up to T) exceeds the limits."""
        return bool(np.any(self.torque_ratios(res, T) > 1.0))
