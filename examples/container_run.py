"""Example 1's closed loop as one FMU (fmpy's container), simulated with fmpy.

    python examples/container_run.py [STOP]        # writes loop.fmu and container.csv here

The container passes values along the connections in order after each step, which honours the
controller's direct feedthrough: the same numbers as `pptc run scenarios/example1.toml`.
"""

import sys

from fmpy import simulate_fmu
from fmpy.util import write_csv

from _common import SCENARIO, pptc

stop = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
pptc("export-container", SCENARIO, "-o", "loop.fmu", "--stop", stop)

result = simulate_fmu("loop.fmu", stop_time=stop, step_size=1e-3, output_interval=1e-3,
                      output=["plant.x1", "controller.e1", "controller.v", "plant.aleph"])
write_csv("container.csv", result)
print(f"container: {len(result)} rows to t = {result['time'][-1]:g} s, "
      f"max |e1| = {abs(result['controller.e1']).max():.4g}; written container.csv")
