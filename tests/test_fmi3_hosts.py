"""Other hosts with the FMI 3.0 FMUs: ``pptc export-ssp`` and Ecos (ecospy) importing them.

(fmpy's ``simulate_fmu``: tests/test_fmi3_fmus.py.)"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from pptc.cli import main

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.xdist_group("fmi3")

ECOS = """
import ctypes, json, os, sys
from pathlib import Path
ctypes.CDLL(str(Path(sys.prefix) / "lib" / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
from ecospy import EcosLib, EcosSimulation
EcosLib.set_log_level("warn")
rows = []
with EcosSimulation(step_size=1e-3, ssp_path=sys.argv[1]) as sim:
    sim.init(parameter_set="scenario")
    for _ in range(1000):
        rows.append([sim.get_time(), sim.get_real("plant::x1"), sim.get_real("controller::e1"),
                     sim.get_real("controller::v")])
        sim.step()
    sim.terminate()
json.dump(rows, open(sys.argv[2], "w"))
sys.stdout.flush()
os._exit(0)
"""


def _fmi3_scenario(tmp_path) -> Path:
    text = (ROOT / "scenarios" / "example1.toml").read_text()
    path = tmp_path / "example1_fmi3.toml"
    path.write_text(text.replace('order = "gauss-seidel"', 'order = "gauss-seidel"\nfmi = 3', 1))
    return path


def _export(scenario, ssp, capsys) -> None:
    assert main(["export-ssp", str(scenario), "-o", str(ssp), "--stop", "1"]) == 0
    capsys.readouterr()


def test_export_ssp_with_fmi3_fmus(tmp_path, built_fmus, capsys):
    ssp = tmp_path / "fmi3.ssp"
    _export(_fmi3_scenario(tmp_path), ssp, capsys)
    with zipfile.ZipFile(ssp) as z:
        fmus = sorted(n for n in z.namelist() if n.endswith(".fmu"))
        # the variants built with the scenario's values as their defaults (pptc.fmubuild.defaults)
        assert [re.fullmatch(r"resources/(\w+)_[0-9a-f]{8}\.fmu", n).group(1) for n in fmus] == \
            ["PptcControllerN3", "PptcPlantExample1"]
        for name in fmus:
            inner = tmp_path / Path(name).name
            inner.write_bytes(z.read(name))
            with zipfile.ZipFile(inner) as fmu:
                assert ElementTree.fromstring(fmu.read("modelDescription.xml")).get("fmiVersion") == "3.0"
        ssd = z.read("SystemStructure.ssd").decode()
    assert f'source="{fmus[1]}"' in ssd and "k1" in ssd


def test_ecos_runs_the_fmi3_fmus_as_the_fmi2_ones(tmp_path, built_fmus, capsys):
    """Ecos (ecospy 0.7.2) imports FMI 3.0 ("Loading FMI version 3"): 1 s of Example 1 from the
    SSP archive gives the same x1, e1, v as the FMI 2.0 archive, to the bit."""
    runs = {}
    for fmi, scenario in ((2, ROOT / "scenarios" / "example1.toml"), (3, _fmi3_scenario(tmp_path))):
        ssp = tmp_path / f"fmi{fmi}.ssp"
        _export(scenario, ssp, capsys)
        out = tmp_path / f"fmi{fmi}.json"
        done = subprocess.run([sys.executable, "-c", ECOS, str(ssp), str(out)], cwd=tmp_path, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        runs[fmi] = json.loads(out.read_text())
    assert len(runs[3]) == 1000 and max(abs(r[2]) for r in runs[3]) > 0
    assert runs[3] == runs[2]


def test_the_ecos_program_runs_the_fmi3_ssp_of_example2_as_the_fmi2_one(tmp_path, built_fmus, capsys):
    """The native ``ecos`` program writes every variable of every FMU to its CSV, reading all the Float64
    variables of an FMU in one fmi3GetFloat64: while the layer declared it only in the XML, that read failed on ``time`` and Ecos went on
    with zeros (x1 = 0 all run, exit 0). Example 2 over 1 s from its FMI 3.0 archive: x1 as from the FMI 2.0
    archive, and as ``pptc run --order jacobi``, to the 6 digits ecos writes."""
    import csv

    import numpy as np

    from pptc.export import dropin

    text = (ROOT / "scenarios" / "example2.toml").read_text()
    runs = {}
    for fmi in (2, 3):
        scenario = tmp_path / f"example2_fmi{fmi}.toml"
        scenario.write_text(text if fmi == 2 else text.replace('order = "gauss-seidel"', 'order = "gauss-seidel"\nfmi = 3', 1))
        ssp = tmp_path / f"example2_fmi{fmi}.ssp"
        _export(scenario, ssp, capsys)
        runs[fmi] = dropin.run_ecos_cli(ssp, 1.0, 1e-3, "scenario")
    assert main(["run", str(ROOT / "scenarios" / "example2.toml"), "--order", "jacobi", "--stop", "1", "--out",
                 str(tmp_path / "jacobi"), "--quiet", "--no-figures"]) == 0
    with open(tmp_path / "jacobi" / "results.csv") as f:
        x1 = np.array([float(r["plant.x1"]) for r in csv.DictReader(f)])
    idx = np.rint(runs[3]["t"] / 1e-3).astype(int)
    assert len(idx) >= 1000 and np.max(np.abs(runs[3]["x1"])) > 0.2
    assert np.array_equal(runs[3]["x1"], runs[2]["x1"]) and np.array_equal(runs[3]["e1"], runs[2]["e1"])
    assert np.allclose(runs[3]["x1"], x1[idx], rtol=1e-5, atol=1e-6)
