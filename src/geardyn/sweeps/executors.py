"""Where sweep tasks run: threads on local cores, or a Dask cluster.

Tasks are independent chain groups. The serial kernels release the GIL, so local
threads use every core without process start-up; a Dask executor ships the same task
objects to workers. Every executor returns results in task order and gives the same
numbers, because each task's arithmetic is fixed by the task alone.
"""

from __future__ import annotations

import os
import re
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Callable, Iterable, Sequence

from geardyn.errors import ClusterLostError, GeardynInputError

#: how long a run waits with no worker at all, or for a client reconnecting to its scheduler,
#: before calling the cluster lost (seconds; GEARDYN_DASK_GRACE replaces it)
NO_WORKER_GRACE = NO_SCHEDULER_GRACE = float(os.environ.get("GEARDYN_DASK_GRACE", "20"))
#: longest wait for one finished task's result to arrive before the cluster is checked again (seconds)
RESULT_TIMEOUT = 10.0
_HOST = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")
_LOST_ERRORS = {"KilledWorker", "CommClosedError", "CancelledError", "FutureCancelledError", "FutureLostError"}
_PROTOCOLS = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


#: the CLI sets this: a lost cluster is then one ClusterLostError line, not distributed's logged tracebacks
QUIET_DISTRIBUTED_LOGS = False


def quiet_distributed_logs() -> None:
    """Silence distributed's loggers (each has its own level, set when distributed is imported)."""
    import logging

    import distributed  # noqa: F401  (its import configures the loggers first)

    for name in list(logging.root.manager.loggerDict):
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    # "Task exception was never retrieved" of distributed's internal tasks, at exit after a loss
    logging.getLogger("asyncio").setLevel(logging.CRITICAL + 1)


def check_address(address, field: str = "scheduler") -> str:
    """A Dask scheduler address PROTOCOL://HOST:PORT (or HOST:PORT); refuses malformed ones."""
    import ipaddress

    rule = "must be a Dask scheduler address like tcp://HOST:PORT (port 1-65535)"
    if not isinstance(address, str) or not address.strip():
        raise GeardynInputError(field, address, rule)
    text = address.strip()
    protocol, sep, rest = text.partition("://")
    if not sep:
        protocol, rest = "tcp", text
    if protocol not in _PROTOCOLS:
        raise GeardynInputError(field, address, f"{rule}; protocol must be one of {', '.join(_PROTOCOLS)}")
    if protocol == "inproc":
        return text
    host, colon, port = rest.rpartition(":")
    if not colon or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise GeardynInputError(field, address, rule)
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not _HOST.match(host) or host.replace(".", "").isdigit():
            raise GeardynInputError(field, address, f"{rule}; {host!r} is not a host name or IP address") from None
    return text


def is_dask_client(obj) -> bool:
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        return False
    return isinstance(obj, Client)


def local_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


