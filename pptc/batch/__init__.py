"""The batch engine: many study points of the project's own plant and controller stepped at once as
numpy arrays (:mod:`pptc.batch.loop`), with the FMU co-simulation's sampled-data semantics and metrics.

The FMU co-simulation (:mod:`pptc.master`) stays the reference: ``tests/test_batch_engine.py``
and ``bench/batch_vs_fmu.py`` compare the two point by point.
"""

from .loop import PointEnd, run_problem
from .problem import BatchProblem, chunks

__all__ = ["BatchProblem", "PointEnd", "chunks", "run_problem"]
