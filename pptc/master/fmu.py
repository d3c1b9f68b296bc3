"""One FMU instance through fmpy: model description, lifecycle, fast batched access.

The hot path (get/set of a fixed list of value references, doStep) calls the
FMI 2.0 functions straight from fmpy's library handle, as fresh function
pointers without ``argtypes``, with every argument a prebuilt ctypes object
(component, value references, count, value array; doStep's time and step in
reused ``c_double``): ctypes then converts nothing and checks nothing per call
(:func:`_raw_function`); for a pythonfmu FMU, which takes the GIL itself, without releasing the
GIL. Every status is still checked.

:class:`FmuInstance` is an FMI 2.0 co-simulation instance (fmpy's FMU2Slave),
:class:`Fmu3Instance` an FMI 3.0 one (FMU3Slave; fmpy's prepared calls, no raw pointers);
:func:`instance_class` picks one for a model description. The master works with the FMI 2.0 type
names: :func:`load_model_description` gives FMI 3.0 variables the name of their FMI 2.0
counterpart in ``type`` (Float64 -> Real, Int32 -> Integer; Boolean, String, Enumeration as they
are), so that connections between FMI 2.0 and 3.0 FMUs type-check; other FMI 3.0 types (Float32,
Int8 ... UInt64, Binary, Clock) keep their name and are refused where they would be read or written.
"""

from __future__ import annotations

import operator
import shutil
from ctypes import byref, c_bool, c_char_p, c_double, c_int, c_int32, c_int64, c_size_t, c_uint, c_void_p
from pathlib import Path

from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

from . import fmpy_internals
from .archive import check_fmu_archive, extract_fmu, remove_extraction
from ..errors import ConfigurationError, FmuCallError
from .names import hint as closest_hint
from .fmilog import FmuLog
from .termination import FmuTerminated

__all__ = ["FmuInstance", "Fmu3Instance", "instance_class", "load_model_description", "start_time_problem"]

# FMI 2.0 accesses Enumeration variables through the Integer functions
_SET = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger", "Boolean": "fmi2SetBoolean", "String": "fmi2SetString",
        "Enumeration": "fmi2SetInteger"}
_GET = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Boolean": "fmi2GetBoolean", "String": "fmi2GetString",
        "Enumeration": "fmi2GetInteger"}
_CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p, "Enumeration": c_int}
TYPES = tuple(_GET)
"""The FMI 2.0 variable types the master reads, writes and connects."""
DISCARD, FATAL = 2, 4
FMI2_TERMINATED, FMI2_LAST_SUCCESSFUL_TIME = 3, 2       # fmi2StatusKind


_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
               "Enumeration": "Enumeration"}
"""FMI 3.0 type -> the FMI 2.0 type name the master uses for it."""


def load_model_description(path: Path):
    """Check the archive (see :mod:`pptc.master.archive`) and return its model description.

    FMI 3.0: each variable's ``type`` becomes its FMI 2.0 counterpart's name (see the module's
    docstring)."""
    md = check_fmu_archive(Path(path))
    if md.fmiVersion.startswith("3."):
        for v in md.modelVariables:
            v.type = _FMI3_TYPES.get(v.type, v.type)
    return md


def instance_class(md):
    """:class:`Fmu3Instance` for an FMI 3.0 model description, else :class:`FmuInstance`."""
    return Fmu3Instance if md.fmiVersion.startswith("3.") else FmuInstance


PYTHONFMU = "PythonFMU"
"""generationTool prefix of pythonfmu's FMUs (and pythonfmu3's): their functions run Python code of this
interpreter, taking the GIL in the calling thread."""


def _raw_function(owner: "FmuInstance", fname: str):
    """``fname`` from the FMU's shared library without ``argtypes`` (:func:`pptc.master.fmpy_internals.raw`),
    called with the GIL held for a pythonfmu FMU (:attr:`FmuInstance.runs_python`)."""
    return fmpy_internals.raw(owner.fmu, fname, keep_gil=owner.runs_python)


class _Access:
    """A prepared get or set of fixed variables of one type.

    :meth:`get` and :meth:`set` make one call; :meth:`reader` and :meth:`writer` give the master's
    per-step operations, which move the values between its slots and the FMU with the call's
    arguments bound once (one Python frame per operation)."""

    __slots__ = ("func", "component", "vrs", "n", "values", "name", "owner")

    CONVERTS = False
    """True where :meth:`get`/:meth:`set` convert the values (strings, FMI 3.0 Booleans): then
    :meth:`reader`/:meth:`writer` go through them instead of calling the function directly."""

    def __init__(self, owner: "FmuInstance", kind: str, type_: str, vrs: list[int]):
        fname = (_GET if kind == "get" else _SET)[type_]
        self.owner, self.name = owner, fname
        self.func = _raw_function(owner, fname)
        self.component = c_void_p(owner.fmu.component)
        self.n = c_size_t(len(vrs))
        self.vrs = (c_uint * len(vrs))(*vrs)
        self.values = (_CTYPE[type_] * len(vrs))()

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

            def write():
                put(pick(vals))
            return write
        func, args, values, failed, name = self.func, self.arguments(), self.values, self.owner.failed, self.name

        def write():
            values[:] = pick(vals)
            status = func(*args)
            if status > 1:
                failed(name, status)
        return write


