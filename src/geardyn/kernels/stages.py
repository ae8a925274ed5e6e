"""The steps of every registered tableau, written out as code from the tableau.

`rk_step_<name>` reads the state into scalars, forms each stage input from the tableau's
nonzero coefficients as literals (`stage_input`: a loop over mostly-zero coefficients
cost as much as the equations), writes the generated right-hand side in place for each
stage (no call, no array between stages) and stores the solution and its derivative. A
fixed step keeps its stages in registers and steps its tangent vectors through the same
stages itself; an embedded pair stores its stages into K and Z for its error estimate,
dense output and `tangent_step`.
"""

from __future__ import annotations

import math
import re

import numpy as np

from geardyn.kernels.tableau import ADAPTIVE_METHODS, ButcherTableau
from geardyn.model.codegen import contact_value


def _terms(coefficients, r: int, slope: str) -> list[tuple[int, float, str]]:
    """(stage l, coefficient_l, the term coefficient_l <slope><l>_r) for the nonzero
    coefficients, in stage order."""
    return [(l, float(value), f"{slope}{l}_{r}" if float(value) == 1.0 else f"{float(value)!r} * {slope}{l}_{r}")
            for l, value in enumerate(coefficients) if float(value) != 0.0]


def stage_input(coefficients, r: int, base: str = "u", slope: str = "k") -> str:
    """Component r of a stage input (or the solution): <base>r + h sum_l coefficient_l
    <slope><l>_r, the nonzero coefficients as literals, in stage order.

    A single coefficient c = +-2^e (RK4's 1/2) goes onto h instead: (c h) k is the same
    number as h (c k), both products being exact scalings, and c h is one product for all
    the components (the lane step of RK4 without the tangent: 40-42 against 33 ns)."""
    terms = _terms(coefficients, r, slope)
    if len(terms) == 1 and terms[0][1] != 1.0 and _power_of_two(terms[0][1]):
        l, value, _ = terms[0]
        return f"{base}{r} + ({value!r} * h) * {slope}{l}_{r}"
    return f"{base}{r} + h * ({' + '.join(term for _, _, term in terms) if terms else '0.0'})"


def _power_of_two(value: float) -> bool:
    """Whether |value| = 2^e: scaling by it is exact (away from overflow and subnormals)."""
    return math.isfinite(value) and math.frexp(abs(value))[0] == 0.5


def running_sum(coefficients, r: int, base: str = "u", slope: str = "k",
                name: str = "sb") -> tuple[dict[int, str], str]:
    """`stage_input` formed as its stages come: ({stage l: the statement to write once
    <slope><l>_r is made}, the final expression).

    The same operations in the same order (the sum is left-associated, ((t0 + t1) + t2) +
    ..., and kernels/fused.py rewrites it innermost first), so the same bits. Written where
    each stage is made, only the partial sum stays live to the step's end instead of every
    stage's derivative: the solution's sum of RK4 held 4 x 22 numbers in registers."""
    terms = _terms(coefficients, r, slope)
    if len(terms) < 2:
        return {}, stage_input(coefficients, r, base, slope)
    partial = f"{name}{r}"
    statements = {terms[1][0]: f"{partial} = {terms[0][2]} + {terms[1][2]}"}
    statements.update({l: f"{partial} = {partial} + {term}" for l, _, term in terms[2:]})
    return statements, f"{base}{r} + h * {partial}"


def _partial_sums(sums: list[tuple[dict[int, str], str]], stage: int, indent: str) -> list[str]:
    """The running sums' statements due once `stage` is made."""
    return [f"{indent}{statements[stage]}" for statements, _ in sums if stage in statements]


#: one signature for the step of every tableau, so that the member loop is one template.
#: K, Z take the stages of the embedded pairs (their error, dense output and tangent read
#: them after the step); W, W1 the tangent vectors, which a fixed step advances itself
STEP_SIGNATURE = "(y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, W, W1)"

