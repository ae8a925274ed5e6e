"""`geardyn basins`: coexisting attractors, basin images and basin fractions."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import (BACKLASH_HELP, GEAR_HELP, RPM_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, UNITS_HELP,
                                VARIANT_HELP, app, cli_executor, console, engineering_axis, err_console, load_point,
                                progress_bar, save_engineering)


def _bounds(item: str, option: str, parts: int):
    """NAME=A:B[:N] -> (name, numbers)."""
    from geardyn.errors import GeardynInputError

    if "=" not in item:
        raise GeardynInputError(option, item, "must be NAME=LOW:HIGH" + (":N" if parts == 3 else ""))
    name, _, text = item.partition("=")
    fields = text.split(":")
    if len(fields) != parts:
        raise GeardynInputError(option, item, "must be NAME=LOW:HIGH" + (":N" if parts == 3 else ""))
    try:
        numbers = [float(f) for f in fields[:2]] + ([int(fields[2])] if parts == 3 else [])
    except ValueError:
        raise GeardynInputError(option, item, "LOW and HIGH must be numbers" + (", N an integer" if parts == 3 else "")) \
            from None
    return name.strip(), numbers


def census_table(ds, title: str):
    table = Table(title=title, title_justify="left")
    for col in ("attractor", "motion (meshes " + ", ".join(str(p) for p in ds["pair"].values) + ")", "K_vmax",
                "fraction", f"{ds.attrs['confidence']:.0%} interval", "start states"):
        table.add_column(col)
    for a in range(ds.sizes["attractor"]):
        table.add_row(str(a), " ".join(str(m) for m in ds["motion"].values[a]),
                      " ".join(f"{k:.3g}" for k in ds["kv_max"].values[a]), f"{float(ds['fraction'][a]):.4f}",
                      f"[{float(ds['fraction_low'][a]):.4f}, {float(ds['fraction_high'][a]):.4f}]",
                      str(int(ds["count"][a])))
    if int(ds["failed_count"]):
        table.add_row("-", "diverged", "", f"{float(ds['failed_fraction']):.4f}", "", str(int(ds["failed_count"])))
    return table


def fractions_table(ds):
    parameter = ds.attrs["parameter"]
    table = Table(title=f"Basin fractions along {parameter} ({ds.attrs['samples']} start states per value)",
                  title_justify="left")
    table.add_column(parameter)
    for g in range(ds.sizes["branch"]):
        table.add_column(f"branch {g}")
    for i, v in enumerate(ds[parameter].values):
        cells = []
        for g in range(ds.sizes["branch"]):
            if ds["present"].values[i, g]:
                cells.append(f"{' '.join(str(m) for m in ds['motion'].values[i, g])} {ds['fraction'].values[i, g]:.3f}")
            else:
                cells.append("")
        table.add_row(f"{v:.6g}", *cells)
    return table


def _open_branches(path: Path):
    from geardyn.errors import GeardynInputError
    from geardyn.io import read_dataset

    ds = read_dataset(path, field="--branches")
    if "event_kind" not in ds or "event_value" not in ds:
        raise GeardynInputError("--branches", str(path), "is not a continuation result (geardyn continue -o)")
    return ds


def _write(ds, output: Path):
    from geardyn.io import write_dataset

    write_dataset(ds, output, overwrite=True, field="--output")   # geardyn's own file only (checked first)


@app.command("basins")
def basins_command(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
                   variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
                   omega: float = typer.Option(None, "--omega", help="mesh frequency (default: the system's)"),
                   set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
                   rpm: float = typer.Option(None, "--rpm", help=RPM_HELP),
                   gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
                   torque: float = typer.Option(None, "--torque", help=TORQUE_HELP),
                   backlash_um: float = typer.Option(None, "--backlash-um", help=BACKLASH_HELP),
                   samples: int = typer.Option(256, "--samples", help="random start states per census"),
                   seed: int = typer.Option(0, "--seed", help="seed of the random start states"),
                   region: list[str] = typer.Option(None, "--region", help="sampled box of one coordinate, "
                                                    "NAME=LOW:HIGH (repeatable), e.g. --region x12=0:2"),
                   spread: float = typer.Option(1.0, "--spread", help="default box: +- spread x clearance (x omega "
                                                "for velocities) around the static state"),
                   grid: list[str] = typer.Option(None, "--grid", help="basin image axis NAME=LOW:HIGH:N, given twice "
                                                  "(x then y), e.g. --grid x12=-1:3:256 --grid v12=-2:2:256"),
                   parameter: str = typer.Option(None, "--param", help="basin fractions along this parameter "
                                                 "(or rpm of --gear, or backlash_um: --start/--stop in those units)"),
                   start: float = typer.Option(None, "--start", help="first value of --param"),
                   stop: float = typer.Option(None, "--stop", help="last value of --param"),
                   num: int = typer.Option(None, "--num", help="number of values of --param"),
                   no_sweep: bool = typer.Option(False, "--no-sweep", help="fractions without the up/down sweep"),
                   confirm: int = typer.Option(512, "--confirm", help="periods each attractor is followed further "
                                               "before attractors are merged (0: off)"),
                   output: Path = typer.Option(None, "-o", "--output", help=".nc (NetCDF) or .zarr (store written "
                                               "task by task; --resume continues it)"),
                   resume: bool = typer.Option(False, "--resume", help="continue an interrupted .zarr store"),
                   overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing .zarr store"),
                   plot: Path = typer.Option(None, "--plot", help="figure (PNG, SVG or PDF)"),
                   pair: str = typer.Option(None, "--pair", help="mesh whose impact state colours the plot"),
                   engineering_axes: bool = typer.Option(False, "--engineering-axes", help=UNITS_HELP),
                   branches: list[Path] = typer.Option(None, "--branches", help="continuation result (.nc or .zarr "
                                                       "from geardyn continue, repeatable): its folds and grazings "
                                                       "are marked on the fractions plot"),
                   transient_max: int = typer.Option(None, "--transient-max", help="transient forcing periods at most"),
                   max_period: int = typer.Option(None, "--max-period", help="longest response period detected"),
                   scheduler: str = typer.Option(None, "--scheduler", help="run on an existing Dask cluster (address)"),
                   workers: int = typer.Option(None, "--workers", help="start a local Dask cluster of N processes"),
                   threads: int = typer.Option(None, "--threads", help="local threads (default: all cores)"),
                   quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar")):
    """Which motions coexist and how likely each is: a census of attractors from random
    start states, a basin image over two state coordinates (--grid), or basin fractions
    along a parameter (--param/--start/--stop/--num) with the up/down sweep's coexistence.
    """
    from geardyn.analysis import basins as B
    from geardyn.errors import GeardynInputError

    if output is not None and output.suffix not in (".nc", ".zarr"):
        raise GeardynInputError("--output", str(output), "must end in .nc or .zarr")
    if (resume or overwrite) and (output is None or output.suffix != ".zarr"):
        raise GeardynInputError("--resume/--overwrite", str(output), "need a .zarr --output")
    if resume and overwrite:
        raise GeardynInputError("--resume", "--overwrite", "choose one")
    if plot is not None and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise GeardynInputError("--plot", str(plot), "must end in .png, .svg or .pdf")
    from geardyn.io import check_output     # before any computation: never a user's file, never lost results

    if output is not None and output.suffix == ".nc":
        check_output(output, "--output", "netcdf", overwrite=True)
    if plot is not None:
        check_output(plot, "--plot", "figure", overwrite=True)
    if grid and len(grid) != 2:
        raise GeardynInputError("--grid", list(grid), "give exactly two axes (x then y)")
    sweep_given = [v is not None for v in (parameter, start, stop, num)]
    if any(sweep_given) and not all(sweep_given):
        raise GeardynInputError("--param/--start/--stop/--num", "partly given", "give all four for basin fractions")
    if grid and parameter:
        raise GeardynInputError("--grid", "with --param", "choose a basin image or basin fractions")
    if num is not None and num < 1:
        raise GeardynInputError("--num", num, "must be >= 1")
    config = B.census_config()
    changes = {k: v for k, v in (("transient_max", transient_max), ("max_period", max_period)) if v is not None}
    if "transient_max" in changes:
        changes["transient_min"] = min(B.option(config, "transient_min"), changes["transient_max"])
    config = B.with_options(config, **changes)
    regions = dict(_bounds(item, "--region", 2) for item in region or [])
    branch_data = [_open_branches(p) for p in branches or []]
    if branch_data and not parameter:
        raise GeardynInputError("--branches", str(branches[0]), "marks folds on a fractions plot: give --param too")
    from geardyn.units import ENGINEERING_ALIASES, ENGINEERING_PARAMETERS

    given = parameter
    if parameter in ENGINEERING_ALIASES:
        parameter = ENGINEERING_PARAMETERS[ENGINEERING_ALIASES[parameter]]
    s = load_point(system, set_, variant=variant, also={"--param": parameter} if parameter else None, omega=omega, rpm=rpm, gear=gear,
                   torque=torque, backlash_um=backlash_um)
    if omega is not None:
        s = s.with_params(omega=omega)
    executor, ex_label = cli_executor(scheduler, workers, threads)
    store = output if output is not None and output.suffix == ".zarr" else None
    common = dict(options=config, confirm=confirm, executor=executor, store=store, resume=resume, overwrite=overwrite)
    t0 = time.perf_counter()
    try:
        if grid:
            (xn, (xlo, xhi, xnum)), (yn, (ylo, yhi, ynum)) = (_bounds(g, "--grid", 3) for g in grid)
            total = xnum * ynum
            what = f"basin image {xn} x {yn} ({xnum} x {ynum})"
            run = lambda progress: B.basins(s, x=(xn, xlo, xhi, xnum), y=(yn, ylo, yhi, ynum), progress=progress,
                                            **common)
        elif parameter:
            _, values = engineering_axis(s, given, np.linspace(start, stop, num), gear, "--start/--stop")
            total = samples * num
            what = f"basin fractions along {parameter} ({num} values x {samples} start states)"
            run = lambda progress: B.basin_fractions(s, parameter, values, samples=samples, seed=seed, region=regions,
                                                     spread=spread, sweep=not no_sweep, progress=progress, **common)
        else:
            total = samples
            what = f"census of {samples} start states at omega = {float(s['omega']):.6g}"
            run = lambda progress: B.attractors(s, samples=samples, seed=seed, region=regions, spread=spread,
                                                progress=progress, **common)
        if not quiet:
            console.print(f"{s.name}: {what}; {ex_label}" + (f"; store {store}" if store else ""))
        with progress_bar(total, "basins", quiet, unit="start states") as advance:
            ds = run(advance)
    except KeyboardInterrupt:
        if store is not None:
            err_console.print(f"interrupted: finished tasks are stored in {store}; run the same command with --resume "
                              "to continue", highlight=False)
        raise SystemExit(130) from None
    finally:
        executor.close()
    elapsed = time.perf_counter() - t0
    if not quiet:
        if parameter:
            console.print(fractions_table(ds))
            if "coexistence_start" in ds:
                rows = zip(*(ds[v].values for v in ("coexistence_start", "coexistence_end", "coexistence_pair",
                                                     "coexistence_up", "coexistence_down")))
                for a, b, p, u, d in rows:
                    console.print(f"up/down sweeps differ on mesh {p} for {parameter} in [{a:.6g}, {b:.6g}] "
                                  f"({u} / {d})")
        else:
            console.print(census_table(ds, f"Attractors of {s.name} at omega = {float(s['omega']):.6g}"))
        console.print(f"{elapsed:.1f} s")
    if output is not None:
        if output.suffix == ".nc":
            _write(ds, output)
        if not quiet:
            console.print(f"wrote {output}" + (" (the census is its group 'census')" if store else ""))
    if plot is not None:
        from geardyn.plots import basins as P

        target = None if engineering_axes else plot
        if grid:
            fig = P.basin_image(ds, target, pair=pair)
        elif parameter:
            fig = P.basin_fraction_plot(ds, target, pair=pair, branches=branch_data)
        else:
            fig = P.census_plot(ds, target, pair=pair)
        if engineering_axes:
            save_engineering(fig, plot, s, gear)
        if not quiet:
            console.print(f"wrote {plot}")
