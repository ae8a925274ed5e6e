"""The numpy side of the integration core: allocate, call the specialised kernel, wrap.

This is the only module that calls into geardyn.kernels; analysis and sweeps use the
results objects defined here. One kernel per gear train (see kernels/specialise.py)
serves every path: fixed or adaptive steps, one member or an ensemble, with or without
tangents (Lyapunov vector or the full monodromy matrix), with or without extremes.
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from geardyn.errors import GeardynInputError
from geardyn.kernels import arguments, warmup
from geardyn.kernels.arguments import Block, Controls, Outputs, Problem, Workspace
from geardyn.kernels.lanes import LANES, all_lanes, block_size, observed_rows, scan_layout
from geardyn.kernels.specialise import kernel_module
from geardyn.kernels.tableau import ADAPTIVE_METHODS, FIXED_METHODS, METHODS, ButcherTableau
from geardyn.model.codegen import GeneratedEquations, generate
from geardyn.model.compiled import CompiledSystem
from geardyn.threads import shared_pool

#: tableau names by their index in Controls.method
METHOD_NAMES = tuple(METHODS)

#: steps per forcing period are chosen so that h * omega_max <= this (RK4 accuracy)
DEFAULT_RESOLUTION = 0.2
MIN_STEPS_PER_PERIOD = 64
DIVERGENCE_LIMIT = arguments.DIVERGENCE_LIMIT
STATUS_OK, STATUS_DIVERGED, STATUS_MAX_STEPS, STATUS_STEP_UNDERFLOW = (
    arguments.OK, arguments.DIVERGED, arguments.MAX_STEPS, arguments.STEP_UNDERFLOW)
STATUS_NAMES = arguments.STATUS_NAMES
#: members per thread task at least (smaller tasks cost more in set-up than they gain)
MIN_TASK = 4
#: a parallel run is cut into up to this many tasks per thread, taken as threads come free
#: (about 0.1 ms of set-up a task)
TASKS_PER_THREAD = 8
#: a fixed-step task of at least this many members advances in blocks of LANES members in
#: lockstep (kernels/core/block.py: the step in lane form, vectorised across members);
#: smaller ones (single trajectories, continuation chains, shooting) keep the scalar
#: member loop, which needs no second compile. Both give the same numbers bit for bit, so
#: this changes no result, only speed and which entry compiles. A block computes only its
#: live groups of 4 lanes, so the break-even, measured on the locomotive (benchmarks/README.md,
#: sixteenth session), is 3 members with and without a tangent vector (2: 165 against
#: 140 ns a member-step, 3: 112 against 134)
LANE_MIN = 3
#: the same with one tangent vector per member (Lyapunov windows: 3 members 162 against 222 ns)
LANE_MIN_TANGENT = 3
#: the same for a train whose blocks step all their lanes (lanes.ALL_LANES_MAX_STATE), the
#: break-evens measured when every block did (7 members, 5-6 with the tangent vector)
LANE_MIN_ALL_LANES, LANE_MIN_ALL_LANES_TANGENT = 8, 6


#: scratch arrays start on a cache line: numpy aligns small arrays to 16 bytes only, and a
#: block's lane loops, vectorised 4 doubles wide, took 10 % longer on the locomotive
#: (rk4 lane step 44-45 against 40-41 ns, with the tangent 92-95 against 82) when their
#: buffers began 8 or 16 bytes past a 32-byte boundary; which one a thread got was chance
ALIGNMENT = 64


def aligned_zeros(shape, dtype=float) -> np.ndarray:
    """np.zeros(shape, dtype), its first element on an ALIGNMENT-byte boundary."""
    dtype = np.dtype(dtype)
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    nbytes = math.prod(shape) * dtype.itemsize
    raw = np.zeros(nbytes + ALIGNMENT, dtype=np.uint8)
    start = -raw.ctypes.data % ALIGNMENT
    return raw[start:start + nbytes].view(dtype).reshape(shape)


@dataclass(frozen=True)
class Settle:
    """Stop a member of a fixed-step run once its sigma_n points repeat: checked at the end
    of every `chunk`-th period from period `first` on, with the test of
    analysis.classify.settled_periods (periods up to `max_period`, within `tolerance`, over
    at least `compared` points, among the last 2 max_period + 2)."""

    chunk: int
    first: int
    max_period: int
    tolerance: float
    compared: int = 8

    def controls(self) -> dict:
        if self.chunk < 1:
            raise GeardynInputError("settle.chunk", self.chunk, "must be >= 1")
        return dict(settle_chunk=self.chunk, settle_from=self.first, settle_keep=2 * self.max_period + 2,
                    settle_max_period=self.max_period, settle_tolerance=self.tolerance,
                    settle_compared=self.compared)


def steps_per_period(omega: float, omega_max: float, resolution: float = DEFAULT_RESOLUTION,
                     minimum: int = MIN_STEPS_PER_PERIOD) -> int:
    """Steps per forcing period: resolves the fastest mode, a multiple of 4."""
    if not (omega > 0 and math.isfinite(omega)):
        raise GeardynInputError("omega", omega, "must be > 0")
    n = max(minimum, math.ceil(2 * math.pi * max(omega_max, omega) / (omega * resolution)))
    return int(4 * math.ceil(n / 4))


def phase_tables(tableau: ButcherTableau, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """cos, sin of omega*tau at every stage of every step in one period: (n_steps, stages)."""
    phase = 2 * math.pi * (np.arange(n_steps)[:, None] + tableau.c[None, :]) / n_steps
    return np.ascontiguousarray(np.cos(phase)), np.ascontiguousarray(np.sin(phase))


@dataclass
class FixedRun:
    """Output of one kernel call, arrays indexed (..., mesh, member)."""

    state: np.ndarray            # (n_state, M) final state
    tangent: np.ndarray          # (n_state, M) final unit tangent vector
    tau_end: np.ndarray          # (M,)
    section_x: np.ndarray        # (P + 1, nm, M) sigma_n at the start of each period and the end
    section_v: np.ndarray
    impacts_drive: np.ndarray    # (P, nm, M)
    impacts_back: np.ndarray
    kv_max: np.ndarray           # (P, nm, M)
    kv_min: np.ndarray
    log_growth: np.ndarray       # (P, M) log of tangent growth per period (with_tangent)
    status: np.ndarray           # (M,) STATUS_* code per member
    stats: dict                  # per-member arrays: accepted, rejected, events, rhs_evaluations, status,
    #                              settled (the period n after which a settling run stopped; 0: none)
    series_tau: np.ndarray | None = None   # (S, M)
    series_x: np.ndarray | None = None     # (S, nm, M)
    series_v: np.ndarray | None = None
    series_kv: np.ndarray | None = None
    crossings: dict = field(default_factory=dict)  # per member: arrays tau, mesh, side, direction, v
    monodromy: np.ndarray | None = None    # (n_state, n_state, M): d state(end) / d state(start)
    mesh_x_min: np.ndarray | None = None   # (nm, M) extremes over the run (extremes=True), and their times
    mesh_x_max: np.ndarray | None = None
    mesh_x_min_tau: np.ndarray | None = None
    mesh_x_max_tau: np.ndarray | None = None
    bearing_x_min: np.ndarray | None = None  # (nb, M)
    bearing_x_max: np.ndarray | None = None
    bearing_x_min_tau: np.ndarray | None = None
    bearing_x_max_tau: np.ndarray | None = None

    @property
    def diverged(self) -> np.ndarray:
        return self.status == STATUS_DIVERGED

    @property
    def status_names(self) -> np.ndarray:
        return np.array(STATUS_NAMES)[self.status]


Run = FixedRun


# ------------------------------------------------------------------ kernels per gear train
_equations_lock = threading.Lock()
_equations: dict[str, GeneratedEquations] = {}


_keys: dict[int, tuple[CompiledSystem, str]] = {}


def structure_key(system: CompiledSystem) -> str:
    """Hash of everything that shapes the generated equations (not the parameter column).

    Remembered per system object (sweeps call the kernel thousands of times with one)."""
    known = _keys.get(id(system))
    if known is not None and known[0] is system:
        return known[1]
    digest = hashlib.sha256(system.form.encode())
    for array in (system.bearing_coord, system.bearing_idx, system.bearing_val, system.G_idx, system.G_val,
                  system.B_idx, system.B_val, system.te_accel_coord):
        digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(str(np.shape(array)).encode())
    digest.update(repr(float(system.te_in_deformation)).encode())
    # the number of excitation harmonics shapes the generated equations
    digest.update(repr(tuple(system.harmonics)).encode())
    key = digest.hexdigest()
    if len(_keys) > 256:
        _keys.clear()
    _keys[id(system)] = (system, key)     # the reference keeps the id from being reused
    return key


def equations(system: CompiledSystem) -> GeneratedEquations:
    """The generated equations of a compiled system (generated once per structure)."""
    key = structure_key(system)
    with _equations_lock:
        if key not in _equations:
            _equations[key] = generate(system)
        return _equations[key]


_kernels: dict[str, object] = {}


def kernel(system: CompiledSystem):
    """The compiled core specialised for this system's structure (looked up once per structure)."""
    key = structure_key(system)
    module = _kernels.get(key)
    if module is None:
        module = _kernels.setdefault(key, kernel_module(equations(system)))
    return module


