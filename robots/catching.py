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

The loop's parts live in their own modules: its settings and result (:mod:`robots.catch_settings`,
each setting with what was measured for it), the grasp it commits to (:mod:`robots.catch_choice`: the
catch selection, the palm facing, the into-the-palm test, the grasp window and the iCub's
``not_catchable`` throws, with their numbers) and the judge (:mod:`robots.catch_judge`: the outcome
and its failure causes). On a throw the planner calls not catchable, or on bad input, the arm goes to
its rest posture, with no exception in the loop. :func:`robots.catch_setup.build_system` assembles a
system from its learned parts.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ds.cds import CoupledDS
from ds.flight import FlightDynamics, FlightTracker
from ds.timed import TimedReach
from probmp.validation import check_positive
from robots.catch_choice import CatchChoice, rotation_angles
from robots.catch_judge import CatchJudge, object_frames
from robots.catch_settings import CatchOutcome, CatchSettings
from robots.throws import MocapSensor, Throw

__all__ = ["CatchingSystem"]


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

    Attributes
    ----------
    judge : robots.catch_judge.CatchJudge
        The catch's geometry: the judge and the palm test on the prediction.
    choice : robots.catch_choice.CatchChoice
        The grasp the loop commits to.
    close_at : float
        The closure at which the fingers count as closed (the judge's).
    compiled_control : bool
        True (the class's default): the loop's control step of a committed, coupled catch in one compiled call
        (:func:`robots._catching_kernels.control_step`); False: the same step as separate calls (its
        reference, the same numbers bit for bit; benchmarks/catch_timing.py's previous path).
    """

    compiled_control = True

    def __init__(self, robot, obj, planner, flight_models, cds, hand, settings=None, ik_search=None, rest=None):
        self.settings = CatchSettings() if settings is None else settings
        self.judge = CatchJudge(robot, obj, hand, self.settings)   # checks obj, hand and settings
        if not isinstance(cds, CoupledDS):
            raise TypeError(f"cds must be a CoupledDS, got {type(cds).__name__}")
        if not isinstance(flight_models, dict) or not all(isinstance(m, FlightDynamics) for m in flight_models.values()):
            raise TypeError("flight_models must be a dict of fitted FlightDynamics")
        self.robot, self.obj, self.planner, self.flight_models = robot, obj, planner, flight_models
        self.cds, self.hand, self.ik_search = cds, hand, ik_search
        self.rest = robot.home.copy() if rest is None else robot.check_q(rest, "rest", check_limits=True)
        self.choice = CatchChoice(robot, planner, self.judge, self.rest)
        self.close_at = self.judge.close_at
        # the fingers' rate through the coupling tabulated on [0, 1] m, built once (one compiled call per step)
        self._finger_rate = cds.finger_rate_function(phi_max=1.0, n_grid=401)
        self.close_lag_ = self.closure_lag()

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
        from robots._catching_kernels import control_step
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
        st = {"plan": None, "T": math.nan, "R": None, "c": 0.3, "n_frames": 0, "n_plans": 0,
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
                return
            st["ever_tracked"] = True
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
                    pose = object_frames(x_T) @ st["grasp"]
                    # the reachable space's check (a few ms) only once the pose moved 3 cm / 0.2 rad
                    # from the last pose it accepted
                    ref = st["checked"]
                    near = ref is not None and np.linalg.norm(pose[:3, 3] - ref[:3, 3]) < 0.03 and \
                        rotation_angles(pose[:3, :3], ref[None, :3, :3])[0] < 0.2
                    # and only while the object still comes into the palm (the prediction of its turn improves)
                    facing = self.choice.palm_ok(pose[None], x_T)[0]
                    if facing and (near or (self.choice.reachable(pose[None])[0][0]
                                            and (not s.verify_ik or self.choice.feasible(pose)))):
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
                ok = self.choice.least_turn(R_hand, S[:, 3:7]) <= s.turn_rate * (times - t)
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
                    O = object_frames(S[k_plan])
                    grasp = self.choice.choose_grasp(np.linalg.solve(O, pose), O, R_hand, velocity=S[k_plan, 7:10],
                                              time_left=T - st.get("t_start", t),
                                              feasible=s.verify_ik or attempt > 0, state=S[k_plan])
                    if grasp is not None:
                        break
            if grasp is None and catchable and (s.max_facing < 1.0 or s.into_palm):
                # the planned catch's grasps all have the object come from behind the palm: the best
                # demonstrated grasp at any candidate time that faces it
                found = self.choice.facing_catch(times, S, t, st["X_log"][-1] if st["X_log"] else rest_pose,
                                          start=st.get("t_start", t))
                if found is not None:
                    k_plan, grasp = found
                    T, O = float(times[k_plan]), object_frames(S[k_plan])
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
        # the compiled control step's finger constants (None: the separate calls, compiled_control False or the
        # numpy finger rate)
        finger_args = getattr(finger_rate, "kernel_arguments", None) if self.compiled_control else None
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
            v = None
            if st["plan"] is not None and not st["safe"]:
                vT = st["vT"]
                if 0.0 <= T - t < s.match_time + dt:
                    x_star, v_star = self.reach_target(st["plan"][:3, 3], vT, T, t)
                    reach.set_target(x_star, T, t, v_star)
                args = reach.kernel_arguments() if s.coupled and finger_args is not None else None
                if args is not None:
                    # the coupling's τ, the fingers' rate, the closure's step and the reach's step in one compiled
                    # call (robots._catching_kernels.control_step; the numbers of the separate calls below)
                    st["c"], v = control_step(p, t, dt, c, T, st["T_arr"], st["w"], lag, s.coupling_speed,
                                              hand.max_rate, finger_args, args)
                elif s.coupled:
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
            if v is None:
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
        out = self.judge.outcome(throw, t_log, X_log, c_log, res, st["plan"], st["T"], st["n_plans"], st["safe"],
                                 st["ever_tracked"])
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
        d = (object_frames(x_T) @ st["grasp"])[:3, 3] - st["plan"][:3, 3]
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

