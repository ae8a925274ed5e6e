"""Periodic orbits by Newton shooting on the n-fold stroboscopic map, with Floquet stability.

An n-periodic orbit is a fixed point of the map Phi = P^n, P the map over one forcing
period (sigma_n to sigma_n). Newton's method solves Phi(y) - y = 0 with the Jacobian
M - I, M = dPhi/dy the monodromy matrix, whose eigenvalues are the Floquet
multipliers. The right-hand side is continuous at the clearance surfaces (the dead
zone has a kink, not a jump), so a transversal crossing needs no saltation matrix;
a tangential contact (grazing) is what `clearance_distance` detects.

Everything is computed in the reduced form (Eq. 11): it has no rigid-rotation mode,
hence no trivial multiplier at +1.

Two small functions isolate what the engine will provide (issue 8):

- `monodromy(...)`: today central finite differences of the stroboscopic map, all 2n
  perturbed columns as one `run_adaptive` ensemble (DOP5, events located, tight rtol);
- `orbit_extremes(...)`: today the turning points of each mesh deformation and bearing
  coordinate from a dense-output series, refined inside the sample interval by the
  cubic Hermite interpolant of x and x'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
import xarray as xr

from geardyn.analysis.classify import label_npq, label_nti, impact_state
from geardyn.errors import GeardynInputError, require_finite, require_positive
from geardyn.integrate import run_adaptive, run_fixed, steps_per_period
from geardyn.threads import shared_pool
from geardyn.model.compiled import CompiledSystem
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.schema import RunFailed, Status, raise_on_failure

FORM = "reduced"


@dataclass(frozen=True)
class ShootingOptions:
    """Accuracy and effort of the shooting (all times in forcing periods).

    rtol, atol: DOP5 tolerances of every stroboscopic map (events located).
    tolerance: Newton stops when max |Phi(y) - y| <= tolerance (1 + max |y|).
    fd_step: relative step of the finite-difference monodromy (central differences).
    samples_per_period: dense samples per forcing period of the orbit series (extremes).
    transient: forcing periods simulated (fixed-step RK4) to settle a start without guess.
    max_iterations: Newton iterations at most.
    parallel: spread the ensemble members over all cores (same numbers).
    """

    rtol: float = 1e-11
    atol: float = 1e-13
    tolerance: float = 1e-10
    fd_step: float = 1e-6
    samples_per_period: int = 256
    transient: int = 200
    max_iterations: int = 20
    parallel: bool = False

    def __post_init__(self):
        for name in ("rtol", "atol", "tolerance", "fd_step"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise GeardynInputError(name, value, "must be a positive number")
        for name in ("samples_per_period", "max_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise GeardynInputError(name, value, "must be a positive integer")
        if isinstance(self.transient, bool) or not isinstance(self.transient, (int, np.integer)) or self.transient < 0:
            raise GeardynInputError("transient", self.transient, "must be a non-negative integer")
        if self.samples_per_period < 8:
            raise GeardynInputError("samples_per_period", self.samples_per_period, "must be >= 8")


#: the fields of the options object of every verb (geardyn.SolverOptions) that shooting uses
SHOOTING_FIELDS = ("rtol", "atol", "transient", "samples_per_period")


def shooting_options(options, stacklevel: int = 3) -> ShootingOptions:
    """ShootingOptions from None, a ShootingOptions, a dict of its fields or a SolverOptions.

    A :class:`geardyn.SolverOptions` (the options object of every verb) must name
    ``method="dopri5"`` (the stroboscopic maps are DOP5 runs); its ``rtol``, ``atol``,
    ``transient`` and ``samples_per_period`` apply (fields left at None keep the
    shooting defaults), and any other field given warns (GeardynOptionWarning) and has
    no effect. The Newton settings (``tolerance``, ``fd_step``, ``max_iterations``) are
    ShootingOptions fields.

    Parameters
    ----------
    options : None, ShootingOptions, dict or SolverOptions
        The settings.
    stacklevel : int
        Of the warnings (the caller of the verb).

    Returns
    -------
    ShootingOptions
        The shooting settings.

    Raises
    ------
    GeardynInputError
        An unknown field, a SolverOptions with a fixed-step method, or another type.

    Examples
    --------
    >>> from geardyn.options import SolverOptions
    >>> shooting_options(SolverOptions(method="dopri5", rtol=1e-10)).rtol
    1e-10
    """
    from geardyn.options import GeardynOptionWarning, SolverOptions

    if options is None:
        return ShootingOptions()
    if isinstance(options, ShootingOptions):
        return options
    if isinstance(options, SolverOptions):
        if options.method != "dopri5":
            raise GeardynInputError("method", options.method, "periodic orbits are found by Newton shooting on DOP5 "
                                    "stroboscopic maps; give SolverOptions(method='dopri5', ...) or ShootingOptions")
        given = options.given()
        import warnings

        for name, value in given.items():
            if name not in SHOOTING_FIELDS:
                warnings.warn(f"{name} = {value!r} does not apply to periodic orbits (shooting uses "
                              f"{', '.join(SHOOTING_FIELDS)}); it is ignored", GeardynOptionWarning,
                              stacklevel=stacklevel)
        return ShootingOptions(**{k: given[k] for k in SHOOTING_FIELDS if k in given})
    if isinstance(options, dict):
        names = {f.name for f in fields(ShootingOptions)}
        for key in options:
            if key not in names:
                raise GeardynInputError("options", key, "unknown; valid: " + ", ".join(sorted(names)))
        return ShootingOptions(**options)
    raise GeardynInputError("options", type(options).__name__, "must be a dict or ShootingOptions")


def check_period(period) -> int:
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise GeardynInputError("period", period, "must be a positive integer (forcing periods)")
    return int(period)


# ------------------------------------------------------------------ parameters by name
def set_parameter(system: DimensionlessSystem, name: str, value: float) -> DimensionlessSystem:
    """system.with_params(name=value); a torque f_mg scales every torque (balance kept)."""
    if name.startswith("f_m") and name in system.params:
        current = system[name]
        if current == 0:
            raise GeardynInputError(name, value, "cannot be continued from 0 (the balance scales every torque)")
        factor = float(value) / current
        return system.with_params(**{k: v * factor for k, v in system.params.items() if k.startswith("f_m")})
    return system.with_params(**{name: float(value)})


def parameter_column(system: DimensionlessSystem, name: str, value: float) -> np.ndarray:
    """Parameter column of the reduced form with `name` set to `value`.

    A damping ratio (``xi_*``) may be negative here: the column is linear in it, so it is
    extended below 0 along that line (`damping_basis`). This is the continuation's
    mathematical extension (a branch may pass a Neimark-Sacker point where a modal
    damping changes sign); `DimensionlessSystem.with_params` and the gear-train files
    still refuse a negative damping.
    """
    if name == "omega":
        column = system.compile(FORM).column.copy()
        column[0] = require_positive("omega", value)
        return column
    if is_damping(system, name) and require_finite(name, value) < 0:
        c0, dc = damping_basis(system, name)
        return c0 + float(value) * dc
    return set_parameter(system, name, value).compile(FORM).column.copy()


def is_damping(system: DimensionlessSystem, name: str) -> bool:
    """True for an independent damping ratio (xi_n<j>, xi_<gear><axis>)."""
    return isinstance(name, str) and name.startswith("xi_") and name in system.params


def damping_basis(system: DimensionlessSystem, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(column at name = 0, d column / d name) of a damping ratio, checked to be linear.

    Raises GeardynInputError if the reduced form's column is not linear in it (then no
    negative value can be continued).
    """
    c0, c1, c2 = (set_parameter(system, name, v).compile(FORM).column for v in (0.0, 1.0, 2.0))
    dc = c1 - c0
    if not np.allclose(c2 - c0, 2 * dc, rtol=1e-12, atol=1e-15):
        raise GeardynInputError(name, "< 0", "must be >= 0 (the model's column is not linear in it)")
    return c0.copy(), dc