# ------------------------------------------------------------------ drivers
@lru_cache(maxsize=8)
def _method_arrays(name: str) -> dict:
    tableau = METHODS[name]
    stages = tableau.stages
    return dict(method=METHOD_NAMES.index(name), b=tableau.b, c=tableau.c,
                b_error=tableau.b_error if tableau.b_error is not None else np.zeros(stages),
                dense=tableau.dense if tableau.dense is not None else np.zeros((0, 1)),
                fsal=tableau.fsal, error_exponent=tableau.error_exponent)


def _controls(tableau: ButcherTableau, **kw) -> Controls:
    stages = tableau.stages
    values = dict(**_method_arrays(tableau.name), adaptive=False, n_periods=0, n_steps=1, table_cos=np.ones((1, stages)),
                  table_sin=np.zeros((1, stages)), rtol=1e-9, atol=1e-11, h0=0.0, fixed_steps=0,
                  locate_events=False, max_steps=0, series_stride=0, samples_per_period=0, renormalise=False,
                  track_extremes=False, settle_chunk=0, settle_from=0, settle_keep=0, settle_max_period=0,
                  settle_tolerance=0.0, settle_compared=0)
    values.update(kw)
    for name in ("method", "n_periods", "n_steps", "fixed_steps", "max_steps", "series_stride", "samples_per_period",
                 "settle_chunk", "settle_from", "settle_keep", "settle_max_period", "settle_compared"):
        values[name] = int(values[name])
    for name in ("rtol", "atol", "h0", "error_exponent", "settle_tolerance"):
        values[name] = float(values[name])
    for name in ("fsal", "adaptive", "locate_events", "renormalise", "track_extremes"):
        values[name] = bool(values[name])
    return Controls(**values)


