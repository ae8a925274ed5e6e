"""The map store: written row by row, flag last, atomic creation, refusals, reading."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
import zarr

import geardyn
from geardyn.analysis.attractor import SolverConfig
from geardyn.errors import GeardynInputError
from geardyn.sweeps.parameter_map import map_layout, parameter_map, parse_axes
from geardyn.sweeps.parameter_map import export_netcdf, open_map
from geardyn.sweeps.store import STRING_WIDTH, MapStore, compare_stores

CFG = SolverConfig(transient_max=32, transient_min=16, chunk=16, max_period=8, record_min=8, samples=16)
AXES = dict(omega=np.linspace(0.1, 3.1, 3), b=np.linspace(0.0, 1.0, 3))


@pytest.fixture(scope="module")
def system():
    return geardyn.load("locomotive")


@pytest.fixture(scope="module")
def full(system, tmp_path_factory):
    path = tmp_path_factory.mktemp("full") / "full.zarr"
    parameter_map(system, config=CFG, store=path, **AXES)
    return path


def _layout(system, direction="up"):
    s, x, xs, y, ys = parse_axes(system, dict(AXES))
    dirs = ("up", "down") if direction == "both" else (direction,)
    layout, _ = map_layout(s, x, xs, y, ys, dirs, direction, CFG, "reduced")
    return layout


def test_layout_on_disk(full):
    g = zarr.open_group(str(full), mode="r", zarr_format=2)
    assert g["kv_max"].shape == (3, 1, 3, 3) and g["kv_max"].chunks == (1, 1, 3, 3)
    assert g["poincare_x"].chunks == (1, 1, 3, 3, 16)
    assert g["row_done"].chunks == (1, 1) and g["row_done"].dtype == bool
    assert g["motion"].dtype == np.dtype(f"<U{STRING_WIDTH}")
    assert g["kv_max"].attrs["_ARRAY_DIMENSIONS"] == ["b", "direction", "omega", "pair"]
    settings = json.loads(g.attrs["geardyn_settings"])
    for key in ("system", "system_sha256", "x_values", "y_values", "direction", "geardyn_version",
                "solver_transient_max"):
        assert key in settings
    assert settings["system"] == "locomotive" and settings["solver_transient_max"] == 32
    # plain xarray reads it too
    raw = xr.open_zarr(full, mask_and_scale=False)
    np.testing.assert_array_equal(raw["kv_max"].values[:, 0], open_map(full)["kv_max"].sel(direction="up").values)


def test_row_without_flag_is_recomputed(system, full, tmp_path):
    """A kill between a row's data and its flag: the row counts as not done."""
    path = tmp_path / "partial.zarr"
    store = MapStore.create(path, _layout(system))
    ref = zarr.open_group(str(full), mode="r", zarr_format=2)
    rows = {name: ref[name][1, 0] for name in store.row_variables()}
    store.write_row(0, 0, {name: ref[name][0, 0] for name in store.row_variables()})   # complete row
    for name, values in rows.items():                                                  # data, no flag
        store.group[name][1, 0] = values
    garbage = {name: np.zeros_like(ref[name][2, 0]) for name in store.row_variables()}
    for name in ("kv_max", "motion"):                                                  # half a row
        store.group[name][2, 0] = garbage[name]
    (path / "kv_max" / "2.0.0.0.deadbeef.partial").write_bytes(b"\x00" * 7)            # cut-short write
    np.testing.assert_array_equal(MapStore.open(path).done()[:, 0], [True, False, False])
    ds = open_map(path).sel(direction="up")        # schema: direction is always a dimension
    assert list(ds["status"].values[1]) == ["pending"] * 3
    assert ds["row_done"].values.tolist() == [True, False, False]
    parameter_map(system, config=CFG, store=path, resume=True, **AXES)
    assert not list(path.rglob("*.partial"))
    assert compare_stores(full, path) == []


def test_rows_are_written_as_zarr_writes_them(system, full, tmp_path):
    """write_row writes each chunk file itself (RowChunks): the same bytes under the same
    names as zarr's own writes of the same values, for every row variable, the checksum
    and the flag, and zarr and the store's reader read them back."""
    ref = zarr.open_group(str(full), mode="r", zarr_format=2)
    mine, theirs = MapStore.create(tmp_path / "mine.zarr", _layout(system)), MapStore.create(tmp_path / "zarr.zarr",
                                                                                               _layout(system))
    names = mine.row_variables()
    for iy in range(3):
        row = {name: ref[name][iy, 0] for name in names}
        mine.write_row(iy, 0, row)
        for name in names + ["row_sha256", "row_done"]:
            theirs._array(name)[iy, 0] = ref[name][iy, 0]
    compared = 0
    for name in names + ["row_sha256", "row_done"]:
        for iy in range(3):
            a, b = (tmp_path / f"{which}.zarr" / name / (f"{iy}.0" + ".0" * (ref[name].ndim - 2))
                    for which in ("mine", "zarr"))
            assert a.read_bytes() == b.read_bytes(), (name, iy)
            compared += 1
    assert compared == 3 * (len(names) + 2) and len(names) >= 10
    assert not list((tmp_path / "mine.zarr").rglob("*.partial"))
    assert compare_stores(full, tmp_path / "mine.zarr") == []
    assert MapStore.open(tmp_path / "mine.zarr").verify().ok


