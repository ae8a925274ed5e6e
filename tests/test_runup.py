"""Run-up and run-down (issue 14, item 3).

- The ramp's segments carry the mesh angle exactly: at every boundary the integral of the
  linear ramp equals 2 pi n k.
- As the segments shrink the chain converges to the continuous ramp (SciPy DOP853 on the
  equations with theta(tau) = omega_0 tau + rate tau^2 / 2); the reduced form, with its
  boundary correction of x', gives the full form's numbers.
- A slow run-up follows the stationary up-sweep's branch (K_vmax at the sweep's points)
  and jumps where the up-sweep jumps; a run-down likewise with the down-sweep.
- The dataset has units; bad input is one line; the CLI writes the dataset and the figure.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

import geardyn
from geardyn.analysis.runup import ramp_schedule, runup, spectrogram
from geardyn.cli import app
from geardyn.errors import GeardynInputError
from geardyn.integrate import run_fixed
from geardyn.model.states import initial_state
from oracle import NumpyModel

ISSUE = dict(xi_n2=0.05, eps_n2=0, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1)     # as tests/test_basins.py


@pytest.mark.parametrize("start,stop,n", [(0.3, 0.9, 1), (0.9, 0.3, 1), (0.5, 1.7, 3), (2.0, 1.2, 2)])
def test_the_mesh_angle_is_exact_at_every_segment_boundary(start, stop, n):
    rate = 3e-4
    w, tau = ramp_schedule(start, stop, rate, n)
    sign = 1.0 if stop > start else -1.0
    boundaries = np.append(tau[1:], tau[-1] + 2 * np.pi * n / w[-1])
    theta = start * boundaries + sign * rate * boundaries**2 / 2
    np.testing.assert_allclose(theta, 2 * np.pi * n * np.arange(1, len(w) + 1), rtol=1e-12)
    # the segments' frequencies are the ramp at their midpoints, and cover the range
    np.testing.assert_allclose(w, start + sign * rate * (tau + np.pi * n / w), rtol=1e-12)
    assert sign * (w[-1] - stop) > -rate * 2 * np.pi * n / w[-1]
    assert sign * (start + sign * rate * boundaries[-1] - stop) >= 0


@pytest.fixture(scope="module")
def ramp_reference():
    """A contact-branch ramp 0.6 -> 0.66 with stiffness variation and a TE phase, and SciPy's answer."""
    s = geardyn.load("single-pair").with_params(xi_n2=0.05, eps_n2=0.1, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1,
                                                psi_n2=0.7)
    w0, w1, rate = 0.6, 0.66, 2e-4
    start = {}
    for form in ("full", "reduced"):
        cs = s.with_params(omega=w0).compile(form)
        start[form] = run_fixed(cs, cs.column[:, None], initial_state(s.with_params(omega=w0), form)[:, None],
                                150, 512).state[:, 0]
    model = NumpyModel(s.compile("full"))

    def at(tau):            # the oracle at the continuous ramp's frequency and mesh angle
        model.omega = w0 + rate * tau
        return (w0 * tau + rate * tau**2 / 2) / model.omega

    sol = solve_ivp(lambda t, y: model(at(t), y), (0, 330.0), start["full"], method="DOP853", rtol=1e-11,
                    atol=1e-12, dense_output=True)

    def x_ref(taus):
        return np.array([model.mesh(at(t), sol.sol(t))[0][0] for t in taus])

    return s, (w0, w1, rate), start, x_ref


def test_segments_converge_to_the_continuous_ramp(ramp_reference):
    s, (w0, w1, rate), start, x_ref = ramp_reference
    errors = {}
    for form in ("full", "reduced"):
        for n in (4, 2, 1):
            ds = runup(s, w0, w1, rate, periods_per_segment=n, form=form, settle=0, state=start[form],
                       resolution=0.02, windows=2)
            tau, x = ds["series_tau"].values, ds["series_x"].values[:, 0]
            keep = tau <= 320.0
            errors[form, n] = float(np.max(np.abs(x[keep] - x_ref(tau[keep]))))
            if form == "reduced":
                assert errors[form, n] == pytest.approx(errors["full", n], rel=1e-6)
    # first order or better in the segment length, and small against the response (x varies by 0.04)
    assert errors["full", 1] < errors["full", 2] / 1.8 and errors["full", 2] < errors["full", 4] / 1.8
    assert errors["full", 1] < 3e-4


@pytest.fixture(scope="module")
def pair():
    return geardyn.load("single-pair").with_params(**ISSUE)


@pytest.fixture(scope="module")
def stationary(pair):
    return geardyn.bifurcation(pair, "omega", np.round(np.linspace(0.6, 0.95, 15), 6), "both")


def _jump(sweep, direction):
    """(last point before, first point after) the largest K_vmax step of a sweep direction, in omega order."""
    d = sweep.sel(direction=direction)
    w, kv = d["omega"].values, d["kv_max"].values[:, 0]
    k = int(np.argmax(np.abs(np.diff(kv))))
    return w[k], w[k + 1], w, kv


