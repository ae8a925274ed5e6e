"""Row-by-row Zarr storage of parameter maps that survives being killed at any moment.

Layout (Zarr format 2, one group; docs/maps.md):

* every result variable is one array whose first two dimensions are the row
  parameter ``y`` and ``direction``, chunked one row per chunk, so writing a row
  touches only that row's chunk files (each written atomically: temporary file, then
  rename);
* ``row_done`` (y, direction) booleans, one uncompressed chunk per row, is written
  for a row only after all of that row's data: a kill between the writes leaves the
  row marked not done and a resume recomputes it whole;
* coordinates and the settings (system name and a sha256 of its parameters, axes,
  directions, solver configuration, geardyn version) are written once, into a
  temporary directory that is renamed into place, so a store either exists complete
  or not at all;
* motion labels and status are fixed-width unicode (``<U32``), which Zarr format 2
  stores natively.

``open_map(path)`` reads a store as the documented xarray Dataset.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from geardyn.errors import GeardynInputError

FORMAT = 1
KIND = "geardyn-parameter-map"
STRING_WIDTH = 32
STRING_DTYPE = f"<U{STRING_WIDTH}"
ROW_DIMS = 2                  # (y, direction) lead every row variable


@dataclass(frozen=True)
class Variable:
    """One stored array: dims in store order, dtype, fill value of rows not yet written."""

    name: str
    dims: tuple[str, ...]
    dtype: str
    attrs: dict = field(default_factory=dict)

    @property
    def fill(self):
        kind = np.dtype(self.dtype).kind
        if kind == "f":
            return float("nan")
        if kind in "iu":
            return -1
        if kind == "b":
            return False
        return ""


@dataclass
class Layout:
    """What a store holds: sizes, coordinates, per-row variables and constant variables."""

    coords: dict                 # name -> (dims, values, attrs)
    variables: list[Variable]    # per row: dims start with (y, direction)
    constants: dict              # name -> (dims, values, attrs), written at creation
    attrs: dict                  # dataset attributes (JSON-serialisable)
    settings: dict               # what fixes the numbers; compared on resume


def _sizes(layout: Layout) -> dict:
    sizes = {}
    for name, (dims, values, _) in layout.coords.items():
        for d, n in zip(dims, np.shape(values)):
            sizes[d] = n
    return sizes


def _is_local(path) -> bool:
    return isinstance(path, (str, os.PathLike))


def _json_attrs(attrs: dict) -> dict:
    """Attributes as JSON-safe values (numpy scalars to Python, NaN kept as float)."""
    out = {}
    for k, v in attrs.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v
    return out


class MapStore:
    """A parameter-map store on disk (a path) or in memory (path None)."""

    def __init__(self, group, path: Path | None):
        self.group = group
        self.path = path

    # ---------------------------------------------------------------- create / open
    @classmethod
    def create(cls, path, layout: Layout, *, overwrite: bool = False) -> "MapStore":
        import zarr

        if path is None:
            group = zarr.open_group(zarr.storage.MemoryStore(), mode="w", zarr_format=2)
            _fill(group, layout)
            return cls(group, None)
        path = Path(path)
        if path.exists() and not overwrite:
            raise GeardynInputError("output", str(path), "exists; pass --resume to continue it or --overwrite "
                                    "to start again")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.parent / f".{path.name}.creating-{uuid.uuid4().hex[:12]}"
        try:
            group = zarr.open_group(str(tmp), mode="w", zarr_format=2)
            _fill(group, layout)
            zarr.consolidate_metadata(str(tmp), zarr_format=2)
            if path.exists():
                _remove(path)
            os.rename(tmp, path)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        return cls.open(path)

    @classmethod
    def open(cls, path, mode: str = "r+") -> "MapStore":
        import zarr

        path = Path(path)
        if not path.exists():
            raise GeardynInputError("store", str(path), "does not exist")
        try:
            group = zarr.open_group(str(path), mode=mode, zarr_format=2)
            kind = group.attrs.get("store_kind")
        except Exception as exc:  # not a zarr v2 group at all
            raise GeardynInputError("store", str(path), f"is not a geardyn map store ({type(exc).__name__})") from None
        if kind != KIND:
            raise GeardynInputError("store", str(path), "is not a geardyn parameter-map store")
        if group.attrs.get("store_format") != FORMAT:
            raise GeardynInputError("store", str(path), f"has store format {group.attrs.get('store_format')}; "
                                    f"this geardyn reads format {FORMAT}")
        if mode != "r":
            _remove_partials(path)
        return cls(group, path)

    @classmethod
    def create_or_resume(cls, path, layout: Layout, *, resume: bool, overwrite: bool) -> "MapStore":
        if path is not None and resume and Path(path).exists():
            store = cls.open(path)
            store.check_settings(layout.settings, layout.attrs)
            return store
        return cls.create(path, layout, overwrite=overwrite)

    # ---------------------------------------------------------------- settings
    @property
    def settings(self) -> dict:
        return json.loads(self.group.attrs["geardyn_settings"])

    def check_settings(self, settings: dict, attrs: dict | None = None) -> None:
        """Refuse (GeardynInputError) to continue a store made with other settings.

        attrs: the new map's dataset attributes, to name the parameters that differ.
        """
        stored = self.settings
        diffs = []
        for key in sorted(set(stored) | set(settings)):
            a, b = stored.get(key), settings.get(key)
            if a != b:
                diffs.append(f"{key} (store: {_short(a)}, now: {_short(b)})")
        if attrs is not None and stored.get("system_sha256") != settings.get("system_sha256") \
                and stored.get("system") == settings.get("system"):
            old = dict(self.group.attrs)
            names = [k for k in sorted(set(old) | set(attrs)) if k.startswith(("param_", "phys_"))
                     and not k.endswith("_units") and old.get(k) != attrs.get(k)]
            if names:
                diffs.append("system parameters " + ", ".join(
                    f"{k.split('_', 1)[1]} (store: {old.get(k)!r}, now: {attrs.get(k)!r})" for k in names[:6])
                    + (" ..." if len(names) > 6 else ""))
        if diffs:
            raise GeardynInputError("--resume", str(self.path), "the store was made with other settings: "
                                    + "; ".join(diffs) + ". Use another output or --overwrite")

    # ---------------------------------------------------------------- rows
    def done(self) -> np.ndarray:
        """(y, direction) booleans: rows completely written."""
        return np.asarray(self.group["row_done"][...], dtype=bool)

    def row_variables(self) -> list[str]:
        return list(json.loads(self.group.attrs["row_variables"]))

    def write_row(self, iy: int, idir: int, values: dict) -> None:
        """Write one row's arrays, then (last) its row_done flag."""
        names = self.row_variables()
        missing = set(names) - set(values)
        if missing:
            raise ValueError(f"row values lack {sorted(missing)}")
        for name in names:
            arr = self.group[name]
            data = np.asarray(values[name])
            if arr.dtype.kind == "U":
                data = _strings(name, data)
            else:
                data = data.astype(arr.dtype, copy=False)
            arr[iy, idir] = data
        self.group["row_done"][iy, idir] = True

    # ---------------------------------------------------------------- reading
    def to_dataset(self):
        return _dataset(self.group)


