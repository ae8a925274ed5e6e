"""Identification: which variant and which values of the unknowns explain the paper best.

The claims of :mod:`geardyn.report.claims` are counted on a whole study, which is too
expensive to repeat hundreds of times. The search therefore minimises a smooth
objective made of the paper's *located* points: brackets from settled runs (cheap), and,
near the target, the points geardyn's continuation locates on the period-1 branch
(:func:`geardyn.analysis.branches.continuation`, the branch the report's claims read):

- the first grazing of mesh 12 following the non-impacting branch up (paper 0.7164),
  bracketed, then located as the branch's grazing event;
- the saddle-nodes of the period-1 branch over the report's Fig. 3 window (the paper
  names one at 0.8448), located as the branch's SN events; the hysteresis zone between
  the first two (the paper's 1-0-0 / 1-1-0 coexistence [0.712, 0.72] must overlap it),
  or, on a branch without two folds, between the grazing and the return point of the
  settled impacting branch followed down;
- the onset of bilateral impact (I = 2) of mesh 12 at b = 0.2 and b = 0.35 (the left
  ends of the paper's windows, 0.739 and 0.79), with level ``"windows"`` and above;
- the motion labels of mesh 12 at the omegas of Fig. 4, with level ``"labels"``.

Each term is a distance over a scale (``|computed - paper| / scale``, capped), so the
objective is continuous in the unknowns wherever the located points are. The saddle-nodes,
the costly part, are located only for candidates whose grazing is near the target; their
terms are blended with the terms without them by a weight that falls smoothly from 1 to 0
(:func:`fold_weight`), so the objective has no jump where they start to be located. The search
space is the declared box of :func:`geardyn.model.variants.unknowns_of` together with
the discrete choice of variant; variants whose meshing state is linearly unstable
(computed, :func:`geardyn.model.variants.linear_stability`) are left out, since their
runs diverge. The optimiser is Optuna's TPE sampler (seeded), storing every trial in a
journal file: a search run again with the same journal continues where it stopped.
"""

from __future__ import annotations

import dataclasses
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
from geardyn.report.calibration import _Settler
from geardyn.schema import Motion, MotionKind

CONFIG = SolverOptions(transient_max=128, max_period=8, record_min=8, lyapunov=False, samples=16)
LABEL_CONFIG = SolverOptions(transient_max=192, max_period=32, lyapunov=False, samples=32)
LEVELS = ("grazing", "cheap", "windows", "labels")

#: the paper's located points (report/paper.py); a planted test passes its own
PAPER_TARGETS = {"grazing": paper.GRAZING_OMEGA, "saddle_node": paper.SADDLE_NODE_OMEGA,
                 "hysteresis": paper.HYSTERESIS_INTERVAL, "bilateral_0.2": paper.BILATERAL_WINDOWS_B020[0][0],
                 "bilateral_0.35": paper.BILATERAL_WINDOWS_B035[0][0],
                 "labels": {w: m for w, m in zip(paper.FIG4_OMEGAS, paper.FIG4_MOTIONS) if m != "grazing"}}
#: distance scales of the objective's terms (dimensionless omega) and their weights
SCALES = {"grazing": 0.01, "hysteresis": 0.01, "saddle_node": 0.05, "bilateral_0.2": 0.02, "bilateral_0.35": 0.02}
WEIGHTS = {"grazing": 1.0, "hysteresis": 0.5, "saddle_node": 0.25, "bilateral_0.2": 0.5, "bilateral_0.35": 0.5,
           "labels": 0.25}
CAP = 30.0      # a term is capped (a missing point costs CAP)

#: the variants searched by default (eq11-as-printed is tested for linear stability first)
DEFAULT_VARIANTS = ("derived", "paper-mass-identity", "eq5-mesh14", "eq11-sign-fixed",
                    "eq11-sign-fixed+paper-mass-identity", "eq11-as-printed")
DEFAULT_UNKNOWNS = ("mass", "inertia", "per-gear", "share_2", "share_3", "bearing_damping")


# ------------------------------------------------------------------------- located points
def _settle(system: DimensionlessSystem, omega: float, state: np.ndarray, config: SolverOptions):
    return _Settler(system)(omega, state, config)


