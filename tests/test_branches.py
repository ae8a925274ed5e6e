"""continuation: pseudo-arclength branches, located SN / PD / grazing, branch switching.

Truths: the closed-form grazing of the single pair's contact orbit (eps_n2 = 0), a fine
brute-force up/down sweep (its jumps and hysteresis interval), the square-root growth
of the period-doubled orbit, and the stability on each side of the bifurcations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

import geardyn
from geardyn.analysis.branches import (bifurcation_curve, continuation, period_doubling_branch, sigma_split,
                                       storable)

ISSUE_PAIR = dict(xi_n2=0.05, eps_n2=0.2, f_m1=0.05, f_m2=0.05, e_m2=0.1, b=1.0)


def grazing_omega(e, xi, f_m):
    """e w^2 / sqrt((1 - w^2)^2 + (2 xi w)^2) = f_m below resonance."""
    return brentq(lambda w: e * w**2 / math.hypot(1 - w**2, 2 * xi * w) - f_m, 0.1, 0.999)


def test_grazing_of_the_contact_orbit_matches_the_closed_form(single_pair):
    ds = continuation(single_pair, "omega", 0.6, 0.72, eps_n2=0.0, events=("grazing",))
    assert ds["event_kind"].values.tolist() == ["grazing"]
    # a grazing is located only on the surfaces asked for (the distances of all are kept)
    back = continuation(single_pair, "omega", 0.6, 0.72, eps_n2=0.0, events=("grazing",), surfaces=["12 back"])
    assert back.sizes["event"] == 0 and np.isfinite(back["clearance_distance"].sel(surface="12 drive")).all()
    assert ds["event_surface"].values.tolist() == ["12 drive"]
    exact = grazing_omega(0.1, 0.05, 0.1)
    assert exact == pytest.approx(1 / math.sqrt(1.99), abs=1e-12)
    assert abs(ds["event_value"].item() - exact) < 1e-8
    # before it the orbit stays in contact, after it crosses the drive flank
    d = ds["clearance_distance"].sel(surface="12 drive").values
    w = ds["omega"].values
    assert (d[w < exact - 1e-6] > 0).all() and (d[w > exact + 1e-6] < 0).all()


def test_fold_reproduces_the_jumps_of_a_fine_sweep(single_pair):
    """The S-shaped branch: both SN inside the hysteresis interval of a 0.005 sweep."""
    h = 0.005
    sweep = geardyn.bifurcation(single_pair, "omega", np.round(np.arange(0.58, 0.8001, h), 6), "both")
    start, end = float(sweep["coexistence_start"].item()), float(sweep["coexistence_end"].item())
    ds = continuation(single_pair, "omega", 0.58, 0.8, step=0.02)
    sn = np.sort(ds["event_value"].values[ds["event_kind"].values == "SN"])
    assert sn.size == 2
    # the down sweep jumps between start - h and start, the up sweep between end and end + h
    assert start - h <= sn[0] <= start and end <= sn[1] <= end + h
    # through the folds: the parameter turns twice and the middle part is unstable
    w = ds["omega"].values
    turns = np.flatnonzero(np.diff(np.sign(np.diff(w))) != 0)
    assert turns.size == 2
    middle = slice(turns[0] + 2, turns[1])
    assert not ds["stable"].values[middle].any()
    assert ds["stable"].values[: turns[0]].all() and ds["stable"].values[turns[1] + 2:].all()
    # at an SN one multiplier is +1
    for k in np.flatnonzero(ds["event_kind"].values == "SN"):
        mu = ds["event_multipliers"].values[k]
        assert np.abs(mu - 1).min() < 1e-5
    assert ds.attrs["stop_reason"].startswith("reached")


def test_period_doubling_and_the_square_root_split(single_pair):
    system = single_pair.with_params(**ISSUE_PAIR)
    ds = continuation(system, "omega", 1.55, 1.62, step=0.02, events=("PD",))
    assert ds["event_kind"].values.tolist() == ["PD"]
    p_pd = float(ds["event_value"].item())
    mu = ds["event_multipliers"].values[0]
    assert np.abs(mu + 1).min() < 1e-5
    w = ds["omega"].values
    assert ds["stable"].values[w < p_pd - 1e-6].all() and not ds["stable"].values[w > p_pd + 1e-6].any()
    doubled = period_doubling_branch(system, ds, 0, p_pd + 0.006, step=0.002, events=())
    wd = doubled["omega"].values
    assert (wd[1:] > p_pd).all() and doubled.attrs["period"] == 2
    assert doubled["stable"].values[1:].all()
    split = sigma_split(doubled, system)
    distance = wd[1:] - p_pd
    c = split[1:] / np.sqrt(distance)
    assert split[0] < 1e-9 and split[1:].min() > 1e-3
    # split ~ c sqrt(p - p_PD): c varies by less than 5 % over a factor ~ 5 in distance
    assert distance.max() / distance.min() > 4
    assert np.ptp(c) / c.mean() < 0.05


def test_continuation_in_a_torque_keeps_the_balance(single_pair):
    ds = continuation(single_pair, "f_m1", 0.05, 0.06, omega=0.5, step=0.01, events=())
    assert ds["f_m1"].values[-1] == pytest.approx(0.06, abs=1e-12)
    # the mean deformation follows the static load f_m = f_m1 + f_m2 (both scaled)
    x_mean = 0.5 * (ds["x_min"].values[-1, 0] + ds["x_max"].values[-1, 0])
    assert x_mean == pytest.approx(1.0 + 0.12, abs=2e-2)


def test_continuation_in_the_backlash_and_the_stiffness_variation(single_pair):
    """Parameters by name, against invariants of the contact orbit (in contact throughout):
    in b the orbit is the harmonic response shifted by b (x = b + f_m + Re X e^{i w tau},
    mu = exp(lambda T)); in k_a (the stiffness variation, a Mathieu-like system) the
    multipliers' product stays exp(-2 xi T) (Liouville)."""
    w, xi, e, f_m = 0.8, 0.05, 0.01, 0.1
    T = 2 * math.pi / w
    X = e * w**2 / (1 - w**2 + 2j * xi * w)
    lam = -xi + 1j * math.sqrt(1 - xi**2)
    exact = np.sort_complex(np.exp(np.array([lam, lam.conjugate()]) * T))
    ds = continuation(single_pair, "b", 1.0, 0.5, omega=w, eps_n2=0.0, e_m2=e, step=0.2, max_step=0.5, events=())
    b = ds["b"].values
    assert b[-1] == pytest.approx(0.5, abs=1e-12) and b.size >= 3
    np.testing.assert_allclose(ds["orbit_state"].values[:, 0], b + f_m + X.real, atol=1e-9)
    assert np.abs(np.sort_complex(ds["multipliers"].values[-1]) - exact).max() < 1e-8
    ds = continuation(single_pair, "k_a", 0.0, 0.3, omega=w, e_m2=e, step=0.15, max_step=0.5, events=())
    assert ds["k_a"].values[-1] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(np.prod(ds["multipliers"].values, axis=1).real, math.exp(-2 * xi * T), rtol=1e-8)
    assert np.abs(ds["multipliers"].values[-1] - ds["multipliers"].values[0]).max() > 1e-3   # k_a matters


