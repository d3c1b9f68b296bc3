"""A general FMI 2.0 co-simulation master on fmpy.

It knows FMI and nothing of the controller or the plant: FMUs, instances,
variables by name, connections, a fixed communication step.
"""

from .fmilog import FmuLog, LogRecord

__all__ = ["FmuLog", "LogRecord"]
