"""The run metrics of :class:`pptc.results.metrics.LoopMetrics`, for a batch of points at once.

The same definitions (``pptc.results.metrics``), updated at every communication point with one
array operation per metric:

- ``max_bound_ratio``, ``max_abs_v``, ``max_abs_aleph``: running maxima (a NaN never replaces a
  maximum, as ``if r > max`` does not);
- ``v_total_variation_per_s``: the sum of |v_k - v_{k-1}| in the order of the points, over the duration;
- ``rms_e1_last_10s``: over the last ``window`` points a run computed, summed in
  :class:`LoopMetrics`' order to the bit: when a run has at most ``window`` points, the running sum
  of e1^2 in time order; when it has more, a ring of the last ``window`` values of e1^2 (point k at
  row k mod window), summed row by row in the ring's order, as ``sum(ring)`` does;
- ``v_dominant_frequency_hz``: :func:`pptc.results.metrics.dominant_frequency` of v at the points a
  run records (k a multiple of the decimation, and the last point).

A point's metrics are final when it ends (:meth:`BatchMetrics.finish`), before its state is dropped.
"""

from __future__ import annotations

import math

import numpy as np

from ..results.metrics import dominant_frequency

__all__ = ["BatchMetrics", "window_points", "rows_per_point", "dominant_frequencies"]


def window_points(step: float, steps: int, window_s: float = 10.0) -> int:
    """Points in the RMS window, as :class:`pptc.results.metrics.LoopMetrics` counts them."""
    return min(max(1, int(round(window_s / step))), steps + 1)


def rows_per_point(steps: int, decimation: int, window: int) -> int:
    """Floats per point that :class:`BatchMetrics` keeps (the recorded v and the RMS ring): what bounds a chunk."""
    recorded = steps // decimation + 2
    return recorded + (window if steps + 1 > window else 0)


def dominant_frequencies(recorded: np.ndarray, dt: float, min_frequency_hz: float = 0.5) -> list:
    """:func:`pptc.results.metrics.dominant_frequency` of every row of ``recorded`` (rows of one length),
    with the same operations along the rows (a row's mean, window, transform and first maximum are
    its own), so the same values; ``tests/test_block_kernel.py`` compares them."""
    m, size = recorded.shape
    half = recorded[:, size // 2:]
    if half.shape[1] < 16 or m == 0:
        return [None] * m
    finite = np.all(np.isfinite(half), axis=1)
    spectrum = np.abs(np.fft.rfft((half - half.mean(axis=1)[:, None]) * np.hanning(half.shape[1]), axis=1))
    freqs = np.fft.rfftfreq(half.shape[1], dt)
    mask = freqs > min_frequency_hz
    if not mask.any():
        return [None] * m
    above = spectrum[:, mask]
    found = freqs[mask][np.argmax(above, axis=1)].tolist()
    return [f if ok else None for f, ok in zip(found, (finite & np.any(above > 0, axis=1)).tolist())]


class BatchMetrics:
    """Streaming metrics of ``size`` points of one loop (module docstring)."""

    def __init__(self, size: int, step: float, steps: int, decimation: int, min_frequency_hz: float = 0.5) -> None:
        self.step, self.steps, self.dec, self.min_frequency_hz = step, steps, decimation, min_frequency_hz
        self.window = window_points(step, steps)
        self.use_ring = steps + 1 > self.window         # a run that goes to the end has more points than the window
        self.max_ratio = np.zeros(size)
        self.max_v = np.zeros(size)
        self.max_aleph = np.zeros(size)
        self.tv = np.zeros(size)
        self.max_applied = np.zeros(size)
        self.limited = np.zeros(size)
        self.applied_prev = None
        self.v_prev = None
        self.e2_sum = np.zeros(size)
        self.saved = np.zeros((self.window if self.use_ring else 0, size))
        self.recorded = np.zeros((steps // decimation + 2, size))
        self.rows = 0

    def update(self, k: int, ratio, v, aleph, e1, applied=None, limits=None) -> None:
        """Include the values of point k (one array per signal; ``applied``: v after the actuator limits,
        ``limits`` the actuator's: the points at a limit as :class:`pptc.results.metrics.LoopMetrics` counts them)."""
        self.max_ratio = np.fmax(self.max_ratio, ratio)
        self.max_v = np.fmax(self.max_v, np.abs(v))
        self.max_aleph = np.fmax(self.max_aleph, np.abs(aleph))
        if applied is not None:
            self.max_applied = np.fmax(self.max_applied, np.abs(applied))
            self.limited = self.limited + self._at_limit(applied, v, limits or {})
            self.applied_prev = applied
        if self.v_prev is not None:
            self.tv = self.tv + np.abs(v - self.v_prev)
        self.v_prev = v
        e2 = e1 * e1
        if self.use_ring:
            self.saved[k % self.window] = e2
        else:
            self.e2_sum = self.e2_sum + e2
        if k % self.dec == 0 or k == self.steps:
            self.recorded[self.rows] = v
            self.rows += 1

    def _at_limit(self, applied, v, limits: dict):
        hit = applied != v
        if "v_min" in limits:
            hit = hit | (applied <= limits["v_min"])
        if "v_max" in limits:
            hit = hit | (applied >= limits["v_max"])
        if "v_rate_max" in limits and self.applied_prev is not None:
            hit = hit | (np.abs(applied - self.applied_prev) >= limits["v_rate_max"] * self.step * (1.0 - 1e-9))
        return hit

    def finish(self, k: int, which, duration: float, limited: bool = False) -> list[dict]:
        """The metrics of the points ``which`` (indices) that end at point k, after its update
        (``limited``: the plant has actuator limits, so the actuator's metrics are measured)."""
        count = k + 1
        n = min(count, self.window)
        if self.use_ring:       # row by row from row 0, as sum() does: a cumulative sum adds in order (a plain
            which = np.asarray(which)                               # sum of one column would add pairwise),
            sums = np.concatenate([np.cumsum(self.saved[:n, which[i:i + 256]], axis=0)[-1]  # 256 points at a time
                                   for i in range(0, which.size, 256)]) if which.size else np.zeros(0)
        else:
            sums = self.e2_sum[which]
        out = []
        for j, p in enumerate(np.asarray(which).tolist()):
            freq = dominant_frequency(self.recorded[:self.rows, p], self.step * self.dec, self.min_frequency_hz)
            out.append({"max_bound_ratio": float(self.max_ratio[p]), "rms_e1_last_10s": math.sqrt(sums[j] / n),
                        "max_abs_v": float(self.max_v[p]), "max_abs_aleph": float(self.max_aleph[p]),
                        "v_total_variation_per_s": float(self.tv[p]) / duration if duration > 0 else None,
                        "v_dominant_frequency_hz": freq,
                        "max_abs_v_applied": float(self.max_applied[p]) if limited else None,
                        "saturated_fraction": float(self.limited[p]) / count if limited else None})
        return out

    def take(self, keep: np.ndarray) -> None:
        """Keep only the points ``keep`` (an index array), in that order."""
        for name in ("max_ratio", "max_v", "max_aleph", "tv", "e2_sum", "max_applied", "limited"):
            setattr(self, name, getattr(self, name)[keep])
        self.v_prev = None if self.v_prev is None else self.v_prev[keep]
        self.applied_prev = None if self.applied_prev is None else self.applied_prev[keep]
        self.saved = self.saved[:, keep]
        self.recorded = self.recorded[:, keep]
