"""Row-by-row Zarr storage of parameter maps that survives being killed at any moment.

Layout (Zarr format 2, one group; docs/maps.md):

* every result variable is one array whose first two dimensions are the row
  parameter ``y`` and ``direction``, chunked one row per chunk, so writing a row
  touches only that row's chunk files (each written atomically: temporary file, then
  rename);
* ``row_sha256`` (y, direction) is the sha256 of a row's arrays as stored (name,
  dtype, shape and bytes of every row variable), written with the row; ``row_done``
  (y, direction) booleans, one uncompressed chunk per row, is written for a row only
  after all of that row's data and its checksum: a kill between the writes leaves the
  row marked not done and a resume recomputes it whole;
* :func:`verify_store` checks every row marked done (each chunk present, decodable,
  checksum right) and every array's metadata; a resume repairs what fails (a damaged
  array is recreated, a damaged row recomputed) and says which;
* one writer per store: :class:`StoreLock` (``<store>.lock`` next to the store, an OS
  file lock via ``filelock`` plus the holder's pid and host) is held for the whole
  run; a second writer is refused naming the holder, and the lock of a killed process
  is released by the OS (its record is reported as stale);
* coordinates and the settings (system name and a sha256 of its parameters, axes,
  directions, solver configuration, geardyn version) are written once, into a
  temporary directory that is renamed into place, so a store either exists complete
  or not at all;
* motion labels and status are fixed-width unicode (``<U32``), which Zarr format 2
  stores natively.

The store only stores and loads: :func:`load_map` gives the arrays as stored (rows not
done labelled ``pending``). The documented reader
``geardyn.sweeps.parameter_map.open_map(path)`` adds the coexistence (intervals and mask,
``geardyn.analysis.hysteresis``) to that, as the verb does; ``open_map`` and
``export_netcdf`` are still importable from here.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from xarray.backends import BackendArray
from xarray.core import indexing

from geardyn.errors import GeardynInputError
from geardyn.threads import shared_pool

FORMAT = 2                    # 2: row checksums (row_sha256)
KIND = "geardyn-parameter-map"
STRING_WIDTH = 32
STRING_DTYPE = f"<U{STRING_WIDTH}"
ROW_DIMS = 2                  # (y, direction) lead every row variable
CHECKSUM = "row_sha256"
CHECKSUM_DTYPE = "<U64"
#: arrays of a store that are not result variables (bookkeeping)
BOOKKEEPING = ("row_done", CHECKSUM)


@dataclass(frozen=True)
class Variable:
    """One stored array: dims in store order, dtype, fill value of rows not yet written."""

    name: str
    dims: tuple[str, ...]
    dtype: str
    attrs: dict = field(default_factory=dict)

    @property
    def fill(self):
        kind = np.dtype(self.dtype).kind
        if kind == "f":
            return float("nan")
        if kind in "iu":
            return -1
        if kind == "b":
            return False
        return ""


@dataclass
class Layout:
    """What a store holds: sizes, coordinates, per-row variables and constant variables."""

    coords: dict                 # name -> (dims, values, attrs)
    variables: list[Variable]    # per row: dims start with (y, direction)
    constants: dict              # name -> (dims, values, attrs), written at creation
    attrs: dict                  # dataset attributes (JSON-serialisable)
    settings: dict               # what fixes the numbers; compared on resume


def _sizes(layout: Layout) -> dict:
    sizes = {}
    for name, (dims, values, _) in layout.coords.items():
        for d, n in zip(dims, np.shape(values)):
            sizes[d] = n
    return sizes


def _json_attrs(attrs: dict) -> dict:
    """Attributes as JSON-safe values (numpy scalars to Python, NaN kept as float)."""
    out = {}
    for k, v in attrs.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v
    return out


class MapStore:
    """A parameter-map store on disk (a path) or in memory (path None)."""

    def __init__(self, group, path: Path | None):
        self.group = group
        self.path = path
        self._arrays: dict = {}          # zarr arrays by name, opened once (each lookup reads metadata)
        self._row_chunks: dict = {}      # RowChunks by name (on disk only)
        self._checksum: bool | None = None

    def _array(self, name: str):
        """An array for writing rows, opened once; every chunk is written, even one equal to the
        fill value (a missing chunk is then damage). zarr takes that setting when an array is opened."""
        arr = self._arrays.get(name)
        if arr is None:
            import zarr

            with zarr.config.set({"array.write_empty_chunks": True}):
                arr = self._arrays[name] = self.group[name]
        return arr

    # ---------------------------------------------------------------- create / open
    @classmethod
    def create(cls, path, layout: Layout, *, overwrite: bool = False) -> "MapStore":
        import zarr

        if path is None:
            group = zarr.open_group(zarr.storage.MemoryStore(), mode="w", zarr_format=2)
            _fill(group, layout)
            return cls(group, None)
        from geardyn.io import is_geardyn_output, replace_atomically

        path = Path(path)
        if os.path.lexists(path):
            if not (path.is_dir() and is_geardyn_output(path)):
                raise GeardynInputError("output", str(path), "exists and is not a geardyn map store; geardyn never "
                                        "replaces what it did not write: choose another name")
            if not overwrite:
                raise GeardynInputError("output", str(path), "exists; pass --resume to continue it or --overwrite "
                                        "to start again")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.parent / f".{path.name}.creating-{uuid.uuid4().hex[:12]}"
        try:
            group = zarr.open_group(str(tmp), mode="w", zarr_format=2)
            _fill(group, layout)
            zarr.consolidate_metadata(str(tmp), zarr_format=2)
            replace_atomically(tmp, path)      # an old store (ours, checked above) is swapped out, then removed
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        return cls.open(path)

    @classmethod
    def open(cls, path, mode: str = "r+") -> "MapStore":
        import zarr

        path = Path(path)
        if not path.exists():
            raise GeardynInputError("store", str(path), "does not exist")
        try:
            # not the consolidated metadata: it would hide a damaged or missing array
            group = zarr.open_group(str(path), mode=mode, zarr_format=2, use_consolidated=False)
            kind = group.attrs.get("store_kind")
        except Exception as exc:  # not a zarr v2 group at all, or its attributes are damaged
            raise GeardynInputError("store", str(path), f"is not a readable geardyn map store ({type(exc).__name__}"
                                    "; if it was one, its group metadata is damaged: start again with --overwrite)") \
                from None
        if kind != KIND:
            raise GeardynInputError("store", str(path), "is not a geardyn parameter-map store")
        if group.attrs.get("store_format") != FORMAT:
            raise GeardynInputError("store", str(path), f"has store format {group.attrs.get('store_format')}; "
                                    f"this geardyn reads format {FORMAT}")
        if mode != "r":
            _remove_partials(path)
        return cls(group, path)

    @classmethod
    def create_or_resume(cls, path, layout: Layout, *, resume: bool, overwrite: bool,
                         note=None) -> "MapStore":
        """Open a store to resume (settings checked, damage repaired) or create one.

        note: called with one message per repair (default: warnings.warn).
        """
        if path is not None and resume and Path(path).exists():
            store = cls.open(path)
            store.check_settings(layout.settings, layout.attrs)
            for message in store.repair(layout):
                if note is not None:
                    note(message)
                else:
                    import warnings

                    warnings.warn(message, stacklevel=2)
            return store
        return cls.create(path, layout, overwrite=overwrite)

    # ---------------------------------------------------------------- settings
    @property
    def settings(self) -> dict:
        return json.loads(self.group.attrs["geardyn_settings"])

    def check_settings(self, settings: dict, attrs: dict | None = None) -> None:
        """Refuse (GeardynInputError) to continue a store made with other settings.

        attrs: the new map's dataset attributes, to name the parameters that differ.
        """
        stored = self.settings
        diffs = []
        for key in sorted(set(stored) | set(settings)):
            a, b = stored.get(key), settings.get(key)
            if a != b:
                diffs.append(f"{key} (store: {_short(a)}, now: {_short(b)})")
        if attrs is not None and stored.get("system_sha256") != settings.get("system_sha256") \
                and stored.get("system") == settings.get("system"):
            old = dict(self.group.attrs)
            names = [k for k in sorted(set(old) | set(attrs)) if k.startswith(("param_", "phys_"))
                     and not k.endswith("_units") and old.get(k) != attrs.get(k)]
            if names:
                diffs.append("system parameters " + ", ".join(
                    f"{k.split('_', 1)[1]} (store: {old.get(k)!r}, now: {attrs.get(k)!r})" for k in names[:6])
                    + (" ..." if len(names) > 6 else ""))
        if diffs:
            raise GeardynInputError("--resume", str(self.path), "the store was made with other settings: "
                                    + "; ".join(diffs) + ". Use another output or --overwrite")

    # ---------------------------------------------------------------- rows
    def done(self) -> np.ndarray:
        """(y, direction) booleans: rows completely written."""
        return np.asarray(self.group["row_done"][...], dtype=bool)

    def row_variables(self) -> list[str]:
        return list(json.loads(self.group.attrs["row_variables"]))

    def write_row(self, iy: int, idir: int, values: dict) -> None:
        """Write one row's arrays, then (last) its row_done flag."""
        names = self.row_variables()
        missing = set(names) - set(values)
        if missing:
            raise ValueError(f"row values lack {sorted(missing)}")
        converted = {}
        for name in names:
            arr = self._array(name)
            data = np.asarray(values[name])
            if arr.dtype.kind == "U":
                data = _strings(name, data)
            else:
                data = data.astype(arr.dtype, copy=False)
            converted[name] = data
        if self._has_checksum():
            converted[CHECKSUM] = np.asarray(row_digest(converted.items()), dtype=CHECKSUM_DTYPE)
        converted["row_done"] = np.asarray(True)      # last: the row is complete
        if self.path is not None:                     # on disk: the chunk files, one after the other
            for name, data in converted.items():
                self._chunks(name).write((iy, idir), data)
            return

        # in memory, through zarr: the row's arrays at once (each write waits on zarr's I/O loop)
        def put(item):
            name, data = item
            self._array(name)[iy, idir] = data

        done = converted.pop("row_done")
        list(shared_pool("geardyn-store", 8).map(put, converted.items()))
        put(("row_done", done))

    def _has_checksum(self) -> bool:
        # asked once: a lookup in the group reads its metadata (3 ms)
        if self._checksum is None:
            self._checksum = CHECKSUM in self.group
        return self._checksum

    def _chunks(self, name: str) -> "RowChunks":
        chunks = self._row_chunks.get(name)
        if chunks is None:
            chunks = self._row_chunks[name] = RowChunks(self._array(name), self.path / name)
        return chunks

    # ---------------------------------------------------------------- integrity
    def verify(self, layout: Layout | None = None) -> "VerifyReport":
        """Check metadata of every array and every row marked done (see verify_store)."""
        return _verify(self, layout)

    def repair(self, layout: Layout) -> list[str]:
        """Recreate damaged arrays and unmark damaged rows (recomputed by the resume); the messages."""
        report = self.verify(layout)
        if report.ok:
            return []
        import zarr

        messages = []
        self._arrays.clear()                  # arrays may be recreated below
        self._row_chunks.clear()
        self._checksum = None
        defs = _definitions(layout)
        for name, reason in report.arrays.items():
            folder = self.path / name
            if folder.is_dir():
                shutil.rmtree(folder)           # inside our own store: geardyn wrote it
            elif os.path.lexists(folder):
                folder.unlink()
            _create(self.group, name, defs[name])
            messages.append(f"array {name} was damaged ({reason}): recreated")
        row_arrays = set(self.row_variables()) | {CHECKSUM}
        rows_lost = bool(row_arrays & set(report.arrays))     # every row's data (or checksum) in it is gone
        done = report.done
        recompute = sorted(set(report.rows) | ({(int(i), int(d)) for i, d in zip(*np.nonzero(done))}
                                               if rows_lost else set()))
        # a row is (y, direction) in a map and (parameter value, task) in a census
        y_dim, second_dim = layout.variables[0].dims[:2]
        ys = self.group[y_dim][...]
        seconds = list(self.group[second_dim][...]) if second_dim in self.group else None
        for iy, idir in recompute:
            self.group["row_done"][iy, idir] = False
        bad = [(iy, idir) for iy, idir in recompute if done[iy, idir]]
        for iy, idir in bad:
            reasons = report.rows.get((iy, idir)) or ["an array of the row was recreated"]
            where = (f"sweep {seconds[idir]}" if second_dim == "direction"
                     else f"{second_dim} {seconds[idir] if seconds is not None else idir}")
            messages.append(f"row {y_dim} = {float(ys[iy]):.6g}, {where} was damaged ({'; '.join(reasons)}): "
                            "recomputing it")
        zarr.consolidate_metadata(str(self.path), zarr_format=2)
        return messages

    # ---------------------------------------------------------------- reading
    def to_dataset(self, lazy: bool = False):
        """The store as a Dataset; lazy=True reads a row variable only where it is used."""
        try:
            return _dataset(self.group, lazy, self.path)
        except GeardynInputError:
            raise
        except Exception as exc:      # a damaged chunk or array: say so, not a codec traceback
            if self.path is None:
                raise
            report = self.verify()
            first = report.lines()[1].strip() if len(report.lines()) > 1 else f"{type(exc).__name__}: {exc}"
            raise GeardynInputError("store", str(self.path), f"is damaged ({first}); `geardyn map --verify` lists "
                                    "the damage, the same map command with --resume repairs it") from None


