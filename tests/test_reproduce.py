"""`geardyn reproduce` end to end at the tiny resolution: every figure, dataset, the
report and a computed value with a verdict for every claim."""

import json
import subprocess
import sys

import pytest
import xarray as xr

from geardyn.report.claims import CLAIMS
from geardyn.report.figures import CAPTIONS

VERDICT_PREFIXES = ("reproduced", "reproduced with a shift of", "partly reproduced", "not reproduced")


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    # with an identification of two trials (the end-to-end test of --identify): the search adds its
    # best set to the table of models and writes its journal, everything else is the plain report;
    # --jobs 2: the table's studies on a worker process (test_table_of_the_worker_is_the_sequential_one)
    proc = subprocess.run([sys.executable, "-m", "geardyn", "reproduce", "--resolution", "tiny", "--out", str(out),
                           "--quiet", "--identify", "--budget", "2", "--seed", "1", "--level", "grazing",
                           "--unknowns", "inertia", "--jobs", "2"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc


def test_every_figure_and_dataset_exists(reproduced):
    out, _ = reproduced
    for name in CAPTIONS:
        path = out / f"{name}.png"
        assert path.exists() and path.stat().st_size > 10_000, name
    data = sorted(p.name for p in (out / "data").glob("*.nc"))
    # Figs. 2, 3, 5/6, 8, nine of Fig. 4, three of Fig. 7; the Fig. 3 branch, the cascade, the curves
    assert len(data) >= 18 and {"fig3_branch.nc", "cascade.nc"} <= set(data)
    branch = xr.open_dataset(out / "data" / "fig3_branch.nc")
    assert branch.attrs["kind"] == "continuation" and "SN" in branch["event_kind"].values.astype(str)
    assert any(name.startswith("fig5_curve_") for name in data)
    ds = xr.open_dataset(out / "data" / "fig2_bifurcation.nc")
    assert set(ds["direction"].values) == {"up", "down"} and ds.attrs["system"] == "locomotive"


def test_report_and_claims(reproduced):
    out, proc = reproduced
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    claims = json.loads((out / "claims.json").read_text())
    rows = claims["default"]
    assert [r["key"] for r in rows] == [c.key for c in CLAIMS]
    for row in rows:
        assert row["computed"] and not row["computed"].startswith("could not be computed"), row
        assert row["verdict"].startswith(VERDICT_PREFIXES), row
        assert row["statement"] in md and row["verdict"] in md
    for name, caption in CAPTIONS.items():
        assert f"{name}.png" in md and f"{name}.png" in html
    assert "Verdict rules" in md and "rpm" in md and "Hz" in md
    sens = claims["sensitivity"]
    assert sens[0]["variant"] == "preset" and all(r["first_grazing"] == r["first_grazing"] for r in sens)
    # a common phase of stiffness and TE is a time shift: it cannot move the grazing point
    phase = next(r for r in sens if r["variant"].startswith("phase"))
    assert abs(phase["shift"]) < 1e-3
    assert "report:" in proc.stdout


def test_model_table(reproduced):
    """The table of models: every variant, the unstable one not run (computed), a paragraph from the table."""
    out, proc = reproduced
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    models = json.loads((out / "claims.json").read_text())["models"]
    names = [m["name"] for m in models]
    assert names[:6] == ["derived", "paper-mass-identity", "eq5-mesh14", "eq11-sign-fixed", "eq11-as-printed",
                         "locomotive-paper"]
    printed = models[names.index("eq11-as-printed")]
    assert not printed["stable"] and printed["max_real"] > 0 and not printed["claims"]
    for m in models:
        if m["stable"]:
            assert sum(m["counts"].values()) == len(CLAIMS) and len(m["claims"]) == len(CLAIMS)
            assert 0.1 < m["grazing"] < 2.0
    best = max((m for m in models if m["stable"]),
               key=lambda m: (m["counts"]["reproduced"], m["counts"]["reproduced"] + m["counts"]["shifted"]
                              + m["counts"]["partly"], -abs(m["grazing"] - 0.7164)))
    c = best["counts"]
    assert (f"**{best['name']}** explains the paper best: {c['reproduced']} of {len(CLAIMS)} claims reproduced"
            in md)
    assert "Which model explains the paper best" in html and "<b>unstable</b>" in html
    assert f"Claims not reproduced under {best['name']} (at tiny)" in md
    assert "Models (docs/variants.md)" in proc.stdout
    # the best model's sentence states the resolution it holds at (tiny: the table's for --resolution tiny)
    assert f"At the **tiny** resolution (every model's study run there), of the {len(models)} models compared, " in md
    assert f"best at the tiny resolution: {best['name']}" in proc.stdout
    assert json.loads((out / "claims.json").read_text())["models_resolution"] == "tiny"
    assert "Linear check of Eq. 11 as printed at the meshing state" in md      # computed: test_models_table
    # the table's grazing and saddle-node are the points its study located on the period-1 branch (what
    # the claims read): at tiny the derived row is the default study, so they equal the default claims' values
    derived = models[names.index("derived")]
    default = {r["key"]: r for r in json.loads((out / "claims.json").read_text())["default"]}
    assert derived["grazing"] == pytest.approx(default["grazing"]["value"], abs=1e-9)
    assert derived["counts"] == {k: sum(1 for r in default.values() if bucket(r["verdict"]) == k)
                                 for k in ("reproduced", "shifted", "partly", "not")}
    if derived["saddle_nodes"]:
        assert derived["saddle_node"] == min(derived["saddle_nodes"], key=lambda w: abs(w - 0.8448))


def bucket(verdict: str) -> str:
    return ("reproduced" if verdict == "reproduced" else "shifted" if verdict.startswith("reproduced with")
            else "partly" if verdict == "partly reproduced" else "not")


def test_identify_end_to_end(reproduced):
    """`geardyn reproduce --identify --budget 2`: the trials are in the journal and in claims.json, the
    best of them is the objective's minimum, and its study is the last row of the table of models."""
    out, proc = reproduced
    claims = json.loads((out / "claims.json").read_text())
    ident = claims["identification"]
    trials = ident["trials"]
    assert len(trials) == 2 and {t["number"] for t in trials} == {0, 1}
    assert ident["best_value"] == min(t["value"] for t in trials)
    best = min(trials, key=lambda t: t["value"])
    assert ident["best_variant"] == best["variant"] and ident["best_values"] == best["values"]
    assert set(best["values"]) == {"inertia"} and 0.5 <= best["values"]["inertia"] <= 8.0
    skipped = {frozenset(name.split("+")) for name in ident["skipped"]}                  # computed unstable
    # the sign-fixed rows have a neutral double zero eigenvalue (models.printed_stability), not an instability
    assert skipped == {frozenset({"eq11-as-printed"})}
    assert all("linearly unstable" in why for why in ident["skipped"].values())
    journal = out / "identify.journal"
    assert ident["journal"] == str(journal) and journal.stat().st_size > 0
    row = claims["models"][-1]
    assert row["name"] == "identified (this run)" and row["description"].startswith("best of 2 trials: ")
    assert sum(row["counts"].values()) == len(CLAIMS)
    # the table's grazing of the identified set (its study's) is the search's located point
    assert row["grazing"] == pytest.approx(ident["best_points"]["grazing"], abs=2e-3)
    assert "| identified (this run) |" in (out / "report.md").read_text()
    assert (f"identified: {ident['best_variant']} " in proc.stdout and f"(objective {ident['best_value']:.4g}, "
            f"2 trials in {journal})" in " ".join(proc.stdout.split()))


def test_claims_only_study_has_the_whole_studys_verdicts(reproduced):
    """The table's studies compute only what the claims read (no Fig. 2 down sweep, no Fig. 3 down
    sweep when the branch exists, one Fig. 4 simulation, no PDs on the branch): on the locomotive
    at tiny every verdict, value and located point is the whole study's (the report's own)."""
    import geardyn
    from geardyn.report.claims import evaluate_all
    from geardyn.report.study import RESOLUTIONS, run_study

    out, _ = reproduced
    claims = json.loads((out / "claims.json").read_text())
    study = run_study(geardyn.load("locomotive"), RESOLUTIONS["tiny"], claims_only=True)
    assert set(study.fig2["direction"].values) == {"up"} and set(study.fig3["direction"].values) == {"up"}
    assert sorted(study.fig4) == [0.5] and "PD" not in study.branch["event_kind"].values.astype(str)
    rows = evaluate_all(study)
    assert [r["verdict"] for r in rows] == [r["verdict"] for r in claims["default"]]
    got = json.loads(json.dumps([r["value"] for r in rows], default=float))     # as claims.json stores them
    for key, g, w in zip([r["key"] for r in rows], got, [r["value"] for r in claims["default"]]):
        assert g == w or (isinstance(g, float) and isinstance(w, float) and g != g and w != w), key
    derived = claims["models"][0]
    assert study.grazing == derived["grazing"] and study.located("SN") == derived["saddle_nodes"]


def test_table_of_the_worker_is_the_sequential_one(reproduced):
    """The fixture ran with --jobs 2: the table's studies on a spawned worker process beside the
    default study. The sequential path (`model_table` in this process, what --jobs 1 runs) gives
    the same row, every claim's verdict, value and text, the grazing and the saddle-nodes, bit
    for bit (compared as claims.json writes them), for one model of the table:
    paper-mass-identity, the cheapest of its tiny studies."""
    import geardyn
    from geardyn.report.models import model_table
    from geardyn.report.reproduce import _json_default
    from geardyn.report.study import RESOLUTIONS

    out, _ = reproduced
    claims = json.loads((out / "claims.json").read_text())
    assert claims["meta"]["jobs"] == 2
    worker = next(m for m in claims["models"] if m["name"] == "paper-mass-identity")
    row, = model_table(geardyn.load("locomotive"), RESOLUTIONS["tiny"], variants=("paper-mass-identity",))
    here = json.loads(json.dumps(row.as_dict(), default=_json_default))
    assert len(here["claims"]) == len(CLAIMS) and 0.1 < here["grazing"] < 2.0
    assert json.dumps(here, sort_keys=True) == json.dumps(worker, sort_keys=True)     # NaN-safe equality


def test_a_bad_input_error_crosses_a_process_as_itself():
    """A worker's GeardynInputError comes back pickled: it must be itself again (field, value,
    rule, the one-line message), so the command line prints the line it prints without a worker
    (``report/worker.py``; ``concurrent.futures`` re-raises the unpickled exception)."""
    import pickle

    from geardyn.errors import GeardynInputError

    err = GeardynInputError("gear w.mass", -2.0, "must be > 0")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is GeardynInputError and (back.field, back.value, back.rule) == ("gear w.mass", -2.0,
                                                                                       "must be > 0")
    assert str(back) == str(err) == "gear w.mass = -2.0: must be > 0"
