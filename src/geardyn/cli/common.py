"""Shared CLI plumbing: the typer app, one-line errors, --set parsing, progress bars."""

from __future__ import annotations

import sys
from contextlib import contextmanager

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                           TimeRemainingColumn)

from geardyn.errors import ClusterLostError, GeardynInputError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="geardyn: nonlinear dynamics of multi-shaft gear transmissions.")
console = Console()
err_console = Console(stderr=True)

SYSTEM_HELP = "preset name (locomotive, single-pair, locomotive-paper) or gear-train TOML file"
VARIANT_HELP = ("model variant, never the default: eq11-as-printed, eq11-sign-fixed, eq5-mesh14, "
                "paper-mass-identity (combine with '+'; see docs/variants.md); replaces the file's variant key")
SET_HELP = "override a dimensionless parameter, NAME=VALUE (repeatable), e.g. --set b=0.35"


def parse_sets(items: list[str] | None) -> dict[str, float]:
    """--set NAME=VALUE pairs -> dict; a malformed or repeated item is a GeardynInputError."""
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise GeardynInputError("--set", item, "must be NAME=VALUE")
        name, _, text = item.partition("=")
        name = name.strip()
        if name in out:
            raise GeardynInputError(f"--set {name}", text, f"{name} is given twice; give each parameter once")
        try:
            out[name] = float(text)
        except ValueError:
            raise GeardynInputError(f"--set {name}", text, "value must be a number") from None
    return out


def _load(system: str, variant: str | None):
    """geardyn.load with --variant; an unknown variant is reported against the option."""
    import geardyn

    try:
        return geardyn.load(system, variant=variant)
    except GeardynInputError as exc:
        if variant is not None and exc.field == "variant":
            raise GeardynInputError("--variant", exc.value, exc.rule) from None
        raise


def load_system(system: str, sets: list[str] | None, also: dict[str, str] | None = None, variant: str | None = None):
    """The system with --variant and --set applied; refuses two settings of one parameter.

    also: other options that set parameters, label -> parameter name (``{"--omega": "omega"}``,
    ``{"--param": "b"}``): a --set of the same parameter (or one an alias covers) is refused.
    """
    values = parse_sets(sets)
    s = _load(system, variant)
    s.check_distinct([(label, name) for label, name in (also or {}).items()]
                     + [(f"--set {name}", name) for name in values])
    return s.with_params(**values) if values else s


RPM_HELP = "operating speed in rpm of --gear (default: the input gear); sets omega through the system's scaling"
GEAR_HELP = "gear whose shaft speed --rpm (or an rpm axis) gives (default: the input gear)"
TORQUE_HELP = "torque of the input gear in N m; every gear's torque is scaled alike (sets every f_m)"
BACKLASH_HELP = "half backlash of every mesh in micrometres (sets b = B / b_c)"
UNITS_HELP = "figures get secondary axes in engineering units (rpm of --gear, micrometres, kN)"


def load_point(system: str, sets: list[str] | None, also: dict[str, str] | None = None, *,
               omega: float | None = None, rpm: float | None = None, gear: str | None = None,
               torque: float | None = None, backlash_um: float | None = None, variant: str | None = None):
    """The system with --variant, --set and an operating point in engineering units applied.

    --rpm (of --gear) sets omega, --torque (N m, input gear) scales every f_m, --backlash-um
    sets b (geardyn.units). A quantity given twice (--rpm and --omega, --backlash-um and
    --set b, --torque and --set f_m1, an rpm axis and --rpm, ...) is refused, as is an unknown
    --gear. --omega itself is only checked here, not applied (the commands pass it on).
    """
    from geardyn.units import operating_point

    if rpm is not None and omega is not None:
        raise GeardynInputError("--rpm", rpm, f"conflicts with --omega ({omega}): give the speed once, "
                                "in rpm or as omega")
    values = parse_sets(sets)
    s = _load(system, variant)
    given = [(label, name) for label, name in (also or {}).items()]
    if omega is not None:
        given.append(("--omega", "omega"))
    if rpm is not None:
        given.append(("--rpm", "omega"))
    if backlash_um is not None:
        given.append(("--backlash-um", "b"))
    if torque is not None:
        given += [("--torque", f"f_m{g.name}") for g in s.train.gears]
    given += [(f"--set {name}", name) for name in values]
    s.check_distinct(given)
    if values:
        s = s.with_params(**values)
    try:
        return operating_point(s, rpm=rpm, gear=gear, torque=torque, backlash_um=backlash_um)
    except GeardynInputError as exc:        # blame the option the user typed
        field = {"rpm": "--rpm", "gear": "--gear", "torque": "--torque", "backlash_um": "--backlash-um"}.get(
            exc.field, exc.field)
        raise GeardynInputError(field, exc.value, exc.rule) from None


def engineering_axis(s, name: str, values, gear: str | None, option: str):
    """(parameter, values): an axis given as rpm or backlash_um converted to omega or b."""
    from geardyn.units import engineering_axis as convert

    return convert(s, name, values, gear, field=option)


def check_gear(s, gear: str | None) -> None:
    """--gear must name a gear of the system (checked even when no rpm is given)."""
    if gear is not None:
        names = [g.name for g in s.train.gears]
        if gear not in names:
            raise GeardynInputError("--gear", gear, f"no such gear in {s.name} (gears are {', '.join(names)})")


