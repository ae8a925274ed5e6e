"""Compute everything the paper shows, at a chosen resolution, for one system."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import xarray as xr

from geardyn.analysis.branches import bifurcation_curve, cascade, continuation, storable
from geardyn.analysis.orbits import ShootingError
from geardyn.errors import GeardynInputError
from geardyn.options import SolverOptions
from geardyn.analysis.simulate import simulate
from geardyn.model.describe import engineering_units
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.report.calibration import first_grazing
from geardyn.sweeps.bifurcation import bifurcation

from geardyn.report.paper import FIG4_OMEGAS, FIG7_BACKLASH, FIG8_BACKLASH, FIG8_OMEGA  # noqa: E402  (where the paper looked)


@dataclass(frozen=True)
class Resolution:
    name: str
    sweep_points: int          # Fig. 2 and Fig. 7 sweeps over [0.1, 3.1]
    fine_points: int           # Fig. 3 sweep around the first grazing
    map_omega: int
    map_b: int
    transient: int             # simulate runs (Figs. 4, 8)
    periods: int
    config: SolverOptions = SolverOptions()


RESOLUTIONS = {
    "full": Resolution("full", 301, 161, 301, 31, 300, 64),
    "quick": Resolution("quick", 61, 41, 31, 11, 200, 32, SolverOptions(transient_max=192, max_period=64)),
    "tiny": Resolution("tiny", 13, 9, 7, 3, 40, 8,
                       SolverOptions(transient_min=16, transient_max=32, max_period=8, record_min=8, samples=16)),
}


@dataclass
class Study:
    """The datasets behind every figure and claim, plus unit conversions."""

    system: DimensionlessSystem
    resolution: Resolution
    fig2: xr.Dataset = None
    fig3: xr.Dataset = None
    fig4: dict = field(default_factory=dict)
    maps: xr.Dataset = None
    fig7: dict = field(default_factory=dict)
    fig8: xr.Dataset = None
    grazing: float = float("nan")
    grazing_jump: dict = field(default_factory=dict)
    grazing_sweep: float = float("nan")    # the sweeps' bracket of the first grazing (first_grazing)
    branch: xr.Dataset = None              # the period-1 branch through the Fig. 3 window, events located
    cascade: xr.Dataset = None             # located PDs of the period-1, 2, ... orbits down from the top omega
    cascade_branches: list = field(default_factory=list)
    curves: list = field(default_factory=list)   # bifurcation_curve results in (omega, b) for the maps

    @property
    def units(self) -> dict:
        return engineering_units(self.system)

    @property
    def um(self) -> float:
        return self.units["um_per_x"]

    @property
    def newton(self) -> float:
        return self.units["newton_per_kv"]

    @property
    def large_b(self) -> xr.Dataset:
        return self.fig2

    @property
    def large_b_value(self) -> float:
        return float(self.fig2["backlash"].values[0])

    def units_text(self, omega: float) -> str:
        u = self.units
        rpm = omega * u["input_rpm_per_omega"]
        hz = omega * u["mesh_hz_per_omega"]
        return f"{rpm:.0f} rpm input, {hz:.0f} Hz mesh" if math.isfinite(rpm) else f"{hz:.0f} Hz mesh"

    def interval_text(self, interval) -> str:
        """[a, b] with the input speeds and mesh frequencies of both ends."""
        a, b = interval
        u = self.units
        rpm, hz = u["input_rpm_per_omega"], u["mesh_hz_per_omega"]
        speed = f"{a * rpm:.0f}-{b * rpm:.0f} rpm, " if math.isfinite(rpm) else ""
        return f"[{a:.4g}, {b:.4g}] ({speed}{a * hz:.0f}-{b * hz:.0f} Hz)"

    def datasets(self) -> dict[str, xr.Dataset]:
        out = {"fig2_bifurcation": self.fig2, "fig3_hysteresis": self.fig3, "fig5_6_map": self.maps,
               "fig8_response": self.fig8}
        out.update({f"fig4_omega_{w:g}": ds for w, ds in self.fig4.items()})
        out.update({f"fig7_b_{b:g}": ds for b, ds in self.fig7.items()})
        if self.branch is not None:
            out["fig3_branch"] = storable(self.branch)
        if self.cascade is not None:
            out["cascade"] = self.cascade
        for k, c in enumerate(self.curves):
            out[f"fig5_curve_{k}"] = storable(c)
        return {k: v for k, v in out.items() if v is not None}

    def located(self, kind: str, surface: str | None = None) -> list[float]:
        """Parameter values of the located events of `kind` on the Fig. 3 branch, in branch order."""
        b = self.branch
        if b is None:
            return []
        return [float(v) for k, v, s in zip(b["event_kind"].values, b["event_value"].values, b["event_surface"].values)
                if str(k) == kind and (surface is None or str(s) == surface)]


def steps(res: Resolution, with_maps: bool = True) -> int:
    """Units of work (parameter points) of a study, for the progress bar."""
    n = 2 * res.sweep_points + 2 * (res.fine_points + 35) + len(FIG7_BACKLASH) * res.sweep_points
    n += len(FIG4_OMEGAS) + 1 + 40 + 30   # simulations, the grazing bisection, branches and curves
    if with_maps:
        n += res.map_omega * res.map_b
    return n


def run_study(system: DimensionlessSystem, res: Resolution, progress: Callable[[int], None] = lambda n=1: None,
              executor=None, claims_only: bool = False, grazing_sweep: float | None = None) -> Study:
    """Every dataset behind the paper's figures and claims, for `system` at resolution `res`.

    Parameters
    ----------
    system : DimensionlessSystem
    res : Resolution
        Grids and settling (:data:`RESOLUTIONS`).
    progress : callable
        Advanced by units of work; :func:`steps` in all (also with `claims_only`).
    executor : optional
        Executor of the sweeps.
    claims_only : bool
        Compute only what the claims' verdicts read (the studies of the table of models,
        which shows no figure): the Fig. 2 sweep up only (every claim reads the up
        sweeps), the Fig. 3 sweep up only when the period-1 branch was found (its down
        sweep then feeds only the text of the hysteresis claim, whose verdict reads the
        branch's saddle-nodes), the Fig. 4 simulations only at the omegas a claim reads
        (:func:`geardyn.report.claims.simulated_omegas`), and on the branch only the
        grazings and saddle-nodes are located (no claim reads its period doublings; the
        cascade is its own stage). The verdicts are those of the whole study
        (``tests/test_reproduce.py``); the computed texts say what was not computed.
    grazing_sweep : float, optional
        The sweeps' bracket of the first grazing of mesh 12
        (:func:`geardyn.report.calibration.first_grazing` of `system`, which does not
        depend on the resolution) when already computed: not computed again.

    Returns
    -------
    Study
    """
    cfg = res.config
    study = Study(system, res)
    omegas = np.linspace(0.1, 3.1, res.sweep_points)
    study.fig2 = bifurcation(system, "omega", omegas, "up" if claims_only else "both", options=cfg,
                             executor=executor, progress=progress)
    if claims_only:
        progress(res.sweep_points)          # the down sweep not run
    study.grazing_sweep = first_grazing(system, "12") if grazing_sweep is None else float(grazing_sweep)
    progress(40)
    # the Fig. 3 window is centred on the sweeps' bracket of the grazing; without one, on the first
    # impact of mesh 12 in the Fig. 2 up sweep (never on the paper's value)
    g = study.grazing_sweep if math.isfinite(study.grazing_sweep) else _first_impact(study.fig2, "12")
    fine = np.linspace(max(0.05, g - 0.04), g + 0.16, res.fine_points)
    # the period-1 branch through the window, from the non-impacting orbit: the grazing and the
    # saddle-nodes of the S-shaped branch located on it
    study.branch = _branch(system, float(fine[0]), float(fine[-1]), res,
                           events=("grazing", "SN") if claims_only else None)
    progress(10)
    located = study.located("grazing", "12 drive")
    study.grazing = min(located, key=lambda w: abs(w - g)) if located else study.grazing_sweep
    # a coarse lead-in from omega = 0.1 puts the up sweep on the non-impacting branch that
    # grazes (a start from the static state can land on a coexisting impacting orbit)
    lead_in = np.arange(0.1, fine[0] - 1e-9, 0.02)
    up_only = claims_only and study.branch is not None
    study.fig3 = bifurcation(system, "omega", np.concatenate([lead_in, fine]), "up" if up_only else "both",
                             options=cfg, executor=executor, progress=progress)
    if up_only:
        progress(len(lead_in) + len(fine))
    study.fig3.attrs["window_start"] = float(fine[0])
    study.grazing_jump = _jump(study.fig3, g)
    if claims_only:
        from geardyn.report.claims import simulated_omegas

        read = set(simulated_omegas())
    for w in FIG4_OMEGAS:
        if not claims_only or w in read:
            study.fig4[w] = simulate(system, w, transient=res.transient, periods=res.periods)
        progress(1)
    study.maps = _map(system, omegas=np.linspace(0.1, 3.1, res.map_omega), bs=np.linspace(0.0, 1.0, res.map_b),
                      options=cfg, executor=executor, progress=progress)
    study.curves = _curves(system, study, res)
    progress(10)
    study.cascade, study.cascade_branches = _cascade(system, float(omegas[-1]), res)
    progress(10)
    for b in FIG7_BACKLASH:
        study.fig7[b] = bifurcation(system, "omega", omegas, "up", options=cfg, executor=executor, progress=progress,
                                    b=b)
    study.fig8 = simulate(system, FIG8_OMEGA, b=FIG8_BACKLASH, transient=res.transient, periods=res.periods)
    progress(1)
    return study


#: continuation settings of the study's branches (arclength steps in the (state, omega) norm)
BRANCH_STEPS = {"full": dict(step=0.01, max_step=0.05), "quick": dict(step=0.02, max_step=0.2),
                "tiny": dict(step=0.04, max_step=0.2)}
#: period doublings of the cascade located (the quick and tiny reports stop at the period-2 orbit's)
CASCADE_LEVELS = {"full": 3, "quick": 2, "tiny": 2}


#: shooting settings of the study's branches, cascade and curves. Below the full resolution the
#: maps are integrated to rtol 1e-9 instead of 1e-11: on the default preset's Fig. 3 branch the
#: located events agree to the 7 printed digits, at 2.6 times less CPU (docs/cli.md)
SHOOTING = {"full": None, "quick": {"rtol": 1e-9, "atol": 1e-11, "tolerance": 1e-8},
            "tiny": {"rtol": 1e-9, "atol": 1e-11, "tolerance": 1e-8}}

#: boundary curves: steps over the map's range of b
CURVE_STEPS = {"full": 12, "quick": 3, "tiny": 2}


def _branch(system, lo: float, hi: float, res: Resolution, events=None):
    """The period-1 branch from the settled orbit at `lo` to `hi` (None if no orbit is found there);
    `events`: the kinds located (None: all)."""
    try:
        # only mesh 12's grazings are read (claims, curves): the other surfaces' are not located
        return continuation(system, "omega", lo, hi, period=1, surfaces=("12 drive", "12 back"), events=events,
                            options=SHOOTING.get(res.name), **BRANCH_STEPS.get(res.name, BRANCH_STEPS["quick"]))
    except (ShootingError, GeardynInputError):
        return None


def _curves(system, study: Study, res: Resolution) -> list:
    """The map's boundary curves: the located grazing of mesh 12 (and, at the full resolution, the
    saddle-nodes of the Fig. 3 branch), each continued in (omega, b) over the map's b range
    (b > 0: b = 0 has no clearance)."""
    b = study.branch
    if b is None or study.maps is None:
        return []
    bs = study.maps["b"].values
    lo = float(bs[bs > 0].min()) if (bs > 0).any() else 0.1
    hi = float(bs.max())
    kinds = [str(k) for k in b["event_kind"].values]
    surfaces = [str(s) for s in b["event_surface"].values]
    picks = [k for k in range(len(kinds)) if kinds[k] == "grazing" and surfaces[k] == "12 drive"][:1]
    # the saddle-node curves end in a cusp (the two folds meet near b = 0.25-0.34 on the default
    # preset), found only after many halvings, each a branch along a line: 16.5 s and 23.6 s of
    # CPU for the two curves at the quick settings (measured 2026-12-17), against about 5 s of CPU
    # for all the other orbit stages of the quick study; so only at the full resolution
    if res.name == "full":
        picks += [k for k in range(len(kinds)) if kinds[k] == "SN"][:2]
    out = []
    for k in picks:
        step = (hi - lo) / CURVE_STEPS.get(res.name, 4)
        try:
            # a coarse curve (the map's own resolution is coarser still); where a curve ends (two
            # saddle-nodes meeting in a cusp) the step is given up after a few halvings
            curve = bifurcation_curve(system, b, k, ("omega", "b"), [lo, hi], step=step, min_step=step / 16,
                                      max_points=4 * CURVE_STEPS.get(res.name, 4), first_range=(0.05, 3.1),
                                      options=SHOOTING.get(res.name))
        except (ShootingError, GeardynInputError):
            continue
        if curve.sizes["point"] > 1:
            out.append(curve)
    return out


def _cascade(system, top: float, res: Resolution):
    """Period doublings of the period-1 orbit and its doubled orbits, followed down from `top`."""
    try:
        branches, table = cascade(system, "omega", top, top - 0.6, period=1, levels=CASCADE_LEVELS.get(res.name, 2),
                                  options=SHOOTING.get(res.name), **BRANCH_STEPS.get(res.name, BRANCH_STEPS["quick"]))
    except (ShootingError, GeardynInputError):
        return None, []
    table.attrs["start"] = top
    return table, branches


def _first_impact(bd: xr.Dataset, pair: str) -> float:
    """Lowest omega of the up sweep where `pair` impacts (the middle of the sweep if never)."""
    up = bd.sel(direction="up", pair=pair)
    w = bd["omega"].values
    hit = np.flatnonzero(up["impact_state"].values > 0)
    return float(w[hit[0]]) if hit.size else float(np.median(w))


def _jump(bd: xr.Dataset, grazing: float) -> dict:
    """Motion, max sigma_n x12 and K_vmax at the up sweep's last non-impacting point before
    the grazing and its first impacting point after it."""
    up = bd.sel(direction="up", pair="12")
    w = bd["omega"].values
    start = bd.attrs.get("window_start", w.min())
    impacting = np.flatnonzero((w >= start) & (up["impact_state"].values > 0))
    above = int(impacting[0]) if impacting.size else len(w) - 1
    below = max(above - 1, 0)
    return {"below": str(up["motion"].values[below]), "above": str(up["motion"].values[above]),
            "x_below": float(np.nanmax(up["poincare_x"].values[below])),
            "x_above": float(np.nanmax(up["poincare_x"].values[above])),
            "kv_below": float(up["kv_max"].values[below]), "kv_above": float(up["kv_max"].values[above]),
            "above_period": int(up["period"].values[above]) if up["motion_kind"].values[above] == "periodic" else 0,
            "above_impacts": int(up["impacts_drive"].values[above] + up["impacts_back"].values[above]),
            "omega_below": float(w[below]), "omega_above": float(w[above])}


def _map(system, omegas, bs, options, executor, progress):
    from geardyn.sweeps.parameter_map import parameter_map

    return parameter_map(system, omega=omegas, b=bs, direction="up", options=options, executor=executor,
                         progress=lambda points, rows=0: progress(points))