@pytest.mark.parametrize("direction", ["up", "down"])
def test_a_slow_ramp_follows_the_sweep_branch_and_jumps_at_its_jump(pair, stationary, direction):
    lo, hi, w_sweep, kv_sweep = _jump(stationary, direction)
    ends = (0.6, 0.95) if direction == "up" else (0.95, 0.6)
    ds = runup(pair, *ends, rate=2e-5, windows=8)
    assert ds.attrs["status"] == "ok" and ds.attrs["direction"] == direction
    w, kv = ds["omega"].values, ds["kv_max"].values[:, 0]
    order = np.argsort(w)
    # on the branch the ramp left from, before the jump: the stationary K_vmax to 0.3 %
    before = w_sweep <= lo if direction == "up" else w_sweep >= hi
    np.testing.assert_allclose(np.interp(w_sweep[before], w[order], kv[order]), kv_sweep[before], rtol=3e-3)
    # the ramp's jump: where K_vmax first crosses halfway between the sweep's values on either
    # side of its jump, between the sweep's two points (a ramp passes a fold a little late:
    # allowance 0.01), and steep (half the step within 0.01 in omega)
    k_lo, k_hi = int(np.flatnonzero(w_sweep == lo)[0]), int(np.flatnonzero(w_sweep == hi)[0])
    half = 0.5 * (kv_sweep[k_lo] + kv_sweep[k_hi])
    rising = kv_sweep[k_hi] > kv_sweep[k_lo] if direction == "up" else kv_sweep[k_lo] > kv_sweep[k_hi]
    crossed = np.flatnonzero(kv > half) if rising else np.flatnonzero(kv < half)
    at = w[crossed[0]]
    if direction == "up":
        assert lo < at < hi + 0.01
    else:
        assert lo - 0.01 < at < hi
    near = np.abs(w - at) <= 0.005
    assert np.ptp(kv[near]) > 0.5 * abs(kv_sweep[k_hi] - kv_sweep[k_lo])
    # after it, the other branch (the sweep's value past the jump, at its end point)
    end = w_sweep[-1] if direction == "up" else w_sweep[0]
    assert np.interp(end, w[order], kv[order]) == pytest.approx(kv_sweep[-1 if direction == "up" else 0], rel=5e-3)


def test_dataset_units_impacts_per_revolution_and_spectra():
    loco = geardyn.load("locomotive")
    ds = runup(loco, 0.9, 0.95, rate=1e-3, periods_per_segment=2, settle=50, windows=4)
    for name in [n for n in ds.data_vars if n != "status"] + ["omega", "rpm", "series_tau", "frequency",
                                                               "frequency_hz"]:     # status: a label, no units
        assert "units" in ds[name].attrs, name
    assert set(ds["status"].values.tolist()) == {"ok"}
    teeth = loco.train.gear(loco.train.mesh(loco.train.reference_mesh).gear_a).teeth
    assert ds.attrs["input_teeth"] == teeth > 0
    np.testing.assert_array_equal(ds["impacts_drive_per_rev"].values, ds["impacts_drive"].values / 2 * teeth)
    np.testing.assert_allclose(ds["rpm"].values, ds["omega"].values * ds.attrs["phys_nominal_length"] * 0
                               + ds["omega"].values * geardyn.model.describe.engineering_units(loco)
                               ["input_rpm_per_omega"], rtol=1e-12)
    assert ds.attrs["rate_rad_per_s2"] == pytest.approx(1e-3 * loco.omega_n**2)
    # envelope brackets the series, K_v extremes are those of the segment
    seg = np.searchsorted(ds["tau_start"].values, ds["series_tau"].values, side="right") - 1
    for j in range(ds.sizes["pair"]):
        x = ds["series_x"].values[:, j]
        assert (x <= ds["x_max"].values[seg, j] + 1e-12).all() and (x >= ds["x_min"].values[seg, j] - 1e-12).all()


def test_the_spectrogram_measures_amplitude_and_frequency():
    tau = np.cumsum(np.full(20000, 0.05) * (1 + 0.3 * np.sin(np.arange(20000) / 700)))   # nonuniform samples
    values = 0.2 * np.cos(1.3 * tau) + 0.05 * np.cos(3.1 * tau)
    centres, freq, amp = spectrogram(tau, values, 150.0, 5, 0.04)
    for row in amp:
        k1 = np.argmin(np.abs(freq - 1.3))
        k3 = np.argmin(np.abs(freq - 3.1))
        assert row[k1 - 2: k1 + 3].max() == pytest.approx(0.2, rel=0.05)
        assert row[k3 - 2: k3 + 3].max() == pytest.approx(0.05, rel=0.05)
    assert (np.diff(centres) > 0).all()


