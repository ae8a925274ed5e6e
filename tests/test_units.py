"""Engineering units (geardyn.units, the CLI's --rpm/--gear/--torque/--backlash-um).

Truth: the kinematics of meshing gears (equal tooth-passing frequency, equal base-circle
speed), the paper's scaling f_m = T / (M omega_n^2 b_c Rb) written out here, and the
dimensionless run itself: --rpm R and --omega w(R) must give bit-identical numbers.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import geardyn
from geardyn import GeardynInputError
from geardyn.units import (b_from_backlash_um, backlash_um_from_b, engineering_axis, mesh_hz_per_1000rpm,
                           omega_from_rpm, omega_per_rpm, operating_point, rpm_from_omega, tooth_numbers,
                           torque_nm, torque_params)

IDLER = Path(__file__).resolve().parents[1] / "docs" / "examples" / "three-gear-idler.toml"


def run_cli(*args, cwd=None, columns="60"):
    env = dict(os.environ, COLUMNS=columns, NO_COLOR="1")
    return subprocess.run([sys.executable, "-m", "geardyn", *args], capture_output=True, text=True,
                          timeout=300, env=env, cwd=cwd)


def assert_one_line_error(proc, *must_contain):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    for text in must_contain:
        assert text in lines[0], (text, lines[0])


# ------------------------------------------------------------------ conversions
def test_speed_follows_the_kinematics(locomotive):
    s = locomotive
    # the mesh frequency of z teeth at n rpm is z n / 60 Hz; omega is it over omega_n
    assert mesh_hz_per_1000rpm(s) == pytest.approx(49 * 1000 / 60, rel=1e-15)
    assert omega_from_rpm(s, 1000.0) == pytest.approx(2 * math.pi * 49 * 1000 / 60 / s.omega_n, rel=1e-14)
    # gear 4 (z = 21) turns 49/21 times as fast as gear 1 at the same mesh frequency
    w = 1.37
    assert rpm_from_omega(s, w, "4") == pytest.approx(rpm_from_omega(s, w, "1") * 49 / 21, rel=1e-14)
    assert rpm_from_omega(s, w, "2") == pytest.approx(rpm_from_omega(s, w, "1") * 49 / 44, rel=1e-14)


def test_gear_without_teeth_uses_equal_base_circle_speeds():
    s = geardyn.load(str(IDLER))
    t = s.train
    assert t.gear("3").teeth is None
    z = tooth_numbers(s)
    rb1, rb3 = t.gear("1").base_radius, t.gear("3").base_radius
    assert z["3"] == pytest.approx(23 * rb3 / rb1, rel=1e-14)
    w = 0.8
    # along the rigid rotation Rb1 theta1' = Rb3 theta3'
    assert rpm_from_omega(s, w, "3") * rb3 == pytest.approx(rpm_from_omega(s, w, "1") * rb1, rel=1e-14)


@pytest.mark.parametrize("gear", ["1", "2", "3", "4"])
def test_rpm_round_trip(locomotive, gear):
    rpm = np.array([1.0, 250.0, 733.88994, 1500.0, 12345.678])
    back = rpm_from_omega(locomotive, omega_from_rpm(locomotive, rpm, gear), gear)
    np.testing.assert_allclose(back, rpm, rtol=4e-16 * 4)
    w = np.array([0.05, 1.0, 3.1])
    np.testing.assert_allclose(omega_from_rpm(locomotive, rpm_from_omega(locomotive, w, gear), gear), w, rtol=2e-15)


def test_backlash_round_trip(locomotive):
    um = np.array([0.0, 1.0, 25.0, 50.0, 73.5])
    np.testing.assert_allclose(b_from_backlash_um(locomotive, um), um / 50.0, rtol=1e-15)   # b_c = 50 um
    np.testing.assert_allclose(backlash_um_from_b(locomotive, b_from_backlash_um(locomotive, um)), um, rtol=1e-15)
    assert engineering_axis(locomotive, "backlash-um", [50.0])[0] == "b"


def test_torque_scales_every_gear_and_keeps_the_balance(locomotive):
    s = locomotive
    g1 = s.train.gear("1")
    assert torque_nm(s) == pytest.approx(800.0, rel=1e-14)
    moved = operating_point(s, torque=500.0)
    assert torque_nm(moved) == pytest.approx(500.0, rel=1e-14)
    # f_m1 = T1 / (M1 omega_n^2 b_c Rb1), the paper's scaling written out
    assert moved["f_m1"] == pytest.approx(500.0 / (g1.mass * s.omega_n**2 * s.nominal_length * g1.base_radius),
                                          rel=1e-14)
    for g in "234":       # load shares kept
        assert torque_nm(moved, g) / 500.0 == pytest.approx(torque_nm(s, g) / 800.0, rel=1e-13)
    # given on an output gear: the input follows
    p = torque_params(s, 2 * torque_nm(s, "2"), gear="2")
    assert p["f_m1"] == pytest.approx(2 * s["f_m1"], rel=1e-14)
    # the static mesh load (K_v static) is proportional to the torque
    np.testing.assert_allclose(moved.static_mesh_loads(), s.static_mesh_loads() * 500 / 800, rtol=1e-9)


def test_bad_values_raise(locomotive, single_pair):
    with pytest.raises(GeardynInputError, match="must be > 0"):
        omega_from_rpm(locomotive, -10.0)
    with pytest.raises(GeardynInputError, match="must be > 0"):
        omega_from_rpm(locomotive, [100.0, 0.0])
    with pytest.raises(GeardynInputError, match="no such gear"):
        omega_from_rpm(locomotive, 100.0, gear="7")
    with pytest.raises(GeardynInputError, match="must be >= 0"):
        b_from_backlash_um(locomotive, -1.0)
    with pytest.raises(GeardynInputError, match="teeth"):
        omega_from_rpm(single_pair, 100.0)
    with pytest.raises(GeardynInputError, match="must be >= 0"):
        torque_params(locomotive, -5.0)


# ------------------------------------------------------------------ the CLI
@pytest.mark.parametrize("gear", [None, "4"])
def test_rpm_and_omega_runs_are_bit_identical(tmp_path, locomotive, gear):
    rpm = 1234.5
    w = float(omega_from_rpm(locomotive, rpm, gear))
    common = ["simulate", "--transient", "20", "--periods", "4", "--samples-per-period", "16"]
    extra = ["--gear", gear] if gear else []
    a = run_cli(*common, "--rpm", str(rpm), *extra, "-o", "a.nc", cwd=tmp_path)
    b = run_cli(*common, "--omega", repr(w), "-o", "b.nc", cwd=tmp_path)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    da, db = xr.load_dataset(tmp_path / "a.nc"), xr.load_dataset(tmp_path / "b.nc")
    assert da.attrs["omega"] == db.attrs["omega"] == w
    for name in ("x", "v", "kv", "poincare_x", "poincare_v", "kv_max", "lyapunov", "final_state"):
        assert np.array_equal(da[name].values, db[name].values, equal_nan=True), name
    assert (da["motion"].values == db["motion"].values).all()
    assert da.attrs["units_rpm_per_omega"] * w == pytest.approx(rpm, rel=1e-14)
    # the run is the same as the Python verb at that omega
    ref = geardyn.simulate(locomotive, omega=w, transient=20, periods=4, samples_per_period=16)
    assert np.array_equal(ref["x"].values, da["x"].values)


def test_torque_and_backlash_options_set_the_parameters(tmp_path, locomotive):
    proc = run_cli("simulate", "--rpm", "900", "--torque", "400", "--backlash-um", "20", "--transient", "10",
                   "--periods", "2", "-o", "run.nc", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ds = xr.load_dataset(tmp_path / "run.nc")
    assert ds.attrs["param_b_n2"] == pytest.approx(0.4, rel=1e-15)
    assert ds.attrs["param_f_m1"] == pytest.approx(locomotive["f_m1"] / 2, rel=1e-14)
    np.testing.assert_allclose(ds["backlash"].values, 0.4, rtol=1e-15)


def test_bifurcation_in_rpm_sweeps_the_converted_omegas(tmp_path, locomotive):
    proc = run_cli("bifurcation", "--param", "rpm", "--start", "400", "--stop", "800", "--num", "3",
                   "--direction", "up", "--transient-max", "32", "--samples", "8", "--max-period", "8", "-q",
                   "-o", "bif.nc", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ds = xr.load_dataset(tmp_path / "bif.nc")
    np.testing.assert_array_equal(ds["omega"].values, omega_from_rpm(locomotive, np.linspace(400, 800, 3)))
    np.testing.assert_allclose(ds["omega"].values * ds.attrs["units_rpm_per_omega"], [400, 600, 800], rtol=1e-14)


def test_info_prints_mesh_frequency_per_1000_rpm():
    proc = run_cli("info", "locomotive", columns="200")
    assert proc.returncode == 0, proc.stderr
    # 49 teeth: 49 * 1000 / 60 Hz, omega = 2 pi 816.667 / 3765.79
    assert "Mesh frequency per 1000 rpm of gear 1: 816.667 Hz (omega = 1.3626)" in proc.stdout
    row = next(line for line in proc.stdout.splitlines() if line.startswith("│ 4 "))
    assert "21" in row and "350" in row      # the fan gear: 21 teeth, 350 Hz per 1000 rpm


@pytest.mark.parametrize("args, text", [
    (["simulate", "--rpm", "1500", "--gear", "9"], ["--gear", "'9'", "no such gear"]),
    (["simulate", "--rpm", "-5"], ["--rpm", "-5", "must be > 0"]),
    (["simulate", "--rpm", "1500", "--omega", "1"], ["--rpm", "--omega", "conflicts"]),
    (["simulate", "--rpm", "1500", "--set", "omega=1"], ["omega", "--rpm", "conflicts"]),
    (["simulate", "--backlash-um", "20", "--set", "b=0.3"], ["--backlash-um", "conflicts"]),
    (["simulate", "--torque", "-1"], ["--torque", "must be >= 0"]),
    (["simulate", "--system", "single-pair", "--rpm", "100"], ["teeth", "rpm"]),
    (["bifurcation", "--param", "rpm", "--start", "500", "--stop", "900", "--num", "3", "--rpm", "700"],
     ["--rpm", "--param", "conflicts"]),
    (["bifurcation", "--param", "rpm", "--start", "-500", "--stop", "900", "--num", "3"],
     ["--start/--stop", "must be > 0"]),
    (["map", "--x", "rpm", "--x-range", "100", "900", "3", "--y", "omega"], ["--y", "must differ"]),
    (["continue", "--param", "rpm", "--start", "100", "--stop", "900", "--gear", "x"], ["--gear", "no such gear"]),
    (["basins", "--rpm", "0"], ["--rpm", "must be > 0"]),
    (["info", "--gear", "5", "--rpm", "100"], ["--gear", "no such gear"]),
    (["runup", "--rpm-start", "400", "--start", "0.3"], ["--rpm-start", "--start", "conflicts"]),
    (["runup", "--rpm-start", "-4"], ["--rpm-start", "must be > 0"]),
    (["runup", "--rpm-stop", "900", "--gear", "8"], ["--gear", "no such gear"]),
])
def test_bad_engineering_input_is_one_line(tmp_path, args, text):
    assert_one_line_error(run_cli(*args, cwd=tmp_path), *text)


def test_engineering_axes_convert_omega_to_rpm_and_x_to_um(tmp_path, locomotive):
    from geardyn import plots
    from geardyn.cli.common import save_engineering

    sweep = geardyn.bifurcation(locomotive, "omega", np.linspace(0.5, 0.7, 3), direction="up",
                                options=geardyn.SolverOptions(transient_max=16, samples=4, max_period=2))
    fig = plots.kv_max_diagram(sweep)
    save_engineering(fig, tmp_path / "kv.png", locomotive, gear="4")
    main = fig.axes[0]
    secondary = [c for a in fig.axes for c in a.child_axes]       # secondary axes are children of their axes
    rpm_axis = next(a for a in secondary if "rpm" in a.get_xlabel())
    assert rpm_axis.get_xlabel() == "gear 4 speed (rpm)"
    lo, hi = main.get_xlim()
    np.testing.assert_allclose(rpm_axis.get_xlim(), rpm_from_omega(locomotive, np.array([lo, hi]), "4"), rtol=1e-12)
    kn_axis = next(a for a in secondary if "kN" in a.get_ylabel())
    np.testing.assert_allclose(kn_axis.get_ylim(), np.array(main.get_ylim()) * 2.6e8 * 50e-6 / 1e3, rtol=1e-12)
    assert (tmp_path / "kv.png").stat().st_size > 5000


# ------------------------------------------------------------------ the Python verbs
def _same_numbers(a, b):
    """Every data variable and coordinate of two datasets equal, bit for bit."""
    assert sorted(a.variables) == sorted(b.variables)
    for name in a.variables:
        x, y = a[name].values, b[name].values
        if x.dtype.kind in "fc":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert np.array_equal(x.astype(str), y.astype(str)), name


SMALL = geardyn.SolverOptions(transient_max=16, samples=4, max_period=2)


@pytest.mark.parametrize("gear", [None, "4"])
def test_python_rpm_keyword_is_bit_identical_to_omega(locomotive, gear):
    w = float(omega_from_rpm(locomotive, 1234.5, gear))
    extra = {"gear": gear} if gear else {}
    a = geardyn.simulate(locomotive, rpm=1234.5, transient=10, periods=2, samples_per_period=16, **extra)
    b = geardyn.simulate(locomotive, omega=w, transient=10, periods=2, samples_per_period=16)
    assert a.attrs["omega"] == w
    _same_numbers(a, b)


def test_python_sweeps_in_engineering_units(locomotive):
    """bifurcation over rpm with torque= and backlash_um=, a map over (rpm, backlash_um):
    the same numbers as the dimensionless calls they convert to."""
    loaded = locomotive.with_params(**torque_params(locomotive, 600.0))
    rpms = np.array([400.0, 500.0])
    a = geardyn.bifurcation(locomotive, "rpm", rpms, "up", options=SMALL, gear="4", torque=600.0, backlash_um=30.0)
    b = geardyn.bifurcation(loaded, "omega", omega_from_rpm(locomotive, rpms, "4"), "up", options=SMALL, b=0.6)
    assert a.attrs["parameter"] == "omega"
    _same_numbers(a, b)
    a = geardyn.parameter_map(locomotive, options=SMALL, rpm=rpms, backlash_um=[20.0, 40.0], torque=600.0)
    b = geardyn.parameter_map(loaded, options=SMALL, omega=omega_from_rpm(locomotive, rpms), b=[0.4, 0.8])
    assert (a.attrs["x_parameter"], a.attrs["y_parameter"]) == ("omega", "b")      # x first, as given
    _same_numbers(a, b)


def test_python_orbits_runup_and_census_take_rpm(locomotive):
    w0, w1 = (float(omega_from_rpm(locomotive, r)) for r in (800.0, 820.0))
    _same_numbers(geardyn.continuation(locomotive, "rpm", 800.0, 820.0, max_points=3),
                  geardyn.continuation(locomotive, "omega", w0, w1, max_points=3))
    _same_numbers(geardyn.periodic_orbit(locomotive, rpm=800.0), geardyn.periodic_orbit(locomotive, omega=w0))
    loaded = locomotive.with_params(**torque_params(locomotive, 600.0))
    _same_numbers(geardyn.runup(locomotive, rpm_start=800.0, rpm_stop=820.0, rate=1e-3, settle=10, torque=600.0),
                  geardyn.runup(loaded, w0, w1, rate=1e-3, settle=10))
    _same_numbers(geardyn.attractors(locomotive, rpm=800.0, samples=4, confirm=0, backlash_um=40.0),
                  geardyn.attractors(locomotive, w0, samples=4, confirm=0, b=0.8))


@pytest.mark.parametrize("call, text", [
    (lambda s: geardyn.simulate(s, 1.0, rpm=1500.0), "rpm = 1500.0: conflicts with omega (1.0)"),
    (lambda s: geardyn.simulate(s, rpm=-5.0), "rpm = -5.0: must be > 0"),
    (lambda s: geardyn.simulate(s, rpm=900.0, gear="9"), "gear = '9': no such gear"),
    (lambda s: geardyn.simulate(s, backlash_um=20.0, b_n2=0.3), "backlash_um = 20.0: conflicts with b_n2"),
    (lambda s: geardyn.simulate(s, torque=100.0, f_m1=0.1), "torque = 100.0: conflicts with f_m1"),
    (lambda s: geardyn.simulate(s, rpm=[900.0, 1000.0]), "rpm = [900.0, 1000.0]: must be one number"),
    (lambda s: geardyn.bifurcation(s, "rpm", [400.0, 500.0], rpm=300.0),
     "rpm = 300.0: conflicts with the swept parameter 'rpm' (omega)"),
    (lambda s: geardyn.bifurcation(s, "backlash_um", [-1.0, 5.0]), "backlash_um = -1.0: must be >= 0"),
    (lambda s: geardyn.parameter_map(s, rpm=[400.0, 500.0], omega=[0.5, 0.6]), "rpm = 'an axis': conflicts with omega"),
    (lambda s: geardyn.periodic_orbit(s, 0.8, rpm=800.0), "rpm = 800.0: conflicts with omega (0.8)"),
    (lambda s: geardyn.runup(s, 0.5, rpm_start=400.0, rpm_stop=500.0), "rpm_start = 400.0: conflicts with omega_start"),
    (lambda s: geardyn.runup(s, rpm=400.0), "rpm = 400.0: a run-up has two speeds"),
    (lambda s: geardyn.attractors(geardyn.load("single-pair"), rpm=400.0), "teeth"),
])
def test_python_engineering_keywords_refuse_bad_input(locomotive, call, text):
    with pytest.raises(GeardynInputError) as err:
        call(locomotive)
    assert text in str(err.value), str(err.value)
    assert "\n" not in str(err.value)
