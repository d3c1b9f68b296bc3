"""What an FMU instance is to the master, whatever its FMI version: :class:`FmuInstance`.

The instance is extracted (:mod:`pptc.master.extraction`), instantiated with logging on (pythonfmu
FMUs log nothing otherwise; the reason of a failure is taken from the log, the project's FMUs also
hold it in their ``error_message`` output), called, and closed: terminated and freed; only freed
after an error status (FMI allows freeing, resetting and the get functions then, not terminating);
neither after a fatal status, when FMI forbids any further call. :class:`pptc.master.instance2.Fmi2Instance` and
:class:`pptc.master.instance3.Fmi3Instance` add the calls of their FMI version.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigurationError, FmuCallError
from . import extraction
from .access import Access
from .calls import call_code
from .fmilog import FmuLog
from .modeldesc import load_model_description
from ..names import hint as closest_hint

__all__ = ["FmuInstance", "DISCARD", "ERROR", "FATAL"]

DISCARD, ERROR, FATAL = 2, 3, 4


class FmuInstance:
    """An extracted, instantiated FMU (see the module docstring).

    Subclasses provide ``CLEANUP`` (the names of the terminate and free functions), ``INSTANTIATE``,
    ``_slave`` (fmpy's object, which loads the library), ``_instantiate``,
    ``access`` and the lifecycle and step calls."""

    CLEANUP = ("terminate", "freeInstance")
    INSTANTIATE: str        # the instantiation function's name (fmi2Instantiate, fmi3InstantiateCoSimulation)
    DO_STEP: str            # the step function's name (fmi2DoStep, fmi3DoStep)
    fmu: Any                # fmpy's FMU2Slave or FMU3Slave, made by _instantiate

    def __init__(self, name: str, path: Path, log: FmuLog, model_description=None, trace=None, index: int = 0) -> None:
        """``trace`` and ``index``: the master's call trace and this instance's position in the system
        (:mod:`pptc.master.calls`); each lifecycle call is marked there before it is made."""
        self.name, self.path, self.log = name, Path(path), log
        self.trace, self.index = trace if trace is not None else [0, 0], index
        self.md = model_description or load_model_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.fatal = False
        self.errored = False        # a call returned error: free without terminating
        self.time: float | None = None
        self._instantiated = False
        self._log_mark = 0
        self.dir, self._temporary = extraction.extract(self.path)
        try:
            self.fmu = self._load()
            self._instantiate()
            self._instantiated = True
        except BaseException:
            extraction.release(self.dir, self._temporary)
            raise

    def _load(self):
        """fmpy's slave object for the extracted folder: the shared library checked
        (:func:`pptc.master.binary.library_problem`) and loaded; a library that cannot be loaded is
        a :class:`pptc.master.binary.LibraryLoadError` (the loader's reason, one line)."""
        from fmpy import platform, platform_tuple, sharedLibraryExtension

        from .binary import LibraryLoadError, library_problem, loader_reason

        folder = platform_tuple if self.md.fmiVersion.startswith("3.") else platform
        binary = f"binaries/{folder}/{self.md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
        library = Path(self.dir) / binary
        self.trace_call(self.INSTANTIATE)       # a loader that kills the process is blamed on this instance
        problem = library_problem(library) if sharedLibraryExtension == ".so" else None
        if problem is None:
            try:
                return self._slave()
            except Exception as exc:  # noqa: BLE001 - fmpy raises a plain Exception when dlopen fails
                problem = loader_reason(exc, library)
        self.fatal = True
        raise LibraryLoadError(self.name, self.INSTANTIATE, binary, str(self.path), problem)

    def _slave(self):
        """fmpy's FMU2Slave or FMU3Slave for :attr:`dir` (loads the library)."""
        raise NotImplementedError

    def _instantiate(self) -> None:
        raise NotImplementedError

    # -- what each FMI version provides -----------------------------------------------------
    def access(self, kind: str, names: list[str]) -> Sequence[Access]:
        """Prepared accessors (``kind`` "get" or "set") for ``names``, one per variable type."""
        raise NotImplementedError

    def setup(self, start: float, stop: float) -> None:
        raise NotImplementedError

    def enter_initialization(self) -> None:
        raise NotImplementedError

    def exit_initialization(self) -> None:
        raise NotImplementedError

    def stepper(self, h: float):
        """A function of ``t`` that steps the instance from ``t`` by ``h``."""
        raise NotImplementedError

    # -- errors ---------------------------------------------------------------------------
    def failed(self, function: str, status: int):
        if status >= FATAL:
            self.fatal = True
        elif status == ERROR:
            self.errored = True
        raise FmuCallError(self.name, function, status, self.time, [r.message for r in self.log.errors(self.name)])

    def trace_call(self, function: str) -> None:
        """Write ``function``'s code into the call trace (it is about to be called)."""
        self.trace[0] = call_code(self.index, function)

    def _call(self, function: str, call):
        from fmpy.fmi1 import FMICallException

        self.trace_call(function)
        try:
            return call()
        except FMICallException as exc:
            self.failed(function, exc.status)
        except Exception as exc:  # fmpy raises plain exceptions when instantiation returns NULL
            self.fatal = True
            msgs = [r.message for r in self.log.errors(self.name)]
            raise FmuCallError(self.name, function, FATAL, self.time, msgs or [str(exc)]) from None

    def mark_log(self) -> None:
        """Remember where the log stands (at the start of a run, see :meth:`errors_since_mark`)."""
        self._log_mark = len(self.log.records)

    def errors_since_mark(self) -> bool:
        """Has this instance logged at level error or fatal since :meth:`mark_log`? (A discarded
        step after such a message is a failure, never a request to end the run.)"""
        return any(r.status >= 3 and r.instance == self.name for r in self.log.records[self._log_mark:])

    # -- variables ------------------------------------------------------------------------
    def variable(self, name: str):
        try:
            return self.variables[name]
        except KeyError:
            hint = closest_hint(name, list(self.variables))
            raise ConfigurationError(f"instance {self.name} ({self.path.name}) has no variable {name!r}{hint}") \
                from None

    def _by_type(self, names: list[str], supported) -> dict:
        """Value references of ``names`` per variable type, in first-seen type order."""
        by_type: dict[str, list[int]] = {}
        for n in names:
            v = self.variable(n)
            if v.type not in supported or v.causality == "independent":
                raise ConfigurationError(f"{self.name}.{n}: variables of type {v.type}"
                                         f"{' (the independent variable)' if v.causality == 'independent' else ''}"
                                         f" are not supported")
            by_type.setdefault(v.type, []).append(v.valueReference)
        return by_type

    def set_values(self, values: dict) -> None:
        """Set variables by name (any supported type), one batched call per type."""
        by_type: dict[str, list] = {}
        for name in values:
            by_type.setdefault(self.variable(name).type, []).append(name)
        for names in by_type.values():
            (acc,) = self.access("set", names)
            self.trace_call(acc.name)
            acc.set([values[n] for n in names])

    def abandon(self) -> None:
        """Give the instance up without calling it again (an FMU call that does not return): its
        folder is released (a temporary one removed); the FMU's memory stays where it is."""
        self.fatal = True
        extraction.release(self.dir, self._temporary)

    def close(self) -> list[str]:
        """Terminate (not after an error status) and free (neither after a fatal one), and release the
        extracted folder. Returns problems met, never raises."""
        problems = []
        try:
            if self._instantiated and not self.fatal:
                calls = list(zip(self.CLEANUP, (self.fmu.terminate, self.fmu.freeInstance)))
                for fname, call in calls[1:] if self.errored else calls:
                    try:
                        self.trace_call(fname)
                        call()
                    except Exception as exc:  # noqa: BLE001 - cleanup goes on: free even if terminate failed
                        problems.append(f"{self.name}: {fname}: {exc}")
        finally:
            extraction.release(self.dir, self._temporary)
        return problems
