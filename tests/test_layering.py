"""The layering rules of issue 9, read from the source (AST), so a violation fails:

- only ``geardyn/integrate.py`` imports the kernel layer (``geardyn.kernels``);
- datasets are written and read through ``geardyn.io`` (the map store keeps its own
  layout in ``sweeps/store.py``; the census store is in ``geardyn.io``), and neither
  store computes: ``sweeps/store.py`` imports no analysis (the coexistence a map carries
  is added by the reader ``parameter_map.open_map`` and the verb);
- model helpers live in ``model/`` (``initial_state`` is defined there only);
- coexistence is computed in ``analysis/hysteresis.py`` only;
- the report uses only public plot functions (no ``_private`` name, no ``plots._common``)
  and does not read finished figures back (axis labels, texts).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import geardyn

SRC = Path(geardyn.__file__).resolve().parent


@pytest.fixture(scope="module")
def modules():
    """(path relative to the package, AST, every node of it) of each module: parsed once per file."""
    out = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        tree = ast.parse(path.read_text(), filename=rel)
        out.append((rel, tree, list(ast.walk(tree))))
    return out


def _imports(nodes):
    """(module, name) of every import among a module's nodes (name None for `import x`)."""
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None
        elif isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                yield node.module, alias.name


def test_only_integrate_imports_the_kernels(modules):
    offenders = sorted({rel for rel, _, nodes in modules if not rel.startswith("kernels/") and rel != "integrate.py"
                        for module, name in _imports(nodes)
                        if module.startswith("geardyn.kernels") or (module == "geardyn" and name == "kernels")})
    assert offenders == []


DATASET_IO = {"to_netcdf", "to_zarr", "open_dataset", "load_dataset", "open_zarr", "open_mfdataset"}
IO_MODULES = {"io.py", "sweeps/store.py"}


def test_dataset_files_go_through_io(modules):
    offenders = sorted({rel for rel, _, nodes in modules if rel not in IO_MODULES for node in nodes
                        if isinstance(node, ast.Attribute) and node.attr in DATASET_IO})
    assert offenders == []


def test_the_stores_store_and_load_only(modules):
    """Neither the map store nor the I/O module imports the analysis layer (no
    hysteresis computed on read), and the map store's reader gives no coexistence."""
    for rel, _, nodes in modules:
        if rel in IO_MODULES:
            assert not [m for m, _ in _imports(nodes) if m.startswith("geardyn.analysis")], rel


def test_model_helpers_and_coexistence_have_one_home(modules):
    defined = {}
    for rel, _, nodes in modules:
        for node in nodes:
            if isinstance(node, ast.FunctionDef) and node.name in ("initial_state", "coexistence_intervals",
                                                                    "add_coexistence", "write_dataset"):
                defined.setdefault(node.name, []).append(rel)
    assert defined["initial_state"] == ["model/states.py"]
    assert defined["coexistence_intervals"] == ["analysis/hysteresis.py"]
    assert set(defined["add_coexistence"]) <= {"analysis/hysteresis.py", "sweeps/bifurcation.py"}   # the latter delegates
    assert defined["write_dataset"] == ["io.py"]


def test_the_report_uses_public_plot_functions_only(modules):
    for rel, _, nodes in modules:
        if not rel.startswith("report/"):
            continue
        for module, name in _imports(nodes):
            if module.startswith("geardyn.plots"):
                assert not any(part.startswith("_") for part in module.split(".")), (rel, module)
                assert name is None or not name.startswith("_"), (rel, module, name)
        for node in nodes:
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "plots":
                assert not node.attr.startswith("_"), (rel, node.attr)
            if isinstance(node, ast.Attribute):
                assert node.attr not in ("get_xlabel", "get_ylabel", "get_title", "texts", "get_children"), \
                    (rel, node.attr)


def test_read_dataset_reads_what_write_dataset_wrote(tmp_path):
    import pytest
    import xarray as xr

    from geardyn.errors import GeardynInputError
    from geardyn.io import read_dataset, write_dataset

    ds = xr.Dataset({"kv_max": (("pair",), np.array([1.25]), {"units": "1"}),
                     "motion": (("pair",), np.array(["1-1-0"], dtype=object))}, attrs={"kind": "simulate"})
    for suffix in (".nc", ".zarr"):
        back = read_dataset(write_dataset(ds, tmp_path / f"d{suffix}"))
        assert back["kv_max"].values.tolist() == [1.25] and back["motion"].values.tolist() == ["1-1-0"]
    (tmp_path / "junk.nc").write_text("not a dataset")
    with pytest.raises(GeardynInputError, match=r"x = .*junk.nc.: cannot be read as a dataset"):
        read_dataset(tmp_path / "junk.nc", field="x")


def test_the_zarr_bound_is_the_zarr_3_api_the_store_uses():
    """pyproject's lower bound on zarr is 3 (the store calls Group.create_array and writes
    zarr_format=2 groups, both zarr-3 API), and the installed zarr satisfies it."""
    import re
    from importlib import metadata

    import zarr

    reqs = [r for r in metadata.requires("geardyn") if re.match(r"zarr\b", r)]
    assert len(reqs) == 1
    bound = re.search(r">=\s*(\d+)", reqs[0])
    assert bound and int(bound.group(1)) >= 3, reqs[0]
    assert int(zarr.__version__.split(".")[0]) >= int(bound.group(1))
    store = (SRC / "sweeps" / "store.py").read_text()
    assert "create_array(" in store and "zarr_format=2" in store
    assert hasattr(zarr.Group, "create_array")
