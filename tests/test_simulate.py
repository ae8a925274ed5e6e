"""simulate(): the Dataset it returns, its NetCDF round trip, and the K_v definition."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from geardyn.analysis.simulate import simulate, write_dataset
from geardyn.errors import GeardynInputError

TRANSIENT, PERIODS, SPP = 40, 6, 32


@pytest.fixture(scope="module")
def loco_run(locomotive):
    return simulate(locomotive, 0.75, transient=TRANSIENT, periods=PERIODS, samples_per_period=SPP)


def test_dataset_schema(loco_run):
    ds = loco_run
    assert ds["pair"].values.tolist() == ["12", "13", "14"]
    assert ds.sizes["tau"] == PERIODS * SPP + 1 and ds.sizes["sample"] == PERIODS + 1
    for name in ("x", "v", "kv"):
        assert ds[name].dims == ("pair", "tau")
        assert ds[name].attrs["units"] == "1"
    for name in ("poincare_x", "poincare_v"):
        assert ds[name].dims == ("pair", "sample")
    for name in ("kv_max", "kv_min", "period", "impacts_drive", "impacts_back", "impact_state", "motion",
                 "motion_nti", "backlash", "mesh_sign"):
        assert ds[name].dims == ("pair",), name
    assert ds["lyapunov"].dims == () and ds["lyapunov"].attrs["units"] == "1/tau"
    # schema: the state dimension is `state`, velocities labelled d<q>/dtau (was `coordinate`, d<q>)
    assert ds["final_state"].dims == ("state",) and ds.sizes["state"] == 22
    assert ds["state"].values[:2].tolist() == ["x1", "y1"] and ds["state"].values[-1] == "dx14/dtau"
    # time axis: from the end of the transient, T / samples_per_period apart
    T = 2 * math.pi / 0.75
    tau = ds["tau"].values
    assert tau[0] == pytest.approx(TRANSIENT * T, rel=1e-12)
    np.testing.assert_allclose(np.diff(tau), T / SPP, rtol=1e-9)
    assert ds["tau"].attrs["units"] == "1"
    # attributes: run settings and every parameter with its unit
    a = ds.attrs
    assert a["omega"] == 0.75 and a["param_omega"] == 0.75 and a["param_omega_units"] == "1"
    assert a["transient_periods"] == TRANSIENT and a["recorded_periods"] == PERIODS and a["form"] == "reduced"
    assert a["steps_per_period"] % SPP == 0
    assert a["scale_omega_n_units"] == "rad/s" and a["scale_omega_n"] == pytest.approx(3765.786, rel=1e-6)
    assert a["phys_mesh12_mean_stiffness"] == 2.6e8 and a["phys_mesh12_mean_stiffness_units"] == "N/m"
    assert a["phys_gear1_torque_units"] == "N m"
    np.testing.assert_array_equal(ds["backlash"].values, [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(ds["mesh_sign"].values, [1.0, -1.0, -1.0])


def test_sections_are_the_series_at_period_starts(loco_run):
    ds = loco_run
    np.testing.assert_array_equal(ds["poincare_x"].values, ds["x"].values[:, ::SPP])
    np.testing.assert_array_equal(ds["poincare_v"].values, ds["v"].values[:, ::SPP])


def test_kv_definition(loco_run, locomotive):
    """K_v = F / (Km b_c) = (1 + eps cos(omega tau + psi)) f(x, b) + (2 xi_n / k_n) x'
    (for mesh 12, k_n2 = 1: the paper's kn(tau) f(x, b) + 2 xi_n x'), from the x and v series."""
    ds = loco_run
    tau = ds["tau"].values
    for j, key in zip(("12", "13", "14"), "234"):
        d = ds.sel(pair=j)
        x, v = d["x"].values, d["v"].values
        b, eps, psi = locomotive[f"b_n{key}"], locomotive[f"eps_n{key}"], locomotive[f"psi_n{key}"]
        f = np.where(x > b, x - b, np.where(x < -b, x + b, 0.0))
        kv = (1 + eps * np.cos(0.75 * tau + psi)) * f + 2 * locomotive[f"xi_n{key}"] / locomotive[f"k_n{key}"] * v
        np.testing.assert_allclose(d["kv"].values, kv, rtol=1e-12, atol=1e-12)
        # K_vmax is the peak drive-flank load sign * K_v over the recorded periods (refined between
        # samples, never below them); meshes 13 and 14 carry their load on x = -b
        load = float(d["mesh_sign"]) * kv
        assert float(d["kv_max"]) >= load.max() - 1e-12
        assert float(d["kv_max"]) <= load.max() + 0.05 * np.ptp(load)
        assert float(d["kv_min"]) <= load.min() + 1e-12
    d = ds.sel(pair="12")
    f12 = np.clip(d["x"].values - 1.0, 0, None) + np.clip(d["x"].values + 1.0, None, 0)
    np.testing.assert_allclose(d["kv"].values, (1 + 0.2 * np.cos(0.75 * tau)) * f12 + 0.2 * d["v"].values,
                               rtol=1e-12, atol=1e-12)


def test_kv_is_the_mesh_force_in_newton_per_km_bc(locomotive):
    """Static check in SI: with no TE and no stiffness variation the system stays at rest
    and K_v Km b_c is the static mesh force of rotational equilibrium."""
    system = locomotive.with_params(e_m2=0, e_m3=0, e_m4=0, k_a=0)
    ds = simulate(system, 0.9, transient=0, periods=2, samples_per_period=8)
    forces = system.train.static_mesh_forces()
    km = np.array([m.mean_stiffness for m in system.train.meshes])
    np.testing.assert_allclose(ds["kv"].values * (km * system.nominal_length)[:, None],
                               np.repeat(forces[:, None], ds.sizes["tau"], axis=1), rtol=1e-9)


def test_netcdf_round_trip(loco_run, tmp_path):
    path = tmp_path / "run.nc"
    write_dataset(loco_run, path)
    with xr.open_dataset(path) as back:
        back.load()
    for name in ("x", "v", "kv", "poincare_x", "poincare_v", "kv_max", "kv_min", "final_state", "lyapunov",
                 "impact_state", "period"):
        np.testing.assert_array_equal(back[name].values, loco_run[name].values, err_msg=name)
        assert back[name].attrs == loco_run[name].attrs, name
    assert back["motion"].values.tolist() == loco_run["motion"].values.tolist()
    assert back["pair"].values.tolist() == ["12", "13", "14"]
    np.testing.assert_array_equal(back["tau"].values, loco_run["tau"].values)
    for key, value in loco_run.attrs.items():
        assert back.attrs[key] == value, key
    with pytest.raises(GeardynInputError, match=".nc"):
        write_dataset(loco_run, tmp_path / "run.csv")


def test_full_and_reduced_forms_give_the_same_run(locomotive):
    a = simulate(locomotive, 0.75, transient=20, periods=4, samples_per_period=16, form="reduced",
                 steps_per_period=512)
    b = simulate(locomotive, 0.75, transient=20, periods=4, samples_per_period=16, form="full",
                 steps_per_period=512)
    np.testing.assert_allclose(a["x"].values, b["x"].values, atol=1e-6)
    np.testing.assert_allclose(a["kv"].values, b["kv"].values, atol=1e-6)
    assert math.isnan(float(b["lyapunov"]))           # no tangent on the full form (rigid mode)


def test_overrides_and_initial_state(single_pair):
    ds = simulate(single_pair, 0.5, b=0.5, transient=0, periods=1, samples_per_period=8, state=[1.3, 0.2])
    assert ds.attrs["param_b_n2"] == 0.5
    assert float(ds["backlash"][0]) == 0.5
    # the given reduced state (x12, x12') is the first sample
    assert float(ds["x"][0, 0]) == 1.3 and float(ds["v"][0, 0]) == 0.2
    # full state of the two-rotation model: (u1, u2, u1', u2'), x12 = u1 - u2 - e
    full = simulate(single_pair, 0.5, transient=0, periods=1, samples_per_period=8, state=[1.4, 0.0, 0.0, 0.0])
    assert float(full["x"][0, 0]) == pytest.approx(1.4 - 0.1, rel=1e-12)