def _outputs(system: CompiledSystem, M: int, P: int, n_series: int, capacity: int, extremes: bool) -> Outputs:
    nm, nb = system.n_mesh, len(system.bearing_coord)
    n_ext = nm + nb if extremes else 0
    cap = max(int(capacity), 0)      # none: no crossing is placed (the kernels locate only those kept)
    return Outputs(
        section_x=np.full((P + 1, nm, M), np.nan), section_v=np.full((P + 1, nm, M), np.nan),
        impacts_drive=np.zeros((P, nm, M), dtype=np.int32), impacts_back=np.zeros((P, nm, M), dtype=np.int32),
        kv_max=np.full((max(P, 1), nm, M), -np.inf), kv_min=np.full((max(P, 1), nm, M), np.inf),
        log_growth=np.zeros((max(P, 1), M)),
        series_x=np.full((n_series, nm, M), np.nan), series_v=np.full((n_series, nm, M), np.nan),
        series_kv=np.full((n_series, nm, M), np.nan),
        cross_tau=np.zeros((cap, M)), cross_mesh=np.zeros((cap, M), dtype=np.int64),
        cross_side=np.zeros((cap, M), dtype=np.int64), cross_dir=np.zeros((cap, M), dtype=np.int64),
        cross_v=np.zeros((cap, M)), cross_count=np.zeros(M, dtype=np.int64),
        extreme_min=np.full((n_ext, M), np.inf), extreme_max=np.full((n_ext, M), -np.inf),
        extreme_min_tau=np.full((n_ext, M), np.nan), extreme_max_tau=np.full((n_ext, M), np.nan),
        stats=np.zeros((arguments.N_STATS, M), dtype=np.int64))


