"""The reason of a failure without logging: the ``error_message`` output of every FMU.

Each case runs in a fresh process through fmpy with logging off (``loggingOn=False``): a refused
initialization returns fmi2Error (fmi3Error), not fatal, with the instance still readable
(``error_message`` names the parameter, the outputs can be read) and freeable, many times in one
process, which then exits 0 (pythonfmu's own binary answered fatal and freed the instance's Python
objects twice: a process that freed 150 refused plant instances ended in a segmentation fault); a
discarded step sets ``error_message`` too; a valid run keeps it "".
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

from pptc.fmubuild import VARIANTS, build_all
from pptc.fmus.core import ERROR_MESSAGE

ERROR, DISCARD = 3, 2

# one process: `count` instances of one FMU (extracted once), each instantiated with logging off, its
# start values set in initialization mode, initialized, then (if it was not refused) `after` set and
# `steps` steps done; prints the distinct outcomes as JSON
_CHILD = r"""
import json, shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

fmi, path, count, spec = sys.argv[1], sys.argv[2], int(sys.argv[3]), json.loads(sys.argv[4])
md = read_model_description(path)
var = {v.name: v for v in md.modelVariables}
d = extract(path)
messages = []

def make(name):
    if fmi == "2":
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg))
        fmu.instantiate(callbacks=callbacks, loggingOn=False)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        from fmpy.fmi3 import FMU3Slave
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate(loggingOn=False, logMessage=lambda env, status, cat, msg: messages.append(msg))
        fmu.enterInitializationMode(startTime=0.0)
    return fmu

def put(fmu, values):
    for name, value in values.items():
        kind = var[name].type
        if fmi == "2":
            call = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}[kind]
        else:
            call = {"Float64": fmu.setFloat64, "Int32": fmu.setInt32, "Boolean": fmu.setBoolean}[kind]
        call([var[name].valueReference], [value])

def status_of(call, *args):
    try:
        call(*args)
        return 0
    except FMICallException as exc:
        return exc.status

def message(fmu):
    value = fmu.getString([var["error_message"].valueReference])[0]
    return value.decode() if isinstance(value, bytes) else value

outcomes = set()
for i in range(count):
    fmu = make(f"i{i}")
    put(fmu, spec.get("start", {}))
    out = {"init": status_of(fmu.exitInitializationMode)}
    out["after_init"] = message(fmu)
    read = [var[n].valueReference for n in spec["read"]]
    out["read"] = list(fmu.getReal(read) if fmi == "2" else fmu.getFloat64(read))
    steps, t, h = [], 0.0, 1e-3
    if out["init"] == 0:
        put(fmu, spec.get("after", {}))
        for k in range(spec.get("steps", 0)):
            steps.append(status_of(fmu.doStep, t, h))
            if steps[-1]:
                break
            t += h
        out["steps"], out["after_steps"] = steps, message(fmu)
    if out["init"] != 3:          # FMI: terminate not after an error status, free in any case
        fmu.terminate()
    fmu.freeInstance()
    outcomes.add(json.dumps(out, sort_keys=True))
