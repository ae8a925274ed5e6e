"""A cost model of a parameter map's kernel work under different row layouts.

    python benchmarks/map_cost_model.py                     # the paper's map (computed, about 15 s)
    python benchmarks/map_cost_model.py --store map.zarr    # a map already computed (`geardyn map --out`)
    python benchmarks/map_cost_model.py --workers 4

How the rows of a map are grouped decides how many of the kernel's lanes compute copies:
at every x a group's points advance in blocks of `integrate.LANES` members in lockstep,
and a block runs its transient until its slowest member has settled and records as long
as its longest window (kernels/core/block.py, analysis/attractor.py). This reads, for
every point of a map, the periods it ran (`transient_periods`, `record_periods`) and its
`steps_per_period`, prices each block at the cost of a member-step measured here on this
machine (the serial cases of `geardyn bench --quick`: the locomotive's ensemble, on the
block path, and one trajectory, on the scalar path, each without and with the tangent),
and prints, for each layout, the CPU time and the
wall time on the workers (groups handed out in order, each to the first free worker):

* the layout `plan_groups` chooses, and the other of its two (runs of neighbouring rows,
  rows dealt out in turn);
* for each of these, every lane running its own row's continuation chain instead (each
  lane goes on to its next x as soon as it is done, "own chains"): a block then runs as
  long as its longest chain, and computes the tangent in every step, since some lane is
  always recording;
* perfect packing: every member-step at the full-block cost (a bound no layout reaches).

A window length with fewer than `integrate.LANE_MIN` members is priced on the scalar path.
The "lockstep" prices are those of blocks that step all their lanes to the end of their
slowest member, as the kernel did until the sixteenth session; its blocks now pack stopped
members out and step their live groups of 4 lanes only (core/block.py), which lies
between "lockstep" and "perfect packing". Python's share (classification, calls) is not in the model; on the
paper's map it is about a sixth of the thread CPU (cProfile of one row group).
"""

from __future__ import annotations

import argparse

import numpy as np


def step_costs() -> dict[str, float]:
    """Seconds a member-step of the locomotive (`geardyn bench --quick`'s serial cases): a
    block of the ensemble and the scalar path of one trajectory, without and with the tangent."""
    from geardyn.cli.bench import kernel_timings

    rows, _ = kernel_timings(members=64, quick=True)
    return {("scalar" if row["members"] == 1 else "block") + ("_tangent" if row["tangent"] else ""):
            row["ns_per_trajectory_step"] * 1e-9 for row in rows if row["mode"] == "serial"}


def group_cost(T, R, N, rows, cost, lanes: int, lane_min: int) -> float:
    """CPU seconds of one row group in lockstep: per x, its transients in blocks of `lanes`
    (a remainder under lane_min on the scalar path) to each block's slowest member, then its
    windows, one call per length in blocks to the length (few members: scalar)."""
    total = 0.0
    for j in range(T.shape[1]):
        steps = N[rows[0], j]
        for first in range(0, len(rows), lanes):
            block = rows[first:first + lanes]
            if len(block) >= lane_min:
                total += T[block, j].max() * steps * lanes * cost["block"]
            else:
                total += T[block, j].sum() * steps * cost["scalar"]
        for length in np.unique(R[rows, j]):
            k = int((R[rows, j] == length).sum())
            if k >= lane_min:
                total += length * steps * lanes * -(-k // lanes) * cost["block_tangent"]
            else:
                total += k * length * steps * cost["scalar_tangent"]
    return total


def chains_cost(T, R, N, rows, cost, lanes: int) -> float:
    """CPU seconds if every lane ran its own row's chain: each block to its longest chain, tangent always."""
    chain_steps = ((T[rows] + R[rows]) * N[rows]).sum(axis=1)
    return sum(chain_steps[first:first + lanes].max() * lanes * cost["block_tangent"]
               for first in range(0, len(rows), lanes))


def wall(costs: list[float], workers: int) -> float:
    """Wall time of tasks handed out in order, each to the first worker free."""
    load = [0.0] * workers
    for c in costs:
        load[load.index(min(load))] += c
    return max(load)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", help="a map store (default: compute the paper's map in memory)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--direction", default="up")
    args = parser.parse_args()

    import geardyn
    from geardyn import integrate
    from geardyn.sweeps.parameter_map import (contiguous_group_size, contiguous_groups, open_map, parameter_map,
                                              plan_groups, striped_groups)

    if args.store:
        ds = open_map(args.store)
    else:
        print("computing the paper's map (301 x 31)...")
        ds = parameter_map(geardyn.load("locomotive"), omega=np.linspace(0.1, 3.1, 301), b=np.linspace(0, 1, 31))
    ds = ds.sel(direction=args.direction)
    y = ds.attrs["y_parameter"]
    T, R, N = (np.asarray(ds[name].transpose(y, ...).values) for name in
               ("transient_periods", "record_periods", "steps_per_period"))
    cost = step_costs()
    print("member-step costs (ns): " + ", ".join(f"{k} {v * 1e9:.0f}" for k, v in cost.items()))
    rows = np.arange(T.shape[0])
    lanes, lane_min = integrate.LANES, integrate.LANE_MIN
    size = contiguous_group_size(len(rows), args.workers) or lanes
    layouts = {"plan_groups (today)": plan_groups(list(rows), args.workers),
               f"runs of {size} neighbouring rows": contiguous_groups(list(rows), size),
               "rows dealt out in turn": striped_groups(list(rows), args.workers)}
    print(f"{'layout':34s} {'groups':>6s} | lockstep: {'CPU s':>7s} {'wall s':>7s} | own chains: {'CPU s':>7s} {'wall s':>7s}")
    for name, groups in layouts.items():
        groups = [np.array(g) for g in groups]
        costs = [group_cost(T, R, N, g, cost, lanes, lane_min) for g in groups]
        chains = [chains_cost(T, R, N, g, cost, lanes) for g in groups]
        print(f"{name:34s} {len(groups):6d} | {'':9s} {sum(costs):7.1f} {wall(costs, args.workers):7.1f} | "
              f"{'':11s} {sum(chains):7.1f} {wall(chains, args.workers):7.1f}")
    packed = float((T * N).sum() * cost["block"] + (R * N).sum() * cost["block_tangent"])
    print(f"{'perfect packing (a bound)':34s} {'':6s} | {'':9s} {packed:7.1f} {packed / args.workers:7.1f} |")


if __name__ == "__main__":
    main()
