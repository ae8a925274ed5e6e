"""The periodic-orbit producers (periodic_orbit, continuation, bifurcation_curve) satisfy
geardyn.schema like the three sweep verbs: dimension names, state labels, units; and the
tables of docs/orbits.md are the schema's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import geardyn
from geardyn import schema

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.fixture(scope="module")
def products(single_pair):
    pair = single_pair.with_params(eps_n2=0.0)
    branch = geardyn.continuation(pair, "omega", 0.6, 0.72, events=("grazing",))
    return {
        "periodic_orbit": geardyn.periodic_orbit(single_pair, 0.75),
        "continuation": branch,
        "bifurcation_curve": geardyn.bifurcation_curve(pair, branch, 0, ("omega", "e_m2"), [0.1, 0.105]),
    }


@pytest.mark.parametrize("product", ["periodic_orbit", "continuation", "bifurcation_curve"])
def test_orbit_products_satisfy_the_schema(products, product):
    ds = products[product]
    assert schema.check_dataset(ds, product) == []
    assert ds[schema.STATE].values.tolist() == schema.state_labels(["x12"])
    assert "coordinate" not in ds.dims


def test_check_dataset_sees_a_departure(products):
    ds = products["continuation"].rename({"orbit_state": "state_vector"})
    problems = schema.check_dataset(ds, "continuation")
    assert "orbit_state: missing" in problems and "state_vector: not in the schema of continuation" in problems
    bad = products["periodic_orbit"].copy()
    bad["x_min"].attrs["units"] = "m"
    assert schema.check_dataset(bad, "periodic_orbit") == ["x_min: units 'm', schema '1'"]


def test_the_state_labels_are_those_of_simulate(products, single_pair):
    run = geardyn.simulate(single_pair, 0.75, transient=4, periods=2)
    orbit = products["periodic_orbit"]
    # the reduced form of the single pair is its mesh deformation: the same labels as the
    # full form's relative coordinate, with the schema's d<q>/dtau velocities
    assert all(str(s).startswith("d") and str(s).endswith("/dtau") for s in run["state"].values[run.sizes["state"] // 2:])
    assert orbit["orbit_state"].dims == (schema.STATE,) and orbit["monodromy"].dims == (schema.STATE, schema.STATE_IN)
    # a simulate result is a guess for periodic_orbit (its final_state, mapped to the reduced form)
    again = geardyn.periodic_orbit(single_pair, 0.75, guess=run)
    np.testing.assert_allclose(again["orbit_state"].values, orbit["orbit_state"].values, atol=1e-8)


def _doc_table(text: str, heading: str) -> str:
    block = text.split(heading, 1)[1]
    lines = block.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| variable |"))
    end = next(i for i in range(start, len(lines)) if not lines[i].startswith("|"))
    return "\n".join(lines[start:end])


@pytest.mark.parametrize("product", ["periodic_orbit", "continuation", "bifurcation_curve"])
def test_docs_orbits_tables_are_the_schema(product):
    text = (DOCS / "orbits.md").read_text()
    assert _doc_table(text, f"<!-- schema: {product} -->") == schema.markdown_table(product), \
        f"regenerate with geardyn.schema.markdown_table({product!r})"
