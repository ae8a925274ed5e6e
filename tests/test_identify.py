"""Identification (report/identify.py): it finds a planted answer, it resumes, it refuses bad input.

The planted answer: a copy of the locomotive with every rotating inertia 2.5 times the
preset's. Its own first grazing of mesh 12 (computed) is the target; the search over
the inertia factor and the discrete choice derived / paper-mass-identity must return
the derived model and a factor within 3 % of 2.5 (the grazing moves by about 0.1 per
unit of the factor there, so 3 % is 0.0075 in omega, far above the bisection tolerance).
"""

from __future__ import annotations

import math

import pytest

import geardyn
from geardyn.errors import GeardynInputError
from geardyn.model.variants import with_unknowns
from geardyn.report.identify import identify, located_points, objective


@pytest.fixture(scope="module")
def base():
    return geardyn.load("locomotive")


def test_identification_recovers_a_planted_inertia_factor(base, tmp_path):
    planted = with_unknowns(base, inertia=2.5)
    targets = located_points(planted, "grazing", tolerance=2e-4, target=0.0, gate=math.inf)
    preset = located_points(base, "grazing", tolerance=2e-4, target=0.0, gate=math.inf)
    assert targets["grazing_located"]
    assert targets["grazing"] - preset["grazing"] > 0.1        # the planted change moves the target
    journal = tmp_path / "search.journal"
    result = identify(base, budget=22, seed=5, journal=journal, variants=("derived", "paper-mass-identity"),
                      unknowns=("inertia",), level="grazing", targets=targets, tolerance=2e-4)
    assert result.best.variant == "derived"
    assert result.best.values["inertia"] == pytest.approx(2.5, rel=0.03)
    assert result.best_value < 1.0                            # within one scale (0.01) of the target grazing
    assert len(result.trials) == 22 and not result.skipped
    # resumable: the same journal continues the search (trials add up, the best is never lost)
    again = identify(base, budget=2, seed=5, journal=journal, variants=("derived", "paper-mass-identity"),
                     unknowns=("inertia",), level="grazing", targets=targets, tolerance=2e-4)
    assert len(again.trials) == 24
    assert again.best_value <= result.best_value


def test_identification_recovers_a_planted_per_gear_factor(base):
    """One gear's own inertia factor (gear 1, the input; the grazing moves by about 0.07 per
    unit of it there) is searched and recovered from the planted copy's own grazing."""
    planted = with_unknowns(base, inertia_1=2.0)
    targets = located_points(planted, "grazing", tolerance=2e-4, target=0.0, gate=math.inf)
    assert targets["grazing_located"] and targets["grazing"] - 0.431 > 0.05
    result = identify(base, budget=16, seed=5, variants=("derived",), unknowns=("inertia_1",),
                      level="grazing", targets=targets, tolerance=2e-4)
    assert set(result.best.values) == {"inertia_1"}
    assert result.best.values["inertia_1"] == pytest.approx(2.0, rel=0.03)
    assert result.best_points["grazing_located"]


