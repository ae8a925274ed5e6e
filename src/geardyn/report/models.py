"""Which model explains the paper best: the claims, variant by variant.

For each model variant (and the identified set) the study is rerun at a chosen
resolution and every claim judged; the table gives the counts (reproduced, shifted,
partly, not), the first grazing of mesh 12 and the saddle-node nearest the paper's
0.8448, both the points that study located on its period-1 branch (the ones its claims
read, at no extra cost). A variant whose meshing state is linearly unstable is not run:
its row says so, with the computed eigenvalue. The paragraph (which names the resolution
it holds at) and the list of what would have to change are computed from that table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.variants import VARIANTS, linear_stability, variant_label
from geardyn.report import paper
from geardyn.report.claims import CLAIMS, REPRODUCED, PARTLY, NOT, evaluate_all

#: the models of the table, in order (the identified set is added when given)
TABLE_VARIANTS = ("derived", "paper-mass-identity", "eq5-mesh14", "eq11-sign-fixed", "eq11-as-printed")


@dataclass
class ModelRow:
    """One model of the table."""

    name: str
    description: str
    system: DimensionlessSystem | None
    max_real: float = math.nan
    stable: bool = True
    claims: list = field(default_factory=list)
    grazing: float = math.nan
    saddle_node: float = math.nan          # the located saddle-node nearest the paper's
    saddle_nodes: list = field(default_factory=list)   # every located one, in branch order
    tolerance: float = 0.0                 # linear_stability's: a smaller real part is round-off

    def counts(self) -> dict:
        out = {"reproduced": 0, "shifted": 0, "partly": 0, "not": 0}
        for r in self.claims:
            v = r["verdict"]
            key = ("reproduced" if v == REPRODUCED else "shifted" if v.startswith("reproduced with")
                   else "partly" if v == PARTLY else "not")
            out[key] += 1
        if not self.claims:
            out["not"] = len(CLAIMS)
        return out

    def as_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "max_real": self.max_real, "stable": self.stable,
                "tolerance": self.tolerance,
                "grazing": self.grazing, "saddle_node": self.saddle_node, "saddle_nodes": self.saddle_nodes,
                "counts": self.counts(),
                "claims": self.claims}


def _score(row: ModelRow) -> tuple:
    c = row.counts()
    g = abs(row.grazing - paper.GRAZING_OMEGA) if math.isfinite(row.grazing) else math.inf
    return (c["reproduced"], c["reproduced"] + c["shifted"] + c["partly"], -g)


def table_rows(system: DimensionlessSystem, variants=TABLE_VARIANTS, extra: dict | None = None) -> list[ModelRow]:
    """The rows of the table of models, each with its linear stability; no study run yet.

    Parameters
    ----------
    system : DimensionlessSystem
        The base system (its own variant is replaced by each of `variants`).
    variants : sequence of str
        Variant names (``"derived"`` for none).
    extra : dict, optional
        More models by name: ``{name: (description, DimensionlessSystem)}`` (the identified set).

    Returns
    -------
    list of ModelRow
        In table order: the variants, then `extra`. A row whose meshing state is linearly
        unstable has ``stable`` False and gets no study.

    Examples
    --------
    >>> import geardyn
    >>> rows = table_rows(geardyn.load("locomotive"), variants=("derived", "eq11-as-printed"))
    >>> [(r.name, r.stable) for r in rows]
    [('derived', True), ('eq11-as-printed', False)]
    """
    models = [(variant_label(system.with_variant(v).variant), VARIANTS.get(v, "the model derived from Eqs. 1-8"),
               system.with_variant(v)) for v in variants]
    models += [(name, desc, s) for name, (desc, s) in (extra or {}).items()]
    rows = []
    for name, desc, s in models:
        st = linear_stability(s)
        rows.append(ModelRow(name, desc, s, st["max_real"], not st["unstable"], tolerance=st["tolerance"]))
    return rows


def model_study(system: DimensionlessSystem, resolution, progress: Callable[[int], None] = lambda n=1: None,
                executor=None, grazing_sweep: float | None = None) -> tuple[list, float, list]:
    """What the table keeps of one model's study: its claims and the points it located.

    The study is run with ``claims_only`` (:func:`geardyn.report.study.run_study`): the
    table shows no figure, so only what the claims' verdicts read is computed. A
    module-level function of plain arguments, so that a worker process can run it
    (:mod:`geardyn.report.worker`).

    Parameters
    ----------
    system : DimensionlessSystem
        The model.
    resolution : report.study.Resolution
        Resolution of the study.
    progress : callable
        Advanced by :func:`geardyn.report.study.steps` units in all.
    executor : optional
        Executor of the sweeps.
    grazing_sweep : float, optional
        The sweeps' bracket of the first grazing of mesh 12 when already computed.

    Returns
    -------
    tuple
        (the claims rows of :func:`geardyn.report.claims.evaluate_all`, the located first
        grazing, the saddle-nodes located on the period-1 branch).
    """
    from geardyn.report.study import run_study

    return _outcome(run_study(system, resolution, progress, executor, claims_only=True, grazing_sweep=grazing_sweep))


def needs_study(row: ModelRow, resolution, studies: dict | None = None) -> bool:
    """Whether the table must run `row`'s study (stable, and not one of the `studies` already run)."""
    study = (studies or {}).get(row.name)
    return row.stable and not (study is not None and study.resolution == resolution)


