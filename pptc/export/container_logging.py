"""fmpy's container binary, made to answer ``fmi2SetDebugLogging`` (issue 25.6).

fmpy 0.3.32's container FMU (``fmpy/container_fmu``, a Rust library) implements
``fmi2SetDebugLogging`` as "Function is not implemented.": it prints that line and returns
fmi2Error. FMI 2.0 lets any host call the function in any state after instantiation, and a host
that stops on its error (FMI++ does) refuses the container. The container has no debug log
categories (the FMUs inside log through it whatever the call says), so the answer that keeps the
container's behaviour and follows the standard is fmi2OK.

:func:`with_debug_logging_answered` rewrites the function's first instructions after its NULL
check (``sub rsp, 0x28; test rdi, rdi; je ...``, then ``lea rax, [rip + ...]`` that begins the
message) into ``xor eax, eax; add rsp, 0x28; ret``: 7 bytes over 7, the NULL component still fatal.
It checks those bytes and the fmi2Error it returns before it changes anything; a library that is
not that code is left as it is (the container then answers as fmpy built it).
"""

from __future__ import annotations

from ..fmubuild.unload_hook import symbol_offset

__all__ = ["with_debug_logging_answered"]

_PROLOGUE = bytes.fromhex("4883ec28" "4885ff" "7447")        # sub rsp,0x28; test rdi,rdi; je +0x47
_LEA_RAX = bytes.fromhex("488d05")                            # lea rax, [rip + disp32]
_ANSWER_ERROR = bytes.fromhex("b803000000" "4883c428" "c3")   # mov eax,3 (fmi2Error); add rsp,0x28; ret
_ANSWER_OK = bytes.fromhex("31c0" "4883c428" "c3")            # xor eax,eax (fmi2OK); add rsp,0x28; ret


def with_debug_logging_answered(lib: bytes) -> bytes:
    """``lib`` with its ``fmi2SetDebugLogging`` returning fmi2OK (see the module docstring), or
    ``lib`` itself when it is not fmpy's container code as known."""
    at = symbol_offset(lib, b"fmi2SetDebugLogging")
    if at is None or lib[at:at + len(_PROLOGUE)] != _PROLOGUE:
        return lib
    body = at + len(_PROLOGUE)
    if lib[body:body + len(_ANSWER_OK)] == _ANSWER_OK:
        return lib                                            # done before
    error_at = lib.find(_ANSWER_ERROR, body, body + 0x50)
    if lib[body:body + len(_LEA_RAX)] != _LEA_RAX or error_at < 0:
        return lib
    return lib[:body] + _ANSWER_OK + lib[body + len(_ANSWER_OK):]
