"""The one place the master reaches past fmpy's public API, and the check that it still can.

The hot path calls FMI functions without fmpy's per-call wrappers (see :mod:`pptc.master.access`).
That uses two things fmpy does not document:

- ``FMU2Slave._functions`` / ``FMU3Slave._functions``: fmpy's prepared ctypes function
  objects (with ``argtypes``), by FMI function name;
- ``slave.dll``: the loaded shared library (a :class:`ctypes.CDLL`), from which a fresh function
  pointer without ``argtypes`` is taken (``dll[name]`` does not cache).

Both are checked by :func:`check` against an instance (``tests/test_fmpy_internals.py`` fails
loudly, naming what changed, when an fmpy release moves them), and ``pyproject.toml`` bounds fmpy
to the tested range :data:`TESTED`.
"""

from __future__ import annotations

import ctypes
from ctypes import c_int

__all__ = ["TESTED", "prepared", "raw", "check"]

TESTED = ("0.3.32", "0.4")
"""fmpy versions this module is tested with: from the first (inclusive) to the second (exclusive)."""


def prepared(slave, name: str):
    """fmpy's own ctypes function object for FMI function ``name`` (with its ``argtypes``)."""
    return slave._functions[name]


def raw(slave, name: str):
    """``name`` from the FMU's shared library as a new function pointer without ``argtypes``;
    call it only with ctypes objects of exactly the FMI types (nothing is converted). Returns an
    ``int`` status (fmi2Status / fmi3Status). The call releases the GIL, as every ctypes call of a
    :class:`ctypes.CDLL` does: an FMU may run threads of its own that call back into Python."""
    func = slave.dll[name]
    func.restype = c_int
    return func


def check(slave, names=("fmi2DoStep",)) -> list[str]:
    """What of the above ``slave`` lacks, and any raw function of ``names`` that would hold the GIL while it
    runs (a :class:`ctypes.PyDLL` one); empty when everything is there."""
    problems = []
    functions = getattr(slave, "_functions", None)
    if not isinstance(functions, dict):
        problems.append(f"{type(slave).__name__}._functions is no longer a dict of ctypes functions")
    else:
        problems += [f"{type(slave).__name__}._functions has no {name!r}" for name in names if name not in functions]
    dll = getattr(slave, "dll", None)
    if dll is None or not hasattr(dll, "__getitem__"):
        problems.append(f"{type(slave).__name__}.dll is no longer the loaded ctypes library")
    else:
        for name in names:
            try:
                func = dll[name]
            except (AttributeError, KeyError, TypeError) as exc:
                problems.append(f"{type(slave).__name__}.dll[{name!r}] fails: {exc}")
                continue
            # called releasing the GIL (a CDLL function, not a PyDLL one): an FMU's own threads may call into
            # Python (ctypes tells the two apart by this flag only)
            if getattr(func, "_flags_", 0) & getattr(ctypes, "_FUNCFLAG_PYTHONAPI", 0):
                problems.append(f"{type(slave).__name__}.dll[{name!r}] would hold the GIL while it runs")
    return problems
