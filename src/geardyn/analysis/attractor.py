"""Settle parameter points onto their attractors and classify them.

For an ensemble of points (each with its own parameter column and initial state):
run the transient in chunks of forcing periods until the sigma_n points repeat with
some period n (early termination) or the transient limit is reached; then record a
window (a few response periods if periodic, 2 x max_period periods otherwise) with
the tangent vector for the Lyapunov exponent, and classify every mesh.
Members never interact, so a point's result does not depend on its ensemble.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, asdict
from types import SimpleNamespace

import numpy as np

from geardyn.analysis.classify import (DEFAULT_LYAPUNOV_TOLERANCE, DEFAULT_MAX_PERIOD,
                                       DEFAULT_PERIOD_TOLERANCE, detect_periods, impacts_per_period,
                                       motion_of, settled_periods)
from geardyn.analysis.lyapunov import from_log_growth
from geardyn.errors import GeardynInputError
from geardyn import integrate
from geardyn.integrate import Settle, run_adaptive, run_fixed, steps_per_period
from geardyn.model.compiled import CompiledSystem
from geardyn.options import SolverConfig, SolverOptions  # noqa: F401  (SolverConfig: deprecated alias)
from geardyn.schema import Motion, MotionKind, Status

#: fixed-step transients settle inside the kernel (`_settle_in_kernel`); False: chunk by chunk
#: in Python, the same test on the same points (what the tests compare the kernel with)
SETTLE_IN_KERNEL = True
#: ... for at most this many members at once (a map's row groups, a census batch). In the
#: kernel a block packs out its settled members and steps only its live groups of 4 lanes;
#: chunk by chunk, the members still settling are packed into full blocks again after
#: every chunk, with a call and a test in Python per chunk. In the kernel was faster for
#: these sizes (a 151 x 52 map in row groups of 26: 20.1-21.2 against 23.2-24.0 s of CPU;
#: a 3000-start census in batches of 64: 3.6-4.0 against 4.3-4.5 s, benchmarks/README.md)
SETTLE_IN_KERNEL_MAX_MEMBERS = 64
#: fixed-step windows of shorter lengths ride in the spare lanes of longer ones' blocks
#: (`_recorded_windows`); False: one call per length, the same numbers (what the tests
#: compare with)
RECORD_IN_SPARE_LANES = True


def member_status(run) -> np.ndarray:
    """Status code (schema.Status) of every member of an integrator run, shape (M,).

    The integrator reports it per member (integrate.STATUS_*, the same codes as Status).
    """
    return np.asarray(run.status, dtype=int).copy()


@dataclass
class PointResult:
    """Classification of one parameter point (arrays over meshes)."""

    status: str                      # a schema.Status label: "ok", "diverged", "not_settled", ...
    motions: list                    # schema.Motion per mesh
    lyapunov: float
    kv_max: np.ndarray
    kv_min: np.ndarray
    poincare_x: np.ndarray           # (nm, samples), NaN-padded
    poincare_v: np.ndarray
    transient_periods: int
    record_periods: int
    steps_per_period: int
    final_state: np.ndarray = field(repr=False)

    @property
    def failed(self) -> bool:
        return Status.from_name(self.status).failed

    @property
    def period(self) -> np.ndarray:
        return np.array([m.period for m in self.motions], dtype=int)

    @property
    def impacts_drive(self) -> np.ndarray:
        return np.array([m.impacts_drive for m in self.motions], dtype=int)

    @property
    def impacts_back(self) -> np.ndarray:
        return np.array([m.impacts_back for m in self.motions], dtype=int)

    @property
    def impact_state(self) -> np.ndarray:
        return np.array([m.impact_state for m in self.motions], dtype=int)

    @property
    def motion(self) -> list:
        return [m.npq for m in self.motions]

    @property
    def motion_nti(self) -> list:
        return [m.nti for m in self.motions]

    @property
    def motion_kind(self) -> list:
        return [m.kind.value for m in self.motions]

    @classmethod
    def failed_point(cls, status: Status, n_mesh: int, samples: int, state: np.ndarray, n_steps: int,
                     transient: int) -> "PointResult":
        """A point whose run did not complete: no classification, NaN loads and sections."""
        batch = PointBatch.empty(1, n_mesh, samples, np.asarray(state).shape[0])
        batch.set_failed(0, status, state, n_steps, transient)
        return batch.point(0)


@dataclass
class PointBatch:
    """The settled points of an ensemble as arrays over its members (member first): for
    every member what a PointResult holds for one point.

    Settling fills one batch for all its members in array operations
    (`settle_batch`); a map's row group takes a batch whole into its rows' arrays
    (`sweeps.results.RowBlock`), so a point never becomes an object of its own there.
    """

    status: list                     # a schema.Status label per member
    motions: list                    # per member, a schema.Motion per mesh
    lyapunov: np.ndarray             # (M,)
    kv_max: np.ndarray               # (M, nm)
    kv_min: np.ndarray
    poincare_x: np.ndarray           # (M, nm, samples), NaN-padded
    poincare_v: np.ndarray
    transient_periods: np.ndarray    # (M,) int
    record_periods: np.ndarray
    steps_per_period: np.ndarray
    final_state: np.ndarray          # (M, n_state)

    @classmethod
    def empty(cls, members: int, n_mesh: int, samples: int, n_state: int) -> "PointBatch":
        """A batch for `members` points, every field to be set (NaN, zero, None until then)."""
        M = int(members)
        return cls([None] * M, [None] * M, np.full(M, np.nan), np.full((M, n_mesh), np.nan),
                   np.full((M, n_mesh), np.nan), np.full((M, n_mesh, samples), np.nan),
                   np.full((M, n_mesh, samples), np.nan), np.zeros(M, dtype=np.int64), np.zeros(M, dtype=np.int64),
                   np.zeros(M, dtype=np.int64), np.full((M, n_state), np.nan))

    @classmethod
    def from_points(cls, points) -> "PointBatch":
        """The batch of a sequence of PointResult (at least one), in its order."""
        points = list(points)
        return cls([r.status for r in points], [list(r.motions) for r in points],
                   np.array([r.lyapunov for r in points], dtype=float), np.stack([r.kv_max for r in points]),
                   np.stack([r.kv_min for r in points]), np.stack([r.poincare_x for r in points]),
                   np.stack([r.poincare_v for r in points]),
                   np.array([r.transient_periods for r in points], dtype=np.int64),
                   np.array([r.record_periods for r in points], dtype=np.int64),
                   np.array([r.steps_per_period for r in points], dtype=np.int64),
                   np.stack([r.final_state for r in points]))

    def __len__(self) -> int:
        return len(self.status)

    @property
    def failed(self) -> np.ndarray:
        """(M,) bool: the members whose run did not complete."""
        return np.array([Status.from_name(label).failed for label in self.status], dtype=bool)

    def set_failed(self, m: int, status: Status, state: np.ndarray, n_steps: int, transient: int) -> None:
        """Member m did not complete (PointResult.failed_point): no classification, NaN
        loads and sections."""
        status = Status(status)
        self.status[m] = status.label
        self.motions[m] = [Motion.failed(status)] * self.kv_max.shape[1]
        self.lyapunov[m] = np.nan
        for values in (self.kv_max, self.kv_min, self.poincare_x, self.poincare_v):
            values[m] = np.nan
        self.transient_periods[m], self.record_periods[m], self.steps_per_period[m] = transient, 0, n_steps
        self.final_state[m] = state

    def point(self, m: int) -> PointResult:
        """Member m as a PointResult of its own (copies: it does not keep the batch alive)."""
        return PointResult(status=self.status[m], motions=list(self.motions[m]), lyapunov=float(self.lyapunov[m]),
                           kv_max=self.kv_max[m].copy(), kv_min=self.kv_min[m].copy(),
                           poincare_x=self.poincare_x[m].copy(), poincare_v=self.poincare_v[m].copy(),
                           transient_periods=int(self.transient_periods[m]),
                           record_periods=int(self.record_periods[m]), steps_per_period=int(self.steps_per_period[m]),
                           final_state=self.final_state[m].copy())

    def points(self) -> list[PointResult]:
        return [self.point(m) for m in range(len(self))]

    def fields(self) -> dict[str, np.ndarray]:
        """The schema's point variables over the members: name -> array (M, ...) (per mesh:
        (M, nm); strings as object arrays of str), and ``final_state`` (M, n_state)."""
        M, nm = self.kv_max.shape
        table = [_motion_fields(motion) for row in self.motions for motion in row]
        numbers = np.array([entry[:4] for entry in table], dtype=np.int64).reshape(M, nm, 4)
        labels = np.empty((M * nm, 3), dtype=object)
        labels[:] = [entry[4:] for entry in table]
        labels = labels.reshape(M, nm, 3)
        status = np.empty(M, dtype=object)
        status[:] = self.status
        out = {name: numbers[:, :, c] for c, name in enumerate(("period", "impacts_drive", "impacts_back",
                                                                 "impact_state"))}
        out.update(kv_max=self.kv_max, kv_min=self.kv_min, lyapunov=self.lyapunov,
                   transient_periods=self.transient_periods, record_periods=self.record_periods,
                   steps_per_period=self.steps_per_period)
        out.update({name: labels[:, :, c] for c, name in enumerate(("motion", "motion_nti", "motion_kind"))})
        out.update(status=status, poincare_x=self.poincare_x, poincare_v=self.poincare_v,
                   final_state=self.final_state)
        return out


@functools.lru_cache(maxsize=4096)
def _motion_fields(motion: Motion) -> tuple:
    """A Motion's stored numbers and labels (a few motions recur over a whole map)."""
    return (motion.period, motion.impacts_drive, motion.impacts_back, motion.impact_state, motion.npq,
            motion.nti, motion.kind.value)


