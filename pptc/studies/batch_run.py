"""``engine = "batch"``: a study's points run as batches (:mod:`pptc.batch`), in chunks on local
processes or Dask workers, and come back as the same table rows as the FMU engine's.

The chunks of every group (:func:`pptc.studies.batch_points.group_points`) go to ``workers`` local
processes (forked where the platform can, so that a script without a ``__main__`` guard can call
this; they import nothing new; elsewhere started fresh) or, with ``--scheduler``,
to the Dask cluster (whose workers need this project installed). A chunk is one call of
:func:`run_chunk`; its wall time is shared by its points (``wall_s``). The batch engine writes no
``points/<id>/`` folders (a point has no results.csv of its own): its table and figures are the
study's results, and a study run again runs every point again.

A large study on local workers overlaps its glue with its loop: its workers fork before its points
are drawn (:func:`early_pool`, they import the kernel's linker meanwhile); its points are checked and
grouped a piece at a time (:func:`pieces`), and each piece's chunks go to the workers as soon as the
piece is grouped, while the next one is checked; the pieces get smaller towards the end (guided:
each what is left over twice the workers), so that the last chunks end close together and leave few
rows for the end (measured: docs/performance.md, "The batch engine").
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from ..batch import chunks, run_problem
from ..batch.problem import MIN_CHUNK_WORK, compiled, rbf_grids
from ..errors import EXIT_CODES, EXIT_USAGE
from ..results.summary import LOOP_METRICS
from .batch_points import group_points, step_count
from .points import table_row
from .pool import on_dask

__all__ = ["run_chunk", "batch_rows", "ChunkPool", "point_summary", "refused_summary", "pieces", "warm_kernel",
           "kernel_of", "early_pool", "SHARE", "HEAD"]

SHARE = 2
"""A large study's next piece of points is what is left over ``SHARE`` x the workers (:func:`pieces`)."""

HEAD = 256
"""The most points of a large study's first piece, and the fewest of any other (a block of the kernel,
:data:`pptc.batch.block_source.POINTS`; :func:`pieces`)."""


def run_chunk(problem) -> tuple[dict, float]:
    """Run one chunk: ``({point id: its end}, wall seconds)`` (the function shipped to workers)."""
    began = time.perf_counter()
    ends = run_problem(problem)
    return {problem.ids[i]: dict(end) for i, end in ends.items()}, time.perf_counter() - began


def warm_kernel(kernel_of) -> None:
    """A worker's start (:class:`ChunkPool`'s initializer): the compiled kernel of ``kernel_of`` (a
    problem's ``(order, m, description, description name, compensated, cross, RBF grids)``) linked, or compiled, before the
    worker's first chunk comes; with None, only the linker imported and the host's CPU read
    (:func:`pptc.batch.native.host_key`). Nothing that fails here fails a chunk: the chunk meets it
    again, and says."""
    from ..batch import kernel, native
    from ..plant import parse_description

    try:
        if kernel_of is None:
            native.host_key()
            return
        order, m, description, name, compensated, cross, rbf = kernel_of
        kernel.block_kernels(order, m, parse_description(description, name), compensated, cross, rbf)
    except Exception:  # noqa: BLE001 - an optimisation only: the chunk's own run reports the failure
        pass


def kernel_of(problem):
    """What :func:`warm_kernel` links for ``problem``, or None (it runs on numpy arrays)."""
    if not compiled(problem):
        return None
    return (problem.order, problem.m, problem.description, problem.description_name, problem.compensated,
            problem.cross, rbf_grids(problem))


class ChunkPool:
    """Local processes that run chunks (:func:`run_chunk`), kept for several rounds (a tuning's generations).

    A context manager; with one worker, or one chunk, the chunks run in this process (:meth:`run`).
    ``warm``: :func:`kernel_of` a problem, linked by every worker as it starts, or None: the linker
    imported only (:func:`warm_kernel`)."""

    def __init__(self, workers: int, warm=None) -> None:
        self.workers = max(1, int(workers))
        self._pool: ProcessPoolExecutor | None = None
        self._warm = warm

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context(method),
                                             initializer=warm_kernel, initargs=(self._warm,))
        return self._pool

    def start(self) -> "ChunkPool":
        """The workers started now (forked), each warming (:func:`warm_kernel`) before any chunk comes."""
        self._executor().submit(int)
        return self

    def submit(self, part):
        """``run_chunk(part)`` on a worker (the workers start at the first): its future."""
        return self._executor().submit(run_chunk, part)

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
        futures = [self.submit(part) for part in parts]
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


