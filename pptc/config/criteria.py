"""A study's ``[criteria]``: upper bounds on a run's metrics, and whether a run's summary meets them.

::

    [criteria]                  # each an upper bound on the metric of every analysis loop
    max_abs_v = 10.0
    max_abs_aleph = 40.0
    v_total_variation_per_s = 500.0

A point meets the criteria (``criteria_held``) when its run ended ``ok`` and, in every analysis
loop, every bounded metric is at most its bound (:func:`unmet_criteria`). A run that did not end
``ok`` (bound violated, error, timed out ...) does not meet them: its metrics cover only part of
the horizon, so a bound they meet says nothing about the rest; the bounds they already exceed are
named too.
"""

from __future__ import annotations

import math

from ..errors import ScenarioError
from . import tomlfile

__all__ = ["CRITERIA", "parse_criteria", "unmet_criteria"]

CRITERIA = ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "v_total_variation_per_s",
            "v_dominant_frequency_hz", "max_abs_v_applied", "saturated_fraction")
"""The metrics a criterion may bound: the per-loop metrics of summary.json (``violation_time`` aside)."""


def parse_criteria(source, value) -> dict:
    """The ``[criteria]`` table: ``{metric: bound}``, each bound a positive finite number.

    Parameters
    ----------
    source : str
        The study file, for error messages.
    value : dict
        The table as read from TOML.

    Returns
    -------
    dict
        Metric name -> upper bound (float), in :data:`CRITERIA`'s order.

    Raises
    ------
    ScenarioError
        An unknown metric (with the closest valid one) or a bound that is not a positive finite number.
    """
    out = tomlfile.numbers(source, "criteria", value, dict.fromkeys(CRITERIA))
    for metric, bound in out.items():
        if not bound > 0:
            raise ScenarioError(f"must be a positive number (an upper bound), got {value[metric]!r}", source,
                                f"criteria.{metric}")
    return out


def _loops(summary: dict) -> dict:
    """The per-loop metrics of a summary; a summary without loops (a run refused before it ran) has
    its top-level values as its one loop."""
    loops = summary.get("loops")
    if isinstance(loops, dict) and loops:
        return loops
    return {"": {k: summary.get(k) for k in CRITERIA}}


def _exceeds(metric: str, value, bound: float, complete: bool, measured_v: bool) -> bool:
    """Whether a loop's ``value`` of ``metric`` fails ``value <= bound``. In a ``complete`` run a
    metric not measured fails too, except a dominant frequency of a finite v that has none (nothing
    oscillates); in a run that ended early only a value above the bound is named."""
    if isinstance(value, (int, float)) and math.isfinite(value):
        return value > bound
    return complete and not (metric == "v_dominant_frequency_hz" and measured_v)


def unmet_criteria(criteria: dict, summary: dict) -> list[str]:
    """What keeps a run's summary from meeting ``criteria``; empty when it meets them all.

    Parameters
    ----------
    criteria : dict
        Metric -> upper bound (:func:`parse_criteria`).
    summary : dict
        The run's summary.json.

    Returns
    -------
    list of str
        ``"run <status>"`` first when the run did not end ``ok``, then each bounded metric that
        exceeds its bound in some loop (or, in a run that ended ``ok``, was not measured), as its name, followed by `` (<loop>)``
        when the run has several loops.
    """
    status = summary.get("status")
    unmet = [] if status == "ok" else [f"run {status}"]
    loops = _loops(summary)
    for metric, bound in criteria.items():
        for label, values in loops.items():
            measured_v = isinstance(values.get("max_abs_v"), (int, float))
            if _exceeds(metric, values.get(metric), bound, status == "ok", measured_v):
                unmet.append(metric if len(loops) == 1 else f"{metric} ({label})")
    return unmet
