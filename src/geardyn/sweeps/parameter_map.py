"""Two-parameter maps (paper Figs. 5-6): a continuation sweep along x for every value of y.

A *row* is one continuation chain along the x parameter (default omega) at a fixed
value of the y parameter (default b), swept up, down or both. Rows that share the x
schedule are integrated together as one ensemble (a ChainGroup: faster), and groups
run on an executor (local threads by default, or a Dask cluster). Members of an
ensemble never interact, so the numbers of a row depend only on the settings, never on
the group size, the executor or the order in which rows finish.

Every finished row goes straight into a Zarr store (see geardyn.sweeps.store): a map
killed at any moment resumes with `resume=True` / `--resume`, recomputing only the rows
that were not complete, and ends with the same store as an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from geardyn.errors import GeardynInputError, require_bool, require_callable, require_int
from geardyn.integrate import LANES
from geardyn.model.files import as_system
from geardyn.schema import DIRECTIONS  # noqa: F401  (re-exported for the CLI)
from geardyn.sizes import check_memory, map_bytes, map_store_bytes
from geardyn.sweeps.store import holds_store_lock
from geardyn.units import engineering_keywords

#: the paper's map (Fig. 5): omega in [0.1, 3.1] (301 values) x b in [0, 1] (31 values)
DEFAULT_AXES = {"omega": (0.1, 3.1, 301), "b": (0.0, 1.0, 31)}
#: most rows per group. Larger groups cost less CPU per point, past the kernel's 16
#: lanes: a point's transient ends when it settles, so a group's kernel calls shrink as
#: its points settle, and calls of fewer than 8 members leave the lanes. Measured on a
#: 151 x 101 map on 2 threads: 16 rows a group 51.8 s, 26 rows 40.5 s, 51 rows 39.8 s.
#: Not larger: a group's rows are written when it ends, and with one group per worker
#: all rows are written at the end while no core computes
MAX_GROUP = 32
#: with at least this many groups of whole blocks per worker, a map deals out contiguous
#: runs of neighbouring rows instead of stripes (`plan_groups`)
CONTIGUOUS_GROUPS_PER_WORKER = 3


def default_axes() -> dict[str, np.ndarray]:
    return {name: np.linspace(a, b, n) for name, (a, b, n) in DEFAULT_AXES.items()}


@dataclass
class RowTask:
    """One chain group of a map: the rows (iy, idir) it computes and how to label them."""

    group: object                      # ChainGroup
    slots: tuple                       # ((iy, idir), ...) one per chain
    descending: bool
    pairs: tuple
    task_id: int = 0
    topic: str | None = None           # Dask event topic for live progress


def compute_rows(task: RowTask, progress: Callable[[int], None] | None = None) -> list[dict]:
    """Run a task's chains; per chain a dict of arrays over x (ascending) for the store.

    At every x the points of all chains go into the rows' arrays as soon as they are
    settled (RowBlock), so a running group holds its rows as compact arrays, not one
    object per point."""
    from geardyn.sweeps.continuation import run_group
    from geardyn.sweeps.results import RowBlock

    n = len(task.group.values)
    block = RowBlock(len(task.slots), n, task.group.config.value("samples"))

    def sink(k, batch):
        block.put(n - 1 - k if task.descending else k, batch)

    run_group(task.group, progress, sink)
    return block.rows()


def _run_remote(task: RowTask) -> list[dict]:
    """Task function shipped to Dask workers: live progress as worker events."""
    callback = None
    if task.topic:
        try:
            from distributed import get_worker

            worker = get_worker()

            def callback(n, _w=worker, _t=task):
                _w.log_event(_t.topic, [_t.task_id, int(n)])
        except Exception:  # pragma: no cover - not on a worker
            callback = None
    return compute_rows(task, callback)


# ------------------------------------------------------------------------ settings
def _hex(values) -> list[str]:
    return [float(v).hex() for v in np.asarray(values, dtype=float).ravel()]


def system_digest(system) -> str:
    """sha256 of everything that defines the system: name, dimensionless and physical parameters."""
    from geardyn.model.describe import physical_rows

    doc = {"name": system.name,
           "params": {k: float(v).hex() for k, v in sorted(system.params.items())},
           "physical": {name: float(value).hex() for name, value, _, _ in physical_rows(system)},
           "coordinates": list(system.coordinate_labels), "meshes": list(system.mesh_labels)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _axis_summary(values: np.ndarray) -> str:
    digest = hashlib.sha256(json.dumps(_hex(values)).encode()).hexdigest()[:16]
    return f"{values.size} values from {float(values[0])!r} to {float(values[-1])!r} (sha256 {digest})"


def map_settings(system, x: str, xs: np.ndarray, y: str, ys: np.ndarray, direction: str, config, form: str) -> dict:
    """What fixes every number of a map; a store is only resumed with equal settings."""
    from geardyn import __version__
    from geardyn.sweeps.store import FORMAT

    settings = {"store_format": FORMAT, "geardyn_version": __version__, "system": system.name,
                "system_sha256": system_digest(system), "x_parameter": x, "x_values": _axis_summary(xs),
                "y_parameter": y, "y_values": _axis_summary(ys), "direction": direction, "form": form}
    settings.update({k: v for k, v in config.as_attrs(form).items()})
    return settings


# ------------------------------------------------------------------------ layout
def _per_pair_constants(system, x, xs, y, ys, form) -> dict:
    """backlash and mesh_sign, with the dims of the axes that change them."""
    def at(**p):
        cs = system.with_params(**p).compile(form)
        return np.asarray(cs.get("mesh_gap"), dtype=float), np.asarray(cs.mesh_sign, dtype=float)

    # omega is only the forcing frequency: one row of the parameter column, the rest of the compiled
    # system unchanged (continuation.run_group relies on that too), so one value stands for its axis
    along_x = [at(**{x: float(v), y: float(ys[0])}) for v in (xs[:1] if x == "omega" else xs)]
    along_y = [at(**{x: float(xs[0]), y: float(v)}) for v in (ys[:1] if y == "omega" else ys)]
    out = {}
    from geardyn import schema

    for k, (name, attrs) in enumerate((("backlash", schema.attrs("backlash")), ("mesh_sign", schema.attrs("mesh_sign")))):
        vx = np.array([a[k] for a in along_x])
        vy = np.array([a[k] for a in along_y])
        dx, dy = bool((vx != vx[0]).any()), bool((vy != vy[0]).any())
        if dx and dy:
            grid = np.array([[at(**{x: float(a), y: float(b)})[k] for a in xs] for b in ys])
            out[name] = ((y, x, "pair"), grid, attrs)
        elif dx:
            out[name] = ((x, "pair"), vx, attrs)
        elif dy:
            out[name] = ((y, "pair"), vy, attrs)
        else:
            out[name] = (("pair",), vx[0], attrs)
    return out


def map_layout(system, x, xs, y, ys, directions, direction, config, form):
    from geardyn import __version__, schema
    from geardyn.analysis.attractor import PointResult
    from geardyn.model.describe import dataset_attrs
    from geardyn.sweeps.results import stack_points
    from geardyn.sweeps.store import STRING_DTYPE, Layout, Variable

    compiled = system.compile(form)
    pairs = list(compiled.mesh_labels)
    nm, S = len(pairs), config.value("samples")
    n_state = 2 * compiled.n_coord
    labels = list(compiled.coordinate_labels)
    coords = {
        y: ((y,), ys, {"long_name": y, "units": "1", "role": "row parameter (one continuation sweep per value)"}),
        x: ((x,), xs, {"long_name": x, "units": "1", "role": "continuation parameter (swept along each row)"}),
        "direction": (("direction",), list(directions), schema.DIRECTION_ATTRS),
        "pair": (("pair",), pairs, schema.PAIR_ATTRS),
        "sample": (("sample",), np.arange(S), schema.SAMPLE_ATTRS),
        "state": (("state",), schema.state_labels(labels), schema.STATE_ATTRS),
    }
    probe = np.empty(1, dtype=object)
    probe[0] = PointResult.failed_point(schema.Status.DIVERGED, nm, S, np.zeros(n_state), 64, 0)
    variables = []
    lead = (y, "direction")
    for name, (dims, values, attrs) in stack_points(probe, S, (x,)).items():
        kind = np.asarray(values).dtype.kind
        dtype = STRING_DTYPE if kind in "OU" else ("int64" if kind in "iub" else "float64")
        variables.append(Variable(name, lead + tuple(dims), dtype, dict(attrs)))
    variables.append(Variable("final_state", lead + (x, "state"), "float64", schema.attrs("final_state")))
    attrs = {**dataset_attrs(system), **config.as_attrs(form), "kind": "parameter_map", "x_parameter": x,
             "y_parameter": y, "direction": direction, "form": form, "geardyn_version": __version__}
    settings = map_settings(system, x, xs, y, ys, direction, config, form)
    return Layout(coords=coords, variables=variables, constants=_per_pair_constants(system, x, xs, y, ys, form),
                  attrs=attrs, settings=settings), pairs


# ------------------------------------------------------------------------ axes
def _expanded(system, name: str) -> set[str]:
    from geardyn.model.dimensionless import ALIASES

    if name in ALIASES:
        return {f"{ALIASES[name]}{m.key}" for m in system.train.meshes}
    return {name}


def parse_axes(system, axes: dict):
    """(x, xs, y, ys, fixed): array-valued keywords are the axes (x first), scalars fix parameters."""
    from geardyn.sweeps.bifurcation import check_values

    arrays = {k: v for k, v in axes.items() if np.ndim(v) > 0}
    fixed = {k: v for k, v in axes.items() if np.ndim(v) == 0}
    if not arrays:
        clash = sorted(set(fixed) & set(DEFAULT_AXES))
        if clash:
            raise GeardynInputError(clash[0], fixed[clash[0]], "is an axis of the default map (omega, b); "
                                    "give both axes as arrays to fix it")
        arrays = default_axes()
    if len(arrays) != 2:
        raise GeardynInputError("axes", list(arrays), "a map needs exactly two parameters given as arrays of "
                                "values: x first (swept along each row), then y (one row per value)")
    (x, xs), (y, ys) = arrays.items()
    # a fixed parameter that an axis also sets would be silently overridden: refused
    system.check_distinct([(x, x), (y, y)] + [(name, name) for name in fixed])
    if fixed:
        system = system.with_params(**fixed)
    xs, ys = check_values(x, xs), check_values(y, ys)
    for name, vals in ((x, xs), (y, ys)):
        for v in {vals[0], vals[-1]}:                      # names and ranges (sorted: the ends suffice)
            system.with_params(**{name: float(v)})
    return system, x, xs, y, ys


# ------------------------------------------------------------------------ scheduling
def plan_groups(slots: list, n_workers: int, group_size: int | None = None, max_group: int = MAX_GROUP) -> list[tuple]:
    """Rows into chain groups (tasks) that keep every worker busy to the end.

    Every column of a group is one ensemble, integrated in blocks of `integrate.LANES`
    members in lockstep: a block runs its transient until its slowest member has settled
    and records as long as its longest window, so a block of rows that behave alike
    (neighbours in y) leaves few lanes idle, and one that mixes periodic with chaotic rows
    computes copies in most of them. A row's cost also depends strongly on y (at the
    paper's map, a row at b = 1 costs five times one at b = 0), so few groups of
    neighbouring rows would leave a worker idle at the end. Hence two layouts:

    * **contiguous** runs of neighbouring rows, each a whole number of blocks, when there
      are at least `CONTIGUOUS_GROUPS_PER_WORKER` such groups per worker: the workers
      then balance among many tasks, and the blocks hold alike rows (the largest multiple
      of LANES up to `max_group` that still gives that many groups; the last group holds
      what remains). On the 1001 x 101 map, 2 threads, this cut the thread CPU by a
      sixth against stripes, 238 -> 202 s (benchmarks/README.md);
    * otherwise **striped** (group g holds rows g, g + G, g + 2G, ...): every group has
      the same mix of y, and the number of groups G is a multiple of the workers, so
      each worker gets the same share; groups as large as allowed (at most `max_group`),
      as an ensemble's Python bookkeeping is paid once per kernel call.

    Which rows share a group never changes a number.

    Parameters
    ----------
    slots : list
        The rows to compute, in y order (any hashable labels).
    n_workers : int
        Tasks that run at once (threads or Dask workers).
    group_size : int, optional
        Most rows per group, as asked for: then ``ceil(len(slots) / group_size)`` groups,
        striped.
    max_group : int, optional
        Without `group_size`, the most rows per group (default `MAX_GROUP`; a map with a
        store passes what the memory limit allows, `fitting_group_size`).

    Returns
    -------
    list of tuple
        The groups, each a tuple of slots in y order; every slot appears once.

    Examples
    --------
    >>> plan_groups(list(range(7)), 2)
    [(0, 2, 4, 6), (1, 3, 5)]
    >>> plan_groups(list(range(5)), 1, group_size=2)
    [(0, 3), (1, 4), (2,)]
    >>> [len(g) for g in plan_groups(list(range(101)), 2)], plan_groups(list(range(101)), 2)[1][:3]
    ([16, 16, 16, 16, 16, 16, 5], (16, 17, 18))
    """
    if not slots:
        return []
    if group_size:
        return _stripes(slots, math.ceil(len(slots) / int(group_size)))
    size = contiguous_group_size(len(slots), n_workers, max_group)
    return contiguous_groups(slots, size) if size else striped_groups(slots, n_workers, max_group)


def striped_groups(slots: list, n_workers: int, max_group: int = MAX_GROUP) -> list[tuple]:
    """`plan_groups`' stripes: as few groups of at most max_group rows as a multiple of the
    workers allows, group g holding rows g, g + G, g + 2G, ...

    >>> striped_groups(list(range(7)), 2)
    [(0, 2, 4, 6), (1, 3, 5)]
    """
    workers = max(1, int(n_workers))
    n_groups = math.ceil(len(slots) / max(1, int(max_group)))
    return _stripes(slots, min(len(slots), workers * math.ceil(n_groups / workers)))


def contiguous_groups(slots: list, size: int) -> list[tuple]:
    """`plan_groups`' runs of `size` neighbouring rows (the last holds what remains).

    >>> contiguous_groups(list(range(5)), 2)
    [(0, 1), (2, 3), (4,)]
    """
    return [tuple(slots[i:i + size]) for i in range(0, len(slots), size)]


def _stripes(slots: list, n_groups: int) -> list[tuple]:
    return [tuple(slots[g::n_groups]) for g in range(n_groups)]


def contiguous_group_size(rows: int, workers: int, max_group: int = MAX_GROUP) -> int:
    """Rows per group of `plan_groups`' contiguous layout, or 0 for stripes: the largest
    multiple of integrate.LANES up to max_group that gives at least
    CONTIGUOUS_GROUPS_PER_WORKER groups per worker.

    >>> contiguous_group_size(101, 2), contiguous_group_size(31, 2), contiguous_group_size(301, 2)
    (16, 0, 32)
    """
    for size in range(int(max_group) // LANES * LANES, 0, -LANES):
        if math.ceil(rows / size) >= CONTIGUOUS_GROUPS_PER_WORKER * max(1, int(workers)):
            return size
    return 0


def map_memory(system, config, rows: int, columns: int, stored: bool, workers: int | None = None,
               group_size: int | None = None) -> int:
    """Estimated peak memory of a map (bytes), checked before it starts.

    Without a store the whole map is held, about ``geardyn.sizes.point_bytes`` per
    point and direction while it is assembled (the Dataset returned is about 14 KB per
    point for three meshes and 256 samples, 12 KB of it the sigma_n points). With a
    store only the rows in flight are held: one row group running per worker plus one
    waiting for the writer, each at most `group_size` rows (default: what the map
    itself takes, `fitting_group_size`).

    Parameters
    ----------
    system : DimensionlessSystem
        The gear system (its meshes and states size a point).
    config : SolverOptions
        Its ``samples`` sizes the sigma_n points.
    rows, columns : int
        Rows (y values times directions) and x values.
    stored : bool
        Whether the map streams to a store.
    workers, group_size : int, optional
        Row groups running at once (default: the local cores) and rows per group.

    Returns
    -------
    int
        Bytes.

    Examples
    --------
    >>> import geardyn
    >>> s, opts = geardyn.load("locomotive"), geardyn.SolverOptions()
    >>> map_memory(s, opts, 101, 1001, False) > 2 * 1024 ** 3 > map_memory(s, opts, 101, 1001, True, 2, 16)
    True
    """
    if not stored:
        return map_bytes(system, config, rows, columns)
    from geardyn.sweeps.executors import local_cores

    group_size = group_size or fitting_group_size(system, config, rows, columns, workers)
    in_flight = (int(workers or local_cores()) + 1) * int(group_size)
    return map_store_bytes(system, config, rows, columns, in_flight)


def fitting_group_size(system, config, rows: int, columns: int, workers: int | None = None) -> int:
    """The most rows per group (at most `MAX_GROUP`) whose rows in flight fit the memory
    limit (`geardyn.sizes.memory_limit`) when the map streams to a store; 1 if none does
    (the map's memory check then refuses it).

    Examples
    --------
    >>> import geardyn
    >>> fitting_group_size(geardyn.load("locomotive"), geardyn.SolverOptions(), 101, 1001, 2) <= MAX_GROUP
    True
    """
    from geardyn.sizes import memory_limit

    limit = memory_limit()
    size = MAX_GROUP
    while size > 1 and map_memory(system, config, rows, columns, True, workers, size) > limit:
        size //= 2
    return size


# ------------------------------------------------------------------------ progress
class _Tracker:
    """Thread-safe progress: points as they are integrated, rows when they are stored."""

    def __init__(self, progress, sizes: list[int]):
        self.progress = progress
        self.sizes = sizes
        self.reported = [0] * len(sizes)
        self.finished = [False] * len(sizes)
        self.lock = threading.Lock()
        self.stop = threading.Event()

    def points(self, task_id: int, n: int):
        if self.stop.is_set():
            raise _Cancelled()
        with self.lock:
            if self.finished[task_id]:
                return
            n = min(n, self.sizes[task_id] - self.reported[task_id])
            self.reported[task_id] += n
            if self.progress is not None and n:
                self.progress(n, 0)

    def task_done(self, task_id: int, rows: int):
        with self.lock:
            rest = self.sizes[task_id] - self.reported[task_id]
            self.reported[task_id] = self.sizes[task_id]
            self.finished[task_id] = True
            if self.progress is not None:
                self.progress(rest, rows)


class _Cancelled(Exception):
    """Raised inside a local task when the map was interrupted."""


# ------------------------------------------------------------------------ the map
@holds_store_lock          # one writer per store, for the whole run (geardyn.sweeps.store)
def parameter_map(system, *, direction: str = "up", options=None, config=None, store=None, resume: bool = False,
                  overwrite: bool = False, executor=None, client=None, scheduler: str | None = None,
                  workers: int | None = None, group_size: int | None = None,
                  progress: Callable[[int, int], None] | None = None, form: str = "reduced", throw: bool = False,
                  **axes):
    """Classify a two-parameter plane by continuation sweeps along x, one per value of y.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear system.
    direction : {"up", "down", "both"}
        Sweep direction of every row (independent chains); the result always has a
        ``direction`` dimension.
    options : SolverOptions, optional
        How every point is integrated, settled and classified (any method; ``config``
        is its deprecated name).
    store : path, optional
        Zarr store written row by row as rows finish (default: in memory).
    resume, overwrite : bool
        Continue an existing store (only with the same settings; rows already done are
        kept), or replace it.
    executor, client, scheduler, workers
        Where rows run: default local threads on all cores (``workers=N`` threads); a
        dask.distributed Client or scheduler address; ``executor="dask"`` with
        ``workers=N`` starts a local Dask cluster of N processes.
    group_size : int, optional
        Rows integrated as one ensemble (default: up to `MAX_GROUP`, at least one group
        per worker, and with a store no more than the memory limit holds in flight,
        see `fitting_group_size`); it never changes a number.
    progress : callable, optional
        ``progress(points, rows)`` with increments of points integrated and rows
        stored; if it has a method ``start(points, rows, stored_rows)`` that is called
        first with the totals still to compute and the rows already stored.
    form : {"reduced", "full"}
        Coordinates.
    throw : bool
        Raise :class:`~geardyn.schema.RunFailed` at the end if any point failed (the
        rows stay stored).
    **axes
        Two dimensionless parameters with arrays of values, the first (x) swept by
        continuation along each row, the second (y) one row per value, e.g.
        ``omega=np.linspace(0.1, 3.1, 301), b=np.linspace(0, 1, 31)`` (the default);
        scalar keywords fix other parameters (``k_a=0.3``). ``rpm=`` (of ``gear=``) and
        ``backlash_um=`` given as arrays are axes in rpm / um (stored as omega / b); as
        numbers they fix the operating point, like ``torque=`` (N m of ``torque_gear=``)
        (geardyn.units.engineering_keywords; bit for bit the converted dimensionless call).

    Returns
    -------
    xarray.Dataset
        Dims ``direction``, y, x, ``pair``, ``sample``, ``state``, ``interval``
        (docs/outputs.md, docs/maps.md).

    Raises
    ------
    GeardynInputError
        For bad input, before any work (a refused resume leaves the store untouched).
    RunFailed
        With ``throw=True`` when a point failed.

    Examples
    --------
    >>> import geardyn
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.4, 0.5], b=[0.5, 1.0])
    >>> pm["motion_nti"].sel(direction="up", pair="12").values.tolist()
    [['1T-0', '1T-0'], ['1T-0', '1T-0']]
    """
    from geardyn.options import progress_adapter, resolve_options
    from geardyn.schema import check_direction
    from geardyn.sweeps.continuation import ChainGroup
    from geardyn.sweeps.executors import LocalExecutor, make_executor
    from geardyn.sweeps.store import MapStore

    system = as_system(system)
    # rpm= / backlash_um= as arrays are axes in engineering units, as numbers the fixed point; torque=, gear=
    point = engineering_keywords(system, axes, axes=True)
    system, axes = point.system, point.fixed
    require_bool("resume", resume), require_bool("overwrite", overwrite), require_callable("progress", progress)
    if workers is not None:
        require_int("workers", workers, 1)
    config = resolve_options(options, config)
    check_direction(direction)
    config.check("sweep", form)
    if form not in ("reduced", "full"):
        raise GeardynInputError("form", form, "must be 'reduced' or 'full'")
    if group_size is not None and (not isinstance(group_size, (int, np.integer)) or group_size < 1):
        raise GeardynInputError("group_size", group_size, "must be a positive integer")
    system, x, xs, y, ys = parse_axes(system, axes)
    directions = DIRECTIONS[direction]
    rows = len(ys) * len(directions)
    largest = fitting_group_size(system, config, rows, len(xs), workers) if store is not None else MAX_GROUP
    check_memory(map_memory(system, config, rows, len(xs), store is not None, workers, group_size),
                 "axes", f"{len(xs)} x {len(ys)}")
    layout, pairs = map_layout(system, x, xs, y, ys, directions, direction, config, form)
    # an existing store is checked first, the executor started next, a new store created last:
    # a refused resume or an unreachable scheduler leaves nothing behind
    ms = None
    if store is not None and Path(store).exists():
        if resume:
            ms = MapStore.create_or_resume(store, layout, resume=True, overwrite=False,
                                           note=getattr(progress, "note", None))
        elif not overwrite:
            MapStore.create(store, layout)             # refuses: exists
    done = ms.done() if ms is not None else np.zeros((len(ys), len(directions)), dtype=bool)
    pending = [(iy, idir) for idir in range(len(directions)) for iy in range(len(ys)) if not done[iy, idir]]
    if not pending:
        if hasattr(progress, "start"):
            progress.start(0, 0, int(done.sum()))
        return _finish(ms, throw)

    runner = make_executor(executor, client=client, scheduler=scheduler, workers=workers)
    owned = runner is not executor
    try:
        if ms is None:
            ms = MapStore.create(store, layout, overwrite=overwrite)
        if hasattr(progress, "start"):
            progress.start(len(pending) * len(xs), len(pending), int(done.sum()))
        n_workers = max(int(getattr(runner, "workers", 1) or 1), 1)
        tasks = []
        for idir, d in enumerate(directions):
            for chunk in plan_groups([s for s in pending if s[1] == idir], n_workers, group_size, largest):
                group = ChainGroup(system, x, xs if d == "up" else xs[::-1], rows=[{y: float(ys[iy])} for iy, _ in chunk],
                                   config=config, form=form, key=(d, tuple(iy for iy, _ in chunk)))
                tasks.append(RowTask(group, chunk, d == "down", tuple(pairs), task_id=len(tasks)))
        tracker = _Tracker(progress_adapter(progress) if progress is not None else None,
                           [len(t.slots) * len(xs) for t in tasks])

        def on_done(i, rows):
            for (iy, idir), values in zip(tasks[i].slots, rows):
                ms.write_row(iy, idir, values)
            tracker.task_done(i, len(rows))

        local = isinstance(runner, LocalExecutor)
        topic = None
        try:
            if local:
                runner.run(lambda t: compute_rows(t, lambda n, _id=t.task_id: tracker.points(_id, n)), tasks, on_done)
            else:
                client_ = getattr(runner, "client", None)
                if client_ is not None and progress is not None:
                    topic = f"geardyn-map-{uuid.uuid4().hex}"
                    for t in tasks:
                        t.topic = topic
                    client_.subscribe_topic(topic, lambda event: _on_event(tracker, event))
                runner.run(_run_remote, tasks, on_done)
        except BaseException:
            tracker.stop.set()
            raise
        finally:
            if topic is not None:
                try:
                    runner.client.unsubscribe_topic(topic)
                except Exception:  # pragma: no cover
                    pass
    finally:
        if owned:
            runner.close()
    return _finish(ms, throw)


def _finish(ms, throw: bool):
    """The map as a dataset of the schema (the store's arrays, with the coexistence the
    analysis computes from them); throw=True raises.

    A map with a store comes back lazy: its row variables are read from the store (opened
    read-only) only where they are used, so a map of any size is never held whole in
    memory. Without a store the arrays are in memory."""
    from geardyn.analysis.hysteresis import add_coexistence
    from geardyn.schema import raise_on_failure
    from geardyn.sweeps.store import MapStore

    if ms.path is not None:
        ms = MapStore.open(ms.path, mode="r")
    ds = add_coexistence(ms.to_dataset(lazy=ms.path is not None))
    if throw:
        raise_on_failure(ds)
    return ds


def open_map(path, *, lazy: bool = False):
    """A parameter-map store (written by parameter_map / geardyn map) as the verb returns it.

    The store holds the arrays (:func:`geardyn.sweeps.store.load_map` reads them as
    stored); the coexistence intervals and mask of the schema are computed from them
    here (``geardyn.analysis.hysteresis.add_coexistence``), not by the store.

    Parameters
    ----------
    path : str or Path
        The store folder (finished or not).
    lazy : bool
        Read the row variables only where they are used (xarray lazy indexing: a
        selection reads just the chunks, i.e. rows, it touches), as ``parameter_map``
        with a store returns them; for maps too large for memory. Default: read
        everything now. The values are the same either way.

    Returns
    -------
    xarray.Dataset
        Dims: direction (always, length 1 or 2), the y parameter, the x parameter,
        pair, sample, state, interval (see geardyn.schema). Rows not yet computed have
        row_done False, status "pending" and fill values (NaN, -1, "").

    Raises
    ------
    GeardynInputError
        For a missing, foreign or damaged store.

    Examples
    --------
    >>> open_map("missing.zarr")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: store = 'missing.zarr': does not exist
    """
    from geardyn.analysis.hysteresis import add_coexistence
    from geardyn.sweeps.store import load_map

    return add_coexistence(load_map(path, lazy=lazy))


def export_netcdf(ds, path, *, overwrite: bool = False) -> None:
    """Write a map Dataset (or the store at `ds` if it is a path, read by :func:`open_map`)
    to a NetCDF file, atomically.

    Parameters
    ----------
    ds : xarray.Dataset, str or Path
        A map result, or a store folder.
    path : str or Path
        The ``.nc`` file.
    overwrite : bool
        Replace an existing NetCDF file written by geardyn (never another file).

    Returns
    -------
    None

    Raises
    ------
    GeardynInputError
        For a path not ending in ``.nc``, or an existing file not to be replaced.

    Examples
    --------
    >>> export_netcdf("missing.zarr", "map.txt")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: netcdf = 'map.txt': must end in .nc
    """
    from geardyn.io import write_dataset

    if Path(path).suffix != ".nc":
        raise GeardynInputError("netcdf", str(path), "must end in .nc")
    import dask

    if isinstance(ds, (str, Path)):
        ds = open_map(ds, lazy=True)
    # written one row (y value) at a time: a map read lazily from its store is never loaded whole.
    # Dask's synchronous scheduler, in this process: not a Dask client's cluster, which may not see the store
    ds = ds.chunk({ds.attrs["y_parameter"]: 1})
    with dask.config.set(scheduler="synchronous"):
        write_dataset(ds, path, overwrite=overwrite, field="netcdf")  # booleans: int8 with dtype="bool"


def _on_event(tracker: _Tracker, event):
    try:
        _, (task_id, n) = event
        tracker.points(int(task_id), int(n))
    except _Cancelled:
        pass
    except Exception:  # pragma: no cover - a malformed event must not break the map
        pass
