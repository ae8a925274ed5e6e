"""`geardyn reproduce` reads the grazing, the hysteresis zone and the period-doubling cascade
from located points (geardyn.continuation events), draws the whole branch in Fig. 3 and the
boundary curves (bifurcation_curve) on the maps. Here on the single pair, where the truth is
known: its S-shaped branch folds at SN 0.617728 and 0.755706 with the grazing at 0.741133
(tests/test_branches.py checks these against a fine brute-force sweep), and the cascade of
the issue's example doubles at 1.806756 and 1.678692."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import xarray as xr

import geardyn
from geardyn.report import claims as C
from geardyn.report.study import RESOLUTIONS, Study

OPTS = geardyn.SolverOptions(transient_max=64, max_period=8, record_min=8, samples=8)


def _claim(key):
    return next(c for c in C.CLAIMS if c.key == key)


@pytest.fixture(scope="module")
def study(single_pair):
    st = Study(single_pair, RESOLUTIONS["tiny"])
    omegas = np.round(np.linspace(0.58, 0.8, 23), 6)
    st.fig3 = geardyn.bifurcation(single_pair, "omega", omegas, "both", options=OPTS)
    st.fig2 = geardyn.bifurcation(single_pair, "omega", np.linspace(0.5, 3.1, 14), "up", options=OPTS)
    st.branch = geardyn.continuation(single_pair, "omega", 0.58, 0.8, step=0.02)
    st.grazing_sweep = 0.74
    st.grazing = st.located("grazing", "12 drive")[0]
    return st


def test_hysteresis_zone_is_the_located_fold_pair(study):
    folds = study.located("SN")
    assert [round(v, 6) for v in folds] == [0.755706, 0.617728]
    pairs = C.fold_pairs(study)
    assert len(pairs) == 1
    fp = pairs[0]
    # the branch comes up non-impacting, grazes at 0.741133, turns back at the first SN
    assert (round(fp.first, 6), round(fp.second, 6), round(fp.grazing, 6)) == (0.755706, 0.617728, 0.741133)
    assert fp.before == ("1-0-0", "1-1-0") and fp.after == ("1-1-0",)
    m = _claim("hysteresis").measure(study, _claim("hysteresis"))
    # judged: the SN where the branch turns back; compared: where 1-0-0 and 1-1-0 coexist, the
    # zone between the folds cut at the grazing (above it the lower branch impacts too)
    assert m.value == pytest.approx(folds[0], abs=1e-12)
    assert m.intervals == [(min(folds), study.located("grazing", "12 drive")[0])]
    assert "0.617728" in m.text and "0.755706" in m.text and "bounds the grazing hysteresis" in m.text
    assert m.conditions["fold pair of the grazing hysteresis found"]
    # the sweep's own coexistence lies inside the located zone (the folds bound it)
    bd = study.fig3
    rows = [(a, b) for a, b, p in zip(bd["coexistence_start"].values, bd["coexistence_end"].values,
                                      bd["coexistence_pair"].values) if str(p) == "12"]
    assert rows and all(min(folds) - 0.01 <= a and b <= max(folds) + 0.01 for a, b in rows)


def test_hysteresis_verdict_follows_the_located_saddle_node(study):
    claim = _claim("hysteresis")
    first = study.located("SN")[0]
    # the paper's SN 0.8448 against the located 0.755706: shifted by their difference
    assert claim.evaluate(study).verdict == C.shifted(first - 0.8448)
    assert claim.with_judge(paper=round(first, 3)).evaluate(study).verdict == "reproduced"
    # a coexistence away from the paper's simulated interval: at best partly
    away = C.Claim("hysteresis", "", "", {**claim.paper, "interval": (0.76, 0.78)}, claim.measure,
                   replace(claim.judge, paper=round(first, 3)))
    assert away.evaluate(study).verdict == "partly reproduced"
    # a fold pair on one branch of motion (12 impacting on both sides, as the locomotive's
    # [0.5749, 0.5767]) is named but is no hysteresis of the grazing: not reproduced
    one = Study(study.system, study.resolution, fig3=study.fig3, fig2=study.fig2, branch=study.branch.copy())
    one.branch["motion"] = xr.full_like(one.branch["motion"], "1-1-0", dtype=object)
    m = claim.measure(one, claim)
    assert "lies on one branch of motion" in m.text and claim.judge(m) == "not reproduced"
    # without a branch the claim falls back on the sweeps' coexistence
    bare = Study(study.system, study.resolution, fig3=study.fig3, fig2=study.fig2)
    assert "saddle-node pair" not in claim.measure(bare, claim).text


def test_grazing_claim_reads_the_located_grazing(study):
    study.grazing_jump = {"below": "1-0-0", "above": "1-1-0", "x_below": 1.0, "x_above": 1.2, "kv_below": 1.0,
                          "kv_above": 1.5, "above_period": 1, "above_impacts": 1}
    m = _claim("grazing").measure(study, _claim("grazing"))
    assert m.value == pytest.approx(0.74113341, abs=1e-8)
    assert "located on the period-1 branch" in m.text and "0.741133" in m.text


def test_cascade_claim_reads_the_located_period_doublings(single_pair):
    from geardyn.report.study import _cascade

    system = single_pair.with_params(xi_n2=0.05, eps_n2=0.2, e_m2=0.15, b=1)
    st = Study(system, RESOLUTIONS["tiny"])
    st.fig2 = geardyn.bifurcation(system, "omega", np.linspace(1.6, 1.9, 7), "up", options=OPTS)
    st.cascade, st.cascade_branches = _cascade(system, 1.9, st.resolution)
    pd = st.cascade["pd_value"].values
    assert pd.round(6).tolist() == [1.806756, 1.678692]
    claim = C.Claim("cascade", "", "", {"omega": 1.9, "motion": "1-1-0"}, C.measure_cascade,
                    C.MotionJudge(at=1.9, window=None, required=("period halving",)))
    m = claim.measure(st, claim)
    assert m.conditions["period halving"] and "1.806756" in m.text and "1.678692" in m.text


def test_the_figures_carry_the_branch_and_the_curves(single_pair, tmp_path):
    from geardyn.plots.branches import branch_diagram, motion_map_with_curves

    pair = single_pair.with_params(eps_n2=0.0)
    branch = geardyn.continuation(pair, "omega", 0.6, 0.72, events=("grazing",))
    sweep = geardyn.bifurcation(pair, "omega", np.linspace(0.6, 0.72, 7), "both", options=OPTS)
    fig = branch_diagram(branch, pair="12", sweep=sweep)
    assert fig.axes[0].get_lines()
    curve = geardyn.bifurcation_curve(pair, branch, 0, ("omega", "b"), [0.8, 1.0])
    assert curve.sizes["point"] >= 2 and curve["b"].values.min() == pytest.approx(0.8)
    pm = geardyn.parameter_map(pair, options=OPTS, omega=[0.66, 0.7, 0.74], b=[0.8, 1.0])
    fig = motion_map_with_curves(pm, [curve], pair="12")
    drawn = [line for line in fig.axes[0].get_lines() if np.allclose(line.get_xdata(), curve["omega"].values)]
    assert len(drawn) == 2
