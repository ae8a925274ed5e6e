"""`geardyn bench`: speed of the integration core.

Measured on the locomotive (reduced form, RK4, its default steps per period):

* ns per trajectory-step of run_fixed for a single trajectory and an ensemble, serial
  (one core) and parallel (one thread per core), with and without the tangent
  (Lyapunov) equations;
* the time to make the kernel of a gear train in a fresh process, with an empty and
  with a warm cache.

Times are wall-clock minima over repeats (the machine may be shared). The ratio to
SciPy solve_ivp at equal accuracy needs the numpy oracle of the test suite:
benchmarks/bench_kernels.py runs these and that comparison from a source checkout.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import app, console, err_console

OMEGA = 1.05


def _best(fn, repeats: int) -> float:
    """Minimum wall time of fn() over repeats."""
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _setup(members: int):
    import geardyn
    from geardyn.analysis.simulate import initial_state
    from geardyn.integrate import steps_per_period

    system = geardyn.load("locomotive").with_params(omega=OMEGA)
    compiled = system.compile("reduced")
    n_steps = steps_per_period(OMEGA, system.natural_frequencies().max())
    y0 = initial_state(system, "reduced")
    # an omega sweep around OMEGA, as in a bifurcation diagram
    omegas = OMEGA * np.linspace(0.9, 1.1, members)
    columns = np.repeat(compiled.column[:, None], members, axis=1)
    columns[compiled.layout.omega] = omegas
    states = np.repeat(y0[:, None], members, axis=1)
    return system, compiled, n_steps, y0, np.ascontiguousarray(columns), states


def kernel_timings(members: int = 256, quick: bool = False, log=lambda msg: None) -> tuple[list[dict], dict]:
    """ns per trajectory-step of run_fixed: single trajectory and ensemble, serial and parallel."""
    from geardyn.integrate import run_fixed, thread_count

    system, compiled, n_steps, y0, columns, states = _setup(members)
    one = compiled.column[:, None]
    log("compiling the kernels (first run after an install or an edit only)...")
    for parallel in (False, True):
        for tangent in (False, True):
            run_fixed(compiled, columns[:, :9], states[:, :9], 1, n_steps, with_tangent=tangent, parallel=parallel)
            run_fixed(compiled, one, y0[:, None], 1, n_steps, with_tangent=tangent, parallel=parallel)
    # many short repeats: their minimum is robust to other load on a shared machine
    repeats = 5 if quick else 15
    single_periods = 100 if quick else 300
    ensemble_periods = max(1, (5 if quick else 20) * 256 // members)
    rows = []
    cases = [("single trajectory", 1, False), (f"ensemble of {members}", members, False),
             (f"ensemble of {members}", members, True)]
    for label, M, parallel in cases:
        P = single_periods if M == 1 else ensemble_periods
        cols, ys = (one, y0[:, None]) if M == 1 else (columns, states)
        for tangent in (False, True):
            log(f"timing {label}, {'parallel' if parallel else 'serial'}, tangent {'on' if tangent else 'off'}")
            seconds = _best(lambda: run_fixed(compiled, cols, ys, P, n_steps, with_tangent=tangent,
                                              parallel=parallel), repeats)
            rows.append(dict(case=label, members=M, mode="parallel" if parallel else "serial",
                             threads=thread_count() if parallel else 1, tangent=tangent,
                             periods=P, steps_per_period=n_steps,
                             ns_per_trajectory_step=seconds / (M * P * n_steps) * 1e9))
    setup = dict(system=system.name, form="reduced", method="rk4", omega=OMEGA, steps_per_period=n_steps)
    return rows, setup


def compile_times(log=lambda msg: None) -> dict:
    """Seconds to make the kernel of a new gear train: cold (empty cache, fresh process) and
    cached (a second fresh process finding the cache), each including the import of geardyn."""
    import subprocess
    import sys
    import tempfile

    script = ("import time, geardyn; from geardyn.analysis.simulate import initial_state; "
              "from geardyn.integrate import run_fixed; s = geardyn.load('locomotive'); cs = s.compile('reduced'); "
              "t = time.perf_counter(); run_fixed(cs, cs.column[:, None], initial_state(s, 'reduced')[:, None], 1, 64); "
              "print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, GEARDYN_CACHE_DIR=cache)
        for label in ("cold", "cached"):
            log(f"compile time, {label} cache (fresh process)...")
            done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
            out[label] = float(done.stdout.strip().splitlines()[-1])
    return out


def run_benchmarks(quick: bool = False, members: int | None = None, log=lambda msg: None) -> dict:
    """Everything `geardyn bench` reports, as a JSON-ready dict."""
    from importlib.metadata import version

    members = members or (64 if quick else 256)
    rows, setup = kernel_timings(members, quick, log)
    return dict(setup=setup, kernel=rows, compile_seconds=compile_times(log),
                machine=dict(cpu=platform.processor() or platform.machine(), cpu_count=os.cpu_count(),
                             python=platform.python_version(),
                             numpy=np.__version__, numba=version("numba"), scipy=version("scipy")),
                quick=quick)


def render(results: dict, console_=console):
    """The two rich tables of `geardyn bench`."""
    s = results["setup"]
    table = Table(title=f"run_fixed, {s['system']} ({s['form']}, {s['method'].upper()}, omega {s['omega']}, "
                        f"{s['steps_per_period']} steps/period): ns per trajectory-step", title_justify="left")
    for col in ("case", "cores", "no tangent", "tangent"):
        table.add_column(col, justify="left" if col == "case" else "right")
    by_case = {}
    for row in results["kernel"]:
        by_case.setdefault((row["case"], row["mode"], row["threads"]), {})[row["tangent"]] = row
    for (case, mode, threads), pair in by_case.items():
        table.add_row(case, "1" if mode == "serial" else f"{threads} (parallel)",
                      f"{pair[False]['ns_per_trajectory_step']:.0f}", f"{pair[True]['ns_per_trajectory_step']:.0f}")
    console_.print(table)
    c = results["compile_seconds"]
    console_.print(f"kernel of a new gear train (first call in a fresh process): {c['cold']:.1f} s with an empty "
                   f"cache, {c['cached']:.2f} s cached", highlight=False)
    mach = results["machine"]
    console_.print(f"{mach['cpu_count']} CPUs; numpy {mach['numpy']}, numba {mach['numba']}, scipy {mach['scipy']}; "
                   "wall-clock minima over repeats. The ratio to SciPy solve_ivp at equal accuracy: "
                   "python benchmarks/bench_kernels.py (it needs a source checkout).", highlight=False)


@app.command()
def bench(quick: bool = typer.Option(False, "--quick",
                                     help="smaller sizes and fewer repeats (about 10 s once the kernels are compiled)"),
          members: int = typer.Option(None, "--members", help="ensemble size (default 256, 64 with --quick)"),
          json_: Path = typer.Option(None, "--json", help="also write the numbers to this JSON file")):
    """Time the integration core: ns per trajectory-step, tangents, threads, compile time."""
    from geardyn.errors import GeardynInputError

    if members is not None and members < 1:
        raise GeardynInputError("--members", members, "must be >= 1")
    results = run_benchmarks(quick=quick, members=members,
                             log=lambda msg: err_console.print(f"[dim]{msg}[/dim]", highlight=False))
    render(results)
    if json_ is not None:
        json_.write_text(json.dumps(results, indent=2))
        console.print(f"wrote {json_}")
