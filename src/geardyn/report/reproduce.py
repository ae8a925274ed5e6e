"""`reproduce`: run the study, write datasets, figures, claims and the report."""

from __future__ import annotations

import datetime
import json
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable

from geardyn.analysis.simulate import write_dataset  # dataset I/O (moves to geardyn.io with issue 10)
from geardyn.errors import GeardynInputError
from geardyn.model.describe import engineering_units
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.report.calibration import PAPER_GRAZING, calibrate_inertia, sensitivity
from geardyn.report.claims import evaluate_all
from geardyn.report.figures import make_figures
from geardyn.report.render import write_report
from geardyn.report.study import RESOLUTIONS, run_study
from geardyn.sweeps.executors import local_cores


#: resolution of the model table's studies for each main resolution
MODEL_RESOLUTION = {"full": "quick", "quick": "tiny", "tiny": "tiny"}


def model_extras(system: DimensionlessSystem) -> dict:
    """Models of the table beyond the variants: the identified preset `locomotive-paper`
    (next to the derived `locomotive`), when the study is of the locomotive."""
    from geardyn.model.files import PRESETS, load

    if system.name != "locomotive" or "locomotive-paper" not in PRESETS:
        return {}

    return {"locomotive-paper": ("the identified set (preset locomotive-paper, docs/variants.md)",
                                 load("locomotive-paper"))}


def reproduce(system: DimensionlessSystem, out: str | Path = "reproduce-out", resolution: str = "quick",
              calibrate: bool = False, progress: Callable[[int], None] = lambda n=1: None,
              status: Callable[[str], None] = lambda s: None, executor=None, models: bool = True,
              identify: dict | None = None, jobs: int | None = None) -> dict:
    """Redo the paper's analyses; returns paths and the claims rows.

    Parameters
    ----------
    system : DimensionlessSystem
    out : str or Path
        Output folder.
    resolution : {"full", "quick", "tiny"}
    calibrate : bool
        Also fit the rotating inertia to the paper's grazing point and redo every claim.
    progress, status : callable
        Progress (units of work) and status lines.
    executor : optional
        Executor of the sweeps.
    models : bool
        Add the table of models (variants, the identified preset) at the resolution of
        :data:`MODEL_RESOLUTION`.
    identify : dict, optional
        Run the identification first (keyword arguments of
        :func:`geardyn.report.identify.identify`: budget, seed, journal, level, ...) and
        add its best set to the table.
    jobs : int, optional
        Processes: with 2 or more (the default when this process has 2 or more cores) the
        table of models' studies run on ``jobs - 1`` worker processes
        (:mod:`geardyn.report.worker`) while this one runs the default study, its figures
        and the sensitivity; 1 runs everything here, one after the other. The results are
        the same. Only with the local executor (`executor` None).

    Returns
    -------
    dict
        Paths of the report, figures and datasets, the claims rows, the model rows and
        the identification (if run).
    """
    if resolution not in RESOLUTIONS:
        raise GeardynInputError("resolution", resolution, f"must be one of {', '.join(RESOLUTIONS)}")
    from geardyn.report.worker import resolve_jobs

    jobs = resolve_jobs(jobs, local_cores())
    res = RESOLUTIONS[resolution]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "data").mkdir(exist_ok=True)
    started = time.perf_counter()
    table = models or identify is not None
    workers = None
    if table and jobs > 1 and executor is None:
        from geardyn.report.worker import TableWorkers

        try:
            workers = TableWorkers(jobs - 1, progress, status)
        except OSError as exc:        # no process can be started here (no semaphores): all in this one
            status(f"table of models in this process ({exc})")
    try:
        result = _reproduce(system, out, res, calibrate, progress, status, executor, models, identify, workers,
                            started, jobs if workers is not None else 1)
    except BaseException:
        if workers is not None:
            workers.close(cancel=True)      # Ctrl-C or an error: the workers end now, no orphan
        raise
    if workers is not None:
        workers.close()
    return result


