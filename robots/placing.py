"""The report's Barrett WAM experiment: placing an orange on a plate, then into a bucket.

Section 1.1.3 of the report, reconstructed in simulation:

1. **Plate.** Seven simulated kinesthetic demonstrations (:func:`robots.teaching.kinesthetic_teaching`:
   a teacher's spring-damper pulls the gravity-compensated WAM's end effector along a smooth
   path) carry the orange from a start region to the plate, arriving low and from the side.
   GMR with 7 Gaussians on [ξ, ξ̇] gives the base DS g (:class:`ds.incremental.GMRDynamics`),
   run through the stabilizing command (:class:`ds.incremental.IncrementalDS`, context None).
2. **Bucket.** The plate is replaced by a bucket at the same place: a cylinder of inner radius
   ``bucket_radius`` whose rim is ``rim_height`` above the target, which can only be entered
   from above. The base DS now sweeps through the bucket's wall.
3. **Interactive correction.** The robot runs the DS while a simulated teacher pushes its end
   effector, near the bucket, along the motion the teacher wants (up over the rim, then
   down into the bucket): the commanded velocity is (1 − β) F(ξ) + β v_T(ξ), with β ramping
   from 0 to 1 as the end effector comes within ``teach_radius`` of the bucket's axis. The
   measured end-effector velocities (finite differences at ``sample_period``) are the
   imposed velocities; each sample trains the LWPR correction of context ``"bucket"`` online,
   during the episode.
4. **Reproductions** from start points not used in teaching, with the correction on
   (context ``"bucket"``) and off (context None, the plate behaviour).

Two execution modes share all of this: ``mode="drake"`` runs every demonstration, teaching
episode and reproduction closed loop in Drake (:func:`robots.sim.simulate`: DS → DLS IK →
inverse dynamics → the WAM plant at 1 kHz, the DS evaluated at ``control_period`` with a
zero-order hold); ``mode="task"`` integrates the task-space DS directly (explicit Euler at
``control_period``), with demonstrations sampled from the teacher's paths, and needs no Drake.

The world — the geometry, the success criteria (a trajectory *reaches the plate*, *ends in the
bucket*), the demonstrators' paths and the teacher's motion — is :mod:`robots.placing_scene`
(:class:`Scene`, :func:`bezier_path`, :func:`teacher_velocity`, also importable from here).

The report's runs: :func:`experiment_settings` gives the arguments of :func:`run_experiment`
for Figure 2 (``"plate"``) and Figure 3 (``"bucket"``, also run by
``notebooks/02_incremental.ipynb``), in full or quick (CI) size; the figures and the notebook
import them from here.

>>> from robots import placing
>>> r = placing.run_experiment(**placing.experiment_settings("bucket", quick=True))
>>> r["corrected_bucket"], r["n_test"]          # reproductions ending in the bucket
"""

from __future__ import annotations

import importlib.util
import logging

import numpy as np

from ds.incremental import GMRDynamics, IncrementalDS
from probmp.validation import check_array, check_int, check_positive, check_random_state
from robots.placing_scene import Scene, bezier_path, teacher_velocity

__all__ = ["Scene", "bezier_path", "plate_demonstrations", "fit_base", "make_model", "teacher_velocity",
           "teach_bucket", "reproduce", "run_experiment", "EXPERIMENTS", "QUICK_N_TEST", "experiment_settings"]

logger = logging.getLogger(__name__)


