"""The tables a study or a tune folder holds (``points.csv``, ``designs.csv``), read as text and numbers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ..errors import RunFolderError

__all__ = ["read_table", "value", "numeric_column"]


def value(text: str):
    """A cell as pptc wrote it: '' is None, True/False are bools, numbers are floats, else the text."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_table(path: Path) -> tuple[list[str], list[dict]]:
    """The header and the rows (``{column: value}``) of a CSV table pptc wrote.

    Raises
    ------
    pptc.errors.RunFolderError
        The file cannot be read, or a row's length differs from the header's (naming the line).
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise RunFolderError(f"cannot read: {getattr(exc, 'strerror', None) or exc}", path) from None
    if not rows:
        return [], []
    header = rows[0]
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise RunFolderError(f"line {i} has {len(row)} cells, the header {len(header)}", path)
    return header, [{k: value(c) for k, c in zip(header, row)} for row in rows[1:]]


def numeric_column(rows: list[dict], key: str) -> list[float]:
    """``key`` of every row as floats (NaN where it is missing or not a number)."""
    out = []
    for row in rows:
        v = row.get(key)
        out.append(float(v) if isinstance(v, float) and math.isfinite(v) else math.nan)
    return out
