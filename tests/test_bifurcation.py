"""Bifurcation sweeps by continuation: hysteresis of the softening primary resonance,
early termination, diverging points."""

from __future__ import annotations

import numpy as np
import pytest

from geardyn.analysis.attractor import SolverConfig
from geardyn.analysis.hysteresis import coexistence_intervals
from geardyn.analysis.simulate import simulate
from geardyn.errors import GeardynInputError
from geardyn.sweeps.bifurcation import bifurcation, motion_intervals

CONFIG = SolverConfig(samples=16, max_period=16)
VALUES = np.linspace(0.6, 1.2, 25)


@pytest.fixture(scope="module")
def resonance_sweep(single_pair):
    return bifurcation(single_pair, "omega", VALUES, "both", config=CONFIG)


def test_sweep_dataset_layout(resonance_sweep):
    ds = resonance_sweep
    assert ds["direction"].values.tolist() == ["up", "down"]
    np.testing.assert_allclose(ds["omega"].values, VALUES)
    assert ds["motion"].dims == ("direction", "omega", "pair")
    assert ds["poincare_x"].shape == (2, 25, 1, 16)
    assert (ds["status"].values == "ok").all()
    assert ds.attrs["parameter"] == "omega" and ds.attrs["kind"] == "bifurcation"


def test_softening_jump_up_and_down_at_different_frequencies(resonance_sweep):
    """The impacting (separating) branch of the primary resonance bends to lower
    frequencies: sweeping up the teeth stay in contact until a jump at omega_up;
    sweeping down the impacting motion survives down to omega_down < omega_up.
    The branches are told apart by sigma_n x: near the static deflection 1.1 in
    contact, far below it on the impacting branch."""
    ds = resonance_sweep.sel(pair="12")
    x_up = ds["poincare_x"].sel(direction="up").values[:, 0]
    x_down = ds["poincare_x"].sel(direction="down").values[:, 0]
    up = ds["motion"].sel(direction="up").values
    down = ds["motion"].sel(direction="down").values
    assert up[0] == down[0] == "1-0-0" and up[-1] == down[-1] == "1-1-0"
    # exactly one jump per direction, of more than 0.3 in sigma_n x
    jumps_up = np.flatnonzero(np.abs(np.diff(x_up)) > 0.3)
    jumps_down = np.flatnonzero(np.abs(np.diff(x_down)) > 0.3)
    assert len(jumps_up) == 1 and len(jumps_down) == 1
    assert np.abs(np.diff(x_up)).max() == pytest.approx(np.abs(np.diff(x_up))[jumps_up[0]])
    k_up, k_down = jumps_up[0] + 1, jumps_down[0] + 1        # first point past the jump, in omega order
    up_jump, down_jump = VALUES[k_up], VALUES[k_down]
    assert down_jump < up_jump - 0.1
    assert 0.6 < down_jump and up_jump < 1.0
    # contact branch before the jump going up, impacting branch after; and the same
    # impacting branch reaches further down when sweeping down
    assert (x_up[:k_up] > 1.1).all() and (x_up[k_up:] < 0.95).all()
    assert (x_down[:k_down] > 1.1).all() and (x_down[k_down:] < 0.95).all()
    assert (up[:k_up - 1] == "1-0-0").all() and (up[k_up:] == "1-1-0").all()
    assert (down[:k_down] == "1-0-0").all() and (down[k_down:] == "1-1-0").all()
    # K_vmax jumps with it
    kv_up = ds["kv_max"].sel(direction="up").values
    assert kv_up[k_up] > 1.4 * kv_up[k_up - 1]


