"""The block kernel as native code: compiled once by numba, then linked without importing numba.

numba's import and its first load of a cached function cost a process 0.5..0.8 s (its typing and
lowering registries), against a few milliseconds of loop in a small study and once per worker in a
large one. So the kernel is a C function of plain pointers and sizes (``block``, printed by
:mod:`pptc.batch.block_source`, its arrays made with numba's ``carray``): the first process that
needs a configuration compiles it with numba (a ``cfunc``, optimised but never run through numba's
JIT) and writes its machine code as an object file beside the module in the kernel cache, under
the module's name and the host CPU's (``<module>.<cpu key>.o``, with ``.json``: the symbol,
``W_ROWS``, ``STARTS`` and the object's hash, checked before the link, as LLVM links whatever bytes
it is given). That process and every later one link the object with llvmlite alone (numba's
dependency: its import and the link take about 0.1 s) and call it through ctypes
(:class:`NativeBlock`); where the link fails, numba's own JIT of the same function runs.

The object is emitted from numba's optimised LLVM module by numba's own target machine, with IEEE
semantics (no ``fastmath``), so it gives the same bits as numba's JIT (``tests/test_block_kernel.py``
compares the two). The kernel never raises (``error_model='numpy'``, no bounds checks), so the C
wrapper's error path, which calls numba's runtime, is never taken; those runtime symbols are bound
to a function that does nothing, for the link alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .block_source import BLOCK_KINDS

__all__ = ["NativeBlock", "load_native", "compile_native", "host_key", "native_files", "native_damage"]

_RUNTIME = ("NRT_Free", "NRT_MemInfo_call_dtor", "numba_do_raise", "numba_gil_ensure", "numba_gil_release",
            "numba_runtime_build_excinfo_struct", "numba_unpickle")
"""numba runtime functions the wrapper's error path names (never called: the kernel does not raise)."""

_NOTHING = ctypes.CFUNCTYPE(None)(lambda: None)

_CTYPES: dict[str, list] = {"i": [ctypes.c_int64], "d": [ctypes.c_double], "b": [ctypes.c_int64], "f1": [ctypes.c_void_p] + [ctypes.c_int64],
           "f2": [ctypes.c_void_p] + [ctypes.c_int64] * 2, "f3": [ctypes.c_void_p] + [ctypes.c_int64] * 3,
           "i1": [ctypes.c_void_p] + [ctypes.c_int64]}


def _llvm():
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    return llvm


@functools.lru_cache(maxsize=1)
def host_key() -> str:
    """The host CPU's name and features, hashed: an object file runs on the CPU it was made for."""
    llvm = _llvm()
    return hashlib.sha256(f"{llvm.get_host_cpu_name()} {llvm.get_host_cpu_features().flatten()}".encode()
                          ).hexdigest()[:12]


def _paths(folder: Path, name: str) -> tuple[Path, Path]:
    """``<name>.<cpu key>.o`` and ``.json``."""
    return folder / f"{name}.{host_key()}.o", folder / f"{name}.{host_key()}.json"


def native_files(folder: Path, name: str) -> tuple[Path, Path]:
    """The object file of module ``name`` in ``folder`` for this CPU, and its ``.json``."""
    return _paths(folder, name)


def native_damage(folder: Path, name: str) -> str | None:
    """Why the object file of module ``name`` (and its ``.json``) cannot be what
    :func:`compile_native` wrote, or None: both sound, or no ``.json`` yet (none written, or the
    object written and its ``.json`` not yet: :func:`compile_native` writes the ``.json`` last).

    Parameters
    ----------
    folder : Path
        The kernel cache folder.
    name : str
        The kernel module's name.

    Returns
    -------
    str or None
        A short reason (``"... is empty"``, ``"... is not its .json's object"``), or None.
    """
    obj_path, meta_path = _paths(folder, name)
    try:
        text = meta_path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"{meta_path.name} cannot be read ({exc.strerror or exc})"
    try:
        meta = json.loads(text)
        if not (isinstance(meta, dict) and isinstance(meta.get("sha256"), str) and isinstance(meta.get("symbol"), str)
                and isinstance(meta.get("W_ROWS"), int) and isinstance(meta.get("STARTS"), list)):
            raise ValueError("not the kernel's description")
    except ValueError:
        return f"{meta_path.name} is " + ("empty" if not text else "not the kernel's description")
    try:
        data = obj_path.read_bytes()
    except OSError:
        return f"{obj_path.name} is missing beside its .json"
    if hashlib.sha256(data).hexdigest() != meta["sha256"]:
        return f"{obj_path.name} is " + ("empty" if not data else "not the object its .json describes")
    return None