# ------------------------------------------------------------------------------ integrity
def row_digest(items) -> str:
    """sha256 over (name, array) pairs: the name, dtype, shape and bytes of each array."""
    h = hashlib.sha256()
    for name, data in items:
        data = np.ascontiguousarray(data)
        h.update(f"{name}|{data.dtype.str}|{data.shape}|".encode())
        h.update(data.tobytes())
    return h.hexdigest()


@dataclass
class VerifyReport:
    """What verify found: damaged arrays (name -> reason), damaged rows ((iy, idir) -> reasons)."""

    path: Path
    arrays: dict
    rows: dict
    done: np.ndarray
    row_labels: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.arrays and not self.rows

    def lines(self) -> list[str]:
        n_done = int(self.done.sum())
        if self.ok:
            return [f"{self.path}: intact ({n_done} of {self.done.size} rows done, every one verified)"]
        out = [f"{self.path}: DAMAGED: {len(self.arrays)} array(s), {len(self.rows)} row(s) marked done fail "
               "the check; run the same map command with --resume to repair it"]
        out += [f"  array {name}: {reason}" for name, reason in self.arrays.items()]
        out += [f"  row {self.row_labels.get(key, key)}: {'; '.join(reasons)}" for key, reasons in self.rows.items()]
        return out


def _chunk_file(path: Path, name: str, arr, iy: int, idir: int) -> Path:
    sep = getattr(arr.metadata, "dimension_separator", ".") or "."
    return path / name / sep.join(str(i) for i in (iy, idir) + (0,) * (arr.ndim - ROW_DIMS))