def point_status(motions) -> Status:
    """Status of a completed point: not settled if any mesh has a stable motion without a period."""
    return Status.NOT_SETTLED if any(m.kind is MotionKind.LONG_PERIOD for m in motions) else Status.OK


def drive_flank_extremes(kv_max: np.ndarray, kv_min: np.ndarray, mesh_sign: np.ndarray):
    """Extremes of sign * K_v: the load on each mesh's drive flank counts positive.

    Meshes 13 and 14 of the locomotive carry their static load on x = -b, so their
    raw K_v = F/(Km b_c) is negative when loaded; K_vmax is the largest drive-flank load.
    """
    sign = np.asarray(mesh_sign, dtype=float)
    high = np.where(sign > 0, kv_max, -kv_min)
    low = np.where(sign > 0, kv_min, -kv_max)
    return high, low


def omega_max(system) -> float:
    """Fastest linear mode (dimensionless) of a DimensionlessSystem, for the step size."""
    return float(system.natural_frequencies().max())


def settle_points(compiled: CompiledSystem, columns: np.ndarray, states: np.ndarray, fastest_mode: float,
                  options: SolverOptions | None = None, *, form: str = "reduced",
                  lyapunov_of: str = "all") -> list[PointResult]:
    """Settle and classify every member (columns (n_rows, M), states (2 n_coord, M)).

    fastest_mode: the fastest linear mode of each member's system (scalar or (M,)); it
    sets that member's steps per period, so a member's numbers never depend on the others.
    options: SolverOptions (the sweep fields apply); form: coordinates of `compiled`,
    which decide whether a Lyapunov exponent is computed by default.
    lyapunov_of: ``"all"`` computes the exponent of every member (when it is computed at
    all); ``"irregular"`` only where the classification needs it: members found periodic
    while settling record their window without the tangent, and only those with a mesh
    without a period there record it again with the tangent (the same window from the
    same state, so every classification is that of ``"all"``); the periodic members'
    ``lyapunov`` is then NaN. The tangent roughly doubles a period's cost.
    """
    return settle_batch(compiled, columns, states, fastest_mode, options, form=form, lyapunov_of=lyapunov_of).points()


