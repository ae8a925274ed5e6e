"""`geardyn continue`: pseudo-arclength continuation of periodic orbits with located events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import (BACKLASH_HELP, GEAR_HELP, RPM_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, VARIANT_HELP, UNITS_HELP, app,
                                console, engineering_axis, load_point, save_engineering)


def summary(ds, console_=console):
    """The events table and the branch's extent."""
    parameter = ds.attrs["parameter"]
    p = ds[parameter].values
    stable = ds["stable"].values
    console_.print(f"{ds.sizes['point']} points, {parameter} from {p.min():.6g} to {p.max():.6g} "
                   f"({int(stable.sum())} stable, {int((~stable).sum())} unstable); {ds.attrs['stop_reason']}")
    from geardyn.schema import Status, status_failed

    failed = int(status_failed(ds["status"].values).sum()) if "status" in ds else 0
    if failed:
        console_.print(f"[yellow]{failed} point(s) failed (see the status variable)[/yellow]")
    end = Status.from_name(ds.attrs.get("end_status", "ok"))
    if end.failed:
        console_.print(f"[yellow]the branch ended early: {end.label} ({end.message})[/yellow]")
    n = ds.sizes.get("event", 0)
    if not n:
        console_.print("No events located on the branch.")
        return
    table = Table(title=f"Events (located to {ds.attrs['event_tolerance']:.0e} in {parameter})",
                  title_justify="left")
    for col in ("event", parameter, "surface", "|mu| largest", "multipliers nearest -1 / +1 / unit circle"):
        table.add_column(col)
    for k in range(n):
        mu = ds["event_multipliers"].values[k]
        kind = str(ds["event_kind"].values[k])
        near = {"SN": mu[np.argmin(np.abs(mu - 1))], "PD": mu[np.argmin(np.abs(mu + 1))],
                "NS": mu[np.argmin(np.abs(np.abs(mu) - 1))]}.get(kind)
        table.add_row(kind, f"{ds['event_value'].values[k]:.10g}", str(ds["event_surface"].values[k]),
                      f"{np.abs(mu).max():.6g}", "" if near is None else f"{near:.6g}")
    console_.print(table)


@app.command("continue")
def continue_(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
              variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
              parameter: str = typer.Option("omega", "--param", help="dimensionless parameter to continue in, or "
                                            "rpm (speed of --gear) or backlash_um: --start/--stop are then in "
                                            "those units"),
              start: float = typer.Option(..., help="first value (a periodic orbit is found there)"),
              stop: float = typer.Option(..., help="the branch ends when the parameter passes this"),
              period: int = typer.Option(1, help="n of the n-fold stroboscopic map"),
              set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
              rpm: float = typer.Option(None, "--rpm", help=RPM_HELP),
              gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
              torque: float = typer.Option(None, "--torque", help=TORQUE_HELP),
              backlash_um: float = typer.Option(None, "--backlash-um", help=BACKLASH_HELP),
              step: float = typer.Option(None, help="first arclength step (default 0.01)"),
              max_step: float = typer.Option(None, "--max-step", help="largest arclength step (default 0.1)"),
              min_step: float = typer.Option(None, "--min-step", help="smallest arclength step: the branch ends "
                                             "(end_status not_converged) when the corrector fails below it "
                                             "(default 1e-6)"),
              max_points: int = typer.Option(None, "--max-points", help="points at most (default 400)"),
              output: Path = typer.Option(None, "-o", "--output", help="write the dataset (.nc or .zarr)"),
              mat: Path = typer.Option(None, "--mat", help="also write the branch as a MATLAB .mat file"),
              plot: Path = typer.Option(None, "--plot", help="figure file (PNG/SVG/PDF by suffix)"),
              engineering_axes: bool = typer.Option(False, "--engineering-axes", help=UNITS_HELP),
              sweep: int = typer.Option(0, "--sweep", help="with --plot: also run a brute-force up/down sweep "
                                                            "of N points over the same range, drawn underneath"),
              quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress output"),
              overwrite: bool = typer.Option(False, "--overwrite",
                                             help="replace existing -o/--plot files written by geardyn")):
    """Follow a branch of periodic orbits through folds; locate SN, PD, NS and grazing points."""
    from geardyn.analysis.branches import continuation, storable
    from geardyn.errors import GeardynInputError
    from geardyn.io import check_output, write_dataset

    # before any computation: never a user's file, never lost results (geardyn.io)
    if plot is not None:
        check_output(plot, "--plot", "figure", overwrite=overwrite)
    if output is not None:
        check_output(output, "--output", "dataset", overwrite=overwrite)
    if mat is not None:
        check_output(mat, "--mat", "matlab", overwrite=overwrite)
    if sweep < 0 or sweep == 1:
        raise GeardynInputError("--sweep", sweep, "must be 0 (none) or >= 2 points")
    from geardyn.units import ENGINEERING_ALIASES, ENGINEERING_PARAMETERS

    given = parameter
    if parameter in ENGINEERING_ALIASES:
        parameter = ENGINEERING_PARAMETERS[ENGINEERING_ALIASES[parameter]]
    s = load_point(system, set_, variant=variant, also={"--param": parameter}, rpm=rpm, gear=gear, torque=torque,
                   backlash_um=backlash_um)
    if given != parameter:
        start_, stop_ = (float(v) for v in engineering_axis(s, given, [start, stop], gear, "--start/--stop")[1])
        if not quiet:
            console.print(f"{given} {start:g} .. {stop:g} is {parameter} {start_:.6g} .. {stop_:.6g}")
        start, stop = start_, stop_
    if not quiet:
        console.print(f"continuing the period-{period} branch in {parameter} from {start:g} towards {stop:g} ...")
    from geardyn.analysis.orbits import ShootingError
    from geardyn.cli.common import err_console

    try:
        ds = continuation(s, parameter, start, stop, period, step=step, min_step=min_step, max_step=max_step,
                          max_points=max_points)
    except ShootingError as exc:           # no orbit at the start: one line, exit code 1
        err_console.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    from geardyn.units import unit_attrs

    ds.attrs.update(unit_attrs(s, gear))
    summary(ds)
    if output is not None:
        write_dataset(storable(ds), output, overwrite=overwrite, field="--output")   # geardyn's own file only
        console.print(f"wrote {output}")
    if mat is not None:
        from geardyn.matlab import write_mat

        write_mat(ds, mat, overwrite=overwrite)   # MAT-files hold complex multipliers as they are
        console.print(f"wrote {mat}")
    if plot is not None:
        from geardyn.plots.branches import branch_diagram

        bif = None
        if sweep:
            from geardyn.sweeps.bifurcation import bifurcation

            bif = bifurcation(s, parameter, np.linspace(min(start, stop), max(start, stop), sweep), "both")
        if engineering_axes:
            save_engineering(branch_diagram(ds, sweep=bif), plot, s, gear)
        else:
            branch_diagram(ds, path=plot, sweep=bif)
        console.print(f"wrote {plot}")
