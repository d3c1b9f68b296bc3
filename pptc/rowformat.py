"""Rows of ``results.csv`` formatted in chunks, byte for byte as :class:`csv.writer` writes them.

``csv.writer(f, lineterminator="\\n").writerow(row)`` writes a float with ``repr`` (the shortest
form that reads back exactly), an int with ``str`` (the same as its ``repr``), and quotes nothing
in a row of numbers. ``repr`` of a list of such tuples is the same text with ``"("``, ``", "``
and ``")"`` around the values, so a chunk of rows is formatted by one ``repr`` and two
``str.replace`` calls, all in C: the per-row and per-field work of the csv module (about a
quarter of the formatting time, measured with ``bench/step_budget.py``) goes, the digits are
``repr``'s own. Rows holding strings go through the csv module (:func:`row_writer`).

>>> import io
>>> f = io.StringIO()
>>> w = ChunkedRows(f)
>>> w.writerow((0.1, 1e-05, 3, float("nan"), -0.0)); w.writerow((1e16, 2.5, 0, float("inf"), 7.0))
>>> w.flush(); f.getvalue()
'0.1,1e-05,3,nan,-0.0\\n1e+16,2.5,0,inf,7.0\\n'
"""

from __future__ import annotations

import csv

__all__ = ["ChunkedRows", "format_rows", "row_writer"]


def format_rows(rows: list) -> str:
    """``rows`` (tuples of two or more floats or ints) as csv lines, each ending in ``"\\n"``."""
    if not rows:
        return ""
    return repr(rows)[2:-2].replace("), (", "\n").replace(", ", ",") + "\n"


class ChunkedRows:
    """A row writer for numeric rows of two or more values: ``writerow`` keeps the row,
    ``flush`` formats the rows kept (:func:`format_rows`) and writes them to the file, then
    flushes it. Call ``flush`` before closing the file: rows not flushed are not written."""

    def __init__(self, file, chunk: int = 1000) -> None:
        self.file, self.chunk, self.rows = file, chunk, []

    def writerow(self, row) -> None:
        rows = self.rows
        rows.append(row)
        if len(rows) >= self.chunk:
            self.file.write(format_rows(rows))
            rows.clear()

    def flush(self) -> None:
        if self.rows:
            self.file.write(format_rows(self.rows))
            self.rows.clear()
        self.file.flush()


class _CsvRows:
    """The csv module's writer with the same ``writerow``/``flush`` as :class:`ChunkedRows`."""

    def __init__(self, file) -> None:
        self.file = file
        self.writerow = csv.writer(file, lineterminator="\n").writerow

    def flush(self) -> None:
        self.file.flush()


def row_writer(file, numeric: bool, width: int):
    """The fastest writer that gives the csv module's bytes: chunked for rows of ``width`` >= 2
    numbers (``numeric``: no String column), else the csv module."""
    return ChunkedRows(file) if numeric and width >= 2 else _CsvRows(file)
