"""The FMUs and the closed loop in other FMI tools, run for real: fmpy (API and CLI), libcosim
(libcosimpy), Ecos (ecospy and its native ecos program).

All these tools step with a Jacobi-type algorithm, so they are compared with
``pptc run --order jacobi``. The tolerance is 1e-9: the same algorithm differs only by rounding
(libcosim counts time in integer nanoseconds), while a different order already differs by
about 1e-3 in e1 at h = 1e-3 (Gauss-Seidel against Jacobi, tests/test_run.py).
"""

import csv
import json
import os
import shutil
import stat
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
TOL = 1e-9
STOP = 2.0


@pytest.fixture(scope="module")
def modified_scenario(tmp_path_factory):
    """Example 1 with non-default parameters, so that a tool that drops them is caught."""
    text = (SCENARIOS / "example1.toml").read_text()
    text = text.replace("iota = 3.1635, Lambda = 0.345", "iota = 2.5, Lambda = 0.5")
    text = text.replace("k1 = 50.0", "k1 = 40.0")
    path = tmp_path_factory.mktemp("dropin") / "example1_modified.toml"
    path.write_text(text.replace('fmu = "PptcPlantExample1"', 'fmu = "PptcPlantExample1"'))
    return path


@pytest.fixture(scope="module")
def ssp(modified_scenario, built_fmus):
    target = modified_scenario.with_name("loop.ssp")
    assert main(["export-ssp", str(modified_scenario), "-o", str(target), "--stop", str(STOP)]) == 0
    return target


def _jacobi(scenario, out):
    assert main(["run", str(scenario), "--order", "jacobi", "--stop", str(STOP), "--out", str(out),
                 "--quiet", "--no-figures"]) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def jacobi(modified_scenario, built_fmus):
    return _jacobi(modified_scenario, modified_scenario.with_name("jacobi"))


@pytest.fixture(scope="module")
def jacobi_defaults(modified_scenario, built_fmus):
    return _jacobi(SCENARIOS / "example1.toml", modified_scenario.with_name("jacobi-defaults"))


