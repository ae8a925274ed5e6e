"""Parameter maps: identical stores whatever the group size, executor or interruption."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import geardyn
from geardyn.analysis.attractor import SolverConfig
from geardyn.errors import GeardynInputError
from geardyn.sweeps.parameter_map import parameter_map
from geardyn.sweeps.parameter_map import open_map
from geardyn.sweeps.store import compare_stores

CFG = SolverConfig(transient_max=32, transient_min=16, chunk=16, max_period=8, record_min=8, samples=16)
AXES = dict(omega=np.linspace(0.1, 3.1, 4), b=np.linspace(0.0, 1.0, 3))
CLI_SOLVER = ["--transient-min", "16", "--transient-max", "32", "--chunk", "16", "--max-period", "8",
              "--record-min", "8", "--samples", "16"]


@pytest.fixture(scope="module")
def system():
    return geardyn.load("locomotive")


@pytest.fixture(scope="module")
def reference(system, tmp_path_factory):
    """The tiny map computed once with the local executor, one row per group."""
    path = tmp_path_factory.mktemp("ref") / "ref.zarr"
    parameter_map(system, config=CFG, store=path, group_size=1, **AXES)
    return path


def cli(*args, check=True, **kwargs):
    cmd = [sys.executable, "-c", "from geardyn.cli import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, check=check, **kwargs)


def test_schema(reference):
    ds = open_map(reference)
    # schema: a sweep always has a direction dim (here of length 1) and the coexistence intervals (none)
    assert dict(ds.sizes) == {"direction": 1, "b": 3, "omega": 4, "pair": 3, "sample": 16,
                              "state": ds.sizes["state"], "interval": 0}
    ds = ds.sel(direction="up")
    assert ds.attrs["x_parameter"] == "omega" and ds.attrs["y_parameter"] == "b"
    assert ds.attrs["kind"] == "parameter_map" and ds.attrs["geardyn_version"] == geardyn.__version__
    assert ds["motion"].dims == ("b", "omega", "pair")
    # status: no point failed; not_settled (new in the schema) exactly where a mesh is long-period
    assert ds["status"].dims == ("b", "omega")
    long_period = (ds["motion_kind"] == "long-period").any("pair").values
    np.testing.assert_array_equal(ds["status"].values, np.where(long_period, "not_settled", "ok"))
    assert ds["lyapunov"].dims == ("b", "omega")
    assert ds["poincare_x"].dims == ("b", "omega", "pair", "sample")
    assert ds["backlash"].dims == ("b", "pair")
    np.testing.assert_array_equal(ds["backlash"].values[:, 0], AXES["b"])
    assert ds["row_done"].values.all()
    assert str(ds["direction"].values) == "up"
    for name in ("period", "impact_state", "kv_max", "motion_nti", "final_state", "mesh_sign"):
        assert name in ds


@pytest.mark.parametrize("group_size", [2, 4])
def test_group_size_changes_nothing(system, reference, tmp_path, group_size):
    """Rows dealt out in turn: group_size 2 makes the groups (b0, b2) and (b1), 4 one group."""
    path = tmp_path / f"g{group_size}.zarr"
    parameter_map(system, config=CFG, store=path, group_size=group_size, **AXES)
    assert compare_stores(reference, path) == []


def test_plan_groups_deals_rows_out_evenly():
    """Few groups of whole blocks per worker: every row once, groups of at most MAX_GROUP, a
    multiple of the workers, each with the same mix of y (striped)."""
    from geardyn.sweeps.parameter_map import MAX_GROUP, contiguous_group_size, plan_groups

    for rows, workers in ((31, 2), (101, 3), (5, 8), (16, 1), (17, 1), (80, 2)):
        assert contiguous_group_size(rows, workers) == 0
        groups = plan_groups(list(range(rows)), workers)
        assert sorted(r for g in groups for r in g) == list(range(rows))
        assert max(map(len, groups)) <= MAX_GROUP
        assert len(groups) == min(rows, workers * math.ceil(math.ceil(rows / MAX_GROUP) / workers))
        assert max(map(len, groups)) - min(map(len, groups)) <= 1
        # striped: the mean row index of every group is within one stride of the middle
        means = [np.mean(g) for g in groups]
        assert max(means) - min(means) <= len(groups)
    assert plan_groups(list(range(31)), 2)[1] == tuple(range(1, 31, 2))
    assert plan_groups(list(range(5)), 4, group_size=2) == [(0, 3), (1, 4), (2,)]
    assert plan_groups([], 2) == []


def test_plan_groups_deals_contiguous_blocks_when_there_are_many():
    """With at least CONTIGUOUS_GROUPS_PER_WORKER groups of whole blocks (integrate.LANES rows)
    per worker, groups are runs of neighbouring rows, as large a multiple of LANES as that
    allows; the last holds what remains. An asked group_size keeps the stripes."""
    from geardyn.integrate import LANES
    from geardyn.sweeps.parameter_map import CONTIGUOUS_GROUPS_PER_WORKER, plan_groups

    assert LANES == 16 and CONTIGUOUS_GROUPS_PER_WORKER == 3
    for rows, workers, size in ((101, 2, 16), (96, 2, 16), (301, 2, 32), (301, 4, 16), (48, 1, 16), (1001, 3, 32)):
        groups = plan_groups(list(range(rows)), workers)
        assert [len(g) for g in groups[:-1]] == [size] * (len(groups) - 1), (rows, workers)
        assert sum(map(len, groups)) == rows and len(groups) >= 3 * workers
        assert all(g == tuple(range(g[0], g[0] + len(g))) for g in groups)
    # the memory limit's max_group caps the run; below one block, stripes again
    assert [len(g) for g in plan_groups(list(range(301)), 2, max_group=20)] == [16] * 18 + [13]
    assert [len(g) for g in plan_groups(list(range(101)), 2, max_group=8)] == [8] * 3 + [7] * 11
    assert plan_groups(list(range(101)), 2, group_size=16)[0] == tuple(range(0, 101, 7))


def test_plan_groups_caps_the_group_at_max_group(monkeypatch):
    """A map with a store passes the largest group its memory limit allows; striped groups
    stay a multiple of the workers."""
    from geardyn.sweeps.parameter_map import fitting_group_size, plan_groups

    assert [len(g) for g in plan_groups(list(range(101)), 3, max_group=16)] == [12] * 2 + [11] * 7
    assert [len(g) for g in plan_groups(list(range(101)), 3)] == [17] * 5 + [16]
    system, opts = geardyn.load("locomotive"), geardyn.SolverOptions()
    # 3 groups in flight of 1001 points, each point at most sizes.point_bytes: 32 rows need ~2.4 GB
    monkeypatch.setenv("GEARDYN_MEMORY_LIMIT", str(1.5 * 1024 ** 3))
    assert fitting_group_size(system, opts, 101, 1001, 2) == 16
    monkeypatch.setenv("GEARDYN_MEMORY_LIMIT", str(64 * 1024 ** 3))
    assert fitting_group_size(system, opts, 101, 1001, 2) == 32


def test_row_block_keeps_the_sections_without_padding():
    """PaddedSamples: a point keeps its columns up to its last number; the dense row is the
    same bits as the points' own arrays (NaN inside a point's samples stays); every other
    variable of a row is its points' values, the rows filled one x at a time."""
    from geardyn.analysis.attractor import PointBatch, PointResult
    from geardyn.schema import Motion, MotionKind
    from geardyn.sweeps.results import RowBlock

    def point(k, filled):
        x = np.full((3, 256), np.nan)
        x[:, :filled] = np.arange(3 * filled).reshape(3, filled) + 0.25 * k
        if filled > 2:
            x[1, 1] = np.nan
        v = np.full((3, 256), np.nan)     # the padding is numpy's NaN, as the kernels' outputs
        v[:, :filled] = -x[:, :filled]
        return PointResult("ok", [Motion(MotionKind.PERIODIC, 1, k, 0)] * 3, -0.1, np.full(3, 0.5 + k),
                           np.full(3, 0.5 - k), x, v, 16, 16 + k, 64, np.full(22, float(k)))

    points = [point(k, filled) for k, filled in enumerate((16, 0, 256, 3))]
    block = RowBlock(2, 2, 256)               # row 0 gets points 0 and 1, row 1 points 2 and 3
    for k in range(2):
        block.put(k, PointBatch.from_points([points[k], points[2 + k]]))
    rows = block.rows()
    for c, mine in enumerate(([points[0], points[1]], [points[2], points[3]])):
        for name in ("poincare_x", "poincare_v"):
            dense = np.asarray(rows[c][name])
            assert dense.shape == (2, 3, 256)
            assert dense.tobytes() == np.stack([getattr(p, name) for p in mine]).tobytes()
        assert np.array_equal(rows[c]["kv_max"][:, 0], [p.kv_max[0] for p in mine])
        assert rows[c]["record_periods"].tolist() == [p.record_periods for p in mine]
        assert rows[c]["motion"].tolist() == [p.motion for p in mine]
        assert rows[c]["status"].tolist() == ["ok", "ok"]
        assert np.array_equal(rows[c]["final_state"], np.stack([p.final_state for p in mine]))
    assert rows[0]["poincare_x"].nbytes == 8 * 3 * (16 + 0) and rows[1]["poincare_x"].nbytes == 8 * 3 * (256 + 3)


