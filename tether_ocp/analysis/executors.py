"""Where the samples of a sweep run: this machine's cores, or a Dask distributed cluster.

Both run the same function on each sample and hand results back as they finish, in any
order. The local executor spawns worker processes (fresh interpreters: nothing of the
parent's state) or, for one worker, runs in this process; the Dask executor submits to an
existing scheduler (``dask scheduler``; workers ``dask worker tcp://HOST:PORT``), which
needs the optional extra ``distributed``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from tether_ocp.cores import local_cores


class ExecutorError(RuntimeError):
    """The executor cannot start (no Dask, no scheduler at the address, bad worker count)."""


class LocalExecutor:
    """Samples on this machine: ``workers`` processes (default: every local core).

    At most 2 ``workers`` samples are queued ahead of the results, so an interrupted sweep
    has little in flight. The workers leave Ctrl-C to this process (which stops the pool
    once the samples in hand are done) and exit when it dies.
    """

    def __init__(self, workers: int | None = None):
        self.workers = local_cores() if workers is None else int(workers)
        if self.workers < 1:
            raise ExecutorError(f"--workers {workers}: must be >= 1")
        self.name = "local"

    def map_unordered(self, function: Callable[[Any, int], Any], job: Any,
                      indices: Iterable[int]) -> Iterator[Any]:
        """function(job, index) for each index, yielded as each finishes."""
        indices = iter(indices)
        if self.workers == 1:
            yield from (function(job, index) for index in indices)
            return
        pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_started, initargs=(os.getpid(),))
        pending = set()
        try:
            for index in indices:
                pending.add(pool.submit(function, job, index))
                if len(pending) >= 2 * self.workers:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    yield from (future.result() for future in done)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                yield from (future.result() for future in done)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _worker_started(parent: int) -> None:
    """In a local worker: ignore Ctrl-C (the parent stops the pool) and exit when the
    parent is gone (killed, it cannot shut the pool down)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class DaskExecutor:
    """Samples on an existing Dask distributed cluster, reached at ``address``
    (``tcp://HOST:PORT``); or on a ``distributed.Client`` given as ``client``."""

    def __init__(self, address: str | None = None, client: Any = None):
        try:
            import distributed
        except ImportError:
            raise ExecutorError("a Dask scheduler needs Dask distributed: "
                                "pip install -e '.[distributed]'") from None
        self._distributed = distributed
        if client is None:
            try:
                client = distributed.Client(address, timeout="10s")
            except (OSError, TimeoutError) as err:
                raise ExecutorError(f"--scheduler {address}: cannot reach a Dask scheduler "
                                    f"there ({err}); start one with 'dask scheduler'") from None
            self._owned = True
        else:
            self._owned = False
        self.client = client
        self.workers = len(client.scheduler_info().get("workers", {}))
        self.name = "dask"

    def map_unordered(self, function: Callable[[Any, int], Any], job: Any,
                      indices: Iterable[int]) -> Iterator[Any]:
        """function(job, index) for each index on the cluster, yielded as each finishes."""
        indices = list(indices)
        if not indices:
            return
        shared = self.client.scatter(job, broadcast=True)
        futures = self.client.map(function, [shared] * len(indices), indices, pure=False)
        try:
            for future in self._distributed.as_completed(futures):
                yield future.result()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        if self._owned:
            self.client.close()