def _onset(system, j: int, hit: Callable, lo: float, hi: float, step: float, tolerance: float,
           config: SolverOptions, state=None, down: bool = False):
    """First omega (going up from lo, or down from hi) where hit(result, j) holds, by
    continuation then bisection; (omega, state there, state before) or (nan, ...)."""
    sign = -1.0 if down else 1.0
    start = hi if down else lo
    end = lo if down else hi
    if state is None:
        state = initial_state(system.with_params(omega=start), "reduced")
    settle = _Settler(system)          # compiled once: omega is only row 0 of the column
    res = settle(start, state, config)
    if res.failed:
        return math.nan, None, None
    if hit(res, j):
        return float(start), res.final_state, state
    before, state_before = start, res.final_state
    while sign * (end - before) > 1e-12:
        after = before + sign * min(step, abs(end - before))
        res = settle(after, state_before, config)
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
        res = settle(mid, state_before, config)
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


#: continuation of the located points: the settings of the report's ``tiny`` branch
#: (report.study.BRANCH_STEPS), events located to EVENT_TOLERANCE in omega
BRANCH = dict(step=0.04, max_step=0.2)
EVENT_TOLERANCE = 1e-6
#: the Fig. 3 window the report continues the period-1 branch over: [g - 0.04, g + 0.16]
WINDOW = (0.04, 0.16)
#: the saddle-nodes (the costly continuation over the Fig. 3 window) count fully for candidates
#: whose located grazing is within GATE of the target grazing; their weight then falls smoothly
#: (smoothstep) to 0 at GATE + BLEND, beyond which they are not located (fold_weight)
GATE = 0.05
BLEND = 0.05


def fold_weight(distance: float, gate: float = GATE, blend: float = BLEND) -> float:
    """Weight of the located saddle-node terms for a grazing `distance` from the target.

    1 up to `gate`, 0 from ``gate + blend`` on, and the smoothstep
    ``1 - (3 t^2 - 2 t^3)``, ``t = (distance - gate) / blend``, in between: continuous with
    its first derivative, so the objective's blend of located and unlocated terms
    (:func:`objective`) has no jump where the saddle-nodes start to be located.

    Parameters
    ----------
    distance : float
        ``|grazing - target grazing|`` (NaN: no grazing, weight 0).
    gate, blend : float
        Where the weight starts to fall, and over how much it falls to 0
        (``gate = math.inf``: always 1; ``blend = 0``: the hard gate).

    Returns
    -------
    float
        In [0, 1].

    Examples
    --------
    >>> [round(fold_weight(d), 12) for d in (0.03, 0.075, 0.1)], fold_weight(float("nan"))
    ([1.0, 0.5, 0.0], 0.0)
    """
    if not math.isfinite(distance):
        return 0.0
    if distance <= gate:
        return 1.0
    if blend <= 0 or distance >= gate + blend:
        return 0.0
    t = (distance - gate) / blend
    return float(1.0 - t * t * (3.0 - 2.0 * t))


def _located_grazing(system, surface: str, before: float, after: float, state_before):
    """The grazing of `surface` located on the period-1 branch continued from the last
    non-impacting settled orbit (`before`) through the bracket; NaN if none."""
    from geardyn.analysis.branches import continuation
    from geardyn.analysis.orbits import ShootingError

    try:
        b = continuation(system, "omega", before, after + 0.5 * (after - before) + 1e-3, period=1,
                         guess=state_before, events=("grazing",), event_tolerance=EVENT_TOLERANCE, **BRANCH)
    except (ShootingError, GeardynInputError):
        return math.nan
    hits = [float(v) for k, v, s in zip(b["event_kind"].values, b["event_value"].values, b["event_surface"].values)
            if str(k) == "grazing" and str(s) == surface]
    mid = 0.5 * (before + after)
    return min(hits, key=lambda w: abs(w - mid)) if hits else math.nan