#: parameter families whose reduced-form column is affine in them (omega, clearances, damping
#: ratios, transmission-error amplitudes); `affine_columns` checks it numerically before use
AFFINE_FAMILIES = ("omega", "b", "b_", "xi_", "e_m")
_AFFINE_CACHE: dict = {}


def _expanded(system: DimensionlessSystem, name: str) -> list[str]:
    from geardyn.model.dimensionless import ALIASES

    if name in ALIASES:
        return [f"{ALIASES[name]}{m.key}" for m in system.train.meshes]
    return [name]


def affine_columns(system: DimensionlessSystem, names: tuple) -> tuple[np.ndarray, np.ndarray] | None:
    """(c0, D) such that the reduced form's column with `names` set to p is c0 + D @ p, or None.

    Only for the families of `AFFINE_FAMILIES`, and only once it is checked: the column at
    the current values, one step along each parameter, two steps along each and one step
    along all at once must lie on one affine map (to 1e-12). A continuation in such
    parameters then builds its columns without recompiling the system at every trial
    value (which cost more than the integrations in `bifurcation_curve`). Cached per
    system and names.
    """
    names = tuple(names)
    key = (id(system), names)
    hit = _AFFINE_CACHE.get(key)
    if hit is not None and hit[0] is system:
        return hit[1]
    out = None
    if all(n == "omega" or (n.startswith(AFFINE_FAMILIES) and (n in system.params or n == "b")) for n in names) \
            and len(set(names)) == len(names):
        try:
            v = np.array([float(system[n]) for n in names])
            d = 0.25 * np.maximum(1.0, np.abs(v))

            def col(p):
                target = system
                for n, x in zip(names, p):
                    target = set_parameter(target, n, float(x))
                return target.compile(FORM).column.copy()

            c = col(v)
            D = np.empty((c.size, len(names)))
            ok = True
            for i in range(len(names)):
                e = np.zeros(len(names))
                e[i] = d[i]
                D[:, i] = (col(v + e) - c) / d[i]
                ok &= np.allclose(col(v + 2 * e), c + 2 * d[i] * D[:, i], rtol=1e-12, atol=1e-14)
            ok &= np.allclose(col(v + d), c + D @ d, rtol=1e-12, atol=1e-14)
            if ok:
                out = (c - D @ v, D)
        except (GeardynInputError, KeyError, ValueError):
            out = None
    if len(_AFFINE_CACHE) > 32:
        _AFFINE_CACHE.clear()
    _AFFINE_CACHE[key] = (system, out)
    return out


def check_continuation_value(system: DimensionlessSystem, name: str, value: float) -> float:
    """The rule of `name` without building a system (omega > 0; a damping ratio may be < 0)."""
    if name == "omega":
        return require_positive("omega", value)
    number = require_finite(name, value)
    if is_damping(system, name):
        return number
    for full in _expanded(system, name):
        try:
            system._validate(full, number)
        except GeardynInputError as exc:
            raise GeardynInputError(name, value, exc.rule) from None
    return number


def check_parameter_value(system: DimensionlessSystem, name: str, value: float) -> float:
    """Validate a continuation end: as `set_parameter`, except that a damping ratio may be < 0."""
    if is_damping(system, name):
        number = require_finite(name, value)
        set_parameter(system, name, abs(number))
        return number
    set_parameter(system, name, value)
    return float(value)


# --------------------------------------------------------------------- the shooter
@dataclass(frozen=True)
class Surface:
    """One clearance surface: y = orientation * row(state) reaches gap."""

    label: str          # "12 drive", "12 back", "x1 +", "x1 -"
    element: str        # mesh label or bearing coordinate label
    kind: str           # "mesh" or "bearing"
    flank: str          # "drive", "back", "+", "-"
    row: int            # index into the probe rows (meshes first, then bearing coordinates)
    orientation: float  # +1 or -1


