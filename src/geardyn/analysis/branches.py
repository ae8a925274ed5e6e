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

from geardyn.analysis.orbits import (FORM, Shooter, ShootingError, affine_columns,
                                     check_continuation_value, check_parameter_value, check_period,
                                     damping_basis, is_damping, newton, orbit_summary, parameter_column,
                                     set_parameter, shooting_options, sorted_multipliers, _guess_state,
                                     MONODROMY_METHOD)
from geardyn import schema
from geardyn.errors import GeardynInputError, require_finite, require_positive
from geardyn.schema import RunFailed, Status
from geardyn.model.describe import dataset_attrs
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.threads import shared_pool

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
    status: Status = Status.OK          # why the orbit's sampled run failed (summary None), else ok

    def u(self) -> np.ndarray:
        return np.append(self.y, self.p)


#: compute a corrected point's orbit summary beside its variational equations (2 cores)
_OVERLAP_SUMMARY = True


def _summary_or_none(shooter, y, column):
    try:
        return orbit_summary(shooter, y, column)
    except ShootingError:
        return None


@dataclass
class ContinuationSettings:
    step: float = 0.01          # initial arclength step (in the (y, p) norm)
    min_step: float = 1e-6
    max_step: float = 0.1
    max_points: int = 400
    max_corrector: int = 8
    event_tolerance: float = 1e-9
    events: tuple = EVENT_KINDS
    surfaces: tuple | None = None   # surfaces whose grazing is located (None: every surface)


