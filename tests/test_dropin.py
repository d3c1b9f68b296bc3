"""The FMUs and the closed loop in other FMI tools, run for real: fmpy (API and CLI), libcosim
(libcosimpy), Ecos (ecospy and its native ecos program).

All these tools step with a Jacobi-type algorithm, so they are compared with
``pptc run --order jacobi``. The tolerance is 1e-9: the same algorithm differs only by rounding
(libcosim counts time in integer nanoseconds), while a different order already differs by
about 1e-3 in e1 at h = 1e-3 (Gauss-Seidel against Jacobi, tests/test_run.py).

The archive's FMUs carry the scenario's values as their defaults (``--defaults scenario``):
each tool runs it without being given any parameter value (simulate_ssp without
``parameter_set``, ecos without ``--parameterSet``, libcosim on the archive with its parameter
bindings removed) and with them; the archive of the FMUs as built (``--defaults generic``) shows
that the problem is real.
"""

import csv
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from pptc.export import dropin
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
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def ssp(modified_scenario, built_fmus):
    target = modified_scenario.with_name("loop.ssp")
    assert main(["export-ssp", str(modified_scenario), "-o", str(target), "--stop", str(STOP)]) == 0
    return target


@pytest.fixture(scope="module")
def generic_ssp(modified_scenario, built_fmus):
    """The archive of the FMUs as built: the scenario's values only in the SSD's parameter sets."""
    target = modified_scenario.with_name("generic.ssp")
    assert main(["export-ssp", str(modified_scenario), "-o", str(target), "--stop", str(STOP),
                 "--defaults", "generic"]) == 0
    return target


@pytest.fixture(scope="module")
def bare_ssp(ssp):
    """The default archive with every ParameterBindings element removed: only the FMUs' own
    defaults can carry the scenario's values (libcosim applies the bindings it finds)."""
    target = dropin.without_bindings(ssp, ssp.with_name("bare.ssp"))
    with zipfile.ZipFile(target) as z:
        text = z.read("SystemStructure.ssd").decode()
    assert "ParameterBinding" not in text and text.count("<ssd:Component ") == 2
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
    """Example 1's loop with every FMU parameter at its default (what an archive without bindings gives)."""
    import tomllib

    from toml_writer import dumps

    data = tomllib.loads((SCENARIOS / "example1.toml").read_text())
    for inst in data["instances"].values():
        inst.pop("parameters", None)
    path = modified_scenario.with_name("example1_defaults.toml")
    path.write_text(dumps(data))
    return _jacobi(path, modified_scenario.with_name("jacobi-defaults"))


def test_ssp_archive_structure(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    fmus = sorted(n for n in names if n.endswith(".fmu"))
    # the variants built with the scenario's values: <generic name>_<8 hex digits>
    assert [re.fullmatch(r"resources/(\w+)_[0-9a-f]{8}\.fmu", n).group(1) for n in fmus] == \
        ["PptcControllerN3", "PptcPlantExample1"]
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    comps = {c.get("name"): c for c in root.findall("ssd:System/ssd:Elements/ssd:Component", ns)}
    assert comps["plant"].get("source") == fmus[1]
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", ns)]
    assert ("controller", "v", "plant", "v") in conns and len(conns) == 4
    assert all(c[0] in comps and c[2] in comps for c in conns)          # component to component only
    params = {p.get("name"): p.find("ssv:Real", ns).get("value")
              for p in comps["plant"].findall(".//ssv:Parameter", ns)}
    assert params["iota"] == "2.5" and params["Lambda"] == "0.5"
    de = root.find("ssd:DefaultExperiment", ns)
    assert (float(de.get("startTime")), float(de.get("stopTime"))) == (0.0, STOP)
    # where libcosim's ssp_parser looks for the step: DefaultExperiment/Annotations, type
    # com.opensimulationplatform, osp:Algorithm/osp:FixedStepAlgorithm baseStepSize
    (osp,) = [a for a in de.findall("ssd:Annotations/ssc:Annotation", ns)
              if a.get("type") == "com.opensimulationplatform"]
    assert float(osp.find("osp:Algorithm/osp:FixedStepAlgorithm", ns).get("baseStepSize")) == 1e-3
    generic = root.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='com.pptc-fmu']", ns)
    assert float(generic[0].get("stepSize")) == 1e-3 and generic[0].get("order") == "gauss-seidel"
    # libcosim matches the prefixes literally (boost property_tree), not the namespaces
    with zipfile.ZipFile(ssp) as z:
        text = z.read("SystemStructure.ssd").decode()
    assert "<osp:FixedStepAlgorithm" in text and "<ssd:DefaultExperiment" in text


