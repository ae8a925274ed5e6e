"""`geardyn continue` and the branch figure."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import geardyn
from geardyn.analysis.branches import continuation
from geardyn.cli import main
from geardyn.plots.branches import branch_diagram, _with_events


def test_cli_continue_writes_dataset_and_figure(tmp_path, capsys):
    out, fig = tmp_path / "branch.nc", tmp_path / "branch.png"
    with pytest.raises(SystemExit) as exit_info:
        main(["continue", "--system", "single-pair", "--start", "0.58", "--stop", "0.8", "--step", "0.02",
              "-o", str(out), "--plot", str(fig), "--set", "e_m2=0.1"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "SN" in text and "0.6177283" in text and "0.7557059" in text and "grazing" in text
    ds = xr.open_dataset(out)
    assert ds.attrs["parameter"] == "omega" and "multipliers_real" in ds
    assert sorted(ds["event_kind"].values) == ["SN", "SN", "grazing"]
    assert fig.stat().st_size > 10_000


@pytest.mark.parametrize("args, message", [
    (["--param", "speed"], "parameter = 'speed'"),
    (["--stop", "0.6"], "stop = 0.6"),
    (["--plot", "x.gif"], "suffix"),
    (["--period", "0"], "period = 0"),
])
def test_cli_bad_input_is_one_line(args, message, capsys):
    base = ["continue", "--system", "single-pair", "--start", "0.6", "--stop", "0.7"]
    opts = dict(zip(base[1::2], base[2::2]))
    for k, v in zip(args[::2], args[1::2]):
        opts[k] = v
    argv = ["continue"] + [x for kv in opts.items() for x in kv]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) <= 2


def test_figure_changes_style_exactly_at_the_fold(single_pair, tmp_path):
    ds = continuation(single_pair, "omega", 0.58, 0.8, step=0.02, events=("SN",))
    p, y, stable = _with_events(ds, "omega", "section", "12")
    k = int(np.flatnonzero(p == ds["event_value"].values[0])[0])
    # the SN point is the junction: stable before it, unstable from it on (or the reverse)
    assert stable[k - 1] != stable[k + 1]
    fig = branch_diagram(ds, path=tmp_path / "b.svg")
    ax = fig.axes[0]
    styles = {line.get_linestyle() for line in ax.get_lines() if len(line.get_xdata()) > 1}
    assert "-" in styles and "--" in styles


def test_boundary_curve_over_a_motion_map(single_pair, tmp_path):
    from geardyn.analysis.branches import bifurcation_curve
    from geardyn.plots.branches import motion_map_with_curves

    system = single_pair.with_params(eps_n2=0.0)
    opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    pm = geardyn.parameter_map(system, options=opts, omega=np.linspace(0.66, 0.74, 5), e_m2=[0.1, 0.11])
    branch = continuation(system, "omega", 0.6, 0.72, events=("grazing",))
    curve = bifurcation_curve(system, branch, 0, parameters=("omega", "e_m2"), values=[0.1, 0.11])
    fig = motion_map_with_curves(pm, [curve], pair="12", path=tmp_path / "map.png")
    ax = fig.axes[0]
    drawn = [line for line in ax.get_lines() if np.allclose(line.get_xdata(), curve["omega"].values)]
    assert len(drawn) == 2                           # white halo and the curve itself
    np.testing.assert_allclose(drawn[1].get_ydata(), curve["e_m2"].values)
    assert drawn[1].get_ydata()[0] == pytest.approx(0.1) and drawn[1].get_ydata()[-1] == pytest.approx(0.11)
    assert (tmp_path / "map.png").stat().st_size > 10_000


def test_no_orbit_at_the_start(single_pair, capsys, monkeypatch):
    """Newton from a wild guess fails: ShootingError from the API, one line and exit 1 from the CLI."""
    from geardyn.analysis import branches
    from geardyn.analysis.orbits import ShootingError

    with pytest.raises(ShootingError, match="no periodic orbit"):
        continuation(single_pair, "omega", 0.5, 0.6, guess=[40.0, -300.0], options={"max_iterations": 2})
    def fail(*args, **kwargs):
        raise ShootingError("no periodic orbit of period 1 found at omega = 0.5")
    monkeypatch.setattr(branches, "continuation", fail)
    with pytest.raises(SystemExit) as exit_info:
        main(["continue", "--system", "single-pair", "--start", "0.5", "--stop", "0.6"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 1 and "no periodic orbit" in err and "Traceback" not in err


def test_cli_continue_reports_a_branch_the_corrector_gave_up(tmp_path, capsys):
    """A first step of 0.2 that the corrector cannot follow, with no room to halve it
    (min_step 0.15): the branch ends at its start with end_status not_converged, said so."""
    out = tmp_path / "short.nc"
    with pytest.raises(SystemExit) as exit_info:
        main(["continue", "--system", "single-pair", "--start", "0.58", "--stop", "0.8", "--step", "0.2",
              "--max-step", "0.2", "--min-step", "0.15", "-o", str(out), "-q"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "ended early: not_converged" in text and "step below min_step" in text
    ds = xr.open_dataset(out)
    assert ds.attrs["end_status"] == "not_converged" and ds["status"].values.tolist() == ["ok"]
