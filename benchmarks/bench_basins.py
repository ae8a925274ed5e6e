"""Basin benchmarks of the attractor-census issue, measured in one run.

    python benchmarks/bench_basins.py                 # both targets
    python benchmarks/bench_basins.py --image 128     # smaller image (quick look)

* a 256 x 256 basin image of the single pair (the issue's parameters, omega = 0.75,
  x12 in [-1, 3], dx12/dtau in [-2, 2]);
* a 10^4-sample census of the locomotive at omega = 0.576 (up/down coexistence),
  target <= 30 s on 2 cores.

Both on local threads over all cores, default census settings (confirmation included).
A small census first compiles / loads the kernels, so the times exclude compilation.
"""

from __future__ import annotations

import argparse
import time

ISSUE = dict(xi_n2=0.05, eps_n2=0, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def image(n: int):
    import geardyn

    pair = geardyn.load("single-pair").with_params(**ISSUE)
    geardyn.basins(pair, 0.75, x=("x12", -1, 3, 4), y=("v12", -2, 2, 4))
    ds, wall = _timed(lambda: geardyn.basins(pair, 0.75, x=("x12", -1, 3, n), y=("v12", -2, 2, n)))
    return ds, wall


def census(samples: int):
    import geardyn

    loco = geardyn.load("locomotive")
    geardyn.attractors(loco, 0.576, samples=64)
    ds, wall = _timed(lambda: geardyn.attractors(loco, 0.576, samples=samples, seed=0))
    return ds, wall


def report(name, ds, wall, n):
    from geardyn.sweeps.executors import local_cores

    print(f"{name}: {n} start states in {wall:.1f} s ({n / wall:.0f} per s) on {local_cores()} cores; "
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
        ds, wall = image(args.image)
        report(f"single-pair basin image {args.image} x {args.image}", ds, wall, args.image ** 2)
    if args.census:
        ds, wall = census(args.census)
        report("locomotive census at omega = 0.576", ds, wall, args.census)


if __name__ == "__main__":
    main()