def _parameters(scenario) -> dict:
    """{"component.parameter": value} of every parameter the scenario sets."""
    from pptc.fmubuild import VARIANTS
    from pptc.config.scenario import load_scenario

    sc = load_scenario(scenario, [v.name for v in VARIANTS])
    return {f"{i.name}.{k}": v for i in sc.instances for k, v in i.parameters.items()}


def test_fmpy_simulate_ssp_without_parameter_set(ssp, generic_ssp, jacobi, modified_scenario):
    """The default archive runs the scenario in simulate_ssp given nothing; given the parameters
    too (set to the same values), the same numbers."""
    n = int(round(STOP / 1e-3))
    # fmpy labels a row with the start of the step but records the connectors after it
    for parameters in (None, _parameters(modified_scenario)):
        res = dropin.run_fmpy_ssp(ssp, STOP, 1e-3, parameters)
        assert np.max(np.abs(res["x1"][:n] - jacobi["plant.x1"][1:n + 1])) <= TOL
        assert np.max(np.abs(res["v"][:n] - jacobi["controller.v"][1:n + 1])) <= TOL


def test_hosts_that_apply_nothing_run_the_generic_defaults_of_an_archive_of_generic_fmus(
        generic_ssp, jacobi, jacobi_defaults, modified_scenario):
    """Why an archive's FMUs carry the scenario's values, shown on the archive of the FMUs as built: fmpy
    ignores the SSD's parameter bindings, so it runs the generic defaults unless the parameters are passed
    as its parameter_set; ecos without --parameterSet likewise."""
    n = int(round(STOP / 1e-3))
    res = dropin.run_fmpy_ssp(generic_ssp, STOP, 1e-3)
    assert np.max(np.abs(res["x1"][:n] - jacobi_defaults["plant.x1"][1:n + 1])) <= TOL
    assert np.max(np.abs(res["x1"][:n] - jacobi["plant.x1"][1:n + 1])) > 1e-3
    res = dropin.run_fmpy_ssp(generic_ssp, STOP, 1e-3, _parameters(modified_scenario))
    assert np.max(np.abs(res["x1"][:n] - jacobi["plant.x1"][1:n + 1])) <= TOL
    res = dropin.run_ecos_cli(generic_ssp, STOP, 1e-3, None)
    idx = np.rint(res["t"] / 1e-3).astype(int)
    assert np.allclose(res["x1"], jacobi_defaults["plant.x1"][idx], rtol=1e-5, atol=1e-6)
    assert np.max(np.abs(res["x1"] - jacobi["plant.x1"][idx])) > 1e-3


@pytest.mark.parametrize("archive", ["ssp", "bare_ssp"], ids=["bindings", "no-bindings"])
@pytest.mark.parametrize("pass_step", [True, False], ids=["step-passed", "step-from-archive"])
def test_libcosimpy_runs_the_ssp(request, jacobi, pass_step, archive):
    """With no step passed libcosim takes it from the archive's OSP annotation (it crashed with a
    segmentation fault when the archive carried the step where libcosim does not look). Without
    the parameter bindings, the FMUs' own defaults give the same numbers."""
    res = dropin.run_libcosim(request.getfixturevalue(archive), STOP, 1e-3, pass_step=pass_step)
    assert len(res["t"]) >= STOP / 1e-3
    assert np.allclose(np.diff(res["t"]), 1e-3, rtol=0, atol=1e-12)       # stepped at h = 1e-3
    idx = np.rint(res["t"] / 1e-3).astype(int)
    assert np.max(np.abs(res["e1"] - jacobi["controller.e1"][idx])) <= TOL


@pytest.mark.parametrize("parameter_set", ["scenario", None], ids=["scenario-set", "no-set"])
def test_ecospy_runs_the_ssp_in_process(ssp, jacobi, parameter_set):
    res = dropin.run_ecospy(ssp, STOP, 1e-3, parameter_set)
    n = len(res["x1"])
    assert n == STOP / 1e-3
    assert np.max(np.abs(res["x1"] - jacobi["plant.x1"][:n])) <= TOL
    # Ecos reads e1 after it has passed the new inputs on: the controller then evaluates with the
    # fresh x(t_k), i.e. e1 = x1(t_k) - y_r(t_k), where the Jacobi row holds e1 from x(t_{k-1})
    fresh = jacobi["plant.x1"][:n] - jacobi["controller.yr"][:n]
    assert np.max(np.abs(res["e1"] - fresh)) <= TOL


