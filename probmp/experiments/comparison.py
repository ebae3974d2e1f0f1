"""What every PMP-vs-DMP experiment shares: search spaces, the objective, learning both with one budget.

An experiment compares a planning movement primitive (:mod:`probmp.pmp`) with a DMP driving a
tracking controller (:mod:`probmp.dmp_tracking`) on a task of :mod:`probmp.tasks`: both are tuned by
CMA-ES (:class:`probmp.policy_search.PolicySearch`) with the same number of episodes, the PMP
paying for the exploration episodes that its dynamics model was fitted to.

A *search space* is a policy parameterisation for policy search. Both kinds here —
:class:`PMPSearchSpace` and :class:`DMPSearchSpace` — have

* ``theta0`` (p,): the initial guess, ``sigma0`` (p,): CMA-ES's initial step sizes,
  ``bounds``: ``(lower, upper)`` arrays (p,) or None;
* ``theta_names()`` and ``theta_kinds()`` (list of p str; the kinds name the step size and
  the box of each entry: ``"time"``, ``"target"``, ``"log"`` for a PMP, ``"weights"``,
  ``"goal"``, ``"log_gain"`` for a DMP);
* ``policy(thetas, repeat)``: one batched policy for k candidates (k, p), episode
  ``i * repeat + j`` running candidate i; ``search_policy(thetas, repeat)`` the same for the
  objective, returning ``(policy, failed)`` where a candidate that cannot be planned is marked
  failed (its episodes run a zero policy; the objective scores it ``inf``).

Each experiment module (:mod:`probmp.experiments.viapoint`, :mod:`probmp.experiments.balancing`)
is written in the same order: its settings (a :class:`ComparisonSettings`), the CMA-ES step
sizes ``PMP_SIGMA`` and ``DMP_SIGMA``, ``learn_dynamics(task, ...)``, its PMP and DMP search
spaces (``<Task>PMP(task, dynamics)``, ``<Task>DMP(task)``), ``objective(task, space)`` built
by :func:`episode_objective`, the learning function built on :func:`learn_both`, and
``evaluate(learned, settings, seed)``; then its own analysis (the via-point task's LQG bound
and variance profile, the pendulum's push sweep).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from probmp.dmp_tracking import DMPTrackingParameters
from probmp.feedback import BatchedFeedbackPolicy
from probmp.pmp import PlanningMovementPrimitive
from probmp.policy_search import PolicySearch, PolicySearchResult
from probmp.validation import MAX_STEPS, check_array, check_int, check_positive

__all__ = ["ComparisonSettings", "PMPSearchSpace", "DMPSearchSpace", "LearnedPrimitives", "episode_objective",
           "learn_both", "kind_bounds", "kind_sigma"]


@dataclass(frozen=True)
class ComparisonSettings:
    """The numbers of an experiment's protocol (each experiment subclasses it with its defaults).

    Attributes
    ----------
    max_episodes : int
        Episode budget of each method.
    episodes_per_candidate : int
        Rollouts averaged per CMA-ES candidate.
    n_explore : int
        Exploration episodes for the PMP's dynamics model.
    eval_episodes : int
        Evaluation episodes (per push strength where the experiment sweeps pushes).
    eval_seed : int
        Evaluation rollouts use the seed ``eval_seed + seed`` (``seed`` the learning seed), the
        same for both primitives.
    """

    #: field values of the small settings of CI (:meth:`for_mode`); each subclass sets its own
    QUICK: ClassVar[dict] = {}

    max_episodes: int = 1000
    episodes_per_candidate: int = 10
    n_explore: int = 1
    eval_episodes: int = 100
    eval_seed: int = 10_000

    def __post_init__(self):
        # at most MAX_STEPS (1e7) episodes: a budget beyond that would run for days
        for name in ("max_episodes", "episodes_per_candidate", "n_explore", "eval_episodes"):
            check_int(getattr(self, name), name, minimum=1, maximum=MAX_STEPS)
        check_int(self.eval_seed, "eval_seed", minimum=0)

    @classmethod
    def for_mode(cls, quick: bool):
        """The full settings, or with ``quick`` those of CI (``probmp.quick_mode()``)."""
        if not isinstance(quick, (bool, np.bool_)):
            raise TypeError(f"quick must be a bool, got {type(quick).__name__}")
        return cls(**cls.QUICK) if quick else cls()

    def as_dict(self) -> dict:
        """The settings as a plain dict (for JSON reports)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def kind_sigma(kinds, sigma) -> np.ndarray:
    """CMA-ES step sizes (p,) from the kinds of the entries and a table ``{kind: step}``."""
    kinds = _check_kinds(kinds)
    if not isinstance(sigma, Mapping):
        raise TypeError(f"sigma must be a mapping {{kind: step size}}, got {type(sigma).__name__}")
    missing = sorted(set(kinds) - set(sigma))
    if missing:
        raise ValueError(f"sigma has no step size for the kinds {missing}")
    return np.array([check_positive(sigma[k], f"sigma[{k!r}]") for k in kinds])