class Continuer:
    """Corrector, tangent, test functions and event location for one parameter."""

    def __init__(self, system: DimensionlessSystem, parameter: str, period: int, options, settings):
        self.system = system
        self.parameter = parameter
        self.shooter = Shooter(system, period, options)
        self.settings = settings
        self._column_cache: dict[float, np.ndarray] = {}
        self._damping = None
        self._affine_map = None

    # parameter columns
    def column(self, p: float) -> np.ndarray:
        key = float(p)
        col = self._column_cache.get(key)
        if col is None:
            if self.parameter == "omega":       # one row of the block: no need to rebuild the system
                col = self.shooter.compiled.column.copy()
                col[0] = require_positive("omega", key)
            elif self._affine() is not None:    # omega, clearances, damping (also below 0), TE amplitudes
                c0, D = self._affine()
                col = c0 + check_continuation_value(self.system, self.parameter, key) * D[:, 0]
            elif is_damping(self.system, self.parameter):   # linear in it, also below 0
                if self._damping is None:
                    self._damping = damping_basis(self.system, self.parameter)
                col = self._damping[0] + key * self._damping[1]
            else:
                col = parameter_column(self.system, self.parameter, key)
            if len(self._column_cache) > 64:
                self._column_cache.clear()
            self._column_cache[key] = col
        return col

    def _affine(self):
        """The affine map parameter -> column (orbits.affine_columns), None if it is not affine."""
        if self._affine_map is None:
            self._affine_map = affine_columns(self.system, (self.parameter,)) or False
        return self._affine_map or None

    def dp_step(self, p: float) -> float:
        return 1e-6 * max(1.0, abs(p))

    def evaluate(self, y: np.ndarray, p: float):
        h = self.dp_step(p)
        column = self.column(p)
        try:
            sides = (self.column(p + h), self.column(p - h), h)
        except GeardynInputError:
            # at the edge of the parameter's range (k_a = 0, b = 0, ...): a one-sided difference
            try:
                sides = (self.column(p + h), column, 0.5 * h)
            except GeardynInputError:
                sides = (column, self.column(p - h), 0.5 * h)
        return self.shooter.jacobian(y, column, sides)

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

    def correct(self, u_pred: np.ndarray, t: np.ndarray, base: BranchPoint | None = None,
                exact: bool = True, start: np.ndarray | None = None) -> BranchPoint | None:
        """Newton on [Phi - y; t.(u - u_pred)] from u_pred.

        With `base` (a nearby corrected point), its monodromy serves as a chord Jacobian:
        the iterations then cost one map each instead of a finite-difference ensemble, and
        the Jacobian is refreshed only when the residual stops falling fast. The point
        returned carries the monodromy evaluated at itself; with ``exact=False`` (and a
        base) it may carry the chord's instead (``point.exact`` False), for trial points
        whose test function needs no monodromy (a grazing's distance). `start` is the first
        iterate when a better one than `u_pred` is known (the constraint plane stays
        ``t . (u - u_pred) = 0``).
        """
        n = u_pred.size - 1
        u = u_pred.copy() if start is None else np.array(start, dtype=float)
        tol = self.shooter.options.tolerance
        J = None if base is None else self._augmented(base.M, base.dp, t)
        fresh = None
        r_prev = np.inf
        refreshes = 0
        last = None             # (du, G) of the previous chord step: Broyden's update of J
        for k in range(3 * self.settings.max_corrector):
            try:
                if J is None:
                    last = None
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
            G = np.append(F, g)
            if fresh is None and last is not None:
                # Broyden's rank-one update of the chord Jacobian from the step just taken:
                # the chord converges superlinearly instead of linearly (fewer maps per point)
                du_last, G_last = last
                J = J + np.outer(G - G_last - J @ du_last, du_last) / float(du_last @ du_last)
            if r <= tol * (1 + np.abs(u[:n]).max()) and abs(g) <= 1e-10 * (1 + np.abs(u).max()):
                chord = fresh is None and not exact and base is not None
                summary = None
                if fresh is None and not chord and _OVERLAP_SUMMARY:
                    # the point's orbit summary (extremes, distances, motion) on the other core
                    # while this one integrates its variational equations
                    summary = shared_pool("geardyn-orbits", 1).submit(_summary_or_none, self.shooter, u[:n].copy(), self.column(u[n]))
                    try:
                        fresh = self.evaluate(u[:n], u[n])
                    except ShootingError:
                        summary.result()
                        return None
                elif fresh is None and not chord:
                    try:
                        fresh = self.evaluate(u[:n], u[n])
                    except ShootingError:
                        return None
                if chord:
                    M, dp = base.M, base.dp
                else:
                    image, M, dp = fresh
                point = BranchPoint(u[:n].copy(), float(u[n]), image, M, dp, float(np.abs(image - u[:n]).max()))
                point.exact = not chord
                if summary is not None:
                    point.summary = summary.result()
                point.iterations = k
                point.refreshes = refreshes
                return point
            if fresh is None and r > 0.25 * r_prev:
                J = None            # the chord stalls: refresh the Jacobian at this u
                r_prev = np.inf
                continue
            r_prev = r
            try:
                du = np.linalg.solve(J, -G)
            except np.linalg.LinAlgError:
                return None
            if not np.isfinite(du).all() or np.abs(du).max() > 10 * (1 + np.abs(u).max()):
                return None
            last = (du, G)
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
                point.status = Status.OK
            except ShootingError as exc:
                point.summary = None
                point.status = exc.status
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
            wanted = self.settings.surfaces
            for k in np.flatnonzero(np.isfinite(ga) & np.isfinite(gb) & (np.sign(ga) * np.sign(gb) < 0)):
                if wanted is None or self.shooter.surfaces[k].label in wanted:
                    found.append(("grazing", int(k)))
        return found

    def _exact(self, point: BranchPoint | None) -> BranchPoint | None:
        """The point with its own monodromy (a chord trial point gets it evaluated now)."""
        if point is None or getattr(point, "exact", True):
            return point
        try:
            point.image, point.M, point.dp = self.evaluate(point.y, point.p)
        except ShootingError:
            return None
        point.residual = float(np.abs(point.image - point.y).max())
        point.multipliers = None
        point.exact = True
        return point

    def test_value(self, point: BranchPoint, kind: str, surface: int) -> float:
        t = self.tests(point)
        return float(t["grazing"][surface]) if kind == "grazing" else float(t[kind])

    def locate(self, a: BranchPoint, b: BranchPoint, kind: str, surface: int) -> BranchPoint | None:
        """The event between a and b on the branch, to event_tolerance in the parameter.

        Regula falsi with the Anderson-Bjorck weights on the test function along the
        arclength s of the tangent at a, with a corrector at every trial point (order about
        1.7, always bracketing)."""
        t = a.tangent
        ua = a.u()
        span = float(t @ (b.u() - ua))
        # (s, f, p, corrected point) of the bracket: 1 the latest trial, 0 the other end
        s0, f0, p0, A0 = 0.0, self.test_value(a, kind, surface), a.p, a
        s1, f1, p1, A1 = span, self.test_value(b, kind, surface), b.p, b
        best = None
        tol = self.settings.event_tolerance
        # a grazing's test function is the orbit's distance to the surface: the trial points
        # need no monodromy of their own (evaluated once, at the located point)
        exact = kind != "grazing"

        def trial(s):
            # first iterate: the chord between the bracket's corrected points (much nearer the
            # branch than the tangent line); chord Jacobian: the nearer bracket end with its own M
            w = (s - s0) / (s1 - s0) if s1 != s0 else 0.0
            start = A0.u() + w * (A1.u() - A0.u())
            near = [q for q in ((A0, abs(s - s0)), (A1, abs(s - s1))) if getattr(q[0], "exact", True)]
            base = min(near, key=lambda q: q[1])[0] if near else a
            return self.correct(ua + s * t, t, base=base, exact=exact, start=start)

        scale = min(abs(f0), abs(f1))
        raw0 = f0                       # the test function at the kept end, unweighted
        for _ in range(60):
            s = s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else 0.5 * (s0 + s1)
            if not (min(s0, s1) < s < max(s0, s1)):
                s = 0.5 * (s0 + s1)
            previous = best
            point = trial(s)
            if point is None:
                s = 0.5 * (s0 + s1)
                point = trial(s)
                if point is None:
                    return self._exact(best)
            fs = self.test_value(point, kind, surface)
            best = point
            if not np.isfinite(fs):
                return None
            if fs == 0:
                break
            if np.sign(fs) != np.sign(f1):
                s0, f0, p0, A0, raw0 = s1, f1, p1, A1, f1
            else:                        # the other end is kept: weigh it down (Anderson-Bjorck)
                m = 1.0 - fs / f1
                f0 *= m if m > 0 else 0.5
            s_last = s1 if previous is not None else None
            s1, f1, p1, A1 = s, fs, point.p, point
            # near a fold p(s) is flat: bracket the arclength too, so that p is known to tol
            # there as well (p - p* ~ (s - s*)^2)
            if abs(p1 - p0) <= tol and abs(s1 - s0) <= 0.1 * math.sqrt(tol):
                break
            # superlinear convergence: the last step bounds the error; stop once it is far below
            # the tolerance in both p and s (the far end of the bracket may lag behind)
            if previous is not None and s_last is not None and abs(point.p - previous.p) <= tol \
                    and abs(s - s_last) <= 0.1 * math.sqrt(tol) and abs(fs) <= 1e-9 * max(scale, 1e-300):
                break
            # a grazing's distance jumps where the nearest turning point changes: the bracket
            # shrinks but neither end's value does; that is no grazing
            if kind == "grazing" and abs(s1 - s0) <= 1e-2 * abs(span) and min(abs(raw0), abs(f1)) > 0.1 * scale:
                return None
        best = self._exact(best)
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
    end_status: Status = Status.OK     # NOT_CONVERGED: the corrector failed before the branch reached its end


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
        u_pred = current.u() + ds * t
        nxt = cont.correct(u_pred, t, base=None if (skip_first and current is first) else current)
        # a correction longer than the step itself landed on another part of the branch (or
        # another branch) along the constraint plane: retry shorter
        if nxt is not None and np.linalg.norm(nxt.u() - u_pred) > ds and ds > st.min_step * 4:
            nxt = None
        if nxt is None:
            ds /= 2
            if ds < st.min_step:
                branch.stop_reason = f"step below min_step at {cont.parameter} = {current.p:.10g}"
                branch.end_status = Status.NOT_CONVERGED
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
                 event_tolerance: float | None = None, surfaces=None, options=None, progress=None,
                 throw: bool = False, **fixed) -> xr.Dataset:
    """Follow a branch of n-periodic orbits in one dimensionless parameter, through folds.

    Parameters
    ----------
    system : DimensionlessSystem
    parameter : str
        Any dimensionless parameter by name (omega, b, b_n2, k_a, e_m2, f_m1, ...). A torque
        f_mg scales every torque by the same factor, so the balance is kept. ``"rpm"`` (of
        ``gear=``) or ``"backlash_um"``: start and stop in rpm / um, continued in omega / b.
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
    surfaces : sequence of str, optional
        Labels of the clearance surfaces whose grazing is located (e.g. ``["12 drive",
        "12 back"]``); default every surface. The distances of all are still reported.
    options : dict, ShootingOptions or SolverOptions, optional
        Integration and Newton settings (see `periodic_orbit`).
    progress : callable, optional
        Called with 1 after every branch point.
    throw : bool
        Raise :class:`geardyn.RunFailed` when a point failed or the corrector gave up
        before `stop` (see Returns); by default the branch is returned with its statuses.
    **fixed : float
        Other dimensionless parameters to set first, and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        Dimension `point`: `status` (geardyn.Status: ``ok``, or why the sampled orbit
        run of a corrected point failed), the parameter (variable named after it),
        `stable`, `multipliers`, `x_min`, `x_max`, `kv_max` (point, pair), `motion`,
        `clearance_distance` (point, surface), `orbit_state`, `arclength`. Dimension
        `event`: `event_kind`, `event_value`, `event_surface`, `event_multipliers`,
        `event_state`. Attributes `stop_reason` and `end_status`: ``ok``, or
        ``not_converged`` when the corrector failed (step below `min_step`) before
        `stop`. Names and units from geardyn.schema (product "continuation").

    Raises
    ------
    GeardynInputError
        For an unknown parameter, equal or invalid start and stop, a bad period, step,
        event kind or option.
    ShootingError
        A :class:`geardyn.RunFailed` (status ``not_converged``, or the integration's
        failure): when no periodic orbit is found at `start` (whatever `throw`).
    RunFailed
        With ``throw=True``: a point with a failed status, or ``end_status`` not ``ok``.

    Examples
    --------
    The single pair's S-shaped branch: a grazing, then two saddle-nodes (folds).

    >>> import geardyn
    >>> branch = geardyn.continuation(geardyn.load("single-pair"), "omega", 0.58, 0.8, step=0.02)
    >>> branch["event_kind"].values.tolist(), branch["event_value"].values.round(4).tolist()
    (['grazing', 'SN', 'SN'], [0.7411, 0.7557, 0.6177])
    """
    from geardyn.units import engineering_keywords

    # parameter "rpm" (of gear=) / "backlash_um": start and stop in those units; rpm=, torque=, ... fixed
    point = engineering_keywords(system, fixed, parameter=parameter,
                                 values=np.array([require_finite("start", start), require_finite("stop", stop)]))
    system, fixed = point.system, point.fixed
    if point.parameter != parameter:
        parameter, (start, stop) = point.parameter, (float(v) for v in point.values)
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
    if surfaces is not None:
        labels = [x.label for x in Shooter(system, period, options).surfaces]
        surfaces = tuple(surfaces) if not isinstance(surfaces, str) else (surfaces,)
        for label in surfaces:
            if label not in labels:
                raise GeardynInputError("surfaces", label, "unknown; valid: " + ", ".join(labels))
        settings.surfaces = surfaces
    # both ends valid before any work (a damping ratio may be continued below 0: see parameter_column)
    check_parameter_value(system, parameter, start)
    check_parameter_value(system, parameter, stop)
    base = set_parameter(system, parameter, max(start, 0.0) if is_damping(system, parameter) else start)
    cont = Continuer(base, parameter, period, options, settings)
    cont.system = system
    y0 = _guess_state(cont.shooter, guess, cont.column(start))
    first = cont.solve_fixed(y0, start)
    if first is None:
        raise ShootingError(f"no periodic orbit of period {period} found at {parameter} = {start} from the "
                            "given start; give a guess or another start", Status.NOT_CONVERGED)
    direction = 1.0 if stop > start else -1.0
    branch = follow(cont, first, stop, direction, progress=progress)
    return _finish(branch_dataset(cont, branch), throw)


