"""The examples in the docstrings of the public API run (doctest), so they stay true; and
every public function and class has a numpydoc docstring with Parameters, Returns, Raises
and Examples (classes: no Returns)."""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

import geardyn
import geardyn.model
import geardyn.plots

MODULES = ["geardyn.schema", "geardyn.options", "geardyn.errors", "geardyn.model.states", "geardyn.model.elements",
           "geardyn.model.train", "geardyn.model.dimensionless", "geardyn.model.files", "geardyn.analysis.classify",
           "geardyn.plots._common", "geardyn.plots.bifurcation", "geardyn.plots.phase", "geardyn.plots.maps",
           "geardyn.plots.branches", "geardyn.plots.basins", "geardyn.analysis.hysteresis",
           "geardyn.analysis.simulate", "geardyn.analysis.orbits", "geardyn.analysis.branches",
           "geardyn.analysis.basins", "geardyn.sweeps.bifurcation", "geardyn.sweeps.parameter_map",
           "geardyn.report.render", "geardyn.model.excitation",
           "geardyn.analysis.runup", "geardyn.plots.runup", "geardyn.model.variants", "geardyn.units",
           "geardyn.matlab", "geardyn.sweeps.design", "geardyn.plots.design", "geardyn.io", "geardyn.report.identify",
           "geardyn.report.models", "geardyn.sweeps.store", "geardyn.report.worker"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0


def _public():
    """Everything exported by geardyn, geardyn.model and geardyn.plots, and the public
    functions of the modules of geardyn.plots."""
    out = {}
    for module in (geardyn, geardyn.model, geardyn.plots):
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                out[f"{module.__name__}.{name}"] = obj
    for info in pkgutil.iter_modules(geardyn.plots.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"geardyn.plots.{info.name}")
        for name, obj in vars(module).items():
            if not name.startswith("_") and inspect.isfunction(obj) and obj.__module__ == module.__name__:
                out[f"{module.__name__}.{name}"] = obj
    return out


PUBLIC = _public()


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_public_docstrings_have_the_numpydoc_sections(name):
    obj = PUBLIC[name]
    doc = inspect.getdoc(obj) or ""
    sections = ("Parameters", "Raises", "Examples") if inspect.isclass(obj) else \
        ("Parameters", "Returns", "Raises", "Examples")
    missing = [s for s in sections if f"\n{s}\n{'-' * len(s)}" not in doc]
    assert not missing, f"{name}: no {', '.join(missing)} section"
    # every example module is run above
    assert obj.__module__ in MODULES or inspect.isclass(obj) and obj.__module__ in MODULES, obj.__module__


@pytest.mark.parametrize("name", sorted(n for n, o in PUBLIC.items() if inspect.isclass(o)))
def test_public_methods_of_exported_classes_are_documented(name):
    cls = PUBLIC[name]
    undocumented = [m for m, f in vars(cls).items() if not m.startswith("_") and inspect.isfunction(f)
                    and not (f.__doc__ or "").strip()]
    assert undocumented == [], f"{name}: {', '.join(undocumented)} without a docstring"