def model_table(system: DimensionlessSystem, resolution, progress: Callable[[int], None] = lambda n=1: None,
                executor=None, variants=TABLE_VARIANTS, extra: dict | None = None,
                status: Callable[[str], None] = lambda s: None, studies: dict | None = None,
                grazings: dict | None = None, rows: list[ModelRow] | None = None,
                outcomes: dict | None = None) -> list[ModelRow]:
    """Every claim under each variant of `system`, and the located points.

    Parameters
    ----------
    system : DimensionlessSystem
        The base system (its own variant is replaced by each of `variants`).
    resolution : report.study.Resolution
        Resolution of each variant's study.
    progress : callable
        Advanced as the studies progress.
    executor : optional
        Executor of the sweeps.
    variants : sequence of str
        Variant names (``"derived"`` for none).
    extra : dict, optional
        More models by name: ``{name: (description, DimensionlessSystem)}`` (the identified set).
    status : callable
        Told which model is running.
    studies : dict, optional
        Studies already run at `resolution`, by model name (the report's own study of the
        derived model when its resolution is the table's): read instead of rerun.
    grazings : dict, optional
        The sweeps' brackets of the first grazing already computed, by model name (the
        report's own study's, for the derived model): not computed again.
    rows : list of ModelRow, optional
        The rows of :func:`table_rows` (then `variants` and `extra` are not read).
    outcomes : dict, optional
        Outcomes of :func:`model_study` computed elsewhere, by model name (the studies a
        worker process ran beside the report's own, :mod:`geardyn.report.worker`): read
        instead of run; their progress was reported where they ran. The rest are run
        here, in table order.

    Each study is run with ``claims_only`` (:func:`model_study`).

    Returns
    -------
    list of ModelRow
    """
    from geardyn.report.study import steps

    rows = table_rows(system, variants, extra) if rows is None else rows
    for row in rows:
        if not row.stable:
            continue
        if not needs_study(row, resolution, studies):
            _fill(row, _outcome(studies[row.name]))
            progress(steps(resolution))
    for row in rows:
        if not needs_study(row, resolution, studies) or row.name in (outcomes or {}):
            continue
        status(f"model {row.name}")
        _fill(row, model_study(row.system, resolution, progress, executor, grazing_sweep=(grazings or {}).get(row.name)))
    for row in rows:
        if row.name in (outcomes or {}) and needs_study(row, resolution, studies):
            _fill(row, outcomes[row.name])
    return rows


def _outcome(study) -> tuple[list, float, list]:
    """What the table keeps of a study: the claims, and the points located on its period-1
    branch (what the claims read)."""
    return evaluate_all(study), float(study.grazing), study.located("SN")


def _fill(row: ModelRow, outcome: tuple[list, float, list]) -> None:
    row.claims, row.grazing, row.saddle_nodes = outcome
    row.saddle_node = nearest(row.saddle_nodes, paper.SADDLE_NODE_OMEGA)


def nearest(values, target: float) -> float:
    """The value nearest `target` (NaN for none).

    Examples
    --------
    >>> nearest([0.5767, 0.5749], 0.8448), nearest([], 0.8448)
    (0.5767, nan)
    """
    finite = [float(v) for v in values if math.isfinite(v)]
    return min(finite, key=lambda v: abs(v - target)) if finite else math.nan


def _rate(max_real: float, tolerance: float) -> str:
    """The largest real part as the report prints it: 0 within linear_stability's tolerance,
    where its digits are round-off and differ from machine to machine."""
    if abs(max_real) <= tolerance:
        return f"0 (a neutral mode, within {tolerance:.1g})"
    return f"{max_real:+.3g}"


