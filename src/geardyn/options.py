"""One options object for every verb: how a point is integrated, settled and classified.

:class:`SolverOptions` is accepted by :func:`geardyn.simulate`,
:func:`geardyn.bifurcation` and :func:`geardyn.parameter_map` (``options=``). Fields
left at ``None`` take the verb's default. A field that does not apply to the chosen
method or verb is never silently ignored: :meth:`SolverOptions.check` warns
(:class:`GeardynOptionWarning`, like SciPy's ``warn_extraneous``) when it has no
effect, and refuses (:class:`geardyn.errors.GeardynInputError`) a request that
cannot be met (a Lyapunov exponent from DOPRI5, which integrates no tangent).

Examples
--------
>>> from geardyn.options import SolverOptions
>>> opts = SolverOptions(method="dopri5", rtol=1e-8)
>>> opts.adaptive, opts.value("atol"), opts.lyapunov_for("reduced")
(True, 1e-11, False)
>>> import warnings
>>> with warnings.catch_warnings(record=True) as caught:
...     warnings.simplefilter("always")
...     _ = SolverOptions(method="rk4", rtol=1e-6).check("simulate")
>>> print(caught[0].message)
rtol = 1e-06 does not apply to method 'rk4' (only to dopri5); it is ignored
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, fields

import numpy as np

from geardyn.errors import GeardynInputError

#: every method a verb accepts: fixed-step Runge-Kutta, and the adaptive Dormand-Prince pair
FIXED_METHODS = ("rk4", "rk38")
ADAPTIVE_METHODS = ("dopri5",)
METHODS = FIXED_METHODS + ADAPTIVE_METHODS


class GeardynOptionWarning(UserWarning):
    """An option was given that has no effect with the chosen method or verb.

    Issued (``warnings.warn``) like SciPy's ``warn_extraneous``: for example ``rtol`` with a
    fixed-step method, or ``steps_per_period`` with ``dopri5``.

    Parameters
    ----------
    message : str
        What was ignored and why.

    Raises
    ------
    GeardynOptionWarning
        Turned into an error by ``warnings.simplefilter("error", GeardynOptionWarning)``.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = SolverOptions(method="rk4", rtol=1e-6).check("simulate")
    >>> any(issubclass(w.category, GeardynOptionWarning) for w in caught)
    True
    """


#: values taken by fields left at None
DEFAULTS = {
    "steps_per_period": None,    # automatic from resolution and min_steps
    "resolution": 0.2,           # h * omega_max of a fixed step (geardyn.integrate.DEFAULT_RESOLUTION)
    "min_steps": 64,             # fixed-step steps per forcing period, at least
    "rtol": 1e-9,
    "atol": 1e-11,
    "max_steps": None,           # adaptive step attempts per member (20000 per forcing period)
    "locate_events": True,
    "transient": None,           # simulate: 200; sweeps: settle adaptively (transient_min..transient_max)
    "periods": None,             # simulate: 32; sweeps: max(record_min, 2 n), or 2 max_period
    "transient_min": 16,
    "transient_max": 256,
    "chunk": 16,
    "record_min": 16,
    "early_stop": True,
    "settle_tolerance": 1e-5,
    "lyapunov": None,            # where a tangent is integrated: fixed-step methods, reduced form
    "samples": 256,
    "samples_per_period": 64,
}
SIMULATE_DEFAULTS = {"transient": 200, "periods": 32}

_FIXED_ONLY = ("steps_per_period", "resolution", "min_steps")
_ADAPTIVE_ONLY = ("rtol", "atol", "max_steps", "locate_events")
_SWEEP_ONLY = ("transient_min", "transient_max", "chunk", "record_min", "early_stop", "settle_tolerance", "samples")
_SIMULATE_ONLY = ("samples_per_period",)
_POSITIVE_INTS = ("steps_per_period", "min_steps", "max_steps", "transient_min", "transient_max", "chunk",
                  "record_min", "max_period", "samples", "samples_per_period", "periods")
_POSITIVE_FLOATS = ("resolution", "rtol", "atol", "period_tolerance", "settle_tolerance", "lyapunov_tolerance")
_BOOLS = ("locate_events", "early_stop", "lyapunov")


@dataclass(frozen=True)
class SolverOptions:
    """How every point of a verb is integrated, settled and classified.

    Parameters
    ----------
    method : {"rk4", "rk38", "dopri5"}
        Fixed-step RK4 (the paper's), fixed-step RK 3/8, or adaptive Dormand-Prince
        5(4) that steps onto the clearance surfaces.
    steps_per_period, resolution, min_steps
        Fixed-step methods: steps per forcing period, or (when None) the automatic
        choice ``h * omega_max <= resolution`` with at least ``min_steps``.
    rtol, atol, max_steps, locate_events
        DOPRI5: tolerances, step attempts per member, and event location.
    transient, periods
        Fixed windows in forcing periods: ``simulate`` runs ``transient`` (200) then
        records ``periods`` (32). In a sweep they switch the adaptive settling off.
    transient_min, transient_max, chunk, record_min, early_stop, settle_tolerance
        Sweeps: the transient runs in chunks from ``transient_min`` to
        ``transient_max`` periods and stops early once the sigma_n points repeat;
        a periodic motion is recorded over ``max(record_min, 2 n)`` periods.
    max_period, period_tolerance, lyapunov_tolerance
        Classification: longest period detected, tolerance on sigma_n points, and
        the band of Lyapunov exponents read as zero (quasi-periodic).
    lyapunov : bool or None
        Integrate the tangent for the largest Lyapunov exponent. None: wherever it
        can be (fixed-step methods on the reduced form).
    samples : int
        Sweeps: sigma_n points kept per point (the ``sample`` dimension).
    samples_per_period : int
        simulate: time-series samples per forcing period.

    Raises
    ------
    GeardynInputError
        For a value out of its range, naming the field.

    Examples
    --------
    >>> SolverOptions(transient_max=32, samples=16).value("transient_min")
    16
    >>> SolverOptions(method="euler")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: method = 'euler': must be one of rk4, rk38, dopri5
    """

    method: str = "rk4"
    steps_per_period: int | None = None
    resolution: float | None = None
    min_steps: int | None = None
    rtol: float | None = None
    atol: float | None = None
    max_steps: int | None = None
    locate_events: bool | None = None
    transient: int | None = None
    periods: int | None = None
    transient_min: int | None = None
    transient_max: int | None = None
    chunk: int | None = None
    record_min: int | None = None
    early_stop: bool | None = None
    settle_tolerance: float | None = None
    max_period: int = 128
    period_tolerance: float = 1e-4
    lyapunov: bool | None = None
    lyapunov_tolerance: float = 5e-3
    samples: int | None = None
    samples_per_period: int | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise GeardynInputError("method", self.method, f"must be one of {', '.join(METHODS)}")
        for name in _POSITIVE_INTS:
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise GeardynInputError(name, value, "must be a positive integer")
        if self.transient is not None and (isinstance(self.transient, bool) or
                                           not isinstance(self.transient, (int, np.integer)) or self.transient < 0):
            raise GeardynInputError("transient", self.transient, "must be a non-negative integer")
        for name in _POSITIVE_FLOATS:
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(value) or value <= 0:
                raise GeardynInputError(name, value, "must be a positive number")
        for name in _BOOLS:
            value = getattr(self, name)
            if value is not None and not isinstance(value, (bool, np.bool_)):
                raise GeardynInputError(name, value, "must be True or False")
        if self.value("transient_min") > self.value("transient_max"):
            raise GeardynInputError("transient_min", self.value("transient_min"),
                                    f"must be <= transient_max ({self.value('transient_max')})")

    # ------------------------------------------------------------------ values
    @property
    def adaptive(self) -> bool:
        """True for the adaptive DOPRI5."""
        return self.method in ADAPTIVE_METHODS

    def value(self, name: str, verb: str = "sweep"):
        """The value a field takes: as given, else the verb's default."""
        given = getattr(self, name)
        if given is not None:
            return given
        if verb == "simulate" and name in SIMULATE_DEFAULTS:
            return SIMULATE_DEFAULTS[name]
        return DEFAULTS.get(name)

    def given(self) -> dict:
        """The fields set to something other than their default (what the caller chose)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            default = DEFAULTS.get(f.name, f.default) if f.name in DEFAULTS else f.default
            if value is not None and value != default and not (f.name == "method"):
                out[f.name] = value
        return out

    def replace(self, **changes) -> "SolverOptions":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def lyapunov_for(self, form: str) -> bool:
        """Whether a Lyapunov exponent is computed for a run of this form."""
        if self.lyapunov is not None:
            return bool(self.lyapunov)
        return not self.adaptive and form == "reduced"

    @property
    def record_max(self) -> int:
        """Recorded periods of a motion without a period found while settling (sweeps)."""
        return 2 * self.max_period

    # ------------------------------------------------------------------ checks
    def check(self, verb: str, form: str = "reduced", stacklevel: int = 3) -> "SolverOptions":
        """Warn about every given field without effect for `verb`; refuse impossible requests.

        Parameters
        ----------
        verb : {"simulate", "sweep"}
            The verb that will use the options (bifurcation and parameter_map are sweeps).
        form : {"reduced", "full"}
            Coordinates of the run.

        Returns
        -------
        SolverOptions
            self, for chaining.

        Raises
        ------
        GeardynInputError
            ``lyapunov=True`` with DOPRI5 (no tangent is integrated), ``transient``
            together with the adaptive-settling fields, ``periods`` with ``record_min``.
        """
        given = self.given()
        if self.lyapunov and self.adaptive:
            raise GeardynInputError("lyapunov", True, "dopri5 integrates no tangent; use method 'rk4' or 'rk38' "
                                    "for a Lyapunov exponent")
        if self.lyapunov and form == "full" and verb == "simulate":
            raise GeardynInputError("lyapunov", True, "the full form keeps the rigid rotation (a neutral direction); "
                                    "use form 'reduced' for a Lyapunov exponent")
        if verb == "sweep":
            clash = [n for n in ("transient_min", "transient_max", "early_stop") if n in given]
            if "transient" in given and clash:
                raise GeardynInputError(clash[0], given[clash[0]], "a fixed transient (transient) leaves nothing "
                                        "to settle adaptively; give one or the other")
            if "periods" in given and "record_min" in given:
                raise GeardynInputError("record_min", given["record_min"], "a fixed record window (periods) is set")
        for name, value in given.items():
            reason = None
            if name in _FIXED_ONLY and self.adaptive:
                reason = f"does not apply to method {self.method!r} (only to {', '.join(FIXED_METHODS)})"
            elif name in _ADAPTIVE_ONLY and not self.adaptive:
                reason = f"does not apply to method {self.method!r} (only to {', '.join(ADAPTIVE_METHODS)})"
            elif name in _SWEEP_ONLY and verb == "simulate":
                reason = "does not apply to simulate (a single run has fixed windows: transient, periods)"
            elif name in _SIMULATE_ONLY and verb != "simulate":
                reason = "does not apply to sweeps (they keep sigma_n points only: samples)"
            if reason:
                warnings.warn(f"{name} = {value!r} {reason}; it is ignored", GeardynOptionWarning,
                              stacklevel=stacklevel)
        return self

    def as_attrs(self, form: str = "reduced") -> dict:
        """``solver_<field>`` attributes of a sweep's dataset: the values that apply, resolved."""
        names = ["method"]
        names += ["steps_per_period"] if self.steps_per_period else []
        names += ["rtol", "atol", "max_steps", "locate_events"] if self.adaptive else ["resolution", "min_steps"]
        names += ["transient"] if self.transient is not None else ["transient_min", "transient_max", "chunk"]
        names += ["periods"] if self.periods is not None else ["record_min"]
        names += ["max_period", "period_tolerance", "settle_tolerance", "lyapunov", "lyapunov_tolerance"]
        names += [] if self.transient is not None else ["early_stop"]
        names += ["samples"]
        out = {}
        for name in names:
            v = self.lyapunov_for(form) if name == "lyapunov" else self.value(name)
            if v is None:
                continue
            out[f"solver_{name}"] = int(v) if isinstance(v, (bool, np.bool_)) else v
        return out


@dataclass(frozen=True)
class SolverConfig(SolverOptions):
    """Deprecated alias of :class:`SolverOptions` (the sweeps' former settings object).

    Its fields hold the sweep defaults as values (``SolverConfig().transient_min == 16``)
    and its former default ``lyapunov=True`` is kept.

    Parameters
    ----------
    **fields
        The fields of :class:`SolverOptions`.

    Raises
    ------
    GeardynInputError
        For a value out of its range, as :class:`SolverOptions`.
    DeprecationWarning
        Issued (a warning) on construction.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", DeprecationWarning)
    ...     SolverConfig(samples=16).transient_max
    256
    """

    resolution: float | None = DEFAULTS["resolution"]
    min_steps: int | None = DEFAULTS["min_steps"]
    transient_min: int | None = DEFAULTS["transient_min"]
    transient_max: int | None = DEFAULTS["transient_max"]
    chunk: int | None = DEFAULTS["chunk"]
    record_min: int | None = DEFAULTS["record_min"]
    early_stop: bool | None = DEFAULTS["early_stop"]
    settle_tolerance: float | None = DEFAULTS["settle_tolerance"]
    lyapunov: bool | None = True
    samples: int | None = DEFAULTS["samples"]

    def __post_init__(self):
        warnings.warn("SolverConfig is deprecated; use geardyn.SolverOptions", DeprecationWarning, stacklevel=3)
        super().__post_init__()


def resolve_options(options=None, config=None, **flat) -> SolverOptions:
    """The options of a verb call: ``options``, or the deprecated ``config``, updated by
    the flat keywords given (those not None).

    Raises
    ------
    GeardynInputError
        If ``options`` is not a SolverOptions, or both ``options`` and ``config`` are given.
    """
    if options is not None and config is not None:
        raise GeardynInputError("config", "and options", "give options only (config is its deprecated name)")
    chosen = options if options is not None else config
    if chosen is None:
        chosen = SolverOptions()
    if not isinstance(chosen, SolverOptions):
        raise GeardynInputError("options" if config is None else "config", type(chosen).__name__,
                                "must be a geardyn.SolverOptions")
    changes = {k: v for k, v in flat.items() if v is not None}
    return chosen.replace(**changes) if changes else chosen


def progress_adapter(progress):
    """One progress signature for every verb: ``progress(points, rows)``, increments.

    A callable taking a single argument (the former bifurcation form) is called with the
    points only. None gives a no-op.
    """
    if progress is None:
        return lambda points, rows=0: None
    import inspect

    try:
        params = [p for p in inspect.signature(progress).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)]
        two = len(params) >= 2 or any(p.kind is p.VAR_POSITIONAL for p in params)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        two = True
    if two:
        return lambda points, rows=0: progress(points, rows)
    return lambda points, rows=0: progress(points)
