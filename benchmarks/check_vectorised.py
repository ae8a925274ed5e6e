"""Whether LLVM vectorised the block path's lane functions for a gear train.

    python benchmarks/check_vectorised.py [system] [--form reduced|full]

The block path (kernels/core/block.py) is fast only if LLVM turns the loop over the 16
lanes of `rk_step_lanes_<method>[_tangent]`, `observe_lanes` and the block's scan
`_scan_lanes` into vector code; a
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

    import geardyn
    import geardyn.integrate as integrate
    from geardyn.model.states import initial_state

    system = geardyn.load(args.system)
    cs = system.compile(args.form)
    M = integrate.LANE_MIN
    columns = np.repeat(cs.column[:, None], M, axis=1)
    states = np.repeat(initial_state(system, args.form)[:, None], M, axis=1)
    for method in integrate.FIXED_METHODS:
        for tangent in (False, True):
            integrate.run_fixed(cs, columns, states, 1, 16, method=method, with_tangent=tangent)
    module = integrate.kernel(cs)
    names = [name for name in dir(module) if name.startswith("rk_step_lanes_")] + ["observe_lanes"]
    ok = True
    for name in sorted(names):
        for ir in getattr(module, name).inspect_llvm().values():
            # products: multiplications and fused multiply-adds (kernels/fused.py)
            ok &= _report(name, "products", ir, r"fmul (?:fast )?<\d+ x double>|@llvm\.fma\.v\d+f64\(",
                          r"fmul (?:fast )?double |@llvm\.fma\.f64\(")
    # the block's scan (core/block.py) has no products: its selects, and the counts it adds
    # up without a crossing buffer (a run-time flag, so both of its surface loops are in it)
    for ir in module._scan_lanes.inspect_llvm().values():
        ok &= _report("_scan_lanes", "selects", ir, r"select <\d+ x i1>", r"select i1 ")
        ok &= _report("_scan_lanes", "additions", ir, r"fadd (?:fast )?<\d+ x double>", r"fadd (?:fast )?double ")
    raise SystemExit(0 if ok else 1)


def _report(name: str, what: str, ir: str, vector_pattern: str, scalar_pattern: str) -> bool:
    vector, scalar = len(re.findall(vector_pattern, ir)), len(re.findall(scalar_pattern, ir))
    print(f"{name:32s} vector {what:9s} {vector:5d}   scalar (fallback loop) {scalar:5d}"
          f"   {'vectorised' if vector else 'NOT VECTORISED'}")
    return vector > 0


if __name__ == "__main__":
    main()