def _reproduce(system, out, res, calibrate, progress, status, executor, models, identify, workers, started, jobs):
    table = models or identify is not None
    model_res = RESOLUTIONS[MODEL_RESOLUTION[res.name]]
    # at the tiny resolution the table's derived model is this report's own study
    same = model_res.name == res.name and not system.variant
    rows, outcomes = None, {}
    if table:
        from geardyn.report.models import needs_study, table_rows

        rows = table_rows(system, extra=model_extras(system) if models else {})
        if workers is not None:
            # every model's study starts now on the workers, but the derived one's, which reads the
            # report's own bracket of the first grazing (when the system is not a variant)
            for row in rows:
                if needs_study(row, model_res) and not (row.name == "derived" and not system.variant):
                    _submit(workers, outcomes, row, model_res)
    status("study: default preset")
    study = run_study(system, res, progress, executor)
    if workers is not None and not system.variant and not same:
        derived = next(r for r in rows if r.name == "derived")
        if derived.stable:
            _submit(workers, outcomes, derived, model_res, study.grazing_sweep)
    datasets = {}
    for name, ds in study.datasets().items():
        path = out / "data" / f"{name}.nc"
        write_dataset(ds, path, overwrite=True)
        datasets[name] = path
    status("figures")
    figures = make_figures(study, out)
    rows_default = evaluate_all(study)
    status("sensitivity of the first grazing")
    sens = sensitivity(system, "12", known=study.grazing_sweep)
    calibration, rows_cal = None, None
    if calibrate:
        status("calibration")
        kappa, calibrated, g = calibrate_inertia(system, PAPER_GRAZING, "12")
        calibration = {"kappa": kappa, "grazing": g, "text": calibration_text(kappa, g, sens)}
        status("study: calibrated system")
        cal_study = run_study(calibrated, res, progress, executor)
        for name, ds in cal_study.datasets().items():
            path = out / "data" / f"calibrated_{name}.nc"
            write_dataset(ds, path, overwrite=True)
            datasets[f"calibrated_{name}"] = path
        cal_figs = make_figures(cal_study, out / "calibrated")
        figures.update({f"calibrated/{k}": v for k, v in cal_figs.items()})
        rows_cal = evaluate_all(cal_study)
    identification = None
    if identify is not None:
        from geardyn.report.identify import identify as run_identify
        from geardyn.report.models import needs_study, table_rows

        status("identification")
        identification = run_identify(system, progress=progress, **identify)
        row, = table_rows(system, variants=(), extra={"identified (this run)": (
            f"best of {len(identification.trials)} trials: {identification.best.variant} "
            f"with {identification.best.values}", identification.best.system(system))})
        rows.append(row)
        if workers is not None and needs_study(row, model_res):
            _submit(workers, outcomes, row, model_res)
    model_rows = None
    if table:
        from geardyn.report.models import model_table

        if not all(f.done() for f in outcomes.values()):
            status("table of models: waiting for the worker process")
        done = {}
        for name, future in outcomes.items():
            try:
                done[name] = future.result()     # a study's own error is raised here, as itself
            except BrokenProcessPool as exc:      # the worker died (killed): the study is run here instead
                status(f"model {name}: worker process lost ({exc}); run in this process")
        model_rows = model_table(system, model_res, progress, executor, status=status, rows=rows, outcomes=done,
                                 studies={"derived": study} if same else None,
                                 # first_grazing does not depend on the resolution: the report's own serves
                                 grazings={"derived": study.grazing_sweep} if not system.variant else None)
    units = engineering_units(system)
    from geardyn import __version__

    meta = {"system": system.name, "resolution": res.name, "version": __version__,
            "date": datetime.datetime.now().isoformat(timespec="seconds"), "elapsed": time.perf_counter() - started,
            "cores": local_cores(), "jobs": jobs, "rpm_per_omega": units["input_rpm_per_omega"],
            "hz_per_omega": units["mesh_hz_per_omega"], "um_per_x": units["um_per_x"],
            "newton_per_kv": units["newton_per_kv"]}
    md, html_path = write_report(out, meta, _relative_figures(figures, out), rows_default, rows_cal, sens,
                                 calibration, datasets, models=model_rows,
                                 models_resolution=MODEL_RESOLUTION[res.name])
    from geardyn.io import write_text   # atomic: temporary name, then rename

    ident = None
    if identification is not None:
        ident = {"best_variant": identification.best.variant, "best_values": identification.best.values,
                 "best_value": identification.best_value, "best_points": identification.best_points,
                 "skipped": identification.skipped, "journal": identification.journal,
                 "trials": identification.trials}
    write_text(json.dumps({"default": rows_default, "calibrated": rows_cal, "sensitivity": sens,
                           "calibration": calibration, "meta": meta,
                           "models": [r.as_dict() for r in model_rows] if model_rows else None,
                           "models_resolution": MODEL_RESOLUTION[res.name] if model_rows else None,
                           "identification": ident}, indent=1, default=_json_default), out / "claims.json")
    return {"report_md": md, "report_html": html_path, "figures": figures, "datasets": datasets,
            "claims": rows_default, "claims_calibrated": rows_cal, "elapsed": meta["elapsed"],
            "models": model_rows, "models_resolution": MODEL_RESOLUTION[res.name] if model_rows else None,
            "identification": identification}


def _submit(workers, outcomes: dict, row, resolution, grazing_sweep: float | None = None) -> None:
    """Model `row`'s study to the workers; if none can be started it is left to this process."""
    try:
        outcomes[row.name] = workers.submit(row.name, row.system, resolution, grazing_sweep)
    except (OSError, BrokenProcessPool):
        pass


def _json_default(x):
    if isinstance(x, complex):
        return [x.real, x.imag]
    return float(x)


def calibration_text(kappa: float, grazing: float, sensitivity_rows: list[dict]) -> str:
    """Why the inertia was the unknown adjusted, with the numbers of this run's sensitivity table."""
    preset = next((r["first_grazing"] for r in sensitivity_rows if r["variant"] == "preset"), float("nan"))
    others = [r for r in sensitivity_rows if r["variant"].startswith(("torque split", "phase"))]
    most = max((abs(r["shift"]) for r in others), default=float("nan"))
    needed = PAPER_GRAZING - preset
    verdict = ("cannot move it that far" if most < abs(needed) else "could move it that far too")
    return (f"Unknown adjusted: the rotating inertia of every shaft (gear plus attached masses), scaled by kappa = "
            f"{kappa:.4g} times the solid-disc value, so that the first grazing of mesh 12 lands at omega = "
            f"{grazing:.4f} (paper {PAPER_GRAZING}). Why this one: the grazing point is set by how close the forcing "
            "is to the mesh-12 dominated mode, whose frequency relative to omega_n depends on the ratio of translating "
            "mass to rotating inertia; the inertia is the least known of the undeclared values (motor rotor, couplings "
            f"and wheelset sit on the shafts). The preset grazes at {preset:.4f}, {needed:+.4f} from the paper; the "
            f"torque split and the phase move it by at most {most:.3g} in the sensitivity table, so they {verdict}. "
            "Bearing damping keeps xi_ix = 0.1.")


def _relative_figures(figures: dict[str, Path], out: Path) -> dict[str, str]:
    """Figure paths as the report links them (relative to the report folder)."""
    return {name: Path(path).relative_to(out).as_posix() for name, path in figures.items()}