def _grazing_e(w, xi=0.05, f_m=0.1):
    """The closed form solved for e: the grazing amplitude e(w) of the contact orbit."""
    return f_m * np.hypot(1 - w**2, 2 * xi * w) / w**2


def test_two_parameter_grazing_curve_matches_the_closed_form(single_pair):
    system = single_pair.with_params(eps_n2=0.0)
    ds = continuation(system, "omega", 0.6, 0.72, events=("grazing",))
    curve = bifurcation_curve(system, ds, 0, parameters=("omega", "e_m2"), values=[0.1, 0.105, 0.11, 0.12])
    assert str(curve["curve_event_kind"].values) == "grazing" and curve.attrs["event_surface"] == "12 drive"
    e = curve["e_m2"].values
    assert e[0] == pytest.approx(0.1, abs=1e-12) and e[-1] == 0.12 and curve.sizes["point"] >= 4
    exact = [grazing_omega(v, 0.05, 0.1) for v in e]
    assert np.abs(curve["omega"].values - exact).max() < 1e-8
    assert "reached e_m2 = 0.12" in curve.attrs["stop_reason"]


def test_two_parameter_curve_passes_its_turning_point(single_pair):
    """e(w) has a minimum near resonance (~2 xi f_m at w = 1): the grazing curve in (omega, e_m2)
    turns there. Followed in e_m2 alone the two grazings merge and the curve ends; by arclength
    in the plane it goes round the turn, onto the branch above resonance."""
    system = single_pair.with_params(eps_n2=0.0)
    ds = continuation(system, "omega", 0.6, 0.72, events=("grazing",))
    curve = bifurcation_curve(system, ds, 0, parameters=("omega", "e_m2"), values=[0.005, 0.1],
                              first_range=(0.5, 1.3))
    w, e = curve["omega"].values, curve["e_m2"].values
    assert (w < 0.9).any() and (w > 1.1).any()            # both sides of the turn
    assert np.abs(e - _grazing_e(w)).max() < 1e-8          # every point on the closed form
    k = int(np.argmin(e))
    assert 0 < k < e.size - 1                              # the turn is inside the curve ...
    w_turn = minimize_scalar(_grazing_e, bounds=(0.9, 1.1), method="bounded", options={"xatol": 1e-10}).x
    assert w[k - 1] < w_turn < w[k + 1] or w[k + 1] < w_turn < w[k - 1]      # ... and brackets the true one
    assert e.min() > _grazing_e(w_turn) - 1e-10
    assert np.all(np.diff(curve["arclength"].values) > 0)
    assert "left the range" in curve.attrs["stop_reason"]


