"""Every declared variable of every built-in FMU, FMI 2.0 and 3.0, read and written through fmpy's
FMU2Slave / FMU3Slave (the binary, not the adapter in-process): each alone and all of a type in one
call, as a host that reads every variable at once (Ecos: every Float64 in one fmi3GetFloat64) does.

- Before initialization every variable reads back its ``start`` from the model description, alone
  and in one call (FMI 3.0's independent ``time``: the start time given to
  fmi3EnterInitializationMode); the one-call read equals the reads alone, in either order.
- Every parameter and input is written alone and read back, then all of a type in one call; the
  start values written back, the FMU initializes, steps, and every variable reads again in one call
  (``time`` at the end of the step); the inputs are written and read back after the step.
- FMI 3.0's ``time`` refuses fmi3SetFloat64 (FMI 3.0 forbids setting the independent variable) with
  fmi3Error and a logged reason.
"""

from __future__ import annotations

import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from pptc.fmubuild import VARIANTS, build_all

pytestmark = pytest.mark.xdist_group("fmi3")

NAMES = [v.name for v in VARIANTS]
T0, H = 0.0, 1e-3


@pytest.fixture(scope="module")
def fmus(built_fmus):
    """``{(name, fmi): path}`` of every built-in FMU in both FMI versions."""
    fmi3 = build_all(next(iter(built_fmus.values())).parent / "fmi3", names=NAMES, log=lambda *_: None, fmi=3)
    return {**{(p.stem, 2): p for p in built_fmus.values()}, **{(p.stem, 3): p for p in fmi3}}


class Host:
    """One instance through fmpy with the type-generic calls of its FMI version, messages captured."""

    ACCESS = {2: {"Real": ("getReal", "setReal"), "Integer": ("getInteger", "setInteger"),
                  "Boolean": ("getBoolean", "setBoolean"), "String": ("getString", "setString")},
              3: {"Float64": ("getFloat64", "setFloat64"), "Int32": ("getInt32", "setInt32"),
                  "Boolean": ("getBoolean", "setBoolean"), "String": ("getString", "setString")}}

    def __init__(self, path, fmi):
        self.fmi, self.md, self.messages = fmi, read_model_description(str(path)), []
        self.dir = extract(str(path))
        cls = FMU3Slave if fmi == 3 else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="v")
        if fmi == 3:
            self.fmu.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: self.messages.append(
                (status, msg.decode())))
        else:
            self.fmu.instantiate(loggingOn=True)

    def by_type(self, variables):
        out: dict = {}
        for v in variables:
            out.setdefault(v.type, []).append(v)
        return out

    def get(self, variables) -> list:
        """The values of ``variables`` (all of one type) in one call; strings decoded."""
        if not variables:
            return []
        values = getattr(self.fmu, self.ACCESS[self.fmi][variables[0].type][0])([v.valueReference for v in variables])
        return [x.decode() if isinstance(x, bytes) else x for x in values]

    def set(self, variables, values) -> None:
        setter = getattr(self.fmu, self.ACCESS[self.fmi][variables[0].type][1])
        setter([v.valueReference for v in variables],
               [x.encode() if isinstance(x, str) else x for x in values])

    def enter(self, t0=T0):
        if self.fmi == 3:
            self.fmu.enterInitializationMode(startTime=t0)
        else:
            self.fmu.setupExperiment(startTime=t0)
            self.fmu.enterInitializationMode()

    def close(self, terminate=True):
        try:
            if terminate:
                self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


def _start(v):
    """The start value of ``v`` as the get functions return it (None if it has none)."""
    if v.start is None:
        return None
    if v.type in ("Real", "Float64"):
        return float(v.start)
    if v.type in ("Integer", "Int32"):
        return int(v.start)
    if v.type == "Boolean":
        return v.start in (True, "true", "1")
    return v.start


def _other(v, value):
    """A value of ``v``'s type other than ``value``, to show that a write arrives."""
    if v.type in ("Real", "Float64"):
        return value + 0.25
    if v.type in ("Integer", "Int32"):
        return value + 1
    if v.type == "Boolean":
        return not value
    return value + "x"


def _reads_all(host, variables):
    """Each variable alone, all of a type in one call and in the reverse order: the same values."""
    values = {}
    for typ, group in host.by_type(variables).items():
        alone = [host.get([v])[0] for v in group]
        together = host.get(group)
        backwards = host.get(group[::-1])[::-1]
        assert together == alone == backwards, (typ, [v.name for v in group])
        values.update({v.name: x for v, x in zip(group, together)})
    return values


def _writes_all(host, variables, check=True):
    """Each variable written alone with another value and read back, then all of a type in one
    call; finally the start values (or the values read first) are back."""
    for typ, group in host.by_type(variables).items():
        before = host.get(group)
        for v, value in zip(group, before):
            host.set([v], [_other(v, value)])
            assert host.get([v]) == [_other(v, value)], v.name
            host.set([v], [value])
        host.set(group, [_other(v, x) for v, x in zip(group, before)])
        if check:
            assert host.get(group) == [_other(v, x) for v, x in zip(group, before)], typ
        host.set(group, before)
        assert host.get(group) == before, typ


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_every_variable_reads_and_writes_through_the_fmi_calls(fmus, name, fmi):
    host = Host(fmus[(name, fmi)], fmi)
    try:
        variables = list(host.md.modelVariables)
        host.enter()
        read = _reads_all(host, variables)
        for v in variables:
            if v.causality == "independent":
                assert read[v.name] == T0, v.name
            elif _start(v) is not None:
                assert read[v.name] == _start(v), v.name
        if fmi == 3:
            assert [v.name for v in variables if v.causality == "independent"] == ["time"]
        writable = [v for v in variables if v.causality in ("parameter", "input")]
        assert writable, name
        _writes_all(host, writable)
        host.fmu.exitInitializationMode()
        host.fmu.doStep(T0, H)
        after = _reads_all(host, variables)
        if fmi == 3:
            assert after["time"] == T0 + H
        _writes_all(host, [v for v in variables if v.causality == "input"])
        assert not [m for m in host.messages if m[0] >= 3], host.messages
    finally:
        host.close()


@pytest.mark.parametrize("name", ["PptcPlantExample1", "PptcControllerN2", "PptcReference"])
def test_fmi3_time_refuses_a_write(fmus, name):
    host = Host(fmus[(name, 3)], 3)
    try:
        host.enter()
        (time,) = [v for v in host.md.modelVariables if v.name == "time"]
        with pytest.raises(FMICallException) as info:
            host.set([time], [1.0])
        assert info.value.status == 3
        assert any(status == 3 and "time is the independent variable" in msg for status, msg in host.messages)
    finally:
        host.close(terminate=False)           # after fmi3Error: freed, not terminated
