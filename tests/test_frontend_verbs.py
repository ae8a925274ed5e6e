"""The newer verbs follow the front end's rules (issue 9): the one options object is
accepted, an option that does not apply warns or is refused, and a failed run is
reported by its status (and raised with throw=True). Tiny sizes; the single pair only
(the design chart reuses the locomotive the suite already compiles)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import geardyn
from geardyn.analysis.runup import runup
from geardyn.errors import GeardynInputError
from geardyn.options import GeardynOptionWarning, SolverOptions
from geardyn.schema import RunFailed

CENSUS = dict(transient_max=32, max_period=8, record_min=8, samples=8)


def test_census_verbs_warn_about_an_option_that_does_not_apply(single_pair):
    """attractors, basins and basin_fractions settle like a sweep: rtol (adaptive only) and
    samples_per_period (simulate only) warn and change nothing."""
    plain = geardyn.attractors(single_pair, 0.5, samples=4, options=SolverOptions(**CENSUS))
    with pytest.warns(GeardynOptionWarning, match=r"rtol = 1e-05 does not apply to method 'rk4'"):
        noisy = geardyn.attractors(single_pair, 0.5, samples=4, options=SolverOptions(rtol=1e-5, **CENSUS))
    np.testing.assert_array_equal(plain["fraction"].values, noisy["fraction"].values)
    with pytest.warns(GeardynOptionWarning, match="samples_per_period = 8 does not apply to sweeps"):
        geardyn.basins(single_pair, 0.5, x=("x12", 0.5, 1.5, 2), y=("dx12/dtau", -0.1, 0.1, 1),
                       options=SolverOptions(samples_per_period=8, **CENSUS))
    with pytest.warns(GeardynOptionWarning, match="atol"):
        geardyn.basin_fractions(single_pair, "omega", [0.5], samples=4, sweep=False,
                                options=SolverOptions(atol=1e-9, **CENSUS))
    with pytest.raises(GeardynInputError, match="a census uses a fixed-step method"):
        geardyn.attractors(single_pair, 0.5, samples=4, options=SolverOptions(method="dopri5"))


def test_design_chart_warns_through_the_map():
    with pytest.warns(GeardynOptionWarning, match="rtol = 1e-05 does not apply"):
        geardyn.backlash_design("locomotive", rpm=[150.0], backlash_um=[10.0], direction="up",
                                options=SolverOptions(rtol=1e-5, transient_max=32, max_period=8, record_min=8,
                                                      samples=8))


def test_periodic_orbit_verbs_take_the_options_object(single_pair):
    """A SolverOptions(method='dopri5') sets the DOP5 tolerances of the shooting (the same
    orbit as the ShootingOptions with those values); a fixed-step method is refused and a
    sweep-only field warns."""
    a = geardyn.periodic_orbit(single_pair, 0.75, options=SolverOptions(method="dopri5", rtol=1e-10, atol=1e-12))
    b = geardyn.periodic_orbit(single_pair, 0.75, options={"rtol": 1e-10, "atol": 1e-12})
    assert bool(a["converged"])
    np.testing.assert_array_equal(a["orbit_state"].values, b["orbit_state"].values)
    with pytest.raises(GeardynInputError, match="method = 'rk4': periodic orbits are found by Newton shooting"):
        geardyn.periodic_orbit(single_pair, 0.75, options=SolverOptions(rtol=1e-10))
    with pytest.warns(GeardynOptionWarning, match="max_period = 16 does not apply to periodic orbits"):
        geardyn.periodic_orbit(single_pair, 0.75, options=SolverOptions(method="dopri5", max_period=16))
    with pytest.warns(GeardynOptionWarning, match="samples = 8 does not apply to periodic orbits"):
        geardyn.continuation(single_pair.with_params(eps_n2=0.0), "omega", 0.6, 0.62, max_points=3,
                             options=SolverOptions(method="dopri5", samples=8))


def test_runup_takes_the_options_object_and_reports_divergence(single_pair):
    """options.transient is `settle`; a field given twice is refused, a field a ramp does
    not use warns; four RK4 steps per forcing period at omega 0.25 (h omega_max = 6.3, past
    RK4's stability limit 2.79) diverge: status 'diverged', and throw=True raises."""
    ends = dict(omega_start=0.5, omega_stop=0.52, rate=1e-3, windows=2)
    a = runup(single_pair, **ends, settle=10, samples_per_period=8)
    b = runup(single_pair, **ends, options=SolverOptions(transient=10, samples_per_period=8))
    np.testing.assert_array_equal(a["x_max"].values, b["x_max"].values)
    assert a.attrs["status"] == "ok" and a.attrs["method"] == "rk4"
    c = runup(single_pair, **ends, options=SolverOptions(method="rk38", transient=10, samples_per_period=8))
    assert c.attrs["method"] == "rk38"
    np.testing.assert_allclose(c["x_max"].values, a["x_max"].values, atol=1e-5)   # a second integrator
    assert not np.array_equal(c["x_max"].values, a["x_max"].values)
    with pytest.raises(GeardynInputError, match="settle = 10: is given twice"):
        runup(single_pair, **ends, settle=10, options=SolverOptions(transient=20))
    with pytest.raises(GeardynInputError, match="method = 'dopri5'"):
        runup(single_pair, **ends, options=SolverOptions(method="dopri5"))
    with pytest.warns(GeardynOptionWarning, match="max_period = 16 does not apply to runup"):
        runup(single_pair, **ends, settle=2, samples_per_period=8, options=SolverOptions(max_period=16))
    slow = dict(omega_start=0.25, omega_stop=0.3, rate=1e-3, windows=2, samples_per_period=4)
    blow = SolverOptions(steps_per_period=4, transient=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeardynOptionWarning)
        blown = runup(single_pair, **slow, options=blow)
    done = blown.attrs["segments_done"]
    assert blown.attrs["status"] == "diverged" and 0 <= done < blown.sizes["segment"]
    assert np.isnan(blown["kv_max"].values[done:]).all()
    assert blown.attrs["status_message"].startswith("the state grew without bound")
    # per segment, the one status: ok up to the failure, diverged there, pending after it
    seg = blown["status"].values.tolist()
    assert seg == ["ok"] * done + ["diverged"] + ["pending"] * (blown.sizes["segment"] - done - 1)
    assert set(a["status"].values.tolist()) == {"ok"}
    with pytest.raises(RunFailed, match=f"run diverged at segment {done}, omega = 0.2"):
        runup(single_pair, **slow, options=blow, throw=True)
    runup(single_pair, **ends, options=SolverOptions(transient=2, samples_per_period=8), throw=True)   # a sound ramp passes