class Shooter:
    """Stroboscopic maps of one system (reduced form) for any parameter column."""

    def __init__(self, system: DimensionlessSystem, period: int = 1, options: ShootingOptions | None = None):
        self.system = system
        self.period = check_period(period)
        self.options = shooting_options(options)
        self.compiled = system.compile(FORM)
        self.n_state = 2 * self.compiled.n_coord
        self.probed = probe_system(self.compiled)
        cs = self.compiled
        sign = cs.mesh_sign
        surfaces = []
        for j, label in enumerate(cs.mesh_labels):
            surfaces.append(Surface(f"{label} drive", label, "mesh", "drive", j, float(sign[j])))
            surfaces.append(Surface(f"{label} back", label, "mesh", "back", j, -float(sign[j])))
        for i, c in enumerate(cs.bearing_coord):
            name = cs.coordinate_labels[int(c)]
            surfaces.append(Surface(f"{name} +", name, "bearing", "+", cs.n_mesh + i, 1.0))
            surfaces.append(Surface(f"{name} -", name, "bearing", "-", cs.n_mesh + i, -1.0))
        self.surfaces = tuple(surfaces)

    # gaps of every probe row (meshes then bearings), from a parameter column
    def gaps(self, column: np.ndarray) -> np.ndarray:
        lay = self.compiled.layout
        return np.concatenate([column[lay.block("mesh_gap")], column[lay.block("bearing_gap")]])

    def map(self, states: np.ndarray, columns: np.ndarray, n_periods: int | None = None):
        """Phi over n periods for an ensemble (states (n, M), columns (n_rows, M)): the run."""
        o = self.options
        P = self.period if n_periods is None else n_periods
        try:
            return run_adaptive(self.compiled, np.ascontiguousarray(columns), np.ascontiguousarray(states), P,
                                rtol=o.rtol, atol=o.atol, locate_events=True, parallel=o.parallel)
        except ZeroDivisionError:   # a wild Newton trial state (e.g. along a neutral direction)
            raise ShootingError("the integration failed (division by zero in the step control)",
                                Status.STEP_UNDERFLOW) from None

    def residual(self, y: np.ndarray, column: np.ndarray) -> np.ndarray:
        run = self.map(y[:, None], column[:, None])
        _check_status(run, "shooting")
        return run.state[:, 0] - y

    def jacobian(self, y: np.ndarray, column: np.ndarray, parameter_columns: tuple | None = None):
        """(Phi(y), M, dPhi/dp or None): see `monodromy`."""
        return monodromy(self, y, column, parameter_columns)

    def orbit_run(self, y: np.ndarray, column: np.ndarray, n_periods: int | None = None):
        """The orbit from y with the probe rows sampled: run on the probed system."""
        o = self.options
        P = self.period if n_periods is None else n_periods
        run = run_adaptive(self.probed, probe_columns(self.compiled, column[:, None]), y[:, None], P,
                           rtol=o.rtol, atol=o.atol, locate_events=True, samples_per_period=o.samples_per_period,
                           crossing_capacity=64 * P * (self.compiled.n_mesh + 1) + 64, parallel=o.parallel,
                           extremes=ENGINE_EXTREMES)
        _check_status(run, "orbit")
        return run


def _check_status(run, what: str):
    status = np.asarray(run.stats["status"])
    bad = status != 0
    if bad.any() or not np.isfinite(run.state).all():
        code = Status(int(status[bad][0])) if bad.any() else Status.DIVERGED    # non-finite: diverged
        raise ShootingError(f"{what}: the integration failed ({code.label}: {code.message})", code)


class ShootingError(RunFailed):
    """A periodic-orbit computation failed: a map's integration (divergence, max_steps,
    step underflow) or no orbit to start from (not converged).

    A :class:`geardyn.RunFailed`, whose ``status`` says why. Raised where there is no
    orbit to return (the settling run or a map integration failed, no orbit at the
    start of a branch); a Newton iteration that merely does not converge is reported in
    the result's ``status`` instead (``throw=True`` raises it).
    """

    def __init__(self, message: str, status: Status = Status.DIVERGED):
        RuntimeError.__init__(self, message)
        self.status = Status(status)
        self.where = ""
        self.count = 1


def probe_system(cs: CompiledSystem) -> CompiledSystem:
    """The compiled system with one force-free probe mesh per bearing coordinate.

    A probe row samples a bearing coordinate as if it were a mesh deformation (G row
    picks the coordinate, B row zero: no force), so the dense-output series carries the
    bearing motion too. Its gap is huge so that it adds no switching surface; the
    bearings' own surfaces are located as always.
    """
    nb = len(cs.bearing_coord)
    if nb == 0:
        return cs
    wg, wb = cs.G_idx.shape[1], cs.B_idx.shape[1]
    G_idx = np.zeros((nb, wg), dtype=np.int64)
    G_val = np.zeros((nb, wg))
    G_idx[:, 0] = cs.bearing_coord
    G_val[:, 0] = 1.0
    return replace(cs, mesh_labels=tuple(cs.mesh_labels) + tuple(f"probe {cs.coordinate_labels[int(c)]}"
                                                                   for c in cs.bearing_coord),
                   mesh_sign=np.concatenate([cs.mesh_sign, np.ones(nb)]),
                   G_idx=np.ascontiguousarray(np.concatenate([cs.G_idx, G_idx])),
                   G_val=np.ascontiguousarray(np.concatenate([cs.G_val, G_val])),
                   B_idx=np.ascontiguousarray(np.concatenate([cs.B_idx, np.zeros((nb, wb), dtype=np.int64)])),
                   B_val=np.ascontiguousarray(np.concatenate([cs.B_val, np.zeros((nb, wb))])),
                   te_accel_coord=np.concatenate([cs.te_accel_coord, -np.ones(nb, dtype=np.int64)]),
                   column=probe_columns(cs, cs.column[:, None])[:, 0])


PROBE_GAP = 1e300


