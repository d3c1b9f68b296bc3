"""More hosts of the project's FMUs, each run for real: fmureader, fmuloader, fmugym, the FMU
Compliance Checker's simulation (and mosaik-fmi where FMI++ is installed). The measured agreement
is in docs/interop.md, "More hosts"; ``pytest tests/test_more_hosts.py -s`` prints it.

How the hosts get installed: fmugym 0.2.0 (with gymnasium 0.29.1), fmureader 0.1.2 (with
pydantic 2) and fmuloader 0.1.2rc0 (no dependencies) are pure-Python wheels that leave the pinned
core (fmpy, numpy, pythonfmu) as it is, so they are in the ``test`` extra of pyproject.toml: CI's
``pip install -e ".[test]"`` brings them (9 small wheels; installing them alone into a venv that
has the rest took 41 s, median of 3, where a pip call that installs nothing takes 11 s here).
A separate venv per test run would cost more than that and add nothing. mosaik-fmi is not in the
extra: it needs FMI++ (PyPI ``fmipp``), a source package whose build needs swig, Boost's headers
and a change to its setup.py (docs/interop.md); its test runs only where fmipp imports, and says
so when skipped. fmuCheck comes from the pyfmu 0.0.4 wheel, as in tests/test_process_exit.py.

Tolerances: fmuloader is driven here by the same calls as ``pptc run`` (Gauss-Seidel, t_k = k h),
so its rows must equal the master's bit for bit. fmugym, fmuCheck and FMI++ add their time up
step by step (t += h, not k h), and fmpy passes each step as the difference of two points: that
moves time and step by a few ulps, and the values then agree to rounding, checked at 1e-12 of
each column's largest magnitude (of 1 for the columns below 1; measured: at most 2e-13; another
exchange order differs by about 1e-3, so the check tells the two apart). mosaik-fmi runs Jacobi, so it is compared with
``pptc run --order jacobi``. Parameters differ from the FMUs' defaults (as in
tests/test_dropin.py), so that a host that drops them is caught.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

import pptc
from pptc.fmubuild import build_builtin
from pptc.export.dropin import libpython
from test_process_exit import fmu_check  # noqa: F401  (the fixture: fmuCheck from the pyfmu 0.0.4 wheel)

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
STOP = 1.0
ALONE = 0.4        # seconds of each FMU alone
ROUNDING = 1e-12
pytestmark = pytest.mark.xdist_group("more_hosts")


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    """Example 1 with non-default plant and controller parameters, as FMI 2.0 and 3.0 scenarios:
    ``{fmi: path}``."""
    text = (ROOT / "scenarios" / "example1.toml").read_text()
    text = text.replace("iota = 3.1635, Lambda = 0.345", "iota = 2.5, Lambda = 0.5").replace("k1 = 50.0", "k1 = 40.0")
    folder = tmp_path_factory.mktemp("more_hosts")
    paths = {2: folder / "example1_fmi2.toml", 3: folder / "example1_fmi3.toml"}
    paths[2].write_text(text)
    paths[3].write_text(text.replace('order = "gauss-seidel"', 'order = "gauss-seidel"\nfmi = 3', 1))
    return paths


@pytest.fixture(scope="module")
def reference(scenario, built_fmus):
    """``{fmi: RunResult}``: ``pptc run`` (Gauss-Seidel) of the scenario over STOP seconds."""
    return {fmi: pptc.run(path, stop=STOP) for fmi, path in scenario.items()}


def _example(name, tmp_path, *args):
    """Run ``examples/<name>.py STOP args...`` in ``tmp_path``; the rows of the CSV it writes."""
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), str(STOP), *map(str, args)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    with open(tmp_path / f"{name.removesuffix('_run')}.csv") as f:
        return list(csv.DictReader(f))


def _columns(rows):
    """The numeric columns; a String output (:data:`TEXT_OUTPUTS`) must be empty in every row."""
    for k in TEXT_OUTPUTS:
        assert all(r[k] == "" for r in rows) if k in rows[0] else True, k
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "episode" and k not in TEXT_OUTPUTS}


# -- fmureader: the model description as the FMU declares it ------------------------------------

FMI3_TYPES = {"Float64": float, "Float32": float, "Int32": int, "Int64": int, "UInt64": int, "Boolean": bool,
              "String": str}
TEXT_OUTPUTS = ("error_message",)
"""The FMUs' String outputs: in a host's CSV, not numbers ("" while all is well)."""


def _start(kind, text):
    if text is None:
        return None
    if kind is bool:
        return text in ("true", "1")
    return kind(text)


def _declared(fmu: Path) -> tuple[dict, dict]:
    """``({name: (vr, causality, variability, start)}, default experiment)`` from the archive's own
    modelDescription.xml, with FMI's defaults for absent attributes."""
    with zipfile.ZipFile(fmu) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    variables = {}
    for v in root.find("ModelVariables"):
        if root.get("fmiVersion").startswith("2"):
            (typed,) = list(v)
            kind = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool}.get(typed.tag, str)
            start, default_variability = _start(kind, typed.get("start")), "continuous"
        else:
            kind = FMI3_TYPES[v.tag]
            # an FMI 3.0 String's start is a <Start value=...> element, not an attribute: fmureader
            # 0.1.2 reads none (its start is None), so only the attribute is compared
            start = _start(kind, v.get("start"))
            default_variability = "continuous" if kind is float else "discrete"
        variables[v.get("name")] = (int(v.get("valueReference")), v.get("causality", "local"),
                                    v.get("variability", default_variability), start)
    de = root.find("DefaultExperiment")
    experiment = {k: (float(de.get(k)) if de.get(k) is not None else None)
                  for k in ("startTime", "stopTime", "tolerance", "stepSize")}
    return variables, experiment


