"""The `geardyn` command line: thin wrappers that parse, call the verbs, print.

One module per command; each registers itself on `app`.
"""

from geardyn.cli.common import app, main
from geardyn.cli import info, simulate, bifurcation  # noqa: F401  (register commands)

for _optional in ("map", "reproduce", "bench", "basins", "continue_", "runup"):
    try:
        __import__(f"geardyn.cli.{_optional}")
    except ModuleNotFoundError as _exc:  # command module not present in this build
        if _exc.name != f"geardyn.cli.{_optional}":
            raise

__all__ = ["app", "main"]