def _verify(store: "MapStore", layout: Layout | None) -> VerifyReport:
    import zarr

    group, path = store.group, store.path
    attrs = dict(group.attrs)
    row_vars = json.loads(attrs["row_variables"])
    expected = {name: None for name in json.loads(attrs.get("coordinate_names", "[]"))
                + json.loads(attrs.get("constant_names", "[]")) + row_vars + list(BOOKKEEPING)}
    defs = _definitions(layout) if layout is not None else {}
    arrays, opened = {}, {}
    for name in expected:
        if not (path / name).is_dir():
            arrays[name] = "missing (its folder is gone)"
            continue
        try:
            arr = zarr.open_array(str(path / name), mode="r", zarr_format=2)
        except Exception as exc:
            arrays[name] = f"metadata unreadable ({type(exc).__name__})"
            continue
        want = defs.get(name)
        if want is not None and (tuple(arr.shape) != tuple(want["shape"]) or arr.dtype != want["dtype"]
                                 or tuple(arr.chunks) != tuple(want["chunks"])):
            arrays[name] = f"metadata wrong ({arr.dtype}{tuple(arr.shape)} chunks {tuple(arr.chunks)})"
            continue
        opened[name] = arr
    if "row_done" in opened:
        try:
            done = np.asarray(opened["row_done"][...], dtype=bool)
        except Exception as exc:
            arrays["row_done"] = f"unreadable ({type(exc).__name__})"
            done = np.zeros(opened["row_done"].shape, dtype=bool)
    else:
        first = next(iter(opened.values()), None)
        done = np.zeros((0, 0), dtype=bool) if first is None else np.zeros((1, 1), dtype=bool)
    rows = {}
    ydim = attrs.get("y_parameter")
    ys = opened[ydim][...] if ydim in opened else None
    dirs = list(opened["direction"][...]) if "direction" in opened else None
    labels = {}
    for iy, idir in zip(*np.nonzero(done)):
        iy, idir = int(iy), int(idir)
        labels[(iy, idir)] = (f"{ydim} = {float(ys[iy]):.6g}, sweep {dirs[idir]}" if ys is not None and dirs
                              else f"({iy}, {idir})")
        reasons, items = [], []
        for name in row_vars + [CHECKSUM]:
            arr = opened.get(name)
            if arr is None:
                continue
            if not _chunk_file(path, name, arr, iy, idir).is_file():
                reasons.append(f"{name} chunk missing")
                continue
            try:
                data = arr[iy, idir]
            except Exception as exc:
                reasons.append(f"{name} chunk undecodable ({type(exc).__name__})")
                continue
            if name != CHECKSUM:
                items.append((name, np.asarray(data)))
            else:
                stored = str(data)
        if not reasons and CHECKSUM in opened and all(n in opened for n in row_vars):
            if row_digest(items) != stored:
                reasons.append("checksum wrong (the stored values changed)")
        if reasons:
            rows[(iy, idir)] = reasons
    return VerifyReport(path, arrays, rows, done, labels)


