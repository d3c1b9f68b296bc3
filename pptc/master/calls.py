"""Which FMU call is running: the codes the master writes into its call trace.

Before every FMU call the master writes one integer into ``trace[0]`` (:attr:`pptc.master.CoSimulation.trace`)
and, once a communication point, the step counter k into ``trace[1]``. The code names the instance (its
position in the system) and the FMI function; 0 means no FMU call (the master's own code). A process
that dies inside an FMU (``os._exit``, a segmentation fault) leaves the last code behind: when the trace
lives in shared memory (:mod:`pptc.runner.deathwatch`), another process reads which call it was
(:mod:`pptc.runner.watcher`: ``FUNCTIONS[code % STRIDE]`` of instance ``code // STRIDE``).

The cost is one list or memoryview store per call (about 25 or 50 ns, against tens of microseconds for a
step of the paper's FMUs): ``python bench/call_trace.py`` measures it.
"""

from __future__ import annotations

from .access import GET, GET3, SET, SET3

__all__ = ["FUNCTIONS", "STRIDE", "call_code"]

_LIFECYCLE2 = ("fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
               "fmi2DoStep", "fmi2Terminate", "fmi2FreeInstance", "fmi2GetBooleanStatus", "fmi2GetRealStatus")
_LIFECYCLE3 = ("fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode",
               "fmi3DoStep", "fmi3Terminate", "fmi3FreeInstance")

FUNCTIONS: tuple = (None,) + tuple(dict.fromkeys(_LIFECYCLE2 + tuple(GET.values()) + tuple(SET.values())
                                                 + _LIFECYCLE3 + tuple(GET3.values()) + tuple(SET3.values())))
"""The FMI functions the master calls; a code's function is ``FUNCTIONS[code % STRIDE]``."""

STRIDE = 64
"""Codes per instance (more than :data:`FUNCTIONS` holds)."""

_INDEX = {name: i for i, name in enumerate(FUNCTIONS) if name}
assert len(FUNCTIONS) < STRIDE


def call_code(instance_index: int, function: str) -> int:
    """The trace code of ``function`` called on the instance at ``instance_index`` (0 for an unknown
    function name: no call is blamed on it)."""
    index = _INDEX.get(function)
    return 0 if index is None else instance_index * STRIDE + index

