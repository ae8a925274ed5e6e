"""One front end: the options object, the status of every point and the one schema,
the same for simulate, bifurcation and parameter_map."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import geardyn
from geardyn import schema
from geardyn.errors import GeardynInputError
from geardyn.options import GeardynOptionWarning, SolverOptions
from geardyn.schema import RunFailed, Status

TINY = dict(transient_max=32, max_period=8, record_min=8, samples=8)
OMEGAS = [0.4, 0.5]
DOCS = Path(__file__).resolve().parents[1] / "docs"


def _verbs(system):
    """Each verb as a function of its options (tiny windows)."""
    return {
        "simulate": lambda o, **kw: geardyn.simulate(system, 0.5, options=o, transient=16, periods=4,
                                                     samples_per_period=1 if o.steps_per_period else None, **kw),
        "bifurcation": lambda o, **kw: geardyn.bifurcation(system, "omega", OMEGAS, options=o, **kw),
        "parameter_map": lambda o, **kw: geardyn.parameter_map(system, options=o, omega=OMEGAS, b=[0.5, 1.0], **kw),
    }


def _sweep_opts(**fields):
    return SolverOptions(**{**TINY, **fields})


def _for(verb, **fields):
    return SolverOptions(**fields) if verb == "simulate" else _sweep_opts(**fields)


@pytest.mark.parametrize("verb", ["simulate", "bifurcation", "parameter_map"])
def test_inapplicable_option_warns_and_changes_nothing(single_pair, verb):
    run = _verbs(single_pair)[verb]
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeardynOptionWarning)
        plain = run(_for(verb))
    with pytest.warns(GeardynOptionWarning, match=r"rtol = 1e-05 does not apply to method 'rk4'"):
        noisy = run(_for(verb, rtol=1e-5))
    np.testing.assert_array_equal(plain["poincare_x"].values, noisy["poincare_x"].values)
    # a fixed-step option with the adaptive method warns too
    with pytest.warns(GeardynOptionWarning, match="resolution = 0.1 does not apply to method 'dopri5'"):
        run(_for(verb, method="dopri5", resolution=0.1))
    with pytest.warns(GeardynOptionWarning, match="steps_per_period = 64 does not apply to method 'dopri5'"):
        run(_for(verb, method="dopri5", steps_per_period=64))
    # a Lyapunov exponent from DOPRI5 (no tangent) is refused, naming the field
    with pytest.raises(GeardynInputError, match="lyapunov = True: dopri5 integrates no tangent"):
        run(_for(verb, method="dopri5", lyapunov=True))


def test_lyapunov_on_the_full_form_is_refused_by_simulate(single_pair):
    """The full form keeps the rigid rotation (a neutral direction): no silent NaN, a refusal."""
    with pytest.raises(GeardynInputError, match="lyapunov = True: the full form keeps the rigid rotation"):
        geardyn.simulate(single_pair, 0.5, transient=4, periods=2, form="full", lyapunov=True)
    # (not asked for, the full form's exponent is NaN: test_simulate.test_full_and_reduced_forms_give_the_same_run)


def test_both_sweep_verbs_default_to_one_direction_up(single_pair):
    import inspect

    for verb in (geardyn.bifurcation, geardyn.parameter_map):
        assert inspect.signature(verb).parameters["direction"].default == schema.DEFAULT_DIRECTION == "up"
    bd = geardyn.bifurcation(single_pair, "omega", OMEGAS, options=_sweep_opts())
    pm = geardyn.parameter_map(single_pair, options=_sweep_opts(), omega=OMEGAS, b=[1.0])
    assert bd["direction"].values.tolist() == pm["direction"].values.tolist() == ["up"]
    assert bd["poincare_x"].dims[0] == pm["poincare_x"].dims[0] == "direction"


def test_verb_specific_options_warn(single_pair):
    with pytest.warns(GeardynOptionWarning, match="transient_max = 64 does not apply to simulate"):
        geardyn.simulate(single_pair, 0.5, transient=8, periods=2, transient_max=64)
    with pytest.warns(GeardynOptionWarning, match="samples_per_period = 8 does not apply to sweeps"):
        geardyn.bifurcation(single_pair, "omega", [0.5], options=_sweep_opts(samples_per_period=8))
    with pytest.raises(GeardynInputError, match="transient_max"):
        geardyn.bifurcation(single_pair, "omega", [0.5], options=SolverOptions(transient=16, transient_max=32))


@pytest.fixture(scope="module")
def si_negative_damping(single_pair):
    """The single pair built in SI from the model classes (geardyn.Gear, Mesh, GearTrain),
    with its mesh damping ratio made negative past the checks: the element and the
    parameter checks refuse it (``Mesh(damping_ratio=-1)``, ``with_params``), but the
    DimensionlessSystem constructor takes dimensionless values as given, with no file in
    between. The rest equals the preset (same kernel: nothing compiles)."""
    from geardyn import DimensionlessSystem, Gear, GearTrain, Mesh

    gears = (Gear("1", mass=1.0, inertia=0.0025, base_radius=0.05, torque=10.0, role="input"),
             Gear("2", mass=1.0, inertia=0.0025, base_radius=0.05, torque=10.0))
    mesh = dict(name="12", gear_a="1", gear_b="2", projection=(0.0, 1.0, 1.0), mean_stiffness=2e8,
                stiffness_variation=0.1, backlash=1e-5, te_amplitude=1e-6)
    with pytest.raises(GeardynInputError, match="damping_ratio = -0.2: must be >= 0"):
        Mesh(**mesh, damping_ratio=-0.2)
    train = GearTrain(gears, (Mesh(**mesh, damping_ratio=0.05),), nominal_length=1e-5)
    sound = DimensionlessSystem(train)
    for name, value in single_pair.params.items():
        assert sound[name] == pytest.approx(value, abs=1e-12), name
    with pytest.raises(GeardynInputError, match="xi_n2 = -0.2: must be >= 0"):
        sound.with_params(xi_n2=-0.2)
    bad = DimensionlessSystem(train, values={"xi_n2": -0.2})
    assert bad["xi_n2"] == -0.2
    with pytest.raises(GeardynInputError, match="values = 'xi_n12': is not a parameter of the train"):
        DimensionlessSystem(train, values={"xi_n12": -0.2})     # the mesh's key is 2: one line, not a KeyError later
    return sound, bad


@pytest.mark.parametrize("verb", ["simulate", "bifurcation", "parameter_map"])
def test_negative_damping_in_si_diverges_in_every_verb(si_negative_damping, verb):
    """x'' - 0.4 x' + ... grows like exp(0.2 tau) (exp(2.5) per forcing period at omega = 0.5)
    once in contact: every point of every verb is status diverged, with no classification;
    the same train with its damping ratio 0.05 is ok everywhere."""
    sound, bad = si_negative_damping
    ds = _verbs(bad)[verb](_for(verb))
    assert set(np.atleast_1d(ds["status"].values).ravel().tolist()) == {"diverged"}
    assert set(np.asarray(ds["motion_kind"].values).ravel().tolist()) == {"diverged"}
    assert np.isnan(ds["kv_max"].values).all() and (np.asarray(ds["impact_state"].values) == -1).all()
    with pytest.raises(RunFailed, match="run diverged"):
        _verbs(bad)[verb](_for(verb), throw=True)
    ok = _verbs(sound)[verb](_for(verb), throw=True)
    assert set(np.atleast_1d(ok["status"].values).ravel().tolist()) <= {"ok", "not_settled"}


@pytest.mark.parametrize("verb", ["simulate", "bifurcation", "parameter_map"])
def test_forced_divergence_is_reported_by_every_verb(single_pair, verb):
    """RK4 with 2 steps per forcing period at omega ~ 0.5: h = 2 pi / (0.5 * 2) = 6.3, far
    beyond RK4's stability limit h * omega_max < 2.79 (omega_max = 1): the state blows up."""
    run = _verbs(single_pair)[verb]
    ds = run(_for(verb, steps_per_period=2))
    status = np.atleast_1d(ds["status"].values).ravel()
    assert set(status.tolist()) == {"diverged"}
    assert set(np.asarray(ds["motion_kind"].values).ravel().tolist()) == {"diverged"}
    assert (np.asarray(ds["impact_state"].values) == -1).all()
    assert np.isnan(ds["kv_max"].values).all()
    with pytest.raises(RunFailed, match="run diverged"):
        run(_for(verb, steps_per_period=2), throw=True)
    # a sound run passes throw=True
    run(_for(verb), throw=True)


