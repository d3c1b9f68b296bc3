"""One FMU instance through fmpy: model description, lifecycle, fast batched access.

The hot path (get/set of a fixed list of value references, doStep) calls the
FMI functions that fmpy has loaded with preallocated ctypes arrays, avoiding
fmpy's per-call array allocation; every status is still checked.
"""

from __future__ import annotations

import shutil
from ctypes import byref, c_char_p, c_double, c_int, c_uint
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

from .archive import check_fmu_archive, extract_fmu
from .errors import ConfigurationError, FmuCallError, FmuTerminated
from .names import hint as closest_hint
from .fmilog import FmuLog

__all__ = ["FmuInstance", "load_model_description"]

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


def load_model_description(path: Path):
    """Check the archive (see :mod:`pptc.master.archive`) and return its model description."""
    return check_fmu_archive(Path(path))


class _Access:
    """A prepared get or set of fixed variables of one type."""

    __slots__ = ("func", "component", "vrs", "n", "values", "name", "owner")

    def __init__(self, owner: "FmuInstance", kind: str, type_: str, vrs: list[int]):
        fname = (_GET if kind == "get" else _SET)[type_]
        self.owner, self.name = owner, fname
        self.func = owner.fmu._functions[fname]
        self.component = owner.fmu.component
        self.n = len(vrs)
        self.vrs = (c_uint * self.n)(*vrs)
        self.values = (_CTYPE[type_] * self.n)()

    def get(self):
        """Read the variables; returns the ctypes array (index it, do not keep it)."""
        status = self.func(self.component, self.vrs, self.n, self.values)
        if status > 1:
            self.owner.failed(self.name, status)
        return self.values

    def set(self, values) -> None:
        self.values[:] = values
        status = self.func(self.component, self.vrs, self.n, self.values)
        if status > 1:
            self.owner.failed(self.name, status)


class _StringAccess(_Access):
    """Strings: read as ``str`` (decoded at once: the FMU's buffer is only valid until its next
    call), written from ``str``; the encoded bytes are kept alive until the next set."""

    __slots__ = ("_keep",)

    def get(self):
        return [b.decode("utf-8", "replace") if b is not None else "" for b in super().get()]

    def set(self, values) -> None:
        self._keep = [str(v).encode("utf-8") for v in values]
        super().set(self._keep)


class FmuInstance:
    """An extracted, instantiated FMU (logging on: pythonfmu FMUs log nothing otherwise)."""

    def __init__(self, name: str, path: Path, log: FmuLog, model_description=None) -> None:
        self.name, self.path, self.log = name, Path(path), log
        self.md = model_description or load_model_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.fatal = False
        self.time = None
        self.dir = extract_fmu(self.path)     # a pptc-fmu-<pid>-* folder (removed if extraction fails)
        try:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
            self._instantiated = False
            self._call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=log.callbacks(), loggingOn=True))
            self._instantiated = True
            self._do_step = self.fmu._functions["fmi2DoStep"]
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
        status = self._do_step(self.fmu.component, t, h, 1)
        if status > 1:
            if status == DISCARD and self._terminate_requested():
                raise FmuTerminated(self.name, t, self._last_successful_time(t + h))
            self.failed("fmi2DoStep", status)

    def mark_log(self) -> None:
        """Remember where the log stands (at the start of a run, see :meth:`_terminate_requested`)."""
        self._log_mark = len(self.log.records)

    def _terminate_requested(self) -> bool:
        """After a discard: did the FMU ask to end the simulation, as a normal end?

        fmi2GetBooleanStatus(fmi2Terminated) must say true, and the instance must have logged
        nothing at level error or fatal since the run started: pythonfmu 0.7.0 answers true after
        every discard (a ``do_step`` that returns False), including the project's controller
        refusing a step with an error message, which stays a failure. An FMU that cannot answer
        (status other than ok) did not ask."""
        mark = getattr(self, "_log_mark", 0)
        if any(r.status >= 3 and r.instance == self.name for r in self.log.records[mark:]):
            return False
        flag, logged = c_int(0), len(self.log.records)
        try:
            status = self.fmu._functions["fmi2GetBooleanStatus"](self.fmu.component, FMI2_TERMINATED, byref(flag))
        except (KeyError, OSError):
            return False
        if status != 0:     # what it logged about our inquiry is not the reason for its discard
            del self.log.records[logged:]
        return status == 0 and bool(flag.value)

    def _last_successful_time(self, otherwise: float) -> float:
        value = c_double(otherwise)
        try:
            status = self.fmu._functions["fmi2GetRealStatus"](self.fmu.component, FMI2_LAST_SUCCESSFUL_TIME,
                                                              byref(value))
        except (KeyError, OSError):
            return otherwise
        return value.value if status == 0 and value.value == value.value else otherwise

    def close(self) -> list[str]:
        """Terminate and free (not after a fatal status: FMI 2.0 forbids any further call) and
        remove the extracted folder. Returns problems met, never raises."""
        problems = []
        try:
            if self._instantiated and not self.fatal:
                for fname, call in (("fmi2Terminate", self.fmu.terminate), ("fmi2FreeInstance", self.fmu.freeInstance)):
                    try:
                        call()
                    except Exception as exc:  # noqa: BLE001 - cleanup goes on: free even if terminate failed
                        problems.append(f"{self.name}: {fname}: {exc}")
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)
        return problems
