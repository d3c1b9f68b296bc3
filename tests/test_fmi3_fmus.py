"""The FMI 3.0 co-simulation FMUs (pythonfmu3) loaded with fmpy: validation, same interface as
the FMI 2.0 twins, fmpy's simulate_fmu, FMU3Slave state round trip, instantiation many times."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from pptc.fmubuild import VARIANTS, build_all
from pptc.master import fmpy_internals

pytestmark = pytest.mark.xdist_group("fmi3")


@pytest.fixture(scope="module")
def fmus3(built_fmus):
    """``{name: (fmi2 path, fmi3 path)}`` of every built-in FMU."""
    fmi2_dir = next(iter(built_fmus.values())).parent
    paths = build_all(fmi2_dir / "fmi3", names=[v.name for v in VARIANTS], log=lambda *_: None, fmi=3)
    return {p.stem: (built_fmus[p.stem], p) for p in paths}


class Slave3:
    """An FMU3Slave with its messages captured (logging on; pythonfmu3 passes the errors even with it off,
    tests/test_error_message.py)."""

    def __init__(self, path, name="inst"):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.messages = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: self.messages.append(
            (status, msg.decode())))
        self.errored = False

    def init(self, values=None, t0=0.0):
        self.fmu.enterInitializationMode(startTime=t0)
        for name, value in (values or {}).items():
            setter = {bool: self.fmu.setBoolean, int: self.fmu.setInt32}.get(type(value), self.fmu.setFloat64)
            setter([self.vr[name]], [value])
        self.fmu.exitInitializationMode()
        return self

    def get(self, names):
        return self.fmu.getFloat64([self.vr[n] for n in names])

    def close(self):
        try:
            if not self.errored:             # after fmi3Error: freed, not terminated
                self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


def test_every_fmi3_fmu_is_valid(fmus3):
    assert sorted(fmus3) == sorted(v.name for v in VARIANTS)
    for name, (_, path) in fmus3.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        assert md.fmiVersion == "3.0" and md.coSimulation is not None and md.modelExchange is None, name
        cs = md.coSimulation
        assert cs.modelIdentifier == name and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate, name


def test_fmi3_interface_is_the_fmi2_one(fmus3):
    """Same names, value references, causality, variability, units, start values, descriptions,
    output dependencies; FMI 3.0 types; the independent variable ``time`` last."""
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for name, (p2, p3) in fmus3.items():
        md2, md3 = read_model_description(str(p2)), read_model_description(str(p3))
        v2, v3 = md2.modelVariables, md3.modelVariables
        assert len(v3) == len(v2) + 1, name
        for a, b in zip(v2, v3):
            assert (a.name, a.valueReference, a.causality, a.variability, a.initial, a.unit, a.description) == \
                   (b.name, b.valueReference, b.causality, b.variability, b.initial, b.unit, b.description), a.name
            assert types[a.type] == b.type, a.name
            assert (a.start is None) == (b.start is None), a.name
            if a.start is not None:
                parse = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1", True),
                         "String": str}[a.type]
                assert parse(a.start) == parse(b.start), a.name
        t = v3[-1]
        assert (t.name, t.causality, t.type, t.valueReference) == ("time", "independent", "Float64", len(v2))
        deps2 = {u.variable.name: sorted(d.name for d in u.dependencies) if u.dependencies is not None else None
                 for u in md2.outputs}
        deps3 = {u.variable.name: sorted(d.name for d in u.dependencies) if u.dependencies is not None else None
                 for u in md3.outputs}
        assert deps3 == deps2, name
        assert {u.name: repr(u.baseUnit) for u in md3.unitDefinitions} == \
               {u.name: repr(u.baseUnit) for u in md2.unitDefinitions}, name
        assert ({u.variable.name for u in md3.initialUnknowns}
                == {u.variable.name for u in md2.initialUnknowns}), name


@pytest.mark.parametrize("t0", [0.0, 0.5])
@pytest.mark.parametrize("name", ["PptcPlantExample1", "PptcPlantExample2", "PptcControllerN3", "PptcReference"])
def test_simulate_fmu_gives_the_fmi2_results(fmus3, name, t0):
    """fmpy's own simulate_fmu runs the FMI 3.0 FMU with its defaults, to the same numbers as FMI 2.0,
    from t = 0 and from t = 0.5 (fmi3EnterInitializationMode's startTime reaches the FMU, as
    fmi2SetupExperiment's does: the reference's first row is sin 0.5 = 0.479426 in both)."""
    p2, p3 = fmus3[name]
    # the controller's e1 = x1 - 0.35 sin t starts in its band: x1 on y_r(t0)
    start = {"x1": 0.35 * np.sin(t0)} if name.startswith("PptcController") else {}
    r3 = simulate_fmu(str(p3), start_time=t0, stop_time=t0 + 0.4, start_values=start)
    assert len(r3) == 401 and r3["time"][0] == t0
    if name == "PptcReference":
        assert np.array_equal(r3["yr"], np.sin(r3["time"]))   # the default sine, no filter
        assert round(r3["yr"][0], 6) == round(np.sin(t0), 6) and (t0 == 0 or r3["yr"][0] > 0.479)
        assert np.array_equal(simulate_fmu(str(p2), start_time=t0, stop_time=t0 + 0.4)["yr"], r3["yr"])
        return
    r2 = simulate_fmu(str(p2), start_time=t0, stop_time=t0 + 0.4, start_values=start)
    assert r3.dtype.names == r2.dtype.names
    for column in r2.dtype.names:
        assert np.array_equal(r2[column], r3[column]), column
    assert np.ptp(r3[r3.dtype.names[1]]) > 0        # something moved


def _drive(slave, k0, steps, h=1e-3):
    out = []
    for k in range(k0, k0 + steps):
        slave.fmu.setFloat64([slave.vr["v"]], [np.sin(0.01 * k)])
        slave.fmu.doStep(k * h, h)
        out.append(slave.get(["x1", "x2", "x3", "aleph"]))
    return out


def test_state_round_trip_into_a_fresh_instance_is_bit_identical(fmus3):
    a = Slave3(fmus3["PptcPlantExample1"][1], "a").init({"d1": 0.3})
    b = Slave3(fmus3["PptcPlantExample1"][1], "b").init()
    try:
        _drive(a, 0, 700)
        blob = a.fmu.serializeFMUState(a.fmu.getFMUState())
        want = _drive(a, 700, 300)
        b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
        assert b.get(["d1"]) == [0.3]        # the parameter came with the state
        assert _drive(b, 700, 300) == want
    finally:
        a.close(), b.close()


def test_controller_state_round_trip_is_bit_identical(fmus3):
    """The controller's weights, band and held regressors travel in the serialized state."""
    outs = ["v", "e1", "zeta1", "z2", "z3", "theta1_norm", "theta3_norm"]
    xs = [("x1", "x2", "x3")]

    def drive(slave, k0, steps):
        got = []
        for k in range(k0, k0 + steps):
            t = k * 1e-3
            slave.fmu.setFloat64([slave.vr[x] for x in xs[0]], [0.3 * np.sin(t), 0.3 * np.cos(t), -0.3 * np.sin(t)])
            got.append(slave.get(outs))
            slave.fmu.doStep(t, 1e-3)
        return got

    a = Slave3(fmus3["PptcControllerN3"][1], "a").init({"k1": 40.0, "k2": 10.0, "k3": 25.0, "yr_amplitude": 0.3})
    b = Slave3(fmus3["PptcControllerN3"][1], "b").init()
    try:
        drive(a, 0, 600)
        blob = a.fmu.serializeFMUState(a.fmu.getFMUState())
        want = drive(a, 600, 300)
        b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
        assert b.get(["k1"]) == [40.0]
        assert drive(b, 600, 300) == want
        assert not any(status >= 3 for status, _ in a.messages + b.messages)
    finally:
        a.close(), b.close()


