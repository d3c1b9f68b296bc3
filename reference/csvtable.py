"""Reading a reference table (time, value) from a CSV file, with one-line errors naming the row."""

from __future__ import annotations

import csv
import math

from .signals import Table

__all__ = ["TableError", "read_table_csv"]


class TableError(ValueError):
    """A mistake in a reference-table CSV; the message is one line naming the file and the row."""


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return None


SEPARATORS = {";": "';' (semicolon)", "\t": "a tab", "|": "'|'"}
"""Separators a table file may use instead of the comma, named in the error for a row that is not two cells."""


def _separator_hint(cells) -> str:
    """``: the file seems to use ';' ...`` when the cells of a row hold another separator, else ''."""
    for sep, name in SEPARATORS.items():
        if any(sep in c for c in cells):
            return (f": the file seems to use {name} as its separator; the separator expected is ',' (comma), "
                    f"with '.' as the decimal point")
    return ""


def read_table_csv(path) -> Table:
    """Read ``time,value`` rows from ``path`` into a :class:`~pptc.reference.signals.Table`.

    Parameters
    ----------
    path : str or path-like
        A CSV file: two columns, time in s and value. The first row may be a header (taken
        as one when none of its cells is a number); blank lines are skipped. Rows are
        numbered as lines of the file, from 1.

    Returns
    -------
    Table

    Raises
    ------
    TableError
        The file is missing or unreadable, a row has other than two cells, a cell is not a
        number (row and column named), a value is not finite, there are fewer than 2 rows,
        or the times are not strictly increasing.
    """
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise TableError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TableError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    times: list[float] = []
    values: list[float] = []
    where: list[int] = []
    first = True
    for line, row in enumerate(rows, start=1):
        cells = [c.strip() for c in row]
        if not any(cells):
            continue
        if first and all(_number(c) is None for c in cells):
            first = False          # a header row
            continue
        first = False
        if len(cells) != 2:
            raise TableError(f"{path}: row {line}: expected 2 cells (time,value), got {len(cells)}"
                             f"{_separator_hint(cells)}")
        parsed = []
        for column, (label, cell) in enumerate(zip(("time", "value"), cells), start=1):
            number = _number(cell)
            if number is None:
                raise TableError(f"{path}: row {line}, column {column} ({label}): {cell!r} is not a number")
            if not math.isfinite(number):
                raise TableError(f"{path}: row {line}, column {column} ({label}): {cell!r} is not finite")
            parsed.append(number)
        if times and not parsed[0] > times[-1]:
            raise TableError(f"{path}: row {line}: time {parsed[0]!r} is not greater than the previous time "
                             f"{times[-1]!r} (row {where[-1]}); times must be strictly increasing")
        times.append(parsed[0])
        values.append(parsed[1])
        where.append(line)
    if len(times) < 2:
        raise TableError(f"{path}: needs at least 2 rows of time,value, got {len(times)}")
    return Table(times, values)
