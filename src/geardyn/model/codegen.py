"""The equations of one compiled system as generated source: structure unrolled, constants folded.

A CompiledSystem holds its equations as sparse tables (see compiled.py). Reading those
tables at run time costs index loads, bounds and branches in the innermost loop. This
module writes the same equations out as straight-line Python instead, one statement per
nonzero term, for exactly one sparsity pattern:

* every index is a literal, every parameter is read once into a local;
* structural coefficients equal to 1 or -1 are folded into the expression; any other
  coefficient (mass ratios, projections) is read from a small coefficient vector `cf`,
  so gear trains that differ only in masses or inertias share one compiled kernel;
* all inputs are loaded before any output is stored, so a compiler need not assume
  that writing `dz` changes `z` or `p`.

The source is plain scalar Python with no imports and no decorators, so it can be
compiled for any target (numba on the CPU today; a numba.cuda device function would take
the same text). Four functions per system, the first three also on scalars (`rhs_values`,
`jvp_values`, `engagement_values`: the vectors' components in, a tuple out):

    rhs(z, dz, cw, sw, p, cf)        dz = f(z, tau)           (cw, sw: cos, sin of omega tau)
    jvp(w, dw, engaged, cw, sw, p, cf)  dw = J w with the given contacts (the variational equations)
    engagement(z, cw, sw, p, cf, engaged)  the contacts at a state (1.0 in contact, 0.0 not)
    observe(z, cw, sw, p, cf, obs)   mesh deformation, rate and K_v; bearing position, rate

Mesh excitation: with one harmonic each (the default) the stiffness factor is
`1 + eps cos(theta)` and the TE `te cos(theta)`, the text of the classic model. With more
(CompiledSystem.harmonics = (H_k, H_e)), `cos h theta`, `sin h theta` are built from
cos, sin(theta) by angle addition in the same straight-line code, and each harmonic reads its
two coefficients `a_h`, `b_h` (A cos(h theta + phi) = a cos h theta - b sin h theta) from the
column's harmonic blocks; see docs/excitation.md.

`p` is the member's parameter column in compiled.Layout order. The key of a system is a
hash of its source: the same pattern gives the same key, and the same compiled kernel.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass

import numpy as np

from geardyn.model.compiled import CompiledSystem

#: version of the generated text; part of every key
GENERATOR_VERSION = 1


@dataclass(frozen=True)
class ScalarBody:
    """A generated function's statements on named inputs, for a stepper to write in place.

    `lines` and `outputs` (the result's expressions, one per component) hold the fields
    {cw}, {sw} (cos, sin of the forcing phase), {in0} .. (the input vector's components)
    and, in the variational equations, {contact0} .. (1.0 where a dead zone is engaged).
    A stepper written out per tableau (kernels/stages.py) renders the body once per stage
    with that stage's scalars, so nothing passes through arrays or calls; the functions on
    arrays (`rhs`, `jvp`, `engagement`) are the same body rendered on vector elements.
    """

    lines: tuple[str, ...]
    outputs: tuple[str, ...]

    def render(self, inputs: list[str], cw: str, sw: str, contacts: list[str] = (),
               indent: str = "", suffix: str = "") -> tuple[list[str], list[str]]:
        """(statements, output expressions) with the fields replaced by these expressions;
        with a suffix, every local the body assigns is renamed name + suffix."""
        fields = {"cw": cw, "sw": sw}
        fields.update({f"in{k}": name for k, name in enumerate(inputs)})
        fields.update({f"contact{q}": name for q, name in enumerate(contacts)})
        lines = [line.format_map(fields) for line in self.lines]
        outputs = [expression.format_map(fields) for expression in self.outputs]
        if suffix:
            lines, outputs = self.rename(lines, suffix), self.rename(outputs, suffix)
        return [indent + line for line in lines], outputs

    def rename(self, expressions, suffix: str) -> list[str]:
        """The expressions with every local this body assigns renamed name + suffix: how
        another body's expressions read the locals of this one rendered with that suffix."""
        assigned = {line.split("=", 1)[0].strip() for line in self.lines}
        pattern = re.compile(r"\b(" + "|".join(sorted(assigned, key=len, reverse=True)) + r")\b")
        return [pattern.sub(lambda m: m.group(1) + suffix, expression) for expression in expressions]


@dataclass(frozen=True)
class GeneratedEquations:
    """Source of one sparsity pattern, and the coefficient vector of one system."""

    source: str
    coefficients: np.ndarray   # cf: structural coefficients other than 0, +1, -1
    key: str                   # sha256 of the source (and the generator version)
    n_coord: int
    n_mesh: int
    n_bearing: int
    rhs_body: ScalarBody          # f(z)
    jvp_body: ScalarBody          # J w with given contacts
    engagement_body: ScalarBody   # the contact conditions at z (true in contact)
    observe_body: ScalarBody      # the observed quantities at z

    @property
    def n_state(self) -> int:
        return 2 * self.n_coord

    @property
    def n_observed(self) -> int:
        return 3 * self.n_mesh + 2 * self.n_bearing

    @property
    def observe_order(self) -> list[int]:
        """The order `observe` stores its outputs in: per element (x, v, K_v of each mesh,
        then position and rate of each bearing), which ran faster than index order."""
        return _observe_order(self.n_mesh, self.n_bearing)


def _observe_order(nm: int, nb: int) -> list[int]:
    return [q for j in range(nm) for q in (j, nm + j, 2 * nm + j)] + [
        q for i in range(nb) for q in (3 * nm + i, 3 * nm + nb + i)]


class _Coefficients:
    """Collects coefficients; renders `+ term`, `- term` or `+ cf[i] * term`."""

    def __init__(self):
        self.values: list[float] = []

    def term(self, value: float, expression: str, first: bool = False) -> str:
        value = float(value)
        if value == 1.0:
            return expression if first else f" + {expression}"
        if value == -1.0:
            return f"-{expression}" if first else f" - {expression}"
        self.values.append(value)
        product = f"cf[{len(self.values) - 1}] * {expression}"
        return product if first else f" + {product}"

    def subtract(self, value: float, expression: str) -> str:
        return self.term(-float(value), expression)


def contact_value(condition: str) -> str:
    """A contact condition of the engagement body as the 1.0 / 0.0 the variational equations multiply by."""
    return f"1.0 if {condition} else 0.0"


def _sum(coefs: _Coefficients, terms: list[tuple[float, str]]) -> str:
    if not terms:
        return "0.0"
    head, *rest = terms
    return coefs.term(head[0], head[1], first=True) + "".join(coefs.term(v, e) for v, e in rest)


def generate(system: CompiledSystem) -> GeneratedEquations:
    """Generated equations of a compiled system (full or reduced form)."""
    layout = system.layout
    nc, nm, nb = system.n_coord, system.n_mesh, len(system.bearing_coord)
    kb, cb, gb = (layout.block(n).start for n in ("bearing_stiffness", "bearing_damping", "bearing_gap"))
    km, cm, gm, eps, te, pc, ps, force = (layout.block(n).start for n in (
        "mesh_stiffness", "mesh_damping", "mesh_gap", "mesh_variation", "te_amplitude", "phase_cos",
        "phase_sin", "force"))
    with_te = float(system.te_in_deformation) != 0.0
    n_k, n_e = (int(n) for n in system.harmonics)
    coefs = _Coefficients()

    def rows(idx, val):
        return [[(float(v), int(k)) for k, v in zip(i_row, v_row) if v != 0.0] for i_row, v_row in zip(idx, val)]

    G = rows(system.G_idx, system.G_val)
    B = rows(system.B_idx, system.B_val)
    Bb = rows(system.bearing_idx, system.bearing_val)
    te_row = [int(k) for k in system.te_accel_coord]

    # ---- shared pieces: parameter loads, phases, mesh deformation and rate
    def loads(names: list[str]) -> list[str]:
        return [f"    {name} = p[{offset}]" for name, offset in names]

    def phases() -> list[str]:
        out = []
        for j in range(nm):
            out.append(f"    c{j} = {{cw}} * pc{j} - {{sw}} * ps{j}")
            out.append(f"    s{j} = {{sw}} * pc{j} + {{cw}} * ps{j}")
            # harmonic h of the mesh angle by angle addition: cos, sin((h-1) theta + theta)
            for h in range(2, max(n_k, n_e) + 1):
                c_prev, s_prev = (f"c{j}", f"s{j}") if h == 2 else (f"c{j}_{h - 1}", f"s{j}_{h - 1}")
                out.append(f"    c{j}_{h} = {c_prev} * c{j} - {s_prev} * s{j}")
                out.append(f"    s{j}_{h} = {s_prev} * c{j} + {c_prev} * s{j}")
        return out

    def harmonic(j: int, h: int) -> tuple[str, str]:
        return (f"c{j}", f"s{j}") if h == 1 else (f"c{j}_{h}", f"s{j}_{h}")

    # ---- the excitation series. One harmonic (the default): the classic model's text,
    # unchanged. More: sum_h A_h cos(h theta + phi_h) = sum_h (a_h cos h theta - b_h sin h theta),
    # a_h = A_h cos phi_h (the base block for h = 1), b_h = A_h sin phi_h
    def stiffness_factor(j: int) -> str:
        return f"(1.0 + eps{j} * c{j})" if n_k == 1 else f"kf{j}"

    def stiffness_lines() -> list[str]:
        if n_k == 1:
            return []
        out = []
        for j in range(nm):
            terms = f"1.0 + eps{j} * c{j} - ks{j}_1 * s{j}"
            for h in range(2, n_k + 1):
                c, s_ = harmonic(j, h)
                terms += f" + kc{j}_{h} * {c} - ks{j}_{h} * {s_}"
            out.append(f"    kf{j} = {terms}")
        return out

    def te_lines(derivative: int) -> list[str]:
        """e (0), -de/dtheta (1) or -d2e/dtheta2 (2) of every mesh's TE series (n_e >= 2)."""
        out = []
        for j in range(nm):
            parts = []
            for h in range(1, n_e + 1):
                c, s_ = harmonic(j, h)
                a = f"te{j}" if h == 1 else f"tc{j}_{h}"
                b = f"ts{j}_{h}"
                if derivative == 1:
                    term = f"({a} * {s_} + {b} * {c})"
                else:
                    term = f"({a} * {c} - {b} * {s_})"
                weight = h if derivative == 1 else (h * h if derivative == 2 else 1)
                parts.append(term if weight == 1 else f"{float(weight)!r} * {term}")
            name = ("e", "ed", "edd")[derivative]
            out.append(f"    {name}{j} = " + " + ".join(parts))
        return out

    def excitation(stiffness: bool, kinematics: bool, acceleration: bool) -> list[str]:
        """The series' local values a function needs (nothing with one harmonic each)."""
        out = stiffness_lines() if stiffness else []
        if n_e >= 2 and kinematics and with_te:
            out += te_lines(0) + te_lines(1)
        if n_e >= 2 and acceleration and any(r >= 0 for r in te_row):
            out += te_lines(2)
        return out

    mesh_params = []
    for j in range(nm):
        mesh_params += [(f"km{j}", km + j), (f"cm{j}", cm + j), (f"gm{j}", gm + j), (f"eps{j}", eps + j),
                        (f"te{j}", te + j), (f"pc{j}", pc + j), (f"ps{j}", ps + j)]
    for series, n, a_name, b_name in (("stiffness", n_k, "kc", "ks"), ("te", n_e, "tc", "ts")):
        if n < 2:
            continue
        for j in range(nm):
            mesh_params.append((f"{b_name}{j}_1", layout.block(f"{series}_sin_1").start + j))
            for h in range(2, n + 1):
                mesh_params += [(f"{a_name}{j}_{h}", layout.block(f"{series}_cos_{h}").start + j),
                                (f"{b_name}{j}_{h}", layout.block(f"{series}_sin_{h}").start + j)]
    bearing_params = []
    for i in range(nb):
        bearing_params += [(f"kb{i}", kb + i), (f"cb{i}", cb + i), (f"gb{i}", gb + i)]
    used_coords = sorted({k for row in G for _, k in row} | {int(c) for c in system.bearing_coord})

    def state_loads(vector: str) -> list[str]:
        """Locals of the coordinates used, from the input's fields {in<k>}."""
        return ([f"    {vector}p{k} = {{in{k}}}" for k in used_coords]
                + [f"    {vector}v{k} = {{in{nc + k}}}" for k in used_coords])

    def mesh_kinematics(vector: str, prefix: str, with_excitation: bool) -> list[str]:
        out = []
        for j, row in enumerate(G):
            x = _sum(coefs, [(v, f"{vector}p{k}") for v, k in row])
            v = _sum(coefs, [(v, f"{vector}v{k}") for v, k in row])
            if with_excitation and with_te:
                if n_e == 1:
                    x += f" - te{j} * c{j}"
                    v += f" + te{j} * omega * s{j}"
                else:
                    x += f" - e{j}"
                    v += f" + omega * ed{j}"
            out.append(f"    {prefix}x{j} = {x}")
            out.append(f"    {prefix}v{j} = {v}")
        return out

    def accelerations(bearing_force: str, mesh_force: str, with_excitation: bool) -> list[list[tuple[float, str]]]:
        acc: list[list[tuple[float, str]]] = [[] for _ in range(nc)]
        for i, row in enumerate(Bb):
            for v, k in row:
                acc[k].append((-v, f"{bearing_force}{i}"))
        for j, row in enumerate(B):
            for v, k in row:
                acc[k].append((-v, f"{mesh_force}{j}"))
            if with_excitation and te_row[j] >= 0:
                # reduced form: the mesh row holds -e'' = e omega^2 cos(omega tau + psi)
                acc[te_row[j]].append((1.0, f"te{j} * omega * omega * c{j}" if n_e == 1 else f"omega * omega * edd{j}"))
        return acc

    header = ["    omega = p[0]"]
    # the harmonic counts are named in the header as they always were ("reduced+h3.1 form"), so
    # the kernel files cached under the hash of this text stay valid
    tag = "" if tuple(system.harmonics) == (1, 1) else f"+h{system.harmonics[0]}.{system.harmonics[1]}"
    lines = [f"# geardyn generated equations (generator {GENERATOR_VERSION}, {system.form}{tag} form, "
             f"{nc} coordinates, {nm} meshes, {nb} bearings)", "",
             "def dead_zone(value, gap):",
             "    \"\"\"f(x, b) = x - clip(x, -b, b): zero inside the clearance, linear outside.\"\"\"",
             "    return value - min(max(value, -gap), gap)", ""]

    n_contacts = nm + nb
    vector = [f"z[{k}]" for k in range(2 * nc)]

    def array_function(signature: str, doc: str, scalar: ScalarBody, out: str, inputs: list[str],
                       contacts: list[str] = (), order=None, value=lambda expression: expression) -> list[str]:
        """The body rendered on vector elements, value(output) stored into `out` (in `order`)."""
        body, outputs = scalar.render(inputs, "cw", "sw", contacts)
        order = range(len(outputs)) if order is None else order
        return [f"def {signature}:", f"    \"\"\"{doc}\"\"\""] + body + [
            f"    {out}[{k}] = {value(outputs[k])}" for k in order] + [""]

    # ---- rhs
    body = header + loads(bearing_params + mesh_params) + state_loads("z") + phases() + excitation(True, True, True)
    body += [f"    R{i} = kb{i} * dead_zone(zp{c}, gb{i}) + cb{i} * zv{c}"
             for i, c in enumerate(int(c) for c in system.bearing_coord)]
    body += mesh_kinematics("z", "", True)
    body += [f"    P{j} = km{j} * {stiffness_factor(j)} * dead_zone(x{j}, gm{j}) + cm{j} * v{j}" for j in range(nm)]
    acc = accelerations("R", "P", True)
    body += [f"    a{k} = p[{force + k}]" + "".join(coefs.term(v, e) for v, e in acc[k]) for k in range(nc)]
    rhs_body = ScalarBody(tuple(body), tuple([f"{{in{nc + k}}}" for k in range(nc)] + [f"a{k}" for k in range(nc)]))
    lines += array_function("rhs(z, dz, cw, sw, p, cf)", "dz = f(z) at cos, sin(omega tau) = cw, sw.", rhs_body,
                            "dz", vector)

    # ---- jvp: the dead zone's derivative is 0 inside the clearance and 1 outside; the
    # field is continuous across the surfaces, so no jump term is needed. Which side a
    # stage is on comes from the contacts (mesh j, then bearing i): a step that ends on a
    # surface must use the side of its interior, not the round-off side of a stage state
    body = header + loads(bearing_params + mesh_params) + state_loads("w") + phases() + excitation(True, False, False)
    body += [f"    dR{i} = {{contact{nm + i}}} * kb{i} * wp{c} + cb{i} * wv{c}"
             for i, c in enumerate(int(c) for c in system.bearing_coord)]
    body += mesh_kinematics("w", "d", False)
    body += [f"    dP{j} = {{contact{j}}} * km{j} * {stiffness_factor(j)} * dx{j} + cm{j} * dv{j}" for j in range(nm)]
    acc = accelerations("dR", "dP", False)
    body += [f"    a{k} = {_sum(coefs, acc[k])}" for k in range(nc)]
    jvp_body = ScalarBody(tuple(body), tuple([f"{{in{nc + k}}}" for k in range(nc)] + [f"a{k}" for k in range(nc)]))
    lines += array_function("jvp(w, dw, engaged, cw, sw, p, cf)",
                            "dw = J w, the variational equations, with the contacts `engaged` (1.0 or 0.0).",
                            jvp_body, "dw", [f"w[{k}]" for k in range(2 * nc)],
                            [f"engaged[{q}]" for q in range(n_contacts)])

    # ---- engagement: which dead zones are outside their clearance at a state
    body = (header + loads(bearing_params + mesh_params) + state_loads("z") + phases()
            + excitation(False, True, False) + mesh_kinematics("z", "", True))
    # its outputs are the conditions (true in contact); contact_value() makes them 1.0 / 0.0
    engagement_body = ScalarBody(tuple(body), tuple(
        [f"abs(x{j}) > gm{j}" for j in range(nm)]
        + [f"abs(zp{c}) > gb{i}" for i, c in enumerate(int(c) for c in system.bearing_coord)]))
    lines += array_function("engagement(z, cw, sw, p, cf, engaged)",
                            "1.0 where a mesh or bearing is in contact at state z, else 0.0.", engagement_body,
                            "engaged", vector, value=contact_value)

    # ---- observe
    body = (header + loads(mesh_params) + state_loads("z") + phases() + excitation(True, True, False)
            + mesh_kinematics("z", "", True))
    observed = [""] * (3 * nm + 2 * nb)
    for j in range(nm):
        observed[j] = f"x{j}"
        observed[nm + j] = f"v{j}"
        observed[2 * nm + j] = f"(km{j} * {stiffness_factor(j)} * dead_zone(x{j}, gm{j}) + cm{j} * v{j}) / km{j}"
    for i, c in enumerate(int(c) for c in system.bearing_coord):
        observed[3 * nm + i] = f"zp{c}"
        observed[3 * nm + nb + i] = f"zv{c}"
    observe_body = ScalarBody(tuple(body), tuple(observed))
    lines += array_function("observe(z, cw, sw, p, cf, obs)",
                            "Mesh deformation x, rate v and K_v = P / k; bearing coordinate and rate.", observe_body,
                            "obs", vector, order=_observe_order(nm, nb))

    lines += ["# layout constants read by the core",
              f"N_COORD = {nc}", f"N_STATE = {2 * nc}", f"N_MESH = {nm}", f"N_BEARING = {nb}",
              f"N_OBSERVED = {3 * nm + 2 * nb}", f"O_MESH_GAP = {gm}", f"O_BEARING_GAP = {gb}", ""]
    source = "\n".join(lines)
    key = hashlib.sha256(f"{GENERATOR_VERSION}\n{source}".encode()).hexdigest()[:20]
    cf = np.array(coefs.values if coefs.values else [0.0], dtype=float)
    return GeneratedEquations(source, cf, key, nc, nm, nb, rhs_body, jvp_body, engagement_body, observe_body)
