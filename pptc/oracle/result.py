"""Result of a reference simulation and its summary statistics (docs/equations.md, section 7)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SimulationResult", "summarize"]


@dataclass
class SimulationResult:
    """Time series of a closed-loop run; arrays share the first axis with ``time``.

    ``status`` is ``"ok"`` or ``"bound_violated"``; on a violation
    ``violation_time`` and ``violation_ratio`` describe the violating sample,
    which is not part of the series (the loop stops before using it).
    """

    time: np.ndarray
    x: np.ndarray
    v: np.ndarray
    aleph: np.ndarray
    e1: np.ndarray
    omega: np.ndarray
    ratio: np.ndarray
    theta_norms: np.ndarray
    status: str = "ok"
    message: str = ""
    violation_time: float | None = None
    violation_ratio: float | None = None
    extra: dict = field(default_factory=dict)


def summarize(res: SimulationResult, rms_window: tuple[float, float] = (40.0, 50.0)) -> dict:
    """The statistics of docs/equations.md, section 7.

    Returns
    -------
    dict
        ``max_bound_ratio`` (max |e1| over the band edge, including a violating
        sample), ``rms_e1`` over ``rms_window``, ``max_abs_v``, ``max_abs_aleph``,
        ``status``, ``violation_time``, ``t_end``.
    """
    t = res.time
    sel = (t >= rms_window[0] - 1e-12) & (t <= rms_window[1] + 1e-12)
    max_ratio = float(np.max(res.ratio)) if len(t) else 0.0
    if res.violation_ratio is not None:
        max_ratio = max(max_ratio, float(res.violation_ratio))
    return {
        "status": res.status,
        "violation_time": res.violation_time,
        "t_end": float(t[-1]) if len(t) else None,
        "max_bound_ratio": max_ratio,
        "rms_e1": float(np.sqrt(np.mean(res.e1[sel] ** 2))) if sel.any() else float("nan"),
        "max_abs_v": float(np.max(np.abs(res.v))),
        "max_abs_aleph": float(np.max(np.abs(res.aleph))),
    }
