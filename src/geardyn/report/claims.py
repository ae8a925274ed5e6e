"""The paper's statements (Secs. 3.1-3.2, conclusions) as data, judged by a few generic judges.

Each :class:`Claim` declares the paper's values (constants of :mod:`geardyn.report.paper`),
a *measure* that reads the study's datasets and returns a :class:`Measurement` (the
computed quantity and a sentence stating it), and a *judge* with its tolerance. The
statement is rendered from the declared paper values, the verdict and its rule from
the judge: changing a declared tolerance changes the verdict and the printed rule.

Judges (:data:`JUDGES`): a value within a tolerance, a motion at a point, intervals
(ends within a tolerance or overlap), a bound, a fraction of a band or region, and a set
of conditions. Each states its rule (:meth:`Judge.rule`), which the report prints.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from geardyn import schema
from geardyn.report import paper

#: how far from the paper's value a phenomenon may lie and still count as shifted
SHIFT_WINDOW = 0.3
#: a K_vmax change larger than this fraction is a jump
JUMP = 0.05
#: tolerance of grid-read values: max(GRID_TOLERANCE, GRID_STEPS grid steps)
GRID_TOLERANCE = 0.02
GRID_STEPS = 2
REPRODUCED = "reproduced"
PARTLY = "partly reproduced"
NOT = "not reproduced"


def shifted(x: float) -> str:
    return f"reproduced with a shift of {x:+.3g}"


@dataclass
class Measurement:
    """What a measure computed: the sentence, the judged value and facts the judges read.

    value: the quantity judged (a position for motion and value judges, a fraction, a
    bound's subject); conditions: named facts (a required one false gives *not
    reproduced*); intervals: found intervals; step: the grid step of the data read;
    shift: where the phenomenon lies relative to the paper's, when found elsewhere.
    """

    text: str
    value: float | None = None
    conditions: dict = field(default_factory=dict)
    intervals: list = field(default_factory=list)
    step: float = 0.0
    shift: float | None = None
    here: bool = False


@dataclass
class Outcome:
    computed: str
    verdict: str
    value: float | None = None


# ------------------------------------------------------------------------------ judges
@dataclass(frozen=True)
class Judge(abc.ABC):
    """Base: `required` conditions must hold (else *not reproduced*); when `partial`
    conditions fail the verdict is at best *partly reproduced*."""

    required: tuple = ()
    partial: tuple = ()

    def __call__(self, m: Measurement) -> str:
        if any(not m.conditions.get(c, False) for c in self.required):
            return NOT
        verdict = self.decide(m)
        if verdict == REPRODUCED or verdict.startswith("reproduced with"):
            if any(not m.conditions.get(c, False) for c in self.partial):
                return PARTLY
        return verdict

    @abc.abstractmethod
    def decide(self, m: Measurement) -> str:
        """The verdict from the measurement, once the conditions hold."""

    def conditions_text(self) -> str:
        parts = []
        if self.required:
            parts.append("required: " + ", ".join(self.required))
        if self.partial:
            parts.append("else partly: " + ", ".join(self.partial))
        return f" ({'; '.join(parts)})" if parts else ""


def _window_text(window):
    return "at any distance" if window is None else f"within {window:g}"


def _tol(tolerance: float, grid_steps: int, step: float) -> float:
    return max(tolerance, grid_steps * step) if grid_steps else tolerance


@dataclass(frozen=True)
class ValueJudge(Judge):
    """A computed value against the paper's."""

    paper: float = math.nan
    tolerance: float = GRID_TOLERANCE
    grid_steps: int = 0
    window: float | None = SHIFT_WINDOW

    def decide(self, m):
        v = m.value
        if v is None or not math.isfinite(v):
            return NOT
        tol = _tol(self.tolerance, self.grid_steps, m.step)
        if abs(v - self.paper) <= tol:
            return REPRODUCED
        if self.window is None or abs(v - self.paper) <= self.window:
            return shifted(v - self.paper)
        return NOT

    def rule(self) -> str:
        tol = f"max({self.tolerance:g}, {self.grid_steps} grid steps)" if self.grid_steps else f"{self.tolerance:g}"
        return (f"value: reproduced if within {tol} of {self.paper:g}; shifted if found "
                f"{_window_text(self.window)}; else not reproduced" + self.conditions_text())


@dataclass(frozen=True)
class MotionJudge(Judge):
    """The paper's motion at a parameter value: here, or nearest elsewhere (value = where)."""

    at: float = math.nan
    window: float | None = SHIFT_WINDOW

    def decide(self, m):
        if m.here:
            return REPRODUCED
        if m.value is not None and math.isfinite(m.value) and \
                (self.window is None or abs(m.value - self.at) <= self.window):
            return shifted(m.value - self.at)
        return NOT

    def rule(self) -> str:
        return (f"motion: reproduced if the grid point nearest {self.at:g} has it; shifted if it occurs "
                f"{_window_text(self.window)} (shift = nearest occurrence - {self.at:g})" + self.conditions_text())


