"""Speed of periodic-orbit shooting and continuation, and the same shooting with SciPy.

    python benchmarks/bench_orbits.py                 # Newton step, single-pair branch, SciPy side by side
    python benchmarks/bench_orbits.py --branch        # also the locomotive's period-1 branch 0.1 .. 1.0
    python benchmarks/bench_orbits.py --json out.json

Measured (see benchmarks/README.md, section "Periodic orbits"):

- one Newton step on the locomotive at omega = 0.75 (the monodromy over one period with the
  clearance events located, plus the map itself), serial and with the members spread over
  the cores;
- a full `periodic_orbit` solve on the locomotive;
- the single pair's S-shaped branch (omega 0.58 .. 0.8, three events located);
- with --branch: the locomotive's period-1 branch from omega = 0.1 to 1.0, every event located;
- SciPy: the same Newton step with `solve_ivp` (DOP853, rtol 1e-11, the switching surfaces as
  terminal events and a restart on each) and a central finite-difference Jacobian, on the same
  reduced equations (the numpy oracle `tests/oracle.py`), in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import geardyn
from geardyn.analysis import orbits
from geardyn.analysis.branches import continuation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracle import NumpyModel  # noqa: E402


def _best(fn, repeats):
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def scipy_map(compiled, y0, rtol=1e-11, atol=1e-13):
    """One forcing period with solve_ivp DOP853; a terminal event on every clearance surface."""
    f = NumpyModel(compiled)
    lay = compiled.layout
    nc, nm = compiled.n_coord, compiled.n_mesh
    G = np.zeros((nm, nc))
    for j in range(nm):
        np.add.at(G[j], compiled.G_idx[j], compiled.G_val[j])
    gm, gb = compiled.column[lay.block("mesh_gap")], compiled.column[lay.block("bearing_gap")]
    te, pc, ps = (compiled.column[lay.block(n)] for n in ("te_amplitude", "phase_cos", "phase_sin"))
    om, ted, bc = float(compiled.column[0]), float(compiled.te_in_deformation), compiled.bearing_coord

    def surfaces(t, y):
        cj = math.cos(om * t) * pc - math.sin(om * t) * ps
        x = G @ y[:nc] - ted * te * cj
        p = y[:nc][bc]
        return np.concatenate([x - gm, x + gm, p - gb, p + gb])

    n_ev = 2 * nm + 2 * len(bc)
    events = []
    for k in range(n_ev):
        ev = (lambda k: lambda t, y: surfaces(t, y)[k])(k)
        ev.terminal = True
        events.append(ev)
    T = 2 * math.pi / om
    t, y = 0.0, np.array(y0, dtype=float)
    while t < T * (1 - 1e-14):
        sol = solve_ivp(f, (t, T), y, method="DOP853", rtol=rtol, atol=atol, events=events)
        t, y = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:             # on a surface: step over it (the field is continuous)
            h = min(1e-10 * T, T - t)
            y = y + h * f(t, y)
            t += h
    return y


def scipy_newton_step(compiled, y, fd_step=1e-4):
    """Map and central-difference monodromy with solve_ivp (a larger step than geardyn's 1e-6:
    solve_ivp's step control makes its map too rough for smaller differences)."""
    n = y.size
    h = fd_step * np.maximum(1.0, np.abs(y))
    image = scipy_map(compiled, y)
    M = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h[k]
        M[:, k] = (scipy_map(compiled, y + e) - scipy_map(compiled, y - e)) / (2 * h[k])
    return image, M


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--branch", action="store_true", help="also the locomotive branch omega 0.1 .. 1.0")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    out = {}
    loco = geardyn.load("locomotive").with_params(omega=0.75)
    orbit = geardyn.periodic_orbit(loco)                       # also compiles/warms the kernels
    y = orbit["orbit_state"].values
    for parallel in (False, True):
        shooter = orbits.Shooter(loco, 1, {"parallel": parallel})
        col = shooter.compiled.column
        orbits.monodromy(shooter, y, col)
        t = _best(lambda: orbits.monodromy(shooter, y, col), args.repeats)
        key = "newton_step_locomotive_" + ("parallel" if parallel else "serial") + "_s"
        out[key] = t
        print(f"Newton step, locomotive, omega = 0.75 ({'parallel' if parallel else 'serial'}, "
              f"{2 * y.size + 1} members): {1e3 * t:.1f} ms")
    out["monodromy_method"] = orbits.MONODROMY_METHOD
    t = _best(lambda: geardyn.periodic_orbit(loco, guess=y + 1e-3), args.repeats)
    out["periodic_orbit_locomotive_s"] = t
    print(f"periodic_orbit, locomotive, from a guess 1e-3 off: {t:.3f} s")
    pair = geardyn.load("single-pair")
    # the single pair's kernels are compiled (or loaded from the cache) before the clock starts:
    # a cold cache costs ~27 s CPU of numba compilation, which is not the branch's cost
    t0 = time.perf_counter()
    geardyn.periodic_orbit(pair, omega=0.58)
    out["single_pair_warmup_s"] = time.perf_counter() - t0
    print(f"single pair: kernels compiled or loaded in {out['single_pair_warmup_s']:.2f} s (not timed below)")
    t0 = time.perf_counter()
    branch = continuation(pair, "omega", 0.58, 0.8, step=0.02)
    out["single_pair_branch_s"] = time.perf_counter() - t0
    out["single_pair_branch_points"] = int(branch.sizes["point"])
    print(f"single pair branch 0.58 .. 0.8: {out['single_pair_branch_s']:.2f} s, {branch.sizes['point']} points, "
          f"events {list(branch['event_kind'].values)}")
    # SciPy side by side: the same Newton step (map + central FD monodromy)
    cs = loco.compile("reduced")
    t0 = time.perf_counter()
    image, M_scipy = scipy_newton_step(cs, y)
    out["scipy_newton_step_locomotive_s"] = time.perf_counter() - t0
    out["scipy_vs_geardyn_monodromy_max_diff"] = float(np.abs(M_scipy - orbit["monodromy"].values).max())
    out["scipy_fixed_point_residual"] = float(np.abs(image - y).max())
    print(f"SciPy solve_ivp DOP853 Newton step, locomotive: {out['scipy_newton_step_locomotive_s']:.1f} s "
          f"({out['scipy_newton_step_locomotive_s'] / out['newton_step_locomotive_serial_s']:.0f}x the serial "
          f"geardyn step); max |M_scipy - M_geardyn| = {out['scipy_vs_geardyn_monodromy_max_diff']:.2e}, "
          f"SciPy |Phi(y) - y| = {out['scipy_fixed_point_residual']:.1e}")
    if args.branch:
        import os

        base = geardyn.load("locomotive")
        t0, c0 = time.perf_counter(), time.process_time()
        b = continuation(base, "omega", 0.1, 1.0, step=0.02, max_step=0.2)
        out["locomotive_branch_s"] = time.perf_counter() - t0
        # CPU time of the process (both threads): what the branch costs on an idle machine
        out["locomotive_branch_cpu_s"] = time.process_time() - c0
        out["load_average"] = os.getloadavg()[0]
        out["locomotive_branch_points"] = int(b.sizes["point"])
        out["locomotive_branch_events"] = [f"{k} {v:.9g} {s}".strip() for k, v, s in
                                           zip(b["event_kind"].values, b["event_value"].values, b["event_surface"].values)]
        print(f"locomotive period-1 branch 0.1 .. 1.0: {out['locomotive_branch_s']:.1f} s wall, "
              f"{out['locomotive_branch_cpu_s']:.1f} s CPU (load average {out['load_average']:.1f}), "
              f"{b.sizes['point']} points, {b.sizes['event']} events")
        for line in out["locomotive_branch_events"]:
            print("   ", line)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