def probe_columns(cs: CompiledSystem, columns: np.ndarray) -> np.ndarray:
    """Parameter columns of the probed system: unit stiffness, no damping, no TE, huge gap."""
    nb = len(cs.bearing_coord)
    if nb == 0:
        return np.ascontiguousarray(columns)
    lay = cs.layout
    M = columns.shape[1]
    probe = {"mesh_stiffness": 1.0, "mesh_damping": 0.0, "mesh_gap": PROBE_GAP, "mesh_variation": 0.0,
             "te_amplitude": 0.0, "phase_cos": 1.0, "phase_sin": 0.0}
    parts = [columns[:1]]
    for name in lay.names:
        part = columns[lay.block(name)]
        parts.append(part)
        if name in probe:
            parts.append(np.full((nb, M), probe[name]))
        elif name not in ("bearing_stiffness", "bearing_damping", "bearing_gap", "force"):
            parts.append(np.zeros((nb, M)))       # a harmonic coefficient block (one row per mesh): none
    return np.ascontiguousarray(np.concatenate(parts, axis=0))


# ------------------------------------------------------------ the two engine hooks
def _engine_option(name: str) -> bool:
    import inspect

    return name in inspect.signature(run_adaptive).parameters


#: the engine's variational equations (issue 8: run_adaptive(monodromy=True)) when present
ENGINE_MONODROMY = _engine_option("monodromy")
#: the engine's located extremes of every probe row (run_adaptive(extremes=True)) when present
ENGINE_EXTREMES = _engine_option("extremes")


def monodromy(shooter: Shooter, y: np.ndarray, column: np.ndarray, parameter_columns: tuple | None = None):
    """Phi(y), the monodromy matrix M = dPhi/dy and, if asked, dPhi/dp.

    With the engine's variational equations (`run_adaptive(monodromy=True)`, the Jacobian
    switching exactly at the located clearance events) M comes from them; otherwise from
    central differences of the stroboscopic map (`monodromy_fd`). dPhi/dp is always a
    central difference: `parameter_columns` = (column at p + dp, column at p - dp, dp), two
    more members of the same ensemble call.
    """
    if not ENGINE_MONODROMY:
        return monodromy_fd(shooter, y, column, parameter_columns)
    o = shooter.options
    side = None
    if parameter_columns is not None:
        # the two parameter members need no variational equations: a plain map of two members
        # (carrying the n x n tangent along would triple the cost), run on the other core while
        # this thread integrates the variational equations (the kernels release the GIL)
        c_plus, c_minus, h = parameter_columns
        # one thread for the integrations that run beside the variational equations
        side = shared_pool("geardyn-orbits", 1).submit(shooter.map, np.repeat(y[:, None], 2, axis=1), np.stack([c_plus, c_minus], axis=1))
    try:
        run = run_adaptive(shooter.compiled, np.ascontiguousarray(column[:, None]), np.ascontiguousarray(y[:, None]),
                           shooter.period, rtol=o.rtol, atol=o.atol, locate_events=True, parallel=o.parallel,
                           monodromy=True)
    except ZeroDivisionError:
        if side is not None:
            side.exception()
        raise ShootingError("the integration failed (division by zero in the step control)",
                            Status.STEP_UNDERFLOW) from None
    finally:
        pm = side.result() if side is not None else None
    _check_status(run, "shooting")
    dp = None
    if pm is not None:
        _check_status(pm, "shooting")
        dp = (pm.state[:, 0] - pm.state[:, 1]) / (2 * h)
    return run.state[:, 0].copy(), np.array(run.monodromy[:, :, 0]), dp




def monodromy_fd(shooter: Shooter, y: np.ndarray, column: np.ndarray, parameter_columns: tuple | None = None):
    """Central finite-difference monodromy (also the test oracle once the engine's lands)."""
    n = y.size
    h = shooter.options.fd_step * np.maximum(1.0, np.abs(y))
    states = np.repeat(y[:, None], 2 * n + 1, axis=1)
    idx = np.arange(n)
    states[idx, 1 + idx] += h
    states[idx, 1 + n + idx] -= h
    columns = np.repeat(column[:, None], 2 * n + 1, axis=1)
    if parameter_columns is not None:
        c_plus, c_minus, _ = parameter_columns
        states = np.concatenate([states, y[:, None], y[:, None]], axis=1)
        columns = np.concatenate([columns, c_plus[:, None], c_minus[:, None]], axis=1)
    run = shooter.map(states, columns)
    _check_status(run, "shooting")
    Y = run.state
    M = (Y[:, 1:1 + n] - Y[:, 1 + n:1 + 2 * n]) / (2 * h[None, :])
    dp = None
    if parameter_columns is not None:
        dp = (Y[:, -2] - Y[:, -1]) / (2 * parameter_columns[2])
    return Y[:, 0].copy(), M, dp


def orbit_extremes(shooter: Shooter, y: np.ndarray, column: np.ndarray):
    """Turning points of every probe row (mesh deformations, bearing coordinates) over the orbit.

    Returns (run, rows) with rows[r] = (tau, value, kind) arrays of the local extrema of
    row r, kind +1 maximum / -1 minimum, refined on the cubic Hermite interpolant of the
    dense samples of x and x' (error O(h^4) away from the kinks).
    """
    run = shooter.orbit_run(y, column)
    tau = run.series_tau[:, 0]
    x = run.series_x[:, :, 0]
    v = run.series_v[:, :, 0]
    rows = [_turning_points(tau, x[:, r], v[:, r]) for r in range(x.shape[1])]
    if run.mesh_x_min is not None:
        rows = [_with_engine_extremes(row, run, r) for r, row in enumerate(rows)]
    return run, rows


def _with_engine_extremes(row, run, r: int):
    """A row's turning points with its overall minimum and maximum taken from the engine
    (`run_adaptive(extremes=True)`: located on the step's continuous extension) instead of
    the sampled Hermite refinement."""
    t, x, kind = (np.array(a) for a in row)
    for value, when, k in ((float(run.mesh_x_max[r, 0]), float(run.mesh_x_max_tau[r, 0]), 1),
                           (float(run.mesh_x_min[r, 0]), float(run.mesh_x_min_tau[r, 0]), -1)):
        if not np.isfinite(value):
            continue
        same = np.flatnonzero(kind == k)
        if same.size:
            i = same[np.argmax(x[same])] if k == 1 else same[np.argmin(x[same])]
            # the sampled turning point of the overall extreme is replaced (a kink or a
            # monotone run has none: the engine's value is added)
            if (k == 1 and value >= x[i] - 1e-6 * (1 + abs(value))) or (k == -1 and value <= x[i] + 1e-6 * (1 + abs(value))):
                t[i], x[i] = when, value
                continue
        t, x, kind = np.append(t, when), np.append(x, value), np.append(kind, k)
    return t, x, kind


