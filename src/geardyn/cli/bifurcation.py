"""`geardyn bifurcation`: one-parameter continuation sweeps, up/down, with a summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import (SET_HELP, SYSTEM_HELP, VARIANT_HELP, app, cli_executor, console, load_system, progress_bar,
                                solver_config)
from geardyn.sizes import check_memory, sweep_bytes
from geardyn.schema import status_failed


def summary(ds, console_=console):
    """Tables: motion intervals per mesh and direction, coexistence, largest K_vmax."""
    from geardyn.sweeps.bifurcation import motion_intervals

    parameter = ds.attrs["parameter"]
    for direction in ds["direction"].values:
        table = Table(title=f"Motions, sweep {direction}", title_justify="left")
        for col in ("mesh", f"{parameter} from", "to", "motion"):
            table.add_column(col)
        for pair in ds["pair"].values:
            for start, end, label in motion_intervals(ds, str(pair), str(direction)):
                table.add_row(str(pair), f"{start:.5g}", f"{end:.5g}", label)
        console_.print(table)
    n = ds.sizes.get("interval", 0)
    if n:
        table = Table(title="Coexisting attractors (up and down sweeps differ)", title_justify="left")
        for col in ("mesh", f"{parameter} from", "to", "sweep up", "sweep down"):
            table.add_column(col)
        for i in range(n):
            table.add_row(str(ds["coexistence_pair"].values[i]), f"{ds['coexistence_start'].values[i]:.5g}",
                          f"{ds['coexistence_end'].values[i]:.5g}", str(ds["coexistence_up"].values[i]),
                          str(ds["coexistence_down"].values[i]))
        console_.print(table)
    elif "up" in ds["direction"].values and "down" in ds["direction"].values:
        console_.print("No coexisting periodic attractors found between the up and down sweeps.")
    kv = ds["kv_max"]
    idx = np.unravel_index(int(np.nanargmax(kv.values)), kv.shape)
    where = {dim: ds[dim].values[i] for dim, i in zip(kv.dims, idx)}
    console_.print(f"largest K_vmax = {float(kv.values[idx]):.4g} at {parameter} = {where[parameter]:.5g} "
                   f"(mesh {where['pair']}, sweep {where['direction']})")
    failed = int(status_failed(ds["status"].values).sum())
    if failed:
        console_.print(f"[yellow]{failed} point(s) failed (see the status variable)[/yellow]")


@app.command()
def bifurcation(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
                variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
                parameter: str = typer.Option("omega", "--param", help="dimensionless parameter to sweep"),
                start: float = typer.Option(0.1, help="first value"),
                stop: float = typer.Option(3.1, help="last value"),
                num: int = typer.Option(301, help="number of values"),
                direction: str = typer.Option("both", help="up, down or both"),
                set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
                output: Path = typer.Option(None, "-o", "--output", help="write the dataset (.nc or .zarr)"),
                plot: Path = typer.Option(None, "--plot", help="figure file prefix (PNG/SVG/PDF by suffix)"),
                transient_max: int = typer.Option(None, "--transient-max", help="transient forcing periods at most (default 256)"),
                max_period: int = typer.Option(None, "--max-period", help="longest response period detected (default 128)"),
                samples: int = typer.Option(None, "--samples", help="sigma_n points kept per point (default 256)"),
                resolution: float = typer.Option(None, "--resolution", help="h * omega_max of the RK4 step (default 0.2)"),
                no_early_stop: bool = typer.Option(False, "--no-early-stop", help="run every transient to --transient-max"),
                scheduler: str = typer.Option(None, "--scheduler", help="run on an existing Dask cluster (address)"),
                workers: int = typer.Option(None, "--workers", help="start a local Dask cluster of N worker processes"),
                threads: int = typer.Option(None, "--threads", help="local threads (default: all cores)"),
                quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
                overwrite: bool = typer.Option(False, "--overwrite",
                                               help="replace existing -o/--plot files written by geardyn")):
    """Sweep one parameter by continuation; classify every point; report hysteresis."""
    from geardyn.errors import GeardynInputError, require_finite
    from geardyn.io import check_output, write_dataset
    from geardyn.sweeps.bifurcation import DIRECTIONS, bifurcation as sweep

    if num < 1:
        raise GeardynInputError("--num", num, "must be >= 1")
    if direction not in DIRECTIONS:
        raise GeardynInputError("--direction", direction, "must be up, down or both")
    require_finite("--start", start)
    require_finite("--stop", stop)
    if output is not None:
        check_output(output, "--output", "dataset", overwrite=overwrite)
    if plot is not None:
        if plot.suffix and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
            raise GeardynInputError("--plot", str(plot), "must end in .png, .svg or .pdf (or have no suffix: PNG)")
        suffix = plot.suffix or ".png"
        kinds = ("diagram", "kvmax") + (("hysteresis",) if direction == "both" else ())
        for kind in kinds:
            check_output(f"{plot.with_suffix('')}_{kind}{suffix}", "--plot", "figure", overwrite=overwrite)
    config = solver_config(transient_max=transient_max, max_period=max_period, samples=samples,
                           resolution=resolution, early_stop=False if no_early_stop else None)
    s = load_system(system, set_, also={"--param": parameter}, variant=variant)
    check_memory(sweep_bytes(s, config, num * len(DIRECTIONS[direction])), "--num", num)
    values = np.linspace(start, stop, num)
    executor, _ = cli_executor(scheduler, workers, threads)
    try:
        with progress_bar(num * len(DIRECTIONS[direction]), f"bifurcation {parameter}", quiet) as advance:
            ds = sweep(s, parameter, values, direction, config=config, executor=executor, progress=advance)
    finally:
        executor.close()
    summary(ds)
    if output is not None:
        write_dataset(ds, output, overwrite=overwrite, field="--output")
        console.print(f"wrote {output}")
    if plot is not None:
        from geardyn import plots

        suffix = plot.suffix or ".png"
        stem = plot.with_suffix("")
        plots.bifurcation_diagram(ds, direction=str(ds["direction"].values[0]), path=f"{stem}_diagram{suffix}")
        plots.kv_max_diagram(ds, path=f"{stem}_kvmax{suffix}")
        if ds.sizes["direction"] == 2:
            plots.hysteresis_diagram(ds, pair=str(ds["pair"].values[0]), path=f"{stem}_hysteresis{suffix}")
        console.print(f"wrote {stem}_*{suffix}")
