"""A general FMI 2.0 and 3.0 co-simulation master on fmpy.

It knows FMI and nothing of the controller or the plant: FMUs, instances, variables by name,
connections, a fixed communication step. Its errors are those of :mod:`pptc.errors`
(:class:`~pptc.errors.ConfigurationError`, :class:`~pptc.errors.FmuCallError`).
"""

from .algorithm import CoSimulation
from .fmilog import FmuLog, LogRecord
from .schedule import make_plan
from .system import ORDERS, Connection, Experiment, InstanceSpec, System
from .termination import FmuTerminated
from .validation import validate_system

__all__ = ["CoSimulation", "validate_system", "FmuTerminated", "FmuLog", "LogRecord", "make_plan", "ORDERS",
           "Connection", "Experiment", "InstanceSpec", "System"]