def plate_demonstrations(scene, n_demos=7, mode="drake", robot=None, duration=3.5, settle=0.5,
                         record_period=0.01, random_state=None):
    """Demonstrations of placing on the plate.

    Parameters
    ----------
    scene : Scene
    n_demos : int
    mode : {"drake", "task"}
        "drake": simulated kinesthetic teaching on the WAM (:mod:`robots.teaching`), positions
        and velocities measured at the end effector; "task": the teacher's paths sampled directly.
    robot : robots.plant.Robot, optional
        Default ``robots.load("barrett_wam")`` (drake mode).
    duration, settle, record_period : float
        Path duration, extra holding time at the end, sampling period [s].
    random_state : None, int or Generator

    Returns
    -------
    X, Xdot : lists of (n_steps, 3) arrays
    starts : ndarray (n_demos, 3)
    """
    _check_mode(mode)
    _check_scene(scene)
    n_demos = check_int(n_demos, "n_demos", minimum=1, maximum=MAX_EPISODES)
    duration = check_positive(duration, "duration")
    settle = check_positive(settle, "settle", strict=False)
    record_period = check_positive(record_period, "record_period")
    _check_steps(duration + settle, record_period, "record_period")
    rng = check_random_state(random_state)
    starts = scene.starts(n_demos, rng)
    X, V = [], []
    for i in range(int(n_demos)):
        via = scene.via + rng.normal(0, scene.via_noise, 3)
        path = bezier_path(starts[i], via, scene.target, duration)
        if mode == "drake":
            from robots import teaching
            robot = _robot(robot)
            demo = teaching.kinesthetic_teaching(robot, path, duration, settle=settle, record_period=record_period,
                                                 random_state=rng)
            X.append(demo.x)
            V.append(demo.xdot)
        else:
            t = np.arange(0.0, duration + settle + 1e-9, record_period)
            X.append(np.array([path(ti) for ti in t]))
            V.append(np.array([path.velocity(ti) for ti in t]))
    return X, V, starts


def fit_base(X, Xdot, n_components=7, random_state=0):
    """The base DS g: GMR with ``n_components`` Gaussians on the demonstrations.

    Parameters
    ----------
    X, Xdot : list of ndarray (n_i, 3) or ndarray (n, 3)
        Demonstrated positions and velocities (as :func:`plate_demonstrations` returns them).
    n_components : int
    random_state : int or None
        Seed of the mixture's EM initialisation.

    Returns
    -------
    ds.incremental.GMRDynamics
        Fitted.
    """
    n_components = check_int(n_components, "n_components", minimum=1)
    return GMRDynamics(n_components=n_components, reg_covar=1e-6, max_iter=300, n_init=2,
                       random_state=random_state).fit(X, Xdot)


#: Stabilizer parameters at the scale of the task (m, m/s): near the target the command pulls in
#: at κ_ξ = 5 cm/s; the stability-margin band of φ is α ∈ [−π/τ, 0] = [−6.3 cm/s, 0].
STABILIZER = {"kappa_xi": 0.05, "kappa_xidot": 0.05, "sigma_xi": 2.0, "sigma_xidot": 10.0, "tau": 50.0}
#: LWPR of the corrections: inputs in decimetres, outputs in dm/s; initial receptive fields of
#: 5.8 cm (D = 3 dm⁻²), kept fixed so that a correction stays local (it vanishes about 13 cm
#: beyond the teaching data, with the fade of IncrementalDS at activation 0.3).
LWPR_PARAMS = {"init_D": 3.0, "update_D": False, "w_gen": 0.3, "norm_in": [0.1, 0.1, 0.1],
               "norm_out": [0.1, 0.1, 0.1]}


def make_model(base, target=None):
    """The incremental DS of Eq. 8 around ``base`` with this experiment's parameters.

    Parameters
    ----------
    base : callable or fitted DS
        The base DS g, e.g. from :func:`fit_base`.
    target : array_like (3,), optional
        ξ*, the attractor of the stabilizing command.

    Returns
    -------
    ds.incremental.IncrementalDS
        With the stabilizer parameters :data:`STABILIZER` and the LWPR corrections of
        :data:`LWPR_PARAMS` (fading out below activation 0.3); no correction trained yet.
    """
    if not callable(base) and not callable(getattr(base, "predict", None)):
        raise TypeError(f"base must be a callable f(X) or a fitted DS with predict, got {type(base).__name__}")
    if target is not None:
        target = check_array(target, "target", shape=(3,))
    lw = dict(LWPR_PARAMS)
    lw["norm_in"] = np.asarray(lw["norm_in"], dtype=float)
    lw["norm_out"] = np.asarray(lw["norm_out"], dtype=float)
    return IncrementalDS(base, target=target, lwpr_params=lw, fade_activation=0.3, **STABILIZER)


#: upper bounds of one call's sizes (sane sizes, not limits of the method)
MAX_EPISODES = 10_000
MAX_STEPS = 10_000_000


def _check_mode(mode):
    if not isinstance(mode, str) or mode not in ("drake", "task"):
        raise ValueError(f"mode must be 'drake' or 'task', got {mode!r}")


def _check_scene(scene):
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a robots.placing_scene.Scene, got {type(scene).__name__}")


