"""Example 1's closed loop with Ecos (ecospy), in this process.

    python examples/ecospy_run.py [STOP]        # writes example1.ssp and ecospy.csv here

libecosc.so needs libtbb.so.12 (PyPI package tbb), which the loader does not find on its own:
it is loaded first with RTLD_GLOBAL. The archive's FMUs carry the scenario's values as their own
defaults, so init() needs no parameter set; the SSD's, named "scenario", sets the same values
(init(parameter_set="scenario")).
"""

import csv
import ctypes
import sys
from pathlib import Path

ctypes.CDLL(str(Path(sys.prefix) / "lib" / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)

from ecospy import EcosLib, EcosSimulation  # noqa: E402

from _common import SCENARIO, pptc  # noqa: E402

stop, step = (float(sys.argv[1]) if len(sys.argv) > 1 else 10.0), 1e-3
pptc("export-ssp", SCENARIO, "-o", "example1.ssp", "--stop", stop)

EcosLib.set_log_level("warn")
rows = []
with EcosSimulation(step_size=step, ssp_path="example1.ssp") as sim:
    sim.init()
    for _ in range(int(round(stop / step))):
        rows.append((sim.get_time(), sim.get_real("plant::x1"), sim.get_real("controller::e1"),
                     sim.get_real("controller::v")))
        sim.step()
    sim.terminate()
with open("ecospy.csv", "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(["time", "plant.x1", "controller.e1", "controller.v"])
    writer.writerows(rows)
print(f"ecospy: {len(rows)} rows to t = {rows[-1][0]:g} s, max |e1| = {max(abs(r[2]) for r in rows):.4g}; "
      f"written ecospy.csv")