def _check_kinds(kinds) -> list:
    if isinstance(kinds, (str, bytes)) or not isinstance(kinds, Iterable):
        raise TypeError(f"kinds must be a sequence of str, got {type(kinds).__name__}")
    kinds = list(kinds)
    if not all(isinstance(k, str) for k in kinds):
        raise TypeError("kinds must be a sequence of str")
    return kinds


def kind_bounds(kinds, dt, duration):
    """CMA-ES box (lower, upper), each (p,): times in [dt, duration], log-weights in [-30, 30], else free."""
    kinds = _check_kinds(kinds)
    dt, duration = check_positive(dt, "dt"), check_positive(duration, "duration")
    if dt >= duration:
        raise ValueError(f"dt must be below duration, got dt={dt!r}, duration={duration!r}")
    box = {"time": (dt, duration), "log": (-30.0, 30.0), "target": (-np.inf, np.inf)}
    if not set(kinds) <= set(box):
        raise ValueError(f"no box for the kinds {sorted(set(kinds) - set(box))}")
    return np.array([box[k][0] for k in kinds]), np.array([box[k][1] for k in kinds])


class PMPSearchSpace:
    """A PMP's parameters for policy search: a template primitive planned from one start state.

    The default space is the template's own flat vector (``template.theta_names()``); a
    subclass may use a compact vector by overriding :meth:`theta_names`, :meth:`theta_kinds`
    and :meth:`primitive`.

    Parameters
    ----------
    template : probmp.pmp.PlanningMovementPrimitive
        Holds the initial guess; left unchanged.
    x0 : array_like (n,)
        State every candidate is planned from.
    sigma : dict
        CMA-ES step size per kind (``"time"``, ``"target"``, ``"log"``).
    time_range : (float, float), optional
        ``(dt, duration)``: the box of :func:`kind_bounds` (times in it, log-weights in
        [-30, 30]); None for no box.
    control_limits : array_like (m,), optional
        Controls of the batched policies are clipped to ±limits.
    theta0 : array_like (p,), optional
        Initial guess; default ``template.get_theta()``.
    """

    def __init__(self, template, x0, sigma, time_range=None, control_limits=None, theta0=None):
        if not isinstance(template, PlanningMovementPrimitive):
            raise TypeError(f"template must be a PlanningMovementPrimitive, got {type(template).__name__}")
        self.template = template
        self.x0 = check_array(x0, "x0", ndim=1)
        self.control_limits = control_limits
        self.theta0 = template.get_theta() if theta0 is None else check_array(theta0, "theta0", ndim=1)
        self.sigma0 = kind_sigma(self.theta_kinds(), sigma)
        self.bounds = None if time_range is None else kind_bounds(self.theta_kinds(), *time_range)

    @property
    def n_params(self) -> int:
        """Length p of the search vector."""
        return len(self.theta0)

    def theta_names(self) -> list[str]:
        """Names of the p entries of θ."""
        return self.template.theta_names()

    def theta_kinds(self) -> list[str]:
        """Kind of each entry: ``"time"`` (via-point times), ``"target"``, ``"log"`` (log-precisions, log control cost)."""
        kinds = []
        for name in self.template.theta_names():
            kind = name.split(".")[-1].split("[")[0]
            kinds.append(kind if kind in ("time", "target") else "log")
        return kinds

    def primitive(self, theta):
        """The PlanningMovementPrimitive with parameters ``theta`` (p,) (a copy of the template)."""
        return self.template.with_theta(theta)

    def policy(self, thetas, repeat=1) -> BatchedFeedbackPolicy:
        """Batched feedback of the candidates ``thetas`` (k, p) or (p,), each planned from ``x0``.

        Raises ``ValueError`` where a candidate cannot be planned.

        Returns
        -------
        probmp.feedback.BatchedFeedbackPolicy
            For k · repeat episodes; episode ``i * repeat + j`` runs candidate i.
        """
        thetas = np.atleast_2d(check_array(thetas, "thetas"))
        return BatchedFeedbackPolicy.from_policies([self.primitive(th).policy(self.x0) for th in thetas], repeat,
                                                   control_limits=self.control_limits)

    def search_policy(self, thetas, repeat=1):
        """:meth:`policy` for the objective: a candidate whose planning problem is degenerate is marked failed.

        Returns
        -------
        policy : probmp.feedback.BatchedFeedbackPolicy or None
            None when no candidate could be planned; a failed candidate's episodes run zero feedback.
        failed : ndarray (k,) of bool
        """
        thetas = np.atleast_2d(check_array(thetas, "thetas"))
        policies, failed = [], np.zeros(len(thetas), dtype=bool)
        for i, th in enumerate(thetas):
            try:
                policies.append(self.primitive(th).policy(self.x0))
            except ValueError:          # a degenerate cost (e.g. extreme precisions): no plan
                failed[i] = True
                policies.append(None)
        ok = next((p for p in policies if p is not None), None)
        if ok is None:
            return None, failed
        gains = np.stack([np.zeros_like(ok.gains) if p is None else p.gains for p in policies])
        offsets = np.stack([np.zeros_like(ok.offsets) if p is None else p.offsets for p in policies])
        return BatchedFeedbackPolicy(gains, offsets, repeat, self.control_limits), failed