def located_folds(system: DimensionlessSystem, start: float, stop: float, guess=None) -> list[float]:
    """The saddle-nodes located on the period-1 branch continued from `start` past `stop`.

    geardyn's continuation (:func:`geardyn.analysis.branches.continuation`, arclength
    steps of the ``tiny`` report, :data:`BRANCH`) follows the branch through its folds
    until omega passes `stop`, with only the saddle-nodes located (to
    :data:`EVENT_TOLERANCE`).

    Parameters
    ----------
    system : DimensionlessSystem
    start, stop : float
        Omega of the first orbit and where the branch ends.
    guess : array, optional
        Reduced state near the orbit at `start` (None: settled from the static state).

    Returns
    -------
    list of float
        The saddle-nodes' omegas in branch order (empty if none, or no orbit is found).

    Examples
    --------
    The single pair's S-shaped branch folds twice:

    >>> import geardyn
    >>> [round(w, 4) for w in located_folds(geardyn.load("single-pair"), 0.58, 0.8)]
    [0.7557, 0.6177]
    """
    from geardyn.analysis.branches import continuation
    from geardyn.analysis.orbits import ShootingError

    try:
        b = continuation(system, "omega", start, stop, period=1, guess=guess, events=("SN",),
                         event_tolerance=EVENT_TOLERANCE, **BRANCH)
    except (ShootingError, GeardynInputError):
        return []
    return [float(v) for k, v in zip(b["event_kind"].values, b["event_value"].values) if str(k) == "SN"]


