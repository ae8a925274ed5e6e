"""Identification: which variant and which values of the unknowns explain the paper best.

The claims of :mod:`geardyn.report.claims` are counted on a whole study, which is too
expensive to repeat hundreds of times. The search therefore minimises a smooth
objective made of the paper's *located* points, each computed by bisection along the
branch it belongs to (cheap, and exact to the bisection tolerance):

- the first grazing of mesh 12 following the non-impacting branch up (paper 0.7164);
- the return point: following the impacting branch down from above the grazing, where
  it falls back to non-impacting motion, the end of the 1-0-0 / 1-1-0 coexistence
  (the fold the paper names SN, 0.8448; the coexistence must overlap its [0.712, 0.72]);
- the onset of bilateral impact (I = 2) of mesh 12 at b = 0.2 and b = 0.35 (the left
  ends of the paper's windows, 0.739 and 0.79), with level ``"windows"`` and above;
- the motion labels of mesh 12 at the omegas of Fig. 4, with level ``"labels"``.

Each term is a distance over a scale (``|computed - paper| / scale``, capped), so the
objective is continuous in the unknowns wherever the located points are. The search
space is the declared box of :func:`geardyn.model.variants.unknowns_of` together with
the discrete choice of variant; variants whose meshing state is linearly unstable
(computed, :func:`geardyn.model.variants.linear_stability`) are left out, since their
runs diverge. The optimiser is Optuna's TPE sampler (seeded), storing every trial in a
journal file: a search run again with the same journal continues where it stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from geardyn.analysis.attractor import omega_max, settle_points
from geardyn.errors import GeardynInputError
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.states import initial_state
from geardyn.model.variants import linear_stability, parse_variant, unknowns_of, variant_label, with_unknowns
from geardyn.options import SolverOptions
from geardyn.report import paper
from geardyn.schema import Motion, MotionKind

CONFIG = SolverOptions(transient_max=128, max_period=8, record_min=8, lyapunov=False, samples=16)
LABEL_CONFIG = SolverOptions(transient_max=192, max_period=32, lyapunov=False, samples=32)
LEVELS = ("grazing", "cheap", "windows", "labels")

#: the paper's located points (report/paper.py); a planted test passes its own
PAPER_TARGETS = {"grazing": paper.GRAZING_OMEGA, "return": paper.SADDLE_NODE_OMEGA,
                 "hysteresis": paper.HYSTERESIS_INTERVAL, "bilateral_0.2": paper.BILATERAL_WINDOWS_B020[0][0],
                 "bilateral_0.35": paper.BILATERAL_WINDOWS_B035[0][0],
                 "labels": {w: m for w, m in zip(paper.FIG4_OMEGAS, paper.FIG4_MOTIONS) if m != "grazing"}}
#: distance scales of the objective's terms (dimensionless omega) and their weights
SCALES = {"grazing": 0.01, "hysteresis": 0.01, "return": 0.05, "bilateral_0.2": 0.02, "bilateral_0.35": 0.02}
WEIGHTS = {"grazing": 1.0, "hysteresis": 0.5, "return": 0.25, "bilateral_0.2": 0.5, "bilateral_0.35": 0.5,
           "labels": 0.25}
CAP = 30.0      # a term is capped (a missing point costs CAP)

#: the variants searched by default (eq11-as-printed is tested for linear stability first)
DEFAULT_VARIANTS = ("derived", "paper-mass-identity", "eq5-mesh14", "eq11-sign-fixed",
                    "eq11-sign-fixed+paper-mass-identity", "eq11-as-printed")
DEFAULT_UNKNOWNS = ("mass", "inertia", "share_2", "share_3", "bearing_damping")


# ------------------------------------------------------------------------- located points
def _settle(system: DimensionlessSystem, omega: float, state: np.ndarray, config: SolverOptions):
    p = system.with_params(omega=float(omega))
    cs = p.compile("reduced")
    return settle_points(cs, cs.column[:, None], state[:, None], omega_max(p), config)[0]


def _onset(system, j: int, hit: Callable, lo: float, hi: float, step: float, tolerance: float,
           config: SolverOptions, state=None, down: bool = False):
    """First omega (going up from lo, or down from hi) where hit(result, j) holds, by
    continuation then bisection; (omega, state there, state before) or (nan, ...)."""
    sign = -1.0 if down else 1.0
    start = hi if down else lo
    end = lo if down else hi
    if state is None:
        state = initial_state(system.with_params(omega=start), "reduced")
    res = _settle(system, start, state, config)
    if res.failed:
        return math.nan, None, None
    if hit(res, j):
        return float(start), res.final_state, state
    before, state_before = start, res.final_state
    while sign * (end - before) > 1e-12:
        after = before + sign * min(step, abs(end - before))
        res = _settle(system, after, state_before, config)
        if res.failed:
            return math.nan, None, None
        if hit(res, j):
            break
        before, state_before = after, res.final_state
    else:
        return math.nan, None, None
    state_after = res.final_state
    while abs(after - before) > tolerance:
        mid = 0.5 * (before + after)
        res = _settle(system, mid, state_before, config)
        if not res.failed and hit(res, j):
            after, state_after = mid, res.final_state
        else:
            before, state_before = mid, (res.final_state if not res.failed else state_before)
    return 0.5 * (before + after), state_after, state_before


def _impacting(res, j):
    return res.impact_state[j] > 0


def _not_impacting(res, j):
    return res.impact_state[j] == 0


def _bilateral(res, j):
    return res.impact_state[j] == 2


def located_points(system: DimensionlessSystem, level: str = "cheap", pair: str = "12", tolerance: float = 5e-4,
                   config: SolverOptions = CONFIG) -> dict:
    """The located points of the objective for one system.

    Parameters
    ----------
    system : DimensionlessSystem
    level : {"grazing", "cheap", "windows", "labels"}
        ``grazing``: the first grazing only; ``cheap``: and the return point;
        ``windows``: and the bilateral onsets at b = 0.2, 0.35; ``labels``: and the
        motion labels at the Fig. 4 omegas.
    pair : str
        The mesh (the paper's 12).
    tolerance : float
        Bisection tolerance in omega.
    config : SolverOptions
        Settling of each point.

    Returns
    -------
    dict
        ``grazing``, ``return`` (NaN where not found), ``bilateral_0.2``, ``bilateral_0.35``,
        ``labels`` ({omega: label}), as far as the level asks.

    Raises
    ------
    GeardynInputError
        For an unknown level or mesh.
    """
    if level not in LEVELS:
        raise GeardynInputError("level", level, f"must be one of {', '.join(LEVELS)}")
    labels = list(system.mesh_labels)
    if pair not in labels:
        raise GeardynInputError("pair", pair, f"no such mesh (meshes are {', '.join(labels)})")
    j = labels.index(pair)
    out: dict = {}
    g, state_hit, _ = _onset(system, j, _impacting, 0.1, 2.0, 0.02, tolerance, config)
    out["grazing"] = g
    if level == "grazing":
        return out
    ret = math.nan
    if math.isfinite(g) and state_hit is not None:
        top = min(g + 0.06, 2.0)
        res = _settle(system, top, state_hit, config)
        if not res.failed and _impacting(res, j):
            ret, _, _ = _onset(system, j, _not_impacting, 0.1, top, 0.01, tolerance, config,
                               state=res.final_state, down=True)
    out["return"] = ret
    if level == "cheap":
        return out
    for b in paper.FIG7_BACKLASH[:2]:
        sb = system.with_params(b=b)
        out[f"bilateral_{b:g}"], _, _ = _onset(sb, j, _bilateral, 0.3, 1.6, 0.05, tolerance * 4, config)
    if level == "windows":
        return out
    omegas = sorted(PAPER_TARGETS["labels"])
    p = system.with_params(omega=omegas[0])
    cs = p.compile("reduced")
    from geardyn.analysis.orbits import parameter_column

    columns = np.stack([parameter_column(system, "omega", w) for w in omegas], axis=1)
    states = np.stack([initial_state(system.with_params(omega=w), "reduced") for w in omegas], axis=1)
    results = settle_points(cs, columns, states, omega_max(p), LABEL_CONFIG)
    out["labels"] = {w: ("chaos" if r.motions[j].kind.value == "chaotic" else r.motion[j]) if not r.failed
                     else "failed" for w, r in zip(omegas, results)}
    return out


def _label_distance(got: str, want: str) -> float:
    """0 for the same label, 0.5 for the same period, else 1; without Lyapunov exponents
    (LABEL_CONFIG) a motion without a period (aperiodic, long-period, QP) counts as chaos.

    The labels are read as :class:`geardyn.schema.Motion` (kind and period), not parsed here.
    """
    if got == want:
        return 0.0
    try:
        g, w = Motion.from_label(got), Motion.from_label(want)
    except GeardynInputError:           # "failed", "" (not computed)
        return 1.0
    if w.kind is MotionKind.CHAOTIC and not g.is_periodic and g.kind is not MotionKind.DIVERGED:
        return 0.0
    return 0.5 if g.is_periodic and w.is_periodic and g.period == w.period else 1.0


def objective(points: dict, targets: dict | None = None) -> tuple[float, dict]:
    """The smooth objective of located points against targets (the paper's by default).

    Parameters
    ----------
    points : dict
        From :func:`located_points`.
    targets : dict, optional
        Same keys as :data:`PAPER_TARGETS` (only those present in `points` are used).

    Returns
    -------
    (float, dict)
        The weighted sum, and each term.

    Examples
    --------
    >>> objective({"grazing": 0.7264})[1]["grazing"]
    1.0
    """
    targets = PAPER_TARGETS if targets is None else targets
    terms = {}
    for key in ("grazing", "return", "bilateral_0.2", "bilateral_0.35"):
        if key in points and key in targets:
            v = points[key]
            terms[key] = CAP if not math.isfinite(v) else min(CAP, abs(v - targets[key]) / SCALES[key])
    if "return" in points and "hysteresis" in targets:
        lo, hi = targets["hysteresis"]
        g, r = points.get("grazing", math.nan), points["return"]
        if math.isfinite(g) and math.isfinite(r):
            a, b = min(g, r), max(g, r)
            terms["hysteresis"] = min(CAP, (max(0.0, a - hi) + max(0.0, lo - b)) / SCALES["hysteresis"])
        else:
            terms["hysteresis"] = CAP
    if "labels" in points and "labels" in targets:
        want = targets["labels"]
        terms["labels"] = sum(_label_distance(points["labels"].get(w, ""), want[w]) for w in want)
    total = sum(WEIGHTS.get(k, 1.0) * v for k, v in terms.items())
    return float(total), terms


# ------------------------------------------------------------------------- the search
@dataclass
class Candidate:
    """One point of the search space: a variant and values of the unknowns."""

    variant: str
    values: dict = field(default_factory=dict)

    def system(self, base: DimensionlessSystem) -> DimensionlessSystem:
        """`base` under this variant with these values (the file's values for the unknowns not set)."""
        s = base.with_variant(self.variant)
        return with_unknowns(s, **self.values) if self.values else s


@dataclass
class Identification:
    """The result of :func:`identify`: the best candidate and every trial."""

    best: Candidate
    best_value: float
    best_points: dict
    best_terms: dict
    trials: list            # dicts: number, variant, values, value, points, terms
    skipped: dict           # variant -> why it was not searched
    journal: str | None


def searchable_variants(base: DimensionlessSystem, variants) -> tuple[list[str], dict]:
    """The variants to search and, for the others, why not (linear instability, computed)."""
    keep, skipped = [], {}
    for v in variants:
        names = parse_variant(v)
        label = variant_label(names)
        st = linear_stability(base.with_variant(names))
        if st["stable"] or (st["max_real"] <= 1e-6 and not st["unstable"]):
            keep.append(label)
        else:
            skipped[label] = (f"meshing state linearly unstable (largest real part {st['max_real']:+.3g}): its runs "
                              "diverge")
    if not keep:
        raise GeardynInputError("variants", list(variants), "none has a linearly stable meshing state")
    return keep, skipped


def identify(base: DimensionlessSystem, budget: int = 40, seed: int = 0, journal: str | Path | None = None,
             variants=DEFAULT_VARIANTS, unknowns=DEFAULT_UNKNOWNS, level: str = "cheap", targets: dict | None = None,
             tolerance: float = 5e-4, progress: Callable[[int], None] = lambda n=1: None,
             study_name: str = "geardyn-identify") -> Identification:
    """Search variants and the box of unknowns for the set closest to the paper.

    Parameters
    ----------
    base : DimensionlessSystem
        The system whose file values the factors multiply (its own variant is replaced).
    budget : int
        Trials to run in this call (a resumed search adds them to those stored).
    seed : int
        Seed of the TPE sampler.
    journal : str or Path, optional
        Optuna journal file: every trial is appended there, and a search with the same
        file and `study_name` continues it (resumable). None keeps it in memory.
    variants : sequence of str
        Discrete choices of variant (linearly unstable ones are skipped, with the reason).
    unknowns : sequence of str
        Names of :func:`geardyn.model.variants.unknowns_of` to search in their box.
    level : str
        What the objective includes (:func:`located_points`).
    targets : dict, optional
        The points to match (the paper's by default).
    tolerance : float
        Bisection tolerance of the located points.
    progress : callable
        Called with 1 after every trial.
    study_name : str
        Name of the study in the journal.

    Returns
    -------
    Identification

    Raises
    ------
    GeardynInputError
        For a bad budget, an unknown name or no searchable variant.
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
        raise GeardynInputError("budget", budget, "must be a non-negative whole number of trials")
    if level not in LEVELS:
        raise GeardynInputError("level", level, f"must be one of {', '.join(LEVELS)}")
    box = unknowns_of(base)
    for name in unknowns:
        if name not in box:
            raise GeardynInputError("unknowns", name, f"no such unknown; valid: {', '.join(box)}")
    keep, skipped = searchable_variants(base, variants)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = None
    if journal is not None:
        Path(journal).parent.mkdir(parents=True, exist_ok=True)
        storage = JournalStorage(JournalFileBackend(str(journal)))
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(3, budget // 3)))
    study = optuna.create_study(study_name=study_name, storage=storage, sampler=sampler, direction="minimize",
                                load_if_exists=True)
    cache: dict = {}

    def run(trial):
        variant = trial.suggest_categorical("variant", keep) if len(keep) > 1 else keep[0]
        values = {}
        for name in unknowns:
            u = box[name]
            if u.choices:
                values[name] = trial.suggest_categorical(name, list(u.choices))
            else:
                values[name] = trial.suggest_float(name, u.low, u.high, log=u.log)
        try:
            system = Candidate(variant, values).system(base)
            points = located_points(system, level, tolerance=tolerance)
        except GeardynInputError as exc:      # e.g. shares leaving nothing to the last gear
            trial.set_user_attr("error", str(exc))
            return CAP * 10
        value, terms = objective(points, targets)
        trial.set_user_attr("variant", variant)
        trial.set_user_attr("points", {k: (v if not isinstance(v, dict) else {str(w): l for w, l in v.items()})
                                       for k, v in points.items()})
        trial.set_user_attr("terms", terms)
        cache[trial.number] = points
        return value

    def callback(study_, trial):
        progress(1)

    if budget:
        study.optimize(run, n_trials=int(budget), callbacks=[callback])
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise GeardynInputError("budget", budget, "no trial has completed (give a budget > 0)")
    rows = []
    for t in done:
        params = dict(t.params)
        variant = params.pop("variant", keep[0])
        rows.append({"number": t.number, "variant": variant, "values": params, "value": float(t.value),
                     "points": t.user_attrs.get("points", {}), "terms": t.user_attrs.get("terms", {}),
                     "error": t.user_attrs.get("error")})
    best = min(rows, key=lambda r: r["value"])
    return Identification(Candidate(best["variant"], best["values"]), best["value"], best["points"], best["terms"],
                          rows, skipped, None if journal is None else str(journal))


# ------------------------------------------------------------------------- a preset from a candidate
def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))


def preset_toml(base: DimensionlessSystem, candidate: Candidate, name: str, description: str,
                assumptions: dict[str, str]) -> str:
    """A gear-train file holding `candidate` applied to `base`, every value explicit.

    Masses, inertias, base radii, torques, bearing damping (N s/m, from the chosen
    reading) and projections are written as numbers, so loading the file gives the
    candidate's dimensionless parameters; a physical variant is embodied in those
    values, a structural one (``eq11-*``) is written as the ``variant`` key.

    Parameters
    ----------
    base : DimensionlessSystem
    candidate : Candidate
    name, description : str
        Of the preset.
    assumptions : dict
        The ``[assumptions]`` table (key -> text): every value and its origin.

    Returns
    -------
    str
        TOML text.
    """
    from geardyn.model.variants import STRUCTURAL

    s = candidate.system(base)
    t, wn = s.train, s.omega_n
    structural = [v for v in s.variant if v in STRUCTURAL]
    lines = [f"# {description}", "# Written by geardyn.report.identify.preset_toml; every value is explicit.",
             f"name = {_toml_value(name)}", f"description = {_toml_value(description)}",
             f"nominal_length = {t.nominal_length!r}", f"reference_mesh = {_toml_value(t.reference_mesh)}"]
    if structural:
        lines.append(f"variant = {_toml_value(structural[0])}")
    toothed = [g for g in t.gears if g.teeth is not None]
    if toothed:      # a module for the tooth numbers (they give speeds in rpm); base radii are explicit
        alpha = math.acos(min(1.0, abs(t.meshes[0].projection[1])))
        g0 = toothed[0]
        module = float(f"{2 * g0.base_radius / (g0.teeth * math.cos(alpha)):.10g}")
        lines += ["", "[geometry]", f"module = {module!r}", f"pressure_angle_deg = {float(f'{math.degrees(alpha):.10g}')!r}"]
    lines += ["", "[assumptions]"] + [f"{k} = {_toml_value(v)}" for k, v in assumptions.items()]
    for g in t.gears:
        br = g.bearing
        lines += ["", "[[gears]]", f"name = {_toml_value(g.name)}"]
        if g.teeth is not None:
            lines.append(f"teeth = {g.teeth}")
        lines += [f"mass = {g.mass!r}", f"inertia = {g.inertia!r}", f"base_radius = {g.base_radius!r}",
                  f"role = {_toml_value(g.role)}", f"torque = {g.torque!r}"]
        if not br.rigid:
            cx = 2 * s[f"xi_{g.name}x"] * g.mass * wn
            cy = 2 * s[f"xi_{g.name}y"] * g.mass * wn
            lines.append(f"bearing = {{ stiffness_x = {br.stiffness_x!r}, stiffness_y = {br.stiffness_y!r}, "
                         f"damping_x = {cx!r}, damping_y = {cy!r}, clearance = {br.clearance!r} }}")
    for m in t.meshes:
        lines += ["", "[[meshes]]", f"name = {_toml_value(m.name)}", f"gears = [{_toml_value(m.gear_a)}, "
                  f"{_toml_value(m.gear_b)}]", f"projection = {_toml_value(list(m.projection))}",
                  f"mean_stiffness = {m.mean_stiffness!r}", f"stiffness_variation = {m.stiffness_variation!r}",
                  f"damping_ratio = {m.damping_ratio!r}", f"backlash = {m.backlash!r}",
                  f"te_amplitude = {m.te_amplitude!r}", f"phase = {m.phase!r}"]
    return "\n".join(lines) + "\n"