def verify_store(path) -> VerifyReport:
    """Check a map store without computing: every array's metadata, every row marked done.

    A row passes if each of its chunks is present and decodes and the sha256 of its
    arrays equals the one written with it. ``report.ok``; ``report.lines()`` says what
    failed. A resume (``--resume``) repairs what fails.
    """
    return MapStore.open(path, mode="r").verify()


# ------------------------------------------------------------------------------ locking
class StoreLock:
    """One writer per store: ``<store>.lock``, an OS lock (filelock) held for the whole run.

    The lock file records the holder (pid, host, start time, command) so a second writer
    is refused with a message naming it. The OS drops the lock of a process that dies,
    however it dies; the record it leaves is then reported as stale and replaced.
    """

    def __init__(self, path):
        self.store = Path(path)
        self.path = self.store.with_name(self.store.name + ".lock")
        self.stale: dict | None = None
        self._lock = None
        self._made_parent = None

    def _holder(self) -> dict | None:
        try:
            text = self.path.read_text()
            return json.loads(text) if text.strip() else None
        except (OSError, ValueError):
            return None

    def acquire(self) -> "StoreLock":
        import filelock

        if not self.store.parent.exists():
            from geardyn.io import existing_ancestor

            self._made_parent = existing_ancestor(self.store)
            self.store.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(3):
            lock = filelock.FileLock(str(self.path), timeout=0)
            try:
                lock.acquire()
            except filelock.Timeout:
                self._drop_parent()
                raise GeardynInputError("store", str(self.store), self._busy(self._holder())) from None
            # the lock file may have been removed and recreated between our open and our lock
            try:
                same = os.stat(self.path).st_ino == os.fstat(lock._context.lock_file_fd).st_ino
            except (OSError, AttributeError, TypeError):
                same = True
            if same:
                break
            lock.release()
        else:  # pragma: no cover - three removals in a row
            raise GeardynInputError("store", str(self.store), self._busy(self._holder()))
        self._lock = lock
        previous = self._holder()
        if previous and not (previous.get("pid") == os.getpid() and previous.get("host") == socket.gethostname()):
            self.stale = previous            # the OS released it: its holder is gone
        record = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": " ".join(sys.argv)[:300]}
        with open(self.path, "r+") as fh:        # not truncated on open: contenders only read it
            fh.truncate(0)
            fh.write(json.dumps(record))
        return self

    def _busy(self, holder: dict | None) -> str:
        if not holder:
            return f"is being written by another process (lock {self.path}); wait for it or use another output"
        alive = _pid_alive(holder.get("pid")) if holder.get("host") == socket.gethostname() else None
        state = "" if alive is not False else ", whose process is no longer running"
        return (f"is being written by another geardyn process (pid {holder.get('pid')} on {holder.get('host')}, "
                f"since {holder.get('started')}{state}; lock {self.path}); wait for it to finish or use another output")

    def stale_message(self) -> str | None:
        if not self.stale:
            return None
        return (f"took over the stale lock of pid {self.stale.get('pid')} on {self.stale.get('host')} "
                f"(since {self.stale.get('started')}; that process is gone)")

    def release(self) -> None:
        if self._lock is None:
            return
        try:
            self.path.unlink()          # before unlocking: a newcomer then makes a fresh file
        except OSError:
            pass
        self._lock.release()
        self._lock = None
        self._drop_parent()

    def _drop_parent(self) -> None:
        """Remove the folders acquire created, if nothing was put in them."""
        if self._made_parent is None:
            return
        here = self.store.parent
        while here != self._made_parent and here.exists():
            try:
                here.rmdir()
            except OSError:
                break
            here = here.parent
        self._made_parent = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def _pid_alive(pid) -> bool | None:
    if not isinstance(pid, int):
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def holds_store_lock(fn):
    """Decorator: fn(..., store=PATH, ...) runs holding StoreLock(PATH) (no lock for store=None).

    A stale lock taken over is reported through progress.note(message) if the progress
    object has one.
    """
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        store = kwargs.get("store")
        if store is None:
            return fn(*args, **kwargs)
        if isinstance(store, bool) or not isinstance(store, (str, os.PathLike)):
            raise GeardynInputError("store", store, "must be a path of a .zarr folder (str or os.PathLike) or None")
        from geardyn.io import check_output

        # a folder under a file, an unwritable place or someone else's folder: refused before locking
        check_output(store, "store", "store", overwrite=True)
        with StoreLock(store) as lock:
            message = lock.stale_message()
            note = getattr(kwargs.get("progress"), "note", None)
            if message and callable(note):
                note(message)
            return fn(*args, **kwargs)
    return wrapper


