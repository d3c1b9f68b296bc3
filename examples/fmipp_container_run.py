"""Example 1's closed loop as one FMU (fmpy's container), run by FMI++ (PyPI `fmipp`).

    python examples/fmipp_container_run.py [STOP]     # writes loop.fmu and fmipp_container.csv here

Needs FMI++, which builds from source with swig and Boost's headers and a change to its setup.py
(docs/interop.md, "More hosts"). FMI++ calls fmi2SetDebugLogging at instantiation and stops on
its error: `pptc export-container` ships fmpy's container binary answering it with fmi2OK
(pptc/export/container_logging.py). The container is Gauss-Seidel: the numbers of
`pptc run scenarios/example1.toml`.
"""

import csv
import sys
import zipfile
from pathlib import Path

import fmipp

from _common import SCENARIO, pptc

H = 1e-3
OUTPUTS = ["plant.x1", "controller.e1", "controller.v", "plant.aleph"]

stop = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
pptc("export-container", SCENARIO, "-o", "loop.fmu", "--stop", stop)
with zipfile.ZipFile("loop.fmu") as z:
    z.extractall("loop")
fmu = fmipp.FMUCoSimulationV2(Path("loop").resolve().as_uri(), "container_fmu", False, 1e-9)
for call, status in (("fmi2Instantiate", fmu.instantiate("loop", 0.0, False, False)),
                     ("initialization", fmu.initialize(0.0, True, stop))):
    if status != fmipp.statusOK:
        sys.exit(f"FMI++: {call} returned status {status}")
rows = [[0.0] + [fmu.getRealValue(name) for name in OUTPUTS]]
for k in range(round(stop / H)):
    if fmu.doStep(k * H, H, True) != fmipp.statusOK:
        sys.exit(f"FMI++: fmi2DoStep at t = {k * H:g} s failed")
    rows.append([(k + 1) * H] + [fmu.getRealValue(name) for name in OUTPUTS])
with open("fmipp_container.csv", "w", newline="") as f:
    csv.writer(f).writerows([["time"] + OUTPUTS] + rows)
print(f"FMI++ container: {len(rows)} rows to t = {rows[-1][0]:g} s, max |e1| = "
      f"{max(abs(r[2]) for r in rows):.4g}; written fmipp_container.csv")
