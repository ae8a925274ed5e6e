"""The adaptive Dormand-Prince kernel: convergence orders, event location, references.

Errors are measured on the stroboscopic section sigma_n (mesh deformation and rate at
every period boundary). Orders are least-squares slopes of log(error) against
log(number of steps).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import geardyn
from geardyn.integrate import STATUS_MAX_STEPS, run_adaptive, run_fixed
from geardyn.model import DimensionlessSystem

SMOOTH = dict(b=0, b_1=0, b_2=0, b_3=0, b_4=0, k_a=0, omega=0.8)


def fitted_order(n_steps, errors) -> float:
    return -np.polyfit(np.log(n_steps), np.log(errors), 1)[0]


def single(system, **kw):
    """run_adaptive on one member from the static state."""
    cs = system.compile()
    return run_adaptive(cs, cs.column[:, None], system.static_state()[:, None], **kw)


def single_fixed(system, n_periods, n_steps, **kw):
    cs = system.compile()
    return run_fixed(cs, cs.column[:, None], system.static_state()[:, None], n_periods, n_steps, **kw)


def section_error(run, x_ref, v_ref) -> float:
    """Largest deviation of sigma_n (x and v, all meshes, all periods) from a reference."""
    return max(np.abs(run.section_x[:, :, 0] - x_ref).max(), np.abs(run.section_v[:, :, 0] - v_ref).max())


def dimensionless_reference(system, n_periods, rtol=1e-13):
    """sigma_n from DOP853 on a dense numpy transcription of compiled.py's equations.

    Independent of the kernels: G and mu as dense matrices, parameters by name from the
    compiled column.
    """
    cs = system.compile()
    G, mu = system.projection(), system.inverse_mass()
    B = G * mu[None, :]
    omega, n = system["omega"], system.compile().n_coord
    kb, cb, gb = (cs.get(k) for k in ("bearing_stiffness", "bearing_damping", "bearing_gap"))
    km, cm, gm = (cs.get(k) for k in ("mesh_stiffness", "mesh_damping", "mesh_gap"))
    eps, te, force = cs.get("mesh_variation"), cs.get("te_amplitude"), cs.get("force")
    psi = np.arctan2(cs.get("phase_sin"), cs.get("phase_cos"))
    coord = cs.bearing_coord

    def dead_zone(x, gap):
        return x - np.clip(x, -gap, gap)

    def mesh(t, p, w):
        phase = omega * t + psi
        return G @ p - te * np.cos(phase), G @ w + te * omega * np.sin(phase), phase

    def rhs(t, y):
        p, w = y[:n], y[n:]
        x, xdot, phase = mesh(t, p, w)
        P = km * (1 + eps * np.cos(phase)) * dead_zone(x, gm) + cm * xdot
        acc = force - B.T @ P
        acc[coord] -= kb * dead_zone(p[coord], gb) + cb * w[coord]
        return np.concatenate([w, acc])

    times = np.arange(n_periods + 1) * 2 * math.pi / omega
    sol = solve_ivp(rhs, (0, times[-1]), system.static_state(), method="DOP853", rtol=rtol, atol=1e-16,
                    t_eval=times)
    sections = [mesh(t, sol.y[:n, k], sol.y[n:, k]) for k, t in enumerate(times)]
    return np.array([s[0] for s in sections]), np.array([s[1] for s in sections])


def si_reference(system, n_periods, rtol=1e-12):
    """sigma_n from DOP853 on the SI equations (GearTrain.acceleration_si), in dimensionless units.

    The SI train knows nothing of dimensionless overrides, so only omega may differ.
    """
    physical = DimensionlessSystem(system.train).params
    assert all(physical[k] == v for k, v in system.params.items() if k != "omega")
    train, arrays = system.train, system.train.si_arrays()
    wn, bc = system.omega_n, system.nominal_length
    Omega = system["omega"] * wn
    y0 = system.static_state()
    n = len(y0) // 2
    scale = np.array([bc if c.kind != "theta" else bc / train.gear(c.gear).base_radius for c in train.coordinates])
    Y0 = np.concatenate([y0[:n] * scale, y0[n:] * scale * wn])

    def rhs(t, y):
        return np.concatenate([y[n:], train.acceleration_si(t, y[:n], y[n:], Omega, arrays)])

    times = np.arange(n_periods + 1) * 2 * math.pi / Omega
    atol = np.concatenate([np.full(n, 1e-20), np.full(n, 1e-20 * wn)])
    sol = solve_ivp(rhs, (0, times[-1]), Y0, method="DOP853", rtol=rtol, atol=atol, t_eval=times)
    q, qdot = sol.y[:n], sol.y[n:]
    angle = Omega * times[None, :] + arrays["phase"][:, None]
    x = (arrays["G"] @ q - arrays["te_amplitude"][:, None] * np.cos(angle)) / bc
    v = (arrays["G"] @ qdot + arrays["te_amplitude"][:, None] * Omega * np.sin(angle)) / (bc * wn)
    return x.T, v.T


# ------------------------------------------------------------------ smooth problem
def test_orders_on_a_smooth_problem():
    """No clearances, constant stiffness: RK4 shows order 4, DOPRI5 order 5."""
    system = geardyn.load("locomotive").with_params(**SMOOTH)
    n_periods = 4
    x_ref, v_ref = dimensionless_reference(system, n_periods)

    steps = [64, 128, 256, 512]
    errors = [section_error(single_fixed(system, n_periods, n), x_ref, v_ref) for n in steps]
    assert 3.6 < fitted_order(steps, errors) < 4.4

    steps = [16, 32, 64, 128]
    errors = [section_error(single(system, n_periods=n_periods, steps_per_period=n, locate_events=False),
                            x_ref, v_ref) for n in steps]
    assert 4.5 < fitted_order(steps, errors) < 5.6

    tight = single(system, n_periods=n_periods, rtol=1e-13, atol=1e-15)
    assert section_error(tight, x_ref, v_ref) < 1e-11


# ---------------------------------------------------------------- clearance problem
@pytest.fixture(scope="module")
def clearance():
    """Locomotive defaults at omega = 0.75 (impacts on every mesh) and a tight event-located reference."""
    system = geardyn.load("locomotive").with_params(omega=0.75)
    n_periods = 4
    reference = single(system, n_periods=n_periods, rtol=1e-13, atol=1e-15, crossing_capacity=100)
    assert (reference.impacts_drive.sum(axis=(0, 2)) > 0).all()
    return system, n_periods, reference


def test_reference_agrees_with_independent_integration(clearance):
    system, n_periods, reference = clearance
    x_ref, v_ref = dimensionless_reference(system, n_periods)
    assert section_error(reference, x_ref, v_ref) < 1e-9


def test_events_restore_the_order_lost_at_the_clearance_kinks(clearance):
    system, n_periods, reference = clearance
    x_ref, v_ref = reference.section_x[:, :, 0], reference.section_v[:, :, 0]
    orders = {}
    for locate in (False, True):
        runs = [single(system, n_periods=n_periods, steps_per_period=n, locate_events=locate)
                for n in (32, 64, 128, 256)]
        steps = [r.stats["accepted"][0] for r in runs]
        orders[locate] = fitted_order(steps, [section_error(r, x_ref, v_ref) for r in runs])
    assert orders[False] < 3.5       # measured about 1.8: steps across the kinks of the dead zone
    assert orders[True] > 4.3        # measured about 5.1
    steps = [128, 256, 512, 1024]
    rk4 = [section_error(single_fixed(system, n_periods, n), x_ref, v_ref) for n in steps]
    assert fitted_order(steps, rk4) < 3.5   # measured about 1.9


def test_adaptive_error_is_proportional_to_the_tolerance_with_events(clearance):
    system, n_periods, reference = clearance
    x_ref, v_ref = reference.section_x[:, :, 0], reference.section_v[:, :, 0]
    tolerances = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    errors = {locate: np.array([section_error(single(system, n_periods=n_periods, rtol=t, atol=t * 1e-2,
                                                     locate_events=locate), x_ref, v_ref)
                                for t in tolerances]) for locate in (False, True)}
    assert 0.85 < -fitted_order(tolerances, errors[True]) < 1.15
    # crossing the kinks blindly costs one to two digits at the same tolerance
    assert (errors[False] > 10 * errors[True]).all()


def test_event_location_lands_each_crossing_once(clearance):
    system, n_periods, reference = clearance
    run = single(system, n_periods=n_periods, crossing_capacity=100)
    fixed = single_fixed(system, n_periods, 2048, crossing_capacity=100)
    c_ref, c, c_fixed = reference.crossings[0], run.crossings[0], fixed.crossings[0]
    assert run.stats["status"][0] == 0
    # bearings stay in contact here, so every event is a mesh crossing
    assert run.stats["events"][0] == len(c["tau"]) == len(c_ref["tau"])
    assert np.all(np.diff(c["tau"]) > 0)
    for key in ("mesh", "side", "direction"):
        assert (c[key] == c_ref[key]).all()
    assert np.abs(c["tau"] - c_ref["tau"]).max() < 1e-7
    assert np.abs(c["v"] - c_ref["v"]).max() < 1e-7
    # the fixed kernel lists crossings within a step by mesh, not by time
    order = np.argsort(c_fixed["tau"])
    assert (c_fixed["mesh"][order] == c["mesh"]).all()
    assert np.abs(c_fixed["tau"][order] - c["tau"]).max() < 1e-5
    assert (run.impacts_drive == fixed.impacts_drive).all()
    assert (run.impacts_back == fixed.impacts_back).all()


# ------------------------------------------------------------- SI cross-check
@pytest.mark.parametrize("omega", [0.5, 0.75, 1.6])
def test_agrees_with_the_si_equations(omega):
    system = geardyn.load("locomotive").with_params(omega=omega)
    n_periods = 10
    x_ref, v_ref = si_reference(system, n_periods)
    adaptive = single(system, n_periods=n_periods)
    assert adaptive.impacts_drive.sum() > 0        # clearances are active
    assert section_error(adaptive, x_ref, v_ref) < 1e-6
    assert section_error(single_fixed(system, n_periods, 1024), x_ref, v_ref) < 1e-4


# ------------------------------------------------------------------- outputs
def test_series_and_kv_extremes():
    system = geardyn.load("locomotive").with_params(omega=0.75)
    n_periods = 3
    run = single(system, n_periods=n_periods, samples_per_period=32)
    fixed = single_fixed(system, n_periods, 1024, series_stride=32)
    assert run.series_x.shape == fixed.series_x.shape == (n_periods * 32 + 1, 3, 1)
    assert np.allclose(run.series_tau, fixed.series_tau, rtol=1e-14, atol=0)
    assert np.abs(run.series_x - fixed.series_x).max() < 1e-4
    assert np.array_equal(run.series_x[::32], run.section_x)
    # K_v extremes against a dense sampling of a tighter run
    dense = single(system, n_periods=n_periods, rtol=1e-12, atol=1e-14, samples_per_period=8192)
    assert np.abs(run.kv_max - dense.kv_max).max() < 5e-5
    assert np.abs(run.kv_min - dense.kv_min).max() < 5e-5


def test_zero_gap_crossings_are_not_impacts():
    system = geardyn.load("locomotive").with_params(**SMOOTH)
    run = single(system, n_periods=3, crossing_capacity=50)
    assert len(run.crossings[0]["tau"]) > 0
    assert run.impacts_drive.sum() == 0 and run.impacts_back.sum() == 0


def test_members_are_independent_and_runs_restart_exactly():
    system = geardyn.load("locomotive")
    cs = system.compile()
    omegas = np.array([0.5, 0.75, 1.6, 2.4])
    par = np.repeat(cs.column[:, None], len(omegas), axis=1)
    par[cs.layout.omega] = omegas
    y0 = np.repeat(system.static_state()[:, None], len(omegas), axis=1)
    ensemble = run_adaptive(cs, par, y0, 4)
    alone = run_adaptive(cs, par[:, 2:3], y0[:, 2:3], 4)
    spread = run_adaptive(cs, par, y0, 4, parallel=True)
    assert np.array_equal(ensemble.section_x[:, :, 2], alone.section_x[:, :, 0])
    assert np.array_equal(ensemble.section_x, spread.section_x)
    assert np.array_equal(ensemble.stats["accepted"], spread.stats["accepted"])
    assert np.allclose(ensemble.tau_end, 4 * 2 * np.pi / omegas)
    first = run_adaptive(cs, par, y0, 2)
    second = run_adaptive(cs, par, first.state, 2, tau0=first.tau_end)
    assert np.abs(second.section_x[-1] - ensemble.section_x[-1]).max() < 1e-8
    with pytest.raises(geardyn.GeardynInputError):
        run_adaptive(cs, par, y0, 2, tau0=np.full(len(omegas), 0.3))


def test_step_budget_is_reported():
    system = geardyn.load("locomotive").with_params(omega=0.75)
    run = single(system, n_periods=4, max_steps=50)
    assert run.status[0] == STATUS_MAX_STEPS and run.status_names[0] == "max_steps"
    assert run.stats["status"][0] == STATUS_MAX_STEPS
    assert run.stats["accepted"][0] + run.stats["rejected"][0] == 50
    assert np.isnan(run.section_x[-1]).all()