shutil.rmtree(d, ignore_errors=True)
print(json.dumps({"outcomes": sorted(outcomes), "messages": len(messages)}))
"""


@pytest.fixture(scope="module")
def fmus(built_fmus):
    """``{(name, fmi): path}`` of the built-in FMUs, FMI 2.0 and 3.0."""
    fmi2_dir = next(iter(built_fmus.values())).parent
    fmi3 = build_all(fmi2_dir / "fmi3", names=[v.name for v in VARIANTS], log=lambda *_: None, fmi=3)
    return {**{(name, 2): path for name, path in built_fmus.items()}, **{(p.stem, 3): p for p in fmi3}}


def _child(path, fmi: int, count: int, spec: dict) -> dict:
    """The outcomes of ``count`` instances in one fresh process; it must exit 0."""
    done = subprocess.run([sys.executable, "-c", _CHILD, str(fmi), str(path), str(count), json.dumps(spec)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["outcomes"] = [json.loads(o) for o in result["outcomes"]]
    return result


REFUSALS = [  # FMU, start values, what the reason names, outputs read after the refusal
    ("PptcPlantExample1", {"iota": 0.2}, ["invalid parameter", "iota", "Lambda"], ["x1", "iota"]),
    ("PptcControllerN3", {"k2": -10.0}, ["initialization refused", "k2", "> 0"], ["k2", "theta1_norm"]),
    ("PptcControllerN2", {"x1": 0.2}, ["e1(0) = 0.2", "outside the prescribed band"], ["x1", "w1"]),
    ("PptcReference", {"wn": -1.0}, ["invalid parameter", "wn"], ["wn", "amplitude"]),
]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name, start, words, read", REFUSALS)
def test_a_refused_initialization_is_an_error_with_the_reason_readable(fmus, name, start, words, read, fmi):
    """fmi2Error / fmi3Error; ``error_message`` names the parameter; outputs readable; freed 20 times,
    the process exits 0."""
    result = _child(fmus[name, fmi], fmi, 20, {"start": start, "read": read})
    (out,) = result["outcomes"]                 # the same outcome for every instance
    assert out["init"] == ERROR
    for w in words:
        assert w in out["after_init"], (w, out["after_init"])
    assert "\n" not in out["after_init"]
    if read[0] in start:
        assert out["read"][0] == start[read[0]]     # the value set, read back after the refusal
    if fmi == 2:
        assert result["messages"] == 0          # logging off: pythonfmu passed nothing, error_message did
    else:
        assert result["messages"] > 0           # pythonfmu3 passes its messages even with logging off


def test_many_refused_instances_in_one_process_free_cleanly(fmus):
    """150 refused plant instances, each read and freed, in each of two processes: exit code 0 (before,
    the second release of the instance's objects crashed such a process)."""
    for _ in range(2):
        result = _child(fmus["PptcPlantExample1", 2], 2, 150, {"start": {"iota": 0.2}, "read": ["x1"]})
        assert [o["init"] for o in result["outcomes"]] == [ERROR]


DISCARDS = [  # FMU, start values, inputs set after initialization, what the reason says
    ("PptcControllerN3", {}, {"x1": 1.0}, ["bound violated", "t = 0 s"]),
    ("PptcPlantExample1", {}, {"v": float("nan")}, ["input v = nan is not finite", "t = 0 s"]),
    ("PptcReference", {"amplitude": 1e308, "wn": 1e3, "offset": -1e308, "signal": 1, "step_time": 0.0015}, {},
     ["prefilter state became non-finite"]),
]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name, start, after, words", DISCARDS)
def test_a_discarded_step_sets_error_message(fmus, name, start, after, words, fmi):
    result = _child(fmus[name, fmi], fmi, 3, {"start": start, "after": after, "steps": 5, "read": []})
    (out,) = result["outcomes"]
    assert out["init"] == 0 and out["after_init"] == ""
    assert out["steps"][-1] == DISCARD
    for w in words:
        assert w in out["after_steps"], (w, out["after_steps"])


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_valid_run_keeps_error_message_empty(fmus, fmi):
    for name in ("PptcPlantExample2", "PptcControllerN2", "PptcReference"):
        result = _child(fmus[name, fmi], fmi, 2, {"steps": 200, "read": []})
        (out,) = result["outcomes"]
        assert out["init"] == 0 and out["steps"] == [0] * 200
        assert out["after_init"] == out["after_steps"] == "", name
        assert result["messages"] == 0, name


def test_simulate_fmu_without_debug_logging(fmus):
    """fmpy's ``simulate_fmu`` (no debug logging): a refusal raises with status 3 (error); a valid run
    is unchanged by the String output (fmpy's recorder records Real, Integer and Boolean only)."""
    path = fmus["PptcPlantExample1", 2]
    with pytest.raises(FMICallException) as info:
        simulate_fmu(str(path), stop_time=0.01, step_size=1e-3, start_values={"iota": 0.2})
    assert info.value.status == ERROR
    res = simulate_fmu(str(path), stop_time=0.01, step_size=1e-3, output=["x1", ERROR_MESSAGE])
    assert res.dtype.names == ("time", "x1") and np.all(np.isfinite(res["x1"]))


def test_error_message_is_the_last_variable(fmus):
    """A String output with start "" (initial exact), after every other variable: the others keep
    their value references (FMI 3.0: ``time`` follows it)."""
    for (name, fmi), path in fmus.items():
        variables = read_model_description(str(path)).modelVariables
        last = variables[-1] if fmi == 2 else variables[-2]
        assert (last.name, last.type, last.causality, last.variability, last.initial, last.start) == \
               (ERROR_MESSAGE, "String", "output", "discrete", "exact", ""), (name, fmi)
        assert last.valueReference == len(variables) - (1 if fmi == 2 else 2)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_master_frees_a_refused_instance_without_terminating_it(fmus, fmi):
    """After fmi2Error (fmi3Error) the master's instance frees, as FMI allows, and does not terminate."""
    from pptc.errors import FmuCallError
    from pptc.master import FmuLog
    from pptc.master.instances import Fmi2Instance, Fmi3Instance

    inst = (Fmi2Instance if fmi == 2 else Fmi3Instance)("plant", fmus["PptcPlantExample1", fmi], FmuLog())
    calls = []
    for name in ("terminate", "freeInstance"):
        real = getattr(inst.fmu, name)
        setattr(inst.fmu, name, lambda real=real, name=name: (calls.append(name), real())[1])
    inst.setup(0.0, 1.0)
    inst.enter_initialization()
    inst.set_values({"iota": 0.2})
    with pytest.raises(FmuCallError) as info:
        inst.exit_initialization()
    assert info.value.status == ERROR and "iota must be > Lambda" in info.value.reason
    assert inst.errored and not inst.fatal
    (acc,) = inst.access("get", [ERROR_MESSAGE])
    assert acc.get() == [info.value.reason]
    assert inst.close() == [] and calls == ["freeInstance"]