def _turning_points(tau, x, v):
    """Local extrema of x(t) on uniform samples of x and x' (cubic Hermite refinement)."""
    h = tau[1] - tau[0]
    v0, v1 = v[:-1], v[1:]
    is_max = (v0 > 0) & (v1 <= 0)
    is_min = (v0 < 0) & (v1 >= 0)
    idx = np.flatnonzero(is_max | is_min)
    out_t = np.empty(idx.size)
    out_x = np.empty(idx.size)
    for k, i in enumerate(idx):
        # Hermite cubic on s in [0, 1]: p(s) = ((a s + b) s + c) s + x0, p'(0) = m0, p'(1) = m1
        x0, x1, m0, m1 = x[i], x[i + 1], v[i] * h, v[i + 1] * h
        a = 2 * x0 - 2 * x1 + m0 + m1
        b = -3 * x0 + 3 * x1 - 2 * m0 - m1
        s = _root_in_unit(3 * a, 2 * b, m0, m1)
        out_t[k] = tau[i] + s * h
        out_x[k] = ((a * s + b) * s + m0) * s + x0
    return out_t, out_x, np.where(is_max[idx], 1, -1)


def _root_in_unit(A, B, C, end_value):
    """The root in [0, 1] of A s^2 + B s + C, which changes sign there (C, end_value)."""
    lo, hi = 0.0, 1.0
    if end_value == 0:
        return 1.0
    s = C / (C - end_value)            # secant start
    for _ in range(60):                 # safeguarded Newton
        f = (A * s + B) * s + C
        if f == 0:
            return s
        if (f > 0) == (C > 0):
            lo = s
        else:
            hi = s
        d = 2 * A * s + B
        step = s - f / d if d != 0 else 0.5 * (lo + hi)
        s = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo < 1e-15:
            break
    return s


def clearance_distances(shooter: Shooter, rows, column: np.ndarray):
    """Signed distance of the orbit's nearest turning point to every clearance surface.

    For a surface y = s x reaching the gap c, a minimum of y has distance y_min - c and a
    maximum c - y_max: positive when that turning point stays on its own side, negative
    when the orbit crosses the surface there. The turning point with the smallest
    |distance| is reported; its zero is a grazing (tangential contact). Surfaces with
    gap 0 (no clearance: linear there) get NaN.
    Returns (distance, tau, value) arrays over shooter.surfaces.
    """
    gaps = shooter.gaps(column)
    dist = np.full(len(shooter.surfaces), np.nan)
    where = np.full(len(shooter.surfaces), np.nan)
    for k, surf in enumerate(shooter.surfaces):
        gap = gaps[surf.row]
        t, x, kind = rows[surf.row]
        if gap <= 0 or t.size == 0:
            continue
        yv = surf.orientation * x
        ykind = surf.orientation * kind       # +1: maximum of y
        d = np.where(ykind < 0, yv - gap, gap - yv)
        i = int(np.argmin(np.abs(d)))
        dist[k], where[k] = d[i], t[i]
    return dist, where


# -------------------------------------------------------------------------- Newton
@dataclass
class NewtonResult:
    state: np.ndarray
    image: np.ndarray
    monodromy: np.ndarray
    residual: float
    iterations: int
    converged: bool


def newton(shooter: Shooter, y0: np.ndarray, column: np.ndarray, tolerance: float | None = None,
           max_iterations: int | None = None) -> NewtonResult:
    """Newton on Phi(y) - y = 0 with a halving line search; the monodromy at the solution."""
    o = shooter.options
    tol = o.tolerance if tolerance is None else tolerance
    iters = o.max_iterations if max_iterations is None else max_iterations
    y = np.array(y0, dtype=float)
    image, M, _ = shooter.jacobian(y, column)
    F = image - y
    r = float(np.abs(F).max())
    n = y.size
    for k in range(iters + 1):
        if r <= tol * (1 + np.abs(y).max()):
            return NewtonResult(y, image, M, r, k, True)
        if k == iters:
            break
        try:
            dy = np.linalg.solve(M - np.eye(n), -F)
        except np.linalg.LinAlgError:
            break
        # trust region: a step far beyond the state's scale (a nearly neutral direction) is cut
        step = min(1.0, 2.0 * (1 + np.abs(y).max()) / max(np.abs(dy).max(), 1e-300))
        for _ in range(8):
            y_try = y + step * dy
            try:
                F_try = shooter.residual(y_try, column)
            except ShootingError:
                F_try = np.full(n, np.inf)
            if np.abs(F_try).max() < r or step < 0.02:
                break
            step /= 2
        if not np.isfinite(F_try).all():
            break
        y = y_try
        image, M, _ = shooter.jacobian(y, column)
        F = image - y
        r = float(np.abs(F).max())
    return NewtonResult(y, image, M, r, iters, False)


def sorted_multipliers(M: np.ndarray) -> np.ndarray:
    """Eigenvalues of the monodromy matrix, largest modulus first (ties: real part)."""
    mu = np.linalg.eigvals(M)
    order = np.lexsort((-mu.real, -np.abs(mu)))
    return mu[order]


# ----------------------------------------------------------------- starting guess
def settled_state(system: DimensionlessSystem, column: np.ndarray, transient: int, state=None) -> np.ndarray:
    """Reduced state at a period start after `transient` fixed-step RK4 periods."""
    from geardyn.analysis.attractor import omega_max
    from geardyn.analysis.simulate import initial_state

    cs = system.compile(FORM)
    y0 = initial_state(system, FORM, state)
    if transient == 0:
        return y0
    N = steps_per_period(float(column[0]), omega_max(system))
    run = run_fixed(cs, column[:, None], y0[:, None], transient, N)
    if run.diverged[0]:
        raise ShootingError("the settling simulation diverged; give a guess")
    return run.state[:, 0].copy()


