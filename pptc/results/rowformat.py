"""Rows of ``results.csv`` formatted in chunks, byte for byte as :class:`csv.writer` writes them.

``csv.writer(f, lineterminator="\\n").writerow(row)`` writes a float with ``repr`` (the shortest
form that reads back exactly), an int with ``str``, and quotes nothing in a row of numbers.
Producing those digits is what costs (``repr`` of every float of a row; what it costs and what
this module saves are measured in ``docs/performance.md``). So a chunk of rows goes through
orjson, which writes the same shortest round-trip digits in compiled code, and two differences of
notation are rewritten in the result (:func:`_as_repr`).

- orjson writes a negative exponent with one digit (``1.5e-7``); ``repr`` pads it to two
  (``1.5e-07``);
- orjson writes numbers in [1e-5, 1e-4) positionally (``0.000012345``); ``repr`` writes them in
  scientific notation (``1.2345e-05``). Every other range uses the same notation in both.

Anything orjson would write differently or cannot write (NaN and infinities, which it writes as
``null``; booleans; integers beyond 64 bits; types that are not ``float`` or ``int``) makes the
chunk go through ``repr`` instead: ``repr`` of a list of tuples is the csv text with ``"("``,
``", "`` and ``")"`` around the values. So does an orjson whose output fails the check made at
import (:data:`ORJSON_MATCHES_REPR`: a set of values at the edges of every rule above, compared with ``repr``),
so a future orjson that formats otherwise costs speed, never bytes. ``tests/test_speed.py``
compares both paths with the csv module on random rows (hypothesis); the rules were also checked on
50 million random doubles of every exponent.

>>> format_rows([(0.1, 1e-05, 3, float("nan"), -0.0), (1e16, 2.5, 0, float("inf"), 7.0)])
b'0.1,1e-05,3,nan,-0.0\\n1e+16,2.5,0,inf,7.0\\n'
"""

from __future__ import annotations

import re

try:
    import orjson
except ImportError:     # a core dependency; without it the rows are still right, only slower
    orjson = None       # type: ignore[assignment]

__all__ = ["format_rows", "orjson_rows", "check_orjson", "ORJSON_MATCHES_REPR"]

_ONE_DIGIT_EXPONENT = re.compile(rb"e-(\d)\b")
_LEADING_DIGITS = re.compile(rb"\d+")
_ONLY_NUMBERS = b"0123456789.,-+e[]"     # all orjson may write for a list of tuples of finite floats and ints


def _repr_rows(rows: list) -> bytes:
    return (repr(rows)[2:-2].replace("), (", "\n").replace(", ", ",") + "\n").encode("ascii")


def _exponent_minus_5(parts: list) -> bytes:
    """Numbers that orjson wrote as ``0.0000d...`` (|x| in [1e-5, 1e-4)) as ``d.ddde-05``;
    ``parts``: the text split at ``0.0000``."""
    out = [parts[0]]
    for part in parts[1:]:
        before = out[-1][-1:]
        if before and before in b",[-" and part[:1] in (b"1", b"2", b"3", b"4", b"5", b"6", b"7", b"8", b"9"):
            digits = _LEADING_DIGITS.match(part).group()    # type: ignore[union-attr]  # part begins with a digit
            mantissa = digits[:1] + (b"." + digits[1:] if len(digits) > 1 else b"")
            out.append(mantissa + b"e-05" + part[len(digits):])
        else:                   # "0.0000" inside another number (10.00001): put it back
            out[-1] += b"0.0000" + part
    return b"".join(out)


def _as_repr(text: bytes) -> bytes:
    """orjson's text of finite floats and ints with ``repr``'s notation (see the module docstring).

    No ``in`` test first: a search for a two-byte needle costs more than the substitution."""
    text = _ONE_DIGIT_EXPONENT.sub(rb"e-0\1", text)
    parts = text.split(b"0.0000")
    return _exponent_minus_5(parts) if len(parts) > 1 else text


def orjson_rows(rows: list) -> bytes | None:
    """The fast path of :func:`format_rows` alone: the rows through orjson, rewritten to ``repr``'s notation.

    Parameters
    ----------
    rows : list
        Tuples of two or more floats or ints.

    Returns
    -------
    bytes or None
        The csv lines, each ending in ``"\\n"``; None when the chunk must go through ``repr`` (a value
        orjson writes otherwise or cannot write: see the module docstring), or without orjson.
    """
    if orjson is None:
        return None
    try:
        text = orjson.dumps(rows)
    except TypeError:           # a type orjson does not take (an int beyond 64 bits, a numpy scalar)
        return None
    if text.translate(None, _ONLY_NUMBERS):      # null (NaN, inf), true/false, or anything unforeseen
        return None
    return _as_repr(text)[2:-2].replace(b"],[", b"\n") + b"\n"


def check_orjson() -> bool:
    """Whether this orjson, rewritten by :func:`_as_repr`, gives ``repr``'s bytes on values at the
    edges of every notation rule (the check made at import: :data:`ORJSON_MATCHES_REPR`).

    Returns
    -------
    bool
        False also when orjson is not installed or fails on them.
    """
    if orjson is None:
        return False
    edges = [0.0, -0.0, 1.0, -1.5, 0.1, 1e-4, 9.999999999999999e-05, 1e-05, -1.2345e-05, 9.99e-06, 1.5e-07,
             1e-09, 1e-10, 1.2344999999999998e-12, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
             1e15, 1234500000000000.0, 9999999999999998.0, 1e16, 1.2345678901234568e+17, 1e22, 1e100, 10.00001,
             100.0001, 0.00012345, 12.344999999999999, 7.0, 3, -2147483648, 2147483647, 0]
    rows = [tuple(edges[i:i + 3]) for i in range(0, len(edges) - 2)]
    try:
        return orjson_rows(rows) == _repr_rows(rows)
    except Exception:  # noqa: BLE001 - any surprise means: do not use it
        return False


ORJSON_MATCHES_REPR = check_orjson()
"""True when rows go through orjson (installed, and its output passed the import-time check)."""


def format_rows(rows: list) -> bytes:
    """``rows`` (tuples of two or more floats or ints) as csv lines, each ending in ``"\\n"``."""
    if not rows:
        return b""
    if ORJSON_MATCHES_REPR:
        text = orjson_rows(rows)
        if text is not None:
            return text
    return _repr_rows(rows)