class DMPSearchSpace:
    """A DMP tracking controller's parameters for policy search (see :class:`probmp.dmp_tracking.DMPTrackingParameters`).

    ``theta = [weights, goal, log kp, log kd]``; no box.

    Parameters
    ----------
    tracking : probmp.dmp_tracking.DMPTrackingParameters
    theta0 : array_like (p,)
    sigma : dict
        CMA-ES step size per kind (``"weights"``, ``"goal"``, ``"log_gain"``).
    """

    bounds = None

    def __init__(self, tracking, theta0, sigma):
        if not isinstance(tracking, DMPTrackingParameters):
            raise TypeError(f"tracking must be DMPTrackingParameters, got {type(tracking).__name__}")
        self.tracking = tracking
        self.theta0 = check_array(theta0, "theta0", shape=(tracking.n_params,))
        self.sigma0 = kind_sigma(self.theta_kinds(), sigma)

    @property
    def dmp(self):
        """The template :class:`probmp.dmp.DMP`."""
        return self.tracking.dmp

    @property
    def n_params(self) -> int:
        """Length p of the search vector."""
        return self.tracking.n_params

    def theta_names(self) -> list[str]:
        """Names of the p entries of θ."""
        return self.tracking.param_names()

    def theta_kinds(self) -> list[str]:
        """Kind of each entry: ``"weights"``, ``"goal"``, ``"log_gain"`` (log kp, log kd)."""
        d = self.tracking.dmp.n_dims
        return ["weights"] * (self.n_params - 3 * d) + ["goal"] * d + ["log_gain"] * (2 * d)

    def policy(self, thetas, repeat=1):
        """One batched tracking controller for the candidates ``thetas`` (k, p) or (p,).

        Returns
        -------
        probmp.dmp_tracking.TrackingPolicy
            For k · repeat episodes; episode ``i * repeat + j`` runs candidate i.
        """
        return self.tracking.policy(thetas, repeat=repeat)

    def search_policy(self, thetas, repeat=1):
        """:meth:`policy` for the objective (a DMP candidate never fails): ``(policy, failed (k,))``."""
        thetas = np.atleast_2d(thetas)
        return self.policy(thetas, repeat), np.zeros(len(thetas), dtype=bool)


def _check_space(space):
    if not callable(getattr(space, "search_policy", None)):
        raise TypeError(f"space must be a PMPSearchSpace or DMPSearchSpace, got {type(space).__name__}")


def episode_objective(space, simulate):
    """Policy-search objective of a search space on a task.

    Parameters
    ----------
    space : PMPSearchSpace or DMPSearchSpace
    simulate : callable
        ``simulate(policy, n_episodes, rng) -> costs (n_episodes,)``: the task's episodes of one
        batched policy.

    Returns
    -------
    callable
        ``objective(thetas (k, p), n_episodes, rng) -> (k,)`` mean costs; all k * n_episodes
        episodes are simulated at once, a failed candidate costs ``inf``.
    """
    _check_space(space)
    if not callable(simulate):
        raise TypeError(f"simulate must be callable, got {type(simulate).__name__}")

    def objective(thetas, n_episodes, rng):
        thetas = np.atleast_2d(thetas)
        k = len(thetas)
        policy, failed = space.search_policy(thetas, n_episodes)
        if policy is None:
            return np.full(k, np.inf)
        costs = np.asarray(simulate(policy, k * n_episodes, rng)).reshape(k, n_episodes).mean(axis=1)
        costs[failed] = np.inf
        return costs
    return objective