def _guess_state(shooter: Shooter, guess, column) -> np.ndarray:
    n = shooter.n_state
    if guess is None:
        return settled_state(shooter.system, column, shooter.options.transient)
    if isinstance(guess, xr.Dataset):
        for name in ("orbit_state", "final_state"):
            if name in guess.data_vars:
                guess = guess[name].values
                break
        else:
            raise GeardynInputError("guess", "Dataset", "must hold `orbit_state` (a periodic_orbit result) or "
                                    "`final_state` (a simulate result)")
    g = np.asarray(guess, dtype=float).ravel()
    if g.size == n + 2:      # a full-form state: map to the reduced coordinates
        from geardyn.analysis.simulate import initial_state

        g = initial_state(shooter.system, FORM, g)
    if g.size != n or not np.isfinite(g).all():
        raise GeardynInputError("guess", f"{g.size} values", f"must be {n} finite numbers (reduced state: "
                                + ", ".join(shooter.compiled.coordinate_labels) + " then their rates)")
    return g


# -------------------------------------------------------------------- public verb
def periodic_orbit(system: DimensionlessSystem, omega: float | None = None, period: int = 1, guess=None,
                   options=None, *, throw: bool = False, **overrides) -> xr.Dataset:
    """Find an n-periodic orbit by Newton shooting and its Floquet stability.

    Parameters
    ----------
    system : DimensionlessSystem
    omega : float, optional
        Dimensionless mesh frequency (default: the system's `omega`).
    period : int
        n: the orbit is a fixed point of the n-fold stroboscopic map sigma_n -> sigma_n.
    guess : array, Dataset or None
        Reduced state at tau = 0, a full-form state, a previous `periodic_orbit` result
        (its `orbit_state`) or a `simulate` result (its `final_state`); None settles a
        fixed-step simulation of `options.transient` periods first.
    options : dict, ShootingOptions or SolverOptions, optional
        Integration (rtol, atol), Newton (tolerance, max_iterations) and settling
        (transient) settings; a SolverOptions must name ``method="dopri5"``, and its
        fields that shooting does not use warn (see :func:`shooting_options`).
    throw : bool
        Raise :class:`geardyn.RunFailed` when Newton does not converge (status
        ``not_converged``), as the sweep verbs do for a failed point; by default the
        result is returned with that status.
    **overrides : float
        Dimensionless parameters by name, and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        `status` (``ok`` or ``not_converged``, geardyn.Status), `orbit_state` (state),
        `multipliers` (complex, largest modulus first), `stable`,
        `residual`, `converged`, `motion` per pair, the orbit series `x`, `v`, `kv`
        (pair, tau), `x_min`, `x_max`, `kv_max` per pair, and per clearance surface
        `clearance_distance` (signed: negative where the orbit crosses it) with
        `clearance_tau` where it occurs; names and units from geardyn.schema
        (product "periodic_orbit"). See docs/orbits.md.

    Raises
    ------
    GeardynInputError
        For a bad omega, period, guess, option or parameter name.
    ShootingError
        A :class:`geardyn.RunFailed` whose ``status`` is ``diverged``, ``max_steps`` or
        ``step_underflow``: when the settling simulation or a map integration fails, so
        that there is no orbit to return (whatever `throw`).
    RunFailed
        With ``throw=True``, when Newton did not converge (status ``not_converged``).

    Examples
    --------
    >>> import geardyn
    >>> orbit = geardyn.periodic_orbit(geardyn.load("single-pair"), omega=0.75)
    >>> str(orbit["status"].values), str(orbit["motion"].values[0]), bool(orbit["stable"])
    ('ok', '1-1-0', True)
    """
    from geardyn.units import engineering_keywords

    system, omega, overrides, *_ = engineering_keywords(system, overrides, omega=omega)    # rpm=, torque=, ...
    if omega is not None:
        overrides["omega"] = omega
    if overrides:
        system = system.with_params(**overrides)
    require_positive("omega", system["omega"])
    shooter = Shooter(system, period, options)
    column = shooter.compiled.column.copy()
    y0 = _guess_state(shooter, guess, column)
    result = newton(shooter, y0, column)
    ds = orbit_dataset(shooter, result, column)
    if throw:
        raise_on_failure(ds)
    return ds


def orbit_summary(shooter: Shooter, y: np.ndarray, column: np.ndarray) -> dict:
    """Per-orbit quantities from one sampled run: extremes, distances, impacts, motion."""
    cs = shooter.compiled
    nm = cs.n_mesh
    run, rows = orbit_extremes(shooter, y, column)
    dist, dist_tau = clearance_distances(shooter, rows, column)
    if run.mesh_x_min is not None:          # the engine's located extremes
        x_min, x_max = run.mesh_x_min[:nm, 0].copy(), run.mesh_x_max[:nm, 0].copy()
    else:
        x = run.series_x[:, :nm, 0]
        x_min = np.array([min(x[:, j].min(), rows[j][1].min() if rows[j][1].size else np.inf) for j in range(nm)])
        x_max = np.array([max(x[:, j].max(), rows[j][1].max() if rows[j][1].size else -np.inf) for j in range(nm)])
    from geardyn.analysis.attractor import drive_flank_extremes

    kv_hi, kv_lo = drive_flank_extremes(run.kv_max[:, :nm, 0].max(axis=0), run.kv_min[:, :nm, 0].min(axis=0),
                                        cs.mesh_sign)
    drive = run.impacts_drive[:, :nm, 0].sum(axis=0)
    back = run.impacts_back[:, :nm, 0].sum(axis=0)
    n_min = minimal_period(run.section_x[:, :nm, 0], run.section_v[:, :nm, 0], shooter.period)
    reps = shooter.period // n_min
    p = np.round(drive / reps).astype(int)
    q = np.round(back / reps).astype(int)
    motion = [label_npq(n_min, int(a), int(b)) for a, b in zip(p, q)]
    motion_nti = [label_nti(n_min, impact_state(int(a), int(b))) for a, b in zip(p, q)]
    return dict(run=run, distance=dist, distance_tau=dist_tau, x_min=x_min, x_max=x_max, kv_max=kv_hi,
                kv_min=kv_lo, impacts_drive=p, impacts_back=q, motion=motion, motion_nti=motion_nti,
                minimal_period=n_min)