def _check_model(model):
    if not isinstance(model, IncrementalDS):
        raise TypeError(f"model must be a ds.incremental.IncrementalDS (see make_model), got {type(model).__name__}")


def _check_context(context, allow_none):
    if context is None and allow_none:
        return
    if not isinstance(context, str):
        raise TypeError(f"context must be a str{' or None' if allow_none else ''}, got {type(context).__name__}")


def _check_steps(duration, period, name):
    n = duration / period
    if n > MAX_STEPS:
        raise ValueError(f"duration / {name} must be <= {MAX_STEPS} steps, got {n:.3g}")
    return n


def _check_episode_args(model, starts, mode, duration, control_period):
    """Validate what every episode needs before the first one runs (a failed call trains nothing)."""
    _check_mode(mode)
    starts = check_array(starts, "starts", shape=(None, 3))
    if len(starts) > MAX_EPISODES:
        raise ValueError(f"starts must have <= {MAX_EPISODES} rows, got {len(starts)}")
    duration = check_positive(duration, "duration")
    control_period = check_positive(control_period, "control_period")
    _check_steps(duration, control_period, "control_period")
    _check_model(model)
    return starts, duration, control_period


def _robot(robot):
    if robot is None:
        import robots
        return robots.load("barrett_wam")
    return robot


class _Episode:
    """The DS (plus the teacher, when teaching) as seen by the controller, with a zero-order hold.

    Called as ``ds(t, x)`` with x (1, 3). Every ``control_period`` it recomputes the
    commanded velocity; when teaching, it also measures the velocity over the last period
    and trains the correction with it (``IncrementalDS.partial_fit``) where the teacher pushes.
    A context without a trained correction yet gives the base behaviour (context None).
    """

    def __init__(self, model, context, scene=None, teach=False, control_period=0.01):
        self.model, self.context, self.scene, self.teach = model, context, scene, teach
        self.period = control_period
        self.t_next = -np.inf
        self.cmd = np.zeros(3)
        self.prev = None
        self.samples_x, self.samples_v = [], []

    def __call__(self, t, x):
        x = np.asarray(x, dtype=float).reshape(1, 3)
        if t + 1e-12 < self.t_next:
            return self.cmd
        if self.teach and self.prev is not None:
            tp, xp = self.prev
            v_meas = (x[0] - xp) / (t - tp)
            beta = teacher_velocity(self.scene, xp[None])[1][0]
            if beta > 0.05:
                self.model.partial_fit(xp, v_meas, context=self.context)
                self.samples_x.append(xp)
                self.samples_v.append(v_meas)
        # until its first sample the correction does not exist (l = 0): the base behaviour
        context = self.context if self.context in self.model.corrections else None
        F = self.model.predict(x, context=context)[0]
        if self.teach:
            vt, beta = teacher_velocity(self.scene, x)
            F = (1 - beta[0]) * F + beta[0] * vt[0]
        self.cmd = F
        self.prev = (t, x[0].copy())
        self.t_next = t + self.period
        return self.cmd


def _run(model, context, x0, duration, mode, robot, scene=None, teach=False, control_period=0.01):
    """One episode from x0; returns the end-effector trajectory (n, 3) and the teaching samples."""
    ep = _Episode(model, context, scene, teach, control_period)
    if mode == "task":
        x = np.array(x0, dtype=float)
        n = int(round(duration / control_period))
        traj = np.empty((n + 1, 3))
        traj[0] = x
        for i in range(n):
            x = x + control_period * ep(i * control_period, x[None])
            traj[i + 1] = x
    else:
        from robots import ik, sim
        robot = _robot(robot)
        q0 = ik.solve(robot, x0, q0=robot.home, orientation=False, random_state=0)
        res = sim.simulate(robot, ep, duration, q0=q0, time_varying=True, log_period=control_period)
        traj = res.x
    X = np.array(ep.samples_x).reshape(-1, 3)
    V = np.array(ep.samples_v).reshape(-1, 3)
    return traj, X, V


