"""Coexisting attractors, their basins of attraction and basin fractions.

A *census* integrates an ensemble of start states at one parameter point, settles every
member onto its attractor with the sweeps' own settling (``attractor.settle_points``:
early termination on a repeating sigma_n sequence, then a recorded window that is
classified mesh by mesh), and groups the end states into distinct attractors:

* periodic members (every mesh has a period) with the same response period and the same
  ``n-p-q`` labels are one attractor when their sigma_n point sets (x and x' of every
  mesh) are within ``tolerance`` times the attractor's size of each other (Hausdorff
  distance between the sets, so the phase of a period-n orbit does not matter);
* irregular members (chaos, QP, long-period) are one attractor when their sigma_n point
  clouds are within ``irregular_tolerance`` times the cloud size of each other (modified
  Hausdorff distance: the larger of the two mean nearest-neighbour distances, which does
  not depend on which samples of the cloud each member happened to record).

The fraction of start states reaching each attractor estimates the volume of its basin
in the sampled box; the confidence interval is Wilson's score interval for a binomial
proportion (its half-width shrinks like 1/sqrt(N)).

Work is cut into tasks of a fixed number of start states (``BATCH``), so a task's numbers
depend only on its start states, never on the executor; grouping happens afterwards, in
start-state order, on the caller's side. The same seed gives the same numbers on local
threads and on Dask. Results can go into a Zarr store task by task and be resumed.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import xarray as xr

from geardyn.analysis.attractor import omega_max, settle_points
from geardyn.errors import GeardynInputError, require_finite, require_positive
from geardyn.io import CENSUS_MEMBER_FIELDS, CENSUS_STORE_KIND, CensusStore, census_layout, open_census  # noqa: F401
from geardyn.options import SolverOptions, resolve_options
from geardyn import schema
from geardyn.schema import Status, state_labels
from geardyn.sweeps.store import holds_store_lock

#: start states per task (fixed: a task's numbers never depend on how tasks are spread)
BATCH = 64
#: sigma_n points kept per member (the census default; SolverOptions.samples sets it)
CENSUS_SAMPLES = 64
#: periodic attractors: sigma_n sets closer than this times the attractor's size are one
DEFAULT_TOLERANCE = 1e-2
#: forcing periods each group's representative is followed further before groups are merged
DEFAULT_CONFIRM = 512
#: irregular attractors: point clouds closer than this times the cloud size are one
DEFAULT_IRREGULAR_TOLERANCE = 0.2
#: attractors at neighbouring parameter values are the same branch below this relative distance
DEFAULT_MATCH_TOLERANCE = 0.25
#: default box: positions +- spread * L around the reference state, velocities +- spread * L * omega
DEFAULT_SPREAD = 1.0
CONFIDENCE = 0.95
#: periods of each representative orbit stored for irregular attractors
IRREGULAR_ORBIT_PERIODS = 8
ORBIT_SAMPLES_PER_PERIOD = 64

STORE_KIND = CENSUS_STORE_KIND


def census_config() -> SolverOptions:
    """The solver options of a census: the sweeps' settling, CENSUS_SAMPLES sigma_n points kept."""
    return SolverOptions(samples=CENSUS_SAMPLES)


def option(config: SolverOptions, name: str):
    """A solver setting by name, resolved (None fields take the sweep default)."""
    return config.value(name)


def with_options(config: SolverOptions, **changes) -> SolverOptions:
    """A copy of the solver options with some fields changed."""
    return config.replace(**changes)


def census_steps(system, config) -> int:
    """RK steps per forcing period of every member of a census (as settle_points chooses them)."""
    from geardyn.integrate import steps_per_period

    fixed = getattr(config, "steps_per_period", None)
    if fixed:
        return int(fixed)
    return steps_per_period(float(system["omega"]), omega_max(system), option(config, "resolution"),
                            option(config, "min_steps"))


def _failed_status(label: str) -> bool:
    """The member did not complete (diverged, ...); "not_settled" members are classified."""
    return Status.from_name(label).failed


# ------------------------------------------------------------------------ state names
def state_names(compiled) -> list[str]:
    """Names of the state vector: the coordinates, then d<coordinate>/dtau (schema.state_labels)."""
    return state_labels(compiled.coordinate_labels)


def state_index(compiled, name: str) -> int:
    """Index of a state coordinate by name: 'x12' (position), 'v12', 'dx12' or 'dx12/dtau' (velocity)."""
    labels = list(compiled.coordinate_labels)
    n = len(labels)
    if name in labels:
        return labels.index(name)
    for k, c in enumerate(labels):
        velocity = {f"d{c}", f"d{c}/dtau", f"{c}'"}
        if c.startswith("x"):
            velocity.add("v" + c[1:])
        if name in velocity:
            return n + k
    choices = ", ".join(labels[:4] + (["..."] if n > 4 else []))
    raise GeardynInputError("state coordinate", name, f"must name a coordinate of the {compiled.kind} form "
                            f"({choices}; velocities as v12 or dx12/dtau)")


