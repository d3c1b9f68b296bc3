"""An FMU's request to end the simulation: not a failure, the end of a run."""

from __future__ import annotations

__all__ = ["FmuTerminated"]


class FmuTerminated(Exception):
    """An FMU asked to end the simulation: its doStep returned discard and fmi2Terminated (FMI 3.0:
    terminateSimulation) said true, with no error logged.

    Attributes
    ----------
    instance : str
    time : float
        Communication point of the step that ended the run.
    last_successful_time : float
        The FMU's last successful time (the step's end if it does not say).
    """

    def __init__(self, instance: str, time: float, last_successful_time: float) -> None:
        self.instance, self.time, self.last_successful_time = instance, time, last_successful_time
        super().__init__(f"{instance} asked to terminate the simulation at t = {last_successful_time:.9g} s")