def settle_batch(compiled: CompiledSystem, columns: np.ndarray, states: np.ndarray, fastest_mode: float,
                 options: SolverOptions | None = None, *, form: str = "reduced",
                 lyapunov_of: str = "all") -> PointBatch:
    """`settle_points` as one PointBatch over the members (the same numbers)."""
    if lyapunov_of not in ("all", "irregular"):
        raise GeardynInputError("lyapunov_of", lyapunov_of, "must be 'all' or 'irregular'")
    options = SolverOptions() if options is None else options
    columns = np.asarray(columns, dtype=float)
    states = np.asarray(states, dtype=float)
    M = columns.shape[1]
    omegas = columns[0]
    fastest = np.broadcast_to(np.asarray(fastest_mode, dtype=float), omegas.shape)
    if options.adaptive:
        n_steps = np.zeros(M, dtype=int)
    elif options.steps_per_period:
        n_steps = np.full(M, int(options.steps_per_period))
    else:
        n_steps = np.array([steps_per_period(w, f, options.value("resolution"), options.value("min_steps"))
                            for w, f in zip(omegas, fastest)])
    batch = PointBatch.empty(M, compiled.n_mesh, options.value("samples"), states.shape[0])
    for N in np.unique(n_steps):
        members = np.flatnonzero(n_steps == N)
        _settle_group(compiled, columns[:, members], states[:, members], int(N), options, form,
                      lyapunov_of == "irregular", batch, members)
    return batch


