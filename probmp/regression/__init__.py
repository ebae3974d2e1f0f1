"""Learners that are not dynamical systems: regressors from samples to outputs.

* :class:`LWPR` — locally weighted projection regression, incremental (Vijayakumar,
  D'Souza & Schaal 2005), its per-sample update compiled;
* :class:`EchoStateNetwork` — an echo-state network (recurrent reservoir, ridge readout),
  used as a static regressor by the flight models.

Every learner follows the regressor protocol of ``ARCHITECTURE.md``: ``fit(X, Y)``
returns ``self``, ``predict(X)`` maps ``(n, n_in)`` rows to ``(n, n_out)``, and a
``jacobian(X)`` of shape ``(n, n_out, n_in)`` where the family has one.
"""

from .esn import EchoStateNetwork
from .lwpr import LWPR

__all__ = ["LWPR", "EchoStateNetwork"]