# ------------------------------------------------------------------------------ helpers
def _fill(group, layout: Layout) -> None:
    sizes = _sizes(layout)
    for name, (dims, values, attrs) in {**layout.coords, **layout.constants}.items():
        values = np.asarray(values)
        if values.dtype.kind in "OU":
            values = _strings(name, values)
        arr = group.create_array(name, shape=values.shape, chunks=values.shape or (1,), dtype=values.dtype,
                                 fill_value=None, attributes={**_json_attrs(attrs), "_ARRAY_DIMENSIONS": list(dims)})
        arr[...] = values
    row_dims = None
    for var in layout.variables:
        shape = tuple(sizes[d] for d in var.dims)
        row_dims = row_dims or var.dims[:ROW_DIMS]
        if var.dims[:ROW_DIMS] != row_dims:
            raise ValueError(f"{var.name}: row variables must start with {row_dims}")
        group.create_array(var.name, shape=shape, chunks=(1, 1) + shape[ROW_DIMS:], dtype=var.dtype,
                           fill_value=var.fill,
                           attributes={**_json_attrs(var.attrs), "_ARRAY_DIMENSIONS": list(var.dims)})
    ny, nd = (sizes[d] for d in row_dims)
    group.create_array("row_done", shape=(ny, nd), chunks=(1, 1), dtype=bool, fill_value=False, compressors=None,
                       attributes={"long_name": "row completely written (written after the row's data)",
                                   "_ARRAY_DIMENSIONS": list(row_dims)})
    attrs = _json_attrs(layout.attrs)
    attrs.update(store_kind=KIND, store_format=FORMAT, row_variables=json.dumps([v.name for v in layout.variables]),
                 coordinate_names=json.dumps(list(layout.coords)),
                 geardyn_settings=json.dumps(layout.settings, sort_keys=True))
    group.attrs.update(attrs)


