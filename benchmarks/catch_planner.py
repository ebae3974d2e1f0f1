"""Catch planner (issue 16): the IK-free catchable decision against IK ground truth, its speed,
its convergence over tracker updates, and the reachable-space mixture vs its size.

Per robot (the iCub's right arm with the torso, whose joints the library's IK moves too; the
KUKA LWR 4+) and object (hammer, racket, the two bottles, the ball): throws from
:func:`robots.throws.throws_toward` aimed at the bounding box of the babbled hand positions,
released 3 m in front of the robot; 50 candidate catch times from 0.33 s to the end of the
simulated flight (ground truth trajectory, the same candidates for both methods), ``now`` =
0.3 s and a time to reach of 0.2 s. Ground truth: :class:`robots.ik_catch_search.IKCatchSearch`
(DLS IK at 8 demonstrated grasps per candidate time, warm-started from the nearest babbled
pose, 1 restart, 50 iterations) finds a reachable grasp, or the IK (4 restarts, 100
iterations) reaches the planner's pose and that pose lies in the
teacher's grasp region (a witness). ``ik_success``: among throws the planner calls catchable,
the fraction whose planned pose the IK reaches within 1 cm and 10° (inside the joint limits)
and which lies in the grasp region; the IK starts from the nearest babbled configuration (with its
restarts) and, where that fails, from the planner's witness posture (:attr:`robots.catch_planner.CatchPlan.posture`,
the configuration its stage-3 check found; ``IKCatchSearch.reach(start=...)``), both the same DLS IK
checked by the same tolerances and joint limits (``ik_reached_from_babbled_start``: the babbled start alone). The planner prunes to the ``--n-times`` (12) best candidate
times by the wrist-centre and graspable terms before the 9-D term; ``same_as_unpruned``: the
fraction of throws where its decision and catch time equal those of ``CatchPlanner`` on all
times. Both robots' reachable spaces keep a wrist-limit reference (``--reference`` 5e6 postures of
the joints before the wrist, ``--reference-kind wrist``: a pose is reached when a posture's wrist
centre lies within the radius — the held-out ``--reference-keep`` quantile, iCub 99.9%, LWR 97.5% —
and the wrist's closed-form angles to its orientation lie inside the limits; :mod:`robots.reachable_space`;
the iCub's is ``axial``: each posture also stands for its turns about the torso pitch, the chain's first joint)
and the planner checks its best candidates against it (stage 3 of :mod:`robots.catch_planner`, no
IK; ``--n-check``: iCub 64, LWR 16). The iCub's gates keep 99.9% (``--keep-reach``), its candidates
are refined by one fixed-point step (``--n-iter`` 1) and each grasp
component also seeds at ± one standard deviation along its leading principal axis (``--seed-axes``
1); where none of the iCub's ``--n-check`` candidates passes the reference, the kept times' other seeds
that pass the wrist and grasp gates are checked too (``--n-extra`` 1000: all of them); the LWR's gates
keep 99% and it refines (2 steps); :data:`ROBOT_DEFAULTS` says why. Each object's graspable
space has 12 Gaussians, the ball's 20 (:data:`GRASP_COMPONENTS`). A throw the timed IK search calls
uncatchable is searched again with ``--verify-restarts`` restarts and 100 iterations before it counts as
uncatchable (``truth_found_by_strong_ik_only``: how many that second search found).
Timings: CPU time of this process (one BLAS thread; the machine may be shared, so wall clock
is reported beside it): the planner's median over 5 repetitions per throw (after one call
that loads its compiled kernels), alternating with the same planner without stage 3
(``decision_mixtures_only_ms_median``; ``decision_ratio_vs_mixtures_only``: the median per-throw
ratio, the cost of stage 3 measured in the same minute). ``decision_ms_median`` is the
planner's median CPU time. ``speedup_vs_ik`` is the issue's ratio: the IK-in-the-loop baseline
(DLS IK at every sampled grasp pose along the same candidates until the first success, 1
restart, 50 iterations, no pre-filter), timed once per throw on the first
``--plain-ik-throws`` (20) throws per object, over the planner's median on the same throws
(``ik_ms_median``; ``ik_same_decision_as_prefiltered``). ``speedup_vs_ik_prefiltered``: the
same against the ground-truth search, which skips, without IK, grasp targets farther than
3 cm from every hand position of a dense babbling (a k-d tree: itself a reachability model),
on all throws (``ik_prefiltered_ms_median``; ``*_wall``: in wall clock).

Usage: ``python benchmarks/catch_planner.py [--throws N] [--seed-base B] [--json PATH] [--plot PATH]``
(``--seed-base``: each object's throws from seed B + its place in GRASP_OBJECTS; 100, the default, gives the
benchmark's throws, other bases held-out ones for tuning)
(``PROBMP_QUICK=1``: 6 throws per object, smaller babbling).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from probmp import quick_mode
from robots.catch_planner import CatchPlanner
from robots.ik_catch_search import IKCatchSearch
from robots.throws import throws_toward
from robots.workspace import (GRASP_OBJECTS, GraspableSpace, ReachableSpace, babble, grasp_demonstrations,
                              in_grasp_region, outside_poses, poses_to_features)

ROBOTS = {"icub": ("right_arm_torso", np.array([-1.0, 0.0, 0.0])), "kuka_lwr4": ("arm", np.array([1.0, 0.0, 0.0]))}
#: Per robot: the gates' held-out keep and the reference babbling (measured, 60 throws per object):
#: the iCub's 10 joints fill the 6-D pose space densely enough that 5e6 babbled poses give a
#: radius of 3.3 cm (the held-out 97.5% quantile; 2e6 poses and the 95% quantile: 3.4 cm and
#: recall 0.70-0.79 on the hammer and racket, 5e6 and 97.5%: 0.80-0.81 at precision 1.00); the
#: LWR's 7 give 6.4 cm with 2e6 poses, too coarse to say more than its mixtures do (precision
#: 0.85-0.92 with it, >= 0.95 without), so the LWR keeps the mixtures-only decision.
#: Re-tuned on 100 held-out throws per object (seeds 700-704, not the benchmark's 100-104), with
#: the reference comparing wrist centres (robots.reachable_space): the iCub's reference being
#: the arbiter, its gates keep 99.9% (99%: they reject 24% of the IK-reachable grasp poses along
#: throws) and 64 candidates are checked (recall 0.816-0.977, ik_success 0.892-1.000, against
#: 0.727-0.943 and 0.909-0.981 with 99% and 16; 24 times instead of 12: the same decisions; 6
#: seeds per time instead of 12: hammer recall 0.773, ik_success 0.941); the LWR's gates at 80%
#: (90%: ik_success hammer 0.940, racket 0.928; 80%: 0.950-0.987, recall 0.90-0.98).
#: With the pose reference the iCub planned with n_iter 0 (its candidates the graspable means carried along the
#: flight, not moved by the fixed-point steps): on 200 held-out throws per object (seeds
#: 700-704) ik_success 0.952-0.987, precision 0.982-1.000, recall 0.866-0.969, against 0.856-0.994,
#: 0.967-0.994, 0.910-0.988 with n_iter 2 — the steps pull the pose toward the 9-D mixture's
#: interior and off the teacher's grasp region (racket: 93% in the region, 91% reached by the IK)
#: where the reference check does not follow; a smaller radius instead (the 91.5% quantile)
#: with n_iter 1-2: ik_success 0.916-0.939 on the racket, recall 0.854-0.875.
#: Sharper reference checks measured on the same held-out throws (200 per object, the iCub), none
#: kept (all with the pose reference): the k-th nearest babbled pose within the held-out quantile of k-th distances (k 4 or 8 at
#: 97.5%: precision >= 0.990, ik_success >= 0.973, recall 0.719-0.951; k 2 or 4 at 99.5%: recall
#: >= 0.850, ik_success 0.894-0.994) and the candidate nearest its babbled pose instead of the best
#: by score (radius 1.0x: recall >= 0.866, ik_success 0.946-0.994; 1.2x: recall >= 0.901,
#: ik_success 0.920-0.969) trace the same recall / ik_success trade as the radius does.
#: The wrist-limit reference (reference_kind "wrist", robots.reachable_space: 5e6 postures of the
#: joints before the wrist, a pose reached when a posture's wrist centre lies within the radius and
#: the closed-form wrist angles to its orientation inside the wrist's limits) replaces the pose
#: metric on both robots. Measured on 40 held-out throws per object (seeds 700-704, IK ground
#: truth), against the settings above on the same throws: iCub (radius the 97.5% quantile, 8.4 mm)
#: ik_success 1.000 on all four of hammer, racket and the bottles (old 0.900-1.000), recall
#: 0.625-0.882 (old 0.667-0.909); the misses are reachable poses 1-2.5 cm from every babbled
#: posture's wrist centre (the babbling is thin where the arm is stretched), so the radius is the
#: 99.5% quantile (12.8 mm: bottle_half recall 0.840, ik_success 1.000) and each grasp component
#: also seeds at ± one standard deviation along its leading principal axis (seed_axes 1:
#: bottle_half recall 0.625 -> 0.808 at 8.4 mm; hammer, racket, bottle_empty unchanged; seed_axes 2
#: with 24 seeds per time: no better); a tolerance of 2-5 degrees on the wrist limits raises recall
#: (bottle_half 0.885) but the IK then ends 1.2-1.9 cm off on 1 of 9-16 catches (not kept); larger
#: radii (1.6-2.5 cm) the same; 1e7 postures: bottle_half 0.852, the others unchanged. With the
#: sharper check the iCub's fixed-point steps pay again: on 100 held-out throws per object, n_iter
#: 0 / 1 / 2: hammer recall 0.707 / 0.767 / 0.773 (ik_success 0.966-0.971: one throw whose IK ends
#: 9 cm off from every start), bottle_empty 0.700 / 0.952 / 0.905 (ik_success 1.000); n_iter 0 / 1:
#: racket 0.696 / 0.740, bottle_half 0.863 / 0.877 (ik_success 1.000); refining more times
#: (n_refine 6, 12): hammer 0.744, 0.791 at up to 1.5x the time; so the iCub refines by one step.
#: Arm postures drawn with their joints' limits oversampled (uniform in the ranges widened by 5% /
#: 15% each side, clipped): hammer 0.756 / 0.810, bottle_empty 0.905 / 0.955, but ik_success
#: 0.943-0.968 and precision 0.955-0.971 at 15% (not kept). The LWR with it (gates at 99%, 97.5%
#: quantile, 7.8 mm): recall 0.970-1.000 and ik_success 1.000 on all five objects (mixtures only at
#: 80%: 0.833-1.000 and 0.964-1.000).
#: The iCub's reference is axial (reference_kind "axial": each of the 5e6 postures, babbled with the
#: torso pitch — the chain's first joint, revolute and fixed to the base, -20..70 degrees — at zero,
#: stands for its turns about that axis within the limits; robots.reachable_space): its radius is
#: 3.1 mm at the 99.5% quantile and 4.7 mm at 99.9%, against 12.8 mm for the wrist-limit reference.
#: Held-out throws (IK ground truth), wrist (99.5%) / axial 99.5% / axial 99.9%: 100 per object
#: (seeds 710-713) hammer recall 0.723 / 0.792 / 0.792 (precision 1.000 / 1.000 / 0.974),
#: bottle_empty 0.947 all three, bottle_half 0.920 / 0.893 / 0.920; 60 per object (seeds 720-723)
#: hammer 0.708 / 0.708 / 0.760, racket 0.735 / 0.758 / 0.824, bottle_half 0.949 / 0.895 / 0.947;
#: ik_success 0.960-1.000 in all, decision time 0.92-1.04x the wrist reference's (same process).
#: So the iCub keeps the 99.9% quantile.
#: Why the iCub's hammer still missed (160 held-out hammer throws, seeds 710-713 and 720-723, 75 IK-truth
#: catches, 16 missed): for each miss the truth's catch (time, world hand pose, the IK's q) was followed
#: through the stages. 6 of 16: a seed at a kept time passed the three gates and the reference, but was not
#: among the n_seeds (12 of 36) whose 9-D term stage 1 evaluates, so stage 3 never checked it; 7: the
#: truth's own reached pose fk(q) fails the reference (q with 1-4 of the arm joints on their limits or within
#: 3% of them; among the 40-3500 stored postures within the radius the wrist misses the orientation by
#: 5-48 degrees: the babbling is thin in those corners); 3: the truth's grasp passes gates and reference
#: but no seed lies within 6-7 cm / 10-14 degrees of it. Hence n_extra (the kept times' other seeds checked
#: where the n_check best fail; 1000: all of them): on the same throws recall 0.787 -> 0.870 (n_extra 64:
#: 0.829, 128: 0.868; n_seeds 36 instead: 0.868 at 1.45x the time), median decision time 1.07x. On all 460
#: held-out hammer throws (seeds 710-713, 720-723, 730-733, 740-747) recall 0.777 -> 0.903, precision
#: 0.983 -> 0.981, ik_success 0.971 -> 0.962; 360 racket throws 0.811 -> 0.919, 0.983 -> 0.986, 0.966 ->
#: 0.964; 60 per object (720-723) bottle_half 0.974, bottle_empty 0.941, ball 1.000 unchanged. The 55
#: catches it adds on the held-out hammer and racket throws: 51 reached by the IK in the grasp region (3
#: outside the region, all three the same -1 sigma seed of one hammer component; 1 IK miss). Postures drawn
#: in ranges widened by 2% / 5% and clipped (the corners above) with it: hammer recall 0.895 / 0.910 but
#: ik_success 0.957 / 0.958 and precision 0.971 / 0.986 on the 160 throws (the IK verifier misses the
#: corner poses): not kept. The LWR meets its recall without it.
#: The verifying IK's witness start (CatchPlan.posture: the configuration of the reference posture stage 3
#: found, its orientation exact and its wrist centre within the radius; IKCatchSearch.reach(start=...) where
#: the babbled start fails): on 1000 held-out throws per object (seed bases 700, 710, 720, 730, 740; 200
#: each) the babbled start missed 8 of the 433 hammer and 2 of the 418 racket catches the planner called, the
#: witness start reached all of them (ik_reached 1.000; ik_success hammer 0.977, racket 0.971, the rest poses
#: outside the teacher's grasp region: 10 and 12). Those region misses (1200 held-out throws per object, bases
#: 700-760, planner only): hammer 13 of 521 catches (7 the hand's x 20-23 degrees off the handle, the region's
#: tolerance 20 — 4.6% of the teacher's own demonstrations lie beyond it, its two tilts add to N(0, 10 deg);
#: 6 at 1.9-2.6 cm past the handle's end), racket 12 of 464 (all 2-8 cm past the handle's ends, all from the
#: fixed-point step, none a seed: the step pulls along the handle, the 9-D graspable density stays above its
#: gate there: log p_G 18.4-21.3 against 17.0). A gate on the step (a refined pose kept only where its
#: position in the object frame keeps the graspable position marginal's held-out 95% level), on the same 1000
#: throws per object: racket ik_success 0.971 -> 0.998, recall 0.899 -> 0.895, precision 0.983 -> 0.998;
#: hammer 0.977 -> 0.984, recall 0.881 -> 0.874: not kept (it costs recall; the cells are met without it).
#: The benchmark's throws (seeds 100-104, 200 per object, full settings) with the witness start: iCub hammer
#: ik_success 0.978 (89 of 91; 86 before, the 3 IK misses reached from the witness, 2 outside the region),
#: racket 0.987 (76 of 77; 73 before), precision / recall 1.000 / 0.901 and 1.000 / 0.963 (racket precision
#: 0.974 before: a catch the truth's IK search missed is reached from the witness), the bottles and the ball
#: unchanged (ik_success 1.000, 0.968, 1.000); LWR precision and recall unchanged, ik_success 1.000 on all
#: five (hammer 0.994 before: its one babbled-start IK miss reached from the witness). Decision median
#: 0.21-0.32 ms (iCub), 0.16-0.21 ms (LWR), 1.07-1.23x the mixtures-only planner in the same process (the
#: witness adds 4% to the median: 0.252 against 0.234 ms on 100 held-out iCub hammer throws, same process);
#: speed-up vs IK 119-457x (iCub), 106-336x (LWR). Loaded machine (2 cores shared by 4 processes).
ROBOT_DEFAULTS = {"icub": {"keep_reach": 0.999, "reference": 5000000, "reference_kind": "axial", "reference_keep": 0.999,
                           "n_times": 12, "n_check": 64, "n_iter": 1, "seed_axes": 1, "n_extra": 1000},
                  "kuka_lwr4": {"keep_reach": 0.99, "reference": 5000000, "reference_kind": "wrist",
                                "reference_keep": 0.975, "n_times": 12, "n_check": 16, "n_iter": 2, "seed_axes": 0,
                                "n_extra": 0}}
#: Gaussians of each object's graspable space: the ball's grasps (approach on the sphere, any
#: roll) are a 3-D family that 12 Gaussians cut into chords — 42% of their means lie more than
#: 1.5 cm inside the sphere, off the grasp region — while with 20 all means lie in the region.
GRASP_COMPONENTS = {"ball": 20}
NOW, TIME_TO_REACH, N_CANDIDATES = 0.3, 0.2, 50
TURN_WEIGHT = 15.0  # per radian, robots.catching's default: re-plans keep the grasp nearest the hand
MOVE_WEIGHT = 20.0  # per metre: re-plans keep the catch nearest the hand (neighbouring times score alike)
SIZES = (5, 10, 15, 22, 30)


def candidates(throw):
    sel = np.unique(np.linspace(np.searchsorted(throw.t, NOW + 0.03), len(throw.t) - 1, N_CANDIDATES).astype(int))
    return throw.t[sel], throw.state[sel]


def size_table(robot, chain, n_samples, X_out, rng_seed=0):
    rows = []
    _, X_bic = babble(robot, chain, n_samples, random_state=99)
    Z_bic = poses_to_features(X_bic)
    for K in SIZES:
        rs = ReachableSpace(robot, chain, n_components=K, n_samples=n_samples, random_state=rng_seed).fit()
        D = 9
        n_params = (K - 1) + K * D + K * D * (D + 1) / 2
        bic = float(-2.0 * rs.gmm_.log_likelihood(Z_bic).sum() + n_params * np.log(len(Z_bic)))
        rows.append({"n_components": K, "heldout_log_likelihood": rs.holdout_log_likelihood_,
                     "false_accept": float(rs.contains(X_out).mean()),
                     "false_accept_pose_only": float((rs.log_likelihood(X_out) >= rs.threshold_).mean()), "bic": bic})
    return rows


def run_object(robot_name, rob, rs, rs_mixtures, obj, n_throws, Qb, Xb, Xdense, seed, keep_grasp, verify_restarts,
               n_times, n_plain, grasp_components, n_seeds=12, n_check=16, n_iter=2, seed_axes=0, n_extra=0):
    gs = GraspableSpace(obj, n_components=grasp_components, keep=keep_grasp, random_state=0).fit()
    opts = dict(n_seeds=n_seeds, n_iter=n_iter, seed_axes=seed_axes)
    planner = CatchPlanner(rs, gs, n_times=n_times, n_check=n_check, n_extra=n_extra, **opts)
    unpruned = CatchPlanner(rs, gs, n_check=n_check, n_extra=n_extra, **opts)  # all candidate times: the pruning's check
    mixtures = CatchPlanner(rs_mixtures, gs, n_times=n_times, **opts)  # stages 1-2: the planner before stage 3
    grasps = grasp_demonstrations(obj, 8, random_state=1000 + seed)
    search = IKCatchSearch(rob, grasps, Qb, Xb, reach_positions=Xdense, restarts=1, max_iter=50)
    strong = IKCatchSearch(rob, grasps, Qb, Xb, reach_positions=Xdense, restarts=verify_restarts, max_iter=100)
    plain = IKCatchSearch(rob, grasps, Qb, Xb, restarts=1, max_iter=50)  # no reach pre-filter
    verify = IKCatchSearch(rob, grasps, Qb, Xb, restarts=verify_restarts, max_iter=100)
    lo, hi = Xdense.min(0), Xdense.max(0)
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    throws = throws_toward(obj, n_throws, c - h, c + h, ROBOTS[robot_name][1], random_state=seed)
    dec, truth, reach_ok, t_plan, t_cpu, t_ik, t_ik_cpu, ik_only, region, same = [], [], [], [], [], [], [], [], [], []
    t_plain, plain_same, t_mix, n_strong, babbled = [], [], [], 0, []
    for p in (planner, mixtures):
        p.plan(*candidates(throws[0]), now=NOW, time_to_reach=TIME_TO_REACH)  # compiled kernels loaded
    for th in throws:
        t, s = candidates(th)
        wall, cpu, cpu_mix = [], [], []
        for _ in range(5):  # the planner and the mixtures-only planner alternate, in the same minute
            w0, c0 = time.perf_counter(), time.process_time()
            plan = planner.plan(t, s, now=NOW, time_to_reach=TIME_TO_REACH)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            c0 = time.process_time()
            mixtures.plan(t, s, now=NOW, time_to_reach=TIME_TO_REACH)
            cpu_mix.append(time.process_time() - c0)
        t_plan.append(np.median(wall))
        t_cpu.append(np.median(cpu))
        t_mix.append(np.median(cpu_mix))
        w0, c0 = time.perf_counter(), time.process_time()
        res = search.search(t, s, now=NOW, time_to_reach=TIME_TO_REACH)
        t_ik_cpu.append(time.process_time() - c0)
        t_ik.append(time.perf_counter() - w0)
        if len(t_plain) < n_plain:
            c0 = time.process_time()
            res_plain = plain.search(t, s, now=NOW, time_to_reach=TIME_TO_REACH)
            t_plain.append(time.process_time() - c0)
            plain_same.append(res_plain.catchable == res.catchable)
        witness = None
        if plan.catchable:
            _, info = verify.reach(plan.hand_pose)  # from the nearest babbled configuration (and restarts)
            babbled.append(bool(info.success))
            if not info.success:  # the same IK from the planner's witness posture (IKCatchSearch.reach(start=...))
                _, info = verify.reach(plan.hand_pose, start=plan.posture)
            X_obj = np.eye(4)
            from probmp.rotations import quat_to_matrix
            X_obj[:3, :3] = quat_to_matrix(s[plan.index:plan.index + 1, 3:7])[0]
            X_obj[:3, 3] = s[plan.index, :3]
            in_region = bool(in_grasp_region(obj, np.linalg.inv(X_obj) @ plan.hand_pose)[0])
            witness = bool(info.success) and in_region
            reach_ok.append(witness)
            ik_only.append(bool(info.success))
            region.append(in_region)
        dec.append(plan.catchable)
        full = unpruned.plan(t, s, now=NOW, time_to_reach=TIME_TO_REACH)
        same.append(full.catchable == plan.catchable and full.index == plan.index)
        found = res.catchable
        if not found:  # the timed search's miss checked by a stronger one (verify_restarts restarts, 100 iterations)
            found = strong.search(t, s, now=NOW, time_to_reach=TIME_TO_REACH).catchable
            n_strong += found
        truth.append(found or bool(witness))
    dec, truth = np.array(dec), np.array(truth)
    tp = int((dec & truth).sum())
    out = {"n_throws": int(n_throws), "n_catchable": int(truth.sum()), "n_decided_catchable": int(dec.sum()),
           "precision": tp / dec.sum() if dec.sum() else float("nan"),
           "recall": tp / truth.sum() if truth.sum() else float("nan"),
           "ik_success": float(np.mean(reach_ok)) if reach_ok else float("nan"),
           "ik_reached": float(np.mean(ik_only)) if ik_only else float("nan"),
           "ik_reached_from_babbled_start": float(np.mean(babbled)) if babbled else float("nan"),
           "in_grasp_region": float(np.mean(region)) if region else float("nan"),
           "same_as_unpruned": float(np.mean(same)),
           "truth_found_by_strong_ik_only": int(n_strong),
           "decision_ms_median": 1e3 * float(np.median(t_cpu)),
           "decision_wall_ms_median": 1e3 * float(np.median(t_plan)),
           "decision_mixtures_only_ms_median": 1e3 * float(np.median(t_mix)),
           "decision_ratio_vs_mixtures_only": float(np.median(np.array(t_cpu) / np.array(t_mix))),
           "ik_prefiltered_ms_median": 1e3 * float(np.median(t_ik_cpu)),
           "ik_prefiltered_wall_ms_median": 1e3 * float(np.median(t_ik)),
           "speedup_vs_ik_prefiltered": float(np.median(t_ik_cpu) / np.median(t_cpu)),
           "speedup_vs_ik_prefiltered_wall": float(np.median(t_ik) / np.median(t_plan)),
           "ik_throws": len(t_plain)}
    if t_plain:  # the baseline, on the same throws as the planner's median it is divided by
        m = 1e3 * float(np.median(t_plain))
        out.update(ik_ms_median=m, speedup_vs_ik=m / (1e3 * float(np.median(t_cpu[:len(t_plain)]))),
                   ik_same_decision_as_prefiltered=float(np.mean(plain_same)))
    return out


def convergence(rs, plot_path, obj="hammer", flight_model="esn"):
    """Plan at every third tracker update (40 Hz of the 120 Hz frames) of one throw of ``obj`` toward the iCub."""
    from ds.flight import FlightDynamics, FlightTracker
    from robots.throws import MocapSensor, make_dataset

    # the hammer needs a learned model: its grasp point is 15 cm off the spinning hammer's
    # centre of mass, so the physical (ballistic, drag) point models miss its cycloid by ~0.9 m
    # over 1 s; the ball's centre follows the drag model
    _, train = make_dataset(obj, 20, duration=1.0, random_state=5)
    params = {"n_reservoir": 100} if flight_model == "esn" else None
    model = FlightDynamics(flight_model, params, random_state=0).fit(train)
    gs = GraspableSpace(obj, n_components=GRASP_COMPONENTS.get(obj, 12), random_state=0).fit()
    planner = CatchPlanner(rs, gs)
    _, Xd = babble("icub", "right_arm_torso", 20000, random_state=4)
    P = Xd[:, :3, 3]
    c, h = 0.5 * (P.min(0) + P.max(0)), 0.25 * (P.max(0) - P.min(0))
    for seed in range(40):
        th = throws_toward(obj, 1, c - h, c + h, ROBOTS["icub"][1], random_state=seed)[0]
        tt, ss = candidates(th)
        if planner.plan(tt, ss, now=NOW, time_to_reach=TIME_TO_REACH).catchable:
            break
    meas = MocapSensor(random_state=0).measure(th)  # the same noise in every run
    tracker = FlightTracker(model)
    rate = 1.0 / (th.t[1] - th.t[0])
    cand = np.unique(np.linspace(np.searchsorted(th.t, NOW + 0.03), len(th.t) - 1, N_CANDIDATES).astype(int))
    rows, hand, committed = [], None, None
    for k, t_k in enumerate(meas.t):
        tracker.update(meas.z[k], t_k)
        if not tracker.initialized or k % 3:
            continue
        # fixed candidate times (those of the benchmark) still ahead; the prediction on the
        # same 120 Hz grid; the reference is the same decision on the true flight. Re-planning
        # as the catching loop does: the previous plan's hand pose with its turn penalty
        # (robots.catching's turn_weight), so equivalent grasps do not alternate.
        future = cand[th.t[cand] > t_k + 1e-9]
        if future.size < 2 or (committed is not None and committed - t_k < TIME_TO_REACH):
            break  # the chosen catch is closer than the time to reach: the arm is on its way
        kw = dict(now=t_k, time_to_reach=TIME_TO_REACH, hand_pose=hand, turn_weight=TURN_WEIGHT if hand is not None else 0.0,
                  move_weight=MOVE_WEIGHT if hand is not None else 0.0)
        ref = planner.plan(th.t[future], th.state[future], **kw)
        if not ref.catchable:
            break  # the catch can no longer be reached in time
        _, states = tracker.predict(th.t[future[-1]] - t_k, dt=1.0 / rate)
        plan = planner.plan(th.t[future], states[future - k], **kw)
        if plan.catchable:
            hand, committed = plan.hand_pose, plan.time
        d_rot = np.degrees(np.arccos(np.clip((np.trace(plan.hand_pose[:3, :3].T @ ref.hand_pose[:3, :3]) - 1) / 2, -1, 1)))
        j = future[plan.index]  # the object's predicted vs true position at the chosen catch time
        d_obj = np.linalg.norm(states[j - k, :3] - th.state[j, :3])
        rows.append((t_k, plan.time, *plan.hand_pose[:3, 3], plan.score, plan.catchable, ref.time,
                     np.linalg.norm(plan.hand_pose[:3, 3] - ref.hand_pose[:3, 3]), d_rot, d_obj))
    rows = np.array(rows, float)
    print(f"\nconvergence of the chosen catch over tracker updates (one {obj} throw, iCub, {flight_model} flight model;")
    print("every 3rd 120 Hz frame, re-planned from the previous plan's hand pose (turn weight "
          f"{TURN_WEIGHT:g}/rad, move weight {MOVE_WEIGHT:g}/m); reference = the planner on the true trajectory at the same update; until the")
    print("chosen catch is closer than the time to reach):")
    print("  update t [s] | catch t [s] (ref) | hand position [m]        | Δpos [cm] | Δrot [deg] | object error [cm] | score  | catchable")
    for r in rows:
        print(f"  {r[0]:12.3f} | {r[1]:6.3f} ({r[7]:6.3f}) | {r[2]:7.3f} {r[3]:7.3f} {r[4]:7.3f} | "
              f"{100 * r[8]:9.1f} | {r[9]:10.1f} | {100 * r[10]:17.1f} | {r[5]:6.1f} | {bool(r[6])}")
    if len(rows) >= 3:
        thirds = np.array_split(np.arange(len(rows)), 3)
        print("  median over the first / middle / last third of the updates: hand Δpos "
              + " / ".join(f"{100 * np.median(rows[i, 8]):.1f}" for i in thirds) + " cm, Δrot "
              + " / ".join(f"{np.median(rows[i, 9]):.1f}" for i in thirds) + " deg, object error "
              + " / ".join(f"{100 * np.median(rows[i, 10]):.1f}" for i in thirds) + " cm, |catch t − ref| "
              + " / ".join(f"{1e3 * np.median(np.abs(rows[i, 1] - rows[i, 7])):.0f}" for i in thirds) + " ms; "
              f"catchable at {int(rows[:, 6].sum())} of {len(rows)} updates")
    if plot_path:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
        ax[0].plot(rows[:, 0], rows[:, 1], "o-", label="planned on the prediction")
        ax[0].plot(rows[:, 0], rows[:, 7], "k--", label="planned on the true flight")
        ax[0].set_xlabel("tracker update time [s]")
        ax[0].set_ylabel("chosen catch time [s]")
        ax[0].legend(fontsize=7)
        ax[1].semilogy(rows[:, 0], 100 * rows[:, 8] + 1e-2, "o-", label="hand position − reference")
        ax[1].semilogy(rows[:, 0], 100 * rows[:, 10] + 1e-2, "s--", label="predicted − true object position")
        ax[1].set_xlabel("tracker update time [s]")
        ax[1].set_ylabel("error at the chosen catch [cm]")
        ax[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(plot_path, dpi=120)
        print(f"  plot: {plot_path}")
    return [{"t_update": float(r[0]), "t_catch": float(r[1]), "hand_position": r[2:5].tolist(),
             "score": float(r[5]), "catchable": bool(r[6]), "t_catch_reference": float(r[7]),
             "position_error_m": float(r[8]), "rotation_error_deg": float(r[9]),
             "object_prediction_error_m": float(r[10])} for r in rows]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--throws", type=int, default=None, help="throws per object (default 200; quick: 6)")
    parser.add_argument("--objects", nargs="*", default=list(GRASP_OBJECTS), choices=GRASP_OBJECTS,
                        help="objects (default all); each keeps its throws (seed 100 + its place in GRASP_OBJECTS)")
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS))
    parser.add_argument("--no-sizes", action="store_true", help="skip the 5..30 Gaussians table")
    parser.add_argument("--components", type=int, default=22,
                        help="Gaussians of the reachable space's 9-D mixture (default 22, the published LWR size)")
    parser.add_argument("--wrist-components", type=int, default=20,
                        help="Gaussians of the reachable space's wrist-centre mixture (default 20)")
    parser.add_argument("--keep-reach", type=float, default=None,
                        help="decision thresholds: held-out reachable poses (and wrist centres) they keep "
                             "(default per robot, ROBOT_DEFAULTS: iCub 0.999, LWR 0.99)")
    parser.add_argument("--reference", type=int, default=None,
                        help="n_reference: babbled poses (postures) of the reachable space's non-parametric check "
                             "(default per robot: 5000000 (quick: 200000); 0 = mixtures only)")
    parser.add_argument("--reference-kind", choices=("pose", "wrist", "axial"), default=None,
                        help="ReachableSpace's reference_kind (default per robot, ROBOT_DEFAULTS: wrist)")
    parser.add_argument("--reference-keep", type=float, default=None,
                        help="the check's radius keeps this fraction of held-out babbled poses "
                             "(default per robot, ROBOT_DEFAULTS: iCub 0.995, LWR 0.975)")
    parser.add_argument("--seed-axes", type=int, default=None,
                        help="CatchPlanner's seed_axes (default per robot, ROBOT_DEFAULTS: iCub 1, LWR 0)")
    parser.add_argument("--grasp-components", type=int, default=None,
                        help="Gaussians of each graspable space (default 12, the ball 20: GRASP_COMPONENTS)")
    parser.add_argument("--keep-grasp", type=float, default=0.95,
                        help="decision threshold: held-out demonstrated grasps it keeps (default 0.95)")
    parser.add_argument("--verify-restarts", type=int, default=4,
                        help="restarts of the IK that checks the planner's pose (100 iterations each; default 4)")
    parser.add_argument("--ik-seeds", type=int, default=20000,
                        help="babbled configurations every IK starts from (the nearest in pose features; default 20000)")
    parser.add_argument("--babbling", type=int, default=None,
                        help="motor-babbling samples the reachable spaces are fitted on (default 20000; quick: 8000)")
    parser.add_argument("--plain-ik-throws", type=int, default=20,
                        help="throws per object on which the IK search without its reach pre-filter is timed (default 20)")
    parser.add_argument("--n-times", type=int, default=None,
                        help="CatchPlanner's n_times: candidate times whose 9-D reachable term is evaluated, "
                             "the best by the wrist-centre and graspable terms (default per robot, ROBOT_DEFAULTS: "
                             "12; 0: all)")
    parser.add_argument("--n-check", type=int, default=None,
                        help="CatchPlanner's n_check: candidates checked against the reference babbling "
                             "(default per robot: iCub 64; unused without a reference)")
    parser.add_argument("--n-extra", type=int, default=None,
                        help="CatchPlanner's n_extra: the kept times' other seeds checked against the reference "
                             "where the n_check best fail (default per robot, ROBOT_DEFAULTS: iCub 1000, LWR 0)")
    parser.add_argument("--n-iter", type=int, default=None,
                        help="CatchPlanner's n_iter: fixed-point steps of the refinement (default per robot, "
                             "ROBOT_DEFAULTS: iCub 0, LWR 2)")
    parser.add_argument("--convergence-object", default="ball",
                        help="the object of the tracker-update run (default ball; hammer with --convergence-model esn)")
    parser.add_argument("--convergence-model", default="drag",
                        help="its flight model (a ds.flight regressor name; default drag)")
    parser.add_argument("--n-seeds", type=int, default=12,
                        help="CatchPlanner's n_seeds: seeds per kept time whose 9-D term is evaluated (default 12)")
    parser.add_argument("--convergence-only", action="store_true", help="only the tracker-update run (iCub)")
    parser.add_argument("--seed-base", type=int, default=100,
                        help="each object's throws: seed base + its place in GRASP_OBJECTS (default 100, the "
                             "benchmark's; tune on others, e.g. 700)")
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--plot", metavar="PATH", default="catch_convergence.png")
    args = parser.parse_args(argv)
    quick = quick_mode()
    n_throws = args.throws or (6 if quick else 200)
    n_babble = args.babbling or (8000 if quick else 20000)
    results = {"settings": {"throws_per_object": n_throws, "candidate_times": N_CANDIDATES, "now": NOW,
                            "time_to_reach": TIME_TO_REACH, "babbling": n_babble,
                            "reachable_components": args.components,
                            "wrist_components": args.wrist_components, "keep_grasp": args.keep_grasp,
                            "grasp_components": args.grasp_components, "n_seeds": args.n_seeds}}
    from robots.plant import load

    if args.convergence_only:
        keep = ROBOT_DEFAULTS["icub"]["keep_reach"] if args.keep_reach is None else args.keep_reach
        rs = ReachableSpace("icub", ROBOTS["icub"][0], n_components=args.components, n_samples=n_babble,
                            keep=keep, wrist_components=args.wrist_components, random_state=0).fit()
        results["convergence"] = convergence(rs, args.plot, args.convergence_object, args.convergence_model)
        args.robots = []
    for robot_name in args.robots:
        chain = ROBOTS[robot_name][0]
        rob = load(robot_name)
        keep = ROBOT_DEFAULTS[robot_name]["keep_reach"] if args.keep_reach is None else args.keep_reach
        n_reference = ROBOT_DEFAULTS[robot_name]["reference"] if args.reference is None else args.reference
        if quick and args.reference is None:
            n_reference = min(n_reference, 200000)
        n_times = ROBOT_DEFAULTS[robot_name]["n_times"] if args.n_times is None else args.n_times
        n_check = ROBOT_DEFAULTS[robot_name]["n_check"] if args.n_check is None else args.n_check
        n_iter = ROBOT_DEFAULTS[robot_name]["n_iter"] if args.n_iter is None else args.n_iter
        kind = ROBOT_DEFAULTS[robot_name]["reference_kind"] if args.reference_kind is None else args.reference_kind
        ref_keep = ROBOT_DEFAULTS[robot_name]["reference_keep"] if args.reference_keep is None else args.reference_keep
        seed_axes = ROBOT_DEFAULTS[robot_name]["seed_axes"] if args.seed_axes is None else args.seed_axes
        n_extra = ROBOT_DEFAULTS[robot_name]["n_extra"] if args.n_extra is None else args.n_extra
        results["settings"]["seed_base"] = args.seed_base
        results["settings"][robot_name] = {"keep_reach": keep, "n_reference": n_reference, "n_times": n_times or None,
                                           "n_check": n_check, "n_iter": n_iter, "reference_kind": kind,
                                           "reference_keep": ref_keep, "seed_axes": seed_axes,
                                           "n_extra": n_extra}
        kw = dict(n_components=args.components, n_samples=n_babble, keep=keep,
                  wrist_components=args.wrist_components, random_state=0)
        rs = ReachableSpace(robot_name, chain, n_reference=n_reference, reference_keep=ref_keep, reference_kind=kind,
                            **kw).fit()
        # the same mixtures without the reference check (the planner before stage 3)
        rs_mixtures = ReachableSpace(robot_name, chain, **kw).fit() if n_reference else rs
        Qb, Xb = babble(robot_name, chain, args.ik_seeds, random_state=3)
        _, Xd = babble(robot_name, chain, 100000 if not quick else 40000, random_state=4)
        Xdense = Xd[:, :3, 3]
        print(f"\n== {robot_name} ({chain}): reachable space, {rs.n_components} Gaussians (threshold {rs.threshold_:.2f}), "
              f"wrist centre {rs.wrist_components} Gaussians (threshold {rs.wrist_threshold_:.2f})"
              + (f", {n_reference} reference {'arm postures' if kind in ('wrist', 'axial') else 'poses'} "
                 f"(radius {rs.reference_radius_:.4f})" if n_reference else ""))
        res = {}
        if not args.no_sizes:
            X_out = outside_poses(Xdense, 2000, random_state=7)
            table = size_table(robot_name, chain, n_babble, X_out)
            best = min(table, key=lambda r: r["bic"])["n_components"]
            print(f"  BIC's choice among {SIZES}: {best} (default 10)")
            print("  K  | held-out mean log-lik | false-accept (outside): pose + wrist (pose only) | BIC")
            for r in table:
                print(f"  {r['n_components']:2d} | {r['heldout_log_likelihood']:21.2f} | {r['false_accept']:30.3f} "
                      f"({r['false_accept_pose_only']:.3f}) | {r['bic']:.4g}")
            res["sizes"] = table
            res["bic_choice"] = best
        print("  object       | throws | catchable | precision | recall | ik_success (IK, IK from babbled only, region) | same as unpruned | "
              "decision cpu ms (wall) | / mixtures-only | IK cpu ms | speedup vs IK | IK pre-filtered cpu ms | speedup")
        for obj in args.objects:  # each object's throws by its place in GRASP_OBJECTS, whichever objects run
            r = run_object(robot_name, rob, rs, rs_mixtures, obj, n_throws, Qb, Xb, Xdense,
                           seed=args.seed_base + GRASP_OBJECTS.index(obj),
                           keep_grasp=args.keep_grasp, verify_restarts=args.verify_restarts,
                           n_times=n_times or None, n_plain=args.plain_ik_throws, n_check=n_check, n_iter=n_iter,
                           seed_axes=seed_axes, n_extra=n_extra,
                           grasp_components=args.grasp_components or GRASP_COMPONENTS.get(obj, 12), n_seeds=args.n_seeds)
            res[obj] = r
            print(f"  {obj:12s} | {r['n_throws']:6d} | {r['n_catchable']:9d} | {r['precision']:9.3f} | {r['recall']:6.3f} | "
                  f"{r['ik_success']:10.3f} ({r['ik_reached']:.3f}, {r['ik_reached_from_babbled_start']:.3f}, {r['in_grasp_region']:.3f}) | {r['same_as_unpruned']:5.3f} | "
                  f"{r['decision_ms_median']:6.3f} ({r['decision_wall_ms_median']:.3f}) | {r['decision_ratio_vs_mixtures_only']:.2f} | "
                  f"{r.get('ik_ms_median', float('nan')):9.1f} | {r.get('speedup_vs_ik', float('nan')):.0f}x | "
                  f"{r['ik_prefiltered_ms_median']:9.1f} | {r['speedup_vs_ik_prefiltered']:.1f}x", flush=True)
        results[robot_name] = res
        if robot_name == "icub" and args.plot:
            results["convergence"] = convergence(rs, args.plot, args.convergence_object, args.convergence_model)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