class LocalExecutor:
    """Run tasks on a pool of threads (default: one per core)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise GeardynInputError("workers", workers, "must be a positive integer")
        self.workers = workers or local_cores()

    def run(self, fn: Callable, tasks: Sequence, on_done: Callable | None = None) -> list:
        """fn(task) for every task; on_done(index, result) in the calling thread as each ends.

        With `on_done` a result is handed over and then dropped (the list returned holds
        None): a long run streams its results instead of holding them all. If a task
        fails or the caller is interrupted, tasks not yet started are cancelled and the
        exception propagates at once (running tasks end in the background).
        """
        results = [None] * len(tasks)
        pool = ThreadPoolExecutor(max_workers=min(self.workers, max(len(tasks), 1)))
        futures = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
        try:
            for future in as_completed(futures):
                i = futures.pop(future)          # the future holds its result: let it go
                result = future.result()
                del future
                if on_done is not None:
                    on_done(i, result)
                else:
                    results[i] = result
                del result
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        return results

    def close(self):
        pass


class DaskExecutor:
    """Run tasks on a dask.distributed cluster (an existing Client or scheduler address)."""

    name = "dask"

    def __init__(self, client=None, address: str | None = None, workers: int | None = None):
        from dask.distributed import Client, LocalCluster

        if QUIET_DISTRIBUTED_LOGS:
            quiet_distributed_logs()

        self._owned = []
        if client is None:
            if address is not None:
                check_address(address)
                try:
                    client = Client(address, timeout="10s")
                except Exception as exc:   # OSError, TimeoutError, ValueError from the comm layer
                    reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                    raise GeardynInputError("scheduler", address, f"cannot connect: {reason}") from None
                self._owned = [client]
            else:
                # no dashboard; the scheduler's HTTP server on a free port (not 8787, maybe taken)
                cluster = LocalCluster(n_workers=workers or local_cores(), threads_per_worker=1,
                                       processes=True, dashboard_address=":0", scheduler_kwargs={"dashboard": False})
                client = Client(cluster)
                self._owned = [client, cluster]
        self.client = client
        self.workers = len(client.scheduler_info().get("workers", {})) or workers or 1

    def run(self, fn: Callable, tasks: Sequence, on_done: Callable | None = None) -> list:
        from dask.distributed import wait

        try:
            futures = self.client.map(fn, list(tasks), pure=False)
        except Exception as exc:
            raise self._lost(exc) from None
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * len(tasks)
        waiting = set(futures)
        no_workers_since = None
        try:
            while waiting:
                try:
                    finished, waiting = wait(list(waiting), timeout=1.0, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                except Exception as exc:
                    raise self._lost(exc) from None
                progressed = False
                for future in sorted(finished, key=lambda f: index[f.key]):
                    i = index[future.key]
                    if future.status not in ("finished", "error", "cancelled"):
                        # "lost": its worker died; the scheduler recomputes it once a worker is there
                        # (its result() would block for ever without one): wait for it again
                        waiting.add(future)
                        continue
                    if future.status in ("error", "cancelled"):
                        self._check_alive()
                    try:
                        # bounded: the worker holding a finished result may have just died, and the
                        # gather would then wait for a recomputation that no worker will do
                        result = future.result(timeout=RESULT_TIMEOUT)
                    except TimeoutError:
                        waiting.add(future)
                        continue
                    except Exception as exc:
                        if type(exc).__name__ in _LOST_ERRORS:
                            raise self._lost(exc) from None
                        raise
                    progressed = True
                    if on_done is not None:
                        on_done(i, result)
                        future.release()         # the worker may forget it: results stream, not pile up
                    else:
                        results[i] = result
                    del result
                if waiting and not progressed:
                    # a lost scheduler or a cluster with no worker left never finishes a task: say so
                    if finished:
                        time.sleep(0.5)     # only lost futures came back: do not spin
                    self._check_alive()
                    if self._n_workers() == 0:
                        no_workers_since = no_workers_since or time.monotonic()
                        if time.monotonic() - no_workers_since > NO_WORKER_GRACE:
                            raise ClusterLostError(f"every Dask worker was lost (none for {NO_WORKER_GRACE:.0f} s)")
                    else:
                        no_workers_since = None
        except BaseException:
            try:
                self.client.cancel(futures)
            except Exception:  # pragma: no cover - client already gone
                pass
            raise
        return results

    def _n_workers(self) -> int:
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:
            return 0

    def _check_alive(self) -> None:
        status = self.client.status
        if status == "running":
            self._reconnecting_since = None
            return
        if status in ("connecting", "newly-created"):
            # the client retries a lost scheduler for a while; a run does not wait for ever
            since = getattr(self, "_reconnecting_since", None) or time.monotonic()
            self._reconnecting_since = since
            if time.monotonic() - since < NO_SCHEDULER_GRACE:
                return
        raise ClusterLostError(f"the Dask scheduler was lost (client {status})")

    def _lost(self, exc: BaseException) -> Exception:
        if isinstance(exc, (ClusterLostError, GeardynInputError)):
            return exc
        if self.client.status != "running":
            return ClusterLostError(f"the Dask scheduler was lost (client {self.client.status})")
        if type(exc).__name__ == "CommClosedError":
            return ClusterLostError("the connection to the Dask scheduler was lost (CommClosedError)")
        if type(exc).__name__ == "KilledWorker":
            return ClusterLostError("the Dask workers running a task died (KilledWorker)")
        return ClusterLostError(f"the Dask cluster was lost ({type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else 'no message'})")

    def close(self):
        for obj in self._owned:
            try:
                obj.close()
            except Exception:  # pragma: no cover - closing a client whose scheduler is gone
                pass


def make_executor(executor=None, *, client=None, scheduler: str | None = None, workers: int | None = None):
    """An executor from the user's choice: an executor object, a Client, an address, or local."""
    if is_dask_client(executor):          # a Client has a .run too: it is not a geardyn executor
        return DaskExecutor(client=executor)
    if executor is not None and hasattr(executor, "run") and hasattr(executor, "close") \
            and not isinstance(executor, type):
        return executor
    if client is not None and not is_dask_client(client):
        raise GeardynInputError("client", client, "must be a dask.distributed Client")
    if scheduler is not None and not isinstance(scheduler, str):
        raise GeardynInputError("scheduler", scheduler, "must be a Dask scheduler address string like tcp://HOST:PORT")
    if client is not None or scheduler is not None:
        return DaskExecutor(client=client, address=scheduler)
    if executor == "dask":
        return DaskExecutor(workers=workers)
    if executor in (None, "local", "threads"):
        return LocalExecutor(workers)
    raise GeardynInputError("executor", executor, "must be 'local', 'dask', a dask Client or an executor object")
