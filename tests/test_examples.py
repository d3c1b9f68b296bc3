"""The drop-in recipes under examples/ run as written (1 s of Example 1 each)."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CASES = {"fmpy_simulate_ssp": ("fmpy_ssp.csv", "plant.x1", 1000), "libcosim_run": ("libcosim.csv", "controller.e1", 1000),
         "ecospy_run": ("ecospy.csv", "controller.e1", 1000), "container_run": ("container.csv", "controller.e1", 1001),
         "fmuloader_run": ("fmuloader.csv", "controller.e1", 1001),
         "fmugym_run": ("fmugym.csv", "controller.e1", 2002),     # two episodes
         "mosaik_fmi_run": ("mosaik_fmi.csv", "controller.e1", 1000),
         "fmipp_container_run": ("fmipp_container.csv", "controller.e1", 1001)}
NEEDS = {"mosaik_fmi_run": "fmipp", "fmipp_container_run": "fmipp"}     # FMI++: built from source, not installed by the test extra (docs/interop.md)


@pytest.mark.parametrize("script", sorted(CASES))
def test_example_runs_as_written(script, tmp_path, built_fmus):
    if script in NEEDS:
        pytest.importorskip(NEEDS[script], reason=f"{script} needs {NEEDS[script]}, which is not installed")
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{script}.py"), "1"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    output, column, rows = CASES[script]
    with open(tmp_path / output) as f:
        table = list(csv.DictReader(f))
    assert len(table) == rows
    values = [float(r[column]) for r in table]
    assert all(math.isfinite(v) for v in values) and max(map(abs, values)) > 0
    # quiet: a line from pptc export and the example's own line, not a library's debug log (pptc's own
    # warnings aside: the binaries an archive ships unpatched, docs/interop.md "Patched binaries")
    lines = [line for line in (done.stdout + done.stderr).splitlines() if not line.startswith("warning: ")]
    assert len(lines) <= 4, done.stdout + done.stderr