def test_executor_streams_results_to_on_done():
    """With on_done, the local executor keeps no result: each is freed once handed over."""
    import gc
    import weakref

    from geardyn.sweeps.executors import LocalExecutor

    class Result:
        pass

    refs, seen = [], []

    def on_done(i, result):
        seen.append(i)
        refs.append(weakref.ref(result))

    out = LocalExecutor(2).run(lambda k: Result(), range(6), on_done)
    gc.collect()
    assert sorted(seen) == list(range(6)) and out == [None] * 6
    assert [r() for r in refs] == [None] * 6
    assert LocalExecutor(2).run(lambda k: k * k, range(4)) == [0, 1, 4, 9]     # without on_done: in order


def test_in_memory_equals_store(system, reference, monkeypatch):
    """Without a store the map comes back in memory; with one it is read lazily from the store
    (a selection reads only the rows it touches), bit for bit the same."""
    from geardyn.sweeps import store as store_module

    ds = parameter_map(system, config=CFG, group_size=2, **AXES)
    assert ds.identical(open_map(reference))
    reads, read = [], store_module._StoredArray._read
    monkeypatch.setattr(store_module._StoredArray, "_read",
                        lambda self, key: reads.append((self.array.basename, key)) or read(self, key))
    lazy = parameter_map(system, config=CFG, store=reference, resume=True, **AXES)     # every row done: no work
    assert [name for name, _ in reads] == ["status"]          # only the labels ("pending" where not done)
    reads.clear()
    row = lazy.sel(pair="13")["poincare_x"].isel(b=1)
    # outer (not vectorised) lazy indexing: xarray would build index arrays as large as the variable
    assert type(row.variable._data).__name__ == "LazilyIndexedArray"
    assert np.array_equal(row.values, ds.sel(pair="13")["poincare_x"].isel(b=1).values, equal_nan=True)
    assert reads == [("poincare_x", (slice(None), 1, slice(None), 1, slice(None)))]     # row b[1], mesh 13 only
    assert lazy.identical(ds) and open_map(reference, lazy=True).identical(ds)