def integrate_periods(cs: CompiledSystem, columns, states, periods, n_steps: int, options: SolverOptions,
                      with_tangent: bool = False):
    """One integrator call over whole forcing periods with the method of `options` (fixed
    steps: one count, or one per member)."""
    if options.adaptive:
        return run_adaptive(cs, columns, states, int(periods), rtol=options.value("rtol"),
                            atol=options.value("atol"), locate_events=options.value("locate_events"),
                            max_steps=options.max_steps, method=options.method)
    return run_fixed(cs, columns, states, periods, n_steps, method=options.method, with_tangent=with_tangent)


def _settle_group(cs: CompiledSystem, columns, states, n_steps, options: SolverOptions, form: str,
                  lazy_tangent: bool, batch: PointBatch, where: np.ndarray) -> None:
    """Settle and classify the members of `columns` (one step count): member m into
    batch member where[m]."""
    M = columns.shape[1]
    state = states.copy()
    done_transient = np.zeros(M, dtype=int)
    detected = np.zeros(M, dtype=int)
    failed = np.zeros(M, dtype=int)           # Status of members whose transient failed
    fixed_transient = options.transient
    if fixed_transient is not None:
        transient_max, chunk, early = fixed_transient, max(fixed_transient, 1), False
    else:
        transient_max, chunk, early = options.value("transient_max"), options.value("chunk"), \
            options.value("early_stop")
    if transient_max > 0 and M > 0:
        in_kernel = early and not options.adaptive and SETTLE_IN_KERNEL and M <= SETTLE_IN_KERNEL_MAX_MEMBERS
        settle = _settle_in_kernel if in_kernel else _settle_in_chunks
        settle(cs, columns, state, n_steps, options, transient_max, chunk, early, done_transient, detected, failed)
    if options.periods is not None:
        record = np.full(M, int(options.periods))
    else:
        record = np.where(detected > 0, np.maximum(options.value("record_min"), 2 * detected), options.record_max)
    lyapunov = options.lyapunov_for(form)
    for m in np.flatnonzero(failed):
        batch.set_failed(where[m], Status(failed[m]), state[:, m], n_steps, int(done_transient[m]))
    members = np.flatnonzero(failed == 0)
    plain = members[detected[members] > 0] if lyapunov and lazy_tangent else members[:0]
    tangent = np.setdiff1d(members, plain)
    # periodic while settling: the window without the tangent first; a mesh without a period
    # there (lambda decides its kind) or a failed run: again with the tangent
    again = []
    classified = SimpleNamespace(batch=batch, where=where, columns=columns, n_steps=n_steps, options=options,
                                 transients=done_transient)
    for R, group, run in _recorded_windows(cs, columns, state, plain, record, n_steps, options, False):
        recorded = _RecordedGroup(run, options, cs.mesh_sign)
        needs = (recorded.period == 0).any(axis=0) | (member_status(run) != Status.OK)
        _classify_run(classified, run, recorded, group[~needs], np.flatnonzero(~needs), False, R)
        again.append(group[needs])
    tangent = np.union1d(tangent, np.concatenate([plain[:0], *again]))
    for R, group, run in _recorded_windows(cs, columns, state, tangent, record, n_steps, options, lyapunov):
        _classify_run(classified, run, _RecordedGroup(run, options, cs.mesh_sign), group, np.arange(group.size),
                      lyapunov, R)


