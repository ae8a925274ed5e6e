"""The model table's choice and paragraph (report/models.py), on rows with known counts."""

from __future__ import annotations

import math

import pytest

from geardyn.report.claims import CLAIMS, NOT, PARTLY, REPRODUCED
from geardyn.report.models import ModelRow, best_row, paragraph, table_md, what_would_change


def rows_with(name, reproduced, shifted, partly, grazing, stable=True):
    verdicts = ([REPRODUCED] * reproduced + ["reproduced with a shift of +0.1"] * shifted + [PARTLY] * partly)
    verdicts += [NOT] * (len(CLAIMS) - len(verdicts))
    claims = [{"key": c.key, "verdict": v, "statement": c.statement, "computed": "x", "value": None}
              for c, v in zip(CLAIMS, verdicts)]
    return ModelRow(name, name, None, -0.06 if stable else 0.03, stable, claims if stable else [], grazing, grazing)


def test_best_is_most_reproduced_then_most_found_then_nearest_grazing():
    rows = [rows_with("derived", 11, 4, 2, 0.431), rows_with("a", 12, 0, 0, 0.9), rows_with("b", 12, 3, 0, 0.6),
            rows_with("c", 12, 3, 0, 0.7), rows_with("printed", 0, 0, 0, math.nan, stable=False)]
    assert best_row(rows).name == "c"
    rows[3].saddle_nodes = [0.75, 0.74]
    text = paragraph(rows, "tiny")
    assert text.startswith(f"At the **tiny** resolution (every model's study run there), of the 5 models compared, "
                           f"**c** explains the paper best: 12 of {len(CLAIMS)} claims reproduced, 3 with a shift, "
                           "0 partly")
    assert "the saddle-nodes located on its period-1 branch are at omega = 0.7500, 0.7400" in text
    assert text.endswith("This ranking holds at the tiny resolution: the claims are judged on that study's grids, "
                         "and at another resolution the verdicts, and so the best model, can differ.")
    assert "At the **quick** resolution" in paragraph(rows, "quick")
    assert "derived model with the preset's values reproduces 11 (4 shifted" in text
    assert "printed, whose meshing state is linearly unstable (largest real part +0.03)" in text
    assert "Tied on reproduced claims with a, b" in text
    md = table_md(rows)
    assert md[2].startswith("| derived | 11 | 4 | 2 | ") and "not run" in md[-1]


def test_what_would_change_reads_the_judge():
    grazing = next(c for c in CLAIMS if c.key == "grazing")
    assert what_would_change(grazing, {"value": 0.431}) == \
        "the computed value 0.431 would have to move by +0.2854 to 0.7164"
    motion = next(c for c in CLAIMS if c.key == "2-2-0")
    assert what_would_change(motion, {"value": None}).startswith("the motion would have to occur in the sweep")


def test_printed_stability_statement_is_computed():
    """The report's sentence on Eq. 11's linear stability comes from eigenvalues: the printed rows
    and the sign-fixed rows agree with the variants' own linearisation (another path: the
    variant's compile), and the verdict follows them: in both locomotive presets the sign
    correction alone leaves a neutral mode, printed as 0, whatever its round-off."""
    import geardyn
    from geardyn.model.variants import linear_stability
    from geardyn.report.models import printed_stability

    for name in ("locomotive", "locomotive-paper"):
        system = geardyn.load(name)
        check = printed_stability(system)
        sign_fixed = linear_stability(system.with_variant("eq11-sign-fixed"))
        assert check["printed"] == linear_stability(system.with_variant("eq11-as-printed"))["max_real"]
        assert check["sign_fixed"] == sign_fixed["max_real"]
        assert check["printed"] > 1e-3 and check["unstable"] and check["couplings_fixed"] < -1e-3
        # the damping sign corrected leaves a double zero eigenvalue (neutral), not an instability
        assert abs(check["sign_fixed"]) <= sign_fixed["tolerance"] < 1e-3 and check["sign_only"]
        assert f"largest real part {check['printed']:+.3g}, unstable" in check["text"]
        assert "with only the x12 damping sign corrected 0 (a neutral mode" in check["text"]
        assert "either correction alone removes the instability" in check["text"]


@pytest.mark.parametrize("step", [1e-3, 1e-5, 1e-6, 1e-7])
def test_a_double_zero_eigenvalue_is_neutral_whatever_the_round_off(step, monkeypatch):
    """The Eq. 11 rows with the damping sign corrected have a double zero eigenvalue. Round-off
    in the Jacobian moves it to a pair +-d, real or imaginary, of a size and kind that
    change with the difference step (and with the machine's arithmetic): on one machine
    d = 5e-15 at 1e-3, 7.4e-7 real at 1e-5, 7.3e-6 real at 1e-7. linear_stability calls it
    neutral at every step (a tolerance of 1e-9 called the real pairs unstable). The printed
    rows keep their instabilities, 0.032 and an oscillatory pair at +2.6e-4, at every step
    down to 1e-6 (at 1e-7 the tolerance, 2.8e-4, would take that pair for round-off: why
    STABILITY_STEP is 1e-3)."""
    import geardyn
    from geardyn.model import variants

    loco = geardyn.load("locomotive")
    monkeypatch.setattr(variants, "STABILITY_STEP", step)
    fixed = variants.linear_stability(loco.with_variant("eq11-sign-fixed"))
    near_zero = [e for e in fixed["eigenvalues"] if abs(e) < 1e-3]
    assert len(near_zero) == 2 and max(abs(e) for e in near_zero) > 1e-16
    assert fixed["unstable"] == [] and len(fixed["neutral"]) == 2 and not fixed["stable"]
    printed = variants.linear_stability(loco.with_variant("eq11-as-printed"))
    assert abs(printed["max_real"] - 0.0320006) < 1e-6
    rates = sorted(e.real for e in printed["unstable"])
    if step >= 1e-6:
        assert len(rates) == 3 and abs(rates[0] - 2.6079e-4) < 1e-8 and rates[0] == rates[1]
    else:
        assert rates == [printed["max_real"]] and printed["tolerance"] > 2.6079e-4
