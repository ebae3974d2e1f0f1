"""Dynamical systems learned from demonstrations.

The DS protocol (``ds.base``), SEDS and its Lyapunov certificates, the online stabilizing
command, the incremental DS (GMR base + LWPR corrections), free-flight dynamics of thrown
objects (``ds.flight``), benchmark metrics, the LASA loader and the embedded handwriting
set (``ds.datasets``) and plots (``ds.plotting``); ``ARCHITECTURE.md`` has the map.

The public API is re-exported here and imported on first use::

    from ds import SEDS, Stabilized, IncrementalDS, FlightDynamics
"""

from importlib import import_module

#: public name -> the module that defines it
_EXPORTS = {
    "DynamicalSystem": "ds.base",
    "SEDS": "ds.seds",
    "CLFDS": "ds.clf",
    "WSAQF": "ds.clf",
    "Stabilized": "ds.stabilizer",
    "activation": "ds.stabilizer",
    "stabilizing_command": "ds.stabilizer",
    "GMRDynamics": "ds.incremental",
    "IncrementalDS": "ds.incremental",
    "FlightDynamics": "ds.flight",
    "FlightTracker": "ds.flight",
    "load_lasa": "ds.datasets",
    "load_embedded": "ds.datasets",
    "handwriting_data": "ds.datasets",
    "LimitCycleDS": "ds.limit_cycle",
    "CoupledDS": "ds.cds",
    "TimedReach": "ds.timed",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ds' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