def test_ssp_archive_structure(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/PptcPlantExample1.fmu", "resources/PptcControllerN3.fmu"} <= names
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    comps = {c.get("name"): c for c in root.findall("ssd:System/ssd:Elements/ssd:Component", ns)}
    assert comps["plant"].get("source") == "resources/PptcPlantExample1.fmu"
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", ns)]
    assert ("controller", "v", "plant", "v") in conns and len(conns) == 4
    assert all(c[0] in comps and c[2] in comps for c in conns)          # component to component only
    params = {p.get("name"): p.find("ssv:Real", ns).get("value")
              for p in comps["plant"].findall(".//ssv:Parameter", ns)}
    assert params["iota"] == "2.5" and params["Lambda"] == "0.5"
    step = root.find(".//osp:FixedStepMaster", ns)
    assert float(step.get("stepSize")) == 1e-3
    de = root.find("ssd:DefaultExperiment", ns)
    assert (float(de.get("startTime")), float(de.get("stopTime"))) == (0.0, STOP)


def test_fmpy_simulate_ssp(ssp, jacobi, jacobi_defaults, modified_scenario):
    """fmpy runs the archive but ignores the SSD's parameter bindings (a known limit): parameters
    must be passed as its parameter_set argument, named component.parameter."""
    from fmpy.ssp.ssd import Parameter, ParameterSet
    from fmpy.ssp.simulation import simulate_ssp

    n = int(round(STOP / 1e-3))
    # fmpy labels a row with the start of the step but records the connectors after it
    res = simulate_ssp(str(ssp), stop_time=STOP, step_size=1e-3)
    assert np.max(np.abs(res["plant.x1"][:n] - jacobi_defaults["plant.x1"][1:n + 1])) <= TOL
    assert np.max(np.abs(res["plant.x1"][:n] - jacobi["plant.x1"][1:n + 1])) > 1e-3
    from pptc.build import VARIANTS
    from pptc.scenario import load_scenario

    sc = load_scenario(modified_scenario, [v.name for v in VARIANTS])
    pset = ParameterSet(name="scenario", parameters=[Parameter(name=f"{i.name}.{k}", type="Real", value=v)
                                                     for i in sc.instances for k, v in i.parameters.items()])
    res = simulate_ssp(str(ssp), stop_time=STOP, step_size=1e-3, parameter_set=pset)
    assert np.max(np.abs(res["plant.x1"][:n] - jacobi["plant.x1"][1:n + 1])) <= TOL
    assert np.max(np.abs(res["plant.v"][:n] - jacobi["controller.v"][1:n + 1])) <= TOL


def test_libcosimpy_runs_the_ssp(ssp, jacobi, tmp_path):
    script = tmp_path / "run_libcosim.py"
    script.write_text(textwrap.dedent(f"""
        import json, sys
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.ERROR)
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        ex = CosimExecution.from_ssp_file({str(ssp)!r}, step_size=1_000_000)        # 1 ms in ns
        ctrl = ex.slave_index_from_instance_name("controller")
        refs = {{v.name.decode(): v.reference for v in ex.slave_variables(ctrl)}}
        obs = CosimObserver.create_time_series(buffer_size=100000)
        ex.add_observer(obs)
        obs.start_time_series(ctrl, refs["e1"], CosimVariableType.REAL)
        ex.simulate_until(int({STOP} * 1e9))
        times, steps, values = obs.time_series_real_samples(ctrl, refs["e1"], from_step=0, sample_count=100000)
        json.dump({{"t": [t * 1e-9 for t in times], "e1": list(values)}}, sys.stdout)
    """))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(out.stdout)
    t, e1 = np.array(data["t"]), np.array(data["e1"])
    assert len(t) >= STOP / 1e-3
    idx = np.rint(t / 1e-3).astype(int)
    assert np.max(np.abs(e1 - jacobi["controller.e1"][idx])) <= TOL


def _tbb():
    return Path(sys.prefix) / "lib" / "libtbb.so.12"


def test_ecospy_runs_the_ssp_in_process(ssp, jacobi, tmp_path):
    script = tmp_path / "run_ecospy.py"
    script.write_text(textwrap.dedent(f"""
        import ctypes, json, sys
        ctypes.CDLL({str(_tbb())!r}, mode=ctypes.RTLD_GLOBAL)     # libecosc needs libtbb.so.12
        from ecospy import EcosLib, EcosSimulation
        EcosLib.set_log_level("warn")
        x1, e1 = [], []
        with EcosSimulation(step_size=1e-3, ssp_path={str(ssp)!r}) as sim:
            sim.init(parameter_set="scenario")     # Ecos applies the SSP's parameter sets by name
            for k in range({int(STOP / 1e-3)}):
                x1.append(sim.get_real("plant::x1"))
                e1.append(sim.get_real("controller::e1"))
                sim.step()
            sim.terminate()
        json.dump({{"x1": x1, "e1": e1}}, sys.stdout)
    """))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(out.stdout)
    n = len(data["x1"])
    assert np.max(np.abs(np.array(data["x1"]) - jacobi["plant.x1"][:n])) <= TOL
    # Ecos reads e1 after it has passed the new inputs on: the controller then evaluates with the
    # fresh x(t_k), i.e. e1 = x1(t_k) - y_r(t_k), where the Jacobi row holds e1 from x(t_{k-1})
    fresh = jacobi["plant.x1"][:n] - jacobi["controller.yr"][:n]
    assert np.max(np.abs(np.array(data["e1"]) - fresh)) <= TOL


def test_ecos_native_program_runs_the_ssp(ssp, jacobi, tmp_path):
    import importlib.util

    # locate the wheel's binaries without importing ecospy (its import loads libtbb)
    src = Path(importlib.util.find_spec("ecospy").submodule_search_locations[0]) / "binaries"
    bin_dir = tmp_path / "ecos-bin"
    bin_dir.mkdir()
    for name in ("ecos", "libecosc.so", "proxyfmu"):
        shutil.copy2(src / name, bin_dir / name)
    for name in ("ecos", "proxyfmu"):       # the wheel does not keep the executable bit
        (bin_dir / name).chmod((bin_dir / name).stat().st_mode | stat.S_IXUSR)
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    env = {**os.environ, "LD_PRELOAD": str(libpython),
           "LD_LIBRARY_PATH": os.pathsep.join([str(_tbb().parent), str(bin_dir)]),
           "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}
    run_dir = tmp_path / "ecos-run"
    run_dir.mkdir()
    out = subprocess.run([str(bin_dir / "ecos"), "simulate", "--path", str(ssp), "--stopTime", str(STOP),
                          "--stepSize", "0.001", "--parameterSet", "scenario", "--noParallel", "-l", "warn"], cwd=run_dir, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-2000:])
    (csv_file,) = run_dir.glob("*.csv")
    with open(csv_file) as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    data = np.array(rows[1:], dtype=float)
    t, x1 = data[:, header.index("time")], data[:, header.index("plant::x1[REAL]")]
    idx = np.rint(t / 1e-3).astype(int)
    assert len(t) >= STOP / 1e-3
    # ecos writes its CSV with 6 significant digits: the bound is that precision, not TOL
    assert np.allclose(x1, jacobi["plant.x1"][idx], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name", ["PptcPlantExample1", "PptcPlantExample2", "PptcControllerN3", "PptcControllerN2"])
def test_each_fmu_alone_through_the_fmpy_command_line(built_fmus, tmp_path, name):
    out = tmp_path / f"{name}.csv"
    res = subprocess.run([sys.executable, "-m", "fmpy.cli", "simulate", str(built_fmus[name]), "--stop-time", "0.1",
                          "--output-interval", "0.001", "--output-file", str(out)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    with open(out) as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 101 and rows[0][0] == "time"


def test_container_fmu_of_the_closed_loop(modified_scenario, built_fmus, jacobi, tmp_path):
    """fmpy's container applies the connections in order (x to the controller, then v to the plant)
    after each step, which honours the controller's direct feedthrough: it reproduces the master's
    Gauss-Seidel run to the bit, and differs from Jacobi by O(h)."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    target = tmp_path / "loop.fmu"
    assert main(["export-container", str(modified_scenario), "-o", str(target), "--stop", str(STOP)]) == 0
    assert validate_fmu(str(target)) == []
    res = simulate_fmu(str(target), stop_time=STOP, step_size=1e-3, output_interval=1e-3,
                       output=["plant.x1", "controller.e1", "controller.v", "plant.aleph"])
    out = tmp_path / "gs"
    assert main(["run", str(modified_scenario), "--stop", str(STOP), "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    for col in ("plant.x1", "controller.e1", "controller.v", "plant.aleph"):
        ref = np.array([float(r[col]) for r in rows])
        assert np.max(np.abs(res[col] - ref[:len(res)])) <= TOL, col
    assert 1e-5 < np.max(np.abs(res["controller.e1"] - jacobi["controller.e1"][:len(res)])) < 1e-2