def teach_bucket(model, scene, starts, mode="drake", robot=None, duration=6.0, control_period=0.01,
                 context="bucket"):
    """Interactive correction episodes; trains ``model``'s correction ``context`` online.

    Parameters
    ----------
    model : ds.incremental.IncrementalDS
        Trained in place (``partial_fit`` with every sample where the teacher pushes).
    scene : Scene
    starts : array_like (m, 3)
        One episode from each.
    mode, robot, duration, control_period
        As :func:`reproduce`.
    context : str
        The correction trained.

    Returns
    -------
    trajectories : list of (n, 3) arrays
    X, V : ndarray (m, 3)
        The teaching samples (position, imposed velocity) used to train the correction.
    """
    starts, duration, control_period = _check_episode_args(model, starts, mode, duration, control_period)
    _check_scene(scene)
    _check_context(context, allow_none=False)
    trajs, Xs, Vs = [], [], []
    for x0 in starts:
        traj, X, V = _run(model, context, x0, duration, mode, robot, scene, True, control_period)
        trajs.append(traj)
        Xs.append(X)
        Vs.append(V)
    return trajs, np.concatenate(Xs), np.concatenate(Vs)


def reproduce(model, starts, context=None, mode="drake", robot=None, duration=6.0, control_period=0.01):
    """Reproductions of the DS from several starts.

    Parameters
    ----------
    model : ds.incremental.IncrementalDS
    starts : array_like (m, 3)
    context : str or None
        The correction used; None: the base behaviour (stabilized, no correction).
    mode : {"drake", "task"}
        Closed loop on the WAM in Drake, or explicit Euler steps of ``control_period`` in task
        space (all starts at once).
    robot : robots.plant.Robot, optional
        Default ``robots.load("barrett_wam")`` (drake mode).
    duration, control_period : float
        Length of each reproduction and the DS's sampling period [s].

    Returns
    -------
    list of ndarray (n, 3)
        End-effector trajectories, one per start.
    """
    starts, duration, control_period = _check_episode_args(model, starts, mode, duration, control_period)
    _check_context(context, allow_none=True)
    if mode == "task":  # all starts at once: the same explicit Euler steps as _run, vectorised
        traj = model.rollout(starts, dt=control_period, n_steps=int(round(duration / control_period)),
                             context=context, use_correction=context is not None)
        return list(traj)
    return [_run(model, context, x0, duration, mode, robot, None, False, control_period)[0] for x0 in starts]


def run_experiment(mode="drake", n_demos=7, n_teach=8, n_test=10, duration=8.0, random_state=0, scene=None,
                   robot=None, teach=True):
    """The whole experiment; returns a dict with the data, the models and the numbers.

    Parameters
    ----------
    mode : {"drake", "task"}
        See the module docstring.
    n_demos, n_teach, n_test : int
        Plate demonstrations, teaching episodes, reproductions from new starts.
    duration : float
        Length of each teaching episode and reproduction [s].
    random_state : None, int or Generator
        Draws every start point, demonstration and the GMR initialisation.
    scene : Scene, optional
    robot : robots.plant.Robot, optional
        Default ``robots.load("barrett_wam")`` (drake mode).
    teach : bool
        Run the teaching and the corrected reproductions.

    Returns
    -------
    dict
        Keys: ``scene``, ``demos`` (X, V lists of (n_i, 3) arrays), ``demo_starts`` (n_demos, 3),
        ``base`` (GMRDynamics), ``model`` (IncrementalDS), ``base_trajectories`` (list of
        (n, 3)), ``base_plate`` / ``base_bucket`` (how many of them reach the plate / end in the
        bucket), ``teach_trajectories``, ``teach_X``, ``teach_V`` (m, 3), ``teach_in_bucket``,
        ``corrected`` (reproductions with the correction), ``corrected_bucket`` (how many end in
        the bucket), ``plate_again`` (correction switched off), ``plate_again_reached``,
        ``test_starts`` (n_test, 3), ``teach_starts`` (n_teach, 3), ``n_receptive_fields``,
        ``n_test``. With ``teach=False`` it stops after the base reproductions.
    """
    _check_mode(mode)
    scene = Scene() if scene is None else scene
    _check_scene(scene)
    n_demos = check_int(n_demos, "n_demos", minimum=1, maximum=MAX_EPISODES)
    n_teach = check_int(n_teach, "n_teach", minimum=1, maximum=MAX_EPISODES)
    n_test = check_int(n_test, "n_test", minimum=1, maximum=MAX_EPISODES)
    duration = check_positive(duration, "duration")
    _check_steps(duration, 0.01, "control_period")
    if not isinstance(teach, (bool, np.bool_)):
        raise TypeError(f"teach must be a bool, got {type(teach).__name__}")
    rng = check_random_state(random_state)
    if mode == "drake":
        robot = _robot(robot)
    X, V, demo_starts = plate_demonstrations(scene, n_demos, mode, robot, random_state=rng)
    base = fit_base(X, V, random_state=int(rng.integers(2**31)))
    model = make_model(base, target=scene.target)
    teach_starts = scene.teaching_starts(n_teach, rng)
    test_starts = scene.starts(n_test, rng)
    out = {"scene": scene, "demos": (X, V), "demo_starts": demo_starts, "base": base, "model": model,
           "teach_starts": teach_starts, "test_starts": test_starts}
    base_traj = reproduce(model, test_starts, None, mode, robot, duration)
    out["base_trajectories"] = base_traj
    out["base_plate"] = sum(scene.reaches_target(t) for t in base_traj)
    out["base_bucket"] = sum(scene.ends_in_bucket(t) for t in base_traj)
    logger.info("base DS: %d/%d reach the plate, %d/%d end in the bucket", out["base_plate"], n_test,
                out["base_bucket"], n_test)
    out["n_test"] = int(n_test)
    if not teach:
        return out
    trajs, TX, TV = teach_bucket(model, scene, teach_starts, mode, robot, duration)
    out["teach_trajectories"], out["teach_X"], out["teach_V"] = trajs, TX, TV
    out["teach_in_bucket"] = sum(scene.ends_in_bucket(t) for t in trajs)
    corrected = reproduce(model, test_starts, "bucket", mode, robot, duration)
    out["corrected"] = corrected
    out["corrected_bucket"] = sum(scene.ends_in_bucket(t) for t in corrected)
    again = reproduce(model, test_starts, None, mode, robot, duration)
    out["plate_again"] = again
    out["plate_again_reached"] = sum(scene.reaches_target(t) for t in again)
    out["n_receptive_fields"] = model.correction_model("bucket").n_receptive_fields
    out["n_test"] = int(n_test)
    return out


