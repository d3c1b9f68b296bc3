"""A batch of study points as plain data: what a worker process needs to run them together.

Everything that must be equal within a batch is one value (the plant description, the controller's
order n and MTN order m, the start, step, number of steps and decimation, the reference signal);
everything else is a column with one value per point, or one float for all
(:mod:`pptc.batch.plant_arrays`, :mod:`pptc.batch.law_arrays`). A problem travels to a worker by pickle
(a local process or a Dask worker) and is cut into chunks of bounded memory (:func:`chunks`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..plant.integrate import substeps_for
from .metrics import rows_per_point, window_points

__all__ = ["BatchProblem", "chunks", "point_bytes", "point_bytes_of", "CHUNK_BYTES"]

CHUNK_BYTES = 256 * 2 ** 20
"""Memory a chunk may keep for its points (:func:`point_bytes`)."""


@dataclass(frozen=True)
class BatchProblem:
    """Points that run as one batch (module docstring); ``ids`` name them (study point ids)."""

    ids: tuple
    description: dict                 # PlantDescription.to_data()
    description_name: str             # where it came from, for messages
    order: int
    m: int
    start: float
    step: float
    steps: int
    decimation: int
    plant_settings: dict              # name -> float or list (one per point)
    controller_columns: dict          # name -> float or list (one per point): k_i, r_i, sigma_i, iota_c, the band ...
    gain_signs: list | None = None    # n lists of signs at the start (input gains only)
    yr_series: list | None = None     # y_r at t_0..t_N from the reference, or None: the controller's own sine
    min_frequency_hz: float = 0.5
    linked: list | None = None        # per point a label: when one point of a label fails, the others stop
    rbf: list | None = None           # the RBF approximator: (centres per input, half-widths) per network
    compensated: bool = False         # the law that knows the actuator (limits_known): compiled kernels only
    cross: bool = False               # the law with backstepping's cross terms (cross_terms): compiled kernels only

    @property
    def size(self) -> int:
        return len(self.ids)

    def take(self, rows) -> "BatchProblem":
        """The problem of the points at positions ``rows``."""
        rows = list(rows)

        def cut(value):
            return [value[r] for r in rows] if isinstance(value, (list, tuple, np.ndarray)) else value

        return replace(self, ids=tuple(self.ids[r] for r in rows),
                       plant_settings={k: cut(v) for k, v in self.plant_settings.items()},
                       controller_columns={k: cut(v) for k, v in self.controller_columns.items()},
                       gain_signs=None if self.gain_signs is None else [cut(s) for s in self.gain_signs],
                       linked=None if self.linked is None else cut(self.linked))


POINT_OVERHEAD = 1200
"""Bytes a point needs on the compiled kernel besides its recorded v: its rows of inputs and outputs
and its end as Python objects (measured, docs/performance.md)."""

MIN_CHUNK_WORK = 10_000_000
"""Point-substeps a chunk has at least (about 0.5 s of the kernel): a smaller one costs a worker's
start (numba's, about 0.8 s) for less than it gains, so small problems run as one chunk."""


def compiled(problem: BatchProblem) -> bool:
    """The problem runs on the compiled kernel (:mod:`pptc.batch.run_kernel`), not on numpy arrays."""
    from . import kernel

    return kernel.available()


def rbf_grids(problem: BatchProblem) -> tuple | None:
    """The RBF grids of ``problem`` as the law's form takes them (hashable), or None: the MTN."""
    if problem.rbf is None:
        return None
    return tuple((tuple(int(c) for c in counts), tuple(float(w) for w in widths)) for counts, widths in problem.rbf)


def point_bytes(problem: BatchProblem) -> int:
    """The memory one point of ``problem`` keeps while its chunk runs (:func:`point_bytes_of`)."""
    return point_bytes_of(problem.steps, problem.decimation, problem.step, compiled(problem))


def point_bytes_of(steps: int, decimation: int, step: float, on_kernel: bool) -> int:
    """The memory one point of ``steps`` steps at ``step`` keeps while its chunk runs: on the compiled
    kernel (``on_kernel``) its recorded v and :data:`POINT_OVERHEAD`; on numpy arrays also its ring
    of the last 10 s of e1^2 (:func:`pptc.batch.metrics.rows_per_point`)."""
    if on_kernel:
        return 8 * (steps // decimation + 2) + POINT_OVERHEAD
    return 8 * rows_per_point(steps, decimation, window_points(step, steps))


def _work(problem: BatchProblem) -> int:
    settings = problem.plant_settings.get("max_substep")
    try:
        substeps = substeps_for(problem.step, float(np.max(settings)))  # type: ignore[arg-type]  # None: the except
    except (TypeError, ValueError):
        substeps = 1
    return problem.size * max(1, problem.steps) * substeps


def chunks(problem: BatchProblem, parts: int = 1, memory: int = CHUNK_BYTES) -> list[BatchProblem]:
    """``problem`` cut into chunks of about equal size: ``parts`` of them (one per worker) unless the
    work is too small to share (:data:`MIN_CHUNK_WORK`), and more where a chunk would keep more than
    ``memory`` bytes (:func:`point_bytes`)."""
    most = max(1, memory // point_bytes(problem))
    parts = max(1, min(parts, _work(problem) // MIN_CHUNK_WORK))
    count = max(parts, -(-problem.size // most))
    count = min(count, problem.size) or 1
    bounds = np.linspace(0, problem.size, count + 1).round().astype(int)
    return [problem.take(range(a, b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
