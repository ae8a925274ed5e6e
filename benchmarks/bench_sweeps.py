"""Sweep benchmarks of the bifurcation and map issues, measured in one run.

    python benchmarks/bench_sweeps.py            # Fig. 2 sweep + solve_ivp extrapolation
    python benchmarks/bench_sweeps.py --map      # also the paper-resolution (omega, b) map

Fig. 2 sweep: omega 0.1..3.1 in 301 steps, up and down, three meshes classified with
K_vmax, default SolverConfig, all local cores. The SciPy figure integrates the same
equations (reduced form, numpy right-hand side) with solve_ivp RK45 at rtol = atol =
1e-6 for the forcing periods geardyn actually ran at a few sample points, and
extrapolates by the total number of periods of the sweep (periods at low omega are
longer: the extrapolation uses simulated time, not periods).
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def fig2_sweep():
    import geardyn

    system = geardyn.load("locomotive")
    values = np.linspace(0.1, 3.1, 301)
    geardyn.bifurcation(system, "omega", values[:3], "both")          # compile / load caches
    t0, c0 = time.perf_counter(), time.process_time()
    ds = geardyn.bifurcation(system, "omega", values, "both")
    wall = time.perf_counter() - t0
    print(f"  CPU time / wall time {(time.process_time() - c0) / wall:.2f}")
    periods = (ds["transient_periods"] + ds["record_periods"]).values
    simulated = float((periods * 2 * math.pi / ds["omega"].values[None, :]).sum())
    return system, ds, wall, simulated


def scipy_time_per_tau(system, omegas=(0.5, 1.6, 2.8), periods=8, rtol=1e-6):
    from scipy.integrate import solve_ivp

    from oracle import NumpyModel

    from geardyn.analysis.simulate import initial_state

    rates = []
    for w in omegas:
        s = system.with_params(omega=w)
        compiled = s.compile("reduced")
        f = NumpyModel(compiled)
        y0 = initial_state(s, "reduced")
        T = 2 * math.pi / w
        t0 = time.perf_counter()
        solve_ivp(f, (0.0, periods * T), y0, method="RK45", rtol=rtol, atol=rtol, t_eval=np.arange(periods + 1) * T)
        rates.append((time.perf_counter() - t0) / (periods * T))
    return float(np.mean(rates))


def paper_map(nx=301, ny=31):
    import geardyn

    system = geardyn.load("locomotive")
    geardyn.parameter_map(system, omega=np.linspace(0.1, 3.1, 3), b=np.linspace(0, 1, 2))   # warm up
    t0, c0 = time.perf_counter(), time.process_time()
    geardyn.parameter_map(system, omega=np.linspace(0.1, 3.1, nx), b=np.linspace(0, 1, ny))
    wall = time.perf_counter() - t0
    return wall, (time.process_time() - c0) / wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", action="store_true", help="also time the 301 x 31 map")
    parser.add_argument("--big-map", action="store_true", help="also time the 1001 x 101 map")
    args = parser.parse_args()
    system, ds, wall, simulated = fig2_sweep()
    points = ds.sizes["direction"] * ds.sizes["omega"]
    print(f"Fig. 2 sweep (301 omega, up and down, {points} points): {wall:.1f} s, {points / wall:.1f} points/s")
    rate = scipy_time_per_tau(system)
    scipy_total = rate * simulated
    print(f"solve_ivp RK45 (rtol 1e-6) on the same periods, extrapolated from 3 points: {scipy_total:.0f} s "
          f"on one core -> geardyn (all cores) is {scipy_total / wall:.0f}x faster in wall time")
    if args.map:
        t, ratio = paper_map()
        print(f"paper map 301 x 31, one direction: {t:.1f} s, {301 * 31 / t:.0f} points/s, CPU/wall {ratio:.2f}")
    if args.big_map:
        t, ratio = paper_map(1001, 101)
        print(f"map 1001 x 101, one direction: {t:.1f} s, {1001 * 101 / t:.0f} points/s, CPU/wall {ratio:.2f}")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2:.2f} GB")


if __name__ == "__main__":
    main()