def test_coexistence_interval(resonance_sweep):
    ds = resonance_sweep
    assert ds.sizes["interval"] == 1
    start, end = float(ds["coexistence_start"][0]), float(ds["coexistence_end"][0])
    assert VALUES[0] < start < end < VALUES[-1]
    assert str(ds["coexistence_pair"].values[0]) == "12"
    assert (str(ds["coexistence_up"].values[0]), str(ds["coexistence_down"].values[0])) == ("1-0-0", "1-1-0")
    inside = (VALUES >= start - 1e-12) & (VALUES <= end + 1e-12)
    up = ds["poincare_x"].sel(direction="up", pair="12").values[:, 0]
    down = ds["poincare_x"].sel(direction="down", pair="12").values[:, 0]
    assert np.abs(up - down)[inside].min() > 0.3         # two different motions throughout
    assert np.abs(up - down)[~inside].max() < 1e-3       # one motion outside
    assert (up[inside] > 1.1).all() and (down[inside] < 0.95).all()
    # the interval is exactly the stretch between the two jumps
    assert start == pytest.approx(VALUES[np.flatnonzero(np.abs(np.diff(down)) > 0.3)[0] + 1])
    assert end == pytest.approx(VALUES[np.flatnonzero(np.abs(np.diff(up)) > 0.3)[0]])


def test_coexistence_is_real(resonance_sweep, single_pair):
    """Independent of the sweep: at omega = 0.7 two initial states of the same system
    settle on the two attractors the up and down sweeps report."""
    ds = resonance_sweep.sel(pair="12", omega=0.7)
    contact = simulate(single_pair, 0.7, transient=200, periods=16, state=[1.1, -1.0])
    impacting = simulate(single_pair, 0.7, transient=200, periods=16, state=[1.1, -1.5])
    assert contact["motion"].values.tolist() == ["1-0-0"]
    assert impacting["motion"].values.tolist() == ["1-1-0"]
    assert float(ds["poincare_x"].sel(direction="up")[0]) == pytest.approx(
        float(contact["poincare_x"][0, -1]), abs=1e-3)
    assert float(ds["poincare_x"].sel(direction="down")[0]) == pytest.approx(
        float(impacting["poincare_x"][0, -1]), abs=1e-3)


def test_motion_intervals(resonance_sweep):
    intervals = motion_intervals(resonance_sweep, "12", "up")
    assert [label for *_, label in intervals] == ["1-0-0", "1-1-0"]
    assert intervals[0][0] == VALUES[0] and intervals[-1][1] == VALUES[-1]
    assert intervals[0][1] < intervals[1][0]


def test_early_termination_changes_no_classification(single_pair):
    values = np.linspace(0.6, 1.2, 9)
    short = SolverConfig(samples=16, max_period=16, transient_max=128)
    full = SolverConfig(samples=16, max_period=16, transient_max=128, early_stop=False)
    a = bifurcation(single_pair, "omega", values, "both", config=short)
    b = bifurcation(single_pair, "omega", values, "both", config=full)
    assert (b["transient_periods"].values == 128).all()
    assert (a["transient_periods"].values < 128).any()
    np.testing.assert_array_equal(a["motion"].values, b["motion"].values)
    np.testing.assert_array_equal(a["period"].values, b["period"].values)
    np.testing.assert_allclose(a["poincare_x"].values, b["poincare_x"].values, atol=1e-4)
    np.testing.assert_allclose(a["kv_max"].values, b["kv_max"].values, rtol=1e-4)
    # the softening hysteresis is in this coarse sweep too, and in both
    assert a.sizes["interval"] == b.sizes["interval"] == 1


def test_diverging_points_are_flagged_and_the_sweep_continues(single_pair):
    """eps = 0.9 > 4 zeta with no backlash: x'' + 0.1 x' + (1 + 0.9 cos(omega tau)) x is
    parametrically unstable near omega = 2 (and 1) and grows without bound; omega = 0.5
    and 3.5 are stable."""
    values = [0.5, 1.0, 1.95, 2.0, 2.05, 3.5]
    ds = bifurcation(single_pair, "omega", values, "both", config=CONFIG, b=0, eps_n2=0.9)
    expected = ["ok", "diverged", "diverged", "diverged", "diverged", "ok"]
    for direction in ("up", "down"):
        d = ds.sel(direction=direction, pair="12")
        assert d["status"].values.tolist() == expected
        assert d["motion"].values.tolist() == ["1-0-0", *["diverged"] * 4, "1-0-0"]
        assert d["impact_state"].values.tolist() == [0, -1, -1, -1, -1, 0]
        assert np.isnan(d["kv_max"].values[1:5]).all() and np.isfinite(d["kv_max"].values[[0, 5]]).all()
        assert np.isnan(d["lyapunov"].values[1:5]).all()
    # after a diverged point the chain restarts from the static state: the up sweep's
    # last point is the same attractor as the down sweep's first
    x = ds["poincare_x"].sel(pair="12", omega=3.5).values[:, 0]
    assert x[0] == pytest.approx(x[1], abs=1e-6)
    assert ds.sizes["interval"] == 0                   # diverged points are not coexistence
    # the instability is real: the Floquet multiplier of the linear ODE at omega = 2 exceeds 1
    from scipy.integrate import solve_ivp

    period = np.pi
    monodromy = np.column_stack([solve_ivp(lambda t, y: [y[1], -0.1 * y[1] - (1 + 0.9 * np.cos(2 * t)) * y[0]],
                                           (0, period), e, rtol=1e-10, atol=1e-12).y[:, -1]
                                 for e in ([1.0, 0.0], [0.0, 1.0])])
    assert np.abs(np.linalg.eigvals(monodromy)).max() > 1.5


