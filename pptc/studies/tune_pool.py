"""Where a tuning's chunks run: in this process, on local worker processes, or on a Dask cluster.

One :class:`TunePool` serves a whole search (the baseline and every generation): its local workers
(forked where the platform can, else started fresh) or its Dask client are made once. Each call of
:meth:`TunePool.run` yields :func:`pptc.studies.batch_run.run_chunk` of every chunk as they finish,
until a deadline, if one is given: then the chunks still running are stopped (local workers ended,
Dask futures cancelled) and those not started dropped.

A local worker is a process with a pipe of its own (no queue or lock shared between workers, so
that ending one at any moment never leaves another, or this process, waiting on it). It ignores
SIGINT and SIGTERM: a terminal's Ctrl-C reaches the whole process group, a batch system's SIGTERM
may too; this process gets it as ``KeyboardInterrupt`` (SIGTERM too, under the command line:
:mod:`pptc.cli.process`) and ends its workers at once (SIGKILL: they hold nothing but their chunk),
so no worker prints a traceback and none is left running. A worker whose parent is gone sees its
pipe close and ends.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from multiprocessing.connection import wait
from typing import Any

from ..errors import StudyFailedError
from .batch_run import run_chunk

__all__ = ["TunePool"]

_HELD = (signal.SIGINT, signal.SIGTERM)


def _serve(conn, inherited) -> None:
    """A local worker: run the chunks sent on ``conn`` until it closes (``inherited``: the other ends
    of pipes a forked worker holds copies of, closed so that a parent's end is seen)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)
    for other in inherited:
        other.close()
    while True:
        try:
            part = conn.recv()
        except (EOFError, OSError):         # the parent is gone, or done with it
            return
        try:
            reply: tuple = ("ok", run_chunk(part))
        except Exception as exc:  # noqa: BLE001 - the chunk's failure goes to the parent, which raises it
            reply = ("error", exc)
        try:
            _reply(conn, reply)
        except OSError:                     # the parent is gone
            return


def _reply(conn, reply: tuple) -> None:
    try:
        conn.send(reply)
    except OSError:
        raise
    except Exception:  # noqa: BLE001 - an error that does not pickle: its text
        conn.send(("error", RuntimeError(f"{type(reply[1]).__name__}: {reply[1]}")))


_LONGEST_WAIT_S = 3600.0
"""A wait for a deadline further away than this waits this long, then again (poll's timeout is bounded)."""


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else min(_LONGEST_WAIT_S, max(0.0, deadline - time.monotonic()))


def _passed(deadline: float | None) -> bool:
    return deadline is not None and time.monotonic() >= deadline


def _died(proc) -> StudyFailedError:
    """The error of a local worker that ended on its own (killed from outside, out of memory ...)."""
    proc.join(1.0)
    return StudyFailedError(f"a pptc tune worker process (pid {proc.pid}) ended on its own, exit code "
                            f"{proc.exitcode}: the search stops (the generations evaluated are kept in "
                            f"journal.jsonl; the same command resumes)")


class TunePool:
    """Local worker processes (``workers``) or a Dask cluster (``scheduler``) for a search's chunks.

    A context manager. With one local worker, or one chunk, the chunks run in this process (a
    deadline is then checked between chunks). ``workers`` is also the number of chunks a batch is
    cut into at least (:func:`pptc.studies.tune.evaluate_designs`), on Dask too.
    """

    def __init__(self, workers: int, scheduler: str | None = None) -> None:
        self.workers = max(1, int(workers))
        self.scheduler = scheduler
        self._procs: list = []          # (process, this process's end of its pipe), from the first batch of 2+ chunks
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
        procs, self._procs = self._procs, []
        for proc, conn in procs:
            if ended:
                proc.kill()
            conn.close()                # a worker waiting for its next chunk ends
        for proc, _ in procs:
            proc.join()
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

    def _start(self) -> None:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        context: Any = multiprocessing.get_context(method)
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)     # until the workers' own handlers are set
        try:
            for _ in range(self.workers):
                mine, theirs = context.Pipe()
                inherited = [mine] + [c for _, c in self._procs] if method == "fork" else []
                proc = context.Process(target=_serve, args=(theirs, inherited), daemon=True,
                                       name="pptc-tune-worker")
                proc.start()
                theirs.close()
                self._procs.append((proc, mine))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)

    def _local(self, parts: list, deadline: float | None, one: bool):
        if not self._procs:
            self._start()
        todo, busy, got = list(reversed(parts)), set(), 0
        procs = {conn: proc for proc, conn in self._procs}
        try:
            for conn in list(procs)[:len(todo)]:
                self._send(conn, procs[conn], todo.pop())
                busy.add(conn)
            while busy:
                ready: list[Any] = wait(list(busy), None if one and not got else _remaining(deadline))
                if not ready and _passed(deadline):     # the deadline: the running chunks are ended
                    self.close(ended=True)
                    return
                for conn in ready:
                    busy.discard(conn)
                    result = self._receive(conn, procs[conn])
                    got += 1
                    if todo:
                        self._send(conn, procs[conn], todo.pop())
                        busy.add(conn)
                    yield result
        except BaseException:           # interrupted, a chunk failed, or the caller stopped early
            self.close(ended=True)
            raise

    @staticmethod
    def _send(conn, proc, part) -> None:
        try:
            conn.send(part)
        except OSError:
            raise _died(proc) from None

    @staticmethod
    def _receive(conn, proc):
        try:
            status, value = conn.recv()
        except (EOFError, OSError):
            raise _died(proc) from None
        if status == "error":
            raise value
        return value

    def _on_dask(self, parts: list, deadline: float | None, one: bool):
        from dask.distributed import wait as dask_wait

        client = self._client
        assert client is not None
        futures = client.map(run_chunk, parts, pure=False)
        pending, got = set(futures), 0
        try:
            while pending:
                try:
                    done, pending = dask_wait(pending, timeout=None if one and not got else _remaining(deadline),
                                              return_when="FIRST_COMPLETED")
                except TimeoutError:        # (distributed's is the built-in one)
                    if _passed(deadline):
                        return
                    continue
                for fut in done:
                    got += 1
                    yield fut.result()
        finally:
            client.cancel(list(pending))    # those not done when the deadline came (or nothing)