def located_points(system: DimensionlessSystem, level: str = "cheap", pair: str = "12", tolerance: float = 5e-4,
                   config: SolverOptions = CONFIG, folds: bool = True, target: float | None = None,
                   gate: float = GATE, blend: float = BLEND) -> dict:
    """The located points of the objective for one system.

    The first grazing is bracketed by continuation of settled runs (steps of 0.02, then
    bisection to `tolerance`), then located on the period-1 branch by geardyn's
    continuation (:func:`geardyn.analysis.branches.continuation`, grazing event to
    :data:`EVENT_TOLERANCE`; about 0.7 s), for every candidate. At level ``cheap`` and
    above the saddle-nodes of the period-1 branch over the report's Fig. 3 window are
    located too (:func:`located_folds`, from the last non-impacting orbit below the
    grazing, through the folds, until omega passes the end of the report's window,
    grazing + 0.16; 3 to 10 s), but only where they count: their weight in the objective,
    ``fold_weight`` (:func:`fold_weight` of the located grazing's distance to `target`), is
    1 within `gate`, falls smoothly to 0 at ``gate + blend``, and beyond that they are not
    located (the continuation, the costly part, is kept to the candidates where it
    matters, and the objective stays continuous across that edge).

    Parameters
    ----------
    system : DimensionlessSystem
    level : {"grazing", "cheap", "windows", "labels"}
        ``grazing``: the first grazing only; ``cheap``: and the return point and the
        saddle-nodes; ``windows``: and the bilateral onsets at b = 0.2, 0.35;
        ``labels``: and the motion labels at the Fig. 4 omegas.
    pair : str
        The mesh (the paper's 12).
    tolerance : float
        Bisection tolerance in omega of the brackets (the located points are exact to
        :data:`EVENT_TOLERANCE`).
    config : SolverOptions
        Settling of each point.
    folds : bool
        Locate the saddle-nodes (level ``cheap`` and above).
    target : float, optional
        The grazing the gate is measured from (the paper's 0.7164 by default).
    gate, blend : float
        The saddle-nodes' weight (``fold_weight``) is 1 for ``|grazing - target| <= gate``
        and falls to 0 at ``gate + blend`` (:func:`fold_weight`; ``gate = math.inf``: always
        located, weight 1).

    Returns
    -------
    dict
        ``grazing`` (located, else bisected; NaN where not found), ``grazing_located``,
        ``grazing_bracket`` (the bisected one), ``fold_weight``, ``return`` (the settled
        impacting branch's return to non-impacting motion), ``saddle_nodes`` (list, in
        branch order; absent when not located, i.e. where ``fold_weight`` is 0),
        ``bilateral_0.2``, ``bilateral_0.35``, ``labels`` ({omega: label}), as far as the
        level asks.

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
    g, state_hit, state_before = _onset(system, j, _impacting, 0.1, 2.0, 0.02, tolerance, config)
    out["grazing"], out["grazing_located"], out["grazing_bracket"] = g, False, g
    target = paper.GRAZING_OMEGA if target is None else float(target)
    start = g - 0.5 * tolerance - 1e-3        # just below the bracket's non-impacting end
    if math.isfinite(g) and state_before is not None:
        located = _located_grazing(system, f"{pair} drive", start, g + 0.5 * tolerance, state_before)
        if math.isfinite(located) and abs(located - g) <= tolerance + 2e-3:
            out["grazing"], out["grazing_located"] = located, True
    weight = fold_weight(abs(out["grazing"] - target), gate, blend)
    out["fold_weight"] = weight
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
    if folds and weight > 0:
        # from the non-impacting orbit below the grazing, through the folds, to the end of
        # the report's Fig. 3 window (grazing + 0.16)
        out["saddle_nodes"] = located_folds(system, start, out["grazing"] + WINDOW[1], state_before)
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


def hysteresis_zone(points: dict) -> tuple[float, float] | None:
    """The coexistence zone of the located points: between the first two located
    saddle-nodes (as the report's claim reads it, ``claims.fold_interval``), else between
    the grazing and the return point of the settled impacting branch; None if neither.

    Examples
    --------
    >>> hysteresis_zone({"grazing": 0.7, "return": 0.69, "saddle_nodes": [0.72, 0.71, 0.9]})
    (0.71, 0.72)
    >>> hysteresis_zone({"grazing": 0.7, "return": 0.69})
    (0.69, 0.7)
    """
    folds = [w for w in points.get("saddle_nodes") or [] if math.isfinite(w)]
    if len(folds) >= 2:
        return (min(folds[:2]), max(folds[:2]))
    g, r = points.get("grazing", math.nan), points.get("return", math.nan)
    if math.isfinite(g) and math.isfinite(r):
        return (min(g, r), max(g, r))
    return None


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
        The weighted sum, and each term. The saddle-node and hysteresis terms are
        ``w * (term with the located saddle-nodes) + (1 - w) * (term without them)`` with
        ``w = points["fold_weight"]`` (:func:`fold_weight`; without that key, 1 if
        saddle-nodes are given, else 0): a missing saddle-node costs :data:`CAP`, the zone
        without them is the grazing to the return point.

    Examples
    --------
    >>> round(objective({"grazing": 0.7264})[1]["grazing"], 12)
    1.0
    """
    targets = PAPER_TARGETS if targets is None else targets
    terms = {}
    for key in ("grazing", "bilateral_0.2", "bilateral_0.35"):
        if key in points and key in targets:
            v = points[key]
            terms[key] = CAP if not math.isfinite(v) else min(CAP, abs(v - targets[key]) / SCALES[key])
    folds = [w for w in points.get("saddle_nodes") or [] if math.isfinite(w)]
    # the located saddle-nodes' terms are blended with the terms without them (a missing
    # saddle-node, the zone from the grazing and the return point) by their weight: no jump
    # where the saddle-nodes start to be located (fold_weight)
    weight = float(points.get("fold_weight", 1.0 if "saddle_nodes" in points else 0.0))
    if "return" in points and "saddle_node" in targets:     # level cheap and above
        near = (min(CAP, min(abs(w - targets["saddle_node"]) for w in folds) / SCALES["saddle_node"])
                if folds else CAP)
        terms["saddle_node"] = weight * near + (1.0 - weight) * CAP
    if "return" in points and "hysteresis" in targets:
        lo, hi = targets["hysteresis"]

        def miss(zone):
            if zone is None:
                return CAP
            a, b = zone
            return min(CAP, (max(0.0, a - hi) + max(0.0, lo - b)) / SCALES["hysteresis"])

        without = miss(hysteresis_zone({k: v for k, v in points.items() if k != "saddle_nodes"}))
        terms["hysteresis"] = weight * miss(hysteresis_zone(points)) + (1.0 - weight) * without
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
        if not st["unstable"]:
            keep.append(label)
        else:
            skipped[label] = (f"meshing state linearly unstable (largest real part {st['max_real']:+.3g}): its runs "
                              "diverge")
    if not keep:
        raise GeardynInputError("variants", list(variants), "none has a linearly stable meshing state")
    return keep, skipped


#: shorthands of the unknowns: every gear's own factors
PER_GEAR = ("mass_*", "inertia_*")


def expand_unknowns(system: DimensionlessSystem, names) -> tuple[str, ...]:
    """Names of the box to search, with the shorthands expanded.

    ``per-gear`` stands for every gear's own factors (``mass_<g>`` and ``inertia_<g>``
    of each gear, on top of the common ``mass`` and ``inertia``); ``mass_*`` and
    ``inertia_*`` for those of one kind.

    Parameters
    ----------
    system : DimensionlessSystem
    names : sequence of str
        Names of :func:`geardyn.model.variants.unknowns_of` or shorthands.

    Returns
    -------
    tuple of str
        Each name once, in the order given.

    Raises
    ------
    GeardynInputError
        For a name that is neither an unknown nor a shorthand.

    Examples
    --------
    >>> import geardyn
    >>> expand_unknowns(geardyn.load("locomotive"), ["mass", "inertia_*"])
    ('mass', 'inertia_1', 'inertia_2', 'inertia_3', 'inertia_4')
    """
    box = unknowns_of(system)
    gears = [g.name for g in system.train.gears]
    out: list[str] = []
    for name in names:
        if name == "per-gear":
            got = [f"{kind}_{g}" for kind in ("mass", "inertia") for g in gears]
        elif name in PER_GEAR:
            got = [f"{name[:-2]}_{g}" for g in gears]
        elif name in box:
            got = [name]
        else:
            raise GeardynInputError("unknowns", name, f"no such unknown; valid: {', '.join(box)}, per-gear, "
                                    + ", ".join(PER_GEAR))
        out += [g for g in got if g not in out]
    return tuple(out)


def identify(base: DimensionlessSystem, budget: int = 40, seed: int = 0, journal: str | Path | None = None,
             variants=DEFAULT_VARIANTS, unknowns=DEFAULT_UNKNOWNS, level: str = "cheap", targets: dict | None = None,
             tolerance: float = 5e-4, progress: Callable[[int], None] = lambda n=1: None,
             study_name: str = "geardyn-identify", gate: float = GATE, blend: float = BLEND,
             bounds: dict | None = None, multivariate: bool = False, start=(), polish: int = 0) -> Identification:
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
        Names of :func:`geardyn.model.variants.unknowns_of` to search in their box, or
        shorthands (:func:`expand_unknowns`: ``per-gear`` for every gear's own mass and
        inertia factors).
    level : str
        What the objective includes (:func:`located_points`).
    targets : dict, optional
        The points to match (the paper's by default).
    tolerance : float
        Bisection tolerance of the brackets (:func:`located_points`).
    progress : callable
        Called with 1 after every trial.
    study_name : str
        Name of the study in the journal.
    bounds : dict, optional
        ``{name: (low, high)}``: a narrower box for some of the searched unknowns (inside
        the declared one).
    start : sequence of Candidate
        Candidates evaluated first when the journal holds no trial yet (e.g. a preset's
        set, so that the search starts from it; they count in `budget`). Their values
        must lie in the box, their variant among the searched ones.
    polish : int
        After the sampler's trials, this many more: a Nelder-Mead search
        (``scipy.optimize.minimize``) over the numeric unknowns from the best trial so far
        (its variant and discrete choices kept; log-scaled factors in their logarithm,
        every coordinate clipped to the box, first simplex 5 % of the box wide). Each of
        its evaluations is a trial of the journal like the others (resumable; a resumed
        search polishes from the best stored trial). TPE finds the valley, Nelder-Mead its
        floor: it is what recovers two planted factors in a few dozen trials.
    multivariate : bool
        Optuna's multivariate TPE (a joint density of the parameters: better where the
        unknowns act together on the same points, as mass and inertia factors do).
    gate, blend : float
        The saddle-nodes' weight in the objective is 1 for candidates whose located grazing
        lies within `gate` of the target grazing and falls smoothly to 0 at
        ``gate + blend`` (:func:`fold_weight`, :func:`located_points`).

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
    if isinstance(polish, bool) or not isinstance(polish, (int, np.integer)) or polish < 0:
        raise GeardynInputError("polish", polish, "must be a non-negative whole number of trials")
    if level not in LEVELS:
        raise GeardynInputError("level", level, f"must be one of {', '.join(LEVELS)}")
    box = unknowns_of(base)
    unknowns = expand_unknowns(base, unknowns)
    for name, lim in (bounds or {}).items():
        u = box.get(name)
        if name not in unknowns or u is None or u.choices:
            raise GeardynInputError("bounds", name, "must name a searched unknown with a numeric box")
        try:
            low, high = (float(v) for v in lim)
        except (TypeError, ValueError):
            raise GeardynInputError(f"bounds[{name!r}]", lim, "must be a pair (low, high)") from None
        if not (u.low <= low < high <= u.high):
            raise GeardynInputError(f"bounds[{name!r}]", lim, f"must satisfy {u.low:g} <= low < high <= {u.high:g}")
        box[name] = dataclasses.replace(u, low=low, high=high)
    keep, skipped = searchable_variants(base, variants)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = None
    if journal is not None:
        Path(journal).parent.mkdir(parents=True, exist_ok=True)
        storage = JournalStorage(JournalFileBackend(str(journal)))
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(3, budget // 3)),
                                         multivariate=multivariate)
    study = optuna.create_study(study_name=study_name, storage=storage, sampler=sampler, direction="minimize",
                                load_if_exists=True)
    if start and not study.trials:
        for cand in start:
            label = variant_label(parse_variant(cand.variant))
            if label not in keep:
                raise GeardynInputError("start", cand.variant, f"must be a searched variant ({', '.join(keep)})")
            params = {k: v for k, v in cand.values.items() if k in unknowns}
            for k, v in params.items():
                u = box[k]
                if (v not in u.choices) if u.choices else not (u.low <= v <= u.high):
                    raise GeardynInputError(f"start[{k!r}]", v, "must lie in the searched box")
            study.enqueue_trial({**params, **({"variant": label} if len(keep) > 1 else {})})
    cache: dict = {}
    wanted = PAPER_TARGETS if targets is None else targets
    goal = wanted.get("grazing", paper.GRAZING_OMEGA)
    folds = "saddle_node" in wanted or "hysteresis" in wanted    # else no term reads the saddle-nodes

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
            points = located_points(system, level, tolerance=tolerance, target=goal, gate=gate, blend=blend,
                                    folds=folds)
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
    if polish:
        _polish(study, run, callback, box, unknowns, keep, int(polish))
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


def _polish(study, run, callback, box: dict, unknowns, keep, evaluations: int) -> None:
    """Nelder-Mead from the best complete trial over the numeric unknowns, every evaluation an
    enqueued trial of `study` (so journaled)."""
    import optuna
    from scipy.optimize import minimize

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise GeardynInputError("polish", evaluations, "needs a completed trial to start from (give a budget > 0)")
    best = min(done, key=lambda t: t.value)
    numeric = [n for n in unknowns if not box[n].choices and n in best.params]
    if not numeric:
        return
    fixed = {k: v for k, v in best.params.items() if k not in numeric}
    if len(keep) > 1:
        fixed.setdefault("variant", keep[0])

    def to_x(name, v):
        return math.log(v) if box[name].log else float(v)

    def from_x(name, x):
        u = box[name]
        lo, hi = to_x(name, u.low), to_x(name, u.high)
        x = min(max(float(x), lo), hi)
        return math.exp(x) if u.log else x

    x0 = np.array([to_x(n, best.params[n]) for n in numeric])
    width = np.array([to_x(n, box[n].high) - to_x(n, box[n].low) for n in numeric])
    simplex = np.vstack([x0] + [x0 + 0.05 * width[i] * np.eye(len(x0))[i] for i in range(len(x0))])
    left = [evaluations]

    def f(x):
        if left[0] <= 0 or np.array_equal(x, x0):     # scipy may ask once more than maxfev; x0 is known
            return float(best.value)
        left[0] -= 1
        study.enqueue_trial({**fixed, **{n: from_x(n, xi) for n, xi in zip(numeric, x)}})
        study.optimize(run, n_trials=1, callbacks=[callback])
        value = study.trials[-1].value
        return float(value) if value is not None else CAP * 10

    minimize(f, x0, method="Nelder-Mead", options={"maxfev": evaluations, "initial_simplex": simplex,
                                                    "xatol": 1e-5, "fatol": 1e-6})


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
