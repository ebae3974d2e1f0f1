"""Timing of the closed-loop catch (issue 17's timing line), new paths against the reference paths in one process.

    python benchmarks/catch_timing.py [--key icub/hammer] [--throws N] [--seed S] [--json PATH]

One BLAS thread. The system is :func:`robots.catch_setup.build_system` (as benchmarks/catching.py
builds it) and ``N`` throws of :func:`robots.throws.throws_toward`; a first catch compiles the
kernels (not timed). Printed, and written to ``--json``:

* ``sensor_frame_ms``: median per sensor frame of the tracker update and the flight prediction
  (:class:`ds.flight.FlightTracker` with the EKF's compiled backend: ``update`` then ``predict`` over
  the rest of the flight at the loop's ``pred_dt``), replayed on each throw's mocap frames;
  ``sensor_frame_ms_old`` the same on a second tracker with the numpy backend and the reference
  prediction (``FlightDynamics.rollout(compiled=False)``, the scalar path), alternating frame by frame
  (the two estimates checked equal to rounding, the two predictions from one state bit for bit);
  the prediction by the loop's rule, the two-step Adams-Bashforth (``method="ab2"``, one model evaluation
  per step); ``sensor_frame_ms_midpoint`` the new tracker's update and a prediction by the midpoint rule
  (the loop's before this stop: two evaluations per step); ``planner_ms`` the :class:`robots.catch_planner.CatchPlanner` on
  those predictions, measured apart (the loop's candidate subsampling, the rest hand);
  ``loop_sensor_frame_ms`` the loop's own median per frame (tracker, prediction and planner,
  :attr:`robots.catching.CatchOutcome.sensor_frame_s`);
* ``control_step_ms``: the DS part of a control step, the loop's own median
  (:attr:`~robots.catching.CatchOutcome.control_step_s`: the timed reach, the coupling and the
  fingers), plus ``ik_step_ms``, one damped-least-squares step (:func:`robots.ik.dls_velocity`,
  position and orientation, at the rest posture); ``control_step_ms_old`` with the reference
  paths;
* ``realtime_factor``: simulated over wall seconds of the 1 kHz Drake simulation of each catch
  (:attr:`~robots.catching.CatchOutcome.real_time_factor`), median over the throws;
  ``realtime_factor_cpu``: the throw's duration over this process's CPU seconds in the whole
  :meth:`~robots.catching.CatchingSystem.run` (judge included; insensitive to other processes'
  load); ``_old`` with the reference paths; ``floor_realtime_factor`` (and ``_cpu``): the same
  :func:`robots.sim.simulate` call with a zero DS (plant, inverse dynamics and the DLS
  controller only), the bound the loop's Python work divides (``_old``: ``compiled=False``,
  the controller's update after the DS as separate calls, Drake's ``Simulator``; the same trajectory bit for bit);
  ``plant_realtime_factor_cpu``: the plant and the inverse dynamics alone (a constant desired
  state, no controller system), the part of the floor that is Drake's.

The reference paths are the numpy/Python implementations of the compiled kernels (the code the
kernels replaced, kept as their references): ``FlightDynamics.rollout(compiled=False)``,
``TimedReach(compiled=False)``, ``single_point_field(compiled=False)``,
``FlightTracker(backend="numpy")`` where the loop asks for the compiled EKF step,
``CoupledDS.finger_rate_function(compiled=False)`` (the fingers' rate through the tabulated coupling:
``np.interp`` and the numpy field), ``robots.sim.timed_rotation_velocity(compiled=False)`` (the
orientation DS), ``CatchJudge.comes_into_palm(compiled=False)`` (the palm test of the carried catch and
the grasp choice in numpy, where the loop makes one call of :func:`robots._catching_kernels.comes_into_palm`),
``CatchJudge.grasp_window(compiled=False)`` (the grasp window of the same candidates in numpy; the loop's
one call :func:`robots._catching_kernels.grasp_window`)
and ``robots.sim.simulate(compiled=False, reuse=False, stepping="simulator")`` (a fresh diagram per run, the numpy
controller update and pose kinematics, Drake's ``Simulator`` with the controller's event), patched in as the defaults for the ``_old`` runs. Ratios
are old / new (> 1: faster now). ``same_trajectories`` says whether every throw's new and old runs
gave the same hand poses and closures bit for bit (else ``max_pose_difference``, and whether the
outcomes still agree: ``same_outcomes``), and likewise the new and the previous runs
(``same_trajectories_previous``, ``max_pose_difference_previous``, ``same_outcomes_previous``).

``_previous``: the loop as it ran before this benchmark's last change, the 1 kHz steps by Drake's
``Simulator`` and the control step as separate calls (:func:`previous_paths`), in the same process, interleaved with the new and old runs; ``ratios_previous`` new over previous
(> 1: faster now).

The loop welds the joints that do not move the hand at the rest posture (``robots.sim.simulate(...,
locked="still")``: the iCub's head and left arm, 10 of its 20 joints; on the LWR nothing is welded) and
predicts by the AB2 rule. ``_whole``: the loop on the whole plant with the midpoint prediction (both patched
in; the loop before this stop): ``realtime_factor_whole`` and ``realtime_factor_cpu_whole`` (interleaved with
the other runs), ``floor_realtime_factor_cpu_whole``, ``plant_realtime_factor_cpu_whole`` (the whole model's
plant and inverse dynamics), ``ratios_whole`` (new over whole, > 1: faster now), ``same_outcomes_whole``,
``max_joint_difference_whole`` (rad, over the hand chain's logged joints of every throw),
``max_welded_motion_whole`` (how far the welded joints move from the rest posture on the whole plant, rad)
and ``max_pose_difference_whole`` (the hand poses' largest entry difference).

``frame_parts``: the sensor frame's parts in one more run per throw, each method timed by a wrapper
(``time.perf_counter``, about a microsecond each): ``update`` and ``predict`` of the tracker (the filter
step; the prediction rollout), ``plan`` (the catch planner), ``reachable`` (the reachable space's check of
a carried catch), ``feasible`` (the IK feasibility check), ``choose_grasp`` (the equivalent grasps, with
its own IK checks), ``least_turn``, ``palm_faces``, ``comes_into_palm`` and ``grasp_window`` (the palm test
and the grasp window of the carried catch and of the grasp choice's candidates; parts overlap where one calls another); per part ``ms_per_call``, ``calls`` and
``s_per_second`` (CPU of a simulated second), and ``frames`` the loop's own sum per simulated second.

``cpu_per_second``: where the CPU of a simulated second goes (new paths; the CPU of the catch over its
duration): ``total``, ``floor`` (the zero-DS simulation, 1 / ``floor_realtime_factor_cpu``), ``plant``
(1 / ``plant_realtime_factor_cpu``), ``sensor_frames`` and ``control_steps`` (the loop's own timers,
summed), ``rest`` (the total less the floor and the two timers: the orientation callback, logging,
judging, set-up, and what the moving arm costs the plant and the controller over the resting arm of the
zero-DS floor — about 25 ms of a simulated second on the iCub); ``budget_5x`` = 0.2 s, what a 5x
real-time factor allows in all. The loop's two timers are wall-clock (``time.perf_counter``): on a
loaded machine they include the time the process waited, and ``rest`` can come out negative.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import time
from functools import partial, partialmethod
from unittest import mock

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import ds.timed  # noqa: E402
import robots.sim  # noqa: E402
from robots.sim import still_joints  # noqa: E402
from ds.cds import CoupledDS  # noqa: E402
from ds.flight import FlightDynamics, FlightTracker  # noqa: E402
from ds.timed import TimedReach  # noqa: E402
from catching import control_step_ms  # noqa: E402  (benchmarks/catching.py, the sibling script: the same DLS step timing)
from probmp import quick_mode  # noqa: E402
from robots.catch_setup import build_system  # noqa: E402
from robots.catch_choice import CatchChoice  # noqa: E402
from robots.catch_judge import CatchJudge  # noqa: E402
from robots.catching import CatchingSystem  # noqa: E402
from robots.throws import MocapSensor, throws_toward  # noqa: E402


_TRACKER_INIT = FlightTracker.__init__


def _numpy_filter_init(self, model, *args, **kwargs):
    """FlightTracker.__init__ with the EKF's numpy backend where the compiled one is asked for."""
    if kwargs.get("backend") == "compiled":
        kwargs["backend"] = "numpy"
    _TRACKER_INIT(self, model, *args, **kwargs)