def test_rows_are_read_as_zarr_reads_them(system, full, tmp_path):
    """The store's reader decodes the chunk files itself (RowChunks): every row variable and
    the flags of a finished store and of one with rows never written (fill values), whole
    and by int, negative and stepped selections (zarr takes no negative step), equal zarr's reads bit for bit."""
    from geardyn.sweeps.store import RowChunks

    ref = zarr.open_group(str(full), mode="r", zarr_format=2)
    partial = MapStore.create(tmp_path / "partial.zarr", _layout(system))
    partial.write_row(1, 0, {name: ref[name][1, 0] for name in partial.row_variables()})
    selections = [(slice(None), slice(None)), (1, 0), (-1, slice(None)), (slice(0, None, 2), 0), (slice(1, 3), -1)]
    checked = 0
    for path in (full, tmp_path / "partial.zarr"):
        group = zarr.open_group(str(path), mode="r", zarr_format=2)
        for name in MapStore.open(path).row_variables() + ["row_done"]:
            chunks = RowChunks(group[name], path / name)
            for rows, directions in selections:
                expected, got = np.asarray(group[name][rows, directions]), chunks.read_rows(rows, directions)
                assert got.dtype == expected.dtype and got.shape == expected.shape, (name, rows, directions)
                assert np.array_equal(got, expected, equal_nan=got.dtype.kind == "f"), (name, rows, directions)
                checked += 1
    assert checked == 2 * len(selections) * (len(partial.row_variables()) + 1)
    assert list(np.asarray(open_map(tmp_path / "partial.zarr")["status"].values[0, :, 0])) == \
        ["pending", str(ref["status"][1, 0, 0]), "pending"]


def test_creation_is_atomic(system, tmp_path):
    path = tmp_path / "new.zarr"
    leftover = tmp_path / ".new.zarr.creating-0123456789ab"     # a creation killed before its rename
    leftover.mkdir()
    store = MapStore.create_or_resume(path, _layout(system), resume=True, overwrite=False)
    assert path.exists() and not store.done().any()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".new.zarr.creating") and p != leftover]


def test_exists_without_resume_is_refused(system, full):
    with pytest.raises(GeardynInputError, match="--resume"):
        parameter_map(system, config=CFG, store=full, **AXES)


def test_overwrite_replaces(system, full, tmp_path):
    path = tmp_path / "o.zarr"
    parameter_map(system, config=CFG, store=path, omega=[0.5, 1.0], b=[0.5])
    parameter_map(system, config=CFG, store=path, overwrite=True, **AXES)
    assert compare_stores(full, path) == []


def test_refusals_name_the_difference(system, full):
    store = MapStore.open(full)
    other = _layout(geardyn.load("single-pair"))
    with pytest.raises(GeardynInputError) as err:
        store.check_settings(other.settings, other.attrs)
    assert "system (store: locomotive, now: single-pair)" in str(err.value)
    changed = _layout(system.with_params(xi_n2=0.05))
    with pytest.raises(GeardynInputError) as err:
        store.check_settings(changed.settings, changed.attrs)
    assert "xi_n2" in str(err.value) and "system_sha256" in str(err.value)
    settings = dict(store.settings, geardyn_version="0.0.1")
    with pytest.raises(GeardynInputError, match="geardyn_version"):
        store.check_settings(settings)
    store.check_settings(_layout(system).settings)        # same settings: accepted


def test_not_a_store(tmp_path):
    plain = tmp_path / "plain.zarr"
    zarr.open_group(str(plain), mode="w", zarr_format=2)
    with pytest.raises(GeardynInputError, match="not a geardyn"):
        open_map(plain)
    with pytest.raises(GeardynInputError, match="does not exist"):
        open_map(tmp_path / "missing.zarr")


def test_long_labels_are_refused(system, tmp_path):
    store = MapStore.create(None, _layout(system))
    values = {name: store.group[name][0, 0] for name in store.row_variables()}
    values["motion"] = np.full(values["motion"].shape, "x" * (STRING_WIDTH + 1))
    with pytest.raises(GeardynInputError, match="longer than"):
        store.write_row(0, 0, values)
    assert not store.done().any()


def test_netcdf_round_trip(full, tmp_path):
    nc = tmp_path / "map.nc"
    export_netcdf(full, nc)
    back = xr.open_dataset(nc)
    ds = open_map(full)
    for name in ds.data_vars:
        a, b = ds[name].values, back[name].values
        if a.dtype.kind in "fc":
            np.testing.assert_array_equal(a, b)
        else:
            np.testing.assert_array_equal(a.astype(str), b.astype(str))
    assert back.attrs["x_parameter"] == "omega"
    back.close()
    with pytest.raises(GeardynInputError, match=".nc"):
        export_netcdf(full, tmp_path / "map.zarr")


def test_the_store_loads_and_the_reader_adds_the_coexistence(full):
    """Layering (issue 9): the store holds no coexistence and computes none on read
    (load_map); the reader open_map adds the schema's intervals and mask from the
    analysis, the same as add_coexistence on the stored arrays; the old import path works."""
    from geardyn.analysis.hysteresis import add_coexistence
    from geardyn.sweeps import store
    from geardyn.sweeps.store import load_map

    raw = load_map(full)
    assert "coexist" not in raw and "coexistence_start" not in raw
    ds = open_map(full)
    assert "coexist" in ds and ds.sizes["interval"] == 0 and not ds["coexist"].any()   # one direction
    xr.testing.assert_identical(ds, add_coexistence(raw))
    assert store.open_map is open_map and store.export_netcdf is export_netcdf
