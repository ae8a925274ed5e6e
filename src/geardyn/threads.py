"""Thread pools shared by the whole process, made on first use.

The kernels release the GIL, so work that overlaps them (writing a map row's arrays,
integrating beside the variational equations) runs on a few long-lived threads rather
than on a pool made and torn down per call.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

_pools: dict[str, ThreadPoolExecutor] = {}
_lock = threading.Lock()


def shared_pool(name: str, max_workers: int) -> ThreadPoolExecutor:
    """The process's pool called `name` (its threads are named after it), made once."""
    with _lock:
        pool = _pools.get(name)
        if pool is None:
            pool = _pools[name] = ThreadPoolExecutor(max_workers=max_workers, thread_name_prefix=name)
        return pool