def save_engineering(fig, path, s, gear: str | None = None) -> None:
    """Add engineering-unit axes to a geardyn figure and save it (PNG/SVG/PDF by suffix)."""
    from geardyn.plots._common import check_path, engineering_axes, finish, style

    u = unit_factors(s, gear)
    with style():
        engineering_axes(fig, u["rpm_per_omega"], u["um_per_x"], u["newton_per_kv"],
                         speed_label=u["speed_label"], hz_per_frequency=u["hz_per_frequency"])
        for ax in fig.axes:          # a legend anchored just outside the right edge moves past the new axis
            legend = ax.get_legend()
            if legend is None or getattr(legend, "_bbox_to_anchor", None) is None \
                    or not getattr(ax, "_geardyn_right_axis", False):
                continue
            box = legend.get_bbox_to_anchor().transformed(ax.transAxes.inverted())
            if box.x0 >= 1.0:
                legend.set_bbox_to_anchor((box.x0 + 0.11, box.y1), transform=ax.transAxes)
        finish(fig, check_path(path))


def unit_factors(s, gear: str | None = None) -> dict:
    """rpm per omega of --gear (NaN without teeth), um per x, N per K_v, Hz per unit of
    dimensionless frequency, the speed axis label."""
    import math

    from geardyn.model.describe import engineering_units
    from geardyn.units import _gear, omega_per_rpm, tooth_numbers

    g = _gear(s, gear, "--gear")
    u = engineering_units(s)
    rpm = 1.0 / omega_per_rpm(s, g.name) if math.isfinite(tooth_numbers(s)[g.name]) else float("nan")
    role = "input" if g.role == "input" else "gear"
    return {"rpm_per_omega": rpm, "um_per_x": u["um_per_x"], "newton_per_kv": u["newton_per_kv"],
            "hz_per_frequency": u["mesh_hz_per_omega"],
            "speed_label": f"{role} {g.name} speed (rpm)" if role == "gear" else f"input speed, gear {g.name} (rpm)"}


@contextmanager
def progress_bar(total: int, description: str, quiet: bool = False, unit: str = "points"):
    """A rich progress bar (rows/points done, rate, time left); yields advance(n)."""
    if quiet:
        yield lambda n=1: None
        return
    columns = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=False) as progress:
        task = progress.add_task(description, total=total, rate="")

        def advance(n=1):
            progress.advance(task, n)
            t = progress.tasks[task]
            if t.elapsed:
                progress.update(task, rate=f"{t.completed / t.elapsed:.1f} {unit}/s")

        yield advance


def main(argv=None):
    """Entry point: bad input is one line on stderr and exit code 2, never a traceback.

    A lost Dask cluster is one line and exit code 3 (ClusterLostError).
    """
    from geardyn.sweeps import executors

    executors.QUIET_DISTRIBUTED_LOGS = True    # a lost cluster: one ClusterLostError line, no logged tracebacks
    try:
        code = app(args=argv, standalone_mode=False)
        if isinstance(code, int) and code:
            sys.exit(code)
    except GeardynInputError as exc:
        # the message is plain text: escape it, or rich would eat "[[meshes]]" as markup
        err_console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except ClusterLostError as exc:
        err_console.print(f"[red]error:[/red] {escape(str(exc))}; nothing was written (run again when the cluster "
                          "is back)", highlight=False, soft_wrap=True)
        sys.exit(3)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        err_console.print("aborted")
        sys.exit(130)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)
    except Exception as exc:
        # usage errors (unknown option or command, bad option value) from typer's click
        if any(cls.__name__ == "ClickException" for cls in type(exc).__mro__):
            message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
            given = _given_value(argv if argv is not None else sys.argv[1:], getattr(exc, "param", None))
            if given is not None and repr(given) not in message:
                message += f" (given: {given!r})"
            err_console.print(f"[red]error:[/red] {escape(message)} (see geardyn --help)", highlight=False,
                              soft_wrap=True)
            sys.exit(getattr(exc, "exit_code", 2) or 2)
        raise
    sys.exit(0)


def _given_value(argv, param):
    """The text the user typed for an option click refused (click's message lacks it)."""
    opts = list(getattr(param, "opts", None) or [])
    args = [str(a) for a in argv or []]
    for i, arg in reversed(list(enumerate(args))):       # the last one given is the one click read
        for opt in opts:
            if arg == opt and i + 1 < len(args):
                return args[i + 1]
            if arg.startswith(opt + "="):
                return arg[len(opt) + 1:]
    return None


def solver_config(**options):
    """SolverConfig from CLI options; None means the default."""
    from geardyn.analysis.attractor import SolverConfig

    given = {k: v for k, v in options.items() if v is not None}
    for name, value in given.items():       # each option blamed under its own name
        if isinstance(value, int) and not isinstance(value, bool) and value < 1:
            raise GeardynInputError("--" + name.replace("_", "-"), value, "must be >= 1")
    if "transient_max" in given and "transient_min" not in given:
        given["transient_min"] = min(SolverConfig().transient_min, given["transient_max"])
    return SolverConfig(**given)


def cli_executor(scheduler: str | None, workers: int | None, threads: int | None):
    """(executor, description) from --scheduler / --workers / --threads (at most one)."""
    from geardyn.sweeps.executors import DaskExecutor, LocalExecutor, check_address

    if sum(v is not None for v in (scheduler, workers, threads)) > 1:
        raise GeardynInputError("--scheduler/--workers/--threads", "several", "choose one executor")
    for name, value in (("--workers", workers), ("--threads", threads)):
        if value is not None and value < 1:
            raise GeardynInputError(name, value, "must be >= 1")
    if scheduler:
        check_address(scheduler, "--scheduler")
        return DaskExecutor(address=scheduler), f"Dask cluster {scheduler}"
    if workers:
        return DaskExecutor(workers=workers), f"local Dask cluster of {workers} worker processes"
    executor = LocalExecutor(threads)
    return executor, f"{executor.workers} local thread(s)"
