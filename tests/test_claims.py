"""Claims as data: declared paper values, generic judges, computed sentences."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

from geardyn.report import claims, paper
from geardyn.report.claims import (CLAIMS, NOT, PARTLY, REPRODUCED, BoundJudge, ConditionsJudge, FractionJudge,
                                   IntervalJudge, Measurement, MotionJudge, ValueJudge)
from geardyn.report.render import sensitivity_sentences

BY_KEY = {c.key: c for c in CLAIMS}


def test_changing_a_declared_tolerance_changes_the_verdict_and_the_rule():
    grazing = BY_KEY["grazing"]
    found = Measurement("first grazing at 0.73", value=0.73,
                        conditions={"grazing found": True, "1-0-0 into impacting period 1": True, "K_vmax jumps": True})
    assert grazing.judge(found) == "reproduced with a shift of +0.0136"       # tolerance 0.01 declared
    wider = grazing.with_judge(tolerance=0.02)
    assert wider.judge(found) == REPRODUCED
    assert "0.01 of 0.7164" in grazing.judge.rule() and "0.02 of 0.7164" in wider.judge.rule()
    # no jump: at best partly reproduced; a missing grazing: not reproduced
    assert wider.judge(Measurement("", value=0.73, conditions={**found.conditions, "K_vmax jumps": False})) == PARTLY
    assert grazing.judge(Measurement("", value=None, conditions={"grazing found": False})) == NOT


def test_statements_are_rendered_from_the_declared_paper_values():
    grazing = BY_KEY["grazing"]
    assert "omega = 0.7164" in grazing.statement
    moved = type(grazing)(**{**grazing.__dict__, "paper": {**grazing.paper, "omega": 0.8}})
    assert "omega = 0.8," in moved.statement and "0.7164" not in moved.statement
    assert "[0.739, 1.459] and [2.539, 2.692]" in BY_KEY["b0.2"].statement
    assert all(c.statement and "{" not in c.statement for c in CLAIMS)


def test_generic_judges():
    assert MotionJudge(at=1.89)(Measurement("", value=1.89, here=True)) == REPRODUCED
    assert MotionJudge(at=1.89)(Measurement("", value=2.0)) == "reproduced with a shift of +0.11"
    assert MotionJudge(at=1.89, window=0.1)(Measurement("", value=2.0)) == NOT
    ends = IntervalJudge(paper=((0.79, 1.207),), tolerance=0.02, grid_steps=2)
    assert ends(Measurement("", intervals=[(0.80, 1.20)], step=0.05)) == REPRODUCED      # tolerance 0.1
    assert ends(Measurement("", intervals=[(0.85, 1.25)], step=0.001)) == "reproduced with a shift of +0.0515"
    assert IntervalJudge(paper=())(Measurement("", intervals=[])) == REPRODUCED
    assert IntervalJudge(paper=())(Measurement("", intervals=[(1.0, 1.1)])) == NOT
    overlap = IntervalJudge(paper=((0.712, 0.72),), mode="overlap", window=math.inf)
    assert overlap(Measurement("", intervals=[(0.70, 0.715)])) == REPRODUCED
    assert overlap(Measurement("", intervals=[(0.80, 0.90)])) == "reproduced with a shift of +0.134"
    assert BoundJudge(bound=0.75)(Measurement("", value=0.7)) == REPRODUCED
    assert BoundJudge(bound=0.75)(Measurement("", value=0.8)) == NOT
    assert BoundJudge(bound=4, above=True)(Measurement("", value=4.5)) == REPRODUCED
    assert FractionJudge(threshold=0.7)(Measurement("", value=0.75)) == REPRODUCED
    assert FractionJudge(threshold=0.7)(Measurement("", value=0.5, shift=-0.05)) == "reproduced with a shift of -0.05"
    assert FractionJudge(threshold=1.0, partly_above=0.0)(Measurement("", value=1 / 3)) == PARTLY
    both = ConditionsJudge(partly_if=("chaos",))
    assert both(Measurement("", conditions={"chaos": True, "qp first": True})) == REPRODUCED
    assert both(Measurement("", conditions={"chaos": True, "qp first": False})) == PARTLY
    assert both(Measurement("", conditions={"chaos": False, "qp first": False})) == NOT


def test_every_claim_declares_its_rule():
    rules = claims.verdict_rules()
    for c in CLAIMS:
        assert f"- {c.key}: {c.judge.rule()}" in rules


def test_no_paper_result_is_a_literal_in_the_report_code():
    """The values the paper found live in report/paper.py only: no distinctive float literal of the
    report's code equals one of them (so none can be an input to a computation)."""
    found = set()
    for name, value in vars(paper).items():
        if name.isupper() and not name.startswith(("FIG", "MAP")):
            for v in (value if isinstance(value, tuple) else (value,)):
                found.update(v if isinstance(v, tuple) else (v,))
    # values with more than one decimal (0.7164, 2.856, ...): round ones such as 0.5 or 1.0 are everywhere
    found = {float(v) for v in found if isinstance(v, float) and round(v, 1) != v}
    root = Path(claims.__file__).parent
    for path in root.glob("*.py"):
        if path.name == "paper.py":
            continue
        literals = {node.value for node in ast.walk(ast.parse(path.read_text()))
                    if isinstance(node, ast.Constant) and isinstance(node.value, float)}
        assert not (literals & found), (path.name, sorted(literals & found))
    # nor typed into the text the report and the CLI print (table headers, help): those are
    # rendered from the constants. Docstrings and the paper's own figure captions quote it.
    import re

    texts = {f"{v:g}" for v in found}
    for path in [*root.glob("*.py"), root.parent / "cli" / "reproduce.py"]:
        if path.name == "paper.py":
            continue
        tree = ast.parse(path.read_text())
        skip = {id(node.body[0].value) for node in ast.walk(tree)
                if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef)) and ast.get_docstring(node) is not None}
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "CAPTIONS" for t in node.targets):
                skip.update(id(n) for n in ast.walk(node.value))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
                typed = [t for t in texts if re.search(rf"(?<![\d.]){re.escape(t)}(?!\d)", node.value)
                         and round(float(t), 2) != float(t)]
                assert not typed, (path.name, node.lineno, typed)