@pytest.mark.parametrize("parameter_set", ["scenario", None], ids=["parameterSet", "no-parameterSet"])
def test_ecos_native_program_runs_the_ssp(ssp, jacobi, parameter_set):
    res = dropin.run_ecos_cli(ssp, STOP, 1e-3, parameter_set)
    idx = np.rint(res["t"] / 1e-3).astype(int)
    assert len(res["t"]) >= STOP / 1e-3
    # ecos writes its CSV with 6 significant digits: the bound is that precision, not TOL
    assert np.allclose(res["x1"], jacobi["plant.x1"][idx], rtol=1e-5, atol=1e-6)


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


@pytest.mark.parametrize("defaults", ["scenario", "generic"])
def test_container_fmu_of_the_closed_loop(modified_scenario, built_fmus, jacobi, tmp_path, defaults):
    """fmpy's container applies the connections in order (x to the controller, then v to the plant)
    after each step, which honours the controller's direct feedthrough: it reproduces the master's
    Gauss-Seidel run to the bit, and differs from Jacobi by O(h); with the FMUs inside built with
    the scenario's values as their defaults (the default) or as built (its parameters set them)."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    target = tmp_path / "loop.fmu"
    assert main(["export-container", str(modified_scenario), "-o", str(target), "--stop", str(STOP),
                 "--defaults", defaults]) == 0
    assert validate_fmu(str(target)) == []
    with zipfile.ZipFile(target) as z:        # a clean archive: every entry whole, no copy of itself inside
        assert z.testzip() is None and not [n for n in z.namelist() if n.lower().endswith(".zip")]
        inner = sorted(n.split("/")[-1] for n in z.namelist() if n.endswith(".fmu") or n.endswith("/"))
        descriptions = [z.read(n).decode() for n in z.namelist() if n.endswith("modelDescription.xml")
                        and n.count("/") > 1]
    variants = [d for d in descriptions if re.search(r'modelName="Pptc\w+_[0-9a-f]{8}"', d)]
    assert len(variants) == (2 if defaults == "scenario" else 0), inner
    res = simulate_fmu(str(target), stop_time=STOP, step_size=1e-3, output_interval=1e-3,
                       output=["plant.x1", "controller.e1", "controller.v", "plant.aleph"])
    out = tmp_path / "gs"
    assert main(["run", str(modified_scenario), "--stop", str(STOP), "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    for col in ("plant.x1", "controller.e1", "controller.v", "plant.aleph"):
        ref = np.array([float(r[col]) for r in rows])
        assert np.array_equal(res[col], ref[:len(res)]), col          # to the bit
    assert len(res) >= len(rows) - 1
    assert 1e-5 < np.max(np.abs(res["controller.e1"] - jacobi["controller.e1"][:len(res)])) < 1e-2
    _debug_logging_is_answered(target, tmp_path / "unzipped")
    if defaults == "scenario":
        _steps_of_whole_multiples(target, res, tmp_path / "unzipped2")


def _steps_of_whole_multiples(container, res, unzipped):
    """The container declares canHandleVariableCommunicationStepSize (the Compliance Checker warned that it
    did not): it steps 2 ms at a time to the rows of its 1 ms run at those points, to the bit, and
    refuses 1.5 ms (not a whole multiple of its internal step) with fmi2Error."""
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(container))
    assert md.coSimulation.canHandleVariableCommunicationStepSize and float(md.defaultExperiment.stepSize) == 1e-3
    coarse = simulate_fmu(str(container), stop_time=STOP, output_interval=2e-3, output=["plant.x1", "controller.v"])
    assert len(coarse) == 1 + round(STOP / 2e-3)
    for col in ("plant.x1", "controller.v"):
        assert np.array_equal(coarse[col], res[col][::2]), col
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(container), str(unzipped)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    fmu.instantiate(loggingOn=False)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 3e-3)                     # three internal steps at once
        with pytest.raises(FMICallException) as info:
            fmu.doStep(3e-3, 1.5e-3)
        assert info.value.status == 3
    finally:
        fmu.freeInstance()


def _debug_logging_is_answered(container, unzipped):
    """fmi2SetDebugLogging, which fmpy's container binary answered with fmi2Error (FMI++ stops
    there), returns fmi2OK before and after initialization (fmpy raises on any other status)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(container))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(container), str(unzipped)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    fmu.instantiate(loggingOn=False)
    try:
        fmu.setDebugLogging(True, [])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setDebugLogging(False, [])
        fmu.terminate()
    finally:
        fmu.freeInstance()