@contextlib.contextmanager
def reference_paths():
    """A context in which the loop runs on the reference (numpy/Python) paths."""
    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch.object(FlightDynamics, "rollout",
                                              partialmethod(FlightDynamics.rollout, compiled=False)))
        stack.enter_context(mock.patch.object(TimedReach, "__init__", partialmethod(TimedReach.__init__, compiled=False)))
        stack.enter_context(mock.patch.object(ds.timed, "single_point_field",
                                              partial(ds.timed.single_point_field, compiled=False)))
        stack.enter_context(mock.patch.object(CoupledDS, "finger_rate_function",
                                              partialmethod(CoupledDS.finger_rate_function, compiled=False)))
        stack.enter_context(mock.patch.object(robots.sim, "timed_rotation_velocity",
                                              partial(robots.sim.timed_rotation_velocity, compiled=False)))
        stack.enter_context(mock.patch.object(robots.sim, "simulate",
                                              partial(robots.sim.simulate, compiled=False, reuse=False,
                                                      stepping="simulator")))
        stack.enter_context(mock.patch.object(FlightTracker, "__init__", _numpy_filter_init))
        stack.enter_context(mock.patch.object(CatchJudge, "comes_into_palm",
                                              partialmethod(CatchJudge.comes_into_palm, compiled=False)))
        stack.enter_context(mock.patch.object(CatchJudge, "grasp_window",
                                              partialmethod(CatchJudge.grasp_window, compiled=False)))
        yield