@pytest.mark.parametrize("verb", ["simulate", "bifurcation", "parameter_map"])
def test_step_limit_is_reported_by_every_verb(single_pair, verb):
    ds = _verbs(single_pair)[verb](_for(verb, method="dopri5", max_steps=5))
    assert set(np.atleast_1d(ds["status"].values).ravel().tolist()) == {"max_steps"}
    assert set(np.asarray(ds["motion"].values).ravel().tolist()) == {"max_steps"}


def test_sweeps_accept_dopri5_and_agree_with_rk4(single_pair):
    """The same sweep with the adaptive DOPRI5 (events located) and the fixed-step RK4:
    same motions, sigma_n points within 1e-4 (a second integrator as the truth)."""
    values = [0.4, 0.5, 0.9]
    a = geardyn.bifurcation(single_pair, "omega", values, options=_sweep_opts())
    b = geardyn.bifurcation(single_pair, "omega", values, options=_sweep_opts(method="dopri5"))
    np.testing.assert_array_equal(a["motion"].values, b["motion"].values)
    np.testing.assert_allclose(a["poincare_x"].values, b["poincare_x"].values, atol=1e-4)
    assert b.attrs["solver_method"] == "dopri5" and b.attrs["solver_rtol"] == 1e-9
    assert np.isnan(b["lyapunov"].values).all() and np.isfinite(a["lyapunov"].values).all()


