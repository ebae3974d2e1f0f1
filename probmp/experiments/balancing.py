"""The balancing comparison: a PMP and a DMP learned by CMA-ES with one budget keep a pushed pendulum up.

On :class:`probmp.tasks.balancing.BalancingTask` (the simulator and its cost):

* the PMP (:class:`BalancingPMP`) plans on linear-Gaussian dynamics fitted to one-step
  exploration rollouts near upright, with upright via-points (angles and velocities, learned
  time and precisions) and a learned control cost — its policy is time-varying full-state
  feedback;
* the DMP (:class:`BalancingDMP`) gives a reference joint trajectory tracked by per-joint PD
  torques (weights, goal and gains learned).

Both learn on pushes of the task's ``push_range``; :func:`push_sweep` then tests them against
pushes of other strengths without re-learning. The plan does not depend on the push, so the
same PMP handles pushes of any strength and time; a DMP's reference is open loop and its
decentralised PD gains cannot coordinate the joints. The settings of the protocol are
:class:`BalancingSettings`; ``benchmarks/balancing.py``, ``figures/fig_balancing.py`` and
``notebooks/05_pmp.ipynb`` use them. The common structure of the experiments is described in
:mod:`probmp.experiments.comparison`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from probmp.dmp import DMP
from probmp.dmp_tracking import DMPTrackingParameters
from probmp.dynamics import LinearGaussianDynamics
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.balancing import BalancingTask
from probmp.validation import check_array, check_int, check_random_state

from .comparison import (ComparisonSettings, DMPSearchSpace, LearnedPrimitives, PMPSearchSpace, episode_objective,
                         learn_both)

__all__ = ["BalancingSettings", "PUSH_STRENGTHS", "PMP_SIGMA", "DMP_SIGMA", "learn_dynamics", "BalancingPMP",
           "BalancingDMP", "objective", "learn_balancing", "evaluate", "push_sweep"]

#: Push magnitudes (N) of the generalisation test: the learning range 10–40 N and stronger
#: pushes not seen in learning
PUSH_STRENGTHS = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 125.0, 150.0)


@dataclass(frozen=True)
class BalancingSettings(ComparisonSettings):
    """Settings of the balancing comparison (see :class:`ComparisonSettings`).

    3000 episodes per method, 10 per CMA-ES candidate, 500 one-step exploration episodes for
    the PMP's dynamics (each ``1 / task.n_steps`` of a full episode), 200 evaluation episodes
    per push strength of ``push_strengths``; in CI (:meth:`for_mode` with ``quick``) a budget
    of 800 and 50 evaluation episodes.
    """

    QUICK: ClassVar[dict] = {"max_episodes": 800, "eval_episodes": 50}

    max_episodes: int = 3000
    episodes_per_candidate: int = 10
    n_explore: int = 500
    eval_episodes: int = 200
    eval_seed: int = 10_000
    push_strengths: tuple = PUSH_STRENGTHS

    def __post_init__(self):
        super().__post_init__()
        strengths = check_array(self.push_strengths, "push_strengths", ndim=1)
        if np.any(strengths < 0):
            raise ValueError("push_strengths must be >= 0")


#: CMA-ES initial step sizes per parameter kind (our choice)
PMP_SIGMA = {"time": 0.2, "log": 1.0}
DMP_SIGMA = {"weights": 50.0, "goal": 0.05, "log_gain": 0.5}


def _check_task(task):
    if not isinstance(task, BalancingTask):
        raise TypeError(f"task must be a BalancingTask, got {type(task).__name__}")


def learn_dynamics(task, n_episodes=500, random_state=None, **kwargs) -> LinearGaussianDynamics:
    """Linear-Gaussian dynamics fitted to exploration transitions of ``task`` near upright.

    Parameters
    ----------
    task : BalancingTask
    n_episodes : int
    random_state : None, int or numpy.random.Generator
    **kwargs
        ``n_steps``, ``state_std``, ``torque_std`` of :meth:`BalancingTask.transitions`.

    Returns
    -------
    probmp.dynamics.LinearGaussianDynamics
    """
    _check_task(task)
    return LinearGaussianDynamics().fit(*task.transitions(n_episodes, random_state=random_state, **kwargs))


class BalancingPMP(PMPSearchSpace):
    """The PMP of the balancing comparison and its compact search space.

    Four via-points with target upright — joint angles and joint velocities at a learned
    time t1, and again at the end — and the control cost R = exp(θ_R) diag(1/τ_max²)
    (a full-matrix control cost in :mod:`probmp.pmp`), planned from upright with the
    controls clipped to the torque limits. ``theta = [t1, log P_angles(t1),
    log P_velocities(t1), log P_angles(T), log P_velocities(T), θ_R]``; the targets stay
    upright (the task's prior knowledge), everything else is the template's own parameter
    vector (:meth:`full_theta`). The box keeps t1 in [dt, duration] and the log-weights in
    [-30, 30].

    Parameters
    ----------
    task : BalancingTask
    dynamics : fitted dynamics model (e.g. :func:`learn_dynamics`)
    sigma : dict, optional
        CMA-ES step sizes per kind; default :data:`PMP_SIGMA`.
    """

    def __init__(self, task, dynamics, sigma=None):
        _check_task(task)
        self.task = task
        self.dynamics = dynamics
        k, T, dur = task.n_links, task.n_steps, float(task.duration)
        tau_max = task.max_torques
        angles, vels = list(range(k)), list(range(k, 2 * k))
        vias = [ViaPoint(0.5 * dur, np.zeros(k), 1e3, angles), ViaPoint(0.5 * dur, np.zeros(k), 1e1, vels),
                ViaPoint(dur, np.zeros(k), 1e3, angles), ViaPoint(dur, np.zeros(k), 1e1, vels)]
        template = PlanningMovementPrimitive(dynamics, vias, np.diag(1.0 / tau_max ** 2), float(task.dt), T,
                                             control_limits=tau_max)
        names = template.theta_names()
        self.slots = [[names.index("via0.time"), names.index("via1.time")],
                      [names.index("via0.log_precision")], [names.index("via1.log_precision")],
                      [names.index("via2.log_precision")], [names.index("via3.log_precision")],
                      [names.index("log_control_cost")]]
        theta0 = np.array([0.5 * dur, np.log(1e3), np.log(1e1), np.log(1e3), np.log(1e1), np.log(1e-2)])
        super().__init__(template, np.zeros(task.state_dim), PMP_SIGMA if sigma is None else sigma,
                         time_range=(task.dt, task.duration), control_limits=tau_max, theta0=theta0)

    def theta_names(self) -> list[str]:
        """Names of the 6 entries of θ."""
        return ["t1", "log_precision_angles_t1", "log_precision_velocities_t1", "log_precision_angles_T",
                "log_precision_velocities_T", "log_control_cost"]

    def theta_kinds(self) -> list[str]:
        """``"time"`` for t1, ``"log"`` for the rest."""
        return ["time"] + ["log"] * 5

    def full_theta(self, theta) -> np.ndarray:
        """The template's own flat vector (``template.theta_names()``) for the compact ``theta`` (6,)."""
        theta = check_array(theta, "theta", shape=(6,))
        full = self.template.get_theta()
        for value, slots in zip(theta, self.slots):
            full[slots] = value
        return full

    def primitive(self, theta):
        """The PlanningMovementPrimitive with the compact parameters ``theta`` (6,)."""
        return self.template.with_theta(self.full_theta(theta))


class BalancingDMP(DMPSearchSpace):
    """The DMP tracking controller of the balancing comparison and its search space.

    The DMP starts upright (``forcing_scale="none"``, as start and goal coincide);
    θ = ``[weights, goal, log kp, log kd]`` with PD torques and no feed-forward. Initial
    guess: zero weights, upright goal, kp = 300, kd = 30 N m per rad (rad/s).

    Parameters
    ----------
    task : BalancingTask
    n_weights_per_dim : int
    sigma : dict, optional
        CMA-ES step sizes per kind; default :data:`DMP_SIGMA`.
    """

    def __init__(self, task, n_weights_per_dim=5, sigma=None):
        _check_task(task)
        self.task = task
        k = task.n_links
        dmp = DMP.from_weights(np.zeros((k, n_weights_per_dim)), np.zeros(k), np.zeros(k),
                               execution_time=float(task.duration), dt=float(task.dt), forcing_scale="none")
        tracking = DMPTrackingParameters(dmp, task.n_steps, feedforward=False)
        theta0 = tracking.pack(np.zeros((k, n_weights_per_dim)), np.zeros(k), np.full(k, 300.0), np.full(k, 30.0))
        super().__init__(tracking, theta0, DMP_SIGMA if sigma is None else sigma)


def objective(task, space, push_range=None):
    """Policy-search objective over ``space`` on ``task``, with fresh random pushes at every call.

    The pushes of all k * n_episodes episodes are drawn from ``push_range`` (default the
    task's), then the episodes are simulated at once; a PMP candidate whose planning problem
    is degenerate costs ``inf``.

    Parameters
    ----------
    task : BalancingTask
    space : BalancingPMP or BalancingDMP (any PMPSearchSpace or DMPSearchSpace for the task)
    push_range : (float, float), optional

    Returns
    -------
    callable
        ``objective(thetas (k, p), n_episodes, rng) -> (k,)`` mean costs.
    """
    _check_task(task)

    def simulate(policy, n, rng):
        force, onset = task.sample_pushes(n, rng, push_range)
        return task.rollout(policy, n, rng, push_force=force, push_time=onset).costs
    return episode_objective(space, simulate)


def learn_balancing(task, settings=None, random_state=None) -> LearnedPrimitives:
    """Learn the balancing PMP and DMP with the same episode budget (pushes of ``task.push_range``).

    The PMP's exploration rollouts (``settings.n_explore`` one-step episodes, each a fraction
    ``1 / task.n_steps`` of a full episode) are deducted from its budget in full-episode units.

    Parameters
    ----------
    task : BalancingTask
    settings : BalancingSettings, optional
        Default ``BalancingSettings()``.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    LearnedPrimitives
        With :class:`BalancingPMP` and :class:`BalancingDMP` spaces; ``n_explore`` is the
        exploration cost in full episodes.
    """
    _check_task(task)
    settings = BalancingSettings() if settings is None else settings
    if not isinstance(settings, ComparisonSettings):
        raise TypeError(f"settings must be BalancingSettings, got {type(settings).__name__}")
    r_dyn, r_pmp, r_dmp = check_random_state(random_state).spawn(3)
    dynamics = learn_dynamics(task, settings.n_explore, r_dyn)
    explore_cost = int(np.ceil(settings.n_explore / task.n_steps))
    return learn_both(task, lambda space: objective(task, space), BalancingPMP(task, dynamics), BalancingDMP(task),
                      settings, explore_cost, (r_pmp, r_dmp))


def push_sweep(task, make_policy, strengths, n_episodes=200, random_state=None):
    """Fall rates and costs of a policy against pushes of given strengths.

    For every strength, ``n_episodes`` pushes of that magnitude with random sign and onset
    (``task.push_time_range``); the same signs and onsets for every strength and — with the
    same ``random_state`` — for every policy.

    Parameters
    ----------
    task : BalancingTask
    make_policy : callable
        ``make_policy(n_episodes)`` -> batched policy for that many episodes.
    strengths : array_like (n_strengths,)
        Push magnitudes in N.
    n_episodes : int
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    dict
        ``strengths``, ``fall_rate``, ``upright_rate`` (upright at the end) and ``mean_cost``,
        each (n_strengths,).
    """
    _check_task(task)
    if not callable(make_policy):
        raise TypeError(f"make_policy must be callable, got {type(make_policy).__name__}")
    strengths = check_array(strengths, "strengths", ndim=1)
    if np.any(strengths < 0):
        raise ValueError("strengths must be >= 0")
    n_episodes = check_int(n_episodes, "n_episodes", minimum=1)
    rng = check_random_state(random_state)
    sign, onset = task.sample_pushes(n_episodes, rng, push_range=(1.0, 1.0))
    policy = make_policy(n_episodes)
    falls, upright, costs = [], [], []
    for F in strengths:
        out = task.rollout(policy, n_episodes, push_force=F * sign, push_time=onset)
        falls.append(float(out.fallen.mean()))
        upright.append(float(out.upright.mean()))
        costs.append(float(out.costs.mean()))
    return {"strengths": strengths, "fall_rate": np.array(falls), "upright_rate": np.array(upright),
            "mean_cost": np.array(costs)}


def evaluate(learned, settings=None, seed=0) -> dict:
    """Push sweeps of both learned primitives over ``settings.push_strengths``, the same pushes for both.

    Parameters
    ----------
    learned : LearnedPrimitives
        From :func:`learn_balancing`.
    settings : BalancingSettings, optional
        ``eval_episodes`` per strength with the seed ``eval_seed + seed``.
    seed : int
        The learning seed.

    Returns
    -------
    dict
        ``{"pmp": sweep, "dmp": sweep}`` of :func:`push_sweep`.
    """
    if not isinstance(learned, LearnedPrimitives):
        raise TypeError(f"learned must be LearnedPrimitives, got {type(learned).__name__}")
    settings = BalancingSettings() if settings is None else settings
    eval_seed = settings.eval_seed + check_int(seed, "seed", minimum=0)
    return {name: push_sweep(learned.task, make, settings.push_strengths, settings.eval_episodes, eval_seed)
            for name, make in (("pmp", learned.pmp_policy), ("dmp", learned.dmp_policy))}