def _finish(ds: xr.Dataset, throw: bool) -> xr.Dataset:
    """throw=True: RunFailed for the first failed point, else for a branch or curve that
    ended because the corrector failed (``end_status``)."""
    if throw:
        schema.raise_on_failure(ds)
        end = Status.from_name(ds.attrs.get("end_status", "ok"))
        if end.failed:
            raise RunFailed(end, ds.attrs["stop_reason"])
    return ds


# ---------------------------------------------------------------------- datasets
def branch_dataset(cont: Continuer, branch: Branch) -> xr.Dataset:
    """The `continuation` Dataset (names, dims and units from geardyn.schema)."""
    sh = cont.shooter
    cs = sh.compiled
    nm = cs.n_mesh
    pts = [cont.complete(p) for p in branch.points]
    n = sh.n_state
    K = len(pts)
    pairs = list(cs.mesh_labels)
    surfaces = [s.label for s in sh.surfaces]
    labels = schema.state_labels(cs.coordinate_labels)

    def summ(p, key, size, fill=np.nan, dtype=float):
        return p.summary[key] if p.summary is not None else np.full(size, fill, dtype=dtype)

    def a(name, **extra):
        return schema.attrs(name, product="continuation", **extra)

    PT, P, ST, EV, M = schema.POINT, schema.PAIR, schema.STATE, schema.EVENT, schema.MULTIPLIER
    mu = np.array([p.multipliers for p in pts])
    stable = np.abs(mu).max(axis=1) < 1
    ev = branch.events
    ev_mu = np.array([e[2].multipliers for e in ev]).reshape(len(ev), n)
    failed = ["failed"] * nm
    data = {
        "status": ((PT,), np.array([p.status.label for p in pts], dtype=object), a("status")),
        cont.parameter: ((PT,), np.array([p.p for p in pts]), a("<parameter>", long_name=cont.parameter)),
        "arclength": ((PT,), np.array([p.arclength for p in pts]), a("arclength")),
        "stable": ((PT,), stable, a("stable")),
        "multipliers": ((PT, M), mu, a("multipliers")),
        "n_unstable": ((PT,), (np.abs(mu) > 1).sum(axis=1), a("n_unstable")),
        "residual": ((PT,), np.array([p.residual for p in pts]), a("residual")),
        "orbit_state": ((PT, ST), np.array([p.y for p in pts]), a("orbit_state")),
        "x_min": ((PT, P), np.array([summ(p, "x_min", nm) for p in pts]), a("x_min")),
        "x_max": ((PT, P), np.array([summ(p, "x_max", nm) for p in pts]), a("x_max")),
        "kv_max": ((PT, P), np.array([summ(p, "kv_max", nm) for p in pts]), a("kv_max")),
        "motion": ((PT, P), np.array([p.summary["motion"] if p.summary else failed for p in pts],
                                     dtype=object).reshape(K, nm), a("motion")),
        "motion_nti": ((PT, P), np.array([p.summary["motion_nti"] if p.summary else failed for p in pts],
                                         dtype=object).reshape(K, nm), a("motion_nti")),
        "backlash": ((PT, P), np.array([sh.gaps(cont.column(p.p))[:nm] for p in pts]), a("backlash")),
        "clearance_distance": ((PT, schema.SURFACE), np.array([summ(p, "distance", len(surfaces)) for p in pts]),
                               a("clearance_distance")),
        "event_kind": ((EV,), np.array([e[0] for e in ev], dtype=object), a("event_kind")),
        "event_value": ((EV,), np.array([e[2].p for e in ev], dtype=float),
                        a("event_value", long_name=f"{cont.parameter} at the located event")),
        "event_surface": ((EV,), np.array([surfaces[e[1]] if e[0] == "grazing" else "" for e in ev], dtype=object),
                          a("event_surface")),
        "event_multipliers": ((EV, M), ev_mu, a("event_multipliers")),
        "event_state": ((EV, ST), np.array([e[2].y for e in ev]).reshape(len(ev), n), a("event_state")),
        "event_arclength": ((EV,), np.array([e[2].arclength for e in ev], dtype=float), a("event_arclength")),
    }
    ds = xr.Dataset(data, coords={PT: np.arange(K), M: np.arange(n), P: pairs, schema.SURFACE: surfaces,
                                  ST: labels, EV: np.arange(len(ev))},
                    attrs={**dataset_attrs(cont.system), "kind": "continuation", "parameter": cont.parameter,
                           "period": int(sh.period), "form": FORM, "stop_reason": branch.stop_reason,
                           "end_status": branch.end_status.label,
                           "rtol": sh.options.rtol, "event_tolerance": cont.settings.event_tolerance,
                           "monodromy_method": MONODROMY_METHOD})
    ds[ST].attrs = dict(schema.STATE_ATTRS)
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
                           options=None, progress=None, throw: bool = False) -> xr.Dataset:
    """Switch at a located period doubling onto the doubled orbit and follow it to `stop`.

    Parameters
    ----------
    system : DimensionlessSystem
        The system the branch was computed for (with the same fixed parameters).
    branch : xarray.Dataset
        A `continuation` result; `event` indexes its events table (must be "PD").
    stop : float
        The doubled branch is followed until the parameter passes `stop`.
    step, min_step, max_step, max_points, events, event_tolerance, options, progress, throw
        As in `continuation`.

    The doubled branch leaves the PD point along the eigenvector v of the multiplier -1,
    at constant parameter (a pitchfork of the 2n-fold map), so the first predictor is
    (y_PD + ds v, p_PD). `sigma_split(result, system)` gives per point the distance
    between the orbit's sigma_n points n periods apart, which grows like
    sqrt(|p - p_PD|).

    Returns
    -------
    xarray.Dataset
        A `continuation` result of period 2n, with the attribute `switched_from`.

    Raises
    ------
    GeardynInputError
        For a `branch` that is not a continuation result or an `event` that is not the
        index of one of its PD events.
    RunFailed
        With ``throw=True``, as in `continuation`.

    Examples
    --------
    >>> import geardyn
    >>> pair = geardyn.load("single-pair").with_params(xi_n2=0.05, eps_n2=0.2, e_m2=0.1, b=1)
    >>> branch = geardyn.continuation(pair, "omega", 1.55, 1.62)
    >>> [round(float(v), 6) for k, v in zip(branch["event_kind"].values, branch["event_value"].values) if k == "PD"]
    [1.598249]
    >>> doubled = geardyn.period_doubling_branch(pair, branch, 0, stop=1.62)
    >>> doubled.attrs["period"], bool(doubled["stable"].values[-1])
    (2, True)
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
    return _finish(ds, throw)


def sigma_split(branch: xr.Dataset, system: DimensionlessSystem, options=None) -> np.ndarray:
    """Per point: max |Phi_{n/2}(y) - y| (sigma_n points half the period apart), n even."""
    n = int(branch.attrs["period"])
    if n % 2:
        raise GeardynInputError("branch", f"period {n}", "sigma_split needs an even period")
    parameter = branch.attrs["parameter"]
    shooter = Shooter(system, n // 2, options)
    out = np.empty(branch.sizes["point"])
    for i in range(out.size):
        y = branch["orbit_state"].values[i]
        col = parameter_column(system, parameter, float(branch[parameter].values[i]))
        out[i] = float(np.abs(shooter.residual(y, col)).max())
    return out


def cascade(system: DimensionlessSystem, parameter: str, start: float, stop: float, period: int = 1, *,
            levels: int = 3, options=None, **kwargs) -> tuple[list[xr.Dataset], xr.Dataset]:
    """Follow a period-doubling cascade n -> 2n -> 4n ... between start and stop.

    Parameters
    ----------
    system : DimensionlessSystem
    parameter : str
        The continued parameter.
    start, stop : float
        The first branch (period `period`) runs from `start` to `stop`; every doubled
        branch from its PD to `stop`.
    period : int
        Period of the first branch.
    levels : int
        PD points to locate at most.
    options : dict, ShootingOptions or SolverOptions, optional
        As in `continuation`.
    **kwargs
        Further `continuation` settings (step, max_points, throw, ...).

    Returns
    -------
    (list of xarray.Dataset, xarray.Dataset)
        The branches in order, and a Dataset over `level` with the PD values
        `pd_value`, the periods that double `pd_period` and the ratios
        `ratio[k] = (p_k - p_{k-1}) / (p_{k+1} - p_k)` of successive PD intervals
        (Feigenbaum's delta in the limit; NaN at the ends).

    Raises
    ------
    GeardynInputError
        For `levels` that is not a positive integer, or bad `continuation` input.
    ShootingError
        When no orbit is found at `start`.
    RunFailed
        With ``throw=True``, as in `continuation`.

    Examples
    --------
    >>> import geardyn
    >>> pair = geardyn.load("single-pair").with_params(xi_n2=0.05, eps_n2=0.2, e_m2=0.15, b=1)
    >>> branches, table = geardyn.cascade(pair, "omega", 1.9, 1.75, levels=1)
    >>> table["pd_value"].values.round(6).tolist(), table["pd_period"].values.tolist()
    ([1.806756], [1])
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
class _LineContinuer(Continuer):
    """Orbits along a straight line of the (p1, p2) plane: (p1, p2) = origin + s * direction."""

    def __init__(self, system, names, origin, direction, period, options, settings):
        super().__init__(system, names[0], period, options, settings)
        self.names = names
        self.origin = np.asarray(origin, dtype=float)
        self.direction = np.asarray(direction, dtype=float)
        self.parameter = "s"

    def plane(self, s: float) -> np.ndarray:
        return self.origin + float(s) * self.direction

    def column(self, s: float) -> np.ndarray:
        key = float(s)
        col = self._column_cache.get(key)
        if col is None:
            p1v, p2v = self.plane(key)
            affine = affine_columns(self.system, tuple(self.names))
            try:
                if affine is not None:          # no system rebuilt per trial value
                    c0, D = affine
                    col = c0 + D @ np.array([check_continuation_value(self.system, n, v)
                                             for n, v in zip(self.names, (p1v, p2v))])
                else:
                    col = parameter_column(set_parameter(self.system, self.names[1], p2v), self.names[0], p1v)
            except GeardynInputError as exc:    # the line left the valid region (omega <= 0, b < 0, ...)
                raise ShootingError(str(exc)) from None
            if len(self._column_cache) > 64:
                self._column_cache.clear()
            self._column_cache[key] = col
        return col

    def dp_step(self, p: float) -> float:
        return 1e-6 * max(1.0, float(np.abs(self.origin).max()))

    def solve_fixed(self, y0: np.ndarray, p: float) -> BranchPoint | None:
        try:
            return super().solve_fixed(y0, p)
        except ShootingError:
            return None


@dataclass
class _CurvePoint:
    plane: np.ndarray        # (p1, p2)
    y: np.ndarray
    multipliers: np.ndarray


def _secant_on_line(cont, kind, target, width, y_guess, tol):
    """The event on the line by the secant method on its test function, each trial an orbit
    solved by Newton at fixed s (warm-started from the last): a few maps per trial, no branch.
    Only for test functions with a regular orbit at the event (grazing, PD: M - I regular);
    None when it does not converge (the caller falls back on continuation along the line)."""
    def value(s, y):
        point = cont.solve_fixed(y, s)
        if point is None:
            return None, None
        return cont.test_value(point, kind, target), point

    f0, p0 = value(0.0, y_guess)
    if p0 is None:
        return None
    h = 0.05 * width
    f1, p1 = value(h, p0.y)
    if p1 is None:
        return None
    s0, s1 = 0.0, h
    for _ in range(12):
        if not (np.isfinite(f0) and np.isfinite(f1)) or f1 == f0:
            return None
        s2 = s1 - f1 * (s1 - s0) / (f1 - f0)
        if abs(s2) > width:
            return None
        f2, p2 = value(s2, p1.y)
        if p2 is None:
            return None
        if abs(s2 - s1) <= tol and abs(f2) <= 1e-9 * (1 + abs(f0)):
            return p2
        s0, f0, s1, f1, p1 = s1, f1, s2, f2, p2
    return None


def _locate_on_line(system, names, origin, direction, width, period, options, tol, kind, target, y_guess):
    """The event of `kind` (surface index `target` for a grazing) on the segment
    origin + s direction, |s| <= width, nearest to s = 0."""
    if kind in ("grazing", "PD"):
        quick = ContinuationSettings(step=0.25 * width, min_step=1e-6 * width, max_step=0.5 * width,
                                     max_points=40, event_tolerance=tol, events=(kind,))
        line = _LineContinuer(system, names, origin, direction, period, options, quick)
        point = _secant_on_line(line, kind, target, width, y_guess, tol)
        if point is not None:
            line.complete(point)
            return _CurvePoint(line.plane(point.p), point.y.copy(), point.multipliers)
    settings = ContinuationSettings(step=0.25 * width, min_step=1e-6 * width, max_step=0.5 * width,
                                    max_points=40, event_tolerance=tol, events=(kind,))
    cont = _LineContinuer(system, names, origin, direction, period, options, settings)
    start = None
    for s0 in (0.0, 0.3 * width, -0.3 * width):
        start = cont.solve_fixed(y_guess, s0)
        if start is not None:
            break
    if start is None:
        return None
    found = []
    for sign in (1.0, -1.0):
        first = BranchPoint(start.y, start.p, start.image, start.M, start.dp, start.residual)
        try:
            b = follow(cont, first, sign * width, sign, limits=(-2 * width, 2 * width))
        except ShootingError:
            continue
        found += [e[2] for e in b.events if e[0] == kind and (kind != "grazing" or e[1] == target)]
    if not found:
        return None
    best = min(found, key=lambda pt: abs(pt.p))
    cont.complete(best)
    return _CurvePoint(cont.plane(best.p), best.y.copy(), best.multipliers)


def bifurcation_curve(system: DimensionlessSystem, branch: xr.Dataset, event: int, parameters: tuple[str, str],
                      values, *, first_range: tuple[float, float] | None = None, step: float | None = None,
                      min_step: float | None = None, max_points: int = 200, options=None,
                      progress=None, throw: bool = False) -> xr.Dataset:
    """Continue a located SN, PD, NS or grazing point in two parameters, through turns.

    The curve is followed by pseudo-arclength in the plane of the two parameters: from
    the last point ``P_k`` with unit tangent ``T_k`` the next point is predicted at
    ``P_k + ds T_k``, and the event is located again (to the branch's event tolerance) on
    a short orbit branch along the normal line through the prediction,
    ``P_k + ds T_k + s N_k``. The curve may therefore turn in either parameter (a fold
    of the curve, where the second parameter has an extremum), which following it in
    the second parameter alone cannot pass. The tangent is the secant of the last two
    points; ``ds`` grows after an easy step and halves when the event is not found.

    Parameters
    ----------
    system : DimensionlessSystem
        The system of `branch` (its value of the second parameter is the curve's start).
    branch : xarray.Dataset
        A `continuation` result holding the event.
    event : int
        Index into its events table.
    parameters : (str, str)
        (the branch's parameter, the second parameter), e.g. ``("omega", "b")``.
    values : sequence of float
        The range of the second parameter: the curve is followed from the event in both
        directions until the second parameter leaves ``[min(values), max(values)]``
        (the end points are solved on the range's edges), or `max_points` is reached.
    first_range : (float, float), optional
        The curve also stops when the first parameter leaves this range (default: none).
    step : float, optional
        Initial arclength step in the plane (default: a tenth of the range of `values`).
    min_step : float, optional
        Smallest step before the curve is given up (default ``1e-4 step``).
    max_points : int
        Points at most on each side of the start.
    options : dict, ShootingOptions or SolverOptions, optional
        Integration and Newton settings (see `periodic_orbit`).
    progress : callable, optional
        Called with 1 after every curve point.
    throw : bool
        Raise :class:`geardyn.RunFailed` when a side of the curve ended because the
        event was no longer found (``end_status`` ``not_converged``).

    Returns
    -------
    xarray.Dataset
        Over `point` (ordered along the curve): `status` (``ok``: every point kept is
        a located event), both parameters, `arclength` (in the plane), `found`,
        `orbit_state` (point, state), `multipliers`; scalars `curve_event_kind`,
        `curve_event_surface`; attributes `parameters`, `event_kind`, `event_surface`,
        `stop_reason` and `end_status` (``ok``, or ``not_converged`` when a side ended
        with the step below `min_step`: the event was not located any more).

    Raises
    ------
    GeardynInputError
        For a `branch` that is not a continuation result, an `event` that is not an index
        of its events, unknown or equal parameters, or an empty or non-finite `values`.
    RunFailed
        With ``throw=True``, when ``end_status`` is not ``ok``.

    Examples
    --------
    The grazing of the single pair with constant stiffness, followed in ``e_m2``:

    >>> import geardyn
    >>> pair = geardyn.load("single-pair").with_params(eps_n2=0.0)
    >>> branch = geardyn.continuation(pair, "omega", 0.6, 0.72, events=("grazing",))
    >>> curve = geardyn.bifurcation_curve(pair, branch, 0, ("omega", "e_m2"), [0.1, 0.11])
    >>> str(curve["curve_event_kind"].values), float(curve["e_m2"][-1])
    ('grazing', 0.11)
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
    lo, hi = float(vals.min()), float(vals.max())
    set_parameter(system, p2, lo)
    set_parameter(system, p2, hi)
    if first_range is None:
        f_lo, f_hi = -np.inf, np.inf
    else:
        f_lo, f_hi = (require_finite("first_range", float(v)) for v in first_range)
        if not f_lo < f_hi:
            raise GeardynInputError("first_range", first_range, "must be (low, high) with low < high")
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
        raise GeardynInputError("max_points", max_points, "must be a positive integer")
    kind = str(branch["event_kind"].values[event])
    surface_label = str(branch["event_surface"].values[event])
    period = int(branch.attrs["period"])
    options = shooting_options(options)
    tol = float(branch.attrs.get("event_tolerance", 1e-9))
    surfaces = [x.label for x in Shooter(system, period, options).surfaces]
    target = surfaces.index(surface_label) if kind == "grazing" else -1
    p2_0 = float(system[p2])
    span = max(hi - lo, 1e-3 * max(1.0, abs(p2_0)))
    ds0 = require_positive("step", step) if step is not None else 0.1 * span
    ds_min = require_positive("min_step", min_step) if min_step is not None else 1e-4 * ds0
    start = _CurvePoint(np.array([float(branch["event_value"].values[event]), p2_0]),
                        branch["event_state"].values[event].copy(), branch["event_multipliers"].values[event].copy())
    locate = lambda origin, direction, width, y: _locate_on_line(  # noqa: E731
        system, (p1, p2), origin, direction, width, period, options, tol, kind, target, y)

    def inside(P):
        return lo - 1e-12 <= P[1] <= hi + 1e-12 and f_lo <= P[0] <= f_hi

    gave_up = []        # a side whose event was lost (step below min_step)

    def side(sign: float) -> tuple[list[_CurvePoint], str]:
        pts = [start]
        eps = 1e-12 * max(1.0, abs(p2_0))
        if (sign > 0 and p2_0 >= hi - eps) or (sign < 0 and p2_0 <= lo + eps):
            return [], "at the edge of the range"
        T = np.array([0.0, sign])           # the first step: the second parameter alone
        ds = ds0
        while len(pts) <= max_points:
            P, y = pts[-1].plane, pts[-1].y
            if len(pts) >= 2:
                d = np.linalg.norm(pts[-1].plane - pts[-2].plane)
                y_pred = y + ds * (y - pts[-2].y) / d if d > 0 else y
            else:
                y_pred = y
            Q = P + ds * T
            edge = None
            if not lo <= Q[1] <= hi:         # the prediction leaves the range: land on its edge
                edge = hi if Q[1] > hi else lo
                frac = (edge - P[1]) / (Q[1] - P[1]) if Q[1] != P[1] else 0.0
                Q = P + frac * (Q - P)
                Q[1] = edge
            N = np.array([1.0, 0.0]) if edge is not None else np.array([-T[1], T[0]])
            width = max(0.5 * ds, 2 * ds_min)
            if len(pts) == 1:                # no secant yet: search wider along the first parameter
                width = max(width, 0.02 * max(1.0, abs(P[0])))
            point = locate(Q, N, width, y_pred)
            if point is not None and edge is not None:
                point.plane[1] = edge
            if point is None or (len(pts) >= 2 and float((point.plane - P) @ T) <= 0):
                ds /= 2
                if ds < ds_min:
                    gave_up.append(True)
                    return pts[1:], f"step below min_step at ({p1}, {p2}) = ({P[0]:.8g}, {P[1]:.8g})"
                continue
            if not inside(point.plane):
                return pts[1:], f"left the range at ({p1}, {p2}) = ({point.plane[0]:.8g}, {point.plane[1]:.8g})"
            chord = point.plane - P
            T_new = chord / np.linalg.norm(chord)
            pts.append(point)
            if progress is not None:
                progress(1)
            if edge is not None:
                return pts[1:], f"reached {p2} = {edge:.10g}"
            # easy step (the event near the prediction, the direction kept): longer steps
            offset = abs(float((point.plane - Q) @ N))
            if offset < 0.1 * width and float(T_new @ T) > 0.99:
                ds = min(2 * ds, 4 * ds0)
            elif offset > 0.5 * width:
                ds = max(0.5 * ds, ds_min)
            T = T_new
        return pts[1:], f"max_points ({max_points}) reached"

    down, why_down = side(-1.0)
    up, why_up = side(1.0)
    rows = down[::-1] + [start] + up
    plane = np.array([r.plane for r in rows])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plane, axis=0), axis=1))])
    arc -= arc[len(down)]
    cs = system.compile(FORM)
    labels = schema.state_labels(cs.coordinate_labels)

    def a(name, **extra):
        return schema.attrs(name, product="bifurcation_curve", **extra)

    PT = schema.POINT
    ds = xr.Dataset({"status": ((PT,), np.full(len(rows), Status.OK.label, dtype=object), a("status")),
                     p2: ((PT,), plane[:, 1], a("<p2>", long_name=p2)),
                     p1: ((PT,), plane[:, 0], a("<p1>", long_name=f"{p1} at the located {kind}")),
                     "arclength": ((PT,), arc, a("arclength", long_name="arclength along the curve in the plane")),
                     "found": ((PT,), np.ones(len(rows), dtype=bool), a("found")),
                     "orbit_state": ((PT, schema.STATE), np.array([r.y for r in rows]), a("orbit_state")),
                     "multipliers": ((PT, schema.MULTIPLIER), np.array([r.multipliers for r in rows]),
                                     a("multipliers")),
                     "curve_event_kind": ((), kind, a("curve_event_kind")),
                     "curve_event_surface": ((), surface_label, a("curve_event_surface"))},
                    coords={PT: np.arange(len(rows)), schema.STATE: labels,
                            schema.MULTIPLIER: np.arange(len(labels))},
                    attrs={**dataset_attrs(system), "kind": "bifurcation_curve", "parameters": f"{p1},{p2}",
                           "period": period, "event_tolerance": tol, "event_kind": kind,
                           "event_surface": surface_label,
                           "stop_reason": f"decreasing {p2}: {why_down}; increasing {p2}: {why_up}",
                           "end_status": (Status.NOT_CONVERGED if gave_up else Status.OK).label})
    ds[schema.STATE].attrs = dict(schema.STATE_ATTRS)
    return _finish(ds, throw)