def test_status_enumeration_matches_the_integrator():
    from geardyn import integrate

    codes = {name: getattr(integrate, f"STATUS_{name}") for name in ("OK", "DIVERGED", "MAX_STEPS", "STEP_UNDERFLOW")
             if hasattr(integrate, f"STATUS_{name}")}
    for name, code in codes.items():
        assert Status[name] == code
    assert schema.STATUS_NAMES == ("ok", "diverged", "max_steps", "step_underflow", "not_settled", "not_converged")
    assert all(Status(c).message for c in range(6))


def test_solver_config_is_a_deprecated_alias(single_pair):
    with pytest.deprecated_call():
        cfg = geardyn.SolverConfig(**TINY)
    assert isinstance(cfg, SolverOptions) and cfg.transient_min == 16 and cfg.lyapunov is True
    a = geardyn.bifurcation(single_pair, "omega", OMEGAS, config=cfg)
    b = geardyn.bifurcation(single_pair, "omega", OMEGAS, options=_sweep_opts())
    np.testing.assert_array_equal(a["poincare_x"].values, b["poincare_x"].values)
    assert a.attrs == b.attrs


def test_one_progress_signature(single_pair):
    seen = []
    geardyn.bifurcation(single_pair, "omega", OMEGAS, options=_sweep_opts(), progress=lambda p, r: seen.append((p, r)))
    assert sum(p for p, _ in seen) == len(OMEGAS)
    seen.clear()
    geardyn.parameter_map(single_pair, options=_sweep_opts(), omega=OMEGAS, b=[0.5, 1.0],
                          progress=lambda p, r: seen.append((p, r)))
    assert sum(p for p, _ in seen) == 4 and sum(r for _, r in seen) == 2


# ------------------------------------------------------------------------------- schema
@pytest.fixture(scope="module")
def products(single_pair):
    opts = _sweep_opts()
    return {
        "simulate": geardyn.simulate(single_pair, 0.75, transient=20, periods=4),
        "bifurcation": geardyn.bifurcation(single_pair, "omega", np.linspace(0.6, 1.0, 5), "both", options=opts),
        "parameter_map": geardyn.parameter_map(single_pair, direction="both", options=opts,
                                               omega=np.linspace(0.6, 1.0, 5), b=[0.8, 1.0]),
    }


@pytest.mark.parametrize("product", ["simulate", "bifurcation", "parameter_map"])
def test_every_verb_satisfies_the_schema(products, product):
    ds = products[product]
    assert schema.check_dataset(ds, product) == []
    assert list(ds["state"].values[-1:]) == [schema.state_labels(["x12"])[-1]]


def test_coexistence_is_the_same_in_bifurcation_and_map(products, single_pair):
    """The softening resonance coexists in [0.7, 0.9]: intervals and mask, in both outputs alike."""
    bd, pm = products["bifurcation"], products["parameter_map"]
    row = pm.sel(b=1.0)
    np.testing.assert_array_equal(row["coexist"].values, bd["coexist"].values)
    assert bd["coexist"].any()
    from_map = [(float(s), float(e)) for s, e, y in zip(pm["coexistence_start"].values, pm["coexistence_end"].values,
                                                         pm["coexistence_row"].values) if y == 1.0]
    from_bd = list(zip(bd["coexistence_start"].values.tolist(), bd["coexistence_end"].values.tolist()))
    assert from_map == from_bd and len(from_bd) == 1
    # the mask is exactly the intervals
    omega = bd["omega"].values
    s, e = from_bd[0]
    np.testing.assert_array_equal(bd["coexist"].sel(pair="12").values, (omega >= s) & (omega <= e))