def carries_tangent(name: str) -> bool:
    """Whether the step of this tableau advances the tangent vectors itself (the constant
    controller: every step is kept) rather than a separate tangent step after acceptance."""
    return name not in ADAPTIVE_METHODS


def _step_source(name: str, tableau: ButcherTableau, equations) -> list[str]:
    """`rk_step_<name>`: one step of the tableau on the system's scalars (see the module docstring)."""
    carries = carries_tangent(name)
    what = "W1 from W (the tangent vectors), " if carries else ""
    state, tangent = step_body(name, tableau, equations, "vectors")
    return [f"def rk_step_{name}{STEP_SIGNATURE}:",
            f'    """One {tableau.name} step: y1, f1 = f(y1) from y, f = f(y); {what}'
            f'{"" if carries else "the stages into K, Z; "}with tangent vectors, the stages\' contacts (generated)."""',
            *state, *tangent]


def step_body(name: str, tableau: ButcherTableau, equations, tangent: str) -> tuple[list[str], list[str]]:
    """(the state's statements, the tangent's) of one step of the tableau, indented for a
    function body.

    tangent: "vectors", whatever W holds (none, one or many vectors: the contacts are
    stored and the vectors stepped under `if tangent:`, and the tangent's part loops over
    them); "one", exactly one vector, W[0] (nothing guarded, no loop); "none", the state
    alone (the tangent's part is empty). The lane form of kernels/lanes.py takes "none"
    and "one"; the statements are the same in every mode, so they round alike."""
    if tangent not in ("vectors", "one", "none"):
        raise ValueError(f"tangent = {tangent!r}: must be 'vectors', 'one' or 'none'")
    guarded, with_tangent = tangent == "vectors", tangent != "none"
    # inside `if tangent:` when the step decides at run time, else in the body itself
    indent = "        " if guarded else "    "
    guard = ["    if tangent:"] if guarded else []
    n = equations.n_state
    carries = carries_tangent(name)
    if carries and tableau.dense is not None:
        raise ValueError(f"{name}: a fixed-step tableau with dense output would need its stages stored")
    needed = set(int(i) for i in np.flatnonzero(tableau.tangent_stages()))

    def derivative(inputs: list[str], cw: str, sw: str, into: str) -> list[str]:
        body, outputs = equations.rhs_body.render(inputs, cw, sw, suffix=f"_{into}")
        return [_open_dead_zones(line) for line in body] + [f"    {into}{r} = {expression}"
                                                            for r, expression in enumerate(outputs)]

    def keep(i: int, stage_input_: str, derivative_: str) -> list[str]:
        # an embedded pair's stages, stored as soon as made (no stage value lives to the
        # step's end); a fixed step's are read by nothing after it
        if carries:
            return []
        return ([f"    Z[{i}, {r}] = {stage_input_}{r}" for r in range(n)]
                + [f"    K[{i}, {r}] = {derivative_}{r}" for r in range(n)])

    stages = tableau.stages
    lines = [f"    u{r} = y[{r}]" for r in range(n)] + [f"    k0_{r} = f[{r}]" for r in range(n)]
    # every input is read before the first store, which the compiler must assume may alias it
    lines += [f"    cw{i}, sw{i} = cw[{i}], sw[{i}]" for i in range(1, stages)]
    if guarded:
        lines.append("    tangent = W.shape[0] > 0")
    lines += keep(0, "u", "k0_")
    # the solution's sum as the stages come (an FSAL pair's solution is its last stage input)
    solution_sums = [] if tableau.fsal else [running_sum(tableau.b, r) for r in range(n)]
    lines += _partial_sums(solution_sums, 0, "    ")
    for i in range(1, stages):
        lines += [f"    z{i}_{r} = {stage_input(tableau.a[i, :i], r)}" for r in range(n)]
        lines += derivative([f"z{i}_{r}" for r in range(n)], f"cw{i}", f"sw{i}", f"k{i}_")
        lines += keep(i, f"z{i}_", f"k{i}_")
        lines += _partial_sums(solution_sums, i, "    ")
        if with_tangent and i in needed:
            lines += guard + _store_contacts(i, equations.rhs_body.rename(equations.engagement_body.outputs, f"_k{i}_"),
                                             n, indent)
    if tableau.fsal:
        solution, slope = f"z{stages - 1}_", f"k{stages - 1}_"
    else:
        lines += [f"    w{r} = {final}" for r, (_, final) in enumerate(solution_sums)]
        lines += derivative([f"w{r}" for r in range(n)], "cw_end", "sw_end", "g")
        solution, slope = "w", "g"
    lines += [f"    y1[{r}] = {solution}{r}" for r in range(n)] + [f"    f1[{r}] = {slope}{r}" for r in range(n)]
    if with_tangent and 0 in needed:
        # stage 0 is the start state, whose right-hand side the step does not evaluate
        body, conditions = equations.engagement_body.render([f"u{r}" for r in range(n)], "cw0", "sw0",
                                                            indent=indent[4:], suffix="_e0_")
        lines += guard + [f"{indent}cw0, sw0 = cw[0], sw[0]"] + body + [
            f"{indent}Z[0, {n + q}] = {contact_value(c)}" for q, c in enumerate(conditions)]
    tangent_lines = []
    if with_tangent and carries:
        tangent_lines = guard + _read_contacts(tableau, equations, indent, phases=True)
        tangent_lines += _tangent_loop(tableau, equations, indent, phase="t", loop=guarded)
    return lines, tangent_lines


