"""`geardyn design`: the backlash design chart over speed (rpm) and half backlash (um) at a load."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from geardyn.cli.common import GEAR_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, app, console, load_point, solver_config


@app.command("design")
def design_command(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
                   set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
                   rpm_range: tuple[float, float, int] = typer.Option(..., "--rpm-range", metavar="START STOP NUM",
                                                                      help="speeds of --gear, rpm (the map's x axis)"),
                   backlash_range: tuple[float, float, int] = typer.Option(
                       ..., "--backlash-range", metavar="START STOP NUM",
                       help="half backlash of every mesh, um (one map row per value)"),
                   torque: float = typer.Option(None, "--torque", help=TORQUE_HELP + " (default: the system's)"),
                   gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
                   kv_limit: float = typer.Option(1.5, "--kv-limit", help="largest acceptable K_vmax on any mesh"),
                   direction: str = typer.Option("both", help="sweep directions judged: both (safe on both "
                                                 "branches), up or down"),
                   output: Path = typer.Option(None, "-o", "--output", help="write the design chart dataset (.nc)"),
                   store: Path = typer.Option(None, "--store", help="keep the underlying map in this Zarr store "
                                              "(resumable with --resume)"),
                   resume: bool = typer.Option(False, "--resume", help="continue an interrupted --store"),
                   plot: Path = typer.Option(None, "--plot", help="the chart (PNG, SVG or PDF)"),
                   summary: Path = typer.Option(None, "--summary", help="one-page summary (.html or .pdf)"),
                   transient_max: int = typer.Option(None, "--transient-max", help="transient forcing periods at most"),
                   max_period: int = typer.Option(None, "--max-period", help="longest response period detected"),
                   samples: int = typer.Option(None, "--samples", help="sigma_n points kept per point"),
                   threads: int = typer.Option(None, "--threads", help="local threads (default: all cores)"),
                   quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
                   overwrite: bool = typer.Option(False, "--overwrite", help="replace existing outputs written by "
                                                  "geardyn")):
    """Backlash design chart: where over (speed, backlash) the gearbox runs without back-flank
    impact, without irregular motion and with K_vmax below a limit, and the backlash range that
    is safe over the whole speed range (docs/design.md).
    """
    from geardyn.cli.map import MapProgress
    from geardyn.errors import GeardynInputError, require_finite
    from geardyn.io import check_output
    from geardyn.sweeps.design import design_map, design_summary
    from geardyn.sweeps.executors import LocalExecutor
    from geardyn.sweeps.parameter_map import DIRECTIONS

    if direction not in DIRECTIONS:
        raise GeardynInputError("--direction", direction, "must be up, down or both")
    for name, (a, b, n) in (("--rpm-range", rpm_range), ("--backlash-range", backlash_range)):
        require_finite(f"{name} START", a)
        require_finite(f"{name} STOP", b)
        if n < 1:
            raise GeardynInputError(name, n, "NUM must be >= 1")
        if n > 1 and not b > a:
            raise GeardynInputError(name, f"{a:g} {b:g} {n}", "STOP must be > START")
    if threads is not None and threads < 1:
        raise GeardynInputError("--threads", threads, "must be >= 1")
    if resume and store is None:
        raise GeardynInputError("--resume", True, "needs --store")
    # outputs first: a bad path must never cost a computed chart
    if output is not None:
        check_output(output, "--output", "netcdf", overwrite=overwrite)
    if store is not None:
        check_output(store, "--store", "store", overwrite=resume or overwrite,
                     replace_hint="pass --resume to continue it or --overwrite to start again")
    if plot is not None:
        check_output(plot, "--plot", "figure", overwrite=overwrite)
    if summary is not None:
        if summary.suffix.lower() not in (".html", ".pdf"):
            raise GeardynInputError("--summary", str(summary), "file suffix must be .html or .pdf")
        check_output(summary, "--summary", "html" if summary.suffix.lower() == ".html" else "figure",
                     overwrite=overwrite)
    config = solver_config(transient_max=transient_max, max_period=max_period, samples=samples)
    s = load_point(system, set_, also={"--backlash-range": "b", "--rpm-range": "omega"}, torque=torque)
    from geardyn.cli.common import check_gear
    from geardyn.units import b_from_backlash_um, omega_from_rpm

    check_gear(s, gear)
    rpms = np.linspace(*rpm_range)
    ums = np.linspace(*backlash_range)
    omega_from_rpm(s, rpms, gear, field="--rpm-range")          # bad values named by their option, before any work
    b_from_backlash_um(s, ums, field="--backlash-range")
    if not require_finite("--kv-limit", kv_limit) > 0:
        raise GeardynInputError("--kv-limit", kv_limit, "must be > 0 (K_vmax is a force over Km b_c)")
    executor = LocalExecutor(threads)
    bar = MapProgress("design", quiet)
    t0 = time.perf_counter()
    try:
        ds, _ = design_map(s, rpm=rpms, backlash_um=ums, kv_limit=kv_limit, gear=gear, direction=direction,
                           options=config, store=store, resume=resume, overwrite=overwrite, executor=executor,
                           progress=bar)
    except KeyboardInterrupt:
        bar.stop()
        hint = "; run the same command with --resume to continue" if store is not None else ""
        console.print(f"interrupted{hint}")
        raise SystemExit(130) from None
    finally:
        bar.stop()
    for line in design_summary(ds):
        console.print(line, highlight=False)
    if not quiet:
        console.print(f"{ds['safe'].size} points in {time.perf_counter() - t0:.1f} s")
    if output is not None:
        from geardyn.io import write_dataset

        write_dataset(ds, output, overwrite=overwrite, field="--output")
        console.print(f"wrote {output}")
    if plot is not None:
        from geardyn.plots.design import design_chart

        design_chart(ds, plot)
        console.print(f"wrote {plot}")
    if summary is not None:
        from geardyn.report.design import write_summary

        write_summary(ds, summary, overwrite=overwrite)
        console.print(f"wrote {summary}")