def printed_stability(system: DimensionlessSystem) -> dict:
    """The linear check of Eq. 11's printed rows at the meshing state, and which misprint decides it.

    The printed rows (``eq11-as-printed``) are linearised about the meshing state
    (:func:`geardyn.model.variants.linear_stability`), and so are the rows with only the
    x12 damping sign corrected and with only the cross-mesh couplings corrected
    (:func:`geardyn.model.variants.eq11_compiled`), all with `system`'s coefficients.

    Parameters
    ----------
    system : DimensionlessSystem
        The system whose coefficients fill the printed rows.

    Returns
    -------
    dict
        ``printed``, ``sign_fixed``, ``couplings_fixed``: the largest real part of each;
        ``unstable`` (the printed rows), ``sign_only``, ``couplings_only`` (does that one
        correction alone leave no unstable eigenvalue), and ``text``: the report's
        sentence, computed from these.

    Examples
    --------
    >>> import geardyn
    >>> check = printed_stability(geardyn.load("locomotive"))
    >>> check["unstable"], check["sign_only"], check["couplings_only"]
    (True, True, True)
    """
    from geardyn.model.variants import eq11_compiled

    reduced = system.with_variant("derived").compile("reduced")
    base = system.with_variant("derived")
    cases = {"printed": (), "sign_fixed": ("x12-damping-sign",), "couplings_fixed": ("cross-couplings",)}
    st = {k: linear_stability(base, eq11_compiled(base, c, reduced)) for k, c in cases.items()}
    out = {k: float(v["max_real"]) for k, v in st.items()}
    # neutral eigenvalues (within linear_stability's tolerance) are not unstable
    out["unstable"] = bool(st["printed"]["unstable"])
    out["sign_only"] = not st["sign_fixed"]["unstable"]
    out["couplings_only"] = not st["couplings_fixed"]["unstable"]
    rate = {k: _rate(v["max_real"], v["tolerance"]) for k, v in st.items()}
    head = (f"Linear check of Eq. 11 as printed at the meshing state (every mesh and bearing in contact, this "
            f"system's coefficients): largest real part {rate['printed']}, ")
    if not out["unstable"]:
        text = head + ("not unstable: the reading that the printed damping sign of the x12 row makes the system "
                       "unstable is not confirmed.")
    else:
        fixes = (f"with only the x12 damping sign corrected {rate['sign_fixed']}, with only the cross-mesh "
                 f"couplings corrected {rate['couplings_fixed']}")
        if out["sign_only"] and not out["couplings_only"]:
            verdict = "the printed damping sign of the x12 row is what makes it unstable (confirmed)"
        elif out["sign_only"] and out["couplings_only"]:
            verdict = ("either correction alone removes the instability: it needs both the printed damping sign "
                       "and the printed cross couplings, so the sign alone does not make the system unstable "
                       "(confirmed only in part)")
        elif out["couplings_only"]:
            verdict = "the printed cross couplings make it unstable, not the damping sign (not confirmed)"
        else:
            verdict = "neither correction alone removes the instability"
        text = head + f"unstable; {fixes}: {verdict}."
    out["text"] = text
    return out


def best_row(rows: list[ModelRow]) -> ModelRow:
    """The model with the most claims reproduced (then most found at all, then the nearest grazing)."""
    return max((r for r in rows if r.stable), key=_score)


def _fmt(x: float) -> str:
    return f"{x:.4f}" if math.isfinite(x) else "none"