@dataclass
class LearnedPrimitives:
    """Outcome of learning a PMP and a DMP with one budget (:func:`learn_both`).

    Attributes
    ----------
    task : the task of :mod:`probmp.tasks` they were learned on
    pmp_space, pmp_result : PMPSearchSpace and its :class:`probmp.policy_search.PolicySearchResult`
    dmp_space, dmp_result : DMPSearchSpace and its PolicySearchResult
    n_explore : int
        Exploration cost of the PMP's dynamics in full-episode units (counted in its budget).
    """

    task: object
    pmp_space: PMPSearchSpace
    pmp_result: PolicySearchResult
    dmp_space: DMPSearchSpace
    dmp_result: PolicySearchResult
    n_explore: int

    def __post_init__(self):
        check_int(self.n_explore, "n_explore", minimum=0, maximum=MAX_STEPS)

    @property
    def pmp(self) -> PlanningMovementPrimitive:
        """The learned PlanningMovementPrimitive (a fresh copy on each access)."""
        return self.pmp_space.primitive(self.pmp_result.params)

    @property
    def dmp(self):
        """The DMP template of the tracking controller (its learned θ is ``dmp_result.params``)."""
        return self.dmp_space.dmp

    def pmp_theta(self) -> dict:
        """The learned PMP parameters by name (:meth:`PMPSearchSpace.theta_names`)."""
        return dict(zip(self.pmp_space.theta_names(), self.pmp_result.params.tolist()))

    def dmp_theta(self) -> dict:
        """The learned DMP parameters by name."""
        return dict(zip(self.dmp_space.theta_names(), self.dmp_result.params.tolist()))

    def pmp_policy(self, repeat=1):
        """Batched feedback of the learned PMP for ``repeat`` episodes."""
        return self.pmp_space.policy(self.pmp_result.params[None], repeat)

    def dmp_policy(self, repeat=1):
        """Batched tracking controller of the learned DMP for ``repeat`` episodes."""
        return self.dmp_space.policy(self.dmp_result.params[None], repeat)


def learn_both(task, make_objective, pmp_space, dmp_space, settings, n_explore, random_states) -> LearnedPrimitives:
    """CMA-ES on both search spaces with the budget ``settings.max_episodes`` each.

    Parameters
    ----------
    task : the task (kept in the result)
    make_objective : callable
        ``make_objective(space)`` -> policy-search objective (e.g. the experiment's ``objective``).
    pmp_space : PMPSearchSpace
    dmp_space : DMPSearchSpace
    settings : ComparisonSettings
        ``max_episodes`` and ``episodes_per_candidate``.
    n_explore : int
        The PMP's exploration cost in full episodes, deducted from its budget.
    random_states : (pmp, dmp)
        Seeds or generators of the two searches.

    Returns
    -------
    LearnedPrimitives
    """
    if not callable(getattr(task, "rollout", None)):
        raise TypeError(f"task must be a task of probmp.tasks (with a rollout method), got {type(task).__name__}")
    if not callable(make_objective):
        raise TypeError(f"make_objective must be callable make_objective(space) -> objective, got {type(make_objective).__name__}")
    for name, space, cls in (("pmp_space", pmp_space, PMPSearchSpace), ("dmp_space", dmp_space, DMPSearchSpace)):
        if not isinstance(space, cls):
            raise TypeError(f"{name} must be a {cls.__name__}, got {type(space).__name__}")
    if not isinstance(settings, ComparisonSettings):
        raise TypeError(f"settings must be a ComparisonSettings, got {type(settings).__name__}")
    r_pmp, r_dmp = random_states
    n_explore = check_int(n_explore, "n_explore", minimum=0)
    pmp_result = PolicySearch(make_objective(pmp_space), pmp_space.theta0, pmp_space.sigma0, bounds=pmp_space.bounds,
                              max_episodes=settings.max_episodes - n_explore,
                              episodes_per_candidate=settings.episodes_per_candidate, random_state=r_pmp).run()
    dmp_result = PolicySearch(make_objective(dmp_space), dmp_space.theta0, dmp_space.sigma0, bounds=dmp_space.bounds,
                              max_episodes=settings.max_episodes,
                              episodes_per_candidate=settings.episodes_per_candidate, random_state=r_dmp).run()
    return LearnedPrimitives(task, pmp_space, pmp_result, dmp_space, dmp_result, int(n_explore))
