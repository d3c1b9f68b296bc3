"""The closest valid name, for "did you mean ...?" hints."""

from __future__ import annotations

import difflib

__all__ = ["closest", "hint"]


def closest(name: str, options) -> str | None:
    """The option most like ``name``: a unique prefix match first, else difflib (cutoff 0.5).

    >>> closest("gauss", ["gauss-seidel", "jacobi"])
    'gauss-seidel'
    >>> closest("e2", ["e1", "v", "aleph"])
    'e1'
    >>> closest("zzz", ["e1", "v"]) is None
    True
    """
    options = [str(o) for o in options]
    prefixed = [o for o in options if o.startswith(name) or name.startswith(o)] if name else []
    if len(prefixed) == 1:
        return prefixed[0]
    match = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    return match[0] if match else None


def hint(name: str, options, otherwise: str = "") -> str:
    """``"; did you mean 'x'?"`` or ``otherwise``."""
    best = closest(name, options)
    return f"; did you mean {best!r}?" if best else otherwise