CENSUS_PRODUCTS = ["runup", "attractors", "basins", "basin_fractions"]


@pytest.fixture(scope="module")
def census_products(single_pair):
    """Real outputs of the run-up and census verbs, small: a 0.1-wide ramp, 16 random
    starts, a 3 x 3 grid, two values with the up/down sweep (every optional variable)."""
    few = dict(confirm=16, options=SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8))
    return {
        "runup": geardyn.runup(single_pair, 0.5, 0.6, rate=1e-3, settle=10, samples_per_period=8, windows=4),
        "attractors": geardyn.attractors(single_pair, 0.75, samples=16, **few),
        "basins": geardyn.basins(single_pair, 0.75, x=("x12", -2, 2, 3), y=("dx12/dtau", -1, 1, 3), **few),
        "basin_fractions": geardyn.basin_fractions(single_pair, "omega", [0.7, 0.75], samples=16, sweep=True,
                                                   sweep_options=_sweep_opts(), **few),
    }


@pytest.mark.parametrize("product", CENSUS_PRODUCTS)
def test_runup_and_census_outputs_satisfy_the_schema(census_products, product):
    ds = census_products[product]
    assert schema.check_dataset(ds, product) == []
    for name, var in schema.CENSUS_VARIABLES[product].items():      # units from the schema, scale too
        key = ds.attrs.get("parameter") if name == "<parameter>" else name
        assert key in ds.variables or var.optional, name
        if key in ds.variables and var.units:
            assert ds[key].attrs["units"] == var.units, name
    if "state" in ds.coords:
        assert ds["state"].values.tolist() == schema.state_labels(["x12"])
    status = ds["status"] if product == "runup" else ds.get("start_status")
    if status is not None:
        assert set(status.values.tolist()) <= set(schema.RUN_STATUS_NAMES)


def test_check_dataset_sees_a_departure_of_a_census(census_products):
    ds = census_products["attractors"].copy()
    ds["fraction"] = ds["fraction"].copy()
    ds["fraction"].attrs["units"] = "%"
    ds["extra"] = ("attractor", np.zeros(ds.sizes["attractor"]))
    assert schema.check_dataset(ds.drop_vars("basin"), "attractors") == [
        "fraction: units '%', schema '1'", "basin: missing", "extra: not in the schema of attractors"]
    ramp = census_products["runup"]
    assert schema.check_dataset(ramp.drop_vars(["spectrum_x", "spectrum_kv"]), "runup") == []     # optional
    with pytest.raises(RuntimeError, match="runup result departs from geardyn.schema: status: missing"):
        schema.conform(ramp.drop_vars("status"), "runup")


def _doc_table(text: str, heading: str) -> str:
    block = text.split(heading, 1)[1]
    lines = block.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| variable |"))
    end = next(i for i in range(start, len(lines)) if not lines[i].startswith("|"))
    return "\n".join(lines[start:end])


@pytest.mark.parametrize("product, heading", [(p, f"<!-- schema: {p} -->") for p in
                                              ["simulate", "bifurcation", "parameter_map"] + CENSUS_PRODUCTS])
def test_docs_outputs_tables_are_the_schema(product, heading):
    text = (DOCS / "outputs.md").read_text()
    assert _doc_table(text, heading) == schema.markdown_table(product), \
        f"regenerate with geardyn.schema.markdown_table({product!r})"


def test_status_names_in_docs():
    text = (DOCS / "outputs.md").read_text()
    for status in Status:
        assert re.search(rf"`{status.label}`", text), status


def test_gear_train_does_not_rewrite_the_callers_mesh(locomotive):
    import dataclasses

    train = locomotive.train
    a, b = (dataclasses.replace(m, key="k") for m in train.meshes[:2])
    rebuilt = dataclasses.replace(train, meshes=(a, b, *train.meshes[2:]))
    assert [m.key for m in rebuilt.meshes[:2]] == [a.name, b.name]      # clashing keys fall back to names
    assert a.key == "k" and b.key == "k"                                # on copies: the caller's meshes unchanged
