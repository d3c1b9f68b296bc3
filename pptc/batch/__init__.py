"""The batch engine: many study points of the project's own plant and controller run together, with
the FMU co-simulation's sampled-data semantics and metrics: a chunk's whole run in one compiled
kernel (:mod:`pptc.batch.run_kernel`, the FMUs' bits), or stepped as numpy arrays
(:mod:`pptc.batch.loop`) where numba is missing or turned off and for the RBF approximator.

The FMU co-simulation (:mod:`pptc.master`) stays the reference: ``tests/test_batch_engine.py``
and ``bench/batch_vs_fmu.py`` compare the two point by point.
"""

from .loop import PointEnd, run_problem
from .problem import BatchProblem, chunks

__all__ = ["BatchProblem", "PointEnd", "chunks", "run_problem"]
