"""The stage sums of every registered tableau, written out as code.

A Runge-Kutta step forms s + 1 weighted sums of its stage derivatives,
out = base + h sum_l coefficient_l K_l (one per stage input, one with the weights b).
Read from the tableau at run time, each sum is a loop over coefficients that are mostly
zero, with a branch per term, and it costs as much as the equations. Written out with
the tableau's nonzero coefficients as literals, each sum is one pass over the components
that the compiler vectorises. The tableau stays the single source: this text is made
from it, and `stage_sum` is the one function the stepper calls.

The sum runs over the terms in stage order, as the loop it replaces did, so the numbers
do not depend on which form is used.
"""

from __future__ import annotations

from geardyn.kernels.tableau import ButcherTableau


def _terms(coefficients) -> str:
    parts = []
    for l, value in enumerate(coefficients):
        value = float(value)
        if value == 0.0:
            continue
        parts.append(f"K[{l}, r]" if value == 1.0 else f"{value!r} * K[{l}, r]")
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


def method_index(methods: dict[str, ButcherTableau], name: str) -> int:
    """The `method` argument of stage_sum for a tableau name."""
    return list(methods).index(name)
