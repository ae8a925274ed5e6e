"""Sweep benchmarks of the bifurcation and map issues, measured in one run.

    python benchmarks/bench_sweeps.py            # Fig. 2 sweep + solve_ivp extrapolation
    python benchmarks/bench_sweeps.py --map      # also the paper-resolution (omega, b) map

Fig. 2 sweep: omega 0.1..3.1 in 301 steps, up and down, three meshes classified with
K_vmax, default SolverConfig, all local cores. The SciPy figure integrates the same
equations (reduced form, numpy right-hand side) with solve_ivp RK45 at rtol = atol =
1e-6 for the forcing periods geardyn actually ran at a few sample points, and
extrapolates by the total number of periods of the sweep (periods at low omega are
longer: the extrapolation uses simulated time, not periods).

    python benchmarks/bench_sweeps.py --map --dask          # the map on 1 and on 2 Dask workers
    python benchmarks/bench_sweeps.py --map --dask --pairs 3   # ... three alternating pairs, their median
    python benchmarks/bench_sweeps.py --map-size 1001 11    # any map size (x values, rows)
    python benchmarks/bench_sweeps.py --skip-sweep --big-map

Every map runs in a fresh child process (so that its peak RSS is its own), writing a
Zarr store in a temporary directory as `geardyn map` does (`--in-memory`: no store),
after a tiny warm-up map that loads the kernels. It prints the wall time, CPU time /
wall time of the process (all its threads; for Dask only the client's), the peak RSS
(`ru_maxrss`, which includes the summary `geardyn map` prints at the end), the RSS after
each quarter of the rows was stored, which shows whether memory grows with the map, and
the RSS once the map is returned (with a store: opened lazily from it). The Dask runs start a LocalCluster of N worker
processes (1 thread each), warm every worker up with a tiny map, then time the map;
their ratio is the speed-up of the second worker.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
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


def _rss_gb() -> float:
    """Resident set size of this process now (GB)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024 ** 3


def _peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2


def _warm_worker():
    """Load the kernels on a Dask worker (run there by client.run)."""
    import geardyn

    geardyn.parameter_map(geardyn.load("locomotive"), omega=np.linspace(0.1, 3.1, 3), b=np.linspace(0, 1, 2),
                          workers=1)
    return os.getpid()


def map_child(nx: int, ny: int, dask_workers: int = 0, in_memory: bool = False) -> dict:
    """One map, timed in this (fresh) process: wall, CPU/wall, peak RSS, RSS per quarter of rows."""
    import geardyn

    system = geardyn.load("locomotive")
    client = cluster = None
    kw = {}
    if dask_workers:
        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=dask_workers, threads_per_worker=1, processes=True, dashboard_address=":0")
        client = Client(cluster)
        client.run(_warm_worker)
        kw["client"] = client
    else:
        geardyn.parameter_map(system, omega=np.linspace(0.1, 3.1, 3), b=np.linspace(0, 1, 2))   # warm up
    # load-independent balance: every task's thread CPU time and the thread that ran it
    import threading

    from geardyn.sweeps import parameter_map as pm_module

    tasks_cpu = []
    compute_rows = pm_module.compute_rows

    def timed_rows(task, progress=None):
        c = time.thread_time()
        rows = compute_rows(task, progress)
        tasks_cpu.append((threading.get_ident(), time.thread_time() - c))
        return rows

    pm_module.compute_rows = timed_rows
    rows_done, samples = [0], []

    def progress(points, rows):
        if rows:
            rows_done[0] += rows
            samples.append((rows_done[0], round(_rss_gb(), 3)))

    with tempfile.TemporaryDirectory() as tmp:
        store = None if in_memory else os.path.join(tmp, "map.zarr")
        rss0 = _rss_gb()
        t0, c0 = time.perf_counter(), time.process_time()
        ds = geardyn.parameter_map(system, omega=np.linspace(0.1, 3.1, nx), b=np.linspace(0, 1, ny), store=store,
                                   progress=progress, **kw)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        rss_returned = _rss_gb()
        # what `geardyn map` does next: the summary per mesh (reads status, motion_nti per mesh, kv_max)
        import io

        from rich.console import Console

        from geardyn.cli.map import summary

        t1 = time.perf_counter()
        summary(ds, Console(file=io.StringIO()))
        summary_wall = time.perf_counter() - t1
        del ds
    if client is not None:
        client.close()
        cluster.close()
    quarters = [next(s for s in samples if s[0] >= q * ny / 4) for q in (1, 2, 3, 4)] if samples else []
    per_thread = {}
    for tid, c in tasks_cpu:
        per_thread[tid] = per_thread.get(tid, 0.0) + c
    balance = sum(per_thread.values()) / max(per_thread.values()) if per_thread else float("nan")
    return {"tasks": len(tasks_cpu), "task_cpu": round(sum(per_thread.values()), 1), "balance_bound": balance,
            "nx": nx, "ny": ny, "dask_workers": dask_workers, "wall": wall, "cpu_wall": cpu / wall,
            "rss_start_gb": round(rss0, 3), "rss_quarters_gb": quarters, "peak_rss_gb": round(_peak_gb(), 3),
            "rss_returned_gb": round(rss_returned, 3), "summary_wall": summary_wall,
            "lazy": store is not None,
            "load_average": os.getloadavg()}


