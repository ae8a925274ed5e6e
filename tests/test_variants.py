"""Model variants (model/variants.py), each on its own terms.

- Eq. 11 with every correction applied is the derived reduced model under I = M Rb^2,
  at random states, through the generated kernel text; dropping any one correction
  changes it (so each is needed).
- ``eq11-as-printed`` satisfies the printed rows of Eq. 11 term by term: the residual of
  each row, written here from the paper's text (Sec. 2.1) with the paper's coefficient
  definitions, vanishes for a random state.
- The linear stability of the meshing state is computed: the derived reduced form has
  the eigenvalues of the 12-coordinate form (less the rigid rotation's two zeros).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import geardyn
from geardyn.errors import GeardynInputError
from geardyn.model import variants as V
from geardyn.model.codegen import generate

RNG = np.random.default_rng(20261216)


def kernel_rhs(cs):
    """The right-hand side as the kernels get it: the generated scalar source, executed."""
    gen = generate(cs)
    space: dict = {}
    exec(compile(gen.source, "<generated>", "exec"), space)
    omega = cs.column[0]

    def f(z, tau):
        dz = np.zeros_like(z)
        space["rhs"](z, dz, math.cos(omega * tau), math.sin(omega * tau), cs.column, gen.coefficients)
        return dz

    return f


def random_state(n):
    z = RNG.normal(size=2 * n) * 1.5
    z[8:n] += np.sign(z[8:n]) * 1.2          # meshes mostly in contact, some inside the backlash
    return z


@pytest.fixture(scope="module")
def identity():
    return geardyn.load("locomotive").with_params(omega=0.83, psi_0=0.4, k_a=0.2).with_variant("paper-mass-identity")


def test_corrected_eq11_is_the_derived_model_under_the_mass_identity(identity):
    derived = kernel_rhs(identity.compile("reduced"))
    corrected = kernel_rhs(V.eq11_compiled(identity, tuple(V.CORRECTIONS)))
    scale = 0.0
    for _ in range(6):
        z, tau = random_state(11), RNG.uniform(0, 20)
        a, b = derived(z, tau), corrected(z, tau)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * (1 + np.abs(a).max()))
        scale = max(scale, np.abs(a).max())
    assert scale > 1.0                       # the states exercise the equations
    # every correction is needed: without any one of them the right-hand side differs
    z, tau = random_state(11), 3.0
    for left_out in V.CORRECTIONS:
        partial = kernel_rhs(V.eq11_compiled(identity, tuple(c for c in V.CORRECTIONS if c != left_out)))
        assert np.abs(partial(z, tau) - derived(z, tau)).max() > 1e-3, left_out


def test_kernel_text_equals_the_numpy_tables_for_every_variant():
    s = geardyn.load("locomotive").with_params(omega=1.3)
    for name in ("derived", *V.VARIANTS):
        cs = s.with_variant(name).compile("reduced")
        f = kernel_rhs(cs)
        z = random_state(11)
        np.testing.assert_allclose(f(z, 0.7), V.compiled_rhs(cs, z, 0.7), rtol=1e-13, atol=1e-13)


def _f(x, b):
    return x - min(max(x, -b), b)


def test_eq11_as_printed_satisfies_each_printed_row():
    """Residual of each row of Eq. 11 exactly as printed, at a random state."""
    s = geardyn.load("locomotive").with_params(omega=0.77, psi_0=0.25)
    v, t = s.params, s.train
    cs = s.with_variant("eq11-as-printed").compile("reduced")
    z = random_state(11)
    tau = 1.9
    dz = kernel_rhs(cs)(z, tau)
    lab = cs.coordinate_labels
    q = {k: z[i] for i, k in enumerate(lab)}
    qd = {k: z[11 + i] for i, k in enumerate(lab)}
    qdd = {k: dz[11 + i] for i, k in enumerate(lab)}
    # the paper's coefficients (text after Eq. 11), from the preset
    a1, a2 = math.sin(math.radians(20)), math.cos(math.radians(20))
    M = {g.name: g.mass for g in t.gears}
    M1 = {j: t.equivalent_mass(t.mesh("1" + j)) for j in "234"}
    phase = 0.77 * tau + 0.25
    kn = {j: v[f"k_n{j}"] * (1 + 0.2 * math.cos(phase)) for j in "234"}      # K_1j(tau) / (M1j wn^2)
    xn = {j: v[f"xi_n{j}"] for j in "234"}
    k_on_j = {j: kn[j] * M1[j] / M[j] for j in "234"}       # k_12, k_13, k_14
    k_on_1 = {j: kn[j] * M1[j] / M["1"] for j in "234"}     # k_21, k_31, k_41
    xi_on_j = {j: xn[j] * M1[j] / M[j] for j in "234"}
    xi_on_1 = {j: xn[j] * M1[j] / M["1"] for j in "234"}
    b = v["b_n2"]
    f = {j: _f(q["x1" + j], b) for j in "234"}
    d = {j: qd["x1" + j] for j in "234"}
    fm = {g: v[f"f_m{g}"] for g in "1234"}
    w2c = 0.77**2 * math.cos(phase)
    e12, e13, e14 = -v["e_m2"] * w2c, v["e_m3"] * w2c, -v["e_m4"] * w2c

    def bearing(c):
        g = c[1]
        return qdd[c] + 2 * v[f"xi_{g}{c[0]}"] * qd[c] + v[f"k_{g}{c[0]}"] * _f(q[c], v[f"b_{g}"])

    residual = {
        "x1": bearing("x1") - 2 * a1 * xi_on_1["2"] * d["2"] - a1 * k_on_1["2"] * f["2"] + 2 * a1 * xi_on_1["3"] * d["3"]
        + a1 * k_on_1["3"] * f["3"] + 2 * a1 * xi_on_1["4"] * d["4"] + a1 * k_on_1["4"] * f["4"],
        "y1": bearing("y1") + 2 * a2 * xi_on_1["2"] * d["2"] + a2 * k_on_1["2"] * f["2"] - 2 * a2 * xi_on_1["3"] * d["3"]
        - a2 * k_on_1["3"] * f["3"] - 2 * a2 * xi_on_1["4"] * d["4"] - a2 * k_on_1["4"] * f["4"],
        "x2": bearing("x2") + 2 * a1 * xi_on_j["2"] * d["2"] + a1 * k_on_j["2"] * f["2"],
        "y2": bearing("y2") - 2 * a2 * xi_on_j["2"] * d["2"] - a2 * k_on_j["2"] * f["2"],
        "x3": bearing("x3") - 2 * a1 * xi_on_j["3"] * d["3"] - a1 * k_on_j["3"] * f["3"],
        "y3": bearing("y3") + 2 * a2 * xi_on_j["3"] * d["3"] + a2 * k_on_j["3"] * f["3"],
        "x4": bearing("x4") - 2 * a1 * xi_on_j["4"] * d["4"] - a1 * k_on_j["4"] * f["4"],
        "y4": bearing("y4") + 2 * a2 * xi_on_j["4"] * d["4"] + a2 * k_on_j["4"] * f["4"],
        "x12": qdd["x12"] + a1 * (qdd["x1"] - qdd["x2"]) - a2 * (qdd["y1"] - qdd["y2"]) + a2**2 * kn["2"] * f["2"]
        - 2 * a2**2 * xn["2"] * d["2"] - a2**2 * kn["3"] * f["3"] - 2 * a2**2 * xn["3"] * d["3"]
        - a2**2 * kn["4"] * f["4"] - 2 * a2**2 * xn["4"] * d["4"] - a2 * (fm["1"] + fm["2"]) - e12,
        "x13": qdd["x13"] - a1 * (qdd["x1"] - qdd["x3"]) + a2 * (qdd["y1"] - qdd["y3"]) - a2**2 * kn["2"] * f["2"]
        - 2 * a2**2 * xn["2"] * d["2"] + a2**2 * kn["3"] * f["3"] + 2 * a2**2 * xn["3"] * d["3"]
        + a2**2 * kn["4"] * f["4"] + 2 * a2**2 * xn["4"] * d["4"] + a2 * (fm["1"] + fm["3"]) - e13,
        "x14": qdd["x14"] + a2 * (qdd["x1"] - qdd["x4"]) + a2 * (qdd["y1"] - qdd["y4"]) - a2**2 * kn["2"] * f["2"]
        - 2 * a2**2 * xn["2"] * d["2"] - a2**2 * kn["3"] * f["3"] - 2 * a2**2 * xn["3"] * d["3"]
        + a2**2 * kn["4"] * f["4"] + 2 * a2**2 * xn["4"] * d["4"] + a2 * (fm["1"] + fm["4"]) - e14,
    }
    assert set(residual) == set(lab)
    size = max(abs(qdd[k]) for k in lab)
    assert size > 0.5
    for row, r in residual.items():
        assert abs(r) < 1e-12 * (1 + size), (row, r)
    # the sign-fixed variant differs from the printed rows in the x12 row only
    fixed = kernel_rhs(s.with_variant("eq11-sign-fixed").compile("reduced"))(z, tau)
    diff = np.abs(fixed - dz)[11:]
    assert diff[lab.index("x12")] == pytest.approx(4 * a2**2 * xn["2"] * abs(d["2"]), rel=1e-10)
    assert np.all(np.delete(diff, lab.index("x12")) < 1e-12)


def test_linear_stability_is_computed_from_the_equations(locomotive):
    derived = V.linear_stability(locomotive)
    assert derived["in_region"] and derived["stable"]
    # the same eigenvalues from the 12-coordinate form (its rigid rotation adds two zeros)
    full = locomotive.compile("full")
    z = locomotive.static_state()
    J = V.jacobian(V.unforced(full), z)
    eig_full = np.linalg.eigvals(J)
    eig_full = eig_full[np.argsort(np.abs(eig_full))][2:]
    # every eigenvalue of one form within 1e-6 of one of the other's (sorting would pair
    # eigenvalues whose real parts agree to 1e-10 in either order)
    distance = np.abs(eig_full[:, None] - derived["eigenvalues"][None, :])
    assert distance.min(axis=0).max() < 1e-6 and distance.min(axis=1).max() < 1e-6
    assert len(eig_full) == len(derived["eigenvalues"])
    printed = V.linear_stability(locomotive.with_variant("eq11-as-printed"))
    assert printed["in_region"]
    # as printed the meshing state is unstable, and a simulation from it diverges
    assert printed["max_real"] > 0.01
    run = geardyn.simulate(locomotive.with_variant("eq11-as-printed"), omega=0.6, transient=100, periods=4)
    assert str(run["status"].values) != "ok"


def test_variant_choice_is_validated_and_carried():
    s = geardyn.load("locomotive")
    with pytest.raises(GeardynInputError, match="unknown"):
        s.with_variant("eq12")
    with pytest.raises(GeardynInputError, match="at most one"):
        s.with_variant("eq11-as-printed+eq11-sign-fixed")
    with pytest.raises(GeardynInputError, match="reduced"):
        s.with_variant("eq11-sign-fixed").compile("full")
    v = s.with_variant("eq5-mesh14+paper-mass-identity").with_params(b=0.5)
    assert v.variant == ("eq5-mesh14", "paper-mass-identity")
    assert v.train.mesh("14").projection[0] == pytest.approx(-s.train.mesh("14").projection[0])
    # Eq. 5 as printed: (nx, ny, r) = (-sin a, -cos a, -cos a), a = 20 deg (Sec. 2.2); the other meshes kept
    a = math.radians(20.0)
    np.testing.assert_allclose(v.train.mesh("14").projection, (-math.sin(a), -math.cos(a), -math.cos(a)), rtol=1e-12)
    for name in ("12", "13"):
        assert v.train.mesh(name).projection == s.train.mesh(name).projection
    for g in v.train.gears:
        assert g.inertia == pytest.approx(g.mass * g.base_radius**2, rel=1e-14)
    assert v.base_train is s.train and v["b"] == 0.5
    # the physical variants go through the standard compile: the derived tables of the changed train
    assert s.with_variant("derived").variant == ()


def test_file_key_and_cli_option(tmp_path):
    from geardyn.cli import main
    from geardyn.model.files import preset_path

    text = preset_path("locomotive").read_text()
    path = tmp_path / "printed.toml"
    path.write_text('variant = "eq11-sign-fixed"\n' + text)
    assert geardyn.load(path).variant == ("eq11-sign-fixed",)
    assert geardyn.load(path, variant="derived").variant == ()
    bad = tmp_path / "bad.toml"
    bad.write_text('variant = "eq11"\n' + text)
    with pytest.raises(GeardynInputError, match="variant"):
        geardyn.load(bad)
    with pytest.raises(SystemExit) as exc:
        main(["info", "locomotive", "--variant", "nonsense"])
    assert exc.value.code == 2


def test_unknowns_box():
    s = geardyn.load("locomotive")
    box = V.unknowns_of(s)
    assert {"mass", "inertia", "mass_4", "inertia_1", "share_2", "share_3", "bearing_damping"} <= set(box)
    t = V.with_unknowns(s, mass=2.0, inertia_2=3.0, share_2=0.4, share_3=0.4, bearing_damping="zeta")
    g0, g = s.train.gear("2"), t.train.gear("2")
    assert g.mass == pytest.approx(2 * g0.mass) and g.inertia == pytest.approx(3 * g0.inertia)
    line = s.train.gear("1").torque / s.train.gear("1").base_radius
    assert t.train.gear("4").torque == pytest.approx(0.2 * line * t.train.gear("4").base_radius)
    assert t["xi_2x"] == pytest.approx(0.1 * math.sqrt(t["k_2x"]))
    with pytest.raises(GeardynInputError, match="box"):
        V.with_unknowns(s, inertia=50.0)
    with pytest.raises(GeardynInputError, match="must be > 0"):
        V.with_unknowns(s, share_2=0.55, share_3=0.5)
    with pytest.raises(GeardynInputError, match="one of"):
        V.with_unknowns(s, bearing_damping="ratio")


def test_locomotive_paper_preset_states_its_values():
    """The identified preset next to the derived one: every value it changes is stated, with its origin."""
    paper, derived = geardyn.load("locomotive-paper"), geardyn.load("locomotive")
    assumptions = "\n".join(paper.train.assumptions)
    for key in ("origin", "variant", "masses", "inertias", "torque_split", "bearing_damping", "table_1"):
        assert any(a.startswith(key + ":") for a in paper.train.assumptions), key
    line = derived.train.gear("1").torque / derived.train.gear("1").base_radius
    for g, g0 in zip(paper.train.gears, derived.train.gears):
        assert g.inertia == pytest.approx(g.mass * g.base_radius**2, rel=1e-12)       # the mass identity
        assert g.mass / g0.mass == pytest.approx(1.2045, rel=1e-12)
        assert g.base_radius == pytest.approx(g0.base_radius, rel=1e-12)
        assert f"{g.name}: {g.mass:.4f} kg" in assumptions
        if g.role == "output":
            assert f"gear {g.name} {100 * g.torque / g.base_radius / line:.2f} %" in assumptions
    # xi reading: xi_ix = C/(2 M omega_n) = 0.1 (Table 1 read with the symbol of Eq. 11)
    for g in paper.train.gears:
        assert paper[f"xi_{g.name}x"] == pytest.approx(0.1, rel=1e-9) and paper[f"xi_{g.name}y"] == pytest.approx(0.1)
    # Table 1 values are the derived preset's
    for m, m0 in zip(paper.train.meshes, derived.train.meshes):
        assert (m.mean_stiffness, m.stiffness_variation, m.damping_ratio, m.backlash, m.te_amplitude) == \
            (m0.mean_stiffness, m0.stiffness_variation, m0.damping_ratio, m0.backlash, m0.te_amplitude)
        np.testing.assert_allclose(m.projection, m0.projection, rtol=1e-12)
    assert paper.train.nominal_length == derived.train.nominal_length
