"""Example 1's closed loop with fmpy's simulate_ssp.

    python examples/fmpy_simulate_ssp.py [STOP]        # writes example1.ssp and fmpy_ssp.csv here

simulate_ssp ignores the parameter bindings in the SSD; the archive's FMUs carry the scenario's
values as their own defaults (pptc export-ssp's default, --defaults scenario), so nothing needs to
be passed. (To change a value, pass simulate_ssp a ParameterSet of "component.parameter" names.)
It is a Jacobi master: compare with `pptc run scenarios/example1.toml --order jacobi`.
"""

import csv
import sys

from fmpy.ssp.simulation import simulate_ssp

from _common import SCENARIO, pptc

stop = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
pptc("export-ssp", SCENARIO, "-o", "example1.ssp", "--stop", stop)

result = simulate_ssp("example1.ssp", stop_time=stop, step_size=1e-3)

# fmpy records the connected variables only: plant.x1..x3, controller.x1..x3, controller.v, plant.v
with open("fmpy_ssp.csv", "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(result.dtype.names)
    writer.writerows(result.tolist())
print(f"fmpy simulate_ssp: {len(result)} rows, x1(end) = {result['plant.x1'][-1]:.6g}, "
      f"max |v| = {abs(result['plant.v']).max():.4g}; written fmpy_ssp.csv")