def test_invalid_parameter_is_an_error_with_the_reason_logged(fmus3):
    s = Slave3(fmus3["PptcPlantExample1"][1], "bad")
    try:
        s.fmu.enterInitializationMode()
        s.fmu.setFloat64([s.vr["iota"]], [0.1])
        with pytest.raises(FMICallException) as exc:
            s.fmu.exitInitializationMode()
        assert exc.value.status == 3
        s.errored = True
        assert any(status == 3 and "iota must be > Lambda" in msg for status, msg in s.messages)
        assert "iota must be > Lambda" in s.fmu.getString([s.vr["error_message"]])[0]
    finally:
        s.close()


@pytest.mark.parametrize("inputs, status", [([1.0, 0.0, 0.0], 1), ([float("nan"), 0.0, 0.0], 2)],
                         ids=["bound", "nan"])
def test_a_refused_step_discards_and_requests_termination(fmus3, inputs, status):
    """A False ``do_step`` (a bound violation, a NaN input) is fmi3Discard with terminateSimulation
    true and lastSuccessfulTime the step's start (fmus/fmi3_script.py), the FMI 3.0 form of pythonfmu
    0.7.0's fmi2Discard with fmi2Terminated true (pythonfmu3 alone says false); the reason is logged
    and the outputs can be read."""
    s = Slave3(fmus3["PptcControllerN3"][1], "c").init({"k1": 40.0})
    try:
        s.fmu.doStep(0.0, 1e-3)
        s.fmu.setFloat64([s.vr[x] for x in ("x1", "x2", "x3")], inputs)
        from ctypes import byref

        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        flags = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        got = fmpy_internals.prepared(s.fmu, "fmi3DoStep")(s.fmu.component, 1e-3, 1e-3, fmi3Boolean(True),
                                                           *[byref(f) for f in flags])
        assert got == 2 and flags[1].value and not flags[0].value and not flags[2].value
        assert flags[3].value == 1e-3                    # lastSuccessfulTime: the start of the refused step
        assert s.fmu.getInt32([s.vr["status"]]) == [status]
        assert s.fmu.getString([s.vr["error_message"]])[0]
        assert any(("bound" if status == 1 else "not finite") in msg for _, msg in s.messages)
    finally:
        s.close()


