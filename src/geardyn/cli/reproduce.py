"""`geardyn reproduce`: the paper's figures and a claim-by-claim comparison."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from geardyn.cli.common import SET_HELP, SYSTEM_HELP, VARIANT_HELP, app, console, err_console, load_system, progress_bar


@app.command()
def reproduce(out: Path = typer.Option(Path("reproduce-out"), "--out", help="output folder"),
              quick: bool = typer.Option(False, "--quick", help="coarser grids (a few minutes on 2 cores)"),
              resolution: str = typer.Option(None, help="full, quick or tiny (tiny: for tests); overrides --quick"),
              calibrate: bool = typer.Option(False, "--calibrate",
                                             help="also fit the rotating inertia so mesh 12 first grazes at 0.7164, and redo every claim"),
              system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
              variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
              set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
              quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
              overwrite: bool = typer.Option(False, "--overwrite",
                                             help="replace the files of an earlier `geardyn reproduce` in --out")):
    """Redo the paper's analyses (Figs. 2-8) and report where geardyn agrees."""
    from geardyn.io import check_output
    from geardyn.report.reproduce import reproduce as run
    from geardyn.report.study import RESOLUTIONS, steps

    level = resolution or ("quick" if quick else "full")
    if level not in RESOLUTIONS:
        from geardyn.errors import GeardynInputError

        raise GeardynInputError("--resolution", level, f"must be one of {', '.join(RESOLUTIONS)}")
    # the folder is checked before the study: empty, new, or an earlier report (with --overwrite)
    check_output(out, "--out", "folder", overwrite=overwrite,
                 replace_hint="it holds an earlier report: pass --overwrite to replace it")
    s = load_system(system, set_, variant=variant)
    total = steps(RESOLUTIONS[level]) * (2 if calibrate else 1)
    with progress_bar(total, f"reproduce ({level})", quiet) as advance:
        result = run(s, out, level, calibrate, progress=advance,
                     status=(lambda msg: None) if quiet else (lambda msg: err_console.print(f"[dim]{msg}[/dim]")))
    table = Table(title="Claims (paper vs geardyn)", title_justify="left")
    for col in ("#", "claim", "verdict") + (("calibrated",) if calibrate else ()):
        table.add_column(col)
    for i, row in enumerate(result["claims"]):
        cells = [str(i + 1), row["statement"][:70], row["verdict"]]
        if calibrate:
            cells.append(result["claims_calibrated"][i]["verdict"])
        table.add_row(*cells)
    console.print(table)
    console.print(f"report: {result['report_html']} and {result['report_md']} ({result['elapsed']:.0f} s)")