@dataclass(frozen=True)
class IntervalJudge(Judge):
    """Found intervals against the paper's: ends within a tolerance, or overlap."""

    paper: tuple = ()
    tolerance: float = GRID_TOLERANCE
    grid_steps: int = GRID_STEPS
    window: float = SHIFT_WINDOW
    mode: str = "ends"                 # "ends": both ends within tolerance; "overlap": any overlap

    def decide(self, m):
        found = m.intervals
        if not self.paper:
            return REPRODUCED if not found else NOT
        if not found:
            return NOT
        tol = _tol(self.tolerance, self.grid_steps, m.step)
        verdicts, shifts = [], []
        for lo, hi in self.paper:
            best = min(found, key=lambda i: abs(i[0] - lo) + abs(i[1] - hi))
            mid = 0.5 * (best[0] + best[1]) - 0.5 * (lo + hi)
            if self.mode == "ends" and abs(best[0] - lo) <= tol and abs(best[1] - hi) <= tol:
                verdicts.append(True)
            elif self.mode == "overlap" and best[0] <= hi and best[1] >= lo:
                verdicts.append(True)
            elif best[1] >= lo - self.window and best[0] <= hi + self.window:
                verdicts.append(None)
                shifts.append(mid)
            else:
                verdicts.append(False)
        if all(v is True for v in verdicts):
            return REPRODUCED
        if any(v is False for v in verdicts):
            return NOT
        return shifted(float(np.mean(shifts)))

    def rule(self) -> str:
        if not self.paper:
            return "intervals: reproduced if none is found"
        how = (f"has both ends within max({self.tolerance:g}, {self.grid_steps} grid steps) of it"
               if self.mode == "ends" else "overlaps it")
        spans = ", ".join(f"[{a:g}, {b:g}]" for a, b in self.paper)
        where = "at any distance" if math.isinf(self.window) else f"within {self.window:g}"
        return (f"intervals: reproduced if for each of {spans} the nearest found interval {how}; shifted "
                f"(mean shift of the midpoints) if it lies {where}; else not reproduced" + self.conditions_text())


@dataclass(frozen=True)
class BoundJudge(Judge):
    """A computed value below (or above) a bound."""

    bound: float = 0.0
    above: bool = False
    grid_steps: int = 0

    def decide(self, m):
        if m.value is None or not math.isfinite(m.value):
            return NOT
        bound = _tol(self.bound, self.grid_steps, m.step)
        ok = m.value > bound if self.above else m.value < bound
        return REPRODUCED if ok else NOT

    def rule(self) -> str:
        bound = f"max({self.bound:g}, {self.grid_steps} grid steps)" if self.grid_steps else f"{self.bound:g}"
        return f"bound: reproduced if the value is {'above' if self.above else 'below'} {bound}" + self.conditions_text()


@dataclass(frozen=True)
class FractionJudge(Judge):
    """A fraction of a band or region at least a threshold."""

    threshold: float = 0.5
    partly_above: float | None = None
    window: float | None = None

    def decide(self, m):
        if m.value is None or not math.isfinite(m.value):
            return NOT
        if m.value >= self.threshold:
            return REPRODUCED
        if self.partly_above is not None and m.value > self.partly_above:
            return PARTLY
        if m.shift is not None:
            return shifted(m.shift)
        return NOT

    def rule(self) -> str:
        text = f"fraction: reproduced if at least {100 * self.threshold:g} %"
        if self.partly_above is not None:
            text += f"; partly if above {100 * self.partly_above:g} %"
        if self.window is not None:
            text += f"; shifted if an interval of it lies within {self.window:g} (shift of its nearer end)"
        return text + "; else not reproduced" + self.conditions_text()


@dataclass(frozen=True)
class ConditionsJudge(Judge):
    """Every named condition holds; `partly_if` all hold: partly reproduced."""

    partly_if: tuple = ()

    def decide(self, m):
        if m.conditions and all(m.conditions.values()):
            return REPRODUCED
        if self.partly_if and all(m.conditions.get(c, False) for c in self.partly_if):
            return PARTLY
        return NOT

    def rule(self) -> str:
        text = "conditions: reproduced if all hold"
        if self.partly_if:
            text += f"; partly if {', '.join(self.partly_if)}"
        return text + "; else not reproduced" + self.conditions_text()


JUDGES = (ValueJudge, MotionJudge, IntervalJudge, BoundJudge, FractionJudge, ConditionsJudge)


# ------------------------------------------------------------------------------ claims
@dataclass(frozen=True)
class Claim:
    """One statement of the paper: where it is, what it says (rendered from `paper`),
    how geardyn measures it and how the measurement is judged."""

    key: str
    section: str
    template: str
    paper: dict
    measure: Callable[["object", "Claim"], Measurement]
    judge: Judge
    region: dict = field(default_factory=dict)    # geardyn's reading of "small b", "low omega", ...

    @property
    def statement(self) -> str:
        return self.template.format(**{k: _fmt(v) for k, v in self.paper.items()})

    def evaluate(self, study) -> Outcome:
        m = self.measure(study, self)
        return Outcome(m.text, self.judge(m), m.value)

    def with_judge(self, **changes) -> "Claim":
        """The same claim with some judge fields changed (e.g. tolerance)."""
        return replace(self, judge=replace(self.judge, **changes))


