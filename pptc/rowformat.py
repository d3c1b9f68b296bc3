"""Rows of ``results.csv`` formatted in chunks, byte for byte as :class:`csv.writer` writes them.

``csv.writer(f, lineterminator="\\n").writerow(row)`` writes a float with ``repr`` (the shortest
form that reads back exactly), an int with ``str`` (the same as its ``repr``), and quotes nothing
in a row of numbers. ``repr`` of a list of such tuples is the same text with ``"("``, ``", "``
and ``")"`` around the values, so a chunk of rows is formatted by one ``repr`` and two
``str.replace`` calls, all in C: the per-row and per-field work of the csv module (about a
quarter of the formatting time, measured with ``bench/step_budget.py``) goes, the digits are
``repr``'s own. :class:`pptc.results.ResultsWriter` uses it when every column is a number; rows
holding strings go through the csv module.

>>> format_rows([(0.1, 1e-05, 3, float("nan"), -0.0), (1e16, 2.5, 0, float("inf"), 7.0)])
'0.1,1e-05,3,nan,-0.0\\n1e+16,2.5,0,inf,7.0\\n'
"""

from __future__ import annotations

__all__ = ["format_rows"]


def format_rows(rows: list) -> str:
    """``rows`` (tuples of two or more floats or ints) as csv lines, each ending in ``"\\n"``."""
    if not rows:
        return ""
    return repr(rows)[2:-2].replace("), (", "\n").replace(", ", ",") + "\n"