def minimal_period(section_x, section_v, n: int, tolerance: float = 1e-7) -> int:
    """Smallest divisor d of n with sigma_n point k + d equal to point k (the orbit's own period)."""
    pts = np.concatenate([section_x, section_v], axis=1)[:n]
    scale = 1 + np.abs(pts).max()
    for d in range(1, n + 1):
        if n % d:
            continue
        if d == n or np.abs(pts[d:] - pts[:-d]).max() <= tolerance * scale:
            return d
    return n


def orbit_dataset(shooter: Shooter, result: NewtonResult, column: np.ndarray) -> xr.Dataset:
    """The `periodic_orbit` Dataset (names, dims and units from geardyn.schema)."""
    from geardyn import schema

    cs = shooter.compiled
    nm = cs.n_mesh
    mu = sorted_multipliers(result.monodromy)
    s = orbit_summary(shooter, result.state, column)
    run = s["run"]
    pairs = list(cs.mesh_labels)
    labels = schema.state_labels(cs.coordinate_labels)
    surf = shooter.surfaces

    def a(name, **extra):
        return schema.attrs(name, product="periodic_orbit", **extra)

    P, ST, SU, M = schema.PAIR, schema.STATE, schema.SURFACE, schema.MULTIPLIER
    ds = xr.Dataset(
        {
            "status": ((), (Status.OK if result.converged else Status.NOT_CONVERGED).label, a("status")),
            "orbit_state": ((ST,), result.state, a("orbit_state")),
            "multipliers": ((M,), mu, a("multipliers")),
            "multiplier_modulus": ((M,), np.abs(mu), a("multiplier_modulus")),
            "monodromy": ((ST, schema.STATE_IN), result.monodromy, a("monodromy")),
            "stable": ((), bool(np.abs(mu).max() < 1) if result.converged else False, a("stable")),
            "converged": ((), bool(result.converged), a("converged")),
            "residual": ((), result.residual, a("residual")),
            "newton_iterations": ((), int(result.iterations), a("newton_iterations")),
            "period": ((), int(s["minimal_period"]), a("period")),
            "shooting_period": ((), int(shooter.period), a("shooting_period")),
            "motion": ((P,), np.array(s["motion"], dtype=object), a("motion")),
            "motion_nti": ((P,), np.array(s["motion_nti"], dtype=object), a("motion_nti")),
            "impacts_drive": ((P,), s["impacts_drive"], a("impacts_drive")),
            "impacts_back": ((P,), s["impacts_back"], a("impacts_back")),
            "x_min": ((P,), s["x_min"], a("x_min")),
            "x_max": ((P,), s["x_max"], a("x_max")),
            "kv_max": ((P,), s["kv_max"], a("kv_max")),
            "x": ((P, schema.TAU), run.series_x[:, :nm, 0].T, a("x")),
            "v": ((P, schema.TAU), run.series_v[:, :nm, 0].T, a("v")),
            "kv": ((P, schema.TAU), run.series_kv[:, :nm, 0].T, a("kv")),
            "clearance_distance": ((SU,), s["distance"], a("clearance_distance")),
            "clearance_tau": ((SU,), s["distance_tau"], a("clearance_tau")),
            "surface_element": ((SU,), np.array([x.element for x in surf], dtype=object), a("surface_element")),
            "surface_kind": ((SU,), np.array([x.kind for x in surf], dtype=object), a("surface_kind")),
            "surface_gap": ((SU,), shooter.gaps(column)[[x.row for x in surf]] if surf else np.zeros(0),
                            a("surface_gap")),
        },
        coords={ST: labels, schema.STATE_IN: labels, M: np.arange(mu.size), P: pairs,
                schema.TAU: run.series_tau[:, 0], SU: [x.label for x in surf]},
        attrs={**dataset_attrs(shooter.system), "omega": float(column[0]), "form": FORM,
               "kind": "periodic_orbit", "rtol": shooter.options.rtol, "atol": shooter.options.atol,
               "monodromy_method": MONODROMY_METHOD},
    )
    ds[ST].attrs = dict(schema.STATE_ATTRS)
    ds[schema.TAU].attrs = {"long_name": "dimensionless time tau = omega_n t", "units": "1"}
    return ds


MONODROMY_METHOD = ("variational equations of the DOP5 stroboscopic map (events located)" if ENGINE_MONODROMY
                    else "central finite differences of the DOP5 stroboscopic map (events located)")


# ------------------------------------------------------------ verified sweep labels
#: shooting settings of the verification: a few Newton steps from the settled state
VERIFY_OPTIONS = ShootingOptions(rtol=1e-10, atol=1e-12, tolerance=1e-8, max_iterations=4, transient=0)


def verify_point(system: DimensionlessSystem, state: np.ndarray, settled_periods, options=VERIFY_OPTIONS) -> dict:
    """Refine one settled sweep point into a periodic orbit; its label if found and stable.

    Tries every divisor d of the settled period n (lcm over the meshes), smallest first:
    a few Newton steps of the d-fold map from the settled state. The first converged,
    stable orbit is the verified one. Returns verified (bool), period, motion and
    motion_nti (per mesh, or None), impacts_drive and impacts_back (per mesh, per least
    period, or None), multiplier_max (largest |mu|, NaN if none) and residual.
    """
    periods = [int(p) for p in np.ravel(settled_periods) if int(p) > 0]
    out = dict(verified=False, period=0, motion=None, motion_nti=None, impacts_drive=None, impacts_back=None,
               multiplier_max=math.nan, residual=math.nan)
    if not periods or not np.isfinite(state).all():
        return out
    state = np.asarray(state, dtype=float)
    if state.size == 2 * len(system.coordinate_labels):       # a full-form sweep: to reduced coordinates
        from geardyn.analysis.simulate import initial_state

        state = initial_state(system, FORM, state)
    n = int(np.lcm.reduce(periods))
    for d in [k for k in range(1, n + 1) if n % k == 0]:
        shooter = Shooter(system, d, options)
        column = shooter.compiled.column.copy()
        try:
            res = newton(shooter, state, column)
        except ShootingError:
            continue
        if not res.converged:
            continue
        mu = np.abs(np.linalg.eigvals(res.monodromy)).max()
        if mu >= 1:
            continue
        try:
            s = orbit_summary(shooter, res.state, column)
        except ShootingError:
            continue
        return dict(verified=True, period=int(s["minimal_period"]), motion=s["motion"], motion_nti=s["motion_nti"],
                    impacts_drive=np.asarray(s["impacts_drive"], dtype=int),
                    impacts_back=np.asarray(s["impacts_back"], dtype=int),
                    multiplier_max=float(mu), residual=res.residual)
    return out


