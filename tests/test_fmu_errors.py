"""Bad input never becomes a silent NaN: each case fails with a logged, specific message."""

import math

import pytest
from fmpy.fmi1 import FMICallException

from fmu_harness import Instance, closed_loop, paper_design

ERROR = 3


def _init_failure(path, start):
    inst = Instance(path, "bad", initialize=False)
    try:
        with pytest.raises(FMICallException) as info:
            inst.initialize(start)
        return info.value.status, [str(r) for r in inst.log.errors()], inst.error_message()
    finally:
        inst.close()


@pytest.mark.parametrize("fmu, start, words", [
    ("PptcPlantExample1", {"iota": 0.3}, ["iota", "Lambda"]),
    ("PptcPlantExample1", {"iota": 0.345}, ["iota"]),
    ("PptcPlantExample2", {"hbar": 0.0}, ["hbar"]),
    ("PptcPlantExample2", {"max_substep": -1.0}, ["max_substep"]),
    ("PptcPlantExample1", {"x2_0": math.inf}, ["x2"]),
    ("PptcControllerN3", {"k2": -10.0}, ["k2", "> 0"]),
    ("PptcControllerN3", {"r1": 0.0}, ["r1"]),
    ("PptcControllerN2", {"sigma2": -0.1}, ["sigma2"]),
    ("PptcControllerN2", {"m": 0}, ["m (MTN order)", ">= 1"]),
    ("PptcControllerN2", {"w3": 0.0}, ["w3"]),
    ("PptcControllerN3", {"iota_c": -1.0}, ["iota_c"]),
    ("PptcControllerN3", {"approximator": 7}, ["approximator", "0 = mtn", "1 = rbf"]),
    ("PptcControllerN3", {"approximator": 1, "rbf_centres2": 1}, ["rbf_centres2"]),
    ("PptcControllerN3", {"band": 2}, ["band"]),
    ("PptcControllerN2", {"violation_fraction": 1.5}, ["violation_fraction"]),
    ("PptcControllerN3", {"x1": 0.2}, ["e1(0) = 0.2", "outside the prescribed band"]),
    ("PptcControllerN2", {"yr_from_input": True, "yr_in": 0.3}, ["e1(0) = -0.3", "outside"]),
])
def test_invalid_parameters_fail_at_initialization(built_fmus, fmu, start, words):
    status, errors, message = _init_failure(built_fmus[fmu], start)
    assert status == ERROR
    assert errors, "the reason must be logged"
    text = " ".join(errors)
    for w in words:
        assert w in text and w in message, (w, text, message)
    assert message in text


DISCARD = 2


def test_nan_input_discards_the_plant_step(built_fmus):
    with Instance(built_fmus["PptcPlantExample1"], "p") as p:
        p.fmu.doStep(0.0, 1e-3)
        p.set({"v": math.nan})
        assert math.isfinite(p.get(["aleph"])[0])          # no NaN leaks out
        with pytest.raises(FMICallException) as info:
            p.fmu.doStep(1e-3, 1e-3)
        assert info.value.status == DISCARD
        text = " ".join(map(str, p.log.errors()))
        assert "input v = nan is not finite at t = 0.001 s" in text
    assert not p.fatal


def test_infinite_input_is_reported_and_discards_the_controller_step(built_fmus):
    with Instance(built_fmus["PptcControllerN3"], "c") as c:
        c.set({"x1": 0.0, "x2": math.inf, "x3": 0.0})
        v, status = c.get(["v"])[0], c.fmu.getInteger(c.vr(["status"]))[0]
        assert v == 0.0 and status == 2                     # last valid command held, status says why
        with pytest.raises(FMICallException) as info:
            c.fmu.doStep(0.0, 1e-3)
        assert info.value.status == DISCARD
        assert "input x2 = inf is not finite at t = 0 s" in " ".join(map(str, c.log.errors()))


def test_bound_violation_is_reported_with_time_and_values(built_fmus):
    with Instance(built_fmus["PptcPlantExample2"], "p") as p, Instance(built_fmus["PptcControllerN2"], "c", paper_design("example2")) as c:
        rows = closed_loop(p, c, 2, 1e-3, 500)
        saved = c.fmu.getFMUstate()
        c.set({"x1": 1.0, "x2": 0.0})                      # far outside the band at t = 0.5
        v, e1, ratio = c.get(["v", "e1", "bound_ratio"])
        assert c.fmu.getInteger(c.vr(["status"])) == [1]
        assert v == rows[-1][3]                             # v holds its last valid value
        assert e1 == pytest.approx(1.0 - 0.4 * math.sin(0.5), rel=1e-12) and ratio > 1.0
        with pytest.raises(FMICallException) as info:
            c.fmu.doStep(0.5, 1e-3)
        assert info.value.status == DISCARD
        text = " ".join(map(str, c.log.errors()))
        assert "bound violated at t = 0.5 s" in text and "e1 = " in text and "x = [1.0, 0.0]" in text
        assert c.error_message() in text and "bound violated at t = 0.5 s" in c.error_message()
        # the instance is still valid: restore and carry on (the reason goes with the state)
        c.fmu.setFMUstate(saved)
        c.fmu.freeFMUstate(saved)
        c.set({"x1": rows[-1][1], "x2": rows[-1][2]})
        assert c.fmu.getInteger(c.vr(["status"])) == [0] and c.error_message() == ""


def test_errors_are_logged_at_error_level_with_the_instance(built_fmus):
    status, errors, _ = _init_failure(built_fmus["PptcControllerN3"], {"k3": 0.0})
    assert errors[0].startswith("[error] bad: initialization refused: controller parameter k3")


def test_many_failures_in_one_process_are_safe(built_fmus):
    """Discarded steps leave instances that terminate and free cleanly (no double free)."""
    import gc
    for i in range(30):
        with Instance(built_fmus["PptcControllerN2"], f"c{i}") as c:
            c.set({"x1": 5.0})
            with pytest.raises(FMICallException):
                c.fmu.doStep(0.0, 1e-3)
        gc.collect()
