"""probmp: teaching robots by demonstration with probabilistic graphical models.

The ``probmp`` package is the probabilistic core: Gaussian mixtures and GMR, gtsam factor
graphs and inference, planning movement primitives, DMPs, policy search, factor-graph
filtering, regression learners, rotations and safe model files. Dynamical systems learned
from demonstrations live in ``ds``; robot models and experiments in ``robots``
(``ARCHITECTURE.md`` has the map).

The public API is re-exported here and imported on first use, so ``import probmp`` stays
cheap::

    from probmp import GaussianMixture, PlanningMovementPrimitive, ViaPoint, LWPR
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    "GaussianMixture": "probmp.gmm",
    "ConditionalTerms": "probmp.gmm",
    "LinearGaussianDynamics": "probmp.dynamics",
    "LocallyLinearDynamics": "probmp.dynamics",
    "LinearQuadraticProblem": "probmp.factorgraph",
    "ViaPointCost": "probmp.factorgraph",
    "Plan": "probmp.elimination",
    "solve": "probmp.elimination",
    "QuadraticCost": "probmp.inference",
    "iterative_plan": "probmp.inference",
    "PlanningMovementPrimitive": "probmp.pmp",
    "ViaPoint": "probmp.pmp",
    "LinearFeedbackPolicy": "probmp.feedback",
    "BatchedFeedbackPolicy": "probmp.feedback",
    "DMP": "probmp.dmp",
    "TrackingPolicy": "probmp.dmp_tracking",
    "PolicySearch": "probmp.policy_search",
    "FactorGraphEKF": "probmp.filtering",
    "LWPR": "probmp.regression",
    "EchoStateNetwork": "probmp.regression",
    "ELM": "probmp.regression",
    "StaticReservoir": "probmp.regression",
}

__all__ = sorted(_EXPORTS) + ["io", "quick_mode"]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name == "io":
        return import_module("probmp.io")
    raise AttributeError(f"module 'probmp' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


def quick_mode() -> bool:
    """Whether the small settings of CI are requested: ``PROBMP_QUICK`` set to anything but
    ``""`` or ``"0"``. Figures, notebooks and benchmarks read it; the library itself does not."""
    import os

    return os.environ.get("PROBMP_QUICK", "0") not in ("", "0")