def _recorded_windows(cs: CompiledSystem, columns, state, members, record, n_steps, options: SolverOptions,
                      with_tangent: bool):
    """(R, the members recording R periods, their run) for every window length R of `members`:
    one kernel call per R, except that on fixed steps the spare lanes of a length's last
    block (integrate.LANES members in lockstep) take members of shorter windows, which
    stop and leave the block at their own R; every member's numbers are those of a call
    of its own R. A block for the few members of a long window
    would cost more than their scalar steps, so only lengths with enough members for the
    block path open blocks (integrate.lane_min)."""
    if members.size == 0:
        return
    smallest = integrate.lane_min(cs, with_tangent)
    for call in _window_calls(members, record, smallest, options.adaptive or not RECORD_IN_SPARE_LANES):
        periods = record[call]
        mixed = periods.min() < periods.max()
        run = integrate_periods(cs, columns[:, call], state[:, call], periods if mixed else int(periods[0]),
                                n_steps, options, with_tangent=with_tangent)
        for R in np.unique(periods)[::-1]:
            rows = np.flatnonzero(periods == R)
            yield int(R), call[rows], _window(run, rows, int(R)) if mixed else run


def _window_calls(members, record, smallest: int, one_length_per_call: bool) -> list[np.ndarray]:
    """The members of each recording call (see `_recorded_windows`), longer windows first;
    smallest: the fewest members that take the block path."""
    calls, spare = [], 0
    for R in np.unique(record[members])[::-1]:
        group = members[record[members] == R]
        if not one_length_per_call and spare:
            calls[-1] = np.concatenate([calls[-1], group[:spare]])
            spare, group = spare - min(spare, group.size), group[spare:]
        if group.size:
            calls.append(group)
            spare = -group.size % integrate.LANES if group.size >= smallest else 0
    return calls


def _window(run, rows, R: int) -> SimpleNamespace:
    """Members `rows` of a run with per-member periods, as a run of R periods of their own."""
    return SimpleNamespace(state=run.state[:, rows], status=run.status[rows],
                           section_x=run.section_x[:R + 1, :, rows], section_v=run.section_v[:R + 1, :, rows],
                           impacts_drive=run.impacts_drive[:R, :, rows], impacts_back=run.impacts_back[:R, :, rows],
                           kv_max=run.kv_max[:R, :, rows], kv_min=run.kv_min[:R, :, rows],
                           log_growth=run.log_growth[:R, rows])


