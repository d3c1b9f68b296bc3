"""An FMU's shared library, looked at before it is loaded, and a loader's failure told in one line.

The archive check (:mod:`pptc.master.archive`) knows a binary by its magic number only. A library
can pass it and still not be loadable: another ELF class (a 32-bit build), another machine, or a
file cut short. The loader refuses the first ones with a reason; a truncated one it may map
anyway, and the process then dies of SIGBUS on the first page that is not there. So before
loading, :func:`library_problem` reads the ELF header and the program headers of a Linux library
and checks that it is a 64-bit little-endian x86-64 shared object whose loaded segments all lie
inside the file; :class:`LibraryLoadError` is the run error either gives (the instance, the
binary inside the FMU, the reason).
"""

from __future__ import annotations

import os
import struct

from ..errors import FmuCallError

__all__ = ["library_problem", "LibraryLoadError", "loader_reason"]

_ELF_HEADER = 64            # bytes of an ELF64 header
_PT_LOAD = 1
_CLASSES = {1: "32-bit (ELFCLASS32)", 2: "64-bit (ELFCLASS64)"}
_TYPES = {1: "a relocatable object", 2: "an executable", 3: "a shared object", 4: "a core file"}
_EM_X86_64 = 62


def library_problem(path) -> str | None:
    """Why the Linux x86-64 shared library ``path`` cannot be loaded, or None when it looks loadable.

    Checked: the ELF magic, class (64-bit), byte order (little-endian), machine (x86-64), type
    (shared object), that the program header table lies inside the file and that every loadable
    segment (``PT_LOAD``) does too (a truncated file fails here instead of at its first page).

    Parameters
    ----------
    path : str or path-like
        The library, as extracted.

    Returns
    -------
    str or None
        One phrase ("wrong ELF class: 32-bit (ELFCLASS32), not 64-bit ..."), or None.
    """
    try:
        size = os.stat(path).st_size
        with open(path, "rb") as f:
            head = f.read(_ELF_HEADER)
            problem = _header_problem(head, size)
            if problem is not None:
                return problem
            phoff, phentsize, phnum = _program_table(head)
            f.seek(phoff)
            table = f.read(phentsize * phnum)
    except OSError as exc:
        return f"cannot read it: {exc.strerror or exc}"
    return _segments_problem(table, phentsize, phnum, size)


def _header_problem(head: bytes, size: int) -> str | None:
    if not head.startswith(b"\x7fELF"):
        return "not an ELF file"
    if len(head) < 16:
        return f"truncated: {size} bytes, not even an ELF identification"
    if head[4] != 2:
        return f"wrong ELF class: {_CLASSES.get(head[4], f'class {head[4]}')}, not 64-bit (ELFCLASS64)"
    if head[5] != 1:
        return "wrong byte order: big-endian, not little-endian"
    if len(head) < _ELF_HEADER:
        return f"truncated: {size} bytes, shorter than an ELF header ({_ELF_HEADER} bytes)"
    e_type, machine = struct.unpack_from("<HH", head, 16)
    if machine != _EM_X86_64:
        return f"built for another machine (ELF machine {machine}), not x86-64 ({_EM_X86_64})"
    if e_type != 3:
        return f"{_TYPES.get(e_type, f'ELF type {e_type}')}, not a shared object"
    phoff, phentsize, phnum = _program_table(head)
    if phnum == 0 or phentsize < 56:
        return "no program headers: nothing to load"
    if phoff + phentsize * phnum > size:
        return f"truncated: {size} bytes, its program headers end at byte {phoff + phentsize * phnum}"
    return None


def _program_table(head: bytes) -> tuple[int, int, int]:
    """(offset, entry size, entries) of the program header table of an ELF64 header."""
    (phoff,) = struct.unpack_from("<Q", head, 32)
    phentsize, phnum = struct.unpack_from("<HH", head, 54)
    return phoff, phentsize, phnum


def _segments_problem(table: bytes, phentsize: int, phnum: int, size: int) -> str | None:
    """Every loadable segment inside the file (``p_offset + p_filesz <= size``)."""
    end = 0
    for i in range(phnum):
        p_type, _flags, p_offset, _vaddr, _paddr, p_filesz = struct.unpack_from("<IIQQQQ", table, i * phentsize)
        if p_type == _PT_LOAD:
            end = max(end, p_offset + p_filesz)
    if end > size:
        return f"truncated: {size} bytes, its loadable segments need {end}"
    return None


def loader_reason(exc: BaseException, library) -> str:
    """The loader's own reason from the exception fmpy raises (``Failed to load shared library
    PATH. PATH: REASON``), without the extracted path: one line."""
    cause = exc.__cause__ or exc.__context__
    text = str(cause if isinstance(cause, OSError) else exc)
    for prefix in (f"Failed to load shared library {library}.", f"{library}:"):
        text = text.strip()
        if text.startswith(prefix):
            text = text[len(prefix):]
    text = " ".join(text.replace(str(library), "the library").split())
    return text or type(exc).__name__


class LibraryLoadError(FmuCallError):
    """An instance whose shared library cannot be loaded (status ``error`` in summary.json, a
    failure before initialization): ``instance: cannot load binaries/.../X.so from FMU: reason``.

    Parameters
    ----------
    instance : str
    function : str
        The instantiation it was for (``fmi2Instantiate``, ``fmi3InstantiateCoSimulation``).
    binary : str
        The library's path inside the FMU archive.
    fmu : str
        The FMU file.
    reason : str
        What the check or the loader said.
    """

    def __init__(self, instance: str, function: str, binary: str, fmu: str, reason: str) -> None:
        super().__init__(instance, function, 4, None, [reason])
        self.binary, self.fmu_file = binary, fmu
        self.problem = f"{instance}: cannot load {binary} of {fmu}: {reason}"
        self.args = (self.problem,)
