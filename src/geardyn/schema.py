"""The one description of geardyn's results: dimensions, state labels, status, motion.

Every producer (:func:`geardyn.simulate`, :func:`geardyn.bifurcation`,
:func:`geardyn.parameter_map`) builds its dataset from this module, and every consumer
(plots, report, CLI) reads results through it:

- dimension names (:data:`PAIR`, :data:`DIRECTION`, :data:`SAMPLE`, :data:`STATE`, ...)
  and the *direction rule*: a sweep result always has a ``direction`` dimension
  (length 1 or 2), a single run has none;
- state labels (:func:`state_labels`): positions, then ``d<q>/dtau`` velocities;
- ``sample``: the sigma_n points of the recorded window, oldest first, NaN-padded at the end;
- the status of every point (:class:`Status`), with a message per code;
- the motion of a mesh as typed data (:class:`Motion`, :class:`MotionKind`), with one
  :attr:`Motion.is_irregular`, and the ``n-p-q`` / ``nT-I`` labels rendered from it;
- every variable's dims, unit and meaning (:data:`VARIABLES`), from which the tables
  of docs/outputs.md are generated (:func:`markdown_table`; a test compares them).

Examples
--------
>>> from geardyn.schema import Motion, MotionKind, Status
>>> m = Motion(MotionKind.PERIODIC, period=2, impacts_drive=2, impacts_back=0)
>>> m.npq, m.nti, m.impact_state, m.is_irregular
('2-2-0', '2T-1', 1, False)
>>> Status.DIVERGED.message
'the state grew without bound (non-finite or above the divergence limit)'
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

# ----------------------------------------------------------------------------- dimensions
PAIR = "pair"
DIRECTION = "direction"
SAMPLE = "sample"
STATE = "state"
TAU = "tau"
CROSSING = "crossing"
INTERVAL = "interval"
# periodic orbits and branches (periodic_orbit, continuation, bifurcation_curve)
POINT = "point"
EVENT = "event"
MULTIPLIER = "multiplier"
SURFACE = "surface"
STATE_IN = "state_in"

#: the directions of a continuation sweep, and what each ``direction`` argument runs
DIRECTIONS = {"up": ("up",), "down": ("down",), "both": ("up", "down")}
#: the default of every sweep verb (bifurcation, parameter_map)
DEFAULT_DIRECTION = "up"
#: sigma_n points of an up and a down sweep farther apart than this are different attractors
COEXISTENCE_TOLERANCE = 1e-2


def check_direction(direction: str, field: str = "direction") -> tuple[str, ...]:
    """The sweep directions of a ``direction`` argument.

    Parameters
    ----------
    direction : str
        ``"up"``, ``"down"`` or ``"both"``.
    field : str
        Name of the field in the error message.

    Returns
    -------
    tuple of str
        ``("up",)``, ``("down",)`` or ``("up", "down")``.

    Raises
    ------
    GeardynInputError
        For any other value.

    Examples
    --------
    >>> check_direction("both")
    ('up', 'down')
    """
    from geardyn.errors import GeardynInputError

    if not isinstance(direction, str) or direction not in DIRECTIONS:
        raise GeardynInputError(field, direction, "must be 'up', 'down' or 'both'")
    return DIRECTIONS[direction]


def state_labels(coordinate_labels) -> list[str]:
    """Labels of the ``state`` dimension: positions, then ``d<q>/dtau`` velocities.

    Examples
    --------
    >>> state_labels(["x12"])
    ['x12', 'dx12/dtau']
    """
    labels = [str(c) for c in coordinate_labels]
    return labels + [f"d{c}/dtau" for c in labels]


# ----------------------------------------------------------------------------- status
class Status(enum.IntEnum):
    """Outcome of one point (one run, one sweep point, one map cell).

    The codes of ``OK`` to ``STEP_UNDERFLOW`` are those of the integrator
    (``geardyn.integrate.STATUS_*``). ``NOT_SETTLED`` is the analysis' verdict: the run
    completed, but its sigma_n points do not repeat within ``max_period`` although the
    largest Lyapunov exponent is negative (the transient has not died out, or the period
    is longer than the limit). ``NOT_CONVERGED`` is the periodic-orbit verbs' verdict
    (:func:`geardyn.periodic_orbit`, :func:`geardyn.continuation`,
    :func:`geardyn.bifurcation_curve`): Newton shooting or the continuation corrector did
    not reach its tolerance. Only :attr:`failed` statuses leave a point unclassified.

    Parameters
    ----------
    value : int
        The code (``Status(1) is Status.DIVERGED``); :meth:`from_name` reads a stored name.

    Raises
    ------
    ValueError
        For an unknown code (``from_name``: an unknown name).

    Examples
    --------
    >>> Status.from_name("max_steps") is Status.MAX_STEPS
    True
    >>> [s.name.lower() for s in Status if s.failed]
    ['diverged', 'max_steps', 'step_underflow', 'not_converged']
    """

    OK = 0
    DIVERGED = 1
    MAX_STEPS = 2
    STEP_UNDERFLOW = 3
    NOT_SETTLED = 4
    NOT_CONVERGED = 5

    @property
    def label(self) -> str:
        """The name stored in datasets (``"ok"``, ``"diverged"``, ...)."""
        return self.name.lower()

    @property
    def message(self) -> str:
        """One sentence saying what happened."""
        return STATUS_MESSAGES[self]

    @property
    def failed(self) -> bool:
        """True when the run did not complete (the point carries no classification)."""
        return self in (Status.DIVERGED, Status.MAX_STEPS, Status.STEP_UNDERFLOW, Status.NOT_CONVERGED)

    @classmethod
    def from_name(cls, name) -> "Status":
        """The status of a stored name (``"ok"``, ``"diverged"``, ...)."""
        text = name.decode() if isinstance(name, bytes) else str(name)
        try:
            return cls[text.strip().upper()]
        except KeyError:
            from geardyn.errors import GeardynInputError

            raise GeardynInputError("status", text, f"must be one of {', '.join(STATUS_NAMES)}") from None


STATUS_MESSAGES = {
    Status.OK: "the run completed and its motion was classified",
    Status.DIVERGED: "the state grew without bound (non-finite or above the divergence limit)",
    Status.MAX_STEPS: "the adaptive integrator used all its step attempts (max_steps) before the end",
    Status.STEP_UNDERFLOW: "the adaptive step size fell below its floor (stiff or singular dynamics)",
    Status.NOT_SETTLED: "the run completed, but no period was found although the motion is stable "
                        "(longer transient or larger max_period needed)",
    Status.NOT_CONVERGED: "Newton shooting (or the continuation corrector) did not reach its tolerance within "
                          "max_iterations: no periodic orbit was found there",
}
STATUS_NAMES = tuple(s.label for s in Status)
#: the statuses of a simulation's points (simulate, bifurcation, parameter_map, runup, attractors)
RUN_STATUS_NAMES = tuple(s.label for s in Status if s is not Status.NOT_CONVERGED)
#: the statuses of a periodic orbit's points (periodic_orbit, continuation, bifurcation_curve)
ORBIT_STATUS_NAMES = tuple(s.label for s in Status if s is not Status.NOT_SETTLED)
#: how rows of a parameter map that were never computed are labelled
PENDING = "pending"


def status_failed(names) -> np.ndarray:
    """Boolean array: which stored status names are failures (pending rows are not).

    Examples
    --------
    >>> status_failed(["ok", "diverged", "not_settled", "pending"]).tolist()
    [False, True, False, False]
    """
    arr = np.asarray(names, dtype=object)
    failed = {s.label for s in Status if s.failed}
    return np.vectorize(lambda s: _text(s) in failed, otypes=[bool])(arr) if arr.size else np.zeros(arr.shape, bool)


class RunFailed(RuntimeError):
    """Raised by a verb called with ``throw=True`` when a run did not complete.

    Parameters
    ----------
    status : Status
        The first failure found (kept as the attribute ``status``).
    where : str
        Which point failed (``"omega = 1.6"``, ``"direction up, omega = 2.0"``, ...).
    count : int
        How many points failed.

    Raises
    ------
    RunFailed
        Is itself raised (by :func:`raise_on_failure`); constructing one raises nothing.

    Examples
    --------
    >>> err = RunFailed(Status.DIVERGED, "omega = 2.0")
    >>> str(err).split(":")[0], err.status.label
    ('run diverged at omega = 2.0', 'diverged')
    """

    def __init__(self, status: Status, where: str = "", count: int = 1):
        self.status = status
        self.where = where
        self.count = count
        at = f" at {where}" if where else ""
        more = f" ({count} points failed)" if count > 1 else ""
        super().__init__(f"run {status.label}{at}: {status.message}{more}")


def failures(ds) -> tuple[int, str]:
    """(number of failed points, where the first failed) of a result, for throw=True."""
    status = np.asarray(ds["status"].values, dtype=object)
    failed = status_failed(status)
    if not failed.any():
        return 0, ""
    idx = np.unravel_index(int(np.flatnonzero(failed.ravel())[0]), failed.shape)
    dims = ds["status"].dims
    where = ", ".join(_where(ds, d, i) for d, i in zip(dims, idx))
    if not dims and "omega" in ds.attrs:          # a periodic orbit: its operating point
        where = f"omega = {float(ds.attrs['omega']):.6g}"
    return int(failed.sum()), where


def _where(ds, dim: str, i: int) -> str:
    if dim == DIRECTION:
        return f"{dim} {ds[dim].values[i]!s}"
    if dim == POINT:            # a branch or curve point: the value of its parameter(s)
        names = [n for n in str(ds.attrs.get("parameters", ds.attrs.get("parameter", ""))).split(",") if n in ds]
        if names:
            return ", ".join(f"{n} = {float(ds[n].values[i]):.6g}" for n in names)
    return f"{dim} = {float(ds[dim].values[i]):.6g}"


def raise_on_failure(ds) -> None:
    """Raise RunFailed for the first failed point of a result (throw=True)."""
    count, where = failures(ds)
    if count:
        status = np.asarray(ds["status"].values, dtype=object)
        first = status.ravel()[np.flatnonzero(status_failed(status).ravel())[0]]
        raise RunFailed(Status.from_name(first), where, count)


# ----------------------------------------------------------------------------- motion
class MotionKind(str, enum.Enum):
    """What kind of motion a mesh settles on.

    ``PERIODIC`` (a period n <= max_period was found), ``LONG_PERIOD`` (no period, the
    largest Lyapunov exponent negative: stable, but the period or the transient is too
    long), ``QUASI_PERIODIC`` (no period, exponent zero within the tolerance), ``CHAOTIC``
    (no period, exponent positive), ``APERIODIC`` (no period, no exponent computed) and
    ``DIVERGED`` (the run failed; see the point's status).

    Parameters
    ----------
    value : str
        The stored word (``"periodic"``, ``"chaotic"``, ...).

    Raises
    ------
    ValueError
        For any other word.

    Examples
    --------
    >>> MotionKind("chaotic") is MotionKind.CHAOTIC
    True
    >>> Motion(MotionKind.QUASI_PERIODIC).npq
    'QP'
    """

    PERIODIC = "periodic"              # a period n <= max_period was found
    LONG_PERIOD = "long-period"        # no period, lambda < 0: stable, period or transient too long
    QUASI_PERIODIC = "quasi-periodic"  # no period, lambda = 0 within the tolerance
    CHAOTIC = "chaotic"                # no period, lambda > 0
    APERIODIC = "aperiodic"            # no period, no exponent computed
    DIVERGED = "diverged"              # the run failed (see the point's status)


#: the word stored in ``motion`` / ``motion_nti`` for a motion without a period
KIND_WORDS = {MotionKind.LONG_PERIOD: "long-period", MotionKind.QUASI_PERIODIC: "QP",
              MotionKind.CHAOTIC: "chaos", MotionKind.APERIODIC: "aperiodic", MotionKind.DIVERGED: "diverged"}
#: periodic motions with more forcing periods than this count as irregular, as the paper
#: greys long-periodic motions with the chaotic ones (Fig. 5) and calls bands of them
#: "chaotic / long-period" (conclusions)
LONG_PERIOD = 8


@dataclass(frozen=True)
class Motion:
    """The motion of one mesh: kind, period n, impacts p and q per response period.

    For a motion without a period, ``impacts_drive`` and ``impacts_back`` are the totals
    over the recorded window.

    Parameters
    ----------
    kind : MotionKind
        What kind of motion.
    period : int
        Response period n in forcing periods (0 without one).
    impacts_drive, impacts_back : int
        Drive-flank (p) and back-flank (q) impacts per response period.
    status : Status
        Of a failed run (kind ``DIVERGED``): why it failed.

    Raises
    ------
    GeardynInputError
        From :meth:`from_label`, for a label that is neither ``n-p-q`` nor a motion word.

    Examples
    --------
    >>> Motion(MotionKind.CHAOTIC, 0, 14, 0).npq
    'chaos'
    >>> Motion(MotionKind.PERIODIC, 16, 12, 0).is_irregular
    True
    >>> Motion.from_label("1-1-1") == Motion(MotionKind.PERIODIC, 1, 1, 1)
    True
    """

    kind: MotionKind
    period: int = 0
    impacts_drive: int = 0
    impacts_back: int = 0
    status: Status = Status.OK       # of a failed run (kind DIVERGED): why it failed

    @classmethod
    def failed(cls, status: Status) -> "Motion":
        """The motion of a run that did not complete: kind DIVERGED, labelled by its status."""
        return cls(MotionKind.DIVERGED, status=Status(status))

    @property
    def impact_state(self) -> int:
        """I = 0 no impact, 1 one flank, 2 both flanks; -1 for a failed run."""
        if self.kind is MotionKind.DIVERGED:
            return -1
        return int(self.impacts_drive > 0) + int(self.impacts_back > 0)

    @property
    def is_periodic(self) -> bool:
        return self.kind is MotionKind.PERIODIC

    @property
    def is_irregular(self) -> bool:
        """Chaotic, quasi-periodic, long-period or aperiodic, or periodic with n > LONG_PERIOD."""
        return is_irregular(self.kind, self.period)

    @property
    def npq(self) -> str:
        """The paper's ``n-p-q`` label (or the kind's word without a period)."""
        if self.is_periodic:
            return f"{self.period}-{self.impacts_drive}-{self.impacts_back}"
        return self._word()

    @property
    def nti(self) -> str:
        """The paper's ``nT-I`` label (or the kind's word without a period)."""
        if self.is_periodic:
            return f"{self.period}T-{self.impact_state}"
        return self._word()

    def _word(self) -> str:
        if self.kind is MotionKind.DIVERGED and self.status.failed:
            return self.status.label
        return KIND_WORDS[self.kind]

    @classmethod
    def from_label(cls, label) -> "Motion":
        """Read a stored ``n-p-q`` label or kind word (for files written without ``motion_kind``)."""
        text = _text(label)
        for kind, word in KIND_WORDS.items():
            if text == word:
                return cls(kind) if kind is not MotionKind.DIVERGED else cls.failed(Status.DIVERGED)
        if text in STATUS_NAMES and Status.from_name(text).failed:
            return cls.failed(Status.from_name(text))
        parts = text.split("-")
        if len(parts) == 3 and all(p.isdigit() for p in parts):
            n, p, q = (int(x) for x in parts)
            return cls(MotionKind.PERIODIC, n, p, q)
        from geardyn.errors import GeardynInputError

        raise GeardynInputError("motion", text, "is not an n-p-q label or a motion word")


_APERIODIC_WORDS = (MotionKind.LONG_PERIOD.value, MotionKind.QUASI_PERIODIC.value, MotionKind.CHAOTIC.value,
                    MotionKind.APERIODIC.value)


def is_irregular(kind, period) -> np.ndarray | bool:
    """The one definition of irregular motion, on scalars or arrays of (kind, period).

    Examples
    --------
    >>> is_irregular(["periodic", "chaotic", "periodic", "diverged"], [1, 0, 16, 0]).tolist()
    [False, True, True, False]
    """
    if isinstance(kind, (str, bytes, enum.Enum)) and np.ndim(period) == 0:     # one motion: no arrays
        word, n = _text(kind), float(period)
        return word in _APERIODIC_WORDS or (word == MotionKind.PERIODIC.value and n == n and n > LONG_PERIOD)
    k = np.asarray(kind, dtype=object)
    n = np.asarray(period)
    words = np.vectorize(_text, otypes=[object])(k) if k.size else k
    aperiodic = np.isin(words, list(_APERIODIC_WORDS))
    long = (words == MotionKind.PERIODIC.value) & (np.nan_to_num(n.astype(float), nan=0) > LONG_PERIOD)
    out = aperiodic | long
    return bool(out) if out.ndim == 0 else out


def kinds_of(ds) -> np.ndarray:
    """``motion_kind`` of a result, or, for older files without it, read from ``motion``."""
    if "motion_kind" in ds:
        return np.vectorize(_text, otypes=[object])(ds["motion_kind"].values)
    labels = np.asarray(ds["motion"].values, dtype=object)
    return np.vectorize(lambda s: Motion.from_label(s).kind.value if _text(s) else "", otypes=[object])(labels)


def irregular(ds) -> np.ndarray:
    """Boolean array over the dims of ``motion``: which motions of a result are irregular."""
    return is_irregular(kinds_of(ds), ds["period"].values)


def _text(value) -> str:
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, enum.Enum):
        value = value.value
    return "" if value is None else str(value).strip()


# ----------------------------------------------------------------------------- variables
@dataclass(frozen=True)
class Variable:
    """One variable of the results: dims (``...`` = the product's lead dims), scale, meaning.

    ``scale`` is what a value of 1 means (``b_c``, ``Km_j b_c``, ``1/omega_n``, forcing
    periods); it is stored as the ``scale`` attribute, and ``units`` is ``"1"`` for every
    dimensionless number (``"1/tau"`` for rates, none for labels and flags).
    ``products`` names the verbs whose datasets hold it: ``s`` simulate, ``b``
    bifurcation, ``m`` parameter_map. ``group`` names a set of variables that a dataset
    holds only in one variant: ``"verified"``, the verified sweep labels
    (``bifurcation(..., verify=True)``, ``geardyn.analysis.orbits.verify_sweep``), present
    exactly when the dataset's attribute ``labels`` is ``"verified"``.
    """

    name: str
    dims: tuple[str, ...]
    scale: str
    long_name: str
    products: str = "sbm"
    group: str = ""
    #: units of a variable that is not a dimensionless number (rpm, Hz, 1/rev)
    unit: str = ""
    #: the census and run-up products: present only in some results (checked when present)
    optional: bool = False

    @property
    def units(self) -> str:
        if self.unit:
            return self.unit
        if self.scale in ("", "flag"):
            return ""
        return "1/tau" if self.scale == "1/tau" else "1"


LEAD = "..."
_V = Variable
VARIABLES: dict[str, Variable] = {v.name: v for v in [
    # per point (every verb)
    _V("status", (LEAD,), "", "ok, or why the point failed: " + ", ".join(RUN_STATUS_NAMES)),
    _V("motion", (LEAD, PAIR), "", "motion n-p-q (or chaos, QP, long-period, aperiodic, diverged)"),
    _V("motion_nti", (LEAD, PAIR), "", "motion nT-I (or the same words)"),
    _V("motion_kind", (LEAD, PAIR), "", "periodic, long-period, quasi-periodic, chaotic, aperiodic or diverged"),
    _V("period", (LEAD, PAIR), "forcing periods", "response period n (0: none within max_period)"),
    _V("impacts_drive", (LEAD, PAIR), "1", "drive-flank impacts p per response period (window total without a period)"),
    _V("impacts_back", (LEAD, PAIR), "1", "back-flank impacts q per response period (window total without a period)"),
    _V("impact_state", (LEAD, PAIR), "1", "impact state I (0 none, 1 one flank, 2 both; -1 failed)"),
    _V("kv_max", (LEAD, PAIR), "Km_j b_c", "K_vmax: largest drive-flank load mesh_sign * K_v over the recorded periods"),
    _V("kv_min", (LEAD, PAIR), "Km_j b_c", "smallest drive-flank load mesh_sign * K_v over the recorded periods"),
    _V("lyapunov", (LEAD,), "1/tau", "largest Lyapunov exponent (NaN when not computed)"),
    _V("poincare_x", (LEAD, PAIR, SAMPLE), "b_c", "sigma_n points: x"),
    _V("poincare_v", (LEAD, PAIR, SAMPLE), "b_c/tau", "sigma_n points: dx/dtau"),
    _V("transient_periods", (LEAD,), "forcing periods", "transient forcing periods run"),
    _V("record_periods", (LEAD,), "forcing periods", "recorded forcing periods"),
    _V("steps_per_period", (LEAD,), "1", "fixed-step methods: steps per forcing period (0: adaptive)"),
    _V("final_state", (LEAD, STATE), "b_c, b_c/tau", "state at the end of the point: positions, then velocities"),
    _V("backlash", (PAIR,), "b_c", "dimensionless backlash b_nj (with the swept dims when a sweep changes it)"),
    _V("mesh_sign", (PAIR,), "1", "sign of the static mesh load: the drive flank is x = mesh_sign * b"),
    # a single run
    _V("x", (PAIR, TAU), "b_c", "relative mesh displacement x_1j (transmission error included)", "s"),
    _V("v", (PAIR, TAU), "b_c/tau", "dx_1j/dtau", "s"),
    _V("kv", (PAIR, TAU), "Km_j b_c", "dynamic load coefficient K_v", "s"),
    _V("crossing_tau", (PAIR, CROSSING), "1/omega_n", "time of each crossing of x = +-b (NaN-padded)", "s"),
    _V("crossing_v", (PAIR, CROSSING), "b_c/tau", "dx/dtau at the crossing", "s"),
    _V("crossing_surface", (PAIR, CROSSING), "1", "+1: x = +b, -1: x = -b", "s"),
    _V("crossing_direction", (PAIR, CROSSING), "1", "+1 upward, -1 downward", "s"),
    _V("crossing_flank", (PAIR, CROSSING), "1", "+1 drive flank (sigma_p), -1 back flank (sigma_q)", "s"),
    # sweeps: coexistence, as intervals and as a mask (empty / all False with one direction)
    _V("coexist", (LEAD, PAIR), "", "up and down sweeps end on different periodic attractors (hysteresis); "
       "dims without direction", "bm"),
    _V("coexistence_start", (INTERVAL,), "1", "first value of the swept parameter where up and down differ", "bm"),
    _V("coexistence_end", (INTERVAL,), "1", "last value of the swept parameter where up and down differ", "bm"),
    _V("coexistence_pair", (INTERVAL,), "", "the mesh of the interval", "bm"),
    _V("coexistence_up", (INTERVAL,), "", "motion n-p-q of the up sweep at the interval's start", "bm"),
    _V("coexistence_down", (INTERVAL,), "", "motion n-p-q of the down sweep at the interval's start", "bm"),
    _V("coexistence_row", (INTERVAL,), "1", "value of the row parameter y of the interval (maps only)", "m"),
    # maps
    _V("row_done", (DIRECTION, "<y>"), "", "row completely written (written after the row's data)", "m"),
    # verified sweep labels (attribute labels = "verified": bifurcation(..., verify=True), verify_sweep)
    _V("motion_settled", (LEAD, PAIR), "", "verified labels only: motion n-p-q of the settled simulation, before "
       "verification", "bm", "verified"),
    _V("verified", (LEAD,), "flag", "verified labels only: the motion variables come from a converged, stable "
       "periodic orbit (Newton)", "bm", "verified"),
    _V("verified_period", (LEAD,), "forcing periods", "verified labels only: least period of the verified orbit "
       "(0: not verified)", "bm", "verified"),
    _V("multiplier_max", (LEAD,), "1", "verified labels only: largest Floquet multiplier modulus of the verified "
       "orbit (NaN: not verified)", "bm", "verified"),
]}
#: the attribute ``labels`` of a dataset whose motion variables were verified (group "verified")
VERIFIED_LABELS = "verified"
#: the variables a verified sweep adds (bifurcation(..., verify=True), verify_sweep)
VERIFIED_VARIABLES = tuple(n for n, v in VARIABLES.items() if v.group == "verified")
#: variables of a single run whose dims carry no lead dims (a run has none)
POINT_VARIABLES = tuple(n for n, v in VARIABLES.items() if v.dims[:1] == (LEAD,) and not v.group)


#: the periodic-orbit products: ``o`` periodic_orbit (no lead dims), ``c`` continuation
#: and ``k`` bifurcation_curve (lead dim ``point``). ``<parameter>`` is the variable named
#: after the continued parameter (``<p1>``, ``<p2>``: the curve's two parameters).
ORBIT_VARIABLES: dict[str, Variable] = {v.name: v for v in [
    _V("status", (LEAD,), "", "ok, or why the point failed: " + ", ".join(ORBIT_STATUS_NAMES), "ock"),
    _V("<parameter>", (POINT,), "1", "value of the continued parameter", "c"),
    _V("<p1>", (POINT,), "1", "first parameter (the branch's) at the located event; NaN where not found", "k"),
    _V("<p2>", (POINT,), "1", "second parameter", "k"),
    _V("arclength", (POINT,), "1", "pseudo-arclength along the branch (state and parameter) or the curve (the plane)", "ck"),
    _V("found", (POINT,), "flag", "the event was located at this point of the curve", "k"),
    _V("orbit_state", (LEAD, STATE), "b_c, b_c/tau", "state of the orbit on sigma_n (tau = 0): positions, then "
       "velocities (reduced form)", "ock"),
    _V("multipliers", (LEAD, MULTIPLIER), "1", "Floquet multipliers (complex), largest modulus first", "ock"),
    _V("multiplier_modulus", (MULTIPLIER,), "1", "modulus of the multipliers", "o"),
    _V("monodromy", (STATE, STATE_IN), "1", "monodromy matrix d state(n T) / d state(0) of the n-fold map", "o"),
    _V("stable", (LEAD,), "flag", "every multiplier inside the unit circle", "oc"),
    _V("n_unstable", (LEAD,), "1", "multipliers outside the unit circle", "c"),
    _V("converged", (), "flag", "Newton converged to the tolerance", "o"),
    _V("residual", (LEAD,), "b_c, b_c/tau", "largest abs(Phi(y) - y) at the returned state", "oc"),
    _V("newton_iterations", (), "1", "Newton iterations taken", "o"),
    _V("period", (), "forcing periods", "least period of the orbit", "o"),
    _V("shooting_period", (), "forcing periods", "n of the n-fold stroboscopic map solved", "o"),
    _V("motion", (LEAD, PAIR), "", "motion n-p-q of the orbit", "oc"),
    _V("motion_nti", (LEAD, PAIR), "", "motion nT-I of the orbit", "oc"),
    _V("impacts_drive", (LEAD, PAIR), "1", "drive-flank impacts per least period", "o"),
    _V("impacts_back", (LEAD, PAIR), "1", "back-flank impacts per least period", "o"),
    _V("x_min", (LEAD, PAIR), "b_c", "smallest mesh deformation over the orbit", "oc"),
    _V("x_max", (LEAD, PAIR), "b_c", "largest mesh deformation over the orbit", "oc"),
    _V("kv_max", (LEAD, PAIR), "Km_j b_c", "K_vmax: largest drive-flank load over the orbit", "oc"),
    _V("backlash", (LEAD, PAIR), "b_c", "dimensionless backlash b_nj", "c"),
    _V("x", (PAIR, TAU), "b_c", "mesh deformation x_j over the n periods", "o"),
    _V("v", (PAIR, TAU), "b_c/tau", "dx_j/dtau over the n periods", "o"),
    _V("kv", (PAIR, TAU), "Km_j b_c", "dynamic load coefficient K_v over the n periods", "o"),
    _V("clearance_distance", (LEAD, SURFACE), "b_c", "signed distance of the nearest turning point to each clearance "
       "surface (negative: the orbit crosses it)", "oc"),
    _V("clearance_tau", (SURFACE,), "1/omega_n", "time of that turning point", "o"),
    _V("surface_element", (SURFACE,), "", "mesh or bearing coordinate of the surface", "o"),
    _V("surface_kind", (SURFACE,), "", "mesh or bearing", "o"),
    _V("surface_gap", (SURFACE,), "b_c", "clearance of the surface", "o"),
    _V("event_kind", (EVENT,), "", "SN, PD, NS or grazing", "c"),
    _V("event_value", (EVENT,), "1", "value of the parameter at the located event", "c"),
    _V("event_surface", (EVENT,), "", "clearance surface of a grazing (empty otherwise)", "c"),
    _V("event_multipliers", (EVENT, MULTIPLIER), "1", "Floquet multipliers at the event", "c"),
    _V("event_state", (EVENT, STATE), "b_c, b_c/tau", "orbit state on sigma_n at the event", "c"),
    _V("event_arclength", (EVENT,), "1", "pseudo-arclength of the event on the branch", "c"),
    _V("sigma_split", (LEAD,), "b_c, b_c/tau", "largest abs(Phi_{n/2}(y) - y): distance of sigma_n points half the period "
       "apart (a branch switched at a period doubling)", ""),
    _V("curve_event_kind", (), "", "kind of the continued event", "k"),
    _V("curve_event_surface", (), "", "surface of a continued grazing (empty otherwise)", "k"),
]}
ORBIT_PRODUCTS = {"periodic_orbit": "o", "continuation": "c", "bifurcation_curve": "k"}

#: the run-up and census products: ``r`` runup (dims segment, time, window, frequency),
#: ``a`` attractors and ``g`` basins (dims attractor, start; basins adds the grid), ``f``
#: basin_fractions (dims ``<parameter>`` (the attribute ``parameter``), branch, start).
#: Variables marked optional are present only in some results (the run-up's spectra when
#: the ramp is long enough, the fractions' sweep with ``sweep=True``).
_CENSUS_LIST = [
    # runup: per segment of the ramp
    _V("status", ("segment",), "", "ok, or diverged where the ramp blew up (fixed steps know no other failure); "
       "pending for the segments after it", "r"),
    _V("omega", ("segment",), "1", "mesh frequency of the segment (ramp midpoint)", "r"),
    _V("rpm", ("segment",), "", "input gear speed", "r", unit="rpm"),
    _V("tau_start", ("segment",), "1/omega_n", "segment start time tau", "r"),
    _V("x_max", ("segment", PAIR), "b_c", "largest mesh deformation x (envelope)", "r"),
    _V("x_min", ("segment", PAIR), "b_c", "smallest mesh deformation x (envelope)", "r"),
    _V("kv_max", ("segment", PAIR), "Km_j b_c", "largest K_v in the segment", "r"),
    _V("kv_min", ("segment", PAIR), "Km_j b_c", "smallest K_v in the segment", "r"),
    _V("impacts_drive", ("segment", PAIR), "1", "drive-flank impacts in the segment", "r"),
    _V("impacts_back", ("segment", PAIR), "1", "back-flank impacts in the segment", "r"),
    _V("impacts_drive_per_rev", ("segment", PAIR), "", "drive-flank impacts per revolution of the input gear", "r",
       unit="1/rev"),
    _V("impacts_back_per_rev", ("segment", PAIR), "", "back-flank impacts per revolution of the input gear", "r",
       unit="1/rev"),
    _V("series_tau", ("time",), "1/omega_n", "time tau of the series samples", "r"),
    _V("series_x", ("time", PAIR), "b_c", "mesh deformation x", "r"),
    _V("series_kv", ("time", PAIR), "Km_j b_c", "dynamic load coefficient K_v", "r"),
    _V("window_tau", ("window",), "1/omega_n", "window centre time tau", "r", optional=True),
    _V("window_omega", ("window",), "1", "mesh frequency at the centre", "r", optional=True),
    _V("window_rpm", ("window",), "", "input speed at the centre", "r", unit="rpm", optional=True),
    _V("frequency", ("frequency",), "omega_n", "angular frequency / omega_n", "r", optional=True),
    _V("frequency_hz", ("frequency",), "", "frequency in hertz", "r", unit="Hz", optional=True),
    _V("spectrum_x", (PAIR, "window", "frequency"), "b_c", "amplitude spectrum of the mesh deformation x", "r",
       optional=True),
    _V("spectrum_kv", (PAIR, "window", "frequency"), "Km_j b_c", "amplitude spectrum of K_v", "r", optional=True),
    # attractors / basins: per attractor
    _V("motion", ("attractor", PAIR), "", "motion n-p-q of the attractor", "ag"),
    _V("motion_nti", ("attractor", PAIR), "", "motion nT-I of the attractor", "ag"),
    _V("motion_kind", ("attractor", PAIR), "", "kind of motion (schema.MotionKind)", "ag"),
    _V("period", ("attractor", PAIR), "forcing periods", "response period n (0: none within the limit)", "ag"),
    _V("impact_state", ("attractor", PAIR), "1", "impact state I (0 none, 1 one flank, 2 both)", "ag"),
    _V("impacts_drive", ("attractor", PAIR), "1", "drive-flank impacts p per response period", "ag"),
    _V("impacts_back", ("attractor", PAIR), "1", "back-flank impacts q per response period", "ag"),
    _V("irregular", ("attractor",), "flag", "no period within the limit (chaos, QP, long-period)", "ag"),
    _V("kv_max", ("attractor", PAIR), "Km_j b_c", "K_vmax: largest drive-flank load on the attractor", "ag"),
    _V("lyapunov", ("attractor",), "1/tau", "largest Lyapunov exponent", "ag"),
    _V("poincare_x", ("attractor", PAIR, SAMPLE), "b_c", "sigma_n points on the attractor: x", "ag"),
    _V("poincare_v", ("attractor", PAIR, SAMPLE), "b_c/tau", "sigma_n points on the attractor: dx/dtau", "ag"),
    _V("orbit_tau", ("attractor", "orbit_time"), "1/omega_n",
       "time along the representative orbit (from its sigma_n point)", "ag"),
    _V("orbit_x", ("attractor", PAIR, "orbit_time"), "b_c", "representative orbit: x", "ag"),
    _V("orbit_v", ("attractor", PAIR, "orbit_time"), "b_c/tau", "representative orbit: dx/dtau", "ag"),
    _V("count", ("attractor",), "1", "start states reaching the attractor", "ag"),
    _V("fraction", ("attractor",), "1", "basin fraction (share of the sampled start states)", "ag"),
    _V("fraction_low", ("attractor",), "1", "basin fraction, lower end of the 95% Wilson interval", "ag"),
    _V("fraction_high", ("attractor",), "1", "basin fraction, upper end of the 95% Wilson interval", "ag"),
    _V("representative", ("attractor",), "", "index of the first start state reaching the attractor", "ag"),
    _V("representative_start", ("attractor", STATE), "b_c, b_c/tau", "start state of the representative member", "ag"),
    _V("representative_state", ("attractor", STATE), "b_c, b_c/tau", "state on the attractor (at a sigma_n point)",
       "ag"),
    _V("failed_count", (), "1", "start states that failed (diverged)", "ag"),
    _V("failed_fraction", (), "1", "share of start states that failed (attributes low, high: its Wilson interval)",
       "ag"),
    # attractors / basins: per start state
    _V("start_state", ("start", STATE), "b_c, b_c/tau", "start state", "ag"),
    _V("basin", ("start",), "", "attractor reached from the start state (-1: failed)", "ag"),
    _V("start_status", ("start",), "", "ok, or why the member failed: " + ", ".join(RUN_STATUS_NAMES), "ag"),
    _V("transient_periods", ("start",), "forcing periods", "transient forcing periods run before the motion repeated",
       "ag"),
    _V("box_low", (STATE,), "b_c, b_c/tau", "lower bound of the sampled box", "a"),
    _V("box_high", (STATE,), "b_c, b_c/tau", "upper bound of the sampled box", "a"),
    _V("grid_x", ("grid_x",), "b_c, b_c/tau", "grid values of the x coordinate (long_name: its state label)", "g"),
    _V("grid_y", ("grid_y",), "b_c, b_c/tau", "grid values of the y coordinate (long_name: its state label)", "g"),
    _V("basin_image", ("grid_y", "grid_x"), "", "attractor reached from the grid point (-1: failed)", "g"),
    _V("reference_state", (STATE,), "b_c, b_c/tau", "state of the coordinates not on the grid", "g"),
    # basin_fractions: per value of the parameter and branch of attractors
    _V("<parameter>", ("<parameter>",), "1", "value of the swept parameter", "f"),
    _V("fraction", ("<parameter>", "branch"), "1", "basin fraction", "f"),
    _V("fraction_low", ("<parameter>", "branch"), "1", "lower end of the 95% Wilson interval", "f"),
    _V("fraction_high", ("<parameter>", "branch"), "1", "upper end of the 95% Wilson interval", "f"),
    _V("count", ("<parameter>", "branch"), "1", "start states reaching the branch's attractor", "f"),
    _V("present", ("<parameter>", "branch"), "flag", "the census found the branch at this value", "f"),
    _V("motion", ("<parameter>", "branch", PAIR), "", "motion n-p-q ('' where absent)", "f"),
    _V("impact_state", ("<parameter>", "branch", PAIR), "1", "impact state I (-1 where absent)", "f"),
    _V("irregular", ("<parameter>", "branch"), "flag", "no period within the limit", "f"),
    _V("kv_max", ("<parameter>", "branch", PAIR), "Km_j b_c", "K_vmax of the attractor", "f"),
    _V("poincare_x", ("<parameter>", "branch", PAIR, SAMPLE), "b_c", "sigma_n points: x", "f"),
    _V("poincare_v", ("<parameter>", "branch", PAIR, SAMPLE), "b_c/tau", "sigma_n points: dx/dtau", "f"),
    _V("failed_fraction", ("<parameter>",), "1", "share of start states that failed (diverged)", "f"),
    _V("basin", ("<parameter>", "start"), "", "branch reached from the start state (-1: failed)", "f"),
    _V("coexistence_start", (INTERVAL,), "1", "sweep=True: first value where the up and down sweeps differ", "f",
       optional=True),
    _V("coexistence_end", (INTERVAL,), "1", "sweep=True: last value where the up and down sweeps differ", "f",
       optional=True),
    _V("coexistence_pair", (INTERVAL,), "", "sweep=True: the mesh of the interval", "f", optional=True),
    _V("coexistence_up", (INTERVAL,), "", "sweep=True: motion n-p-q of the up sweep at the interval's start", "f",
       optional=True),
    _V("coexistence_down", (INTERVAL,), "", "sweep=True: motion n-p-q of the down sweep at the interval's start", "f",
       optional=True),
    _V("sweep_motion", (DIRECTION, "<parameter>", PAIR), "", "sweep=True: motion of the up / down continuation sweep",
       "f", optional=True),
    _V("sweep_poincare_x", (DIRECTION, "<parameter>", PAIR), "b_c", "sweep=True: last sigma_n x of the sweep", "f",
       optional=True),
]
CENSUS_PRODUCTS = {"runup": "r", "attractors": "a", "basins": "g", "basin_fractions": "f"}
#: per product, its variables (one name may mean different dims in different products)
CENSUS_VARIABLES: dict[str, dict[str, Variable]] = {
    product: {v.name: v for v in _CENSUS_LIST if letter in v.products} for product, letter in CENSUS_PRODUCTS.items()}


def _table(product: str) -> dict[str, Variable]:
    if product in CENSUS_PRODUCTS:
        return CENSUS_VARIABLES[product]
    return ORBIT_VARIABLES if product in ORBIT_PRODUCTS else VARIABLES


def attrs(name: str, *, product: str = "simulate", **extra) -> dict:
    """``long_name`` and ``units`` of a variable of the schema (empty units dropped).

    Parameters
    ----------
    name : str
        Variable name (a key of :data:`VARIABLES`, or of :data:`ORBIT_VARIABLES` for the
        periodic-orbit products).
    product : str
        ``"simulate"``, ``"bifurcation"``, ``"parameter_map"`` (one table), or
        ``"periodic_orbit"``, ``"continuation"``, ``"bifurcation_curve"`` (the other).
    **extra
        Further attributes, added last.

    Returns
    -------
    dict
        ``long_name``, ``units`` (when the variable has one) and ``scale``.

    Raises
    ------
    KeyError
        For a name that is not in the product's table.

    Examples
    --------
    >>> attrs("lyapunov")["units"]
    '1/tau'
    >>> attrs("orbit_state", product="periodic_orbit")["scale"]
    'b_c, b_c/tau'
    """
    var = _table(product)[name]
    out = {"long_name": var.long_name}
    if var.units:
        out["units"] = var.units
    if var.scale not in ("", "flag", "1", var.units):
        out["scale"] = var.scale
    out.update(extra)
    return out


def lead_dims(product: str, ds=None) -> tuple[str, ...]:
    """The lead dims of a product: () for simulate, (direction, p) for bifurcation,
    (direction, y, x) for parameter_map (names from the dataset's attributes)."""
    if product in ("simulate", "periodic_orbit"):
        return ()
    if product in ("continuation", "bifurcation_curve"):
        return (POINT,)
    if product in CENSUS_PRODUCTS:
        return ()
    if product == "bifurcation":
        return (DIRECTION, ds.attrs["parameter"]) if ds is not None else (DIRECTION, "<parameter>")
    if product == "parameter_map":
        if ds is None:
            return (DIRECTION, "<y>", "<x>")
        return (DIRECTION, ds.attrs["y_parameter"], ds.attrs["x_parameter"])
    raise ValueError(product)


_PRODUCT_LETTER = {"simulate": "s", "bifurcation": "b", "parameter_map": "m", **ORBIT_PRODUCTS, **CENSUS_PRODUCTS}


def expected_dims(name: str, product: str, ds=None) -> tuple[str, ...]:
    """Dims that variable `name` has in a `product` dataset (:func:`lead_dims` substituted)."""
    lead = lead_dims(product, ds)
    if name == "coexist":
        lead = tuple(d for d in lead if d != DIRECTION)
    out = []
    for d in _table(product)[name].dims:
        if d == LEAD:
            out.extend(lead)
        elif d == "<y>":
            out.append(ds.attrs["y_parameter"] if ds is not None else d)
        elif d == "<parameter>":
            out.append(ds.attrs["parameter"] if ds is not None else d)
        else:
            out.append(d)
    return tuple(out)


def check_dataset(ds, product: str) -> list[str]:
    """Differences between a dataset and the schema ([] means it conforms).

    Every schema variable of the product must be present with the schema's dims (the
    swept dims may be added to ``backlash`` and ``mesh_sign``) and units; every data
    variable must be in the schema. The variables of a group (:attr:`Variable.group`,
    the verified sweep labels) are required when the dataset is of that variant
    (attribute ``labels = "verified"``) and are not in the schema otherwise.

    Parameters
    ----------
    ds : xarray.Dataset
        A result.
    product : str
        The verb that made it: ``"simulate"``, ``"bifurcation"``, ``"parameter_map"``,
        ``"periodic_orbit"``, ``"continuation"`` or ``"bifurcation_curve"``.

    Returns
    -------
    list of str
        One line per difference (``"<name>: missing"``, ``"<name>: dims ..."``, ...).

    Raises
    ------
    KeyError
        For an unknown product.

    Examples
    --------
    >>> import xarray as xr
    >>> check_dataset(xr.Dataset(), "simulate")[:1]
    ['status: missing']
    """
    letter = _PRODUCT_LETTER[product]
    table = _table(product)
    if product in CENSUS_PRODUCTS:
        return _check_census(ds, product, letter)
    problems = []
    names = {}
    groups = {VERIFIED_LABELS} if ds.attrs.get("labels") == VERIFIED_LABELS else set()
    for name, var in table.items():
        if letter not in var.products or (var.group and var.group not in groups):
            continue
        names[name] = _variable_name(name, ds)
    for name, var in table.items():
        if name not in names:
            continue
        stored = names[name]
        if stored is None or stored not in ds.variables:
            problems.append(f"{name}: missing")
            continue
        dims = tuple(ds[stored].dims)
        want = expected_dims(name, product, ds)
        if name in ("backlash", "mesh_sign") and product not in ORBIT_PRODUCTS:
            ok = dims[-1:] == (PAIR,) and set(dims) <= set(lead_dims(product, ds)) | {PAIR}
        else:
            ok = dims == want
        if not ok:
            problems.append(f"{name}: dims {dims}, schema {want}")
        if var.units and ds[stored].attrs.get("units") != var.units:
            problems.append(f"{name}: units {ds[stored].attrs.get('units')!r}, schema {var.units!r}")
    if product in ORBIT_PRODUCTS:
        allowed = set(names.values()) | {n for n, v in table.items() if not v.products}
        for name in ds.data_vars:
            if name not in allowed:
                problems.append(f"{name}: not in the schema of {product}")
        if DIRECTION in ds.dims:
            problems.append("direction: an orbit or branch has no direction dimension")
        if STATE in ds.coords and list(ds[STATE].values[:1]) and not str(ds[STATE].values[-1]).endswith("/dtau"):
            problems.append("state: labels must end with the d<q>/dtau velocities")
        return problems
    for name in ds.data_vars:
        if name not in names:
            problems.append(f"{name}: not in the schema of {product}"
                            + (f" (only with labels = {VARIABLES[name].group!r})"
                               if name in VARIABLES and VARIABLES[name].group and letter in VARIABLES[name].products
                               else ""))
    if product != "simulate":
        if DIRECTION not in ds.dims:
            problems.append("direction: a sweep result must have a direction dimension")
    elif DIRECTION in ds.dims:
        problems.append("direction: a single run has no direction dimension")
    if SAMPLE in ds.dims and ds[SAMPLE].attrs.get("long_name") != SAMPLE_ATTRS["long_name"]:
        problems.append("sample: coordinate attributes differ from the schema")
    if STATE in ds.coords and list(ds[STATE].values[:1]) and not str(ds[STATE].values[-1]).endswith("/dtau"):
        problems.append("state: labels must end with the d<q>/dtau velocities")
    return problems


def _check_census(ds, product: str, letter: str) -> list[str]:
    """check_dataset for the run-up and census products (no lead dims; optional variables)."""
    problems = []
    stored = {}
    for name, var in CENSUS_VARIABLES[product].items():
        key = ds.attrs.get("parameter") if name == "<parameter>" else name
        stored[key] = name
        if key is None or key not in ds.variables:
            if not var.optional:
                problems.append(f"{name}: missing")
            continue
        dims, want = tuple(ds[key].dims), expected_dims(name, product, ds)
        if dims != want:
            problems.append(f"{name}: dims {dims}, schema {want}")
        if var.units and ds[key].attrs.get("units") != var.units:
            problems.append(f"{name}: units {ds[key].attrs.get('units')!r}, schema {var.units!r}")
    for name in ds.data_vars:
        if name not in stored:
            problems.append(f"{name}: not in the schema of {product}")
    if STATE in ds.coords and list(ds[STATE].values[:1]) and not str(ds[STATE].values[-1]).endswith("/dtau"):
        problems.append("state: labels must end with the d<q>/dtau velocities")
    return problems


def conform(ds, product: str):
    """Give a producer's dataset the schema's units (and long names where it has none),
    then check it: every producer of the run-up and census products ends with this.

    Parameters
    ----------
    ds : xarray.Dataset
        The result, modified in place (attributes only).
    product : str
        ``"runup"``, ``"attractors"``, ``"basins"`` or ``"basin_fractions"``.

    Returns
    -------
    xarray.Dataset
        `ds`.

    Raises
    ------
    RuntimeError
        When the dataset departs from the schema (a geardyn defect, never bad input).

    Examples
    --------
    >>> import xarray as xr
    >>> conform(xr.Dataset(), "runup")
    Traceback (most recent call last):
    ...
    RuntimeError: runup result departs from geardyn.schema: status: missing; omega: missing; ...
    """
    for name, var in CENSUS_VARIABLES[product].items():
        key = ds.attrs.get("parameter") if name == "<parameter>" else name
        if key not in ds.variables:
            continue
        attrs = ds[key].attrs
        if var.units:
            attrs["units"] = var.units
        if var.scale not in ("", "flag", "1", var.units):
            attrs["scale"] = var.scale
        attrs.setdefault("long_name", var.long_name)
    problems = check_dataset(ds, product)
    if problems:
        raise RuntimeError(f"{product} result departs from geardyn.schema: " + "; ".join(problems))
    return ds


SAMPLE_ATTRS = {"long_name": "index of a sigma_n point of the recorded window, oldest first (NaN-padded at the end)"}
STATE_ATTRS = {"long_name": "state vector of the form used: positions, then velocities d<q>/dtau"}
DIRECTION_ATTRS = {"long_name": "continuation direction of the sweep"}
PAIR_ATTRS = {"long_name": "gear mesh"}


def _variable_name(name: str, ds) -> str | None:
    """The stored name of a schema variable (``<parameter>`` etc. from the attributes)."""
    if name == "<parameter>":
        return ds.attrs.get("parameter")
    if name in ("<p1>", "<p2>"):
        parts = str(ds.attrs.get("parameters", "")).split(",")
        return parts[int(name[2]) - 1] if len(parts) == 2 else None
    return name


def markdown_table(product: str) -> str:
    """The variables table of a product, as docs/outputs.md shows it (a test compares them).

    Examples
    --------
    >>> print(markdown_table("simulate").splitlines()[2])
    | `status` | (scalar) |  | ok, or why the point failed: ok, diverged, max_steps, step_underflow, not_settled |
    """
    letter = _PRODUCT_LETTER[product]
    lines = ["| variable | dims | scale | meaning |", "|---|---|---|---|"]
    for name, var in _table(product).items():
        if letter not in var.products:
            continue
        dims = ", ".join(expected_dims(name, product)) or "(scalar)"
        scale = var.unit or ("" if var.scale in ("flag", "1") else var.scale)
        meaning = var.long_name + (" (optional)" if var.optional else "")
        lines.append(f"| `{name}` | {dims} | {scale} | {meaning} |")
    return "\n".join(lines)