def _settle_in_chunks(cs: CompiledSystem, columns, state, n_steps, options: SolverOptions, transient_max, chunk,
                      early, done_transient, detected, failed) -> None:
    """The transient chunk by chunk: after each chunk of periods (from transient_min on, with
    early), the members whose sigma_n points have settled stop, and the others run the next
    chunk together. Fills state, done_transient, detected, failed in place."""
    max_period, keep = options.max_period, 2 * options.max_period + 2
    transient_min, settle_tol = options.value("transient_min"), options.value("settle_tolerance")
    active = np.arange(columns.shape[1])
    # sigma_n points (x and v of all meshes) of the active members, (periods, member, 2 nm): the
    # active members have all run the same chunks, so their histories have one length
    G, blocks = _deformation_matrix(cs), _te_blocks(cs)
    history = np.stack([_features(cs, columns[:, m], state[:, m], G, blocks) for m in active])[None]
    while active.size:
        periods = chunk     # whole chunks: a transient_max that is not a multiple of chunk is rounded up
        run = integrate_periods(cs, columns[:, active], state[:, active], periods, n_steps, options)
        state[:, active] = run.state
        status = member_status(run)
        done_transient[active] += periods
        ok = status == Status.OK
        failed[active[~ok]] = status[~ok]
        points = np.concatenate([run.section_x[1:], run.section_v[1:]], axis=1).transpose(0, 2, 1)
        history = np.concatenate([history[:, ok], points[:, ok]], axis=0)[-keep:]
        active = active[ok]
        going = np.ones(active.size, dtype=bool)
        if early and active.size and done_transient[active[0]] >= transient_min:
            n = settled_periods(history, max_period, settle_tol)
            detected[active] = n
            going = n == 0
        going &= done_transient[active] < transient_max
        active, history = active[going], history[:, going]


