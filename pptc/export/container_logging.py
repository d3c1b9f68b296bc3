"""fmpy's container binary, made to answer ``fmi2SetDebugLogging``.

fmpy 0.3.32's container FMU (``fmpy/container_fmu``, a Rust library) implements
``fmi2SetDebugLogging`` as "Function is not implemented.": it prints that line and returns
fmi2Error. FMI 2.0 lets any host call the function in any state after instantiation, and a host
that stops on its error (FMI++ does) refuses the container. The container has no debug log
categories (the FMUs inside log through it whatever the call says), so the answer that keeps the
container's behaviour and follows the standard is fmi2OK. (Upstream: no issue of CATIA-Systems/FMPy
reports it; searched.)

:func:`with_debug_logging_answered` rewrites the function's first instructions after its NULL
check (``sub rsp, 0x28; test rdi, rdi; je ...``, then ``lea rax, [rip + ...]`` that begins the
message) into ``xor eax, eax; add rsp, 0x28; ret``: 7 bytes over 7, the NULL component still fatal.
Only the Linux x86-64 binary is patched, and only the one known by its SHA-256
(:data:`KNOWN_CONTAINERS`), after its ELF header (64-bit, x86-64) and the bytes to change are
checked. Any other binary of the container (fmpy's Windows and macOS ones, or a Linux one of another
fmpy) is left as fmpy built it, and :func:`answer_debug_logging` says so in one warning line naming
the container, the binaries and what they do (docs/interop.md, "Patched binaries").
"""

from __future__ import annotations

import hashlib

from ..fmubuild.unload_hook import is_elf_x86_64, symbol_offset

__all__ = ["with_debug_logging_answered", "answer_debug_logging", "KNOWN_CONTAINERS"]

KNOWN_CONTAINERS = {
    # fmpy 0.3.32, fmpy/container_fmu/binaries/x86_64-linux/container_fmu.so
    "31e6a5a98860f0240ffc6cfe936047e7940abf43cf7c37a9cf99fca6cd2d12f7": "fmpy 0.3.32",
}
"""SHA-256 of fmpy's Linux x86-64 container binary as fmpy ships it -> the release."""

_PROLOGUE = bytes.fromhex("4883ec28" "4885ff" "7447")        # sub rsp,0x28; test rdi,rdi; je +0x47
_LEA_RAX = bytes.fromhex("488d05")                            # lea rax, [rip + disp32]
_ANSWER_ERROR = bytes.fromhex("b803000000" "4883c428" "c3")   # mov eax,3 (fmi2Error); add rsp,0x28; ret
_ANSWER_OK = bytes.fromhex("31c0" "4883c428" "c3")            # xor eax,eax (fmi2OK); add rsp,0x28; ret


def with_debug_logging_answered(lib: bytes) -> bytes:
    """``lib`` with its ``fmi2SetDebugLogging`` returning fmi2OK (see the module docstring), or
    ``lib`` itself when it is not the known container binary (or is patched already)."""
    if not is_elf_x86_64(lib) or hashlib.sha256(lib).hexdigest() not in KNOWN_CONTAINERS:
        return lib
    at = symbol_offset(lib, b"fmi2SetDebugLogging")
    if at is None or lib[at:at + len(_PROLOGUE)] != _PROLOGUE:
        return lib
    body = at + len(_PROLOGUE)
    error_at = lib.find(_ANSWER_ERROR, body, body + 0x50)
    if lib[body:body + len(_LEA_RAX)] != _LEA_RAX or error_at < 0:
        return lib
    return lib[:body] + _ANSWER_OK + lib[body + len(_ANSWER_OK):]


def _answers_already(lib: bytes) -> bool:
    at = symbol_offset(lib, b"fmi2SetDebugLogging")
    body = None if at is None else at + len(_PROLOGUE)
    return body is not None and lib[at:body] == _PROLOGUE and lib[body:body + len(_ANSWER_OK)] == _ANSWER_OK


def answer_debug_logging(binaries: dict, container: str, warn=None) -> dict:
    """``binaries`` (member name -> bytes, the container's ``binaries/*/*``) with the known Linux x86-64
    one patched (:func:`with_debug_logging_answered`); the others come back as they were and, when
    there are any, ``warn`` gets one line naming ``container``, them and the consequence."""
    out, left = {}, []
    for name, data in binaries.items():
        out[name] = with_debug_logging_answered(data)
        if out[name] is data and not (is_elf_x86_64(data) and _answers_already(data)):
            left.append(name)
    if left and warn is not None:
        linux = [name for name in left if is_elf_x86_64(binaries[name])]
        remedy = (f"; this fmpy's Linux binary is not the one pptc knows ({', '.join(KNOWN_CONTAINERS.values())}): "
                  f"pip install {'fmpy==' + next(iter(KNOWN_CONTAINERS.values())).split()[1]}") if linux else ""
        warn(f"{container}: {', '.join(left)} left as fmpy built {'it' if len(left) == 1 else 'them'}: there the "
             f"container answers fmi2SetDebugLogging with fmi2Error, so a host that stops on that error (FMI++) "
             f"refuses it{remedy}")
    return out