def paper_map(nx=301, ny=31, dask_workers=0, in_memory=False) -> dict:
    """map_child in a fresh Python process (its own peak RSS)."""
    cmd = [sys.executable, __file__, "--child", str(nx), str(ny), str(dask_workers)] + (["--in-memory"] if in_memory
                                                                                       else [])
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode:
        sys.stderr.write(out.stderr)
        raise SystemExit(f"map child failed ({out.returncode})")
    return json.loads(out.stdout.strip().splitlines()[-1])


def report_map(r: dict) -> None:
    where = f"{r['dask_workers']} Dask worker(s)" if r["dask_workers"] else "local threads"
    print(f"map {r['nx']} x {r['ny']}, one direction, {where}: {r['wall']:.1f} s, "
          f"{r['nx'] * r['ny'] / r['wall']:.0f} points/s, CPU/wall {r['cpu_wall']:.2f}, peak RSS "
          f"{r['peak_rss_gb']:.2f} GB (RSS {r['rss_start_gb']:.2f} GB at the start; after each quarter of the rows "
          f"{', '.join(f'{g:.2f}' for _, g in r['rss_quarters_gb'])} GB; {r['rss_returned_gb']:.2f} GB with the "
          f"map returned{' (lazy, from the store)' if r['lazy'] else ' (in memory)'}); load average at the end "
          f"{', '.join(f'{v:.2f}' for v in r['load_average'])}")
    print(f"  then the summary of `geardyn map` (status, motions per mesh, K_vmax): {r['summary_wall']:.1f} s")
    if r["tasks"]:
        print(f"  {r['tasks']} row groups, {r['task_cpu']:.1f} s thread CPU in them; balance bound (their CPU / the "
              f"busiest thread's, what CPU/wall would be on idle cores without serial phases) {r['balance_bound']:.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", action="store_true", help="also time the 301 x 31 map")
    parser.add_argument("--big-map", action="store_true", help="also time the 1001 x 101 map")
    parser.add_argument("--map-size", nargs=2, type=int, metavar=("NX", "NY"), help="also time an NX x NY map")
    parser.add_argument("--dask", action="store_true", help="time the maps on 1 and 2 local Dask workers too")
    parser.add_argument("--pairs", type=int, default=1, metavar="N",
                        help="with --dask: N alternating (1 worker, 2 workers) pairs, each pair's ratio and the median "
                             "(the host's speed drifts between runs)")
    parser.add_argument("--in-memory", action="store_true", help="maps without a store (held in memory)")
    parser.add_argument("--skip-sweep", action="store_true", help="no Fig. 2 sweep, no solve_ivp")
    parser.add_argument("--child", nargs=3, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(map_child(*args.child, in_memory=args.in_memory)))
        return
    print(f"load average at the start {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if not args.skip_sweep:
        system, ds, wall, simulated = fig2_sweep()
        points = ds.sizes["direction"] * ds.sizes["omega"]
        print(f"Fig. 2 sweep (301 omega, up and down, {points} points): {wall:.1f} s, {points / wall:.1f} points/s")
        rate = scipy_time_per_tau(system)
        scipy_total = rate * simulated
        print(f"solve_ivp RK45 (rtol 1e-6) on the same periods, extrapolated from 3 points: {scipy_total:.0f} s "
              f"on one core -> geardyn (all cores) is {scipy_total / wall:.0f}x faster in wall time")
        print(f"peak RSS of the sweep process {_peak_gb():.2f} GB")
    sizes = ([(301, 31)] if args.map else []) + ([(1001, 101)] if args.big_map else []) + \
        ([tuple(args.map_size)] if args.map_size else [])
    for nx, ny in sizes:
        report_map(paper_map(nx, ny, in_memory=args.in_memory))
        if args.dask:
            ratios = []
            for _ in range(max(args.pairs, 1)):
                one = paper_map(nx, ny, 1, args.in_memory)
                report_map(one)
                two = paper_map(nx, ny, 2, args.in_memory)
                report_map(two)
                ratios.append(one["wall"] / two["wall"])
                print(f"  two Dask workers / one: {ratios[-1]:.2f}x faster")
            if len(ratios) > 1:
                print(f"  two Dask workers / one, {len(ratios)} alternating pairs: median {np.median(ratios):.2f}x "
                      f"({', '.join(f'{r:.2f}' for r in ratios)})")


if __name__ == "__main__":
    main()
