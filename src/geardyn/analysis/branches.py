"""Branches of periodic orbits: pseudo-arclength continuation with located bifurcations.

The unknowns are u = (y, p): the orbit's state on sigma_n and one dimensionless
parameter by name. A branch point solves Phi(y, p) - y = 0; the next one is predicted
along the tangent t (the null vector of [M - I, dPhi/dp]) and corrected by Newton on

    Phi(y, p) - y = 0,    t . (u - u_predicted) = 0          (Keller's pseudo-arclength)

so folds (saddle-nodes) are passed, with the stable and unstable parts. The step
length adapts to the corrector's effort.

Events between two consecutive points are located on the branch, by the Illinois
method in the arclength with a corrector at every trial, until the parameter is known
to `event_tolerance` (1e-9 by default):

    SN       det(M - I) changes sign          (a real multiplier through +1)
    PD       det(M + I) changes sign          (a real multiplier through -1)
    NS       |mu| - 1 of a complex pair changes sign
    grazing  the signed clearance distance of a surface changes sign

Period doubling can be followed onto the doubled orbit (`period_doubling_branch`,
`cascade`), and a located event can be continued in a second parameter
(`bifurcation_curve`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from geardyn.analysis.orbits import (FORM, Shooter, ShootingError, check_period, newton, orbit_summary,
                                     parameter_column, set_parameter, shooting_options, sorted_multipliers,
                                     _guess_state, MONODROMY_METHOD)
from geardyn.errors import GeardynInputError, require_finite, require_positive
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem

EVENT_KINDS = ("SN", "PD", "NS", "grazing")


@dataclass
class BranchPoint:
    """One corrected point of a branch and what is known about it."""

    y: np.ndarray
    p: float
    image: np.ndarray
    M: np.ndarray
    dp: np.ndarray
    residual: float
    arclength: float = 0.0
    tangent: np.ndarray | None = None
    multipliers: np.ndarray | None = None
    summary: dict | None = None

    def u(self) -> np.ndarray:
        return np.append(self.y, self.p)


@dataclass
class ContinuationSettings:
    step: float = 0.01          # initial arclength step (in the (y, p) norm)
    min_step: float = 1e-6
    max_step: float = 0.1
    max_points: int = 400
    max_corrector: int = 8
    event_tolerance: float = 1e-9
    events: tuple = EVENT_KINDS


class Continuer:
    """Corrector, tangent, test functions and event location for one parameter."""

    def __init__(self, system: DimensionlessSystem, parameter: str, period: int, options, settings):
        self.system = system
        self.parameter = parameter
        self.shooter = Shooter(system, period, options)
        self.settings = settings
        self._column_cache: dict[float, np.ndarray] = {}

    # parameter columns
    def column(self, p: float) -> np.ndarray:
        key = float(p)
        col = self._column_cache.get(key)
        if col is None:
            if self.parameter == "omega":       # one row of the block: no need to rebuild the system
                col = self.shooter.compiled.column.copy()
                col[0] = require_positive("omega", key)
            else:
                col = parameter_column(self.system, self.parameter, key)
            if len(self._column_cache) > 64:
                self._column_cache.clear()
            self._column_cache[key] = col
        return col

    def dp_step(self, p: float) -> float:
        return 1e-6 * max(1.0, abs(p))

    def evaluate(self, y: np.ndarray, p: float):
        h = self.dp_step(p)
        return self.shooter.jacobian(y, self.column(p), (self.column(p + h), self.column(p - h), h))

    # a point solved at fixed p (natural parameter)
    def solve_fixed(self, y0: np.ndarray, p: float) -> BranchPoint | None:
        res = newton(self.shooter, y0, self.column(p))
        if not res.converged:
            return None
        image, M, dp = self.evaluate(res.state, p)
        return BranchPoint(res.state, float(p), image, M, dp, float(np.abs(image - res.state).max()))

    def tangent(self, point: BranchPoint, previous: np.ndarray | None, direction: float = 1.0) -> np.ndarray:
        """Null vector of [M - I, dPhi/dp], oriented along `previous` (or dp sign = direction)."""
        n = point.y.size
        A = np.hstack([point.M - np.eye(n), point.dp[:, None]])
        _, _, vt = np.linalg.svd(A)
        t = vt[-1]
        t = t / np.linalg.norm(t)
        if previous is not None:
            if t @ previous < 0:
                t = -t
        elif t[-1] * direction < 0:
            t = -t
        return t

    def correct(self, u_pred: np.ndarray, t: np.ndarray, base: BranchPoint | None = None) -> BranchPoint | None:
        """Newton on [Phi - y; t.(u - u_pred)] from u_pred.

        With `base` (a nearby corrected point), its monodromy serves as a chord Jacobian:
        the iterations then cost one map each instead of a finite-difference ensemble, and
        the Jacobian is refreshed only when the residual stops falling fast. The point
        returned always carries the monodromy evaluated at itself.
        """
        n = u_pred.size - 1
        u = u_pred.copy()
        tol = self.shooter.options.tolerance
        J = None if base is None else self._augmented(base.M, base.dp, t)
        fresh = None
        r_prev = np.inf
        refreshes = 0
        for k in range(3 * self.settings.max_corrector):
            try:
                if J is None:
                    refreshes += 1
                    if refreshes > self.settings.max_corrector:
                        return None
                    fresh = self.evaluate(u[:n], u[n])
                    image = fresh[0]
                    J = self._augmented(fresh[1], fresh[2], t)
                else:
                    fresh = None
                    image = self.shooter.map(u[:n, None], self.column(u[n])[:, None]).state[:, 0]
                    if not np.isfinite(image).all():
                        return None
            except ShootingError:
                return None
            F = image - u[:n]
            r = float(np.abs(F).max())
            g = float(t @ (u - u_pred))
            if r <= tol * (1 + np.abs(u[:n]).max()) and abs(g) <= 1e-10 * (1 + np.abs(u).max()):
                if fresh is None:
                    try:
                        fresh = self.evaluate(u[:n], u[n])
                    except ShootingError:
                        return None
                image, M, dp = fresh
                point = BranchPoint(u[:n].copy(), float(u[n]), image, M, dp, float(np.abs(image - u[:n]).max()))
                point.iterations = k
                point.refreshes = refreshes
                return point
            if fresh is None and r > 0.25 * r_prev:
                J = None            # the chord stalls: refresh the Jacobian at this u
                r_prev = np.inf
                continue
            r_prev = r
            try:
                du = np.linalg.solve(J, -np.append(F, g))
            except np.linalg.LinAlgError:
                return None
            if not np.isfinite(du).all() or np.abs(du).max() > 10 * (1 + np.abs(u).max()):
                return None
            u = u + du
            if self.parameter == "omega" and u[n] <= 0:
                return None
        return None

    @staticmethod
    def _augmented(M, dp, t):
        n = M.shape[0]
        J = np.zeros((n + 1, n + 1))
        J[:n, :n] = M - np.eye(n)
        J[:n, n] = dp
        J[n] = t
        return J

    def correct_at(self, u_guess: np.ndarray, p: float, base: BranchPoint | None = None) -> BranchPoint | None:
        """A point with the parameter fixed at p, from a guess (plane p = const)."""
        t = np.zeros(u_guess.size)
        t[-1] = 1.0
        u = u_guess.copy()
        u[-1] = p
        return self.correct(u, t, base)

    # per-point quantities
    def complete(self, point: BranchPoint) -> BranchPoint:
        if point.multipliers is None:
            point.multipliers = sorted_multipliers(point.M)
        if point.summary is None:
            try:
                point.summary = orbit_summary(self.shooter, point.y, self.column(point.p))
            except ShootingError:
                point.summary = None
        return point

    def tests(self, point: BranchPoint) -> dict:
        """Test functions: SN, PD, NS (nan if no complex pair) and grazing per surface."""
        self.complete(point)
        n = point.y.size
        mu = point.multipliers
        out = {"SN": float(np.linalg.det(point.M - np.eye(n))), "PD": float(np.linalg.det(point.M + np.eye(n)))}
        cplx = mu[np.abs(mu.imag) > 1e-7 * np.maximum(1.0, np.abs(mu))]
        out["NS"] = float(np.abs(cplx[np.argmin(np.abs(np.abs(cplx) - 1))]) - 1) if cplx.size else np.nan
        out["NS_count"] = int(np.sum(np.abs(cplx) > 1))
        dist = point.summary["distance"] if point.summary else np.full(len(self.shooter.surfaces), np.nan)
        out["grazing"] = np.asarray(dist, dtype=float)
        return out

    def detect(self, a: BranchPoint, b: BranchPoint) -> list[tuple[str, int]]:
        """Events between two points: (kind, surface index or -1)."""
        ta, tb = self.tests(a), self.tests(b)
        found = []
        kinds = self.settings.events
        for kind in ("SN", "PD"):
            if kind in kinds and np.sign(ta[kind]) * np.sign(tb[kind]) < 0:
                found.append((kind, -1))
        if "NS" in kinds and ta["NS_count"] != tb["NS_count"] and np.isfinite(ta["NS"]) and np.isfinite(tb["NS"]) \
                and np.sign(ta["NS"]) * np.sign(tb["NS"]) < 0:
            found.append(("NS", -1))
        if "grazing" in kinds:
            ga, gb = ta["grazing"], tb["grazing"]
            for k in np.flatnonzero(np.isfinite(ga) & np.isfinite(gb) & (np.sign(ga) * np.sign(gb) < 0)):
                found.append(("grazing", int(k)))
        return found

    def test_value(self, point: BranchPoint, kind: str, surface: int) -> float:
        t = self.tests(point)
        return float(t["grazing"][surface]) if kind == "grazing" else float(t[kind])

    def locate(self, a: BranchPoint, b: BranchPoint, kind: str, surface: int) -> BranchPoint | None:
        """The event between a and b on the branch, to event_tolerance in the parameter."""
        t = a.tangent
        ua = a.u()
        span = float(t @ (b.u() - ua))
        fa, fb = self.test_value(a, kind, surface), self.test_value(b, kind, surface)
        sa, sb = 0.0, span
        pa, pb = a.p, b.p
        best, side = None, 0
        tol = self.settings.event_tolerance
        for _ in range(60):
            s = sb - fb * (sb - sa) / (fb - fa) if fb != fa else 0.5 * (sa + sb)
            if not (min(sa, sb) < s < max(sa, sb)):
                s = 0.5 * (sa + sb)
            point = self.correct(ua + s * t, t, base=a)
            if point is None:
                s = 0.5 * (sa + sb)
                point = self.correct(ua + s * t, t, base=a)
                if point is None:
                    return best
            fs = self.test_value(point, kind, surface)
            best = point
            if not np.isfinite(fs):
                return None
            # near a fold p(s) is flat: bracket the arclength too, so that p is known to tol
            # there as well (p - p* ~ (s - s*)^2)
            if fs == 0 or (abs(pb - pa) <= tol and abs(sb - sa) <= 0.1 * math.sqrt(tol)):
                break
            if np.sign(fs) == np.sign(fb):
                sb, fb, pb = s, fs, point.p
                if side == -1:
                    fa /= 2
                side = -1
            else:
                sa, fa, pa = s, fs, point.p
                if side == 1:
                    fb /= 2
                side = 1
        if best is not None:
            best.arclength = a.arclength + float(t @ (best.u() - ua))
            self.complete(best)
            # a grazing must really touch: reject a sign change from a jump between turning points
            if kind == "grazing" and abs(self.test_value(best, kind, surface)) > 1e-6:
                return None
        return best


def _settings(step, min_step, max_step, max_points, events, event_tolerance) -> ContinuationSettings:
    s = ContinuationSettings()
    if step is not None:
        s.step = require_positive("step", step)
    if min_step is not None:
        s.min_step = require_positive("min_step", min_step)
    if max_step is not None:
        s.max_step = require_positive("max_step", max_step)
    if s.min_step > s.step or s.step > s.max_step:
        raise GeardynInputError("step", s.step, f"must lie in [min_step, max_step] = [{s.min_step}, {s.max_step}]")
    if max_points is not None:
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 2:
            raise GeardynInputError("max_points", max_points, "must be an integer >= 2")
        s.max_points = int(max_points)
    if events is not None:
        ev = tuple(events)
        for e in ev:
            if e not in EVENT_KINDS:
                raise GeardynInputError("events", e, "must be among " + ", ".join(EVENT_KINDS))
        s.events = ev
    if event_tolerance is not None:
        s.event_tolerance = require_positive("event_tolerance", event_tolerance)
    return s


def _check_parameter(system: DimensionlessSystem, parameter: str):
    if not isinstance(parameter, str) or parameter not in system.parameter_names():
        raise GeardynInputError("parameter", parameter, "unknown; valid names: " + ", ".join(system.parameter_names()))


@dataclass
class Branch:
    points: list = field(default_factory=list)
    events: list = field(default_factory=list)     # (kind, surface index, BranchPoint)
    stop_reason: str = ""


def follow(cont: Continuer, first: BranchPoint, stop: float, direction: float, tangent=None,
           limits: tuple[float, float] | None = None, progress=None, skip_first: bool = False) -> Branch:
    """Pseudo-arclength from `first` until the parameter passes `stop` (or leaves `limits`)."""
    st = cont.settings
    branch = Branch()
    first.tangent = tangent if tangent is not None else cont.tangent(first, None, direction)
    cont.complete(first)
    branch.points.append(first)
    lo, hi = limits if limits is not None else (-np.inf, np.inf)
    ds = st.step
    current = first
    while len(branch.points) < st.max_points:
        t = current.tangent
        # from a branch point the chord Jacobian is singular: start the first step afresh
        nxt = cont.correct(current.u() + ds * t, t, base=None if (skip_first and current is first) else current)
        if nxt is None:
            ds /= 2
            if ds < st.min_step:
                branch.stop_reason = f"step below min_step at {cont.parameter} = {current.p:.10g}"
                break
            continue
        nxt.arclength = current.arclength + float(t @ (nxt.u() - current.u()))
        nxt.tangent = cont.tangent(nxt, t)
        # a sharp turn of the tangent means the step jumped over structure: retry shorter
        if float(nxt.tangent @ t) < 0.9 and ds > st.min_step * 4:
            ds /= 2
            continue
        passed_stop = (nxt.p - stop) * direction > 0
        if passed_stop:
            end = cont.correct_at(current.u() + (stop - current.p) / (nxt.p - current.p) * (nxt.u() - current.u()), stop,
                                 base=nxt)
            if end is not None:
                end.arclength = current.arclength + float(t @ (end.u() - current.u()))
                end.tangent = cont.tangent(end, t)
                nxt = end
        cont.complete(nxt)
        # from a branch point (period doubling) the first interval holds the point itself
        events_here = [] if (skip_first and current is first) else cont.detect(current, nxt)
        for kind, surface in events_here:
            located = cont.locate(current, nxt, kind, surface)
            if located is not None:
                branch.events.append((kind, surface, located))
        branch.points.append(nxt)
        if progress is not None:
            progress(1)
        if passed_stop:
            branch.stop_reason = f"reached {cont.parameter} = {stop:.10g}"
            break
        if not (lo <= nxt.p <= hi):
            branch.stop_reason = f"left [{lo:.6g}, {hi:.6g}] at {cont.parameter} = {nxt.p:.10g}"
            break
        # effort: Jacobian refreshes count fully, chord iterations (one map each) a little
        effort = getattr(nxt, "refreshes", 1) + 0.25 * getattr(nxt, "iterations", 3)
        if effort <= 2.0:
            ds = min(ds * 1.5, st.max_step)
        elif effort >= 3.5:
            ds = max(ds * 0.6, st.min_step)
        current = nxt
    else:
        branch.stop_reason = f"max_points ({st.max_points}) reached"
    if not branch.stop_reason:
        branch.stop_reason = f"max_points ({st.max_points}) reached"
    branch.events.sort(key=lambda e: e[2].arclength)
    return branch


def continuation(system: DimensionlessSystem, parameter: str, start: float, stop: float, period: int = 1, *,
                 guess=None, step: float | None = None, min_step: float | None = None,
                 max_step: float | None = None, max_points: int | None = None, events=None,
                 event_tolerance: float | None = None, options=None, progress=None, **fixed) -> xr.Dataset:
    """Follow a branch of n-periodic orbits in one dimensionless parameter, through folds.

    Parameters
    ----------
    system : DimensionlessSystem
    parameter : str
        Any dimensionless parameter by name (omega, b, b_n2, k_a, e_m2, f_m1, ...). A torque
        f_mg scales every torque by the same factor, so the balance is kept.
    start, stop : float
        The branch starts at `start` (Newton from `guess`, or from a settled simulation)
        and ends when the parameter passes `stop` (that point is solved exactly).
    period : int
        n of the n-fold stroboscopic map.
    step, min_step, max_step : float, optional
        Arclength steps in the (state, parameter) norm (defaults 0.01, 1e-6, 0.1).
    max_points : int, optional
        Points at most (default 400).
    events : sequence of str, optional
        Which of "SN", "PD", "NS", "grazing" to locate (default all).
    event_tolerance : float, optional
        Events are located to this in the parameter (default 1e-9).
    options : dict or ShootingOptions, optional
        Integration and Newton settings (see `periodic_orbit`).
    **fixed : other dimensionless parameters to set first.

    Returns
    -------
    xarray.Dataset
        Dimension `point`: the parameter (variable named after it), `stable`, `multipliers`,
        `x_min`, `x_max`, `kv_max` (point, pair), `motion`, `clearance_distance`
        (point, surface), `state`, `arclength`. Dimension `event`: `event_kind`,
        `event_value`, `event_surface`, `event_multipliers`, `event_state`.
    """
    if fixed:
        system = system.with_params(**fixed)
    _check_parameter(system, parameter)
    start = require_finite("start", start)
    stop = require_finite("stop", stop)
    if start == stop:
        raise GeardynInputError("stop", stop, "must differ from start")
    check_period(period)
    settings = _settings(step, min_step, max_step, max_points, events, event_tolerance)
    options = shooting_options(options)
    set_parameter(system, parameter, start)
    set_parameter(system, parameter, stop)          # both ends valid before any work
    base = set_parameter(system, parameter, start)
    cont = Continuer(base, parameter, period, options, settings)
    cont.system = system
    y0 = _guess_state(cont.shooter, guess, cont.column(start))
    first = cont.solve_fixed(y0, start)
    if first is None:
        raise ShootingError(f"no periodic orbit of period {period} found at {parameter} = {start} from the "
                            "given start; give a guess or another start")
    direction = 1.0 if stop > start else -1.0
    branch = follow(cont, first, stop, direction, progress=progress)
    return branch_dataset(cont, branch)


# ---------------------------------------------------------------------- datasets
def branch_dataset(cont: Continuer, branch: Branch) -> xr.Dataset:
    sh = cont.shooter
    cs = sh.compiled
    nm = cs.n_mesh
    pts = [cont.complete(p) for p in branch.points]
    n = sh.n_state
    K = len(pts)
    pairs = list(cs.mesh_labels)
    surfaces = [s.label for s in sh.surfaces]
    labels = list(cs.coordinate_labels) + [f"d{c}" for c in cs.coordinate_labels]

    def summ(p, key, size, fill=np.nan, dtype=float):
        return p.summary[key] if p.summary is not None else np.full(size, fill, dtype=dtype)

    mu = np.array([p.multipliers for p in pts])
    stable = np.abs(mu).max(axis=1) < 1
    dim1 = {"units": "1"}
    ev = branch.events
    ev_mu = np.array([e[2].multipliers for e in ev]).reshape(len(ev), n)
    data = {
        cont.parameter: (("point",), np.array([p.p for p in pts]), {"long_name": cont.parameter, **dim1}),
        "arclength": (("point",), np.array([p.arclength for p in pts]), {"long_name": "pseudo-arclength", **dim1}),
        "stable": (("point",), stable),
        "multipliers": (("point", "multiplier"), mu, {"long_name": "Floquet multipliers, largest modulus first", **dim1}),
        "n_unstable": (("point",), (np.abs(mu) > 1).sum(axis=1), {"long_name": "multipliers outside the unit circle"}),
        "residual": (("point",), np.array([p.residual for p in pts]), dim1),
        "state": (("point", "coordinate"), np.array([p.y for p in pts]), dim1),
        "x_min": (("point", "pair"), np.array([summ(p, "x_min", nm) for p in pts]),
                  {"long_name": "smallest mesh deformation over the orbit", **dim1}),
        "x_max": (("point", "pair"), np.array([summ(p, "x_max", nm) for p in pts]),
                  {"long_name": "largest mesh deformation over the orbit", **dim1}),
        "kv_max": (("point", "pair"), np.array([summ(p, "kv_max", nm) for p in pts]),
                   {"long_name": "K_vmax: largest drive-flank load over the orbit", **dim1}),
        "motion": (("point", "pair"), np.array([p.summary["motion"] if p.summary else ["failed"] * nm for p in pts],
                                               dtype=object).reshape(K, nm)),
        "backlash": (("point", "pair"), np.array([sh.gaps(cont.column(p.p))[:nm] for p in pts]),
                     {"long_name": "dimensionless backlash b", **dim1}),
        "clearance_distance": (("point", "surface"), np.array([summ(p, "distance", len(surfaces)) for p in pts]),
                               {"long_name": "signed distance of the nearest turning point to each clearance "
                                             "surface (negative: crossed)", **dim1}),
        "event_kind": (("event",), np.array([e[0] for e in ev], dtype=object)),
        "event_value": (("event",), np.array([e[2].p for e in ev], dtype=float),
                        {"long_name": f"{cont.parameter} at the event", **dim1}),
        "event_surface": (("event",), np.array([surfaces[e[1]] if e[0] == "grazing" else "" for e in ev],
                                               dtype=object)),
        "event_multipliers": (("event", "multiplier"), ev_mu, dim1),
        "event_state": (("event", "coordinate"), np.array([e[2].y for e in ev]).reshape(len(ev), n), dim1),
        "event_arclength": (("event",), np.array([e[2].arclength for e in ev], dtype=float), dim1),
    }
    ds = xr.Dataset(data, coords={"point": np.arange(K), "multiplier": np.arange(n), "pair": pairs,
                                  "surface": surfaces, "coordinate": labels, "event": np.arange(len(ev))},
                    attrs={**dataset_attrs(cont.system), "kind": "continuation", "parameter": cont.parameter,
                           "period": int(sh.period), "form": FORM, "stop_reason": branch.stop_reason,
                           "rtol": sh.options.rtol, "event_tolerance": cont.settings.event_tolerance,
                           "monodromy_method": MONODROMY_METHOD})
    return ds


def storable(ds: xr.Dataset) -> xr.Dataset:
    """Complex variables split into `<name>_real` and `<name>_imag` (NetCDF has no complex type)."""
    out = ds.copy()
    for name in list(out.data_vars):
        if np.iscomplexobj(out[name].values):
            var = out[name]
            out[f"{name}_real"] = (var.dims, var.values.real, var.attrs)
            out[f"{name}_imag"] = (var.dims, var.values.imag, var.attrs)
            out = out.drop_vars(name)
    return out


# ------------------------------------------------------------- branch switching
def period_doubling_branch(system: DimensionlessSystem, branch: xr.Dataset, event: int, stop: float, *,
                           step: float | None = None, min_step: float | None = None, max_step: float | None = None,
                           max_points: int | None = None, events=None, event_tolerance: float | None = None,
                           options=None, progress=None) -> xr.Dataset:
    """Switch at a located period doubling onto the doubled orbit and follow it to `stop`.

    Parameters
    ----------
    system : DimensionlessSystem
        The system the branch was computed for (with the same fixed parameters).
    branch : xarray.Dataset
        A `continuation` result; `event` indexes its events table (must be "PD").
    stop : float
        The doubled branch is followed until the parameter passes `stop`.

    The doubled branch leaves the PD point along the eigenvector v of the multiplier -1,
    at constant parameter (a pitchfork of the 2n-fold map), so the first predictor is
    (y_PD + ds v, p_PD). The result has `sigma_split` per point: the distance between
    the orbit's sigma_n points n periods apart, which grows like sqrt(|p - p_PD|).
    """
    if not isinstance(branch, xr.Dataset) or branch.attrs.get("kind") != "continuation":
        raise GeardynInputError("branch", type(branch).__name__, "must be a continuation result")
    n_events = branch.sizes.get("event", 0)
    if isinstance(event, bool) or not isinstance(event, (int, np.integer)) or not 0 <= event < n_events:
        raise GeardynInputError("event", event, f"must index the branch's {n_events} events")
    if str(branch["event_kind"].values[event]) != "PD":
        raise GeardynInputError("event", event, f"is a {branch['event_kind'].values[event]}, not a PD")
    parameter = branch.attrs["parameter"]
    n = int(branch.attrs["period"])
    p_pd = float(branch["event_value"].values[event])
    y_pd = branch["event_state"].values[event]
    stop = require_finite("stop", stop)
    settings = _settings(step, min_step, max_step, max_points, events, event_tolerance)
    options = shooting_options(options)
    single = Continuer(set_parameter(system, parameter, p_pd), parameter, n, options, settings)
    single.system = system
    _, M, _ = single.evaluate(y_pd, p_pd)
    mu, V = np.linalg.eig(M)
    k = int(np.argmin(np.abs(mu + 1)))
    v = np.real(V[:, k])
    v /= np.linalg.norm(v)
    cont = Continuer(set_parameter(system, parameter, p_pd), parameter, 2 * n, options, settings)
    cont.system = system
    image, M2, dp = cont.evaluate(y_pd, p_pd)
    first = BranchPoint(y_pd.copy(), p_pd, image, M2, dp, float(np.abs(image - y_pd).max()))
    direction = 1.0 if stop > p_pd else -1.0
    result = follow(cont, first, stop, direction, tangent=np.append(v, 0.0), progress=progress, skip_first=True)
    ds = branch_dataset(cont, result)
    ds.attrs["switched_from"] = f"PD at {parameter} = {p_pd:.12g} of the period-{n} branch"
    return ds


def sigma_split(branch: xr.Dataset, system: DimensionlessSystem, options=None) -> np.ndarray:
    """Per point: max |Phi_{n/2}(y) - y| (sigma_n points half the period apart), n even."""
    n = int(branch.attrs["period"])
    if n % 2:
        raise GeardynInputError("branch", f"period {n}", "sigma_split needs an even period")
    parameter = branch.attrs["parameter"]
    shooter = Shooter(system, n // 2, options)
    out = np.empty(branch.sizes["point"])
    for i in range(out.size):
        y = branch["state"].values[i]
        col = parameter_column(system, parameter, float(branch[parameter].values[i]))
        out[i] = float(np.abs(shooter.residual(y, col)).max())
    return out


def cascade(system: DimensionlessSystem, parameter: str, start: float, stop: float, period: int = 1, *,
            levels: int = 3, options=None, **kwargs) -> tuple[list[xr.Dataset], xr.Dataset]:
    """Follow a period-doubling cascade n -> 2n -> 4n ... between start and stop.

    Returns (branches, table): the branches in order, and a Dataset over `level` with the
    PD values `pd_value` and the ratios `ratio[k] = (p_k - p_{k-1}) / (p_{k+1} - p_k)` of
    successive PD intervals (Feigenbaum's delta in the limit).
    """
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
        raise GeardynInputError("levels", levels, "must be a positive integer")
    branches = [continuation(system, parameter, start, stop, period, options=options, **kwargs)]
    values = []
    for _ in range(levels):
        b = branches[-1]
        pd = [i for i in range(b.sizes["event"]) if b["event_kind"].values[i] == "PD"]
        if values:   # the doubled branch starts on the previous PD: take the next one
            pd = [i for i in pd if abs(b["event_value"].values[i] - values[-1]) > 1e-6]
        if not pd:
            break
        values.append(float(b["event_value"].values[pd[0]]))
        if len(values) == levels:
            break
        branches.append(period_doubling_branch(system, b, pd[0], stop, options=options, **kwargs))
    v = np.array(values)
    ratios = np.full(v.size, np.nan)
    for k in range(1, v.size - 1):
        ratios[k] = (v[k] - v[k - 1]) / (v[k + 1] - v[k])
    table = xr.Dataset({"pd_value": (("level",), v, {"long_name": f"{parameter} of the k-th period doubling"}),
                        "pd_period": (("level",), period * 2 ** np.arange(v.size),
                                      {"long_name": "period of the orbit that doubles"}),
                        "ratio": (("level",), ratios, {"long_name": "(p_k - p_{k-1}) / (p_{k+1} - p_k)"})},
                       coords={"level": np.arange(v.size)}, attrs={"parameter": parameter})
    return branches, table


# ------------------------------------------------------------ two-parameter curves
def bifurcation_curve(system: DimensionlessSystem, branch: xr.Dataset, event: int, parameters: tuple[str, str],
                      values, *, window: float | None = None, options=None, progress=None) -> xr.Dataset:
    """Continue a located SN, PD, NS or grazing point in a second parameter.

    Parameters
    ----------
    system : DimensionlessSystem
        The system of `branch`.
    branch : xarray.Dataset
        A `continuation` result holding the event.
    event : int
        Index into its events table.
    parameters : (str, str)
        (the branch's parameter, the second parameter), e.g. ("omega", "b").
    values : sequence of float
        Values of the second parameter, visited in order (start next to the system's own).
    window : float, optional
        Half-width of the search in the first parameter around the predicted point
        (default 0.02 max(1, |p|)).

    At every value of the second parameter the event is predicted from the last two
    curve points (secant), and located again on a short pseudo-arclength branch in the
    first parameter around the prediction, to the branch's event tolerance. A value where
    it is not found is NaN (flagged in `found`), and the curve goes on.

    Returns
    -------
    xarray.Dataset
        Over `point`: both parameters, `found`, `state`, `multipliers`; attributes
        `event_kind` and `event_surface`.
    """
    if not isinstance(branch, xr.Dataset) or branch.attrs.get("kind") != "continuation":
        raise GeardynInputError("branch", type(branch).__name__, "must be a continuation result")
    n_events = branch.sizes.get("event", 0)
    if isinstance(event, bool) or not isinstance(event, (int, np.integer)) or not 0 <= event < n_events:
        raise GeardynInputError("event", event, f"must index the branch's {n_events} events")
    if not (isinstance(parameters, (tuple, list)) and len(parameters) == 2):
        raise GeardynInputError("parameters", parameters, "must be two names (branch parameter, second parameter)")
    p1, p2 = parameters
    if p1 != branch.attrs["parameter"]:
        raise GeardynInputError("parameters", p1, f"must start with the branch's parameter {branch.attrs['parameter']!r}")
    _check_parameter(system, p2)
    if p2 == p1:
        raise GeardynInputError("parameters", parameters, "must be two different parameters")
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size == 0 or not np.isfinite(vals).all():
        raise GeardynInputError("values", values, "must be finite numbers, at least one")
    for v in vals:
        set_parameter(system, p2, float(v))
    kind = str(branch["event_kind"].values[event])
    surface_label = str(branch["event_surface"].values[event])
    period = int(branch.attrs["period"])
    options = shooting_options(options)
    tol = float(branch.attrs.get("event_tolerance", 1e-9))
    history: list[tuple[float, float, np.ndarray]] = [(math.nan, float(branch["event_value"].values[event]),
                                                       branch["event_state"].values[event].copy())]
    rows = []
    for v in vals:
        # predictor: secant through the last two located points (in the second parameter)
        known = [h for h in history if np.isfinite(h[1])]
        if len(known) >= 2 and np.isfinite(known[-2][0]):
            (a2, a1, ay), (b2, b1, by) = known[-2], known[-1]
            f = (v - b2) / (b2 - a2) if b2 != a2 else 0.0
            p_guess, y_guess = b1 + f * (b1 - a1), by + f * (by - ay)
        else:
            p_guess, y_guess = known[-1][1], known[-1][2]
        w = window if window is not None else 0.02 * max(1.0, abs(p_guess))
        point = _relocate(set_parameter(system, p2, float(v)), system, p1, period, options, tol, kind,
                          surface_label, p_guess, y_guess, w)
        if point is None:
            rows.append((float(v), math.nan, np.full(y_guess.size, np.nan), np.full(y_guess.size, np.nan + 0j)))
            history.append((float(v), math.nan, y_guess))
        else:
            rows.append((float(v), point.p, point.y, point.multipliers))
            history.append((float(v), point.p, point.y))
        if progress is not None:
            progress(1)
    cs = system.compile(FORM)
    labels = list(cs.coordinate_labels) + [f"d{c}" for c in cs.coordinate_labels]
    first = np.array([r[1] for r in rows])
    ds = xr.Dataset({p2: (("point",), np.array([r[0] for r in rows]), {"units": "1"}),
                     p1: (("point",), first, {"units": "1"}),
                     "found": (("point",), np.isfinite(first)),
                     "state": (("point", "coordinate"), np.array([r[2] for r in rows]), {"units": "1"}),
                     "multipliers": (("point", "multiplier"), np.array([r[3] for r in rows]), {"units": "1"}),
                     "event_kind": ((), kind), "event_surface": ((), surface_label)},
                    coords={"point": np.arange(len(rows)), "coordinate": labels,
                            "multiplier": np.arange(len(labels))},
                    attrs={**dataset_attrs(system), "kind": "bifurcation_curve", "parameters": f"{p1},{p2}",
                           "period": period, "event_tolerance": tol})
    return ds


def _relocate(system2, original, p1, period, options, tol, kind, surface_label, p_guess, y_guess, window):
    """The event of `kind` nearest to p_guess on the p1-branch of system2."""
    settings = ContinuationSettings(step=min(0.25 * window, 0.01), min_step=1e-7, max_step=0.5 * window,
                                    max_points=40, event_tolerance=tol, events=(kind,))
    cont = Continuer(system2, p1, period, options, settings)
    surfaces = [s.label for s in cont.shooter.surfaces]
    target = surfaces.index(surface_label) if kind == "grazing" else -1
    start = None
    # start off the predicted point, so the event lies inside an interval, not on its end
    for offset in (-0.5, 0.5, -0.25, 0.25, 0.0):
        start = cont.solve_fixed(y_guess, p_guess + offset * window)
        if start is not None:
            break
    if start is None:
        return None
    found = []
    for direction in (1.0, -1.0):
        first = BranchPoint(start.y, start.p, start.image, start.M, start.dp, start.residual)
        b = follow(cont, first, start.p + direction * window, direction,
                   limits=(p_guess - 2 * window, p_guess + 2 * window))
        found += [e[2] for e in b.events if e[0] == kind and (kind != "grazing" or e[1] == target)]
    if not found:
        return None
    return min(found, key=lambda pt: abs(pt.p - p_guess))
