"""Prepared gets and sets of fixed variables of one type: the master's per-step calls.

Each :class:`Access` calls an FMI function straight from fmpy's library handle, as a fresh
function pointer without ``argtypes``, with every argument a prebuilt ctypes object (component,
value references, count, value array): ctypes then converts nothing and checks nothing per call
(:func:`pptc.master.fmpy_internals.raw`). Every status is still checked. :meth:`Access.reader`
and :meth:`Access.writer` bind one read or write into a function of no arguments.
"""

from __future__ import annotations

import operator
from typing import Any
from ctypes import _SimpleCData, c_bool, c_char_p, c_double, c_int, c_int32, c_int64, c_size_t, c_uint, c_void_p

from . import fmpy_internals

__all__ = ["Access", "StringAccess", "Access3", "ACCESS3", "GET", "SET", "GET3", "SET3", "TYPES"]

# FMI 2.0 accesses Enumeration variables through the Integer functions
SET = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger", "Boolean": "fmi2SetBoolean", "String": "fmi2SetString",
        "Enumeration": "fmi2SetInteger"}
GET = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Boolean": "fmi2GetBoolean", "String": "fmi2GetString",
        "Enumeration": "fmi2GetInteger"}
CTYPE: dict[str, type[_SimpleCData]] = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p,
                                         "Enumeration": c_int}
TYPES = tuple(GET)
"""The FMI 2.0 variable types the master reads, writes and connects."""


SET3 = {"Real": "fmi3SetFloat64", "Integer": "fmi3SetInt32", "Boolean": "fmi3SetBoolean", "String": "fmi3SetString",
         "Enumeration": "fmi3SetInt64"}
GET3 = {"Real": "fmi3GetFloat64", "Integer": "fmi3GetInt32", "Boolean": "fmi3GetBoolean", "String": "fmi3GetString",
         "Enumeration": "fmi3GetInt64"}
CTYPE3: dict[str, type[_SimpleCData]] = {"Real": c_double, "Integer": c_int32, "Boolean": c_bool, "String": c_char_p,
                                          "Enumeration": c_int64}


class Access:
    """A prepared get or set of fixed variables of one type.

    :meth:`get` and :meth:`set` make one call; :meth:`reader` and :meth:`writer` give the master's
    per-step operations, which move the values between its slots and the FMU with the call's
    arguments bound once (one Python frame per operation)."""

    __slots__ = ("func", "component", "vrs", "n", "values", "name", "owner")

    CONVERTS = False
    """True where :meth:`get`/:meth:`set` convert the values (strings, FMI 3.0 Booleans): then
    :meth:`reader`/:meth:`writer` go through them instead of calling the function directly."""

    def __init__(self, owner, kind: str, type_: str, vrs: list[int]):
        fname = (GET if kind == "get" else SET)[type_]
        self.owner, self.name = owner, fname
        self.func = fmpy_internals.raw(owner.fmu, fname)
        self.component = c_void_p(owner.fmu.component)
        self.n: c_size_t | int = c_size_t(len(vrs))     # FMI 3.0's count is a Python int (Access3)
        self.vrs = (c_uint * len(vrs))(*vrs)
        self.values: Any = (CTYPE[type_] * len(vrs))()       # a ctypes array, read and written by slices

    def arguments(self) -> tuple:
        """The function's arguments, all prepared (the value array last but for FMI 3.0's count)."""
        return self.component, self.vrs, self.n, self.values

    def get(self):
        """Read the variables; returns the ctypes array (index it, do not keep it)."""
        status = self.func(*self.arguments())
        if status > 1:
            self.owner.failed(self.name, status)
        return self.values

    def set(self, values) -> None:
        self.values[:] = values
        status = self.func(*self.arguments())
        if status > 1:
            self.owner.failed(self.name, status)

    def reader(self, vals: list, slots: list[int]):
        """A function of no arguments that reads the variables into ``vals[slots[i]]`` (in order)."""
        a, b = slots[0], slots[0] + len(slots)
        contiguous = slots == list(range(a, b))
        if self.CONVERTS:
            get = self.get
            if contiguous:
                def read():
                    vals[a:b] = get()
            else:
                def read():
                    for s, value in zip(slots, get()):
                        vals[s] = value
            return read
        func, args, values, failed, name = self.func, self.arguments(), self.values, self.owner.failed, self.name
        if contiguous:
            def read():
                status = func(*args)
                if status > 1:
                    failed(name, status)
                vals[a:b] = values
        else:
            def read():
                status = func(*args)
                if status > 1:
                    failed(name, status)
                for s, value in zip(slots, values):
                    vals[s] = value
        return read

    def writer(self, vals: list, slots: list[int]):
        """A function of no arguments that writes ``vals[slots[i]]`` (in order) to the variables."""
        pick = operator.itemgetter(*slots) if len(slots) > 1 else (lambda v, s=slots[0]: (v[s],))
        if self.CONVERTS:
            put = self.set

            def write_converted():
                put(pick(vals))
            return write_converted
        func, args, values, failed, name = self.func, self.arguments(), self.values, self.owner.failed, self.name

        def write():
            values[:] = pick(vals)
            status = func(*args)
            if status > 1:
                failed(name, status)
        return write


class Strings:
    """Strings: read as ``str`` (decoded at once: the FMU's buffer is only valid until its next
    call), written from ``str``; the encoded bytes are kept alive until the next set. Mixed in
    before :class:`Access` (FMI 2.0) or :class:`Access3` (FMI 3.0)."""

    __slots__ = ()
    CONVERTS = True

    def get(self):
        return [b.decode("utf-8", "replace") if b is not None else "" for b in super().get()]  # type: ignore[misc]

    def set(self, values) -> None:
        # a mixin: the class it goes into has the slot _keep and, after it in the MRO, set
        self._keep = [str(v).encode("utf-8") for v in values]     # type: ignore[misc]
        super().set(self._keep)                                   # type: ignore[misc]


class StringAccess(Strings, Access):
    """:class:`Strings` through fmi2GetString/fmi2SetString."""

    __slots__ = ("_keep",)


class Access3(Access):
    """A prepared FMI 3.0 get or set (fmi3GetFloat64 ... take the number of values too)."""

    __slots__ = ()

    def __init__(self, owner, kind: str, type_: str, vrs: list[int]):
        fname = (GET3 if kind == "get" else SET3)[type_]
        self.owner, self.name = owner, fname
        self.func = fmpy_internals.prepared(owner.fmu, fname)
        self.component = owner.fmu.component
        self.n = n = len(vrs)
        self.vrs = (c_uint * n)(*vrs)
        self.values = (CTYPE3[type_] * n)()

    def arguments(self) -> tuple:
        return self.component, self.vrs, self.n, self.values, self.n


class BooleanAccess3(Access3):
    """fmi3Boolean is a C bool: read as 0/1, as FMI 2.0 Booleans are."""

    __slots__ = ()
    CONVERTS = True

    def get(self):
        return [int(b) for b in super().get()]


class StringAccess3(Strings, Access3):
    """:class:`Strings` through fmi3GetString/fmi3SetString."""

    __slots__ = ("_keep",)


ACCESS3 = {"Boolean": BooleanAccess3, "String": StringAccess3}
