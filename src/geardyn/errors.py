"""One exception type for bad input, so the CLI can print it as one line."""

from __future__ import annotations

import math
from typing import Any


class GeardynInputError(ValueError):
    """Invalid user input: names the field, the offending value and the rule broken.

    Every check of geardyn raises this one type, so the command line prints it as one
    line (``field = value: rule``) and exits non-zero, never with a traceback. It is a
    :class:`ValueError`.

    Parameters
    ----------
    field : str
        The input field (argument, option, file key) that is wrong.
    value : object
        The value given.
    rule : str
        The rule it breaks, as a sentence fragment.

    Raises
    ------
    GeardynInputError
        Is itself raised by the checks; constructing one raises nothing.

    Examples
    --------
    >>> err = GeardynInputError("omega", -1.0, "must be > 0")
    >>> str(err), err.field
    ('omega = -1.0: must be > 0', 'omega')
    """

    def __init__(self, field: str, value: Any, rule: str):
        self.field = field
        self.value = value
        self.rule = rule
        super().__init__(f"{field} = {value!r}: {rule}")

    def __reduce__(self):
        # pickled with its three arguments (a report's worker process sends it back as itself)
        return type(self), (self.field, self.value, self.rule)


def require_finite(field: str, value: Any) -> float:
    if isinstance(value, bool) or type(value).__name__ in ("bool_", "bool"):   # True is not 1 here
        raise GeardynInputError(field, value, "must be a number, not a boolean")
    if isinstance(value, (str, bytes)):
        raise GeardynInputError(field, value, "must be a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise GeardynInputError(field, value, "must be a number") from None
    if not math.isfinite(number):
        raise GeardynInputError(field, value, "must be a finite number")
    return number


def require_positive(field: str, value: Any) -> float:
    number = require_finite(field, value)
    if number <= 0.0:
        raise GeardynInputError(field, value, "must be > 0")
    return number


def require_nonnegative(field: str, value: Any) -> float:
    number = require_finite(field, value)
    if number < 0.0:
        raise GeardynInputError(field, value, "must be >= 0")
    return number


class ClusterLostError(RuntimeError):
    """The Dask scheduler or every worker went away during a run (rows already stored are kept)."""


def require_int(field: str, value: Any, minimum: int | None = None) -> int:
    """An integer (not a bool, not a float), at least `minimum`."""
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise GeardynInputError(field, value, "must be an integer")
    if minimum is not None and value < minimum:
        raise GeardynInputError(field, value, f"must be >= {minimum}")
    return int(value)


def require_bool(field: str, value: Any) -> bool:
    """True or False only (not 1, "yes" or "false")."""
    import numpy as np

    if not isinstance(value, (bool, np.bool_)):
        raise GeardynInputError(field, value, "must be True or False")
    return bool(value)


def require_str(field: str, value: Any, choices=None) -> str:
    if not isinstance(value, str):
        raise GeardynInputError(field, value, "must be a string" + (f": one of {', '.join(choices)}" if choices else ""))
    if choices is not None and value not in choices:
        raise GeardynInputError(field, value, f"must be one of {', '.join(choices)}")
    return value


def require_callable(field: str, value: Any) -> Any:
    if value is not None and not callable(value):
        raise GeardynInputError(field, value, "must be a callable (or None)")
    return value
