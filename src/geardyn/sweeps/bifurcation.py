"""One-parameter bifurcation diagrams swept up, down or both (continuation)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import xarray as xr

from geardyn import schema
from geardyn.analysis import hysteresis
from geardyn.errors import GeardynInputError, require_callable, require_finite, require_str
from geardyn.model.files import as_system
from geardyn.sizes import check_memory, sweep_bytes
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.options import SolverOptions, progress_adapter, resolve_options
from geardyn.schema import DEFAULT_DIRECTION, DIRECTIONS, check_direction, raise_on_failure  # noqa: F401
from geardyn.sweeps.continuation import ChainGroup, run_group
from geardyn.sweeps.executors import make_executor
from geardyn.sweeps.results import final_states, stack_points
from geardyn.units import engineering_keywords


def check_values(parameter: str, values) -> np.ndarray:
    """The values of a swept parameter: finite, not repeated, sorted ascending."""
    try:
        vals = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise GeardynInputError(parameter, values, "values must be numbers") from None
    if vals.ndim > 1:              # a 2-D grid flattened silently would be a different sweep
        raise GeardynInputError(parameter, f"shape {vals.shape}", "values must be a 1-D sequence")
    vals = vals.ravel()
    if vals.size == 0:
        raise GeardynInputError(parameter, "[]", "needs at least one value")
    if not np.isfinite(vals).all():
        require_finite(parameter, vals[~np.isfinite(vals)][0])
    if np.unique(vals).size != vals.size:
        raise GeardynInputError(parameter, "values", "must not repeat")
    return np.sort(vals)


def bifurcation(system: DimensionlessSystem, parameter: str, values, direction: str = DEFAULT_DIRECTION, *,
                options: SolverOptions | None = None, config: SolverOptions | None = None, executor=None,
                progress: Callable | None = None, form: str = "reduced", throw: bool = False,
                verify: bool = False, **fixed) -> xr.Dataset:
    """Sweep `parameter` through `values` by continuation and classify every point.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear system.
    parameter : str
        A dimensionless parameter by name (``"omega"``, ``"b"``, ...), or ``"rpm"`` (speed of
        ``gear=``) / ``"backlash_um"``: `values` in rpm / um, swept as omega / b.
    values : array_like
        Its values (sorted on output; must not repeat).
    direction : {"up", "down", "both"}
        Sweep direction(s); each is an independent chain, run in parallel.
    options : SolverOptions, optional
        How every point is integrated, settled and classified (any method,
        dopri5 included). ``config`` is its deprecated name.
    executor : optional
        Where chains run: None (local threads), an executor object or a Dask client.
    progress : callable, optional
        ``progress(points, rows)`` with increments, as for parameter_map (a callable
        taking one argument gets the points only).
    form : {"reduced", "full"}
        Coordinates.
    throw : bool
        Raise :class:`~geardyn.schema.RunFailed` if any point failed (after the sweep).
    verify : bool
        Refine every settled periodic point by a few Newton steps (``orbits.verify_sweep``):
        adds ``verified``, ``verified_period``, ``multiplier_max``; the motion variables come
        from the stable orbit found (the settled label stays in ``motion_settled``) and the
        attribute ``labels`` is ``"verified"`` (``geardyn.schema.VERIFIED_VARIABLES``). See
        docs/orbits.md.
    **fixed
        Other dimensionless parameters to set first, and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        Dims ``direction`` (always, length 1 or 2), the parameter, ``pair``,
        ``sample``, ``state``, ``interval`` (see docs/outputs.md).

    Raises
    ------
    GeardynInputError
        For bad input, before any work.
    RunFailed
        With ``throw=True`` when a point failed.

    Examples
    --------
    >>> import geardyn, numpy as np
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> ds = geardyn.bifurcation(geardyn.load("single-pair"), "omega", [0.4, 0.5], options=opts)
    >>> ds["motion"].sel(direction="up", pair="12").values.tolist()
    ['1-0-0', '1-0-0']
    """
    system = as_system(system)
    require_str("parameter", parameter)
    require_callable("progress", progress)
    # parameter "rpm" (of gear=) / "backlash_um" in engineering units, and rpm=, torque=, backlash_um= fixed
    point = engineering_keywords(system, fixed, parameter=parameter, values=values)
    system, fixed, parameter, values = point.system, point.fixed, point.parameter, point.values
    directions = check_direction(direction)
    opts = resolve_options(options, config)
    opts.check("sweep", form)
    if form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    system.check_distinct([("parameter", parameter)] + [(name, name) for name in fixed])   # no silent override
    if fixed:
        system = system.with_params(**fixed)
    vals = check_values(parameter, values)
    for value in {vals[0], vals[-1]}:   # name and range before any work (sorted: the ends suffice)
        system.with_params(**{parameter: float(value)})
    check_memory(sweep_bytes(system, opts, vals.size * len(directions)), "values", f"{vals.size} values")
    report = progress_adapter(progress)
    groups = [ChainGroup(system, parameter, vals if d == "up" else vals[::-1], config=opts, form=form, key=d)
              for d in directions]
    runner = make_executor(executor)
    try:
        tasks_done = runner.run(_run_task, [(g, report) for g in groups]) if not hasattr(runner, "client") \
            else runner.run(run_group, groups)
    finally:
        if runner is not executor:   # we started it, we stop it
            runner.close()
    per_direction = []
    for d, res in zip(directions, tasks_done):
        chain = res[0]
        per_direction.append(chain if d == "up" else chain[::-1])
    points = np.empty((len(directions), len(vals)), dtype=object)
    for i, chain in enumerate(per_direction):
        for k, r in enumerate(chain):
            points[i, k] = r
    ds = assemble(system, parameter, vals, directions, points, opts, form)
    if verify:
        from geardyn.analysis.orbits import verify_sweep

        ds = verify_sweep(ds, system, points, parameter)
    if throw:
        raise_on_failure(ds)
    return ds


def _run_task(args):
    group, report = args
    return run_group(group, lambda n: report(n, 0))


def assemble(system, parameter, vals, directions, points, options: SolverOptions, form) -> xr.Dataset:
    """The schema's bifurcation dataset from PointResults (direction, value)."""
    compiled = system.compile(form)
    pairs = list(compiled.mesh_labels)
    samples = options.value("samples")
    data = stack_points(points, samples, (schema.DIRECTION, parameter))
    data["final_state"] = ((schema.DIRECTION, parameter, schema.STATE), final_states(points),
                           schema.attrs("final_state"))
    gaps = np.array([system.with_params(**{parameter: float(v)}).mesh_gaps for v in vals])
    if np.ptp(gaps, axis=0).max() > 0:   # the sweep changes the backlash
        data["backlash"] = ((parameter, schema.PAIR), gaps, schema.attrs("backlash"))
    else:
        data["backlash"] = ((schema.PAIR,), gaps[0], schema.attrs("backlash"))
    data["mesh_sign"] = ((schema.PAIR,), compiled.mesh_sign, schema.attrs("mesh_sign"))
    coords = {schema.DIRECTION: (schema.DIRECTION, list(directions), schema.DIRECTION_ATTRS),
              parameter: (parameter, vals, {"long_name": parameter, "units": "1"}),
              schema.PAIR: (schema.PAIR, pairs, schema.PAIR_ATTRS),
              schema.SAMPLE: (schema.SAMPLE, np.arange(samples), schema.SAMPLE_ATTRS),
              schema.STATE: (schema.STATE, schema.state_labels(compiled.coordinate_labels), schema.STATE_ATTRS)}
    ds = xr.Dataset(data, coords=coords,
                    attrs={**dataset_attrs(system), **options.as_attrs(form), "parameter": parameter, "form": form,
                           "kind": "bifurcation"})
    return add_coexistence(ds)


def add_coexistence(ds: xr.Dataset, tolerance: float = schema.COEXISTENCE_TOLERANCE) -> xr.Dataset:
    """Coexistence intervals and mask (where up and down sweeps differ); see analysis.hysteresis."""
    return hysteresis.add_coexistence(ds, tolerance)


def motion_intervals(ds: xr.Dataset, pair: str, direction: str = "up") -> list[tuple[float, float, str]]:
    """Contiguous parameter intervals of one motion label: (start, end, label)."""
    parameter = ds.attrs["parameter"]
    vals = ds[parameter].values
    labels = ds["motion"].sel(pair=pair, direction=direction).values
    out = []
    start = 0
    for k in range(1, len(vals) + 1):
        if k == len(vals) or labels[k] != labels[start]:
            out.append((float(vals[start]), float(vals[k - 1]), str(labels[start])))
            start = k
    return out