class _Strings:
    """Strings: read as ``str`` (decoded at once: the FMU's buffer is only valid until its next
    call), written from ``str``; the encoded bytes are kept alive until the next set. Mixed in
    before :class:`_Access` (FMI 2.0) or :class:`_Access3` (FMI 3.0)."""

    __slots__ = ()
    CONVERTS = True

    def get(self):
        return [b.decode("utf-8", "replace") if b is not None else "" for b in super().get()]

    def set(self, values) -> None:
        self._keep = [str(v).encode("utf-8") for v in values]
        super().set(self._keep)


class _StringAccess(_Strings, _Access):
    """:class:`_Strings` through fmi2GetString/fmi2SetString."""

    __slots__ = ("_keep",)


class FmuInstance:
    """An extracted, instantiated FMU (logging on: pythonfmu FMUs log nothing otherwise)."""

    CLEANUP = ("fmi2Terminate", "fmi2FreeInstance")
    """The FMI functions :meth:`close` calls, by name (for the messages)."""

    def __init__(self, name: str, path: Path, log: FmuLog, model_description=None) -> None:
        self.name, self.path, self.log = name, Path(path), log
        self.md = model_description or load_model_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.fatal = False
        self.time = None
        # the FMU runs Python in this interpreter (pythonfmu): its per-step calls keep the GIL
        self.runs_python = (self.md.generationTool or "").startswith(PYTHONFMU)
        self.dir = extract_fmu(self.path)     # a pptc-fmu-<pid>-* folder (removed if extraction fails)
        try:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
            self._instantiated = False
            self._call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=log.callbacks(), loggingOn=True))
            self._instantiated = True
            self._do_step = _raw_function(self, "fmi2DoStep")
            self._component = c_void_p(self.fmu.component)
            self._t, self._h, self._no_set_state = c_double(), c_double(), c_int(1)
        except BaseException:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise

    # -- errors ---------------------------------------------------------------------------
    def failed(self, function: str, status: int):
        if status >= FATAL:
            self.fatal = True
        raise FmuCallError(self.name, function, status, self.time, [r.message for r in self.log.errors(self.name)])

    def _call(self, function: str, call):
        from fmpy.fmi1 import FMICallException

        try:
            return call()
        except FMICallException as exc:
            self.failed(function, exc.status)
        except Exception as exc:  # fmpy raises plain exceptions when instantiation returns NULL
            self.fatal = True
            msgs = [r.message for r in self.log.errors(self.name)]
            raise FmuCallError(self.name, function, FATAL, self.time, msgs or [str(exc)]) from None

    # -- variables ------------------------------------------------------------------------
    def variable(self, name: str):
        try:
            return self.variables[name]
        except KeyError:
            hint = closest_hint(name, list(self.variables))
            raise ConfigurationError(f"instance {self.name} ({self.path.name}) has no variable {name!r}{hint}") \
                from None

    def access(self, kind: str, names: list[str]) -> list[_Access]:
        """Prepared accessors for ``names``, one per variable type, in first-seen type order."""
        by_type: dict[str, list[int]] = {}
        for n in names:
            v = self.variable(n)
            if v.type not in _GET:
                raise ConfigurationError(f"{self.name}.{n}: variables of type {v.type} are not supported")
            by_type.setdefault(v.type, []).append(v.valueReference)
        return [(_StringAccess if t == "String" else _Access)(self, kind, t, vrs) for t, vrs in by_type.items()]

    def set_values(self, values: dict) -> None:
        """Set variables by name (any supported type), one batched call per type."""
        by_type: dict[str, list] = {}
        for name in values:
            by_type.setdefault(self.variable(name).type, []).append(name)
        for names in by_type.values():
            (acc,) = self.access("set", names)
            acc.set([values[n] for n in names])

    # -- lifecycle ------------------------------------------------------------------------
    def setup(self, start: float, stop: float) -> None:
        self.time = start
        self._call("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start, stopTime=stop))

    def enter_initialization(self) -> None:
        self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def exit_initialization(self) -> None:
        self._call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        self._t.value, self._h.value = t, h
        status = self._do_step(self._component, self._t, self._h, self._no_set_state)
        if status > 1:
            self._step_failed(status, t, h)

    def stepper(self, h: float):
        """:meth:`do_step` with a fixed step ``h``, as a function of ``t`` (the master's per-step call;
        its arguments bound once)."""
        do_step, component, t_arg, h_arg, no_set_state = (self._do_step, self._component, c_double(), c_double(h),
                                                          self._no_set_state)
        failed = self._step_failed

        def step(t):
            self.time = t_arg.value = t
            status = do_step(component, t_arg, h_arg, no_set_state)
            if status > 1:
                failed(status, t, h)
        return step

    def _step_failed(self, status: int, t: float, h: float):
        """doStep returned ``status`` > fmi2Warning: the run ends (:class:`FmuTerminated`) or fails."""
        if status == DISCARD and self._terminate_requested():
            raise FmuTerminated(self.name, t, self._last_successful_time(t + h))
        self.failed("fmi2DoStep", status)

    def mark_log(self) -> None:
        """Remember where the log stands (at the start of a run, see :meth:`_terminate_requested`)."""
        self._log_mark = len(self.log.records)

    def _errors_since_mark(self) -> bool:
        """Has this instance logged at level error or fatal since :meth:`mark_log`?"""
        mark = getattr(self, "_log_mark", 0)
        return any(r.status >= 3 and r.instance == self.name for r in self.log.records[mark:])

    def _terminate_requested(self) -> bool:
        """After a discard: did the FMU ask to end the simulation, as a normal end?

        fmi2GetBooleanStatus(fmi2Terminated) must say true, and the instance must have logged
        nothing at level error or fatal since the run started: pythonfmu 0.7.0 answers true after
        every discard (a ``do_step`` that returns False), including the project's controller
        refusing a step with an error message, which stays a failure. An FMU that cannot answer
        (status other than ok) did not ask."""
        if self._errors_since_mark():
            return False
        flag, logged = c_int(0), len(self.log.records)
        try:
            status = fmpy_internals.prepared(self.fmu, "fmi2GetBooleanStatus")(self.fmu.component, FMI2_TERMINATED, byref(flag))
        except (KeyError, OSError):
            return False
        if status != 0:     # what it logged about our inquiry is not the reason for its discard
            del self.log.records[logged:]
        return status == 0 and bool(flag.value)

    def _last_successful_time(self, otherwise: float) -> float:
        value = c_double(otherwise)
        try:
            status = fmpy_internals.prepared(self.fmu, "fmi2GetRealStatus")(self.fmu.component, FMI2_LAST_SUCCESSFUL_TIME,
                                                              byref(value))
        except (KeyError, OSError):
            return otherwise
        return value.value if status == 0 and value.value == value.value else otherwise

    def close(self) -> list[str]:
        """Terminate and free (not after a fatal status: FMI forbids any further call) and
        remove the extracted folder. Returns problems met, never raises."""
        problems = []
        try:
            if self._instantiated and not self.fatal:
                for fname, call in zip(self.CLEANUP, (self.fmu.terminate, self.fmu.freeInstance)):
                    try:
                        call()
                    except Exception as exc:  # noqa: BLE001 - cleanup goes on: free even if terminate failed
                        problems.append(f"{self.name}: {fname}: {exc}")
        finally:
            remove_extraction(self.dir)         # in the background (pptc.master.archive)
        return problems


# -- FMI 3.0 ----------------------------------------------------------------------------------
_SET3 = {"Real": "fmi3SetFloat64", "Integer": "fmi3SetInt32", "Boolean": "fmi3SetBoolean", "String": "fmi3SetString",
         "Enumeration": "fmi3SetInt64"}
_GET3 = {"Real": "fmi3GetFloat64", "Integer": "fmi3GetInt32", "Boolean": "fmi3GetBoolean", "String": "fmi3GetString",
         "Enumeration": "fmi3GetInt64"}
_CTYPE3 = {"Real": c_double, "Integer": c_int32, "Boolean": c_bool, "String": c_char_p, "Enumeration": c_int64}


class _Access3(_Access):
    """A prepared FMI 3.0 get or set (fmi3GetFloat64 ... take the number of values too)."""

    __slots__ = ()

    def __init__(self, owner: "Fmu3Instance", kind: str, type_: str, vrs: list[int]):
        fname = (_GET3 if kind == "get" else _SET3)[type_]
        self.owner, self.name = owner, fname
        self.func = fmpy_internals.prepared(owner.fmu, fname)
        self.component = owner.fmu.component
        self.n = len(vrs)
        self.vrs = (c_uint * self.n)(*vrs)
        self.values = (_CTYPE3[type_] * self.n)()

    def arguments(self) -> tuple:
        return self.component, self.vrs, self.n, self.values, self.n


class _BooleanAccess3(_Access3):
    """fmi3Boolean is a C bool: read as 0/1, as FMI 2.0 Booleans are."""

    __slots__ = ()
    CONVERTS = True

    def get(self):
        return [int(b) for b in super().get()]


class _StringAccess3(_Strings, _Access3):
    """:class:`_Strings` through fmi3GetString/fmi3SetString."""

    __slots__ = ("_keep",)


_ACCESS3 = {"Boolean": _BooleanAccess3, "String": _StringAccess3}

PYTHONFMU3 = "PythonFMU3"
"""generationTool prefix of pythonfmu3's FMUs: their fmi3EnterInitializationMode ignores startTime (0.3.4)."""


def start_time_problem(name: str, path: Path, md, start: float) -> str | None:
    """Why instance ``name`` of ``path`` cannot start at ``start`` (a pythonfmu3 FMU only starts at 0), or None."""
    if start != 0 and md.fmiVersion.startswith("3.") and (md.generationTool or "").startswith(PYTHONFMU3):
        return (f"must be 0 with instance {name} ({Path(path).name}), got {start:g}: an FMI 3.0 FMU made by "
                f"{md.generationTool} starts at t = 0 whatever the start time (or use its FMI 2.0 version)")
    return None


class Fmu3Instance(FmuInstance):
    """An extracted, instantiated FMI 3.0 co-simulation FMU (fmpy's FMU3Slave), logging on.

    The same interface as :class:`FmuInstance`: fmi3EnterInitializationMode takes the start and
    stop time given to :meth:`setup`. A step that returns fmi3Discard with terminateSimulation
    true, from an instance that logged no error since the run started, ends the run normally
    (:class:`FmuTerminated`, at the step's lastSuccessfulTime), as fmi2Terminated does for
    :class:`FmuInstance`. An FMU generated by pythonfmu3 starts at t = 0 whatever it is told
    (pythonfmu3 0.3.4 drops fmi3EnterInitializationMode's startTime), so :meth:`setup` refuses
    another start time for it.
    """

    CLEANUP = ("fmi3Terminate", "fmi3FreeInstance")

    def __init__(self, name: str, path: Path, log: FmuLog, model_description=None) -> None:
        self.name, self.path, self.log = name, Path(path), log
        self.md = model_description or load_model_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.fatal = False
        self.time = self._stop = None
        self.dir = extract_fmu(self.path)
        try:
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
            self._instantiated = False

            def log_message(env, status, category, message, _log=log._log, _name=name):   # FMI 3.0 logger
                _log(env, _name, status, category, message)

            self._call("fmi3InstantiateCoSimulation",
                       lambda: self.fmu.instantiate(loggingOn=True, logMessage=log_message))
            self._instantiated = True
            self._do_step = fmpy_internals.prepared(self.fmu, "fmi3DoStep")
            # fmi3DoStep's outputs: eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            self._flags = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
            self._flag_refs = tuple(byref(f) for f in self._flags)
        except BaseException:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise

    def access(self, kind: str, names: list[str]) -> list[_Access3]:
        """Prepared accessors for ``names``, one per variable type, in first-seen type order."""
        by_type: dict[str, list[int]] = {}
        for n in names:
            v = self.variable(n)
            if v.type not in _GET3 or v.causality == "independent":
                raise ConfigurationError(f"{self.name}.{n}: variables of type {v.type}"
                                         f"{' (the independent variable)' if v.causality == 'independent' else ''}"
                                         f" are not supported")
            by_type.setdefault(v.type, []).append(v.valueReference)
        return [_ACCESS3.get(t, _Access3)(self, kind, t, vrs) for t, vrs in by_type.items()]

    def setup(self, start: float, stop: float) -> None:
        problem = start_time_problem(self.name, self.path, self.md, start)
        if problem:
            raise ConfigurationError(problem, "experiment.start")
        self.time, self._stop = start, stop

    def enter_initialization(self) -> None:
        self._call("fmi3EnterInitializationMode",
                   lambda: self.fmu.enterInitializationMode(startTime=self.time, stopTime=self._stop))

    def exit_initialization(self) -> None:
        self._call("fmi3ExitInitializationMode", self.fmu.exitInitializationMode)

    def stepper(self, h: float):
        return lambda t: self.do_step(t, h)

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        status = self._do_step(self.fmu.component, t, h, True, *self._flag_refs)
        if status > 1:
            if status == DISCARD and self._flags[1].value and not self._errors_since_mark():
                last = self._flags[3].value
                raise FmuTerminated(self.name, t, last if last == last else t + h)
            self.failed("fmi3DoStep", status)