def thread_count() -> int:
    """Threads a parallel run uses: one per core this process may run on."""
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1), 1)


_local = threading.local()


def _workspace(system: CompiledSystem, problem: Problem, controls: Controls, block: bool = False):
    """Scratch arrays for one task, kept per thread and shape (nothing in them outlives a
    member, or a block); block: the lane path's Block instead of the Workspace."""
    shape = (system.n_coord, system.n_mesh, len(system.bearing_coord), problem.par.shape[0],
             problem.tangent.shape[0], len(controls.b), block)
    cache = getattr(_local, "workspaces", None)
    if cache is None:
        cache = _local.workspaces = {}
    if shape not in cache:
        if len(cache) > 32:
            cache.clear()
        cache[shape] = (_new_block if block else _new_workspace)(system, problem, controls)
    return cache[shape]


def _new_workspace(system: CompiledSystem, problem: Problem, controls: Controls) -> Workspace:
    zeros = aligned_zeros
    n, stages = 2 * system.n_coord, len(controls.b)
    nm, nb = system.n_mesh, len(system.bearing_coord)
    n_tan, n_obs, n_sw = problem.tangent.shape[0], 3 * nm + 2 * nb, 2 * (nm + nb)
    vectors = {name: zeros(n) for name in ("y", "f", "y1", "f1", "z_tmp", "f_tmp")}
    # Z[i]: stage i's state (embedded pairs), then its contacts (with a tangent; kernels/stages.py)
    return Workspace(p=zeros(problem.par.shape[0]), K=zeros((stages, n)), Z=zeros((stages, n + nm + nb)),
                     cw=zeros(stages), sw=zeros(stages), W=zeros((n_tan, n)), W1=zeros((n_tan, n)),
                     obs0=zeros(n_obs), obs1=zeros(n_obs), obs_tmp=zeros(n_obs),
                     side=zeros(n_sw, dtype=np.int64), surface_position=zeros(n_sw, dtype=np.int64),
                     surface_rate=zeros(n_sw, dtype=np.int64), surface_level=zeros(n_sw),
                     surface_tol=zeros(n_sw), recent_tau=zeros(2), recent_kv=zeros((2, nm)),
                     recent_kink=zeros(nm, dtype=np.bool_), engaged=zeros(nm + nb), **vectors)


def _new_block(system: CompiledSystem, problem: Problem, controls: Controls) -> Block:
    """Scratch of one block of LANES members (kernels/core/block.py)."""
    zeros = aligned_zeros
    nm, nb = system.n_mesh, len(system.bearing_coord)
    n_rows, n_sw, eq = problem.par.shape[0], 2 * (nm + nb), equations(system)
    return Block(S=zeros(block_size(eq, METHODS)), P=zeros(n_rows * LANES), OB=zeros(2 * observed_rows(eq) * LANES),
                 kv_max=zeros(nm * LANES), kv_min=zeros(nm * LANES), kv_old=zeros(nm * LANES),
                 p_rows=zeros((LANES, n_rows)), member=zeros(LANES, dtype=np.int64), period=zeros(LANES),
                 tau_old=zeros(LANES), tau_mid=zeros(LANES),
                 evaluations=zeros(LANES, dtype=np.int64), side=zeros((LANES, n_sw), dtype=np.int64),
                 surface_position=zeros((LANES, n_sw), dtype=np.int64),
                 surface_rate=zeros((LANES, n_sw), dtype=np.int64), surface_level=zeros((LANES, n_sw)),
                 surface_tol=zeros((LANES, n_sw)), SC=zeros(scan_layout(eq)["size"]),
                 turning=zeros(LANES, dtype=np.bool_), crossed=zeros(LANES, dtype=np.bool_))


def lane_min(system: CompiledSystem, tangent: bool) -> int:
    """The fewest members of a fixed-step task that take the block path (LANE_MIN ...)."""
    if all_lanes(2 * system.n_coord):
        return LANE_MIN_ALL_LANES_TANGENT if tangent else LANE_MIN_ALL_LANES
    return LANE_MIN_TANGENT if tangent else LANE_MIN


def _in_blocks(system: CompiledSystem, problem: Problem, controls: Controls, members: int) -> bool:
    """Whether a task of `members` members takes the block path (kernels/core/block.py)."""
    return (not controls.adaptive and problem.tangent.shape[0] <= 1 and not controls.track_extremes
            and controls.n_periods > 0 and members >= lane_min(system, problem.tangent.shape[0] == 1))


