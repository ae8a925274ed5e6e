"""A backlash design chart: the paper's conclusion turned into a tool.

For a speed range and a load given in engineering units (rpm of a gear, N m), a
parameter map over half backlash (um) and speed (rpm) is computed with
:func:`geardyn.sweeps.parameter_map.parameter_map` (rows: one continuation sweep in speed
per backlash value) and every point is judged *safe* when, on every mesh and in every
sweep direction computed,

1. there is no back-flank impact (``impacts_back == 0``: impact state I < 2, the teeth never
   hit the back flank, the rattle the paper warns of),
2. the motion is regular (``geardyn.schema.is_irregular`` false: periodic with at most
   ``LONG_PERIOD`` forcing periods; chaos, quasi-periodic and long-period motion are not),
3. ``K_vmax`` stays below the limit (the peak mesh force is below ``kv_limit Km b_c``),

and the point was computed (a failed point is never safe). The *recommended backlash
range* is the longest run of consecutive backlash values whose whole speed range is safe.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from geardyn.errors import GeardynInputError, require_finite

#: why a point is not safe, in the order they are reported (a point may have several)
REASONS = ("failed", "back_impact", "irregular", "overload")


def _axis(values, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size < 1:
        raise GeardynInputError(name, values, "must be one value or a 1-D sequence of values")
    if arr.size > 1 and not (np.all(np.diff(arr) > 0)):
        raise GeardynInputError(name, values, "must be strictly increasing")
    return arr


def judge(pm, kv_limit: float):
    """Per (b, omega) point of a map: safe, and each reason it is not.

    Parameters
    ----------
    pm : xarray.Dataset
        A :func:`geardyn.parameter_map` result over ``b`` (y) and ``omega`` (x).
    kv_limit : float
        Largest acceptable ``K_vmax``.

    Returns
    -------
    dict of str to xarray.DataArray
        ``safe`` and one boolean per entry of REASONS, over (b, omega); ``kv_max_worst``,
        the largest K_vmax over meshes and directions.

    Examples
    --------
    >>> import geardyn, numpy as np
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.4, 0.5], b=[0.5, 1.0])
    >>> judge(pm, kv_limit=10.0)["safe"].values.tolist()
    [[True, True], [True, True]]
    """
    import xarray as xr

    from geardyn.schema import is_irregular, kinds_of, status_failed

    lead = [d for d in ("direction", "pair") if d in pm["kv_max"].dims]
    status = pm["status"]
    failed_pt = xr.DataArray(status_failed(status.values), dims=status.dims, coords=status.coords)
    failed_pt = failed_pt | (status == "pending")
    kind = xr.DataArray(kinds_of(pm), dims=pm["motion"].dims, coords=pm["motion"].coords)
    irregular_pt = xr.DataArray(is_irregular(kind.values, pm["period"].values), dims=kind.dims, coords=kind.coords)
    back = pm["impacts_back"] > 0
    kv = pm["kv_max"]
    over = ~(kv < kv_limit)          # NaN (failed) counts as over the limit
    failed_any = failed_pt.any([d for d in lead if d in failed_pt.dims])
    ok = ~failed_pt
    out = {"failed": failed_any,
           "back_impact": (back & ok).any(lead),
           "irregular": (irregular_pt & ok).any(lead),
           "overload": (over & ok).any(lead)}
    safe = ~(out["failed"] | out["back_impact"] | out["irregular"] | out["overload"])
    out["safe"] = safe
    out["kv_max_worst"] = kv.max(lead)
    return out


def recommended_range(backlash_um: np.ndarray, row_safe: np.ndarray) -> tuple[float, float] | None:
    """The longest run of consecutive backlash values whose rows are entirely safe.

    Parameters
    ----------
    backlash_um : ndarray
        Backlash values (increasing).
    row_safe : ndarray of bool
        Whether every speed of each backlash value is safe.

    Returns
    -------
    (float, float) or None
        First and last backlash value of the longest safe run (the smaller backlash wins a
        tie: less play, less impact energy), or None when no backlash is safe everywhere.

    Examples
    --------
    >>> recommended_range(np.array([10., 20., 30., 40., 50.]), np.array([False, True, True, False, True]))
    (20.0, 30.0)
    >>> recommended_range(np.array([10., 20.]), np.array([False, False])) is None
    True
    """
    best, start = None, None
    for k, ok in enumerate(list(row_safe) + [False]):
        if ok and start is None:
            start = k
        if not ok and start is not None:
            if best is None or (k - start) > (best[1] - best[0] + 1):
                best = (start, k - 1)
            start = None
    if best is None:
        return None
    return float(backlash_um[best[0]]), float(backlash_um[best[1]])


def backlash_design(system, *, rpm, backlash_um, torque: float | None = None, kv_limit: float = 1.5,
                    gear: str | None = None, direction: str = "both", options=None, store=None,
                    resume: bool = False, overwrite: bool = False, executor=None,
                    progress: Callable | None = None, form: str = "reduced"):
    """Backlash design chart over (half backlash in um, speed in rpm) at a given load.

    Parameters
    ----------
    system : DimensionlessSystem or str
        The gear train (preset name or TOML file accepted).
    rpm : array_like
        Speeds of `gear`, rpm, increasing, > 0 (the map's x axis, swept by continuation).
    backlash_um : array_like
        Half backlash of every mesh, um, increasing, >= 0 (one map row per value).
    torque : float, optional
        Load as the input gear's torque in N m (default: the system's).
    kv_limit : float
        Largest acceptable K_vmax on any mesh (> 0).
    gear : str, optional
        Gear whose speed `rpm` is (default: the input gear).
    direction : {"both", "up", "down"}
        Sweep directions; with ``both`` a point is safe only if safe on both branches.
    options : SolverOptions, optional
        How every point is integrated and classified.
    store, resume, overwrite, executor, progress, form
        As for :func:`geardyn.parameter_map` (a Zarr store makes the map resumable).

    Returns
    -------
    xarray.Dataset
        Dims ``backlash_um`` and ``rpm`` (coordinates ``b`` and ``omega`` beside them):
        ``safe``, ``failed``, ``back_impact``, ``irregular``, ``overload``,
        ``kv_max_worst``, ``row_safe`` (per backlash: the whole speed range safe),
        ``safe_fraction`` (per backlash); attributes ``recommended_min_um`` and
        ``recommended_max_um`` (NaN when no backlash is safe everywhere), ``kv_limit``,
        ``torque_nm``, ``rpm_gear`` and the system's parameters. :func:`design_map` also
        returns the parameter map the chart was judged from.

    Raises
    ------
    GeardynInputError
        Bad speeds, backlash, torque, limit or gear, before any work.

    Examples
    --------
    >>> import geardyn
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> d = geardyn.backlash_design("locomotive", rpm=[400, 500], backlash_um=[25, 50], kv_limit=3.0,
    ...                             direction="up", options=opts)
    >>> d["safe"].dims, float(d.attrs["recommended_min_um"]) >= 25
    (('backlash_um', 'rpm'), True)
    """
    ds, _ = design_map(system, rpm=rpm, backlash_um=backlash_um, torque=torque, kv_limit=kv_limit, gear=gear,
                       direction=direction, options=options, store=store, resume=resume, overwrite=overwrite,
                       executor=executor, progress=progress, form=form)
    return ds


def design_map(system, *, rpm, backlash_um, torque=None, kv_limit: float = 1.5, gear=None, direction="both",
               options=None, store=None, resume=False, overwrite=False, executor=None, progress=None,
               form="reduced"):
    """(design Dataset, the parameter map it was judged from); see :func:`backlash_design`.

    Parameters
    ----------
    system, rpm, backlash_um, torque, kv_limit, gear, direction, options, store, resume, overwrite, executor, progress, form
        As for :func:`backlash_design`.

    Returns
    -------
    (xarray.Dataset, xarray.Dataset)
        The design chart and the :func:`geardyn.parameter_map` result over (b, omega).

    Raises
    ------
    GeardynInputError
        Bad input, before any work.

    Examples
    --------
    >>> import geardyn
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> d, pm = geardyn.sweeps.design.design_map("locomotive", rpm=[400], backlash_um=[50], direction="up",
    ...                                          options=opts)
    >>> pm["omega"].values.round(4).tolist(), d["rpm"].values.tolist()
    ([0.545], [400.0])
    """
    import xarray as xr

    from geardyn.model.files import as_system
    from geardyn.sweeps.parameter_map import parameter_map
    from geardyn.units import b_from_backlash_um, omega_from_rpm, operating_point, torque_nm, unit_attrs

    system = as_system(system)
    limit = require_finite("kv_limit", kv_limit)
    if limit <= 0:
        raise GeardynInputError("kv_limit", kv_limit, "must be > 0 (K_vmax is a force over Km b_c)")
    rpms = _axis(rpm, "rpm")
    ums = _axis(backlash_um, "backlash_um")
    omegas = np.asarray(omega_from_rpm(system, rpms, gear), dtype=float)
    bs = np.asarray(b_from_backlash_um(system, ums), dtype=float)
    s = operating_point(system, torque=torque) if torque is not None else system
    pm = parameter_map(s, direction=direction, options=options, store=store, resume=resume, overwrite=overwrite,
                       executor=executor, progress=progress, form=form, omega=omegas, b=bs)
    pm = pm.load()
    verdict = judge(pm, limit)
    data = {}
    for name, arr in verdict.items():
        arr = arr.transpose("b", "omega")
        data[name] = (("backlash_um", "rpm"), arr.values)
    ds = xr.Dataset(data, coords={"backlash_um": ums, "rpm": rpms, "b": ("backlash_um", bs),
                                  "omega": ("rpm", omegas)})
    ds["row_safe"] = ds["safe"].all("rpm")
    ds["safe_fraction"] = ds["safe"].mean("rpm")
    rec = recommended_range(ums, ds["row_safe"].values)
    meanings = {
        "safe": "no back-flank impact, regular motion and K_vmax < kv_limit on every mesh and sweep direction",
        "failed": "a point of the map failed (diverged, step limit): not judged safe",
        "back_impact": "some mesh hits its back flank (impacts_back > 0, impact state I = 2)",
        "irregular": "some mesh moves irregularly (chaos, quasi-periodic, long-period or period > 8)",
        "overload": "some mesh has K_vmax >= kv_limit",
        "kv_max_worst": "largest K_vmax over meshes and directions",
        "row_safe": "the whole speed range is safe at this backlash",
        "safe_fraction": "fraction of the speeds that are safe at this backlash",
    }
    for name, text in meanings.items():
        ds[name].attrs = {"long_name": text, "units": "1"}
    ds["rpm"].attrs = {"long_name": f"speed of gear {unit_attrs(s, gear)['units_rpm_gear']}", "units": "rpm"}
    ds["backlash_um"].attrs = {"long_name": "half backlash B of every mesh (total play 2 B)", "units": "um"}
    ds["b"].attrs = {"long_name": "dimensionless backlash B / b_c", "units": "1"}
    ds["omega"].attrs = {"long_name": "dimensionless mesh frequency", "units": "1"}
    from geardyn.model.describe import dataset_attrs

    ds.attrs = {**dataset_attrs(s), **unit_attrs(s, gear), "kind": "backlash design chart",
                "kv_limit": limit, "torque_nm": float(torque_nm(s)), "rpm_gear": unit_attrs(s, gear)["units_rpm_gear"],
                "direction": direction,
                "recommended_min_um": rec[0] if rec else float("nan"),
                "recommended_max_um": rec[1] if rec else float("nan"),
                "kv_limit_newton": limit * s.train.mesh(s.train.reference_mesh).mean_stiffness * s.nominal_length}
    return ds, pm


def design_summary(ds) -> list[str]:
    """Plain-text lines summarising a design chart (the CLI and the report print these).

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`backlash_design` result.

    Returns
    -------
    list of str
        The load, the limit, the recommended range and, per backlash, the safe fraction
        and the first unsafe speed with its reasons.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> ds = xr.Dataset({"safe": (("backlash_um", "rpm"), [[True, True]]), "failed": (("backlash_um", "rpm"), [[False, False]]),
    ...                  "back_impact": (("backlash_um", "rpm"), [[False, False]]),
    ...                  "irregular": (("backlash_um", "rpm"), [[False, False]]),
    ...                  "overload": (("backlash_um", "rpm"), [[False, False]]), "row_safe": ("backlash_um", [True]),
    ...                  "safe_fraction": ("backlash_um", [1.0])},
    ...                 coords={"backlash_um": [30.0], "rpm": [500.0, 900.0]},
    ...                 attrs={"kv_limit": 1.5, "torque_nm": 800.0, "rpm_gear": "1", "system": "x",
    ...                        "recommended_min_um": 30.0, "recommended_max_um": 30.0, "direction": "up"})
    >>> design_summary(ds)[2]
    'recommended half backlash: 30 to 30 um (safe over 500 to 900 rpm)'
    """
    a = ds.attrs
    rpms, ums = ds["rpm"].values, ds["backlash_um"].values
    lines = [f"{a.get('system', '')}: load {a['torque_nm']:.6g} N m on the input, speed of gear {a['rpm_gear']} "
             f"{rpms[0]:.6g} to {rpms[-1]:.6g} rpm ({len(rpms)} values), half backlash {ums[0]:.6g} to "
             f"{ums[-1]:.6g} um ({len(ums)} values), sweep {a.get('direction', '')}",
             f"safe: no back-flank impact, regular motion, K_vmax < {a['kv_limit']:.6g} on every mesh"]
    lo, hi = a["recommended_min_um"], a["recommended_max_um"]
    if lo == lo:
        lines.append(f"recommended half backlash: {lo:.6g} to {hi:.6g} um (safe over {rpms[0]:.6g} to "
                     f"{rpms[-1]:.6g} rpm)")
    else:
        lines.append("no backlash in the range is safe over the whole speed range")
    for k, um in enumerate(ums):
        safe = ds["safe"].values[k]
        if safe.all():
            lines.append(f"  B = {um:.6g} um: safe at every speed")
            continue
        j = int(np.argmin(safe))
        why = [r.replace("_", "-") for r in REASONS if bool(ds[r].values[k, j])]
        lines.append(f"  B = {um:.6g} um: safe at {float(ds['safe_fraction'].values[k]):.0%} of the speeds; "
                     f"first unsafe at {rpms[j]:.6g} rpm ({', '.join(why)})")
    return lines
