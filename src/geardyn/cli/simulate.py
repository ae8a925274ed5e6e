"""`geardyn simulate`: one run, NetCDF/Zarr output and the Fig. 4/8 style plot."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from geardyn.cli.common import SET_HELP, SYSTEM_HELP, VARIANT_HELP, app, console, load_system
from geardyn.sizes import check_memory, simulate_bytes


@app.command()
def simulate(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
             variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
             omega: float = typer.Option(None, "--omega", help="dimensionless mesh frequency (default: the system's)"),
             set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
             transient: int = typer.Option(200, help="forcing periods discarded as transient"),
             periods: int = typer.Option(32, help="forcing periods recorded"),
             method: str = typer.Option("rk4", help="rk4 (fixed step), rk38, or dopri5 (adaptive, locates clearance events)"),
             steps_per_period: int = typer.Option(None, help="fixed-step methods: steps per forcing period (default: automatic)"),
             samples_per_period: int = typer.Option(64, help="time-series samples per forcing period"),
             form: str = typer.Option("reduced", help="reduced (Eq. 11 coordinates) or full (12 coordinates)"),
             rtol: float = typer.Option(1e-9, help="dopri5 relative tolerance"),
             atol: float = typer.Option(1e-11, help="dopri5 absolute tolerance"),
             output: Path = typer.Option(None, "-o", "--output", help="write the dataset (.nc NetCDF or .zarr)"),
             plot: Path = typer.Option(None, "--plot", help="phase diagram and time responses (PNG, SVG or PDF)"),
             pair: str = typer.Option(None, help="mesh to plot (default: the first)"),
             overwrite: bool = typer.Option(False, "--overwrite",
                                            help="replace existing -o/--plot files written by geardyn")):
    """Simulate one operating point and report the motion of every mesh."""
    from geardyn.analysis.simulate import simulate as run
    from geardyn.io import check_output, write_dataset

    # every output path is checked before the run, so a bad one never costs the results
    if output is not None:
        check_output(output, "--output", "dataset", overwrite=overwrite)
    if plot is not None:
        check_output(plot, "--plot", "figure", overwrite=overwrite)
    s = load_system(system, set_, also={"--omega": "omega"} if omega is not None else None, variant=variant)
    check_memory(simulate_bytes(s, periods, samples_per_period), "--periods", periods)
    ds = run(s, omega, transient=transient, periods=periods, method=method, steps_per_period=steps_per_period,
             samples_per_period=samples_per_period, form=form, rtol=rtol, atol=atol)
    table = Table(title=f"{s.name} at omega = {ds.attrs['omega']:.6g} ({method})", title_justify="left")
    for col in ("mesh", "motion n-p-q", "nT-I", "K_vmax", "K_vmin"):
        table.add_column(col)
    for p in ds["pair"].values:
        d = ds.sel(pair=p)
        table.add_row(str(p), str(d["motion"].values), str(d["motion_nti"].values), f"{float(d['kv_max']):.4g}",
                      f"{float(d['kv_min']):.4g}")
    console.print(table)
    console.print(f"largest Lyapunov exponent: {float(ds['lyapunov']):.4g} per unit tau")
    if output is not None:
        write_dataset(ds, output, overwrite=overwrite, field="--output")
        console.print(f"wrote {output}")
    if plot is not None:
        from geardyn.plots import time_response

        time_response(ds, pair=pair or str(ds["pair"].values[0]), path=plot)
        console.print(f"wrote {plot}")
