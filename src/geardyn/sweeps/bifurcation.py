"""One-parameter bifurcation diagrams swept up, down or both (continuation)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import xarray as xr

from geardyn.analysis.attractor import SolverConfig
from geardyn.analysis.hysteresis import coexistence_intervals
from geardyn.errors import GeardynInputError, require_callable, require_finite, require_str
from geardyn.model.files import as_system
from geardyn.sizes import check_memory, sweep_bytes
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.sweeps.continuation import ChainGroup, run_group
from geardyn.sweeps.executors import make_executor
from geardyn.sweeps.results import stack_points

DIRECTIONS = {"up": ("up",), "down": ("down",), "both": ("up", "down")}


def check_values(parameter: str, values) -> np.ndarray:
    try:
        vals = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise GeardynInputError(parameter, values, "values must be numbers") from None
    if vals.size == 0:
        raise GeardynInputError(parameter, "[]", "needs at least one value")
    if not np.isfinite(vals).all():
        require_finite(parameter, vals[~np.isfinite(vals)][0])
    if np.unique(vals).size != vals.size:
        raise GeardynInputError(parameter, "values", "must not repeat")
    return np.sort(vals)


def bifurcation(system: DimensionlessSystem, parameter: str, values, direction: str = "both", *,
                config: SolverConfig = SolverConfig(), executor=None, progress: Callable[[int], None] | None = None,
                form: str = "reduced", **fixed) -> xr.Dataset:
    """Sweep `parameter` through `values` by continuation and classify every point.

    direction: "up", "down" or "both" (each direction is an independent chain, run in
    parallel); fixed: other dimensionless parameters to set first.
    """
    system = as_system(system)
    require_str("parameter", parameter)
    require_callable("progress", progress)
    if not isinstance(config, SolverConfig):
        raise GeardynInputError("config", config, "must be a SolverConfig")
    if not isinstance(direction, str) or direction not in DIRECTIONS:
        raise GeardynInputError("direction", direction, "must be 'up', 'down' or 'both'")
    system.check_distinct([("parameter", parameter)] + [(name, name) for name in fixed])   # no silent override
    if fixed:
        system = system.with_params(**fixed)
    vals = check_values(parameter, values)
    for value in {vals[0], vals[-1]}:   # name and range before any work (sorted: the ends suffice)
        system.with_params(**{parameter: float(value)})
    check_memory(sweep_bytes(system, config, vals.size * len(DIRECTIONS[direction])), "values", f"{vals.size} values")
    directions = DIRECTIONS[direction]
    groups = [ChainGroup(system, parameter, vals if d == "up" else vals[::-1], config=config, form=form, key=d)
              for d in directions]
    runner = make_executor(executor)
    try:
        tasks_done = runner.run(_run_task, [(g, progress) for g in groups]) if not hasattr(runner, "client") \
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
    return assemble(system, parameter, vals, directions, points, config, form)


def _run_task(args):
    group, progress = args
    return run_group(group, progress)


def assemble(system, parameter, vals, directions, points, config, form) -> xr.Dataset:
    compiled = system.compile(form)
    pairs = list(compiled.mesh_labels)
    data = stack_points(points, pairs, config.samples, ("direction", parameter))
    gaps = np.array([system.with_params(**{parameter: float(v)}).compile(form).get("mesh_gap") for v in vals])
    if np.ptp(gaps, axis=0).max() > 0:   # the sweep changes the backlash
        data["backlash"] = ((parameter, "pair"), gaps, {"long_name": "dimensionless backlash b", "units": "1"})
    else:
        data["backlash"] = (("pair",), gaps[0], {"long_name": "dimensionless backlash b", "units": "1"})
    data["mesh_sign"] = (("pair",), compiled.mesh_sign, {"long_name": "drive flank is x = sign * b"})
    ds = xr.Dataset(data, coords={"direction": list(directions), parameter: vals, "pair": pairs,
                                  "sample": np.arange(config.samples)},
                    attrs={**dataset_attrs(system), **config.as_attrs(), "parameter": parameter, "form": form,
                           "kind": "bifurcation"})
    ds[parameter].attrs = {"long_name": parameter, "units": "1"}
    return add_coexistence(ds)


def add_coexistence(ds: xr.Dataset, tolerance: float = 1e-2) -> xr.Dataset:
    """Coexistence intervals (where up and down sweeps differ) as variables on `interval`."""
    parameter = ds.attrs["parameter"]
    rows = []
    if "up" in ds["direction"].values and "down" in ds["direction"].values:
        up, down = ds.sel(direction="up"), ds.sel(direction="down")
        for pair in ds["pair"].values:
            u, d = up.sel(pair=pair), down.sel(pair=pair)
            rows += coexistence_intervals(ds[parameter].values, u["motion"].values, d["motion"].values,
                                          u["poincare_x"].values, d["poincare_x"].values, str(pair), tolerance)
    ds = ds.drop_vars([v for v in ds.data_vars if v.startswith("coexistence_")])
    ds["coexistence_start"] = (("interval",), np.array([r.start for r in rows], dtype=float))
    ds["coexistence_end"] = (("interval",), np.array([r.end for r in rows], dtype=float))
    ds["coexistence_pair"] = (("interval",), np.array([r.pair for r in rows], dtype=object))
    ds["coexistence_up"] = (("interval",), np.array([r.up_motion for r in rows], dtype=object))
    ds["coexistence_down"] = (("interval",), np.array([r.down_motion for r in rows], dtype=object))
    return ds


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
