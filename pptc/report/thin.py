"""Thinning a long run for a plot without losing its peaks: each interval's min and max.

A 50 s run at 1 ms has 50,001 rows; a plot a few hundred pixels wide shows no more than a few
thousand. :func:`peak_indices` keeps, per interval of about equal length, the rows where each
series is lowest and highest (and the first and last row), so that a chattering v keeps its
amplitude and a spike of one sample is still drawn; taking every k-th row would drop them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["peak_indices", "INTERVALS"]

INTERVALS = 1500
"""Intervals per plot: up to two rows per series each (about 3,000 points a series)."""


def _extremes(y: np.ndarray, size: int) -> np.ndarray:
    """Per interval of ``size`` rows (the last may be shorter), the indices of its min and its max
    (NaN ignored; an interval of NaN only gives its first row)."""
    n = len(y)
    whole = n // size * size
    parts = []
    if whole:
        block = y[:whole].reshape(-1, size)
        low = np.where(np.isnan(block), np.inf, block).argmin(axis=1)
        high = np.where(np.isnan(block), -np.inf, block).argmax(axis=1)
        start = np.arange(0, whole, size)
        parts += [start + low, start + high]
    if whole < n:
        tail = y[whole:]
        finite = ~np.isnan(tail)
        if finite.any():
            parts.append(whole + np.array([np.nanargmin(tail), np.nanargmax(tail)]))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


def peak_indices(series, n: int, intervals: int = INTERVALS) -> np.ndarray:
    """The rows to plot: each interval's min and max of every series, the first and the last row.

    Parameters
    ----------
    series : iterable of numpy.ndarray
        Float arrays of length ``n`` (one plot's lines, sharing its x).
    n : int
        The number of rows.
    intervals : int
        How many intervals the rows are cut into.

    Returns
    -------
    numpy.ndarray
        Increasing row indices, without repeats; all rows when ``n <= 2 * intervals``.
    """
    if n <= 2 * intervals:
        return np.arange(n)
    size = -(-n // intervals)
    keep = [np.array([0, n - 1])]
    for y in series:
        keep.append(_extremes(np.asarray(y, dtype=float), size))
    return np.unique(np.concatenate(keep))
