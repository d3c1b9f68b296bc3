"""Where a study's points run: a local pool of worker processes, or a Dask cluster.

Both run the same :func:`pptc.studies.points.run_point`; locally a thread per worker keeps one
:class:`~pptc.studies.worker.Worker` process for its points, on Dask each point runs in a process
of its own (:func:`~pptc.studies.worker.run_in_subprocess`; the function is shipped to the
workers, which need this project installed and the study's files at the same paths). On Ctrl-C
or SIGTERM the points not started are dropped and the running ones stop at their next
communication point (recorded as interrupted: they run again next time). A Ctrl-C in a terminal
reaches the workers itself (the whole process group gets it); a SIGTERM to ``pptc sweep`` alone is
passed on to them at once (as SIGTERM, which a worker takes as Ctrl-C), a SIGINT to it alone after
:data:`TELL_WORKERS_AFTER_S` if they still run, so that a point whose FMU hangs ends too (its call is
left behind after 3 s, :mod:`pptc.runner.stopping`).
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor, as_completed

from ..errors import InputError
from .points import run_point
from .worker import Worker, run_in_subprocess

__all__ = ["execute", "run_point_on_dask", "dask_client", "on_dask", "TELL_WORKERS_AFTER_S"]

TELL_WORKERS_AFTER_S = 8.0
"""After a SIGINT, the seconds the workers get to end their points on their own (a terminal's Ctrl-C
reaches them too: a second signal while they end would cut them short) before they are told."""


def run_point_on_dask(spec) -> dict:
    """The point function shipped to Dask workers."""
    return run_point(spec, run_in_subprocess)


def dask_client(scheduler: str):
    """A Dask client of the scheduler at ``scheduler``; an address it cannot use is one line naming --scheduler."""
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - distributed's own errors for a scheme it cannot use (ucx://
        # without ucx, tls:// without a security configuration, inproc:// of another process, a non-Dask
        # answer): the address is the user's input
        problem = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"--scheduler {scheduler}: not a Dask scheduler address this process can use "
                         f"({type(exc).__name__}: {problem}); give tcp://HOST:PORT of a running scheduler") from None


def on_dask(function, items, scheduler: str, progress):
    """Yield ``function(item)`` for every item as the Dask cluster at ``scheduler`` finishes them."""
    from dask.distributed import as_completed as dask_completed

    with dask_client(scheduler) as client:
        futures = client.map(function, items, pure=False)
        for fut in dask_completed(futures):
            result = fut.result()
            progress(result)
            yield result


def execute(specs, workers: int, scheduler: str | None, progress, ending: list | None = None):
    """Yield table rows as points finish, with the local pool or a Dask cluster.

    ``ending``: a list to which the local worker processes are added when they are told to end,
    without waiting for them (the caller reaps them: :func:`pptc.studies.worker.reap`); without
    it they are waited for here."""
    if scheduler:
        yield from on_dask(run_point_on_dask, specs, scheduler, lambda row: progress())
        return
    local, started = threading.local(), []

    def start_worker():
        local.worker = Worker()
        started.append(local.worker)

    def run_here(spec):
        return run_point(spec, local.worker.run)

    pool = ThreadPoolExecutor(max_workers=max(1, workers), initializer=start_worker)
    futures, late = [], None
    try:
        futures = [pool.submit(run_here, s) for s in specs]
        for fut in as_completed(futures):
            progress()
            yield fut.result()
    except BaseException as exc:
        for fut in futures:             # the points not started are dropped
            fut.cancel()
        if isinstance(exc, KeyboardInterrupt) and str(exc) == "SIGTERM":
            for worker in started:      # sent to this process alone: the running points are told too
                worker.terminate()
        elif isinstance(exc, KeyboardInterrupt):    # a terminal's Ctrl-C reached the workers too; a SIGINT
            late = threading.Timer(TELL_WORKERS_AFTER_S, lambda: [w.terminate() for w in started])
            late.daemon = True          # to this process alone did not: tell them if they are still running
            late.start()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if late is not None:
            late.cancel()
        for worker in started:
            proc = worker.close(wait=ending is None)
            if ending is not None:
                ending.append(proc)
