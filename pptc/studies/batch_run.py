"""``engine = "batch"``: a study's points run as batches (:mod:`pptc.batch`), in chunks on local
processes or Dask workers, and come back as the same table rows as the FMU engine's.

The chunks of every group (:func:`pptc.studies.batch_points.group_points`) go to ``workers`` local
processes (forked where the platform can, so that a script without a ``__main__`` guard can call
this; they import nothing new; elsewhere started fresh) or, with ``--scheduler``,
to the Dask cluster (whose workers need this project installed). A chunk is one call of
:func:`run_chunk`; its wall time is shared by its points (``wall_s``). The batch engine writes no
``points/<id>/`` folders (a point has no results.csv of its own): its table and figures are the
study's results, and a study run again runs every point again.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from ..batch import chunks, run_problem
from ..errors import EXIT_CODES, EXIT_USAGE
from ..results.summary import LOOP_METRICS
from .batch_points import group_points
from .points import table_row
from .pool import on_dask

__all__ = ["run_chunk", "batch_rows", "ChunkPool", "point_summary", "refused_summary"]


def run_chunk(problem) -> tuple[dict, float]:
    """Run one chunk: ``({point id: its end}, wall seconds)`` (the function shipped to workers)."""
    began = time.perf_counter()
    ends = run_problem(problem)
    return {problem.ids[i]: dict(end) for i, end in ends.items()}, time.perf_counter() - began


class ChunkPool:
    """Local processes that run chunks (:func:`run_chunk`), kept for several rounds (a tuning's generations).

    A context manager; with one worker, or one chunk, the chunks run in this process."""

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(self, parts, progress=lambda result: None):
        """Yield ``run_chunk(part)`` for every part, as they finish."""
        if self.workers <= 1 or len(parts) <= 1:
            for part in parts:
                result = run_chunk(part)
                progress(result)
                yield result
            return
        if self._pool is None:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context(method))
        futures = [self._pool.submit(run_chunk, part) for part in parts]
        try:
            for fut in as_completed(futures):
                result = fut.result()
                progress(result)
                yield result
        except BaseException:
            for fut in futures:
                fut.cancel()
            self.close()
            raise


def _local(parts, workers: int, progress):
    with ChunkPool(min(workers, len(parts))) as pool:
        yield from pool.run(parts, progress)


def _finite(value):
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


def unmeasured(scenario) -> tuple[str, ...]:
    """The metrics the FMU engine does not measure for the scenario's analysis loop, which names no
    ``aleph`` (so no max abs(aleph), nor, without a ``v_applied`` of its own, the actuator's metrics:
    :func:`pptc.runner.prepare.with_actuator` finds v_applied through aleph's instance)."""
    signals = scenario.analysis[0].signals
    if signals.get("aleph"):
        return ()
    return ("max_abs_aleph",) + (() if signals.get("v_applied") else ("max_abs_v_applied", "saturated_fraction"))


def point_summary(end: dict, label: str, wall: float, unmeasured: tuple = ()) -> dict:
    """What a point's summary.json would say of its end (the fields a table row reads); the metrics
    ``unmeasured`` (:func:`unmeasured`) are None, as there."""
    metrics = {k: (None if k in unmeasured else _finite(v)) for k, v in end["metrics"].items()}
    metrics["violation_time"] = end["t_end"] if end["status"] == "bound_violated" else None
    summary = {"status": end["status"], "message": end["message"], "exit_code": EXIT_CODES[end["status"]],
               "t_end": end["t_end"], "steps": end["steps"], "wall_s": wall, "engine": "batch"}
    summary.update({k: metrics.get(k) for k in LOOP_METRICS})
    summary["loops"] = {label: {k: metrics.get(k) for k in LOOP_METRICS}}
    return summary


def refused_summary(message: str) -> dict:
    """The summary of a point its FMUs refuse at initialization (nothing run)."""
    return {"status": "error", "message": message, "exit_code": EXIT_USAGE, "t_end": None, "steps": 0,
            "wall_s": 0.0, "failed_at_initialization": True, "engine": "batch"}


def batch_rows(setup, scenario, specs, workers: int = 1, scheduler: str | None = None):
    """``rows(progress)``, yielding the table row of every point of ``specs`` as its chunk finishes (the
    refused ones first; ``progress(n)`` after every n points), or the reason (one line) they cannot run
    as batches. The points are checked and grouped here, before anything runs."""
    grouped = group_points(setup, scenario, specs)
    if isinstance(grouped, str):
        return grouped
    by_id = {s.id: s for s in specs}
    return lambda progress=None: _rows(grouped, scenario, by_id, workers, scheduler, progress or (lambda n: None))


def _rows(grouped, scenario, by_id: dict, workers: int, scheduler, progress):
    problems, refused = grouped
    label, blank = scenario.analysis[0].label, unmeasured(scenario)
    for point, message in refused.items():
        progress(1)
        yield table_row(by_id[point], refused_summary(message))
    parts = [part for problem in problems for part in chunks(problem, parts=max(1, workers))]

    def done(result):
        progress(len(result[0]))

    results = on_dask(run_chunk, parts, scheduler, done) if scheduler else _local(parts, workers, done)
    for ends, wall in results:
        share = wall / max(1, len(ends))
        for point, end in ends.items():
            yield table_row(by_id[point], point_summary(end, label, share, blank))
