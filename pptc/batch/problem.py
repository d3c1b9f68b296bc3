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

from .metrics import rows_per_point, window_points

__all__ = ["BatchProblem", "chunks", "CHUNK_BYTES"]

CHUNK_BYTES = 256 * 2 ** 20
"""Memory a chunk may keep per point row (the recorded v and the RMS rows, :mod:`pptc.batch.metrics`)."""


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


def chunks(problem: BatchProblem, parts: int = 1, memory: int = CHUNK_BYTES) -> list[BatchProblem]:
    """``problem`` cut into at least ``parts`` chunks of about equal size, each within ``memory`` bytes
    of kept rows (:func:`pptc.batch.metrics.rows_per_point`)."""
    per_point = 8 * rows_per_point(problem.steps, problem.decimation, window_points(problem.step, problem.steps))
    most = max(1, memory // per_point)
    count = max(parts, -(-problem.size // most))
    count = min(count, problem.size) or 1
    bounds = np.linspace(0, problem.size, count + 1).round().astype(int)
    return [problem.take(range(a, b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
