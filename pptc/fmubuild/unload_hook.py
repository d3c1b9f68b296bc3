"""The exit-time double free in pythonfmu's binary, disabled in the FMUs it ships.

pythonfmu's Linux binary (0.7.0; pythonfmu3 0.3.4's for FMI 3.0 alike) keeps its interpreter
state in a namespace-scope std::shared_ptr, whose destructor the C++ runtime registers with
__cxa_atexit, and also resets that pointer (``pyState = nullptr``) from a function marked
``__attribute__((destructor))``, onLibraryUnload. On a dlclose that unloads the library, that
function runs first and the C++ destructor then finds the pointer empty. But glibc never unloads
the first such library of a process (it defines GNU-unique symbols), so at process exit the
__cxa_atexit destructor runs first, deleting the state and its 128-byte control block, and
onLibraryUnload then releases that block again: a decrement of 4 bytes in freed memory, which
corrupts the heap whenever that chunk heads one of glibc's free lists (SIGABRT with "free():
corrupted unsorted chunks" or "corrupted double-linked list" at the next free). onLibraryUnload
does nothing the C++ destructor does not do on both paths, so the shipped library's returns at once.

Upstream: the symptom is NTNU-IHB/PythonFMU issue 228 ("free(): corrupted unsorted chunks" once a
simulation is finished; open); pull request 213 is the change that keeps the interpreter state alive
until the library is unloaded, the reset this double release comes from as far as the binary shows.
Only the Linux x86-64 binary is patched (the build checks its ELF header and SHA-256 first,
:mod:`pptc.fmubuild.toolchain`); what the unpatched Windows one does: docs/interop.md, "Patched
binaries".
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path

from ..errors import UnsupportedEnvironmentError

__all__ = ["disable_unload_hook", "without_unload_hook", "rewrite_libraries", "rewrite_members", "symbol_offset",
           "is_elf_x86_64"]

_UNLOAD_HOOK = b"_ZN12_GLOBAL__N_115onLibraryUnloadEv\0"      # (anonymous namespace)::onLibraryUnload()
_ENDBR64 = b"\xf3\x0f\x1e\xfa"


def is_elf_x86_64(lib: bytes) -> bool:
    """Whether ``lib`` starts as a 64-bit little-endian ELF file for x86-64 (``e_machine`` EM_X86_64):
    the only binaries pptc patches, checked before any byte of one is read as code or written."""
    return len(lib) >= 20 and lib[:6] == b"\x7fELF\x02\x01" and struct.unpack_from("<H", lib, 0x12)[0] == 0x3E


def symbol_offset(lib: bytes, name: bytes) -> int | None:
    """File offset of the function ``name`` (bytes, no NUL) in ``lib``, an x86-64 ELF shared
    library, found in its symbol table or, for a stripped library, its dynamic one; None if absent
    or not such a library."""
    if not is_elf_x86_64(lib):
        return None
    wanted = name + b"\0"
    (shoff,), (shentsize, shnum) = struct.unpack_from("<Q", lib, 0x28), struct.unpack_from("<HH", lib, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", lib, shoff + i * shentsize) for i in range(shnum)]
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind not in (2, 11):                 # SHT_SYMTAB, SHT_DYNSYM
            continue
        strings = sections[link][4]
        for entry in range(offset, offset + size, entsize):
            at_name, _, _, shndx, value, _ = struct.unpack_from("<IBBHQQ", lib, entry)
            if 0 < shndx < len(sections) and lib[strings + at_name:strings + at_name + len(wanted)] == wanted:
                return value - sections[shndx][3] + sections[shndx][4]        # address -> file offset
    return None


def without_unload_hook(lib: bytes, required: bool = False) -> bytes:
    """``lib``, an x86-64 ELF shared library, with pythonfmu's onLibraryUnload made a bare ``ret``
    (its body is a tail call ``[endbr64] jmp finalizePythonInterpreter``); ``lib`` itself if it has
    no such function (unless ``required``) or returns at once already.

    Raises
    ------
    pptc.errors.UnsupportedEnvironmentError
        The function is not the tail call expected, or (``required``) ``lib`` has none.
    """
    at = symbol_offset(lib, _UNLOAD_HOOK[:-1])
    if at is None:
        if required:
            raise UnsupportedEnvironmentError("pythonfmu's binary has no onLibraryUnload to disable: not the "
                                              "binary pptc knows")
        return lib
    at += len(_ENDBR64) if lib[at:at + len(_ENDBR64)] == _ENDBR64 else 0
    if lib[at] == 0xC3:
        return lib
    if lib[at] != 0xE9:                 # jmp rel32
        raise UnsupportedEnvironmentError("pythonfmu's onLibraryUnload is not the tail call pptc knows how to "
                                          "disable: not the binary pptc knows")
    return lib[:at] + b"\xc3" + lib[at + 1:]


def disable_unload_hook(fmu: Path) -> None:
    """Rewrite the FMU with :func:`without_unload_hook` applied to its ``binaries/*/*.so``."""
    rewrite_libraries(fmu, without_unload_hook)


def rewrite_libraries(fmu: Path, transform) -> list[str]:
    """Rewrite the FMU with ``transform`` (bytes -> bytes) applied to each of its x86-64 ELF libraries
    (``binaries/*/*``; the header is checked first); untouched if it returns every one as it was.
    Returns the binaries it left alone (another platform's), for the caller to say so."""
    others = []

    def apply(name: str, data: bytes) -> bytes:
        if not name.startswith("binaries/") or name.endswith("/"):
            return data
        if is_elf_x86_64(data):
            return transform(data)
        others.append(name)
        return data
    rewrite_members(fmu, apply)
    return others


def rewrite_members(fmu: Path, transform) -> bool:
    """Rewrite the archive with ``transform(name, data) -> data`` applied to every member, each keeping
    its name, date, mode and compression (None: the member is left out); untouched (False) if every
    member comes back as it was. The one rewriter of an archive's members (the builds' patches, the
    exported container's repairs)."""
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    patched = [(info, transform(info.filename, data)) for info, data in members]
    if all(new is old for (_, new), (_, old) in zip(patched, members)):
        return False
    rewritten = fmu.with_name(fmu.name + ".rewrite")
    with zipfile.ZipFile(rewritten, "w") as z:
        for info, data in patched:
            if data is not None:
                z.writestr(info, data)
    rewritten.replace(fmu)
    return True
