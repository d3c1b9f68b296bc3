"""The closest valid name, for "did you mean ...?" hints."""

from __future__ import annotations

import difflib

__all__ = ["closest", "hint"]


def closest(name: str, options) -> str | None:
    """The option most like ``name``, case aside: the option equal to it but for case, else a unique
    prefix match (an option that starts with ``name``, or one at least half as long that ``name``
    starts with), else difflib (cutoff 0.5) on the lower-cased names.

    >>> closest("gauss", ["gauss-seidel", "jacobi"])
    'gauss-seidel'
    >>> closest("e2", ["e1", "v", "aleph"])
    'e1'
    >>> closest("lambda", ["l", "Lambda", "iota"])
    'Lambda'
    >>> closest("lamda", ["l", "Lambda", "iota"])
    'Lambda'
    >>> closest("zzz", ["e1", "v"]) is None
    True
    """
    options = [str(o) for o in options]
    lower: dict[str, str] = {}
    for o in options:
        lower.setdefault(o.lower(), o)
    key = name.lower()
    if key in lower and sum(o.lower() == key for o in options) == 1:
        return lower[key]
    prefixed = [o for o in options if o.lower().startswith(key) or
                (key.startswith(o.lower()) and 2 * len(o) >= len(key))] if name else []
    if len(prefixed) == 1:
        return prefixed[0]
    match = difflib.get_close_matches(key, list(lower), n=1, cutoff=0.5)
    return lower[match[0]] if match else None


def hint(name: str, options, otherwise: str = "") -> str:
    """``"; did you mean 'x'?"`` or ``otherwise``."""
    best = closest(name, options)
    return f"; did you mean {best!r}?" if best else otherwise