def test_identification_recovers_two_planted_factors_at_once(base):
    """Two factors changed at once: every rotating inertia x 2.0 and gear 2's share of the input
    line force 0.5. The copy's own located points are the targets: its first grazing of mesh 12
    (located on the branch) and its onsets of bilateral impact at b = 0.2 and 0.35 (bisected to
    4e-4), three points the two factors move in different proportions (the inertia moves the
    onsets about as much as the grazing, the share mostly the grazing). A seeded search, 8 TPE
    trials and then 24 Nelder-Mead trials from the best (`polish`), over both factors in a
    narrowed box, recovers both within 3 %."""
    planted = with_unknowns(base, inertia=2.0, share_2=0.5)
    keys = ("grazing", "bilateral_0.2", "bilateral_0.35")
    got = located_points(planted, "windows", tolerance=1e-4, target=0.0, gate=math.inf, folds=False)
    preset = located_points(base, "windows", tolerance=1e-4, target=0.0, gate=math.inf, folds=False)
    targets = {k: got[k] for k in keys}
    assert got["grazing_located"] and all(targets[k] - preset[k] > 0.1 for k in keys)   # both moved far
    result = identify(base, budget=8, seed=3, variants=("derived",), unknowns=("inertia", "share_2"),
                      level="windows", targets=targets, tolerance=1e-4, polish=24,
                      bounds={"inertia": (1.0, 4.0), "share_2": (0.2, 0.8)})
    assert 8 < len(result.trials) <= 32                 # x0 of the simplex is the best trial: not rerun
    assert result.best.values["inertia"] == pytest.approx(2.0, rel=0.03)
    assert result.best.values["share_2"] == pytest.approx(0.5, rel=0.03)
    assert set(result.best_terms) == set(keys) and result.best_value < 0.5


def test_search_options_refuse_bad_input(base):
    from geardyn.report.identify import Candidate

    with pytest.raises(GeardynInputError, match=r"bounds\['inertia'\]"):
        identify(base, budget=1, unknowns=("inertia",), level="grazing", bounds={"inertia": (0.1, 2.0)})
    with pytest.raises(GeardynInputError, match="bounds = 'mass'"):
        identify(base, budget=1, unknowns=("inertia",), level="grazing", bounds={"mass": (1.0, 2.0)})
    with pytest.raises(GeardynInputError, match="polish"):
        identify(base, budget=1, level="grazing", polish=-2)
    with pytest.raises(GeardynInputError, match="start"):
        identify(base, budget=1, variants=("derived",), unknowns=("inertia",), level="grazing",
                 start=[Candidate("paper-mass-identity", {"inertia": 2.0})])
    # a start candidate is the first trial
    first = identify(base, budget=1, variants=("derived",), unknowns=("inertia",), level="grazing",
                     start=[Candidate("derived", {"inertia": 1.7})])
    assert [t["values"] for t in first.trials] == [{"inertia": 1.7}]


def test_per_gear_shorthands_expand_to_every_gear(base):
    from geardyn.report.identify import DEFAULT_UNKNOWNS, expand_unknowns

    assert expand_unknowns(base, ["per-gear"]) == tuple(f"{k}_{g}" for k in ("mass", "inertia") for g in "1234")
    assert expand_unknowns(base, ["mass", "mass_*", "mass_2"]) == ("mass", "mass_1", "mass_2", "mass_3", "mass_4")
    default = expand_unknowns(base, DEFAULT_UNKNOWNS)       # the default search holds every gear's factors
    assert {"inertia_1", "inertia_4", "mass_1", "mass_4", "mass", "inertia", "share_2"} <= set(default)
    with pytest.raises(GeardynInputError, match="unknowns = 'stiffness_\\*'"):
        expand_unknowns(base, ["stiffness_*"])


def test_located_points_come_from_the_continuation(base):
    """The grazing is the continuation's grazing event on the period-1 branch: it lies inside
    the settled bracket, closer than the bracket's tolerance, and the saddle-nodes are the
    branch's SN events (the branch's determinant test changes sign across each)."""
    from geardyn.analysis.branches import continuation

    coarse = located_points(base, "grazing", tolerance=8e-3, target=0.0, gate=math.inf)
    fine = located_points(base, "grazing", tolerance=2e-4, target=0.0, gate=math.inf)
    assert coarse["grazing_located"] and fine["grazing_located"]
    assert coarse["grazing"] == pytest.approx(fine["grazing"], abs=1e-6)    # both the located event
    far = located_points(base, "cheap", tolerance=2e-4)     # 0.29 from the paper: grazing located, no folds
    assert far["grazing_located"] and far["grazing"] == pytest.approx(fine["grazing"], abs=1e-6)
    assert far["fold_weight"] == 0.0 and "saddle_nodes" not in far
    assert abs(far["grazing_bracket"] - far["grazing"]) <= 1e-4 + 2e-3
    branch = continuation(base, "omega", fine["grazing"] - 0.01, fine["grazing"] + 0.01, events=("grazing",),
                          event_tolerance=1e-9, step=0.04, max_step=0.2)
    hits = [float(v) for k, v, s in zip(branch["event_kind"].values, branch["event_value"].values,
                                        branch["event_surface"].values) if s == "12 drive"]
    assert hits and fine["grazing"] == pytest.approx(hits[0], abs=2e-6)


