"""The examples in the docstrings of the front end run (doctest), so they stay true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["geardyn.schema", "geardyn.options", "geardyn.model.states", "geardyn.analysis.classify",
           "geardyn.plots.bifurcation", "geardyn.plots.phase", "geardyn.plots.maps",
           "geardyn.analysis.hysteresis", "geardyn.analysis.simulate", "geardyn.sweeps.bifurcation",
           "geardyn.sweeps.parameter_map", "geardyn.report.render", "geardyn.model.excitation", "geardyn.analysis.runup",
           "geardyn.plots.runup", "geardyn.model.variants"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
