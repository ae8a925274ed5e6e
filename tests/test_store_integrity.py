"""Store integrity: damage is found by --verify, repaired by --resume to the undamaged bits; one writer."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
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
from geardyn.sweeps.store import StoreLock, compare_stores, verify_store

CFG = SolverConfig(transient_max=32, transient_min=16, chunk=16, max_period=8, record_min=8, samples=16)
AXES = dict(omega=np.linspace(0.1, 3.1, 3), b=np.linspace(0.0, 1.0, 3))
CLI_SOLVER = ["--transient-min", "16", "--transient-max", "32", "--chunk", "16", "--max-period", "8",
              "--record-min", "8", "--samples", "16"]
CLI_MAP = ["map", "--x-range", "0.1", "3.1", "3", "--y-range", "0", "1", "3", *CLI_SOLVER, "-q"]


def tree(path) -> dict[str, str]:
    """sha256 of every file under path, by relative name: equal trees are bitwise identical."""
    out = {}
    for root, _, files in os.walk(path):
        for name in files:
            full = os.path.join(root, name)
            with open(full, "rb") as fh:
                out[os.path.relpath(full, path)] = hashlib.sha256(fh.read()).hexdigest()
    return out


@pytest.fixture(scope="module")
def system():
    return geardyn.load("locomotive")


@pytest.fixture(scope="module")
def reference(system, tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.zarr"
    parameter_map(system, config=CFG, store=path, **AXES)
    return path


def run_main(capsys, *args) -> tuple[int, str, str]:
    from geardyn.cli import main

    with pytest.raises(SystemExit) as exit_:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return exit_.value.code, out.out, out.err


def _flip(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def _truncate(path, size=None):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2 if size is None else size])


#: (id, damage(store path), what --verify must name)
DAMAGE = [
    ("delete one kv_max chunk", lambda p: (p / "kv_max" / "1.0.0.0").unlink(), "kv_max chunk missing"),
    ("delete the lyapunov folder", lambda p: shutil.rmtree(p / "lyapunov"), "lyapunov: missing"),
    ("truncate a .zarray to 0 bytes", lambda p: _truncate(p / "kv_max" / ".zarray", 0), "kv_max: metadata unreadable"),
    ("flip a byte in a final_state chunk", lambda p: _flip(p / "final_state" / "2.0.0.0"), "b = 1, sweep up: checksum wrong"),
    ("truncated chunk", lambda p: _truncate(p / "poincare_x" / "0.0.0.0.0"), "poincare_x chunk undecodable"),
    ("random chunk", lambda p: (p / "motion" / "1.0.0.0").write_bytes(np.random.default_rng(1).bytes(200)),
     "motion chunk undecodable"),
    ("flip a byte in a status chunk", lambda p: _flip(p / "status" / "0.0.0"), "b = 0, sweep up"),
    ("delete a checksum chunk", lambda p: (p / "row_sha256" / "2.0").unlink(), "row_sha256 chunk missing"),
]


@pytest.mark.parametrize("case", DAMAGE, ids=[c[0] for c in DAMAGE])
def test_damage_found_and_repaired(system, reference, tmp_path, capsys, case):
    _, damage, named = case
    path = tmp_path / "m.zarr"
    shutil.copytree(reference, path)
    assert verify_store(path).ok
    damage(path)
    report = verify_store(path)
    assert not report.ok and named in "\n".join(report.lines())
    code, out, err = run_main(capsys, "map", "--verify", path)
    assert code == 1 and "DAMAGED" in err and named in err and "--resume" in err
    with pytest.warns(UserWarning, match="recomput|recreated"):
        parameter_map(system, config=CFG, store=path, resume=True, **AXES)
    assert verify_store(path).ok
    assert compare_stores(reference, path) == []
    assert tree(reference) == tree(path), "the repaired store must be bitwise identical to an undamaged run"


def test_cli_resume_says_which_rows(reference, tmp_path, capsys):
    path = tmp_path / "m.zarr"
    shutil.copytree(reference, path)
    (path / "kv_max" / "1.0.0.0").unlink()
    code, out, err = run_main(capsys, *CLI_MAP, "-o", path, "--resume")
    assert code == 0, err
    assert "row b = 0.5, sweep up was damaged (kv_max chunk missing): recomputing it" in err
    assert tree(reference) == tree(path)
    code, out, _ = run_main(capsys, "map", "--verify", path)
    assert code == 0 and "intact (3 of 3 rows done" in out


def test_verify_refuses_what_is_not_a_store(tmp_path, capsys):
    (tmp_path / "plain").mkdir()
    code, _, err = run_main(capsys, "map", "--verify", tmp_path / "plain")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "not a readable geardyn map store" in err


def test_group_attributes_damaged_is_refused_not_guessed(system, reference, tmp_path):
    path = tmp_path / "m.zarr"
    shutil.copytree(reference, path)
    (path / ".zattrs").write_bytes(b"")
    with pytest.raises(GeardynInputError, match="--overwrite"):
        parameter_map(system, config=CFG, store=path, resume=True, **AXES)
    parameter_map(system, config=CFG, store=path, overwrite=True, **AXES)     # still known as geardyn's
    assert tree(reference) == tree(path)


# ------------------------------------------------------------------------ one writer
def test_second_writer_in_process_is_refused(system, tmp_path):
    path = tmp_path / "m.zarr"
    with StoreLock(path):
        for kwargs in (dict(resume=True), dict(overwrite=True), {}):
            with pytest.raises(GeardynInputError, match=f"another geardyn process \\(pid {os.getpid()}"):
                parameter_map(system, config=CFG, store=path, **kwargs, **AXES)
    assert not path.exists() and not (tmp_path / "m.zarr.lock").exists()


def test_stale_lock_of_a_dead_process_is_taken_over(system, tmp_path):
    path = tmp_path / "m.zarr"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / "m.zarr.lock").write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename,
                                                      "started": "earlier", "command": "geardyn map"}))
    notes = []

    class Progress:
        def __call__(self, points, rows):
            pass

        def note(self, message):
            notes.append(message)

    parameter_map(system, config=CFG, store=path, progress=Progress(), omega=[0.5, 1.0], b=[0.5])
    assert notes and f"stale lock of pid {dead.pid}" in notes[0]
    assert not (tmp_path / "m.zarr.lock").exists()


def _rows_done(path) -> int:
    import zarr

    try:
        return int(np.asarray(zarr.open_array(str(path / "row_done"), mode="r", zarr_format=2)[...]).sum())
    except Exception:
        return 0


def test_two_processes_second_refused_first_identical(system, tmp_path):
    """Two `geardyn map` processes on one store: the second (resume, overwrite, other settings) is refused."""
    axes = dict(omega=np.linspace(0.1, 3.1, 12), b=np.linspace(0.0, 1.0, 6))
    ref = tmp_path / "ref.zarr"
    parameter_map(system, config=CFG, store=ref, **axes)
    path = tmp_path / "m.zarr"
    args = ["map", "--x-range", "0.1", "3.1", "12", "--y-range", "0", "1", "6", *CLI_SOLVER, "--threads", "1",
            "--group-size", "1", "-q", "-o", str(path)]
    cmd = [sys.executable, "-c", "from geardyn.cli import main; main()"]
    first = subprocess.Popen(cmd + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = tmp_path / "m.zarr.lock"
    t0 = time.monotonic()
    while first.poll() is None and not (lock.exists() and lock.read_text()) and time.monotonic() - t0 < 60:
        time.sleep(0.01)
    assert first.poll() is None, "the first writer ended before the second started"
    seconds = [subprocess.Popen(cmd + args + extra, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for extra in (["--resume"], ["--overwrite"], ["--resume", "--set", "k_a=0.3"])]
    for second in seconds:
        second.stderr_text = second.communicate(timeout=120)[1]
    still_running = first.poll() is None
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert still_running, "the first writer ended before the second ones: the test proves nothing"
    for second in seconds:
        assert second.returncode == 2, second.stderr_text
        lines = second.stderr_text.strip().splitlines()
        assert len(lines) == 1 and f"another geardyn process (pid {first.pid}" in lines[0], lines
    assert compare_stores(ref, path) == []
    assert not lock.exists()


def test_kill_9_leaves_a_lock_a_resume_takes_over(system, tmp_path, capsys):
    path = tmp_path / "k.zarr"
    args = ["map", "--x-range", "0.1", "3.1", "6", "--y-range", "0", "1", "4", *CLI_SOLVER, "--threads", "1",
            "--group-size", "1", "-q", "-o", str(path)]
    proc = subprocess.Popen([sys.executable, "-c", "from geardyn.cli import main; main()", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while proc.poll() is None and _rows_done(path) < 1 and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    lock = tmp_path / "k.zarr.lock"
    assert lock.exists() and json.loads(lock.read_text())["pid"] == proc.pid
    code, _, err = run_main(capsys, *args, "--resume")
    assert code == 0 and f"stale lock of pid {proc.pid}" in err
    ref = tmp_path / "ref.zarr"
    parameter_map(system, config=CFG, store=ref, omega=np.linspace(0.1, 3.1, 6), b=np.linspace(0.0, 1.0, 4))
    assert compare_stores(ref, path) == []
