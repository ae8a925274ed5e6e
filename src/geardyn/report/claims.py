"""The paper's statements (Secs. 3.1-3.2, conclusions) as computed checks.

Each claim reads the study's datasets and returns what geardyn computes and a
verdict by the rules below (also printed in the report):

- a motion at a parameter value: *reproduced* if the motion at the nearest grid point
  has the paper's label; *reproduced with a shift of X* if that label occurs within
  `SHIFT_WINDOW` of the value (X = nearest occurrence minus the paper's value);
  *not reproduced* otherwise;
- a value (a grazing point, an interval end): *reproduced* if within `tolerance` =
  max(0.02, 2 grid steps) of the paper's value, else *reproduced with a shift of X*
  if the phenomenon exists, else *not reproduced*;
- an inequality (K_vmax < 0.75): *reproduced* if it holds, else *not reproduced*;
- an interval: *reproduced* if both ends are within tolerance, *shift* if an interval
  of the phenomenon overlaps or lies within `SHIFT_WINDOW`, else *not reproduced*;
- a band of irregular motion: *reproduced* if >= 70 % of it is irregular (period 0 or
  >= 16), *shift* if an irregular interval lies within `SHIFT_WINDOW` (X = how far the
  nearest irregular interval's start, or end, lies from the band's);
- a sequence (quasi-periodic, then chaos at 1.6): *partly reproduced* if only chaos is found;
- a set of motions (2T-1, 4T-1, 8T-1): *reproduced* if all occur, *partly reproduced*
  if some do, *not reproduced* if none does;
- the grazing with a jump: the grazing (1-0-0 into 1-1-0) is judged as a value; if K_vmax
  changes by less than `JUMP` (5 %) between the fine-grid neighbours of the grazing
  point there is no jump and the verdict is *partly reproduced*.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

SHIFT_WINDOW = 0.3
JUMP = 0.05
REPRODUCED = "reproduced"
PARTLY = "partly reproduced"
NOT = "not reproduced"
IRREGULAR_PERIOD = 16


def shifted(x: float) -> str:
    return f"reproduced with a shift of {x:+.3g}"


@dataclass
class Outcome:
    computed: str
    verdict: str
    value: float | None = None


@dataclass(frozen=True)
class Claim:
    key: str
    section: str
    statement: str
    evaluate: Callable[["object"], Outcome]


# ---------------------------------------------------------------- helpers
def _plane(study):
    """The study's (omega, b) map, swept up (the map's direction dimension selected)."""
    pm = study.maps
    return pm.sel(direction="up") if "direction" in pm.dims else pm


def grid_tolerance(values: np.ndarray) -> float:
    step = float(np.median(np.diff(np.sort(values)))) if len(values) > 1 else 0.0
    return max(0.02, 2 * step)


def motion_along(bd, pair: str, direction: str = "up"):
    p = bd.attrs["parameter"]
    sub = bd.sel(direction=direction, pair=pair)
    return bd[p].values, sub["motion"].values.astype(str), sub


def label_at(bd, value: float, pair: str = "12", direction: str = "up") -> str:
    vals, labels, _ = motion_along(bd, pair, direction)
    return str(labels[int(np.argmin(np.abs(vals - value)))])


def is_irregular(label: str) -> bool:
    if label in ("chaos", "QP"):
        return True
    try:
        return int(label.split("-")[0]) >= IRREGULAR_PERIOD
    except ValueError:
        return False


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


def motion_claim(value: float, label: str, pair: str = "12", kind: str = "motion", source: str = "fig2"):
    """The motion `label` (or 'chaos' / prefix 'n-') at parameter `value`."""

    def matches(x: str) -> bool:
        if kind == "chaos":
            return x == "chaos"
        return x == label

    def evaluate(study) -> Outcome:
        bd = getattr(study, source)
        here = label_at(bd, value, pair)
        vals, labels, _ = motion_along(bd, pair)
        units = study.units_text(value)
        if matches(here):
            return Outcome(f"{pair}: {here} at omega = {value} ({units})", REPRODUCED, value)
        hits = [v for v, lab in zip(vals, labels) if matches(lab) and abs(v - value) <= SHIFT_WINDOW]
        if hits:
            near = min(hits, key=lambda v: abs(v - value))
            return Outcome(f"{pair}: {here} at omega = {value}; {label if kind != 'chaos' else 'chaos'} "
                           f"nearest at {near:.4g} ({study.units_text(near)})", shifted(near - value), near)
        return Outcome(f"{pair}: {here} at omega = {value} ({units}); no {label} within +-{SHIFT_WINDOW}", NOT)

    return evaluate


# ------------------------------------------------------------- the claims
def _low_frequency(study) -> Outcome:
    bd = study.fig2
    labels = {p: label_at(bd, 0.5, p) for p in bd["pair"].values}
    sims = {p: str(study.fig4[0.5]["motion"].sel(pair=p).values) for p in study.fig4[0.5]["pair"].values}
    text = "sweep: " + ", ".join(f"{p} {l}" for p, l in labels.items()) + "; simulate: " + \
           ", ".join(f"{p} {l}" for p, l in sims.items())
    ok = all(l == "1-0-0" for l in labels.values())
    if ok:
        return Outcome(text, REPRODUCED)
    vals = bd[bd.attrs["parameter"]].values
    last = []
    for p in bd["pair"].values:
        _, lab, _ = motion_along(bd, p)
        good = vals[np.array([l == "1-0-0" for l in lab])]
        last.append(good.max() if good.size else np.nan)
    upper = np.nanmin(last)
    if np.isfinite(upper):
        return Outcome(text + f"; all meshes 1-0-0 up to omega = {upper:.3g}", shifted(upper - 0.5), upper)
    return Outcome(text, NOT)


def _grazing(study) -> Outcome:
    g = study.grazing
    jump = study.grazing_jump
    text = (f"first grazing of 12: omega = {g:.4f} ({study.units_text(g)}); motions {jump['below']} -> "
            f"{jump['above']}; x12 sigma_n max {jump['x_below']:.3g} -> {jump['x_above']:.3g} "
            f"({jump['x_below'] * study.um:.3g} -> {jump['x_above'] * study.um:.3g} um); K_vmax "
            f"{jump['kv_below']:.3g} -> {jump['kv_above']:.3g} ({jump['kv_below'] * study.newton:.0f} -> "
            f"{jump['kv_above'] * study.newton:.0f} N)")
    if not np.isfinite(g):
        return Outcome("no grazing of mesh 12 found", NOT)
    if not (jump["below"] == "1-0-0" and jump["above"].startswith("1-") and jump["above"] != "1-0-0"):
        return Outcome(text, NOT, g)
    # a jump: K_vmax changes by more than JUMP between the fine-grid neighbours of the grazing
    jumped = abs(jump["kv_above"] - jump["kv_below"]) > JUMP * abs(jump["kv_below"])
    if not jumped:
        return Outcome(text + f"; no jump (K_vmax changes by less than {100 * JUMP:.0f} %)", PARTLY, g)
    if abs(g - 0.7164) <= 0.01:
        return Outcome(text, REPRODUCED, g)
    return Outcome(text, shifted(g - 0.7164), g)


def _hysteresis(study) -> Outcome:
    bd = study.fig3
    n = bd.sizes.get("interval", 0)
    start, end = bd["coexistence_start"].values, bd["coexistence_end"].values
    up, down, pair = (bd[v].values.astype(str) for v in ("coexistence_up", "coexistence_down", "coexistence_pair"))
    rows = [(float(start[i]), float(end[i]), up[i], down[i]) for i in range(n) if pair[i] == "12"]
    wanted = [r for r in rows if {r[2], r[3]} == {"1-0-0", "1-1-0"}]
    p = bd.attrs["parameter"]
    start = bd.attrs.get("window_start", bd[p].values.min())
    fine = int((bd[p].values >= start).sum())
    span = f"[{start:.4g}, {bd[p].values.max():.4g}] ({fine} points each way, after a lead-in from {bd[p].values.min():.2g})"
    if wanted:
        r = wanted[0]
        text = f"up {r[2]} / down {r[3]} coexist for omega in {study.interval_text(r[:2])}; swept {span}"
        mid = 0.5 * (r[0] + r[1])
        if r[0] <= 0.72 and r[1] >= 0.712:
            return Outcome(text, REPRODUCED, mid)
        return Outcome(text, shifted(mid - 0.716), mid)
    other = "; ".join(f"{fmt_interval(r[:2])} {r[2]}/{r[3]}" for r in rows) or "none"
    return Outcome(f"no 1-0-0/1-1-0 coexistence in {span}; other coexistence of 12: {other}", NOT)


def _middle_band(study) -> Outcome:
    vals, labels, _ = motion_along(study.fig2, "12")
    band = (vals > 0.8) & (vals < 1.9)
    qp = [v for v, l in zip(vals[band], labels[band]) if l == "QP"]
    chaos = [v for v, l in zip(vals[band], labels[band]) if l == "chaos"]
    first_qp = min(qp) if qp else np.nan
    first_chaos = min(chaos) if chaos else np.nan
    here = label_at(study.fig2, 1.6)
    text = (f"12 in 0.8 < omega < 1.9: {len(qp)} QP points (first {first_qp:.3g}), {len(chaos)} chaotic "
            f"(first {first_chaos:.3g}); at 1.6: {here}")
    if qp and chaos and first_qp < first_chaos and here == "chaos":
        return Outcome(text, REPRODUCED)
    if chaos:
        # chaos is there, but not reached through quasi-periodic motion (or not at 1.6)
        return Outcome(text + "; no quasi-periodic motion before the first chaos", PARTLY, first_chaos)
    return Outcome(text, NOT)


def _cascade(study) -> Outcome:
    vals, labels, _ = motion_along(study.fig2, "12")
    tail = [(v, l) for v, l in zip(vals, labels) if v >= 2.5]
    periods = []
    for v, l in tail:
        try:
            n = int(l.split("-")[0])
        except ValueError:
            n = 0
        if n and (not periods or periods[-1][1] != n):
            periods.append((v, n))
    seq = [n for _, n in periods]
    end = label_at(study.fig2, 3.1)
    halving = all(a == 2 * b for a, b in zip(seq[-4:], seq[-3:])) and len(seq) >= 2
    text = "periods of 12 for omega >= 2.5: " + " -> ".join(f"{n} ({v:.3g})" for v, n in periods) + f"; at 3.1: {end}"
    if end == "1-1-0" and halving:
        return Outcome(text, REPRODUCED)
    if halving and seq and seq[-1] == 1:
        v1 = periods[-1][0]
        return Outcome(text, shifted(v1 - 3.1), v1)
    return Outcome(text, NOT)


def _kv_1t0(study) -> Outcome:
    pm = _plane(study)
    y = pm.attrs.get("y_parameter", "b")
    # b = 0 is the linear limit (no backlash, nothing to impact): not the paper's 1T-0 domain
    sub = pm.sel(pair="12").where(pm[y] > 0, drop=True)
    mask = sub["motion_nti"].values.astype(str) == "1T-0"
    if not mask.any():
        return Outcome("no 1T-0 points with b > 0 in the map", NOT)
    kv = float(np.nanmax(sub["kv_max"].values[mask]))
    text = f"max K_vmax of 12 over {int(mask.sum())} 1T-0 map points with b > 0 = {kv:.3g} ({kv * study.newton:.0f} N)"
    return Outcome(text, REPRODUCED if kv < 0.75 else NOT, kv)


def _kv_bilateral(study) -> Outcome:
    pm = _plane(study)
    y = pm.attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12")
    small = pm[y].values <= 0.3
    state = sub["impact_state"].values
    mask = (state == 2) & small[:, None] if sub["impact_state"].dims[0] == y else (state == 2) & small[None, :]
    if not mask.any():
        return Outcome("no bilateral (I = 2) points of 12 with b <= 0.3", NOT)
    kv = float(np.nanmax(sub["kv_max"].values[mask]))
    text = f"max K_vmax of 12 over {int(mask.sum())} I=2 points with b <= 0.3 = {kv:.3g} ({kv * study.newton:.0f} N)"
    return Outcome(text, REPRODUCED if kv > 4 else NOT, kv)


def bilateral_claim(b: float, windows: list[tuple[float, float]]):
    def evaluate(study) -> Outcome:
        bd = study.fig7[b]
        vals, _, sub = motion_along(bd, "12")
        state = sub["impact_state"].values
        found = intervals(vals, state == 2)
        tol = grid_tolerance(vals)
        text = f"b = {b}: I = 2 windows of 12: " + (", ".join(study.interval_text(i) for i in found) or "none")
        if not windows:
            return Outcome(text, REPRODUCED if not found else NOT)
        if not found:
            return Outcome(text, NOT)
        verdicts, shifts = [], []
        for w in windows:
            best = min(found, key=lambda i: abs(i[0] - w[0]) + abs(i[1] - w[1]))
            if abs(best[0] - w[0]) <= tol and abs(best[1] - w[1]) <= tol:
                verdicts.append(True)
            elif best[1] >= w[0] - SHIFT_WINDOW and best[0] <= w[1] + SHIFT_WINDOW:
                verdicts.append(None)
                shifts.append(0.5 * (best[0] + best[1]) - 0.5 * (w[0] + w[1]))
            else:
                verdicts.append(False)
        text += f" (tolerance {tol:.3g})"
        if all(v is True for v in verdicts):
            return Outcome(text, REPRODUCED)
        if any(v is False for v in verdicts):
            return Outcome(text, NOT)
        return Outcome(text, shifted(float(np.mean(shifts))), float(np.mean(shifts)))

    return evaluate


def _fig8(study) -> Outcome:
    ds = study.fig8
    sub = ds.sel(pair="12")
    motion = str(sub["motion"].values)
    kv = sub["kv"].values
    b = float(sub["backlash"])
    # teeth apart (|x| < b): the stiffness force is zero; K_v then is the damping term only
    apart = float(np.mean(np.abs(sub["x"].values) < b))
    text = (f"b = 0.35, omega = 1.05: 12 is {motion}; K_v from {kv.min():.3g} to {kv.max():.3g} "
            f"({kv.min() * study.newton:.0f} to {kv.max() * study.newton:.0f} N), teeth apart (elastic load zero) "
            f"{100 * apart:.0f} % of the time")
    signs = kv.min() < 0 < kv.max() and apart > 0
    if motion == "1-1-1" and signs:
        return Outcome(text, REPRODUCED)
    return Outcome(text, NOT)


def _map_low_large_b(study) -> Outcome:
    pm, y, x = _plane(study), _plane(study).attrs.get("y_parameter", "b"), _plane(study).attrs.get("x_parameter", "omega")
    sub = pm.sel(pair="12").where((pm[y] >= 0.5) & (pm[x] <= 0.4), drop=True)
    labels = sub["motion_nti"].values.astype(str).ravel()
    frac = float(np.mean(labels == "1T-0")) if labels.size else np.nan
    text = f"12, b >= 0.5 and omega <= 0.4: {100 * frac:.0f} % of {labels.size} points are 1T-0"
    return Outcome(text, REPRODUCED if frac >= 0.9 else NOT, frac)


def _map_jump_independent(study) -> Outcome:
    pm, y, x = _plane(study), _plane(study).attrs.get("y_parameter", "b"), _plane(study).attrs.get("x_parameter", "omega")
    sub = pm.sel(pair="12").transpose(y, x, ...)
    xs = pm[x].values
    firsts = []
    for k, b in enumerate(pm[y].values):
        if b < 0.3:
            continue
        state = sub["impact_state"].values[k]
        hit = np.flatnonzero(state > 0)
        if hit.size:
            firsts.append((b, xs[hit[0]]))
    if not firsts:
        return Outcome("no impacts of 12 for b >= 0.3", NOT)
    spread = max(f for _, f in firsts) - min(f for _, f in firsts)
    tol = grid_tolerance(xs)
    text = "first impacting omega of 12 per b row (b >= 0.3): " + ", ".join(f"b={b:.3g}: {f:.3g}" for b, f in firsts)
    return Outcome(text + f"; spread {spread:.3g} (tolerance {tol:.3g})", REPRODUCED if spread <= tol else NOT, spread)


def _map_small_b_bilateral(study) -> Outcome:
    pm, y = _plane(study), _plane(study).attrs.get("y_parameter", "b")
    sub = pm.sel(pair="12").where((pm[y] > 0) & (pm[y] <= 0.2), drop=True)
    labels = sub["motion_nti"].values.astype(str).ravel()
    n = int(np.sum(labels == "1T-2"))
    return Outcome(f"12, 0 < b <= 0.2: {n} of {labels.size} points are 1T-2", REPRODUCED if n > 0 else NOT, n)


def _map_period_doubling_group(study) -> Outcome:
    pm, y, x = _plane(study), _plane(study).attrs.get("y_parameter", "b"), _plane(study).attrs.get("x_parameter", "omega")
    sub = pm.sel(pair="12").where((pm[y] >= 0.5) & (pm[x] >= 2.0), drop=True)
    labels = {str(v) for v in sub["motion_nti"].values.astype(str).ravel()}
    wanted = {"2T-1", "4T-1", "8T-1"}
    have = sorted(wanted & labels)
    text = f"12, b >= 0.5 and omega >= 2: labels present {sorted(labels)[:12]}; of 2T-1/4T-1/8T-1: {have or 'none'}"
    return Outcome(text, REPRODUCED if len(have) == 3 else (NOT if not have else PARTLY), len(have))


def _map_high_frequency_independent(study) -> Outcome:
    pm, y, x = _plane(study), _plane(study).attrs.get("y_parameter", "b"), _plane(study).attrs.get("x_parameter", "omega")
    sub = pm.sel(pair="12").where((pm[x] > 2.835) & (pm[y] >= 0.3), drop=True).transpose(x, y, ...)
    if sub.sizes.get(x, 0) == 0:
        return Outcome("no map columns with omega > 2.835", NOT)
    fractions = []
    for k in range(sub.sizes[x]):
        labels = sub["motion_nti"].values[k].astype(str)
        values, counts = np.unique(labels, return_counts=True)
        fractions.append(counts.max() / labels.size)
    frac = float(np.mean(fractions))
    text = f"12, omega > 2.835, b >= 0.3: on average {100 * frac:.0f} % of each column shares one label"
    return Outcome(text, REPRODUCED if frac >= 0.8 else NOT, frac)


def _map_13_14_high(study) -> Outcome:
    pm, y, x = _plane(study), _plane(study).attrs.get("y_parameter", "b"), _plane(study).attrs.get("x_parameter", "omega")
    last = pm[x].values.max()
    parts, ok = [], True
    for pair in ("13", "14"):
        sub = pm.sel(pair=pair).sel({x: last}).where(pm[y] >= 0.3, drop=True)
        labels = sub["motion_nti"].values.astype(str)
        frac1 = float(np.mean(labels == "1T-1"))
        frac0 = float(np.mean(labels == "1T-0"))
        parts.append(f"{pair}: {100 * frac1:.0f} % 1T-1, {100 * frac0:.0f} % 1T-0")
        ok &= frac1 >= 0.8 and frac0 == 0
    return Outcome(f"at omega = {last:.3g}, b >= 0.3: " + "; ".join(parts), REPRODUCED if ok else NOT)


def _map_14_bilateral_larger(study) -> Outcome:
    pm = _plane(study)
    a12 = float(np.mean(pm.sel(pair="12")["impact_state"].values == 2))
    a14 = float(np.mean(pm.sel(pair="14")["impact_state"].values == 2))
    text = f"fraction of the map with I = 2: 12 {100 * a12:.1f} %, 14 {100 * a14:.1f} %"
    return Outcome(text, REPRODUCED if a14 > a12 else NOT, a14 - a12)


def band_claim(band: tuple[float, float]):
    def evaluate(study) -> Outcome:
        bd = study.large_b
        vals, labels, _ = motion_along(bd, "12")
        irregular = np.array([is_irregular(l) for l in labels])
        inside = (vals >= band[0]) & (vals <= band[1])
        cover = float(np.mean(irregular[inside])) if inside.any() else np.nan
        found = intervals(vals, irregular)
        text = (f"b = {study.large_b_value:g}: {100 * cover:.0f} % of {study.interval_text(band)} irregular; irregular "
                f"intervals near it: " + (", ".join(study.interval_text(i) for i in found
                                                    if i[1] >= band[0] - SHIFT_WINDOW and i[0] <= band[1] + SHIFT_WINDOW) or "none"))
        if cover >= 0.7:
            return Outcome(text, REPRODUCED, cover)
        near = [i for i in found if i[1] >= band[0] - SHIFT_WINDOW and i[0] <= band[1] + SHIFT_WINDOW]
        if near:
            def gap(i):
                return max(0.0, i[0] - band[1], band[0] - i[1])

            best = min(near, key=lambda i: (gap(i), -(min(i[1], band[1]) - max(i[0], band[0]))))
            shift = best[0] - band[0] if not best[0] <= band[0] <= best[1] else best[1] - band[1]
            return Outcome(text, shifted(shift), cover)
        return Outcome(text, NOT, cover)

    return evaluate


CLAIMS: list[Claim] = [
    Claim("low-omega", "3.1, Fig. 4a", "All meshes are in 1-0-0 motion at low omega (omega = 0.5).", _low_frequency),
    Claim("grazing", "3.1, Figs. 2, 4b", "Mesh 12 grazes from 1-0-0 into 1-1-0 at omega = 0.7164, with a jump of x12 and of K_vmax.", _grazing),
    Claim("hysteresis", "3.1, Fig. 3", "1-0-0 and 1-1-0 coexist in a narrow hysteresis zone near the grazing point (simulated in [0.712, 0.72]; saddle-node named at 0.8448).", _hysteresis),
    Claim("middle-band", "3.1, Fig. 4d", "In the middle band 1-1-0 becomes quasi-periodic, then chaotic; chaos at omega = 1.6.", _middle_band),
    Claim("2-2-0", "3.1, Fig. 4e", "2-2-0 motion at omega = 1.89.", motion_claim(1.89, "2-2-0")),
    Claim("4-4-0", "3.1, Fig. 4f", "4-4-0 motion and a saddle-node near omega = 2.05.", motion_claim(2.05, "4-4-0")),
    Claim("chaos-2.8", "3.1, Fig. 4g", "Chaotic motion at omega = 2.8.", motion_claim(2.8, "chaos", kind="chaos")),
    Claim("16-12-0", "3.1, Fig. 4h", "16-12-0 motion at omega = 2.856.", motion_claim(2.856, "16-12-0")),
    Claim("cascade", "3.1, Fig. 4i", "An inverse period-doubling cascade ends in 1-1-0 at omega = 3.1.", _cascade),
    Claim("kv-1T0", "3.2, Fig. 6", "K_vmax < 0.75 in the 1T-0 domain.", _kv_1t0),
    Claim("kv-bilateral", "3.2, Fig. 6", "K_vmax > 4 in the small-b bilateral (I = 2) domain.", _kv_bilateral),
    Claim("b0.2", "3.2, Fig. 7a", "At b = 0.2 mesh 12 has bilateral windows omega in [0.739, 1.459] (1T-2) and [2.539, 2.692] (4T-2).",
          bilateral_claim(0.2, [(0.739, 1.459), (2.539, 2.692)])),
    Claim("b0.35", "3.2, Fig. 7b", "At b = 0.35 the bilateral window narrows to omega in [0.79, 1.207].",
          bilateral_claim(0.35, [(0.79, 1.207)])),
    Claim("b0.75", "3.2, Fig. 7c", "At b = 0.75 there is no bilateral impact.", bilateral_claim(0.75, [])),
    Claim("fig8", "3.2, Fig. 8", "At b = 0.35, omega = 1.05 mesh 12 is in 1-1-1 motion with K_v positive, zero and negative.", _fig8),
    Claim("map-1T0", "3.2, Fig. 5b", "Low omega and large b: mesh 12 is in 1T-0 (complete meshing).", _map_low_large_b),
    Claim("map-jump", "3.2, Fig. 5b", "The low-frequency jump (grazing) value is independent of b.", _map_jump_independent),
    Claim("map-small-b", "3.2, Fig. 5b", "Small b: mesh 12 is in 1T-2 bilateral impact.", _map_small_b_bilateral),
    Claim("map-PD", "3.2, Fig. 5b", "Upper right of the plane: period doubling gives 2T-1, 4T-1, 8T-1 motions.", _map_period_doubling_group),
    Claim("map-high", "3.2, Fig. 5b", "For omega > 2.835 the motion type of mesh 12 does not change with b.", _map_high_frequency_independent),
    Claim("map-13-14", "3.2, Figs. 5c-d", "Meshes 13 and 14 stay in 1T-1 at high frequency (no 1T-0).", _map_13_14_high),
    Claim("map-14-I2", "3.2, Fig. 5d", "Mesh 14 has a larger I = 2 domain than mesh 12.", _map_14_bilateral_larger),
    Claim("band-1", "3.2, conclusions", "At large b, omega in [0.79, 1.0] is chaotic / long-period.", band_claim((0.79, 1.0))),
    Claim("band-2", "3.2, conclusions", "At large b, omega in [1.58, 1.8] is chaotic / long-period.", band_claim((1.58, 1.8))),
    Claim("band-3", "3.2, conclusions", "At large b, omega in [2.125, 2.85] is chaotic / long-period.", band_claim((2.125, 2.85))),
]


def evaluate_all(study) -> list[dict]:
    rows = []
    for claim in CLAIMS:
        try:
            out = claim.evaluate(study)
        except Exception as exc:  # a claim that cannot be computed is reported, not hidden
            out = Outcome(f"could not be computed: {type(exc).__name__}: {exc}", NOT)
        rows.append({"key": claim.key, "section": claim.section, "statement": claim.statement,
                     "computed": out.computed, "verdict": out.verdict, "value": out.value})
    return rows