def test_saddle_node_curve_keeps_a_multiplier_at_one(single_pair):
    """An SN followed in a second parameter (the continuation path along each normal line):
    every point of the curve is a fold, one multiplier +1, and the fold moves with e_m2."""
    ds = continuation(single_pair, "omega", 0.58, 0.8, step=0.02, events=("SN",))
    k = int(np.flatnonzero(ds["event_kind"].values == "SN")[0])
    curve = bifurcation_curve(single_pair, ds, k, parameters=("omega", "e_m2"), values=[0.1, 0.11])
    assert str(curve["curve_event_kind"].values) == "SN" and curve.sizes["point"] >= 2
    mu = curve["multipliers"].values
    assert np.abs(mu - 1).min(axis=1).max() < 1e-5
    w = curve["omega"].values
    assert np.abs(np.diff(w)).max() > 1e-4                   # the fold moves


def test_results_can_be_written(single_pair, tmp_path):
    ds = continuation(single_pair, "omega", 0.6, 0.62, step=0.01)
    out = storable(ds)
    assert "multipliers_real" in out and "multipliers" not in out
    out["event_kind"] = out["event_kind"].astype(str)
    out["event_surface"] = out["event_surface"].astype(str)
    out["motion"] = out["motion"].astype(str)
    out.to_netcdf(tmp_path / "b.nc")


@pytest.mark.parametrize("kwargs, field", [
    (dict(parameter="speed"), "parameter"),
    (dict(stop=0.6), "stop"),
    (dict(events=("SN", "hopf")), "events"),
    (dict(step=1.0), "step"),
    (dict(period=0), "period"),
    (dict(stop=-0.5), "omega"),
    (dict(surfaces=["12 side"]), "surfaces"),
])
def test_bad_input_names_the_field(single_pair, kwargs, field):
    args = {"parameter": "omega", "start": 0.6, "stop": 0.7, **kwargs}
    with pytest.raises(geardyn.GeardynInputError) as info:
        continuation(single_pair, **args)
    assert info.value.field == field


def test_neimark_sacker_test_function_and_detection(single_pair):
    """A complex pair r e^{+-i theta} leaving the unit circle is an NS, a real pair is not."""
    from geardyn.analysis.branches import BranchPoint, Continuer, ContinuationSettings

    cont = Continuer(single_pair, "omega", 1, None, ContinuationSettings(events=("NS", "SN", "PD")))

    def point(M):
        p = BranchPoint(np.zeros(2), 1.0, np.zeros(2), np.asarray(M, float), np.zeros(2), 0.0)
        p.summary = {"distance": np.full(2, np.nan)}
        return p

    def rotation(r, theta=0.7):
        return r * np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])

    inside, outside = point(rotation(0.95)), point(rotation(1.05))
    assert cont.tests(inside)["NS"] == pytest.approx(-0.05) and cont.tests(outside)["NS"] == pytest.approx(0.05)
    assert cont.detect(inside, outside) == [("NS", -1)]
    # real multipliers through +1 and -1: SN and PD, no NS
    assert cont.detect(point(np.diag([0.9, 0.5])), point(np.diag([1.1, 0.5]))) == [("SN", -1)]
    assert cont.detect(point(np.diag([-0.9, 0.5])), point(np.diag([-1.1, 0.5]))) == [("PD", -1)]


def test_neimark_sacker_of_the_single_pair_linear_limit_at_zero_damping(single_pair):
    """Contact throughout, constant stiffness: mu = exp((-xi +- i sqrt(1 - xi^2)) T), so the
    complex pair crosses the unit circle exactly at xi_n2 = 0, with mu = exp(+-i T)."""
    w = 0.8
    ds = continuation(single_pair, "xi_n2", 0.02, -0.02, omega=w, eps_n2=0.0, e_m2=0.01)
    assert ds["event_kind"].values.tolist() == ["NS"]
    assert abs(ds["event_value"].item()) < 1e-6
    mu = np.sort_complex(ds["event_multipliers"].values[0])
    exact = np.sort_complex(np.exp(np.array([1j, -1j]) * 2 * math.pi / w))
    assert np.abs(mu - exact).max() < 1e-8
    xi = ds["xi_n2"].values
    assert ds["stable"].values[xi > 1e-6].all() and not ds["stable"].values[xi < -1e-6].any()
    assert ds["motion"].values.ravel().tolist() == ["1-0-0"] * xi.size     # in contact throughout
    # the continuation's extension below 0 is not a physical input: negative damping stays refused
    with pytest.raises(geardyn.GeardynInputError) as info:
        single_pair.with_params(xi_n2=-0.01)
    assert info.value.field == "xi_n2"
    with pytest.raises(geardyn.GeardynInputError):
        geardyn.periodic_orbit(single_pair, xi_n2=-0.01)


