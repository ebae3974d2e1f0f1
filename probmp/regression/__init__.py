"""Learners that are not dynamical systems: regressors from samples to outputs.

* :class:`LWPR` — locally weighted projection regression, incremental (Vijayakumar,
  D'Souza & Schaal 2005), its per-sample update compiled;
* :class:`EchoStateNetwork` — an echo-state network (recurrent reservoir, ridge readout),
  used as a static regressor by the flight models;
* :class:`ELM` — an extreme learning machine (random tanh/logistic hidden layer, ridge readout
  with the regularisation by generalised cross-validation), optionally refined by intrinsic
  plasticity (:mod:`probmp.regression.plasticity`);
* :class:`StaticReservoir` — static reservoir computing: a sparse recurrent reservoir with the
  input clamped, its settled state read out by ridge regression, with or without intrinsic
  plasticity.

Shared pieces exist once: the ridge readout and GCV (:mod:`probmp.regression.readout`), the
intrinsic-plasticity rules (:mod:`probmp.regression.plasticity`), the sparse reservoir
(``static_reservoir.sparse_recurrent``, also used by the echo-state network). The LWPR update's
readable numpy reference is :mod:`probmp.regression.lwpr_reference`.

Every learner follows the regressor protocol of ``ARCHITECTURE.md``: ``fit(X, Y)``
returns ``self``, ``predict(X)`` maps ``(n, n_in)`` rows to ``(n, n_out)``, and a
``jacobian(X)`` of shape ``(n, n_out, n_in)`` where the family has one.
"""

from .elm import ELM
from .esn import EchoStateNetwork
from .lwpr import LWPR
from .static_reservoir import StaticReservoir

__all__ = ["LWPR", "EchoStateNetwork", "ELM", "StaticReservoir"]
