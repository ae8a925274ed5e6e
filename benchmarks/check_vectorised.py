"""Whether LLVM vectorised the block path's lane functions for a gear train.

    python benchmarks/check_vectorised.py [system] [--form reduced|full]

The block path (kernels/core/block.py) is fast only if LLVM turns the loop over the 16
lanes of `rk_step_lanes_<method>[_tangent]`, `observe_lanes` and the block's scan
`_scan_lanes` into vector code (on a small gear train, inside the block entries numba
inlines them into); a
change to the generated equations or to the lane form can silently leave a loop scalar
(LLVM's remark is then "too many memory checks needed"). This compiles the lane
functions in a throw-away kernel cache (machine code loaded from numba's cache has no IR
to inspect) and counts, in each function's optimised IR, the floating-point products
(multiplications and fused multiply-adds, kernels/fused.py) on vectors against the
scalar ones (the scalar ones are the fallback loop LLVM keeps beside the vector one).
No timing, so the answer does not depend on the machine's load. It takes a minute or two
of compile time.
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("system", nargs="?", default="locomotive", help="preset name or gear-train file")
    parser.add_argument("--form", default="reduced", choices=("reduced", "full"))
    args = parser.parse_args()
    os.environ["GEARDYN_CACHE_DIR"] = tempfile.mkdtemp(prefix="geardyn-vectorised-")
    # compile everything in this process: the first-compile helper (kernels/warmup.py) would
    # compile the steps in another one, and this one would load them without their IR
    os.environ["GEARDYN_COMPILE_HELPER"] = "0"

    import numpy as np
    from numba import types

    import geardyn
    import geardyn.integrate as integrate
    from geardyn.model.states import initial_state

    system = geardyn.load(args.system)
    cs = system.compile(args.form)
    M = max(integrate.lane_min(cs, False), integrate.lane_min(cs, True))
    columns = np.repeat(cs.column[:, None], M, axis=1)
    states = np.repeat(initial_state(system, args.form)[:, None], M, axis=1)
    for method in integrate.FIXED_METHODS:
        for tangent in (False, True):
            integrate.run_fixed(cs, columns, states, 1, 16, method=method, with_tangent=tangent)
    module = integrate.kernel(cs)
    ok = True
    # every lane function compiled on its own (a lane step numba does not inline, as the run
    # compiled it); where numba inlines them (a small gear train), the block entries' own
    # bodies must have at least as many vector operations as the functions they inline
    # (an entry without them has a handful: 4 selects, 8 products, 8 additions)
    f8, vector, flags = types.float64, types.float64[::1], types.boolean[::1]
    scan = (vector,) * 5 + (flags, flags, types.boolean, types.boolean)
    selects, additions = (r"select <\d+ x i1>", r"select i1 "), (r"fadd (?:fast )?<\d+ x double>", r"fadd (?:fast )?double ")
    i8 = types.int64
    checks = [(name, "products", (vector,) * 3 + (f8, f8, vector, vector, i8), (PRODUCTS, SCALAR_PRODUCTS))
              for name in sorted(name for name in dir(module) if name.startswith("rk_step_lanes_"))]
    checks += [("observe_lanes", "products", (vector, f8, f8, vector, vector, vector, i8), (PRODUCTS, SCALAR_PRODUCTS)),
               ("_scan_lanes", "selects", scan, selects), ("_scan_lanes", "additions", scan, additions)]
    alone = {}
    for name, what, signature, patterns in checks:
        dispatcher = getattr(module, name)
        if _inlined(module, name):
            dispatcher.compile(signature)
            ir = dispatcher.inspect_llvm(signature)
        else:
            ir = "".join(dispatcher.inspect_llvm().values())
        alone[name, what] = len(re.findall(patterns[0], ir))
        ok &= _report(name, what, ir, *patterns)
    for entry in sorted(name for name in dir(module) if name.startswith("integrate_blocks_")):
        step = entry.replace("integrate_blocks_", "rk_step_lanes_")
        inlined = [name for name in (step, "observe_lanes", "_scan_lanes") if _inlined(module, name)]
        for ir in getattr(module, entry).inspect_llvm().values():
            body = _own_body(ir, entry)
            for what, patterns in (("products", (PRODUCTS, SCALAR_PRODUCTS)), ("selects", selects),
                                   ("additions", additions)):
                at_least = sum(alone.get((name, what), 0) for name in inlined)
                if at_least:
                    ok &= _report(f"{entry}: {' + '.join(inlined)}", what, body, *patterns, at_least)
    raise SystemExit(0 if ok else 1)


#: products: multiplications and fused multiply-adds (kernels/fused.py), on vectors and on scalars
PRODUCTS = r"fmul (?:fast )?<\d+ x double>|@llvm\.fma\.v\d+f64\("
SCALAR_PRODUCTS = r"fmul (?:fast )?double |@llvm\.fma\.f64\("


def _inlined(module, name: str) -> bool:
    return getattr(module, name).targetoptions.get("inline") == "always"


def _own_body(ir: str, entry: str) -> str:
    """The definition of the compiled function `entry` itself in its module's IR (which also
    holds the callees it links and numba's wrappers)."""
    for match in re.finditer(r"^define [^@]*@(\S+?)\(.*?^}", ir, re.M | re.S):
        name = match.group(1)
        if entry in name and not name.startswith(("cpython", "cfunc")):
            return match.group(0)
    raise SystemExit(f"{entry}: its definition is not in the IR")


def _report(name: str, what: str, ir: str, vector_pattern: str, scalar_pattern: str, least: int = 1) -> bool:
    vector, scalar = len(re.findall(vector_pattern, ir)), len(re.findall(scalar_pattern, ir))
    print(f"{name:45s} vector {what:9s} {vector:5d}   scalar (fallback loop) {scalar:5d}"
          f"   {'vectorised' if vector >= least else 'NOT VECTORISED'}")
    return vector >= least


if __name__ == "__main__":
    main()
