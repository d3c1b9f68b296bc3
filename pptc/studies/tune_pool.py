"""Where a tuning's chunks run: in this process, on local worker processes, or on a Dask cluster.

One :class:`TunePool` serves a whole search (the baseline and every generation): its local workers
(forked where the platform can, else started fresh) or its Dask client are made once. Each call of
:meth:`TunePool.run` yields :func:`pptc.studies.batch_run.run_chunk` of every chunk as they finish,
until a deadline, if one is given: then the chunks still running are stopped (local workers ended,
Dask futures cancelled) and those not started dropped.

Signals: the local workers ignore SIGINT and take SIGTERM's default action. A terminal's Ctrl-C
reaches the whole process group; the workers let it pass, and this process, which gets it as
``KeyboardInterrupt`` (SIGTERM too, under the command line: :mod:`pptc.cli.process`), ends them at
once (SIGTERM) and goes on with its own clean-up: no worker prints a traceback, none is left running.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from typing import Any

from .batch_run import run_chunk

__all__ = ["TunePool"]

_HELD = (signal.SIGINT, signal.SIGTERM)


def _worker_signals() -> None:
    """A local worker's start: Ctrl-C is its parent's to handle, SIGTERM ends it quietly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(0.0, deadline - time.monotonic())


class TunePool:
    """Local worker processes (``workers``) or a Dask cluster (``scheduler``) for a search's chunks.

    A context manager. With one local worker, or one chunk, the chunks run in this process (a
    deadline is then checked between chunks). ``workers`` is also the number of chunks a batch is
    cut into at least (:func:`pptc.studies.tune.evaluate_designs`), on Dask too.
    """

    def __init__(self, workers: int, scheduler: str | None = None) -> None:
        self.workers = max(1, int(workers))
        self.scheduler = scheduler
        self._pool: Any = None          # a multiprocessing Pool, made at the first batch of more than one chunk
        self._client: Any = None        # a dask.distributed Client, with a scheduler

    def __enter__(self):
        if self.scheduler:
            from .pool import dask_client

            self._client = dask_client(self.scheduler)
        return self

    def __exit__(self, kind, exc, trace):
        self.close(ended=kind is not None)
        return False

    def close(self, ended: bool = False) -> None:
        """Let the local workers go (``ended``: end them now, the search was cut short) and the client."""
        pool, self._pool = self._pool, None
        if pool is not None:
            if ended:
                pool.terminate()
            else:
                pool.close()
            pool.join()
        client, self._client = self._client, None
        if client is not None:
            client.close()

    def run(self, parts: list, deadline: float | None = None, one: bool = False):
        """Yield ``run_chunk(part)`` for every part as they finish, until ``deadline`` (a
        :func:`time.monotonic` time) if given: then the rest is stopped and dropped. ``one``: the
        first chunk to finish is waited for whatever the deadline (a search gives one design at least)."""
        if self._client is not None:
            yield from self._on_dask(parts, deadline, one)
        elif self.workers <= 1 or len(parts) <= 1:
            for k, part in enumerate(parts):
                if (k or not one) and deadline is not None and time.monotonic() > deadline:
                    return
                yield run_chunk(part)
        else:
            yield from self._local(parts, deadline, one)

    def _start(self):
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)     # until the workers' own handlers are set
        try:
            return multiprocessing.get_context(method).Pool(self.workers, initializer=_worker_signals)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    def _local(self, parts: list, deadline: float | None, one: bool):
        pool = self._pool = self._pool or self._start()
        results = pool.imap_unordered(run_chunk, parts)
        try:
            for k in range(len(parts)):
                try:
                    result = results.next(None if one and not k else _remaining(deadline))
                except multiprocessing.TimeoutError:        # the deadline: the running chunks are ended
                    self.close(ended=True)
                    return
                yield result
        except BaseException:           # interrupted, a chunk failed, or the caller stopped early
            self.close(ended=True)
            raise

    def _on_dask(self, parts: list, deadline: float | None, one: bool):
        from dask.distributed import wait

        client = self._client
        assert client is not None
        futures = client.map(run_chunk, parts, pure=False)
        pending, got = set(futures), 0
        try:
            while pending:
                try:
                    done, pending = wait(pending, timeout=None if one and not got else _remaining(deadline),
                                         return_when="FIRST_COMPLETED")
                except TimeoutError:        # (distributed's is the built-in one)
                    return
                for fut in done:
                    got += 1
                    yield fut.result()
        finally:
            client.cancel(list(pending))    # those not done when the deadline came (or nothing)
