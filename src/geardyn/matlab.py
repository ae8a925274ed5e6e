"""MATLAB .mat export of result Datasets (``--mat FILE.mat``; docs/matlab.md).

A Dataset becomes one MAT-file (format 5, read by MATLAB's ``load``) whose variables are
the Dataset's data variables and coordinates under their own names (``x``, ``kv``,
``poincare_x``, ``omega``, ``pair``, ...), plus four structs:

- ``units``: variable name -> units string (``''`` when the variable has none);
- ``dims``: variable name -> its dimension names, in the stored order;
- ``attrs``: the Dataset's attributes (parameters, scaling, run settings);
- ``names``: MATLAB name -> Dataset name, for any name that had to be changed to be a
  valid MATLAB identifier (none of geardyn's own do).

Arrays keep the Dataset's dimension order (``x(pair, tau)`` is ``n_pair x n_tau`` in
MATLAB; NetCDF read with ``ncread`` is the reverse). Strings become cell arrays of char
(``motion{1}``), booleans logical arrays, complex stays complex. The scalar
``geardyn_output`` names the writer, so geardyn replaces only its own .mat files.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

#: struct names written beside the variables
META = ("units", "dims", "attrs", "names", "geardyn_output")
_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


def matlab_name(name: str, taken: set[str]) -> str:
    """A valid MATLAB identifier (letter first, letters/digits/_, <= 63 characters) for `name`.

    Parameters
    ----------
    name : str
        A Dataset variable or attribute name.
    taken : set of str
        Names already used (the result avoids them).

    Returns
    -------
    str
        `name` itself when it is valid and free, else a cleaned, unique variant.

    Examples
    --------
    >>> matlab_name("kv_max", set())
    'kv_max'
    >>> matlab_name("2nd-harmonic", set())
    'v_2nd_harmonic'
    """
    name = str(name)
    if _IDENT.match(name) and name not in taken:
        return name
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not clean or not clean[0].isalpha():
        clean = "v_" + clean
    clean = clean[:63]
    candidate, k = clean, 1
    while candidate in taken:
        suffix = f"_{k}"
        candidate, k = clean[:63 - len(suffix)] + suffix, k + 1
    return candidate


def _value(values: np.ndarray):
    """A numpy array as savemat should write it (strings as cell arrays)."""
    values = np.asarray(values)
    if values.dtype.kind in "OUS":
        cells = np.empty(values.shape, dtype=object)
        for idx in np.ndindex(values.shape):
            item = values[idx]
            cells[idx] = item.decode() if isinstance(item, bytes) else ("" if item is None else str(item))
        return cells
    if values.dtype.kind == "M":
        return values.astype("datetime64[ns]").astype(np.int64)
    if values.dtype.kind == "m":
        return values.astype("timedelta64[ns]").astype(np.int64)
    return values


def _attr(value):
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (list, tuple)):
        return np.asarray(value, dtype=object if any(isinstance(v, str) for v in value) else None)
    return value


def to_matlab(ds) -> dict:
    """The dictionary ``scipy.io.savemat`` writes for a Dataset (see the module notes).

    Parameters
    ----------
    ds : xarray.Dataset
        A geardyn result (simulate, bifurcation, continue, map, ...).

    Returns
    -------
    dict
        MATLAB name -> value: every data variable and coordinate, and the ``units``,
        ``dims``, ``attrs`` and ``names`` structs (dicts).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> ds = xr.Dataset({"kv_max": ("omega", np.ones(3), {"units": "1"})}, coords={"omega": [0.5, 1.0, 1.5]})
    >>> m = to_matlab(ds)
    >>> sorted(m["units"]), list(m["dims"]["kv_max"])
    (['kv_max', 'omega'], ['omega'])
    """
    from geardyn import __version__

    ds = ds.load() if hasattr(ds, "load") else ds
    taken: set[str] = set(META)
    out: dict = {}
    units: dict = {}
    dims: dict = {}
    names: dict = {}
    for name in list(ds.data_vars) + [c for c in ds.coords if c not in ds.data_vars]:
        var = ds[name].variable
        key = matlab_name(str(name), taken)
        taken.add(key)
        if key != name:
            names[key] = str(name)
        out[key] = _value(var.values)
        units[key] = str(var.attrs.get("units", ""))
        dims[key] = [str(d) for d in var.dims]
    attr_taken: set[str] = set()
    attrs: dict = {}
    for name, value in ds.attrs.items():
        key = matlab_name(str(name), attr_taken)
        attr_taken.add(key)
        attrs[key] = _attr(value)
        if key != name:
            names[f"attrs.{key}"] = str(name)
    out.update(units=units, dims={k: np.asarray(v, dtype=object) for k, v in dims.items()}, attrs=attrs,
               names=names, geardyn_output=f"{ds.attrs.get('kind', 'dataset')} written by geardyn {__version__}")
    return out


def check_mat_path(path, field: str = "--mat", overwrite: bool = False) -> Path:
    """Check a .mat output path before any computation (geardyn.io rules).

    Parameters
    ----------
    path : path
        Target file, must end in ``.mat``.
    field : str
        Option named in errors.
    overwrite : bool
        Replace an existing .mat file geardyn wrote.

    Returns
    -------
    Path
        The path.

    Raises
    ------
    GeardynInputError
        Wrong suffix, a directory, an unwritable folder, a file geardyn did not write, an
        existing geardyn file without `overwrite`.
    """
    from geardyn.io import check_output

    return check_output(path, field, "matlab", overwrite=overwrite)


def write_mat(ds, path, *, overwrite: bool = False, field: str = "--mat") -> Path:
    """Write a Dataset as a MATLAB MAT-file (format 5), atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        A geardyn result.
    path : path
        Target ``.mat`` file.
    overwrite : bool
        Replace an existing .mat file that geardyn wrote (never someone else's file).
    field : str
        Option named in errors.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    GeardynInputError
        A bad path (see check_mat_path).

    Examples
    --------
    >>> import numpy as np, xarray as xr, tempfile, os, scipy.io
    >>> ds = xr.Dataset({"kv_max": ("omega", np.arange(3.0), {"units": "1"})}, coords={"omega": [0.5, 1.0, 1.5]})
    >>> path = os.path.join(tempfile.mkdtemp(), "sweep.mat")
    >>> _ = write_mat(ds, path)
    >>> scipy.io.loadmat(path)["kv_max"]
    array([[0., 1., 2.]])
    """
    import scipy.io

    from geardyn.io import _check_replace, _discard, replace_atomically, temporary_sibling

    p = check_mat_path(path, field, overwrite=True)
    _check_replace(p, field, overwrite)
    doc = to_matlab(ds)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(p)
    try:
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, doc, long_field_names=True, do_compression=True, oned_as="row")
            fh.flush()
            os.fsync(fh.fileno())
        replace_atomically(tmp, p)
    finally:
        _discard(tmp)
    return p


def is_geardyn_mat(path) -> bool:
    """True if `path` is a MAT-file with geardyn's ``geardyn_output`` variable."""
    import scipy.io

    try:
        return any(name == "geardyn_output" for name, _, _ in scipy.io.whosmat(str(path)))
    except Exception:
        return False

