"""The results writer of ``pptc run``: ``results.csv`` streamed as the run goes, never torn.

- Rows are formatted by :func:`row_formatter` (csv module semantics: a field is quoted when it
  holds a comma, a quote or a line break; floats are written with ``repr``, the shortest form
  that reads back exactly), or, when every column is a number, a chunk at a time by
  :func:`pptc.results.rowformat.format_rows`, which gives the same bytes.
- Complete lines are collected in memory and written with one ``os.write`` per flush, every
  :data:`FLUSH_ROWS` rows, and every :data:`FLUSH_SECONDS` of wall time by a thread of its own,
  also while the run waits in an FMU call (:meth:`ResultsWriter.start_flushing`): a process
  that dies loses at most that much, and the file always ends with a complete row.
- A failed write (a full disk, an I/O error) truncates the file back to its last complete row
  and raises :class:`ResultsWriteError` with one line.
- The file is opened without following a symbolic link.
- The columns a run needs afterwards (the analysis signals: figures, spectrum of v) are also kept
  in memory as float arrays, a chunk at a time, up to :data:`KEEP_VALUES` values
  (:meth:`ResultsWriter.kept_columns`): they are the values written, so they read back exactly
  (a float's shortest repr round-trips). A longer run drops them and :func:`read_columns` reads
  the file back instead, so memory does not grow with the horizon.
"""

from __future__ import annotations

import csv
import errno
import itertools
import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import ResultsWriteError
from .ring import H_ADDED, RING_ROWS
from .rowformat import format_rows

__all__ = ["ResultsWriter", "row_formatter", "read_columns", "FLUSH_ROWS", "FLUSH_SECONDS",
           "READBACK_ROWS", "KEEP_VALUES"]

FLUSH_ROWS = 500
FLUSH_SECONDS = 0.2
READBACK_ROWS = 2_000_000
"""At most this many rows are read back for figures and the spectrum (longer files: every k-th)."""
KEEP_VALUES = 1 << 24
"""At most this many values (rows x kept columns, 128 MiB as float64) are kept in memory by a writer."""


def row_formatter(append):
    """``format(row)``: append one complete CSV line (with its ``\\n``) for ``row`` to a list via
    ``append``. The only place a row becomes text (replaceable by a faster formatter with the
    same output)."""
    sink = type("_Sink", (), {"write": staticmethod(append)})()
    return csv.writer(sink, lineterminator="\n").writerow