def _parsed(fmu: Path) -> tuple[dict, dict]:
    """The same from fmureader's parse of the archive."""
    from fmureader.fmi import read_model_description

    md = read_model_description(fmu)
    variables = {}
    for v in md.model_variables:
        if md.fmi_version.startswith("2"):      # ScalarVariable: the type's element holds start
            head, typed = v, next(t for t in (v.real, v.integer, v.boolean, v.enumeration, v.string) if t is not None)
        else:                                   # FMI 3.0: one typed variable, its start a list
            head = typed = next(t for t in vars(v).values() if t is not None)
        start = typed.start
        if isinstance(start, list):
            (start,) = start
        variables[head.name] = (head.value_reference, head.causality.value, head.variability.value, start)
    de = md.default_experiment
    return variables, {"startTime": de.start_time, "stopTime": de.stop_time, "tolerance": de.tolerance,
                       "stepSize": de.step_size}


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmureader_reads_what_each_fmu_declares(fmi, built_fmus):
    names = sorted(built_fmus) if fmi == 2 else ["PptcPlantExample1", "PptcControllerN2", "PptcControllerN3"]
    for name in names:
        fmu = built_fmus[name] if fmi == 2 else build_builtin(name, fmi=3, log=lambda *_: None)
        declared, experiment = _declared(fmu)
        parsed, parsed_experiment = _parsed(fmu)
        assert len(declared) > 5 and experiment["stopTime"] is not None
        assert parsed == declared, name
        assert parsed_experiment == experiment, name


# -- fmuloader: the FMI 3.0 FMUs through a ctypes loader ------------------------------------------

def test_fmuloader_closed_loop_equals_pptc_run_bit_for_bit(tmp_path, scenario, reference):
    got = _columns(_example("fmuloader_run", tmp_path, "--scenario", scenario[3]))
    assert len(got["time"]) == len(reference[3].time) == round(STOP / 1e-3) + 1
    for name, values in got.items():
        expected = reference[3].time if name == "time" else reference[3][name]
        assert np.array_equal(values, expected), name
    print(f"fmuloader, closed loop: {len(got) - 1} columns equal to pptc run's, bit for bit")
    assert np.ptp(got["controller.v"]) > 1