_DEAD_ZONE = re.compile(r"dead_zone\((\w+), (\w+)\)")


def _open_dead_zones(line: str) -> str:
    """dead_zone(x, b) written as its expression: numba inlines a call by re-running its
    passes on the callee, some 50 ms of compile time for each of the step's dozens of calls;
    the same operations, so the same bits."""
    return _DEAD_ZONE.sub(lambda m: f"({m[1]} - min(max({m[1]}, -{m[2]}), {m[2]}))", line)


def _contact(i: int, q: int) -> str:
    # not c<i>_<q>: the bodies name the harmonics of a mesh's phase c<j>_<h>
    return f"on{i}_{q}"


def _store_contacts(i: int, conditions: list[str], n: int, indent: str) -> list[str]:
    """Z[i, n + q] = 1.0 where contact q of stage i is engaged, else 0.0 (with a tangent
    only): from the stage's own locals, the engagement's expressions on the same values.

    Stored, not kept in locals: live to the step's end they cost registers in every step,
    and a branch that only assigns locals is turned by the compiler into compares made on
    every step, tangent or not (measured: 263 against 200 ns a step without a tangent)."""
    return [f"{indent}Z[{i}, {n + q}] = {contact_value(c)}" for q, c in enumerate(conditions)]


def _read_contacts(tableau: ButcherTableau, equations, indent: str, phases: bool = False) -> list[str]:
    """on<i>_<q> from Z[i, n + q] for every stage the tangent needs; with phases, the stage
    phases again as tcw<i>, tsw<i> (not kept live through the step)."""
    n, n_contacts = equations.n_state, equations.n_mesh + equations.n_bearing
    lines = []
    for i in np.flatnonzero(tableau.tangent_stages()):
        if phases:
            lines.append(f"{indent}tcw{i}, tsw{i} = cw[{i}], sw[{i}]")
        lines += [f"{indent}{_contact(i, q)} = Z[{i}, {n + q}]" for q in range(n_contacts)]
    return lines


