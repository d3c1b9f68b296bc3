"""The batch engine against the FMU engine: one study point's two table rows compared.

The FMU co-simulation is the reference; :func:`compare_rows` says whether the batch engine's row of
the same point ended the same way (status, ``t_end``, ``steps``) and how far apart its metrics
(:data:`COMPARED`) are. A point that left the funnel (its FMU run did not end ``ok``) or blew up
(:data:`DIVERGED_ABOVE`) ends in a burst: the last samples before the violation grow by orders of
magnitude within milliseconds (measured: |v| from 9 to 79 in the last 28 ms of a point of
study-mtn-order-sigma whose engines agree to 2e-12 until then), which amplifies the last-bit
differences of numpy's ``exp``/``tan`` against libm's. Its metrics may then differ by more than
rounding: it is flagged ``diverged`` and reported per point rather than hidden; its status, ``t_end``
and ``steps`` must still be equal. Used by
``bench/batch_vs_fmu.py`` and ``tests/test_batch_engine.py``. Pure: no I/O.
"""

from __future__ import annotations

import math

__all__ = ["COMPARED", "DIVERGED_ABOVE", "relative_difference", "compare_rows"]

COMPARED = ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "v_total_variation_per_s",
            "v_dominant_frequency_hz", "violation_time", "max_abs_v_applied", "saturated_fraction")
"""The metrics of a table row compared between the engines."""

DIVERGED_ABOVE = 1.5
"""A point whose FMU row has ``max_bound_ratio`` above this blew up (``diverged``)."""


def _number(value):
    """``value`` as a float when it is a number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def relative_difference(a: float, b: float) -> float:
    """``|a - b| / max(|a|, |b|)``: 0 for equal values (both zero, or the same infinity), between 1
    and 2 for opposite signs, ``inf`` when either is NaN or not finite (and they differ).

    Parameters
    ----------
    a, b : float
        The two values.

    Returns
    -------
    float
        The relative difference.
    """
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def compare_rows(fmu_row: dict, batch_row: dict) -> dict:
    """Compare the table rows of one point from the FMU engine and the batch engine.

    Parameters
    ----------
    fmu_row : dict
        The point's row from the FMU engine (the reference).
    batch_row : dict
        The same point's row from the batch engine.

    Returns
    -------
    dict
        ``status_equal``, ``t_end_equal``, ``steps_equal`` (bool: exactly equal);
        ``largest_relative`` (float): the largest :func:`relative_difference` over the
        :data:`COMPARED` metrics both rows give as numbers (0.0 when there are none; None in both
        counts as equal);
        ``largest_metric`` (str or None): which metric that is (None when all are equal);
        ``mismatches`` (list of str): one line per difference that is not a matter of degree, a
        status, ``t_end`` or ``steps`` that differs, or a metric that one row gives and the other not;
        ``diverged`` (bool): the point left the funnel or failed (the FMU row's status is not ``ok``)
        or blew up (its ``max_bound_ratio`` above :data:`DIVERGED_ABOVE`).
    """
    out = {key + "_equal": fmu_row.get(key) == batch_row.get(key) for key in ("status", "t_end", "steps")}
    mismatches = [f"{key}: fmu {fmu_row.get(key)!r}, batch {batch_row.get(key)!r}"
                  for key in ("status", "t_end", "steps") if not out[key + "_equal"]]
    largest, which = 0.0, None
    for key in COMPARED:
        a, b = _number(fmu_row.get(key)), _number(batch_row.get(key))
        if a is None and b is None:
            if fmu_row.get(key) != batch_row.get(key):
                mismatches.append(f"{key}: fmu {fmu_row.get(key)!r}, batch {batch_row.get(key)!r}")
            continue
        if a is None or b is None:
            mismatches.append(f"{key}: fmu {fmu_row.get(key)!r}, batch {batch_row.get(key)!r}")
            continue
        diff = relative_difference(a, b)
        if diff > largest:
            largest, which = diff, key
    ratio = _number(fmu_row.get("max_bound_ratio"))
    out.update(largest_relative=largest, largest_metric=which, mismatches=mismatches,
               diverged=fmu_row.get("status") != "ok" or (ratio is not None and ratio > DIVERGED_ABOVE))
    return out
