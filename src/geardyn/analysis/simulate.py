"""`simulate`: one run of a system at one mesh frequency, as a labelled Dataset."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from geardyn.analysis.attractor import drive_flank_extremes, omega_max
from geardyn.analysis.classify import (DEFAULT_LYAPUNOV_TOLERANCE, DEFAULT_MAX_PERIOD,
                                       DEFAULT_PERIOD_TOLERANCE, classify_mesh)
from geardyn.analysis.lyapunov import from_log_growth
from geardyn.errors import GeardynInputError, require_positive
from geardyn.io import write_dataset  # noqa: F401  (moved to geardyn.io; kept importable here)
from geardyn.model.files import as_system
from geardyn.sizes import check_memory, simulate_bytes
from geardyn.integrate import run_fixed, steps_per_period as auto_steps
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.reduced import to_reduced

METHODS = ("rk4", "rk38", "dopri5")


def initial_state(system: DimensionlessSystem, form: str, state=None) -> np.ndarray:
    """State vector of the chosen form: the mean static equilibrium unless given."""
    n_full = 2 * len(system.coordinate_labels)
    if state is None or (isinstance(state, str) and state == "static"):
        full = system.static_state()
    else:
        full = np.asarray(state, dtype=float)
        if not np.isfinite(full).all():
            raise GeardynInputError("initial_state", "non-finite", "must contain finite numbers")
        if form == "reduced" and full.size == n_full - 2:
            return full.copy()
        if full.size != n_full:
            raise GeardynInputError("initial_state", f"{full.size} values",
                                    f"must have {n_full} values (positions then velocities of {', '.join(system.coordinate_labels)})")
    return to_reduced(full, system, 0.0) if form == "reduced" else full


def simulate(system: DimensionlessSystem, omega: float | None = None, *, transient: int = 200,
             periods: int = 32, method: str = "rk4", steps_per_period: int | None = None,
             samples_per_period: int = 64, form: str = "reduced", state=None, rtol: float = 1e-9,
             atol: float = 1e-11, locate_events: bool = True, max_period: int = DEFAULT_MAX_PERIOD,
             period_tolerance: float = DEFAULT_PERIOD_TOLERANCE, **overrides) -> xr.Dataset:
    """Integrate `transient` forcing periods, then record `periods` periods.

    omega: dimensionless mesh frequency (default: the system's `omega` parameter);
    overrides: dimensionless parameters by name (e.g. b=0.35).
    method: "rk4" (the paper's fixed-step RK4), "rk38", or "dopri5" (adaptive, steps onto
    the clearance surfaces when locate_events).
    Returns an xarray Dataset (see docs/outputs.md).
    """
    system = as_system(system)
    if omega is not None:
        if "omega" in overrides:
            raise GeardynInputError("omega", overrides["omega"], "given twice (as omega and in the overrides)")
        overrides["omega"] = omega
    if overrides:
        system = system.with_params(**overrides)
    omega = require_positive("omega", system["omega"])
    rtol, atol = require_positive("rtol", rtol), require_positive("atol", atol)
    if not isinstance(form, str) or form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    if method not in METHODS:
        raise GeardynInputError("method", method, f"must be one of {', '.join(METHODS)}")
    for name, value in (("transient", transient), ("periods", periods), ("samples_per_period", samples_per_period)):
        if not isinstance(value, (int, np.integer)) or value < (0 if name == "transient" else 1):
            raise GeardynInputError(name, value, "must be a non-negative integer" if name == "transient"
                                    else "must be a positive integer")
    if steps_per_period is not None and (isinstance(steps_per_period, bool) or
                                         not isinstance(steps_per_period, (int, np.integer)) or steps_per_period < 1):
        raise GeardynInputError("steps_per_period", steps_per_period, "must be a positive integer (omit for automatic)")
    check_memory(simulate_bytes(system, periods, samples_per_period), "periods", periods)
    compiled = system.compile(form)
    column = compiled.column[:, None]
    y0 = initial_state(system, form, state)[:, None]
    n_steps = steps_per_period or auto_steps(omega, omega_max(system))
    if method != "dopri5":
        if steps_per_period and steps_per_period % samples_per_period:
            raise GeardynInputError("steps_per_period", steps_per_period,
                                    f"must be a multiple of samples_per_period ({samples_per_period})")
        n_steps = int(samples_per_period * math.ceil(n_steps / samples_per_period))
    T = 2 * math.pi / omega
    if method == "dopri5":
        from geardyn.integrate import run_adaptive

        common = dict(rtol=rtol, atol=atol, locate_events=locate_events)
        settle = run_adaptive(compiled, column, y0, transient, **common) if transient else None
        start = settle.state if settle is not None else y0
        rec = run_adaptive(compiled, column, start, periods, tau0=np.array([transient * T]),
                           samples_per_period=samples_per_period, crossing_capacity=64 * periods + 64, **common)
        lyap = float("nan")
    else:
        settle = run_fixed(compiled, column, y0, transient, n_steps, method=method) if transient else None
        start = settle.state if settle is not None else y0
        rec = run_fixed(compiled, column, start, periods, n_steps, method=method, tau0=np.array([transient * T]),
                        with_tangent=form == "reduced", series_stride=n_steps // samples_per_period,
                        crossing_capacity=64 * periods + 64)
        lyap = from_log_growth(rec.log_growth[:, 0], T) if form == "reduced" else float("nan")
    return _dataset(system, compiled, rec, lyap, method, n_steps if method != "dopri5" else 0, transient,
                    periods, max_period, period_tolerance, form)


def _dataset(system, compiled, rec, lyap, method, n_steps, transient, periods, max_period, tol, form):
    pairs = list(compiled.mesh_labels)
    nm = len(pairs)
    gaps = compiled.get("mesh_gap")
    motions = [classify_mesh(np.stack([rec.section_x[:, j, 0], rec.section_v[:, j, 0]], axis=1),
                             rec.impacts_drive[:, j, 0], rec.impacts_back[:, j, 0], lyap,
                             max_period=max_period, tolerance=tol) for j in range(nm)]
    crossings = rec.crossings.get(0, {"tau": np.zeros(0), "mesh": np.zeros(0, int), "side": np.zeros(0, int),
                                      "direction": np.zeros(0, int), "v": np.zeros(0)})
    per_pair = [np.flatnonzero(crossings["mesh"] == j) for j in range(nm)]
    width = max([len(i) for i in per_pair] + [1])
    c_tau = np.full((nm, width), np.nan)
    c_v = np.full((nm, width), np.nan)
    c_surface = np.full((nm, width), np.nan)
    c_dir = np.full((nm, width), np.nan)
    c_flank = np.full((nm, width), np.nan)
    for j, idx in enumerate(per_pair):
        k = len(idx)
        c_tau[j, :k] = crossings["tau"][idx]
        c_v[j, :k] = crossings["v"][idx]
        c_surface[j, :k] = crossings["side"][idx]
        c_dir[j, :k] = crossings["direction"][idx]
        c_flank[j, :k] = np.where(crossings["side"][idx] == compiled.mesh_sign[j], 1.0, -1.0)
    tau = rec.series_tau[:, 0]
    kv_high, kv_low = drive_flank_extremes(rec.kv_max[:, :, 0].max(axis=0), rec.kv_min[:, :, 0].min(axis=0),
                                           compiled.mesh_sign)
    truncated = bool(any(c.get("overflow", False) for c in rec.crossings.values()))
    dim1 = {"units": "1"}
    ds = xr.Dataset(
        {
            "x": (("pair", "tau"), rec.series_x[:, :, 0].T, {"long_name": "relative mesh displacement x_1j", **dim1}),
            "v": (("pair", "tau"), rec.series_v[:, :, 0].T, {"long_name": "dx/dtau", **dim1}),
            "kv": (("pair", "tau"), rec.series_kv[:, :, 0].T, {"long_name": "dynamic load coefficient K_v", **dim1}),
            "poincare_x": (("pair", "sample"), rec.section_x[:, :, 0].T, {"long_name": "sigma_n section: x", **dim1}),
            "poincare_v": (("pair", "sample"), rec.section_v[:, :, 0].T, {"long_name": "sigma_n section: dx/dtau", **dim1}),
            "crossing_tau": (("pair", "crossing"), c_tau, {"long_name": "time of crossing x = +-b", **dim1}),
            "crossing_v": (("pair", "crossing"), c_v, {"long_name": "dx/dtau at the crossing", **dim1}),
            "crossing_surface": (("pair", "crossing"), c_surface, {"long_name": "+1: x = +b, -1: x = -b"}),
            "crossing_direction": (("pair", "crossing"), c_dir, {"long_name": "+1 upward, -1 downward"}),
            "crossing_flank": (("pair", "crossing"), c_flank, {"long_name": "+1 drive flank (sigma_p), -1 back flank (sigma_q)"}),
            "kv_max": (("pair",), kv_high, {"long_name": "K_vmax: largest drive-flank load (sign * K_v) over the recorded periods", **dim1}),
            "kv_min": (("pair",), kv_low, {"long_name": "smallest drive-flank load (sign * K_v) over the recorded periods", **dim1}),
            "backlash": (("pair",), gaps, {"long_name": "dimensionless backlash b", **dim1}),
            "mesh_sign": (("pair",), compiled.mesh_sign, {"long_name": "sign of the static mesh load (drive flank x = sign*b)"}),
            "period": (("pair",), np.array([m.period for m in motions])),
            "impacts_drive": (("pair",), np.array([m.impacts_drive for m in motions])),
            "impacts_back": (("pair",), np.array([m.impacts_back for m in motions])),
            "impact_state": (("pair",), np.array([m.impact_state for m in motions])),
            "motion": (("pair",), np.array([m.motion for m in motions], dtype=object)),
            "motion_nti": (("pair",), np.array([m.motion_nti for m in motions], dtype=object)),
            "lyapunov": ((), lyap, {"long_name": "largest Lyapunov exponent", "units": "1/tau"}),
            "final_state": (("coordinate",), rec.state[:, 0]),
        },
        coords={"pair": pairs, "tau": tau, "sample": np.arange(rec.section_x.shape[0]),
                "coordinate": [f"{c}" for c in compiled.coordinate_labels] + [f"d{c}" for c in compiled.coordinate_labels]},
        attrs={**dataset_attrs(system), "omega": float(system["omega"]), "method": method,
               "steps_per_period": int(n_steps), "transient_periods": int(transient),
               "recorded_periods": int(periods), "form": form, "period_tolerance": tol,
               "max_period": int(max_period), "lyapunov_tolerance": DEFAULT_LYAPUNOV_TOLERANCE,
               "crossings_truncated": int(truncated)},
    )
    ds["tau"].attrs = {"long_name": "dimensionless time tau = omega_n t", "units": "1"}
    return ds
