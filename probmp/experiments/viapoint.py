"""The via-point comparison of the report's Fig. 14: a PMP and a DMP learned by CMA-ES with one budget.

On :class:`probmp.tasks.viapoint.ViaPointTask` (the simulator and its cost):

* the PMP (:class:`ViaPointPMP`) fits linear-Gaussian dynamics to ``n_explore`` exploration
  episodes (deducted from its budget), then CMA-ES tunes its two via-points on the positions
  (times, targets, log-precisions) and its log control cost;
* the DMP (:class:`ViaPointDMP`) drives a PD tracking controller; CMA-ES tunes its weights,
  goal and gains with the whole budget.

Both start from guesses that know the goal but not the via-point. :func:`optimal_pmp` is the
LQG-optimal policy of the true model and cost — a bound, not learned. The settings of the
protocol are :class:`ViaPointSettings`; ``benchmarks/viapoint.py``, ``figures/fig14_viapoint.py``
and ``notebooks/05_pmp.ipynb`` use them. The common structure of the experiments is
described in :mod:`probmp.experiments.comparison`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from probmp.dmp import DMP
from probmp.dmp_tracking import DMPTrackingParameters
from probmp.dynamics import LinearGaussianDynamics
from probmp.pmp import PlanningMovementPrimitive, ViaPoint
from probmp.tasks.viapoint import ViaPointTask
from probmp.validation import check_array, check_int, check_random_state

from .comparison import (ComparisonSettings, DMPSearchSpace, LearnedPrimitives, PMPSearchSpace, episode_objective,
                         learn_both)

__all__ = ["ViaPointSettings", "PMP_SIGMA", "DMP_SIGMA", "learn_dynamics", "ViaPointPMP", "ViaPointDMP",
           "optimal_pmp", "objective", "learn_primitives", "evaluate", "variance_profile"]


@dataclass(frozen=True)
class ViaPointSettings(ComparisonSettings):
    """Settings of the via-point comparison (see :class:`ComparisonSettings`).

    20000 episodes per method, 20 per CMA-ES candidate, 20 exploration episodes, 1000
    evaluation rollouts; in CI (:meth:`for_mode` with ``quick``) a budget of 4000.
    """

    QUICK: ClassVar[dict] = {"max_episodes": 4000}

    max_episodes: int = 20000
    episodes_per_candidate: int = 20
    n_explore: int = 20
    eval_episodes: int = 1000
    eval_seed: int = 10_000


#: CMA-ES initial step sizes per parameter kind (our choice; for the DMP weights 200 was the
#: best of 50, 200 and 1000 on the default task at a 20000-episode budget)
PMP_SIGMA = {"time": 0.05, "target": 0.2, "log": 1.0}
DMP_SIGMA = {"weights": 200.0, "goal": 0.2, "log_gain": 0.5}


def _check_task(task):
    if not isinstance(task, ViaPointTask):
        raise TypeError(f"task must be a ViaPointTask, got {type(task).__name__}")


def learn_dynamics(task, n_episodes=20, random_state=None, control_std=None) -> LinearGaussianDynamics:
    """Linear-Gaussian dynamics fitted to ``n_episodes`` exploration rollouts of ``task``.

    Parameters
    ----------
    task : ViaPointTask
    n_episodes, random_state, control_std :
        See :meth:`ViaPointTask.transitions`.

    Returns
    -------
    probmp.dynamics.LinearGaussianDynamics
    """
    _check_task(task)
    return LinearGaussianDynamics().fit(*task.transitions(n_episodes, random_state, control_std))


class ViaPointPMP(PMPSearchSpace):
    """The PMP of the via-point comparison and its search space.

    Two via-points on the positions — an intermediate one and one at the end — and a control
    cost; θ is the PMP's own flat vector (``theta_names()``: both times, targets and
    log-precisions, and the log control cost). The initial guess knows the goal (as the
    DMP's does) but not the via-point: the intermediate via-point starts at ``via_time``
    (default half the duration) on the straight line from start to goal, both precisions at
    1e3 and the control cost R at dt, i.e. unit weight on the control effort ∫‖u‖² dt (the
    cost convention of :mod:`probmp.pmp`: ½ precision ‖x − target‖², ½ R ‖u‖² per step).
    The box keeps the times in [dt, duration] and the log-weights in [-30, 30]; every
    candidate is planned from the task's start state.

    Parameters
    ----------
    task : ViaPointTask
    dynamics : fitted dynamics model (e.g. :func:`learn_dynamics`)
    via_time : float, optional
    process_noise_in_graph : bool
    sigma : dict, optional
        CMA-ES step sizes per kind; default :data:`PMP_SIGMA`.
    """

    def __init__(self, task, dynamics, via_time=None, process_noise_in_graph=False, sigma=None):
        _check_task(task)
        self.task = task
        self.dynamics = dynamics
        d, duration = task.n_dims, float(task.duration)
        start, goal = task.start_point, task.goal_point
        t_via = 0.5 * duration if via_time is None else float(via_time)
        guess = start + (goal - start) * t_via / duration
        idx = list(range(d))
        vias = [ViaPoint(t_via, guess, 1e3, idx), ViaPoint(duration, goal.copy(), 1e3, idx)]
        template = PlanningMovementPrimitive(dynamics, vias, float(task.dt), float(task.dt), task.n_steps,
                                             process_noise_in_graph=process_noise_in_graph)
        super().__init__(template, task.initial_state(1)[0], PMP_SIGMA if sigma is None else sigma,
                         time_range=(task.dt, task.duration))


class ViaPointDMP(DMPSearchSpace):
    """The DMP tracking controller of the via-point comparison and its search space.

    The DMP runs over the task's duration from its start; θ = ``[weights, goal, log kp,
    log kd]`` (:class:`probmp.dmp_tracking.DMPTrackingParameters`, with the reference acceleration as
    feed-forward). Initial guess: zero weights, the task's goal, kp = 100, kd = 20.

    Parameters
    ----------
    task : ViaPointTask
    n_weights_per_dim : int
    sigma : dict, optional
        CMA-ES step sizes per kind; default :data:`DMP_SIGMA`.
    **dmp_params
        Further arguments of :meth:`probmp.dmp.DMP.from_weights`.
    """

    def __init__(self, task, n_weights_per_dim=10, sigma=None, **dmp_params):
        _check_task(task)
        self.task = task
        d = task.n_dims
        dmp = DMP.from_weights(np.zeros((d, n_weights_per_dim)), task.start_point, task.goal_point,
                               execution_time=float(task.duration), dt=float(task.dt), **dmp_params)
        tracking = DMPTrackingParameters(dmp, task.n_steps)
        theta0 = tracking.pack(np.zeros((d, n_weights_per_dim)), task.goal_point, np.full(d, 100.0), np.full(d, 20.0))
        super().__init__(tracking, theta0, DMP_SIGMA if sigma is None else sigma)


def optimal_pmp(task) -> PlanningMovementPrimitive:
    """The PMP of the true model and the task's own cost — the LQG-optimal policy (a bound, not learned).

    The task's cost written in the PMP's convention (½ precision ‖x − target‖², ½ R ‖u‖²
    per step): precisions 2 × the task's weights on the via-point, goal (and goal velocity)
    positions, R = 2 ``control_cost`` dt; terms of zero weight are left out. Needs
    ``control_cost > 0``.

    Parameters
    ----------
    task : ViaPointTask

    Returns
    -------
    probmp.pmp.PlanningMovementPrimitive
    """
    _check_task(task)
    if not float(task.control_cost) > 0:
        raise ValueError(f"optimal_pmp needs control_cost > 0, got {task.control_cost!r}")
    d = task.n_dims
    pos, vel = list(range(d)), list(range(d, 2 * d))
    terms = [(task.via_time, task.via_point, task.via_weight, pos), (task.duration, task.goal_point, task.goal_weight, pos),
             (task.duration, np.zeros(d), task.goal_velocity_weight, vel)]
    vias = [ViaPoint(float(t), target, 2.0 * float(w), idx) for t, target, w, idx in terms if w > 0]
    return PlanningMovementPrimitive(task.true_dynamics(), vias, 2.0 * float(task.control_cost) * float(task.dt),
                                     float(task.dt), task.n_steps)


def objective(task, space):
    """Policy-search objective over ``space`` on ``task``.

    Each candidate is planned once (one factor-graph elimination for a PMP) and all
    k * n_episodes noisy rollouts are simulated at once; a PMP candidate whose planning
    problem is degenerate costs ``inf``.

    Parameters
    ----------
    task : ViaPointTask
    space : ViaPointPMP or ViaPointDMP (any PMPSearchSpace or DMPSearchSpace for the task)

    Returns
    -------
    callable
        ``objective(thetas (k, p), n_episodes, rng) -> (k,)`` mean costs.
    """
    _check_task(task)
    return episode_objective(space, lambda policy, n, rng: task.rollout(policy, n, rng).costs)


def learn_primitives(task, settings=None, random_state=None) -> LearnedPrimitives:
    """Learn the PMP and the DMP of the comparison on ``task`` with the same episode budget.

    Parameters
    ----------
    task : ViaPointTask
    settings : ViaPointSettings, optional
        Budget, episodes per candidate, exploration episodes; default ``ViaPointSettings()``.
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    LearnedPrimitives
        With :class:`ViaPointPMP` and :class:`ViaPointDMP` spaces; ``n_explore`` is the
        number of exploration episodes.
    """
    _check_task(task)
    settings = ViaPointSettings() if settings is None else settings
    if not isinstance(settings, ComparisonSettings):
        raise TypeError(f"settings must be ViaPointSettings, got {type(settings).__name__}")
    r_dyn, r_pmp, r_dmp = check_random_state(random_state).spawn(3)
    dynamics = learn_dynamics(task, settings.n_explore, r_dyn)
    return learn_both(task, lambda space: objective(task, space), ViaPointPMP(task, dynamics), ViaPointDMP(task),
                      settings, settings.n_explore, (r_pmp, r_dmp))


def evaluate(learned, settings=None, seed=0) -> dict:
    """Fresh noisy rollouts of both learned primitives, the same noise for both.

    Parameters
    ----------
    learned : LearnedPrimitives
        From :func:`learn_primitives`.
    settings : ViaPointSettings, optional
        ``eval_episodes`` rollouts with the seed ``eval_seed + seed``.
    seed : int
        The learning seed.

    Returns
    -------
    dict
        ``{"pmp": ViaPointRollouts, "dmp": ViaPointRollouts}``.
    """
    if not isinstance(learned, LearnedPrimitives):
        raise TypeError(f"learned must be LearnedPrimitives, got {type(learned).__name__}")
    settings = ViaPointSettings() if settings is None else settings
    n, eval_seed = settings.eval_episodes, settings.eval_seed + check_int(seed, "seed", minimum=0)
    task = learned.task
    return {"pmp": task.rollout(learned.pmp_policy(n), n, eval_seed),
            "dmp": task.rollout(learned.dmp_policy(n), n, eval_seed)}


def variance_profile(positions, via_step, margin=3):
    """Position variance over time and its summary around the via-point (minimum intervention).

    Parameters
    ----------
    positions : array_like (n_episodes, T + 1, d)
    via_step : int
    margin : int
        Steps on each side of the via-point (and before the end) excluded from "elsewhere".

    Returns
    -------
    dict
        ``variance`` (T + 1,) (summed over dimensions), ``at_via``, ``at_goal``,
        ``max_before_via`` (max over 1 .. via - margin), ``max_after_via`` (max over
        via + margin .. T - margin).
    """
    P = check_array(positions, "positions", ndim=3)
    via_step = check_int(via_step, "via_step", minimum=1)
    margin = check_int(margin, "margin", minimum=0)
    var = P.var(axis=0).sum(axis=1)
    T = P.shape[1] - 1
    if not margin < via_step < T - 2 * margin:
        raise ValueError(f"via_step={via_step} leaves no room for margin={margin} in T={T} steps")
    return {"variance": var, "at_via": float(var[via_step]), "at_goal": float(var[T]),
            "max_before_via": float(var[1:via_step - margin + 1].max()),
            "max_after_via": float(var[via_step + margin:T - margin + 1].max())}
