"""FMI 3.0's start time passed to the FMU's Python code: pythonfmu3's shipped binary patched.

``fmi3EnterInitializationMode(instance, toleranceDefined, tolerance, startTime, stopTimeDefined,
stopTime)`` carries the start time (FMI 3.0 has no fmi3SetupExperiment), but pythonfmu3 0.3.4's
binary drops every argument: it calls the slave's ``EnterInitializationMode()`` (virtual slot 1 of
``cppfmu::SlaveInstance``), so the Python ``setup_experiment`` is never called and an FMU starts at
t = 0 whatever it is told. Slot 0 of the same class is ``SetupExperiment(toleranceDefined,
tolerance, tStart, stopTimeDefined, tStop)``: the same arguments in the same order and types as
fmi3EnterInitializationMode's after the instance (``readelf -r`` shows the vtable of
``pythonfmu::PySlaveInstance`` with ``PySlaveInstance::SetupExperiment`` in slot 0 and
``EnterInitializationMode`` in slot 1), and its ``PySlaveInstance`` implementation calls the
Python ``setup_experiment(startTime)``. The function is five instructions that leave every
argument register alone until that call::

    push %rbx; mov %rdi,%rbx; mov 0x38(%rdi),%rdi; mov (%rdi),%rax; call *0x8(%rax)

:func:`passes_start_time` changes the call's displacement byte (``ff 50 08`` -> ``ff 50 00``), so
fmi3EnterInitializationMode calls ``SetupExperiment`` with its own arguments: Python's
``setup_experiment(start_time)``, which in the project's FMUs sets the adapter's clock and then
enters initialization mode (``fmus/fmi3_script.py``), as FMI 2.0's fmi2SetupExperiment and
fmi2EnterInitializationMode do. A Python exception there is fmi3Error, as anywhere
(:mod:`.error_status`). One byte, checked with the four instructions before it; the Linux
x86-64 binary only (the Windows one ships as pythonfmu3 built it: docs/interop.md, "Patched
binaries"). Upstream: no issue of stephensmith25/PythonFMU3 reports the dropped start time.

:func:`honours_start_time` tells a run whether an FMU file's binary is patched so: a pythonfmu3
FMU without it (another tool's, or one built before the patch) is refused a start time other than
0 (:mod:`pptc.runner.prepare`).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from ..errors import UnsupportedEnvironmentError
from .unload_hook import is_elf_x86_64, symbol_offset

__all__ = ["passes_start_time", "passes_start_time_already", "honours_start_time"]

_ENTER = b"fmi3EnterInitializationMode"
_CALL_SLOT_1 = bytes.fromhex("534889fb488b7f38488b07ff5008")     # ... call *0x8(%rax): EnterInitializationMode()
_CALL_SLOT_0 = _CALL_SLOT_1[:-1] + b"\x00"                       # ... call *0x0(%rax): SetupExperiment(...)


def _enter_code(lib: bytes) -> tuple[int, bytes] | None:
    """(file offset, first bytes) of ``lib``'s fmi3EnterInitializationMode; None if ``lib`` is no x86-64
    ELF library with that function."""
    at = symbol_offset(lib, _ENTER) if is_elf_x86_64(lib) else None
    return None if at is None else (at, lib[at:at + len(_CALL_SLOT_1)])


def passes_start_time_already(lib: bytes) -> bool | None:
    """True if ``lib``'s fmi3EnterInitializationMode calls ``SetupExperiment`` (patched), False if it is
    pythonfmu3 0.3.4's call of ``EnterInitializationMode``, None if ``lib`` is no x86-64 ELF library
    with that function, or its code is another (not a binary pptc knows)."""
    found = _enter_code(lib)
    if found is None:
        return None
    return True if found[1] == _CALL_SLOT_0 else False if found[1] == _CALL_SLOT_1 else None


def passes_start_time(lib: bytes) -> bytes:
    """``lib`` with fmi3EnterInitializationMode passing its arguments to ``SetupExperiment`` (see the
    module docstring); ``lib`` itself if it has no such function (an FMI 2.0 binary, a Windows one) or
    is patched already.

    Raises
    ------
    pptc.errors.UnsupportedEnvironmentError
        The function is not the code pptc knows (another pythonfmu3 build).
    """
    found = _enter_code(lib)
    if found is None or found[1] == _CALL_SLOT_0:
        return lib
    at, code = found
    if code != _CALL_SLOT_1:
        raise UnsupportedEnvironmentError("pythonfmu3's fmi3EnterInitializationMode is not the code pptc knows how "
                                          "to make pass the start time: not the binary pptc knows")
    at += len(_CALL_SLOT_1) - 1                         # the call's displacement byte
    return lib[:at] + b"\x00" + lib[at + 1:]


def honours_start_time(fmu: Path, model_identifier: str) -> bool:
    """Whether the FMU file ``fmu`` ships a Linux x86-64 binary ``model_identifier.so`` whose
    fmi3EnterInitializationMode passes the start time on (:func:`passes_start_time`); False for none."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            lib = archive.read(f"binaries/x86_64-linux/{model_identifier}.so")
    except (OSError, KeyError, zipfile.BadZipFile, RuntimeError):
        return False
    return passes_start_time_already(lib) is True
