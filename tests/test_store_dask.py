"""Dask: a Client is an executor (same numbers as threads); a lost cluster ends a map with exit
code 3, one line and a --resume hint, the rows already stored kept and completed by a resume."""

from __future__ import annotations

import json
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
from geardyn.sweeps.executors import DaskExecutor, check_address, make_executor
from geardyn.sweeps.parameter_map import parameter_map
from geardyn.sweeps.store import compare_stores, verify_store

distributed = pytest.importorskip("distributed")

CFG = SolverConfig(transient_max=32, transient_min=16, chunk=16, max_period=8, record_min=8, samples=16)
CLI_SOLVER = ["--transient-min", "16", "--transient-max", "32", "--chunk", "16", "--max-period", "8",
              "--record-min", "8", "--samples", "16"]


def test_client_is_accepted_as_executor_same_numbers():
    system = geardyn.load("single-pair")
    values = np.linspace(0.5, 1.5, 4)
    threads = geardyn.bifurcation(system, "omega", values, direction="both", config=CFG)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        assert isinstance(make_executor(client), DaskExecutor)
        dask = geardyn.bifurcation(system, "omega", values, direction="both", config=CFG, executor=client)
        assert client.status == "running"             # the caller's client is not closed for them
    for name in ("kv_max", "poincare_x", "lyapunov", "final_state"):
        if name in threads:
            np.testing.assert_array_equal(threads[name].values, dask[name].values)
    np.testing.assert_array_equal(threads["motion"].values, dask["motion"].values)


@pytest.mark.parametrize("address", ["notanaddress", "tcp://300.1.1.1:x", "tcp://host:0", "tcp://h:70000",
                                     "udp://127.0.0.1:8786", "", "tcp://:8786", "tcp://bad_host!:8786"])
def test_malformed_addresses(address):
    with pytest.raises(GeardynInputError) as info:
        check_address(address, "--scheduler")
    assert info.value.field == "--scheduler" and "tcp://HOST:PORT" in info.value.rule
    with pytest.raises(GeardynInputError):
        DaskExecutor(address=address)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "127.0.0.1:8786", "tls://scheduler.example.org:8786",
                                     "tcp://[::1]:8786", "inproc://10.0.0.1/1234/1"])
def test_wellformed_addresses(address):
    assert check_address(address) == address


def _rows_done(path) -> int:
    import zarr

    try:
        return int(np.asarray(zarr.open_array(str(path / "row_done"), mode="r", zarr_format=2)[...]).sum())
    except Exception:
        return 0


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and one worker as separate processes (so either can be killed; no nanny, which
    would leave the worker process running when killed itself)."""
    file = tmp_path / "scheduler.json"
    py = sys.executable
    scheduler = subprocess.Popen([py, "-m", "distributed.cli.dask_scheduler", "--scheduler-file", str(file), "--port",
                                  "0", "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while not file.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    time.sleep(0.3)
    address = json.loads(file.read_text())["address"]
    worker = subprocess.Popen([py, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield address, scheduler, worker
    finally:
        for proc in (worker, scheduler):
            if proc.poll() is None:
                proc.kill()
            proc.wait()


@pytest.mark.parametrize("lose", ["scheduler", "worker"])
def test_lost_cluster_exit_3_rows_kept_resume_completes(cluster, tmp_path, lose):
    address, scheduler, worker = cluster
    path = tmp_path / "m.zarr"
    args = ["map", "--x-range", "0.1", "3.1", "8", "--y-range", "0", "1", "5", *CLI_SOLVER, "--group-size", "1",
            "-q", "-o", str(path)]
    env = dict(os.environ, GEARDYN_DASK_GRACE="3")
    # a hang would dump every thread's stack and exit 1 (the test then fails showing where)
    code = "import faulthandler; faulthandler.dump_traceback_later(90, exit=True); from geardyn.cli import main; main()"
    proc = subprocess.Popen([sys.executable, "-c", code, *args, "--scheduler", address], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    t0 = time.monotonic()
    while proc.poll() is None and _rows_done(path) < 1 and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    victim = scheduler if lose == "scheduler" else worker
    os.kill(victim.pid, signal.SIGKILL)
    kept = _rows_done(path)
    _, err = proc.communicate(timeout=120)
    if _rows_done(path) == 5 and proc.returncode == 0:
        pytest.skip("the map finished before the cluster was lost")
    assert proc.returncode == 3, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "--resume" in lines[0], err
    assert "Dask" in lines[0] and "lost" in lines[0]
    assert kept >= 1 and _rows_done(path) >= kept            # rows written are kept
    assert verify_store(path).ok
    done = subprocess.run([sys.executable, "-c", "from geardyn.cli import main; main()", *args, "--resume",
                           "--threads", "1"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    ref = tmp_path / "ref.zarr"
    parameter_map(geardyn.load("locomotive"), config=CFG, store=ref, omega=np.linspace(0.1, 3.1, 8),
                  b=np.linspace(0, 1, 5))
    assert compare_stores(ref, path) == []
