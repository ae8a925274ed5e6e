"""`geardyn map`: two-parameter maps by continuation rows, stored row by row, resumable."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from geardyn.cli.common import (BACKLASH_HELP, GEAR_HELP, RPM_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, VARIANT_HELP, UNITS_HELP,
                                app, console, engineering_axis, err_console, load_point, save_engineering,
                                solver_config)
from geardyn.errors import ClusterLostError
from geardyn.schema import status_failed


class MapProgress:
    """Rich bar: points integrated (bar, rate, time left) and rows stored."""

    def __init__(self, description: str, quiet: bool = False):
        self.description = description
        self.quiet = quiet
        self.progress = None
        self.task = None
        self.rows_total = 0
        self.rows_done = 0
        self.points_done = 0
        self.t0 = time.perf_counter()

    def start(self, points: int, rows: int, stored: int):
        self.rows_total, self.stored = rows, stored
        self.t0 = time.perf_counter()
        if self.quiet or rows == 0:
            return
        columns = [TextColumn("[bold]{task.description}"), BarColumn(),
                   TextColumn("{task.fields[rows]} rows"), TextColumn("{task.fields[rate]}"),
                   TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn()]
        self.progress = Progress(*columns, console=err_console, transient=False)
        self.progress.start()
        self.task = self.progress.add_task(self.description, total=points, rows=f"0/{rows}", rate="")

    def __call__(self, points: int, rows: int):
        self.points_done += points
        self.rows_done += rows
        if self.progress is None:
            return
        elapsed = time.perf_counter() - self.t0
        rate = f"{self.points_done / elapsed:.1f} points/s" if elapsed > 0 else ""
        self.progress.update(self.task, advance=points, rows=f"{self.rows_done}/{self.rows_total}", rate=rate)

    def note(self, message: str):
        """A repair or a stale lock taken over: one line on stderr, even with --quiet."""
        err_console.print(message, highlight=False, soft_wrap=True)

    def stop(self):
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


def _axis_size(name: str, given, which: str) -> int:
    from geardyn.errors import GeardynInputError, require_finite
    from geardyn.sweeps.parameter_map import DEFAULT_AXES

    if given is None:
        if name not in DEFAULT_AXES:
            raise GeardynInputError(f"--{which}-range", None, f"give START STOP NUM for {name} "
                                    "(defaults exist only for omega and b)")
        given = DEFAULT_AXES[name]
    start, stop, num = given
    require_finite(f"--{which}-range START", start)
    require_finite(f"--{which}-range STOP", stop)
    if num < 1:
        raise GeardynInputError(f"--{which}-range", num, "NUM must be >= 1")
    return int(num)


def _axis(name: str, given, which: str) -> np.ndarray:
    from geardyn.sweeps.parameter_map import DEFAULT_AXES

    num = _axis_size(name, given, which)
    start, stop, _ = DEFAULT_AXES[name] if given is None else given
    return np.linspace(start, stop, num)


def _verify(path: Path, quiet: bool) -> int:
    """`geardyn map --verify STORE`: 0 if every row marked done is intact, 1 if not."""
    from geardyn.sweeps.store import verify_store

    report = verify_store(path)
    for line in report.lines():
        (console if report.ok else err_console).print(line, highlight=False, soft_wrap=True)
    return 0 if report.ok else 1


def summary(ds, console_=console):
    """Per mesh: how many points of each motion (nT-I), the largest K_vmax, failed points."""
    xp, yp = ds.attrs["x_parameter"], ds.attrs["y_parameter"]
    done = ds["row_done"].values
    for pair in ds["pair"].values:
        sub = ds.sel(pair=pair)
        classified = ~status_failed(sub["status"].values) & (sub["status"].values != "pending")
        labels, counts = np.unique(sub["motion_nti"].values[classified], return_counts=True)
        order = np.argsort(-counts)
        table = Table(title=f"Motions of mesh {pair}", title_justify="left")
        table.add_column("motion nT-I")
        table.add_column("points", justify="right")
        for k in order[:12]:
            table.add_row(str(labels[k]), str(counts[k]))
        if len(order) > 12:
            table.add_row(f"... {len(order) - 12} more", str(int(counts[order[12:]].sum())))
        console_.print(table)
    kv = ds["kv_max"]
    if np.isfinite(kv.values).any():
        idx = np.unravel_index(int(np.nanargmax(kv.values)), kv.shape)
        where = {dim: ds[dim].values[i] for dim, i in zip(kv.dims, idx)}
        extra = f", sweep {where['direction']}" if "direction" in where else ""
        console_.print(f"largest K_vmax = {float(kv.values[idx]):.4g} at {xp} = {where[xp]:.5g}, "
                       f"{yp} = {where[yp]:.5g} (mesh {where['pair']}{extra})")
    failed = int(status_failed(ds["status"].values).sum())
    if failed:
        console_.print(f"[yellow]{failed} point(s) failed (see the status variable)[/yellow]")
    if not done.all():
        console_.print(f"[yellow]{int((~done).sum())} row(s) not computed[/yellow]")


#: the figures `--plot PREFIX` writes per mesh and direction: (plot function, file kind)
MAP_FIGURES = (("motion_map", "motion"), ("kv_max_map", "kvmax"), ("kv_max_surface", "kvsurface"),
               ("bifurcation_stack", "stack"))


def _figure_files(pairs, directions, plot: Path) -> list[tuple[str, str, str, str | None]]:
    """(path, function name, pair, direction) of every figure `--plot PREFIX` writes.

    ``PREFIX_<kind>_<pair>.png``; a map swept in both directions gets the direction too
    (``PREFIX_<kind>_<pair>_<up|down>.png``). The one rule for the names, used both to check
    the paths before the run and to write the figures after it.
    """
    suffix = plot.suffix or ".png"
    stem = plot.with_suffix("")
    directions = [str(d) for d in directions]
    tagged = len(directions) > 1
    return [(f"{stem}_{kind}_{pair}{f'_{d}' if tagged else ''}{suffix}", name, str(pair), d)
            for d in directions for pair in pairs for name, kind in MAP_FIGURES]


def _plot_paths(pairs, directions, plot: Path) -> list[str]:
    """The figure files `--plot PREFIX` writes for a map of these meshes and directions."""
    return [path for path, *_ in _figure_files(pairs, directions, plot)]


def _plots(ds, plot: Path, units=None) -> list[str]:
    """Every map figure (named by _figure_files); units = (system, gear) adds engineering-unit axes."""
    from geardyn.plots import maps

    directions = [str(d) for d in np.atleast_1d(ds["direction"].values)]
    written = []
    for path, name, pair, d in _figure_files(ds["pair"].values, directions, plot):
        fn = getattr(maps, name)
        if units is not None:
            save_engineering(fn(ds, pair, None, direction=d), path, *units)
        else:
            fn(ds, pair, path, direction=d)
        written.append(path)
    return written


@app.command("map")
def map_command(system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
                variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
                set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
                rpm: float = typer.Option(None, "--rpm", help=RPM_HELP),
                gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
                torque: float = typer.Option(None, "--torque", help=TORQUE_HELP),
                backlash_um: float = typer.Option(None, "--backlash-um", help=BACKLASH_HELP),
                x: str = typer.Option("omega", "--x", help="parameter swept by continuation along each row "
                                      "(or rpm of --gear, or backlash_um: --x-range is then in those units)"),
                x_range: tuple[float, float, int] = typer.Option(None, "--x-range", metavar="START STOP NUM",
                                                                 help="x values (default omega: 0.1 3.1 301)"),
                y: str = typer.Option("b", "--y", help="parameter fixed per row (one row per value; or rpm, "
                                      "backlash_um)"),
                y_range: tuple[float, float, int] = typer.Option(None, "--y-range", metavar="START STOP NUM",
                                                                 help="y values (default b: 0 1 31)"),
                direction: str = typer.Option("up", help="continuation direction of every row: up, down or both"),
                output: Path = typer.Option(Path("map.zarr"), "-o", "--output", help="Zarr store written row by row"),
                resume: bool = typer.Option(False, "--resume", help="continue an interrupted store (same settings only)"),
                overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing store"),
                netcdf: Path = typer.Option(None, "--netcdf", help="also export the finished map to this .nc file"),
                mat: Path = typer.Option(None, "--mat", help="also export the finished map as a MATLAB .mat file"),
                scheduler: str = typer.Option(None, "--scheduler", help="run rows on an existing Dask cluster (address)"),
                workers: int = typer.Option(None, "--workers", help="start a local Dask cluster of N worker processes"),
                threads: int = typer.Option(None, "--threads", help="local threads (default: all cores)"),
                group_size: int = typer.Option(None, "--group-size", help="rows integrated as one ensemble (default: auto, <= 32, as memory allows)"),
                transient_min: int = typer.Option(None, "--transient-min", help="forcing periods run before early stop is tried"),
                transient_max: int = typer.Option(None, "--transient-max", help="transient forcing periods at most"),
                chunk: int = typer.Option(None, "--chunk", help="forcing periods per transient chunk"),
                record_min: int = typer.Option(None, "--record-min", help="recorded periods of a periodic motion, at least"),
                max_period: int = typer.Option(None, "--max-period", help="longest response period detected (forcing periods)"),
                samples: int = typer.Option(None, "--samples", help="sigma_n points kept per point"),
                resolution: float = typer.Option(None, "--resolution", help="h * omega_max of the RK4 step"),
                form: str = typer.Option("reduced", help="reduced (Eq. 11 coordinates) or full (12 coordinates)"),
                plot: Path = typer.Option(None, "--plot", help="figure file prefix (PNG/SVG/PDF by suffix)"),
                engineering_axes: bool = typer.Option(False, "--engineering-axes", help=UNITS_HELP),
                quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar and no summary"),
                verify: Path = typer.Option(None, "--verify", metavar="STORE",
                                            help="check a store (every row marked done: chunks present, decodable, "
                                                 "checksum right) without computing; exit 1 on damage")):
    """Map two parameters (default omega x b, the paper's Fig. 5/6) by continuation rows.

    Every row is stored as soon as it finishes; --resume continues a killed run.
    """
    from geardyn.errors import GeardynInputError
    from geardyn.io import check_output
    from geardyn.sizes import check_memory, map_bytes
    from geardyn.sweeps.parameter_map import DIRECTIONS, map_memory, parameter_map
    from geardyn.sweeps.parameter_map import export_netcdf

    if verify is not None:
        raise typer.Exit(_verify(verify, quiet))
    if direction not in DIRECTIONS:
        raise GeardynInputError("--direction", direction, "must be up, down or both")
    if resume and overwrite:
        raise GeardynInputError("--resume", "--overwrite", "choose one")
    if sum(v is not None for v in (scheduler, workers, threads)) > 1:
        raise GeardynInputError("--scheduler/--workers/--threads", "several", "choose one executor")
    for name, value in (("--workers", workers), ("--threads", threads), ("--group-size", group_size)):
        if value is not None and value < 1:
            raise GeardynInputError(name, value, "must be >= 1")
    from geardyn.units import ENGINEERING_ALIASES, ENGINEERING_PARAMETERS

    x_given, y_given = x, y
    x = ENGINEERING_PARAMETERS[ENGINEERING_ALIASES[x]] if x in ENGINEERING_ALIASES else x
    y = ENGINEERING_PARAMETERS[ENGINEERING_ALIASES[y]] if y in ENGINEERING_ALIASES else y
    if x == y:
        raise GeardynInputError("--y", y_given, f"must differ from --x ({x_given}; both set {x})")
    if scheduler is not None:
        from geardyn.sweeps.executors import check_address

        check_address(scheduler, "--scheduler")
    # outputs first: a bad path must never cost a computed map
    check_output(output, "--output", "store", overwrite=resume or overwrite,
                 replace_hint="pass --resume to continue it or --overwrite to start again")
    if netcdf is not None:
        check_output(netcdf, "--netcdf", "netcdf", overwrite=overwrite or resume)
    if mat is not None:
        check_output(mat, "--mat", "matlab", overwrite=overwrite or resume)
    if plot is not None and plot.suffix and plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise GeardynInputError("--plot", str(plot), "must end in .png, .svg or .pdf (or have no suffix: PNG)")
    config = solver_config(transient_min=transient_min, transient_max=transient_max, chunk=chunk,
                           record_min=record_min, max_period=max_period, samples=samples, resolution=resolution)
    s = load_point(system, set_, variant=variant, also={"--x": x, "--y": y}, rpm=rpm, gear=gear, torque=torque,
                   backlash_um=backlash_um)
    nx, ny = (_axis_size(name, given, which) for name, given, which in ((x_given, x_range, "x"),
                                                                      (y_given, y_range, "y")))
    # the map streams to its store: only the rows in flight are held, unless --mat (written from memory)
    rows = ny * len(DIRECTIONS[direction])
    check_memory(map_bytes(s, config, rows, nx) if mat is not None else
                 map_memory(s, config, rows, nx, True, workers or threads, group_size),
                 "--x-range/--y-range", f"{nx} x {ny}")
    if plot is not None:
        for path in _plot_paths(s.mesh_labels, DIRECTIONS[direction], plot):
            check_output(path, "--plot", "figure", overwrite=overwrite or resume)
    axes = {x: engineering_axis(s, x_given, _axis(x_given, x_range, "x"), gear, "--x-range")[1],
            y: engineering_axis(s, y_given, _axis(y_given, y_range, "y"), gear, "--y-range")[1]}
    if scheduler:
        executor, ex_label = None, f"Dask cluster {scheduler}"
    elif workers:
        executor, ex_label = "dask", f"local Dask cluster of {workers} worker processes"
    else:
        from geardyn.sweeps.executors import LocalExecutor

        executor = LocalExecutor(threads)
        ex_label = f"{executor.workers} local thread(s)"
    bar = MapProgress(f"map {x} x {y}", quiet)
    t0 = time.perf_counter()
    if not quiet:
        console.print(f"{s.name}: {x} {len(axes[x])} values x {y} {len(axes[y])} values, sweep {direction}; "
                      f"{ex_label}; store {output}")
    try:
        ds = parameter_map(s, direction=direction, config=config, store=output, resume=resume, overwrite=overwrite,
                           executor=executor, scheduler=scheduler, workers=workers, group_size=group_size,
                           progress=bar, form=form, **axes)
    except KeyboardInterrupt:
        bar.stop()
        err_console.print(f"interrupted: {bar.rows_done} row(s) stored in {output} this run; "
                          "run the same command with --resume to continue", highlight=False)
        raise SystemExit(130) from None         # typer would turn KeyboardInterrupt into a return value
    except ClusterLostError as exc:
        bar.stop()
        err_console.print(f"error: {exc}; {bar.rows_done} row(s) stored in {output} this run are kept; "
                          "run the same command with --resume to continue", highlight=False, soft_wrap=True)
        raise SystemExit(3) from None
    finally:
        bar.stop()
    elapsed = time.perf_counter() - t0
    if not quiet:
        summary(ds)
        if bar.rows_total:
            console.print(f"{bar.rows_done} row(s), {bar.points_done} points in {elapsed:.1f} s "
                          f"({bar.points_done / max(elapsed, 1e-9):.1f} points/s); {bar.stored} row(s) were already stored")
        else:
            console.print(f"all {int(np.asarray(ds['row_done']).sum())} rows were already stored")
        console.print(f"wrote {output}")
    if netcdf is not None:
        export_netcdf(ds, netcdf)
        if not quiet:
            console.print(f"wrote {netcdf}")
    if mat is not None:
        from geardyn.matlab import write_mat
        from geardyn.units import unit_attrs

        full = ds.load()
        full.attrs.update(unit_attrs(s, gear))
        write_mat(full, mat, overwrite=True)     # checked before the run (own file, --overwrite/--resume)
        if not quiet:
            console.print(f"wrote {mat}")
    if plot is not None:
        written = _plots(ds, plot, (s, gear) if engineering_axes else None)
        if not quiet:
            console.print(f"wrote {len(written)} figure(s) {plot.with_suffix('')}_*{plot.suffix or '.png'}")
