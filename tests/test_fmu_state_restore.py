"""FMU state restored into a fresh instance: never re-runs start-up checks, and continues bit for bit."""

import math

import pytest
from fmpy.fmi1 import FMICallException

from fmu_harness import Instance

H = 1e-3
OUTS = ["v", "yr", "e1", "zeta1", "omega", "bound_ratio", "z2", "z3", "theta1_norm", "theta2_norm", "theta3_norm"]


def _drive(inst, k0, steps, yr_from_input):
    """Inputs that are a function of k only, so two instances can be driven identically."""
    xvr = inst.vr(["x1", "x2", "x3", "yr_in"])
    ovr = inst.vr(OUTS)
    rows = []
    for k in range(k0, k0 + steps):
        t = k * H
        yr = 0.0 if k < 1600 else 0.01 * math.sin(t)
        inst.fmu.setReal(xvr, [0.02 * math.sin(3 * t) + (0.0 if yr_from_input else 0.35 * math.sin(t)),
                               0.01 * math.cos(t), 0.0, yr])
        rows.append(tuple(inst.fmu.getReal(ovr)) + tuple(inst.fmu.getInteger(inst.vr(["status"]))))
        inst.fmu.doStep(t, H)
    return rows


@pytest.mark.parametrize("yr_from_input", [True, False])
def test_state_into_a_fresh_instance_continues_exactly(built_fmus, yr_from_input):
    start = {"k1": 40.0, "k2": 10.0, "k3": 25.0, "yr_from_input": yr_from_input}
    with Instance(built_fmus["PptcControllerN3"], "a", start) as a:
        _drive(a, 0, 1600, yr_from_input)
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        want = _drive(a, 1600, 300, yr_from_input)
    # B is initialised with the generic defaults: k1 = 2 and the internal sine; the state brings the rest
    with Instance(built_fmus["PptcControllerN3"], "b") as b:
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        assert not b.log.errors()
        params = b.fmu.getReal(b.vr(["k1", "k3"]))
        assert params == [40.0, 25.0] and b.fmu.getBoolean(b.vr(["yr_from_input"])) == [yr_from_input]
        got = _drive(b, 1600, 300, yr_from_input)
    assert got == want


def test_state_saved_at_a_bound_violation_restores_the_violation(built_fmus):
    with Instance(built_fmus["PptcControllerN3"], "a", {"k1": 40.0}) as a:
        _drive(a, 0, 500, False)
        a.fmu.setReal(a.vr(["x1", "x2", "x3"]), [1.0, 0.0, 0.0])       # far outside the band at t = 0.5 s
        before = a.fmu.getReal(a.vr(OUTS)), a.fmu.getInteger(a.vr(["status"]))
        assert before[1] == [1]
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    with Instance(built_fmus["PptcControllerN3"], "b") as b:
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        after = b.fmu.getReal(b.vr(OUTS)), b.fmu.getInteger(b.vr(["status"]))
        assert after == before
        with pytest.raises(FMICallException):
            b.fmu.doStep(0.5, H)            # the violation still discards the step, as in A
        assert not any("InitialErrorOutsideBand" in str(e) for e in b.log.errors())