@pytest.mark.parametrize("kwargs,message", [
    (dict(rate=0.0), "rate = 0.0: must be > 0"),
    (dict(rate=float("nan")), "rate = nan"),
    (dict(omega_stop=0.5), "must differ from omega_start"),
    (dict(omega_start=-1.0), "omega_start = -1.0"),
    (dict(periods_per_segment=0), "periods_per_segment = 0"),
    (dict(samples_per_period=2), "samples_per_period = 2"),
    (dict(form="eq11"), "form = 'eq11'"),
    (dict(rate=1e-12), "segments"),
    (dict(omega_stop=0.001, rate=0.1), "too fast"),
    (dict(spectrum_window=-3.0), "spectrum_window = -3.0"),
    (dict(windows=0), "windows = 0"),
])
def test_bad_runup_input_is_one_line(pair, kwargs, message):
    args = dict(omega_start=0.5, omega_stop=0.6, rate=1e-3)
    args.update(kwargs)
    with pytest.raises(GeardynInputError, match=message) as info:
        runup(pair, **args)
    assert "\n" not in str(info.value)


def test_cli_runup_writes_the_dataset_and_the_figure(tmp_path):
    out, fig = tmp_path / "r.nc", tmp_path / "r.png"
    sets = sum((["--set", f"{k}={v}"] for k, v in ISSUE.items()), [])
    result = CliRunner().invoke(app, ["runup", "--system", "single-pair", "--start", "0.8", "--stop", "0.86",
                                      "--rate", "1e-4", "--settle", "50", "-o", str(out), "--plot", str(fig),
                                      "--quiet", *sets])
    assert result.exit_code == 0, result.output
    assert "run-up omega 0.8 -> 0.86" in result.output
    ds = xr.open_dataset(out)
    assert ds.attrs["kind"] == "runup" and ds["kv_max"].attrs["units"] == "1"
    assert fig.stat().st_size > 10_000
    env = dict(os.environ, COLUMNS="60", NO_COLOR="1")
    for args, text in ((["--rate", "-1"], "--rate = -1.0: must be > 0"),
                       (["--start", "0.5", "--stop", "0.5"], "--stop = 0.5: must differ"),
                       (["--quantity", "v"], "--quantity = 'v'")):
        bad = subprocess.run([sys.executable, "-m", "geardyn", "runup", "--system", "single-pair", *args],
                             capture_output=True, text=True, timeout=120, env=env)
        assert bad.returncode == 2 and "Traceback" not in bad.stderr
        assert len(bad.stderr.splitlines()) == 1 and text in bad.stderr, bad.stderr


def test_cli_runup_shows_a_progress_bar(tmp_path):
    """Without --quiet the ramp reports its segments on a rich progress bar (stderr)."""
    env = dict(os.environ, COLUMNS="120", NO_COLOR="1")
    proc = subprocess.run([sys.executable, "-m", "geardyn", "runup", "--system", "single-pair", "--start", "0.8",
                           "--stop", "0.81", "--rate", "1e-3", "--settle", "10"], capture_output=True, text=True,
                          timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "run-up" in proc.stderr and "segments/s" in proc.stderr, proc.stderr
    from geardyn.analysis.runup import ramp_schedule

    n = len(ramp_schedule(0.8, 0.81, 1e-3, 1)[0])
    assert f"{n}/{n}" in proc.stderr                     # every segment counted


def test_engineering_axes_put_hertz_beside_the_campbell_diagram(tmp_path, monkeypatch):
    """--engineering-axes on a run-up: the Campbell diagram's dimensionless frequency gets a
    hertz axis, f = nu omega_n / (2 pi) with omega_n the system's time scale (tau = omega_n t)."""
    import math

    import geardyn.cli.runup as cli_runup

    figures = []
    real = cli_runup.save_engineering
    monkeypatch.setattr(cli_runup, "save_engineering", lambda fig, *a, **k: (figures.append(fig), real(fig, *a, **k)))
    sets = sum((["--set", f"{k}={v}"] for k, v in ISSUE.items()), [])
    result = CliRunner().invoke(app, ["runup", "--system", "single-pair", "--start", "0.8", "--stop", "0.86",
                                      "--rate", "1e-3", "--settle", "20", "-o", str(tmp_path / "r.nc"),
                                      "--plot", str(tmp_path / "r.png"), "--engineering-axes", "--quiet", *sets])
    assert result.exit_code == 0, result.output
    (fig,) = figures
    campbell = [ax for ax in fig.axes if ax.get_ylabel() == r"frequency / $\omega_n$"][0]
    (hertz,) = [c for c in campbell.child_axes if c.get_ylabel() == "frequency (Hz)"]
    hz_per_unit = geardyn.load("single-pair").omega_n / (2 * math.pi)
    assert hz_per_unit > 10                                  # a physical gear pair: hundreds of Hz
    np.testing.assert_allclose(hertz.get_ylim(), np.array(campbell.get_ylim()) * hz_per_unit, rtol=1e-12)
    # without the flag, no hertz axis
    from geardyn.plots.runup import runup_figure

    plain = runup_figure(xr.load_dataset(tmp_path / "r.nc"))
    assert not [c for ax in plain.axes for c in ax.child_axes if c.get_ylabel() == "frequency (Hz)"]
