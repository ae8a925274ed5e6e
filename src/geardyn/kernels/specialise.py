"""Compile the integration core for one gear train, and keep it on disk.

The generated equations (geardyn/model/codegen.py), the steps written out per tableau
(stages.py, lanes.py) and the core's modules (core/) go into one Python file named by a
hash of its text; numba compiles it with `cache=True`. The core calls `rhs`, `jvp` and
`observe` as globals of that file, so they are direct calls into straight-line code, and
a later process finds the file and numba's cache beside it. This is the CPU target; a
GPU target would compile the same equations as device functions with its own driver.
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

from geardyn.kernels import arguments
from geardyn.kernels import fused as fused_module
from geardyn.kernels.core import block, drive, events, observers, step
from geardyn.kernels.lanes import VECTOR, block_methods, lane_source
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
#: arguments.py's stats rows, status codes and divergence limit, written into the text as
#: literals (so the key hashes their values)
SHARED_CONSTANTS = ("ACCEPTED", "REJECTED", "EVENTS", "RHS_EVALUATIONS", "STATUS", "SETTLED", "OK", "DIVERGED",
                    "MAX_STEPS", "STEP_UNDERFLOW", "DIVERGENCE_LIMIT")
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
    fuse=False: before kernels/fused.py fuses products and sums, the text the key hashes
    (the fused text follows from it and fused.py's digest, and fusing takes 0.3 s)."""
    generated = fused_module.fused if fuse else str
    parts = ['"""geardyn: integration core specialised for one gear train (generated; do not edit)."""',
             "import math", "import llvmlite.binding", "import numba", "import numpy as np",
             "# LLVM's loop vectoriser leaves loops of fewer than 16 iterations scalar; the lane",
             "# loops' inner loops have VECTOR (kernels/lanes.py). Process-wide, set before numba",
             "# compiles this file's functions; it changes no result (nothing is reassociated).",
             f'llvmlite.binding.set_option("geardyn", "-vectorizer-min-trip-count={VECTOR}")',
             f"from geardyn.kernels.fused import fma  # kernels/fused.py {_FUSED_DIGEST}", "",
             *(f"{name} = {getattr(arguments, name)!r}" for name in SHARED_CONSTANTS), "",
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
    """What numba inlines besides INLINE for a train of n_state state numbers: a small
    train's fixed steps into the member loop, and its lane steps, scan and `observe_lanes`
    into the block entries. A call passes each array as seven words, which costs as much
    as the single pair's whole step. Inlined, a larger train's step ran slower (the
    locomotive: its body crowds the loop's registers) or compiled nearly twice as long
    (the idler), so larger trains keep the calls (benchmarks/README.md, seventh and
    fourteenth sessions)."""
    if n_state > INLINE_STEP_MAX_STATE:
        return frozenset()
    fixed = [name for name, tableau in METHODS.items() if not tableau.adaptive]
    lanes = [f"rk_step_lanes_{name}" for name in block_methods(METHODS)]
    return frozenset([f"rk_step_{name}" for name in fixed] + lanes + ["_scan_lanes", "observe_lanes"])


_DEF = re.compile(r"^def (\w+)\(", re.MULTILINE)


#: functions numba inlines: a call costs more than these bodies (arguments through memory,
#: an error check), and each function compiled on its own costs compile time
INLINE = frozenset({"dead_zone", "record_section", "record_series", "record_kv", "refine_kv", "side_of",
                    "surface", "n_surfaces", "surface_tables", "renormalise_tangent", "start_extremes",
                    "finite_and_bounded", "engagement_from_sides", "stage_phases", "_position_rate", "hermite",
                    "hermite_slope", "refine_peak", "lane_row", "_start_kv", "_flush_kv", "_surfaces", "_mirror_surfaces",
                    "_mirror_sides", "_side_change", "_flush_counts", "surface_sign"})
#: gear trains with at most this many state numbers get their steps inlined (inlined_for_size)
INLINE_STEP_MAX_STATE = 4


def _decorate(match: re.Match, inlined: frozenset) -> str:
    # _nrt=False: the kernels allocate nothing, and counting references of every array
    # view costs more than the equations. Other calls are left to LLVM: numba inlining the
    # whole core ran 15 % faster but tripled the cold compile (45 against 16 s)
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