# ------------------------------------------------------------------------------ helpers
def _definitions(layout: Layout) -> dict:
    """name -> how to create that array: (kind, shape, chunks, dtype, fill, attrs, values or None)."""
    sizes = _sizes(layout)
    defs = {}
    for name, (dims, values, attrs) in {**layout.coords, **layout.constants}.items():
        values = np.asarray(values)
        if values.dtype.kind in "OU":
            values = _strings(name, values)
        defs[name] = dict(shape=values.shape, chunks=values.shape or (1,), dtype=values.dtype, fill_value=None,
                          attributes={**_json_attrs(attrs), "_ARRAY_DIMENSIONS": list(dims)}, values=values)
    row_dims = None
    for var in layout.variables:
        shape = tuple(sizes[d] for d in var.dims)
        row_dims = row_dims or var.dims[:ROW_DIMS]
        if var.dims[:ROW_DIMS] != row_dims:
            raise ValueError(f"{var.name}: row variables must start with {row_dims}")
        defs[var.name] = dict(shape=shape, chunks=(1, 1) + shape[ROW_DIMS:], dtype=np.dtype(var.dtype),
                              fill_value=var.fill,
                              attributes={**_json_attrs(var.attrs), "_ARRAY_DIMENSIONS": list(var.dims)})
    ny, nd = (sizes[d] for d in row_dims)
    defs[CHECKSUM] = dict(shape=(ny, nd), chunks=(1, 1), dtype=np.dtype(CHECKSUM_DTYPE), fill_value="",
                          compressors=None,
                          attributes={"long_name": "sha256 of the row's arrays as stored (written with the row)",
                                      "_ARRAY_DIMENSIONS": list(row_dims)})
    defs["row_done"] = dict(shape=(ny, nd), chunks=(1, 1), dtype=np.dtype(bool), fill_value=False, compressors=None,
                            attributes={"long_name": "row completely written (written after the row's data)",
                                        "_ARRAY_DIMENSIONS": list(row_dims)})
    return defs


