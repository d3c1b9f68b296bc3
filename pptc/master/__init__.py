"""A general FMI 2.0 co-simulation master on fmpy.

It knows FMI and nothing of the controller or the plant: FMUs, instances,
variables by name, connections, a fixed communication step.
"""

from .algorithm import CoSimulation, validate_system
from .errors import ConfigurationError, FmuCallError, FmuTerminated, MasterError
from .fmilog import FmuLog, LogRecord
from .schedule import make_plan
from .system import ORDERS, Connection, Experiment, InstanceSpec, System

__all__ = ["CoSimulation", "validate_system", "ConfigurationError", "FmuCallError", "FmuTerminated", "MasterError", "FmuLog",
           "LogRecord", "make_plan", "ORDERS", "Connection", "Experiment", "InstanceSpec", "System"]