@contextlib.contextmanager
def previous_paths():
    """A context in which the loop runs as it did before this benchmark's last change: the 1 kHz steps by
    Drake's ``Simulator.AdvanceTo`` with the controller's periodic event and the log sink
    (``robots.sim.simulate(stepping="simulator")``), where :func:`robots.sim.simulate` now runs its own loop of
    the diagram's forced discrete updates (``stepping="loop"``), and the control step of a committed catch as
    separate calls (``CatchingSystem.compiled_control = False``: the coupling's τ in numpy, the compiled finger
    rate, ``Hand.step``, ``TimedReach.step``), where the loop now makes one compiled call
    (:func:`robots._catching_kernels.control_step`); the same trajectories and closures bit for bit."""
    with mock.patch.object(robots.sim, "simulate", partial(robots.sim.simulate, stepping="simulator")), \
            mock.patch.object(CatchingSystem, "compiled_control", False):
        yield


def _whole_simulate(*args, **kwargs):
    """robots.sim.simulate on the whole plant (nothing welded, whatever the caller asks)."""
    kwargs["locked"] = None
    return _SIMULATE(*args, **kwargs)


_SIMULATE, _PREDICT = robots.sim.simulate, FlightTracker.predict


def _midpoint_predict(self, *args, **kwargs):
    """FlightTracker.predict by the midpoint rule (whatever the caller asks)."""
    kwargs["method"] = "midpoint"
    return _PREDICT(self, *args, **kwargs)


@contextlib.contextmanager
def whole_paths():
    """A context in which the loop simulates the whole plant (no joint welded) and predicts the flight by
    the midpoint rule: the loop before this stop's welding and AB2 prediction."""
    with mock.patch.object(robots.sim, "simulate", _whole_simulate), \
            mock.patch.object(FlightTracker, "predict", _midpoint_predict):
        yield


