"""An FMI 2.0 co-simulation instance (fmpy's FMU2Slave), with the master's fast per-step calls."""

from __future__ import annotations

from ctypes import byref, c_double, c_int, c_void_p

from fmpy.fmi2 import FMU2Slave

from . import fmpy_internals
from .access import GET, Access, StringAccess
from .instance import DISCARD, FmuInstance
from .termination import FmuTerminated

__all__ = ["Fmi2Instance"]

FMI2_TERMINATED, FMI2_LAST_SUCCESSFUL_TIME = 3, 2       # fmi2StatusKind


class Fmi2Instance(FmuInstance):
    """An extracted, instantiated FMI 2.0 co-simulation FMU."""

    CLEANUP = ("fmi2Terminate", "fmi2FreeInstance")
    INSTANTIATE = "fmi2Instantiate"
    DO_STEP = "fmi2DoStep"

    def _slave(self):
        return FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                         modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)

    def _instantiate(self) -> None:
        self._call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=self.log.callbacks(), loggingOn=True))
        self._do_step = fmpy_internals.raw(self.fmu, "fmi2DoStep")
        self._component = c_void_p(self.fmu.component)
        self._t, self._h, self._no_set_state = c_double(), c_double(), c_int(1)

    def access(self, kind: str, names: list[str]) -> list[Access]:
        """Prepared accessors for ``names``, one per variable type, in first-seen type order."""
        return [(StringAccess if t == "String" else Access)(self, kind, t, vrs)
                for t, vrs in self._by_type(names, GET).items()]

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

    def _terminate_requested(self) -> bool:
        """After a discard: did the FMU ask to end the simulation, as a normal end?

        fmi2GetBooleanStatus(fmi2Terminated) must say true, and the instance must have logged
        nothing at level error or fatal since the run started: pythonfmu 0.7.0 answers true after
        every discard (a ``do_step`` that returns False), including the project's controller
        refusing a step with an error message, which stays a failure. An FMU that cannot answer
        (status other than ok) did not ask."""
        if self.errors_since_mark():
            return False
        flag, logged = c_int(0), len(self.log.records)
        try:
            status = fmpy_internals.prepared(self.fmu, "fmi2GetBooleanStatus")(self.fmu.component, FMI2_TERMINATED,
                                                                                byref(flag))
        except (KeyError, OSError):
            return False
        if status != 0:     # what it logged about our inquiry is not the reason for its discard
            del self.log.records[logged:]
        return status == 0 and bool(flag.value)

    def _last_successful_time(self, otherwise: float) -> float:
        value = c_double(otherwise)
        try:
            status = fmpy_internals.prepared(self.fmu, "fmi2GetRealStatus")(self.fmu.component,
                                                                             FMI2_LAST_SUCCESSFUL_TIME, byref(value))
        except (KeyError, OSError):
            return otherwise
        return value.value if status == 0 and value.value == value.value else otherwise
