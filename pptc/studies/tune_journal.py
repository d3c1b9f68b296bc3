"""``journal.jsonl``: every batch a search evaluated, so that the same command resumes the search.

A search is deterministic: the same seed and the same values give the same next generation. So the
journal keeps, for every batch evaluated (the base scenario's design, then each generation, as
scipy asked for them), the designs (their values as hexadecimal floats) and their values, one JSON
line each, written and flushed to disk as the batch ends. A search started again into the folder
reads it back: each batch scipy asks for that the journal holds, the same designs bit for bit, is
answered from it instead of being run, so the resumed search goes the way the interrupted one went
and then on, to the result an uninterrupted search of the same seed gives, byte for byte.

The first line is the journal's fingerprint: a SHA-256 of everything the values depend on (the
tuning as checked, its budget aside, the base scenario, the draws, the FMUs' defaults and the
versions of pptc, numpy and scipy). A journal of another tuning, or of other versions, is set
aside (started anew). A batch that was being written when the process died (a torn last line), or
one that no longer matches the designs asked for, ends what is read back: from there the search
runs again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

from ..results.provenance import versions

__all__ = ["Journal", "JOURNAL", "fingerprint"]

JOURNAL = "journal.jsonl"
"""The journal's name in a tuning's folder."""


def fingerprint(ctx) -> str:
    """SHA-256 (hex) of what a tuning's values depend on (module docstring); the budget is left out,
    so that a search given more evaluations or time goes on from its journal."""
    import numpy
    import scipy

    tune = dataclasses.replace(ctx.tune, evaluations=0, seconds=None)
    text = repr((tune, ctx.scenario, ctx.setup, ctx.draws, sorted(ctx.defaults.items()), versions()["pptc"],
                 numpy.__version__, scipy.__version__))
    return hashlib.sha256(text.encode("utf-8", "backslashreplace")).hexdigest()


def _designs(designs: list[dict]) -> list[list[str]]:
    return [[float(v).hex() for v in design.values()] for design in designs]


class Journal:
    """The journal of a search in ``folder`` (module docstring): what it holds is read at once.

    Parameters
    ----------
    folder : Path
        The tuning's folder (locked by the caller).
    key : str
        The tuning's :func:`fingerprint`.
    """

    def __init__(self, folder: Path, key: str) -> None:
        self.path = Path(folder) / JOURNAL
        self.key = key
        self._entries: list[dict] = []
        self._ends: list[int] = []              # the file's size after each entry
        self._head = 0                          # the size of its first line
        self.set_aside = False                  # a journal of another tuning was there
        self._read()
        self.held = len(self._entries)          # batches held when it was opened

    def _read(self) -> None:
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            data = b""
        lines = data.split(b"\n")[:-1]          # complete lines only (a torn last one is dropped)
        head = self._parse(lines[0]) if lines else None
        if head is None or head.get("journal") != 1 or head.get("fingerprint") != self.key:
            self.set_aside = bool(data)
            self._start()
            return
        end = self._head = len(lines[0]) + 1
        for line in lines[1:]:
            entry = self._parse(line)
            if entry is None or not {"batch", "designs", "values"} <= set(entry):
                break
            end += len(line) + 1
            self._entries.append(entry)
            self._ends.append(end)
        self._cut(end)

    @staticmethod
    def _parse(line: bytes):
        try:
            value = json.loads(line)
        except ValueError:
            return None
        return value if isinstance(value, dict) else None

    def _start(self) -> None:
        head = json.dumps({"journal": 1, "fingerprint": self.key}) + "\n"
        with open(self.path, "w", encoding="utf-8") as f:
            f.write(head)
            f.flush()
            os.fsync(f.fileno())
        self._entries, self._ends, self._head = [], [], len(head.encode())

    def _cut(self, size: int) -> None:
        if self.path.stat().st_size != size:
            os.truncate(self.path, size)

    def replay(self, batch: str, designs: list[dict]):
        """The values of ``designs`` as batch ``batch`` (its place: ``baseline``, ``0``, ``1`` ...) if the
        journal holds it, with the same designs bit for bit (a list of dicts, as :meth:`record` was given),
        else None; a batch it holds that does not match ends what it holds."""
        n = self._position(batch)
        if n >= len(self._entries):
            return None
        entry = self._entries[n]
        if entry["batch"] != batch or entry["designs"] != _designs(designs) or len(entry["values"]) != len(designs):
            self._entries, self._ends = self._entries[:n], self._ends[:n]
            self._cut(self._ends[-1] if self._ends else self._head)
            return None
        return entry["values"]

    @property
    def batches(self) -> int:
        """The batches it holds (the baseline's and the generations')."""
        return len(self._entries)

    def _position(self, batch: str) -> int:
        return 0 if batch == "baseline" else int(batch) + 1

    def record(self, batch: str, designs: list[dict], values: list[dict]) -> None:
        """Append batch ``batch`` (``values``: one dict of fields per design), on disk when this returns."""
        n = self._position(batch)
        if n != len(self._entries):             # only the next batch is written
            return
        entry = {"batch": batch, "designs": _designs(designs), "values": values}
        line = json.dumps(entry) + "\n"
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
        self._entries.append(json.loads(line))
        self._ends.append(self.path.stat().st_size)