#: the sensor frame's parts timed by :func:`frame_parts`: (owner, method name)
PARTS = (("tracker", "update"), ("tracker", "predict"), ("planner", "plan"), ("choice", "reachable"),
         ("choice", "feasible"), ("choice", "choose_grasp"), ("choice", "least_turn"), ("choice", "palm_faces"),
         ("judge", "comes_into_palm"), ("judge", "grasp_window"))


def frame_parts(system, throw, seed, totals):
    """One run of the loop with the sensor frame's parts (:data:`PARTS`) timed; adds seconds and calls to
    ``totals`` (name -> [seconds, calls]); returns the loop's summed sensor-frame seconds."""
    owners = {"tracker": FlightTracker, "planner": type(system.planner), "choice": CatchChoice, "judge": CatchJudge}

    def timed(name, f):
        def g(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                totals[name][0] += time.perf_counter() - t0
                totals[name][1] += 1
        return g

    with contextlib.ExitStack() as stack:
        for owner, name in PARTS:
            totals.setdefault(name, [0.0, 0])
            stack.enter_context(mock.patch.object(owners[owner], name, timed(name, getattr(owners[owner], name))))
        o = system.run(throw, random_state=seed)
    return float(np.sum(o.sensor_frame_s))


def replay_frames(system, throw, seed):
    """Per frame (s): tracker update + the loop's AB2 prediction (new, old), the planner, and the update +
    a midpoint prediction, on one throw's frames."""
    s = system.settings
    meas = MocapSensor(rate=s.sensor_rate, random_state=seed).measure(throw)
    model = system.flight_models[s.flight]
    tracker, tracker_old = FlightTracker(model, backend="compiled"), FlightTracker(model, backend="numpy")
    duration = float(throw.t[-1])
    rest = system.robot.fk(system.rest)
    new, old, plan, midpoint = [], [], [], []
    for i in range(len(meas.t)):
        t = float(meas.t[i])
        t0 = time.perf_counter()
        tracker.update(meas.z[i], t)
        t_upd = time.perf_counter() - t0
        t0 = time.perf_counter()
        tracker_old.update(meas.z[i], t)
        t_upd_old = time.perf_counter() - t0
        if not tracker.initialized or not tracker_old.initialized or duration - t <= s.time_to_reach:
            continue
        if not np.allclose(tracker.state_, tracker_old.state_, rtol=1e-9, atol=1e-11):
            raise AssertionError("the compiled filter's estimate differs from the numpy filter's")
        horizon = duration - t
        t0 = time.perf_counter()
        times, S = tracker.predict(horizon, s.pred_dt, method="ab2")
        t_new = time.perf_counter() - t0
        with reference_paths():
            t0 = time.perf_counter()
            tracker_old.predict(horizon, s.pred_dt, method="ab2")
            t_old = time.perf_counter() - t0
            _, S_ref = tracker.predict(horizon, s.pred_dt, method="ab2")
        if not np.array_equal(S, S_ref):
            raise AssertionError("the compiled prediction differs from the reference")
        t0 = time.perf_counter()
        tracker.predict(horizon, s.pred_dt)
        midpoint.append(t_upd + time.perf_counter() - t0)
        new.append(t_upd + t_new)
        old.append(t_upd_old + t_old)
        times, S = times[1:], S[1:].copy()
        if len(times) > s.n_candidates:
            idx = np.linspace(0, len(times) - 1, s.n_candidates).round().astype(int)
            times, S = times[idx], S[idx]
        S[:, 3:7] /= np.linalg.norm(S[:, 3:7], axis=1, keepdims=True)
        H = np.eye(4)
        H[:3, :3] = rest[:3, :3]
        t0 = time.perf_counter()
        system.planner.plan(times, S, now=t, time_to_reach=s.time_to_reach, hand_pose=H, turn_weight=s.turn_weight)
        plan.append(time.perf_counter() - t0)
    return new, old, plan, midpoint


def catch(system, throw, seed):
    """(outcome, CPU seconds of the run)."""
    c0 = time.process_time()
    o = system.run(throw, random_state=seed)
    return o, time.process_time() - c0


def floor(system, duration, compiled=True, locked="still"):
    """(wall RTF, CPU RTF) of the loop's simulate call with a zero DS (``compiled=False``: the reference
    paths, a fresh diagram; ``locked``: simulate's)."""
    s = system.settings
    zero = np.zeros((1, 3))
    r = robots.sim.simulate(system.robot, lambda t, x: zero, duration, q0=system.rest, dt=s.dt, time_varying=True,
                            orientation=lambda t, X: np.zeros(3), max_speed=s.max_speed + 0.5, null_gain=0.5,
                            posture=system.rest, kp=s.kp, compiled=compiled, reuse=compiled, locked=locked,
                            stepping="loop" if compiled else "simulator")
    return r.real_time_factor, duration / r.cpu_time


def plant_only(system, duration, locked=True):
    """CPU RTF of the loop's discrete plant and inverse dynamics alone, the desired state held at rest
    (``locked``: of the model with :func:`robots.sim.still_joints` welded there, :meth:`robots.plant.Robot.locked`)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    robot, s, rest = system.robot, system.settings, system.rest
    names = still_joints(system.robot, system.rest) if locked else []
    if names:
        robot = robot.locked(rest, names)
        rest = rest[robot.locked_from[1]]
    n = robot.n_q
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(s.dt))
    plant.SetUseSampledOutputPorts(False)   # as robots.sim.build_diagram
    robot.add_to_plant(plant)
    plant.Finalize()
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([rest, np.zeros(n)])))
    tau = robots.sim.add_inverse_dynamics(builder, robot, s.kp, 2.0 * np.sqrt(s.kp), plant.get_state_output_port(),
                                          src.get_output_port())
    builder.Connect(tau, plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), rest)
    simulator.Initialize()
    c0 = time.process_time()
    simulator.AdvanceTo(duration)
    return duration / (time.process_time() - c0)


def _med(x):
    return float(np.median(np.concatenate([np.ravel(v) for v in x]))) if len(x) else float("nan")


def main(argv=None):
    quick = quick_mode()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--key", default="icub/hammer", help="robot/object")
    ap.add_argument("--throws", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    robot, obj = args.key.split("/")
    t0 = time.perf_counter()
    system, (lo, hi, front) = build_system(robot, obj, quick=quick, random_state=args.seed)
    throws = throws_toward(obj, args.throws + 1, lo, hi, front, rate=1000.0, random_state=args.seed + 1)
    print(f"{args.key}: system built in {time.perf_counter() - t0:.0f} s")
    catch(system, throws[0], args.seed + 100)          # compiles the kernels
    with reference_paths():
        catch(system, throws[0], args.seed + 100)
    with previous_paths():
        catch(system, throws[0], args.seed + 100)
    with whole_paths():
        catch(system, throws[0], args.seed + 100)
    floor(system, 0.2)
    floor(system, 0.2, compiled=False)
    floor(system, 0.2, locked=None)
    rows = {"new": [], "old": [], "prev": [], "whole": []}
    frames = {"new": [], "old": [], "plan": [], "midpoint": []}
    floors, floors_old, plants, floors_whole, plants_whole = [], [], [], [], []
    parts, parts_frames, parts_duration = {}, 0.0, 0.0
    for i, throw in enumerate(throws[1:], start=1):
        new, old, plan, midpoint = replay_frames(system, throw, args.seed + 100 + i)
        frames["midpoint"].append(midpoint)
        frames["new"].append(new)
        frames["old"].append(old)
        frames["plan"].append(plan)
        contexts = {"old": reference_paths, "prev": previous_paths, "whole": whole_paths, "new": contextlib.nullcontext}
        for which in ("new", "old", "prev", "whole") * 2:        # interleaved: the machine's load drifts
            with contexts[which]():
                o, cpu = catch(system, throw, args.seed + 100 + i)
            rows[which].append({"rtf": o.real_time_factor, "rtf_cpu": float(throw.t[-1]) / cpu,
                                "frame": o.sensor_frame_s, "step": o.control_step_s, "cause": o.cause,
                                "X": o.X, "q": o.q, "closure": o.closure, "duration": float(throw.t[-1])})
        for _ in range(2):                                  # interleaved
            floors.append(floor(system, float(throw.t[-1])))
            floors_old.append(floor(system, float(throw.t[-1]), compiled=False))
            floors_whole.append(floor(system, float(throw.t[-1]), locked=None))
            plants.append(plant_only(system, float(throw.t[-1])))
            plants_whole.append(plant_only(system, float(throw.t[-1]), locked=False))
        parts_frames += frame_parts(system, throw, args.seed + 100 + i, parts)
        parts_duration += float(throw.t[-1])
        print(f"throw {i}: {rows['new'][-1]['cause'] or 'caught'}; real-time factor {rows['new'][-1]['rtf']:.2f} "
              f"(old {rows['old'][-1]['rtf']:.2f}), CPU {rows['new'][-1]['rtf_cpu']:.2f} (old {rows['old'][-1]['rtf_cpu']:.2f}); "
              f"zero-DS floor {floors[-1][0]:.2f}, CPU {floors[-1][1]:.2f} (old {floors_old[-1][0]:.2f}, "
              f"CPU {floors_old[-1][1]:.2f})")
    ik = control_step_ms(system)
    agree = {}
    for other in ("old", "prev", "whole"):
        same, diff, same_cause = True, 0.0, True
        for a, b in zip(rows["new"], rows[other]):
            same &= a["X"].shape == b["X"].shape and np.array_equal(a["X"], b["X"]) and \
                np.array_equal(a["closure"], b["closure"])
            diff = max(diff, float(np.abs(a["X"] - b["X"]).max()) if a["X"].shape == b["X"].shape else np.inf)
            same_cause &= a["cause"] == b["cause"]
        agree[other] = (bool(same), diff, bool(same_cause))
    out = {"key": args.key, "n_throws": args.throws,
           "sensor_frame_ms": 1e3 * _med(frames["new"]), "sensor_frame_ms_old": 1e3 * _med(frames["old"]),
           "planner_ms": 1e3 * _med(frames["plan"]), "sensor_frame_ms_midpoint": 1e3 * _med(frames["midpoint"]),
           "ik_step_ms": ik}
    for which, suffix in (("new", ""), ("old", "_old")):
        r = rows[which]
        out["loop_sensor_frame_ms" + suffix] = 1e3 * _med([x["frame"] for x in r])
        out["ds_step_ms" + suffix] = 1e3 * _med([x["step"] for x in r])
        out["control_step_ms" + suffix] = out["ds_step_ms" + suffix] + ik
        out["realtime_factor" + suffix] = float(np.median([x["rtf"] for x in r]))
        out["realtime_factor_cpu" + suffix] = float(np.median([x["rtf_cpu"] for x in r]))
    for suffix, fl in (("", floors), ("_old", floors_old)):
        out["floor_realtime_factor" + suffix] = float(np.median([f[0] for f in fl]))
        out["floor_realtime_factor_cpu" + suffix] = float(np.median([f[1] for f in fl]))
    out["plant_realtime_factor_cpu"] = float(np.median(plants))
    for key, x in (("realtime_factor_whole", [x["rtf"] for x in rows["whole"]]),
                   ("realtime_factor_cpu_whole", [x["rtf_cpu"] for x in rows["whole"]]),
                   ("floor_realtime_factor_cpu_whole", [f[1] for f in floors_whole]),
                   ("plant_realtime_factor_cpu_whole", plants_whole)):
        out[key] = float(np.median(x))
    out["locked_joints"] = list(still_joints(system.robot, system.rest))
    out["ratios_whole"] = {k: out[k] / out[k + "_whole"] for k in
                           ("realtime_factor", "realtime_factor_cpu", "floor_realtime_factor_cpu",
                            "plant_realtime_factor_cpu")}
    out["same_outcomes_whole"], out["max_pose_difference_whole"] = agree["whole"][2], agree["whole"][1]
    chain = ~np.isin(system.robot.joint_names, out["locked_joints"])
    out["max_joint_difference_whole"] = max(
        (float(np.abs(a["q"] - b["q"])[:, chain].max()) if a["q"].shape == b["q"].shape else float("inf"))
        for a, b in zip(rows["new"], rows["whole"]))
    out["max_welded_motion_whole"] = max((float(np.abs(a["q"] - system.rest)[:, ~chain].max()) if (~chain).any()
                                          else 0.0) for a in rows["whole"])
    out["frame_parts"] = {name: {"ms_per_call": 1e3 * sec / max(calls, 1), "calls": calls,
                                 "s_per_second": sec / parts_duration} for name, (sec, calls) in parts.items()}
    out["frame_parts"]["frames"] = {"s_per_second": parts_frames / parts_duration}
    for key in ("rtf", "rtf_cpu"):
        out[{"rtf": "realtime_factor", "rtf_cpu": "realtime_factor_cpu"}[key] + "_previous"] = \
            float(np.median([x[key] for x in rows["prev"]]))
    out["ds_step_ms_previous"] = 1e3 * _med([x["step"] for x in rows["prev"]])
    out["ratios_previous"] = {k: out[k] / out[k + "_previous"] for k in ("realtime_factor", "realtime_factor_cpu")}
    out["ratios_previous"]["ds_step_ms"] = out["ds_step_ms_previous"] / out["ds_step_ms"]
    out["same_trajectories"], out["max_pose_difference"], out["same_outcomes"] = agree["old"]
    (out["same_trajectories_previous"], out["max_pose_difference_previous"],
     out["same_outcomes_previous"]) = agree["prev"]
    r = rows["new"]
    per_s = {"total": 1.0 / out["realtime_factor_cpu"], "floor": 1.0 / out["floor_realtime_factor_cpu"],
             "plant": 1.0 / out["plant_realtime_factor_cpu"],
             "sensor_frames": float(np.median([np.sum(x["frame"]) / x["duration"] for x in r])),
             "control_steps": float(np.median([np.sum(x["step"]) / x["duration"] for x in r]))}
    per_s["rest"] = per_s["total"] - per_s["floor"] - per_s["sensor_frames"] - per_s["control_steps"]
    per_s["budget_5x"] = 0.2
    out["cpu_per_second"] = per_s
    out["ratios"] = {k: (out[k + "_old"] / out[k] if k.startswith(("sensor", "loop", "control", "ds"))
                         else out[k] / out[k + "_old"])
                     for k in ("sensor_frame_ms", "loop_sensor_frame_ms", "ds_step_ms", "control_step_ms",
                               "realtime_factor", "realtime_factor_cpu", "floor_realtime_factor",
                               "floor_realtime_factor_cpu")}
    print(f"sensor frame (tracker + prediction) {out['sensor_frame_ms']:.3f} ms (old {out['sensor_frame_ms_old']:.3f}, "
          f"{out['ratios']['sensor_frame_ms']:.2f}x; with the midpoint rule, the loop's before, {out['sensor_frame_ms_midpoint']:.3f}); planner {out['planner_ms']:.3f} ms; in the loop with the planner "
          f"{out['loop_sensor_frame_ms']:.3f} ms (old {out['loop_sensor_frame_ms_old']:.3f})")
    print(f"control step {out['control_step_ms']:.4f} ms = DS {out['ds_step_ms']:.4f} + IK {ik:.4f} "
          f"(old DS {out['ds_step_ms_old']:.4f}, {out['ratios']['ds_step_ms']:.2f}x)")
    print(f"real-time factor {out['realtime_factor']:.2f} (old {out['realtime_factor_old']:.2f}, "
          f"{out['ratios']['realtime_factor']:.2f}x); CPU {out['realtime_factor_cpu']:.2f} "
          f"(old {out['realtime_factor_cpu_old']:.2f}, {out['ratios']['realtime_factor_cpu']:.2f}x); zero-DS floor "
          f"{out['floor_realtime_factor']:.2f} (old {out['floor_realtime_factor_old']:.2f}, "
          f"{out['ratios']['floor_realtime_factor']:.2f}x), CPU {out['floor_realtime_factor_cpu']:.2f} "
          f"(old {out['floor_realtime_factor_cpu_old']:.2f}, {out['ratios']['floor_realtime_factor_cpu']:.2f}x); "
          f"plant + inverse dynamics alone CPU {out['plant_realtime_factor_cpu']:.2f}")
    print(f"against the loop before this change (previous paths, same process): real-time factor "
          f"{out['realtime_factor']:.2f} vs {out['realtime_factor_previous']:.2f} "
          f"({out['ratios_previous']['realtime_factor']:.2f}x), CPU {out['realtime_factor_cpu']:.2f} vs "
          f"{out['realtime_factor_cpu_previous']:.2f} ({out['ratios_previous']['realtime_factor_cpu']:.2f}x); "
          f"DS step {out['ds_step_ms']:.4f} vs {out['ds_step_ms_previous']:.4f} ms")
    print(f"against the whole plant with the midpoint prediction (the loop before this stop; {len(out['locked_joints'])} "
          f"joints welded now): real-time factor {out['realtime_factor']:.2f} vs {out['realtime_factor_whole']:.2f} "
          f"({out['ratios_whole']['realtime_factor']:.2f}x), CPU {out['realtime_factor_cpu']:.2f} vs "
          f"{out['realtime_factor_cpu_whole']:.2f} ({out['ratios_whole']['realtime_factor_cpu']:.2f}x); zero-DS floor "
          f"CPU {out['floor_realtime_factor_cpu']:.2f} vs {out['floor_realtime_factor_cpu_whole']:.2f} "
          f"({out['ratios_whole']['floor_realtime_factor_cpu']:.2f}x); plant + inverse dynamics CPU "
          f"{out['plant_realtime_factor_cpu']:.2f} vs {out['plant_realtime_factor_cpu_whole']:.2f} "
          f"({out['ratios_whole']['plant_realtime_factor_cpu']:.2f}x); outcomes "
          f"{'the same' if out['same_outcomes_whole'] else 'DIFFERENT'}, joints within "
          f"{out['max_joint_difference_whole']:.3g} rad on the hand's chain (the welded ones move up to "
          f"{out['max_welded_motion_whole']:.3g} rad on the whole plant), hand poses within "
          f"{out['max_pose_difference_whole']:.3g}")
    print("sensor frame parts (ms per call, calls, CPU s per simulated second): " + ", ".join(
        f"{k} {v['ms_per_call']:.3f} / {v['calls']} / {v['s_per_second']:.4f}" for k, v in out["frame_parts"].items()
        if k != "frames") + f"; the loop's frames {out['frame_parts']['frames']['s_per_second']:.4f}")
    for other, (same, diff, same_cause) in agree.items():
        print(f"new and {other} runs: " + ("the same hand poses and closures bit for bit" if same else
              f"hand poses differ by up to {diff:.2e} ({'the same' if same_cause else 'different'} outcomes)"))
    print("CPU per simulated second (new paths): " + ", ".join(f"{k} {v:.3f} s" for k, v in per_s.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
