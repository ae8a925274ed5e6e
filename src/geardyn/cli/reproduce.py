"""`geardyn reproduce`: the paper's figures and a claim-by-claim comparison."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from geardyn.cli.common import SET_HELP, SYSTEM_HELP, VARIANT_HELP, app, console, err_console, load_system, progress_bar
from geardyn.report.paper import GRAZING_OMEGA, SADDLE_NODE_OMEGA


@app.command()
def reproduce(out: Path = typer.Option(Path("reproduce-out"), "--out", help="output folder"),
              quick: bool = typer.Option(False, "--quick", help="coarser grids (a few minutes on 2 cores)"),
              resolution: str = typer.Option(None, help="full, quick or tiny (tiny: for tests); overrides --quick"),
              calibrate: bool = typer.Option(False, "--calibrate",
                                             help=f"also fit the rotating inertia so mesh 12 first grazes at {GRAZING_OMEGA:g}, and redo "
                                                  "every claim"),
              system: str = typer.Option("locomotive", "--system", help=SYSTEM_HELP),
              variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
              set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
              models: bool = typer.Option(True, "--models/--no-models",
                                          help="the table of models (variants, the identified preset), each study "
                                               "rerun at a coarser resolution (quick: tiny)"),
              identify: bool = typer.Option(False, "--identify",
                                            help="search the variants and the box of unknowns for the set closest to "
                                                 "the paper (Optuna TPE, seeded; resumable through --journal)"),
              budget: int = typer.Option(40, "--budget", help="--identify: trials to run (added to a resumed journal)"),
              seed: int = typer.Option(0, "--seed", help="--identify: seed of the sampler"),
              polish: int = typer.Option(0, "--polish",
                                         help="--identify: Nelder-Mead trials after the sampler's, from the best "
                                              "trial (journaled too; docs/variants.md)"),
              journal: Path = typer.Option(None, "--journal",
                                           help="--identify: Optuna journal file (default OUT/identify.journal); "
                                                "running again with the same file continues the search"),
              level_id: str = typer.Option("windows", "--level",
                                        help="--identify: objective: grazing, cheap (+ return point), windows "
                                             "(+ bilateral onsets), labels (+ Fig. 4 motions)"),
              unknowns: str = typer.Option("mass,inertia,per-gear,share_2,share_3,bearing_damping", "--unknowns",
                                           help="--identify: comma-separated unknowns to search; per-gear: every "
                                                "gear's own mass and inertia factors (docs/variants.md)"),
              jobs: int = typer.Option(None, "--jobs", "-j",
                                       help="processes: with 2 or more the table of models runs on a worker "
                                            "process beside the report's own study (same results); 1: one after "
                                            "the other; default 2 with 2 or more cores, else 1"),
              quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
              overwrite: bool = typer.Option(False, "--overwrite",
                                             help="replace the files of an earlier `geardyn reproduce` in --out")):
    """Redo the paper's analyses (Figs. 2-8) and report where geardyn agrees."""
    from geardyn.io import check_output
    from geardyn.report.reproduce import reproduce as run
    from geardyn.report.study import RESOLUTIONS, steps

    res_level = resolution or ("quick" if quick else "full")
    if res_level not in RESOLUTIONS:
        from geardyn.errors import GeardynInputError

        raise GeardynInputError("--resolution", res_level, f"must be one of {', '.join(RESOLUTIONS)}")
    if jobs is not None and jobs < 1:
        from geardyn.errors import GeardynInputError

        raise GeardynInputError("--jobs", jobs, "must be >= 1")
    # the folder is checked before the study: empty, new, or an earlier report (with --overwrite)
    check_output(out, "--out", "folder", overwrite=overwrite,
                 replace_hint="it holds an earlier report: pass --overwrite to replace it")
    s = load_system(system, set_, variant=variant)
    from geardyn.errors import GeardynInputError
    from geardyn.report.identify import LEVELS
    from geardyn.report.reproduce import MODEL_RESOLUTION, model_extras
    from geardyn.report.models import TABLE_VARIANTS

    ident = None
    if identify:
        if budget < 1:
            raise GeardynInputError("--budget", budget, "must be >= 1")
        if polish < 0:
            raise GeardynInputError("--polish", polish, "must be >= 0")
        if level_id not in LEVELS:
            raise GeardynInputError("--level", level_id, f"must be one of {', '.join(LEVELS)}")
        from geardyn.report.identify import expand_unknowns

        try:
            names = expand_unknowns(s, [u.strip() for u in unknowns.split(",") if u.strip()])
        except GeardynInputError as exc:
            raise GeardynInputError("--unknowns", exc.value, exc.rule) from None
        ident = dict(budget=budget, seed=seed, journal=journal or out / "identify.journal", level=level_id,
                     unknowns=tuple(names), polish=polish)
    n_models = (len(TABLE_VARIANTS) + len(model_extras(s)) + (1 if identify else 0)) if (models or identify) else 0
    total = steps(RESOLUTIONS[res_level]) * (2 if calibrate else 1) + \
        n_models * steps(RESOLUTIONS[MODEL_RESOLUTION[res_level]]) + (budget + polish if identify else 0)
    with progress_bar(total, f"reproduce ({res_level})", quiet) as advance:
        result = run(s, out, res_level, calibrate, progress=advance,
                     status=(lambda msg: None) if quiet else (lambda msg: err_console.print(f"[dim]{msg}[/dim]")),
                     models=models, identify=ident, jobs=jobs)
    table = Table(title="Claims (paper vs geardyn)", title_justify="left")
    for col in ("#", "claim", "verdict") + (("calibrated",) if calibrate else ()):
        table.add_column(col)
    for i, row in enumerate(result["claims"]):
        cells = [str(i + 1), row["statement"][:70], row["verdict"]]
        if calibrate:
            cells.append(result["claims_calibrated"][i]["verdict"])
        table.add_row(*cells)
    console.print(table)
    if result.get("models"):
        from geardyn.report.models import best_row

        mt = Table(title="Models (docs/variants.md)", title_justify="left")
        for col in ("model", "reproduced", "shifted", "partly", "not", "grazing 12", f"SN nearest {SADDLE_NODE_OMEGA:g}",
                    "meshing state"):
            mt.add_column(col)
        for r in result["models"]:
            c = r.counts()
            if r.stable:
                mt.add_row(r.name, str(c["reproduced"]), str(c["shifted"]), str(c["partly"]), str(c["not"]),
                           f"{r.grazing:.4f}", f"{r.saddle_node:.4f}", f"stable ({r.max_real:+.3g})")
            else:
                mt.add_row(r.name, "-", "-", "-", "-", "-", "-", f"unstable ({r.max_real:+.3g}), not run")
        console.print(mt)
        console.print(f"best at the {result['models_resolution']} resolution: {best_row(result['models']).name}")
    if result.get("identification") is not None:
        ide = result["identification"]
        console.print(f"identified: {ide.best.variant} {ide.best.values} (objective {ide.best_value:.4g}, "
                      f"{len(ide.trials)} trials in {ide.journal})")
    console.print(f"report: {result['report_html']} and {result['report_md']} ({result['elapsed']:.0f} s)")
