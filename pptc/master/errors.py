"""Exceptions of the master: configuration mistakes and failed FMI calls."""

from __future__ import annotations

__all__ = ["MasterError", "ConfigurationError", "FmuCallError", "FmuTerminated"]


class MasterError(Exception):
    """Base class of the master's errors."""


class ConfigurationError(MasterError):
    """The system description is inconsistent with the FMUs (unknown variable, bad connection ...).

    ``where`` names the offending item (e.g. ``connections[2].to``) for the caller's message.
    """

    def __init__(self, message: str, where: str = "") -> None:
        self.where = where
        super().__init__(message)


class FmuCallError(MasterError):
    """An FMI function returned discard, error or fatal.

    Attributes
    ----------
    instance : str
    function : str
        e.g. ``fmi2DoStep``.
    status : int
        fmi2Status (2 discard, 3 error, 4 fatal).
    time : float or None
        Communication point of the failed call.
    messages : list of str
        What the instance logged at level error or above just before.
    """

    STATUS = {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

    def __init__(self, instance: str, function: str, status: int, time: float | None, messages: list[str]):
        self.instance, self.function, self.status, self.time = instance, function, status, time
        self.messages = list(messages)
        when = "" if time is None else f" at t = {time:.9g} s"
        reason = f": {self.reason}" if self.messages else " (the FMU logged no reason)"
        super().__init__(f"{instance}: {function} returned {self.status_name}{when}{reason}")

    @property
    def reason(self) -> str:
        """The FMU's own last message (pythonfmu's generic fatal notice only if there is nothing else)."""
        own = [m for m in self.messages if not m.startswith("Fatal py exception encountered")]
        return " ".join((own or self.messages)[-1].split()) if self.messages else ""

    @property
    def status_name(self) -> str:
        return self.STATUS.get(self.status, str(self.status))


class FmuTerminated(MasterError):
    """An FMU asked to end the simulation: fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) said true. Not a failure.

    Attributes
    ----------
    instance : str
    time : float
        Communication point of the step that ended the run.
    last_successful_time : float
        The FMU's fmi2LastSuccessfulTime (the step's end if it does not say).
    """

    def __init__(self, instance: str, time: float, last_successful_time: float) -> None:
        self.instance, self.time, self.last_successful_time = instance, time, last_successful_time
        super().__init__(f"{instance} asked to terminate the simulation at t = {last_successful_time:.9g} s")
