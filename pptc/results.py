"""The results writer of ``pptc run``: ``results.csv`` streamed as the run goes, never torn.

- Rows are formatted by :func:`row_formatter` (csv module semantics: a field is quoted when it
  holds a comma, a quote or a line break; floats are written with ``repr``, the shortest form
  that reads back exactly), or, when every column is a number, a chunk at a time by
  :func:`pptc.rowformat.format_rows`, which gives the same bytes.
- Complete lines are collected in memory and written with one ``os.write`` per flush, at least
  every :data:`FLUSH_ROWS` rows and every :data:`FLUSH_SECONDS` of wall time: a process that
  dies loses at most that much, and the file always ends with a complete row.
- A failed write (a full disk, an I/O error) truncates the file back to its last complete row
  and raises :class:`ResultsWriteError` with one line.
- The file is opened without following a symbolic link.
- :func:`read_columns` reads columns back (for the figures and the spectrum of v), so that a
  run keeps no rows in memory.
"""

from __future__ import annotations

import csv
import errno
import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from .rowformat import format_rows

__all__ = ["ResultsWriter", "ResultsWriteError", "row_formatter", "read_columns", "FLUSH_ROWS", "FLUSH_SECONDS",
           "READBACK_ROWS"]

FLUSH_ROWS = 500
FLUSH_SECONDS = 0.2
READBACK_ROWS = 2_000_000
"""At most this many rows are read back for figures and the spectrum (longer files: every k-th)."""


class ResultsWriteError(OSError):
    """results.csv could not be written (one line: the file and the reason)."""


def row_formatter(append):
    """``format(row)``: append one complete CSV line (with its ``\\n``) for ``row`` to a list via
    ``append``. The only place a row becomes text (replaceable by a faster formatter with the
    same output)."""
    sink = type("_Sink", (), {"write": staticmethod(append)})()
    return csv.writer(sink, lineterminator="\n").writerow


class ResultsWriter:
    """``results.csv`` in ``out_dir`` with the header ``time, *names``."""

    def __init__(self, out_dir: Path, names: list[str], numeric: bool = False) -> None:
        self.path = Path(out_dir) / "results.csv"
        self.rows = 0
        self._pending: list[str] = []
        self._format = row_formatter(self._pending.append)
        # rows of numbers only are kept as tuples and formatted a chunk at a time at flush
        # (pptc.rowformat.format_rows: the csv module's bytes, without its per-field work)
        self._numbers: list | None = [] if numeric and len(names) >= 1 else None
        self._lock = threading.RLock()
        self._good = 0                    # bytes of complete rows on disk
        self._last = time.monotonic()
        self.error: ResultsWriteError | None = None
        try:
            if os.path.islink(self.path):
                raise ResultsWriteError(f"{self.path}: is a symbolic link; not writing through it")
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0),
                               0o644)
        except ResultsWriteError:
            raise
        except OSError as exc:
            raise ResultsWriteError(f"{self.path}: cannot create: {exc.strerror or exc}") from None
        self._format(["time"] + list(names))
        self.flush()

    def add(self, row) -> None:
        """Append one row; flushed by count and by wall time."""
        numbers = self._numbers
        if numbers is not None:
            numbers.append(row if type(row) is tuple else tuple(row))
            waiting = len(numbers)
        else:
            self._format(row)
            waiting = len(self._pending)
        self.rows += 1
        if waiting >= FLUSH_ROWS or time.monotonic() - self._last >= FLUSH_SECONDS:
            self.flush()

    def poll(self) -> None:
        """Flush if rows have waited :data:`FLUSH_SECONDS` (called between rows)."""
        if (self._pending or self._numbers) and time.monotonic() - self._last >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows (raises :class:`ResultsWriteError`, keeping the file whole)."""
        with self._lock:
            self._last = time.monotonic()
            if self._numbers:
                self._pending.append(format_rows(self._numbers))
                self._numbers.clear()
            if not self._pending or self._fd is None:
                return
            data = "".join(self._pending).encode("utf-8")
            self._pending.clear()
            view, done = memoryview(data), 0
            try:
                while done < len(data):
                    n = os.write(self._fd, view[done:])
                    if n <= 0:
                        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                    done += n
            except OSError as exc:
                try:
                    os.ftruncate(self._fd, self._good)
                    os.lseek(self._fd, self._good, os.SEEK_SET)
                except OSError:
                    pass
                self.error = ResultsWriteError(f"cannot write {self.path}: {exc.strerror or exc} (the file "
                                               f"keeps its complete rows)")
                self.close()
                raise self.error from None
            self._good += len(data)

    def close(self) -> None:
        with self._lock:
            if self._fd is not None:
                fd, self._fd = self._fd, None
                try:
                    os.close(fd)
                except OSError:
                    pass


def read_columns(path: Path, names, rows: int | None = None, limit: int = READBACK_ROWS) -> tuple[dict, int]:
    """Columns ``names`` (and ``time``) of a results.csv as float arrays, and the stride used.

    Rows beyond ``limit`` are thinned to every k-th (k = the stride); columns that are not
    numbers (strings) are skipped. Only the columns asked for are kept in memory.
    """
    stride = max(1, math.ceil(rows / limit)) if rows else 1
    if stride == 1:
        fast = _read_numeric_columns(path, names)
        if fast is not None:
            return fast, stride
    return _read_csv_columns(path, names, stride), stride


def _read_csv_columns(path: Path, names, stride: int) -> dict:
    """:func:`read_columns` with the csv module: every k-th row, columns that are not numbers skipped."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return {}
        wanted = ["time"] + [n for n in names if n != "time"]
        index = {n: header.index(n) for n in wanted if n in header}
        cols = {n: [] for n in index}
        for j, line in enumerate(reader):
            if j % stride:
                continue
            if len(line) != len(header):
                break
            for n, i in index.items():
                col = cols[n]
                if col is None:
                    continue
                try:
                    col.append(float(line[i]))
                except ValueError:
                    cols[n] = None
    return {n: np.array(c, dtype=float) for n, c in cols.items() if c is not None}


def _read_numeric_columns(path: Path, names) -> dict | None:
    """:func:`read_columns` with numpy's C reader, or None where it does not apply (a quoted header,
    a column that is not a number): the csv module then reads the file."""
    with open(path, encoding="utf-8") as f:
        first = f.readline()
    if '"' in first:
        return None
    header = first.rstrip("\n").split(",")
    wanted = ["time"] + [n for n in names if n != "time"]
    index = {n: header.index(n) for n in wanted if n in header}
    order = sorted(set(index.values()))
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)      # "input contained no data": a header-only file
            data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=order, dtype=float, ndmin=2,
                              encoding="utf-8")
    except ValueError:
        return None
    if data.shape[1] != len(order):
        data = np.empty((0, len(order)))
    position = {col: k for k, col in enumerate(order)}
    return {n: np.ascontiguousarray(data[:, position[i]]) for n, i in index.items()}
