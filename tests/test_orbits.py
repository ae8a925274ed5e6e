"""periodic_orbit: Newton shooting, Floquet multipliers, clearance distances.

Truths: the exact harmonic response and exp(lambda T) of linear limits (the locomotive's
matrices built by hand in test_linear_limit.py), an independent SciPy integration of the
single pair's variational equations, and Liouville's formula det M = exp(T tr A_v)
(the damping is linear, so the trace of the velocity Jacobian is constant).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import geardyn
from geardyn.analysis import orbits
from geardyn.analysis.orbits import Shooter, monodromy_fd, periodic_orbit
from test_linear_limit import exact_response, hand_model, hand_static_deformation

ISSUE_PAIR = dict(xi_n2=0.05, eps_n2=0.2, f_m1=0.05, f_m2=0.05, e_m2=0.1, b=1.0)


def test_single_pair_linear_limit_is_the_harmonic_response(single_pair):
    """Contact throughout, constant stiffness: x = b + f_m + Re(X e^{i w tau}), mu = e^{lambda T}."""
    w, xi, e, f_m, b = 0.8, 0.05, 0.01, 0.1, 1.0
    ds = periodic_orbit(single_pair, omega=w, eps_n2=0.0, e_m2=e)
    X = e * w**2 / (1 - w**2 + 2j * xi * w)
    assert ds["converged"] and ds["residual"] < 1e-12
    assert ds["orbit_state"].values[0] == pytest.approx(b + f_m + X.real, abs=1e-10)
    assert ds["orbit_state"].values[1] == pytest.approx(-w * X.imag, abs=1e-10)
    lam = -xi + 1j * math.sqrt(1 - xi**2)
    T = 2 * math.pi / w
    mu = ds["multipliers"].values
    exact = np.exp(np.array([lam, lam.conjugate()]) * T)
    assert np.abs(np.sort_complex(mu) - np.sort_complex(exact)).max() < 1e-8
    assert bool(ds["stable"]) and ds["motion"].values.tolist() == ["1-0-0"]
    # nearest turning point to the drive flank: the minimum, f_m - |X| above the surface
    d = ds["clearance_distance"].sel(surface="12 drive").item()
    assert d == pytest.approx(f_m - abs(X), abs=1e-9)
    assert ds["clearance_distance"].sel(surface="12 back").item() == pytest.approx(2 * b + f_m - abs(X), abs=1e-9)
    assert ds["x_min"].item() == pytest.approx(b + f_m - abs(X), abs=1e-9)


def test_locomotive_linear_limit_multipliers_and_orbit(linear_locomotive):
    w = 0.8
    ds = periodic_orbit(linear_locomotive, omega=w)
    model = hand_model(linear_locomotive)
    A = np.block([[np.zeros((12, 12)), np.eye(12)], [-model["K"], -model["C"]]])
    exact = np.exp(np.linalg.eigvals(A) * 2 * math.pi / w)   # includes the rigid rotation's 1, 1
    mu = ds["multipliers"].values
    assert mu.size == 22                                       # the reduced form has no rigid mode
    nearest = exact[np.argmin(np.abs(mu[:, None] - exact[None, :]), axis=1)]
    assert np.abs(mu - nearest).max() < 1e-8
    assert np.abs(mu).max() < 1 and bool(ds["stable"])
    amp = exact_response(model, w)
    mean = hand_static_deformation(linear_locomotive)
    x0 = ds["orbit_state"].sel(state=["x12", "x13", "x14"]).values
    v0 = ds["orbit_state"].sel(state=["dx12/dtau", "dx13/dtau", "dx14/dtau"]).values
    np.testing.assert_allclose(x0, mean + amp.real, atol=1e-8)
    np.testing.assert_allclose(v0, -w * amp.imag, atol=1e-8)
    # no clearance anywhere: no distance is defined
    assert np.isnan(ds["clearance_distance"].values).all()


def _pair_rhs(w, xi, eps, e, f_m, b):
    def rhs(t, z):
        x, v = z[0], z[1]
        c = math.cos(w * t)
        f = x - min(max(x, -b), b)
        df = 1.0 if abs(x) > b else 0.0
        acc = f_m + e * w**2 * c - 2 * xi * v - (1 + eps * c) * f
        J = np.array([[0.0, 1.0], [-(1 + eps * c) * df, -2 * xi]])
        Phi = z[2:].reshape(2, 2)
        return np.concatenate([[v, acc], (J @ Phi).ravel()])
    return rhs


def _scipy_map_and_monodromy(y, w, xi, eps, e, f_m, b):
    """DOP853 with the crossings of x = +-b as terminal events: restart on each surface."""
    rhs = _pair_rhs(w, xi, eps, e, f_m, b)
    events = [lambda t, z: z[0] - b, lambda t, z: z[0] + b]
    for ev in events:
        ev.terminal = True
    T = 2 * math.pi / w
    t, z = 0.0, np.concatenate([y, np.eye(2).ravel()])
    while t < T - 1e-14:
        sol = solve_ivp(rhs, (t, T), z, method="DOP853", rtol=1e-12, atol=1e-14, events=events)
        t, z = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:           # on a surface: step just past it (the field is continuous)
            t_next = min(t + 1e-9, T)
            z = z + (t_next - t) * rhs(t, z)
            t = t_next
    return z[:2], z[2:].reshape(2, 2)


def test_issue_example_is_a_stable_period_one_orbit_and_monodromy_matches_scipy(single_pair):
    """At omega = 1.55 the sweep says 2-2-0; the orbit is 1-1-0 with multipliers ~ -0.92, -0.72."""
    ds = periodic_orbit(single_pair, omega=1.55, **ISSUE_PAIR)
    assert ds["converged"] and ds["residual"] < 1e-10
    assert ds["motion"].values.tolist() == ["1-1-0"] and bool(ds["stable"])
    mu = ds["multipliers"].values
    assert abs(mu.imag).max() == 0
    np.testing.assert_allclose(mu.real, [-0.9247, -0.7211], atol=5e-4)
    y = ds["orbit_state"].values
    image, M = _scipy_map_and_monodromy(y, 1.55, 0.05, 0.2, 0.1, 0.1, 1.0)
    np.testing.assert_allclose(image, y, atol=1e-8)               # a fixed point for SciPy too
    np.testing.assert_allclose(ds["monodromy"].values, M, atol=1e-6)
    # the orbit crosses the drive flank (an impacting orbit)
    assert ds["clearance_distance"].sel(surface="12 drive").item() < 0


def test_locomotive_impacting_orbit_monodromy(locomotive):
    """omega = 0.75 (1-1-0): det M = exp(T tr A_v); two FD steps agree to 1e-6."""
    w = 0.75
    ds = periodic_orbit(locomotive, omega=w)
    assert ds["converged"] and ds["motion"].values.tolist() == ["1-1-0"] * 3
    assert (ds["impacts_drive"].values == 1).all()
    cs = locomotive.compile("reduced")
    n = cs.n_coord
    # trace of d(acceleration)/d(velocity): bearing and mesh damping, constant in time
    trace = 0.0
    cb, cm = cs.get("bearing_damping"), cs.get("mesh_damping")
    for i, c in enumerate(cs.bearing_coord):
        trace -= cb[i] * cs.bearing_val[i][cs.bearing_idx[i] == c].sum()
    G = np.zeros((cs.n_mesh, n))
    B = np.zeros((cs.n_mesh, n))
    for j in range(cs.n_mesh):
        np.add.at(G[j], cs.G_idx[j], cs.G_val[j])
        np.add.at(B[j], cs.B_idx[j], cs.B_val[j])
    trace -= float(np.sum(cm * np.einsum("jk,jk->j", G, B)))
    M = ds["monodromy"].values
    sign, logdet = np.linalg.slogdet(M)
    assert sign > 0 and logdet == pytest.approx(trace * 2 * math.pi / w, rel=1e-7)
    shooter = Shooter(locomotive.with_params(omega=w), 1, {"fd_step": 1e-5})
    _, M2, _ = monodromy_fd(shooter, ds["orbit_state"].values, shooter.compiled.column)
    np.testing.assert_allclose(M2, M, atol=1e-6)


def test_period_four_orbit_of_the_locomotive(locomotive):
    """At omega = 1.05 the period-1 orbit is unstable; the attractor is period 4."""
    # the settled state lies on the period-4 attractor, far from the unstable period-1
    # orbit, where Newton's path is sensitive to the last bit: start from omega = 1.0
    near = periodic_orbit(locomotive, omega=1.0, period=1)
    ds1 = periodic_orbit(locomotive, omega=1.05, period=1, guess=near)
    assert ds1["converged"] and not bool(ds1["stable"])
    ds4 = periodic_orbit(locomotive, omega=1.05, period=4)
    assert ds4["converged"] and bool(ds4["stable"]) and int(ds4["period"]) == 4
    assert ds4["motion"].values[0] == "4-4-0"
    # a period-4 orbit is a fixed point of the 4-fold map, not of the 1-fold one
    shooter = Shooter(locomotive.with_params(omega=1.05), 1)
    assert np.abs(shooter.residual(ds4["orbit_state"].values, shooter.compiled.column)).max() > 1e-2


def test_guess_from_a_result_converges_at_once(single_pair):
    ds = periodic_orbit(single_pair, omega=1.55, **ISSUE_PAIR)
    again = periodic_orbit(single_pair, omega=1.55, guess=ds, **ISSUE_PAIR)
    assert int(again["newton_iterations"]) == 0
    np.testing.assert_array_equal(again["orbit_state"].values, ds["orbit_state"].values)


@pytest.mark.parametrize("kwargs, field", [
    (dict(period=0), "period"),
    (dict(guess=[1.0, 2.0, 3.0]), "guess"),
    (dict(options={"rtol": -1}), "rtol"),
    (dict(options={"speed": 1}), "options"),
    (dict(omega=-1.0), "omega"),
])
def test_bad_input_names_the_field(single_pair, kwargs, field):
    kwargs = {"omega": 1.0, **kwargs}
    with pytest.raises(geardyn.GeardynInputError) as info:
        periodic_orbit(single_pair, **kwargs)
    assert info.value.field == field


def test_turning_points_of_a_sampled_sine():
    """Hermite refinement: the extremes of sin on 16 samples per period to O(h^4)."""
    tau = np.linspace(0, 2 * math.pi, 17)
    t, x, kind = orbits._turning_points(tau, np.sin(tau + 0.3), np.cos(tau + 0.3))
    np.testing.assert_allclose(t, [math.pi / 2 - 0.3, 3 * math.pi / 2 - 0.3], atol=1e-3)
    np.testing.assert_allclose(x, [1, -1], atol=1e-4)
    assert kind.tolist() == [1, -1]


@pytest.mark.skipif(not orbits.ENGINE_MONODROMY, reason="the engine's run_adaptive(monodromy=True) has not landed")
@pytest.mark.parametrize("which", ["single pair 1.55", "locomotive 0.75"])
def test_engine_monodromy_matches_central_differences(single_pair, locomotive, which):
    """Variational equations with the events located against the FD oracle, on impacting orbits."""
    system = single_pair.with_params(**ISSUE_PAIR, omega=1.55) if which.startswith("single") \
        else locomotive.with_params(omega=0.75)
    ds = periodic_orbit(system)
    assert (ds["impacts_drive"].values > 0).all()
    shooter = Shooter(system, 1)
    y, col = ds["orbit_state"].values, shooter.compiled.column
    image, M, _ = orbits.monodromy(shooter, y, col)
    image_fd, M_fd, _ = monodromy_fd(shooter, y, col)
    np.testing.assert_allclose(M, M_fd, atol=1e-6)
    np.testing.assert_allclose(image, image_fd, atol=1e-12)
