"""Runge-Kutta methods as data: the tableaux check themselves, and the one stepper keeps
each method's order."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import geardyn
from geardyn.analysis.simulate import initial_state
from geardyn.integrate import run_fixed
from geardyn.kernels.tableau import DOPRI5, METHODS, RK4, RK38, ButcherTableau, order_defects, rooted_trees


def test_the_number_of_rooted_trees_is_the_known_sequence():
    assert [len(rooted_trees(q)) for q in range(1, 8)] == [1, 1, 2, 4, 9, 20, 48]      # OEIS A000081


@pytest.mark.parametrize("tableau", [RK4, RK38, DOPRI5])
def test_the_order_conditions_hold_up_to_the_stated_order_and_fail_above(tableau):
    assert max(abs(d) for _, d in order_defects(tableau.a, tableau.b, tableau.c, tableau.order)) < 1e-14
    above = order_defects(tableau.a, tableau.b, tableau.c, tableau.order + 1)
    assert max(abs(d) for _, d in above) > 1e-4                   # not of the next order


def test_the_embedded_pair_and_the_dense_output_of_dopri5():
    b_hat = DOPRI5.b - DOPRI5.b_error
    assert max(abs(d) for _, d in order_defects(DOPRI5.a, b_hat, DOPRI5.c, 4)) < 1e-14
    assert max(abs(d) for _, d in order_defects(DOPRI5.a, b_hat, DOPRI5.c, 5)) > 1e-5
    np.testing.assert_allclose(DOPRI5.dense.sum(axis=1), DOPRI5.b, atol=1e-15)


def test_fsal_is_derived_not_declared():
    assert DOPRI5.fsal and not RK4.fsal and not RK38.fsal
    assert list(DOPRI5.tangent_stages()) == [True] * 6 + [False]   # the FSAL stage only serves the error


@pytest.mark.parametrize("change,field", [
    (lambda a, b, c: (a, b + np.array([0, 0, 0, 1e-6]), c), "b"),       # weights
    (lambda a, b, c: (a + _bump(a), b, c + _bump(a).sum(1)), "b"),     # a stage coefficient
    (lambda a, b, c: (a, b, c + np.array([0, 0, 1e-3, 0])), "c"),       # row sums
    (lambda a, b, c: (a + np.triu(np.ones((4, 4))) * 0.1, b, c), "a"),   # not explicit
])
def test_a_wrong_coefficient_is_refused(change, field):
    a, b, c = change(RK4.a.copy(), RK4.b.copy(), RK4.c.copy())
    with pytest.raises(geardyn.GeardynInputError, match=rf"rk4\.{field}"):
        ButcherTableau("rk4", 4, a, b, c)


def _bump(a):
    """A change of a[3, 2] (with c kept equal to the row sums): order 4 is lost."""
    out = np.zeros_like(a)
    out[3, 2] = 1e-3
    return out


@pytest.mark.parametrize("method", ["rk4", "rk38"])
def test_the_generic_stepper_keeps_the_order_of_the_tableau(method):
    """Linear, smooth single pair (no backlash, constant stiffness): errors fall by 2^4."""
    system = geardyn.load("single-pair").with_params(omega=0.7, b=0, k_a=0)
    cs = system.compile("reduced")
    y0 = initial_state(system, "reduced")[:, None]
    reference = run_fixed(cs, cs.column[:, None], y0, 2, 4096, method=method).state
    errors = [np.abs(run_fixed(cs, cs.column[:, None], y0, 2, n, method=method).state - reference).max()
              for n in (32, 64, 128)]
    for coarse, fine in zip(errors, errors[1:]):
        assert 14 < coarse / fine < 18


@pytest.mark.parametrize("name", sorted(METHODS))
def test_the_written_out_stage_inputs_are_the_tableau(name):
    """kernels/stages.py writes each stage input and the solution out with the tableau's
    coefficients as literals: every row, evaluated as the steps write it, equals
    base + h sum_l a[row, l] K_l (b for the solution)."""
    from geardyn.kernels.stages import stage_input

    tableau = METHODS[name]
    rng = np.random.default_rng(3)
    n = 6
    base, K, h = rng.normal(size=n), rng.normal(size=(tableau.stages, n)), 0.137
    values = {"h": h, **{f"u{r}": base[r] for r in range(n)},
              **{f"k{l}_{r}": K[l, r] for l in range(tableau.stages) for r in range(n)}}
    rows = [tableau.a[i, :i] for i in range(1, tableau.stages)] + [tableau.b]
    for coefficients in rows:
        out = np.array([eval(stage_input(coefficients, r), {}, values) for r in range(n)])
        expected = base + h * (coefficients @ K[:len(coefficients)])
        np.testing.assert_allclose(out, expected, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("name", sorted(METHODS))
def test_the_running_sums_are_the_stage_inputs_bit_for_bit(name):
    """running_sum forms a row's weighted sum as its stages come; run in stage order, its
    statements give stage_input's numbers exactly (the same operations, in the same order),
    plain and with the steps' fused multiply-adds, on data where another order rounds
    differently (checked: reversing the terms changes some component)."""
    from geardyn.kernels.fused import fused_line
    from geardyn.kernels.stages import running_sum, stage_input

    tableau = METHODS[name]
    rng = np.random.default_rng(4)
    n = 40
    base, K, h = rng.normal(size=n), rng.normal(size=(tableau.stages, n)) * 10.0 ** rng.integers(-8, 8, (1, n)), 0.137
    values = {"h": h, "fma": _fma_exact,
              **{f"u{r}": base[r] for r in range(n)},
              **{f"k{l}_{r}": K[l, r] for l in range(tableau.stages) for r in range(n)}}
    rows = [tableau.b] + [tableau.a[i, :i] for i in range(1, tableau.stages)]
    reordered = False
    for coefficients in rows:
        for fuse in (False, True):
            line = (lambda text: fused_line("    x = " + text).split("=", 1)[1]) if fuse else (lambda text: text)
            for r in range(n):
                statements, final = running_sum(coefficients, r)
                scope = dict(values)
                for stage in range(tableau.stages):
                    if stage in statements:
                        target, expression = statements[stage].split(" = ", 1)
                        scope[target] = eval(line(expression), {}, scope)
                assert eval(line(final), {}, scope) == eval(line(stage_input(coefficients, r)), {}, values)
            terms = [(l, c) for l, c in enumerate(coefficients) if c != 0.0]
            if len(terms) > 2 and not fuse:
                forward = [sum((c * K[l, r] for l, c in terms), 0.0) for r in range(n)]
                backward = [sum((c * K[l, r] for l, c in reversed(terms)), 0.0) for r in range(n)]
                reordered |= forward != backward
    assert reordered or all(np.count_nonzero(row) <= 2 for row in rows)


def test_a_single_power_of_two_coefficient_moves_onto_h_with_the_same_bits():
    """RK4's stage inputs u + h (k / 2) are written u + (h / 2) k (one product for every
    component): with the steps' fused multiply-add both give the same number, on data of
    every magnitude; a coefficient that is not a power of two (1/3) is left as it was, and
    moving it would change bits (checked here, so the test can tell)."""
    from geardyn.kernels.fused import fused_line
    from geardyn.kernels.stages import stage_input

    rng = np.random.default_rng(5)
    n = 400
    base = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, n)
    slope = rng.normal(size=n) * 10.0 ** rng.integers(-12, 12, n)
    h = 0.0981747704246810387

    def run(text, r, value):
        scope = {"h": h, "fma": _fma_exact, f"u{r}": base[r], f"k0_{r}": slope[r]}
        return eval(fused_line("    x = " + text).split("=", 1)[1], {}, scope)

    folded_rows = [row for name in METHODS for row in
                   (METHODS[name].a[i, :i] for i in range(1, METHODS[name].stages)) if "* h) *" in stage_input(row, 0)]
    assert any(list(row) == [0.5] for row in folded_rows)
    for value in (0.5, -0.5, 0.25, 2.0):
        assert "* h) *" in stage_input([value], 0)
        for r in range(n):
            assert run(stage_input([value], r), r, value) == run(f"u{r} + h * ({value!r} * k0_{r})", r, value)
    third = 1.0 / 3.0
    assert "* h) *" not in stage_input([third], 0)
    moved = [run(f"u{r} + ({third!r} * h) * k0_{r}", r, third) for r in range(n)]
    kept = [run(stage_input([third], r), r, third) for r in range(n)]
    assert moved != kept


def _fma_exact(a, b, c):
    """a b + c rounded once, from exact rational arithmetic (what llvm.fma gives)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))
