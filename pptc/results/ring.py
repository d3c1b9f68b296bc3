"""The rows of a run that are not on disk yet, in memory another process can read: :class:`RowRing`.

:class:`pptc.results.writer.ResultsWriter` writes rows to ``results.csv`` in chunks (every
:data:`~pptc.results.writer.FLUSH_ROWS` rows or :data:`~pptc.results.writer.FLUSH_SECONDS`); a process
that dies between two flushes (an FMU that calls ``os._exit`` or crashes) would lose the rows in
between. With a ring, each row is also packed (``struct``, its own bytes) into a shared memory file
(``memfd_create``) as it is added, and the writer records after every write how many rows and bytes
are on disk. :func:`read_ring` reads it back from the file descriptor after the process has died:
:mod:`pptc.runner.watcher` then appends the missing rows, formatted as the writer would have.

Layout: a header of :data:`HEADER_SLOTS` int64 values (see the ``H_*`` indices; the master's call
trace, :mod:`pptc.master.calls`, is two of them), a JSON block (what the watcher needs to know about
the run; its length in the header), then, from the next multiple of 8, :data:`RING_ROWS` row slots.
"""

from __future__ import annotations

import json
import mmap
import os
import struct

__all__ = ["RowRing", "read_ring", "row_format", "RING_ROWS", "H_ADDED", "RUNNING", "SUMMARY_WRITTEN"]

MAGIC = 0x70707463_72696E67        # "pptcring"
HEADER_SLOTS = 16
H_MAGIC, H_STATE, H_CODE, H_K, H_ADDED, H_DURABLE, H_GOOD, H_CAPACITY, H_ROW_SIZE, H_META_LEN = range(10)
RUNNING, SUMMARY_WRITTEN = 0, 1
RING_ROWS = 1024
"""Row slots: more than a writer ever holds unwritten (it flushes every 500 rows)."""

_FORMATS = {"Real": "d", "Integer": "q", "Boolean": "q", "Enumeration": "q"}


def row_format(types: list[str]) -> str | None:
    """The ``struct`` format of a row (time, then the recorded columns of FMI ``types``), or None when
    a column is not a number (a String): such rows are not kept in a ring."""
    if any(t not in _FORMATS for t in types):
        return None
    return "=d" + "".join(_FORMATS[t] for t in types)


class RowRing:
    """A shared memory file holding the run's call trace and its unwritten rows (see the module
    docstring). ``fd`` is what another process needs (pass it on with ``pass_fds``)."""

    def __init__(self, fmt: str | None, meta: dict) -> None:
        self._struct = struct.Struct(fmt) if fmt else None
        size = self._struct.size if self._struct else 0
        blob = json.dumps({**meta, "format": fmt}).encode("utf-8")
        self.fd = os.memfd_create("pptc-run-ring", 0)
        self._rows_at = _rows_at(len(blob))
        total = self._rows_at + RING_ROWS * size
        os.ftruncate(self.fd, total)
        self._map = mmap.mmap(self.fd, total)
        self._views = [memoryview(self._map)]
        self._views.append(self._views[0].cast("q"))
        self.header = self._views[1][:HEADER_SLOTS]
        self._map[HEADER_SLOTS * 8:HEADER_SLOTS * 8 + len(blob)] = blob
        h = self.header
        h[H_CAPACITY], h[H_ROW_SIZE], h[H_META_LEN], h[H_MAGIC] = RING_ROWS, size, len(blob), MAGIC
        self.trace = self._views[1][H_CODE:H_K + 1]
        """The two slots the master's call trace goes to (:attr:`pptc.master.CoSimulation.trace`)."""
        self._views += [self.header, self.trace]

    @property
    def keeps_rows(self) -> bool:
        return self._struct is not None

    def putter(self) -> tuple:
        """``(pack_into, buffer, first_slot, slot_size, header)`` for the caller that stores row ``i``
        (0-based, in the order added) as ``pack_into(buffer, first_slot + (i % RING_ROWS) * slot_size,
        *row)`` and then counts it, ``header[H_ADDED] = i + 1``: :class:`pptc.results.writer.ResultsWriter`,
        inline, with no method call per row (only for a ring that :attr:`keeps_rows`)."""
        assert self._struct is not None, "a ring without a row format keeps no rows"
        return self._struct.pack_into, self._map, self._rows_at, self._struct.size, self.header

    def written(self, rows: int, good_bytes: int) -> None:
        """``rows`` rows, ``good_bytes`` bytes of complete rows are in results.csv."""
        self.header[H_GOOD] = good_bytes
        self.header[H_DURABLE] = rows

    def summary_written(self) -> None:
        """The run wrote its own summary.json: nothing is left to recover."""
        self.header[H_STATE] = SUMMARY_WRITTEN

    def close(self) -> None:
        """Unmap and close (not while something may still write to it: an abandoned loop thread)."""
        for view in reversed(self._views):
            view.release()
        self._map.close()
        os.close(self.fd)


def _rows_at(meta_len: int) -> int:
    """Offset of the first row slot after a JSON block of ``meta_len`` bytes (8-aligned)."""
    return -(-(HEADER_SLOTS * 8 + meta_len) // 8) * 8


def read_ring(fd: int) -> dict | None:
    """What a ring holds (from another process, after the writer died): ``state``, ``code``, ``k``,
    ``rows_on_disk``, ``good_bytes``, ``meta`` and ``rows`` (the rows not on disk, as tuples).
    None if ``fd`` is not a ring."""
    size = os.fstat(fd).st_size
    if size < HEADER_SLOTS * 8:
        return None
    with mmap.mmap(fd, size, prot=mmap.PROT_READ) as m:
        h = struct.unpack_from(f"={HEADER_SLOTS}q", m, 0)
        if h[H_MAGIC] != MAGIC:
            return None
        meta = json.loads(bytes(m[HEADER_SLOTS * 8:HEADER_SLOTS * 8 + h[H_META_LEN]]))
        added, durable, capacity = h[H_ADDED], h[H_DURABLE], h[H_CAPACITY]
        rows = []
        if meta.get("format") and 0 <= added - durable <= capacity:
            unpack, at = struct.Struct(meta["format"]), _rows_at(h[H_META_LEN])
            rows = [unpack.unpack_from(m, at + (i % capacity) * unpack.size) for i in range(durable, added)]
        return {"state": h[H_STATE], "code": h[H_CODE], "k": h[H_K], "rows_on_disk": durable,
                "good_bytes": h[H_GOOD], "meta": meta, "rows": rows}