class ResultsWriter:
    """``results.csv`` in ``out_dir`` with the header ``time, *names``."""

    def __init__(self, out_dir: Path, names: list[str], numeric: bool = False, keep=(), ring=None) -> None:
        """``numeric``: every column is a number (the chunked formatter applies); ``keep``: names
        of columns to keep in memory as well (only when ``numeric``; ``time`` is always kept);
        ``ring``: a :class:`pptc.results.ring.RowRing` that gets every row as it is added and what
        is on disk after every write (only when ``numeric``)."""
        self.path = Path(out_dir) / "results.csv"
        self.rows = 0
        self._pending: list[str] = []
        self._format = row_formatter(self._pending.append)
        # rows of numbers only are kept as tuples and formatted a chunk at a time at flush
        # (pptc.results.rowformat.format_rows: the csv module's bytes, without its per-field work)
        self._numbers: list | None = [] if numeric and len(names) >= 1 else None
        header = ["time"] + list(names)
        kept = ["time"] + [n for n in dict.fromkeys(keep) if n in header and n != "time"]
        self._kept_names = kept if self._numbers is not None else None
        self._kept_index = [header.index(n) for n in kept]
        self._kept_parts: dict = {n: [] for n in kept} if self._kept_names is not None else {}
        self._lock = threading.RLock()
        self._ring = ring if ring is not None and ring.keeps_rows and self._numbers is not None else None
        self._ring_put = self._ring.putter() if self._ring is not None else None
        self._good = 0                    # bytes of complete rows on disk
        self._last = time.monotonic()
        self.error: ResultsWriteError | None = None
        try:
            if os.path.islink(self.path):
                raise ResultsWriteError(f"{self.path}: is a symbolic link; not writing through it")
            self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC
                                           | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except ResultsWriteError:
            raise
        except OSError as exc:
            raise ResultsWriteError(f"{self.path}: cannot create: {exc.strerror or exc}") from None
        self._format(header)
        self.flush()

    def add(self, row) -> None:
        """Append one row; written every :data:`FLUSH_ROWS` rows here, and every :data:`FLUSH_SECONDS`
        by the flush thread (:meth:`start_flushing`), which may write at the same time (the lock)."""
        with self._lock:
            if self.error is not None:          # the flush thread met it: the run stops here
                raise self.error
            numbers = self._numbers
            if numbers is not None:
                numbers.append(row if type(row) is tuple else tuple(row))
                if self._ring_put is not None:        # RowRing.put, inline: the loop calls this every row
                    pack_into, buffer, at, size, header = self._ring_put
                    pack_into(buffer, at + (self.rows % RING_ROWS) * size, *row)
                    header[H_ADDED] = self.rows + 1
                waiting = len(numbers)
            else:
                self._format(row)
                waiting = len(self._pending)
            self.rows += 1
            if waiting >= FLUSH_ROWS:
                self.flush()

    def start_flushing(self) -> None:
        """Write waiting rows every :data:`FLUSH_SECONDS` from a thread of its own, until
        :meth:`stop_flushing`: rows computed just before an FMU call that never returns reach the
        file even if the process is then killed with SIGKILL (the loop's own flushes wait for its
        next row). A write error is kept and raised by the next :meth:`add`."""
        self._stop_flushing = threading.Event()

        def flush_waiting():
            while not self._stop_flushing.wait(FLUSH_SECONDS):
                try:
                    self.poll()
                except ResultsWriteError:
                    return                      # self.error holds it
        self._flusher: threading.Thread | None = threading.Thread(target=flush_waiting, name="pptc-results-flush",
                                                                  daemon=True)
        self._flusher.start()

    def stop_flushing(self) -> None:
        flusher = getattr(self, "_flusher", None)
        if flusher is not None:
            self._stop_flushing.set()
            flusher.join()
            self._flusher = None

    def poll(self) -> None:
        """Flush if rows have waited :data:`FLUSH_SECONDS` (the flush thread's check)."""
        with self._lock:
            if (self._pending or self._numbers) and time.monotonic() - self._last >= FLUSH_SECONDS:
                self.flush()

    def flush(self) -> None:
        """Write the pending rows (raises :class:`ResultsWriteError`, keeping the file whole)."""
        with self._lock:
            self._last = time.monotonic()
            parts = []
            if self._pending:
                parts.append("".join(self._pending).encode("utf-8"))
                self._pending.clear()
            chunk = None
            if self._numbers:
                parts.append(format_rows(self._numbers))
                chunk, self._numbers = self._numbers, []
            if not parts or self._fd is None:
                return
            data = b"".join(parts)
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
            if self._ring is not None:
                self._ring.written(self.rows, self._good)
            if chunk is not None and self._kept_names is not None:
                self._keep(chunk)

    def _keep(self, chunk: list) -> None:
        """Append the kept columns of rows just written; all are dropped once they pass
        :data:`KEEP_VALUES` values or :data:`READBACK_ROWS` rows (beyond which the file is read back
        thinned: the kept columns must be what :func:`read_columns` would give)."""
        width = len(chunk[0])
        if self.rows * len(self._kept_index) > KEEP_VALUES or self.rows > READBACK_ROWS:
            self._kept_names, self._kept_parts = None, {}
            return
        block = np.fromiter(itertools.chain.from_iterable(chunk), float, len(chunk) * width).reshape(-1, width)
        for name, j in zip(self._kept_names or (), self._kept_index):
            self._kept_parts[name].append(block[:, j].copy())

    def kept_columns(self, names) -> dict | None:
        """``time`` and ``names`` as float arrays of every row written, if all of them were kept,
        else None (then :func:`read_columns` reads them from the file).

        The arrays are read-only and shared between calls: a column's parts are joined into one
        array when it is first asked for after rows were written, and dropped, so memory stays
        at the kept values' size plus one column."""
        kept = self._kept_names
        if kept is None or any(n not in kept for n in names):
            return None
        out = {}
        with self._lock:
            for name in ["time", *names]:
                parts = self._kept_parts[name]
                if len(parts) != 1 or parts[0].flags.writeable:
                    column = np.concatenate(parts) if parts else np.empty(0)
                    column.flags.writeable = False
                    parts[:] = [column]
                out[name] = parts[0]
        return out

    def fileno(self) -> int:
        """The file descriptor results.csv is written through (every row goes out by ``os.write`` on it).

        Raises
        ------
        ValueError
            Once the writer is closed.
        """
        if self._fd is None:
            raise ValueError(f"{self.path}: the writer is closed")
        return self._fd

    def close(self) -> None:
        with self._lock:
            if self._fd is not None:
                fd, self._fd = self._fd, None
                try:
                    os.close(fd)
                except OSError:
                    pass


def read_columns(path: Path, names, rows: int | None = None, limit: int = READBACK_ROWS,
                 fast: bool = True) -> tuple[dict, int]:
    """Columns ``names`` (and ``time``) of a results.csv as float arrays, and the stride used.

    Rows beyond ``limit`` are thinned to every k-th (k = the stride); columns that are not
    numbers (strings) are skipped. Only the columns asked for are kept in memory.

    Parameters
    ----------
    path : pathlib.Path
        The results.csv.
    names : iterable of str
        The columns wanted (``time`` is always read).
    rows : int, optional
        The file's rows, when known: more than ``limit`` sets the stride.
    limit : int
        At most this many rows are read.
    fast : bool
        Read with numpy's C reader where it applies (a file of numbers, every row); False: with the
        csv module alone (the same arrays, slower).

    Returns
    -------
    tuple
        ``({name: array}, stride)``.
    """
    stride = max(1, math.ceil(rows / limit)) if rows else 1
    if stride == 1 and fast:
        columns = _read_numeric_columns(path, names)
        if columns is not None:
            return columns, stride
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
        cols: dict[str, list | None] = {n: [] for n in index}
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
