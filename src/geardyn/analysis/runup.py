"""`runup`: the input speed ramped through a range at a given rate, the response recorded.

The kernels integrate whole forcing periods at one mesh frequency per call. A ramp
omega(tau) = omega_start +- rate tau is therefore run as a chain of short segments, each
`periods_per_segment` (n) forcing periods long at a constant omega_k, the state carried
from one to the next:

* omega_k is the ramp's value at the segment's midpoint: with omega_0 the ramp at the
  segment's start, omega_k = (omega_0 + sqrt(omega_0^2 +- 4 pi n rate)) / 2 solves
  omega_k = omega_0 +- rate * (pi n / omega_k). The segment lasts 2 pi n / omega_k and
  the ramp's own phase integral over it, omega(mid) times that duration, is exactly
  2 pi n: the mesh angle theta = integral of omega dtau is exact at every segment boundary
  (and so the per-mesh phases psi carry over unchanged), and within a segment it
  differs from the ramp's by at most rate (pi n / omega)^2 / 2.
* The physical state (q, q') is continuous at a boundary. In the reduced coordinates
  the mesh rate x' = G q' - omega de/dtheta depends on omega, so x' is corrected by
  -(omega_new - omega_old) de/dtheta at the boundary (the full form needs nothing).
* The ramp is quasi-kinematic, as in a test rig with a speed-controlled motor: the mean
  speed is imposed, the torques stay balanced (the rigid rotation is not integrated).

As n shrinks (the default is one period) the chain converges to the continuous ramp;
tests/test_runup.py shows it against SciPy on the continuous ramp.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np
import xarray as xr

from geardyn import schema
from geardyn.analysis.attractor import omega_max
from geardyn.errors import GeardynInputError, require_callable, require_int, require_positive
from geardyn.integrate import STATUS_NAMES, STATUS_OK, run_fixed, steps_per_period
from geardyn.model.describe import dataset_attrs, engineering_units
from geardyn.model.files import as_system
from geardyn.model.reduced import transmission_error
from geardyn.model.states import initial_state

#: segments are at most this many in one run (memory and time guard)
MAX_SEGMENTS = 2_000_000


def ramp_schedule(omega_start: float, omega_stop: float, rate: float, periods_per_segment: int = 1) -> tuple:
    """(omega_k, tau_k) of every segment of a ramp: midpoint frequencies and start times.

    Parameters
    ----------
    omega_start, omega_stop : float
        Ramp ends (> 0); omega_stop < omega_start is a run-down.
    rate : float
        |d omega / d tau| (> 0).
    periods_per_segment : int
        Forcing periods per segment (>= 1).

    Returns
    -------
    omega, tau_start : numpy.ndarray
        Per segment; the last segment is the first whose start is at or past omega_stop's
        predecessor, so the ramp covers [omega_start, omega_stop].

    Raises
    ------
    GeardynInputError
        Bad ends, rate or segment length; a run-down too fast to reach omega_stop.

    Examples
    --------
    >>> w, t = ramp_schedule(1.0, 1.1, 0.01)
    >>> len(w), bool(np.all(np.diff(w) > 0))
    (2, True)
    >>> # the phase integral of the linear ramp over each segment is exactly 2 pi
    >>> round(float((1.0 + 0.01 * (t[0] + np.pi / w[0])) * 2 * np.pi / w[0] / (2 * np.pi)), 12)
    1.0
    """
    start = require_positive("omega_start", omega_start)
    stop = require_positive("omega_stop", omega_stop)
    r = require_positive("rate", rate)
    n = require_int("periods_per_segment", periods_per_segment, minimum=1)
    if start == stop:
        raise GeardynInputError("omega_stop", omega_stop, "must differ from omega_start (a ramp needs a range)")
    sign = 1.0 if stop > start else -1.0
    estimate = abs(stop**2 - start**2) / (4 * math.pi * n * r)
    if estimate > MAX_SEGMENTS:
        raise GeardynInputError("rate", rate, f"gives about {estimate:.3g} segments (more than {MAX_SEGMENTS}); "
                                "ramp faster or use more periods_per_segment")
    omegas, taus = [], []
    tau = 0.0
    while True:
        w0 = start + sign * r * tau
        if sign * (w0 - stop) >= 0:
            break
        disc = w0 * w0 + sign * 4 * math.pi * n * r
        if disc <= 0:
            raise GeardynInputError("rate", rate, f"is too fast for a run-down to omega = {stop:g} in segments of "
                                    f"{n} period(s): the ramp passes omega = 0 within one segment at omega = {w0:.4g}")
        w = 0.5 * (w0 + math.sqrt(disc))
        omegas.append(w)
        taus.append(tau)
        tau += 2 * math.pi * n / w
    return np.array(omegas), np.array(taus)


def runup(system, omega_start: float | None = None, omega_stop: float | None = None, rate: float = 1e-4, *,
          rpm_start: float | None = None, rpm_stop: float | None = None, periods_per_segment: int = 1,
          form: str = "reduced", settle: int | None = None, samples_per_period: int | None = None,
          resolution: float | None = None, spectrum_window: float | None = None, windows: int = 200, state=None,
          options=None, throw: bool = False,
          progress: Callable[[int, int], None] | None = None, **overrides) -> xr.Dataset:
    """Ramp the mesh frequency from omega_start to omega_stop at `rate` and record the response.

    Parameters
    ----------
    system : DimensionlessSystem or str
        The gear system (or a preset name / gear-train file).
    omega_start, omega_stop : float
        Dimensionless mesh frequencies at the ends; omega_stop < omega_start runs down.
    rpm_start, rpm_stop : float, optional
        The ends as shaft speeds of ``gear=`` (default: the input gear) in rpm, instead of
        omega_start / omega_stop (geardyn.units.omega_from_rpm).
    rate : float
        |d omega / d tau| > 0 (dimensionless; d Omega / dt = rate omega_n^2 in rad/s^2).
    periods_per_segment : int
        Forcing periods per constant-omega segment (the ramp's discretisation; 1 is finest).
    form : {"reduced", "full"}
        Coordinates integrated.
    settle : int
        Forcing periods at omega_start before the ramp (default 200; the run starts on
        that point's steady state, reached from the static equilibrium or `state`).
        The same as ``options.transient``.
    samples_per_period : int
        Series samples per forcing period (default 32, >= 4; the spectra reach
        (samples/2) x the highest mesh frequency).
    resolution : float
        Step bound h * max(omega_max, omega) <= resolution (default 0.2, as in simulate).
    spectrum_window : float, optional
        Length in tau of a spectrogram window (default: 16 periods at the lower speed).
    windows : int
        Spectrogram windows along the ramp (>= 1).
    state : array, optional
        Initial state (default: the static equilibrium).
    options : SolverOptions, optional
        The options object of every verb. A run-up uses ``method`` (``"rk4"`` or
        ``"rk38"``; the adaptive ``"dopri5"`` is refused), ``steps_per_period``,
        ``resolution``, ``min_steps``, ``transient`` (= `settle`) and
        ``samples_per_period``; any other field given warns
        (:class:`~geardyn.options.GeardynOptionWarning`) and has no effect. A field given
        both here and as a keyword is refused.
    throw : bool
        Raise :class:`~geardyn.schema.RunFailed` when the ramp stopped on a failed
        segment (``attrs['status']`` other than ``"ok"``) instead of returning it.
    progress : callable(done, total), optional
        Called after every segment.
    **overrides
        Dimensionless parameters by name, and the operating point in engineering units:
        ``gear=`` (of the rpm ends), ``torque=`` (N m of ``torque_gear=``, default the input
        gear), ``backlash_um=`` (geardyn.units.engineering_keywords).

    Returns
    -------
    xarray.Dataset
        Per segment (coordinate ``omega``, with ``rpm`` when the input gear's teeth are
        known): the envelope ``x_max``/``x_min`` and ``kv_max``/``kv_min`` of every mesh,
        impacts per segment and per revolution of the input gear; the series ``series_x``,
        ``series_kv`` against ``series_tau``; spectrograms ``spectrum_x``, ``spectrum_kv``
        (pair, window, frequency) with the mesh orders in ``attrs['orders']``.

    Raises
    ------
    GeardynInputError
        Bad ramp ends, rate, segment length, sample count, options or parameter.
    RunFailed
        With ``throw=True``, when a segment failed (diverged).

    Examples
    --------
    >>> import geardyn
    >>> ds = geardyn.runup(geardyn.load("single-pair"), 0.5, 0.52, rate=1e-3, settle=20)
    >>> ds.sizes["segment"], ds.attrs["status"]
    (2, 'ok')
    """
    from geardyn.integrate import STATUS_DIVERGED
    from geardyn.units import engineering_keywords, omega_from_rpm

    system = as_system(system)
    if "rpm" in overrides:
        raise GeardynInputError("rpm", overrides["rpm"], "a run-up has two speeds: give rpm_start and rpm_stop")
    system, _, overrides, gear, *_ = engineering_keywords(system, overrides)      # gear=, torque=, backlash_um=
    ends = []
    for name, omega, rpm_name, rpm in (("omega_start", omega_start, "rpm_start", rpm_start),
                                        ("omega_stop", omega_stop, "rpm_stop", rpm_stop)):
        if rpm is not None and omega is not None:
            raise GeardynInputError(rpm_name, rpm, f"conflicts with {name} ({omega}): give each end once, in rpm "
                                    "or as omega")
        if rpm is None and omega is None:
            raise GeardynInputError(name, None, f"give {name} (omega) or {rpm_name} (rpm)")
        ends.append(float(omega_from_rpm(system, rpm, gear, field=rpm_name)) if rpm is not None else omega)
    omega_start, omega_stop = ends
    if "omega" in overrides:
        raise GeardynInputError("omega", overrides["omega"], "is set by the ramp (omega_start -> omega_stop)")
    if overrides:
        system = system.with_params(**overrides)
    if form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    method, settle, samples_per_period, resolution, min_steps, fixed_steps = runup_options(
        options, settle, samples_per_period, resolution)
    spp = require_int("samples_per_period", samples_per_period, minimum=4)
    settle = require_int("settle", settle, minimum=0)
    windows = require_int("windows", windows, minimum=1)
    res = require_positive("resolution", resolution)
    require_callable("progress", progress)
    if spectrum_window is not None:
        require_positive("spectrum_window", spectrum_window)
    omegas, taus = ramp_schedule(omega_start, omega_stop, rate, periods_per_segment)
    n = int(periods_per_segment)
    start_system = system.with_params(omega=float(omega_start))
    cs = start_system.compile(form)
    column = cs.column.copy()
    fastest = omega_max(system)
    y = initial_state(start_system, form) if state is None else np.asarray(state, dtype=float).copy()
    if y.shape != (2 * cs.n_coord,) or not np.isfinite(y).all():
        raise GeardynInputError("state", np.shape(y), f"must be {2 * cs.n_coord} finite numbers ({form} form)")
    mesh_rate_rows = cs.n_coord + cs.te_accel_coord if cs.kind == "reduced" else None

    def steps(w):
        k = fixed_steps or steps_per_period(w, fastest, res, min_steps)
        return int(spp * math.ceil(k / spp))

    wall = time.perf_counter()
    if settle:
        column[cs.layout.omega] = float(omega_start)
        pre = run_fixed(cs, column[:, None], y[:, None], settle, steps(float(omega_start)), method=method)
        y = pre.state[:, 0].copy()
    nm, S = cs.n_mesh, len(omegas)
    x_max, x_min = np.full((S, nm), np.nan), np.full((S, nm), np.nan)
    kv_max, kv_min = np.full((S, nm), np.nan), np.full((S, nm), np.nan)
    imp_d, imp_b = np.zeros((S, nm), dtype=np.int64), np.zeros((S, nm), dtype=np.int64)
    series_tau = np.full(S * n * spp, np.nan)
    series_x, series_kv = np.full((S * n * spp, nm), np.nan), np.full((S * n * spp, nm), np.nan)
    status, done = "ok", 0
    previous = float(omega_start)
    column[cs.layout.omega] = previous
    for k, (w, tau) in enumerate(zip(omegas, taus)):
        old_rate = transmission_error(cs, column, 0.0)[1] if mesh_rate_rows is not None else None
        column[cs.layout.omega] = w
        if mesh_rate_rows is not None:          # the physical rate q' is continuous, x' = G q' - omega e_theta
            y[mesh_rate_rows] += transmission_error(cs, column, 0.0)[1] - old_rate
        ns = steps(w)
        run = run_fixed(cs, column[:, None], y[:, None], n, ns, method=method, series_stride=ns // spp, extremes=True)
        if run.status[0] != STATUS_OK or not np.isfinite(run.state).all():
            status = STATUS_NAMES[int(run.status[0])] if run.status[0] != STATUS_OK else STATUS_NAMES[STATUS_DIVERGED]
            break
        y = run.state[:, 0].copy()
        x_max[k], x_min[k] = run.mesh_x_max[:, 0], run.mesh_x_min[:, 0]
        kv_max[k], kv_min[k] = run.kv_max[:, :, 0].max(axis=0), run.kv_min[:, :, 0].min(axis=0)
        imp_d[k], imp_b[k] = run.impacts_drive[:, :, 0].sum(axis=0), run.impacts_back[:, :, 0].sum(axis=0)
        rows = slice(k * n * spp, (k + 1) * n * spp)
        series_tau[rows] = tau + run.series_tau[:-1, 0]
        series_x[rows] = run.series_x[:-1, :, 0]
        series_kv[rows] = run.series_kv[:-1, :, 0]
        done = k + 1
        if progress is not None:
            progress(done, S)
    wall = time.perf_counter() - wall
    ds = _dataset(system, cs, form, omegas, taus, n, float(rate), float(omega_start), float(omega_stop), spp,
                  x_max, x_min, kv_max, kv_min, imp_d, imp_b, series_tau, series_x, series_kv, status, done,
                  spectrum_window, windows, wall)
    ds.attrs.update(method=method, status_message=schema.Status.from_name(status).message)
    schema.conform(ds, "runup")
    if throw and status != "ok":
        raise schema.RunFailed(schema.Status.from_name(status), f"segment {done}, omega = {float(omegas[done]):.6g}")
    return ds


#: the SolverOptions fields a run-up uses (any other field given warns)
RUNUP_FIELDS = ("steps_per_period", "resolution", "min_steps", "transient", "samples_per_period")
RUNUP_DEFAULTS = {"transient": 200, "samples_per_period": 32, "resolution": 0.2}


def runup_options(options, settle=None, samples_per_period=None, resolution=None):
    """(method, settle, samples_per_period, resolution, min_steps, steps_per_period) of a run-up.

    Parameters
    ----------
    options : SolverOptions or None
        The options object; the fields of :data:`RUNUP_FIELDS` and ``method`` apply.
    settle, samples_per_period, resolution : optional
        The keywords of :func:`runup` (None: from `options`, else the default).

    Returns
    -------
    tuple
        method, settle periods, samples per period, resolution, min_steps,
        steps_per_period (None: automatic from the resolution).

    Raises
    ------
    GeardynInputError
        ``options`` not a SolverOptions, the adaptive method, or a field given twice.

    Examples
    --------
    >>> from geardyn.options import SolverOptions
    >>> runup_options(SolverOptions(method="rk38", transient=50), samples_per_period=16)
    ('rk38', 50, 16, 0.2, 64, None)
    """
    import warnings

    from geardyn.integrate import MIN_STEPS_PER_PERIOD
    from geardyn.options import GeardynOptionWarning, SolverOptions

    if options is None:
        options = SolverOptions()
    if not isinstance(options, SolverOptions):
        raise GeardynInputError("options", type(options).__name__, "must be a geardyn.SolverOptions")
    if options.adaptive:
        raise GeardynInputError("method", options.method, "a run-up integrates whole forcing periods of fixed steps; "
                                "use method 'rk4' or 'rk38'")
    given = options.given()
    keywords = {"transient": ("settle", settle), "samples_per_period": ("samples_per_period", samples_per_period),
                "resolution": ("resolution", resolution)}
    values = {}
    for field, (keyword, value) in keywords.items():
        if value is not None and field in given:
            raise GeardynInputError(keyword, value, f"is given twice (also options.{field} = {given[field]!r})")
        values[field] = value if value is not None else given.get(field, RUNUP_DEFAULTS[field])
    for name, value in given.items():
        if name not in RUNUP_FIELDS:
            warnings.warn(f"{name} = {value!r} does not apply to runup (a ramp of fixed-step segments: "
                          f"{', '.join(RUNUP_FIELDS)}); it is ignored", GeardynOptionWarning, stacklevel=3)
    return (options.method, values["transient"], values["samples_per_period"], values["resolution"],
            given.get("min_steps", MIN_STEPS_PER_PERIOD), given.get("steps_per_period"))


def spectrogram(tau: np.ndarray, values: np.ndarray, window: float, count: int, dt: float):
    """Short-time amplitude spectra of a nonuniformly sampled series.

    The series is interpolated (cubic spline) onto a uniform grid of step dt, cut into `count` windows of
    length `window` (Hann-weighted, centres evenly spread, overlapping as needed) and
    each window's one-sided amplitude spectrum taken (a sinusoid of amplitude A gives A).

    Parameters
    ----------
    tau : numpy.ndarray
        Sample times, increasing.
    values : numpy.ndarray
        Samples (len(tau),).
    window : float
        Window length (units of tau).
    count : int
        Number of windows.
    dt : float
        Uniform resampling step.

    Returns
    -------
    centres : numpy.ndarray
        Window centre times (count,).
    frequency : numpy.ndarray
        Angular frequencies (rad per unit tau).
    amplitude : numpy.ndarray
        (count, frequency) amplitude spectra.

    Examples
    --------
    >>> t = np.linspace(0, 200, 4001)
    >>> c, f, a = spectrogram(t, 0.3 * np.cos(2.0 * t), 100.0, 3, 0.05)
    >>> round(float(f[np.argmax(a[1])]), 1), bool(abs(a[1].max() - 0.3) < 0.015)
    (2.0, True)
    """
    m = max(int(round(window / dt)), 8)
    span = tau[-1] - tau[0]
    if span < m * dt:
        m = max(int(span / dt), 8)
    grid_len = int(span / dt) + 1
    grid = tau[0] + dt * np.arange(grid_len)
    from scipy.interpolate import CubicSpline

    # cubic: the images of linear interpolation (at the sampling rate +- f) fall off as f^4, not f^2
    uniform = CubicSpline(tau, values)(np.clip(grid, tau[0], tau[-1]))
    starts = np.linspace(0, max(grid_len - m, 0), count).round().astype(int)
    hann = np.hanning(m)
    scale = 2.0 / hann.sum()
    frames = np.stack([uniform[s: s + m] for s in starts])
    frames = frames - frames.mean(axis=1, keepdims=True)
    if frames.shape[1] < m:
        frames = np.pad(frames, ((0, 0), (0, m - frames.shape[1])))
    amplitude = np.abs(np.fft.rfft(frames * hann[None, :], axis=1)) * scale
    frequency = 2 * np.pi * np.fft.rfftfreq(m, dt)
    centres = grid[starts] + 0.5 * m * dt
    return centres, frequency, amplitude


def _dataset(system, cs, form, omegas, taus, n, rate, start, stop, spp, x_max, x_min, kv_max, kv_min, imp_d, imp_b,
             series_tau, series_x, series_kv, status, done, spectrum_window, windows, wall):
    units = engineering_units(system)
    rpm_per_omega = units["input_rpm_per_omega"]
    t = system.train
    ref = t.mesh(t.reference_mesh)
    teeth = t.gear(ref.gear_a).teeth
    pairs = list(cs.mesh_labels)
    keep = np.isfinite(series_tau)
    st, sx, skv = series_tau[keep], series_x[keep], series_kv[keep]
    low = min(start, stop)
    window = float(spectrum_window) if spectrum_window is not None else 16 * 2 * np.pi / low
    if window <= 0 or not math.isfinite(window):
        raise GeardynInputError("spectrum_window", spectrum_window, "must be a positive length in tau")
    ds_vars: dict = {}
    if st.size >= 16:
        dt = 2 * np.pi / (max(start, stop) * spp)
        spec_x, spec_kv = [], []
        for j in range(len(pairs)):
            centres, freq, ax = spectrogram(st, sx[:, j], window, windows, dt)
            spec_x.append(ax)
            spec_kv.append(spectrogram(st, skv[:, j], window, windows, dt)[2])
        w_centre = np.interp(centres, taus + np.pi * n / omegas, omegas)
        win_coords = {"window_tau": ("window", centres, {"units": "1", "long_name": "window centre time tau"}),
                      "window_omega": ("window", w_centre, {"units": "1", "long_name": "mesh frequency at the centre"}),
                      "window_rpm": ("window", w_centre * rpm_per_omega, {"units": "rpm",
                                                                         "long_name": "input speed at the centre"})}
        freq_coords = {"frequency": ("frequency", freq, {"units": "1", "long_name": "angular frequency / omega_n"}),
                       "frequency_hz": ("frequency", freq * system.omega_n / (2 * np.pi), {"units": "Hz"})}
        ds_vars["spectrum_x"] = ((schema.PAIR, "window", "frequency"), np.array(spec_x),
                                 {"units": "1", "long_name": "amplitude spectrum of the mesh deformation x"})
        ds_vars["spectrum_kv"] = ((schema.PAIR, "window", "frequency"), np.array(spec_kv),
                                  {"units": "1", "long_name": "amplitude spectrum of K_v"})
    else:
        win_coords, freq_coords = {}, {}
    per_rev = float(teeth) if teeth else float("nan")
    periods = float(n)
    seg_status = np.array([schema.Status.OK.label] * done + [status] * (done < len(omegas))
                          + [schema.PENDING] * (len(omegas) - done - 1), dtype=object)
    ds_vars.update({
        "status": (("segment",), seg_status, {"long_name": "ok, or why the segment failed (pending: not run)"}),
        "x_max": (("segment", schema.PAIR), x_max, {"units": "1", "long_name": "largest mesh deformation x (envelope)"}),
        "x_min": (("segment", schema.PAIR), x_min, {"units": "1", "long_name": "smallest mesh deformation x (envelope)"}),
        "kv_max": (("segment", schema.PAIR), kv_max, {"units": "1", "long_name": "largest K_v in the segment"}),
        "kv_min": (("segment", schema.PAIR), kv_min, {"units": "1", "long_name": "smallest K_v in the segment"}),
        "impacts_drive": (("segment", schema.PAIR), imp_d, {"units": "1", "long_name": "drive-flank impacts in the segment"}),
        "impacts_back": (("segment", schema.PAIR), imp_b, {"units": "1", "long_name": "back-flank impacts in the segment"}),
        "impacts_drive_per_rev": (("segment", schema.PAIR), imp_d / periods * per_rev,
                                  {"units": "1/rev", "long_name": "drive-flank impacts per revolution of the input gear"}),
        "impacts_back_per_rev": (("segment", schema.PAIR), imp_b / periods * per_rev,
                                 {"units": "1/rev", "long_name": "back-flank impacts per revolution of the input gear"}),
        "series_x": (("time", schema.PAIR), sx, {"units": "1", "long_name": "mesh deformation x"}),
        "series_kv": (("time", schema.PAIR), skv, {"units": "1", "long_name": "dynamic load coefficient K_v"}),
    })
    coords = {"segment": ("segment", np.arange(len(omegas)), {"long_name": "ramp segment"}),
              "omega": ("segment", omegas, {"units": "1", "long_name": "mesh frequency of the segment (ramp midpoint)"}),
              "rpm": ("segment", omegas * rpm_per_omega, {"units": "rpm", "long_name": "input gear speed"}),
              "tau_start": ("segment", taus, {"units": "1", "long_name": "segment start time tau"}),
              schema.PAIR: (schema.PAIR, pairs, schema.PAIR_ATTRS),
              "series_tau": ("time", st, {"units": "1", "long_name": "time tau of the series samples"}),
              **win_coords, **freq_coords}
    ds = xr.Dataset(ds_vars, coords=coords)
    attrs = dataset_attrs(system)
    sign = "up" if stop > start else "down"
    attrs.update(kind="runup", direction=sign, omega_start=start, omega_stop=stop, rate=rate,
                 rate_units="d omega / d tau", rate_rad_per_s2=rate * system.omega_n**2,
                 rate_rpm_per_s=rate * system.omega_n * rpm_per_omega, periods_per_segment=n,
                 samples_per_period=spp, form=form, status=status, segments_done=done,
                 spectrum_window=window, orders=np.arange(1, 6), natural_frequencies=system.natural_frequencies(),
                 wall_seconds=wall, input_teeth=int(teeth) if teeth else 0,
                 ramp="chain of constant-omega segments, each periods_per_segment forcing periods at the "
                      "ramp's midpoint frequency; mesh angle exact at every boundary (docs/runup.md)")
    ds.attrs.update(attrs)
    return ds
