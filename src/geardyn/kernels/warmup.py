"""The first compile of an entry, split over two processes.

numba compiles an entry's callees one after another (about a millisecond per generated
line), and the step is half of a new train's 20-30 s. When the entry is not in numba's
disk cache and a second core is free, `prepare` has a helper process compile the step
into that cache while this one compiles the observers; the entry then loads the step.
Nothing computed depends on this; if anything fails (one core, GEARDYN_COMPILE_HELPER=0,
a slow helper, another numba), the entry compiles what is missing itself.

The callee tables mirror the call sites in core/drive.py and core/block.py (a callee
whose arguments change there must change here, or it compiles twice: tests/test_warmup.py
checks each compiles once). Processes needing the same entry take turns through a lock
file. Run as the helper (``python -P warmup.py``), it imports only stdlib and numba.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import pickle
import subprocess
import sys
import threading

import numba
from numba.core import types

F8, I8, BOOL = types.float64, types.int64, types.boolean
#: seconds to wait for the helper, or for another process compiling the same entry, before going on
WAIT_SECONDS = 600.0
_lock = threading.Lock()
_prepared: set[tuple[str, str]] = set()


def load_module(path, name: str):
    """Import the generated kernel file at `path` as module `name` (what numba's cache is keyed by)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _surfaces(ws) -> tuple:
    return ws.surface_position, ws.surface_rate, ws.surface_level, ws.surface_tol


def _record_crossings(pr, ct, out, ws, mesh_sign) -> tuple:
    """The crossings observer as both entries call it (core/drive.py, core/block.py)."""
    return ("record_crossings", (out, I8, I8, F8, mesh_sign, ws.side, I8, ws.obs0, ws.obs1, F8, F8, F8, ws.y, ws.f,
                                 ws.y1, ws.f1, ws.K, ct.dense, ws.p, pr.cf, _surfaces(ws), ws.z_tmp, ws.obs_tmp),
            False)


def _member_loop(method: str, adaptive: bool, pr, ct, out, ws, mesh_sign) -> list[tuple[str, tuple, bool]]:
    """(callee, its arguments as core/drive.py passes them, whether the helper compiles it)."""
    y, f, y1, f1, K, p, cf, dense = ws.y, ws.f, ws.y1, ws.f1, ws.K, ws.p, pr.cf, ct.dense
    calls = [(f"rk_step_{method}", (y, f, F8, ws.cw, ws.sw, F8, F8, p, cf, K, ws.Z, y1, f1, ws.W, ws.W1), True),
             ("rhs", (y, f, F8, F8, p, cf), False),
             ("observe", (y1, F8, F8, p, cf, ws.obs1), False),
             _record_crossings(pr, ct, out, ws, mesh_sign),
             ("update_extremes", (out, I8, F8, F8, F8, F8, ws.obs0, ws.obs1, y, f, y1, f1, K, dense, p, cf, ws.z_tmp,
                                  ws.obs_tmp), False),
             ("settled_period", (out, I8, I8, ct), False)]
    if adaptive:
        calls += [(f"tangent_step_{method}", (ws.W, F8, ws.cw, ws.sw, ws.Z, p, cf, ws.W1, ws.engaged, BOOL), True),
                  ("error_norm", (y, y1, K, F8, ct.b_error, F8, F8), False),
                  ("dense_state", (F8, F8, y, f, y1, f1, K, dense, ws.z_tmp), False),
                  ("locate", (I8, I8, F8, F8, F8, F8, F8, y, f, y1, f1, K, dense, p, cf, _surfaces(ws), ws.obs0, ws.obs1,
                              ws.z_tmp, ws.obs_tmp), False)]
    return calls


def _blocks(method: str, pr, ct, out, ws, bs, mesh_sign) -> list[tuple[str, tuple, bool]]:
    """The same for core/block.py's entry (`method` with its _tangent suffix, if any)."""
    row = ct.table_cos[0]
    return [(f"rk_step_lanes_{method}", (bs.S, row, row, F8, F8, bs.P, pr.cf, I8), True),
            ("observe_lanes", (bs.S, F8, F8, bs.P, pr.cf, bs.OB, I8), False),
            ("rhs", (ws.y, ws.f, F8, F8, bs.p_rows[0], pr.cf), False),
            ("observe", (ws.y, F8, F8, bs.p_rows[0], pr.cf, ws.obs0), False),
            ("_scan_lanes", (bs.OB, bs.kv_max, bs.kv_min, bs.kv_old, bs.SC, bs.turning, bs.crossed, BOOL, BOOL),
             False),
            _record_crossings(pr, ct, out, ws, mesh_sign),
            ("settled_period", (out, I8, I8, ct), False)]


def callees(module, entry: str, arguments: tuple) -> list[tuple[str, tuple, bool]]:
    """The callees worth compiling ahead of `entry` (integrate_members_<m>, integrate_blocks_<m>[_tangent]);
    not those numba inlines into it (a small gear train's fixed step: they have no code of their own)."""
    if entry.startswith("integrate_members_"):
        method = entry.removeprefix("integrate_members_")
        pr, ct, out, ws, mesh_sign = arguments[:5]
        calls = _member_loop(method, getattr(module, f"IS_ADAPTIVE_{method}"), pr, ct, out, ws, mesh_sign)
    elif entry.startswith("integrate_blocks_"):
        pr, ct, out, ws, bs, mesh_sign = arguments[:6]
        calls = _blocks(entry.removeprefix("integrate_blocks_"), pr, ct, out, ws, bs, mesh_sign)
    else:
        return []
    return [call for call in calls if getattr(module, call[0]).targetoptions.get("inline") != "always"]


def signature(arguments: tuple) -> tuple:
    """numba's argument types of a call with these arguments (types given as such are kept)."""
    return tuple(a if isinstance(a, types.Type) else numba.typeof(a) for a in arguments)


def _in_cache(dispatcher, sig: tuple) -> bool:
    """Whether numba's on-disk cache holds `dispatcher` compiled for `sig` (numba's own index key)."""
    cache = dispatcher._cache
    key = cache._index_key(sig, dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()


def _needed(dispatcher, sig: tuple) -> bool:
    return sig not in dispatcher.overloads and not _in_cache(dispatcher, sig)


def helper_enabled(cores: int) -> bool:
    """A helper process is used when this process may run on two cores or more (GEARDYN_COMPILE_HELPER=0: never)."""
    if os.environ.get("GEARDYN_COMPILE_HELPER", "1") == "0" or getattr(sys, "frozen", False):
        return False            # (a frozen application's executable is not a Python to run the helper with)
    return cores >= 2


def prepare(module, entry: str, arguments: tuple, cores) -> None:
    """Before `entry` of `module` is first called in this process with `arguments`: if numba
    must compile it, compile it here, its step in a helper process and its observers in
    this one. One process at a time compiles a given entry (a lock file beside the
    kernel's): the others wait, then load it from the cache. cores: the caller's count
    of the cores this process may use (a function, asked only when something compiles)."""
    key = (module.__name__, entry)
    if key in _prepared:
        return
    with _lock:
        if key in _prepared:
            return
        _prepared.add(key)
        try:
            entry_signature = signature(arguments)
            if not _needed(getattr(module, entry), entry_signature):
                return
        except Exception:       # a numba whose internals differ: compile as without this module
            return
        with _one_process(module, entry):
            try:
                if not _needed(getattr(module, entry), entry_signature):
                    return      # another process compiled it while this one waited
                plan = [(name, signature(args), helped) for name, args, helped in callees(module, entry, arguments)]
                plan = [(name, sig, helped) for name, sig, helped in plan if _needed(getattr(module, name), sig)]
            except Exception:
                return
            _compile(module, plan, helper_enabled(cores()))
            getattr(module, entry).compile(entry_signature)


def _compile(module, plan: list[tuple[str, tuple, bool]], with_helper: bool) -> None:
    """The plan's functions: those marked for the helper in a helper process if it can run, the others here."""
    handed = {name: sig for name, sig, helped in plan if helped}
    helper = _start_helper(module, handed) if handed and with_helper else None
    try:
        for name, sig, helped in plan:
            if not (helped and helper is not None):
                getattr(module, name).compile(sig)
        if helper is not None:
            helper.wait(timeout=WAIT_SECONDS)
    except subprocess.TimeoutExpired:   # too slow: the entry compiles the step itself
        pass
    finally:                            # (interrupted, or too slow: leave no helper behind)
        if helper is not None and helper.poll() is None:
            helper.kill()


@contextlib.contextmanager
def _one_process(module, entry: str):
    """Hold `<kernel file>.<entry>.lock` (an OS lock, freed if its holder dies); without it
    after WAIT_SECONDS, or where no lock can be made, go on (numba's cache takes both)."""
    import filelock

    try:
        lock = filelock.FileLock(f"{os.path.splitext(module.__file__)[0]}.{entry}.lock", timeout=WAIT_SECONDS)
        lock.acquire()
    except (filelock.Timeout, OSError):
        yield
        return
    try:
        yield
    finally:
        lock.release()


def _start_helper(module, handed: dict):
    try:
        helper = subprocess.Popen([sys.executable, "-P", os.path.abspath(__file__)], stdin=subprocess.PIPE,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        helper.stdin.write(pickle.dumps((module.__file__, module.__name__, handed)))
        helper.stdin.close()
        return helper
    except (OSError, pickle.PicklingError):
        return None


def _helper_main() -> None:
    """The helper: compile the functions it is sent (numba writes them into its cache)."""
    path, name, handed = pickle.loads(sys.stdin.buffer.read())
    module = load_module(path, name)
    for function, sig in handed.items():
        getattr(module, function).compile(sig)


if __name__ == "__main__":
    _helper_main()