def test_neimark_sacker_of_the_locomotive_linear_limit(linear_locomotive):
    """The locomotive without clearances, constant stiffness, mesh 12's damping continued below
    0: a mode of the time-invariant system loses its damping at xi_n2* < 0, found here from the
    eigenvalues of the hand-built matrices (tests/test_linear_limit.py). The located NS matches
    xi_n2* to 1e-6 and its multipliers are exp(lambda T) of that system, on the unit circle."""
    from test_linear_limit import hand_model

    m = hand_model(linear_locomotive)
    xi0 = linear_locomotive["xi_n2"]

    def eigenvalues(xi):
        chat = m["chat"].copy()
        chat[0] *= xi / xi0                          # C_12 is proportional to xi_n2
        C = m["B"].T @ (chat[:, None] * m["G"]) + np.diag(m["cb"])
        A = np.block([[np.zeros((12, 12)), np.eye(12)], [-m["K"], -C]])
        lam = np.linalg.eigvals(A)
        return lam[np.abs(lam.imag) > 1e-6]          # the rigid rotation's zeros are not in the reduced form

    growth = lambda xi: eigenvalues(xi).real.max()   # noqa: E731
    exact = brentq(growth, -0.2, -0.1, xtol=1e-14)
    w = 0.8
    ds = continuation(linear_locomotive, "xi_n2", -0.1, -0.2, omega=w)
    assert ds["event_kind"].values.tolist() == ["NS"]
    assert abs(ds["event_value"].item() - exact) < 1e-6
    lam = eigenvalues(exact)
    critical = np.exp(lam[np.argsort(-lam.real)[:2]] * 2 * math.pi / w)
    mu = ds["event_multipliers"].values[0]
    assert np.abs(np.sort_complex(mu[:2]) - np.sort_complex(critical)).max() < 1e-6
    assert np.abs(np.abs(mu[:2]) - 1).max() < 1e-6 and abs(mu[0].imag) > 0.1   # a complex pair on the circle
    xi = ds["xi_n2"].values
    assert ds["stable"].values[xi > exact + 1e-6].all() and not ds["stable"].values[xi < exact - 1e-6].any()


def test_period_doubling_cascade_matches_the_sweep(single_pair):
    """e_m2 = 0.15: 1 -> 2 -> 4 -> 8 as omega falls; each PD lies where the sweep's period doubles."""
    from geardyn.analysis.branches import cascade

    system = single_pair.with_params(**{**ISSUE_PAIR, "e_m2": 0.15})
    branches, table = cascade(system, "omega", 1.9, 1.6, levels=3, step=0.01, max_step=0.02)
    pd = table["pd_value"].values
    assert pd.size == 3 and [b.attrs["period"] for b in branches] == [1, 2, 4]
    vals = np.round(np.arange(1.6, 1.9001, 0.02), 4)
    sweep = geardyn.bifurcation(system, "omega", vals, "down")
    period = sweep["period"].sel(direction="down", pair="12").values
    for level, p in enumerate(pd):
        n = 2 ** level
        k = int(np.searchsorted(vals, p))            # vals[k - 1] < p < vals[k]
        assert period[k] == n and period[k - 1] == 2 * n, (p, period[k - 1:k + 1])
    for b, p in zip(branches, pd):                   # the PD of each branch has a multiplier -1
        k = int(np.argmin(np.abs(b["event_value"].values - p)))
        assert b["event_kind"].values[k] == "PD" and np.abs(b["event_multipliers"].values[k] + 1).min() < 1e-5
    ratio = table["ratio"].values[1]
    assert ratio == pytest.approx((pd[0] - pd[1]) / (pd[1] - pd[2]))


def test_affine_columns_equal_the_compiled_system(locomotive):
    """The continuation's columns without recompiling: exact (to round-off) where affine, refused elsewhere."""
    from geardyn.analysis.orbits import FORM, affine_columns, check_continuation_value

    c0, D = affine_columns(locomotive, ("omega", "b"))
    direct = locomotive.with_params(omega=1.37, b=0.42).compile(FORM).column
    np.testing.assert_allclose(c0 + D @ np.array([1.37, 0.42]), direct, rtol=1e-13, atol=1e-15)
    assert affine_columns(locomotive, ("k_a",)) is None          # the stiffness variation: not a family
    with pytest.raises(geardyn.GeardynInputError) as info:
        check_continuation_value(locomotive, "b", -0.1)          # the rules still hold on the fast path
    assert info.value.field == "b"
    assert check_continuation_value(locomotive, "xi_n2", -0.1) == -0.1   # damping may go below 0