class NativeBlock:
    """The kernel module's interface (``block``, ``W_ROWS``, ``STARTS``) over the native function."""

    def __init__(self, address: int, meta: dict, engine) -> None:
        self._engine = engine                  # keeps the linked code alive
        kinds = [kind for _, kind in BLOCK_KINDS]
        self._kinds = kinds
        self._function = ctypes.CFUNCTYPE(None, *[t for kind in kinds for t in _CTYPES[kind]])(address)
        self.W_ROWS = int(meta["W_ROWS"])
        self.STARTS = tuple(tuple(s) for s in meta["STARTS"])

    def block(self, *args) -> None:
        """``block(<BLOCK_ARGUMENTS>)`` with numpy arrays (C-contiguous, float64 or int64), as numba's."""
        flat: list = []
        for kind, value in zip(self._kinds, args):
            if kind in ("i", "b"):
                flat.append(int(value))
            elif kind == "d":
                flat.append(float(value))
            else:
                if not value.flags.c_contiguous or value.dtype != (np.int64 if kind == "i1" else np.float64):
                    raise ValueError(f"block: an array of kind {kind} must be C-contiguous of its dtype")
                flat += [value.ctypes.data, *value.shape]
        self._function(*flat)


def load_native(folder: Path, name: str):
    """The :class:`NativeBlock` of module ``name`` from its object file, or None (none, or it does not link)."""
    obj_path, meta_path = _paths(folder, name)
    try:
        meta = json.loads(meta_path.read_text())
        data = obj_path.read_bytes()
        if hashlib.sha256(data).hexdigest() != meta["sha256"]:     # LLVM does not check what it links
            return None
        llvm = _llvm()
        for symbol in _RUNTIME:
            llvm.add_symbol(symbol, ctypes.cast(_NOTHING, ctypes.c_void_p).value)
        llvm.load_library_permanently(ctypes.util.find_library("m"))
        machine = llvm.Target.from_default_triple().create_target_machine()
        engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), machine)
        engine.add_object_file(llvm.ObjectFileRef.from_data(data))
        engine.finalize_object()
        address = engine.get_function_address(meta["symbol"])
    except Exception:  # noqa: BLE001 - no object yet, or one this llvmlite cannot link: numba's path
        return None
    return NativeBlock(address, meta, engine) if address else None


def _signature():
    """The C signature of ``block`` (:func:`pptc.batch.block_source.c_parameters`)."""
    from numba import types

    scalar = {"i": types.int64, "d": types.float64, "b": types.int64}
    out: list = []
    for _, kind in BLOCK_KINDS:
        if kind in scalar:
            out.append(scalar[kind])
        else:
            out += [types.CPointer(types.int64 if kind == "i1" else types.float64)] + [types.int64] * int(kind[1])
    return types.void(*out)


def compile_native(folder: Path, name: str, module):
    """Compile ``module.block`` with numba as a C function, write its object file (and ``.json``) and
    link it (:func:`load_native`); where the link fails, numba's own JIT of the same function."""
    from numba.core import sigutils
    from numba.core.ccallback import CFunc
    from numba.core.compiler_lock import global_compiler_lock

    function = CFunc(module.block, sigutils.normalize_signature(_signature()), locals={},
                     options={"error_model": "numpy"})
    with global_compiler_lock:
        compiled = function._compile_uncached()  # type: ignore[attr-defined]  # numba's, compiled and optimised
        library = compiled.library
        library._ensure_finalized()
    symbol = compiled.fndesc.llvm_cfunc_wrapper_name
    meta = {"symbol": symbol, "W_ROWS": module.W_ROWS, "STARTS": [list(s) for s in module.STARTS]}
    try:
        obj = library.codegen._tm.emit_object(library._final_module)
        meta["sha256"] = hashlib.sha256(obj).hexdigest()
        obj_path, meta_path = _paths(folder, name)
        for path, data in ((obj_path, obj), (meta_path, json.dumps(meta).encode())):
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_bytes(data)
            os.replace(tmp, path)
    except OSError:
        pass
    native = load_native(folder, name)
    if native is not None:
        return native
    with global_compiler_lock:
        return NativeBlock(library.get_pointer_to_function(symbol), meta, library)
