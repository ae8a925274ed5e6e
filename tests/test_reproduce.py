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
    proc = subprocess.run([sys.executable, "-m", "geardyn", "reproduce", "--resolution", "tiny", "--out", str(out),
                           "--quiet"], capture_output=True, text=True, timeout=900)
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