def test_the_backlash_variable_follows_a_backlash_sweep(resonance_sweep, single_pair):
    """backlash per value of a b sweep (each value's compiled mesh gap), one value for an omega sweep."""
    assert resonance_sweep["backlash"].dims == ("pair",) and float(resonance_sweep["backlash"][0]) == 1.0
    values = [0.25, 0.5]
    ds = bifurcation(single_pair.with_params(omega=0.5), "b", values, "up", config=CONFIG)
    assert ds["backlash"].dims == ("b", "pair")
    gaps = [single_pair.with_params(b=v).compile("reduced").get("mesh_gap")[0] for v in values]
    assert ds["backlash"].values[:, 0].tolist() == gaps == values


def test_single_direction_and_bad_values(single_pair):
    ds = bifurcation(single_pair, "omega", [0.5, 0.4], "down", config=CONFIG)
    assert ds["direction"].values.tolist() == ["down"]
    np.testing.assert_allclose(ds["omega"].values, [0.4, 0.5])        # stored sorted
    assert ds.sizes["interval"] == 0
    with pytest.raises(GeardynInputError, match="must not repeat"):
        bifurcation(single_pair, "omega", [0.5, 0.5], "up", config=CONFIG)
    with pytest.raises(GeardynInputError, match="unknown"):
        bifurcation(single_pair, "zeta", [0.5], "up", config=CONFIG)
    with pytest.raises(GeardynInputError, match="direction"):
        bifurcation(single_pair, "omega", [0.5], "sideways", config=CONFIG)


def test_coexistence_intervals_on_constructed_sweeps():
    values = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    up = np.array(["1-0-0", "1-0-0", "1-0-0", "1-1-0", "chaos", "2-1-0"], dtype=object)
    down = np.array(["1-0-0", "1-1-0", "1-1-0", "1-1-0", "1-1-0", "2-1-0"], dtype=object)
    up_x = np.array([[1.0], [1.0], [1.0], [0.5], [0.3], [0.2]])
    down_x = np.array([[1.0], [0.6], [0.6], [0.5], [0.4], [0.25]])
    rows = coexistence_intervals(values, up, down, up_x, down_x, "12", tolerance=1e-2)
    # 0.2-0.3: labels differ; 0.5 skipped (irregular); 0.6: same label but sigma_n differs
    assert [(r.start, r.end, r.up_motion, r.down_motion) for r in rows] == [
        (0.2, 0.3, "1-0-0", "1-1-0"), (0.6, 0.6, "2-1-0", "2-1-0")]


def test_values_are_validated_before_any_work(single_pair):
    with pytest.raises(GeardynInputError, match="at least one value"):
        bifurcation(single_pair, "omega", [], "up", config=CONFIG)
    # an invalid value anywhere in the list (not only the first) is refused up front
    with pytest.raises(GeardynInputError) as info:
        bifurcation(single_pair, "b", [0.5, 0.2, -0.1], "up", config=CONFIG)
    assert (info.value.field, info.value.value) == ("b", -0.1)
    with pytest.raises(GeardynInputError, match="finite"):
        bifurcation(single_pair, "omega", [0.5, float("nan")], "up", config=CONFIG)
