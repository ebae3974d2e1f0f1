"""The package tops re-export the public API (ARCHITECTURE.md) lazily."""

import importlib
import subprocess
import sys

import pytest

import ds
import probmp
import robots


@pytest.mark.parametrize("package", [probmp, ds, robots], ids=lambda p: p.__name__)
def test_every_export_resolves_to_the_defining_module(package):
    for name in package.__all__:
        value = getattr(package, name)
        if callable(value) or isinstance(value, type(probmp)):
            module = getattr(value, "__module__", None) or value.__name__
            assert module.split(".")[0] == package.__name__, (name, module)
    assert set(package.__all__) <= set(dir(package))


def test_unknown_names_raise_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        probmp.Nope  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        ds.Nope  # noqa: B018


def test_exports_are_the_library_classes():
    from ds.seds import SEDS
    from probmp.gmm import GaussianMixture

    assert probmp.GaussianMixture is GaussianMixture
    assert ds.SEDS is SEDS
    assert importlib.import_module("probmp.io") is probmp.io


def test_importing_the_packages_imports_no_heavy_dependency():
    code = ("import sys, probmp, ds, robots; "
            "print(sorted(m for m in ('gtsam', 'cvxpy', 'pydrake', 'matplotlib', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