def _tangent_loop(tableau: ButcherTableau, equations, indent: str, phase: str = "", loop: bool = True) -> list[str]:
    """W1[t] = W[t] + h sum_i b_i J_i W_i[t] for every tangent vector t, with the contacts
    on<i>_<q> of each stage and the stage phases <phase>cw<i>, <phase>sw<i> in locals.

    The statements of each stage's Jacobian that do not read the tangent vector (parameter
    loads, phases, excitation) come before the loop, once per stage: inside it the stores
    into W1 would make the compiler reload every parameter for each vector. loop=False:
    exactly one vector, W[0], and no loop."""
    n, n_contacts = equations.n_state, equations.n_mesh + equations.n_bearing
    inner, t = (indent + "    ", "t") if loop else (indent, "0")
    before, lines = [], [f"{indent}for t in range(W.shape[0]):"] if loop else []
    lines += [f"{inner}wu{r} = W[{t}, {r}]" for r in range(n)]
    sums = [running_sum(tableau.b, r, "wu", "wk", "wsb") for r in range(n)]
    for i in np.flatnonzero(tableau.tangent_stages()):
        inputs = [f"wu{r}" if i == 0 else f"wz{i}_{r}" for r in range(n)]
        if i > 0:
            lines += [f"{inner}wz{i}_{r} = {stage_input(tableau.a[i, :i], r, 'wu', 'wk')}" for r in range(n)]
        body, outputs = equations.jvp_body.render(inputs, f"{phase}cw{i}", f"{phase}sw{i}",
                                                  [_contact(i, q) for q in range(n_contacts)], suffix=f"_j{i}_")
        variant = set(inputs)
        for line in body:
            target, expression = (part.strip() for part in line.split("=", 1))
            if variant & set(re.findall(r"\w+", expression)):
                variant.add(target)
                lines.append(f"{inner}{line.strip()}")
            else:
                before.append(f"{indent}{line.strip()}")
        lines += [f"{inner}wk{i}_{r} = {expression}" for r, expression in enumerate(outputs)]
        lines += _partial_sums(sums, i, inner)
    lines += [f"{inner}W1[{t}, {r}] = {final}" for r, (_, final) in enumerate(sums)]
    return before + lines


def _tangent_step_source(name: str, tableau: ButcherTableau, equations) -> list[str]:
    """`tangent_step_<name>`: the variational equations over an accepted step of an embedded
    pair, per tangent vector, with the contacts its step stored in Z or those given."""
    n_contacts = equations.n_mesh + equations.n_bearing
    needed = [int(i) for i in np.flatnonzero(tableau.tangent_stages())]
    lines = [f"def tangent_step_{name}(W, h, cw, sw, Z, p, cf, W1, engaged, from_stages):",
             f'    """W1 = W + h sum_i b_i J_i W_i over one {tableau.name} step (generated; see step.py)."""',
             *[f"    cw{i}, sw{i} = cw[{i}], sw[{i}]" for i in needed],
             "    if from_stages:"]
    lines += _read_contacts(tableau, equations, "        ")
    lines.append("    else:")
    lines += [f"        {_contact(i, q)} = engaged[{q}]" for i in needed for q in range(n_contacts)]
    return lines + _tangent_loop(tableau, equations, "    ")


def step_source(methods: dict[str, ButcherTableau], equations) -> str:
    """Source of `rk_step_<name>` and `tangent_step_<name>` for every tableau, on one gear
    train's generated equations (the member loop calls them by name: core/drive.py).

    rk_step_<name>(y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, W, W1): cw, sw
    the phase at each stage, cw_end, sw_end at the step end (for f1 unless FSAL); an
    embedded pair also stores stage derivatives in K and inputs in Z (row i: stage i).
    W, W1 (n_tan, n): tangent vectors at the step's start and end; with vectors, each
    stage's contacts go into Z[i, n:] (from its own state: a step may cross a surface),
    and a fixed step advances W itself.

    tangent_step_<name>(W, h, cw, sw, Z, p, cf, W1, engaged, from_stages), embedded pairs
    only: the vectors over the step just accepted, with the contacts of Z[i, n:]
    (from_stages) or those of `engaged` (steps that end on the surfaces they meet)."""
    lines = []
    for name, tableau in methods.items():
        # the member loop's controller for this tableau (kernels/core/drive.py), as run_fixed
        # and run_adaptive choose it
        lines += [f"IS_ADAPTIVE_{name} = {name in ADAPTIVE_METHODS}", ""]
        lines += _step_source(name, tableau, equations) + [""]
        if not carries_tangent(name):
            lines += _tangent_step_source(name, tableau, equations) + [""]
    return "\n".join(lines)