def _strings(name: str, data: np.ndarray) -> np.ndarray:
    flat = [str(s) for s in np.asarray(data, dtype=object).ravel()]
    if any(len(s) > STRING_WIDTH for s in flat):
        long = max(flat, key=len)
        raise GeardynInputError(name, long, f"labels longer than {STRING_WIDTH} characters cannot be stored")
    return np.array(flat, dtype=STRING_DTYPE).reshape(np.shape(data))


def _short(value, limit: int = 80) -> str:
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink()


def _remove_partials(path: Path) -> None:
    """Temporary chunk files of writes cut short by a kill (zarr writes *.partial then renames)."""
    for p in path.rglob("*.partial"):
        p.unlink(missing_ok=True)


def _dataset(group):
    import xarray as xr

    attrs = dict(group.attrs)
    row_vars = json.loads(attrs.pop("row_variables"))
    for key in ("store_kind", "store_format"):
        attrs.pop(key, None)
    variables, coords = {}, {}
    coord_names = set(json.loads(attrs.pop("coordinate_names", "[]")))
    for name in list(group.array_keys()):
        arr = group[name]
        a = dict(arr.attrs)
        dims = tuple(a.pop("_ARRAY_DIMENSIONS"))
        values = arr[...]
        if name in coord_names:
            coords[name] = (dims, values, a)
        else:
            variables[name] = (dims, values, a)
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    ordered = [v for v in row_vars if v in ds] + [v for v in ds.data_vars if v not in row_vars]
    ds = ds[ordered]
    ydim, ddim = ds["row_done"].dims
    done = ds["row_done"]
    ds["status"] = ds["status"].where(done, "pending")
    from geardyn.analysis.hysteresis import add_coexistence   # the schema's intervals and mask

    return add_coexistence(ds.transpose(ddim, ...))


def open_map(path):
    """A parameter-map store (directory written by parameter_map / geardyn map) as an xarray Dataset.

    Dims: direction (always, length 1 or 2), the y parameter, the x parameter, pair,
    sample, state, interval (see geardyn.schema). Rows not yet
    computed have row_done False, status "pending" and fill values (NaN, -1, "").
    """
    return MapStore.open(path, mode="r").to_dataset()


def export_netcdf(ds, path) -> None:
    """Write a map Dataset (or the store at `ds` if it is a path) to a NetCDF file."""
    from geardyn.analysis.simulate import write_dataset

    if _is_local(ds):
        ds = open_map(ds)
    if Path(path).suffix != ".nc":
        raise GeardynInputError("netcdf", str(path), "must end in .nc")
    write_dataset(ds, path)     # booleans become int8 with dtype="bool", read back as booleans


def compare_stores(a, b) -> list[str]:
    """Differences between two map stores, array by array (NaN equals NaN), then attributes.

    [] means identical: same arrays with the same dtype, shape, attributes and values.
    """
    import zarr

    ga = zarr.open_group(str(a), mode="r", zarr_format=2)
    gb = zarr.open_group(str(b), mode="r", zarr_format=2)
    diffs = []
    names_a, names_b = set(ga.array_keys()), set(gb.array_keys())
    for name in sorted(names_a ^ names_b):
        diffs.append(f"{name}: only in {'first' if name in names_a else 'second'}")
    for name in sorted(names_a & names_b):
        x, y = ga[name], gb[name]
        if x.dtype != y.dtype or x.shape != y.shape:
            diffs.append(f"{name}: {x.dtype}{x.shape} vs {y.dtype}{y.shape}")
            continue
        if _canonical(dict(x.attrs)) != _canonical(dict(y.attrs)):
            diffs.append(f"{name}: attributes differ")
        u, v = x[...], y[...]
        equal = np.array_equal(u, v, equal_nan=True) if u.dtype.kind in "fc" else np.array_equal(u, v)
        if not equal:
            diffs.append(f"{name}: values differ")
    attrs_a, attrs_b = dict(ga.attrs), dict(gb.attrs)
    for key in sorted(set(attrs_a) | set(attrs_b)):
        if _canonical(attrs_a.get(key)) != _canonical(attrs_b.get(key)):
            diffs.append(f"attribute {key} differs")
    return diffs


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)
