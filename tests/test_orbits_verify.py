"""Verified sweep labels: a settled point refined by Newton takes its label from the orbit."""

from __future__ import annotations

import numpy as np
import pytest

import geardyn
from geardyn import schema
from geardyn.analysis.orbits import verify_point
from geardyn.errors import GeardynInputError

ISSUE_PAIR = dict(xi_n2=0.05, eps_n2=0.2, f_m1=0.05, f_m2=0.05, e_m2=0.1, b=1.0)


def test_issue_example_is_verified_as_period_one(single_pair):
    """omega = 1.55: the settling test takes the slow alternation near the PD for period 2."""
    system = single_pair.with_params(**ISSUE_PAIR)
    ds = geardyn.bifurcation(system, "omega", [1.5, 1.55], "up", verify=True)
    point = ds.sel(direction="up", omega=1.55)
    assert bool(point["verified"]) and int(point["verified_period"]) == 1
    assert point["motion"].values.tolist() == ["1-1-0"]
    assert float(point["multiplier_max"]) == pytest.approx(0.9247, abs=5e-4)
    # the settled label is kept alongside
    assert "motion_settled" in ds
    plain = geardyn.bifurcation(system, "omega", [1.5, 1.55], "up")
    assert "verified" not in plain
    np.testing.assert_array_equal(plain["motion"].values, ds["motion_settled"].values)
    # every motion variable of the verified point is the orbit's, not the settled period 2
    assert plain["motion"].sel(direction="up", omega=1.55).values.tolist() == ["2-2-0"]
    assert point["period"].values.tolist() == [1] and point["impacts_drive"].values.tolist() == [1]
    assert point["impacts_back"].values.tolist() == [0] and point["impact_state"].values.tolist() == [1]
    assert point["motion_kind"].values.tolist() == ["periodic"] and point["motion_nti"].values.tolist() == ["1T-1"]
    # the verified dataset is described by the schema, and the settled one stays as it was
    assert ds.attrs["labels"] == schema.VERIFIED_LABELS
    assert schema.check_dataset(ds, "bifurcation") == []
    assert schema.check_dataset(plain, "bifurcation") == []
    assert set(schema.VERIFIED_VARIABLES) == {"motion_settled", "verified", "verified_period", "multiplier_max"}
    assert ds["verified_period"].attrs["units"] == "1" and ds["verified_period"].attrs["scale"] == "forcing periods"


def test_check_dataset_sees_a_departure_of_the_verified_labels(single_pair):
    """A verified variable without the attribute, or the attribute without a variable, is a departure."""
    opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    plain = geardyn.bifurcation(single_pair, "omega", [0.5], options=opts)
    from geardyn.analysis.orbits import verify_sweep

    ds = verify_sweep(plain, single_pair)
    assert bool(ds["verified"].item()) and schema.check_dataset(ds, "bifurcation") == []
    assert schema.check_dataset(ds.drop_vars("multiplier_max"), "bifurcation") == ["multiplier_max: missing"]
    stray = plain.assign(verified=ds["verified"])
    assert schema.check_dataset(stray, "bifurcation") == [
        "verified: not in the schema of bifurcation (only with labels = 'verified')"]
    bad = ds.copy()
    bad["verified_period"] = bad["verified_period"].isel(direction=0)
    assert schema.check_dataset(bad, "bifurcation") == [
        "verified_period: dims ('omega',), schema ('direction', 'omega')"]
    with pytest.raises(GeardynInputError, match="verified already"):
        verify_sweep(ds, single_pair)


def test_a_point_without_a_period_is_not_verified(single_pair):
    v = verify_point(single_pair, np.array([1.0, 0.0]), [0])
    assert not v["verified"] and v["period"] == 0 and np.isnan(v["multiplier_max"])


def test_an_unstable_orbit_is_not_taken(locomotive):
    """omega = 1.05: the period-1 orbit exists but is unstable; the settled motion is period 4."""
    system = locomotive.with_params(omega=1.05)
    orbit1 = geardyn.periodic_orbit(system, period=1)
    v = verify_point(system, orbit1["orbit_state"].values, [1])
    assert not v["verified"]


def test_parameter_map_labels_verified_afterwards(single_pair):
    system = single_pair.with_params(**ISSUE_PAIR)
    opts = geardyn.SolverOptions(transient_max=64, max_period=8, record_min=8, samples=8)
    pm = geardyn.parameter_map(system, options=opts, omega=[1.5, 1.55], e_m2=[0.1])
    from geardyn.analysis.orbits import verify_sweep

    out = verify_sweep(pm, system)
    point = out.sel(direction="up", e_m2=0.1, omega=1.55)
    assert bool(point["verified"]) and point["motion"].values.tolist() == ["1-1-0"]
    assert float(point["multiplier_max"]) == pytest.approx(0.9247, abs=5e-4)
    assert out["motion"].dims == pm["motion"].dims
    assert int(point["period"].item()) == 1 and out["motion_settled"].dims == pm["motion"].dims
    assert schema.check_dataset(out, "parameter_map") == []
