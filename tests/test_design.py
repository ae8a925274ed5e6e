"""Backlash design chart (geardyn.sweeps.design, `geardyn design`).

Truth: the parameter map's own labels. A point is safe exactly when, on every mesh and
direction, the n-p-q label (parsed here from the string) is periodic with n <= 8 and q = 0
(no back-flank impact) and K_vmax is below the limit; the chart must agree point by point,
and its map must be the very map parameter_map computes on the converted axes.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import geardyn
from geardyn import GeardynInputError
from geardyn.sweeps.design import design_map, recommended_range
from geardyn.units import b_from_backlash_um, omega_from_rpm

RPM = np.array([150.0, 300.0, 450.0, 600.0])
UM = np.array([10.0, 30.0, 50.0])
OPTS = dict(transient_max=64, max_period=16, record_min=8, samples=16)
LIMIT = 1.0


@pytest.fixture(scope="module")
def chart():
    opts = geardyn.SolverOptions(**OPTS)
    return design_map("locomotive", rpm=RPM, backlash_um=UM, kv_limit=LIMIT, direction="up", options=opts)


def label_safe(label: str) -> bool:
    """Safe by the printed n-p-q label alone: periodic, n <= 8, no back-flank impact."""
    parts = label.split("-")
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        return False                      # chaos, QP, long-period, aperiodic, diverged, ...
    n, _, q = (int(p) for p in parts)
    return n <= 8 and q == 0


def test_safe_region_agrees_with_the_map_labels(chart):
    d, pm = chart
    n_safe = 0
    for i, um in enumerate(UM):
        for j, rpm in enumerate(RPM):
            cell = pm.sel(b=d["b"].values[i], omega=d["omega"].values[j], direction="up")
            want = all(label_safe(str(lab)) for lab in cell["motion"].values) \
                and bool((cell["kv_max"].values < LIMIT).all())
            assert bool(d["safe"].values[i, j]) == want, (um, rpm, cell["motion"].values, cell["kv_max"].values)
            n_safe += want
    # the grid is not trivial: both safe and unsafe points, for more than one reason
    assert 0 < n_safe < d["safe"].size
    assert d["back_impact"].values.any()
    row = d["safe"].values.all(axis=1)
    np.testing.assert_array_equal(d["row_safe"].values, row)
    rec = recommended_range(UM, row)
    if rec is None:
        assert np.isnan(d.attrs["recommended_min_um"])
    else:
        assert (d.attrs["recommended_min_um"], d.attrs["recommended_max_um"]) == rec


def test_the_chart_reuses_the_parameter_map(chart):
    d, pm = chart
    s = geardyn.load("locomotive")
    np.testing.assert_array_equal(pm["omega"].values, omega_from_rpm(s, RPM))
    np.testing.assert_array_equal(pm["b"].values, b_from_backlash_um(s, UM))
    ref = geardyn.parameter_map(s, omega=omega_from_rpm(s, RPM), b=b_from_backlash_um(s, UM), direction="up",
                                options=geardyn.SolverOptions(**OPTS))
    np.testing.assert_array_equal(ref["kv_max"].values, pm["kv_max"].values)
    assert (ref["motion"].values == pm["motion"].values).all()


def test_recommended_range_is_the_longest_safe_run():
    um = np.arange(10.0, 80.0, 10.0)
    assert recommended_range(um, np.array([1, 1, 0, 1, 1, 1, 0], bool)) == (40.0, 60.0)
    assert recommended_range(um, np.array([0, 1, 1, 0, 1, 1, 0], bool)) == (20.0, 30.0)   # tie: less play
    assert recommended_range(um, np.zeros(7, bool)) is None
    assert recommended_range(um, np.ones(7, bool)) == (10.0, 70.0)


def test_bad_input_raises():
    with pytest.raises(GeardynInputError, match="kv_limit"):
        geardyn.backlash_design("locomotive", rpm=[100.0], backlash_um=[10.0], kv_limit=0)
    with pytest.raises(GeardynInputError, match="rpm"):
        geardyn.backlash_design("locomotive", rpm=[300.0, 100.0], backlash_um=[10.0])
    with pytest.raises(GeardynInputError, match="backlash_um"):
        geardyn.backlash_design("locomotive", rpm=[100.0], backlash_um=[-10.0])
    with pytest.raises(GeardynInputError, match="teeth"):
        geardyn.backlash_design("single-pair", rpm=[100.0], backlash_um=[10.0])


def test_cli_design_writes_chart_and_summaries(tmp_path):
    env = dict(os.environ, COLUMNS="160", NO_COLOR="1")
    run = lambda *a: subprocess.run([sys.executable, "-m", "geardyn", *a], capture_output=True, text=True,
                                    cwd=tmp_path, env=env, timeout=600)
    p = run("design", "--rpm-range", "150", "450", "3", "--backlash-range", "30", "50", "2", "--torque", "800",
            "--kv-limit", "1.0", "--direction", "up", "--transient-max", "64", "--max-period", "16",
            "--samples", "16", "-q", "-o", "d.nc", "--plot", "chart.png", "--summary", "s.html")
    assert p.returncode == 0, p.stderr
    assert "recommended half backlash" in p.stdout or "no backlash in the range" in p.stdout
    d = xr.load_dataset(tmp_path / "d.nc")
    assert d["safe"].dims == ("backlash_um", "rpm")
    np.testing.assert_array_equal(d["rpm"].values, [150.0, 300.0, 450.0])
    page = (tmp_path / "s.html").read_text()
    assert "data:image/png;base64," in page and "Backlash design chart" in page
    assert (tmp_path / "chart.png").stat().st_size > 10_000
    p = run("design", "--rpm-range", "150", "450", "3", "--backlash-range", "30", "50", "2", "--direction", "up",
            "--transient-max", "64", "--max-period", "16", "--samples", "16", "-q", "--summary", "s.pdf")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "s.pdf").read_bytes()[:5] == b"%PDF-"
    # bad input: one line, exit 2, nothing computed
    for args, text in ((["--rpm-range", "150", "450", "3", "--backlash-range", "30", "50", "2", "--gear", "z"],
                        "--gear"),
                       (["--rpm-range", "-150", "450", "3", "--backlash-range", "30", "50", "2"], "must be > 0"),
                       (["--rpm-range", "150", "450", "3", "--backlash-range", "30", "50", "2", "--summary", "x.txt"],
                        "--summary"),
                       (["--rpm-range", "150", "450", "3", "--backlash-range", "30", "50", "2", "--set", "b=0.3"],
                        "conflicts")):
        p = run("design", *args)
        assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and text in p.stderr, p.stderr
