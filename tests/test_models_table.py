"""The model table's choice and paragraph (report/models.py), on rows with known counts."""

from __future__ import annotations

import math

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
    text = paragraph(rows)
    assert text.startswith(f"Of the 5 models compared, **c** explains the paper best: 12 of {len(CLAIMS)} claims "
                           "reproduced, 3 with a shift, 0 partly")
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