def test_memory_check_counts_only_rows_in_flight_with_a_store(system, reference, monkeypatch):
    """A store holds the finished rows: the estimate counts the row groups in flight (one per
    worker plus one waiting for the writer), so a limit below the whole map refuses the map in
    memory, before any work, and lets it stream to the store."""
    from geardyn.sizes import map_bytes, point_bytes
    from geardyn.sweeps.parameter_map import map_memory

    whole, point = map_bytes(system, CFG, 3, 4), point_bytes(system, 16)
    streamed = map_memory(system, CFG, 3, 4, True, workers=1, group_size=1)
    assert whole == 12 * point and streamed == 2 * 4 * point + 12 * (4 * 32 + 8 + 3)   # 2 of the 3 rows in flight
    monkeypatch.setenv("GEARDYN_MEMORY_LIMIT", str((whole + streamed) // 2))
    with pytest.raises(GeardynInputError, match="axes = '4 x 3': needs about"):
        parameter_map(system, config=CFG, workers=1, group_size=1, **AXES)
    lazy = parameter_map(system, config=CFG, store=reference, resume=True, workers=1, group_size=1, **AXES)
    assert lazy["row_done"].values.all()


def test_map_row_equals_bifurcation(system):
    """A row of a map swept both ways is the bifurcation sweep at that y."""
    from geardyn.sweeps.bifurcation import bifurcation

    pm = parameter_map(system, direction="both", config=CFG, **AXES)
    assert pm["motion"].dims == ("direction", "b", "omega", "pair")
    assert pm["coexist"].dims == ("b", "omega", "pair")
    bd = bifurcation(system, "omega", AXES["omega"], "both", config=CFG, b=float(AXES["b"][1]))
    row = pm.isel(b=1)
    for name in ("kv_max", "poincare_x", "lyapunov", "period"):
        np.testing.assert_array_equal(row[name].values, bd[name].values)
    np.testing.assert_array_equal(row["motion"].values.astype(str), bd["motion"].values.astype(str))


def test_dask_two_workers_identical(system, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        assert len(client.scheduler_info()["workers"]) == 2
        seen = {"points": 0, "rows": 0}

        def progress(points, rows):
            seen["points"] += points
            seen["rows"] += rows

        path = tmp_path / "dask.zarr"
        parameter_map(system, config=CFG, store=path, client=client, group_size=1, progress=progress, **AXES)
        assert seen == {"points": 12, "rows": 3}
        assert compare_stores(reference, path) == []
    finally:
        client.close()
        cluster.close()


def _rows_done(path) -> int:
    import zarr

    try:
        return int(np.asarray(zarr.open_array(str(path / "row_done"), mode="r", zarr_format=2)[...]).sum())
    except Exception:   # store not renamed into place yet
        return 0


def _run_and_kill(args, path, after_rows: int, timeout: float = 120.0) -> int:
    """Start the CLI, SIGKILL it once `after_rows` rows are marked done; rows done at the kill."""
    cmd = [sys.executable, "-c", "from geardyn.cli import main; main()", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        while proc.poll() is None and time.monotonic() - t0 < timeout:
            if _rows_done(path) >= after_rows:
                os.kill(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    return _rows_done(path)


def test_killed_map_resumes_to_identical_store(system, tmp_path):
    axes = dict(omega=np.linspace(0.1, 3.1, 10), b=np.linspace(0.0, 1.0, 6))
    ref = tmp_path / "ref.zarr"
    parameter_map(system, config=CFG, store=ref, **axes)
    path = tmp_path / "killed.zarr"
    args = ["map", "--x-range", 0.1, 3.1, 10, "--y-range", 0, 1, 6, *CLI_SOLVER, "--threads", 1,
            "--group-size", 1, "-q", "-o", path]
    first = _run_and_kill(args, path, after_rows=1)
    assert 1 <= first < 6, "the kill must land part-way"
    assert compare_stores(ref, path) != [], "a part-way store must differ from the full one"
    second = _run_and_kill(args + ["--resume"], path, after_rows=first + 1)   # killed again
    assert second >= first
    done = cli(*args, "--resume")
    assert done.stdout == "" and done.returncode == 0
    assert compare_stores(ref, path) == []


def run_main(capsys, *args) -> tuple[int, str, str]:
    """The CLI in this process: (exit code, stdout, stderr)."""
    from geardyn.cli import main

    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return exit_.value.code, out.out, out.err


def test_resume_refuses_other_settings(tmp_path, capsys):
    path = tmp_path / "m.zarr"
    base = ["map", "--x-range", 0.1, 3.1, 2, "--y-range", 0, 1, 2, *CLI_SOLVER, "-q", "-o", path]
    assert run_main(capsys, *base)[0] == 0
    code, _, err = run_main(capsys, *base)
    assert code == 2 and "--resume" in err
    code, _, err = run_main(capsys, *base, "--resume", "--system", "single-pair")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "other settings" in lines[0] and "single-pair" in lines[0]
    code, _, err = run_main(capsys, *base[:-2], "--transient-max", 48, "-o", path, "--resume")
    assert code == 2 and "solver_transient_max" in err
    code, _, err = run_main(capsys, *base, "--resume", "--set", "k_a=0.3")
    assert code == 2 and "eps_n" in err
    assert run_main(capsys, *base, "--resume") == (0, "", "")
    code, _, err = run_main(capsys, *base, "--resume", "--y-range", 0, 1, 3)
    assert code == 2 and "y_values" in err


def test_resume_refused_in_python(system, reference):
    with pytest.raises(GeardynInputError, match="other settings"):
        parameter_map(system, config=CFG, store=reference, resume=True, omega=np.linspace(0.1, 3.1, 5),
                      b=AXES["b"])
    with pytest.raises(GeardynInputError, match="system"):
        parameter_map(geardyn.load("single-pair"), config=CFG, store=reference, resume=True, **AXES)
    ds = parameter_map(system, config=CFG, store=reference, resume=True, **AXES)   # nothing left to do
    assert ds["row_done"].all()


def test_diverging_point_is_flagged_and_row_completes(system):
    # four RK4 steps per period everywhere (min_steps=4, a resolution too coarse to raise it):
    # h omega_max = 2 pi omega_max / (4 omega) is 13 at omega = 0.25, far beyond RK4's
    # stability limit (2.8), and 1.7, 1.1, 0.6 at the others, well inside it
    cfg = SolverConfig(transient_max=32, transient_min=16, chunk=16, max_period=8, record_min=8, samples=16,
                       min_steps=4, resolution=100.0)
    ds = parameter_map(system, config=cfg, omega=np.array([0.25, 2.0, 3.0, 6.0]), b=np.array([0.5]))
    ds = ds.sel(direction="up")          # schema: direction is always a dimension
    status = ds["status"].values[0]
    assert status[0] == "diverged"
    # the others completed (not_settled, a long period at this coarse step, is not a failure)
    assert not geardyn.schema.status_failed(status[1:]).any()
    assert ds["row_done"].values.all()
    assert np.isnan(ds["kv_max"].values[0, 0]).all() and np.isfinite(ds["kv_max"].values[0, 1:]).all()
    assert (ds["motion"].values[0, 0] == "diverged").all()


def test_axes_errors(system):
    with pytest.raises(GeardynInputError, match="exactly two"):
        parameter_map(system, config=CFG, omega=[0.5, 1.0])
    with pytest.raises(GeardynInputError, match="same coefficients"):
        parameter_map(system, config=CFG, b=[0.1, 0.2], b_n2=[0.3, 0.4])
    with pytest.raises(GeardynInputError, match="unknown"):
        parameter_map(system, config=CFG, omega=[0.5, 1.0], nope=[1.0, 2.0])
    with pytest.raises(GeardynInputError, match=">= 0"):
        parameter_map(system, config=CFG, omega=[0.5, 1.0], b=[-1.0, 0.5])
    with pytest.raises(GeardynInputError, match="direction"):
        parameter_map(system, config=CFG, direction="sideways", **AXES)


def test_other_axes_and_fixed_parameter(system):
    ds = parameter_map(system, config=CFG, k_a=[0.1, 0.3], omega=[0.5, 1.5], b=0.5)
    assert ds["k_a"].dims == ("k_a",) and ds["omega"].dims == ("omega",)
    assert ds.attrs["x_parameter"] == "k_a" and ds.attrs["y_parameter"] == "omega"
    assert ds["backlash"].dims == ("pair",) and (ds["backlash"] == 0.5).all()
    assert ds["motion"].dims == ("direction", "omega", "k_a", "pair")      # schema: direction always a dim


def test_cli_netcdf_export(tmp_path, capsys):
    import xarray as xr

    path, nc = tmp_path / "m.zarr", tmp_path / "m.nc"
    code, out, _ = run_main(capsys, "map", "--x-range", 0.1, 3.1, 2, "--y-range", 0, 1, 2, *CLI_SOLVER, "-o", path,
                            "--netcdf", nc)
    assert code == 0 and "wrote" in out and "Motions of mesh 12" in out and nc.exists()
    ds, back = open_map(path), xr.open_dataset(nc)
    for name in ("kv_max", "poincare_x", "period", "lyapunov"):
        np.testing.assert_array_equal(ds[name].values, back[name].values)
    np.testing.assert_array_equal(ds["motion"].values.astype(str), back["motion"].values.astype(str))
    back.close()


def test_cli_input_errors(tmp_path, capsys):
    for args, field in ((["--direction", "sideways"], "--direction"), (["-o", tmp_path / "x.nc"], "--output"),
                        (["--x", "k_a"], "--x-range"), (["--workers", 2, "--threads", 2], "executor"),
                        (["--resume", "--overwrite"], "--resume"), (["--y", "omega"], "--y")):
        out = [] if "-o" in args else ["-o", tmp_path / "e.zarr"]
        code, _, err = run_main(capsys, "map", *args, *out)
        assert code == 2 and field in err, (args, err)
        assert len(err.strip().splitlines()) == 1


def test_ctrl_c_stops_promptly_and_resumes(system, tmp_path):
    axes = dict(omega=np.linspace(0.1, 3.1, 10), b=np.linspace(0.0, 1.0, 6))
    path = tmp_path / "int.zarr"
    args = ["map", "--x-range", 0.1, 3.1, 10, "--y-range", 0, 1, 6, *CLI_SOLVER, "--group-size", 1, "-o", path]
    cmd = [sys.executable, "-c", "from geardyn.cli import main; main()", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while proc.poll() is None and _rows_done(path) < 1 and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if _rows_done(path) < 6:           # interrupted part-way (not already finished)
        assert proc.returncode == 130 and "--resume" in err
    cli(*args, "-q", "--resume")
    ref = tmp_path / "ref.zarr"
    parameter_map(system, config=CFG, store=ref, **axes)
    assert compare_stores(ref, path) == []


@pytest.mark.parametrize("direction", ["up", "down", "both"])
def test_cli_plot_files_are_checked_and_written_under_one_name(tmp_path, capsys, direction):
    """--plot PREFIX: the names checked before the run are the names written after it.

    One direction: PREFIX_<kind>_<pair>.png; both: PREFIX_<kind>_<pair>_<up|down>.png. A
    user's file under any of the names that will be written is refused before any work.
    """
    from PIL import Image

    kinds = ("motion", "kvmax", "kvsurface", "stack")
    tags = ["_up", "_down"] if direction == "both" else [""]
    expected = sorted(f"fig_{k}_12{t}.png" for k in kinds for t in tags)
    base = ["map", "--system", "single-pair", "--x-range", 0.6, 0.8, 2, "--y-range", 0.5, 1.0, 2, *CLI_SOLVER,
            "--direction", direction, "-q", "-o", tmp_path / "m.zarr", "--plot", tmp_path / "fig.png"]
    user = tmp_path / expected[-1]             # the user's own figure under a name the run would write
    user.write_bytes(b"\x89PNG\r\n\x1a\n the user's figure")
    code, _, err = run_main(capsys, *base)
    assert code == 2 and expected[-1] in err and "not written by geardyn" in err, err
    assert not (tmp_path / "m.zarr").exists()                 # refused before the run
    user.unlink()
    assert run_main(capsys, *base)[0] == 0
    written = sorted(p.name for p in tmp_path.glob("fig_*"))
    assert written == expected
    for name in written:
        with Image.open(tmp_path / name) as image:
            assert image.width > 300 and image.height > 200, name
