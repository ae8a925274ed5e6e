"""MATLAB export (geardyn.matlab, --mat): every variable and unit survives scipy.io.loadmat."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import xarray as xr

import geardyn
from geardyn import GeardynInputError
from geardyn.matlab import to_matlab, write_mat


def _field(struct, name):
    return struct[name][0, 0]


def _text(cell):
    """A MATLAB char or cell as loadmat returns it, back to a str."""
    value = np.asarray(cell)
    while value.dtype == object and value.size == 1:
        value = np.asarray(value.flat[0])
    return "" if value.size == 0 else str(value.flat[0]) if value.dtype.kind == "U" else str(value)


def assert_round_trip(ds, path):
    write_mat(ds, path)
    m = scipy.io.loadmat(path)
    units, dims = m["units"], m["dims"]
    names = list(ds.data_vars) + [c for c in ds.coords if c not in ds.data_vars]
    assert set(names) <= set(m), set(names) - set(m)
    assert set(units.dtype.names) == set(names)
    for name in names:
        var = ds[name]
        assert _text(_field(units, name)) == str(var.attrs.get("units", "")), name
        got_dims = [_text(d) for d in np.asarray(_field(dims, name)).ravel()]
        assert got_dims == list(var.dims), name
        got = m[name]
        want = var.values
        if want.dtype.kind in "OUS":
            cells = got.reshape(want.shape) if want.ndim else got
            flat = [_text(c) for c in np.asarray(cells, dtype=object).ravel()] if want.ndim else [_text(cells)]
            assert flat == [str(v) for v in np.asarray(want).ravel()], name
        else:
            assert got.size == want.size, name
            got = got.reshape(want.shape) if want.ndim else got.ravel()[0]
            np.testing.assert_array_equal(np.asarray(got, dtype=want.dtype) if want.dtype.kind == "b" else got,
                                          want, err_msg=name)
    attrs = m["attrs"]
    for key in ("scale_omega_n", "param_b_n2", "system"):
        if key in ds.attrs:
            value = _field(attrs, key)
            if isinstance(ds.attrs[key], str):
                assert _text(value) == ds.attrs[key]
            else:
                assert float(np.ravel(value)[0]) == ds.attrs[key]
    assert "geardyn written" not in _text(m["geardyn_output"]) and "geardyn" in _text(m["geardyn_output"])
    return m


def test_simulate_round_trip(tmp_path, locomotive):
    ds = geardyn.simulate(locomotive, omega=1.05, transient=10, periods=3, samples_per_period=8)
    m = assert_round_trip(ds, tmp_path / "run.mat")
    assert m["x"].shape == ds["x"].shape                   # (pair, tau): Python's order, not ncread's
    assert _text(_field(m["units"], "lyapunov")) == "1/tau"


def test_bifurcation_round_trip(tmp_path, locomotive):
    opts = geardyn.SolverOptions(transient_max=32, samples=8, max_period=4)
    ds = geardyn.bifurcation(locomotive, "omega", np.linspace(0.55, 0.65, 3), direction="both", options=opts)
    m = assert_round_trip(ds, tmp_path / "bif.mat")
    assert m["poincare_x"].shape == ds["poincare_x"].shape


def test_complex_and_bool_values_survive(tmp_path):
    ds = xr.Dataset({"event_multipliers": (("event", "mode"), np.array([[1 + 2j, -0.5j]]), {"units": "1"}),
                     "stable": ("point", np.array([True, False, True]), {"units": "1"}),
                     "motion": ("point", np.array(["1-1-0", "chaos", ""], dtype=object))},
                    coords={"point": [0, 1, 2]})
    m = assert_round_trip(ds, tmp_path / "c.mat")
    assert np.iscomplexobj(m["event_multipliers"])


def test_names_that_matlab_refuses_are_mapped(tmp_path):
    ds = xr.Dataset({"2x": ("p", [1.0]), "a-b": ("p", [2.0])}, coords={"p": [0]})
    doc = to_matlab(ds)
    assert doc["names"] == {"v_2x": "2x", "a_b": "a-b"}
    write_mat(ds, tmp_path / "n.mat")
    m = scipy.io.loadmat(tmp_path / "n.mat")
    assert m["v_2x"].ravel()[0] == 1.0 and m["a_b"].ravel()[0] == 2.0


def test_never_replaces_a_foreign_mat_file(tmp_path):
    foreign = tmp_path / "theirs.mat"
    scipy.io.savemat(foreign, {"a": 1.0})
    ds = xr.Dataset({"k": ("p", [1.0])})
    with pytest.raises(GeardynInputError, match="not written by geardyn"):
        write_mat(ds, foreign, overwrite=True)
    ours = tmp_path / "ours.mat"
    write_mat(ds, ours)
    with pytest.raises(GeardynInputError, match="exists"):
        write_mat(ds, ours)
    write_mat(ds, ours, overwrite=True)
    with pytest.raises(GeardynInputError, match=".mat"):
        write_mat(ds, tmp_path / "x.txt")


def test_cli_mat_on_simulate_and_map(tmp_path):
    env = dict(os.environ, COLUMNS="100", NO_COLOR="1")
    run = lambda *a: subprocess.run([sys.executable, "-m", "geardyn", *a], capture_output=True, text=True,
                                    cwd=tmp_path, env=env, timeout=300)
    p = run("simulate", "--omega", "0.8", "--transient", "10", "--periods", "2", "--mat", "run.mat", "-o", "run.nc")
    assert p.returncode == 0, p.stderr
    m = scipy.io.loadmat(tmp_path / "run.mat")
    nc = xr.load_dataset(tmp_path / "run.nc")
    np.testing.assert_array_equal(m["kv"], nc["kv"].values)
    assert float(_field(m["attrs"], "units_um_per_b").ravel()[0]) == 50.0
    p = run("map", "--x-range", "0.5", "0.7", "2", "--y-range", "0.5", "1", "2", "--transient-max", "16",
            "--samples", "4", "--max-period", "2", "-q", "-o", "m.zarr", "--mat", "m.mat")
    assert p.returncode == 0, p.stderr
    m = scipy.io.loadmat(tmp_path / "m.mat")
    store = xr.open_zarr(tmp_path / "m.zarr").load()
    dims = [_text(d) for d in np.asarray(_field(m["dims"], "kv_max")).ravel()]
    assert sorted(dims) == sorted(store["kv_max"].dims)
    want = store["kv_max"].transpose(*dims).values      # the MAT-file's order is the one its dims struct names
    np.testing.assert_array_equal(m["kv_max"].reshape(want.shape), want)
    p = run("simulate", "--mat", "run.mat")       # exists, no --overwrite: refused before the run
    assert p.returncode == 2 and "exists" in p.stderr


@pytest.mark.skipif(shutil.which("octave") is None, reason="GNU Octave is not installed (CI has none)")
def test_matlab_script_runs_in_octave(tmp_path, locomotive):
    """docs/plot_geardyn_mat.m, run by GNU Octave on a simulate, a bifurcation and a map
    MAT-file as the CLI writes them: each gives a PNG with a drawn figure; a file of another
    kind is refused with the script's own error and a non-zero exit."""
    from PIL import Image

    from geardyn.units import unit_attrs

    opts = geardyn.SolverOptions(transient_max=32, samples=8, max_period=4)
    results = {"run": geardyn.simulate(locomotive, omega=1.05, transient=10, periods=3, samples_per_period=16),
               "bif": geardyn.bifurcation(locomotive, "omega", np.linspace(0.55, 0.65, 3), direction="up",
                                          options=opts),
               "map": geardyn.parameter_map(locomotive, options=opts, omega=[0.55, 0.65], b=[0.5, 1.0])}
    for name, ds in results.items():
        ds = ds.copy()
        ds.attrs.update(unit_attrs(locomotive))           # what the CLI's --mat adds
        write_mat(ds, tmp_path / f"{name}.mat")
    write_mat(xr.Dataset({"k": ("p", [1.0])}, coords={"pair": ("p", ["12"])}), tmp_path / "other.mat")
    docs = Path(__file__).resolve().parents[1] / "docs"
    calls = "; ".join(f"plot_geardyn_mat('{n}.mat', '{n}.png')" for n in results)
    script = (f"addpath('{docs}'); graphics_toolkit('gnuplot'); {calls}; "
              "try, plot_geardyn_mat('other.mat', 'other.png'); catch e, disp(e.message); exit(3); end")
    p = subprocess.run(["octave", "--no-gui", "--no-window-system", "--quiet", "--eval", script],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 3, p.stdout + p.stderr
    assert "other.mat holds no simulate, bifurcation or map result" in p.stdout
    for name in results:
        with Image.open(tmp_path / f"{name}.png") as image:
            pixels = np.asarray(image.convert("RGB"))
        assert pixels.shape[0] > 300 and pixels.shape[1] > 400, name
        drawn = (pixels < 200).any(axis=2).mean()          # share of pixels that are not white
        assert 0.01 < drawn < 0.9, (name, drawn)
    assert not (tmp_path / "other.png").exists()