def test_fmpy_simulate_fmu_stops_at_the_fmi2_discard_and_raises_at_the_fmi3_one(fmus3):
    """fmpy 0.3.32's simulate_fmu: after fmi2Discard it asks fmi2Terminated and returns the rows up to
    fmi2LastSuccessfulTime; its FMI 3.0 doStep raises on fmi3Discard before it reads
    terminateSimulation, so the same request ends in FMICallException (status 2) there (docs/interop.md,
    "FMI 3.0"). The controller alone, inputs at 0: e1 = -y_r leaves its band at t = 0.5 s."""
    p2, p3 = fmus3["PptcControllerN3"]
    r2 = simulate_fmu(str(p2), stop_time=2.0)
    assert r2["time"][-1] == 0.5 and r2["status"][-1] == 1
    with pytest.raises(FMICallException) as info:
        simulate_fmu(str(p3), stop_time=2.0)
    assert info.value.status == 2 and "fmi3DoStep" in str(info.value)


def test_instantiating_many_times_keeps_the_module_alive(fmus3):
    """pythonfmu 0.7.0 drops a reference to its script's module at each instantiation (the guard in
    fmus/fmi2_script.py); pythonfmu3 0.3.4 imports the script with PyImport_ImportModule and releases only
    what it took: the module dict's reference count does not fall over many instantiations."""
    path = fmus3["PptcReference"][1]
    first = Slave3(path, "r0").init()
    import json
    import zipfile

    with zipfile.ZipFile(path) as z:
        tag = json.loads(z.read("resources/pptc_variant.json"))["source_hash"][:12]
    module = sys.modules[f"pptcfmu_script_pptcreference_{tag}"]
    refs = sys.getrefcount(module.__dict__)
    for i in range(300):
        s = Slave3(path, f"r{i + 1}").init()
        s.fmu.doStep(0.0, 1e-3)
        s.close()
    assert sys.getrefcount(module.__dict__) >= refs     # pythonfmu 0.7.0: one less per instantiation
    first.close()
