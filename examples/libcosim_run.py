"""Example 1's closed loop with libcosim (libcosimpy), recording values, quiet logging.

    python examples/libcosim_run.py [STOP]        # writes example1.ssp and libcosim.csv here

libcosim prints about 60 lines of debug output per run unless the log level is set first, and it
records nothing unless an observer is added; both are shown here. It takes the step from the
archive's OSP annotation (written by pptc export-ssp); time is in integer nanoseconds.
"""

import csv
import sys

from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

log_output_level(CosimLogLevel.ERROR)       # before anything else: quiet from the first call on

from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402

from _common import SCENARIO, pptc  # noqa: E402

stop, step = (float(sys.argv[1]) if len(sys.argv) > 1 else 10.0), 1e-3
pptc("export-ssp", SCENARIO, "-o", "example1.ssp", "--stop", stop)

execution = CosimExecution.from_ssp_file("example1.ssp")       # the step comes from the archive
n = int(round(stop / step)) + 10
observer = CosimObserver.create_time_series(buffer_size=n)
execution.add_observer(observer)
record = {"controller": ["e1", "v"], "plant": ["x1", "aleph"]}
refs = {}
for instance, names in record.items():
    index = execution.slave_index_from_instance_name(instance)
    by_name = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name in names:
        refs[f"{instance}.{name}"] = (index, by_name[name])
        observer.start_time_series(index, by_name[name], CosimVariableType.REAL)

execution.simulate_until(int(round(stop * 1e9)))

columns = {}
for qualified, (index, ref) in refs.items():
    times, _steps, values = observer.time_series_real_samples(index, ref, from_step=0, sample_count=n)
    columns["time"] = [t * 1e-9 for t in times]
    columns[qualified] = list(values)
with open("libcosim.csv", "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(columns)
    writer.writerows(zip(*columns.values()))
e1 = columns["controller.e1"]
print(f"libcosim: {len(e1)} samples to t = {columns['time'][-1]:g} s, max |e1| = {max(map(abs, e1)):.4g}; "
      f"written libcosim.csv")
