"""Episodic policy search with CMA-ES (the ``cma`` package), one interface for every primitive.

A *policy parameter vector* θ — the flat parameters of a planning movement primitive
(via-point times, targets, precisions, control cost) or of a DMP tracking controller (basis
weights, goal, gains) — is improved by CMA-ES (Hansen's ``cma.CMAEvolutionStrategy``,
ask/tell). Each generation the objective receives the whole population and returns one
cost per candidate, estimated from ``episodes_per_candidate`` noisy rollouts that the
objective is expected to simulate vectorised over candidates and episodes. The search
stops when ``max_episodes`` rollouts have been spent, so two primitives compared with the
same ``max_episodes`` get the same episode budget.

Randomness: CMA-ES's samples come from a ``numpy.random.Generator`` built from
``random_state`` (its ``randn`` option), so no global seed is set, and the rollouts' noise
comes from a second, independent stream that is handed to the objective.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from probmp.validation import MAX_ELEMENTS, check_array, check_int, check_positive, check_random_state

__all__ = ["PolicySearch", "PolicySearchResult"]

logger = logging.getLogger(__name__)


@dataclass
class PolicySearchResult:
    """Outcome of :meth:`PolicySearch.run`.

    Attributes
    ----------
    params : ndarray (n_params,)
        Final mean of the search distribution (CMA-ES's ``xfavorite``): with noisy costs
        a better estimate of the optimum than the best sample.
    best_params : ndarray (n_params,)
        The candidate with the lowest single cost estimate seen.
    best_cost : float
        That estimate (optimistically biased under noise).
    episodes : ndarray (n_generations,)
        Cumulative number of rollouts after each generation.
    costs : ndarray (n_generations,)
        Mean cost of each generation's population — the learning curve.
    n_episodes : int
        Rollouts used in total.
    n_generations : int
    stop : dict
        CMA-ES's termination conditions, or ``{"max_episodes": n}``.
    """

    params: np.ndarray
    best_params: np.ndarray
    best_cost: float
    episodes: np.ndarray
    costs: np.ndarray
    n_episodes: int
    n_generations: int
    stop: dict = field(default_factory=dict)

    def __post_init__(self):
        check_int(self.n_episodes, "n_episodes", minimum=0, maximum=MAX_ELEMENTS)
        check_int(self.n_generations, "n_generations", minimum=0, maximum=MAX_ELEMENTS)


class PolicySearch:
    """CMA-ES over a policy parameter vector with an episode budget.

    Parameters
    ----------
    objective : callable
        ``objective(thetas, n_episodes, rng) -> costs``: ``thetas`` is (popsize, n_params),
        ``n_episodes`` the rollouts per candidate, ``rng`` a ``numpy.random.Generator`` for
        the rollout noise; returns (popsize,) mean costs (lower is better; ``inf`` allowed
        for failed candidates).
    x0 : array_like (n_params,)
        Initial mean.
    sigma0 : float or array_like (n_params,)
        Initial step size; an array gives per-coordinate scales (CMA-ES ``CMA_stds``).
    popsize : int, optional
        Population size; default CMA-ES's ``4 + floor(3 ln n)``.
    max_episodes : int
        Total rollout budget (all candidates, all generations).
    episodes_per_candidate : int
        Rollouts averaged per candidate and generation.
    bounds : tuple of array_like, optional
        ``(lower, upper)`` box for the parameters (CMA-ES's boundary handling).
    random_state : None, int or numpy.random.Generator
    """

    def __init__(self, objective, x0, sigma0, popsize=None, max_episodes=1000,
                 episodes_per_candidate=1, bounds=None, random_state=None):
        self.objective = objective
        self.x0 = x0
        self.sigma0 = sigma0
        self.popsize = popsize
        self.max_episodes = max_episodes
        self.episodes_per_candidate = episodes_per_candidate
        self.bounds = bounds
        self.random_state = random_state

    def _validate(self):
        if not callable(self.objective):
            raise TypeError(f"objective must be callable, got {type(self.objective).__name__}")
        x0 = check_array(self.x0, "x0", ndim=1)
        n = x0.shape[0]
        if n < 2:
            raise ValueError(f"x0 must have at least 2 parameters (CMA-ES needs dimension >= 2), got {n}")
        sigma = check_array(self.sigma0, "sigma0", positive=True)
        if sigma.ndim == 0:
            sigma = np.full(n, check_positive(float(sigma), "sigma0"))
        sigma = check_array(sigma, "sigma0", shape=(n,), positive=True)
        popsize = self.popsize
        if popsize is None:
            popsize = 4 + int(3 * math.log(max(n, 1)))
        popsize = check_int(popsize, "popsize", minimum=2, maximum=MAX_ELEMENTS // n)
        for name in ("max_episodes", "episodes_per_candidate"):
            check_int(getattr(self, name), name, minimum=1)
        if self.max_episodes < popsize * self.episodes_per_candidate:
            raise ValueError(f"max_episodes={self.max_episodes} is smaller than one generation "
                             f"(popsize * episodes_per_candidate = {popsize * self.episodes_per_candidate})")
        bounds = None
        if self.bounds is not None:
            try:
                lo, hi = self.bounds
            except (TypeError, ValueError) as exc:
                raise ValueError("bounds must be a pair (lower, upper)") from exc
            lo, hi = (check_array(b, f"bounds[{i}]", finite=False) for i, b in enumerate((lo, hi)))
            for i, b in enumerate((lo, hi)):
                if b.shape not in ((), (1,), (n,)) or np.any(np.isnan(b)):
                    raise ValueError(f"bounds[{i}] must be a scalar or ({n},) array without NaN (±inf allowed), got {b!r}")
            lo, hi = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
            if np.any(lo >= hi):
                raise ValueError("bounds: every lower bound must be below its upper bound")
            if np.any(x0 < lo) or np.any(x0 > hi):
                raise ValueError("x0 lies outside bounds")
            bounds = [lo.tolist(), hi.tolist()]
        return x0, sigma, int(popsize), bounds

    def run(self) -> PolicySearchResult:
        """Run CMA-ES until the episode budget is spent (or CMA-ES terminates).

        Returns
        -------
        PolicySearchResult
        """
        import cma

        x0, sigma, popsize, bounds = self._validate()
        rng = check_random_state(self.random_state)
        sample_rng, rollout_rng = rng.spawn(2)
        scale = float(np.max(sigma))
        opts = {
            "popsize": popsize, "seed": np.nan, "verbose": -9, "verb_disp": 0, "verb_log": 0,
            "randn": lambda lam, dim: sample_rng.standard_normal((lam, dim)),
            "CMA_stds": (sigma / scale).tolist(), "maxfevals": np.inf, "maxiter": np.inf,
            "tolfun": 0.0, "tolfunhist": 0.0, "tolx": 0.0, "tolstagnation": np.inf,
        }
        if bounds is not None:
            opts["bounds"] = bounds
        es = cma.CMAEvolutionStrategy(x0.tolist(), scale, opts)
        per_gen = popsize * int(self.episodes_per_candidate)
        used, curve_e, curve_c = 0, [], []
        best_cost, best_params = np.inf, x0.copy()
        stop = {}
        while used + per_gen <= self.max_episodes:
            thetas = np.asarray(es.ask(), dtype=float)
            costs = np.asarray(self.objective(thetas, int(self.episodes_per_candidate), rollout_rng), dtype=float)
            if costs.shape != (popsize,):
                raise ValueError(f"objective must return {popsize} costs (one per candidate), got shape {costs.shape}")
            if np.any(np.isnan(costs)) or np.any(costs == -np.inf):
                raise ValueError("objective returned NaN costs (or -inf)")
            used += per_gen
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best_cost, best_params = float(costs[i]), thetas[i].copy()
            finite = np.isfinite(costs)
            curve_e.append(used)
            curve_c.append(float(np.mean(costs[finite])) if finite.any() else np.inf)
            worst = np.max(costs[finite]) if finite.any() else 1e300
            es.tell(list(thetas), np.where(finite, costs, 10.0 * abs(worst) + 1e6).tolist())
            stop = dict(es.stop())
            stop.pop("callback", None)
            if stop:
                logger.info("CMA-ES stopped after %d episodes: %s", used, stop)
                break
        if not curve_e:
            raise ValueError("the episode budget allows no generation")
        if not stop:
            stop = {"max_episodes": int(self.max_episodes)}
        return PolicySearchResult(
            params=np.asarray(es.result.xfavorite, dtype=float).copy(), best_params=best_params,
            best_cost=best_cost, episodes=np.asarray(curve_e), costs=np.asarray(curve_c),
            n_episodes=used, n_generations=len(curve_e), stop=stop)
