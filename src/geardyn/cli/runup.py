"""`geardyn runup`: the mesh frequency ramped through a range, envelope, impacts and a Campbell plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import (BACKLASH_HELP, GEAR_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, UNITS_HELP, VARIANT_HELP,
                                app, console, load_point, progress_bar, save_engineering)


@app.command()
def runup(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
          variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
          start: float = typer.Option(None, "--start", help="dimensionless mesh frequency at the start of the ramp "
                                      "(default 0.1)"),
          stop: float = typer.Option(None, "--stop", help="at its end (below --start: a run-down; default 3.1)"),
          rpm_start: float = typer.Option(None, "--rpm-start", help="the start as a speed of --gear in rpm "
                                          "(instead of --start)"),
          rpm_stop: float = typer.Option(None, "--rpm-stop", help="the end as a speed of --gear in rpm "
                                         "(instead of --stop)"),
          gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
          torque: float = typer.Option(None, "--torque", help=TORQUE_HELP),
          backlash_um: float = typer.Option(None, "--backlash-um", help=BACKLASH_HELP),
          rate: float = typer.Option(1e-4, "--rate", help="|d omega / d tau| of the ramp (> 0)"),
          periods_per_segment: int = typer.Option(1, "--periods-per-segment",
                                                  help="forcing periods per constant-omega segment (1 is finest)"),
          settle: int = typer.Option(200, help="forcing periods at --start before the ramp"),
          samples_per_period: int = typer.Option(32, help="series samples per forcing period (spectra)"),
          form: str = typer.Option("reduced", help="reduced (Eq. 11 coordinates) or full"),
          set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
          output: Path = typer.Option(None, "-o", "--output", help="write the dataset (.nc NetCDF or .zarr)"),
          plot: Path = typer.Option(None, "--plot", help="envelope and Campbell diagram (PNG, SVG or PDF)"),
          pair: str = typer.Option(None, help="mesh to plot (default: the first)"),
          quantity: str = typer.Option("x", help="spectrogram of x or kv"),
          engineering_axes: bool = typer.Option(False, "--engineering-axes",
                                                help="the figure gets micrometres beside x and kN beside K_vmax "
                                                     "(its speed axis is in rpm whenever the gears have teeth)"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
          overwrite: bool = typer.Option(False, "--overwrite",
                                         help="replace existing -o/--plot files written by geardyn")):
    """Ramp the speed through a range at a given rate: envelope of x and K_v, impacts, Campbell plot."""
    from geardyn.analysis.runup import ramp_schedule, runup as run
    from geardyn.errors import GeardynInputError
    from geardyn.io import check_output, write_dataset

    if output is not None:
        check_output(output, "--output", "dataset", overwrite=overwrite)
    if plot is not None:
        check_output(plot, "--plot", "figure", overwrite=overwrite)
    if quantity not in ("x", "kv"):
        raise GeardynInputError("--quantity", quantity, "must be 'x' or 'kv'")
    for name, value, twin in (("--rpm-start", rpm_start, start), ("--rpm-stop", rpm_stop, stop)):
        if value is not None and twin is not None:
            raise GeardynInputError(name, value, f"conflicts with --{name[6:]} ({twin}): give each end once, "
                                    "in rpm or as omega")
    s = load_point(system, set_, variant=variant, also={"--start/--stop": "omega"}, torque=torque, backlash_um=backlash_um, gear=gear)
    from geardyn.units import omega_from_rpm

    start = float(omega_from_rpm(s, rpm_start, gear, field="--rpm-start")) if rpm_start is not None else \
        (0.1 if start is None else start)
    stop = float(omega_from_rpm(s, rpm_stop, gear, field="--rpm-stop")) if rpm_stop is not None else \
        (3.1 if stop is None else stop)
    try:
        segments = len(ramp_schedule(start, stop, rate, periods_per_segment)[0])
    except GeardynInputError as exc:
        names = {"omega_start": "--start", "omega_stop": "--stop", "rate": "--rate",
                 "periods_per_segment": "--periods-per-segment"}
        raise GeardynInputError(names.get(exc.field, exc.field), exc.value, exc.rule) from None
    with progress_bar(segments, f"run-{'up' if stop > start else 'down'}", quiet=quiet, unit="segments") as advance:
        last = [0]

        def progress(done, total):
            advance(done - last[0])
            last[0] = done

        ds = run(s, start, stop, rate, periods_per_segment=periods_per_segment, settle=settle,
                 samples_per_period=samples_per_period, form=form, progress=progress)
    table = Table(title=f"{s.name}: run-{ds.attrs['direction']} omega {start:g} -> {stop:g}, rate {rate:g} "
                        f"({ds.sizes['segment']} segments, {ds.attrs['wall_seconds']:.1f} s)", title_justify="left")
    for col in ("mesh", "max K_v (at omega)", "max x", "first drive-flank impact (omega)",
                "first back-flank impact (omega)"):
        table.add_column(col)
    w = ds["omega"].values
    for p in ds["pair"].values:
        d = ds.sel(pair=p)
        kv = d["kv_max"].values
        k = int(np.nanargmax(kv))
        first = []
        for name in ("impacts_drive", "impacts_back"):
            hits = np.flatnonzero(d[name].values > 0)
            first.append(f"{w[hits[0]]:.4g}" if hits.size else "none")
        table.add_row(str(p), f"{kv[k]:.4g} ({w[k]:.4g})", f"{np.nanmax(d['x_max'].values):.4g}", *first)
    console.print(table)
    if ds.attrs["status"] != "ok":
        console.print(f"[red]the ramp stopped at segment {ds.attrs['segments_done']}: {ds.attrs['status']}[/red]")
    if output is not None:
        write_dataset(ds, output, overwrite=overwrite, field="--output")
        console.print(f"wrote {output}")
    if plot is not None:
        from geardyn.plots import runup_figure

        if engineering_axes:
            save_engineering(runup_figure(ds, pair=pair, quantity=quantity), plot, s, gear)
        else:
            runup_figure(ds, pair=pair, quantity=quantity, path=plot)
        console.print(f"wrote {plot}")
    if ds.attrs["status"] != "ok":
        raise typer.Exit(1)
