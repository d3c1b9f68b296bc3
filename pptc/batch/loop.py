"""The closed loop of a batch of study points: what the FMU co-simulation does per point.

:func:`run_problem` runs a problem on the compiled kernel (:mod:`pptc.batch.run_kernel`, the whole
run in machine code, the FMUs' bits) where numba is available and the law is the MTN; otherwise
(numba missing or ``PPTC_BATCH_KERNELS=0``, or the RBF approximator) it steps the arrays of numpy
here, one communication point at a time. Both do the same thing. For a group of points that share the plant description, the controller's order n and MTN order m,
the step h, the horizon and the decimation (:class:`pptc.batch.problem.BatchProblem`), the loop at
every communication point t_k = t0 + k h is the Gauss-Seidel exchange of the master
(:mod:`pptc.master.schedule`) with the FMUs' own semantics:

1. the controller evaluates the law at its own clock (t0, then t_{k-1} + h, as the controller FMU
   advances it) for the plant state x(t_k) and y_r(t_k) (the reference FMU's, when it has one);
2. the plant previews the held input after its limits and the hysteresis jump (aleph, direct feedthrough);
3. the metrics take the point (:class:`pptc.batch.metrics.BatchMetrics`);
4. unless k is the last point, each point whose controller sample failed (bound violated, command not
   finite) or whose plant step fails (state not finite, an input gain lost) ends at t_k, as its
   co-simulation ends with the FMU's discarded step: status ``bound_violated`` or ``error``, its
   metrics final; the others step: the plant holds the input and integrates, the weights update.
   Points with a ``linked`` label (a tuning's draws of one design) end together: when one fails,
   the others of its label end at the same point with status ``stopped``.

Ended points are dropped from the arrays once they are a quarter of them. Floating-point warnings
are silenced: a point that blew up computes NaNs until it is dropped, and is never read again.
"""

from __future__ import annotations

import numpy as np

from .law_arrays import BatchController
from ..plant import parse_description
from .plant_arrays import BatchPlant
from . import kernel
from .metrics import BatchMetrics
from .ends import PointEnd, end_message
from .run_kernel import run_whole

__all__ = ["run_problem", "PointEnd"]

COMPACT_BELOW = 0.75
"""Drop the ended points when fewer than this fraction of the arrays' points still run."""


class _Loop:
    """The state of one batch while it runs."""

    def __init__(self, problem) -> None:
        p = self.problem = problem
        size = len(p.ids)
        desc = parse_description(p.description, p.description_name)
        self.plant = BatchPlant(desc, p.plant_settings, size, p.start, p.step, p.gain_signs)
        self.controller = BatchController(p.order, p.m, p.controller_columns, size, p.step, p.rbf)
        self.metrics = BatchMetrics(size, p.step, p.steps, p.decimation, p.min_frequency_hz)
        self.index = np.arange(size)          # array position -> point
        self.alive = np.ones(size, dtype=bool)
        self.linked = None if p.linked is None else np.asarray(p.linked)
        self.ends: dict[int, PointEnd] = {}

    def end(self, k: int, where: np.ndarray, status: str, kind: str | None) -> None:
        """The points at array positions ``where`` end at point k with ``status``."""
        p = self.problem
        t = p.start + k * p.step
        for position, metrics in zip(where.tolist(), self.metrics.finish(k, where, t - p.start,
                                                                        bool(self.plant.limits))):
            message = "" if kind is None else end_message(kind, t, position, self.plant.x)
            self.ends[int(self.index[position])] = PointEnd(status=status, message=message, t_end=t, steps=k,
                                                            metrics=metrics)
        self.alive[where] = False

    def compact(self, keep: np.ndarray) -> None:
        """Keep only the array positions ``keep`` (the points still running)."""
        for part in (self.plant, self.controller, self.metrics):
            part.take(keep)
        self.index, self.alive = self.index[keep], self.alive[keep]


def run_problem(problem) -> dict[int, PointEnd]:
    """Run every point of ``problem`` to its end; returns point position -> :class:`PointEnd`."""
    if kernel.available():                  # the whole run in one compiled kernel: the FMUs' bits
        return run_whole(problem)
    if getattr(problem, "compensated", False):      # never the paper's law in its place
        raise ValueError("the law that knows the actuator (limits_known) runs on the compiled kernels only")
    if getattr(problem, "cross", False):
        raise ValueError("the law with the cross terms (cross_terms) runs on the compiled kernels only")
    with np.errstate(all="ignore"):
        return _run(_Loop(problem))


def _run(loop: _Loop) -> dict[int, PointEnd]:
    p = loop.problem
    t0, h, steps = p.start, p.step, p.steps
    yr_series = p.yr_series
    plant, controller, metrics = loop.plant, loop.controller, loop.metrics
    for k in range(steps + 1):
        t = t0 + k * h
        clock = t0 if k == 0 else (t0 + (k - 1) * h) + h
        v, out, violated, invalid = controller.output(clock, plant.x, None if yr_series is None else yr_series[k])
        applied = plant.applied_for(v)
        aleph = plant.aleph_for(applied)
        metrics.update(k, out.ratio, v, aleph, out.e1, applied, plant.limits)
        if k == steps:
            break
        plant.hold(applied, aleph)
        plant_failed = plant.step(t, h)
        failed = (violated | invalid | plant_failed) & loop.alive
        if failed.any():
            _end_failed(loop, k, failed, violated, invalid)
            if not loop.alive.any():
                return loop.ends
            if loop.alive.sum() < COMPACT_BELOW * loop.alive.size:
                keep = np.flatnonzero(loop.alive)
                g = controller.kept_regressors(out.g, keep)
                loop.compact(keep)
                plant, controller, metrics = loop.plant, loop.controller, loop.metrics
                controller.advance(g)
                continue
        controller.advance(out.g)
    live = np.flatnonzero(loop.alive)
    if live.size:
        loop.end(steps, live, "ok", None)
    return loop.ends


def _end_failed(loop: _Loop, k: int, failed, violated, invalid) -> None:
    """End the points ``failed`` at point k: a bound violation first (the controller's status says 1
    whichever FMU discarded its step first), then a command that is not finite, then the plant; then
    the points linked to them (``stopped``)."""
    for status, kind, mask in (("bound_violated", "violated", failed & violated),
                               ("error", "invalid", failed & ~violated & invalid),
                               ("error", "plant", failed & ~violated & ~invalid)):
        where = np.flatnonzero(mask)
        if where.size:
            loop.end(k, where, status, kind)
    if loop.linked is not None:
        labels = loop.linked[loop.index]
        others = np.flatnonzero(loop.alive & np.isin(labels, labels[failed]))
        if others.size:
            loop.end(k, others, "stopped", "linked")
