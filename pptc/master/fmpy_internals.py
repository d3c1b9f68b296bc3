"""The one place the master reaches past fmpy's public API, and the check that it still can.

The hot path calls FMI functions without fmpy's per-call wrappers (see :mod:`pptc.master.fmu`).
That uses two things fmpy does not document:

- ``FMU2Slave._functions`` / ``FMU3Slave._functions``: fmpy's prepared ctypes function
  objects (with ``argtypes``), by FMI function name;
- ``slave.dll``: the loaded shared library (a :class:`ctypes.CDLL`), from which a fresh function
  pointer without ``argtypes`` is taken (``dll[name]`` does not cache); its ``_handle`` and
  ``_name`` (documented attributes of ctypes' library objects) wrap the same loaded library as a
  :class:`ctypes.PyDLL` for the functions called with the GIL held (:func:`raw`).

Both are checked by :func:`check` against an instance (``tests/test_fmpy_internals.py`` fails
loudly, naming what changed, when an fmpy release moves them), and ``pyproject.toml`` bounds fmpy
to the tested range :data:`TESTED`.
"""

from __future__ import annotations

from ctypes import PyDLL, c_int

__all__ = ["TESTED", "prepared", "raw", "check"]

TESTED = ("0.3.32", "0.4")
"""fmpy versions this module is tested with: from the first (inclusive) to the second (exclusive)."""


def prepared(slave, name: str):
    """fmpy's own ctypes function object for FMI function ``name`` (with its ``argtypes``)."""
    return slave._functions[name]


def raw(slave, name: str, keep_gil: bool = False):
    """``name`` from the FMU's shared library as a new function pointer without ``argtypes``;
    call it only with ctypes objects of exactly the FMI types (nothing is converted). Returns an
    ``int`` status (fmi2Status / fmi3Status).

    ``keep_gil``: the call does not release the GIL (as a :class:`ctypes.PyDLL` function), for an
    FMU whose functions run Python code of this interpreter and take the GIL themselves in the
    calling thread (pythonfmu's): releasing it only for them to take it back costs two GIL hand-overs
    per call. Never for other FMUs: one that runs threads of its own which call back into Python
    (the logger) while the call waits for them would deadlock."""
    dll = slave.dll
    func = (PyDLL(dll._name, handle=dll._handle) if keep_gil else dll)[name]
    func.restype = c_int
    return func


def check(slave, names=("fmi2DoStep",)) -> list[str]:
    """What of the above ``slave`` lacks (empty when everything is there)."""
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
                dll[name]
            except (AttributeError, KeyError, TypeError) as exc:
                problems.append(f"{type(slave).__name__}.dll[{name!r}] fails: {exc}")
        for attr in ("_handle", "_name"):
            if not hasattr(dll, attr):
                problems.append(f"{type(slave).__name__}.dll has no {attr} (to call with the GIL held)")
    return problems
