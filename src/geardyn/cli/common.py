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


def load_system(system: str, sets: list[str] | None, also: dict[str, str] | None = None, variant: str | None = None):
    """The system with --variant and --set applied; refuses two settings of one parameter.

    also: other options that set parameters, label -> parameter name (``{"--omega": "omega"}``,
    ``{"--param": "b"}``): a --set of the same parameter (or one an alias covers) is refused.
    """
    import geardyn

    values = parse_sets(sets)
    try:
        s = geardyn.load(system, variant=variant)
    except GeardynInputError as exc:
        if variant is not None and exc.field == "variant":
            raise GeardynInputError("--variant", exc.value, exc.rule) from None
        raise
    s.check_distinct([(label, name) for label, name in (also or {}).items()]
                     + [(f"--set {name}", name) for name in values])
    return s.with_params(**values) if values else s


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