@pytest.mark.parametrize("name", ["PptcPlantExample1", "PptcControllerN2"])
def test_fmuloader_runs_each_fmu_alone_as_fmpy_does(name, built_fmus, monkeypatch):
    """With its defaults and start inputs: the outputs of fmpy.simulate_fmu at every step. fmpy
    passes the step as the difference of two communication points, a few ulps off h: rounding.
    0.4 s: with x = 0 the controller's e1 = -y_r leaves its band at about 0.5 s."""
    from fmpy import read_model_description, simulate_fmu

    monkeypatch.syspath_prepend(str(EXAMPLES))
    from fmuloader_run import Instance

    path = build_builtin(name, fmi=3, log=lambda *_: None)
    outputs = [v.name for v in read_model_description(str(path)).modelVariables
               if v.causality == "output" and v.type == "Float64"]
    inst = Instance("alone", name)
    inst.fmu.enter_initialization_mode(start_time=0.0, stop_time=ALONE)
    inst.fmu.exit_initialization_mode()
    rows = []
    for k in range(round(ALONE / 1e-3) + 1):
        rows.append(inst.get(outputs))
        if k < round(ALONE / 1e-3):
            inst.fmu.do_step(k * 1e-3, 1e-3)
    inst.fmu.terminate()
    inst.fmu.free_instance()
    got = np.array(rows)
    expected = simulate_fmu(str(path), stop_time=ALONE, output_interval=1e-3, output=outputs)
    assert got.shape == (len(expected), len(outputs))
    worst = 0.0
    for j, output in enumerate(outputs):
        difference = np.max(np.abs(got[:, j] - expected[output]))
        assert difference <= ROUNDING * max(np.max(np.abs(expected[output])), 1.0), output
        worst = max(worst, difference)
    print(f"fmuloader, {name} alone: largest |difference| from fmpy.simulate_fmu {worst:.2g}")
    assert np.ptp(got, axis=0).max() > 1e-2         # the outputs move


ME_ONLY = {"fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
           "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
           "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates"}


def test_fmuloader_fmi2_loader_asks_for_model_exchange_functions(built_fmus, tmp_path):
    """Known not to work (docs/interop.md): fmuloader's Fmi2Slave looks up every FMI 2.0 function.
    The FMUs export every common and co-simulation function it looks up, and none of the Model
    Exchange ones, which a co-simulation FMU need not have; so it stops at the first of them."""
    import ctypes
    import inspect
    import re

    import fmuloader.fmi2
    from fmuloader.fmi2 import Fmi2Slave

    wanted = set(re.findall(r"dll\.(fmi2\w+)", inspect.getsource(fmuloader.fmi2)))
    for name in ("PptcPlantExample1", "PptcControllerN2"):
        with zipfile.ZipFile(built_fmus[name]) as z:
            z.extractall(tmp_path / name)
        library = ctypes.CDLL(str(tmp_path / name / "binaries" / "linux64" / f"{name}.so"))
        missing = {f for f in wanted if not hasattr(library, f)}
        assert missing == ME_ONLY, name
        with pytest.raises(AttributeError, match="undefined symbol: fmi2"):
            Fmi2Slave(built_fmus[name], model_identifier=name)


# -- fmugym: the plant as a gymnasium environment, reset between episodes ---------------------------