def pieces(scenario, specs, workers: int) -> list:
    """``specs`` cut into consecutive pieces, checked, grouped and run one after the other so that the
    first chunks run while the later points are checked (module docstring): a head of at most
    :data:`HEAD` points (grouped before anything runs: the first worker starts sooner), then pieces of
    what is left over :data:`SHARE` x ``workers`` each, and at least :data:`HEAD` points (guided: the
    last chunks, the smallest, end close together, and leave few rows for the end); one piece (all of
    them) with one worker, or when the work (points x steps of the first point) is too small to share
    (two pieces of :data:`pptc.batch.problem.MIN_CHUNK_WORK`)."""
    if workers <= 1 or not specs:        # specs: a list, or LazySpecs (sliced, never all made here)
        return [specs]
    work = len(specs) * step_count(scenario.start, specs[0].stop, specs[0].step)
    if work < 2 * MIN_CHUNK_WORK or len(specs) < 2:
        return [specs]
    head = max(1, min(HEAD, len(specs) // (4 * SHARE * workers)))
    cut = (lambda a, b: specs[a:b]) if isinstance(specs, list) else (lambda a, b: _Slice(specs, a, b))
    out, start = [cut(0, head)], head
    while start < len(specs):
        size = max(HEAD, -(-(len(specs) - start) // (SHARE * workers)))
        out.append(cut(start, start + size))
        start += size
    return out


class _Slice(Sequence):
    """``specs[start:stop]`` of a :class:`pptc.studies.points.LazySpecs`, taken when first used (so that a
    piece's specs are made when the piece is grouped, not when the study is cut)."""

    def __init__(self, specs, start: int, stop: int) -> None:
        self._specs, self._bounds = specs, (start, min(stop, len(specs)))
        self._items: list | None = None

    def _list(self) -> list:
        if self._items is None:
            self._items = list(self._specs[self._bounds[0]:self._bounds[1]])
        return self._items

    def __len__(self) -> int:
        return self._bounds[1] - self._bounds[0]

    def __getitem__(self, index):
        return self._list()[index]

    def __iter__(self):
        return iter(self._list())


def early_pool(study, workers: int, scheduler=None) -> ChunkPool | None:
    """Local workers started (:meth:`ChunkPool.start`) before a large study's points are drawn, for
    :func:`batch_rows` to use; None when its points will not be cut in pieces (:func:`pieces`: one
    worker, a Dask cluster, the work of its most steps too small to share, no compiled kernel)."""
    from ..batch import kernel
    from .check import most_steps, point_count

    if scheduler or workers <= 1 or not kernel.available():
        return None
    if point_count(study) * most_steps(study)[0] // MIN_CHUNK_WORK < 2:
        return None
    return ChunkPool(workers).start()


def batch_rows(setup, scenario, specs, workers: int = 1, scheduler: str | None = None, pool: ChunkPool | None = None):
    """``rows(progress)``, yielding the table row of every point of ``specs`` as its chunk finishes (each
    piece's refused points first, :func:`pieces`; ``progress(n)`` after every n points), or the reason
    (one line) they cannot run as batches. The first piece's points are checked and grouped here,
    before anything runs; a large study on local workers checks the others while its first chunks run,
    on ``pool`` if given (:func:`early_pool`; closed here if it goes unused)."""
    cut = [list(specs)] if scheduler else pieces(scenario, specs, workers)
    if pool is not None and len(cut) < 2:
        pool.close()
    grouped = group_points(setup, scenario, cut[0])
    if isinstance(grouped, str):
        return grouped
    by_id = {s.id: s for s in cut[0]}          # the later pieces' as they are grouped (their specs made then)
    if len(cut) > 1:
        return lambda progress=None: _overlapped(setup, scenario, grouped, cut[1:], by_id, workers,
                                                 progress or (lambda n: None), pool)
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
        yield from _chunk_rows(ends, wall, by_id, label, blank)


def _chunk_rows(ends: dict, wall: float, by_id: dict, label: str, blank: tuple):
    share = wall / max(1, len(ends))
    for point, end in ends.items():
        yield table_row(by_id[point], point_summary(end, label, share, blank))


def _overlapped(setup, scenario, first, rest: list, by_id: dict, workers: int, progress, started=None):
    """The rows of the pieces (``first`` grouped, the ``rest`` not yet) on ``workers`` local processes
    (``started``, or started here): each piece's chunks sent as soon as it is grouped, the rows of the
    chunks done taken between two pieces and then as they finish."""
    label, blank = scenario.analysis[0].label, unmeasured(scenario)
    warm = next((kernel_of(problem) for problem in first[0]), None)
    pending: set = set()
    with started if started is not None else ChunkPool(workers, warm) as pool:
        grouped = first
        for piece in [None, *rest]:
            if piece is not None:
                by_id.update((spec.id, spec) for spec in piece)
                grouped = group_points(setup, scenario, piece)
                if isinstance(grouped, str):      # the reason is the setup's, the same for every piece
                    raise RuntimeError(grouped)
            problems, refused = grouped
            for point, message in refused.items():
                progress(1)
                yield table_row(by_id[point], refused_summary(message))
            pending.update(pool.submit(part) for problem in problems for part in chunks(problem))
            for fut in [f for f in pending if f.done()]:
                pending.discard(fut)
                ends, wall = fut.result()
                progress(len(ends))
                yield from _chunk_rows(ends, wall, by_id, label, blank)
        for fut in as_completed(pending):
            ends, wall = fut.result()
            progress(len(ends))
            yield from _chunk_rows(ends, wall, by_id, label, blank)