#: The report's runs of :func:`run_experiment` (its keyword arguments but ``mode``): Figure 2
#: (``"plate"``: the base DS only, reproductions of 6 s) and Figure 3 (``"bucket"``: eight teaching
#: episodes, reproductions of 8 s). ``n_teach`` matters in "plate" too: the teaching starts are
#: drawn before the test starts.
EXPERIMENTS = {
    "plate": {"n_demos": 7, "n_teach": 8, "n_test": 10, "duration": 6.0, "random_state": 0, "teach": False},
    "bucket": {"n_demos": 7, "n_teach": 8, "n_test": 20, "duration": 8.0, "random_state": 0, "teach": True},
}
#: ``n_test`` of the quick (CI) runs.
QUICK_N_TEST = {"plate": 4, "bucket": 8}


def experiment_settings(name: str, quick: bool = False) -> dict:
    """Keyword arguments of :func:`run_experiment` for one of the report's runs.

    Parameters
    ----------
    name : {"plate", "bucket"}
        Figure 2 (placing on the plate) or Figure 3 (the bucket), see :data:`EXPERIMENTS`.
    quick : bool
        The small size of CI (``probmp.quick_mode()``): ``n_test`` from :data:`QUICK_N_TEST`.

    Returns
    -------
    dict
        ``mode``, ``n_demos``, ``n_teach``, ``n_test``, ``duration``, ``random_state``, ``teach``
        (a new dict: callers may override entries). ``mode`` is ``"drake"`` where pydrake is
        installed and ``"task"`` otherwise; the quick "bucket" run is ``"task"`` (it finishes
        within a minute).
    """
    if not isinstance(quick, (bool, np.bool_)):
        raise TypeError(f"quick must be a bool, got {type(quick).__name__}")
    if not isinstance(name, str) or name not in EXPERIMENTS:
        raise ValueError(f"name must be one of {sorted(EXPERIMENTS)}, got {name!r}")
    out = dict(EXPERIMENTS[name])
    if quick:
        out["n_test"] = QUICK_N_TEST[name]
    have_drake = importlib.util.find_spec("pydrake") is not None
    out["mode"] = "drake" if have_drake and (name == "plate" or not quick) else "task"
    return out
