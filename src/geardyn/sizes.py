"""Memory estimates of runs, sweeps and maps, checked before anything is allocated.

A run that cannot fit is refused at once with its estimate and the limit, instead of
a numpy MemoryError after minutes (or the machine swapping). The estimates count the
arrays a run holds at its peak (kernel buffers, per-point results, the assembled
Dataset); they err on the large side.

The limit is 80 % of the memory available now (psutil, a Dask dependency, else
/proc/meminfo, else sysconf). The environment variable GEARDYN_MEMORY_LIMIT (bytes)
replaces it, e.g. to test the refusal or to cap geardyn on a shared machine.
"""

from __future__ import annotations

import os

from geardyn.errors import GeardynInputError

FRACTION = 0.8
#: bytes of Python objects (labels, PointResult, dict entries) per classified point
POINT_OVERHEAD = 4096


def available_memory() -> int:
    """Bytes of memory available to this process now."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:   # pragma: no cover - psutil comes with dask.distributed
        pass
    try:  # pragma: no cover
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))  # pragma: no cover


def memory_limit() -> int:
    text = os.environ.get("GEARDYN_MEMORY_LIMIT")
    if text:
        try:
            return int(float(text))
        except ValueError:
            raise GeardynInputError("GEARDYN_MEMORY_LIMIT", text, "must be a number of bytes") from None
    return int(FRACTION * available_memory())


def human(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n) < 1024 or unit == "TB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PB"  # pragma: no cover


def check_memory(estimate: float, field: str, value) -> None:
    """Refuse (GeardynInputError on `field`) a run whose estimate exceeds the limit."""
    limit = memory_limit()
    if estimate > limit:
        source = "GEARDYN_MEMORY_LIMIT" if os.environ.get("GEARDYN_MEMORY_LIMIT") else \
            f"{int(FRACTION * 100)} % of the memory available"
        raise GeardynInputError(field, value, f"needs about {human(estimate)} of memory, more than the limit "
                                f"{human(limit)} ({source}); use fewer values or periods")


def _samples(config) -> int:
    """sigma_n points kept per point, from SolverOptions (value()) or a plain object."""
    value = config.value("samples") if callable(getattr(config, "value", None)) else getattr(config, "samples", 256)
    return int(value or 256)


def _counts(system, samples: int) -> tuple[int, int]:
    return len(system.mesh_labels), 2 * len(system.coordinate_labels)


def point_bytes(system, samples: int) -> int:
    """One classified sweep point held in memory (Poincare samples, labels, final state)."""
    nm, n_state = _counts(system, samples)
    return 8 * (2 * nm * samples * 2 + n_state * 2 + 12 * nm) + POINT_OVERHEAD


def sweep_bytes(system, config, points: int) -> int:
    """A bifurcation sweep of `points` points (all directions) and its Dataset."""
    return int(points) * point_bytes(system, _samples(config))


def map_bytes(system, config, rows: int, columns: int) -> int:
    """A parameter map read back as a Dataset (every row, every column)."""
    return int(rows) * int(columns) * point_bytes(system, _samples(config))


#: bytes per map point (and direction) that a map read lazily from its store still holds:
#: the status label (fixed-width unicode, 32 characters of 4 bytes) and the coexist mask
LAZY_POINT_BYTES = 4 * 32 + 8


def map_store_bytes(system, config, rows: int, columns: int, rows_in_flight: int) -> int:
    """A parameter map written to a store: the rows computed but not yet written (the
    running row groups and the results waiting for the writer) and what the Dataset read
    lazily from the store keeps in memory (status labels and the coexist mask per point)."""
    nm = len(system.mesh_labels)
    held = min(int(rows), int(rows_in_flight)) * int(columns) * point_bytes(system, _samples(config))
    return held + int(rows) * int(columns) * (LAZY_POINT_BYTES + nm)


def simulate_bytes(system, periods: int, samples_per_period: int, transient: int = 0) -> int:
    """One run's time series (x, v, K_v per mesh, tau), crossings and Dataset copies."""
    nm, n_state = _counts(system, 0)
    samples = int(periods) * int(samples_per_period)
    series = samples * (3 * nm + 1) * 8
    crossings = (64 * int(periods) + 64) * 6 * 8
    sections = int(periods) * nm * 4 * 8
    return 3 * series + 2 * crossings + sections + n_state * 64
