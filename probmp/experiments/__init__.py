"""Experiments: the protocols that compare a planning movement primitive with a DMP on a task.

A task of :mod:`probmp.tasks` is a simulator and a cost only; an experiment says how the
primitives are parameterised for policy search, what they are scored on, how they are learned
with one episode budget and evaluated, and with which settings. Each protocol exists once and
is imported by its figure, its benchmark and the notebook (see ARCHITECTURE.md):

* :mod:`probmp.experiments.comparison` — what the experiments share: the search spaces of a
  PMP and a DMP, the objective, learning both with one budget (:func:`learn_both`), the
  settings base class and the result :class:`LearnedPrimitives`;
* :mod:`probmp.experiments.viapoint` — the stochastic via-point task of the report's Fig. 14
  (``benchmarks/viapoint.py``, ``figures/fig14_viapoint.py``);
* :mod:`probmp.experiments.balancing` — the pushed 4-link pendulum (``benchmarks/balancing.py``,
  ``figures/fig_balancing.py``).
"""

from .balancing import BalancingDMP, BalancingPMP, BalancingSettings, learn_balancing, push_sweep
from .comparison import ComparisonSettings, DMPSearchSpace, LearnedPrimitives, PMPSearchSpace, episode_objective, learn_both
from .viapoint import ViaPointDMP, ViaPointPMP, ViaPointSettings, learn_primitives, optimal_pmp, variance_profile

__all__ = ["ComparisonSettings", "PMPSearchSpace", "DMPSearchSpace", "LearnedPrimitives", "episode_objective",
           "learn_both", "ViaPointSettings", "ViaPointPMP", "ViaPointDMP", "optimal_pmp", "learn_primitives",
           "variance_profile", "BalancingSettings", "BalancingPMP", "BalancingDMP", "learn_balancing", "push_sweep"]