def _create(group, name: str, definition: dict) -> None:
    spec = dict(definition)
    values = spec.pop("values", None)
    arr = group.create_array(name, **spec)
    if values is not None:
        arr[...] = values


def _fill(group, layout: Layout) -> None:
    for name, definition in _definitions(layout).items():
        _create(group, name, definition)
    attrs = _json_attrs(layout.attrs)
    attrs.update(store_kind=KIND, store_format=FORMAT, row_variables=json.dumps([v.name for v in layout.variables]),
                 coordinate_names=json.dumps(list(layout.coords)), constant_names=json.dumps(list(layout.constants)),
                 geardyn_settings=json.dumps(layout.settings, sort_keys=True))
    group.update_attributes(attrs)      # one metadata write (attrs.update writes once per key)


def _strings(name: str, data: np.ndarray) -> np.ndarray:
    flat = [str(s) for s in np.asarray(data, dtype=object).ravel()]
    if any(len(s) > STRING_WIDTH for s in flat):
        long = max(flat, key=len)
        raise GeardynInputError(name, long, f"labels longer than {STRING_WIDTH} characters cannot be stored")
    return np.array(flat, dtype=STRING_DTYPE).reshape(np.shape(data))


def _short(value, limit: int = 80) -> str:
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink()


class RowChunks:
    """Writes and reads the row chunks of a Zarr format 2 array on disk as the format defines them.

    A chunk file holds the chunk's values in C order, passed through the array's filters
    and compressor (its `.zarray`), named by the chunk's indices joined with the array's
    dimension separator. Through zarr's own writes each chunk cost 2-4 ms of its event
    loop and thread handoffs (a file write is 0.1 ms): the 19 chunks of a paper-map row
    took 75-85 ms, and the rows of the last row groups were written for 0.9-2.2 s while no
    core computed. Written here, a row takes about a third of that (26 ms, its checksum in it),
    and zarr reads the files it would have written (tests/test_store.py compares bytes).
    Reading a paper map whole took 0.77 s through zarr, and opening it was most of the end
    of a map. `verify` reads through zarr still: a second, independent decoder."""

    def __init__(self, array, folder: Path):
        meta = array.metadata
        if getattr(meta, "zarr_format", None) != 2 or meta.order != "C":
            raise ValueError(f"{folder.name}: row chunks are written for C-ordered Zarr format 2 arrays")
        rows, row = tuple(meta.chunks[:ROW_DIMS]), tuple(meta.chunks[ROW_DIMS:])
        if rows != (1,) * ROW_DIMS or row != tuple(meta.shape[ROW_DIMS:]):
            raise ValueError(f"{folder.name}: a row's chunk must be the whole row")
        self.folder = folder
        self.dtype = array.dtype
        self.shape = tuple(meta.shape[ROW_DIMS:])
        self.codecs = [*(meta.filters or ()), *([meta.compressor] if meta.compressor is not None else [])]
        self.separator = meta.dimension_separator or "."
        self.trailing = [0] * (len(meta.shape) - ROW_DIMS)
        self.rows = tuple(meta.shape[:ROW_DIMS])
        self.fill = meta.fill_value

    def _path(self, row: tuple[int, int]) -> Path:
        return self.folder / self.separator.join(str(i) for i in (*row, *self.trailing))

    def write(self, row: tuple[int, int], data: np.ndarray) -> None:
        """The chunk of `row` (y, direction) holding `data` (the row's values), written atomically."""
        encoded = np.ascontiguousarray(np.asarray(data, dtype=self.dtype).reshape(self.shape))
        for codec in self.codecs:
            encoded = codec.encode(encoded)
        path = self._path(row)
        tmp = path.with_name(f"{path.name}.{uuid.uuid4().hex}.partial")     # the name zarr gives its own
        with open(tmp, "wb") as f:
            f.write(encoded.tobytes() if isinstance(encoded, np.ndarray) else encoded)
        os.replace(tmp, path)

    def read(self, row: tuple[int, int]) -> np.ndarray:
        """The values of `row`; the fill value where its chunk was never written (as zarr reads it)."""
        try:
            decoded = self._path(row).read_bytes()
        except FileNotFoundError:
            return np.full(self.shape, self.fill, dtype=self.dtype)
        for codec in reversed(self.codecs):
            decoded = codec.decode(decoded)
        return np.frombuffer(decoded, dtype=self.dtype).reshape(self.shape)

    def read_rows(self, rows, directions) -> np.ndarray:
        """What zarr's array[rows, directions] gives (each an int or a slice), from the chunk files."""
        picked = [range(n)[k] for n, k in zip(self.rows, (rows, directions))]
        lists = [[k] if isinstance(k, int) else k for k in picked]
        out = np.empty((len(lists[0]), len(lists[1])) + self.shape, dtype=self.dtype)
        for a, i in enumerate(lists[0]):
            for b, j in enumerate(lists[1]):
                out[a, b] = self.read((i, j))
        return out[tuple(0 if isinstance(k, int) else slice(None) for k in picked)]


