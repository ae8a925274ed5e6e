"""`simulate`: one run of a system at one mesh frequency, as a labelled Dataset."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import xarray as xr

from geardyn import schema
from geardyn.analysis.attractor import drive_flank_extremes, member_status, omega_max, point_status
from geardyn.analysis.classify import classify_mesh
from geardyn.analysis.lyapunov import from_log_growth
from geardyn.errors import GeardynInputError, require_positive
from geardyn.io import write_dataset  # noqa: F401  (moved to geardyn.io; kept importable here)
from geardyn.model.files import as_system
from geardyn.sizes import check_memory, simulate_bytes
from geardyn.integrate import run_adaptive, run_fixed, steps_per_period as auto_steps
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.states import initial_state  # noqa: F401  (re-exported: its former home)
from geardyn.options import METHODS, SolverOptions, resolve_options  # noqa: F401  (METHODS: former home)
from geardyn.schema import Motion, Status, raise_on_failure
from geardyn.units import engineering_keywords

OPTION_FIELDS = frozenset(f.name for f in dataclasses.fields(SolverOptions))


def simulate(system: DimensionlessSystem, omega: float | None = None, *, options: SolverOptions | None = None,
             transient: int | None = None, periods: int | None = None, method: str | None = None,
             steps_per_period: int | None = None, samples_per_period: int | None = None, form: str = "reduced",
             state=None, rtol: float | None = None, atol: float | None = None, locate_events: bool | None = None,
             max_period: int | None = None, period_tolerance: float | None = None, lyapunov: bool | None = None,
             throw: bool = False, **overrides) -> xr.Dataset:
    """Integrate `transient` forcing periods, then record `periods` periods and classify.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear system (``geardyn.load(...)``).
    omega : float, optional
        Dimensionless mesh frequency (default: the system's ``omega`` parameter).
    options : SolverOptions, optional
        How to integrate and classify (method, tolerances or steps per period,
        windows, Lyapunov exponent). The keywords below, when given, update it.
    transient, periods : int
        Forcing periods run before recording (200) and recorded (32).
    method : {"rk4", "rk38", "dopri5"}
        Fixed-step RK4 (the paper's), RK 3/8, or adaptive DOPRI5 (steps onto the
        clearance surfaces when `locate_events`).
    steps_per_period, samples_per_period, rtol, atol, locate_events, max_period, period_tolerance, lyapunov
        Fields of :class:`~geardyn.options.SolverOptions`. An option that does not
        apply to the method warns (``rtol`` with RK4, ``steps_per_period`` with DOPRI5).
    form : {"reduced", "full"}
        Eq. 11 coordinates or the 12 physical coordinates.
    state : None, "static" or array
        Initial state (default: the static equilibrium).
    throw : bool
        Raise :class:`~geardyn.schema.RunFailed` if the run does not complete (diverges,
        or DOPRI5 runs out of steps); otherwise the dataset says so in ``status``.
    **overrides
        Dimensionless parameters by name (``b=0.35``), any other field of
        SolverOptions (``max_steps=...``), and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        Series, sigma_n points, crossings, motion per mesh, status (see docs/outputs.md).

    Raises
    ------
    GeardynInputError
        For bad input, naming the field.
    RunFailed
        With ``throw=True`` when the run fails.

    Examples
    --------
    >>> import geardyn
    >>> run = geardyn.simulate(geardyn.load("single-pair"), 0.5, transient=20, periods=4)
    >>> run["motion"].values.tolist(), str(run["status"].values)
    (['1-0-0'], 'ok')
    """
    system = as_system(system)
    # any other SolverOptions field may be given by keyword too (max_steps=..., resolution=...)
    extra = {k: overrides.pop(k) for k in list(overrides) if k in OPTION_FIELDS}
    # rpm=, gear=, torque=, torque_gear=, backlash_um=: the operating point in engineering units
    system, omega, overrides, *_ = engineering_keywords(system, overrides, omega=omega)
    if omega is not None:
        if "omega" in overrides:
            raise GeardynInputError("omega", overrides["omega"], "given twice (as omega and in the overrides)")
        overrides["omega"] = omega
    if overrides:
        system = system.with_params(**overrides)
    omega = require_positive("omega", system["omega"])
    if not isinstance(form, str) or form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    opts = resolve_options(options, transient=transient, periods=periods, method=method,
                           steps_per_period=steps_per_period, samples_per_period=samples_per_period, rtol=rtol,
                           atol=atol, locate_events=locate_events, max_period=max_period,
                           period_tolerance=period_tolerance, lyapunov=lyapunov, **extra)
    opts.check("simulate", form)
    transient, periods = opts.value("transient", "simulate"), opts.value("periods", "simulate")
    samples_per_period = opts.value("samples_per_period")
    check_memory(simulate_bytes(system, periods, samples_per_period), "periods", periods)
    steps_per_period = opts.steps_per_period
    compiled = system.compile(form)
    column = compiled.column[:, None]
    y0 = initial_state(system, form, state)[:, None]
    n_steps = steps_per_period or auto_steps(omega, omega_max(system), opts.value("resolution"), opts.value("min_steps"))
    if not opts.adaptive:
        if steps_per_period and steps_per_period % samples_per_period:
            raise GeardynInputError("steps_per_period", steps_per_period,
                                    f"must be a multiple of samples_per_period ({samples_per_period})")
        n_steps = int(samples_per_period * math.ceil(n_steps / samples_per_period))
    T = 2 * math.pi / omega
    with_tangent = opts.lyapunov_for(form)
    if opts.adaptive:
        common = dict(rtol=opts.value("rtol"), atol=opts.value("atol"), locate_events=opts.value("locate_events"),
                      method=opts.method)
        settle = run_adaptive(compiled, column, y0, transient, max_steps=opts.max_steps, **common) \
            if transient else None
        start = settle.state if settle is not None else y0
        rec = run_adaptive(compiled, column, start, periods, tau0=np.array([transient * T]),
                           samples_per_period=samples_per_period, crossing_capacity=64 * periods + 64,
                           max_steps=opts.max_steps, **common)
    else:
        settle = run_fixed(compiled, column, y0, transient, n_steps, method=opts.method) if transient else None
        start = settle.state if settle is not None else y0
        rec = run_fixed(compiled, column, start, periods, n_steps, method=opts.method, tau0=np.array([transient * T]),
                        with_tangent=with_tangent, series_stride=n_steps // samples_per_period,
                        crossing_capacity=64 * periods + 64)
    status = Status(member_status(settle)[0]) if settle is not None else Status.OK
    if status is Status.OK:
        status = Status(member_status(rec)[0])
    lyap = from_log_growth(rec.log_growth[:, 0], T) if with_tangent and not status.failed else float("nan")
    ds = _dataset(system, compiled, rec, lyap, opts, n_steps if not opts.adaptive else 0, transient,
                  periods, form, status)
    if throw:
        raise_on_failure(ds)
    return ds


def _dataset(system, compiled, rec, lyap, opts: SolverOptions, n_steps, transient, periods, form, status: Status):
    pairs = list(compiled.mesh_labels)
    nm = len(pairs)
    gaps = compiled.get("mesh_gap")
    tol, max_period = opts.period_tolerance, opts.max_period
    if status.failed:
        motions = [Motion.failed(status)] * nm
    else:
        motions = [classify_mesh(np.stack([rec.section_x[:, j, 0], rec.section_v[:, j, 0]], axis=1),
                                 rec.impacts_drive[:, j, 0], rec.impacts_back[:, j, 0], lyap,
                                 max_period=max_period, tolerance=tol,
                                 lyapunov_tolerance=opts.lyapunov_tolerance) for j in range(nm)]
        status = point_status(motions)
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
    if status.failed:
        kv_high = kv_low = np.full(nm, np.nan)
    else:
        kv_high, kv_low = drive_flank_extremes(rec.kv_max[:, :, 0].max(axis=0), rec.kv_min[:, :, 0].min(axis=0),
                                               compiled.mesh_sign)
    truncated = bool(any(c.get("overflow", False) for c in rec.crossings.values()))
    A = schema.attrs
    P, C = schema.PAIR, schema.CROSSING
    ds = xr.Dataset(
        {
            "x": ((P, schema.TAU), rec.series_x[:, :, 0].T, A("x")),
            "v": ((P, schema.TAU), rec.series_v[:, :, 0].T, A("v")),
            "kv": ((P, schema.TAU), rec.series_kv[:, :, 0].T, A("kv")),
            "poincare_x": ((P, schema.SAMPLE), rec.section_x[:, :, 0].T, A("poincare_x")),
            "poincare_v": ((P, schema.SAMPLE), rec.section_v[:, :, 0].T, A("poincare_v")),
            "crossing_tau": ((P, C), c_tau, A("crossing_tau")),
            "crossing_v": ((P, C), c_v, A("crossing_v")),
            "crossing_surface": ((P, C), c_surface, A("crossing_surface")),
            "crossing_direction": ((P, C), c_dir, A("crossing_direction")),
            "crossing_flank": ((P, C), c_flank, A("crossing_flank")),
            "kv_max": ((P,), kv_high, A("kv_max")),
            "kv_min": ((P,), kv_low, A("kv_min")),
            "backlash": ((P,), gaps, A("backlash")),
            "mesh_sign": ((P,), compiled.mesh_sign, A("mesh_sign")),
            "period": ((P,), np.array([m.period for m in motions]), A("period")),
            "impacts_drive": ((P,), np.array([m.impacts_drive for m in motions]), A("impacts_drive")),
            "impacts_back": ((P,), np.array([m.impacts_back for m in motions]), A("impacts_back")),
            "impact_state": ((P,), np.array([m.impact_state for m in motions]), A("impact_state")),
            "motion": ((P,), np.array([m.npq for m in motions], dtype=object), A("motion")),
            "motion_nti": ((P,), np.array([m.nti for m in motions], dtype=object), A("motion_nti")),
            "motion_kind": ((P,), np.array([m.kind.value for m in motions], dtype=object), A("motion_kind")),
            "status": ((), status.label, A("status")),
            "lyapunov": ((), lyap, A("lyapunov")),
            "transient_periods": ((), int(transient), A("transient_periods")),
            "record_periods": ((), int(periods), A("record_periods")),
            "steps_per_period": ((), int(n_steps), A("steps_per_period")),
            "final_state": ((schema.STATE,), rec.state[:, 0], A("final_state")),
        },
        coords={P: (P, pairs, schema.PAIR_ATTRS), schema.TAU: tau,
                schema.SAMPLE: (schema.SAMPLE, np.arange(rec.section_x.shape[0]), schema.SAMPLE_ATTRS),
                schema.STATE: (schema.STATE, schema.state_labels(compiled.coordinate_labels), schema.STATE_ATTRS)},
        attrs={**dataset_attrs(system), "omega": float(system["omega"]), "method": opts.method,
               "steps_per_period": int(n_steps), "transient_periods": int(transient),
               "recorded_periods": int(periods), "form": form, "period_tolerance": tol,
               "max_period": int(max_period), "lyapunov_tolerance": opts.lyapunov_tolerance,
               "crossings_truncated": int(truncated), "status": status.label, "status_message": status.message,
               "kind": "simulate",
               **({"rtol": opts.value("rtol"), "atol": opts.value("atol"),
                   "locate_events": int(opts.value("locate_events"))} if opts.adaptive else {})},
    )
    ds["tau"].attrs = {"long_name": "dimensionless time tau = omega_n t", "units": "1"}
    return ds
