"""Speed of `geardyn runup` on the locomotive over the Fig. 2 range (omega 0.1 .. 3.1).

    python benchmarks/bench_runup.py                    # the CLI command, as a user runs it
    python benchmarks/bench_runup.py --rate 1e-4 --json out.json

Measured (see benchmarks/README.md, section "Run-up"):

- the whole `geardyn runup --system locomotive --start 0.1 --stop 3.1 --rate R` command with
  its progress bar, NetCDF output and figure, wall time of the subprocess (import, kernel
  load from the cache, the ramp, writing);
- the ramp alone (`attrs["wall_seconds"]`: the chain of segments), and segments per second;
- the CPU load of the machine at the start (other developers share the 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import xarray as xr


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1e-4)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        out, fig = Path(tmp) / "runup.nc", Path(tmp) / "runup.png"
        cmd = [sys.executable, "-m", "geardyn", "runup", "--system", "locomotive", "--start", "0.1", "--stop", "3.1",
               "--rate", repr(args.rate), "-o", str(out), "--plot", str(fig)]
        # warm the kernel cache first, so the timed run measures what a user sees on a second run
        subprocess.run(cmd[:-4] + ["--stop", "0.11", "--quiet"], check=True, capture_output=True)
        start = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - start
        ds = xr.open_dataset(out)
        result = {"rate": args.rate, "segments": int(ds.sizes["segment"]), "command_seconds": round(wall, 2),
                  "ramp_seconds": round(float(ds.attrs["wall_seconds"]), 2),
                  "segments_per_second": round(ds.sizes["segment"] / float(ds.attrs["wall_seconds"]), 1),
                  "load_average_at_start": round(load, 2), "cpus": os.cpu_count()}
        ds.close()
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
