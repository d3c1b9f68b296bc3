"""Run metrics, updated at every communication point in constant memory.

Per analysis loop (see :mod:`pptc.config.scenario`; the names are :data:`pptc.results.summary.STREAMED_METRICS`):

- ``max_bound_ratio`` - max of |e1| over the band edge, including a violating sample;
- ``max_abs_v``, ``max_abs_aleph``;
- ``rms_e1_last_10s`` - RMS of e1 over the last 10 s computed (a ring buffer of e1^2
  at every step; over all steps when the run is shorter than 10 s);
- ``v_total_variation_per_s`` - sum of |v_k - v_{k-1}| over the run, per second;
- ``max_abs_v_applied``, ``saturated_fraction`` - with the loop's ``v_applied`` (the plant's v after
  its actuator limits): the largest |v| the actuator applied, and the share of points at a limit:
  the actuator applied something else than the command v, or sat at v_min or v_max, or moved by
  at least v_rate_max h (1 - 1e-9) since the point before (a controller that knows the limits
  sends a command already limited: it is at a limit all the same); None without limits;
- ``v_dominant_frequency_hz`` - peak of the Hann-windowed spectrum of the recorded v over the
  second half of the run, above ``min_frequency_hz`` (0.5 Hz by default: the references are
  at 0.16 Hz; the hysteresis-driven oscillation is near 2 Hz in Example 1, 4 Hz in Example 2).
"""

from __future__ import annotations

import math

import numpy as np

from .summary import STREAMED_METRICS

__all__ = ["LoopMetrics", "dominant_frequency"]


class LoopMetrics:
    """Streaming statistics of one loop; slots index the master's value vector (or None)."""

    def __init__(self, label: str, slots: dict, step: float, window_s: float = 10.0, n_steps: int | None = None,
                 limits: dict | None = None) -> None:
        self.label = label
        self.e1 = slots.get("e1")
        self.ratio = slots.get("bound_ratio")
        self.v = slots.get("v")
        self.aleph = slots.get("aleph")
        self.applied = slots.get("v_applied")
        self.max_applied = 0.0
        self.limited = 0
        limits = limits or {}
        self.v_min, self.v_max = limits.get("v_min"), limits.get("v_max")
        rate = limits.get("v_rate_max")
        self.rate_step = rate * step * (1.0 - 1e-9) if rate is not None else None
        self.applied_prev = None
        self.max_ratio = 0.0
        self.max_v = 0.0
        self.max_aleph = 0.0
        self.tv = 0.0
        self.v_prev = None
        # the last 10 s, but never more slots than the run has points (stop = 1e-8, step = 1e-9 ...)
        self.window = max(1, int(round(window_s / step)))
        if n_steps is not None:
            self.window = min(self.window, n_steps + 1)
        self.ring = [0.0] * self.window
        self.count = 0

    def include_failure_sample(self, vals) -> None:
        """Count the band ratio of the sample that made the run fail (read after the failed call)
        in ``max_bound_ratio``; the other metrics are of the recorded points only."""
        if self.ratio is not None and vals[self.ratio] > self.max_ratio:
            self.max_ratio = vals[self.ratio]

    def update(self, vals) -> None:
        if self.ratio is not None:
            r = vals[self.ratio]
            if r > self.max_ratio:
                self.max_ratio = r
        if self.v is not None:
            v = vals[self.v]
            a = v if v >= 0 else -v
            if a > self.max_v:
                self.max_v = a
            if self.v_prev is not None:
                d = v - self.v_prev
                self.tv += d if d >= 0 else -d
            self.v_prev = v
        if self.applied is not None:
            self._actuator(vals)
        if self.aleph is not None:
            a = vals[self.aleph]
            a = a if a >= 0 else -a
            if a > self.max_aleph:
                self.max_aleph = a
        if self.e1 is not None:
            e = vals[self.e1]
            self.ring[self.count % self.window] = e * e
        self.count += 1

    def _actuator(self, vals) -> None:
        a = vals[self.applied]
        if (self.v is not None and a != vals[self.v]) or (self.v_min is not None and a <= self.v_min) \
                or (self.v_max is not None and a >= self.v_max) \
                or (self.rate_step is not None and self.applied_prev is not None
                    and abs(a - self.applied_prev) >= self.rate_step):
            self.limited += 1
        self.applied_prev = a
        a = a if a >= 0 else -a
        if a > self.max_applied:
            self.max_applied = a

    def summary(self, duration: float, v_series=None, step_recorded=None, min_frequency_hz=0.5) -> dict:
        n = min(self.count, self.window)
        rms = math.sqrt(sum(self.ring[:n] if self.count < self.window else self.ring) / n) if n else None
        freq = None
        if v_series is not None and step_recorded:
            freq = dominant_frequency(v_series, step_recorded, min_frequency_hz)
        values = (self.max_ratio if self.ratio is not None else None,
                  rms if self.e1 is not None else None,
                  self.max_v if self.v is not None else None,
                  self.max_aleph if self.aleph is not None else None,
                  self.tv / duration if self.v is not None and duration > 0 else None,
                  freq,
                  self.max_applied if self.applied is not None else None,
                  self.limited / self.count if self.applied is not None and self.v is not None and self.count
                  else None)
        return dict(zip(STREAMED_METRICS, values))


def dominant_frequency(v, dt: float, min_frequency_hz: float = 0.5):
    """Peak frequency (Hz) of ``v`` over its second half, above ``min_frequency_hz``; None if too short.

    >>> t = np.arange(0, 20, 1e-3)
    >>> round(dominant_frequency(np.sin(2 * np.pi * 4.2 * t) + 3 * np.sin(t), 1e-3), 2)
    4.2
    """
    v = np.asarray(v, dtype=float)
    half = v[v.size // 2:]
    if half.size < 16 or not np.all(np.isfinite(half)):
        return None
    half = half - half.mean()
    spectrum = np.abs(np.fft.rfft(half * np.hanning(half.size)))
    freqs = np.fft.rfftfreq(half.size, dt)
    mask = freqs > min_frequency_hz
    if not mask.any() or not np.any(spectrum[mask] > 0):
        return None
    return float(freqs[mask][np.argmax(spectrum[mask])])
