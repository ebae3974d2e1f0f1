"""Every estimator of probmp and ds (a class with ``fit``) must be saveable with probmp.io."""

import importlib
import inspect
import pkgutil

import pytest

import ds
import probmp
from probmp import io


def _estimators():
    for pkg in (probmp, ds):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            module = importlib.import_module(info.name)
            for name, cls in inspect.getmembers(module, inspect.isclass):
                if cls.__module__ == info.name and not name.startswith("_") and callable(getattr(cls, "fit", None)):
                    yield f"{info.name}.{name}", cls


ESTIMATORS = dict(_estimators())


def test_the_library_has_estimators():
    assert {"probmp.gmm.GaussianMixture", "ds.seds.SEDS", "probmp.regression.lwpr.LWPR"} <= set(ESTIMATORS)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_estimator_is_registered_for_model_files(name):
    assert io._REGISTRY.get(name) is ESTIMATORS[name], f"{name} has fit() but is not registered with probmp.io"
