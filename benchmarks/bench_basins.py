"""Basin benchmarks of the attractor-census issue, measured in one run.

    python benchmarks/bench_basins.py                 # both targets
    python benchmarks/bench_basins.py --image 128     # smaller image (quick look)

* a 256 x 256 basin image of the single pair (the issue's parameters, omega = 0.75,
  x12 in [-1, 3], dx12/dtau in [-2, 2]);
* a 10^4-sample census of the locomotive at omega = 0.576 (up/down coexistence),
  target <= 30 s on 2 cores.

Both on local threads over all cores, default census settings (confirmation included).
A small census first compiles / loads the kernels, so the times exclude compilation.
Reported: wall time, the process's CPU time (user + sys of all threads, which does not
depend on what else the machine runs; on an idle 2-core machine wall ~ CPU / 2) and
the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import time

ISSUE = dict(xi_n2=0.05, eps_n2=0, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1)


def _timed(fn):
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, (time.perf_counter() - t0, time.process_time() - c0, load, os.getloadavg()[0])


def image(n: int):
    import geardyn

    pair = geardyn.load("single-pair").with_params(**ISSUE)
    geardyn.basins(pair, 0.75, x=("x12", -1, 3, 4), y=("v12", -2, 2, 4))
    ds, times = _timed(lambda: geardyn.basins(pair, 0.75, x=("x12", -1, 3, n), y=("v12", -2, 2, n)))
    return ds, times


def census(samples: int):
    import geardyn

    loco = geardyn.load("locomotive")
    geardyn.attractors(loco, 0.576, samples=64)
    ds, times = _timed(lambda: geardyn.attractors(loco, 0.576, samples=samples, seed=0))
    return ds, times


def report(name, ds, times, n):
    from geardyn.sweeps.executors import local_cores

    wall, cpu, load0, load1 = times
    print(f"{name}: {n} start states in {wall:.1f} s wall ({n / wall:.0f} per s) on {local_cores()} cores, "
          f"{cpu:.1f} s CPU (load average {load0:.1f} -> {load1:.1f}); "
          f"mean transient {ds['transient_periods'].values.mean():.0f} periods")
    for a in range(ds.sizes["attractor"]):
        print(f"  {' / '.join(ds['motion'].values[a])}: {float(ds['fraction'][a]):.4f} "
              f"[{float(ds['fraction_low'][a]):.4f}, {float(ds['fraction_high'][a]):.4f}]")
    if int(ds["failed_count"]):
        print(f"  diverged: {float(ds['failed_fraction']):.4f}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--image", type=int, default=256, help="image side (0: skip)")
    parser.add_argument("--census", type=int, default=10_000, help="locomotive start states (0: skip)")
    args = parser.parse_args()
    if args.image:
        ds, times = image(args.image)
        report(f"single-pair basin image {args.image} x {args.image}", ds, times, args.image ** 2)
    if args.census:
        ds, times = census(args.census)
        report("locomotive census at omega = 0.576", ds, times, args.census)


if __name__ == "__main__":
    main()
