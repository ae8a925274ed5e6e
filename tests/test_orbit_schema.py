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


# ------------------------------------------------------------------------ status, throw
@pytest.mark.parametrize("product", ["periodic_orbit", "continuation", "bifurcation_curve"])
def test_orbit_products_carry_the_one_status(products, product):
    ds = products[product]
    assert set(np.atleast_1d(ds["status"].values).tolist()) == {"ok"}
    assert ds["status"].dims == schema.expected_dims("status", product, ds)
    if product != "periodic_orbit":
        assert ds.attrs["end_status"] == "ok"


def test_a_newton_that_does_not_converge_is_a_status_and_throw_raises_it(single_pair):
    """One Newton step from the initial state (no settling) leaves a residual far above
    the tolerance: status not_converged (a failed status, with its message), converged
    False; throw=True raises RunFailed with that status."""
    opts = {"max_iterations": 1, "transient": 0}
    ds = geardyn.periodic_orbit(single_pair, 0.75, options=opts)
    assert str(ds["status"].values) == "not_converged" and not bool(ds["converged"])
    assert float(ds["residual"]) > 1e-3 and not bool(ds["stable"])
    assert schema.Status.NOT_CONVERGED.failed and schema.check_dataset(ds, "periodic_orbit") == []
    with pytest.raises(geardyn.RunFailed, match="run not_converged at omega = 0.75: Newton") as info:
        geardyn.periodic_orbit(single_pair, 0.75, options=opts, throw=True)
    assert info.value.status is schema.Status.NOT_CONVERGED
    # an integration failure with no orbit to return is a RunFailed too, with its status
    from geardyn.analysis.orbits import ShootingError

    assert issubclass(ShootingError, geardyn.RunFailed)


def test_a_branch_whose_corrector_gives_up_says_so_and_throw_raises(single_pair):
    """The single pair from omega = 0.58 with a first step of 0.2 that the corrector cannot
    follow and min_step 0.15 (no halving possible): one point, end_status not_converged."""
    kw = dict(step=0.2, max_step=0.2, min_step=0.15)
    ds = geardyn.continuation(single_pair, "omega", 0.58, 0.8, **kw)
    assert ds.sizes["point"] == 1 and ds.attrs["end_status"] == "not_converged"
    assert ds["status"].values.tolist() == ["ok"] and "step below min_step" in ds.attrs["stop_reason"]
    with pytest.raises(geardyn.RunFailed, match="run not_converged at step below min_step at omega = 0.58") as info:
        geardyn.continuation(single_pair, "omega", 0.58, 0.8, throw=True, **kw)
    assert info.value.status is schema.Status.NOT_CONVERGED
    # a full branch passes throw=True untouched
    full = geardyn.continuation(single_pair, "omega", 0.6, 0.62, step=0.02, throw=True)
    assert full.attrs["end_status"] == "ok" and set(full["status"].values.tolist()) == {"ok"}


def test_failures_name_the_branch_parameter(products):
    ds = products["continuation"].copy()
    status = ds["status"].values.copy()
    status[2] = "diverged"
    ds["status"] = (ds["status"].dims, status, ds["status"].attrs)
    count, where = schema.failures(ds)
    assert count == 1 and where == f"omega = {float(ds['omega'].values[2]):.6g}"