def _settle_in_kernel(cs: CompiledSystem, columns, state, n_steps, options: SolverOptions, transient_max, chunk,
                      early, done_transient, detected, failed) -> None:
    """The transient of fixed-step members in one kernel call, each stopping at the end of
    the first chunk of periods (from transient_min on) where its sigma_n points have
    settled: the same test at the same period ends on the same points as the chunk by
    chunk loop `_settle_in_chunks` (adaptive runs keep that loop: their step size would
    start afresh at each chunk), without a call and a test in Python per chunk. Fills
    state, done_transient, detected, failed in place (early: always, for this one)."""
    periods = -(-transient_max // chunk) * chunk
    run = run_fixed(cs, columns, state, periods, n_steps, method=options.method,
                    settle=Settle(chunk, options.value("transient_min"), options.max_period,
                                  options.value("settle_tolerance")))
    state[:] = run.state
    status = member_status(run)
    ok = status == Status.OK
    ran = run.stats["accepted"] // n_steps
    # a member that failed has run the chunk it failed in (as chunk by chunk)
    done_transient[:] = np.where(ok, ran, np.minimum(-(-np.maximum(ran, 1) // chunk) * chunk, periods))
    detected[:] = np.where(ok, run.stats["settled"], 0)
    failed[~ok] = status[~ok]


def _classify_run(into, run, recorded, members, rows, lyapunov: bool, R: int) -> None:
    """Members `members` recorded over R periods in `run` at its columns `rows`, classified
    into their batch members (into: the batch, `where`, and the group's columns, step
    count, options and transients); array operations but for the Motions."""
    batch, where = into.batch, into.where
    status = member_status(run)[rows]
    ok = status == Status.OK
    for m, i, code in zip(members[~ok], rows[~ok], status[~ok]):
        batch.set_failed(where[m], Status(int(code)), run.state[:, i], into.n_steps, int(into.transients[m]))
    members, rows = members[ok], rows[ok]
    at = where[members]
    batch.kv_max[at] = recorded.kv_high[:, rows].T
    batch.kv_min[at] = recorded.kv_low[:, rows].T
    # the last sigma_n points of the window, NaN-padded
    K = run.section_x.shape[0]
    kept = min(batch.poincare_x.shape[2], K - 1)
    for into_points, sections in ((batch.poincare_x, run.section_x), (batch.poincare_v, run.section_v)):
        into_points[at, :, kept:] = np.nan
        into_points[at, :, :kept] = sections[K - kept:, :, rows].transpose(2, 1, 0)
    batch.final_state[at] = run.state[:, rows].T
    batch.transient_periods[at] = into.transients[members]
    batch.record_periods[at] = R
    batch.steps_per_period[at] = into.n_steps
    tolerance = into.options.lyapunov_tolerance
    for m, i, omega in zip(at.tolist(), rows.tolist(), into.columns[0, members].tolist()):
        lyap = from_log_growth(run.log_growth[:, i], 2 * math.pi / omega) if lyapunov else float("nan")
        motions = [motion_of(n, p, q, lyap, tolerance) for n, p, q in recorded.motion_numbers[i]]
        batch.lyapunov[m] = lyap
        batch.motions[m] = motions
        batch.status[m] = point_status(motions).label


class _RecordedGroup:
    """What `_classify_run` needs of every member of one recorded run, computed for all members
    in array operations (the same numbers as member by member: periods by `detect_periods`,
    impacts by `impacts_per_period`, extremes are exact)."""

    def __init__(self, run, options: SolverOptions, mesh_sign):
        K, nm, M = run.section_x.shape
        sections = np.stack([run.section_x, run.section_v], axis=3).reshape(K, nm * M, 2)
        self.period = detect_periods(sections, options.max_period, options.period_tolerance).reshape(nm, M)
        # every mesh's p and q at once, as plain ints for the Motions (_classify_run)
        drive, back = impacts_per_period(run.impacts_drive, run.impacts_back, self.period)
        self.motion_numbers = np.stack([self.period, drive, back], axis=2).transpose(1, 0, 2).tolist()
        sign = np.asarray(mesh_sign, dtype=float)[:, None]
        self.kv_high, self.kv_low = drive_flank_extremes(run.kv_max.max(axis=0), run.kv_min.min(axis=0), sign)


def _deformation_matrix(cs: CompiledSystem) -> np.ndarray:
    """G (n_mesh, n_coord): mesh deformations x = G q of the coordinates (without the TE)."""
    G = np.zeros((cs.n_mesh, cs.n_coord))
    for j in range(cs.n_mesh):
        np.add.at(G[j], cs.G_idx[j], cs.G_val[j])
    return G


def _te_blocks(cs: CompiledSystem):
    """Parameter-column slices (te_amplitude, phase_cos, phase_sin) of a one-harmonic TE, else None."""
    if cs.layout.n_te_harmonics != 1:
        return None
    return tuple(cs.layout.block(name) for name in ("te_amplitude", "phase_cos", "phase_sin"))


def _features(cs: CompiledSystem, column: np.ndarray, state: np.ndarray, G: np.ndarray | None = None,
              blocks=False) -> np.ndarray:
    """sigma_n features (x_j, v_j) of a state at a period start (phase 0).

    G, blocks: `_deformation_matrix(cs)` and `_te_blocks(cs)` when already at hand."""
    n = cs.n_coord
    if G is None:
        G = _deformation_matrix(cs)
    if blocks is False:
        blocks = _te_blocks(cs)
    if blocks is not None:
        amplitude, cos_block, sin_block = blocks
        e = cs.te_in_deformation * column[amplitude]
        pc, ps = column[cos_block], column[sin_block]
        x = G @ state[:n] - e * pc
        v = G @ state[n:] + e * column[0] * ps
        return np.concatenate([x, v])
    from geardyn.model.reduced import transmission_error

    e, rate = transmission_error(cs, column, 0.0)
    x = G @ state[:n] - cs.te_in_deformation * e
    v = G @ state[n:] + cs.te_in_deformation * rate
    return np.concatenate([x, v])