def _point_failed(status) -> bool:
    try:
        from geardyn.schema import Status

        return Status.from_name(str(status)).failed
    except (ImportError, ValueError, KeyError, AttributeError):
        return str(status) != "ok"


def verify_sweep(ds: xr.Dataset, system: DimensionlessSystem, points=None, parameter: str | None = None) -> xr.Dataset:
    """Verified labels for a `bifurcation` or `parameter_map` Dataset.

    Every point that did not fail is refined by :func:`verify_point` from its
    ``final_state``. The motion variables of every verified point (``motion``,
    ``motion_nti``, ``motion_kind``, ``period``, ``impacts_drive``, ``impacts_back``,
    ``impact_state``) come from its orbit, and the coexistence intervals and mask are
    computed again from them. The Dataset gains the schema's verified-sweep variables
    (``geardyn.schema.VERIFIED_VARIABLES``): ``verified``, ``verified_period``,
    ``multiplier_max`` and the settled labels ``motion_settled``, and the attribute
    ``labels = "verified"``; ``geardyn.schema.check_dataset`` checks them.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``bifurcation`` or ``parameter_map`` with ``final_state``, ``period``
        and ``motion``.
    system : DimensionlessSystem
        The system of the sweep (the swept parameters are set from the coordinates).
    points : numpy.ndarray of PointResult, optional
        The sweep's point results, for the final states when the Dataset has none.
    parameter : str, optional
        The swept parameter (default: from the attributes).

    Returns
    -------
    xarray.Dataset
        A copy with verified labels (see above).

    Raises
    ------
    GeardynInputError
        When the Dataset has no final states and no `points` are given, or was verified
        already.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn import schema
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> system = geardyn.load("single-pair")
    >>> ds = verify_sweep(geardyn.bifurcation(system, "omega", [0.5], options=opts), system)
    >>> bool(ds["verified"].item()), ds["motion"].values.ravel().tolist(), schema.check_dataset(ds, "bifurcation")
    (True, ['1-0-0'], [])
    """
    from geardyn import schema
    from geardyn.analysis import hysteresis

    if ds.attrs.get("labels") == "verified" or "motion_settled" in ds:
        raise GeardynInputError("ds", "labels = 'verified'", "is verified already (the settled labels are kept in "
                                "motion_settled)")
    if parameter is not None:
        names = [parameter]
    elif ds.attrs.get("kind") == "parameter_map" or "x_parameter" in ds.attrs:
        names = [ds.attrs["x_parameter"], ds.attrs["y_parameter"]]
    else:
        names = [ds.attrs["parameter"]]
    P = schema.PAIR
    lead = tuple(d for d in ds["motion"].dims if d != P)
    dims_m = lead + (P,)
    shape = tuple(ds.sizes[d] for d in lead)
    verified = np.zeros(shape, dtype=bool)
    period = np.zeros(shape, dtype=int)
    mu_max = np.full(shape, np.nan)
    per_mesh = {name: ds[name].transpose(*dims_m).values.copy()
                for name in ("motion", "motion_nti", "motion_kind", "period", "impacts_drive", "impacts_back",
                             "impact_state") if name in ds}
    has_states = "final_state" in ds
    for index in np.ndindex(*shape):
        sel = dict(zip(lead, index))
        point = ds.isel(sel)
        if "status" in ds and _point_failed(point["status"].values):
            continue
        if has_states:
            state = point["final_state"].values
        elif points is not None:
            r = points[index]
            if r is None:
                continue
            state = r.final_state
        else:
            raise GeardynInputError("ds", "no final_state", "verification needs the points' final states")
        values = {name: float(point[name].values) for name in names}
        target = system
        for name, value in values.items():
            target = set_parameter(target, name, value)
        v = verify_point(target, state, point["period"].values)
        verified[index], period[index], mu_max[index] = v["verified"], v["period"], v["multiplier_max"]
        if not v["verified"]:
            continue
        found = {"motion": v["motion"], "motion_nti": v["motion_nti"], "motion_kind": schema.MotionKind.PERIODIC.value,
                 "period": v["period"], "impacts_drive": v["impacts_drive"], "impacts_back": v["impacts_back"],
                 "impact_state": (np.asarray(v["impacts_drive"]) > 0).astype(int)
                 + (np.asarray(v["impacts_back"]) > 0).astype(int)}
        for name, array in per_mesh.items():
            array[index] = found[name]
    out = ds.copy()
    out["motion_settled"] = (dims_m, ds["motion"].transpose(*dims_m).values, schema.attrs("motion_settled"))
    for name, array in per_mesh.items():
        out[name] = (dims_m, array, ds[name].attrs)
    out["verified"] = (lead, verified, schema.attrs("verified"))
    out["verified_period"] = (lead, period, schema.attrs("verified_period"))
    out["multiplier_max"] = (lead, mu_max, schema.attrs("multiplier_max"))
    out.attrs["labels"] = "verified"
    out.attrs["verify_tolerance"] = VERIFY_OPTIONS.tolerance
    out.attrs["verify_max_iterations"] = VERIFY_OPTIONS.max_iterations
    tolerance = ds["coexist"].attrs.get("tolerance", schema.COEXISTENCE_TOLERANCE) if "coexist" in ds \
        else schema.COEXISTENCE_TOLERANCE
    return hysteresis.add_coexistence(out, tolerance)
