"""Speed of the integration core, and against SciPy solve_ivp at the same accuracy.

    python benchmarks/bench_kernels.py [--quick] [--members N] [--json results.json]

The kernel timings and compile times are those of `geardyn bench` (geardyn.cli.bench);
the SciPy part integrates the same dimensionless equations written independently in
numpy (tests/oracle.py, the oracle the kernel tests check the generated code against).
See benchmarks/README.md for what is measured.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from oracle import NumpyModel  # noqa: E402

from geardyn.cli.bench import OMEGA, _best, _setup, render, run_benchmarks  # noqa: E402


def _period_end_states(compiled, y0, periods, n_steps):
    from geardyn.integrate import run_fixed

    out = [y0]
    y = y0[:, None]
    for _ in range(periods):
        y = run_fixed(compiled, compiled.column[:, None], y, 1, n_steps).state
        out.append(y[:, 0])
    return np.array(out)


def scipy_comparison(members: int = 256, periods: int = 20, quick: bool = False, log=lambda msg: None) -> dict:
    """solve_ivp (RK45, DOP853) at the tolerance matching RK4's error, against run_fixed, per trajectory."""
    from scipy.integrate import solve_ivp

    from geardyn.integrate import run_fixed

    system, compiled, n_steps, y0, columns, states = _setup(members)
    f = NumpyModel(compiled)
    T = 2 * math.pi / OMEGA
    t_eval = np.arange(periods + 1) * T
    log(f"DOP853 reference over {periods} periods (rtol 1e-12)...")
    reference = solve_ivp(f, (0.0, periods * T), y0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval).y.T

    def error(states_):
        return float(np.abs(states_ - reference).max())

    target = error(_period_end_states(compiled, y0, periods, n_steps))
    repeats = 2 if quick else 3
    one = compiled.column[:, None]
    single = _best(lambda: run_fixed(compiled, one, y0[:, None], periods, n_steps), 20 * repeats)
    ensemble = _best(lambda: run_fixed(compiled, columns, states, periods, n_steps), 3 * repeats) / members
    result = dict(periods=periods, geardyn_error=target, geardyn_seconds_single=single,
                  geardyn_seconds_per_trajectory_ensemble=ensemble, methods=[])
    for method in ("RK45", "DOP853"):
        log(f"{method}: searching the tolerance that matches RK4's error {target:.2g}...")

        def solve(tol):
            return solve_ivp(f, (0.0, periods * T), y0, method=method, rtol=tol, atol=tol, t_eval=t_eval)

        good, bad = None, None
        for exponent in range(-2, -13, -1):
            if error(solve(10.0 ** exponent).y.T) <= target:
                good = float(exponent)
                break
            bad = float(exponent)
        if good is None:
            continue
        if bad is not None:
            for _ in range(3 if quick else 5):
                mid = 0.5 * (good + bad)
                if error(solve(10.0 ** mid).y.T) <= target:
                    good = mid
                else:
                    bad = mid
        tol = 10.0 ** good
        sol = solve(tol)
        seconds = _best(lambda: solve(tol), repeats)
        result["methods"].append(dict(method=method, rtol=tol, error=error(sol.y.T), rhs_evaluations=int(sol.nfev),
                                      seconds_per_trajectory=seconds, ratio_single=seconds / single,
                                      ratio_ensemble=seconds / ensemble))
    return result


def render_scipy(c: dict, console: Console) -> None:
    table = Table(title=f"vs scipy solve_ivp, same equations, same accuracy over {c['periods']} periods "
                        "(error: max |y - y_ref| at the period ends)", title_justify="left")
    for col in ("solver", "rtol", "error", "RHS evals", "s/trajectory", "x single", "x ensemble"):
        table.add_column(col, justify="left" if col == "solver" else "right")
    table.add_row("RK4 single", "-", f"{c['geardyn_error']:.2g}", "-", f"{c['geardyn_seconds_single']:.3g}", "1", "-")
    table.add_row("RK4 ensemble", "-", f"{c['geardyn_error']:.2g}", "-",
                  f"{c['geardyn_seconds_per_trajectory_ensemble']:.3g}", "-", "1")
    for m in c["methods"]:
        table.add_row(m["method"], f"{m['rtol']:.2g}", f"{m['error']:.2g}", str(m["rhs_evaluations"]),
                      f"{m['seconds_per_trajectory']:.3g}", f"{m['ratio_single']:.0f}", f"{m['ratio_ensemble']:.0f}")
    console.print(table)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes and fewer repeats")
    parser.add_argument("--members", type=int, default=None, help="ensemble size (default 256, 64 with --quick)")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)
    log = Console(stderr=True)
    say = lambda msg: log.print(f"[dim]{msg}[/dim]", highlight=False)  # noqa: E731
    results = run_benchmarks(quick=args.quick, members=args.members, log=say)
    members = args.members or (64 if args.quick else 256)
    results["scipy"] = scipy_comparison(members, periods=10 if args.quick else 20, quick=args.quick, log=say)
    out = Console()
    render(results, out)
    render_scipy(results["scipy"], out)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