def _fmt(v) -> str:
    if isinstance(v, (tuple, list)):
        if v and isinstance(v[0], (tuple, list)):
            return " and ".join(_fmt(i) for i in v)
        if all(isinstance(i, str) for i in v):
            return ", ".join(v)
        return "[" + ", ".join(_fmt(i) for i in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


# ---------------------------------------------------------------- reading the study
def grid_step(values) -> float:
    v = np.sort(np.asarray(values, dtype=float))
    return float(np.median(np.diff(v))) if v.size > 1 else 0.0


def grid_tolerance(values: np.ndarray) -> float:
    return max(GRID_TOLERANCE, GRID_STEPS * grid_step(values))


def _plane(study):
    """The study's (omega, b) map, swept up."""
    pm = study.maps
    return pm.sel(direction="up") if "direction" in pm.dims else pm


def motion_along(bd, pair: str, direction: str = "up"):
    p = bd.attrs["parameter"]
    sub = bd.sel(direction=direction, pair=pair)
    return bd[p].values, sub["motion"].values.astype(str), sub


def label_at(bd, value: float, pair: str = "12", direction: str = "up") -> str:
    vals, labels, _ = motion_along(bd, pair, direction)
    return str(labels[int(np.argmin(np.abs(vals - value)))])


def intervals(values: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    out, start = [], None
    for k, flag in enumerate(mask):
        if flag and start is None:
            start = k
        if start is not None and (not flag or k == len(mask) - 1):
            end = k if flag else k - 1
            out.append((float(values[start]), float(values[end])))
            start = None
    return out


def fmt_interval(iv) -> str:
    return f"[{iv[0]:.4g}, {iv[1]:.4g}]"


def _near(found, band, window):
    return [i for i in found if i[1] >= band[0] - window and i[0] <= band[1] + window]


# ---------------------------------------------------------------- measures
def measure_low_omega(study, claim) -> Measurement:
    bd, at = study.fig2, claim.paper["omega"]
    labels = {p: label_at(bd, at, p) for p in bd["pair"].values}
    sims = {p: str(study.fig4[at]["motion"].sel(pair=p).values) for p in study.fig4[at]["pair"].values} \
        if at in study.fig4 else {}
    text = "sweep: " + ", ".join(f"{p} {l}" for p, l in labels.items())
    if sims:
        text += "; simulate: " + ", ".join(f"{p} {l}" for p, l in sims.items())
    vals = bd[bd.attrs["parameter"]].values
    last = []
    for p in bd["pair"].values:
        _, lab, _ = motion_along(bd, p)
        good = vals[lab == claim.paper["motion"]]
        last.append(good.max() if good.size else np.nan)
    upper = float(np.nanmin(last)) if np.isfinite(last).any() else float("nan")
    here = all(l == claim.paper["motion"] for l in labels.values())
    if not here and math.isfinite(upper):
        text += f"; all meshes {claim.paper['motion']} up to omega = {upper:.3g}"
    return Measurement(text, value=at if here else upper, here=here)


def measure_grazing(study, claim) -> Measurement:
    g, jump = study.grazing, study.grazing_jump
    if not math.isfinite(g):
        return Measurement("no grazing of mesh 12 found", conditions={"grazing found": False})
    located = bool(study.located("grazing", "12 drive")) if hasattr(study, "located") else False
    how = (f"located on the period-1 branch (the sweeps bracket it at {study.grazing_sweep:.4f})" if located
           else "bracketed by the sweeps (no grazing located on the branch)")
    text = (f"first grazing of 12: omega = {g:.6f} ({study.units_text(g)}), {how}; motions {jump['below']} -> "
            f"{jump['above']}; x12 sigma_n max {jump['x_below']:.3g} -> {jump['x_above']:.3g} "
            f"({jump['x_below'] * study.um:.3g} -> {jump['x_above'] * study.um:.3g} um); K_vmax "
            f"{jump['kv_below']:.3g} -> {jump['kv_above']:.3g} ({jump['kv_below'] * study.newton:.0f} -> "
            f"{jump['kv_above'] * study.newton:.0f} N)")
    below = claim.paper["from"]
    # into a period-1 impacting motion (1-p-q other than 1-0-0), read from the typed motion at the edge
    into = jump["below"] == below and jump["above_period"] == 1 and jump["above_impacts"] > 0
    jumped = abs(jump["kv_above"] - jump["kv_below"]) > claim.region["jump"] * abs(jump["kv_below"])
    if not jumped:
        text += f"; no jump (K_vmax changes by less than {100 * claim.region['jump']:.0f} %)"
    return Measurement(text, value=g, conditions={"grazing found": True, "1-0-0 into impacting period 1": into,
                                                   "K_vmax jumps": jumped})


@dataclass
class FoldPair:
    """Two consecutive saddle-nodes of the Fig. 3 branch and the motions of mesh 12 that
    coexist between them (on the stable parts of the branch before the first and after the
    second, inside the zone)."""

    first: float                    # the first SN along the branch: where the branch coming up turns back
    second: float                   # the second: where the unstable middle part turns again
    before: tuple                   # motions of 12 on the stable part before `first`, inside the zone
    after: tuple                    # ... after `second`
    grazing: float | None = None    # the located grazing of 12 inside the zone, if any

    @property
    def zone(self) -> tuple[float, float]:
        return (min(self.first, self.second), max(self.first, self.second))

    def coexist(self, motions) -> bool:
        a, b = motions
        return (a in self.before and b in self.after) or (b in self.before and a in self.after)

    def coexistence(self, motions) -> tuple[float, float] | None:
        """Where `motions` coexist: the zone, cut at the grazing of the part that changes there."""
        if not self.coexist(motions):
            return None
        lo, hi = self.zone
        g = self.grazing
        if g is None or not lo < g < hi:
            return (lo, hi)
        # the non-impacting motion lives on one side of the grazing: below it when the zone
        # starts on the non-impacting side (the usual softening grazing), else above
        return (lo, g) if self.first > g else (g, hi)

    def describe(self, motions) -> str:
        kind = ("bounds the grazing hysteresis" if self.coexist(motions)
                else "lies on one branch of motion (no " + "/".join(motions) + " coexistence)")
        sides = f"12 {'/'.join(self.before) or '-'} before, {'/'.join(self.after) or '-'} after"
        return f"[{self.zone[0]:.6f}, {self.zone[1]:.6f}] {kind} ({sides})"


def fold_pairs(study) -> list[FoldPair]:
    """The consecutive saddle-node pairs of the Fig. 3 branch (branch order), each with the
    motions of mesh 12 on its stable outer parts inside the zone."""
    b = getattr(study, "branch", None)
    if b is None:
        return []
    kinds = [str(k) for k in b["event_kind"].values]
    values = b["event_value"].values
    arc_e = b["event_arclength"].values
    sn = [k for k, kind in enumerate(kinds) if kind == "SN"]
    p = b.attrs["parameter"]
    w, arc, stable = b[p].values, b["arclength"].values, b["stable"].values
    motion = b["motion"].sel(pair="12").values.astype(str) if "12" in b["pair"].values else \
        b["motion"].isel(pair=0).values.astype(str)
    grazings = [(float(v), float(s)) for k, v, s, surf in zip(kinds, values, arc_e, b["event_surface"].values)
                if k == "grazing" and str(surf).startswith("12 drive" if "12" in b["pair"].values else "")]
    out = []
    for i, j in zip(sn[:-1], sn[1:]):
        s1, s2 = float(arc_e[i]), float(arc_e[j])
        lo, hi = sorted((float(values[i]), float(values[j])))
        inside = (w >= lo) & (w <= hi) & stable

        def motions(mask):
            return tuple(sorted(set(motion[mask & inside])))

        before = motions(arc < s1)
        after = motions(arc > s2)
        g = [v for v, s in grazings if lo < v < hi and not s1 < s < s2]
        out.append(FoldPair(float(values[i]), float(values[j]), before, after, g[0] if g else None))
    return out


def fold_interval(study, motions=("1-0-0", "1-1-0")) -> tuple[float, float] | None:
    """The hysteresis zone of the Fig. 3 branch: the located fold pair between whose stable
    parts `motions` coexist (None if no fold pair does)."""
    for pair in fold_pairs(study):
        if pair.coexist(motions):
            return pair.zone
    return None


def measure_hysteresis(study, claim) -> Measurement:
    """The grazing hysteresis from the located saddle-nodes of the Fig. 3 branch.

    Every consecutive fold pair is named with the motions of mesh 12 on its stable parts.
    The one between whose parts the claim's motions coexist is the hysteresis: its first
    saddle-node (where the branch coming up from the grazing turns back) is the value
    judged against the paper's saddle-node, and its coexistence interval (the zone, cut at
    the grazing) is compared with the paper's simulated interval. A fold pair on one
    branch of motion (e.g. 1-1-0 on both sides) is reported but not taken for it. Without
    a branch the sweeps' coexistence is read instead.
    """
    motions = tuple(claim.paper["motions"])
    pairs = fold_pairs(study)
    if getattr(study, "branch", None) is None:
        return _measure_hysteresis_sweep(study, claim)
    sweep = _sweep_coexistence(study, claim) if getattr(study, "fig3", None) is not None else "no sweep"
    named = "; ".join(f"SN pair {k + 1} {fp.describe(motions)}" for k, fp in enumerate(pairs)) or \
        "no saddle-node pair on the branch"
    hit = next((fp for fp in pairs if fp.coexist(motions)), None)
    grazing = study.located("grazing", "12 drive")
    if hit is None:
        near = (f"; the branch passes the grazing of 12 at {grazing[0]:.6f} without a fold" if grazing else "")
        return Measurement(f"no located saddle-node pair bounds a {'/'.join(motions)} coexistence: {named}{near}; "
                           f"up/down sweeps: {sweep}", value=None,
                           conditions={"fold pair of the grazing hysteresis found": False,
                                       "coexistence overlaps the paper's interval": False})
    co = hit.coexistence(motions)
    lo, hi = claim.paper["interval"]
    overlap = co[0] <= hi and co[1] >= lo
    text = (f"the grazing hysteresis is closed by the located saddle-node omega = {hit.first:.6f} (the branch turns "
            f"back there; its second fold at {hit.second:.6f}); {'/'.join(motions)} coexist in "
            f"{study.interval_text(co)}; {named}; up/down sweeps: {sweep}")
    return Measurement(text, value=hit.first, intervals=[co],
                       conditions={"fold pair of the grazing hysteresis found": True,
                                   "coexistence overlaps the paper's interval": overlap})


def _sweep_coexistence(study, claim) -> str:
    bd = study.fig3
    if "down" not in bd["direction"].values.astype(str):
        return "not swept down (a study of the table of models: the verdict reads the branch)"
    n = bd.sizes.get("interval", 0)
    rows = [(float(a), float(b), str(u), str(d)) for a, b, u, d, p in zip(
        bd["coexistence_start"].values, bd["coexistence_end"].values, bd["coexistence_up"].values,
        bd["coexistence_down"].values, bd["coexistence_pair"].values) if str(p) == "12"][:n]
    return "; ".join(f"{r[2]}/{r[3]} in {fmt_interval(r[:2])}" for r in rows) or "no coexistence of 12"


def _measure_hysteresis_sweep(study, claim) -> Measurement:
    bd = study.fig3
    n = bd.sizes.get("interval", 0)
    start, end = bd["coexistence_start"].values, bd["coexistence_end"].values
    up, down, pair = (bd[v].values.astype(str) for v in ("coexistence_up", "coexistence_down", "coexistence_pair"))
    rows = [(float(start[i]), float(end[i]), up[i], down[i]) for i in range(n) if pair[i] == "12"]
    wanted = [r for r in rows if {r[2], r[3]} == set(claim.paper["motions"])]
    p = bd.attrs["parameter"]
    lo = bd.attrs.get("window_start", bd[p].values.min())
    fine = int((bd[p].values >= lo).sum())
    span = f"[{lo:.4g}, {bd[p].values.max():.4g}] ({fine} points each way, after a lead-in from {bd[p].values.min():.2g})"
    if wanted:
        r = wanted[0]
        lo_p, hi_p = claim.paper["interval"]
        # no located fold: the up sweep's jump (the interval's upper end) brackets the saddle-node
        return Measurement(f"up {r[2]} / down {r[3]} coexist for omega in {study.interval_text(r[:2])} (no branch: "
                           f"the saddle-node is bracketed by the up sweep's jump at {r[1]:.4g}); swept {span}",
                           intervals=[r[:2]], value=r[1], step=grid_step(bd[p].values),
                           conditions={"fold pair of the grazing hysteresis found": True,
                                       "coexistence overlaps the paper's interval": r[0] <= hi_p and r[1] >= lo_p})
    other = "; ".join(f"{fmt_interval(r[:2])} {r[2]}/{r[3]}" for r in rows) or "none"
    return Measurement(f"no {'/'.join(claim.paper['motions'])} coexistence in {span}; other coexistence of 12: {other}",
                       conditions={"fold pair of the grazing hysteresis found": False})


def measure_middle_band(study, claim) -> Measurement:
    vals, labels, sub = motion_along(study.fig2, "12")
    lo, hi = claim.paper["band"]
    kinds = schema.kinds_of(sub)
    band = (vals > lo) & (vals < hi)
    qp = vals[band & (kinds == schema.MotionKind.QUASI_PERIODIC.value)]
    chaos = vals[band & (kinds == schema.MotionKind.CHAOTIC.value)]
    first_qp = float(qp.min()) if qp.size else float("nan")
    first_chaos = float(chaos.min()) if chaos.size else float("nan")
    at = claim.paper["chaos"]
    here = label_at(study.fig2, at)
    text = (f"12 in {lo:g} < omega < {hi:g}: {qp.size} QP points (first {first_qp:.3g}), {chaos.size} chaotic "
            f"(first {first_chaos:.3g}); at {at:g}: {here}")
    conditions = {"chaos in the band": bool(chaos.size), "quasi-periodic before the first chaos":
                  bool(qp.size and chaos.size and first_qp < first_chaos), f"chaos at {at:g}": here == "chaos"}
    if chaos.size and not conditions["quasi-periodic before the first chaos"]:
        text += "; no quasi-periodic motion before the first chaos"
    return Measurement(text, value=first_chaos if chaos.size else None, conditions=conditions)


def measure_motion(study, claim) -> Measurement:
    bd = study.fig2
    at, label = claim.paper["omega"], claim.paper["motion"]
    vals, labels, sub = motion_along(bd, "12")
    if label == "chaos":
        hits = vals[schema.kinds_of(sub) == schema.MotionKind.CHAOTIC.value]
    else:
        hits = vals[labels == label]
    here = label_at(bd, at)
    text = f"12: {here} at omega = {at:g} ({study.units_text(at)})"
    is_here = here == label
    nearest = float(hits[np.argmin(np.abs(hits - at))]) if hits.size else None
    if not is_here:
        text += (f"; {label} nearest at {nearest:.4g} ({study.units_text(nearest)})" if nearest is not None
                 else f"; no {label} in the sweep")
    return Measurement(text, value=at if is_here else nearest, here=is_here)


def measure_cascade(study, claim) -> Measurement:
    table = getattr(study, "cascade", None)
    if table is not None and table.sizes.get("level", 0) >= 1:
        return _measure_cascade_located(study, claim, table)
    return _measure_cascade_sweep(study, claim)


def _measure_cascade_located(study, claim, table) -> Measurement:
    """The inverse cascade from the located period doublings: followed down from the top of
    the sweep, the period-1 orbit doubles at pd[0], its doubled orbit at pd[1], ..."""
    pd = table["pd_value"].values
    n = table["pd_period"].values
    end_at = claim.paper["omega"]
    end = label_at(study.fig2, end_at)
    steps = "; ".join(f"period {int(a)} -> {2 * int(a)} at omega = {v:.6f}" for a, v in zip(n, pd))
    ratios = [r for r in table["ratio"].values if np.isfinite(r)]
    text = (f"located period doublings, followed down from omega = {table.attrs.get('start', end_at):g}: {steps}"
            + (f"; interval ratio {', '.join(f'{r:.3g}' for r in ratios)}" if ratios else "")
            + f"; at {end_at:g} the sweep gives {end}")
    halving = pd.size >= 2 and bool(np.all(np.diff(pd) < 0)) and bool(np.all(n[1:] == 2 * n[:-1]))
    return Measurement(text, value=end_at if end == claim.paper["motion"] else float(pd[0]),
                       here=end == claim.paper["motion"], conditions={"period halving": halving})


def _measure_cascade_sweep(study, claim) -> Measurement:
    vals, labels, sub = motion_along(study.fig2, "12")
    start, end_at = claim.region["from"], claim.paper["omega"]
    periods = []
    for v, n, kind in zip(vals, sub["period"].values, schema.kinds_of(sub)):
        if v >= start and kind == schema.MotionKind.PERIODIC.value and (not periods or periods[-1][1] != int(n)):
            periods.append((float(v), int(n)))
    seq = [n for _, n in periods]
    end = label_at(study.fig2, end_at)
    halving = len(seq) >= 2 and all(a == 2 * b for a, b in zip(seq[-4:], seq[-3:]))
    text = (f"periods of 12 for omega >= {start:g}: " + " -> ".join(f"{n} ({v:.3g})" for v, n in periods)
            + f"; at {end_at:g}: {end}")
    reached = periods[-1][0] if halving and seq[-1] == 1 else None
    return Measurement(text, value=end_at if end == claim.paper["motion"] else reached,
                       here=end == claim.paper["motion"], conditions={"period halving": halving})


def measure_kv_1t0(study, claim) -> Measurement:
    pm = _plane(study)
    y = pm.attrs.get("y_parameter", "b")
    # b = 0 is the linear limit (no backlash, nothing to impact): not the paper's 1T-0 domain
    sub = pm.sel(pair="12").where(pm[y] > 0, drop=True)
    mask = sub["motion_nti"].values.astype(str) == "1T-0"
    if not mask.any():
        return Measurement("no 1T-0 points with b > 0 in the map", conditions={"1T-0 points": False})
    kv = float(np.nanmax(sub["kv_max"].values[mask]))
    return Measurement(f"max K_vmax of 12 over {int(mask.sum())} 1T-0 map points with b > 0 = {kv:.3g} "
                       f"({kv * study.newton:.0f} N)", value=kv, conditions={"1T-0 points": True})


def measure_kv_bilateral(study, claim) -> Measurement:
    pm = _plane(study)
    y = pm.attrs.get("y_parameter", "b")
    b_max = claim.region["b_max"]
    sub = pm.sel(pair="12").where(pm[y] <= b_max, drop=True)
    mask = sub["impact_state"].values == 2
    if not mask.any():
        return Measurement(f"no bilateral (I = 2) points of 12 with b <= {b_max:g}", conditions={"I = 2 points": False})
    kv = float(np.nanmax(sub["kv_max"].values[mask]))
    return Measurement(f"max K_vmax of 12 over {int(mask.sum())} I=2 points with b <= {b_max:g} = {kv:.3g} "
                       f"({kv * study.newton:.0f} N)", value=kv, conditions={"I = 2 points": True})


def measure_bilateral(study, claim) -> Measurement:
    b = claim.paper["b"]
    bd = study.fig7[b]
    vals, _, sub = motion_along(bd, "12")
    found = intervals(vals, sub["impact_state"].values == 2)
    text = f"b = {b:g}: I = 2 windows of 12: " + (", ".join(study.interval_text(i) for i in found) or "none")
    step = grid_step(vals)
    if claim.judge.paper:
        text += f" (tolerance {_tol(claim.judge.tolerance, claim.judge.grid_steps, step):.3g})"
    return Measurement(text, intervals=found, step=step)


def measure_fig8(study, claim) -> Measurement:
    sub = study.fig8.sel(pair="12")
    motion = str(sub["motion"].values)
    kv = sub["kv"].values
    b = float(sub["backlash"])
    # teeth apart (|x| < b): the stiffness force is zero; K_v then is the damping term only
    apart = float(np.mean(np.abs(sub["x"].values) < b))
    text = (f"b = {claim.paper['b']:g}, omega = {claim.paper['omega']:g}: 12 is {motion}; K_v from {kv.min():.3g} "
            f"to {kv.max():.3g} ({kv.min() * study.newton:.0f} to {kv.max() * study.newton:.0f} N), teeth apart "
            f"(elastic load zero) {100 * apart:.0f} % of the time")
    return Measurement(text, conditions={f"12 is {claim.paper['motion']}": motion == claim.paper["motion"],
                                         "K_v positive and negative": bool(kv.min() < 0 < kv.max()),
                                         "teeth apart some of the time": apart > 0})


def _region(pm, region, x, y):
    cond = True
    for name, (lo, hi) in region.items():
        axis = pm[x if name == "omega" else y]
        if lo is not None:
            cond = cond & (axis >= lo)
        if hi is not None:
            cond = cond & (axis <= hi)
    return cond


def measure_label_fraction(study, claim) -> Measurement:
    pm = _plane(study)
    x, y = pm.attrs.get("x_parameter", "omega"), pm.attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12").where(_region(pm, claim.region["where"], x, y), drop=True)
    labels = sub["motion_nti"].values.astype(str).ravel()
    frac = float(np.mean(labels == claim.paper["label"])) if labels.size else float("nan")
    return Measurement(f"12, {claim.region['text']}: {100 * frac:.0f} % of {labels.size} points are "
                       f"{claim.paper['label']}", value=frac)


def measure_jump_independent(study, claim) -> Measurement:
    pm = _plane(study)
    x, y = pm.attrs.get("x_parameter", "omega"), pm.attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12").transpose(y, x, ...)
    xs = pm[x].values
    firsts = []
    for k, b in enumerate(pm[y].values):
        if b < claim.region["b_min"]:
            continue
        hit = np.flatnonzero(sub["impact_state"].values[k] > 0)
        if hit.size:
            firsts.append((float(b), float(xs[hit[0]])))
    if not firsts:
        return Measurement(f"no impacts of 12 for b >= {claim.region['b_min']:g}", conditions={"impacts": False})
    spread = max(f for _, f in firsts) - min(f for _, f in firsts)
    step = grid_step(xs)
    text = (f"first impacting omega of 12 per b row (b >= {claim.region['b_min']:g}): "
            + ", ".join(f"b={b:.3g}: {f:.3g}" for b, f in firsts) + f"; spread {spread:.3g}")
    curve = next((c for c in getattr(study, "curves", []) if c.attrs.get("event_kind") == "grazing"
                  and c.attrs.get("event_surface") == "12 drive"), None)
    if curve is not None:
        keep = curve["b"].values >= claim.region["b_min"]
        if keep.sum() >= 2:
            w = curve["omega"].values[keep]
            located = float(w.max() - w.min())
            text = (f"located grazing curve of 12 in (omega, b), {int(keep.sum())} points for b >= "
                    f"{claim.region['b_min']:g}: omega from {w.min():.6f} to {w.max():.6f}, spread {located:.3g}; "
                    + text)
            return Measurement(text, value=located, step=step, conditions={"impacts": True})
    return Measurement(text, value=spread, step=step, conditions={"impacts": True})


def measure_small_b(study, claim) -> Measurement:
    pm = _plane(study)
    y = pm.attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12").where((pm[y] > 0) & (pm[y] <= claim.region["b_max"]), drop=True)
    labels = sub["motion_nti"].values.astype(str).ravel()
    n = int(np.sum(labels == claim.paper["label"]))
    return Measurement(f"12, 0 < b <= {claim.region['b_max']:g}: {n} of {labels.size} points are {claim.paper['label']}",
                       value=float(n))


def measure_label_set(study, claim) -> Measurement:
    pm = _plane(study)
    x, y = pm.attrs.get("x_parameter", "omega"), pm.attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12").where(_region(pm, claim.region["where"], x, y), drop=True)
    labels = {str(v) for v in sub["motion_nti"].values.astype(str).ravel()}
    wanted = set(claim.paper["labels"])
    have = sorted(wanted & labels)
    text = (f"12, {claim.region['text']}: labels present {sorted(labels)[:12]}; of {'/'.join(claim.paper['labels'])}: "
            f"{have or 'none'}")
    return Measurement(text, value=len(have) / len(wanted))


def measure_column_uniformity(study, claim) -> Measurement:
    pm = _plane(study)
    x, y = pm.attrs.get("x_parameter", "omega"), pm.attrs.get("y_parameter", "b")
    lo = claim.paper["omega"]
    sub = pm.sel(pair="12").where((pm[x] > lo) & (pm[y] >= claim.region["b_min"]), drop=True).transpose(x, y, ...)
    if sub.sizes.get(x, 0) == 0:
        return Measurement(f"no map columns with omega > {lo:g}")
    fractions = []
    for k in range(sub.sizes[x]):
        labels = sub["motion_nti"].values[k].astype(str)
        _, counts = np.unique(labels, return_counts=True)
        fractions.append(counts.max() / labels.size)
    frac = float(np.mean(fractions))
    return Measurement(f"12, omega > {lo:g}, b >= {claim.region['b_min']:g}: on average {100 * frac:.0f} % of each "
                       "column shares one label", value=frac)


def measure_13_14_high(study, claim) -> Measurement:
    pm = _plane(study)
    x, y = pm.attrs.get("x_parameter", "omega"), pm.attrs.get("y_parameter", "b")
    last = pm[x].values.max()
    parts, fracs, none0 = [], [], True
    for pair in claim.paper["pairs"]:
        sub = pm.sel(pair=pair).sel({x: last}).where(pm[y] >= claim.region["b_min"], drop=True)
        labels = sub["motion_nti"].values.astype(str)
        frac1 = float(np.mean(labels == claim.paper["label"]))
        frac0 = float(np.mean(labels == "1T-0"))
        parts.append(f"{pair}: {100 * frac1:.0f} % {claim.paper['label']}, {100 * frac0:.0f} % 1T-0")
        fracs.append(frac1)
        none0 &= frac0 == 0
    return Measurement(f"at omega = {last:.3g}, b >= {claim.region['b_min']:g}: " + "; ".join(parts),
                       value=min(fracs), conditions={"no 1T-0": none0})


def measure_bilateral_area(study, claim) -> Measurement:
    pm = _plane(study)
    a, b = (float(np.mean(pm.sel(pair=p)["impact_state"].values == 2)) for p in claim.paper["pairs"])
    return Measurement(f"fraction of the map with I = 2: {claim.paper['pairs'][0]} {100 * a:.1f} %, "
                       f"{claim.paper['pairs'][1]} {100 * b:.1f} %", value=b - a)


def measure_band(study, claim) -> Measurement:
    bd = study.large_b
    vals, _, sub = motion_along(bd, "12")
    irregular = schema.irregular(sub)
    band = claim.paper["band"]
    window = claim.judge.window
    inside = (vals >= band[0]) & (vals <= band[1])
    cover = float(np.mean(irregular[inside])) if inside.any() else float("nan")
    found = intervals(vals, irregular)
    near = _near(found, band, window)
    text = (f"b = {study.large_b_value:g}: {100 * cover:.0f} % of {study.interval_text(band)} irregular; irregular "
            f"intervals near it: " + (", ".join(study.interval_text(i) for i in near) or "none"))
    shift = None
    if near:
        def gap(i):
            return max(0.0, i[0] - band[1], band[0] - i[1])

        best = min(near, key=lambda i: (gap(i), -(min(i[1], band[1]) - max(i[0], band[0]))))
        shift = best[0] - band[0] if not best[0] <= band[0] <= best[1] else best[1] - band[1]
    return Measurement(text, value=cover, shift=shift)


# ---------------------------------------------------------------- the claims
P = paper
_JUMP = {"jump": JUMP}
CLAIMS: list[Claim] = [
    Claim("low-omega", "3.1, Fig. 4a", "All meshes are in {motion} motion at low omega (omega = {omega}).",
          {"omega": P.LOW_OMEGA, "motion": "1-0-0"}, measure_low_omega, MotionJudge(at=P.LOW_OMEGA, window=None)),
    Claim("grazing", "3.1, Figs. 2, 4b",
          "Mesh 12 grazes from {from} into {to} at omega = {omega}, with a jump of x12 and of K_vmax.",
          {"omega": P.GRAZING_OMEGA, "from": "1-0-0", "to": "1-1-0"}, measure_grazing,
          ValueJudge(paper=P.GRAZING_OMEGA, tolerance=0.01, window=None,
                     required=("grazing found", "1-0-0 into impacting period 1"), partial=("K_vmax jumps",)), _JUMP),
    Claim("hysteresis", "3.1, Fig. 3",
          "{motions} coexist in a narrow hysteresis zone near the grazing point (simulated in {interval}; "
          "saddle-node named at {saddle_node}).",
          {"motions": ("1-0-0", "1-1-0"), "interval": P.HYSTERESIS_INTERVAL, "saddle_node": P.SADDLE_NODE_OMEGA},
          measure_hysteresis, ValueJudge(paper=P.SADDLE_NODE_OMEGA, tolerance=0.01, window=SHIFT_WINDOW,
                                         required=("fold pair of the grazing hysteresis found",),
                                         partial=("coexistence overlaps the paper's interval",))),
    Claim("middle-band", "3.1, Fig. 4d", "In the middle band 1-1-0 becomes quasi-periodic, then chaotic; "
          "chaos at omega = {chaos}.", {"band": P.MIDDLE_BAND, "chaos": P.CHAOS_OMEGA}, measure_middle_band,
          ConditionsJudge(partly_if=("chaos in the band",))),
    Claim("2-2-0", "3.1, Fig. 4e", "{motion} motion at omega = {omega}.",
          {"omega": P.MOTION_2_2_0_OMEGA, "motion": "2-2-0"}, measure_motion, MotionJudge(at=P.MOTION_2_2_0_OMEGA)),
    Claim("4-4-0", "3.1, Fig. 4f", "{motion} motion and a saddle-node near omega = {omega}.",
          {"omega": P.MOTION_4_4_0_OMEGA, "motion": "4-4-0"}, measure_motion, MotionJudge(at=P.MOTION_4_4_0_OMEGA)),
    Claim("chaos-2.8", "3.1, Fig. 4g", "Chaotic motion at omega = {omega}.",
          {"omega": P.CHAOS_HIGH_OMEGA, "motion": "chaos"}, measure_motion, MotionJudge(at=P.CHAOS_HIGH_OMEGA)),
    Claim("16-12-0", "3.1, Fig. 4h", "{motion} motion at omega = {omega}.",
          {"omega": P.MOTION_16_12_0_OMEGA, "motion": "16-12-0"}, measure_motion,
          MotionJudge(at=P.MOTION_16_12_0_OMEGA)),
    Claim("cascade", "3.1, Fig. 4i", "An inverse period-doubling cascade ends in {motion} at omega = {omega}.",
          {"omega": P.CASCADE_END_OMEGA, "motion": "1-1-0"}, measure_cascade,
          MotionJudge(at=P.CASCADE_END_OMEGA, window=None, required=("period halving",)), {"from": 2.5}),
    Claim("kv-1T0", "3.2, Fig. 6", "K_vmax < {bound} in the 1T-0 domain.", {"bound": P.KV_1T0_BOUND},
          measure_kv_1t0, BoundJudge(bound=P.KV_1T0_BOUND, required=("1T-0 points",))),
    Claim("kv-bilateral", "3.2, Fig. 6", "K_vmax > {bound} in the small-b bilateral (I = 2) domain.",
          {"bound": P.KV_BILATERAL_BOUND}, measure_kv_bilateral,
          BoundJudge(bound=P.KV_BILATERAL_BOUND, above=True, required=("I = 2 points",)), {"b_max": 0.3}),
    Claim("b0.2", "3.2, Fig. 7a", "At b = {b} mesh 12 has bilateral windows omega in {windows} (1T-2 and 4T-2).",
          {"b": P.FIG7_BACKLASH[0], "windows": P.BILATERAL_WINDOWS_B020}, measure_bilateral,
          IntervalJudge(paper=P.BILATERAL_WINDOWS_B020)),
    Claim("b0.35", "3.2, Fig. 7b", "At b = {b} the bilateral window narrows to omega in {windows}.",
          {"b": P.FIG7_BACKLASH[1], "windows": P.BILATERAL_WINDOWS_B035}, measure_bilateral,
          IntervalJudge(paper=P.BILATERAL_WINDOWS_B035)),
    Claim("b0.75", "3.2, Fig. 7c", "At b = {b} there is no bilateral impact.",
          {"b": P.FIG7_BACKLASH[2], "windows": P.BILATERAL_WINDOWS_B075}, measure_bilateral,
          IntervalJudge(paper=P.BILATERAL_WINDOWS_B075)),
    Claim("fig8", "3.2, Fig. 8", "At b = {b}, omega = {omega} mesh 12 is in {motion} motion with K_v positive, "
          "zero and negative.", {"b": P.FIG8_BACKLASH, "omega": P.FIG8_OMEGA, "motion": "1-1-1"}, measure_fig8,
          ConditionsJudge()),
    Claim("map-1T0", "3.2, Fig. 5b", "Low omega and large b: mesh 12 is in {label} (complete meshing).",
          {"label": "1T-0"}, measure_label_fraction, FractionJudge(threshold=0.9),
          {"where": {"b": (0.5, None), "omega": (None, 0.4)}, "text": "b >= 0.5 and omega <= 0.4"}),
    Claim("map-jump", "3.2, Fig. 5b", "The low-frequency jump (grazing) value is independent of b.", {},
          measure_jump_independent, BoundJudge(bound=GRID_TOLERANCE, grid_steps=GRID_STEPS, required=("impacts",)),
          {"b_min": 0.3}),
    Claim("map-small-b", "3.2, Fig. 5b", "Small b: mesh 12 is in {label} bilateral impact.", {"label": "1T-2"},
          measure_small_b, BoundJudge(bound=0, above=True), {"b_max": 0.2}),
    Claim("map-PD", "3.2, Fig. 5b", "Upper right of the plane: period doubling gives {labels} motions.",
          {"labels": P.PERIOD_DOUBLING_LABELS}, measure_label_set, FractionJudge(threshold=1.0, partly_above=0.0),
          {"where": {"b": (0.5, None), "omega": (2.0, None)}, "text": "b >= 0.5 and omega >= 2"}),
    Claim("map-high", "3.2, Fig. 5b", "For omega > {omega} the motion type of mesh 12 does not change with b.",
          {"omega": P.HIGH_OMEGA}, measure_column_uniformity, FractionJudge(threshold=0.8), {"b_min": 0.3}),
    Claim("map-13-14", "3.2, Figs. 5c-d", "Meshes 13 and 14 stay in {label} at high frequency (no 1T-0).",
          {"label": "1T-1", "pairs": ("13", "14")}, measure_13_14_high,
          FractionJudge(threshold=0.8, required=("no 1T-0",)), {"b_min": 0.3}),
    Claim("map-14-I2", "3.2, Fig. 5d", "Mesh 14 has a larger I = 2 domain than mesh 12.", {"pairs": ("12", "14")},
          measure_bilateral_area, BoundJudge(bound=0, above=True)),
] + [
    Claim(f"band-{k + 1}", "3.2, conclusions", "At large b, omega in {band} is chaotic / long-period.",
          {"band": band}, measure_band, FractionJudge(threshold=0.7, window=SHIFT_WINDOW))
    for k, band in enumerate(P.IRREGULAR_BANDS)
]


def simulated_omegas(claims: list[Claim] | None = None) -> tuple[float, ...]:
    """The Fig. 4 omegas whose simulations a claim reads (``study.fig4``).

    Examples
    --------
    >>> simulated_omegas()
    (0.5,)
    """
    return tuple(sorted({float(c.paper["omega"]) for c in (CLAIMS if claims is None else claims)
                         if c.measure is measure_low_omega}))


def evaluate_all(study, claims: list[Claim] | None = None) -> list[dict]:
    """Rows of the claims table: key, section, statement, computed, verdict, value, rule."""
    rows = []
    for claim in CLAIMS if claims is None else claims:
        try:
            out = claim.evaluate(study)
        except Exception as exc:  # a claim that cannot be computed is reported, not hidden
            out = Outcome(f"could not be computed: {type(exc).__name__}: {exc}", NOT)
        rows.append({"key": claim.key, "section": claim.section, "statement": claim.statement,
                     "computed": out.computed, "verdict": out.verdict, "value": out.value, "rule": claim.judge.rule()})
    return rows


def verdict_rules(claims: list[Claim] | None = None) -> str:
    """The rule of every claim's judge, as the report prints it (rendered from the judges)."""
    lines = [f"- {c.key}: {c.judge.rule()}" for c in (CLAIMS if claims is None else claims)]
    return "\n".join(lines + [f"- a shift is the computed value minus the paper's; grid-read tolerances use the "
                              f"median grid step of the data"])