def _remove_partials(path: Path) -> None:
    """Temporary chunk files of writes cut short by a kill (zarr writes *.partial then renames)."""
    for p in path.rglob("*.partial"):
        p.unlink(missing_ok=True)


class _StoredArray(BackendArray):
    """A stored row variable for xarray's lazy indexing (xarray's backend-array protocol,
    as ``xarray.open_zarr(chunks=None)`` uses it): a selection reads only the chunks it touches.

    It shows the stored (row, direction, ...) axes as (direction, row, ...), the order of the
    Dataset: transposing a lazy array in xarray would make every later selection vectorised,
    which xarray resolves with index arrays as large as the variable."""

    def __init__(self, array, chunks: "RowChunks | None" = None):
        self.array = array
        self.chunks = chunks             # on disk: read from the chunk files (RowChunks)
        shape = tuple(array.shape)
        self.shape = (shape[1], shape[0]) + shape[2:]
        self.dtype = _native(np.dtype(array.dtype))

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._read)

    def _read(self, key):
        key = tuple(key) + (slice(None),) * (len(self.shape) - len(key))
        if self.chunks is None:
            data = np.asarray(self.array[(key[1], key[0]) + key[2:]])
        else:
            kept = tuple(slice(None) for k in key[:2] if not isinstance(k, (int, np.integer)))
            data = self.chunks.read_rows(key[1], key[0])[kept + key[2:]]
        data = data.view(self.dtype)
        if not isinstance(key[0], (int, np.integer)) and not isinstance(key[1], (int, np.integer)):
            data = data.swapaxes(0, 1)          # both axes kept: back to (direction, row, ...)
        return data


def _native(dtype: np.dtype) -> np.dtype:
    """The dtype with native byte order: zarr names it (``<f8``), which netCDF4 and Dask's
    dtype comparisons treat as foreign, although the bytes are the same here."""
    return dtype.newbyteorder("=") if dtype.byteorder not in "=|" and dtype.newbyteorder("=") == dtype else dtype