def table_md(rows: list[ModelRow]) -> list[str]:
    """The table as Markdown lines."""
    out = [f"| model | reproduced | shifted | partly | not | first grazing of 12 (paper {paper.GRAZING_OMEGA}) | "
           f"saddle-node nearest the paper's {paper.SADDLE_NODE_OMEGA} | meshing state |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r.counts()
        rate = _rate(r.max_real, r.tolerance)
        stab = f"stable (max Re {rate})" if r.stable else f"**unstable** (max Re {rate}), not run"
        if not r.stable:
            out.append(f"| {r.name} | - | - | - | - | - | - | {stab} |")
            continue
        out.append(f"| {r.name} | {c['reproduced']} | {c['shifted']} | {c['partly']} | {c['not']} | {_fmt(r.grazing)} | "
                   f"{_fmt(r.saddle_node)} | {stab} |")
    return out


def paragraph(rows: list[ModelRow], resolution: str) -> str:
    """Which model explains the paper best, in words computed from the table.

    Parameters
    ----------
    rows : list of ModelRow
        The table (:func:`model_table`).
    resolution : str
        The resolution its studies were run at: the ranking holds there (the verdicts,
        and so the best model, can differ at another).

    Returns
    -------
    str
    """
    best = best_row(rows)
    c = best.counts()
    n = len(CLAIMS)
    folds = ", ".join(_fmt(w) for w in best.saddle_nodes)
    sn = (f"the saddle-nodes located on its period-1 branch are at omega = {folds} (the paper names one at "
          f"{paper.SADDLE_NODE_OMEGA})" if best.saddle_nodes else
          f"no saddle-node is located on its period-1 branch (the paper names one at {paper.SADDLE_NODE_OMEGA})")
    text = [f"At the **{resolution}** resolution (every model's study run there), of the {len(rows)} models compared, "
            f"**{best.name}** explains the paper best: {c['reproduced']} of {n} "
            f"claims reproduced, {c['shifted']} with a shift, {c['partly']} partly, {c['not']} not; its first grazing "
            f"of mesh 12 is at omega = {_fmt(best.grazing)} (paper {paper.GRAZING_OMEGA}) and {sn}."]
    derived = next((r for r in rows if r.name == "derived"), None)
    if derived is not None and derived is not best and derived.stable:
        d = derived.counts()
        text.append(f"The derived model with the preset's values reproduces {d['reproduced']} ({d['shifted']} shifted, "
                    f"first grazing {_fmt(derived.grazing)}).")
    others = sorted((r for r in rows if r.stable and r is not best and r is not derived), key=_score, reverse=True)
    if others:
        text.append("The others: " + "; ".join(f"{r.name} {r.counts()['reproduced']} reproduced (grazing "
                                                f"{_fmt(r.grazing)})" for r in others) + ".")
    unstable = [r for r in rows if not r.stable]
    if unstable:
        text.append("Not run: " + "; ".join(f"{r.name}, whose meshing state is linearly unstable (largest real part "
                                            f"{_rate(r.max_real, r.tolerance)}), so its runs diverge and it cannot have produced the "
                                            "paper's stable low-frequency motions" for r in unstable) + ".")
    ties = [r for r in rows if r.stable and r is not best and r.counts()["reproduced"] == c["reproduced"]]
    if ties:
        text.append("Tied on reproduced claims with " + ", ".join(r.name for r in ties) +
                    "; the order then counts claims found at all and the distance of the grazing point.")
    text.append(f"This ranking holds at the {resolution} resolution: the claims are judged on that study's grids, "
                "and at another resolution the verdicts, and so the best model, can differ.")
    return " ".join(text)


def what_would_change(claim, row: dict) -> str:
    """For a claim not reproduced: what would have to change, from its judge and measured value."""
    from geardyn.report.claims import (BoundJudge, ConditionsJudge, FractionJudge, IntervalJudge, MotionJudge,
                                       ValueJudge)

    j, v = claim.judge, row.get("value")
    has = v is not None and isinstance(v, (int, float)) and math.isfinite(v)
    if isinstance(j, ValueJudge):
        return (f"the computed value {v:.4g} would have to move by {j.paper - v:+.4g} to {j.paper:g}" if has
                else "the phenomenon would have to occur at all")
    if isinstance(j, MotionJudge):
        return (f"the motion would have to occur at {j.at:g} instead of {v:.4g} (a shift of {j.at - v:+.3g})" if has
                else f"the motion would have to occur in the sweep at all (near {j.at:g})")
    if isinstance(j, IntervalJudge):
        if not j.paper:
            return "the windows found would have to vanish"
        return "the windows would have to lie at " + " and ".join(f"[{a:g}, {b:g}]" for a, b in j.paper)
    if isinstance(j, BoundJudge):
        return (f"the value {v:.3g} would have to be {'above' if j.above else 'below'} {j.bound:g}" if has
                else "the domain would have to exist in the map")
    if isinstance(j, FractionJudge):
        return (f"the fraction {100 * v:.0f} % would have to reach {100 * j.threshold:g} %" if has
                else "the region would have to be computed")
    if isinstance(j, ConditionsJudge) or j.required:
        return "the conditions in the computed text would all have to hold"
    return "see the computed text"


def not_reproduced_md(best: ModelRow) -> list[str]:
    """For every claim not reproduced under the best model: nearest computed value and what would have to change."""
    lines = []
    for claim, r in zip(CLAIMS, best.claims):
        if r["verdict"] == REPRODUCED:
            continue
        lines.append(f"- **{claim.key}** ({r['verdict']}): {r['statement']} Computed: {r['computed']}. "
                     f"To be reproduced, {what_would_change(claim, r)}.")
    return lines or ["- every claim is reproduced."]


def models_md(rows: list[ModelRow], resolution_name: str) -> list[str]:
    """The report section: table, paragraph, the claims still not reproduced."""
    best = best_row(rows)
    out = ["## Which model explains the paper best", "",
           f"Each model below is a declared variant (docs/variants.md); its study is rerun at resolution "
           f"**{resolution_name}** and every claim judged by the same rules. The meshing state's stability is the "
           "largest real part of the eigenvalues of the linearisation with every mesh and bearing in contact "
           "(computed).", ""]
    base = next((r.system for r in rows if r.system is not None), None)
    check = [printed_stability(base)["text"], ""] if base is not None else []
    out += table_md(rows) + [""] + check + [paragraph(rows, resolution_name), "",
                             f"### Claims not reproduced under {best.name} (at {resolution_name})", ""]
    out += not_reproduced_md(best) + [""]
    return out
