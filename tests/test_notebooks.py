"""The notebooks in docs/examples run top to bottom (nbclient, a real Jupyter kernel), at
the small sizes GEARDYN_EXAMPLES_QUICK=1 selects, and their key numbers are checked.
"""

from __future__ import annotations

import os
from pathlib import Path

import nbclient       # the test extra installs nbclient, nbformat and ipykernel (pyproject.toml)
import nbformat
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))


def execute(path: Path):
    book = nbformat.read(path, as_version=4)
    os.environ["GEARDYN_EXAMPLES_QUICK"] = "1"          # the kernel inherits the environment
    try:
        client = nbclient.NotebookClient(book, timeout=600, kernel_name="python3",
                                          resources={"metadata": {"path": str(EXAMPLES)}})
        client.execute()
    finally:
        os.environ.pop("GEARDYN_EXAMPLES_QUICK", None)
    return book


def outputs(book) -> tuple[str, int]:
    """All text the cells printed or returned, and the number of images shown."""
    text, images = [], 0
    for cell in book.cells:
        for out in cell.get("outputs", []):
            if out.get("output_type") == "error":
                raise AssertionError(f"{out['ename']}: {out['evalue']}")
            if "text" in out:
                text.append(out["text"])
            data = out.get("data", {})
            images += "image/png" in data
            if "text/plain" in data:
                text.append(data["text/plain"])
    return "\n".join(text), images


def test_every_notebook_is_tested():
    names = {p.name for p in NOTEBOOKS}
    assert {"01-fig2-in-five-lines.ipynb", "02-omega-b-map-with-boundaries.ipynb", "03-your-own-gearbox.ipynb",
            "04-backlash-design.ipynb", "05-run-up.ipynb"} <= names
    assert names <= set(CHECKS), names - set(CHECKS)


def _fig2(text, images):
    assert images >= 2                                   # the diagram and K_vmax
    assert "omega 0.100 .. " in text and "1-0-0" in text  # the paper: 1-0-0 at low frequency


def _map(text, images):
    assert images >= 1
    assert "grazing" in text and "12 back" in text
    assert "True" in text


def _own(text, images):
    assert images >= 1
    assert "mesh frequency per 1000 rpm of the pinion: 383.3 Hz" in text    # z1 = 23: 23 * 1000 / 60
    assert "b = 1.000" in text                                              # 30 um over b_c = 30 um


def _design(text, images):
    assert images >= 1
    assert "recommended half backlash" in text and "backlash-design.html" in text


def _runup(text, images):
    assert images >= 1
    assert "status ok" in text and "first drive-flank impact at" in text


CHECKS = {"01-fig2-in-five-lines.ipynb": _fig2, "02-omega-b-map-with-boundaries.ipynb": _map,
          "03-your-own-gearbox.ipynb": _own, "04-backlash-design.ipynb": _design,
          "05-run-up.ipynb": _runup}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path):
    book = execute(path)
    text, images = outputs(book)
    CHECKS[path.name](text, images)
