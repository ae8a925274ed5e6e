"""The table of models' studies on worker processes, beside the report's own study.

The table's studies (:func:`geardyn.report.models.model_study`) do not depend on the
report's own study (the derived row only reuses its bracket of the first grazing, a
number), so `geardyn reproduce` runs them on a second process while the main process
runs the default study, its figures and the sensitivity: on two cores the table then
costs little wall time. The results are those of the sequential path: the same
functions on the same inputs, and the kernel cache on disk is shared (written
atomically), so a worker loads the kernels the other process compiled.

The workers are started with the ``spawn`` method (a fresh interpreter: no fork of a
process that runs threads), ignore Ctrl-C (the main process gets the interrupt and ends
them: no orphans), and send their progress and status lines back through a queue,
which a thread of the main process hands to the progress bar.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
import types
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Callable

from geardyn.errors import require_int

#: the worker's queue to the main process (set in each worker by :func:`_start_worker`)
_QUEUE = None


def resolve_jobs(jobs: int | None, cores: int) -> int:
    """Processes of a report: `jobs` checked (an integer >= 1), or by default 2 with two
    or more cores, else 1.

    Parameters
    ----------
    jobs : int or None
        Asked for (``--jobs``); None for the default.
    cores : int
        Cores available to this process.

    Returns
    -------
    int

    Raises
    ------
    GeardynInputError
        `jobs` is not an integer >= 1.

    Examples
    --------
    >>> resolve_jobs(None, 2), resolve_jobs(None, 1), resolve_jobs(1, 8), resolve_jobs(3, 2)
    (2, 1, 1, 3)
    """
    if jobs is None:
        return 2 if cores >= 2 else 1
    return require_int("jobs", jobs, minimum=1)


@contextmanager
def _starting_worker():
    """While a worker is started:

    - SIGINT is ignored: a spawned interpreter inherits the disposition and keeps it
      (Python installs its own handler only over the default), so Ctrl-C during its
      start-up prints nothing there;
    - ``__main__`` is a bare module: a spawned interpreter would otherwise run the
      caller's main script again (``multiprocessing``'s "safe importing of main
      module"), which needs no ``if __name__ == "__main__"`` guard here, since the
      worker's functions all live in this package.
    """
    main = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)
        if main is not None:
            sys.modules["__main__"] = main


def _start_worker(queue) -> None:
    global _QUEUE
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the main process handles Ctrl-C and ends the workers
    _QUEUE = queue
    threading.Thread(target=_watch_parent, args=(os.getppid(),), name="geardyn-parent-watch", daemon=True).start()


def _watch_parent(parent: int, every: float = 0.5) -> None:
    """End this worker when the main process is gone (killed without ending its workers)."""
    while True:
        time.sleep(every)
        if os.getppid() != parent:
            os._exit(1)


def _progress(n: int = 1) -> None:
    _QUEUE.put(("progress", n))


def _run(name: str, system, resolution, grazing_sweep):
    """One model's study in a worker (:func:`geardyn.report.models.model_study`)."""
    from geardyn.report.models import model_study

    _QUEUE.put(("status", f"model {name} (worker process)"))
    return model_study(system, resolution, _progress, grazing_sweep=grazing_sweep)


class TableWorkers:
    """Worker processes running the table's studies; progress and status forwarded.

    Parameters
    ----------
    workers : int
        Processes (>= 1).
    progress, status : callable
        The report's progress (units of work) and status lines, called from a thread of
        this process as the workers report.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.report.study import RESOLUTIONS
    >>> with TableWorkers(1) as pool:                                   # doctest: +SKIP
    ...     future = pool.submit("derived", geardyn.load("locomotive"), RESOLUTIONS["tiny"])
    ...     claims, grazing, saddle_nodes = future.result()
    """

    def __init__(self, workers: int = 1, progress: Callable[[int], None] = lambda n=1: None,
                 status: Callable[[str], None] = lambda s: None):
        require_int("workers", workers, minimum=1)
        ctx = multiprocessing.get_context("spawn")
        self._progress, self._status = progress, status
        self._queue = ctx.Queue()
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_start_worker,
                                         initargs=(self._queue,))
        self._forwarder = threading.Thread(target=self._forward, name="geardyn-table-progress", daemon=True)
        self._forwarder.start()
        self.futures: dict[str, Future] = {}

    def _forward(self) -> None:
        while True:
            try:
                item = self._queue.get()
            except (EOFError, OSError):
                return
            if item is None:
                return
            kind, value = item
            try:
                (self._progress if kind == "progress" else self._status)(value)
            except Exception:       # a closed progress bar must not end the forwarding
                pass

    def submit(self, name: str, system, resolution, grazing_sweep: float | None = None) -> Future:
        """Run model `name`'s study (:func:`geardyn.report.models.model_study`) on a worker.

        Returns
        -------
        concurrent.futures.Future
            Its ``result()`` is the outcome tuple, or raises what the study raised
            (a :class:`~geardyn.errors.GeardynInputError` as itself).
        """
        with _starting_worker():
            future = self._pool.submit(_run, name, system, resolution, grazing_sweep)
        self.futures[name] = future
        return future

    def close(self, cancel: bool = False) -> None:
        """Wait for the workers to end (`cancel`: end them now, unfinished studies dropped)."""
        if cancel:
            processes = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in processes:
                p.terminate()
            for p in processes:
                p.join(5)
            self._queue.put(None)
            self._forwarder.join(1)
        else:
            self._pool.shutdown(wait=True)    # the workers flush their queue as they exit
            self._queue.put(None)
            self._forwarder.join()
        self._queue.close()
        self._queue.join_thread()

    def __enter__(self) -> "TableWorkers":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)