def test_objective_terms():
    targets = {"grazing": 0.7164, "saddle_node": 0.8448, "hysteresis": (0.712, 0.72)}
    value, terms = objective({"grazing": 0.7064, "return": 0.70}, targets)
    assert terms["grazing"] == pytest.approx(1.0)
    assert terms["saddle_node"] == 30.0                                       # no saddle-node located: missing
    assert terms["hysteresis"] == pytest.approx((0.712 - 0.7064) / 0.01)    # coexistence [0.70, 0.7064] misses it
    assert value == pytest.approx(1.0 + 0.25 * 30 + 0.5 * 0.56)
    # located saddle-nodes: the nearest to the paper's counts, the zone is between the first two
    value, terms = objective({"grazing": 0.7064, "return": 0.70, "saddle_nodes": [0.74, 0.71, 0.83]}, targets)
    assert terms["saddle_node"] == pytest.approx((0.8448 - 0.83) / 0.05)
    assert terms["hysteresis"] == 0.0                                          # [0.71, 0.74] overlaps [0.712, 0.72]
    missing, t = objective({"grazing": float("nan")})
    assert t["grazing"] == 30.0


def test_label_term_reads_the_labels_as_motions():
    """Same label 0, same period 0.5, a motion without a period against chaos 0, else 1."""
    want = {0.5: "2-2-0", 0.6: "chaos", 0.7: "1-1-0", 0.8: "3-1-0"}
    got = {0.5: "2-1-1", 0.6: "long-period", 0.7: "1-1-0", 0.8: "failed"}
    _, terms = objective({"labels": got}, {"labels": want})
    assert terms["labels"] == pytest.approx(0.5 + 0.0 + 0.0 + 1.0)
    _, terms = objective({"labels": {0.5: "4-4-0", 0.6: "2-2-0", 0.7: "diverged", 0.8: "3-1-0"}}, {"labels": want})
    assert terms["labels"] == pytest.approx(1.0 + 1.0 + 1.0 + 0.0)


def test_unstable_variants_are_skipped_with_the_reason(base):
    from geardyn.report.identify import searchable_variants

    keep, skipped = searchable_variants(base, ("derived", "eq11-as-printed"))
    assert keep == ["derived"]
    assert "linearly unstable" in skipped["eq11-as-printed"]


def test_bad_input(base):
    with pytest.raises(GeardynInputError, match="budget"):
        identify(base, budget=-1)
    with pytest.raises(GeardynInputError, match="unknowns"):
        identify(base, budget=1, unknowns=("stiffness",))
    with pytest.raises(GeardynInputError, match="level"):
        identify(base, budget=1, level="everything")


