"""Task environments: simulators of the world and their costs, nothing learned.

* :mod:`probmp.tasks.viapoint` — the stochastic via-point task of the report's Fig. 14
  (our reconstruction of Rückert et al. 2013).
* :mod:`probmp.tasks.balancing` — a torque-limited, pushed 4-link planar pendulum that must
  stay upright (the balancing task of Rückert et al. 2013).
* :mod:`probmp.tasks.episode_checks` — the argument checks their batched rollouts share.

Every task simulates many episodes at once: a policy is called as
``policy(t_index, X) -> U`` with ``X`` of shape (n_episodes, n_state) and ``U`` of shape
(n_episodes, n_control) — e.g. :class:`probmp.feedback.BatchedFeedbackPolicy` for a population of
PMPs or :class:`probmp.dmp_tracking.TrackingPolicy` for DMPs. How primitives are parameterised,
learned and compared on these tasks is :mod:`probmp.experiments` (see ARCHITECTURE.md).
"""

from .balancing import BalancingRollouts, BalancingTask
from .viapoint import ViaPointRollouts, ViaPointTask

__all__ = ["ViaPointTask", "ViaPointRollouts", "BalancingTask", "BalancingRollouts"]