def _rows(phase_shift, inertia_shift=0.12):
    return [{"variant": "preset", "first_grazing": 0.43, "shift": 0.0},
            {"variant": "inertia x2", "first_grazing": 0.43 + inertia_shift, "shift": inertia_shift},
            {"variant": "phase psi_0 = pi/2", "first_grazing": 0.43 + phase_shift, "shift": phase_shift}]


def test_sensitivity_sentences_follow_the_table():
    calm = sensitivity_sentences(_rows(1e-4))
    assert "the table shows it does not (shift +0.0001" in calm[1]
    moved = sensitivity_sentences(_rows(0.02))
    assert "yet the table shows a shift of +0.0200" in moved[1]
    assert calm[0] != sensitivity_sentences(_rows(1e-4, inertia_shift=0.3))[0]
    assert "(phase psi_0 = pi/2)" in sensitivity_sentences(_rows(0.5))[0]
    assert sensitivity_sentences([{"variant": "preset", "first_grazing": 0.43, "shift": 0.0}]) == []


@pytest.mark.parametrize("key", ["low-omega", "2-2-0", "cascade", "band-1"])
def test_claim_data_names_its_paper_constants(key):
    c = BY_KEY[key]
    assert c.paper, key
    for v in c.paper.values():
        if isinstance(v, float):
            assert any(v == getattr(paper, n) or (isinstance(getattr(paper, n), tuple) and v in getattr(paper, n))
                       for n in dir(paper) if n.isupper()), (key, v)