# ------------------------------------------------------------------------ statistics
def wilson_interval(count, total, confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval (low, high) of a binomial proportion count / total."""
    from scipy.stats import norm

    k = np.asarray(count, dtype=float)
    n = np.asarray(total, dtype=float)
    z = float(norm.ppf(0.5 + confidence / 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        denom = 1 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = np.where(k == 0, 0.0, np.clip(centre - half, 0.0, 1.0))      # exact ends (no round-off)
    high = np.where(k == n, 1.0, np.clip(centre + half, 0.0, 1.0))
    return low, high


# ------------------------------------------------------------------------ distances
def _directed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For every point of a, the distance (max norm) to the nearest point of b."""
    return np.abs(a[:, None, :] - b[None, :, :]).max(axis=2).min(axis=1)


def hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance (max norm) between two finite point sets (K, d)."""
    return float(max(_directed(a, b).max(), _directed(b, a).max()))


def mean_hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Modified Hausdorff distance: the larger of the two mean nearest-neighbour distances."""
    return float(max(_directed(a, b).mean(), _directed(b, a).mean()))


def set_size(*sets: np.ndarray) -> float:
    """Size of the attractor(s): the larger of the extent of the points and their largest
    coordinate, so that a fixed point of the section (period 1) has a size too."""
    pts = np.concatenate(sets, axis=0)
    return float(max(np.ptp(pts, axis=0).max(), np.abs(pts).max(), 1e-12))


# ------------------------------------------------------------------------ tasks
@dataclass
class CensusTask:
    """Start states (n_state, B) of one parameter point; `index` = (value index, batch index)."""

    system: object
    form: str
    starts: np.ndarray
    config: SolverOptions
    index: tuple = (0, 0)
    fastest: float | None = None       # omega_max(system), computed once for all tasks of a value
    lyapunov_of: str = "all"           # settle_points: "irregular" when confirmation describes the attractors


def run_task(task: CensusTask) -> dict:
    """Settle every start state of a task; per-member arrays (member first)."""
    compiled = task.system.compile(task.form)
    B = task.starts.shape[1]
    columns = np.repeat(compiled.column[:, None], B, axis=1)
    fastest = omega_max(task.system) if task.fastest is None else task.fastest
    results = _settle(compiled, columns, task.starts, fastest, task.config, task.form, task.lyapunov_of)
    return _records(results, option(task.config, "samples"))


def _member_irregular(r) -> bool:
    """Any mesh irregular (schema.Motion.is_irregular: chaotic, QP, long-period, or a period above the limit)."""
    return any(m.is_irregular for m in r.motions)


def _records(results, S: int) -> dict:
    return {
        "status": np.array([r.status for r in results], dtype=object),
        "failed": np.array([_failed_status(r.status) for r in results], dtype=bool),
        "irregular": np.array([not _failed_status(r.status) and _member_irregular(r) for r in results], dtype=bool),
        "motion": np.array([r.motion for r in results], dtype=object),
        "motion_nti": np.array([r.motion_nti for r in results], dtype=object),
        "motion_kind": np.array([r.motion_kind for r in results], dtype=object),
        "period": np.array([r.period for r in results], dtype=np.int64),
        "impacts_drive": np.array([r.impacts_drive for r in results], dtype=np.int64),
        "impacts_back": np.array([r.impacts_back for r in results], dtype=np.int64),
        "impact_state": np.array([r.impact_state for r in results], dtype=np.int64),
        "kv_max": np.array([r.kv_max for r in results], dtype=float),
        "lyapunov": np.array([r.lyapunov for r in results], dtype=float),
        "poincare_x": np.array([r.poincare_x[:, :S] for r in results], dtype=float),
        "poincare_v": np.array([r.poincare_v[:, :S] for r in results], dtype=float),
        "transient_periods": np.array([r.transient_periods for r in results], dtype=np.int64),
        "final_state": np.array([r.final_state for r in results], dtype=float),
    }


def confirm_attractors(system, form: str, config: SolverOptions, found: list, records: dict, periods: int,
                       tolerance: float, irregular_tolerance: float):
    """Follow every group's representative for `periods` more forcing periods, settle it again
    and regroup: groups made of members still converging slowly (near a bifurcation, where a
    transient can pass the settling test) merge into the attractor they are heading for.

    Returns (group -> confirmed attractor index, confirmed attractors, confirmed records).
    """
    if not found:
        return np.zeros(0, dtype=np.int64), [], None
    compiled = system.compile(form)
    reps = [a.members[0] for a in found]
    starts = np.asarray(records["final_state"])[reps].T
    long = with_options(config, transient_min=periods,
                        transient_max=max(2 * periods, option(config, "transient_max")))
    columns = np.repeat(compiled.column[:, None], len(reps), axis=1)
    results = _settle(compiled, columns, starts, omega_max(system), long, form)
    confirmed = _records(results, option(config, "samples"))
    label, atts = group_members(confirmed, tolerance, irregular_tolerance)
    return label, atts, confirmed


MEMBER_FIELDS = tuple(CENSUS_MEMBER_FIELDS)


def _concat(records: list[dict], n: int) -> dict:
    return {k: np.concatenate([r[k] for r in records], axis=0)[:n] for k in MEMBER_FIELDS}


# ------------------------------------------------------------------------ grouping
def member_points(px: np.ndarray, pv: np.ndarray, period: int | None) -> np.ndarray:
    """sigma_n points (K, 2 nm) of a member: x then x' of every mesh; the last `period` if periodic."""
    pts = np.concatenate([px, pv], axis=0).T
    pts = pts[np.isfinite(pts).all(axis=1)]
    if period:
        pts = pts[-period:]
    return pts


@dataclass
class Attractor:
    """One attractor found by the census (its first member represents it)."""

    key: tuple
    irregular: bool
    period: int                    # response period of the representative (0 irregular)
    points: np.ndarray
    members: list = field(default_factory=list)


def group_members(records: dict, tolerance: float = DEFAULT_TOLERANCE,
                  irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE) -> tuple[np.ndarray, list[Attractor]]:
    """Group members (in index order) into attractors; (basin label per member, attractors).

    Label -1: the member failed (diverged). Attractors are ordered by basin size (largest
    first), ties by first member.
    """
    N = len(records["status"])
    found: list[Attractor] = []
    label = np.full(N, -1, dtype=np.int64)
    for m in range(N):
        if records["failed"][m]:
            continue
        periods = records["period"][m]
        irregular = bool(records["irregular"][m])
        n = 0 if irregular else int(np.lcm.reduce(np.asarray(periods, dtype=np.int64)))
        pts = member_points(records["poincare_x"][m], records["poincare_v"][m], n or None)
        if pts.shape[0] == 0:
            continue
        # periodic members are told apart by their points alone: sigma_n points fix the
        # orbit, and a member still converging near a flip can carry a doubled period
        key = ("irregular",) if irregular else ("periodic",)
        match = -1
        for a, att in enumerate(found):
            if att.key != key:
                continue
            scale = set_size(att.points, pts)
            if irregular:
                close = mean_hausdorff(att.points, pts) <= irregular_tolerance * scale
            else:
                close = hausdorff(att.points, pts) <= tolerance * scale
            if close:
                match = a
                break
        if match < 0:
            found.append(Attractor(key, irregular, n, pts))
            match = len(found) - 1
        found[match].members.append(m)
        label[m] = match
    order = sorted(range(len(found)), key=lambda a: (-len(found[a].members), found[a].members[0]))
    relabel = np.full(len(found) + 1, -1, dtype=np.int64)
    for new, old in enumerate(order):
        relabel[old] = new
    return relabel[label], [found[a] for a in order]


# ------------------------------------------------------------------------ start states
def reference_state(system, form: str, state=None) -> np.ndarray:
    from geardyn.model.states import initial_state

    return initial_state(system, form, state)


def default_box(system, form: str, reference: np.ndarray, spread: float = DEFAULT_SPREAD) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the default box: positions +- spread L, velocities +- spread L omega,
    with L the largest clearance (mesh backlash, bearing clearance), at least 1."""
    cs = system.compile(form)
    gaps = np.concatenate([np.atleast_1d(cs.get("mesh_gap")), np.atleast_1d(cs.get("bearing_gap")), [1.0]])
    L = float(np.max(np.abs(gaps)))
    n = cs.n_coord
    half = np.concatenate([np.full(n, spread * L), np.full(n, spread * L * float(system["omega"]))])
    return reference - half, reference + half


def make_box(system, form: str, reference: np.ndarray, region: dict | None, spread: float):
    """The sampled box: the default box with the coordinates named in `region` replaced."""
    require_positive("spread", spread)
    low, high = default_box(system, form, reference, spread)
    cs = system.compile(form)
    for name, bounds in (region or {}).items():
        k = state_index(cs, name)
        try:
            lo, hi = (float(v) for v in bounds)
        except (TypeError, ValueError):
            raise GeardynInputError(f"region[{name}]", bounds, "must be (low, high)") from None
        require_finite(f"region[{name}] low", lo)
        require_finite(f"region[{name}] high", hi)
        if not lo <= hi:
            raise GeardynInputError(f"region[{name}]", (lo, hi), "low must be <= high")
        low[k], high[k] = lo, hi
    return low, high


def unit_samples(samples: int, dim: int, seed) -> np.ndarray:
    """(samples, dim) uniform numbers in [0, 1) from a seeded Generator; the first N rows of a
    larger draw are the draw of N, so a census with more samples extends a smaller one."""
    rng = np.random.default_rng(seed)
    return rng.random((samples, dim))


def _check_count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise GeardynInputError(name, value, "must be a positive integer")
    return int(value)


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GeardynInputError("seed", seed, "must be a non-negative integer")
    return int(seed)


def _check_config(options, config=None, form: str = "reduced") -> SolverOptions:
    """The census options: `options` (or the deprecated `config`), default census_config().

    A census settles its members as a sweep settles its points, so a field that does not
    apply to a sweep (``samples_per_period``), or to the fixed-step method of a census
    (``rtol``, ``atol``, ...) warns (GeardynOptionWarning, SolverOptions.check)."""
    if options is None and config is None:
        return census_config()
    config = resolve_options(options, config)
    if config.adaptive:
        raise GeardynInputError("method", option(config, "method"), "a census uses a fixed-step method (rk4, rk38)")
    return config.check("sweep", form, stacklevel=5)


def _settle(compiled, columns, starts, fastest, config, form: str, lyapunov_of: str = "all"):
    """settle_points with the form (it decides whether a Lyapunov exponent is computed)."""
    return settle_points(compiled, columns, starts, fastest, config, form=form, lyapunov_of=lyapunov_of)


def member_lyapunov(confirm: int) -> str:
    """Which members of a census compute a Lyapunov exponent (settle_points' ``lyapunov_of``).

    With confirmation every attractor is described by its confirmed representative, which
    computes its own exponent, so the members only need it where it decides a motion's kind
    (meshes without a period): "irregular". Without, the first member describes the
    attractor: "all".

    Parameters
    ----------
    confirm : int
        The census' confirmation periods (0: none).

    Returns
    -------
    str
        ``"irregular"`` or ``"all"``.

    Examples
    --------
    >>> member_lyapunov(512), member_lyapunov(0)
    ('irregular', 'all')
    """
    return "irregular" if confirm else "all"


def _check_form(form: str) -> str:
    if form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    return form


def _tolerances(tolerance, irregular_tolerance, match_tolerance=DEFAULT_MATCH_TOLERANCE, confirm=0):
    if isinstance(confirm, bool) or not isinstance(confirm, (int, np.integer)) or confirm < 0:
        raise GeardynInputError("confirm", confirm, "must be a non-negative integer (forcing periods)")
    for name, value in (("tolerance", tolerance), ("irregular_tolerance", irregular_tolerance),
                        ("match_tolerance", match_tolerance)):
        require_positive(name, value)


# ------------------------------------------------------------------------ running
def _run(tasks: list[CensusTask], executor, progress, store_writer=None, done_records=None) -> list[dict]:
    """Run tasks on an executor; records in task order (tasks already stored are not rerun)."""
    from geardyn.sweeps.executors import make_executor

    records: list[dict | None] = list(done_records) if done_records is not None else [None] * len(tasks)
    pending = [i for i, r in enumerate(records) if r is None]
    if not pending:
        return records  # type: ignore[return-value]
    from geardyn.options import progress_adapter

    report = progress_adapter(progress)
    runner = make_executor(executor)
    try:
        def on_done(k, rec):
            i = pending[k]
            records[i] = rec
            if store_writer is not None:
                store_writer(tasks[i].index, rec)
            report(tasks[i].starts.shape[1], 1)          # start states finished, tasks done

        runner.run(run_task, [tasks[i] for i in pending], on_done)
    finally:
        if runner is not executor:
            runner.close()
    return records  # type: ignore[return-value]


def _batches(system, form, starts: np.ndarray, config, value_index: int, lyapunov_of: str = "all") -> list[CensusTask]:
    N = starts.shape[1]
    fastest = omega_max(system)
    return [CensusTask(system, form, starts[:, b:b + BATCH], config, (value_index, b // BATCH), fastest, lyapunov_of)
            for b in range(0, N, BATCH)]


# ------------------------------------------------------------------------ zarr store
def _hex(values) -> list[str]:
    return [float(v).hex() for v in np.asarray(values, dtype=float).ravel()]


def _store_layout(system, compiled, parameter: str, values: np.ndarray, n_batches: int, config, settings: dict):
    """The census store's layout (geardyn.io.census_layout) for this system and options."""
    return census_layout(parameter, values, n_batches, BATCH, compiled.mesh_labels, state_names(compiled),
                         option(config, "samples"), settings, form=compiled.kind)


def _settings(system, form, parameter, values, starts_digest, config, extra: dict) -> dict:
    from geardyn import __version__
    from geardyn.sweeps.parameter_map import system_digest

    settings = {"store_kind": STORE_KIND, "geardyn_version": __version__, "system": system.name,
                "system_sha256": system_digest(system), "form": form, "parameter": parameter,
                "values": _hex(values), "starts_sha256": starts_digest, "batch": BATCH}
    settings.update(config.as_attrs())
    settings.update(extra)
    return settings


def _digest(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array, dtype=float).tobytes()).hexdigest()


#: the on-disk part (a map store of member results, and the finished census) is geardyn.io's
_Store = CensusStore


def _compute_records(system, form, parameter, values, starts_per_value: list[np.ndarray], config, executor,
                     progress, store, resume, overwrite, settings_extra: dict, systems=None,
                     confirm: int = 0) -> list[dict]:
    """Member records per parameter value (each a dict of arrays over start states)."""
    systems = systems or [system]
    N = starts_per_value[0].shape[1]
    lyapunov_of = member_lyapunov(confirm)
    settings_extra = {**settings_extra, "member_lyapunov": lyapunov_of}
    tasks = []
    for iv, (s, starts) in enumerate(zip(systems, starts_per_value)):
        tasks += _batches(s, form, starts, config, iv, lyapunov_of)
    n_batches = -(-N // BATCH)
    writer = None
    done_records = None
    st = None
    if store is not None:
        compiled = system.compile(form)
        digest = _digest(np.stack(starts_per_value))
        settings = _settings(system, form, parameter, values, digest, config, settings_extra)
        st = _Store(store, _store_layout(system, compiled, parameter, np.asarray(values, float), n_batches, config,
                                         settings), resume, overwrite)
        done = st.done()
        done_records = [st.read(t.index, t.starts.shape[1]) if done[t.index] else None for t in tasks]
        writer = st.write
    if hasattr(progress, "start"):
        progress.start(sum(t.starts.shape[1] for t, r in zip(tasks, done_records or [None] * len(tasks)) if r is None))
    records = _run(tasks, executor, progress, writer, done_records)
    per_value = []
    for iv in range(len(values)):
        per_value.append(_concat([r for t, r in zip(tasks, records) if t.index[0] == iv], N))
    return per_value, st


# ------------------------------------------------------------------------ census dataset
def _orbits(system, form, config, attractors: list[Attractor], records) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Representative orbit of every attractor: x, x' of every mesh over its response period
    (IRREGULAR_ORBIT_PERIODS for irregular ones), from its first member's final state."""
    from geardyn.integrate import run_fixed

    compiled = system.compile(form)
    nm = compiled.n_mesh
    n_steps = census_steps(system, config)
    spp = ORBIT_SAMPLES_PER_PERIOD
    n_steps = int(spp * math.ceil(n_steps / spp))
    lengths = [IRREGULAR_ORBIT_PERIODS if a.irregular else a.period for a in attractors]
    width = max(lengths + [1]) * spp + 1
    tau = np.full((len(attractors), width), np.nan)
    x = np.full((len(attractors), nm, width), np.nan)
    v = np.full((len(attractors), nm, width), np.nan)
    for a, (att, P) in enumerate(zip(attractors, lengths)):
        start = records["final_state"][att.members[0]][:, None]
        run = run_fixed(compiled, compiled.column[:, None], start, P, n_steps, method=option(config, "method"),
                        series_stride=n_steps // spp)
        k = run.series_x.shape[0]
        tau[a, :k] = run.series_tau[:, 0]
        x[a, :, :k] = run.series_x[:, :, 0].T
        v[a, :, :k] = run.series_v[:, :, 0].T
    return tau, x, v


def census_dataset(system, form: str, config: SolverOptions, starts: np.ndarray, records: dict,
                   tolerance: float = DEFAULT_TOLERANCE, irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE,
                   attrs: dict | None = None, confirm: int = 0) -> xr.Dataset:
    """Group the members of one census and assemble its Dataset (dims attractor, start, pair, sample, state).

    confirm > 0: follow each group's representative that many more periods and merge the
    groups that end on the same attractor (see `confirm_attractors`); the attractor is then
    described by its confirmed representative.
    """
    from geardyn.model.describe import dataset_attrs

    compiled = system.compile(form)
    pairs = list(compiled.mesh_labels)
    nm, S = len(pairs), option(config, "samples")
    N = starts.shape[1]
    n_steps = census_steps(system, config)
    basin, groups = group_members(records, tolerance, irregular_tolerance)
    if confirm and groups:
        to_final, finals, described = confirm_attractors(system, form, config, groups, records, confirm, tolerance,
                                                         irregular_tolerance)
        members = [sorted(m for g, a in enumerate(groups) if to_final[g] == c for m in a.members)
                   for c in range(len(finals))]
        order = sorted(range(len(finals)), key=lambda c: (-len(members[c]), members[c][0]))
        found = [Attractor(finals[c].key, finals[c].irregular, finals[c].period, finals[c].points, members[c])
                 for c in order]
        rank = np.full(len(finals) + 1, -1, dtype=np.int64)
        for new, c in enumerate(order):
            rank[c] = new
        group_to_final = np.append(rank[to_final], -1)
        basin = group_to_final[basin]
        described_index = [finals[c].members[0] for c in order]      # row of `described`
    else:
        found, described = groups, records
        described_index = [a.members[0] for a in groups]
    A = len(found)
    first = [a.members[0] for a in found]
    count = np.array([len(a.members) for a in found], dtype=np.int64)
    low, high = wilson_interval(count, N)
    n_failed = int((basin < 0).sum())
    f_low, f_high = wilson_interval(n_failed, N)

    def per(name, dtype=None):
        arr = np.asarray(described[name])
        return arr[described_index] if A else np.zeros((0,) + arr.shape[1:], dtype=dtype or arr.dtype)

    kv = per("kv_max").reshape(A, nm)
    lyap = per("lyapunov").reshape(A)
    tau, ox, ov = _orbits(system, form, config,
                          [Attractor(a.key, a.irregular, a.period, a.points, [k]) for a, k in zip(found, described_index)],
                          described)
    motion = per("motion").astype(object).reshape(A, nm)
    motion_nti = per("motion_nti").astype(object).reshape(A, nm)
    names = state_names(compiled)
    ds = xr.Dataset(
        {
            "motion": (("attractor", "pair"), motion, {"long_name": "motion n-p-q of the attractor"}),
            "motion_nti": (("attractor", "pair"), motion_nti, {"long_name": "motion nT-I of the attractor"}),
            "motion_kind": (("attractor", "pair"), per("motion_kind").astype(object).reshape(A, nm),
                            {"long_name": "kind of motion (schema.MotionKind)"}),
            "period": (("attractor", "pair"), per("period").reshape(A, nm),
                       {"long_name": "response period n (forcing periods; 0: none within limit)"}),
            "impact_state": (("attractor", "pair"), per("impact_state").reshape(A, nm),
                             {"long_name": "impact state I (0 none, 1 one flank, 2 both)"}),
            "impacts_drive": (("attractor", "pair"), per("impacts_drive").reshape(A, nm),
                              {"long_name": "drive-flank impacts p per response period"}),
            "impacts_back": (("attractor", "pair"), per("impacts_back").reshape(A, nm),
                             {"long_name": "back-flank impacts q per response period"}),
            "irregular": (("attractor",), np.array([a.irregular for a in found], dtype=bool),
                          {"long_name": "no period within the limit (chaos, QP, long-period)"}),
            "kv_max": (("attractor", "pair"), kv,
                       {"long_name": "K_vmax: largest drive-flank load on the attractor", "units": "1"}),
            "lyapunov": (("attractor",), lyap, {"long_name": "largest Lyapunov exponent", "units": "1/tau"}),
            "poincare_x": (("attractor", "pair", "sample"), per("poincare_x").reshape(A, nm, S),
                           {"long_name": "sigma_n points on the attractor: x", "units": "1"}),
            "poincare_v": (("attractor", "pair", "sample"), per("poincare_v").reshape(A, nm, S),
                           {"long_name": "sigma_n points on the attractor: dx/dtau", "units": "1"}),
            "orbit_tau": (("attractor", "orbit_time"), tau,
                          {"long_name": "time along the representative orbit (from its sigma_n point)", "units": "1"}),
            "orbit_x": (("attractor", "pair", "orbit_time"), ox.reshape(A, nm, -1),
                        {"long_name": "representative orbit: x", "units": "1"}),
            "orbit_v": (("attractor", "pair", "orbit_time"), ov.reshape(A, nm, -1),
                        {"long_name": "representative orbit: dx/dtau", "units": "1"}),
            "count": (("attractor",), count, {"long_name": "start states reaching the attractor"}),
            "fraction": (("attractor",), count / N, {"long_name": "basin fraction (share of the sampled start states)",
                                                     "units": "1"}),
            "fraction_low": (("attractor",), low, {"long_name": f"basin fraction, lower end of the {CONFIDENCE:.0%} "
                                                                "Wilson interval", "units": "1"}),
            "fraction_high": (("attractor",), high, {"long_name": f"basin fraction, upper end of the {CONFIDENCE:.0%} "
                                                                  "Wilson interval", "units": "1"}),
            "representative": (("attractor",), np.array(first, dtype=np.int64),
                               {"long_name": "index of the first start state reaching the attractor"}),
            "representative_start": (("attractor", "state"), starts.T[first].reshape(A, -1),
                                     {"long_name": "start state of the representative member", "units": "1"}),
            "representative_state": (("attractor", "state"), per("final_state").reshape(A, -1),
                                     {"long_name": "state on the attractor (at a sigma_n point)", "units": "1"}),
            "failed_count": ((), n_failed, {"long_name": "start states that diverged"}),
            "failed_fraction": ((), n_failed / N, {"long_name": "share of start states that diverged", "units": "1",
                                                   "low": float(f_low), "high": float(f_high)}),
            "start_state": (("start", "state"), starts.T, {"long_name": "start state", "units": "1"}),
            "basin": (("start",), basin, {"long_name": "attractor reached from the start state (-1: diverged)"}),
            "start_status": (("start",), np.asarray(records["status"], dtype=object),
                             {"long_name": "ok, or why the member failed (diverged)"}),
            "transient_periods": (("start",), np.asarray(records["transient_periods"]),
                                  {"long_name": "transient forcing periods run before the motion repeated"}),
        },
        coords={"attractor": np.arange(A), "start": np.arange(N), "pair": pairs, "sample": np.arange(S),
                "state": names},
        attrs={**dataset_attrs(system), **config.as_attrs(), "kind": "basin_census", "form": form,
               "omega": float(system["omega"]), "samples": int(N), "steps_per_period": int(n_steps),
               "tolerance": tolerance,
               "irregular_tolerance": irregular_tolerance, "confidence": CONFIDENCE, **(attrs or {})},
    )
    return ds


# ------------------------------------------------------------------------ public API
@holds_store_lock          # one writer per store for the whole run
def attractors(system, omega: float | None = None, *, samples: int = 256, region: dict | None = None,
               spread: float = DEFAULT_SPREAD, seed: int = 0, state=None, options: SolverOptions | None = None,
               config: SolverOptions | None = None,
               tolerance: float = DEFAULT_TOLERANCE, irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE,
               confirm: int = DEFAULT_CONFIRM, executor=None, store=None, resume: bool = False, overwrite: bool = False,
               progress: Callable[[int], None] | None = None, form: str = "reduced", **overrides) -> xr.Dataset:
    """Census of the attractors at one parameter point and the fractions of their basins.

    Parameters
    ----------
    system : DimensionlessSystem
    omega : float, optional
        Mesh frequency (default: the system's).
    samples : int
        Start states, drawn uniformly in the box with a seeded ``numpy.random.Generator``.
    region : dict, optional
        ``{state name: (low, high)}`` bounds of named coordinates (``"x12"``, ``"v12"``);
        the others span the default box around the reference state: positions
        +- ``spread`` L, velocities +- ``spread`` L omega (L: the largest clearance, >= 1).
    seed : int
        Seed of the start states; the first N of a larger census are the census of N.
    state : array, optional
        Reference state (full or reduced form); default the static equilibrium.
    options : SolverOptions, optional
        Settling and classification of every member (default ``census_config()``: the
        sweeps' defaults with 64 sigma_n points kept); ``config`` is its deprecated name.
    tolerance, irregular_tolerance : float
        Grouping tolerances, relative to the attractor's size (see the module docstring).
    confirm : int
        Forcing periods every group's representative is followed further before groups
        ending on the same attractor are merged (0: no confirmation).
    executor : optional
        Where tasks run: None/"local" (threads), "dask", a Client-backed executor; same numbers.
    store, resume, overwrite :
        Zarr store written task by task; ``resume=True`` continues it.
    progress : callable, optional
        ``progress(points, tasks)`` with increments of start states finished and tasks
        done (a callable of one argument gets the start states only).
    overrides :
        Dimensionless parameters by name, and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        Per attractor (dim ``attractor``, largest basin first): ``motion``, ``motion_nti``,
        ``period``, ``impact_state``, ``kv_max``, ``lyapunov``, ``poincare_x/v``, the
        representative orbit ``orbit_x/v``, ``fraction`` with ``fraction_low/high``; per
        start state (dim ``start``): ``start_state``, ``basin`` (attractor index, -1 diverged).

    Raises
    ------
    GeardynInputError
        For a bad omega, sample count, region (unknown state name, low >= high), seed,
        tolerance, option or parameter name.

    Examples
    --------
    >>> import geardyn
    >>> census = geardyn.attractors(geardyn.load("single-pair"), 0.75, samples=8, confirm=0)
    >>> int(census["basin"].size), bool(abs(float(census["fraction"].sum()) - 1) < 1e-12)
    (8, True)
    """
    system, form, config, N, seed = _prepare(system, omega, overrides, form, options, config, samples, seed)
    _tolerances(tolerance, irregular_tolerance, confirm=confirm)
    ref = reference_state(system, form, state)
    low, high = make_box(system, form, ref, region, spread)
    starts = (low[:, None] + unit_samples(N, ref.size, seed).T * (high - low)[:, None])
    extra = {"kind": "random", "seed": seed, "tolerance": tolerance, "irregular_tolerance": irregular_tolerance}
    records, st = _compute_records(system, form, "omega", [float(system["omega"])], [starts], config, executor,
                                   progress, store, resume, overwrite, extra, confirm=confirm)
    ds = census_dataset(system, form, config, starts, records[0], tolerance, irregular_tolerance,
                        {"seed": seed, "sampling": "uniform in box", "spread": spread, "confirm": confirm}, confirm)
    ds["box_low"] = (("state",), low, {"long_name": "lower bound of the sampled box", "units": "1"})
    ds["box_high"] = (("state",), high, {"long_name": "upper bound of the sampled box", "units": "1"})
    schema.conform(ds, "attractors")
    if st is not None:
        st.write_result(ds)
    return ds


def _prepare(system, omega, overrides, form, options, config, samples, seed):
    from geardyn.units import engineering_keywords

    system, omega, overrides, *_ = engineering_keywords(system, overrides, omega=omega)    # rpm=, torque=, ...
    if omega is not None:
        overrides["omega"] = omega
    if overrides:
        system = system.with_params(**overrides)
    require_positive("omega", system["omega"])
    return system, _check_form(form), _check_config(options, config, form), _check_count("samples", samples), _check_seed(seed)


def _axis(spec, name: str):
    try:
        coord, lo, hi, n = spec
    except (TypeError, ValueError):
        raise GeardynInputError(name, spec, "must be (state name, low, high, number of points)") from None
    lo, hi = require_finite(f"{name} low", lo), require_finite(f"{name} high", hi)
    n = _check_count(f"{name} points", n)
    if n > 1 and not lo < hi:
        raise GeardynInputError(name, spec, "low must be < high")
    return str(coord), np.linspace(lo, hi, n)


@holds_store_lock          # one writer per store for the whole run
def basins(system, omega: float | None = None, *, x, y, state=None, options: SolverOptions | None = None,
           config: SolverOptions | None = None,
           tolerance: float = DEFAULT_TOLERANCE, irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE,
           confirm: int = DEFAULT_CONFIRM, executor=None, store=None, resume: bool = False, overwrite: bool = False,
           progress: Callable[[int], None] | None = None, form: str = "reduced", **overrides) -> xr.Dataset:
    """Basin image over two state coordinates, the others at the reference state.

    Parameters
    ----------
    x, y : tuple
        ``(state name, low, high, n)``, e.g. ``x=("x12", -1, 3, 256), y=("v12", -2, 2, 256)``.
    state : array, optional
        Reference state for the other coordinates (default: the static equilibrium).
    Other parameters as in :func:`attractors`.

    Returns
    -------
    xarray.Dataset
        The census of the grid (as :func:`attractors`, start states in row-major order
        over (y, x)) plus ``basin_image`` (y, x): the attractor index of every grid point.

    Raises
    ------
    GeardynInputError
        For a malformed axis (unknown state name, the same coordinate twice, n < 2,
        low >= high) and as :func:`attractors`.

    Examples
    --------
    >>> import geardyn
    >>> image = geardyn.basins(geardyn.load("single-pair"), 0.75, x=("x12", -1, 3, 4), y=("v12", -2, 2, 3),
    ...                        confirm=0)
    >>> image["basin_image"].shape
    (3, 4)
    """
    system, form, config, _, _ = _prepare(system, omega, overrides, form, options, config, 1, 0)
    _tolerances(tolerance, irregular_tolerance, confirm=confirm)
    cs = system.compile(form)
    xname, xs = _axis(x, "x")
    yname, ys = _axis(y, "y")
    ix, iy = state_index(cs, xname), state_index(cs, yname)
    if ix == iy:
        raise GeardynInputError("y", yname, f"must be another coordinate than x ({xname})")
    xname, yname = state_names(cs)[ix], state_names(cs)[iy]
    ref = reference_state(system, form, state)
    gx, gy = np.meshgrid(xs, ys)
    starts = np.repeat(ref[:, None], gx.size, axis=1)
    starts[ix] = gx.ravel()
    starts[iy] = gy.ravel()
    extra = {"kind": "grid", "x": [xname] + _hex(xs), "y": [yname] + _hex(ys), "tolerance": tolerance,
             "irregular_tolerance": irregular_tolerance}
    records, st = _compute_records(system, form, "omega", [float(system["omega"])], [starts], config, executor,
                                   progress, store, resume, overwrite, extra, confirm=confirm)
    ds = census_dataset(system, form, config, starts, records[0], tolerance, irregular_tolerance,
                        {"sampling": "grid", "x_coordinate": xname, "y_coordinate": yname, "confirm": confirm},
                        confirm)
    ds = ds.assign_coords(grid_x=("grid_x", xs, {"long_name": xname, "units": "1"}),
                          grid_y=("grid_y", ys, {"long_name": yname, "units": "1"}))
    ds["basin_image"] = (("grid_y", "grid_x"), ds["basin"].values.reshape(len(ys), len(xs)),
                         {"long_name": "attractor reached from the grid point (-1: diverged)"})
    ds["reference_state"] = (("state",), ref, {"long_name": "state of the coordinates not on the grid", "units": "1"})
    schema.conform(ds, "basins")
    if st is not None:
        st.write_result(ds)
    return ds


def match_attractors(previous: list[tuple[int, np.ndarray]], current: list[np.ndarray],
                     tolerance: float = DEFAULT_MATCH_TOLERANCE) -> list[int | None]:
    """Match attractors at a new parameter value to known ones by sigma_n set distance.

    previous: (global id, points) of the known attractors (their latest appearance);
    current: points of the attractors at the new value. Greedy: closest pairs first,
    relative distance (Hausdorff / size of both sets) up to `tolerance`. Returns the
    global id of each current attractor, None where it is new.
    """
    pairs = []
    for a, pts in enumerate(current):
        for g, old in previous:
            d = hausdorff(old, pts) / set_size(old, pts)
            if d <= tolerance:
                pairs.append((d, a, g))
    pairs.sort()
    out: list[int | None] = [None] * len(current)
    used = set()
    for d, a, g in pairs:
        if out[a] is None and g not in used:
            out[a] = g
            used.add(g)
    return out


@holds_store_lock          # one writer per store for the whole run
def basin_fractions(system, parameter: str = "omega", values=None, *, samples: int = 256,
                    region: dict | None = None, spread: float = DEFAULT_SPREAD, seed: int = 0, state=None,
                    options: SolverOptions | None = None, config: SolverOptions | None = None, sweep: bool = True,
                    sweep_options: SolverOptions | None = None,
                    tolerance: float = DEFAULT_TOLERANCE, irregular_tolerance: float = DEFAULT_IRREGULAR_TOLERANCE,
                    match_tolerance: float = DEFAULT_MATCH_TOLERANCE, confirm: int = DEFAULT_CONFIRM, executor=None, store=None,
                    resume: bool = False, overwrite: bool = False, progress: Callable[[int], None] | None = None,
                    form: str = "reduced", **fixed) -> xr.Dataset:
    """Basin fractions along a parameter, attractors matched from one value to the next.

    At every value a census as in :func:`attractors` (the same unit random numbers, mapped
    into that value's box); attractors at consecutive values are the same branch when
    their sigma_n sets are within ``match_tolerance`` (relative Hausdorff distance).
    With ``sweep`` an up/down continuation sweep (``bifurcation``) over the same values
    gives the coexistence interval(s), stored as ``coexistence_*``.

    Parameters
    ----------
    system : DimensionlessSystem
    parameter : str
        The parameter varied (any dimensionless name, or ``"rpm"`` of ``gear=`` /
        ``"backlash_um"`` with `values` in rpm / um).
    values : sequence of float
        Its values, in order.
    samples, region, spread, seed, state, options, config, tolerance, irregular_tolerance, confirm
        As in :func:`attractors`, at every value.
    sweep : bool
        Also run the up/down continuation sweep for the coexistence interval(s).
    sweep_options : SolverOptions, optional
        Options of that sweep (default: the sweeps' defaults).
    match_tolerance : float
        Attractors at consecutive values within this relative Hausdorff distance are one branch.
    executor, store, resume, overwrite, progress, form
        As in :func:`attractors`.
    **fixed : float
        Other dimensionless parameters, and ``rpm=`` (shaft speed of ``gear=``, default the input gear; sets omega), ``torque=`` (N m of
        ``torque_gear=``; scales every f_m), ``backlash_um=`` (half backlash; sets b): the operating
        point in engineering units (geardyn.units.engineering_keywords; ``rpm=R`` runs bit for
        bit as ``omega=omega_from_rpm(system, R)``).

    Returns
    -------
    xarray.Dataset
        Dims (parameter, branch): ``fraction``, ``fraction_low/high``, ``count``,
        ``motion`` (parameter, branch, pair; "" where the branch is absent), ``kv_max``,
        ``poincare_x/v``; ``basin`` (parameter, start): the branch each start state reached.

    Raises
    ------
    GeardynInputError
        For an unknown parameter, empty or non-finite values, and as :func:`attractors`.

    Examples
    --------
    >>> import geardyn
    >>> fr = geardyn.basin_fractions(geardyn.load("single-pair"), "omega", [0.7, 0.75], samples=8, sweep=False,
    ...                              confirm=0)
    >>> fr.sizes["omega"], bool((abs(fr["fraction"].sum("branch") - 1) < 1e-12).all())
    (2, True)
    """
    from geardyn.sweeps.bifurcation import bifurcation, check_values
    from geardyn.units import engineering_keywords

    if values is None:
        raise GeardynInputError("values", None, f"give the values of {parameter}")
    # parameter "rpm" (of gear=) / "backlash_um", and rpm=, torque=, backlash_um= fixed
    point = engineering_keywords(system, fixed, parameter=parameter, values=values)
    system, fixed, parameter, values = point.system, point.fixed, point.parameter, point.values
    if fixed:
        system = system.with_params(**fixed)
    vals = check_values(parameter, values)
    systems = [system.with_params(**{parameter: float(v)}) for v in vals]
    for s in systems:
        require_positive("omega", s["omega"])
    form = _check_form(form)
    config = _check_config(options, config, form)
    N, seed = _check_count("samples", samples), _check_seed(seed)
    _tolerances(tolerance, irregular_tolerance, match_tolerance, confirm)
    refs = [reference_state(s, form, state) for s in systems]
    unit = unit_samples(N, refs[0].size, seed).T
    starts = []
    for s, ref in zip(systems, refs):
        low, high = make_box(s, form, ref, region, spread)
        starts.append(low[:, None] + unit * (high - low)[:, None])
    extra = {"kind": "fractions", "seed": seed, "tolerance": tolerance, "irregular_tolerance": irregular_tolerance,
             "match_tolerance": match_tolerance, "sweep": int(bool(sweep))}
    records, st = _compute_records(system, form, parameter, vals, starts, config, executor, progress, store,
                                   resume, overwrite, extra, systems=systems, confirm=confirm)
    censuses = [census_dataset(s, form, config, st_, rec, tolerance, irregular_tolerance, confirm=confirm)
                for s, st_, rec in zip(systems, starts, records)]
    ds = _fractions_dataset(system, parameter, vals, censuses, match_tolerance, config, form)
    ds.attrs.update(seed=seed, spread=spread)
    if sweep:
        bif = bifurcation(system, parameter, vals, "both", options=sweep_options or SolverOptions(), executor=executor,
                          form=form)
        for name in ("coexistence_start", "coexistence_end", "coexistence_pair", "coexistence_up", "coexistence_down"):
            ds[name] = (("interval",), bif[name].values, bif[name].attrs)
        ds["sweep_motion"] = (("direction", parameter, "pair"), bif["motion"].values,
                              {"long_name": "motion of the up / down continuation sweep"})
        ds["sweep_poincare_x"] = (("direction", parameter, "pair"), bif["poincare_x"].values[..., -1],
                                  {"long_name": "last sigma_n x of the sweep", "units": "1"})
        ds = ds.assign_coords(direction=("direction", bif["direction"].values))
    schema.conform(ds, "basin_fractions")
    if st is not None:
        st.write_result(ds)
    return ds


def _fractions_dataset(system, parameter, vals, censuses, match_tolerance, config, form) -> xr.Dataset:
    from geardyn.model.describe import dataset_attrs

    latest: dict[int, np.ndarray] = {}
    ids_per_value = []
    n_branches = 0
    for c in censuses:
        pts = [member_points(c["poincare_x"].values[a], c["poincare_v"].values[a],
                             None if bool(c["irregular"].values[a]) else int(np.lcm.reduce(c["period"].values[a])))
               for a in range(c.sizes["attractor"])]
        ids = match_attractors(sorted(latest.items()), pts, match_tolerance)
        for a, g in enumerate(ids):
            if g is None:
                ids[a] = n_branches
                n_branches += 1
            latest[ids[a]] = pts[a]
        ids_per_value.append(ids)
    V, G = len(vals), n_branches
    c0 = censuses[0]
    pairs = list(c0["pair"].values)
    nm, S, N = len(pairs), c0.sizes["sample"], c0.sizes["start"]
    fraction = np.zeros((V, G))
    low = np.zeros((V, G))
    high = np.zeros((V, G))
    count = np.zeros((V, G), dtype=np.int64)
    motion = np.full((V, G, nm), "", dtype=object)
    impact = np.full((V, G, nm), -1, dtype=np.int64)
    irregular = np.zeros((V, G), dtype=bool)
    kv = np.full((V, G, nm), np.nan)
    px = np.full((V, G, nm, S), np.nan)
    pv = np.full((V, G, nm, S), np.nan)
    basin = np.full((V, N), -1, dtype=np.int64)
    failed = np.zeros(V)
    for iv, (c, ids) in enumerate(zip(censuses, ids_per_value)):
        lo0, hi0 = wilson_interval(0, N)
        low[iv], high[iv] = lo0, hi0            # an absent branch: 0 with its interval
        for a, g in enumerate(ids):
            fraction[iv, g] = c["fraction"].values[a]
            low[iv, g], high[iv, g] = c["fraction_low"].values[a], c["fraction_high"].values[a]
            count[iv, g] = c["count"].values[a]
            motion[iv, g] = c["motion"].values[a]
            impact[iv, g] = c["impact_state"].values[a]
            irregular[iv, g] = c["irregular"].values[a]
            kv[iv, g] = c["kv_max"].values[a]
            px[iv, g], pv[iv, g] = c["poincare_x"].values[a], c["poincare_v"].values[a]
        lab = c["basin"].values
        mapping = np.array(ids + [-1], dtype=np.int64)
        basin[iv] = mapping[lab]
        failed[iv] = float(c["failed_fraction"].values)
    present = count > 0
    ds = xr.Dataset(
        {
            "fraction": ((parameter, "branch"), fraction, {"long_name": "basin fraction", "units": "1"}),
            "fraction_low": ((parameter, "branch"), low, {"long_name": f"lower end of the {CONFIDENCE:.0%} "
                                                                       "Wilson interval", "units": "1"}),
            "fraction_high": ((parameter, "branch"), high, {"long_name": f"upper end of the {CONFIDENCE:.0%} "
                                                                         "Wilson interval", "units": "1"}),
            "count": ((parameter, "branch"), count, {"long_name": "start states reaching the branch's attractor"}),
            "present": ((parameter, "branch"), present, {"long_name": "the census found the branch at this value"}),
            "motion": ((parameter, "branch", "pair"), motion, {"long_name": "motion n-p-q ('' where absent)"}),
            "impact_state": ((parameter, "branch", "pair"), impact, {"long_name": "impact state I (-1 where absent)"}),
            "irregular": ((parameter, "branch"), irregular, {"long_name": "no period within the limit"}),
            "kv_max": ((parameter, "branch", "pair"), kv, {"long_name": "K_vmax of the attractor", "units": "1"}),
            "poincare_x": ((parameter, "branch", "pair", "sample"), px, {"long_name": "sigma_n points: x",
                                                                         "units": "1"}),
            "poincare_v": ((parameter, "branch", "pair", "sample"), pv, {"long_name": "sigma_n points: dx/dtau",
                                                                         "units": "1"}),
            "failed_fraction": ((parameter,), failed, {"long_name": "share of start states that diverged",
                                                       "units": "1"}),
            "basin": ((parameter, "start"), basin, {"long_name": "branch reached from the start state (-1: diverged)"}),
        },
        coords={parameter: (parameter, vals, {"long_name": parameter, "units": "1"}), "branch": np.arange(G),
                "pair": pairs, "sample": np.arange(S), "start": np.arange(N)},
        attrs={**dataset_attrs(system), **config.as_attrs(), "kind": "basin_fractions", "parameter": parameter,
               "form": form, "samples": int(N), "match_tolerance": match_tolerance, "confidence": CONFIDENCE},
    )
    return ds
