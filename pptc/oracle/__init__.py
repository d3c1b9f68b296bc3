"""In-process reference simulators: the oracles the FMUs and the master are checked against.

- :func:`simulate_sampled` - sampled-data loop, zero-order hold on v (docs/equations.md, section 6),
  with the very plant and controller objects that the FMUs wrap;
- :func:`simulate_continuous` - the continuous-time closed loop as one ODE (scipy LSODA).
"""

from .cases import CASES, Case, make_case
from .continuous import simulate_continuous
from .result import SimulationResult, summarize
from .sampled import simulate_sampled

__all__ = ["CASES", "Case", "make_case", "simulate_continuous", "simulate_sampled", "SimulationResult", "summarize"]
