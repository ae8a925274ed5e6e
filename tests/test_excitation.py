"""Mesh excitation as Fourier series (issue 14, item 1).

- One harmonic is today's model bit for bit: the generated source of every preset, and
  so the kernel key, is the one recorded before the series existed; a series declared
  in a file with one harmonic gives the same source again.
- The generated multi-harmonic equations equal the independent numpy oracle (which
  evaluates cos(h theta) directly, not by the recurrence), and the column holds the
  named amplitudes and phases (checked against the series' definition).
- The contact-ratio wave's coefficients equal its Fourier integral computed numerically;
  a measured TE is recovered harmonic by harmonic (and equals the FFT).
- A two-harmonic single pair shows the super-harmonic resonance at half the natural
  frequency, with the amplitudes of linear theory.
- Sweeps over harmonic amplitudes work; bad input is one line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import geardyn
from geardyn.errors import GeardynInputError
from geardyn.integrate import equations, kernel, run_fixed
from geardyn.model.codegen import generate
from geardyn.model.excitation import (contact_ratio_series, contact_ratio_wave, evaluate, read_te_csv,
                                      te_series_from_csv, te_series_from_samples)
from geardyn.model.files import load, train_from_table
from geardyn.model.presets import __file__ as _presets_init
from geardyn.model.states import initial_state
from oracle import NumpyModel

#: generator keys (sha256 of the generated source) of the presets, recorded on main before
#: the Fourier series were added (commit 2bea98f)
KEYS_BEFORE = {("locomotive", "full"): "1b37da681ce82aaf1553",
               ("locomotive", "reduced"): "9fec0fbed0b2b145ea22",
               ("single-pair", "full"): "7b028c0c1ac0fb19ab59",
               ("single-pair", "reduced"): "b881861c43923bffe717"}
#: sha256 of the presets' parameter columns, as main computed them then (the same commit)
COLUMNS_BEFORE = {("locomotive", "full"): "02c03c273f490253b9ba",
                  ("locomotive", "reduced"): "d8faee3df4592dbf7aca",
                  ("single-pair", "full"): "3f0315430b49a207cb20",
                  ("single-pair", "reduced"): "b653f856e71eacdf0379"}


@pytest.mark.parametrize("name,form", sorted(KEYS_BEFORE))
def test_one_harmonic_generates_exactly_the_previous_source(name, form):
    cs = geardyn.load(name).compile(form)
    assert cs.harmonics == (1, 1) and cs.form == form
    assert generate(cs).key == KEYS_BEFORE[(name, form)]
    import hashlib

    assert hashlib.sha256(cs.column.tobytes()).hexdigest()[:20] == COLUMNS_BEFORE[(name, form)]


def _single_pair_table(**mesh):
    import tomllib

    data = tomllib.loads((Path(_presets_init).parent / "single-pair.toml").read_text())
    data["meshes"][0].update(mesh)
    return data


def test_a_declared_single_harmonic_is_the_classic_model():
    train, _ = train_from_table(_single_pair_table(stiffness_harmonics=[], te_harmonics=[], stiffness_phase_deg=0.0))
    s = geardyn.DimensionlessSystem(train)
    assert s.harmonics == (1, 1)
    ref = geardyn.load("single-pair")
    assert generate(s.compile("reduced")).source == generate(ref.compile("reduced")).source
    assert np.array_equal(s.compile("reduced").column, ref.compile("reduced").column)


def test_zero_higher_harmonics_run_like_the_classic_model():
    """The general form with the extra amplitudes 0: the same run to round-off."""
    classic = geardyn.load("single-pair").with_params(omega=0.9)
    general = classic.with_harmonics(stiffness=3, te=3)
    a, b = classic.compile("reduced"), general.compile("reduced")
    assert b.form == "reduced+h3.3" and b.layout.n_rows == a.layout.n_rows + 2 * 5
    y0 = initial_state(classic, "reduced")[:, None]
    ra = run_fixed(a, a.column[:, None], y0, 20, 256)
    rb = run_fixed(b, b.column[:, None], y0, 20, 256)
    np.testing.assert_allclose(rb.state, ra.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rb.kv_max, ra.kv_max, rtol=0, atol=1e-12)


HARMONIC_PARAMS = dict(eps_n2_h2=0.04, phi_k2_h2=0.7, eps_n2_h3=0.02, phi_k2_h3=-1.1, phi_k2_h1=0.3,
                       e_m2_h2=0.03, phi_e2_h2=2.0, e_m2_h3=0.01, phi_e2_h3=-0.4, phi_e2_h1=-0.2, psi_n2=0.5)


@pytest.mark.parametrize("form", ["full", "reduced"])
def test_generated_series_equal_the_numpy_oracle(form):
    system = geardyn.load("single-pair").with_harmonics(stiffness=3, te=3).with_params(omega=0.83, **HARMONIC_PARAMS)
    cs = system.compile(form)
    module, eq = kernel(cs), equations(cs)
    oracle = NumpyModel(cs)
    rng = np.random.default_rng(5)
    n, nm = 2 * cs.n_coord, cs.n_mesh
    for _ in range(20):
        y = initial_state(system, form) + rng.normal(size=n)
        w = rng.normal(size=n)
        tau = rng.uniform(0, 40)
        cw, sw = math.cos(0.83 * tau), math.sin(0.83 * tau)
        dz, dw, obs, engaged = np.empty(n), np.empty(n), np.empty(3 * nm), np.empty(nm)
        module.rhs(y, dz, cw, sw, cs.column, eq.coefficients)
        module.engagement(y, cw, sw, cs.column, eq.coefficients, engaged)
        module.jvp(w, dw, engaged, cw, sw, cs.column, eq.coefficients)
        module.observe(y, cw, sw, cs.column, eq.coefficients, obs)
        np.testing.assert_allclose(dz, oracle(tau, y), rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(dw, oracle.jacobian(tau, y) @ w, rtol=1e-11, atol=1e-11)
        x, v, kv = oracle.mesh(tau, y)
        np.testing.assert_allclose(obs, np.concatenate([x, v, kv]), rtol=1e-11, atol=1e-11)
        # the column holds the named series: k/k_m = 1 + sum eps_h cos(h theta + phi_h), theta = omega tau + psi
        theta = 0.83 * tau + 0.5
        k_series = system.stiffness_series("2")
        assert k_series[1] == (0.04, 0.7) and k_series[0] == (0.1, 0.3)
        np.testing.assert_allclose(oracle.stiffness_factor(tau), 1 + evaluate(k_series, theta), rtol=1e-13)
        np.testing.assert_allclose(oracle.transmission_error(tau)[0], evaluate(system.te_series("2"), theta),
                                   rtol=1e-12, atol=1e-15)


def test_the_si_equations_carry_the_series():
    """GearTrain.acceleration_si (SI, written from the physical model) against the kernel's rhs."""
    system = geardyn.load("single-pair").with_harmonics(stiffness=3, te=3)
    train, _ = train_from_table(_single_pair_table(stiffness_harmonics=[[0.04, 40.0], [0.02, -63.0]],
                                                   stiffness_phase_deg=17.0, te_phase_deg=-11.0,
                                                   te_harmonics=[[3e-7, 115.0], [1e-7, -23.0]]))
    s = geardyn.DimensionlessSystem(train).with_params(omega=0.7)
    assert s.harmonics == (3, 3) and s["e_m2_h2"] == pytest.approx(0.03)
    cs = s.compile("full")
    assert cs.harmonics == system.compile("full").harmonics
    module, eq = kernel(cs), equations(cs)
    n = cs.n_coord
    y = initial_state(s, "full") + np.array([0.3, -0.2, 0.5, 0.1])
    tau = 3.7
    dz = np.empty(2 * n)
    module.rhs(y, dz, math.cos(0.7 * tau), math.sin(0.7 * tau), cs.column, eq.coefficients)
    # SI: q = b_c (rotation u = Rb theta), t = tau / omega_n, Omega = omega omega_n
    wn, bc = s.omega_n, s.nominal_length
    radii = np.array([g.base_radius for g in train.gears])
    q = y[:n] * bc / radii
    qd = y[n:] * bc * wn / radii
    acc = train.acceleration_si(tau / wn, q, qd, 0.7 * wn)
    np.testing.assert_allclose(acc * radii / (bc * wn**2), dz[n:], rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------ contact ratio
@pytest.mark.parametrize("ratio,pair,smooth", [(1.6, 2.0, 0.05), (1.35, 1.7, 0.1), (1.8, 2.0, 0.0)])
def test_contact_ratio_coefficients_match_the_fourier_integral(ratio, pair, smooth):
    n = 1 << 16
    theta = 2 * np.pi * np.arange(n) / n
    wave = contact_ratio_wave(theta, ratio, pair, smooth)
    assert wave.mean() == pytest.approx(1.0, abs=1e-9 if smooth > 0 else 1e-4)
    # the double-contact level is pair_ratio times the single one
    assert wave.max() / wave.min() == pytest.approx(pair, rel=1e-12)
    assert np.mean(wave > wave.min() + 1e-9) == pytest.approx(ratio - 1 + smooth, abs=2e-4)
    spectrum = 2 * np.fft.rfft(wave) / n
    series = contact_ratio_series(ratio, 8, pair, smooth)
    for h, (amplitude, phase) in enumerate(series, start=1):
        tol = 1e-8 if smooth > 0 else 2e-4          # sampling error of the kinks (steps when unsmoothed)
        assert amplitude * math.cos(phase) == pytest.approx(spectrum[h].real, abs=tol)
        assert abs(spectrum[h].imag) < 1e-8       # centred on theta = 0: a cosine series


def test_contact_ratio_closed_form_values():
    """a_h = 2 (r-1)/(1+(r-1)d) sin(pi h d)/(pi h) sinc(h s), at a hand-computed point."""
    (a1, p1), (a2, p2) = contact_ratio_series(1.5, 2, pair_ratio=3.0, smoothing=0.25)
    # d = 0.5, r = 3: 2*2/2 * sin(pi/2)/pi * sinc(0.25) = (2/pi) * (sin(pi/4)/(pi/4))
    assert a1 == pytest.approx(2 / math.pi * math.sin(math.pi / 4) / (math.pi / 4), rel=1e-14) and p1 == 0.0
    assert a2 == 0.0


def test_contact_ratio_stiffness_from_a_file_runs_and_is_shown(tmp_path):
    path = tmp_path / "cr.toml"
    text = (Path(_presets_init).parent / "single-pair.toml").read_text().replace(
        "stiffness_variation = 0.1\n", "") + "[meshes.contact_ratio_stiffness]\ncontact_ratio = 1.6\nharmonics = 3\n"
    path.write_text(text)
    s = load(path)
    assert s.harmonics == (3, 1)
    expected = contact_ratio_series(1.6, 3)
    assert s["eps_n2"] == pytest.approx(expected[0][0]) and s["phi_k2_h3"] == pytest.approx(expected[2][1])
    from typer.testing import CliRunner

    from geardyn.cli import app

    result = CliRunner().invoke(app, ["info", str(path)])
    assert result.exit_code == 0, result.output
    assert "contact ratio 1.6" in result.output and f"{expected[1][0]:.5g}" in result.output


# ------------------------------------------------------------------ measured TE
def _write_te(path, rows, header="angle_deg,error_um"):
    path.write_text((header + "\n" if header else "") + "\n".join(f"{float(a)!r},{float(e)!r}" for a, e in rows) + "\n")


def test_a_measured_te_is_recovered_harmonic_by_harmonic(tmp_path):
    teeth, n = 23, 2000
    angle = np.linspace(0, 360, n, endpoint=False)          # one revolution of the pinion, degrees
    theta = teeth * np.radians(angle)
    truth = ((1.2, 0.4), (0.35, -2.1), (0.1, 1.0))          # um, rad
    error = evaluate(truth, theta) + 0.3 + 0.8 * np.cos(np.radians(angle) + 0.2)   # offset + once per rev
    _write_te(tmp_path / "te.csv", zip(angle, error))
    series, fit = te_series_from_csv(tmp_path / "te.csv", 3, angle_unit="deg", error_unit="um", teeth=teeth)
    for (a, p), (a0, p0) in zip(series, truth):
        assert a == pytest.approx(a0 * 1e-6, rel=1e-9)
        assert p == pytest.approx(p0, abs=1e-9)
    assert fit["mean"] == pytest.approx(0.3e-6, rel=1e-9)
    assert fit["residual_rms"] == pytest.approx(0.8e-6 / math.sqrt(2), rel=1e-9)   # the rev order is not a mesh order


def test_uniform_samples_give_the_fft(tmp_path):
    rng = np.random.default_rng(2)
    n = 256
    theta = 2 * np.pi * np.arange(n) / n * 3                # three mesh periods
    error = rng.normal(size=n)
    series, _ = te_series_from_samples(theta, error, 5)
    spectrum = 2 * np.fft.rfft(error) / n
    for h, (a, p) in enumerate(series, start=1):
        assert a * np.exp(1j * p) == pytest.approx(spectrum[3 * h], abs=1e-12)


def test_a_measured_te_in_a_file(tmp_path):
    angle = np.arange(0, 2, 0.01)                             # mesh periods
    _write_te(tmp_path / "m.csv", zip(angle, 2.0 * np.cos(2 * np.pi * angle * 2 - 0.5)), header="# mesh periods, um")
    text = (Path(_presets_init).parent / "single-pair.toml").read_text().replace(
        "te_amplitude = 1e-6", "") + "\n[meshes.measured_te]\nfile = \"m.csv\"\nharmonics = 2\nangle_unit = \"mesh_periods\"\n"
    (tmp_path / "sp.toml").write_text(text)
    s = load(tmp_path / "sp.toml")
    assert s.harmonics == (1, 2)
    assert s["e_m2"] == pytest.approx(0.0, abs=1e-12) and s["e_m2_h2"] == pytest.approx(0.2, rel=1e-12)
    assert s["phi_e2_h2"] == pytest.approx(-0.5, abs=1e-12)
    assert "measured, m.csv: 200 samples" in s.train.mesh("12").te_source


@pytest.mark.parametrize("content,message", [
    ("a,b\n0,1\n1,x\n", "line 3"),
    ("0,1,2\n1,2,3\n", "exactly two columns"),
    ("0,1\n1,nan\n", "finite"),
    ("", "no data rows"),
])
def test_malformed_te_files_are_one_line_errors(tmp_path, content, message):
    (tmp_path / "bad.csv").write_text(content)
    with pytest.raises(GeardynInputError, match=message) as info:
        read_te_csv(tmp_path / "bad.csv")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("call,message", [
    (lambda: te_series_from_samples(np.arange(10.0), np.zeros(10), -1), "harmonics = -1"),
    (lambda: te_series_from_samples(np.linspace(0, 1, 50), np.zeros(50), 2), "at least one mesh period"),
    (lambda: te_series_from_samples(np.linspace(0, 7, 4), np.zeros(4), 3), "at least 2 \\* harmonics"),
    (lambda: te_series_from_samples([0, 2, 1, 7], np.zeros(4), 1), "increase strictly"),
    (lambda: contact_ratio_series(2.3, 3), "contact_ratio = 2.3"),
    (lambda: contact_ratio_series(1.6, 0), "harmonics = 0"),
    (lambda: contact_ratio_series(1.9, 3, smoothing=0.2), "smoothing"),
    (lambda: te_series_from_csv("/nonexistent.csv", 2), "no such file"),
    (lambda: geardyn.load("single-pair").with_harmonics(stiffness=-2), "harmonics.stiffness = -2"),
    (lambda: geardyn.load("single-pair").with_params(eps_n2_h2=0.1), "unknown"),
    (lambda: geardyn.load("single-pair").with_harmonics(stiffness=2).with_params(eps_n2_h2=float("nan")), "finite"),
    (lambda: geardyn.load("single-pair").with_harmonics(stiffness=2).with_params(eps_n2_h2=-0.1), ">= 0"),
    (lambda: geardyn.load("single-pair").with_harmonics(stiffness=2).with_params(k_a=0.9, eps_n2_h2=0.5, phi_k2_h2=math.pi),
     "falls to"),
    (lambda: train_from_table(_single_pair_table(stiffness_harmonics=[[0.1]])), "amplitude, phase_deg"),
    (lambda: train_from_table(_single_pair_table(te_harmonics=[[-1e-7, 0.0]])), ">= 0"),
    (lambda: train_from_table(_single_pair_table(contact_ratio_stiffness={"contact_ratio": 1.5})),
     "not both"),
])
def test_bad_excitation_input_is_one_line(call, message):
    with pytest.raises(GeardynInputError, match=message) as info:
        call()
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ dynamics
def test_two_harmonic_te_excites_the_superharmonic_resonance_at_half_the_natural_frequency():
    """A linear single pair (always in contact, constant stiffness) under e = e1 cos + e2 cos 2:

        x'' + 2 zeta x' + x = f_m + omega^2 (e1 cos theta + 4 e2 cos 2 theta)

    so the second-harmonic response is 4 e2 omega^2 / |1 - 4 omega^2 + 4 i zeta omega|, which
    peaks near omega = 1/2 (the natural frequency over two). Measured from the simulated series.
    """
    base = geardyn.load("single-pair").with_harmonics(stiffness=3, te=3).with_params(k_a=0.0, e_m2=0.01, e_m2_h2=0.004)
    wn = base.natural_frequencies()[0]
    zeta = base["xi_n2"]
    assert wn == pytest.approx(1.0)
    omegas = np.linspace(0.42, 0.58, 17)
    cs = base.compile("reduced")
    members = [base.with_params(omega=w) for w in omegas] + [base.with_params(omega=0.5, e_m2_h2=0.0)]
    columns = np.ascontiguousarray(np.stack([m.compile("reduced").column for m in members], axis=1))
    y0 = np.ascontiguousarray(np.repeat(initial_state(base, "reduced")[:, None], len(members), axis=1))
    n_steps = 256
    settle = run_fixed(cs, columns, y0, 80, n_steps)
    record = run_fixed(cs, columns, np.ascontiguousarray(settle.state), 1, n_steps, series_stride=1)
    x = record.series_x[:n_steps, 0, :]                 # one forcing period, n_steps samples
    assert (x > base["b"]).all()                         # in contact throughout: the linear model holds
    spectrum = 2 * np.abs(np.fft.rfft(x, axis=0)) / n_steps
    second = spectrum[2, :-1]
    theory = 4 * 0.004 * omegas**2 / np.abs(1 - 4 * omegas**2 + 4j * zeta * omegas)
    np.testing.assert_allclose(second, theory, rtol=1e-4)
    fine = np.linspace(0.42, 0.58, 16001)
    peak_theory = fine[np.argmax(4 * 0.004 * fine**2 / np.abs(1 - 4 * fine**2 + 4j * zeta * fine))]
    assert abs(omegas[np.argmax(second)] - peak_theory) <= 0.005
    assert abs(peak_theory - wn / 2) < 0.01
    # the peak is the second harmonic's: without it, no response at 2 omega, and the first
    # harmonic's response at omega = 1/2 is far smaller
    assert spectrum[2, -1] < 1e-6 * second.max()
    assert spectrum[1, -1] < 0.1 * second.max()


def test_a_sweep_over_a_harmonic_amplitude():
    """The bifurcation sweep takes a harmonic's amplitude by name, like any parameter; at omega = 1/2
    K_vmax - K_v,static lies between the second harmonic's linear response and the sum of both."""
    base = geardyn.load("single-pair").with_harmonics(stiffness=3, te=3).with_params(k_a=0.0, e_m2=0.01, omega=0.5)
    values = np.array([0.0, 0.002, 0.004])
    diagram = geardyn.bifurcation(base, "e_m2_h2", values)
    kv = diagram["kv_max"].values[0, :, 0] - base.static_mesh_loads()[0]
    zeta, w = base["xi_n2"], 0.5
    first = 0.01 * w**2 / abs(1 - w**2 + 2j * zeta * w) * abs(1 + 2j * zeta * w)      # K_v = x + 2 zeta x'
    second = 4 * values * w**2 / abs(1 - 4 * w**2 + 4j * zeta * w) * abs(1 + 4j * zeta * w)
    assert kv[0] == pytest.approx(first, rel=1e-3)
    assert (second[1:] <= kv[1:]).all() and (kv[1:] <= (first + second[1:]) * (1 + 1e-3)).all()


def test_orbits_maps_and_probe_columns_take_the_series():
    """Shooting finds the orbit whose K_v peak matches the sweep's; the map runs over a harmonic's
    amplitude; the bearing-probe columns of the orbit code keep the harmonic blocks aligned."""
    from geardyn.analysis.orbits import probe_columns, probe_system

    base = geardyn.load("single-pair").with_harmonics(stiffness=3, te=3).with_params(k_a=0.0, e_m2=0.01, omega=0.5,
                                                                        e_m2_h2=0.004)
    orbit = geardyn.periodic_orbit(base, 0.5)
    assert bool(orbit["converged"]) and bool(orbit["stable"])
    sweep = geardyn.bifurcation(base, "e_m2_h2", np.array([0.004]))
    assert float(orbit["kv"].max()) == pytest.approx(float(sweep["kv_max"].values.ravel()[0]), rel=2e-3)
    plane = geardyn.parameter_map(base, omega=np.array([0.45, 0.5]), e_m2_h2=np.array([0.0, 0.004]))
    kv = plane["kv_max"].values.ravel()
    assert np.isfinite(kv).all() and kv.max() == pytest.approx(float(sweep["kv_max"].values.ravel()[0]), rel=1e-6)
    loco = geardyn.load("locomotive").with_harmonics(stiffness=2, te=3)
    for form in ("full", "reduced"):
        cs = loco.compile(form)
        probe = probe_system(cs)
        columns = probe_columns(cs, cs.column[:, None])
        assert columns.shape[0] == probe.layout.n_rows
        for name in cs.layout.harmonic_names:      # the real meshes' coefficients, then zeros for the probes
            block = columns[probe.layout.block(name), 0]
            assert np.array_equal(block[: cs.n_mesh], cs.column[cs.layout.block(name)])
            assert not block[cs.n_mesh:].any()


def test_the_harmonic_count_is_part_of_the_kernel_key():
    """Systems that differ only in their harmonic counts never share a kernel."""
    from geardyn.integrate import structure_key

    classic = geardyn.load("single-pair").compile("reduced")
    keys = {structure_key(geardyn.load("single-pair").with_harmonics(stiffness=k, te=e).compile("reduced"))
            for k, e in ((1, 1), (2, 1), (1, 2), (3, 3))}
    assert len(keys) == 4 and structure_key(classic) in keys


def test_the_attractor_census_takes_the_series():
    """Zero extra harmonics: the census finds the classic model's two coexisting attractors."""
    from geardyn.analysis import basins as B

    issue = dict(xi_n2=0.05, eps_n2=0, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1)
    classic = geardyn.load("single-pair").with_params(**issue)
    general = classic.with_harmonics(te=3)
    a = B.attractors(classic, 0.75, samples=24, seed=3)
    b = B.attractors(general, 0.75, samples=24, seed=3)
    assert sorted(b["motion"].values[:, 0]) == sorted(a["motion"].values[:, 0]) == ["1-0-0", "1-1-0"]
    np.testing.assert_allclose(np.sort(b["fraction"].values), np.sort(a["fraction"].values), atol=1e-12)