def test_preset_toml_holds_the_candidate(base, tmp_path):
    """A preset written from a candidate loads to the same dimensionless system."""
    import numpy as np

    from geardyn.report.identify import Candidate, preset_toml

    for cand in (Candidate("derived", {"inertia": 2.0, "share_2": 0.4, "share_3": 0.45, "bearing_damping": "zeta"}),
                 Candidate("eq11-sign-fixed+paper-mass-identity", {"mass": 1.5}), Candidate("eq5-mesh14", {})):
        path = tmp_path / "candidate.toml"
        path.write_text(preset_toml(base, cand, "candidate", "a test", {"origin": "test"}))
        loaded, wanted = geardyn.load(path), cand.system(base)
        assert loaded.variant == tuple(v for v in wanted.variant if v.startswith("eq11"))
        for k, v in wanted.params.items():
            assert loaded.params[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
        np.testing.assert_allclose(loaded.compile("reduced").column, wanted.compile("reduced").column,
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("args, field", [(["--budget", "0"], "--budget"), (["--level", "all"], "--level"),
                                         (["--polish", "-1"], "--polish"),
                                         (["--unknowns", "mass,stiffness"], "--unknowns")])
def test_cli_refuses_bad_identify_options(tmp_path, capsys, args, field):
    from geardyn.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--resolution", "tiny", "--identify", "--out", str(tmp_path / "o"), "-q", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_objective_is_continuous_across_the_former_gate():
    """The saddle-node and hysteresis terms used to switch from located to missing (30, weight
    0.25) where the grazing left the gate (0.05 from the target): a jump of about 7 in the
    objective. They are now blended by `fold_weight`. On the single pair, with the target put
    0.05 below its grazing at e_m2 = 0.1, a TE amplitude 5e-4 either side moves the located
    grazing across the former gate: the objective changes by the grazing term's own change
    (about 0.2), where the hard gate (blend 0) jumps by more than 5."""
    from geardyn.report.identify import BLEND, GATE, fold_weight

    s = geardyn.load("single-pair")
    g0 = located_points(s, "grazing", target=0.0, gate=math.inf)["grazing"]
    target = g0 - GATE
    targets = {"grazing": target, "saddle_node": 0.8448, "hysteresis": (0.712, 0.72)}
    outside = located_points(s.with_params(e_m2=0.0995), "cheap", target=target)   # grazing rises as e_m2 falls
    inside = located_points(s.with_params(e_m2=0.1005), "cheap", target=target)
    d_out, d_in = outside["grazing"] - target, inside["grazing"] - target
    assert GATE < d_out < GATE + 0.002 and GATE - 0.002 < d_in < GATE
    assert 0.99 < outside["fold_weight"] < 1.0 and inside["fold_weight"] == 1.0
    assert outside["saddle_nodes"] and inside["saddle_nodes"]            # located on both sides now
    j_out, j_in = objective(outside, targets)[0], objective(inside, targets)[0]
    grazing_change = abs(d_out - d_in) / 0.01
    assert abs(j_out - j_in) < grazing_change + 0.1
    hard = objective({**outside, "fold_weight": fold_weight(d_out, GATE, 0.0)}, targets)[0]   # the former gate
    assert abs(hard - j_in) > 5.0
    # at the far edge the blend meets the terms without saddle-nodes (weight 0, not located)
    far = {k: v for k, v in outside.items() if k != "saddle_nodes"}
    edge = objective({**outside, "fold_weight": fold_weight(GATE + BLEND - 1e-9)}, targets)[0]
    assert edge == pytest.approx(objective({**far, "fold_weight": 0.0}, targets)[0], abs=1e-6)


def test_settler_compiles_once_and_changes_nothing(base):
    """The brackets settle each omega on the system compiled once (omega is row 0 of the column):
    the same final state, bit for bit, as compiling `with_params(omega=w)` for every point."""
    import numpy as np

    from geardyn.analysis.attractor import omega_max, settle_points
    from geardyn.model.states import initial_state
    from geardyn.report.calibration import _Settler
    from geardyn.report.identify import CONFIG

    settle = _Settler(base)
    for w in (0.3, 0.6):
        state = initial_state(base.with_params(omega=w), "reduced")
        p = base.with_params(omega=w)
        cs = p.compile("reduced")
        want = settle_points(cs, cs.column[:, None], state[:, None], omega_max(p), CONFIG)[0]
        got = settle(w, state, CONFIG)
        assert np.array_equal(got.final_state, want.final_state) and got.motion == want.motion