def _dataset(group, lazy: bool = False, path: Path | None = None):
    """The arrays of a store as a Dataset; lazy: the row variables stay on disk until used
    (read chunk by chunk where selected), the rest (coordinates, constants, row_done) is read.
    path: the store's folder, whose row chunks are then read directly (RowChunks)."""
    import xarray as xr

    attrs = dict(group.attrs)
    row_vars = json.loads(attrs.pop("row_variables"))
    for key in ("store_kind", "store_format"):
        attrs.pop(key, None)
    variables, coords = {}, {}
    coord_names = set(json.loads(attrs.pop("coordinate_names", "[]")))
    attrs.pop("constant_names", None)
    for name in list(group.array_keys()):
        if name == CHECKSUM:
            continue
        arr = group[name]
        a = dict(arr.attrs)
        dims = tuple(a.pop("_ARRAY_DIMENSIONS"))
        chunks = RowChunks(arr, path / name) if path is not None and (name in row_vars or name == "row_done") else None
        if lazy and name in row_vars:
            values = indexing.LazilyIndexedArray(_StoredArray(arr, chunks))
            dims = (dims[1], dims[0]) + dims[2:]
        else:
            values = arr[...] if chunks is None else chunks.read_rows(slice(None), slice(None))
            values = values.view(_native(values.dtype)) if isinstance(values, np.ndarray) else values
        if name in coord_names:
            coords[name] = (dims, values, a)
        else:
            variables[name] = (dims, values, a)
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    ordered = [v for v in row_vars if v in ds] + [v for v in ds.data_vars if v not in row_vars]
    ds = ds[ordered]
    ydim, ddim = ds["row_done"].dims
    done = ds["row_done"]
    ds["status"] = ds["status"].where(done, "pending")
    return ds.transpose(ddim, ...)


def load_map(path, *, lazy: bool = False):
    """A parameter-map store as stored: its arrays, rows not done labelled ``pending``.

    The coexistence of the schema (intervals and mask) is not in the store; it is
    computed from these arrays by ``geardyn.analysis.hysteresis.add_coexistence``, which
    ``geardyn.sweeps.parameter_map.open_map`` (the documented reader) and the verb call.

    Parameters
    ----------
    path : str or Path
        A store written by ``parameter_map(..., store=)`` or ``geardyn map``.
    lazy : bool
        Leave the row variables on disk, read where they are used (xarray lazy
        indexing, a selection reads only its rows' chunks); default: read all now.

    Returns
    -------
    xarray.Dataset
        Dims direction (length 1 or 2), the y parameter, the x parameter, pair, sample, state.

    Raises
    ------
    GeardynInputError
        For a missing, foreign or damaged store.

    Examples
    --------
    >>> load_map("missing.zarr")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: store = 'missing.zarr': does not exist
    """
    return MapStore.open(path, mode="r").to_dataset(lazy=lazy)


def __getattr__(name):
    """``open_map`` and ``export_netcdf`` moved to geardyn.sweeps.parameter_map (they add the
    coexistence, an analysis); importable from here as before."""
    if name in ("open_map", "export_netcdf"):
        from geardyn.sweeps import parameter_map

        return getattr(parameter_map, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def compare_stores(a, b) -> list[str]:
    """Differences between two map stores, array by array (NaN equals NaN), then attributes.

    [] means identical: same arrays with the same dtype, shape, attributes and values.
    """
    import zarr

    ga = zarr.open_group(str(a), mode="r", zarr_format=2)
    gb = zarr.open_group(str(b), mode="r", zarr_format=2)
    diffs = []
    names_a, names_b = set(ga.array_keys()), set(gb.array_keys())
    for name in sorted(names_a ^ names_b):
        diffs.append(f"{name}: only in {'first' if name in names_a else 'second'}")
    for name in sorted(names_a & names_b):
        x, y = ga[name], gb[name]
        if x.dtype != y.dtype or x.shape != y.shape:
            diffs.append(f"{name}: {x.dtype}{x.shape} vs {y.dtype}{y.shape}")
            continue
        if _canonical(dict(x.attrs)) != _canonical(dict(y.attrs)):
            diffs.append(f"{name}: attributes differ")
        u, v = x[...], y[...]
        equal = np.array_equal(u, v, equal_nan=True) if u.dtype.kind in "fc" else np.array_equal(u, v)
        if not equal:
            diffs.append(f"{name}: values differ")
    attrs_a, attrs_b = dict(ga.attrs), dict(gb.attrs)
    for key in sorted(set(attrs_a) | set(attrs_b)):
        if _canonical(attrs_a.get(key)) != _canonical(attrs_b.get(key)):
            diffs.append(f"attribute {key} differs")
    return diffs


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)
