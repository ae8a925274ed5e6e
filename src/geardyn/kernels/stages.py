"""The stage sums and the steps of every registered tableau, written out as code.

A Runge-Kutta step forms s + 1 weighted sums of its stage derivatives,
out = base + h sum_l coefficient_l K_l (one per stage input, one with the weights b).
Read from the tableau at run time, each sum is a loop over coefficients that are mostly
zero, with a branch per term, and it costs as much as the equations. Written out with
the tableau's nonzero coefficients as literals, each sum is one pass over the components
that the compiler vectorises. The tableau stays the single source: this text is made
from it, and `stage_sum` is the one function the stepper calls.

The sum runs over the terms in stage order, as the loop it replaces did, so the numbers
do not depend on which form is used.

The step itself is written out the same way, per tableau and per gear train (it needs
the number of states): `rk_step` reads the state into scalars, forms each stage input
with the stage sum's expression, calls the generated `rhs_values` (inlined) and writes
only the solution and its derivative. Stage derivatives and inputs stay in registers;
they are stored into K and Z only when something reads them after the step (the error
estimate and dense output of embedded pairs, the tangent equations' contacts), which
halves a fixed RK4 step of the locomotive against the loop over stage arrays.
"""

from __future__ import annotations

from geardyn.kernels.tableau import ButcherTableau


def _terms(coefficients, stage=lambda l: f"K[{l}, r]") -> str:
    parts = []
    for l, value in enumerate(coefficients):
        value = float(value)
        if value == 0.0:
            continue
        parts.append(stage(l) if value == 1.0 else f"{value!r} * {stage(l)}")
    return " + ".join(parts) if parts else "0.0"


def _sum_loop(coefficients, indent: str) -> list[str]:
    return [f"{indent}for r in range(base.shape[0]):",
            f"{indent}    out[r] = base[r] + h * ({_terms(coefficients)})"]


def stage_sum_source(methods: dict[str, ButcherTableau]) -> str:
    """Source of `stage_sum(method, row, base, h, K, out)` for the tableaux in `methods`.

    method: the tableau's position in `methods`; row 0: the first stage's input (base
    itself); row 1 .. s - 1: the input of stage row (coefficients a[row, :row]); row s:
    the solution (coefficients b).
    """
    lines = ["def stage_sum(method, row, base, h, K, out):",
             '    """out = base + h sum_l coefficient[row, l] K[l] of tableau `method` (generated)."""',
             "    if row == 0:",
             "        for r in range(base.shape[0]):",
             "            out[r] = base[r]",
             "        return"]
    for index, tableau in enumerate(methods.values()):
        lines.append(f"    {'if' if index == 0 else 'elif'} method == {index}:  # {tableau.name}")
        for row in range(1, tableau.stages):
            lines.append(f"        {'if' if row == 1 else 'elif'} row == {row}:")
            lines += _sum_loop(tableau.a[row, :row], " " * 12)
        lines.append("        else:")
        lines += _sum_loop(tableau.b, " " * 12)
    return "\n".join(lines) + "\n"


def _step_source(name: str, tableau: ButcherTableau, n: int) -> list[str]:
    """`rk_step_<name>`: one step of the tableau on n scalar states (see the module docstring)."""
    def names(prefix: str) -> str:
        return ", ".join(f"{prefix}{r}" for r in range(n))

    def stage_input(coefficients, r: int) -> str:
        # the stage sum's expression exactly, so both forms round alike
        return f"u{r} + h * ({_terms(coefficients, lambda l: f'k{l}_{r}')})"

    def keep(i: int, stage_input: str, derivative: str) -> list[str]:
        # stored as soon as made, so that no stage value has to live to the step's end
        return (["    if keep:"] + [f"        Z[{i}, {r}] = {stage_input}{r}" for r in range(n)]
                + [f"        K[{i}, {r}] = {derivative}{r}" for r in range(n)])

    stages = tableau.stages
    lines = [f"def rk_step_{name}(y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, keep):",
             f'    """One {tableau.name} step: y1, f1 from y, f = f(y); K, Z filled only if keep (generated)."""',
             f"    {names('u')}, = " + ", ".join(f"y[{r}]" for r in range(n)),
             f"    {names('k0_')}, = " + ", ".join(f"f[{r}]" for r in range(n))]
    lines += keep(0, "u", "k0_")
    for i in range(1, stages):
        lines += [f"    z{i}_{r} = {stage_input(tableau.a[i, :i], r)}" for r in range(n)]
        lines.append(f"    {names(f'k{i}_')}, = rhs_values({names(f'z{i}_')}, cw[{i}], sw[{i}], p, cf)")
        lines += keep(i, f"z{i}_", f"k{i}_")
    if tableau.fsal:
        solution, derivative = f"z{stages - 1}_", f"k{stages - 1}_"
    else:
        lines += [f"    w{r} = {stage_input(tableau.b, r)}" for r in range(n)]
        lines.append(f"    {names('g')}, = rhs_values({names('w')}, cw_end, sw_end, p, cf)")
        solution, derivative = "w", "g"
    lines += [f"    y1[{r}] = {solution}{r}" for r in range(n)] + [f"    f1[{r}] = {derivative}{r}" for r in range(n)]
    return lines


def step_source(methods: dict[str, ButcherTableau], n_state: int) -> str:
    """Source of `rk_step(method, y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, keep)`
    and of the per-tableau steps it dispatches to, for a system of n_state states.

    cw, sw: the phase at each stage; cw_end, sw_end: at the step end (for f1 when the
    method is not FSAL; an FSAL method's last stage is f1). keep: also store the stage
    derivatives in K and the stage inputs in Z (row i: stage i)."""
    lines = []
    for name, tableau in methods.items():
        lines += _step_source(name, tableau, n_state) + [""]
    lines += ["def rk_step(method, y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, keep):",
              '    """One step of tableau `method` (its position in the registry; generated)."""']
    for index, name in enumerate(methods):
        lines += [f"    {'if' if index == 0 else 'elif'} method == {index}:",
                  f"        rk_step_{name}(y, f, h, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, keep)"]
    return "\n".join(lines) + "\n"


def method_index(methods: dict[str, ButcherTableau], name: str) -> int:
    """The `method` argument of stage_sum for a tableau name."""
    return list(methods).index(name)
