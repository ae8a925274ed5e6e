"""Compile the integration core for one gear train, and keep it on disk.

The generated equations of a system (geardyn/model/codegen.py) and the core's modules
(core/step.py, events.py, observers.py, drive.py, block.py) and the lane forms of the
fixed steps (kernels/lanes.py) are written into one Python file whose
name is a hash of its whole text, then every function in it is compiled by numba with
`cache=True`. The core calls `rhs`, `jvp` and `observe` as plain globals of that file, so
they are direct calls into straight-line code. A second process, a Dask worker or a later
session finds the file and numba's cache beside it, and loads the machine code instead
of compiling (see `geardyn bench` for the times). numba compiles a function at its first
call, so a process pays for a member loop or a block entry only when it runs one.

This is the CPU target; a GPU target would compile the same generated equations as
device functions and bring its own driver (one thread per member).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import re
import tempfile
import threading
from pathlib import Path
from types import ModuleType

import numba

from geardyn.kernels import fused as fused_module
from geardyn.kernels.core import block, drive, events, observers, step
from geardyn.kernels.lanes import block_methods, lane_source
from geardyn.kernels.stages import step_source
from geardyn.kernels.tableau import METHODS
from geardyn.kernels.warmup import load_module
from geardyn.model.codegen import GeneratedEquations

#: the core's modules, in the order they are written into a specialised file
CORE_MODULES = (step, events, observers, drive, block)
#: per module, its template function and the tableaux it is written out for (METHOD replaced
#: by the name, so each copy calls its own tableau's step)
TEMPLATES = {drive: (drive.integrate_members_METHOD, lambda: list(METHODS)),
             block: (block.integrate_blocks_METHOD, lambda: block_methods(METHODS))}
#: the generated file names this, so a change to `fma` makes new files (numba's cache of a
#: file does not follow what it imports)
_FUSED_DIGEST = hashlib.sha256(inspect.getsource(fused_module).encode()).hexdigest()[:12]
_lock = threading.Lock()
_loaded: dict[str, ModuleType] = {}


def cache_dir() -> Path:
    """Where specialised kernels live: $GEARDYN_CACHE_DIR, else ~/.cache/geardyn/kernels."""
    configured = os.environ.get("GEARDYN_CACHE_DIR")
    base = Path(configured) if configured else Path.home() / ".cache" / "geardyn" / "kernels"
    try:
        base.mkdir(parents=True, exist_ok=True)
        probe = base / f".write-test-{os.getpid()}"
        probe.touch()
        probe.unlink()
    except OSError:
        base = Path(tempfile.gettempdir()) / "geardyn-kernels"
        base.mkdir(parents=True, exist_ok=True)
    return base


def module_source(equations: GeneratedEquations, fuse: bool = True) -> str:
    """The whole text of one specialised kernel module, with its numba decorators.

    fuse=False: the generated statements before their products and sums are fused
    (kernels/fused.py), the text the kernel's key hashes: the fused text is a function of
    it and of fused.py, whose digest it names, and fusing costs 0.3 s a process."""
    generated = fused_module.fused if fuse else str
    parts = ['"""geardyn: integration core specialised for one gear train (generated; do not edit)."""',
             "import math", "import numba", "import numpy as np",
             f"from geardyn.kernels.fused import fma  # kernels/fused.py {_FUSED_DIGEST}", "",
             generated(equations.source), "# ---- the steps of every tableau (kernels/stages.py)",
             generated(step_source(METHODS, equations)), "# ---- the same in lane form (kernels/lanes.py)",
             generated(lane_source(METHODS, equations))]
    for module in CORE_MODULES:
        text = inspect.getsource(module)
        if module in TEMPLATES:
            function, names = TEMPLATES[module]
            template = inspect.getsource(function)
            text = text.replace(template, "\n\n".join(template.replace("_METHOD", f"_{name}") for name in names()))
        parts.append(f"# ---- {module.__name__}\n{text}")
    inline = INLINE | inlined_for_size(equations.n_state)
    return _DEF.sub(lambda match: _decorate(match, inline), "\n".join(parts))


def inlined_for_size(n_state: int) -> frozenset:
    """What numba inlines besides INLINE for a gear train of n_state state numbers: a
    small train's fixed steps into the member loop, its lane steps, scan and observing
    into the block entries.

    A call of the step passes fifteen arrays (about a hundred words through the stack),
    which costs about as much as the whole step of the single pair. Measured (single
    trajectory, interleaved; a fresh process's first call with an empty cache):
    single pair (2 states) 90 -> 61 ns a step, first call 10.6 -> 14.0 s; three-gear idler
    (12) 171 -> 142 ns, but 13.3 -> 24.8 s, as its step is no longer compiled beside the
    loop in a second process (kernels/warmup.py); locomotive (22) 309 -> 335 ns, its larger
    body crowding the loop's registers. Embedded pairs keep the call: their loop steps in
    two places.

    The block entries of such a train inline their lane steps, the per-step scan and
    `observe_lanes` too: called every block-step with five, seven and four arrays, they
    cost the single pair's ensemble 7.3-7.4 ns a member-step, inlined 6.0-6.1 (with only
    the step called: 6.2-6.4; settled ensembles of 256, 4 alternating rounds). On the
    locomotive, inlining the scan and `observe_lanes` made no difference this host could
    resolve (48-59 against 50-60 ns, 4 rounds) and its first compile took 1-2 s longer,
    so larger trains keep the calls. LLVM vectorises the inlined loops inside the entries
    (benchmarks/check_vectorised.py)."""
    if n_state > INLINE_STEP_MAX_STATE:
        return frozenset()
    fixed = [name for name, tableau in METHODS.items() if not tableau.adaptive]
    lanes = [f"rk_step_lanes_{name}" for name in block_methods(METHODS)]
    return frozenset([f"rk_step_{name}" for name in fixed] + lanes + ["_scan_lanes", "observe_lanes"])


_DEF = re.compile(r"^def (\w+)\(", re.MULTILINE)


#: functions inlined by numba itself. A call between two compiled functions goes through a
#: pointer with an error check and its arguments through memory, which costs more than
#: these bodies; and every function numba compiles on its own costs time, twice when a
#: call site passes a literal (numba compiles a version for it)
INLINE = frozenset({"dead_zone", "record_section", "record_series", "record_kv", "refine_kv", "side_of",
                    "surface", "n_surfaces", "surface_tables", "renormalise_tangent", "start_extremes",
                    "finite_and_bounded", "engagement_from_sides", "stage_phases", "_position_rate", "hermite",
                    "hermite_slope", "refine_peak", "lane_row", "_start_kv", "_flush_kv", "_surfaces", "_mirror_surfaces",
                    "_mirror_sides", "_side_change", "_flush_counts", "surface_sign"})
#: gear trains with at most this many state numbers get their steps inlined (inlined_for_size)
INLINE_STEP_MAX_STATE = 4


def _decorate(match: re.Match, inlined: frozenset) -> str:
    # no reference counting (_nrt=False): the kernels allocate nothing and only borrow the
    # caller's arrays, and counting every array view costs more than the equations. Calls
    # are left to LLVM's inliner: numba-level inlining of the whole core into the member
    # loop ran 15 % faster but tripled the compile time (45 s against 16 s, cold)
    inline = ', inline="always"' if match.group(1) in inlined else ""
    return f'@numba.njit(cache=True, nogil=True, error_model="numpy", _nrt=False{inline})\n{match.group(0)}'


def kernel_module(equations: GeneratedEquations) -> ModuleType:
    """The compiled core for these equations (built, or loaded from disk, once per process)."""
    key = hashlib.sha256(f"{numba.__version__}\n{module_source(equations, fuse=False)}".encode()).hexdigest()[:24]
    with _lock:
        if key in _loaded:
            return _loaded[key]
        path = cache_dir() / f"geardyn_kernel_{key}.py"
        if not path.exists():
            # named by the hash of what it is made from, and written whole (atomic: another
            # process may be writing the same file), so a file that exists is the right one
            tmp = path.with_suffix(f".tmp{os.getpid()}.{threading.get_ident()}")
            tmp.write_text(module_source(equations))
            os.replace(tmp, path)
        module = load_module(path, f"geardyn_kernel_{key}")
        _loaded[key] = module
        return module
