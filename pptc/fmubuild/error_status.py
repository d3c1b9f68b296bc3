"""A Python exception in an FMU made fmi2Error (fmi3Error) with the instance kept: the shipped binary patched.

pythonfmu's Linux binary (0.7.0; pythonfmu3 0.3.4's alike) turns a Python exception of any entry
point into the C++ exception its FMI functions answer with fmi2Fatal (fmi3Fatal), in
``PySlaveInstance::handle_py_exception``, which first releases the instance's Python objects (the
FMU class, the instance, its log queue) without forgetting the pointers. The instance is then gone
(a getter reads freed memory) and ``fmi2FreeInstance`` releases the three objects a second time: a
process that frees a few hundred refused instances crashes (``tests/test_error_message.py``). And
the FMI functions catch any other ``std::exception`` too, answering it with fmi2Error (fmi3Error).

:func:`errors_not_fatal` changes two instructions of that function in the FMU's copy of the binary:

- the jump over the release: a two-byte ``jmp`` from the instruction after its first call
  (``clearLogBuffer``, which still delivers the logged messages) to the one that fetches the Python
  error; the objects are released once, when the instance is freed, as for any instance;
- the type thrown: the ``__cxa_throw`` argument is loaded from the base-class slot of the fatal
  exception's type_info (a ``__si_class_type_info``: vtable, name, base) instead of from its GOT
  entry, so the object thrown, unchanged, is thrown as a ``std::runtime_error``.

The FMI functions then return fmi2Error (fmi3Error) with the message at level error; the instance
can be read, reset or freed, as FMI allows after an error. Fatal is left to the binary's own
failures. Each known binary is recognised by its SHA-256 and each instruction checked before it is
changed; the offsets come from ``objdump -d`` of the library (the symbols
``...PySlaveInstance19handle_py_exception...`` and the type_info ``_ZTIN9pythonfmu11fatal_errorE``,
``_ZTIN6cppfmu10FatalErrorE``; ``readelf -r`` shows the slot's relocation to
``_ZTISt13runtime_error``).

Upstream: no issue of NTNU-IHB/PythonFMU reports the double release after a Python exception (searched
for this change); the nearest, issue 228, is the exit-time one of :mod:`pptc.fmubuild.unload_hook`. Only
the Linux x86-64 binary is patched, after its ELF header and SHA-256 are checked
(:mod:`pptc.fmubuild.toolchain`); the Windows binary ships as pythonfmu built it (docs/interop.md,
"Patched binaries").
"""

from __future__ import annotations

import hashlib
import struct

from ..errors import UnsupportedEnvironmentError
from .unload_hook import is_elf_x86_64

__all__ = ["errors_not_fatal", "KNOWN_BINARIES"]


def _load_from(at: int, slot: int) -> bytes:
    """``mov slot(%rip), %rsi`` for the 7-byte instruction at address ``at``."""
    return b"\x48\x8b\x35" + struct.pack("<i", slot - (at + 7))


_SKIP_RELEASE = bytes.fromhex("eb7a")                       # jmp +0x7a (over the release, to PyErr_Fetch)
_RELEASE_START = bytes.fromhex("4d8bb5a0000000")            # mov 0xa0(%r13), %r14

KNOWN_BINARIES = {
    # pythonfmu 0.7.0, resources/binaries/linux64/libpythonfmu-export.so
    "4be156a552c16f30eb4395805c59855d8d4086056d0f165442565f6c5fbac0c9": (
        "pythonfmu 0.7.0",
        [(0x3408E, _RELEASE_START, _SKIP_RELEASE),
         (0x34390, bytes.fromhex("488b35b9070100"), _load_from(0x34390, 0x443C8 + 0x10))]),
    # pythonfmu3 0.3.4, resources/binaries/x86_64-linux/libpythonfmu-export.so
    "53fd71ba834c18dea2df15d7e67b3a42441e7a607757cb5ac825ff98b505b580": (
        "pythonfmu3 0.3.4",
        [(0x1C77F, _RELEASE_START, _SKIP_RELEASE),
         (0x1CAC3, bytes.fromhex("488b358e720200"), _load_from(0x1CAC3, 0x43450 + 0x10))]),
}
"""SHA-256 of the binary as pythonfmu ships it -> (release, [(file offset, bytes there, bytes put there)])."""


def errors_not_fatal(lib: bytes) -> bytes:
    """``lib`` with Python exceptions returned as fmi2Error (fmi3Error), see the module docstring;
    ``lib`` itself if it is no x86-64 ELF library (a Windows binary: the header is checked before
    anything else) or is patched already.

    Raises
    ------
    pptc.errors.UnsupportedEnvironmentError
        An x86-64 ELF library that is not one of :data:`KNOWN_BINARIES`, or whose bytes are not those
        expected where it is to be changed.
    """
    if not is_elf_x86_64(lib):
        return lib
    known = KNOWN_BINARIES.get(hashlib.sha256(lib).hexdigest())
    if known is None:
        if any(all(lib[at:at + len(new)] == new for at, _, new in patches) for _, patches in KNOWN_BINARIES.values()):
            return lib
        raise UnsupportedEnvironmentError("not a pythonfmu binary pptc knows how to make return fmi2Error instead of "
                                          "fmi2Fatal (it knows " + ", ".join(r for r, _ in KNOWN_BINARIES.values())
                                          + ")")
    release, patches = known
    out = bytearray(lib)
    for at, old, new in patches:
        if out[at:at + len(old)] != old:
            raise UnsupportedEnvironmentError(f"{release}'s binary: unexpected instruction at {at:#x}")
        out[at:at + len(new)] = new
    return bytes(out)