def block_split(members: int, smallest: int) -> int:
    """How many of a block-path task's members go in blocks: all but a last partial block
    of fewer than `smallest` (LANE_MIN) members, which the member loop takes instead (a
    block of one or two members costs more per member than the member loop)."""
    remainder = members % LANES
    return members - remainder if 0 < remainder < smallest else members


def _task(system, problem, controls, outputs, mesh_sign, lo, hi, cached) -> None:
    """Members lo..hi-1 on the calling thread: the block entry or the member loop of the
    tableau (kernels/core/block.py, drive.py; each compiles on its first call), or both:
    blocks for whole blocks, the member loop for a short remainder (`block_split`)."""
    module, name = kernel(system), METHOD_NAMES[controls.method]
    ws = _workspace(system, problem, controls) if cached else _new_workspace(system, problem, controls)
    split = lo
    if _in_blocks(system, problem, controls, hi - lo):
        split = lo + block_split(hi - lo, lane_min(system, problem.tangent.shape[0] == 1))
        bs = _workspace(system, problem, controls, block=True) if cached else _new_block(system, problem, controls)
        entry = f"integrate_blocks_{name}{'_tangent' if problem.tangent.shape[0] else ''}"
        _call(module, entry, (problem, controls, outputs, ws, bs, mesh_sign, lo, split))
    if split < hi:
        _call(module, f"integrate_members_{name}", (problem, controls, outputs, ws, mesh_sign, split, hi))


def _call(module, entry: str, args: tuple) -> None:
    warmup.prepare(module, entry, args, thread_count)    # a first compile: the step in a second process
    getattr(module, entry)(*args)


def _run_kernel(system: CompiledSystem, problem: Problem, controls: Controls, outputs: Outputs,
                parallel: bool, min_task: int) -> None:
    """Members in contiguous ranges; when parallel, more ranges than cores, taken by the
    cores as they come free (same numbers either way)."""
    mesh_sign = np.ascontiguousarray(system.mesh_sign, dtype=float)
    M = problem.state.shape[1]
    bounds = task_bounds(M, thread_count() if parallel else 1, max(min_task, 1),
                         _in_blocks(system, problem, controls, min(M, LANES)))
    if len(bounds) <= 2:
        _task(system, problem, controls, outputs, mesh_sign, 0, M, True)
        return
    # the calling thread takes tasks too: it would otherwise sleep through the run, and on
    # a virtual machine waking a sleeping core costs up to a millisecond at each end
    tasks = zip(bounds[:-1].tolist(), bounds[1:].tolist())
    taking = threading.Lock()

    def take_tasks() -> None:
        while True:
            with taking:
                lo_hi = next(tasks, None)
            if lo_hi is None:
                return
            _task(system, problem, controls, outputs, mesh_sign, *lo_hi, True)

    # the pool's threads keep their workspaces (thread-local), as the calling thread does
    pool = shared_pool("geardyn-kernel", thread_count())
    helpers = [pool.submit(take_tasks) for _ in range(min(thread_count(), len(bounds) - 1) - 1)]
    try:
        take_tasks()
    finally:
        for helper in helpers:       # every task has ended before the outputs are read
            helper.result()