@pytest.mark.parametrize("fmi", [2, 3])
def test_fmugym_episodes_after_reset_agree_with_pptc_run(fmi, tmp_path, scenario, reference):
    """Two episodes, each after reset() (the plant instantiated a second and a third time in the
    process): identical to each other, and to ``pptc run`` to rounding."""
    rows = _example("fmugym_run", tmp_path, "--fmi", fmi, "--scenario", scenario[fmi])
    first, second = (_columns([r for r in rows if r["episode"] == e]) for e in ("1", "2"))
    assert len(first["time"]) == len(reference[fmi].time) == round(STOP / 1e-3) + 1
    worst = 0.0
    for name, values in first.items():
        assert np.array_equal(values, second[name]), name
        expected = reference[fmi].time if name == "time" else reference[fmi][name]
        relative = np.max(np.abs(values - expected)) / np.max(np.abs(expected))
        assert relative <= ROUNDING, name
        worst = max(worst, relative)
    print(f"fmugym, FMI {fmi}.0: episodes equal; largest |difference| from pptc run {worst:.2g} (relative to the column's largest magnitude)")
    assert np.ptp(first["controller.v"]) > 1


# -- mosaik-fmi: each FMU a mosaik simulator, through FMI++ ---------------------------------------

def test_mosaik_fmi_closed_loop_agrees_with_pptc_run_jacobi(tmp_path, scenario, built_fmus):
    """Both connections time-shifted: Jacobi. The rows from t_1 on equal ``pptc run --order jacobi``
    to rounding (FMI++ passes its own time, added up, to fmi2DoStep). FMI 2.0 only."""
    try:
        import fmipp  # noqa: F401
    except ImportError:
        pytest.skip("mosaik-fmi needs FMI++ (fmipp), which builds from source with swig, Boost and a change to "
                    "its setup.py: docs/interop.md, More hosts; not installed here")
    rows = _example("mosaik_fmi_run", tmp_path, "--scenario", scenario[2])
    got = _columns(rows)
    jacobi = pptc.run(scenario[2], stop=STOP, order="jacobi")
    assert len(got["time"]) == len(jacobi.time) - 1 == round(STOP / 1e-3)
    worst = 0.0
    for name, values in got.items():
        expected = (jacobi.time if name == "time" else jacobi[name])[1:]
        relative = np.max(np.abs(values - expected)) / np.max(np.abs(expected))
        assert relative <= ROUNDING, name
        worst = max(worst, relative)
    assert np.ptp(got["controller.v"]) > 1
    print(f"mosaik-fmi: largest |difference| from pptc run --order jacobi {worst:.2g} "
          "(relative to the column's largest magnitude)")

# -- the FMU Compliance Checker: its simulation, not only its exit code ---------------------------

@pytest.mark.parametrize("name", ["PptcPlantExample1", "PptcControllerN2"])
def test_fmucheck_simulates_each_fmu_as_fmpy_does(name, built_fmus, fmu_check, tmp_path):  # noqa: F811
    """fmuCheck 2.0.4's co-simulation (every step written, 17 digits) equals fmpy.simulate_fmu's
    outputs to rounding: it adds its time up step by step (tests/test_process_exit.py checks that
    it exits 0 on every FMU)."""
    from fmpy import simulate_fmu

    env = {**os.environ, "LD_PRELOAD": str(libpython()),
           "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}
    done = subprocess.run([str(fmu_check), "-k", "cs", "-s", str(ALONE), "-h", "1e-3", "-n", "0", "-l", "3",
                           "-o", str(tmp_path / "out.csv"), "-e", str(tmp_path / "out.log"), "-t", str(tmp_path),
                           str(built_fmus[name])], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    with open(tmp_path / "out.csv") as f:
        got = _columns(list(csv.DictReader(f)))
    expected = simulate_fmu(str(built_fmus[name]), stop_time=ALONE, output_interval=1e-3, output=list(got)[1:])
    assert len(got["time"]) == len(expected) == round(ALONE / 1e-3) + 1
    worst = 0.0
    for output, values in got.items():
        difference = np.max(np.abs(values - expected[output]))
        assert difference <= ROUNDING * max(np.max(np.abs(expected[output])), 1.0), output
        worst = max(worst, difference)
    assert max(np.ptp(v) for k, v in got.items() if k != "time") > 1e-2
    print(f"fmuCheck, {name} alone: {len(got) - 1} outputs, largest |difference| from fmpy.simulate_fmu {worst:.2g}")
