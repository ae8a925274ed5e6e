"""Every file geardyn writes goes through here: checked first, written atomically.

Rules (docs/cli.md, "Output files"):

* an output path is checked before any computation (:func:`check_output`): the suffix
  fits, the target is not a directory (or, for a Zarr folder, not a file), the first
  existing folder above it is a folder and writable;
* an existing target is replaced only when asked (``overwrite``) and only if geardyn
  wrote it: datasets carry the attribute ``geardyn_output`` (MAT-files a variable of that name), map stores their
  ``store_kind``, figures geardyn as the creator in their metadata, JSON files the key
  ``geardyn_output``. A file geardyn did not write is never replaced or deleted;
* writes are atomic: the data goes to a temporary name in the target's folder, which
  is renamed onto the target only once complete, so a kill leaves the old file or the
  new one, never half of one.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from pathlib import Path

from geardyn.errors import GeardynInputError

#: dataset / JSON attribute that marks a file as written by geardyn
MARKER = "geardyn_output"

#: suffixes allowed for each kind of output
SUFFIXES = {
    "dataset": (".nc", ".zarr"),
    "netcdf": (".nc",),
    "store": (".zarr",),
    "figure": (".png", ".svg", ".pdf"),
    "json": (".json",),
    "matlab": (".mat",),
    "html": (".html",),
    "folder": None,
}
FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
#: the creator written into a figure's metadata (PNG Software, SVG/PDF Creator)
FIGURE_CREATOR = {"png": "geardyn/matplotlib", "svg": "geardyn (matplotlib)", "pdf": "geardyn (matplotlib)"}
FIGURE_TAGS = tuple({v.encode() for v in FIGURE_CREATOR.values()})
_DIRECTORY_KINDS = {".zarr"}


def _as_path(path, field: str) -> Path:
    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)):
        raise GeardynInputError(field, path, "must be a file path (str or os.PathLike)")
    text = os.fspath(path)
    if isinstance(text, bytes) or not text or "\x00" in text:
        raise GeardynInputError(field, path, "must be a non-empty file path")
    return Path(text)


def _is_directory_output(path: Path, kind: str) -> bool:
    return kind == "folder" or path.suffix.lower() in _DIRECTORY_KINDS


def existing_ancestor(path: Path) -> Path:
    """The nearest existing path above `path` (its parent, or further up)."""
    here = path.absolute().parent
    while not os.path.lexists(here):
        here = here.parent
    return here


def _writable_folder(folder: Path) -> str | None:
    """None if a file can be created in `folder`, else why not (a real probe: root ignores modes)."""
    if not folder.is_dir():
        return f"{folder} is a file, not a folder"
    try:
        fd, probe = tempfile.mkstemp(prefix=".geardyn-probe-", dir=folder)
    except OSError as exc:
        return f"folder {folder} is not writable ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(probe)
    return None


def is_geardyn_output(path) -> bool:
    """True if the file or folder at `path` was written by geardyn (see the module notes)."""
    p = Path(path)
    try:
        if p.is_dir():
            if p.suffix.lower() == ".zarr":
                for meta in (".zattrs", "zarr.json"):
                    f = p / meta
                    try:
                        attrs = json.loads(f.read_text() or "{}") if f.is_file() else {}
                    except ValueError:      # damaged group attributes: look at the bookkeeping below
                        attrs = {}
                    attrs = attrs.get("attributes", attrs) if meta == "zarr.json" else attrs
                    if MARKER in attrs or attrs.get("store_kind") == "geardyn-parameter-map":
                        return True
                # a map store whose group attributes are damaged still has its row_done array
                done = p / "row_done" / ".zattrs"
                return done.is_file() and "row completely written" in done.read_text()
            claims = p / "claims.json"          # a `geardyn reproduce` folder
            if claims.is_file():
                doc = json.loads(claims.read_text())
                return isinstance(doc, dict) and (MARKER in doc or "version" in doc.get("meta", {}))
            return False
        if not p.is_file():
            return False
        suffix = p.suffix.lower()
        if suffix == ".nc":
            import netCDF4

            with netCDF4.Dataset(str(p), "r") as nc:
                return MARKER in nc.ncattrs()
        if suffix in FIGURE_FORMATS:
            data = p.read_bytes()
            return any(tag in data for tag in FIGURE_TAGS)
        if suffix == ".html":
            return b"<!-- geardyn_output" in p.read_bytes()[:4096]
        if suffix == ".mat":
            from geardyn.matlab import is_geardyn_mat

            return is_geardyn_mat(p)
        if suffix == ".json":
            doc = json.loads(p.read_text())
            return isinstance(doc, dict) and MARKER in doc
    except Exception:   # unreadable, not the format its name says: not ours
        return False
    return False


def check_output(path, field: str, kind: str = "dataset", *, overwrite: bool = False,
                 replace_hint: str = "pass --overwrite to replace it") -> Path:
    """Check an output path before any computation; returns it as a Path.

    kind: "dataset" (.nc or .zarr), "netcdf", "store", "figure", "json" or "folder".
    Refuses (GeardynInputError naming `field`) a wrong suffix, a directory where a file
    goes (or a file where a folder goes), a path under a file, an unwritable folder, an
    existing file geardyn did not write, and an existing geardyn output unless
    `overwrite`. Creates nothing.
    """
    p = _as_path(path, field)
    allowed = SUFFIXES[kind]
    if allowed is not None and p.suffix.lower() not in allowed:
        raise GeardynInputError(field, str(path), "file suffix must be " + " or ".join(allowed))
    directory = _is_directory_output(p, kind)
    if os.path.lexists(p):
        if p.is_dir() and not directory:
            raise GeardynInputError(field, str(path), "is a directory; give a file name")
        if directory and not p.is_dir():
            raise GeardynInputError(field, str(path), "is a file; a folder goes here")
        if kind == "folder" and not any(p.iterdir()):
            pass                                   # an empty folder: nothing to lose
        elif not is_geardyn_output(p):
            raise GeardynInputError(field, str(path), "exists and was not written by geardyn; geardyn never "
                                    "replaces what it did not write: choose another name")
        elif not overwrite:
            raise GeardynInputError(field, str(path), f"exists; {replace_hint}")
        reason = _writable_folder(p if kind == "folder" else p.absolute().parent)
    else:
        reason = _writable_folder(existing_ancestor(p))
    if reason:
        raise GeardynInputError(field, str(path), reason)
    return p


def temporary_sibling(path: Path, tag: str = "tmp") -> Path:
    """A hidden name in the same folder (so the final rename stays on one filesystem)."""
    return path.parent / f".{path.name}.{tag}-{uuid.uuid4().hex[:12]}{path.suffix}"


def replace_atomically(tmp: Path, target: Path) -> None:
    """Move the finished `tmp` onto `target` (a file: one rename; a folder: swap, then drop the old)."""
    if tmp.is_dir() and os.path.lexists(target):
        old = temporary_sibling(target, "old")
        os.rename(target, old)
        os.rename(tmp, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, target)


def _discard(tmp: Path) -> None:
    if tmp.is_dir():
        shutil.rmtree(tmp, ignore_errors=True)
    elif os.path.lexists(tmp):
        tmp.unlink()


def _check_replace(p: Path, field: str, overwrite: bool) -> None:
    if os.path.lexists(p):
        if not is_geardyn_output(p):
            raise GeardynInputError(field, str(p), "exists and was not written by geardyn; geardyn never "
                                    "replaces what it did not write: choose another name")
        if not overwrite:
            raise GeardynInputError(field, str(p), "exists; pass overwrite=True to replace it")


def write_dataset(ds, path, *, overwrite: bool = False, field: str = "output") -> Path:
    """Write a Dataset to NetCDF (.nc) or Zarr (.zarr, format 2), atomically.

    Object (string) variables are stored as fixed-width strings; the attribute
    ``geardyn_output`` marks the file as geardyn's. An existing file is replaced only
    with overwrite=True and only if geardyn wrote it.
    """
    p = check_output(path, field, "dataset", overwrite=True)
    _check_replace(p, field, overwrite)
    from geardyn import __version__

    out = ds.copy()
    for name, var in out.variables.items():
        if var.dtype == object:
            out[name] = var.astype(str)
    out.attrs[MARKER] = f"{out.attrs.get('kind', 'dataset')} written by geardyn {__version__}"
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(p)
    try:
        if p.suffix.lower() == ".nc":
            out.to_netcdf(tmp, engine="netcdf4")
        else:
            # Zarr format 2 stores fixed-width strings natively (format 3 has no spec for them yet)
            out.to_zarr(tmp, mode="w-", zarr_format=2, consolidated=True)
        replace_atomically(tmp, p)
    finally:
        _discard(tmp)
    return p


def read_dataset(path, *, field: str = "path"):
    """Read a dataset file (NetCDF ``.nc`` or Zarr ``.zarr``) into memory.

    Parameters
    ----------
    path : str or Path
        The file (``.nc``) or folder (``.zarr``).
    field : str
        Name of the argument in the error message (``"--branches"``, ...).

    Returns
    -------
    xarray.Dataset
        Loaded (the file is closed).

    Raises
    ------
    GeardynInputError
        When the path does not exist or cannot be read as a dataset (one line, no
        traceback).

    Examples
    --------
    >>> read_dataset("missing.nc", field="--branches")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: --branches = 'missing.nc': does not exist
    """
    import xarray as xr

    p = _as_path(path, field)
    if not p.exists():
        raise GeardynInputError(field, str(path), "does not exist")
    try:
        if p.suffix.lower() == ".zarr":
            return xr.open_zarr(str(p)).load()
        return xr.load_dataset(p)
    except Exception as exc:  # not a dataset file at all
        raise GeardynInputError(field, str(path), f"cannot be read as a dataset ({type(exc).__name__})") from None


def save_figure(fig, path, *, overwrite: bool = True, field: str = "path", **savefig_kwargs) -> Path:
    """fig.savefig to `path` atomically, its metadata naming geardyn as the creator.

    overwrite: replace an existing figure geardyn wrote (never someone else's file).
    """
    p = check_output(path, field, "figure", overwrite=True)
    _check_replace(p, field, overwrite)
    fmt = FIGURE_FORMATS[p.suffix.lower()]
    metadata = dict(savefig_kwargs.pop("metadata", None) or {})
    metadata["Software" if fmt == "png" else "Creator"] = FIGURE_CREATOR[fmt]
    savefig_kwargs["format"] = fmt
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(p)
    try:
        fig.savefig(tmp, metadata=metadata, **savefig_kwargs)
        replace_atomically(tmp, p)
    finally:
        _discard(tmp)
    return p


def write_json(doc: dict, path, *, overwrite: bool = False, field: str = "path") -> Path:
    """A JSON document (with the ``geardyn_output`` key added), written atomically."""
    p = check_output(path, field, "json", overwrite=True)
    _check_replace(p, field, overwrite)
    from geardyn import __version__

    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(p)
    try:
        tmp.write_text(json.dumps({MARKER: f"geardyn {__version__}", **doc}, indent=2, default=float))
        replace_atomically(tmp, p)
    finally:
        _discard(tmp)
    return p


def write_text(text: str, path) -> Path:
    """A text file written atomically (inside a folder geardyn owns, e.g. a report)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(p)
    try:
        tmp.write_text(text)
        replace_atomically(tmp, p)
    finally:
        _discard(tmp)
    return p


# ----------------------------------------------------------------------------- census stores
#: ``store_kind`` of a census store (``attractors`` / ``basins`` / ``basin_fractions``, ``store=``)
CENSUS_STORE_KIND = "basin-census"
#: what a census store keeps per start state: dims after the row dims (parameter value,
#: task, slot) and dtype ("str": fixed-width strings of the map store)
CENSUS_MEMBER_FIELDS = {
    "status": ((), "str"), "failed": ((), "bool"), "irregular": ((), "bool"), "motion": (("pair",), "str"),
    "motion_nti": (("pair",), "str"), "motion_kind": (("pair",), "str"), "period": (("pair",), "int64"),
    "impacts_drive": (("pair",), "int64"), "impacts_back": (("pair",), "int64"), "impact_state": (("pair",), "int64"),
    "kv_max": (("pair",), "float64"), "lyapunov": ((), "float64"), "poincare_x": (("pair", "sample"), "float64"),
    "poincare_v": (("pair", "sample"), "float64"), "transient_periods": ((), "int64"),
    "final_state": (("state",), "float64"),
}


def census_layout(parameter: str, values, n_batches: int, batch: int, pairs, states, samples: int,
                  settings: dict, form: str = "reduced"):
    """The on-disk layout of a census store: rows (parameter value, task), ``batch`` slots each.

    Parameters
    ----------
    parameter : str
        Name of the swept parameter (``"omega"`` for one census).
    values : array of float
        Its values (the first row dimension).
    n_batches, batch : int
        Tasks per value (the second row dimension) and start states per task.
    pairs, states : sequence of str
        Mesh labels and state labels of the compiled form.
    samples : int
        sigma_n points kept per start state.
    settings : dict
        What the store was made with (compared on resume).
    form : str
        The form of the states (for the ``state`` coordinate's description).

    Returns
    -------
    geardyn.sweeps.store.Layout
        Coordinates, one variable per :data:`CENSUS_MEMBER_FIELDS` entry, attributes.

    Raises
    ------
    GeardynInputError
        Never for valid arguments (a layout is only a description).

    Examples
    --------
    >>> lay = census_layout("omega", [0.5], 1, 64, ["12"], ["x12", "dx12/dtau"], 8, {})
    >>> [v.name for v in lay.variables][:3], lay.variables[0].dims
    (['status', 'failed', 'irregular'], ('omega', 'batch', 'slot'))
    """
    import numpy as np

    from geardyn.sweeps.store import STRING_DTYPE, Layout, Variable

    coords = {
        parameter: ((parameter,), np.asarray(values, dtype=float), {"long_name": parameter, "units": "1"}),
        "batch": (("batch",), np.arange(n_batches), {"long_name": "task of start states"}),
        "slot": (("slot",), np.arange(batch), {"long_name": "start state within the task"}),
        "pair": (("pair",), list(pairs), {"long_name": "gear mesh"}),
        "sample": (("sample",), np.arange(samples), {"long_name": "sigma_n point index"}),
        "state": (("state",), list(states), {"long_name": f"state vector of the {form} form"}),
    }
    variables = [Variable(name, (parameter, "batch", "slot") + dims, STRING_DTYPE if dtype == "str" else dtype, {})
                 for name, (dims, dtype) in CENSUS_MEMBER_FIELDS.items()]
    return Layout(coords=coords, variables=variables, constants={},
                  attrs={"kind": CENSUS_STORE_KIND, "parameter": parameter}, settings=settings)


class CensusStore:
    """A census store on disk: per-task member results in a map store (rows = (parameter
    value, task)), and the finished census as the group ``census``.

    Parameters
    ----------
    path : str or Path
        The ``.zarr`` folder.
    layout : geardyn.sweeps.store.Layout
        From :func:`census_layout`.
    resume, overwrite : bool
        Continue an existing store (its settings must match), or replace one geardyn wrote.

    Raises
    ------
    GeardynInputError
        When the store exists and neither is given, or its settings differ (resume).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> lay = census_layout("omega", [0.5], 1, 2, ["12"], ["x12", "dx12/dtau"], 1, {"store_kind": CENSUS_STORE_KIND})
    >>> store = CensusStore(folder / "c.zarr", lay, resume=False, overwrite=False)
    >>> store.done().tolist()
    [[False]]
    """

    def __init__(self, path, layout, resume: bool, overwrite: bool):
        from geardyn.sweeps.store import MapStore

        if path is not None and Path(path).exists() and not resume and not overwrite:
            raise GeardynInputError("store", str(path), "exists; pass resume=True (--resume) to continue it or "
                                    "overwrite=True (--overwrite) to start again")
        # resume: settings compared (a map store or another census is refused), damaged rows repaired
        self.ms = MapStore.create_or_resume(path, layout, resume=resume, overwrite=overwrite)
        self.path = path
        self.batch = int(layout.coords["slot"][1].size)

    def done(self):
        """Boolean array over (parameter value, task): which tasks are stored."""
        return self.ms.done()

    def write(self, index, record: dict) -> None:
        """Store one task's member results (arrays over its start states) at (value, task)."""
        import numpy as np

        iv, ib = index
        B = len(record["status"])
        values = {}
        for name in CENSUS_MEMBER_FIELDS:
            arr = np.asarray(record[name])
            if B < self.batch:                  # last task: pad to the row width
                fill = "" if arr.dtype.kind in "OU" else (-1 if arr.dtype.kind in "iu" else np.nan)
                pad = np.full((self.batch - B,) + arr.shape[1:], fill,
                              dtype=object if arr.dtype.kind in "OU" else arr.dtype)
                arr = np.concatenate([arr.astype(pad.dtype), pad], axis=0)
            values[name] = arr
        self.ms.write_row(iv, ib, values)

    def read(self, index, size: int) -> dict:
        """The member results of the stored task at (value, task): its first `size` slots."""
        iv, ib = index
        out = {}
        for name in CENSUS_MEMBER_FIELDS:
            arr = self.ms.group[name][iv, ib][:size]
            out[name] = arr.astype(object) if arr.dtype.kind == "U" else arr
        return out

    def write_result(self, ds) -> None:
        """Store the finished census (its strings as fixed-width text) as the group ``census``."""
        if self.path is None:
            return
        out = ds.copy()
        for name, var in out.variables.items():
            if var.dtype == object:
                out[name] = var.astype(str)
        out.to_zarr(str(self.path), group="census", mode="w", zarr_format=2, consolidated=False)


def open_census(path):
    """The finished census (attractors / basins / basin_fractions) of a Zarr store written with `store=`.

    Parameters
    ----------
    path : str or Path
        The store folder.

    Returns
    -------
    xarray.Dataset
        The census, as the verb returned it (loaded into memory).

    Raises
    ------
    GeardynInputError
        When the folder does not exist or holds no finished census.

    Examples
    --------
    >>> open_census("missing.zarr")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: store = 'missing.zarr': does not exist
    """
    import xarray as xr

    p = Path(path)
    if not p.exists():
        raise GeardynInputError("store", str(path), "does not exist")
    try:
        return xr.open_zarr(str(p), group="census", zarr_format=2, consolidated=False).load()
    except (OSError, KeyError, ValueError, FileNotFoundError):
        raise GeardynInputError("store", str(path), "holds no finished census (run again with resume=True)") from None