def task_bounds(members: int, threads: int, min_task: int, in_blocks: bool) -> np.ndarray:
    """Where the tasks of a run begin and end: [0, ..., members].

    One task per thread would leave a core idle as soon as its members turn out cheaper
    than the other's (an omega sweep's impacting members cost more than its quiet ones),
    so a parallel run is cut into up to TASKS_PER_THREAD tasks per thread, and the pool's
    threads take them as they come free. Every task but the last holds at least min_task
    members; a block-path run is cut at whole blocks, so every task but the last is made
    of full blocks (the last holds what remains). The larger tasks come first (a task one
    unit larger than the rest, taken last, would leave the other cores idle while it
    runs), so the cores finish within about one unit of each other."""
    if threads <= 1 or members < 2 * min_task:
        return np.array([0, members])
    unit = LANES if in_blocks else min_task
    units = -(-members // unit)
    n_tasks = min(units, TASKS_PER_THREAD * threads)
    if n_tasks <= 1:
        return np.array([0, members])
    smaller, larger = divmod(units, n_tasks)
    sizes = np.full(n_tasks, smaller)
    sizes[:larger] += 1
    return np.minimum(np.concatenate(([0], np.cumsum(sizes))) * unit, members)


def _problem(system, parameters, state, tau0, tangent_vectors, periods) -> Problem:
    par = np.ascontiguousarray(parameters, dtype=float)
    Y = np.array(state, dtype=float, order="C", copy=True)
    if Y.ndim != 2 or Y.shape[0] != 2 * system.n_coord:
        raise GeardynInputError("state", Y.shape, f"must have {2 * system.n_coord} rows")
    M = Y.shape[1]
    if par.shape != (system.layout.n_rows, M):
        raise GeardynInputError("parameters", par.shape, f"must be ({system.layout.n_rows}, {M})")
    tau0 = np.zeros(M) if tau0 is None else np.ascontiguousarray(np.broadcast_to(tau0, (M,)), dtype=float)
    return Problem(Y, np.ascontiguousarray(tangent_vectors, dtype=float), par, equations(system).coefficients, tau0,
                   np.ascontiguousarray(np.broadcast_to(periods, (M,)), dtype=np.int64))


def _member_periods(n_periods, M: int) -> np.ndarray:
    """Forcing periods per member: one count for all, or one per member (each at least 1)."""
    if np.ndim(n_periods) == 0:
        if int(n_periods) < 0:
            raise GeardynInputError("n_periods", n_periods, "must be >= 0")
        return np.full(M, int(n_periods), dtype=np.int64)
    periods = np.asarray(n_periods)
    if periods.shape != (M,) or not np.issubdtype(periods.dtype, np.integer) or (M and periods.min() < 1):
        raise GeardynInputError("n_periods", periods.tolist() if periods.size < 8 else periods.shape,
                                f"must be one count, or {M} integers >= 1 (one per member)")
    return periods.astype(np.int64)


def _tangents(n_state: int, M: int, tangent, with_tangent: bool, monodromy: bool) -> np.ndarray:
    if monodromy:
        return np.repeat(np.eye(n_state)[:, :, None], M, axis=2)
    if with_tangent:
        T = np.array(tangent if tangent is not None else default_tangent(n_state, M), dtype=float)
        return T[None, :, :]
    return np.zeros((0, n_state, M))


def _wrap(system, problem, outputs, P, tau_end, tangent, with_tangent, monodromy, extremes,
          series_tau=None, crossing_capacity=0) -> FixedRun:
    stats = outputs.stats
    names = ("accepted", "rejected", "events", "rhs_evaluations", "status", "settled")
    run = FixedRun(problem.state, problem.tangent[0] if with_tangent else tangent, tau_end, outputs.section_x,
                   outputs.section_v, outputs.impacts_drive, outputs.impacts_back, outputs.kv_max[:P],
                   outputs.kv_min[:P], outputs.log_growth[:P], stats[arguments.STATUS].copy(),
                   {n: stats[i].copy() for i, n in enumerate(names)})
    if series_tau is not None:
        run.series_tau = series_tau
        run.series_x, run.series_v, run.series_kv = outputs.series_x, outputs.series_v, outputs.series_kv
    if crossing_capacity > 0:
        run.crossings = _crossings_per_member(outputs.cross_tau, outputs.cross_mesh, outputs.cross_side,
                                              outputs.cross_dir, outputs.cross_v, outputs.cross_count)
    if monodromy:
        run.monodromy = np.ascontiguousarray(problem.tangent.transpose(1, 0, 2))
    if extremes:
        nm = system.n_mesh
        run.mesh_x_min, run.mesh_x_max = outputs.extreme_min[:nm], outputs.extreme_max[:nm]
        run.mesh_x_min_tau, run.mesh_x_max_tau = outputs.extreme_min_tau[:nm], outputs.extreme_max_tau[:nm]
        run.bearing_x_min, run.bearing_x_max = outputs.extreme_min[nm:], outputs.extreme_max[nm:]
        run.bearing_x_min_tau, run.bearing_x_max_tau = outputs.extreme_min_tau[nm:], outputs.extreme_max_tau[nm:]
    return run


def run_fixed(system: CompiledSystem, parameters: np.ndarray, state: np.ndarray, n_periods: int,
              n_steps: int, *, method: str = "rk4", tau0: np.ndarray | None = None,
              tangent: np.ndarray | None = None, with_tangent: bool = False, series_stride: int = 0,
              crossing_capacity: int = 0, block: int = MIN_TASK, parallel: bool = False,
              extremes: bool = False, settle: Settle | None = None) -> FixedRun:
    """Integrate an ensemble over n_periods forcing periods with n_steps fixed steps each.

    n_periods: one count for every member, or one per member (M,): the outputs then have the
    longest member's periods, and member m's fields past its own count keep their initial
    values (NaN sections, zero impacts, infinite K_v extremes); each member's numbers are
    those of a run of its own count.
    parameters: (n_rows, M) per-member parameter columns; state: (2 n_coord, M).
    with_tangent: integrate the variational equations for one tangent vector per member
    (`tangent`, default a fixed generic vector), renormalised every period; `log_growth`
    is the log of its growth per period (the largest Lyapunov exponent's samples).
    series_stride > 0: record x, v, K_v every that many steps. crossing_capacity > 0:
    keep that many section crossings per member. extremes: every mesh deformation's and
    bearing coordinate's extremes over the run, with their times. settle: stop each member
    once its sigma_n points repeat (`Settle`); `stats["settled"]` is then the period found
    (0: none) and `stats["accepted"] // n_steps` the periods run.
    parallel: spread the members over the cores (threads, each at least `block` members);
    otherwise run on the calling thread with the GIL released, for executors that
    parallelise over tasks. Neither changes a number: members are integrated independently.
    """
    if method not in FIXED_METHODS:
        raise GeardynInputError("method", method, f"fixed-step methods are {', '.join(FIXED_METHODS)}")
    if int(n_steps) < 1:
        raise GeardynInputError("n_steps", n_steps, "must be >= 1")
    tableau = FIXED_METHODS[method]
    n_state = 2 * system.n_coord
    M = np.shape(state)[1]
    T = _tangents(n_state, M, tangent, with_tangent, False)
    periods = _member_periods(n_periods, M)
    problem = _problem(system, parameters, state, tau0, T, periods)
    # the outputs' periods: the longest member's
    P = int(n_periods) if np.ndim(n_periods) == 0 else int(periods.max(initial=0))
    cos_t, sin_t = _phase_tables(method, int(n_steps))
    stride = int(series_stride)
    n_series = (P * n_steps) // stride + 1 if stride > 0 else 1
    controls = _controls(tableau, n_periods=P, n_steps=n_steps, table_cos=cos_t, table_sin=sin_t,
                         series_stride=stride, renormalise=with_tangent, track_extremes=extremes,
                         **(settle.controls() if settle is not None else {}))
    outputs = _outputs(system, M, P, n_series, crossing_capacity, extremes)
    _run_kernel(system, problem, controls, outputs, parallel, block)
    h = 2 * math.pi / (problem.par[0] * n_steps)
    series_tau = None
    if stride > 0:
        series_tau = problem.tau0[None, :] + np.arange(n_series)[:, None] * stride * h[None, :]
    plain_tangent = None if with_tangent else np.array(tangent if tangent is not None
                                                       else default_tangent(n_state, M), dtype=float)
    return _wrap(system, problem, outputs, P, problem.tau0 + periods * n_steps * h, plain_tangent, with_tangent, False,
                 extremes, series_tau, crossing_capacity)


@lru_cache(maxsize=64)
def _phase_tables(method: str, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """phase_tables of a fixed-step method, computed once per (method, n_steps); read only by the kernel."""
    return phase_tables(FIXED_METHODS[method], n_steps)


def default_tangent(n_state: int, n_members: int) -> np.ndarray:
    """A fixed, generic unit tangent vector (deterministic on every executor)."""
    return np.repeat(_unit_tangent(n_state)[:, None], n_members, axis=1)


@lru_cache(maxsize=16)
def _unit_tangent(n_state: int) -> np.ndarray:
    v = np.cos(np.arange(1, n_state + 1) * 1.2345)
    return v / np.linalg.norm(v)


def run_adaptive(system: CompiledSystem, parameters: np.ndarray, state: np.ndarray, n_periods: int, *,
                 rtol: float = 1e-9, atol: float = 1e-11, locate_events: bool = True,
                 tau0: np.ndarray | None = None, samples_per_period: int = 0, crossing_capacity: int = 0,
                 max_steps: int | None = None, steps_per_period: int = 0, h0: float | None = None,
                 tangent: np.ndarray | None = None, with_tangent: bool = False, monodromy: bool = False,
                 extremes: bool = False, method: str = "dopri5", parallel: bool = False) -> FixedRun:
    """Integrate an ensemble over n_periods forcing periods with an embedded adaptive method.

    Same inputs and result as run_fixed, plus `run.stats`: per-member arrays accepted,
    rejected, events, rhs_evaluations, status. tau0 (default 0) must be a multiple of
    each member's forcing period. With locate_events every step that would cross a
    clearance surface is redone to end on it (full order); without, steps cross the kinks
    of the dead zone. steps_per_period > 0 switches error control off: steps of
    T / steps_per_period (clipped to period ends and events), for convergence studies.
    samples_per_period > 0 adds a uniform series (dense output) every T / samples_per_period.
    max_steps: step attempts per member (default 20000 per period).
    with_tangent: a renormalised tangent vector as in run_fixed (Lyapunov).
    monodromy: the Jacobian of the final state with respect to the initial state,
    `run.monodromy` (n_state, n_state, M), from the variational equations integrated over
    the same steps; the steps end on the clearance surfaces, where the Jacobian switches
    (the field is continuous there, so a transversal crossing needs no saltation term).
    """
    if method not in ADAPTIVE_METHODS:
        raise GeardynInputError("method", method, f"adaptive methods are {', '.join(ADAPTIVE_METHODS)}")
    if with_tangent and monodromy:
        raise GeardynInputError("monodromy", True, "cannot be combined with with_tangent")
    tableau = ADAPTIVE_METHODS[method]
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (value > 0 and math.isfinite(value)):
            raise GeardynInputError(name, value, "must be > 0")
    n_state = 2 * system.n_coord
    M = np.shape(state)[1]
    T = _tangents(n_state, M, tangent, with_tangent, monodromy)
    problem = _problem(system, parameters, state, tau0, T, int(n_periods))
    period = 2 * math.pi / problem.par[0]
    cycles = problem.tau0 / period
    if np.any(np.abs(cycles - np.round(cycles)) > 1e-9 * np.maximum(1.0, np.abs(cycles))):
        raise GeardynInputError("tau0", problem.tau0, "must be a multiple of the forcing period 2 pi / omega")
    P = int(n_periods)
    spp = int(samples_per_period)
    n_series = P * spp + 1 if spp > 0 else 1
    controls = _controls(tableau, adaptive=True, n_periods=P, rtol=rtol, atol=atol, h0=h0 or 0.0,
                         fixed_steps=steps_per_period, locate_events=locate_events,
                         max_steps=20000 * max(P, 1) if max_steps is None else max_steps,
                         samples_per_period=spp, renormalise=with_tangent, track_extremes=extremes)
    outputs = _outputs(system, M, P, n_series, crossing_capacity, extremes)
    _run_kernel(system, problem, controls, outputs, parallel, 1)
    series_tau = None
    if spp > 0:
        series_tau = problem.tau0[None, :] + np.arange(n_series)[:, None] * (period / spp)[None, :]
    plain_tangent = None if (with_tangent or monodromy) else np.array(
        tangent if tangent is not None else default_tangent(n_state, M), dtype=float)
    if monodromy:
        plain_tangent = np.array(default_tangent(n_state, M))
    return _wrap(system, problem, outputs, P, problem.tau0 + P * period, plain_tangent, with_tangent, monodromy,
                 extremes, series_tau, crossing_capacity)


def _crossings_per_member(tau, mesh, side, direction, v, count) -> dict:
    """Member index -> its recorded crossings; `overflow` when the buffer was too small."""
    cap = tau.shape[0]
    out = {}
    for m in range(tau.shape[1]):
        c = min(int(count[m]), cap)
        out[m] = dict(tau=tau[:c, m].copy(), mesh=mesh[:c, m].copy(), side=side[:c, m].copy(),
                      direction=direction[:c, m].copy(), v=v[:c, m].copy(), overflow=int(count[m]) > cap)
    return out
